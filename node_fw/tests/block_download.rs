//! CiA 301 block download into the program data of 0x1F50, as a client on
//! the bus drives it: images of any length arrive byte-exact in the node's
//! program store, lost and repeated segments are handled the CiA 301 way
//! (the acknowledgement names the last segment taken in order, the client
//! repeats from there), and every refusal has its abort code. Also the
//! program control commands of 0x1F51 and the flash status of 0x1F57.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig_node_fw::config::NodeConfig;
use pamrig_node_fw::node::Node;
use pamrig_node_fw::program::{ProgramCommand, ProgramSink, RamProgramStore};
use pamrig_node_fw::sdo_server::{BLOCK_SIZE, SDO_TIMEOUT_US};
use pamrig_protocol::embedded_can::Frame;
use pamrig_protocol::sdo::{BlockSegment, Crc16, Expedited, Initiate};
use pamrig_protocol::{
    AbortCode, MemFrame, Message, NmtCommand, NmtCommandSpecifier, NmtTarget, NodeId, SdoFrame,
    SdoRequest, SdoResponse,
};
use proptest::prelude::*;

type Store = RamProgramStore<16_384>;

fn me() -> NodeId {
    NodeId::new(1).unwrap()
}

fn booted() -> Node {
    let mut node = Node::new(NodeConfig::new(me()));
    node.tick(0, Ok(2e5), Ok(0.06));
    while node.pop_transmit().is_some() {}
    node
}

fn nmt(node: &mut Node, command: NmtCommandSpecifier) {
    let m = Message::Nmt(NmtCommand {
        command,
        target: NmtTarget::All,
    });
    let f: MemFrame = m.encode().unwrap().frame;
    node.on_frame(f.id(), false, f.data(), 0);
}

/// Sends 8 bytes on the node's SDO request identifier; returns its
/// responses (at most one).
fn send(node: &mut Node, store: &mut Store, bytes: [u8; 8], now_us: u64) -> Option<SdoResponse> {
    let m = Message::SdoRequest(me(), SdoFrame(bytes));
    let f: MemFrame = m.encode().unwrap().frame;
    node.on_frame_with_program(f.id(), false, f.data(), now_us, store);
    let mut out = None;
    while let Some(m) = node.pop_transmit() {
        if let Message::SdoResponse(_, f) = m {
            assert!(out.is_none(), "one response per frame");
            out = Some(SdoResponse::from_bytes(&f.0).unwrap());
        }
    }
    out
}

fn abort_of(r: Option<SdoResponse>) -> Option<AbortCode> {
    match r {
        Some(SdoResponse::Abort { code, .. }) => Some(code),
        _ => None,
    }
}

fn initiate(crc: bool, size: Option<u32>) -> [u8; 8] {
    SdoRequest::InitiateBlockDownload {
        index: 0x1F50,
        subindex: 1,
        crc,
        size,
    }
    .to_bytes()
}

/// A CiA 301 block download client. `lose(n, ends)` says whether the
/// n-th segment frame sent (counting repeats) is lost on the bus; `ends`:
/// it ends a sub-block (whose loss leaves both sides waiting until the
/// timeout, so the callers lose none of those); `crc` is the
/// CRC the end frame carries, the true one if `None`. Returns the node's
/// final answer.
fn block_download(
    node: &mut Node,
    store: &mut Store,
    data: &[u8],
    mut lose: impl FnMut(usize, bool) -> bool,
    crc: Option<u16>,
) -> Result<(), AbortCode> {
    let r = send(node, store, initiate(true, Some(data.len() as u32)), 10);
    let mut blksize = match r {
        Some(SdoResponse::InitiateBlockDownload { blksize, crc, .. }) => {
            assert!(crc, "the node checks the CRC");
            blksize
        }
        other => return Err(abort_of(other).expect("an answer")),
    };
    let chunks: Vec<&[u8]> = if data.is_empty() {
        vec![&[]]
    } else {
        data.chunks(7).collect()
    };
    let mut next = 0; // first chunk of the sub-block
    let mut sent = 0;
    loop {
        let mut answer = None;
        let mut seq = 0u8;
        while answer.is_none() {
            let i = next + usize::from(seq);
            seq += 1;
            let last = i + 1 == chunks.len();
            let seg = BlockSegment::new(seq, last, chunks[i]).unwrap();
            sent += 1;
            if lose(sent, seq == blksize || last) {
                assert!(seq < blksize && !last, "a sub-block's end is never lost");
                continue;
            }
            answer = send(node, store, seg.to_bytes(), 20);
            if answer.is_none() {
                assert!(seq < blksize && !last, "the sub-block's end is answered");
            }
        }
        match answer {
            Some(SdoResponse::BlockAck { ackseq, blksize: b }) => {
                next += usize::from(ackseq);
                blksize = b;
                if next == chunks.len() {
                    break;
                }
            }
            other => return Err(abort_of(other).expect("an ack or an abort")),
        }
    }
    let unused = 7 - chunks.last().unwrap().len() as u8;
    let crc = crc.unwrap_or(Crc16::of(data));
    let end = SdoRequest::EndBlockDownload { unused, crc }.to_bytes();
    match send(node, store, end, 30) {
        Some(SdoResponse::EndBlockDownload) => Ok(()),
        other => Err(abort_of(other).expect("an end answer or an abort")),
    }
}

