//! The time plots: a rolling window over the history, paused to pan and zoom, every line min/max-decimated per pixel column.

use std::ops::RangeInclusive;

use egui::{Color32, Id, Rangef};
use egui::{Stroke, Vec2};
use egui_plot::{AxisHints, GridInput, GridMark, Line, LineStyle, Plot, PlotPoints};

use crate::history::{History, ch};
use pamrig_experiment::view::BETA_NAMES;
use pamrig_report::ticks;

/// Colours of the three muscles, and of the θx/θy axes.
pub const MUSCLE_COLORS: [Color32; 3] = [
    Color32::from_rgb(230, 85, 70),
    Color32::from_rgb(80, 180, 90),
    Color32::from_rgb(70, 130, 230),
];
const AXIS_COLORS: [Color32; 2] = [
    Color32::from_rgb(240, 150, 40),
    Color32::from_rgb(170, 100, 230),
];
const BETA_COLORS: [Color32; 8] = [
    Color32::from_rgb(240, 150, 40),
    Color32::from_rgb(170, 100, 230),
    Color32::from_rgb(230, 85, 70),
    Color32::from_rgb(80, 180, 90),
    Color32::from_rgb(70, 130, 230),
    Color32::from_rgb(200, 200, 60),
    Color32::from_rgb(60, 200, 200),
    Color32::from_rgb(200, 110, 160),
];

/// What a line draws: a quantity of the history (a channel of
/// [`crate::history::ch`] times a factor to the unit shown), or a constant.
#[derive(Clone, Copy, Debug)]
enum Value {
    Channel { channel: usize, factor: f64 },
    Constant(f64),
}

/// One line of a plot: its name, colour, dashed or not, and its value.
struct Series {
    name: String,
    color: Color32,
    dashed: bool,
    value: Value,
}

fn series(name: &str, color: Color32, channel: usize, factor: f64) -> Series {
    Series {
        name: name.to_owned(),
        color,
        dashed: false,
        value: Value::Channel { channel, factor },
    }
}

/// A desired (reference) trace against the actual one in `color`: dashed,
/// in [`desired_color`].
fn dashed(name: &str, color: Color32, channel: usize, factor: f64) -> Series {
    Series {
        dashed: true,
        ..series(name, desired_color(color), channel, factor)
    }
}

/// The colour of a desired trace against an actual one in `actual`: the
/// report's rule (the same hue, halfway to white), so that the two never
/// share a colour.
pub fn desired_color(actual: Color32) -> Color32 {
    let [r, g, b] = pamrig_report::figures::desired_rgb([actual.r(), actual.g(), actual.b()]);
    Color32::from_rgb(r, g, b)
}

/// Text size of a plot's title, points.
pub const TITLE_SIZE: f32 = 13.0;
/// Text size of a legend's entries, points.
pub const LEGEND_SIZE: f32 = 12.0;
/// The dash of a desired trace, points.
pub const DASH: LineStyle = LineStyle::Dashed { length: 8.0 };

/// A legend in a row of its own, outside the plot: each entry a short line
/// (dashed for a dashed trace) and its name, both in the trace's colour.
pub fn legend_row_ui<'a>(
    ui: &mut egui::Ui,
    entries: impl IntoIterator<Item = (&'a str, Color32, bool)>,
) {
    for (name, color, dashed) in entries {
        let (rect, _) = ui.allocate_exact_size(Vec2::new(22.0, LEGEND_SIZE), egui::Sense::hover());
        let (a, b) = (rect.left_center(), rect.right_center());
        let stroke = Stroke::new(2.0, color);
        if dashed {
            ui.painter()
                .extend(egui::Shape::dashed_line(&[a, b], stroke, 5.0, 3.0));
        } else {
            ui.painter().line_segment([a, b], stroke);
        }
        ui.label(egui::RichText::new(name).size(LEGEND_SIZE).color(color));
        ui.add_space(6.0);
    }
}

fn constant(name: &str, color: Color32, value: f64) -> Series {
    Series {
        name: name.to_owned(),
        color,
        dashed: true,
        value: Value::Constant(value),
    }
}

/// The β̂_t plots: which two coordinates, and the factor to the unit shown.
struct BetaGroup {
    id: &'static str,
    title: &'static str,
    first: usize,
    factor: f64,
    unit: &'static str,
}

