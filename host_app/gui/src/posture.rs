//! The posture views: a top view of the tilted platform with its muscles coloured by pressure, and θx–θy desired against actual.

use egui::{Color32, Pos2, Sense, Stroke, Vec2};
use egui_plot::{AxisHints, Line, Plot, PlotPoints, Points};
use nalgebra::{Vector2, Vector3};
use pamrig_experiment::view::{Geometry, rotation_and_partials};

use crate::history::History;
use crate::plots::{GRID_MIN_PX, grid_marks, legend_row_ui, tick_text};

/// Least distance between two labelled ticks of the θ plane, px: 2° or 5°
/// steps on its ±7°, at least three ticks on each axis.
const PLANE_LABEL_PX: f64 = 36.0;
/// Height of the θ plane's legend row, px.
const PLANE_LEGEND_PX: f32 = 20.0;

/// Tilt at the edge of the top view's tilt rings, rad (the joint stops at 12°).
const TILT_SCALE_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// Highest pressure of the colour scale, Pa gauge.
const PRESSURE_SCALE_PA: f64 = 600_000.0;

/// Colour of the actual posture.
pub const ACTUAL_COLOR: Color32 = Color32::from_rgb(255, 160, 40);
/// Colour of the desired posture.
pub const DESIRED_COLOR: Color32 = Color32::from_rgb(120, 170, 255);

/// Colour of a gauge pressure: blue (vented) through green to red (0.6 MPa).
pub fn pressure_color(p_pa: f64) -> Color32 {
    if !p_pa.is_finite() {
        return Color32::GRAY;
    }
    let u = (p_pa / PRESSURE_SCALE_PA).clamp(0.0, 1.0) as f32;
    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let (r, g, b) = if u < 0.5 {
        let t = u * 2.0;
        (
            lerp(40.0, 60.0, t),
            lerp(110.0, 200.0, t),
            lerp(230.0, 80.0, t),
        )
    } else {
        let t = (u - 0.5) * 2.0;
        (
            lerp(60.0, 235.0, t),
            lerp(200.0, 60.0, t),
            lerp(80.0, 40.0, t),
        )
    };
    Color32::from_rgb(r as u8, g as u8, b as u8)
}

/// Where the platform normal leans, seen from above, for a small tilt:
/// R·ẑ = (sin θy cos θx, −sin θx, …).
fn lean(theta_rad: [f64; 2]) -> (f64, f64) {
    let (r, _, _) = rotation_and_partials(&Vector2::new(theta_rad[0], theta_rad[1]));
    let n = r * Vector3::z();
    (n.x, n.y)
}

/// The top view: the platform (its attachment points, the higher ones
/// larger), each muscle a disc in its pressure's colour with its pressure,
/// and the lean of the platform normal on rings at 5° and 10° of tilt, for
/// the actual and the desired posture.
pub fn top_view_ui(
    ui: &mut egui::Ui,
    geometry: &Geometry,
    theta_rad: [f64; 2],
    theta_d_rad: [f64; 2],
    p_pa: [f64; 3],
    size: f32,
) {
    let (response, painter) = ui.allocate_painter(Vec2::splat(size), Sense::hover());
    let rect = response.rect;
    let center = rect.center();
    let visuals = ui.visuals();
    painter.rect_filled(rect, 4.0, visuals.extreme_bg_color);
    let radius = size * 0.36;
    let reach = geometry.base_radius_m.max(geometry.platform_radius_m);
    let scale = f64::from(radius) / reach;
    // Top view: x to the right, y up.
    let to_screen =
        |x: f64, y: f64| Pos2::new(center.x + (x * scale) as f32, center.y - (y * scale) as f32);
    let finite = |t: [f64; 2]| t.iter().all(|v| v.is_finite());
    let theta = if finite(theta_rad) {
        theta_rad
    } else {
        [0.0; 2]
    };
    let (r, _, _) = rotation_and_partials(&Vector2::new(theta[0], theta[1]));
    let weak = visuals.weak_text_color();
    let text_color = visuals.text_color();
    for ring in [0.5, 1.0] {
        painter.circle_stroke(center, radius * ring, Stroke::new(1.0, weak));
    }
    let point = |r_m: f64, deg: f64| {
        let (s, c) = deg.to_radians().sin_cos();
        Vector3::new(r_m * c, r_m * s, 0.0)
    };
    let platform: Vec<(Pos2, f64)> = geometry
        .angles_deg
        .iter()
        .map(|a| {
            let p = r * point(geometry.platform_radius_m, *a);
            (to_screen(p.x, p.y), p.z)
        })
        .collect();
    painter.add(egui::Shape::convex_polygon(
        platform.iter().map(|(p, _)| *p).collect(),
        visuals.faint_bg_color,
        Stroke::new(1.5, text_color),
    ));
    for (i, a) in geometry.angles_deg.iter().enumerate() {
        let base = point(geometry.base_radius_m, *a);
        let base = to_screen(base.x, base.y);
        let (top, height_m) = platform[i];
        let color = pressure_color(p_pa[i]);
        painter.line_segment([base, top], Stroke::new(3.0, color));
        painter.circle_filled(base, 13.0, color);
        // A platform corner that rises looks larger, one that sinks smaller.
        let corner = (4.0 + height_m / reach * 40.0).clamp(2.0, 8.0) as f32;
        painter.circle_filled(top, corner, text_color);
        painter.text(
            base,
            egui::Align2::CENTER_CENTER,
            format!("{}", i + 1),
            egui::FontId::proportional(13.0),
            Color32::BLACK,
        );
        let label = if p_pa[i].is_finite() {
            format!("{:.0} kPa", p_pa[i] * 1e-3)
        } else {
            "–".to_owned()
        };
        let outward = (base - center).normalized() * 30.0;
        painter.text(
            base + outward,
            egui::Align2::CENTER_CENTER,
            label,
            egui::FontId::proportional(12.0),
            text_color,
        );
    }
    let tip = |t: [f64; 2]| {
        let (x, y) = lean(t);
        let k = f64::from(radius) / TILT_SCALE_RAD.sin();
        center + Vec2::new((x * k) as f32, (-y * k) as f32)
    };
    if finite(theta_d_rad) {
        let d = tip(theta_d_rad);
        painter.arrow(center, d - center, Stroke::new(2.0, DESIRED_COLOR));
    }
    if finite(theta_rad) {
        let a = tip(theta);
        painter.arrow(center, a - center, Stroke::new(2.5, ACTUAL_COLOR));
        painter.circle_filled(a, 4.0, ACTUAL_COLOR);
    }
    painter.text(
        rect.left_top() + Vec2::new(6.0, 4.0),
        egui::Align2::LEFT_TOP,
        "top view · lean on rings of 5° and 10°",
        egui::FontId::proportional(11.0),
        weak,
    );
    let bottom = rect.left_bottom() + Vec2::new(6.0, -4.0);
    painter.text(
        bottom,
        egui::Align2::LEFT_BOTTOM,
        "actual",
        egui::FontId::proportional(11.0),
        ACTUAL_COLOR,
    );
    painter.text(
        bottom + Vec2::new(44.0, 0.0),
        egui::Align2::LEFT_BOTTOM,
        "desired",
        egui::FontId::proportional(11.0),
        DESIRED_COLOR,
    );
}

