//! The node's SDO server as a CANopen client sees it: expedited and
//! segmented uploads and downloads of the object dictionary, every abort,
//! one transfer at a time, the timeout, and writes the NMT state forbids.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig_node_fw::config::NodeConfig;
use pamrig_node_fw::node::Node;
use pamrig_node_fw::sdo_server::SDO_TIMEOUT_US;
use pamrig_protocol::embedded_can::Frame;
use pamrig_protocol::od::{self, DICTIONARY, DefaultValue, MAX_VALUE_LEN};
use pamrig_protocol::sdo::{Expedited, Initiate, Segment};
use pamrig_protocol::{
    AbortCode, MemFrame, Message, NmtCommand, NmtCommandSpecifier, NmtState, NmtTarget, NodeId,
    SdoFrame, SdoRequest, SdoResponse,
};
use proptest::prelude::*;

fn me() -> NodeId {
    NodeId::new(2).unwrap()
}

fn deliver(node: &mut Node, m: Message, now_us: u64) {
    let f: MemFrame = m.encode().unwrap().frame;
    node.on_frame(f.id(), false, f.data(), now_us);
}

fn nmt(node: &mut Node, command: NmtCommandSpecifier) {
    let target = NmtTarget::All;
    deliver(node, Message::Nmt(NmtCommand { command, target }), 0);
}

/// A booted node in pre-operational, its queue empty.
fn booted() -> Node {
    let mut node = Node::new(NodeConfig::new(me()));
    node.tick(0, Ok(2e5), Ok(0.06));
    while node.pop_transmit().is_some() {}
    node
}

/// Sends a request; returns the node's one response, or `None`.
fn exchange(node: &mut Node, r: SdoRequest, now_us: u64) -> Option<SdoResponse> {
    deliver(node, Message::SdoRequest(me(), SdoFrame::from(r)), now_us);
    let mut out = None;
    while let Some(m) = node.pop_transmit() {
        if let Message::SdoResponse(n, f) = m {
            assert_eq!(n, me());
            assert!(out.is_none(), "one response per request");
            out = Some(SdoResponse::from_bytes(&f.0).unwrap());
        }
    }
    out
}

fn abort_code(r: Option<SdoResponse>) -> Option<AbortCode> {
    match r {
        Some(SdoResponse::Abort { code, .. }) => Some(code),
        _ => None,
    }
}

/// Uploads an entry, expedited or segmented, as a client does.
fn upload(node: &mut Node, index: u16, subindex: u8) -> Result<Vec<u8>, AbortCode> {
    match exchange(node, SdoRequest::InitiateUpload { index, subindex }, 10) {
        Some(SdoResponse::InitiateUpload {
            data: Initiate::Expedited(e),
            ..
        }) => Ok(e.as_bytes().to_vec()),
        Some(SdoResponse::InitiateUpload {
            data: Initiate::Segmented(size),
            ..
        }) => {
            let mut out = Vec::new();
            let mut toggle = false;
            loop {
                match exchange(node, SdoRequest::UploadSegment { toggle }, 20) {
                    Some(SdoResponse::UploadSegment(s)) => {
                        assert_eq!(s.toggle, toggle);
                        out.extend_from_slice(s.as_bytes());
                        if s.last {
                            break;
                        }
                    }
                    other => return Err(abort_code(other).unwrap()),
                }
                toggle = !toggle;
            }
            assert_eq!(size, Some(out.len() as u32));
            Ok(out)
        }
        other => Err(abort_code(other).expect("an upload answer or an abort")),
    }
}

fn download_expedited(node: &mut Node, index: u16, subindex: u8, v: &[u8]) -> Option<AbortCode> {
    let data = Initiate::Expedited(Expedited::new(v).unwrap());
    let r = SdoRequest::InitiateDownload {
        index,
        subindex,
        data,
    };
    match exchange(node, r, 10) {
        Some(SdoResponse::InitiateDownload { .. }) => None,
        other => Some(abort_code(other).unwrap()),
    }
}

