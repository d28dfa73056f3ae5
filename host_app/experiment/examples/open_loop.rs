//! Open-loop figures of the simulated rig, the realistic plant beside the
//! ideal one: what a user holds against the same tests on a real rig.
//!
//! ```text
//! cargo run --release -p pamrig-experiment --example open_loop -- docs/figures
//! ```
//!
//! Every test drives `pamrig_sim::Plant` itself: no node, no controller,
//! the valves commanded directly, the plant's true state read (not its
//! transducers). Disturbance torques are switched off in both plants so
//! that only the muscles, valves and friction show. Four tests, written as
//! PNGs into the folder given (`docs/figures` when none):
//!
//! - `force_pressure.png`: the platform locked (`Plant::lock_platform`) at
//!   three postures that put muscle 1 at 0.03, 0.06 and 0.09 m of
//!   contraction; its pressure slowly raised from 0 to 5 bar and let down
//!   again with short valve pulses; its tension against its pressure.
//! - `contraction_pressure.png`: the platform free, muscles 2 and 3 closed
//!   at 2 bar, muscle 1's pressure cycled slowly between 0.5 and 3.5 bar;
//!   its contraction against its pressure.
//! - `valve_step.png`: the platform locked at zero tilt, muscle 1 at
//!   atmospheric pressure, its fill valve commanded open at 10 ms; chamber
//!   pressure, the tube's (realistic plant) and the receiver's; and
//!   `valve_step_start.png`, its first 60 ms.
//! - `breakaway.png`: the platform free and settled with every muscle at
//!   2 bar; muscle 1 filled by a slow train of short pulses; its pressure
//!   rise and the platform's tilt against time.
//!
//! The numbers read off the figures (loop widths, breakaway pressure,
//! valve dead time) are printed as well.

#![allow(clippy::print_stdout)]

use std::error::Error;
use std::path::{Path, PathBuf};

use pamrig_report::figures::{
    COLORS, LABEL_PX, LegendEntry, LegendLayout, Mark, TITLE_PX, X_TICKS, Y_TICKS, axis,
    draw_legend, ensure_font, legend_width, range,
};
use pamrig_report::ticks::{Ticks, tick_label};
use pamrig_sim::{Plant, PlantFile, ValveCommand};
use plotters::prelude::*;

type Result<T> = std::result::Result<T, Box<dyn Error>>;

/// Figure size, px.
const SIZE_PX: (u32, u32) = (1000, 560);
/// 1 bar, Pa.
const BAR: f64 = 1.0e5;

const CLOSED: ValveCommand = ValveCommand::Switched {
    fill: false,
    exhaust: false,
};
const FILL: ValveCommand = ValveCommand::Switched {
    fill: true,
    exhaust: false,
};
const EXHAUST: ValveCommand = ValveCommand::Switched {
    fill: false,
    exhaust: true,
};

/// One line of a plot.
struct Line {
    name: String,
    points: Vec<(f64, f64)>,
    dashed: bool,
}

fn line(name: &str, points: Vec<(f64, f64)>, dashed: bool) -> Line {
    Line {
        name: name.to_owned(),
        points,
        dashed,
    }
}

/// One panel: its y label and lines (the x axis is the figure's).
struct Panel {
    y_desc: &'static str,
    lines: Vec<Line>,
    /// Index into COLORS of each line, so that a plant keeps its colour.
    colors: Vec<usize>,
}

