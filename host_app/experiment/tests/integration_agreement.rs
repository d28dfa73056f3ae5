//! The realistic plant's error-controlled integration (`"ros2_adaptive"`)
//! against the fixed-step ROS2 it replaces as the default: the same 60 s
//! closed-loop sine, the same seeds, every Table I index within a stated
//! tolerance (docs/realistic-plant.md, "Speed", has the table).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::print_stderr
)]

use pamrig_control::config::ControllerKind;
use pamrig_control::indexes::Indexes;
use pamrig_control::trajectory::Trajectory;
use pamrig_experiment::runner::{RunSpec, run_on};
use pamrig_session::BuiltinRig;
use pamrig_sim::PlantFile;
use pamrig_sim::params::{Method, Oversampling};

/// The Table I indexes of DIARC on the paper's sine on the named plant
/// integrated by `method`, and the plant's integration steps.
fn indexes(name: &str, method: Method, seconds: f64) -> (Indexes, u64) {
    let path = format!(
        "{}/../../sim/plants/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut plant = PlantFile::load(std::path::Path::new(&path)).unwrap();
    plant.truth.integration.method = method;
    // Each conversion drawn on its own, so both runs draw the same noise:
    // a reading drawn from its distribution takes a number of random
    // numbers that depends on the value read, and the two runs' streams
    // would part at their first different reading (another noise
    // realisation moves e_F by more than the integrator does).
    plant.truth.sensors.oversampling = Oversampling::Conversions;
    let spec = RunSpec::paper(
        ControllerKind::Diarc,
        Trajectory::paper_sine(),
        plant,
        seconds,
    )
    .unwrap();
    let link = BuiltinRig::new(&spec.plant, spec.sync_period_s);
    let handle = link.handle();
    let result = run_on(&spec, link.into(), None, |_| {}).unwrap();
    let steps = handle.with_mut(|rig| rig.plant().integration_steps());
    (result.indexes, steps)
}

/// Each index of `fast` against `reference`: (name, fast, reference, signed relative difference).
fn compare(fast: &Indexes, reference: &Indexes) -> Vec<(String, f64, f64, f64)> {
    let mut rows = Vec::new();
    let mut add = |name: &str, a: &[f64], b: &[f64]| {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            rows.push((format!("{name}[{i}]"), *x, *y, (x - y) / y.abs().max(1e-12)));
        }
    };
    add("L2[e] deg", &fast.l2_e_deg, &reference.l2_e_deg);
    add("e_M deg", &fast.e_m_deg, &reference.e_m_deg);
    add("e_F deg", &fast.e_f_deg, &reference.e_f_deg);
    add("L2[u]", &fast.l2_u, &reference.l2_u);
    add("L2[du]", &fast.l2_du, &reference.l2_du);
    add("c_u", &fast.c_u, &reference.c_u);
    rows
}

/// The stated tolerance: every index within 10 % of the fixed-step run's.
/// The closed loop amplifies any difference of its valve edges: the same
/// fixed-step run started 1 Pa higher in every chamber, or integrated at
/// 50 µs, moves L2[e] by up to 7 % and 9 % (docs/realistic-plant.md); the
/// seed alone moves it by up to 22 %.
const TOLERANCE: f64 = 0.10;

#[test]
fn the_adaptive_integration_gives_the_fixed_steps_indexes_on_a_60_s_sine() {
    let (reference, fixed_steps) = indexes("realistic", Method::Ros2, 60.0);
    let (fast, fast_steps) = indexes("realistic", Method::Ros2Adaptive, 60.0);
    eprintln!(
        "integration steps: adaptive {fast_steps}, fixed {fixed_steps} ({:.3} of them)",
        fast_steps as f64 / fixed_steps as f64
    );
    assert_eq!(fast.samples, reference.samples);
    let rows = compare(&fast, &reference);
    let mut worst = 0.0_f64;
    for (name, a, b, rel) in &rows {
        eprintln!(
            "{name:12} adaptive {a:.5}  fixed {b:.5}  {:+.2} %",
            rel * 100.0
        );
        worst = worst.max(rel.abs());
    }
    for (name, a, b, rel) in &rows {
        assert!(
            rel.abs() <= TOLERANCE,
            "{name}: adaptive {a} against fixed {b} ({:.1} %)",
            rel * 100.0
        );
    }
    eprintln!("worst relative difference {:.2} %", worst * 100.0);
}