fn pattern(len: usize) -> Vec<u8> {
    (0..len).map(|i| (i * 31 + i / 251) as u8).collect()
}

fn read_u32(node: &mut Node, store: &mut Store, index: u16) -> u32 {
    let r = SdoRequest::InitiateUpload { index, subindex: 1 }.to_bytes();
    match send(node, store, r, 40) {
        Some(SdoResponse::InitiateUpload {
            data: Initiate::Expedited(e),
            ..
        }) => {
            let mut w = [0u8; 4];
            w[..e.as_bytes().len()].copy_from_slice(e.as_bytes());
            u32::from_le_bytes(w)
        }
        other => panic!("{other:?}"),
    }
}

fn write_control(node: &mut Node, store: &mut Store, v: u8) -> Option<AbortCode> {
    let r = SdoRequest::InitiateDownload {
        index: 0x1F51,
        subindex: 1,
        data: Initiate::Expedited(Expedited::new(&[v]).unwrap()),
    };
    abort_of(send(node, store, r.to_bytes(), 50))
}

#[test]
fn images_of_many_lengths_arrive_byte_exact_with_their_crc() {
    // Empty, one byte, exactly one segment, one sub-block, one byte over,
    // several sub-blocks.
    for len in [0usize, 1, 7, 8, 127 * 7, 127 * 7 + 1, 10_000] {
        let mut node = booted();
        let mut store = Store::new();
        let data = pattern(len);
        block_download(&mut node, &mut store, &data, |_, _| false, None).unwrap();
        assert_eq!(store.image(), Some(&data[..]), "{len} bytes");
        assert_eq!(
            read_u32(&mut node, &mut store, 0x1F57),
            0,
            "flash status ok"
        );
        assert_eq!(
            read_u32(&mut node, &mut store, 0x1F56),
            u32::from(Crc16::of(&data))
        );
        assert!(!node.sdo_busy());
    }
}

#[test]
fn the_server_asks_for_127_segment_sub_blocks_and_acknowledges_each() {
    let mut node = booted();
    let mut store = Store::new();
    let r = send(&mut node, &mut store, initiate(true, Some(2000)), 0);
    assert_eq!(
        r,
        Some(SdoResponse::InitiateBlockDownload {
            index: 0x1F50,
            subindex: 1,
            crc: true,
            blksize: 127
        })
    );
    for seq in 1..=BLOCK_SIZE {
        let seg = BlockSegment::new(seq, false, &[seq; 7]).unwrap();
        let r = send(&mut node, &mut store, seg.to_bytes(), 1);
        if seq < BLOCK_SIZE {
            assert_eq!(r, None, "segment {seq} is not answered");
        } else {
            assert_eq!(
                r,
                Some(SdoResponse::BlockAck {
                    ackseq: 127,
                    blksize: 127
                })
            );
        }
    }
    // Streamed: the sub-block is in the store already.
    assert_eq!(store.written().len(), 127 * 7);
}

