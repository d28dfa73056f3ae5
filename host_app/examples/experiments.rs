//! Runs the Sec. V experiments on every plant file and prints a Markdown table:
//! `cargo run --release -p pamrig --example experiments`.
#![allow(clippy::unwrap_used, clippy::print_stdout, missing_docs)]
use pamrig::control::config::ControllerKind;
use pamrig::control::trajectory::Trajectory;
use pamrig::runner::{RunSpec, run_builtin};
use pamrig_sim::PlantFile;

fn plant(name: &str) -> PlantFile {
    let path = format!("{}/../sim/plants/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    PlantFile::load(std::path::Path::new(&path)).unwrap()
}

fn sine(period_s: f64) -> Trajectory {
    Trajectory::Sine {
        amplitude_rad: [3f64.to_radians(), 5f64.to_radians()],
        period_s,
        phase_rad: [0.0, 0.0],
    }
}

fn main() {
    let step = Trajectory::SmoothStep {
        from_rad: [0.0, 0.0],
        to_rad: [3f64.to_radians(), 5f64.to_radians()],
        start_s: 1.0,
        duration_s: 3.0,
    };
    let mut cases: Vec<(String, ControllerKind, Trajectory, PlantFile, f64)> = Vec::new();
    for name in ["default", "variant_a", "variant_b"] {
        for kind in [ControllerKind::Diarc, ControllerKind::Darc] {
            cases.push((
                format!("{name} sine 15 s"),
                kind,
                sine(15.0),
                plant(name),
                60.0,
            ));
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
    for (what, kind, trajectory, plant, duration_s) in cases {
        let spec = RunSpec::paper(kind, trajectory, plant, duration_s).unwrap();
        let r = run_builtin(&spec, |_| {}).unwrap();
        let i = &r.indexes;
        println!(
            "| {what} | {kind:?} | {:.4}, {:.4} | {:.4}, {:.4} | {:.4}, {:.4} | {:.2}, {:.2}, {:.2} | {:.0} |",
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