/// θy against θx over the last `trail_s` seconds, desired and actual, in
/// degrees, ticks on both axes and the legend in a row under the plot.
pub fn theta_plane_ui(ui: &mut egui::Ui, history: &History, trail_s: f64, size: f32) {
    ui.vertical(|ui| {
        ui.set_width(size);
        theta_plane_plot_ui(ui, history, trail_s, size - PLANE_LEGEND_PX);
        ui.horizontal(|ui| {
            legend_row_ui(
                ui,
                [
                    ("actual θ", ACTUAL_COLOR, false),
                    ("desired θ_d", DESIRED_COLOR, false),
                ],
            );
        });
    });
}

fn theta_plane_plot_ui(ui: &mut egui::Ui, history: &History, trail_s: f64, size: f32) {
    let Some(last) = history.last() else {
        ui.allocate_space(Vec2::splat(size));
        return;
    };
    let t_end = last.t_s;
    // Every 5th row is plenty for a trail (100 Hz).
    let pick = |f: fn(&pamrig_experiment::live::Row) -> [f64; 2]| -> Vec<[f64; 2]> {
        history
            .rows_since(t_end - trail_s, 5)
            .map(|r| f(&r))
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .map(|p| p.map(f64::to_degrees))
            .collect()
    };
    let actual = pick(|r| r.theta_rad);
    let desired = pick(|r| r.theta_d_rad);
    Plot::new("theta_plane")
        .width(size)
        .height(size)
        .data_aspect(1.0)
        .default_x_bounds(-7.0, 7.0)
        .default_y_bounds(-7.0, 7.0)
        .auto_bounds(false)
        // Ticks a 1-2-5 step apart, every one labelled (egui_plot's own
        // powers of ten leave ±7° with the one label "0").
        .grid_spacing(egui::Rangef::new(GRID_MIN_PX, 300.0))
        .x_grid_spacer(|input| grid_marks(&input, PLANE_LABEL_PX))
        .y_grid_spacer(|input| grid_marks(&input, PLANE_LABEL_PX))
        .custom_x_axes(vec![
            AxisHints::new_x()
                .label("θx, °")
                .formatter(tick_text)
                .label_spacing(egui::Rangef::new(0.0, 1.0)),
        ])
        .custom_y_axes(vec![
            AxisHints::new_y()
                .label("θy, °")
                .formatter(tick_text)
                .label_spacing(egui::Rangef::new(0.0, 1.0)),
        ])
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .show(ui, |plot| {
            let now_d = desired.last().copied();
            let now_a = actual.last().copied();
            plot.line(Line::new("desired", PlotPoints::new(desired)).color(DESIRED_COLOR));
            plot.line(Line::new("actual", PlotPoints::new(actual)).color(ACTUAL_COLOR));
            if let Some(p) = now_d {
                plot.points(
                    Points::new("θ_d now", PlotPoints::new(vec![p]))
                        .radius(4.0)
                        .color(DESIRED_COLOR),
                );
            }
            if let Some(p) = now_a {
                plot.points(
                    Points::new("θ now", PlotPoints::new(vec![p]))
                        .radius(4.0)
                        .color(ACTUAL_COLOR),
                );
            }
        });
}