/// A segmented download; `None` when the server took it all.
fn download_segmented(
    node: &mut Node,
    index: u16,
    subindex: u8,
    v: &[u8],
    size: bool,
) -> Option<AbortCode> {
    let data = Initiate::Segmented(size.then_some(v.len() as u32));
    let r = SdoRequest::InitiateDownload {
        index,
        subindex,
        data,
    };
    match exchange(node, r, 10) {
        Some(SdoResponse::InitiateDownload { .. }) => {}
        other => return Some(abort_code(other).unwrap()),
    }
    let mut chunks: Vec<&[u8]> = v.chunks(7).collect();
    if chunks.is_empty() {
        chunks.push(&[]);
    }
    let mut toggle = false;
    for (i, chunk) in chunks.iter().enumerate() {
        let last = i + 1 == chunks.len();
        let seg = Segment::new(chunk, toggle, last).unwrap();
        match exchange(node, SdoRequest::DownloadSegment(seg), 20) {
            Some(SdoResponse::DownloadSegment { toggle: t }) => assert_eq!(t, toggle),
            other => return Some(abort_code(other).unwrap()),
        }
        toggle = !toggle;
    }
    None
}

#[test]
fn every_entry_uploads_its_default_from_a_default_node() {
    let mut node = booted();
    for e in &DICTIONARY {
        let bytes = upload(&mut node, e.index, e.subindex).unwrap();
        match e.default {
            DefaultValue::Text(t) => assert_eq!(bytes, t.as_bytes(), "{}", e.name),
            DefaultValue::Number(d) if !e.name.starts_with("live") && e.index != 0x1001 => {
                let v = e.number_of(&bytes).unwrap().as_f64();
                let tol = d.abs() * 1e-6;
                assert!((v - d).abs() <= tol, "{}: {v} against {d}", e.name);
            }
            DefaultValue::Number(_) => assert_eq!(Some(bytes.len()), e.data_type.size()),
        }
    }
}

#[test]
fn the_device_name_comes_in_segments() {
    let mut node = booted();
    let name = upload(&mut node, 0x1008, 0).unwrap();
    assert_eq!(name, od::DEVICE_NAME.as_bytes());
    assert!(name.len() > 7 * 3, "several segments");
}

#[test]
fn k3_written_expedited_and_segmented_reads_back() {
    let mut node = booted();
    assert_eq!(
        download_expedited(&mut node, 0x2000, 1, &6.5f32.to_le_bytes()),
        None
    );
    assert_eq!(node.config().gains.k3_per_s, 6.5);
    assert_eq!(
        download_segmented(&mut node, 0x2000, 1, &7.0f32.to_le_bytes(), true),
        None
    );
    assert_eq!(
        upload(&mut node, 0x2000, 1).unwrap(),
        7.0f32.to_le_bytes().to_vec()
    );
}

