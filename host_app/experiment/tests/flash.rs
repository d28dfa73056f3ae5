//! Firmware updates on the built-in rig, end to end: the host's flash
//! procedure (`pamrig_session::flash`, what `pamrig node flash` runs)
//! against the simulated nodes' flash and bootloader (embassy-boot on a
//! simulated STM32G474 flash), through the simulated bus.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::{Arc, Mutex};

use pamrig_control::config::{ControllerConfig, ControllerKind};
use pamrig_control::controller::Controller;
use pamrig_control::model::NominalModel;
use pamrig_control::trajectory::Trajectory;
use pamrig_experiment::stepper::control_cycle;
use pamrig_protocol::image::{Board, ImageError, ImageHeader};
use pamrig_protocol::{AbortCode, ErrorCode, Message, NodeId};
use pamrig_session::flash::{FlashError, FlashSpec, Flashed, flash};
use pamrig_session::sdo_client::{SdoError, block_download, download, upload};
use pamrig_session::{BuiltinRig, Direction, Session, SimHandle, Supervision};
use pamrig_sim::PlantFile;
use pamrig_sim::firmware::Boot;
use pamrig_sim::program_store::{DEV_SECRET_KEY, dev_public_key, firmware_payload, signed_image};

fn node(n: u8) -> NodeId {
    NodeId::new(n).unwrap()
}

fn booted() -> (Session, SimHandle) {
    let plant = PlantFile::ideal_plant().unwrap();
    let rig = BuiltinRig::new(&plant, 0.002);
    let sim = rig.handle();
    let mut s = Session::new(Box::new(rig), Supervision::default());
    s.boot(1.0).unwrap();
    (s, sim)
}

const BUILD: [u8; 16] = *b"\xB1\x1D\x02\x00build-0.2.0!";

/// Version 0.2.0 of the simulated firmware, its payload padded to
/// `len` bytes, signed with `secret`.
fn new_image(secret: &[u8; 32], len: usize) -> Vec<u8> {
    let mut payload = firmware_payload("0.2.0");
    payload.resize(len, 0xA5);
    signed_image(secret, "0.2.0", BUILD, &payload).unwrap()
}

fn spec<'a>(image: &'a [u8], key: Option<&'a [u8; 32]>, confirm: bool) -> FlashSpec<'a> {
    FlashSpec {
        node: node(2),
        image,
        public_key: key,
        confirm,
    }
}

/// What node `index` (0..3) runs: version and how it booted.
fn running(sim: &SimHandle, index: usize) -> Option<(String, Boot)> {
    sim.with(|r| {
        r.firmware(index)
            .and_then(|f| f.running().ok())
            .map(|b| (b.header.version_str().to_owned(), b.boot))
    })
}

fn version_over_sdo(s: &mut Session, n: u8) -> String {
    String::from_utf8(upload(s, node(n), 0x100A, 0).unwrap()).unwrap()
}

/// Cycles until node `n` has sent a boot-up more than `before`.
fn await_boot_up(s: &mut Session, n: u8, before: u32) {
    for _ in 0..1000 {
        if s.heard().get(&n).is_some_and(|h| h.boot_ups > before) {
            return;
        }
        s.cycle().unwrap();
    }
    panic!("node {n} sent no boot-up");
}

fn boot_ups(s: &Session, n: u8) -> u32 {
    s.heard().get(&n).map_or(0, |h| h.boot_ups)
}

#[test]
fn node_2_takes_a_signed_image_reports_its_version_and_the_rig_then_runs_closed_loop() {
    let (mut s, sim) = booted();
    let key = dev_public_key();
    let image = new_image(&DEV_SECRET_KEY, 20_000);
    let mut progress = Vec::new();
    let done: Flashed = flash(&mut s, spec(&image, Some(&key), true), |a, b| {
        progress.push((a, b));
    })
    .unwrap();
    assert_eq!(done.previous_version, env!("CARGO_PKG_VERSION"));
    assert_eq!(done.version, "0.2.0");
    assert_eq!(done.software_id, 0xB11D_0200);
    assert_eq!(progress.last(), Some(&(image.len(), image.len())));
    // Read back over the bus, and in the node's bootloader: the image was
    // started once, so it is marked booted; the other nodes kept theirs.
    assert_eq!(version_over_sdo(&mut s, 2), "0.2.0");
    assert_eq!(running(&sim, 1), Some(("0.2.0".to_owned(), Boot::Normal)));
    let factory = Some((env!("CARGO_PKG_VERSION").to_owned(), Boot::Normal));
    assert_eq!(running(&sim, 0), factory);
    assert_eq!(running(&sim, 2), factory);

    // A closed-loop experiment on the rig with the new firmware on node 2
    // tracks as well as one on a rig that was never flashed.
    let (controlled, worst) = closed_loop(&mut s);
    let (mut twin, _) = booted();
    let (twin_controlled, twin_worst) = closed_loop(&mut twin);
    eprintln!(
        "closed loop after the flash: {controlled} cycles controlled, max |z1| {worst:.5} rad over 2..4 s \
         (never flashed: {twin_controlled}, {twin_worst:.5} rad)"
    );
    assert!(controlled >= 1990, "{controlled} of 2000 cycles controlled");
    assert_eq!(controlled, twin_controlled);
    assert!(
        (worst - twin_worst).abs() <= 0.05 * twin_worst,
        "tracking error {worst} rad after the flash, {twin_worst} rad without"
    );
    assert!(s.faults().is_empty(), "{:?}", s.faults());
}

