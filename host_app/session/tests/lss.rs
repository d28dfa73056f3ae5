//! LSS on the built-in rig: nodes powered up without ids, with serials
//! drawn from the plant's seed, are found by fastscan and given ids; the
//! refusals come back in words; a bit rate set by LSS takes a node off a
//! bus of another rate.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::Duration;

use pamrig_protocol::lss::{AddressPart, LssRequest, node_address};
use pamrig_session::lss_client::{self, LssError};
use pamrig_session::{BuiltinRig, RigLink, Session, SimHandle, Supervision};
use pamrig_sim::PlantFile;
use pamrig_sim::rig::{Rig, node_serials};

/// The lockstep rig has answered before any wait.
const T: Duration = Duration::ZERO;

fn unconfigured(plant: &PlantFile) -> (Session, SimHandle) {
    let rig = RigLink::from(BuiltinRig::new(plant, 0.002));
    let sim = rig.sim.clone().unwrap();
    sim.with_mut(Rig::unconfigure_nodes);
    (Session::new(rig.link, Supervision::default()), sim)
}

fn serials_found(s: &mut Session) -> Vec<u32> {
    lss_client::scan(s, T)
        .unwrap()
        .iter()
        .map(|a| a.part(AddressPart::Serial))
        .collect()
}

#[test]
fn the_serials_come_from_the_seed() {
    let a = node_serials(7);
    assert_eq!(a, node_serials(7));
    assert_ne!(a, node_serials(8));
    assert!(a[0] != a[1] && a[1] != a[2] && a[0] != a[2]);
}

#[test]
fn a_scan_finds_every_waiting_node_and_leaves_them_waiting() {
    let mut plant = PlantFile::ideal_plant().unwrap();
    for seed in [1, 2, 3] {
        plant.seed = seed;
        let (mut s, sim) = unconfigured(&plant);
        let mut expected = node_serials(seed).to_vec();
        expected.sort_unstable();
        assert_eq!(serials_found(&mut s), expected, "seed {seed}");
        assert!(sim.with(|rig| rig.nodes().iter().all(|n| n.is_waiting_for_id())));
        // Again: the same three, since none was given an id.
        assert_eq!(serials_found(&mut s), expected);
        assert!(s.heard().is_empty(), "no node sent a boot-up or heartbeat");
    }
}

#[test]
fn assign_gives_ids_1_to_3_and_the_nodes_boot_with_them() {
    let plant = PlantFile::ideal_plant().unwrap();
    let (mut s, sim) = unconfigured(&plant);
    let serials = node_serials(plant.seed);
    for (i, serial) in serials.iter().enumerate() {
        let id = i as u8 + 1;
        let done = lss_client::assign(&mut s, *serial, id, None, T).unwrap();
        assert_eq!(done.address, node_address(*serial));
        assert_eq!(done.previous_id, None);
        assert_eq!(s.heard().get(&id).map(|h| h.boot_ups), Some(1), "node {id}");
    }
    assert!(serials_found(&mut s).is_empty(), "none waits any more");
    sim.with(|rig| {
        for (i, n) in rig.nodes().iter().enumerate() {
            assert_eq!(n.node_id().map(|id| id.get()), Some(i as u8 + 1));
        }
    });
    // They run as configured nodes do: boot, start, samples every cycle.
    s.boot(1.0).unwrap();
    s.start().unwrap();
    for _ in 0..50 {
        s.cycle().unwrap();
    }
    assert_eq!(s.stats().missed_samples, 0);
}

#[test]
fn refusals_are_in_words() {
    let plant = PlantFile::ideal_plant().unwrap();
    let (mut s, _sim) = unconfigured(&plant);
    let serials = node_serials(plant.seed);
    for bad in [0, 17, 127] {
        let e = lss_client::assign(&mut s, serials[0], bad, None, T).unwrap_err();
        assert!(matches!(e, LssError::IdOutOfRange(n) if n == bad), "{e}");
        assert!(e.to_string().contains("1 to 16"));
    }
    let e = lss_client::assign(&mut s, serials[0] ^ 1, 4, None, T).unwrap_err();
    assert!(matches!(e, LssError::NotFound { .. }), "{e}");
    assert!(e.to_string().contains("no node answers to serial"));
    let e = lss_client::assign(&mut s, serials[0], 4, Some(300), T).unwrap_err();
    assert!(matches!(e, LssError::BitRate(300)), "{e}");
    lss_client::assign(&mut s, serials[0], 4, None, T).unwrap();
    // Id 4 is on the bus now (its boot-up was heard).
    let e = lss_client::assign(&mut s, serials[1], 4, None, T).unwrap_err();
    assert!(matches!(e, LssError::IdInUse(4)), "{e}");
    // The other two still wait, and nothing was left selected.
    assert_eq!(serials_found(&mut s).len(), 2);
}

#[test]
fn a_bit_rate_set_by_lss_takes_the_node_off_a_bus_of_another_rate() {
    let plant = PlantFile::ideal_plant().unwrap();
    let (mut s, sim) = unconfigured(&plant);
    let serials = node_serials(plant.seed);
    let done = lss_client::assign(&mut s, serials[0], 1, Some(500), T).unwrap();
    assert_eq!(done.bit_rate_bps, Some(500_000));
    // Stored for the next power-up; the node still runs at 1 Mbit/s.
    sim.with(|rig| {
        let n = &rig.nodes()[0];
        assert_eq!(n.bit_rate_index(), 0);
        assert_eq!(n.lss_record().map(|r| r.bit_rate_index), Some(2));
    });
    // "Activate bit timing" (to every node in the configuration state: all
    // three here) switches them now: they no longer hear a bus at 1 Mbit/s,
    // and answer again once the bus is at 500 kbit/s too.
    s.lss_request(
        &LssRequest::SwitchStateGlobal {
            configuration: true,
        },
        T,
        false,
    )
    .unwrap();
    let answers = s
        .lss_request(
            &LssRequest::ConfigureBitTiming { table: 0, index: 2 },
            T,
            false,
        )
        .unwrap();
    assert_eq!(answers.len(), 3);
    s.lss_request(&LssRequest::ActivateBitTiming { delay_ms: 10 }, T, false)
        .unwrap();
    sim.with(|rig| assert!(rig.nodes().iter().all(|n| n.bit_rate_index() == 2)));
    let inquire = LssRequest::Inquire(pamrig_protocol::lss::Inquire::NodeId);
    assert!(s.lss_request(&inquire, T, false).unwrap().is_empty());
    sim.with_mut(|rig| rig.set_bus_bit_rate_index(2));
    let mut ids: Vec<u32> = s
        .lss_request(&inquire, T, false)
        .unwrap()
        .into_iter()
        .filter_map(|r| match r {
            pamrig_protocol::lss::LssResponse::Inquired { value, .. } => Some(value),
            _ => None,
        })
        .collect();
    ids.sort_unstable();
    assert_eq!(ids, [1, 0xFF, 0xFF]);
}
