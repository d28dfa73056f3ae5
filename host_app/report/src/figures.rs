//! The report's figures, drawn with plotters: tracking, errors, estimates, pressures and duties, and the helpers the campaign's figures share.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use std::collections::{BTreeMap, HashMap};

use crate::ticks::{Ticks, tick_label};
use crate::{Recording, ReportError};
use pamrig_control::parameters::{BETA_NAMES, BETA_UNITS};

/// Longest series drawn; longer ones are thinned by a stride.
const MAX_POINTS: usize = 6000;
const SIZE_PX: (u32, u32) = (1200, 800);
/// The series colours, in order (matplotlib's first eight).
pub const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// The figures' font when no `--font` is given: egui's own sans-serif
/// (Ubuntu Light), built into the binary, so a report needs no system font.
pub const BUILTIN_FONT: &[u8] = epaint_default_fonts::UBUNTU_LIGHT;
/// Most tick labels on the y axis (plotters' default is 11 on y, 10 on x).
pub const Y_TICKS: usize = 11;
/// Most tick labels on the x axis.
pub const X_TICKS: usize = 10;
/// A figure's title, in plotters' font size (its SVG writes a size 1.24
/// times smaller: 19 px).
pub const TITLE_PX: u32 = 24;
/// Tick labels, axis names and legends, in plotters' font size (12 px in
/// the SVG).
pub const LABEL_PX: u32 = 15;

/// The colour of a desired (reference) trace drawn against an actual one
/// in `actual`: the same hue, halfway to white, and dashed where drawn. The
/// GUI follows the same rule.
pub fn desired_color(actual: RGBColor) -> RGBColor {
    let [r, g, b] = desired_rgb([actual.0, actual.1, actual.2]);
    RGBColor(r, g, b)
}

/// [`desired_color`] on plain red, green and blue.
pub fn desired_rgb(actual: [u8; 3]) -> [u8; 3] {
    actual.map(|c| ((u16::from(c) + 255) / 2) as u8)
}

/// A linear axis whose ticks are the [`crate::ticks::Ticks`] given, not
/// plotters' own (which can leave a small range with the one tick "0").
pub struct TickedAxis {
    inner: RangedCoordf64,
    ticks: Vec<f64>,
}

/// The axis over `range` with `ticks`, for `build_cartesian_2d`; label it
/// with [`crate::ticks::tick_label`] and the ticks' step.
pub fn axis(range: (f64, f64), ticks: &crate::ticks::Ticks) -> TickedAxis {
    TickedAxis {
        inner: (range.0..range.1).into(),
        ticks: ticks.values.clone(),
    }
}

impl Ranged for TickedAxis {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    /// The ticks, for the labels and for the (light) grid lines alike.
    fn key_points<Hint: plotters::coord::ranged1d::KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

/// How a legend entry shows its series.
#[derive(Clone, Copy, Debug)]
pub enum Mark {
    /// A solid line.
    Line,
    /// A dashed line.
    Dashed,
    /// A filled dot.
    Dot,
    /// A filled box (a histogram's bar).
    Bar,
}

/// One entry of a legend.
#[derive(Clone, Debug)]
pub struct LegendEntry {
    /// The series' name.
    pub name: String,
    /// Its colour.
    pub color: RGBColor,
    /// How it is drawn.
    pub mark: Mark,
}

/// How a legend lays out its entries.
#[derive(Clone, Copy, Debug)]
pub enum LegendLayout {
    /// One entry a line, in a column beside the plot.
    Column,
    /// The entries side by side, in a row above or below the plot.
    Row,
}

/// A rectangle of the figure, px: (left, top) and (right, bottom).
pub type PixelRect = ((i32, i32), (i32, i32));

const SAMPLE_PX: i32 = 28;
const LEGEND_PAD_PX: i32 = 8;

/// The width a [`LegendLayout::Column`] of these names takes, px, box and
/// margin included; 0 for no names.
pub fn legend_width<'a, DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    names: impl Iterator<Item = &'a str>,
    font_px: u32,
) -> u32 {
    let font = TextStyle::from(("sans-serif", font_px).into_font());
    names
        .map(|n| {
            area.estimate_text_size(n, &font)
                .map_or(8 * n.len() as u32, |s| s.0)
        })
        .max()
        .map_or(0, |w| w + (SAMPLE_PX + 4 * LEGEND_PAD_PX) as u32)
}

