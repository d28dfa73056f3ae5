//! The Sec. V experiments on the built-in rig (lockstep, measured posture), against the paper's
//! hardware figures where this rig meets them and against its own measured level where it does
//! not (README, "Closed-loop experiments", lists both; a regression past the measured level
//! fails). Every run is also made on plants the controller was not tuned on.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig::control::config::{ControllerKind, FrictionVelocity};
use pamrig::control::trajectory::Trajectory;
use pamrig::runner::{RunResult, RunSpec, run_builtin};
use pamrig_sim::PlantFile;
use pamrig_sim::faults::FaultSpec;

const PLANTS: [&str; 3] = ["default", "variant_a", "variant_b"];

fn plant(name: &str) -> PlantFile {
    let path = format!("{}/../sim/plants/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    PlantFile::load(std::path::Path::new(&path)).unwrap()
}

fn spec(
    controller: ControllerKind,
    trajectory: Trajectory,
    plant: PlantFile,
    duration_s: f64,
) -> RunSpec {
    RunSpec::paper(controller, trajectory, plant, duration_s).unwrap()
}

fn run(spec: &RunSpec) -> RunResult {
    let r = run_builtin(spec, |_| {}).unwrap();
    assert!(r.faults.is_empty(), "{:?}", r.faults);
    assert_eq!(r.missed_samples, 0);
    assert!(
        r.max_pressure_pa <= 600e3,
        "pressure {:.0} Pa above 0.6 MPa gauge",
        r.max_pressure_pa
    );
    r
}

fn paper_sine(period_s: f64) -> Trajectory {
    Trajectory::Sine {
        amplitude_rad: [3f64.to_radians(), 5f64.to_radians()],
        period_s,
        phase_rad: [0.0, 0.0],
    }
}

fn below(what: &str, got: [f64; 2], bound: [f64; 2]) {
    assert!(
        got[0] <= bound[0] && got[1] <= bound[1],
        "{what}: ({:.4}, {:.4}) deg above ({:.4}, {:.4})",
        got[0],
        got[1],
        bound[0],
        bound[1]
    );
}

/// 3°/5°, 15 s, 60 s. The paper's DIARC: L2[e] ≤ (0.0514, 0.0842) — met on the default plant
/// (0.031, 0.069) and asserted there; e_M ≤ (0.1406, 0.2477), e_F ≤ (0.1133, 0.2215) — not met
/// (default plant: e_M (0.26, 0.32), e_F (0.103, 0.249)); c_u ≤ 0.1 of the duty command, with
/// the nodes' 64-fold ADC oversampling — met on valve 3 (0.082, 0.075, 0.078 on the default
/// plant and variants A, B) and asserted there, not on valves 1 and 2 (default (0.132, 0.116),
/// variant A (0.107, 0.119), variant B (0.140, 0.130)), held at 0.18 (the largest, 0.140, plus
/// 30 %). This holds the measured levels on every plant with a margin, and that DIARC beats
/// DARC on every error index, as in the paper.
#[test]
fn sine_15_s_diarc_beats_darc_on_every_plant() {
    for name in PLANTS {
        let diarc = run(&spec(
            ControllerKind::Diarc,
            paper_sine(15.0),
            plant(name),
            60.0,
        ))
        .indexes;
        let darc = run(&spec(
            ControllerKind::Darc,
            paper_sine(15.0),
            plant(name),
            60.0,
        ))
        .indexes;
        if name == "default" {
            below("default DIARC L2[e]", diarc.l2_e_deg, [0.0514, 0.0842]);
        }
        below(&format!("{name} DIARC L2[e]"), diarc.l2_e_deg, [0.1, 0.11]);
        below(&format!("{name} DIARC e_M"), diarc.e_m_deg, [0.5, 0.45]);
        below(&format!("{name} DIARC e_F"), diarc.e_f_deg, [0.35, 0.4]);
        assert!(
            diarc.c_u[0] <= 0.18 && diarc.c_u[1] <= 0.18 && diarc.c_u[2] <= 0.1,
            "{name} c_u {:?}",
            diarc.c_u
        );
        for (what, d, b) in [
            ("L2[e]", diarc.l2_e_deg, darc.l2_e_deg),
            ("e_M", diarc.e_m_deg, darc.e_m_deg),
            ("e_F", diarc.e_f_deg, darc.e_f_deg),
        ] {
            for axis in 0..2 {
                assert!(
                    d[axis] < b[axis],
                    "{name}: DIARC {what}[{axis}] {:.4} not below DARC {:.4}",
                    d[axis],
                    b[axis]
                );
            }
        }
    }
}

/// Supply 0.39 MPa: L2[e] within 25 % of the 0.5 MPa run (met).
#[test]
fn a_lower_supply_costs_at_most_a_quarter_of_l2() {
    for name in PLANTS {
        let full = run(&spec(
            ControllerKind::Diarc,
            paper_sine(15.0),
            plant(name),
            60.0,
        ))
        .indexes;
        let mut low = plant(name);
        low.truth.air.supply_pa_gauge = 0.39e6;
        low.nominal.air.supply_pa_gauge = 0.39e6;
        let low = run(&spec(ControllerKind::Diarc, paper_sine(15.0), low, 60.0)).indexes;
        for axis in 0..2 {
            let ratio = low.l2_e_deg[axis] / full.l2_e_deg[axis];
            assert!(
                (0.75..=1.25).contains(&ratio),
                "{name} axis {axis}: L2[e] {:.4} at 0.39 MPa vs {:.4} at 0.5 MPa",
                low.l2_e_deg[axis],
                full.l2_e_deg[axis]
            );
        }
    }
}

/// Dither on length transducer 1 for 1 s at 55 s: 5 s after it ends the error is back in the
/// band of the period before it, and it stays there (no sustained oscillation). Met.
#[test]
fn the_error_returns_to_its_band_after_dither() {
    for name in PLANTS {
        let mut p = plant(name);
        p.faults.push(FaultSpec::LengthDither {
            muscle: 1,
            start_s: 58.0,
            end_s: 59.0,
            amplitude_m: 5e-4,
            frequency_hz: 50.0,
        });
        let mut s = spec(ControllerKind::Diarc, paper_sine(15.0), p, 75.0);
        s.trace_every = 1;
        let r = run(&s);
        // Plant time = trajectory time + settle (3 s): the dither is at 55..56 s of the trajectory.
        let band = |from: f64, to: f64| {
            r.trace
                .iter()
                .filter(|row| row.t_s >= from && row.t_s < to)
                .map(|row| {
                    (0..2)
                        .map(|k| (row.theta[k] - row.theta_d[k]).abs())
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max)
                .to_degrees()
        };
        let before = band(40.0, 55.0);
        let during = band(55.0, 56.0);
        let after = band(61.0, 75.0);
        assert!(
            after <= 1.1 * before,
            "{name}: |e| {after:.3} deg from 5 s after the dither vs {before:.3} before (during {during:.3})"
        );
    }
}

/// Smooth step to (3°, 5°): the paper's steady-state |e| ≤ 0.011° (the sensors' resolution) is
/// met on the default plant (0.0075, 0.0062)° and on variant B (0.0094, 0.0069)° and asserted
/// there; not about θx on variant A (0.0121, 0.0109)°, held at 0.016°.
#[test]
fn a_smooth_step_settles() {
    for name in PLANTS {
        let step = Trajectory::SmoothStep {
            from_rad: [0.0, 0.0],
            to_rad: [3f64.to_radians(), 5f64.to_radians()],
            start_s: 1.0,
            duration_s: 3.0,
        };
        let r = run(&spec(ControllerKind::Diarc, step, plant(name), 10.0)).indexes;
        // e_F of a run without a period is over its last tenth: the last second, 6 s after the step.
        let bound = if name == "variant_a" {
            [0.016, 0.016]
        } else {
            [0.011, 0.011]
        };
        below(&format!("{name} steady state"), r.e_f_deg, bound);
    }
}

/// The Sec. V-D time-varying sine: the paper's e_M ≤ (0.42, 0.39) is met about θx on the
/// default plant and not about θy (default plant: (0.33, 0.46), variant A (0.43, 0.36)); this
/// holds the measured level.
#[test]
fn the_varying_sine_is_followed() {
    for name in PLANTS {
        let r = run(&spec(
            ControllerKind::Diarc,
            Trajectory::paper_varying(),
            plant(name),
            60.0,
        ));
        below(&format!("{name} e_M"), r.indexes.e_m_deg, [0.55, 0.6]);
    }
}

/// 5 s period with MHE4-size valves: the paper's e_F ≤ (0.2261, 0.2897) is not met (measured
/// (0.25, 0.43)); this holds the measured level. With the model's friction at the desired
/// velocity (`friction_velocity = "desired"`) θx meets it; θy does not. The paper's c_u ≤ 0.1
/// of the duty command is met (0.097, 0.079, 0.062) and asserted.
#[test]
fn a_5_s_sine_with_larger_valves() {
    let mut s = spec(ControllerKind::Diarc, paper_sine(5.0), plant("mhe4"), 30.0);
    let r = run(&s);
    below("MHE4 e_F", r.indexes.e_f_deg, [0.35, 0.6]);
    assert!(
        r.indexes.c_u.iter().all(|c| *c <= 0.1),
        "MHE4 c_u {:?}",
        r.indexes.c_u
    );
    s.config.gains.friction_velocity = FrictionVelocity::Desired;
    let r = run(&s);
    below(
        "MHE4 e_F, desired friction",
        r.indexes.e_f_deg,
        [0.2261, 0.5],
    );
}