#[test]
fn every_abort_path_answers_with_its_code() {
    let mut node = booted();
    let up = |node: &mut Node, i, s| upload(node, i, s).err();
    assert_eq!(up(&mut node, 0x3000, 0), Some(AbortCode::NO_OBJECT));
    assert_eq!(up(&mut node, 0x2000, 9), Some(AbortCode::NO_SUBINDEX));
    let k3 = |v: f32| v.to_le_bytes();
    assert_eq!(
        download_expedited(&mut node, 0x2000, 1, &[1, 2]),
        Some(AbortCode::LENGTH_TOO_LOW)
    );
    assert_eq!(
        download_segmented(&mut node, 0x2000, 1, &[0; 5], true),
        Some(AbortCode::LENGTH_TOO_HIGH)
    );
    assert_eq!(
        download_segmented(&mut node, 0x2000, 1, &[0; 9], false),
        Some(AbortCode::LENGTH_TOO_HIGH)
    );
    assert_eq!(
        download_expedited(&mut node, 0x2000, 1, &k3(500.0)),
        Some(AbortCode::VALUE_TOO_HIGH)
    );
    assert_eq!(
        download_expedited(&mut node, 0x2000, 1, &k3(0.0)),
        Some(AbortCode::VALUE_TOO_LOW)
    );
    assert_eq!(
        download_expedited(&mut node, 0x2000, 1, &k3(f32::NAN)),
        Some(AbortCode::INVALID_VALUE)
    );
    assert_eq!(
        download_expedited(&mut node, 0x2100, 1, &k3(1.0)),
        Some(AbortCode::READ_ONLY)
    );
    assert_eq!(
        download_expedited(&mut node, 0x1008, 0, b"x"),
        Some(AbortCode::READ_ONLY)
    );
    assert_eq!(
        download_expedited(&mut node, 0x1010, 1, b"nope"),
        Some(AbortCode::CANNOT_STORE)
    );
    assert_eq!(
        download_expedited(&mut node, 0x1003, 0, &[3]),
        Some(AbortCode::INVALID_VALUE)
    );
    // Block download into an entry that is not a DOMAIN; block upload and
    // the reserved specifier.
    for (byte0, code) in [
        (0xC0, AbortCode::UNSUPPORTED_ACCESS),
        (0xA0, AbortCode::COMMAND_INVALID),
        (0xE0, AbortCode::COMMAND_INVALID),
    ] {
        deliver(
            &mut node,
            Message::SdoRequest(me(), SdoFrame([byte0, 0, 0x20, 1, 0, 0, 0, 0])),
            30,
        );
        let r = node.pop_transmit();
        let Some(Message::SdoResponse(_, f)) = r else {
            panic!("{r:?}")
        };
        assert_eq!(abort_code(SdoResponse::from_bytes(&f.0).ok()), Some(code));
    }
    // A segment with no transfer under way.
    assert_eq!(
        abort_code(exchange(
            &mut node,
            SdoRequest::UploadSegment { toggle: false },
            40
        )),
        Some(AbortCode::COMMAND_INVALID)
    );
}

#[test]
fn control_critical_entries_are_written_only_in_pre_operational() {
    let mut node = booted();
    assert_eq!(download_expedited(&mut node, 0x2003, 1, &[20]), None);
    assert_eq!(node.config().watchdog.max_missed_cycles, 20);
    nmt(&mut node, NmtCommandSpecifier::Start);
    assert_eq!(node.nmt_state(), NmtState::Operational);
    assert_eq!(
        download_expedited(&mut node, 0x2003, 1, &[30]),
        Some(AbortCode::DEVICE_STATE)
    );
    assert_eq!(node.config().watchdog.max_missed_cycles, 20);
    // The gains are not critical: they change during a run.
    assert_eq!(
        download_expedited(&mut node, 0x2000, 1, &8.0f32.to_le_bytes()),
        None
    );
    assert_eq!(node.config().gains.k3_per_s, 8.0);
    // Stopped: no SDO at all.
    nmt(&mut node, NmtCommandSpecifier::Stop);
    assert_eq!(
        exchange(
            &mut node,
            SdoRequest::InitiateUpload {
                index: 0x1000,
                subindex: 0
            },
            50
        ),
        None
    );
}

#[test]
fn a_toggle_error_aborts_uploads_and_downloads() {
    let mut node = booted();
    let r = exchange(
        &mut node,
        SdoRequest::InitiateUpload {
            index: 0x1008,
            subindex: 0,
        },
        0,
    );
    assert!(matches!(r, Some(SdoResponse::InitiateUpload { .. })));
    let r = exchange(&mut node, SdoRequest::UploadSegment { toggle: true }, 1);
    assert_eq!(abort_code(r), Some(AbortCode::TOGGLE));
    assert!(!node.sdo_busy());

    let data = Initiate::Segmented(Some(4));
    let r = SdoRequest::InitiateDownload {
        index: 0x2000,
        subindex: 1,
        data,
    };
    assert!(matches!(
        exchange(&mut node, r, 2),
        Some(SdoResponse::InitiateDownload { .. })
    ));
    let seg = Segment::new(&[0, 0], false, false).unwrap();
    assert!(matches!(
        exchange(&mut node, SdoRequest::DownloadSegment(seg), 3),
        Some(SdoResponse::DownloadSegment { toggle: false })
    ));
    let seg = Segment::new(&[0, 0x40], false, true).unwrap();
    let r = exchange(&mut node, SdoRequest::DownloadSegment(seg), 4);
    assert_eq!(abort_code(r), Some(AbortCode::TOGGLE));
    assert_eq!(
        node.config().gains.k3_per_s,
        5.0,
        "an aborted download writes nothing"
    );
}

