//! A node without a node id waits in LSS, takes one from the master,
//! stores it with its bit rate, and boots with it; the next power-up uses
//! what was stored, and settings pages written before LSS still load.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig_node_fw::config::NodeConfig;
use pamrig_node_fw::node::{BitRateSwitch, LssRecord, Node, lss_address, serial_from_uid};
use pamrig_node_fw::storage::{PAGE_LEN, Page, RamStorage, Storage, check_page, crc32, load};
use pamrig_protocol::embedded_can::{Frame, Id, StandardId};
use pamrig_protocol::lss::{
    AddressPart, LSS_MASTER_ID, LssAddress, LssRequest, LssResponse, fastscan,
};
use pamrig_protocol::sdo::{Initiate, SdoRequest, SdoResponse};
use pamrig_protocol::{Heartbeat, MemFrame, Message, NmtState, NodeId, SdoFrame};

fn id(n: u8) -> NodeId {
    NodeId::new(n).unwrap()
}

fn lss_id() -> Id {
    Id::Standard(StandardId::new(LSS_MASTER_ID).unwrap())
}

/// Sends one LSS request to every node; their LSS responses.
fn send(nodes: &mut [Node], r: LssRequest) -> Vec<LssResponse> {
    let mut out = Vec::new();
    for n in nodes.iter_mut() {
        n.on_frame(lss_id(), false, &r.encode(), 1_000);
        while let Some(data) = n.pop_lss_response() {
            out.push(LssResponse::decode(&data).unwrap());
        }
    }
    out
}

fn sent(node: &mut Node) -> Vec<Message> {
    std::iter::from_fn(|| node.pop_transmit()).collect()
}

fn tick(node: &mut Node, now_us: u64) {
    node.tick(now_us, Ok(2e5), Ok(0.06));
}

fn sdo_write(node: &mut Node, index: u16, subindex: u8, value: &[u8]) {
    let me = node.node_id().unwrap();
    let data = Initiate::Expedited(pamrig_protocol::sdo::Expedited::new(value).unwrap());
    let r = SdoRequest::InitiateDownload {
        index,
        subindex,
        data,
    };
    let f: MemFrame = Message::SdoRequest(me, SdoFrame::from(r))
        .encode()
        .unwrap()
        .frame;
    node.on_frame(f.id(), false, f.data(), 10);
    let ok = sent(node).into_iter().any(|m| {
        matches!(m, Message::SdoResponse(_, f)
            if matches!(SdoResponse::from_bytes(&f.0), Ok(SdoResponse::InitiateDownload { .. })))
    });
    assert!(ok, "write {index:04X}:{subindex}");
}

#[test]
fn an_unconfigured_node_is_silent_until_lss_gives_it_an_id() {
    let mut node = Node::unconfigured(NodeConfig::new(id(1))).with_serial(0xABCD_0001);
    assert_eq!(node.node_id(), None);
    for t in 0..2_000u64 {
        tick(&mut node, t * 1_000);
    }
    assert!(sent(&mut node).is_empty(), "no boot-up, no heartbeat");
    // Its valves stay closed.
    let out = node.valve_commands(2_000_000);
    assert!(!out.fill && !out.exhaust);
    // NMT and SDO are not for a node without an id.
    let nmt: MemFrame = Message::Nmt(pamrig_protocol::NmtCommand {
        command: pamrig_protocol::NmtCommandSpecifier::Start,
        target: pamrig_protocol::NmtTarget::All,
    })
    .encode()
    .unwrap()
    .frame;
    node.on_frame(nmt.id(), false, nmt.data(), 2_000_000);
    tick(&mut node, 2_001_000);
    assert!(sent(&mut node).is_empty());
    assert_eq!(node.nmt_state(), NmtState::BootUp);
    // It answers "identify non-configured".
    let mut nodes = [node];
    assert_eq!(
        send(&mut nodes, LssRequest::IdentifyNonConfigured),
        [LssResponse::IdentifyNonConfigured]
    );
}