/// Runs DIARC for 4 s on a sine from the session's present time: the
/// cycles controlled and the largest |z1| of the last 2 s, rad.
fn closed_loop(s: &mut Session) -> (usize, f64) {
    let plant = PlantFile::ideal_plant().unwrap();
    let config = ControllerConfig::paper().unwrap();
    let mut controller = Controller::new(
        ControllerKind::Diarc,
        &config,
        NominalModel::new(&plant.nominal),
        plant.nominal.air.supply_pa_gauge,
    );
    let trajectory = Trajectory::Sine {
        amplitude_rad: [0.1, 0.1],
        period_s: 4.0,
        phase_rad: [0.0, 1.0],
        start_ramp_s: pamrig_control::trajectory::DEFAULT_START_RAMP_S,
    };
    s.start().unwrap();
    s.cycle().unwrap();
    s.run();
    let t0 = s.time_s();
    let mut controlled = 0;
    let mut worst = 0.0f64;
    while s.time_s() - t0 < 4.0 {
        let r = trajectory.at(s.time_s() - t0);
        let (cycle, out) = control_cycle(s, &mut controller, &r).unwrap();
        if cycle.controlled {
            controlled += 1;
        }
        if let Some(out) = out
            && s.time_s() - t0 > 2.0
        {
            worst = worst.max(out.z1.amax());
        }
    }
    (controlled, worst)
}

#[test]
fn an_image_signed_with_another_key_is_refused_by_the_host_and_by_the_node() {
    let (mut s, sim) = booted();
    let key = dev_public_key();
    let forged = new_image(&[7; 32], 3_000);
    // The host refuses it before a frame is sent.
    let sent = s.stats().frames_tx;
    let e = flash(&mut s, spec(&forged, Some(&key), true), |_, _| {}).unwrap_err();
    assert!(
        matches!(e, FlashError::Signature(ImageError::Signature)),
        "{e}"
    );
    assert_eq!(
        e.to_string(),
        "the image is refused before sending a byte: the signature does not verify against the trusted public key"
    );
    assert_eq!(s.stats().frames_tx, sent);

    // With the host's check bypassed, the node refuses it itself: an SDO
    // abort at the end of the transfer, and an EMCY carrying the code.
    let emcys = Arc::new(Mutex::new(Vec::new()));
    let seen = emcys.clone();
    s.set_tap(Some(Box::new(move |dir, _t, frame| {
        if dir == Direction::Rx
            && let Ok(Message::Emergency(n, e)) = Message::decode(frame)
        {
            seen.lock().unwrap().push((n.get(), e.code, e.data));
        }
    })));
    let e = flash(&mut s, spec(&forged, None, true), |_, _| {}).unwrap_err();
    assert!(
        matches!(
            &e,
            FlashError::Sdo(SdoError::Abort {
                code: AbortCode::CANNOT_STORE,
                index: 0x1F50,
                ..
            })
        ),
        "{e}"
    );
    s.cycle().unwrap();
    let [a, b, c, d] = AbortCode::CANNOT_STORE.0.to_le_bytes();
    let emcys = emcys.lock().unwrap().clone();
    assert!(
        emcys.iter().any(|(n, code, data)| *n == 2
            && *code == ErrorCode::PROGRAM_REFUSED
            && data[1..] == [a, b, c, d]),
        "{emcys:?}"
    );
    // The flash status says why (manufacturer code 64: signature), and
    // the node runs its old image, before and after a reset.
    assert_eq!(
        upload(&mut s, node(2), 0x1F57, 1).unwrap(),
        (64u32 << 1).to_le_bytes()
    );
    let before = boot_ups(&s, 2);
    s.reset_node(2).unwrap();
    await_boot_up(&mut s, 2, before);
    assert_eq!(version_over_sdo(&mut s, 2), env!("CARGO_PKG_VERSION"));
    assert!(sim.with(|r| r.firmware(1).unwrap().staged().is_none()));
}