#[test]
fn a_second_client_initiating_during_a_transfer_is_refused_and_the_first_goes_on() {
    let mut node = booted();
    let first = SdoRequest::InitiateUpload {
        index: 0x1008,
        subindex: 0,
    };
    assert!(matches!(
        exchange(&mut node, first, 0),
        Some(SdoResponse::InitiateUpload { .. })
    ));
    let second = SdoRequest::InitiateUpload {
        index: 0x2000,
        subindex: 1,
    };
    assert_eq!(
        abort_code(exchange(&mut node, second, 1)),
        Some(AbortCode::LOCAL_CONTROL)
    );
    let data = Initiate::Expedited(Expedited::new(&6.0f32.to_le_bytes()).unwrap());
    let write = SdoRequest::InitiateDownload {
        index: 0x2000,
        subindex: 1,
        data,
    };
    assert_eq!(
        abort_code(exchange(&mut node, write, 2)),
        Some(AbortCode::LOCAL_CONTROL)
    );
    assert_eq!(node.config().gains.k3_per_s, 5.0);
    let r = exchange(&mut node, SdoRequest::UploadSegment { toggle: false }, 3);
    let Some(SdoResponse::UploadSegment(s)) = r else {
        panic!("{r:?}")
    };
    assert_eq!(s.as_bytes(), &od::DEVICE_NAME.as_bytes()[..7]);
}

#[test]
fn a_transfer_left_hanging_times_out_with_an_abort_at_the_next_tick() {
    let mut node = booted();
    let first = SdoRequest::InitiateUpload {
        index: 0x1008,
        subindex: 0,
    };
    assert!(matches!(
        exchange(&mut node, first, 0),
        Some(SdoResponse::InitiateUpload { .. })
    ));
    node.tick(SDO_TIMEOUT_US - 1, Ok(2e5), Ok(0.06));
    assert!(node.sdo_busy());
    node.tick(SDO_TIMEOUT_US, Ok(2e5), Ok(0.06));
    let aborts: Vec<_> = std::iter::from_fn(|| node.pop_transmit())
        .filter_map(|m| match m {
            Message::SdoResponse(_, f) => SdoResponse::from_bytes(&f.0).ok(),
            _ => None,
        })
        .collect();
    assert_eq!(
        aborts,
        [SdoResponse::Abort {
            index: 0x1008,
            subindex: 0,
            code: AbortCode::TIMEOUT
        }]
    );
    assert!(!node.sdo_busy());
}

#[test]
fn a_save_survives_a_node_reset_and_restore_brings_back_the_defaults_at_the_next() {
    let mut node = booted();
    assert_eq!(
        download_expedited(&mut node, 0x2000, 1, &9.0f32.to_le_bytes()),
        None
    );
    assert_eq!(download_expedited(&mut node, 0x1010, 1, b"save"), None);
    nmt(&mut node, NmtCommandSpecifier::ResetNode);
    assert_eq!(node.config().gains.k3_per_s, 9.0);
    assert_eq!(download_expedited(&mut node, 0x1011, 1, b"load"), None);
    assert_eq!(
        node.config().gains.k3_per_s,
        9.0,
        "restore acts at the reset"
    );
    nmt(&mut node, NmtCommandSpecifier::ResetNode);
    assert_eq!(node.config().gains.k3_per_s, 5.0);
}