/// Draws a legend into `area` (an area of its own, outside every plot's
/// data), in a white box with a border, its labels `font_px` high; returns
/// the box in the figure's pixels, `None` if there are no entries.
pub fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
    font_px: u32,
    layout: LegendLayout,
) -> Result<Option<PixelRect>, DrawingAreaErrorKind<DB::ErrorType>> {
    if entries.is_empty() {
        return Ok(None);
    }
    let font = TextStyle::from(("sans-serif", font_px).into_font())
        .pos(Pos::new(HPos::Left, VPos::Center));
    let line_px = font_px as i32 + 6;
    let text_w = |n: &str| {
        area.estimate_text_size(n, &font)
            .map_or(8 * n.len() as i32, |s| s.0 as i32)
    };
    // Each entry's place inside the box: (x, y) of its sample's left middle.
    let mut places = Vec::with_capacity(entries.len());
    let (mut x, mut y) = (LEGEND_PAD_PX, LEGEND_PAD_PX + line_px / 2);
    let mut right = 0;
    for e in entries {
        places.push((x, y));
        let end = x + SAMPLE_PX + 6 + text_w(&e.name);
        right = right.max(end);
        match layout {
            LegendLayout::Column => y += line_px,
            LegendLayout::Row => x = end + 2 * LEGEND_PAD_PX,
        }
    }
    let bottom = match layout {
        LegendLayout::Column => y - line_px / 2 + LEGEND_PAD_PX,
        LegendLayout::Row => line_px + 2 * LEGEND_PAD_PX,
    };
    let (x0, y0) = (LEGEND_PAD_PX, 0);
    let boxed = ((x0, y0), (x0 + right + LEGEND_PAD_PX, y0 + bottom));
    area.draw(&Rectangle::new([boxed.0, boxed.1], WHITE.filled()))?;
    area.draw(&Rectangle::new([boxed.0, boxed.1], BLACK.stroke_width(1)))?;
    for (e, (px, py)) in entries.iter().zip(places) {
        let (px, py) = (px + x0, py + y0);
        let sample = [(px, py), (px + SAMPLE_PX, py)];
        match e.mark {
            Mark::Line => area.draw(&PathElement::new(sample, e.color.stroke_width(2)))?,
            Mark::Dashed => area.draw(&DashedPathElement::new(
                sample,
                6,
                4,
                e.color.stroke_width(2),
            ))?,
            Mark::Dot => area.draw(&Circle::new((px + SAMPLE_PX / 2, py), 4, e.color.filled()))?,
            Mark::Bar => area.draw(&Rectangle::new(
                [(px, py - 5), (px + SAMPLE_PX, py + 5)],
                e.color.filled(),
            ))?,
        }
        area.draw(&Text::new(
            e.name.clone(),
            (px + SAMPLE_PX + 6, py),
            font.clone(),
        ))?;
    }
    let (bx, by) = area.get_base_pixel();
    Ok(Some((
        (boxed.0.0 + bx, boxed.0.1 + by),
        (boxed.1.0 + bx, boxed.1.1 + by),
    )))
}

pub(super) struct Series {
    pub(super) name: String,
    points: Vec<(f64, f64)>,
    pub(super) dashed: bool,
    pub(super) color: RGBColor,
}

pub(super) struct Panel {
    pub(super) y_label: String,
    pub(super) series: Vec<Series>,
}

pub(super) struct Figure {
    stem: &'static str,
    pub(super) title: &'static str,
    grid: (usize, usize),
    pub(super) panels: Vec<Panel>,
}

/// Registers the font once per process; plotters keeps it for the process's life.
pub fn ensure_font(font: Option<&Path>) -> Result<(), ReportError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let (bytes, name): (&'static [u8], String) = match font {
                None => (BUILTIN_FONT, "the built-in Ubuntu Light".to_owned()),
                Some(path) => {
                    let bytes = std::fs::read(path)
                        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
                    // plotters wants the font for the rest of the process: leak it, once.
                    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                    (bytes, path.display().to_string())
                }
            };
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                .map_err(|_| format!("{name} is not a TrueType/OpenType font"))
        })
        .clone()
        .map_err(ReportError::Font)
}

