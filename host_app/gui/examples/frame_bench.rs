//! What a GUI frame costs with ten minutes of history on screen, and what
//! the window does to the control loop's SYNC timing.
//!
//! ```text
//! cargo run --release -p pamrig-gui --example frame_bench -- frames [--frames N] [--render]
//! cargo run --release -p pamrig-gui --example frame_bench -- window [--seconds S]
//!     [--rt-priority N] [--cpu K] [--spin-us US] [--window-s W] [--history-s H]
//! ```
//!
//! `frames` drives the app in this process (egui_kittest) over a built-in
//! rig in lockstep, the history filled with ten minutes of rows, and
//! prints the median and p99 of building a frame (egui's pass), of
//! tessellating it, and with `--render` of rendering it with wgpu (a
//! software Vulkan such as lavapipe where there is no GPU), for plot
//! windows of 20 s, 60 s and 10 min. The harness also builds the
//! accessibility tree every frame, which a window without a screen reader
//! does not: its pass is an upper bound.
//!
//! `window` opens the real window (needs a display: Xvfb will do) over the
//! built-in rig in real time, its history filled with `--history-s` of
//! rows (default 600) and the plot window `--window-s` wide (default 600),
//! starts a run, and closes after `--seconds` (default 60). It prints the
//! control thread's scheduling, its SYNC timing (longest gap, overruns)
//! and the window's frame costs.

#![allow(
    clippy::print_stdout,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic
)]

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use pamrig_control::config::ControllerConfig;
use pamrig_experiment::live::{LiveLoop, LiveOptions, Row, SYNC_PERIOD_S, Source};
use pamrig_experiment::view::RtOptions;
use pamrig_gui::frame_budget::FrameStats;
use pamrig_gui::history::History;
use pamrig_gui::{AppOptions, ControlOptions, PamrigApp, ScreenshotPlan};
use pamrig_session::BuiltinRig;
use pamrig_sim::PlantFile;

/// `history_s` of rows at 500 Hz ending just before zero (the loop's clock
/// starts at zero): sines of several periods with seeded noise, in the
/// ranges the rig's quantities take.
fn synthetic_history(history_s: f64) -> History {
    let n = (history_s / SYNC_PERIOD_S).round() as usize;
    let mut h = History::new();
    let mut x: u64 = 0x2545_F491_4F6C_DD1D;
    let mut noise = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    h.extend((0..n).map(|k| {
        let t = (k as f64 - n as f64) * SYNC_PERIOD_S;
        let w = std::f64::consts::TAU / 15.0;
        let s = |phase: f64| (w * t + phase).sin();
        let deg = 1f64.to_radians();
        let theta_d = [3.0 * deg * s(0.0), 5.0 * deg * s(1.0)];
        let error = [0.05 * deg * noise(), 0.05 * deg * noise()];
        Row {
            t_s: t,
            theta_rad: [theta_d[0] + error[0], theta_d[1] + error[1]],
            theta_d_rad: theta_d,
            error_rad: error,
            dc1_n_m: [0.5 * s(0.3) + 0.02 * noise(), 0.4 * s(2.0) + 0.02 * noise()],
            dc2_pa_s: std::array::from_fn(|i| 2e4 * s(i as f64) + 1e3 * noise()),
            beta: std::array::from_fn(|i| 0.1 * (i as f64 + 1.0) * (1.0 + 0.01 * noise())),
            p_pa: std::array::from_fn(|i| 3e5 + 5e4 * s(2.1 * i as f64) + 1e3 * noise()),
            p_d_pa: std::array::from_fn(|i| 3e5 + 5e4 * s(2.1 * i as f64)),
            duty: std::array::from_fn(|_| (0.3 * noise() * 2.0).clamp(-1.0, 1.0)),
            contraction_m: std::array::from_fn(|i| 0.02 + 0.005 * s(i as f64)),
        }
    }));
    h
}

fn live_options(plant: &PlantFile) -> LiveOptions {
    LiveOptions {
        source: Source::Builtin,
        plant: plant.clone(),
        nominal: None,
        nominal_name: None,
        config: ControllerConfig::paper().unwrap(),
    }
}

