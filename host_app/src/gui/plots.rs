//! The time plots: a rolling window over the history, paused to pan and zoom, every line min/max-decimated per pixel column.

use egui::{Color32, Id};
use egui_plot::{Legend, Line, Plot, PlotPoints};

use crate::control::parameters::BETA_NAMES;
use crate::gui::history::History;
use crate::live::Row;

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

/// One line of a plot: its name, colour, dashed or not, and its value.
struct Series {
    name: String,
    color: Color32,
    dashed: bool,
    value: Box<dyn Fn(&Row) -> f64>,
}

fn series(name: &str, color: Color32, value: impl Fn(&Row) -> f64 + 'static) -> Series {
    Series {
        name: name.to_owned(),
        color,
        dashed: false,
        value: Box::new(value),
    }
}

fn dashed(name: &str, color: Color32, value: impl Fn(&Row) -> f64 + 'static) -> Series {
    Series {
        dashed: true,
        ..series(name, color, value)
    }
}

/// The β̂_t plots: which two coordinates, and the factor to the unit shown.
struct BetaGroup {
    id: &'static str,
    title: &'static str,
    first: usize,
    factor: f64,
}

const BETA_GROUPS: [BetaGroup; 4] = [
    BetaGroup {
        id: "beta_disturbance",
        title: "β_t: constant disturbance d_t0, N·m (dashed: the prior's bounds)",
        first: 0,
        factor: 1.0,
    },
    BetaGroup {
        id: "beta_area",
        title: "β_t: area correction ΔA at the bias contraction, and its shape, cm²",
        first: 2,
        factor: 1e4,
    },
    BetaGroup {
        id: "beta_residual",
        title: "β_t: residual force correction ΔF_r at the bias contraction, and its shape, N",
        first: 4,
        factor: 1.0,
    },
    BetaGroup {
        id: "beta_friction",
        title: "β_t: friction correction at the bias contraction and the reference pressure, and its shape, N",
        first: 6,
        factor: 1.0,
    },
];

/// The plots, by name in the toolbar, in the order drawn.
pub const PLOT_NAMES: [&str; 7] = ["θ", "error", "d_c1", "d_c2", "β_t", "pressure", "duty"];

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
        let deg = f64::to_degrees;
        let plots: Vec<(&str, &str, Vec<Series>)> = vec![
            (
                "theta",
                "θ and θ_d, °",
                vec![
                    series("θx", AXIS_COLORS[0], move |r| deg(r.theta_rad[0])),
                    series("θy", AXIS_COLORS[1], move |r| deg(r.theta_rad[1])),
                    dashed("θx_d", AXIS_COLORS[0], move |r| deg(r.theta_d_rad[0])),
                    dashed("θy_d", AXIS_COLORS[1], move |r| deg(r.theta_d_rad[1])),
                ],
            ),
            (
                "error",
                "error z1 = θ − θ_d, °",
                vec![
                    series("e x", AXIS_COLORS[0], move |r| deg(r.error_rad[0])),
                    series("e y", AXIS_COLORS[1], move |r| deg(r.error_rad[1])),
                ],
            ),
            (
                "dc1",
                "disturbance estimate d_c1 (host), N·m",
                vec![
                    series("d_c1 x", AXIS_COLORS[0], |r| r.dc1_n_m[0]),
                    series("d_c1 y", AXIS_COLORS[1], |r| r.dc1_n_m[1]),
                ],
            ),
            (
                "dc2",
                if dc2_reported {
                    "disturbance estimate d_c2 (nodes), kPa/s"
                } else {
                    "d_c2 (nodes): not reported on this source"
                },
                (0..3)
                    .map(|i| {
                        series(&format!("d_c2 {}", i + 1), MUSCLE_COLORS[i], move |r| {
                            r.dc2_pa_s[i] * 1e-3
                        })
                    })
                    .collect(),
            ),
            (
                "pressure",
                "p and p_d, kPa",
                (0..3)
                    .flat_map(|i| {
                        [
                            series(&format!("p{}", i + 1), MUSCLE_COLORS[i], move |r| {
                                r.p_pa[i] * 1e-3
                            }),
                            dashed(&format!("p_d{}", i + 1), MUSCLE_COLORS[i], move |r| {
                                r.p_d_pa[i] * 1e-3
                            }),
                        ]
                    })
                    .collect(),
            ),
            (
                "duty",
                "duty command u, %",
                (0..3)
                    .map(|i| {
                        series(&format!("u{}", i + 1), MUSCLE_COLORS[i], move |r| {
                            r.duty[i] * 100.0
                        })
                    })
                    .collect(),
            ),
        ];
        // β̂_t in physical units, two coordinates a plot, each against its bounds.
        let beta_index = PLOT_NAMES.iter().position(|n| *n == "β_t").unwrap_or(4);
        let mut plots: Vec<(&str, String, Vec<Series>, bool)> = plots
            .into_iter()
            .enumerate()
            .map(|(k, (id, title, lines))| {
                let toggle = if k < beta_index { k } else { k + 1 };
                (id, title.to_owned(), lines, shown[toggle])
            })
            .collect();
        let beta_plots = BETA_GROUPS.iter().map(|g| {
            let mut lines: Vec<Series> = (g.first..g.first + 2)
                .map(|k| {
                    let f = g.factor;
                    series(BETA_NAMES[k], BETA_COLORS[k], move |r| r.beta[k] * f)
                })
                .collect();
            if let Some(b) = beta_bounds {
                for k in g.first..g.first + 2 {
                    for v in b[k] {
                        let value = v * g.factor;
                        // Named as the estimate, so the legend shows one entry for the three.
                        lines.push(dashed(BETA_NAMES[k], BETA_COLORS[k], move |_| value));
                    }
                }
            }
            (g.id, g.title.to_owned(), lines, shown[beta_index])
        });
        let tail = plots.split_off(beta_index);
        plots.extend(beta_plots);
        plots.extend(tail);
        let n_shown = plots.iter().filter(|p| p.3).count().max(1);
        let height = ((ui.available_height() - 8.0) / n_shown as f32).max(130.0);
        let columns = ui.available_width().max(100.0) as usize;
        let group = Id::unique("time_plots");
        let plots = plots
            .into_iter()
            .filter_map(|(id, title, lines, s)| s.then_some((id, title, lines)));
        egui::ScrollArea::vertical().show(ui, |ui| {
            for (id, title, lines) in plots {
                ui.label(egui::RichText::new(title).small().strong());
                let paused = self.paused;
                let points = &mut self.points;
                Plot::new(id)
                    .height(height - 18.0)
                    .legend(Legend::default().position(egui_plot::Corner::LeftTop))
                    .link_axis(group, [true, false])
                    .link_cursor(group, [true, false])
                    .allow_drag(paused)
                    .allow_zoom(paused)
                    .allow_scroll(paused)
                    .allow_boxed_zoom(paused)
                    .show(ui, |plot| {
                        let (t0, t1) = if paused {
                            let b = plot.plot_bounds();
                            (b.min()[0], b.max()[0])
                        } else {
                            plot.set_plot_bounds_x((now - window_s)..=now);
                            plot.set_auto_bounds([false, true]);
                            (now - window_s, now)
                        };
                        for s in &lines {
                            history.decimate(t0, t1, columns, &s.value, points);
                            let mut line =
                                Line::new(s.name.clone(), PlotPoints::new(points.clone()))
                                    .color(s.color)
                                    .width(1.5);
                            if s.dashed {
                                line = line.style(egui_plot::LineStyle::dashed_dense());
                            }
                            plot.line(line);
                        }
                    });
            }
        });
    }
}