/// A series in `color`, dashed or solid.
fn series(
    name: &str,
    points: impl Iterator<Item = (f64, f64)>,
    dashed: bool,
    color: RGBColor,
) -> Series {
    let points: Vec<_> = points
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let stride = points.len().div_ceil(MAX_POINTS).max(1);
    Series {
        name: name.to_owned(),
        points: points.into_iter().step_by(stride).collect(),
        dashed,
        color,
    }
}

fn panel(y_label: &str, series: Vec<Series>) -> Panel {
    Panel {
        y_label: y_label.to_owned(),
        series,
    }
}

pub(super) fn build(rec: &Recording) -> Vec<Figure> {
    let deg = f64::to_degrees;
    let post = &rec.posture;
    let axis = ["θx", "θy"];
    let tracking = (0..2)
        .map(|k| {
            panel(
                &format!("{} (°)", axis[k]),
                vec![
                    series(
                        "desired",
                        post.iter().map(|p| (p.t_s, deg(p.theta_d_rad[k]))),
                        true,
                        desired_color(COLORS[0]),
                    ),
                    series(
                        "actual",
                        post.iter().map(|p| (p.t_s, deg(p.theta_rad[k]))),
                        false,
                        COLORS[0],
                    ),
                ],
            )
        })
        .collect();
    let errors = (0..2)
        .map(|k| {
            panel(
                &format!("e {} (°)", axis[k]),
                vec![series(
                    "tracking error",
                    post.iter().map(|p| (p.t_s, deg(p.e_rad[k]))),
                    false,
                    COLORS[0],
                )],
            )
        })
        .collect();
    let est = &rec.estimates;
    let disturbance = vec![
        panel(
            "dc1 estimate (N·m)",
            (0..2)
                .map(|k| {
                    series(
                        &format!("dc1 {}", ["x", "y"][k]),
                        est.iter().map(|e| (e.t_s, e.dc1[k])),
                        false,
                        COLORS[k],
                    )
                })
                .collect(),
        ),
        panel(
            "dc2 estimate (kPa/s)",
            (0..3)
                .map(|k| {
                    series(
                        &format!("dc2 muscle {}", k + 1),
                        est.iter()
                            .filter_map(|e| e.dc2[k].map(|v| (e.t_s, v * 1e-3))),
                        false,
                        COLORS[k],
                    )
                })
                .collect(),
        ),
    ];
    // β̂_t in physical units; the prior's bounds dashed where the run
    // recorded them (`beta_t_lower`, `beta_t_upper`).
    let bound = |key: &str| -> Option<Vec<f64>> {
        serde_json::from_str::<Vec<f64>>(rec.run.get(key)?)
            .ok()
            .filter(|v| v.len() == 8)
    };
    let (lower, upper) = (bound("beta_t_lower"), bound("beta_t_upper"));
    let t_range = (
        est.first().map_or(0.0, |e| e.t_s),
        est.last().map_or(0.0, |e| e.t_s),
    );
    let parameters = (0..8)
        .map(|k| {
            // Areas in cm², the rest in their own units.
            let factor = if BETA_UNITS[k] == "m²" { 1e4 } else { 1.0 };
            let unit = if BETA_UNITS[k] == "m²" {
                "cm²"
            } else {
                BETA_UNITS[k]
            };
            let mut lines = vec![series(
                BETA_NAMES[k],
                est.iter().map(|e| (e.t_s, e.beta_t[k] * factor)),
                false,
                COLORS[0],
            )];
            for (i, (name, b)) in [("lower bound", &lower), ("upper bound", &upper)]
                .into_iter()
                .enumerate()
            {
                if let Some(b) = b {
                    let v = b[k] * factor;
                    lines.push(series(
                        name,
                        [(t_range.0, v), (t_range.1, v)].into_iter(),
                        true,
                        COLORS[1 + i],
                    ));
                }
            }
            panel(&format!("{} ({unit})", BETA_NAMES[k]), lines)
        })
        .collect();
    let t_of: HashMap<u64, f64> = post.iter().map(|p| (p.cycle, p.t_s)).collect();
    let node_t = |n: &pamrig_record::Nodes| t_of.get(&n.cycle).copied().unwrap_or(n.t_s);
    let nodes: Vec<&pamrig_record::Nodes> = rec.nodes.values().collect();
    let pressures = (0..3)
        .map(|k| {
            panel(
                &format!("p{} (kPa)", k + 1),
                vec![
                    series(
                        "desired",
                        nodes.iter().map(|n| (node_t(n), n.nodes[k].p_d_pa * 1e-3)),
                        true,
                        desired_color(COLORS[0]),
                    ),
                    series(
                        "measured",
                        nodes.iter().map(|n| (node_t(n), n.nodes[k].p_pa * 1e-3)),
                        false,
                        COLORS[0],
                    ),
                ],
            )
        })
        .collect();
    let duties = (0..3)
        .map(|k| {
            panel(
                &format!("u{}", k + 1),
                vec![series(
                    "duty command",
                    nodes.iter().map(|n| (node_t(n), n.nodes[k].duty_cmd)),
                    false,
                    COLORS[0],
                )],
            )
        })
        .collect();
    vec![
        Figure {
            stem: "tracking",
            title: "Tracking response",
            grid: (2, 1),
            panels: tracking,
        },
        Figure {
            stem: "errors",
            title: "Tracking errors",
            grid: (2, 1),
            panels: errors,
        },
        Figure {
            stem: "disturbance",
            title: "Disturbance estimates",
            grid: (2, 1),
            panels: disturbance,
        },
        Figure {
            stem: "parameters",
            title: "Parameter estimates",
            grid: (4, 2),
            panels: parameters,
        },
        Figure {
            stem: "pressures",
            title: "Pressures",
            grid: (3, 1),
            panels: pressures,
        },
        Figure {
            stem: "duties",
            title: "Duty commands u",
            grid: (3, 1),
            panels: duties,
        },
    ]
}