#[test]
fn a_lost_segment_is_acknowledged_short_and_repeated_by_the_client() {
    let mut node = booted();
    let mut store = Store::new();
    let data = pattern(3000);
    // The 5th frame of the first sub-block and the 200th overall are lost.
    block_download(
        &mut node,
        &mut store,
        &data,
        |n, _| n == 5 || n == 200,
        None,
    )
    .unwrap();
    assert_eq!(store.image(), Some(&data[..]));

    // By hand: segment 3 lost, 4.. and the sub-block's end arrive; the ack
    // says 2 and the store holds exactly two segments.
    let mut node = booted();
    let mut store = Store::new();
    send(&mut node, &mut store, initiate(true, None), 0);
    for seq in [1u8, 2, 4, 5] {
        let seg = BlockSegment::new(seq, false, &[seq; 7]).unwrap();
        assert_eq!(send(&mut node, &mut store, seg.to_bytes(), 1), None);
    }
    let seg = BlockSegment::new(6, true, &[6; 3]).unwrap();
    assert_eq!(
        send(&mut node, &mut store, seg.to_bytes(), 1),
        Some(SdoResponse::BlockAck {
            ackseq: 2,
            blksize: 127
        })
    );
    assert_eq!(store.written(), &[[1u8; 7], [2; 7]].concat()[..]);
    // The client repeats from segment 3 as a new sub-block numbered from 1;
    // a duplicate of what was taken (its number again) is dropped.
    for (seq, v) in [(1u8, 3u8), (1, 3), (2, 4), (3, 5)] {
        let seg = BlockSegment::new(seq, false, &[v; 7]).unwrap();
        assert_eq!(send(&mut node, &mut store, seg.to_bytes(), 2), None);
    }
    let seg = BlockSegment::new(4, true, &[6; 7]).unwrap();
    assert_eq!(
        send(&mut node, &mut store, seg.to_bytes(), 2),
        Some(SdoResponse::BlockAck {
            ackseq: 4,
            blksize: 127
        })
    );
    let data: Vec<u8> = [[1u8; 7], [2; 7], [3; 7], [4; 7], [5; 7], [6; 7]].concat();
    let expect = &data[..5 * 7 + 3];
    let end = SdoRequest::EndBlockDownload {
        unused: 4,
        crc: Crc16::of(expect),
    };
    assert_eq!(
        send(&mut node, &mut store, end.to_bytes(), 3),
        Some(SdoResponse::EndBlockDownload)
    );
    assert_eq!(store.image(), Some(expect));
}

#[test]
fn a_crc_mismatch_is_refused_and_the_image_discarded() {
    let mut node = booted();
    let mut store = Store::new();
    let data = pattern(1000);
    let wrong = Crc16::of(&data) ^ 0x0001;
    let r = block_download(&mut node, &mut store, &data, |_, _| false, Some(wrong));
    assert_eq!(r, Err(AbortCode::CRC));
    assert_eq!(store.image(), None);
    assert_eq!(read_u32(&mut node, &mut store, 0x1F57), 3 << 1, "CRC error");
    assert_eq!(read_u32(&mut node, &mut store, 0x1F56), 0);
    // Without the client's CRC the server takes the data as it is.
    let mut node = booted();
    send(&mut node, &mut store, initiate(false, Some(3)), 0);
    let seg = BlockSegment::new(1, true, &[7, 8, 9]).unwrap();
    send(&mut node, &mut store, seg.to_bytes(), 1);
    let end = SdoRequest::EndBlockDownload { unused: 4, crc: 0 };
    assert_eq!(
        send(&mut node, &mut store, end.to_bytes(), 2),
        Some(SdoResponse::EndBlockDownload)
    );
    assert_eq!(store.image(), Some(&[7u8, 8, 9][..]));
}

#[test]
fn a_download_while_operational_is_refused_and_one_under_way_aborts_when_started() {
    let mut node = booted();
    let mut store = Store::new();
    nmt(&mut node, NmtCommandSpecifier::Start);
    let r = send(&mut node, &mut store, initiate(true, Some(100)), 0);
    assert_eq!(abort_of(r), Some(AbortCode::DEVICE_STATE));
    assert_eq!(
        write_control(&mut node, &mut store, 3),
        Some(AbortCode::DEVICE_STATE)
    );
    assert!(!node.sdo_busy());

    let mut node = booted();
    send(&mut node, &mut store, initiate(true, Some(100)), 0);
    let seg = BlockSegment::new(1, false, &[1; 7]).unwrap();
    assert_eq!(send(&mut node, &mut store, seg.to_bytes(), 1), None);
    nmt(&mut node, NmtCommandSpecifier::Start);
    let seg = BlockSegment::new(2, false, &[2; 7]).unwrap();
    let r = send(&mut node, &mut store, seg.to_bytes(), 2);
    assert_eq!(abort_of(r), Some(AbortCode::DEVICE_STATE));
    assert!(!node.sdo_busy());
    assert_eq!(store.image(), None);
}