fn app_options(plant: &PlantFile, screenshot: Option<ScreenshotPlan>) -> AppOptions {
    AppOptions {
        geometry: plant.nominal.geometry.clone(),
        start_at_once: true,
        screenshot,
        config_from_file: true,
        show_frame_time: true,
        close_on: None,
        status_file: None,
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn median_p99(v: &[f64]) -> String {
    match (FrameStats::quantile(v, 0.5), FrameStats::quantile(v, 0.99)) {
        (Some(a), Some(b)) => format!("{a:7.2} {b:7.2}"),
        _ => format!("{:>7} {:>7}", "–", "–"),
    }
}

fn frames(count: usize, render: bool) {
    let plant = PlantFile::realistic_plant().unwrap();
    println!(
        "{count} frames per window, 1480×920 points, 10 min of history; ms, median and p99{}",
        if render { "; render: wgpu" } else { "" }
    );
    println!(
        "{:>8} | {:>15} | {:>15} | {:>15}",
        "window", "pass", "tessellate", "render"
    );
    for window_s in [20.0, 60.0, 600.0] {
        let options = live_options(&plant);
        let (mut live, handle) = LiveLoop::on_link(
            BuiltinRig::new(&options.plant, SYNC_PERIOD_S).into(),
            &options,
        );
        live.run_cycles(50).unwrap();
        let app_options = app_options(&plant, None);
        let history = synthetic_history(600.0);
        let builder = egui_kittest::Harness::builder().with_size(egui::vec2(1480.0, 920.0));
        let builder = if render { builder.wgpu() } else { builder };
        let mut ui = builder.build_eframe(move |_cc| {
            PamrigApp::new(handle, None, app_options, None)
                .with_history(history)
                .with_plot_window_s(window_s)
        });
        let (mut pass, mut tess, mut draw) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..count + 5 {
            // 16 ms of the rig between frames, as at 60 Hz.
            live.run_cycles(8).unwrap();
            let t = Instant::now();
            ui.step();
            let pass_ms = ms(t.elapsed());
            let t = Instant::now();
            let shapes = ui.output().shapes.clone();
            let ppp = ui.ctx.pixels_per_point();
            let primitives = ui.ctx.tessellate(shapes, ppp);
            let tess_ms = ms(t.elapsed());
            std::hint::black_box(primitives);
            let render_ms = render.then(|| {
                let t = Instant::now();
                ui.render().expect("rendering");
                ms(t.elapsed())
            });
            // The first frames lay the plots out and fill the caches.
            if k >= 5 {
                pass.push(pass_ms);
                tess.push(tess_ms);
                draw.extend(render_ms);
            }
        }
        let rows = ui.state().history().len();
        println!(
            "{:>6.0} s | {} | {} | {}   ({rows} rows)",
            window_s,
            median_p99(&pass),
            median_p99(&tess),
            median_p99(&draw)
        );
    }
}

struct WindowArgs {
    seconds: f64,
    window_s: f64,
    history_s: f64,
    control: ControlOptions,
}

fn window(args: &WindowArgs) {
    let plant = PlantFile::realistic_plant().unwrap();
    let outcome = Arc::new(Mutex::new(None));
    let path = std::env::temp_dir().join(format!("pamrig-frame-bench-{}.png", std::process::id()));
    let plan = ScreenshotPlan {
        after_s: args.seconds,
        path: path.clone(),
        outcome: outcome.clone(),
    };
    let history = synthetic_history(args.history_s);
    let window_s = args.window_s;
    let (cpu_before_s, wall) = (process_cpu_s(), Instant::now());
    let report = pamrig_gui::run_over(
        &live_options(&plant),
        app_options(&plant, Some(plan)),
        args.control,
        move |app| app.with_history(history).with_plot_window_s(window_s),
    )
    .unwrap();
    let cpu_percent = match (process_cpu_s(), cpu_before_s) {
        (Some(after), Some(before)) => format!(
            "{:.0} %",
            (after - before) / wall.elapsed().as_secs_f64() * 100.0
        ),
        _ => "–".to_owned(),
    };
    let _ = std::fs::remove_file(&path);
    println!("process CPU while the window was open: {cpu_percent} of one core");
    let rt = report.rt;
    println!(
        "control thread: priority {:?}, cpu {:?}, memory locked {}",
        rt.priority, rt.cpu, rt.memory_locked
    );
    match &report.sync_timing {
        Some(t) => {
            println!("control loop: {}", t.summary());
            println!(
                "longest SYNC gap {:.2} ms, overruns {}, missed slots {}, work p99 {:.0} µs max {:.0} µs",
                t.max_sync_gap_us * 1e-3,
                t.overruns,
                t.missed_slots,
                t.work_us.p99,
                t.work_us.max
            );
        }
        None => println!("control loop: no SYNC timing"),
    }
    println!("window: {}", report.frames.summary());
}

/// CPU time of this process so far (user and system), s, from
/// `/proc/self/stat` (in clock ticks of 1/100 s, as Linux reports them).
fn process_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = |k: usize| fields.get(k)?.parse::<f64>().ok();
    Some((ticks(11)? + ticks(12)?) / 100.0)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |name: &str| -> Option<String> {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let number = |name: &str, default: f64| -> f64 {
        value(name).map_or(default, |v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name}: not a number: {v}"))
        })
    };
    match args.first().map(String::as_str) {
        Some("frames") => frames(
            number("--frames", 200.0) as usize,
            args.iter().any(|a| a == "--render"),
        ),
        Some("window") => window(&WindowArgs {
            seconds: number("--seconds", 60.0),
            window_s: number("--window-s", 600.0),
            history_s: number("--history-s", 600.0),
            control: ControlOptions {
                rt: RtOptions {
                    priority: value("--rt-priority").map(|v| v.parse().unwrap()),
                    cpu: value("--cpu").map(|v| v.parse().unwrap()),
                },
                spin: Duration::from_micros(number("--spin-us", 0.0) as u64),
            },
        }),
        _ => println!(
            "usage: frame_bench frames [--frames N] [--render] | window [--seconds S] [--rt-priority N] [--cpu K] [--spin-us US] [--window-s W] [--history-s H]"
        ),
    }
}