/// The range of `values`, padded by 5 % on each side; a constant series gets a range around it, an empty one 0…1.
pub fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    // A constant line gets a range of its own size around it, or ±1 at zero.
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else if lo != 0.0 {
        0.5 * lo.abs()
    } else {
        1.0
    };
    (lo - pad, hi + pad)
}

/// Where a drawn panel's parts are, and what its axes read: what the
/// tests check of a figure.
#[derive(Clone, Debug)]
pub struct PanelLayout {
    /// The data area (inside the axes), px.
    pub data: PixelRect,
    /// The legend's box, px, if the panel has one.
    pub legend: Option<PixelRect>,
    /// The x axis' tick labels.
    pub x_ticks: Vec<String>,
    /// The y axis' tick labels.
    pub y_ticks: Vec<String>,
}

/// The data area of a chart, px.
pub fn data_rect<DB: DrawingBackend, CT: CoordTranslate>(
    chart: &ChartContext<'_, DB, CT>,
) -> PixelRect {
    let (x, y) = chart.plotting_area().get_pixel_range();
    ((x.start, y.start), (x.end, y.end))
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
) -> Result<Vec<PanelLayout>, DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let root = root.titled(fig.title, ("sans-serif", TITLE_PX))?;
    // One legend column for every panel, so that their time axes line up.
    let legend_w = legend_width(
        &root,
        fig.panels
            .iter()
            .filter(|p| p.series.len() > 1)
            .flat_map(|p| p.series.iter().map(|s| s.name.as_str())),
        LABEL_PX,
    );
    let areas = root.split_evenly(fig.grid);
    let all_x = || {
        fig.panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| s.points.iter().map(|p| p.0))
    };
    let (x0, x1) = range(all_x());
    let x_ticks = Ticks::of((x0, x1), X_TICKS);
    let mut layout = Vec::with_capacity(fig.panels.len());
    for (area, panel) in areas.iter().zip(&fig.panels) {
        let (y0, y1) = range(
            panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1)),
        );
        let y_ticks = Ticks::of((y0, y1), Y_TICKS);
        let width = area.dim_in_pixel().0;
        let (plot_area, legend_area) =
            area.split_horizontally(width.saturating_sub(legend_w) as i32);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(80)
            .build_cartesian_2d(axis((x0, x1), &x_ticks), axis((y0, y1), &y_ticks))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(panel.y_label.as_str())
            .x_label_formatter(&|x| tick_label(*x, x_ticks.step, (x0, x1)))
            .y_label_formatter(&|y| tick_label(*y, y_ticks.step, (y0, y1)))
            .label_style(("sans-serif", LABEL_PX))
            .axis_desc_style(("sans-serif", LABEL_PX))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        for s in &panel.series {
            let style = s.color.stroke_width(if s.dashed { 2 } else { 1 });
            if s.dashed {
                chart.draw_series(DashedLineSeries::new(s.points.iter().copied(), 6, 4, style))?;
            } else {
                chart.draw_series(LineSeries::new(s.points.iter().copied(), style))?;
            }
        }
        let legend = if panel.series.len() > 1 {
            let entries: Vec<LegendEntry> = panel
                .series
                .iter()
                .map(|s| LegendEntry {
                    name: s.name.clone(),
                    color: s.color,
                    mark: if s.dashed { Mark::Dashed } else { Mark::Line },
                })
                .collect();
            // Level with the top of the data area.
            let top = data_rect(&chart).0.1 - area.get_base_pixel().1;
            let legend_area = legend_area.margin(top.max(0) as u32, 0, 0, 0);
            draw_legend(&legend_area, &entries, LABEL_PX, LegendLayout::Column)?
        } else {
            None
        };
        layout.push(PanelLayout {
            data: data_rect(&chart),
            legend,
            x_ticks: x_ticks.labels((x0, x1)),
            y_ticks: y_ticks.labels((y0, y1)),
        });
    }
    root.present()?;
    Ok(layout)
}

