//! SDO on the built-in rig during a run: a gain written over SDO changes
//! the node's behaviour from its next tick, uploads leave the control
//! cycle alone, a saved value survives a node reset, and the node's
//! refusals come back with their abort code and its meaning.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use pamrig_control::trajectory::{Reference, Trajectory};
use pamrig_protocol::od;
use pamrig_protocol::{AbortCode, NodeId};
use pamrig_session::sdo_client::{download, upload};
use pamrig_session::{BuiltinRig, Session, SessionState, Supervision};
use pamrig_sim::PlantFile;

use common::{Running, running_session};

fn node(n: u8) -> NodeId {
    NodeId::new(n).unwrap()
}

fn trajectory() -> Trajectory {
    Trajectory::Sine {
        amplitude_rad: [0.1, 0.1],
        period_s: 4.0,
        phase_rad: [0.0, 1.0],
        start_ramp_s: pamrig_control::trajectory::DEFAULT_START_RAMP_S,
    }
}

fn reference(s: &Session) -> Reference {
    trajectory().at(s.time_s())
}

fn duties(s: &Running) -> [f32; 3] {
    s.sim
        .with(|rig| rig.nodes().each_ref().map(|n| n.duty_cmd()))
}

fn cycles(s: &mut Running, n: usize) {
    for _ in 0..n {
        let r = reference(s);
        s.follow(&r);
    }
}

#[test]
fn k3_written_during_a_run_changes_the_nodes_duty_from_the_next_tick() {
    let mut changed = running_session(Supervision::default());
    let mut twin = running_session(Supervision::default());
    // An upload at the same moment must change nothing: the twin reads.
    cycles(&mut changed, 500);
    cycles(&mut twin, 500);
    // On to a moment where node 1's duty is not saturated, so a gain shows.
    let mut waited = 0;
    while duties(&changed)[0].abs() > 0.5 {
        cycles(&mut changed, 1);
        cycles(&mut twin, 1);
        waited += 1;
        assert!(waited < 2_000, "node 1's duty never left saturation");
    }
    assert_eq!(
        duties(&changed),
        duties(&twin),
        "the runs are deterministic"
    );
    let k3 = od::by_name("pressure_loop.k3").unwrap();
    download(
        &mut changed,
        node(1),
        k3.index,
        k3.subindex,
        &20.0f32.to_le_bytes(),
        false,
    )
    .unwrap();
    let read = upload(&mut twin, node(1), k3.index, k3.subindex).unwrap();
    assert_eq!(read, 5.0f32.to_le_bytes());
    let k3_now = changed
        .sim
        .with(|rig| rig.nodes()[0].config().gains.k3_per_s);
    assert_eq!(k3_now, 20.0);
    // The write's cycle itself is untouched; the next one is not.
    assert_eq!(duties(&changed), duties(&twin));
    cycles(&mut changed, 1);
    cycles(&mut twin, 1);
    let (a, b) = (duties(&changed), duties(&twin));
    assert_ne!(a[0], b[0], "node 1's duty follows the new K3 at once");
    assert_eq!(&a[1..], &b[1..], "nodes 2 and 3 have not seen it yet");
    assert_eq!(changed.state(), SessionState::Running);
}

#[test]
fn an_upload_loop_during_a_run_leaves_the_control_cycle_without_missed_samples() {
    let mut s = running_session(Supervision::default());
    let pressure = od::by_name("live.pressure").unwrap();
    let mut uploads = 0;
    for k in 0..1_500 {
        let r = reference(&s);
        let c = s.follow(&r);
        assert_eq!(c.fresh, [true; 3], "cycle {k}");
        for n in 1..=3 {
            let bytes = upload(&mut s, node(n), pressure.index, pressure.subindex).unwrap();
            let p = f32::from_le_bytes(bytes.try_into().unwrap());
            let sampled = c.samples[usize::from(n - 1)].unwrap().pressure_pa;
            assert!(
                (p - sampled).abs() <= 10.0,
                "node {n}: {p} against {sampled}"
            );
            uploads += 1;
        }
        if k % 50 == 0 {
            let name = upload(&mut s, node(2), 0x1008, 0).unwrap();
            assert_eq!(name, od::DEVICE_NAME.as_bytes());
            uploads += 1;
        }
    }
    assert_eq!(uploads, 4_530);
    assert_eq!(s.stats().missed_samples, 0);
    assert_eq!(s.stats().rejected_frames, 0);
    assert_eq!(s.stats().foreign_frames, 0);
    assert_eq!(s.state(), SessionState::Running);
}

#[test]
fn a_critical_entry_is_refused_during_a_run_with_the_abort_code_and_its_meaning() {
    let mut s = running_session(Supervision::default());
    cycles(&mut s, 10);
    let cycles_entry = od::by_name("watchdog.cycles").unwrap();
    let e = download(
        &mut s,
        node(2),
        cycles_entry.index,
        cycles_entry.subindex,
        &[3],
        false,
    )
    .unwrap_err();
    assert_eq!(e.abort_code(), Some(AbortCode::DEVICE_STATE));
    let text = e.to_string();
    assert!(text.contains("0x08000022"), "{text}");
    assert!(text.contains("present device state"), "{text}");
    let e = upload(&mut s, node(2), 0x2000, 42).unwrap_err();
    assert_eq!(e.abort_code(), Some(AbortCode::NO_SUBINDEX));
    cycles(&mut s, 10);
    assert_eq!(s.state(), SessionState::Running);
}

#[test]
fn a_saved_k3_survives_a_node_reset_and_an_unsaved_one_does_not() {
    let plant = PlantFile::ideal_plant().unwrap();
    let mut s = Session::new(
        Box::new(BuiltinRig::new(&plant, 0.002)),
        Supervision::default(),
    );
    s.boot(1.0).unwrap();
    let (k3, save) = (0x2000, 0x1010);
    download(&mut s, node(2), k3, 1, &7.5f32.to_le_bytes(), false).unwrap();
    download(&mut s, node(2), save, 1, b"save", false).unwrap();
    download(&mut s, node(3), k3, 1, &7.5f32.to_le_bytes(), false).unwrap();
    s.reset_node(2).unwrap();
    s.reset_node(3).unwrap();
    for _ in 0..10 {
        s.cycle().unwrap();
    }
    assert_eq!(
        upload(&mut s, node(2), k3, 1).unwrap(),
        7.5f32.to_le_bytes()
    );
    assert_eq!(
        upload(&mut s, node(3), k3, 1).unwrap(),
        5.0f32.to_le_bytes()
    );
}

#[test]
fn a_segmented_download_writes_as_an_expedited_one_does() {
    let mut s = running_session(Supervision::default());
    cycles(&mut s, 10);
    let k3 = od::by_name("pressure_loop.k3").unwrap();
    download(
        &mut s,
        node(3),
        k3.index,
        k3.subindex,
        &6.5f32.to_le_bytes(),
        true,
    )
    .unwrap();
    assert_eq!(
        upload(&mut s, node(3), k3.index, k3.subindex).unwrap(),
        6.5f32.to_le_bytes()
    );
    // Eleven bytes for four: the node aborts the transfer.
    let e = download(&mut s, node(3), k3.index, k3.subindex, &[0; 11], true).unwrap_err();
    assert!(e.abort_code().is_some(), "{e}");
    cycles(&mut s, 10);
    assert_eq!(s.stats().missed_samples, 0);
}