/// Draws `panels` one above the other into `path`.
fn plot(path: &Path, title: &str, x_desc: &str, panels: &[Panel]) -> Result<()> {
    let root = BitMapBackend::new(path, SIZE_PX).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", TITLE_PX))?;
    // One legend column beside every panel, so that their x axes line up.
    let legend_w = legend_width(
        &root,
        panels
            .iter()
            .flat_map(|p| p.lines.iter().map(|l| l.name.as_str())),
        LABEL_PX,
    );
    let areas = root.split_evenly((panels.len(), 1));
    let (x0, x1) = range(
        panels
            .iter()
            .flat_map(|p| &p.lines)
            .flat_map(|l| l.points.iter().map(|p| p.0)),
    );
    let x_ticks = Ticks::of((x0, x1), X_TICKS);
    for (area, panel) in areas.iter().zip(panels) {
        let (y0, y1) = range(
            panel
                .lines
                .iter()
                .flat_map(|l| l.points.iter().map(|p| p.1)),
        );
        let y_ticks = Ticks::of((y0, y1), Y_TICKS);
        let width = area.dim_in_pixel().0;
        let (plot_area, legend_area) =
            area.split_horizontally(width.saturating_sub(legend_w) as i32);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(72)
            .build_cartesian_2d(axis((x0, x1), &x_ticks), axis((y0, y1), &y_ticks))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(panel.y_desc)
            .x_label_formatter(&|x| tick_label(*x, x_ticks.step, (x0, x1)))
            .y_label_formatter(&|y| tick_label(*y, y_ticks.step, (y0, y1)))
            .label_style(("sans-serif", LABEL_PX))
            .axis_desc_style(("sans-serif", LABEL_PX))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        let mut entries = Vec::with_capacity(panel.lines.len());
        for (l, &c) in panel.lines.iter().zip(&panel.colors) {
            let color = COLORS[c % COLORS.len()];
            let style = color.stroke_width(if l.dashed { 2 } else { 1 });
            if l.dashed {
                chart.draw_series(DashedLineSeries::new(l.points.iter().copied(), 6, 4, style))?;
            } else {
                chart.draw_series(LineSeries::new(l.points.iter().copied(), style))?;
            }
            entries.push(LegendEntry {
                name: l.name.clone(),
                color,
                mark: if l.dashed { Mark::Dashed } else { Mark::Line },
            });
        }
        draw_legend(
            &legend_area.margin(8, 0, 0, 0),
            &entries,
            LABEL_PX,
            LegendLayout::Column,
        )?;
    }
    root.present()?;
    Ok(())
}

