//! What `pamrig run` does before the trajectory: refuse what the rig cannot
//! do, and hold the start posture until the platform has settled.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig_control::config::ControllerKind;
use pamrig_control::trajectory::Trajectory;
use pamrig_control::workspace::WorkspaceError;
use pamrig_experiment::runner::{RunError, RunSpec, run_builtin};
use pamrig_experiment::stepper::Settle;
use pamrig_sim::PlantFile;

fn spec(trajectory: Trajectory, duration_s: f64) -> RunSpec {
    RunSpec::paper(
        ControllerKind::Diarc,
        trajectory,
        PlantFile::ideal_plant().unwrap(),
        duration_s,
    )
    .unwrap()
}

fn sine(amplitude_deg: [f64; 2], period_s: f64) -> Trajectory {
    Trajectory::Sine {
        amplitude_rad: amplitude_deg.map(f64::to_radians),
        period_s,
        phase_rad: [0.0; 2],
        start_ramp_s: pamrig_control::trajectory::DEFAULT_START_RAMP_S,
    }
}

#[test]
fn a_reference_beyond_the_stop_is_refused_before_the_nodes_boot() {
    let mut progress_calls = 0;
    let err = run_builtin(&spec(sine([30.0, 30.0], 15.0), 5.0), |_| {
        progress_calls += 1;
    })
    .unwrap_err();
    let RunError::Workspace(WorkspaceError::Tilt {
        reach_deg,
        allowed_deg,
        ..
    }) = &err
    else {
        panic!("{err}");
    };
    assert!((reach_deg - 30.0).abs() < 1e-6, "{err}");
    assert!((allowed_deg - 11.0).abs() < 1e-9, "{err}");
    assert!(err.to_string().contains("tilt_limit_deg = 12°"), "{err}");
    assert_eq!(progress_calls, 0, "nothing ran");
}

#[test]
fn a_period_the_valves_cannot_follow_is_refused_with_the_shortest_that_works() {
    let err = run_builtin(&spec(sine([3.0, 5.0], 1.0), 5.0), |_| {}).unwrap_err();
    let RunError::Workspace(WorkspaceError::TooFast { min_s, .. }) = err else {
        panic!("{err}");
    };
    // The paper's 15 s and the MHE2 valves of the default plant: 4.7 s.
    assert!((4.0..6.0).contains(&min_s), "{min_s}");
}

#[test]
fn the_hold_lasts_until_the_platform_has_settled() {
    let r = run_builtin(&spec(Trajectory::paper_sine(), 0.5), |_| {}).unwrap();
    assert!(r.settled);
    // The valves take more than the 3 s minimum to vent from the boot pressures.
    assert!(r.settle_s > 3.0 && r.settle_s < 30.0, "{}", r.settle_s);
    // A bound no platform meets: the hold ends at its longest, unsettled.
    let mut strict = spec(Trajectory::paper_sine(), 0.5);
    strict.settle = Settle {
        tolerance_deg: 1e-6,
        max_s: 4.0,
        ..Settle::default()
    };
    let r = run_builtin(&strict, |_| {}).unwrap();
    assert!(!r.settled);
    assert!((r.settle_s - 4.0).abs() < 1e-9, "{}", r.settle_s);
    // Bad numbers are refused by name.
    strict.settle.max_s = 1.0;
    let err = run_builtin(&strict, |_| {}).unwrap_err();
    assert!(err.to_string().contains("maximum settle"), "{err}");
}
