//! The nodes' ADC oversampling against c_u and the tracking errors, as a Markdown table:
//! `cargo run --release -p pamrig-experiment --example adc_oversampling [-- PLANT.toml PERIOD_S DURATION_S N...]`.
//!
//! Without arguments: DIARC on the default plant, the paper's 3°/5° sine of
//! 15 s for 60 s, N = 1, 4, 16, 64 conversions per reading. The plant's
//! noise per conversion stays as its file says; only the nodes' firmware
//! setting changes.
#![allow(clippy::unwrap_used, clippy::print_stdout, missing_docs)]
use pamrig_control::config::ControllerKind;
use pamrig_control::trajectory::Trajectory;
use pamrig_experiment::runner::{RunSpec, run_on};
use pamrig_session::BuiltinRig;
use pamrig_sim::PlantFile;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let plant_path = args
        .first()
        .cloned()
        .unwrap_or_else(|| format!("{}/../../sim/plants/ideal.toml", env!("CARGO_MANIFEST_DIR")));
    let period_s: f64 = args.get(1).map_or(15.0, |a| a.parse().unwrap());
    let duration_s: f64 = args.get(2).map_or(60.0, |a| a.parse().unwrap());
    let counts: Vec<u16> = if args.len() > 3 {
        args[3..].iter().map(|a| a.parse().unwrap()).collect()
    } else {
        vec![1, 4, 16, 64]
    };
    let plant = PlantFile::load(std::path::Path::new(&plant_path)).unwrap();
    println!("| N | L2[e] (°) | e_M (°) | e_F (°) | L2[u] | c_u |");
    println!("|---|---|---|---|---|---|");
    for n in counts {
        let trajectory = Trajectory::Sine {
            amplitude_rad: [3f64.to_radians(), 5f64.to_radians()],
            period_s,
            phase_rad: [0.0, 0.0],
            start_ramp_s: pamrig_control::trajectory::DEFAULT_START_RAMP_S,
        };
        let spec =
            RunSpec::paper(ControllerKind::Diarc, trajectory, plant.clone(), duration_s).unwrap();
        let link = BuiltinRig::new(&spec.plant, spec.sync_period_s);
        link.handle()
            .with_mut(|rig| rig.reconfigure_nodes(|c| c.adc_oversampling = n));
        let r = run_on(&spec, link.into(), None, |_| {}).unwrap();
        let i = &r.indexes;
        println!(
            "| {n} | {:.4}, {:.4} | {:.4}, {:.4} | {:.4}, {:.4} | {:.3}, {:.3}, {:.3} | {:.3}, {:.3}, {:.3} |",
            i.l2_e_deg[0],
            i.l2_e_deg[1],
            i.e_m_deg[0],
            i.e_m_deg[1],
            i.e_f_deg[0],
            i.e_f_deg[1],
            i.l2_u[0],
            i.l2_u[1],
            i.l2_u[2],
            i.c_u[0],
            i.c_u[1],
            i.c_u[2],
        );
    }
}