#[test]
fn the_host_refuses_a_non_image_and_an_image_for_another_board_in_words() {
    let (mut s, _sim) = booted();
    let key = dev_public_key();
    let e = flash(
        &mut s,
        spec(b"#!/bin/sh\necho hello\n", Some(&key), true),
        |_, _| {},
    )
    .unwrap_err();
    assert!(
        e.to_string().starts_with("not a pamrig firmware image"),
        "{e}"
    );
    // A board image, well signed, is for the NUCLEO board, not this node.
    let payload = vec![0u8; 1000];
    let mut header = ImageHeader {
        board: Board::NucleoG474,
        version: pamrig_protocol::image::version_field("0.2.0").unwrap(),
        build_id: BUILD,
        payload_len: 1000,
        signature: [0; 64],
    };
    pamrig_protocol::image::sign(&mut header, &payload, &DEV_SECRET_KEY);
    let mut board_image = header.encode().to_vec();
    board_image.extend_from_slice(&payload);
    let e = flash(&mut s, spec(&board_image, Some(&key), true), |_, _| {}).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the image is for the nucleo-g474 board, node 2 is a sim node: no image is sent"
    );
    // The node refuses it too, by its header, with "invalid value".
    let e = block_download(&mut s, node(2), 0x1F50, 1, &board_image, |_, _| {}).unwrap_err();
    assert_eq!(e.abort_code(), Some(AbortCode::INVALID_VALUE), "{e}");
    assert_eq!(
        upload(&mut s, node(2), 0x1F57, 1).unwrap(),
        (2u32 << 1).to_le_bytes()
    );
}

#[test]
fn an_operational_node_is_refused_in_words() {
    let (mut s, _sim) = booted();
    s.start().unwrap();
    for _ in 0..100 {
        s.cycle().unwrap();
    }
    let image = new_image(&DEV_SECRET_KEY, 1_000);
    let e = flash(
        &mut s,
        spec(&image, Some(&dev_public_key()), true),
        |_, _| {},
    )
    .unwrap_err();
    assert!(matches!(e, FlashError::Operational(_)), "{e}");
    assert!(
        e.to_string().contains("a flash during a run is refused"),
        "{e}"
    );
}

#[test]
fn a_new_image_that_never_reaches_booted_is_rolled_back_at_the_next_reset() {
    let (mut s, sim) = booted();
    let image = new_image(&DEV_SECRET_KEY, 5_000);
    let done = flash(
        &mut s,
        spec(&image, Some(&dev_public_key()), false),
        |_, _| {},
    )
    .unwrap();
    assert_eq!(done.version, "0.2.0");
    assert!(!done.confirmed);
    assert_eq!(running(&sim, 1), Some(("0.2.0".to_owned(), Boot::Trial)));
    // Reset before the host started it: the bootloader brings the old one back.
    let before = boot_ups(&s, 2);
    s.reset_node(2).unwrap();
    await_boot_up(&mut s, 2, before);
    let factory = env!("CARGO_PKG_VERSION");
    assert_eq!(
        running(&sim, 1),
        Some((factory.to_owned(), Boot::RolledBack))
    );
    assert_eq!(version_over_sdo(&mut s, 2), factory);
    assert_eq!(
        upload(&mut s, node(2), 0x1F56, 1).unwrap(),
        u32::from_be_bytes(*b"pamr").to_le_bytes()
    );
    // Flashed again and started this time: kept across a reset.
    flash(
        &mut s,
        spec(&image, Some(&dev_public_key()), true),
        |_, _| {},
    )
    .unwrap();
    let before = boot_ups(&s, 2);
    s.reset_node(2).unwrap();
    await_boot_up(&mut s, 2, before);
    assert_eq!(running(&sim, 1), Some(("0.2.0".to_owned(), Boot::Normal)));
    assert_eq!(software_id_over_sdo(&mut s), 0xB11D_0200);
}