#[test]
fn the_error_history_lists_emergencies_newest_first_and_clears_on_zero() {
    let mut node = booted();
    // A pressure transducer out of range: one EMCY.
    node.tick(1_000, Ok(5e6), Ok(0.06));
    assert_eq!(upload(&mut node, 0x1003, 0).unwrap(), vec![1]);
    let code = upload(&mut node, 0x1003, 1).unwrap();
    assert_eq!(
        u32::from_le_bytes(code.try_into().unwrap()),
        u32::from(pamrig_protocol::ErrorCode::PRESSURE_SENSOR_RANGE.0)
    );
    assert_eq!(download_expedited(&mut node, 0x1003, 0, &[0]), None);
    assert_eq!(upload(&mut node, 0x1003, 0).unwrap(), vec![0]);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    /// Segmented downloads of every length up to the largest entry, with
    /// and without the size indicated: exactly the entry's size is taken.
    #[test]
    fn segmented_downloads_of_any_length_take_exactly_the_entry_size(
        len in 0usize..=MAX_VALUE_LEN,
        size in any::<bool>(),
        byte in any::<u8>(),
    ) {
        let mut node = booted();
        let mut v = vec![byte; len];
        if len == 4 {
            v = 6.0f32.to_le_bytes().to_vec();
        }
        let r = download_segmented(&mut node, 0x2000, 1, &v, size);
        match len.cmp(&4) {
            std::cmp::Ordering::Equal => prop_assert_eq!(r, None),
            std::cmp::Ordering::Greater => prop_assert_eq!(r, Some(AbortCode::LENGTH_TOO_HIGH)),
            std::cmp::Ordering::Less => prop_assert_eq!(r, Some(AbortCode::LENGTH_TOO_LOW)),
        }
        prop_assert!(!node.sdo_busy());
    }

    /// Any 8 bytes on the request identifier: one answer at most, never a panic.
    #[test]
    fn any_request_frame_gets_at_most_one_answer(frames in proptest::collection::vec(any::<[u8; 8]>(), 1..20)) {
        let mut node = booted();
        for (i, b) in frames.iter().enumerate() {
            deliver(&mut node, Message::SdoRequest(me(), SdoFrame(*b)), i as u64);
            let n = std::iter::from_fn(|| node.pop_transmit())
                .filter(|m| matches!(m, Message::SdoResponse(..)))
                .count();
            prop_assert!(n <= 1);
        }
    }
}

#[test]
fn a_frame_on_the_nodes_own_sdo_response_identifier_is_another_transmitters() {
    let mut node = booted();
    let own = Message::SdoResponse(me(), SdoFrame([0x60, 0, 0x20, 1, 0, 0, 0, 0]));
    deliver(&mut node, own, 10);
    assert_eq!(node.foreign_frames(), 1);
    // Another node's requests are none of this one's business.
    let other = NodeId::new(3).unwrap();
    let r = SdoRequest::InitiateUpload {
        index: 0x1000,
        subindex: 0,
    };
    deliver(&mut node, Message::SdoRequest(other, SdoFrame::from(r)), 20);
    assert!(
        std::iter::from_fn(|| node.pop_transmit()).all(|m| !matches!(m, Message::SdoResponse(..)))
    );
}

#[test]
fn a_length_other_than_the_announced_size_aborts_at_the_last_segment() {
    let mut node = booted();
    let data = Initiate::Segmented(Some(4));
    let r = SdoRequest::InitiateDownload {
        index: 0x2000,
        subindex: 1,
        data,
    };
    assert!(matches!(
        exchange(&mut node, r, 0),
        Some(SdoResponse::InitiateDownload { .. })
    ));
    let seg = Segment::new(&[0, 0, 0xC0], false, true).unwrap();
    let r = exchange(&mut node, SdoRequest::DownloadSegment(seg), 1);
    assert_eq!(abort_code(r), Some(AbortCode::LENGTH_MISMATCH));
    assert_eq!(node.config().gains.k3_per_s, 5.0);
}
