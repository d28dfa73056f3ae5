//! The nodes' duty once per PWM period (`duty_per_period`, SDO 2000:6)
//! against the duty at every tick, as Markdown tables:
//! `cargo run --release -p pamrig-experiment --example duty_per_period [-- PLANT.toml[:NOMINAL.toml] ...]`.
//!
//! 1. The closed loop: DIARC, the paper's 3°/5° sine of 15 s for 60 s, on
//!    each plant given (the default: `sim/plants/realistic.toml`), with the
//!    nominal file after the colon if one is given; Table I's indexes.
//! 2. The pressure loop's bandwidth: the platform locked level, every muscle
//!    asked for p_d = 200 kPa + 2 kPa · sin(2π f t), with ṗ_dc as the host
//!    would send it (feedforward) and with ṗ_dc = 0 (feedback alone); the
//!    gain |p/p_d| at f from the samples of the last four periods of six,
//!    and where it falls below −3 dB.
#![allow(clippy::unwrap_used, clippy::print_stdout, missing_docs)]
use std::f64::consts::TAU;

use pamrig_control::config::ControllerKind;
use pamrig_control::nominal_file::NominalFile;
use pamrig_control::trajectory::Trajectory;
use pamrig_experiment::runner::{RunSpec, run_on};
use pamrig_session::{BuiltinRig, PressureSetpoint, Session, Supervision};
use pamrig_sim::PlantFile;

fn main() {
    let root = format!("{}/../..", env!("CARGO_MANIFEST_DIR"));
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() {
        args.push(format!("{root}/sim/plants/realistic.toml"));
    }
    println!("| plant | duty | L2[e] (°) | e_M (°) | e_F (°) | L2[u] | L2[Δu] | c_u |");
    println!("|---|---|---|---|---|---|---|---|");
    for arg in &args {
        let (plant_path, nominal) = match arg.split_once(':') {
            Some((p, n)) => (p, Some(NominalFile::load(std::path::Path::new(n)).unwrap())),
            None => (arg.as_str(), None),
        };
        let plant = PlantFile::load(std::path::Path::new(plant_path)).unwrap();
        for per_period in [false, true] {
            let mut spec = RunSpec::paper(
                ControllerKind::Diarc,
                Trajectory::paper_sine(),
                plant.clone(),
                60.0,
            )
            .unwrap();
            spec.nominal.clone_from(&nominal);
            let link = BuiltinRig::new(&spec.plant, spec.sync_period_s);
            link.handle()
                .with_mut(|rig| rig.reconfigure_nodes(|c| c.duty_per_period = per_period));
            let r = run_on(&spec, link.into(), None, |_| {}).unwrap();
            let i = &r.indexes;
            let three = |v: [f64; 3]| format!("{:.3}, {:.3}, {:.3}", v[0], v[1], v[2]);
            println!(
                "| {}{} | {} | {:.4}, {:.4} | {:.4}, {:.4} | {:.4}, {:.4} | {} | {} | {} |",
                std::path::Path::new(plant_path)
                    .file_stem()
                    .unwrap()
                    .to_string_lossy(),
                if nominal.is_some() {
                    ", calibrated"
                } else {
                    ""
                },
                if per_period {
                    "per period"
                } else {
                    "every tick"
                },
                i.l2_e_deg[0],
                i.l2_e_deg[1],
                i.e_m_deg[0],
                i.e_m_deg[1],
                i.e_f_deg[0],
                i.e_f_deg[1],
                three(i.l2_u),
                three(i.l2_du),
                three(i.c_u),
            );
        }
    }
    println!();
    let plant = PlantFile::load(std::path::Path::new(
        args[0].split_once(':').map_or(args[0].as_str(), |(p, _)| p),
    ))
    .unwrap();
    let freqs = [0.25, 0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0];
    println!(
        "| duty | ṗ_dc | gain at {} Hz | −3 dB at |",
        freqs.map(|f| f.to_string()).join(", ")
    );
    println!("|---|---|---|---|");
    for per_period in [false, true] {
        for feedforward in [true, false] {
            let gains: Vec<f64> = freqs
                .iter()
                .map(|&f| pressure_gain(&plant, per_period, feedforward, f))
                .collect();
            let corner = gains.iter().position(|g| *g < 0.5f64.sqrt()).map_or(
                format!("> {} Hz", freqs[freqs.len() - 1]),
                |k| {
                    if k == 0 {
                        format!("< {} Hz", freqs[0])
                    } else {
                        // Log-linear interpolation between the two frequencies around it.
                        let (g0, g1) = (gains[k - 1].ln(), gains[k].ln());
                        let s = (0.5f64.sqrt().ln() - g0) / (g1 - g0);
                        format!(
                            "{:.2} Hz",
                            (freqs[k - 1].ln() + s * (freqs[k].ln() - freqs[k - 1].ln())).exp()
                        )
                    }
                },
            );
            println!(
                "| {} | {} | {} | {corner} |",
                if per_period {
                    "per period"
                } else {
                    "every tick"
                },
                if feedforward { "sent" } else { "0" },
                gains
                    .iter()
                    .map(|g| format!("{g:.3}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
}

/// |p/p_d| of muscle 1 at `freq_hz`, the platform locked.
fn pressure_gain(plant: &PlantFile, per_period: bool, feedforward: bool, freq_hz: f64) -> f64 {
    let sync_s = 0.002;
    let link = BuiltinRig::new(plant, sync_s);
    link.handle().with_mut(|rig| {
        rig.reconfigure_nodes(|c| c.duty_per_period = per_period);
        rig.plant_mut().lock_platform(true);
    });
    let mut session = Session::new(
        Box::new(link),
        Supervision {
            sync_period_s: sync_s,
            ..Supervision::default()
        },
    );
    session.boot(1.0).unwrap();
    session.start().unwrap();
    session.run();
    let (p0, amp, w) = (200e3, 2e3, TAU * freq_hz);
    // Two seconds at p0 first, then six periods of the sine.
    let hold = (2.0 / sync_s) as u64;
    let n = (6.0 / freq_hz / sync_s).round() as u64;
    let (mut c, mut s, mut count) = (0.0, 0.0, 0.0);
    for k in 0..hold + n {
        let t = if k < hold {
            0.0
        } else {
            (k - hold) as f64 * sync_s
        };
        let on = k >= hold;
        let mut sample = None;
        session
            .cycle_with(|_, samples| {
                sample = Some(f64::from(samples[0].pressure_pa));
                let p_d = p0 + if on { amp * (w * t).sin() } else { 0.0 };
                let p_dot = if on && feedforward {
                    amp * w * (w * t).cos()
                } else {
                    0.0
                };
                Some(
                    [PressureSetpoint {
                        p_d_pa: p_d,
                        p_dot_dc_pa_s: p_dot,
                        coupling_m3_s: 0.0,
                    }; 3],
                )
            })
            .unwrap();
        // The sample of cycle k answers the SYNC sent with the setpoint of k − 1.
        if let (Some(p), true) = (sample, k >= hold + n / 3) {
            let tp = t - sync_s;
            c += (p - p0) * (w * tp).cos();
            s += (p - p0) * (w * tp).sin();
            count += 1.0;
        }
    }
    2.0 * (c * c + s * s).sqrt() / count / amp
}