const BETA_GROUPS: [BetaGroup; 4] = [
    BetaGroup {
        id: "beta_disturbance",
        title: "β_t: constant disturbance d_t0, N·m (dashed: the prior's bounds)",
        first: 0,
        factor: 1.0,
        unit: "N·m",
    },
    BetaGroup {
        id: "beta_area",
        title: "β_t: area correction ΔA at the bias contraction, and its shape, cm²",
        first: 2,
        factor: 1e4,
        unit: "cm²",
    },
    BetaGroup {
        id: "beta_residual",
        title: "β_t: residual force correction ΔF_r at the bias contraction, and its shape, N",
        first: 4,
        factor: 1.0,
        unit: "N",
    },
    BetaGroup {
        id: "beta_friction",
        title: "β_t: friction correction at the bias contraction and the reference pressure, and its shape, N",
        first: 6,
        factor: 1.0,
        unit: "N",
    },
];

/// The plots, by name in the toolbar, in the order drawn.
pub const PLOT_NAMES: [&str; 7] = ["θ", "error", "d_c1", "d_c2", "β_t", "pressure", "duty"];

/// Grid lines closer than this are hidden, px (egui_plot's default, set
/// here because [`grid_marks`] reads the scale from it).
pub(crate) const GRID_MIN_PX: f32 = 8.0;
/// Least distance between two labelled ticks, px: on the y axis a label's
/// height with room, little enough that the least plot (95 px inside its
/// axes) has two labels at any range (a 1-2-5 step is at most 2.5 times
/// this); on the x axis room for a "123.5 s".
const Y_LABEL_PX: f64 = 16.0;
const X_LABEL_PX: f64 = 80.0;
/// Height of a plot's title row, px.
const PLOT_TITLE_PX: f32 = 22.0;
/// Width of a y axis with labels up to "-0.25" and its unit beside them, px.
const Y_AXIS_MIN_PX: f32 = 46.0;

/// Grid marks at least `label_px` apart on an axis, one step of 1, 2 or
/// 5 × 10ⁿ apart, each labelled: the axis reads at every range (egui_plot's
/// own powers of ten leave a small range with the one label "0").
pub(crate) fn grid_marks(input: &GridInput, label_px: f64) -> Vec<GridMark> {
    // `base_step_size` is the value of GRID_MIN_PX pixels.
    let value_per_px = input.base_step_size / f64::from(GRID_MIN_PX);
    let Some(step) = ticks::nice_step(value_per_px * label_px) else {
        return Vec::new();
    };
    let (lo, hi) = input.bounds;
    let (first, last) = ((lo / step).ceil(), (hi / step).floor());
    if !(first.is_finite() && last.is_finite()) || last - first > 1000.0 {
        return Vec::new();
    }
    (0..=(last - first) as i64)
        .map(|i| GridMark {
            value: (first + i as f64) * step,
            step_size: step,
        })
        .collect()
}

pub(crate) fn tick_text(mark: GridMark, range: &RangeInclusive<f64>) -> String {
    ticks::tick_label(mark.value, mark.step_size, (*range.start(), *range.end()))
}

/// State of the plot area: paused or rolling, and the scratch buffer.
#[derive(Debug, Default)]
pub struct TimePlots {
    /// Rolling (`false`) or frozen for panning and zooming (`true`).
    pub paused: bool,
    /// The newest time shown while paused, s.
    paused_at_s: Option<f64>,
    points: Vec<[f64; 2]>,
}

impl TimePlots {
    /// Pauses or resumes the rolling window.
    pub fn set_paused(&mut self, paused: bool, now_s: f64) {
        self.paused = paused;
        self.paused_at_s = paused.then_some(now_s);
    }