/// Draws every figure into `dir` as `NAME.png` and `NAME.svg`; returns the files.
pub(super) fn write_all(
    rec: &Recording,
    dir: &Path,
    font: Option<&Path>,
) -> Result<Vec<PathBuf>, ReportError> {
    ensure_font(font)?;
    let mut written = Vec::new();
    for fig in build(rec) {
        let png = dir.join(format!("{}.png", fig.stem));
        let svg = dir.join(format!("{}.svg", fig.stem));
        let fail = |path: &Path, e: &dyn std::fmt::Display| ReportError::Figure {
            path: path.to_owned(),
            reason: e.to_string(),
        };
        draw(&BitMapBackend::new(&png, SIZE_PX).into_drawing_area(), &fig)
            .map_err(|e| fail(&png, &e))?;
        draw(&SVGBackend::new(&svg, SIZE_PX).into_drawing_area(), &fig)
            .map_err(|e| fail(&svg, &e))?;
        written.push(png);
        written.push(svg);
    }
    if !rec.sync_release_us.is_empty() {
        let timing = rec.last_bus.as_ref().and_then(|b| b.sync_timing);
        let hist = SyncHistogram::of(&rec.sync_release_us);
        for path in [dir.join("sync_jitter.png"), dir.join("sync_jitter.svg")] {
            let drawn = if path.extension().is_some_and(|e| e == "png") {
                draw_sync_histogram(
                    &BitMapBackend::new(&path, SIZE_PX).into_drawing_area(),
                    &hist,
                    timing.as_ref(),
                )
                .map_err(|e| e.to_string())
            } else {
                draw_sync_histogram(
                    &SVGBackend::new(&path, SIZE_PX).into_drawing_area(),
                    &hist,
                    timing.as_ref(),
                )
                .map_err(|e| e.to_string())
            };
            drawn.map_err(|reason| ReportError::Figure {
                path: path.clone(),
                reason,
            })?;
            written.push(path);
        }
    }
    Ok(written)
}

/// SYNC release errors counted in bins of a tenth of a decade.
pub(super) struct SyncHistogram {
    /// (lower edge, upper edge, count), µs, of the bins that hold any.
    pub(super) bins: Vec<(f64, f64, u64)>,
    pub(super) total: u64,
}

/// Bins per decade of the release-error histogram.
const BINS_PER_DECADE: f64 = 10.0;

impl SyncHistogram {
    /// Errors below 1 µs count in the first bin (1 µs).
    pub(super) fn of(errors_us: &[f32]) -> Self {
        let mut counts = BTreeMap::<i32, u64>::new();
        for &e in errors_us {
            let e = f64::from(e);
            // NaN and anything below 1 µs fall into the first bin.
            let k = if e > 1.0 {
                (e.log10() * BINS_PER_DECADE).floor() as i32
            } else {
                0
            };
            *counts.entry(k).or_default() += 1;
        }
        let edge = |k: i32| 10f64.powf(f64::from(k) / BINS_PER_DECADE);
        Self {
            bins: counts
                .into_iter()
                .map(|(k, n)| (edge(k), edge(k + 1), n))
                .collect(),
            total: errors_us.len() as u64,
        }
    }
}