#[test]
fn fastscan_assign_store_then_boot_with_the_id_and_keep_it() {
    let serials = [0x7000_0003, 0x1000_0001, 0x4000_0002];
    let mut storages = [RamStorage::new(), RamStorage::new(), RamStorage::new()];
    let mut nodes: Vec<Node> = serials
        .iter()
        .zip(&mut storages)
        .map(|(s, st)| Node::boot_lss(NodeConfig::new(id(1)), None, st).with_serial(*s))
        .collect();
    assert!(nodes.iter().all(Node::is_waiting_for_id));
    for n in 1..=3u8 {
        let found =
            fastscan::<()>(|r| Ok(send(&mut nodes, r).contains(&LssResponse::IdentifySlave)))
                .unwrap()
                .unwrap();
        assert_eq!(found, lss_address(found.part(AddressPart::Serial)));
        assert_eq!(
            send(&mut nodes, LssRequest::ConfigureNodeId { node_id: n }),
            [LssResponse::ConfigureNodeId {
                error: 0,
                specific: 0
            }]
        );
        assert_eq!(
            send(&mut nodes, LssRequest::StoreConfiguration),
            [LssResponse::StoreConfiguration {
                error: 0,
                specific: 0
            }]
        );
        send(
            &mut nodes,
            LssRequest::SwitchStateGlobal {
                configuration: false,
            },
        );
    }
    // The lowest serial got id 1, and so on.
    let expected = [3u8, 1, 2];
    for ((node, st), n) in nodes.iter_mut().zip(&mut storages).zip(expected) {
        assert_eq!(node.node_id(), Some(id(n)));
        assert!(node.take_new_node_id());
        node.service_storage(st);
        assert_eq!(
            sent(node),
            [Message::Heartbeat(id(n), Heartbeat::new(NmtState::BootUp))],
            "a boot-up on the new id"
        );
    }
    // The next power-up boots with the stored id at once.
    for (st, n) in storages.iter_mut().zip(expected) {
        let mut node = Node::boot_lss(NodeConfig::new(id(1)), None, st);
        assert_eq!(node.node_id(), Some(id(n)));
        assert_eq!(
            node.lss_record(),
            Some(LssRecord {
                node_id: Some(id(n)),
                bit_rate_index: 0
            })
        );
        tick(&mut node, 0);
        assert_eq!(
            sent(&mut node),
            [Message::Heartbeat(id(n), Heartbeat::new(NmtState::BootUp))]
        );
        // Jumpers (a configured id) win over what LSS stored.
        let jumpered = Node::boot_lss(NodeConfig::new(id(9)), Some(id(9)), st);
        assert_eq!(jumpered.node_id(), Some(id(9)));
    }
}

#[test]
fn lss_sets_the_bit_rate_and_stores_it() {
    let mut st = RamStorage::new();
    let mut nodes = [Node::boot_lss(NodeConfig::new(id(2)), Some(id(2)), &mut st).with_serial(77)];
    // Select it by its whole address.
    let address = lss_address(77);
    let mut last = Vec::new();
    for part in AddressPart::ALL {
        last = send(
            &mut nodes,
            LssRequest::SwitchStateSelective {
                part,
                value: address.part(part),
            },
        );
    }
    assert_eq!(last, [LssResponse::SwitchStateSelective]);
    assert_eq!(
        send(
            &mut nodes,
            LssRequest::ConfigureBitTiming { table: 0, index: 2 }
        ),
        [LssResponse::ConfigureBitTiming {
            error: 0,
            specific: 0
        }]
    );
    send(&mut nodes, LssRequest::StoreConfiguration);
    send(&mut nodes, LssRequest::ActivateBitTiming { delay_ms: 20 });
    let [node] = &mut nodes;
    assert_eq!(
        node.take_bit_rate_switch(),
        Some(BitRateSwitch {
            index: 2,
            delay_ms: 20
        })
    );
    assert_eq!(node.take_bit_rate_switch(), None);
    assert_eq!(node.bit_rate_index(), 2);
    node.service_storage(&mut st);
    let again = Node::boot_lss(NodeConfig::new(id(2)), Some(id(2)), &mut st);
    assert_eq!(again.bit_rate_index(), 2, "500 kbit/s after power-up");
}