fn software_id_over_sdo(s: &mut Session) -> u32 {
    let b = upload(s, node(2), 0x1F56, 1).unwrap();
    u32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// Flash operations node 2's flash has done.
fn flash_ops(sim: &SimHandle) -> u64 {
    sim.with(|r| r.firmware(1).unwrap().flash().ops())
}

fn cut_after(sim: &SimHandle, ops: u64) {
    sim.with_mut(|r| {
        r.firmware_mut(1)
            .unwrap()
            .flash_mut()
            .power_fails_after(Some(ops))
    });
}

/// The power comes back on node 2: its bootloader runs, it boots.
fn power_back(s: &mut Session, sim: &SimHandle) {
    let before = boot_ups(s, 2);
    sim.with_mut(|r| r.reset_node(1, true));
    await_boot_up(s, 2, before);
}

#[test]
fn a_power_cut_at_every_sixteenth_of_the_transfer_and_of_the_swap_leaves_a_node_that_boots() {
    let image = new_image(&DEV_SECRET_KEY, 12_000);
    let factory = env!("CARGO_PKG_VERSION");
    // How many flash operations the transfer and the swap take.
    let (transfer_ops, swap_ops) = {
        let (mut s, sim) = booted();
        let o0 = flash_ops(&sim);
        block_download(&mut s, node(2), 0x1F50, 1, &image, |_, _| {}).unwrap();
        let o1 = flash_ops(&sim);
        let before = boot_ups(&s, 2);
        download(&mut s, node(2), 0x1F51, 1, &[1], false).unwrap();
        await_boot_up(&mut s, 2, before);
        (o1 - o0, flash_ops(&sim) - o1)
    };
    assert!(
        transfer_ops > 16 && swap_ops > 16,
        "{transfer_ops} {swap_ops}"
    );
    for k in 0..16u64 {
        // A cut during the transfer: the transfer fails, the old image boots.
        let (mut s, sim) = booted();
        cut_after(&sim, transfer_ops * k / 16);
        assert!(block_download(&mut s, node(2), 0x1F50, 1, &image, |_, _| {}).is_err());
        power_back(&mut s, &sim);
        assert_eq!(
            running(&sim, 1).unwrap().0,
            factory,
            "cut at {k}/16 of the transfer"
        );
        assert_eq!(version_over_sdo(&mut s, 2), factory);

        // A cut during the swap: the node stays silent until the power is
        // back, then the bootloader goes on and the new image boots on trial.
        let (mut s, sim) = booted();
        block_download(&mut s, node(2), 0x1F50, 1, &image, |_, _| {}).unwrap();
        cut_after(&sim, swap_ops * k / 16);
        download(&mut s, node(2), 0x1F51, 1, &[1], false).unwrap();
        for _ in 0..50 {
            s.cycle().unwrap();
        }
        assert!(
            sim.with(|r| !r.firmware(1).unwrap().runs()),
            "the swap ended before the cut at {k}/16"
        );
        power_back(&mut s, &sim);
        assert_eq!(
            running(&sim, 1),
            Some(("0.2.0".to_owned(), Boot::Trial)),
            "cut at {k}/16 of the swap"
        );
        assert_eq!(version_over_sdo(&mut s, 2), "0.2.0");
    }
}

#[test]
fn a_flash_outlives_the_rig_in_its_storage_directory() {
    let dir = std::env::temp_dir().join(format!("pamrig-flash-storage-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let plant = PlantFile::ideal_plant().unwrap();
    let open = || {
        let rig = BuiltinRig::new(&plant, 0.002)
            .with_storage(&dir, dev_public_key())
            .unwrap();
        let mut s = Session::new(Box::new(rig), Supervision::default());
        s.boot(1.0).unwrap();
        s
    };
    let image = new_image(&DEV_SECRET_KEY, 4_000);
    let mut s = open();
    flash(
        &mut s,
        spec(&image, Some(&dev_public_key()), true),
        |_, _| {},
    )
    .unwrap();
    drop(s);
    // No temporary file is left beside the flash files.
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["node1.flash", "node2.flash", "node3.flash"]);
    let mut s = open();
    assert_eq!(version_over_sdo(&mut s, 2), "0.2.0");
    assert_eq!(version_over_sdo(&mut s, 1), env!("CARGO_PKG_VERSION"));
    drop(s);
    // A file that is no node's flash is refused in words.
    std::fs::write(dir.join("node3.flash"), b"garbage").unwrap();
    let e = BuiltinRig::new(&plant, 0.002)
        .with_storage(&dir, dev_public_key())
        .err()
        .unwrap();
    assert!(
        e.to_string()
            .contains("7 bytes, not a simulated node's flash"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