    /// Every plot, stacked, `window_s` wide; `beta_bounds` are β̂_t's
    /// prior box (drawn dashed when known) and `dc2_reported` says whether
    /// the nodes' d̂c2 can be shown.
    pub fn ui(
        &mut self,
        ui: &mut egui::Ui,
        history: &History,
        window_s: f64,
        beta_bounds: Option<[[f64; 2]; 8]>,
        dc2_reported: bool,
        shown: [bool; 7],
    ) {
        let now = match (self.paused, self.paused_at_s, history.last()) {
            (true, Some(t), _) => t,
            (_, _, Some(last)) => last.t_s,
            _ => 0.0,
        };
        let deg = 180.0 / std::f64::consts::PI;
        let plots: Vec<(&str, &str, &str, Vec<Series>)> = vec![
            (
                "theta",
                "θ and θ_d, °",
                "°",
                vec![
                    series("θx", AXIS_COLORS[0], ch::THETA, deg),
                    series("θy", AXIS_COLORS[1], ch::THETA + 1, deg),
                    dashed("θx_d", AXIS_COLORS[0], ch::THETA_D, deg),
                    dashed("θy_d", AXIS_COLORS[1], ch::THETA_D + 1, deg),
                ],
            ),
            (
                "error",
                "error z1 = θ − θ_d, °",
                "°",
                vec![
                    series("e x", AXIS_COLORS[0], ch::ERROR, deg),
                    series("e y", AXIS_COLORS[1], ch::ERROR + 1, deg),
                ],
            ),
            (
                "dc1",
                "disturbance estimate d_c1 (host), N·m",
                "N·m",
                vec![
                    series("d_c1 x", AXIS_COLORS[0], ch::DC1, 1.0),
                    series("d_c1 y", AXIS_COLORS[1], ch::DC1 + 1, 1.0),
                ],
            ),
            (
                "dc2",
                if dc2_reported {
                    "disturbance estimate d_c2 (nodes), kPa/s"
                } else {
                    "d_c2 (nodes): not reported on this source"
                },
                "kPa/s",
                (0..3)
                    .map(|i| {
                        series(
                            &format!("d_c2 {}", i + 1),
                            MUSCLE_COLORS[i],
                            ch::DC2 + i,
                            1e-3,
                        )
                    })
                    .collect(),
            ),
            (
                "pressure",
                "p and p_d, kPa",
                "kPa",
                (0..3)
                    .flat_map(|i| {
                        [
                            series(&format!("p{}", i + 1), MUSCLE_COLORS[i], ch::P + i, 1e-3),
                            dashed(
                                &format!("p_d{}", i + 1),
                                MUSCLE_COLORS[i],
                                ch::P_D + i,
                                1e-3,
                            ),
                        ]
                    })
                    .collect(),
            ),
            (
                "duty",
                "duty command u, %",
                "%",
                (0..3)
                    .map(|i| {
                        series(
                            &format!("u{}", i + 1),
                            MUSCLE_COLORS[i],
                            ch::DUTY + i,
                            100.0,
                        )
                    })
                    .collect(),
            ),
        ];
        // β̂_t in physical units, two coordinates a plot, each against its bounds.
        let beta_index = PLOT_NAMES.iter().position(|n| *n == "β_t").unwrap_or(4);
        let mut plots: Vec<(&str, String, &str, Vec<Series>, bool)> = plots
            .into_iter()
            .enumerate()
            .map(|(k, (id, title, unit, lines))| {
                let toggle = if k < beta_index { k } else { k + 1 };
                (id, title.to_owned(), unit, lines, shown[toggle])
            })
            .collect();
        let beta_plots = BETA_GROUPS.iter().map(|g| {
            let mut lines: Vec<Series> = (g.first..g.first + 2)
                .map(|k| series(BETA_NAMES[k], BETA_COLORS[k], ch::BETA + k, g.factor))
                .collect();
            if let Some(b) = beta_bounds {
                for k in g.first..g.first + 2 {
                    for v in b[k] {
                        // Named as the estimate, so the legend shows one entry for the three.
                        lines.push(constant(BETA_NAMES[k], BETA_COLORS[k], v * g.factor));
                    }
                }
            }
            (g.id, g.title.to_owned(), g.unit, lines, shown[beta_index])
        });
        let tail = plots.split_off(beta_index);
        plots.extend(beta_plots);
        plots.extend(tail);
        let n_shown = plots.iter().filter(|p| p.4).count().max(1);
        let height = ((ui.available_height() - 8.0) / n_shown as f32).max(130.0);
        let columns = ui.available_width().max(100.0) as usize;
        let group = Id::unique("time_plots");
        let plots = plots
            .into_iter()
            .filter_map(|(id, title, unit, lines, s)| s.then_some((id, title, unit, lines)));
        egui::ScrollArea::vertical().show(ui, |ui| {
            for (id, title, unit, lines) in plots {
                // The title, and the legend beside it: outside the data.
                ui.horizontal(|ui| {
                    ui.label(egui::RichText::new(&title).size(TITLE_SIZE).strong());
                    ui.add_space(12.0);
                    let mut named: Vec<&str> = Vec::new();
                    let entries = lines.iter().filter(|s| {
                        // A prior bound is named as its estimate: one entry for the three.
                        let new = !named.contains(&s.name.as_str());
                        named.push(&s.name);
                        new
                    });
                    legend_row_ui(ui, entries.map(|s| (s.name.as_str(), s.color, s.dashed)));
                });
                // A plot scrolled out of view keeps its place and axes but
                // draws no line: nothing of it would be seen.
                let visible = ui.is_rect_visible(egui::Rect::from_min_size(
                    ui.cursor().min,
                    egui::vec2(ui.available_width(), height - PLOT_TITLE_PX),
                ));
                let paused = self.paused;
                let points = &mut self.points;
                Plot::new(id)
                    .height(height - PLOT_TITLE_PX)
                    .link_axis(group, [true, false])
                    .link_cursor(group, [true, false])
                    .allow_drag(paused)
                    .allow_zoom(paused)
                    .allow_scroll(paused)
                    .allow_boxed_zoom(paused)
                    .grid_spacing(Rangef::new(GRID_MIN_PX, 300.0))
                    .x_grid_spacer(|input| grid_marks(&input, X_LABEL_PX))
                    .y_grid_spacer(|input| grid_marks(&input, Y_LABEL_PX))
                    .x_axis_formatter(|mark, range| format!("{} s", tick_text(mark, range)))
                    .custom_y_axes(vec![
                        AxisHints::new_y()
                            .label(unit)
                            // One width for every plot, so their time axes line up.
                            .min_thickness(Y_AXIS_MIN_PX)
                            .formatter(tick_text)
                            // Every mark is a labelled one: show them all.
                            .label_spacing(Rangef::new(0.0, 1.0)),
                    ])
                    .show(ui, |plot| {
                        let (t0, t1) = if paused {
                            let b = plot.plot_bounds();
                            (b.min()[0], b.max()[0])
                        } else {
                            plot.set_plot_bounds_x((now - window_s)..=now);
                            plot.set_auto_bounds([false, true]);
                            (now - window_s, now)
                        };
                        for s in lines.iter().filter(|_| visible) {
                            match s.value {
                                Value::Channel { channel, factor } => {
                                    history.decimate(t0, t1, columns, channel, factor, points)
                                }
                                Value::Constant(v) => {
                                    points.clear();
                                    points.extend([[t0, v], [t1, v]]);
                                }
                            }
                            let mut line =
                                Line::new(s.name.clone(), PlotPoints::new(points.clone()))
                                    .color(s.color)
                                    .width(1.5);
                            if s.dashed {
                                line = line.style(DASH);
                            }
                            plot.line(line);
                        }
                    });
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use egui_plot::GridInput;

    use super::{GRID_MIN_PX, Y_LABEL_PX, grid_marks, tick_text};

    /// The least plot's 95 px over ranges from 10⁻⁷ to 10⁶ (the tracking
    /// error's ±0.25°, a β̂ near zero, ±100 N·m, a pressure in Pa), around
    /// zero and away from it.
    #[test]
    fn a_plot_axis_shows_several_distinct_values_at_every_range() {
        let height_px = 95.0;
        let mut span = 1e-7;
        while span < 1e6 {
            for centre in [0.0, 0.3 * span, -7.1 * span, 1000.0 * span] {
                let bounds = (centre - span / 2.0, centre + span / 2.0);
                let input = GridInput {
                    bounds,
                    base_step_size: span / height_px * f64::from(GRID_MIN_PX),
                };
                let marks = grid_marks(&input, Y_LABEL_PX);
                let range = bounds.0..=bounds.1;
                let labels: Vec<String> = marks.iter().map(|m| tick_text(*m, &range)).collect();
                assert!(labels.len() >= 2, "{bounds:?}: {labels:?}");
                let step_px = marks[0].step_size / span * height_px;
                assert!(step_px >= Y_LABEL_PX, "{bounds:?}: {step_px} px");
                for pair in labels.windows(2) {
                    assert_ne!(pair[0], pair[1], "{bounds:?}: {labels:?}");
                }
                assert!(
                    labels
                        .iter()
                        .any(|l| l.parse::<f64>().is_ok_and(|v| v != 0.0)),
                    "{bounds:?}: {labels:?}"
                );
            }
            span *= 1.37;
        }
    }

    #[test]
    fn a_degenerate_axis_gets_no_marks_rather_than_a_panic() {
        for (bounds, base_step_size) in [
            ((0.0, 1.0), 0.0),
            ((0.0, 1.0), f64::NAN),
            ((f64::NEG_INFINITY, f64::INFINITY), 0.1),
            ((0.0, 1e12), 1e-12),
        ] {
            let marks = grid_marks(
                &GridInput {
                    bounds,
                    base_step_size,
                },
                Y_LABEL_PX,
            );
            assert!(marks.len() <= 1001, "{bounds:?}: {} marks", marks.len());
        }
    }
}