#[test]
fn the_serial_is_in_the_identity_object_and_the_lss_address() {
    let uid = [
        0x44, 0, 0x32, 0, 0x11, 0x51, 0x38, 0x31, 0x35, 0x36, 0x37, 0x20,
    ];
    let serial = serial_from_uid(uid);
    assert_eq!(
        serial,
        serial_from_uid(uid),
        "the same board, the same serial"
    );
    let mut other = uid;
    other[2] ^= 1;
    assert_ne!(serial, serial_from_uid(other));
    let mut node = Node::new(NodeConfig::new(id(1))).with_serial(serial);
    tick(&mut node, 0);
    sent(&mut node);
    let r = SdoRequest::InitiateUpload {
        index: 0x1018,
        subindex: 4,
    };
    let f: MemFrame = Message::SdoRequest(id(1), SdoFrame::from(r))
        .encode()
        .unwrap()
        .frame;
    node.on_frame(f.id(), false, f.data(), 10);
    let value = sent(&mut node).into_iter().find_map(|m| match m {
        Message::SdoResponse(_, f) => match SdoResponse::from_bytes(&f.0) {
            Ok(SdoResponse::InitiateUpload {
                data: Initiate::Expedited(e),
                ..
            }) => Some(u32::from_le_bytes(e.as_bytes().try_into().unwrap())),
            _ => None,
        },
        _ => None,
    });
    assert_eq!(value, Some(serial));
    assert_eq!(
        node.lss().address(),
        LssAddress::new(0, 1, u32::from(pamrig_protocol::PROTOCOL_VERSION), serial)
    );
}

#[test]
fn pages_written_before_lss_still_load() {
    // A page as a firmware without LSS wrote it: its records, the 4 bytes
    // before the CRC erased.
    let mut st = RamStorage::new();
    let mut node = Node::boot_from(NodeConfig::new(id(2)), &mut st);
    tick(&mut node, 0);
    sdo_write(&mut node, 0x1017, 0, &250u16.to_le_bytes());
    sdo_write(&mut node, 0x1010, 1, b"save");
    node.service_storage(&mut st);
    let page = st.page(Page::A);
    assert!(check_page(page).is_ok());
    assert_eq!(page[PAGE_LEN - 8..PAGE_LEN - 4], [0xFF; 4]);
    // Every record ends before the LSS block, with none left out.
    assert!(11 + usize::from(page[10]) * 7 <= PAGE_LEN - 8);
    let loaded = load(&mut st, NodeConfig::new(id(2)));
    assert_eq!(loaded.fault, None);
    assert_eq!(loaded.lss, None);
    assert_eq!(loaded.config.heartbeat_period_us, 250_000);
    // And such a page's node keeps its configured id.
    let booted = Node::boot_lss(NodeConfig::new(id(2)), Some(id(2)), &mut st);
    assert_eq!(booted.node_id(), Some(id(2)));
    // A stored id outside 1..=16 is refused as a layout error.
    let mut bad = *st.page(Page::A);
    bad[PAGE_LEN - 8] = b'L';
    bad[PAGE_LEN - 7] = 40;
    bad[PAGE_LEN - 6] = 0;
    let crc = crc32(&bad[..PAGE_LEN - 4]);
    bad[PAGE_LEN - 4..].copy_from_slice(&crc.to_le_bytes());
    let mut st2 = RamStorage::new();
    st2.write_page(Page::A, &bad).unwrap();
    assert!(load(&mut st2, NodeConfig::new(id(2))).fault.is_some());
}