#[test]
fn a_node_without_a_program_store_refuses_with_out_of_memory() {
    let mut node = booted();
    let m = Message::SdoRequest(me(), SdoFrame(initiate(true, Some(64))));
    let f: MemFrame = m.encode().unwrap().frame;
    node.on_frame(f.id(), false, f.data(), 0);
    let Some(Message::SdoResponse(_, f)) = node.pop_transmit() else {
        panic!("an answer")
    };
    let r = SdoResponse::from_bytes(&f.0).ok();
    assert_eq!(abort_of(r), Some(AbortCode::OUT_OF_MEMORY));
    assert_eq!(
        AbortCode::OUT_OF_MEMORY.to_string(),
        "0x05040005 (out of memory)"
    );
    assert_eq!(node.flash_status(), 7 << 1, "flash secured");
}

#[test]
fn refusals_of_bad_block_traffic_have_their_abort_codes() {
    let mut store = Store::new();
    // An image larger than the store.
    let mut node = booted();
    let r = send(&mut node, &mut store, initiate(true, Some(20_000)), 0);
    assert_eq!(abort_of(r), Some(AbortCode::OUT_OF_MEMORY));
    // Without a size, the store runs out at the segment that overflows.
    let mut node = booted();
    let mut sized = Store::new();
    let big = pattern(16_384 + 10);
    let r = send(&mut node, &mut sized, initiate(true, None), 0);
    assert!(matches!(r, Some(SdoResponse::InitiateBlockDownload { .. })));
    let mut code = None;
    for (i, chunk) in big.chunks(7).enumerate() {
        let seq = (i % 127) as u8 + 1;
        let seg = BlockSegment::new(seq, false, chunk).unwrap();
        if let Some(c) = abort_of(send(&mut node, &mut sized, seg.to_bytes(), 1)) {
            code = Some((c, i));
            break;
        }
    }
    assert_eq!(code, Some((AbortCode::OUT_OF_MEMORY, 16_384 / 7)));
    let r2 = send(&mut node, &mut store, initiate(true, None), 0);
    assert!(matches!(
        r2,
        Some(SdoResponse::InitiateBlockDownload { .. })
    ));
    // Sequence number 0 inside a sub-block.
    let mut seg = BlockSegment::new(1, false, &[0; 7]).unwrap().to_bytes();
    seg[0] = 0x00;
    assert_eq!(
        abort_of(send(&mut node, &mut store, seg, 1)),
        Some(AbortCode::INVALID_SEQUENCE)
    );
    // More data than announced.
    let mut node = booted();
    send(&mut node, &mut store, initiate(true, Some(10)), 0);
    send(
        &mut node,
        &mut store,
        BlockSegment::new(1, false, &[1; 7]).unwrap().to_bytes(),
        1,
    );
    let r = send(
        &mut node,
        &mut store,
        BlockSegment::new(2, false, &[2; 7]).unwrap().to_bytes(),
        1,
    );
    assert_eq!(abort_of(r), Some(AbortCode::LENGTH_TOO_HIGH));
    // Less data than announced.
    let mut node = booted();
    let r = {
        send(&mut node, &mut store, initiate(true, Some(10)), 0);
        send(
            &mut node,
            &mut store,
            BlockSegment::new(1, true, &[1; 7]).unwrap().to_bytes(),
            1,
        );
        let end = SdoRequest::EndBlockDownload {
            unused: 0,
            crc: Crc16::of(&[1; 7]),
        };
        send(&mut node, &mut store, end.to_bytes(), 2)
    };
    assert_eq!(abort_of(r), Some(AbortCode::LENGTH_TOO_LOW));
    // An end frame before the last segment.
    let mut node = booted();
    send(&mut node, &mut store, initiate(true, None), 0);
    send(
        &mut node,
        &mut store,
        BlockSegment::new(1, false, &[1; 7]).unwrap().to_bytes(),
        1,
    );
    send(
        &mut node,
        &mut store,
        BlockSegment::new(2, true, &[1; 7]).unwrap().to_bytes(),
        1,
    );
    let r = send(
        &mut node,
        &mut store,
        SdoRequest::EndBlockDownload { unused: 0, crc: 0 }.to_bytes(),
        2,
    );
    assert_ne!(abort_of(r), None);
    // Block download into an entry that is not a DOMAIN; expedited or
    // segmented download into the program data.
    let mut node = booted();
    let r = SdoRequest::InitiateBlockDownload {
        index: 0x2000,
        subindex: 1,
        crc: true,
        size: Some(4),
    };
    assert_eq!(
        abort_of(send(&mut node, &mut store, r.to_bytes(), 0)),
        Some(AbortCode::UNSUPPORTED_ACCESS)
    );
    let r = SdoRequest::InitiateDownload {
        index: 0x1F50,
        subindex: 1,
        data: Initiate::Segmented(Some(100)),
    };
    assert_eq!(
        abort_of(send(&mut node, &mut store, r.to_bytes(), 0)),
        Some(AbortCode::UNSUPPORTED_ACCESS)
    );
    // Block upload stays refused.
    assert_eq!(
        abort_of(send(
            &mut node,
            &mut store,
            [0xA0, 0x50, 0x1F, 1, 127, 0, 0, 0],
            0
        )),
        Some(AbortCode::COMMAND_INVALID)
    );
}

