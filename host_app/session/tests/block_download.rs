//! Block download of a program image into 0x1F50 of a node on the
//! built-in rig: the host's client against the node's server, through the
//! simulated bus at 1 Mbit/s (the realistic plant's wire timing).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use pamrig_protocol::busload::classic_worst_case_bits;
use pamrig_protocol::embedded_can::{Id, StandardId};

use pamrig_protocol::sdo::{BlockSegment, Crc16};
use pamrig_protocol::{AbortCode, NodeId, SdoFrame, SdoRequest, SdoResponse};
use pamrig_session::sdo_client::{block_download, upload};
use pamrig_session::{BuiltinRig, Direction, RigLink, Session, SimHandle, Supervision};
use pamrig_sim::PlantFile;

fn booted() -> (Session, SimHandle) {
    let plant = PlantFile::realistic_plant().unwrap();
    let rig = RigLink::from(BuiltinRig::new(&plant, 0.002));
    let sim = rig.sim.clone().unwrap();
    let mut s = Session::new(rig.link, Supervision::default());
    s.boot(1.0).unwrap();
    (s, sim)
}

fn image(len: usize) -> Vec<u8> {
    (0..len).map(|i| (i * 7 + i / 256) as u8).collect()
}

/// A signed image for a simulated node, `len` bytes in all.
fn signed(len: usize) -> Vec<u8> {
    let payload = image(len - pamrig_protocol::image::HEADER_LEN);
    pamrig_sim::program_store::signed_image(
        &pamrig_sim::program_store::DEV_SECRET_KEY,
        "0.2.0",
        [0x5A; 16],
        &payload,
    )
    .unwrap()
}

fn node(id: u8) -> NodeId {
    NodeId::new(id).unwrap()
}

#[test]
fn a_100_kib_image_arrives_byte_exact_in_the_nodes_update_slot() {
    let (mut s, sim) = booted();
    let data = signed(100 * 1024);
    // The plant's clock: on wire timing it advances to each frame's
    // arrival, so it measures the transfer's time on the bus.
    let plant_s = |sim: &SimHandle| sim.with(|r| r.plant().time_s());
    let (tx0, rx0, t0) = (s.stats().frames_tx, s.stats().frames_rx, plant_s(&sim));
    // Every frame of the transfer, in bits on the wire (stuff bits of its
    // real contents included), as the bus-load calculator counts them.
    let bits = Arc::new(Mutex::new([0u64; 2]));
    let b = bits.clone();
    s.set_tap(Some(Box::new(move |dir, _t, frame| {
        let n = u64::from(pamrig_sim::bus::frame_bits(frame));
        b.lock().unwrap()[usize::from(dir == Direction::Rx)] += n;
    })));
    let mut calls = Vec::new();
    let wall = Instant::now();
    block_download(&mut s, node(2), 0x1F50, 1, &data, |sent, total| {
        calls.push((sent, total))
    })
    .unwrap();
    let wall = wall.elapsed();
    let (tx, rx, dt) = (
        s.stats().frames_tx - tx0,
        s.stats().frames_rx - rx0,
        plant_s(&sim) - t0,
    );
    s.set_tap(None);
    let [tx_bits, rx_bits] = *bits.lock().unwrap();
    // The update slot holds the image's signed header part and payload,
    // verified and marked for the swap.
    let slot = pamrig_sim::firmware::slot_bytes(&data);
    let dfu = sim.with(|r| {
        let at = pamrig_sim::firmware::ACTIVE_LEN;
        r.firmware(1).unwrap().flash().bytes()[at..at + slot.len()].to_vec()
    });
    assert!(dfu == slot, "the update slot differs from the image");
    let staged = sim.with(|r| {
        r.firmware(1)
            .unwrap()
            .staged()
            .map(|h| h.version_str().to_owned())
    });
    assert_eq!(staged.as_deref(), Some("0.2.0"));
    // The other nodes saw none of it.
    assert!(sim.with(|r| r.firmware(0).unwrap().staged().is_none()));
    // Progress only grows, and ends at the total.
    assert!(calls.windows(2).all(|w| w[0].0 <= w[1].0));
    assert_eq!(calls.last(), Some(&(data.len(), data.len())));
    // 14 629 segments in 116 sub-blocks of 127 (the last one of 24),
    // the initiate and the end: 14 631 requests, 118 responses.
    assert_eq!(tx, 14_631);
    assert!(rx >= 118, "{rx} frames received");
    // The node still runs (and identifies) its factory image until its reset.
    let id = upload(&mut s, node(2), 0x1F56, 1).unwrap();
    assert_eq!(id, u32::from_be_bytes(*b"pamr").to_le_bytes());
    let status = upload(&mut s, node(2), 0x1F57, 1).unwrap();
    assert_eq!(status, 0u32.to_le_bytes());
    // At 1 Mbit/s the frames take a microsecond a bit; the simulated
    // transfer takes that and the nodes' heartbeats, and no more than the
    // worst case of stuffing (an upper bound, every frame 8 bytes).
    let wire_s = (tx_bits + rx_bits) as f64 * 1e-6;
    let request_id = Id::Standard(StandardId::new(0x602).unwrap());
    let worst_s = (tx + rx) as f64 * f64::from(classic_worst_case_bits(request_id, 8)) * 1e-6;
    assert!(
        dt >= wire_s - 1e-3 && dt <= worst_s,
        "{dt} s against {wire_s} .. {worst_s} s"
    );
    eprintln!(
        "100 KiB block download: {tx} frames sent ({tx_bits} bits), {rx} received ({rx_bits} bits): \
         {wire_s:.3} s of frames at 1 Mbit/s (worst-case stuffing {worst_s:.3} s), \
         {dt:.3} s simulated, {:.0} ms wall clock",
        wall.as_secs_f64() * 1e3
    );
}

