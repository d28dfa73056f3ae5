//! The Sec. V experiments on the built-in rig (lockstep, measured posture), against the paper's
//! hardware figures where this rig meets them and against its own measured level where it does
//! not (docs/experiments.md lists both; a regression past the measured level
//! fails). Every run is also made on plants the controller was not tuned on.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;
use std::sync::{Mutex, OnceLock};

use pamrig_control::config::{ControllerConfig, ControllerKind, FrictionVelocity};
use pamrig_control::nominal_file::NominalFile;
use pamrig_control::trajectory::Trajectory;
use pamrig_experiment::calibrate::{CalibrationSpec, calibrate_on};
use pamrig_experiment::runner::{RunResult, RunSpec, run_builtin};
use pamrig_session::BuiltinRig;
use pamrig_sim::PlantFile;
use pamrig_sim::faults::FaultSpec;

const PLANTS: [&str; 3] = ["ideal", "variant_a", "variant_b"];
const PLANTS_AND_HIGH_FRICTION: [&str; 4] = ["ideal", "variant_a", "variant_b", "high_friction"];

fn plant(name: &str) -> PlantFile {
    let path = format!(
        "{}/../../sim/plants/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    PlantFile::load(std::path::Path::new(&path)).unwrap()
}

/// `pamrig calibrate` of the named plant (with the library, once per plant per test process).
fn calibrated(name: &str) -> NominalFile {
    static DONE: OnceLock<Mutex<BTreeMap<String, NominalFile>>> = OnceLock::new();
    let done = DONE.get_or_init(|| Mutex::new(BTreeMap::new()));
    if let Some(file) = done.lock().unwrap().get(name) {
        return file.clone();
    }
    let p = plant(name);
    let cal_spec = CalibrationSpec::new(p.nominal.clone(), ControllerConfig::paper().unwrap());
    let link = BuiltinRig::new(&p, cal_spec.sync_period_s);
    let cal = calibrate_on(&cal_spec, Box::new(link), &AtomicBool::new(false), |_| {}).unwrap();
    let file = cal.nominal_file(&p.nominal, name);
    done.lock().unwrap().insert(name.to_owned(), file.clone());
    file
}

/// A run on the named plant with the nominal model `pamrig calibrate` fitted there.
fn spec_calibrated(trajectory: Trajectory, name: &str, duration_s: f64) -> RunSpec {
    let mut s = spec(ControllerKind::Diarc, trajectory, plant(name), duration_s);
    s.nominal = Some(calibrated(name));
    s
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
        start_ramp_s: pamrig_control::trajectory::DEFAULT_START_RAMP_S,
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

/// DIARC with its estimator against the same controller with β̂ frozen at the nominal model.
fn frozen(spec: &RunSpec) -> RunSpec {
    let mut s = spec.clone();
    s.config.diarc.freeze = true;
    s
}

/// 3°/5°, 15 s, 60 s, on every plant (the shipped ones and one with 1.6× the default's
/// friction), with the plant file's own, uncalibrated `[nominal]`: what the estimator learns.
///
/// Met, asserted: the paper's DIARC L2[e] ≤ (0.0514, 0.0842) and e_F ≤ (0.1133, 0.2215);
/// the estimator beats the same controller with β̂ frozen on L2[e] and e_F, both axes (e.g.
/// high-friction plant L2[e] (0.034, 0.057)° against (0.061, 0.149)°).
///
/// Not met, held at the measured level: e_M ≤ (0.1406, 0.2477) on variant B and the
/// high-friction plant (measured (0.174, 0.177)° and (0.160, 0.197)°: the stick-slip when the
/// sine's velocity steps at t = 0, the hold before it having settled), and with it "beats
/// frozen" on e_M, where the estimator is up to 41 % above frozen (variant B θx 0.174 vs
/// 0.124°); the estimates' motion over the last period (≤ 10 % of the bound range asked;
/// measured 8–15 %; after calibration it is met, see below).
#[test]
fn sine_15_s_the_estimator_learns_on_every_plant() {
    for name in PLANTS_AND_HIGH_FRICTION {
        let s = spec(ControllerKind::Diarc, paper_sine(15.0), plant(name), 60.0);
        let learning = run(&s);
        let held = run(&frozen(&s));
        let (d, f) = (&learning.indexes, &held.indexes);
        below(&format!("{name} DIARC L2[e]"), d.l2_e_deg, [0.0514, 0.0842]);
        below(&format!("{name} DIARC e_F"), d.e_f_deg, [0.1133, 0.2215]);
        below(&format!("{name} DIARC e_M"), d.e_m_deg, [0.22, 0.28]);
        // c_u of the duty command (64-fold oversampled transducers), measured up to
        // (0.177, 0.172, 0.106): ṗ_dc by the chain rule carries the posture filter's θ̈ into the
        // duty (with the filtered ṗ_dc it was up to (0.15, 0.13, 0.09)).
        assert!(
            d.c_u[0] <= 0.21 && d.c_u[1] <= 0.21 && d.c_u[2] <= 0.13,
            "{name} c_u {:?}",
            d.c_u
        );
        for axis in 0..2 {
            for (what, a, b) in [
                ("L2[e]", d.l2_e_deg, f.l2_e_deg),
                ("e_F", d.e_f_deg, f.e_f_deg),
            ] {
                assert!(
                    a[axis] < b[axis],
                    "{name}: {what}[{axis}] {:.4} learning, not below {:.4} frozen",
                    a[axis],
                    b[axis]
                );
            }
            assert!(
                d.e_m_deg[axis] <= 1.5 * f.e_m_deg[axis],
                "{name}: e_M[{axis}] {:.4} learning vs {:.4} frozen",
                d.e_m_deg[axis],
                f.e_m_deg[axis]
            );
        }
        let gate = learning.beta.gate_open_fraction.unwrap();
        assert!(
            gate > 0.9,
            "{name}: the estimator moved in {gate:.2} of the samples"
        );
        let worst = learning.beta.largest_final_period_motion();
        assert!(
            worst <= 0.2,
            "{name}: β̂ moved {worst:.2} of its range over the last period"
        );
        assert_eq!(held.beta.last, [0.0; 8], "{name}: frozen means frozen");
    }
}

/// The same runs after `pamrig calibrate` on each plant, as the paper runs them ("the offline
/// estimated contractive forces … are regarded as the theoretical").
///
/// Met, asserted: L2[e] ≤ (0.0514, 0.0842) and e_F ≤ (0.1133, 0.2215) on every plant (default
/// (0.019, 0.014)° and (0.051, 0.042)°); the estimates settle: over the last period each moves
/// by at most 10 % of its box (measured 2–4 %).
///
/// Not met: e_M (measured up to (0.34, 0.36)°, the start's stick-slip as above), and "the
/// estimator beats β̂ frozen": after the calibration there is little left for it to learn,
/// and it is within 15 % of frozen on L2[e] either way (default (0.0186, 0.0138)° against
/// (0.0196, 0.0139)°), which is held.
#[test]
fn after_calibration_the_papers_l2_and_e_f_are_met_and_the_estimates_settle() {
    for name in PLANTS_AND_HIGH_FRICTION {
        let s = spec_calibrated(paper_sine(15.0), name, 60.0);
        let learning = run(&s);
        let held = run(&frozen(&s));
        let (d, f) = (&learning.indexes, &held.indexes);
        below(
            &format!("{name} calibrated L2[e]"),
            d.l2_e_deg,
            [0.0514, 0.0842],
        );
        below(
            &format!("{name} calibrated e_F"),
            d.e_f_deg,
            [0.1133, 0.2215],
        );
        below(&format!("{name} calibrated e_M"), d.e_m_deg, [0.42, 0.45]);
        for axis in 0..2 {
            assert!(
                d.l2_e_deg[axis] <= 1.15 * f.l2_e_deg[axis],
                "{name}: L2[e][{axis}] {:.4} learning vs {:.4} frozen",
                d.l2_e_deg[axis],
                f.l2_e_deg[axis]
            );
        }
        let worst = learning.beta.largest_final_period_motion();
        assert!(
            worst <= 0.1,
            "{name}: β̂ moved {worst:.2} of its range over the last period"
        );
    }
}

/// DARC's gradient law, scaled by the same prior, helps: L2[e] below DARC without adaptation
/// on every plant. DIARC against DARC is close (docs/experiments.md): not asserted either way.
#[test]
fn darc_adaptation_helps() {
    for name in PLANTS_AND_HIGH_FRICTION {
        let s = spec(ControllerKind::Darc, paper_sine(15.0), plant(name), 60.0);
        let on = run(&s).indexes;
        let mut off = s.clone();
        off.config.darc.gamma_si = [0.0; 6];
        let off = run(&off).indexes;
        for axis in 0..2 {
            assert!(
                on.l2_e_deg[axis] < off.l2_e_deg[axis],
                "{name}: DARC L2[e][{axis}] {:.4} adapting, not below {:.4} without",
                on.l2_e_deg[axis],
                off.l2_e_deg[axis]
            );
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

/// Dither on length transducer 1 for 1 s at 55 s of the calibrated plant `name`'s 75 s sine:
/// the largest |e| over 61–75 s with the dither, the same without it, and the largest during
/// the dither, degrees.
fn dither_recovery(name: &str) -> (f64, f64, f64) {
    // The largest |e| of a trace between two trajectory times, degrees.
    fn band(r: &RunResult, from: f64, to: f64) -> f64 {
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
    }
    let mut calm = spec_calibrated(paper_sine(15.0), name, 75.0);
    calm.trace_every = 1;
    let mut dithered = calm.clone();
    let calm = run(&calm);
    // Plant time = trajectory time + the settle, the same in both runs
    // up to the dither: the dither is at 55..56 s of the trajectory.
    let start_s = calm.settle_s + 55.0;
    dithered.plant.faults.push(FaultSpec::LengthDither {
        muscle: 1,
        start_s,
        end_s: start_s + 1.0,
        amplitude_m: 5e-4,
        frequency_hz: 50.0,
    });
    let dithered = run(&dithered);
    let (after, reference, during) = (
        band(&dithered, 61.0, 75.0),
        band(&calm, 61.0, 75.0),
        band(&dithered, 55.0, 56.0),
    );
    eprintln!("{name}: after {after:.4} reference {reference:.4} during {during:.4}");
    (after, reference, during)
}

/// Dither on length transducer 1 for 1 s at 55 s, after calibration: from 5 s after it ends
/// the largest error is what the same run without the dither has, within 25 % (measured:
/// default 0.045 against 0.039°, variant B 0.067 against 0.073°), so no oscillation is left
/// and the estimator has recovered from the corrupted samples. Met there; not on variant A
/// (0.048 against 0.034°, held at 1.5×: no oscillation, the estimator still relearning).
#[test]
fn the_error_returns_to_its_band_after_dither() {
    for name in PLANTS {
        let (after, reference, during) = dither_recovery(name);
        // Variant A is held at its measured level (0.048 against 0.034°).
        let allowed = if name == "variant_a" { 1.5 } else { 1.25 };
        assert!(
            after <= allowed * reference,
            "{name}: |e| {after:.3} deg from 5 s after the dither vs {reference:.3} without it (during {during:.3})"
        );
    }
}

/// The same on the realistic plants after calibration, met (measured after / without:
/// realistic 0.390 / 0.511°, realistic_b 0.238 / 0.467°, realistic_mhe4 0.284 / 0.419°: the
/// band there is the reversals' stick-slip, which the dither does not make worse).
#[test]
fn on_the_realistic_plants_the_error_returns_to_its_band_after_dither() {
    for name in REALISTIC {
        let (after, reference, during) = dither_recovery(name);
        assert!(
            after <= 1.25 * reference,
            "{name}: |e| {after:.3} deg from 5 s after the dither vs {reference:.3} without it (during {during:.3})"
        );
    }
}

/// Smooth step to (3°, 5°) after calibration: the paper's steady-state |e| ≤ 0.011° (the
/// sensors' resolution) is met on every plant (measured (0.0041, 0.0037)° default, (0.0045,
/// 0.0037)° variant A, (0.0037, 0.0031)° variant B). With the uncalibrated model the estimator
/// learns the static force errors as it holds and the default plant's θy stays at 0.018°.
#[test]
fn a_smooth_step_settles() {
    for name in PLANTS {
        let step = Trajectory::SmoothStep {
            from_rad: [0.0, 0.0],
            to_rad: [3f64.to_radians(), 5f64.to_radians()],
            start_s: 1.0,
            duration_s: 3.0,
        };
        let r = run(&spec_calibrated(step, name, 10.0)).indexes;
        // e_F of a run without a period is over its last tenth: the last second, 6 s after the step.
        below(&format!("{name} steady state"), r.e_f_deg, [0.011, 0.011]);
    }
}

/// The Sec. V-D time-varying sine after calibration: the paper's e_M ≤ (0.42, 0.39) is met on
/// every plant (measured (0.30, 0.17)° default, (0.16, 0.26)° variant A, (0.16, 0.27)°
/// variant B).
#[test]
fn the_varying_sine_is_followed() {
    for name in PLANTS {
        let r = run(&spec_calibrated(Trajectory::paper_varying(), name, 60.0));
        below(&format!("{name} e_M"), r.indexes.e_m_deg, [0.42, 0.39]);
    }
}

/// 5 s period with MHE4-size valves, 30 s, the plant's `[nominal]`: the paper's e_F ≤ (0.2261,
/// 0.2897) is met (measured (0.157, 0.221)°), and c_u of the duty command is near the paper's
/// 0.1 (0.121, 0.102, 0.080 with ṗ_dc by the chain rule; 0.100, 0.085, 0.061 with the filtered
/// one), held at 0.14. After calibration e_F is (0.303, 0.290)°, above the
/// paper's figure (docs/experiments.md).
#[test]
fn a_5_s_sine_with_larger_valves() {
    let s = spec(ControllerKind::Diarc, paper_sine(5.0), plant("mhe4"), 30.0);
    let r = run(&s);
    below("MHE4 e_F", r.indexes.e_f_deg, [0.2261, 0.2897]);
    assert!(
        r.indexes.c_u.iter().all(|c| *c <= 0.14),
        "MHE4 c_u {:?}",
        r.indexes.c_u
    );
    // With the model's friction at the measured rate the learned friction makes the loop chatter.
    let mut measured = s.clone();
    measured.config.gains.friction_velocity = FrictionVelocity::Measured;
    let worse = run(&measured);
    assert!(worse.indexes.l2_e_deg[1] > r.indexes.l2_e_deg[1]);
}

const REALISTIC: [&str; 3] = ["realistic", "realistic_b", "realistic_mhe4"];

/// The Sec. V runs on the realistic plants (sim/plants/realistic*.toml: effects from published
/// measurements, outside the controller's model family), after `pamrig calibrate`, 15 s sine,
/// 60 s. docs/realistic-plant.md has every figure; the README says which paper figures these
/// plants do not reach and what costs them.
///
/// Met, asserted: the pressure stays ≤ 0.6 MPa (every run); at a 0.39 MPa supply L2[e] is
/// within 25 % of 0.5 MPa's (measured ratios 0.77–1.23); DARC's adaptation beats its frozen
/// self (γ = 0) on L2[e], both axes (measured 5–39 % lower).
///
/// Not met, held near the measured level so that a regression fails: the paper's L2[e] ≤
/// (0.0514, 0.0842)° (measured (0.086, 0.159)°, (0.099, 0.133)°, (0.096, 0.137)°), e_M and e_F;
/// DIARC beating DARC (DIARC/DARC 0.91–1.47 against the paper's 0.56, 0.43).
#[test]
fn on_the_realistic_plants_after_calibration() {
    // Measured L2[e] of calibrated DIARC, degrees, per plant, since the
    // oversampled readings are drawn from their distribution (before:
    // (0.1025, 0.1316), (0.1067, 0.1085), (0.0911, 0.1468): another noise
    // realisation of the same statistics; the seed alone moves θy by 13 %).
    let measured = [[0.0858, 0.1586], [0.0986, 0.1333], [0.0963, 0.1373]];
    for (name, level) in REALISTIC.into_iter().zip(measured) {
        let s = spec_calibrated(paper_sine(15.0), name, 60.0);
        let diarc = run(&s).indexes;
        eprintln!("{name}: calibrated DIARC L2[e] {:?}°", diarc.l2_e_deg);
        below(
            &format!("{name} calibrated DIARC L2[e] (1.15 x measured)"),
            diarc.l2_e_deg,
            level.map(|l| 1.15 * l),
        );
        let mut low = s.clone();
        low.set_supply_mpa(0.39).unwrap();
        let low = run(&low).indexes;
        let mut darc = s.clone();
        darc.controller = ControllerKind::Darc;
        let adapting = run(&darc).indexes;
        darc.config.darc.gamma_si = [0.0; 6];
        let held = run(&darc).indexes;
        for axis in 0..2 {
            let ratio = low.l2_e_deg[axis] / diarc.l2_e_deg[axis];
            assert!(
                (0.75..=1.25).contains(&ratio),
                "{name} axis {axis}: L2[e] {:.4} at 0.39 MPa vs {:.4} at 0.5 MPa",
                low.l2_e_deg[axis],
                diarc.l2_e_deg[axis]
            );
            assert!(
                adapting.l2_e_deg[axis] < held.l2_e_deg[axis],
                "{name}: DARC L2[e][{axis}] {:.4} adapting, not below {:.4} frozen",
                adapting.l2_e_deg[axis],
                held.l2_e_deg[axis]
            );
        }
    }
}