/// The two plants, with their disturbance torques off.
fn plants() -> Result<[(&'static str, PlantFile); 2]> {
    let quiet = |mut f: PlantFile| {
        f.truth.disturbance.constant_n_m = [0.0; 2];
        f.truth.disturbance.band_rms_n_m = [0.0; 2];
        f
    };
    Ok([
        ("realistic", quiet(PlantFile::realistic_plant()?)),
        ("ideal", quiet(PlantFile::ideal_plant()?)),
    ])
}

/// Gauge pressure of muscle `i`, Pa.
fn gauge(plant: &Plant, i: usize) -> f64 {
    plant.state().pressure_pa[i] - plant.air().atmosphere_pa
}

/// The tilt about x (in degrees) that puts muscle 1 at `contraction_m`.
fn tilt_for(file: &PlantFile, contraction_m: f64) -> f64 {
    let at = |deg: f64| {
        let mut f = file.clone();
        f.truth.initial.theta_deg = [deg, 0.0];
        Plant::new(&f).outputs().contraction_m[0]
    };
    let (mut lo, mut hi) = (-11.0, 11.0);
    let rising = at(hi) > at(lo);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if (at(mid) < contraction_m) == rising {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Fills or vents muscle 0 with pulses of `pulse_s` every `period_s` until
/// `done` says so, calling `record` every millisecond.
fn pulse_until(
    plant: &mut Plant,
    command: ValveCommand,
    (pulse_s, period_s): (f64, f64),
    mut done: impl FnMut(&Plant) -> bool,
    mut record: impl FnMut(&Plant),
) {
    // Whole milliseconds, counted: a pulse is never a step short.
    let (pulse_ms, period_ms) = (
        (pulse_s * 1e3).round() as u64,
        (period_s * 1e3).round() as u64,
    );
    for ms in 0..60_000 {
        if done(plant) {
            break;
        }
        let open = ms % period_ms < pulse_ms;
        plant.command(0, if open { command } else { CLOSED });
        plant.advance(1.0e-3);
        record(plant);
    }
    plant.command(0, CLOSED);
}

/// Pressure at which a monotone branch reaches `force`, by interpolation.
fn pressure_at(branch: &[(f64, f64)], force: f64) -> Option<f64> {
    branch.windows(2).find_map(|w| {
        let ((p0, f0), (p1, f1)) = (w[0], w[1]);
        ((f0 - force) * (f1 - force) <= 0.0 && f1 != f0)
            .then(|| p0 + (p1 - p0) * (force - f0) / (f1 - f0))
    })
}

/// Test 1: tension against pressure at fixed contractions.
fn force_pressure(dir: &Path) -> Result<()> {
    let mut lines = Vec::new();
    let mut colors = Vec::new();
    for (pi, (name, file)) in plants()?.into_iter().enumerate() {
        for (ci, x) in [0.03, 0.06, 0.09].into_iter().enumerate() {
            let mut f = file.clone();
            f.truth.initial.theta_deg = [tilt_for(&file, x), 0.0];
            f.truth.initial.pressure_pa_gauge = 0.0;
            let mut plant = Plant::new(&f);
            plant.lock_platform(true);
            let mut rising = Vec::new();
            let mut falling = Vec::new();
            let sample = |p: &Plant| (gauge(p, 0) / BAR, p.outputs().tension_n[0]);
            let pulses = (0.004, 0.02);
            pulse_until(
                &mut plant,
                FILL,
                pulses,
                |p| gauge(p, 0) >= 5.0 * BAR,
                |p| rising.push(sample(p)),
            );
            pulse_until(
                &mut plant,
                EXHAUST,
                pulses,
                |p| gauge(p, 0) <= 0.05 * BAR,
                |p| falling.push(sample(p)),
            );
            // Loop width along the pressure axis at the force the rising
            // branch has at 3 bar.
            let f3 = rising
                .iter()
                .find(|(p, _)| *p >= 3.0)
                .map_or(f64::NAN, |s| s.1);
            let falling_rev: Vec<_> = falling.iter().rev().copied().collect();
            let width = pressure_at(&rising, f3)
                .zip(pressure_at(&falling_rev, f3))
                .map_or(f64::NAN, |(r, f)| r - f);
            let gap = falling_rev
                .iter()
                .find(|(p, _)| *p >= 3.0)
                .map_or(f64::NAN, |s| s.1 - f3);
            println!(
                "force/pressure {name} x = {x} m: tension {f3:.0} N rising at 3 bar; \
                 loop width {:.2} bar at that force; falling branch {gap:.0} N above at 3 bar",
                // Under 5 mbar is the pulses' ripple, printed as no loop.
                if width.abs() < 5e-3 { 0.0 } else { width }
            );
            let mut points = rising;
            points.extend(falling);
            let label = if pi == 1 { "ideal (dashed)" } else { name };
            lines.push(line(&format!("{label}, x = {x} m"), points, pi == 1));
            colors.push(ci);
        }
    }
    let panel = Panel {
        y_desc: "tension (N)",
        lines,
        colors,
    };
    plot(
        &dir.join("force_pressure.png"),
        "Muscle 1 locked: tension against pressure, 0 -> 5 -> 0 bar",
        "chamber pressure (bar gauge)",
        &[panel],
    )
}

/// Test 2: contraction against pressure, the platform free.
fn contraction_pressure(dir: &Path) -> Result<()> {
    let mut lines = Vec::new();
    let mut colors = Vec::new();
    for (pi, (name, file)) in plants()?.into_iter().enumerate() {
        let mut plant = Plant::new(&file);
        for i in 0..3 {
            plant.command(i, CLOSED);
        }
        plant.advance(2.0);
        // Bring muscle 1 down to the cycle's low end, then cycle twice.
        let pulses = (0.004, 0.04);
        pulse_until(
            &mut plant,
            EXHAUST,
            pulses,
            |p| gauge(p, 0) <= 0.5 * BAR,
            |_| {},
        );
        plant.advance(0.5);
        let mut points = Vec::new();
        let sample = |p: &Plant| (gauge(p, 0) / BAR, p.outputs().contraction_m[0] * 1e3);
        for _ in 0..2 {
            pulse_until(
                &mut plant,
                FILL,
                pulses,
                |p| gauge(p, 0) >= 3.5 * BAR,
                |p| points.push(sample(p)),
            );
            pulse_until(
                &mut plant,
                EXHAUST,
                pulses,
                |p| gauge(p, 0) <= 0.5 * BAR,
                |p| points.push(sample(p)),
            );
        }
        // Width of the loop along the contraction axis at 2 bar (second cycle).
        let half = points.len() / 2;
        let second = &points[half..];
        let top = second
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.0.total_cmp(&b.1.0))
            .map_or(0, |(k, _)| k);
        let at2 = |s: &[(f64, f64)]| {
            s.iter()
                .min_by(|a, b| (a.0 - 2.0).abs().total_cmp(&(b.0 - 2.0).abs()))
                .map_or(f64::NAN, |p| p.1)
        };
        let (up, down) = (at2(&second[..top]), at2(&second[top..]));
        println!(
            "contraction/pressure {name}: at 2 bar {up:.1} mm rising, {down:.1} mm falling \
             (loop {:.1} mm)",
            down - up
        );
        let stop = |deg: f64| {
            let mut f = file.clone();
            f.truth.initial.theta_deg = [deg, 0.0];
            Plant::new(&f).outputs().contraction_m[0] * 1e3
        };
        let limit = file.truth.geometry.tilt_limit_deg;
        println!(
            "contraction/pressure {name}: the joint's stop puts muscle 1 at {:.1} and {:.1} mm",
            stop(-limit),
            stop(limit)
        );
        lines.push(line(name, points, pi == 1));
        colors.push(pi);
    }
    let panel = Panel {
        y_desc: "muscle 1 contraction (mm)",
        lines,
        colors,
    };
    plot(
        &dir.join("contraction_pressure.png"),
        "Platform free, muscles 2 and 3 closed at 2 bar: muscle 1 cycled 0.5 -> 3.5 bar",
        "chamber pressure (bar gauge)",
        &[panel],
    )
}

/// Test 3: chamber pressure after the fill valve opens.
fn valve_step(dir: &Path) -> Result<()> {
    let mut lines = Vec::new();
    let mut colors = Vec::new();
    let t_open = 0.010;
    for (pi, (name, file)) in plants()?.into_iter().enumerate() {
        let mut f = file.clone();
        f.truth.initial.pressure_pa_gauge = 0.0;
        let mut plant = Plant::new(&f);
        plant.lock_platform(true);
        let atm = plant.air().atmosphere_pa;
        let (mut chamber, mut tube, mut supply) = (Vec::new(), Vec::new(), Vec::new());
        let dt = plant.step_s();
        let n = (5.0 / dt).round() as usize;
        let (mut dead, mut tube_dead, mut to90) = (f64::NAN, f64::NAN, f64::NAN);
        for k in 0..n {
            let t = k as f64 * dt;
            plant.command(0, if t >= t_open { FILL } else { CLOSED });
            plant.step();
            let t = plant.time_s();
            let p = gauge(&plant, 0) / BAR;
            if dead.is_nan() && p >= 0.01 {
                dead = t - t_open;
            }
            if let Some(tp) = plant.tube_pressure_pa()
                && tube_dead.is_nan()
                && tp[0] - atm >= 0.01 * BAR
            {
                tube_dead = t - t_open;
            }
            if to90.is_nan() && p >= 0.9 * f.truth.air.supply_pa_gauge / BAR {
                to90 = t - t_open;
            }
            if k % 10 == 0 && (t < 0.1 || k % 100 == 0) {
                chamber.push((t * 1e3, p));
                if let Some(tp) = plant.tube_pressure_pa() {
                    tube.push((t * 1e3, (tp[0] - atm) / BAR));
                }
                if file.truth.supply.is_some() {
                    supply.push((t * 1e3, (plant.valve_supply_pa() - atm) / BAR));
                }
            }
        }
        let tube_note = if tube_dead.is_nan() {
            String::new()
        } else {
            format!(" (its tube: {:.1} ms)", tube_dead * 1e3)
        };
        println!(
            "valve step {name}: chamber reaches 10 mbar {:.1} ms after the command{tube_note}, \
             90 % of the supply after {:.2} s",
            dead * 1e3,
            to90
        );
        // The first 60 ms hold the delays; the rest is the slow fill.
        lines.push(line(&format!("{name}: chamber"), chamber, pi == 1));
        colors.push(pi);
        if !tube.is_empty() {
            lines.push(line(&format!("{name}: tube"), tube, false));
            colors.push(2);
        }
        if !supply.is_empty() {
            lines.push(line(&format!("{name}: receiver"), supply, false));
            colors.push(3);
        }
    }
    // The first 60 ms: the tube in bar, the chambers in mbar.
    let first = |l: &Line, scale: f64| {
        let points = l.points.iter().filter(|p| p.0 <= 60.0);
        line(
            &l.name,
            points.map(|p| (p.0, p.1 * scale)).collect(),
            l.dashed,
        )
    };
    let pick = |suffix: &str, scale: f64| -> (Vec<Line>, Vec<usize>) {
        lines
            .iter()
            .zip(&colors)
            .filter(|(l, _)| l.name.ends_with(suffix))
            .map(|(l, &c)| (first(l, scale), c))
            .unzip()
    };
    let (tubes, tube_colors) = pick("tube", 1.0);
    let (chambers, chamber_colors) = pick("chamber", 1e3);
    plot(
        &dir.join("valve_step.png"),
        "Muscle 1 locked at 0 bar: fill valve commanded open at 10 ms",
        "t (ms)",
        &[Panel {
            y_desc: "pressure (bar gauge)",
            lines,
            colors: colors.clone(),
        }],
    )?;
    plot(
        &dir.join("valve_step_start.png"),
        "The same, its first 60 ms",
        "t (ms)",
        &[
            Panel {
                y_desc: "tube (bar gauge)",
                lines: tubes,
                colors: tube_colors,
            },
            Panel {
                y_desc: "chamber (mbar gauge)",
                lines: chambers,
                colors: chamber_colors,
            },
        ],
    )
}

/// Test 4: a slowly rising pressure difference until the platform moves.
fn breakaway(dir: &Path) -> Result<()> {
    let mut dp = Vec::new();
    let mut tilt = Vec::new();
    let colors = vec![0, 1];
    for (pi, (name, file)) in plants()?.into_iter().enumerate() {
        let mut plant = Plant::new(&file);
        for i in 0..3 {
            plant.command(i, CLOSED);
        }
        plant.advance(3.0);
        let p_start = gauge(&plant, 0);
        let theta_start = plant.state().theta_rad;
        let (mut dp_line, mut tilt_line) = (Vec::new(), Vec::new());
        let mut moved_at: Option<(f64, f64)> = None;
        let mut slipped_at: Option<(f64, f64)> = None;
        let mut t = 0.0;
        pulse_until(
            &mut plant,
            FILL,
            (0.003, 0.06),
            |p| gauge(p, 0) - p_start >= 1.0 * BAR,
            |p| {
                t += 1.0e-3;
                let d = (gauge(p, 0) - p_start) / BAR;
                let moved = (p.state().theta_rad - theta_start).norm();
                if moved_at.is_none() && moved >= 1.0e-3 {
                    moved_at = Some((t, d));
                }
                if slipped_at.is_none() && p.state().theta_dot_rad_s.norm() >= 0.02 {
                    slipped_at = Some((t, d));
                }
                dp_line.push((t, d * 1e3));
                tilt_line.push((t, (p.state().theta_rad[0] - theta_start[0]).to_degrees()));
            },
        );
        match moved_at {
            Some((t, d)) => println!(
                "breakaway {name}: tilt 1 mrad from rest at t = {t:.2} s, {:.0} mbar above the start",
                d * 1e3
            ),
            None => println!("breakaway {name}: no 1 mrad tilt within 1 bar"),
        }
        if let Some((t, d)) = slipped_at {
            println!(
                "breakaway {name}: first tilt rate over 0.02 rad/s at t = {t:.2} s, {:.0} mbar",
                d * 1e3
            );
        }
        dp.push(line(name, dp_line, pi == 1));
        tilt.push(line(name, tilt_line, pi == 1));
    }
    plot(
        &dir.join("breakaway.png"),
        "Platform at rest at 2 bar: muscle 1 filled by 3 ms pulses every 60 ms",
        "t (s)",
        &[
            Panel {
                y_desc: "muscle 1 rise (mbar)",
                lines: dp,
                colors: colors.clone(),
            },
            Panel {
                y_desc: "tilt about x (deg)",
                lines: tilt,
                colors,
            },
        ],
    )
}

fn main() -> Result<()> {
    let dir = std::env::args_os()
        .nth(1)
        .map_or_else(|| PathBuf::from("docs/figures"), PathBuf::from);
    std::fs::create_dir_all(&dir)?;
    ensure_font(None)?;
    force_pressure(&dir)?;
    contraction_pressure(&dir)?;
    valve_step(&dir)?;
    breakaway(&dir)?;
    println!("figures in {}", dir.display());
    Ok(())
}