#[test]
fn a_download_while_operational_is_refused_in_words() {
    let (mut s, sim) = booted();
    s.start().unwrap();
    s.cycle().unwrap();
    let e = block_download(&mut s, node(1), 0x1F50, 1, &signed(1000), |_, _| {}).unwrap_err();
    assert_eq!(e.abort_code(), Some(AbortCode::DEVICE_STATE));
    assert_eq!(
        e.to_string(),
        "node 1, 1F50:1: SDO abort 0x08000022 (data cannot be transferred or stored because of the present device state)"
    );
    assert!(sim.with(|r| r.firmware(0).unwrap().staged().is_none()));
}

#[test]
fn an_image_too_large_for_the_store_is_an_abort_in_words() {
    let (mut s, _sim) = booted();
    let data = image(pamrig_sim::program_store::SIM_PROGRAM_CAPACITY + 1);
    let e = block_download(&mut s, node(3), 0x1F50, 1, &data, |_, _| {}).unwrap_err();
    assert_eq!(
        e.to_string(),
        "node 3, 1F50:1: SDO abort 0x05040005 (out of memory)"
    );
    // The node is free again: a small image goes through.
    block_download(&mut s, node(3), 0x1F50, 1, &signed(300), |_, _| {}).unwrap();
}

#[test]
fn a_crc_mismatch_is_refused_by_the_node() {
    let (mut s, sim) = booted();
    let data = image(20);
    let t = Duration::from_millis(500);
    let init = SdoRequest::InitiateBlockDownload {
        index: 0x1F50,
        subindex: 1,
        crc: true,
        size: Some(20),
    };
    let r = s.sdo_exchange(node(2), init.into(), t).unwrap().unwrap();
    assert!(matches!(
        SdoResponse::from_bytes(&r.0),
        Ok(SdoResponse::InitiateBlockDownload { crc: true, .. })
    ));
    let segments: Vec<SdoFrame> = data
        .chunks(7)
        .enumerate()
        .map(|(i, c)| {
            SdoFrame(
                BlockSegment::new(i as u8 + 1, i == 2, c)
                    .unwrap()
                    .to_bytes(),
            )
        })
        .collect();
    let r = s.sdo_send_burst(node(2), &segments, t).unwrap().unwrap();
    assert_eq!(
        SdoResponse::from_bytes(&r.0),
        Ok(SdoResponse::BlockAck {
            ackseq: 3,
            blksize: 127
        })
    );
    let end = SdoRequest::EndBlockDownload {
        unused: 1,
        crc: Crc16::of(&data) ^ 0x8000,
    };
    let r = s.sdo_exchange(node(2), end.into(), t).unwrap().unwrap();
    assert_eq!(
        SdoResponse::from_bytes(&r.0),
        Ok(SdoResponse::Abort {
            index: 0x1F50,
            subindex: 1,
            code: AbortCode::CRC
        })
    );
    assert!(sim.with(|r| r.firmware(1).unwrap().staged().is_none()));
    // The flash status says why: error code 3, CRC error.
    assert_eq!(
        upload(&mut s, node(2), 0x1F57, 1).unwrap(),
        6u32.to_le_bytes()
    );
}