#[test]
fn a_client_abort_ends_the_transfer_silently_and_a_hanging_one_times_out() {
    let mut node = booted();
    let mut store = Store::new();
    send(&mut node, &mut store, initiate(true, Some(100)), 0);
    send(
        &mut node,
        &mut store,
        BlockSegment::new(1, false, &[1; 7]).unwrap().to_bytes(),
        1,
    );
    let abort = SdoRequest::Abort {
        index: 0x1F50,
        subindex: 1,
        code: AbortCode::GENERAL,
    };
    assert_eq!(send(&mut node, &mut store, abort.to_bytes(), 2), None);
    assert!(!node.sdo_busy());
    assert_eq!(node.flash_status(), 1 << 1, "no valid program");

    send(&mut node, &mut store, initiate(true, Some(100)), 10);
    send(
        &mut node,
        &mut store,
        BlockSegment::new(1, false, &[1; 7]).unwrap().to_bytes(),
        11,
    );
    assert!(node.sdo_busy());
    assert_eq!(node.flash_status(), 1 | 1 << 1, "in progress");
    node.tick(11 + SDO_TIMEOUT_US, Ok(2e5), Ok(0.06));
    let mut codes = Vec::new();
    while let Some(m) = node.pop_transmit() {
        if let Message::SdoResponse(_, f) = m {
            codes.push(abort_of(SdoResponse::from_bytes(&f.0).ok()));
        }
    }
    assert_eq!(codes, vec![Some(AbortCode::TIMEOUT)]);
    assert_eq!(node.flash_status(), 1 << 1);
}

#[test]
fn program_control_goes_to_the_store_in_pre_operational_only() {
    let mut node = booted();
    let mut store = Store::new();
    assert_eq!(read_u32(&mut node, &mut store, 0x1F51), 1, "running");
    // Start needs a complete image.
    assert_eq!(
        write_control(&mut node, &mut store, 1),
        Some(AbortCode::DEVICE_STATE)
    );
    block_download(&mut node, &mut store, &pattern(50), |_, _| false, None).unwrap();
    assert_eq!(write_control(&mut node, &mut store, 0), None);
    assert_eq!(store.last_command(), Some(ProgramCommand::Stop));
    assert_eq!(read_u32(&mut node, &mut store, 0x1F51), 0);
    assert_eq!(write_control(&mut node, &mut store, 1), None);
    assert_eq!(store.last_command(), Some(ProgramCommand::Start));
    assert_eq!(write_control(&mut node, &mut store, 2), None);
    assert_eq!(
        write_control(&mut node, &mut store, 4),
        Some(AbortCode::VALUE_TOO_HIGH)
    );
    assert_eq!(write_control(&mut node, &mut store, 3), None);
    assert_eq!(store.image(), None);
    assert_eq!(
        read_u32(&mut node, &mut store, 0x1F57),
        1 << 1,
        "no valid program"
    );
    assert_eq!(read_u32(&mut node, &mut store, 0x1F56), 0);
    // Reads of the program data give nothing.
    let r = SdoRequest::InitiateUpload {
        index: 0x1F50,
        subindex: 1,
    };
    assert_eq!(
        send(&mut node, &mut store, r.to_bytes(), 60),
        Some(SdoResponse::InitiateUpload {
            index: 0x1F50,
            subindex: 1,
            data: Initiate::Segmented(Some(0))
        })
    );
    // A store that is only a trait object still works.
    let s: &mut dyn ProgramSink = &mut store;
    assert_eq!(s.software_id(), 0);
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 64,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0xB10C),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn any_image_with_any_losses_inside_sub_blocks_arrives_byte_exact(
        len in 0usize..3000,
        losses in proptest::collection::btree_set(1usize..600, 0..12),
    ) {
        let mut node = booted();
        let mut store = Store::new();
        let data = pattern(len);
        let lose = |n: usize, ends: bool| !ends && losses.contains(&n);
        let r = block_download(&mut node, &mut store, &data, lose, None);
        prop_assert_eq!(r, Ok(()));
        prop_assert_eq!(store.image(), Some(&data[..]));
    }
}