fn draw_sync_histogram<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    hist: &SyncHistogram,
    timing: Option<&pamrig_timing::pacing::SyncTimingReport>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let title = match timing {
        Some(t) => format!(
            "SYNC release error, {} SYNCs: p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs, {} overruns",
            hist.total,
            t.sync_jitter_us.p50,
            t.sync_jitter_us.p99,
            t.sync_jitter_us.p999,
            t.sync_jitter_us.max,
            t.overruns
        ),
        None => format!("SYNC release error, {} SYNCs", hist.total),
    };
    let root = root.titled(&title, ("sans-serif", 20))?;
    let period_us = timing.map_or(2000.0, |t| t.period_us);
    let x_hi = hist.bins.last().map_or(10.0, |b| b.1).max(period_us * 1.5);
    let y_hi = hist.bins.iter().map(|b| b.2).max().unwrap_or(1) as f64 * 2.0;
    // The legend in a row of its own under the axes.
    let height = root.dim_in_pixel().1;
    let legend_row_px = LABEL_PX + 40;
    let (plot_area, legend_area) =
        root.split_vertically(height.saturating_sub(legend_row_px) as i32);
    let mut chart = ChartBuilder::on(&plot_area)
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(80)
        .build_cartesian_2d((1.0..x_hi).log_scale(), (0.8..y_hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("release error, actual − ideal (µs)")
        .y_desc("SYNCs")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .label_style(("sans-serif", LABEL_PX))
        .axis_desc_style(("sans-serif", LABEL_PX))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    let bar = COLORS[0];
    chart.draw_series(
        hist.bins
            .iter()
            .map(|&(lo, hi, n)| Rectangle::new([(lo, 0.8), (hi, n as f64)], bar.filled())),
    )?;
    let red = COLORS[1];
    chart.draw_series(DashedLineSeries::new(
        [(period_us, 0.8), (period_us, y_hi)],
        6,
        4,
        red.stroke_width(2),
    ))?;
    let entries = [
        LegendEntry {
            name: "SYNCs per bin (10 per decade)".to_owned(),
            color: bar,
            mark: Mark::Bar,
        },
        LegendEntry {
            name: format!(
                "one period ({:.1} ms): later, a slot passes without SYNC",
                period_us * 1e-3
            ),
            color: red,
            mark: Mark::Dashed,
        },
    ];
    draw_legend(
        &legend_area.margin(0, 0, 80, 0),
        &entries,
        LABEL_PX,
        LegendLayout::Row,
    )?;
    root.present()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use pamrig_record::{Estimates, Posture};

    /// A recording whose θ and θ_d swing by `amp_deg` around `centre_deg`
    /// over `t_span_s`, and whose β̂ and d̂ move by `amp` (in their units).
    fn recording(t_span_s: f64, centre_deg: f64, amp_deg: f64) -> Recording {
        let mut rec = Recording::default();
        for c in 0..200u64 {
            let t_s = c as f64 / 199.0 * t_span_s;
            let s = (c as f64 * 0.1).sin();
            let th = |phase: f64| (centre_deg + amp_deg * (s + phase)).to_radians();
            rec.posture.push(Posture {
                cycle: c,
                t_s,
                counted: true,
                theta_rad: [th(0.0), th(0.1)],
                theta_d_rad: [th(0.05), th(0.15)],
                e_rad: [th(0.0) - th(0.05), th(0.1) - th(0.15)],
                z2: [0.0; 2],
            });
            rec.estimates.push(Estimates {
                cycle: c,
                t_s,
                dc1: [centre_deg + amp_deg * s, -amp_deg * s],
                dc2: [Some(1e3 * amp_deg * s), None, Some(0.0)],
                beta_t: [centre_deg + amp_deg * s; 8],
                beta_p: None,
            });
        }
        rec
    }

    fn disjoint(a: PixelRect, b: PixelRect) -> bool {
        a.1.0 <= b.0.0 || b.1.0 <= a.0.0 || a.1.1 <= b.0.1 || b.1.1 <= a.0.1
    }

    /// Every `font-size` an SVG's text is written in, px.
    fn font_sizes(svg: &str) -> Vec<f64> {
        svg.split("font-size=\"")
            .skip(1)
            .map(|rest| rest.split('"').next().unwrap().parse().unwrap())
            .collect()
    }

    /// Every figure over time spans and value ranges from 10⁻⁹ to 10⁶:
    /// at least three ticks on each axis of each panel, each label written
    /// in the SVG; every text at least 12 px; a legend outside the data.
    #[test]
    fn every_panel_has_ticks_a_readable_title_and_its_legend_beside_the_data() {
        ensure_font(None).unwrap();
        let mut checked = 0;
        for (t_span_s, centre, amp) in [
            (60.0, 0.0, 3.0),
            (1e-6, 1.0, 1e-9),
            (2.0, -0.01, 0.39),
            (1e5, 1e6, 2e5),
            (15.0, 5.0, 1e-3),
        ] {
            let rec = recording(t_span_s, centre, amp);
            for fig in build(&rec) {
                let mut svg = String::new();
                let layout = draw(
                    &SVGBackend::with_string(&mut svg, SIZE_PX).into_drawing_area(),
                    &fig,
                )
                .unwrap();
                let what = format!("{} over {t_span_s} s at {centre} ± {amp}", fig.title);
                assert!(svg.contains(fig.title), "{what}");
                let sizes = font_sizes(&svg);
                assert!(
                    !sizes.is_empty() && sizes.iter().all(|s| *s >= 12.0),
                    "{what}: {sizes:?}"
                );
                assert_eq!(layout.len(), fig.panels.len(), "{what}");
                for (l, panel) in layout.iter().zip(&fig.panels) {
                    assert!(l.x_ticks.len() >= 3, "{what}: x {:?}", l.x_ticks);
                    assert!(l.y_ticks.len() >= 3, "{what}: y {:?}", l.y_ticks);
                    for label in l.x_ticks.iter().chain(&l.y_ticks) {
                        assert!(
                            svg.contains(&format!(">\n{label}\n</text>")),
                            "{what}: {label} not drawn"
                        );
                    }
                    match l.legend {
                        Some(box_px) => assert!(disjoint(box_px, l.data), "{what}: {l:?}"),
                        None => assert!(panel.series.len() <= 1, "{what}: no legend"),
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 50, "{checked}");
    }

    /// A desired trace and its actual one never share a colour, in the
    /// figure and in the SVG drawn.
    #[test]
    fn desired_and_actual_traces_differ_in_colour_and_dash() {
        ensure_font(None).unwrap();
        let rec = recording(60.0, 0.0, 3.0);
        let mut pairs = 0;
        for fig in build(&rec) {
            let mut svg = String::new();
            draw(
                &SVGBackend::with_string(&mut svg, SIZE_PX).into_drawing_area(),
                &fig,
            )
            .unwrap();
            for panel in &fig.panels {
                let desired = panel.series.iter().find(|s| s.name == "desired");
                let actual = panel
                    .series
                    .iter()
                    .find(|s| s.name == "actual" || s.name == "measured");
                if let (Some(d), Some(a)) = (desired, actual) {
                    assert_ne!(d.color, a.color, "{}", fig.title);
                    assert!(d.dashed && !a.dashed, "{}", fig.title);
                    for c in [d.color, a.color] {
                        let hex = format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2);
                        assert!(svg.contains(&hex), "{}: {hex} not drawn", fig.title);
                    }
                    pairs += 1;
                }
            }
        }
        // Tracking θx, θy; the pressures' three are empty here but paired.
        assert_eq!(pairs, 5);
    }

    /// The SYNC histogram: its legend in a row below the axes, not on the bars.
    #[test]
    fn the_sync_histogram_writes_no_text_under_12_px() {
        ensure_font(None).unwrap();
        let hist = SyncHistogram::of(&[3.0, 12.0, 40.0, 2500.0]);
        let mut svg = String::new();
        draw_sync_histogram(
            &SVGBackend::with_string(&mut svg, SIZE_PX).into_drawing_area(),
            &hist,
            None,
        )
        .unwrap();
        let sizes = font_sizes(&svg);
        assert!(sizes.iter().all(|s| *s >= 12.0), "{sizes:?}");
        assert!(svg.contains("SYNCs per bin"));
    }
}
