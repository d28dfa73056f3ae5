//! The acceptance case of LSS: on the built-in rig, three nodes powered up
//! without ids, their serials drawn from the plant's seed, are found by
//! fastscan and given ids 1 to 3 (the node at muscle i gets id i, as a lab
//! does from the serials on its boards' labels); they boot with them, and
//! the rig then runs a closed-loop DIARC experiment as well as a rig whose
//! nodes had their ids from the start.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::Duration;

use pamrig_control::config::ControllerKind;
use pamrig_control::trajectory::Trajectory;
use pamrig_experiment::runner::{RunSpec, run_builtin, run_on};
use pamrig_protocol::lss::AddressPart;
use pamrig_session::lss_client;
use pamrig_session::{BuiltinRig, RigLink, Session, Supervision};
use pamrig_sim::PlantFile;
use pamrig_sim::rig::{Rig, node_serials};

fn spec() -> RunSpec {
    let trajectory = Trajectory::Sine {
        amplitude_rad: [0.1, 0.1],
        period_s: 8.0,
        phase_rad: [0.0, 1.0],
        start_ramp_s: pamrig_control::trajectory::DEFAULT_START_RAMP_S,
    };
    let mut plant = PlantFile::ideal_plant().unwrap();
    // Serials that are not those of the default seed.
    plant.seed = 0x5EED_2705;
    RunSpec::paper(ControllerKind::Diarc, trajectory, plant, 5.0).unwrap()
}

#[test]
fn fastscan_finds_three_unconfigured_nodes_assigns_ids_1_to_3_and_the_rig_runs_closed_loop() {
    let spec = spec();
    let rig = RigLink::from(BuiltinRig::new(&spec.plant, spec.sync_period_s));
    let sim = rig.sim.clone().unwrap();
    sim.with_mut(Rig::unconfigure_nodes);
    let mut s = Session::new(rig.link, Supervision::default());
    let t = Duration::ZERO;

    let found: Vec<u32> = lss_client::scan(&mut s, t)
        .unwrap()
        .iter()
        .map(|a| a.part(AddressPart::Serial))
        .collect();
    let serials = node_serials(spec.plant.seed);
    let mut expected = serials.to_vec();
    expected.sort_unstable();
    assert_eq!(found, expected, "each of the three, lowest serial first");

    for (i, serial) in serials.iter().enumerate() {
        let id = i as u8 + 1;
        lss_client::assign(&mut s, *serial, id, None, t).unwrap();
        assert_eq!(
            s.heard().get(&id).map(|h| h.boot_ups),
            Some(1),
            "node {id} booted"
        );
    }
    assert!(lss_client::scan(&mut s, t).unwrap().is_empty());

    let lss = run_on(
        &spec,
        RigLink {
            link: s.into_link(),
            sim: Some(sim),
        },
        None,
        |_| {},
    )
    .unwrap();
    assert!(lss.aborted.is_none(), "{:?}", lss.aborted);
    assert!(lss.faults.is_empty(), "{:?}", lss.faults);
    assert_eq!(lss.missed_samples, 0);

    // The same experiment on a rig whose nodes had their ids from power-up.
    let fixed = run_builtin(&spec, |_| {}).unwrap();
    for axis in 0..2 {
        let (a, b) = (lss.indexes.l2_e_deg[axis], fixed.indexes.l2_e_deg[axis]);
        eprintln!("L2[e] axis {axis}: after LSS {a:.5} deg, fixed ids {b:.5} deg");
        assert!(a.is_finite() && b.is_finite());
        assert!((a - b).abs() <= 0.02 * b, "axis {axis}: {a} against {b}");
    }
}
