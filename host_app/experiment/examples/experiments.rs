//! Runs the Sec. V experiments on every plant file and prints a Markdown table:
//! `cargo run --release -p pamrig-experiment --example experiments [-- --calibrated]`; with
//! `--calibrated` each run's plant is first calibrated (`pamrig calibrate`) and the
//! controller gets the fitted nominal model.
#![allow(clippy::unwrap_used, clippy::print_stdout, missing_docs)]
use std::sync::atomic::AtomicBool;

use pamrig_control::config::{ControllerConfig, ControllerKind};
use pamrig_control::nominal_file::NominalFile;
use pamrig_control::trajectory::Trajectory;
use pamrig_experiment::calibrate::{CalibrationSpec, calibrate_on};
use pamrig_experiment::runner::{RunSpec, run_builtin};
use pamrig_session::BuiltinRig;
use pamrig_sim::PlantFile;

/// The nominal model `pamrig calibrate` fits on `plant`.
fn calibration(plant: &PlantFile) -> NominalFile {
    let spec = CalibrationSpec::new(plant.nominal.clone(), ControllerConfig::paper().unwrap());
    let link = BuiltinRig::new(plant, spec.sync_period_s);
    let cal = calibrate_on(&spec, Box::new(link), &AtomicBool::new(false), |_| {}).unwrap();
    cal.nominal_file(&plant.nominal, "experiments")
}

fn plant(name: &str) -> PlantFile {
    let path = format!(
        "{}/../../sim/plants/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    PlantFile::load(std::path::Path::new(&path)).unwrap()
}

fn sine(period_s: f64) -> Trajectory {
    Trajectory::Sine {
        amplitude_rad: [3f64.to_radians(), 5f64.to_radians()],
        period_s,
        phase_rad: [0.0, 0.0],
        start_ramp_s: pamrig_control::trajectory::DEFAULT_START_RAMP_S,
    }
}

fn main() {
    let calibrated = std::env::args().any(|a| a == "--calibrated");
    let step = Trajectory::SmoothStep {
        from_rad: [0.0, 0.0],
        to_rad: [3f64.to_radians(), 5f64.to_radians()],
        start_s: 1.0,
        duration_s: 3.0,
    };
    let mut cases: Vec<(String, ControllerKind, Trajectory, PlantFile, f64)> = Vec::new();
    for name in ["ideal", "variant_a", "variant_b", "high_friction"] {
        for kind in [ControllerKind::Diarc, ControllerKind::Darc] {
            cases.push((
                format!("{name} sine 15 s"),
                kind,
                sine(15.0),
                plant(name),
                60.0,
            ));
        }
        if name == "high_friction" {
            continue;
        }
        let mut low = plant(name);
        low.truth.air.supply_pa_gauge = 0.39e6;
        low.nominal.air.supply_pa_gauge = 0.39e6;
        cases.push((
            format!("{name} sine 15 s, 0.39 MPa"),
            ControllerKind::Diarc,
            sine(15.0),
            low,
            60.0,
        ));
        cases.push((
            format!("{name} smooth step"),
            ControllerKind::Diarc,
            step,
            plant(name),
            10.0,
        ));
        cases.push((
            format!("{name} varying sine"),
            ControllerKind::Diarc,
            Trajectory::paper_varying(),
            plant(name),
            60.0,
        ));
    }
    cases.push((
        "mhe4 sine 5 s".into(),
        ControllerKind::Diarc,
        sine(5.0),
        plant("mhe4"),
        30.0,
    ));
    println!("| run | controller | L2[e] (°) | e_M (°) | e_F (°) | c_u | max p (kPa) |");
    println!("|---|---|---|---|---|---|---|");
    // Each 15 s sine also with β̂ frozen at the nominal model: DIARC without its indirect
    // half, which is also DARC without adaptation (the same controller).
    let with_baselines = cases.into_iter().flat_map(|case| {
        let baseline = case.1 == ControllerKind::Diarc
            && case.0.contains("sine 15 s")
            && !case.0.contains("MPa");
        let nominal = calibrated.then(|| calibration(&case.3));
        let mut off = RunSpec::paper(case.1, case.2, case.3.clone(), case.4).unwrap();
        off.config.diarc.freeze = true;
        off.nominal.clone_from(&nominal);
        let mut on = RunSpec::paper(case.1, case.2, case.3, case.4).unwrap();
        on.nominal = nominal;
        let label = match case.1 {
            ControllerKind::Diarc => "DIARC",
            ControllerKind::Darc => "DARC",
        };
        let mut runs = vec![(case.0.clone(), label, on)];
        if baseline {
            runs.push((case.0, "β̂ frozen (= DARC without adaptation)", off));
        }
        runs
    });
    for (what, controller, spec) in with_baselines {
        let r = run_builtin(&spec, |_| {}).unwrap();
        let i = &r.indexes;
        println!(
            "| {what} | {controller} | {:.4}, {:.4} | {:.4}, {:.4} | {:.4}, {:.4} | {:.2}, {:.2}, {:.2} | {:.0} |",
            i.l2_e_deg[0],
            i.l2_e_deg[1],
            i.e_m_deg[0],
            i.e_m_deg[1],
            i.e_f_deg[0],
            i.e_f_deg[1],
            i.c_u[0],
            i.c_u[1],
            i.c_u[2],
            r.max_pressure_pa * 1e-3
        );
    }
}
