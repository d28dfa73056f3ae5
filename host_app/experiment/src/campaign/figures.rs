//! A campaign's figures (PNG and SVG): each index's spread under each controller, and indexes against the drawn values.
//!
//! Drawn with the report's plotters setup: its built-in font, sizes,
//! colours, ticks and legends.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::PlantResult;
use super::summary::INDEXES;
use pamrig_control::config::ControllerKind;
use pamrig_report::ReportError;
use pamrig_report::figures::PixelRect;
use pamrig_report::figures::{
    COLORS, LABEL_PX, LegendEntry, LegendLayout, Mark, PanelLayout, TITLE_PX, Y_TICKS, axis,
    data_rect, draw_legend, ensure_font, range,
};
use pamrig_report::ticks::{Ticks, tick_label};

const SIZE_PX: (u32, u32) = (1500, 1000);

/// The indexes drawn against every drawn value, with their labels.
const AGAINST_PARAMETERS: [(&str, &str); 2] =
    [("l2_e_deg_y", "L2[e] θy (°)"), ("e_m_deg_y", "e_M θy (°)")];

/// Where a figure's panels are and what their axes read, and its legend's
/// box: what the tests check.
type FigureLayout = (Vec<PanelLayout>, Option<PixelRect>);

/// A label of an index for an axis.
fn label(index: &str) -> String {
    let (base, part) = index.rsplit_once('_').unwrap_or((index, ""));
    let name = match base {
        "l2_e_deg" => "L2[e] (°)",
        "e_m_deg" => "e_M (°)",
        "e_f_deg" => "e_F (°)",
        "l2_u" => "L2[u]",
        "c_u" => "c_u",
        other => other,
    };
    match part {
        "x" => format!("{name} θx"),
        "y" => format!("{name} θy"),
        n => format!("{name} muscle {n}"),
    }
}

/// A spread of jitter over a category's width, the same for the same plant.
fn jitter(k: u64) -> f64 {
    // The golden ratio's fractional part spreads consecutive plants evenly.
    let f = (k as f64 * 0.618_033_988_749_895).fract();
    0.5 * (f - 0.5)
}

fn indexes_of(
    results: &[PlantResult],
    controller: ControllerKind,
    get: fn(&super::ResultIndexes) -> f64,
) -> Vec<(u64, f64)> {
    results
        .iter()
        .filter(|r| r.controller == controller && r.completed())
        .filter_map(|r| r.indexes.as_ref().map(|i| (r.k, get(i))))
        .filter(|(_, v)| v.is_finite())
        .collect()
}

fn distributions<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    results: &[PlantResult],
    controllers: &[ControllerKind],
) -> Result<Vec<PanelLayout>, DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let root = root.titled(
        "Index spread over the drawn plants (line: median)",
        ("sans-serif", TITLE_PX),
    )?;
    let mut layout = Vec::new();
    let n = controllers.len().max(1);
    let x_range = (-0.5, n as f64 - 0.5);
    for (area, (name, get)) in root.split_evenly((3, 4)).iter().zip(INDEXES) {
        let columns: Vec<Vec<(u64, f64)>> = controllers
            .iter()
            .map(|c| indexes_of(results, *c, get))
            .collect();
        let (y0, y1) = range(columns.iter().flatten().map(|p| p.1));
        let y_ticks = Ticks::of((y0, y1), Y_TICKS);
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range.0..x_range.1, axis((y0, y1), &y_ticks))?;
        chart
            .configure_mesh()
            .y_desc(label(name))
            .x_labels(n + 2)
            .y_labels(Y_TICKS)
            .x_label_formatter(&|x| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < controllers.len() {
                    controllers[i as usize].name().to_uppercase()
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|y| tick_label(*y, y_ticks.step, (y0, y1)))
            .label_style(("sans-serif", LABEL_PX))
            .axis_desc_style(("sans-serif", LABEL_PX))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        layout.push(PanelLayout {
            data: data_rect(&chart),
            legend: None,
            x_ticks: controllers
                .iter()
                .map(|c| c.name().to_uppercase())
                .collect(),
            y_ticks: y_ticks.labels((y0, y1)),
        });
        for (c, column) in columns.iter().enumerate() {
            let color = COLORS[c % COLORS.len()];
            let x = c as f64;
            chart.draw_series(
                column
                    .iter()
                    .map(|(k, v)| Circle::new((x + jitter(*k), *v), 3, color.filled())),
            )?;
            let mut values: Vec<f64> = column.iter().map(|p| p.1).collect();
            values.sort_by(f64::total_cmp);
            if !values.is_empty() {
                let median = values[values.len().div_ceil(2) - 1];
                chart.draw_series(LineSeries::new(
                    [(x - 0.35, median), (x + 0.35, median)],
                    BLACK.stroke_width(2),
                ))?;
            }
        }
    }
    root.present()?;
    Ok(layout)
}

fn against_parameters<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    results: &[PlantResult],
    controllers: &[ControllerKind],
    index: &str,
    index_label: &str,
) -> Result<FigureLayout, DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let get = INDEXES
        .iter()
        .find(|(n, _)| *n == index)
        .map_or((|i| i.l2_e_deg[1]) as super::summary::IndexFn, |(_, g)| *g);
    let root = root.titled(
        &format!("{index_label} against the drawn values"),
        ("sans-serif", TITLE_PX),
    )?;
    // The controllers' legend in a row of its own under the title.
    let (legend_area, root) = root.split_vertically((LABEL_PX + 24) as i32);
    let entries: Vec<LegendEntry> = controllers
        .iter()
        .enumerate()
        .map(|(c, kind)| LegendEntry {
            name: kind.name().to_uppercase(),
            color: COLORS[c % COLORS.len()],
            mark: Mark::Dot,
        })
        .collect();
    let legend = if controllers.len() > 1 {
        draw_legend(&legend_area, &entries, LABEL_PX, LegendLayout::Row)?
    } else {
        None
    };
    let mut layout = Vec::new();
    let keys: Vec<&String> = results
        .first()
        .map_or_else(Vec::new, |r| r.drawn.keys().collect());
    let cols = 6;
    let rows = keys.len().div_ceil(cols).max(1);
    for (area, key) in root.split_evenly((rows, cols)).iter().zip(&keys) {
        let series: Vec<Vec<(f64, f64)>> = controllers
            .iter()
            .map(|c| {
                results
                    .iter()
                    .filter(|r| r.controller == *c && r.completed())
                    .filter_map(|r| Some((*r.drawn.get(*key)?, get(r.indexes.as_ref()?))))
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect()
            })
            .collect();
        let (x0, x1) = range(series.iter().flatten().map(|p| p.0));
        let (y0, y1) = range(series.iter().flatten().map(|p| p.1));
        let (x_ticks, y_ticks) = (Ticks::of((x0, x1), 4), Ticks::of((y0, y1), 6));
        let mut chart = ChartBuilder::on(area)
            .margin(6)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(axis((x0, x1), &x_ticks), axis((y0, y1), &y_ticks))?;
        chart
            .configure_mesh()
            .x_desc(key.as_str())
            .x_label_formatter(&|x| tick_label(*x, x_ticks.step, (x0, x1)))
            .y_label_formatter(&|y| tick_label(*y, y_ticks.step, (y0, y1)))
            .label_style(("sans-serif", LABEL_PX))
            .axis_desc_style(("sans-serif", LABEL_PX))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        for (c, points) in series.iter().enumerate() {
            let color = COLORS[c % COLORS.len()];
            chart.draw_series(points.iter().map(|p| Circle::new(*p, 2, color.filled())))?;
        }
        layout.push(PanelLayout {
            data: data_rect(&chart),
            legend: None,
            x_ticks: x_ticks.labels((x0, x1)),
            y_ticks: y_ticks.labels((y0, y1)),
        });
    }
    root.present()?;
    Ok((layout, legend))
}

/// Draws the campaign's figures into `dir`: `distributions` and one
/// `*_vs_parameters` per index of [`AGAINST_PARAMETERS`], each as PNG and SVG.
pub fn write_all(
    dir: &Path,
    results: &[PlantResult],
    controllers: &[ControllerKind],
    font: Option<&Path>,
) -> Result<Vec<PathBuf>, ReportError> {
    ensure_font(font)?;
    let mut written = Vec::new();
    let fail = |path: &Path, e: &dyn std::fmt::Display| ReportError::Figure {
        path: path.to_owned(),
        reason: e.to_string(),
    };
    let png = dir.join("distributions.png");
    let svg = dir.join("distributions.svg");
    distributions(
        &BitMapBackend::new(&png, SIZE_PX).into_drawing_area(),
        results,
        controllers,
    )
    .map_err(|e| fail(&png, &e))?;
    distributions(
        &SVGBackend::new(&svg, SIZE_PX).into_drawing_area(),
        results,
        controllers,
    )
    .map_err(|e| fail(&svg, &e))?;
    written.extend([png, svg]);
    for (index, index_label) in AGAINST_PARAMETERS {
        let png = dir.join(format!("{index}_vs_parameters.png"));
        let svg = dir.join(format!("{index}_vs_parameters.svg"));
        against_parameters(
            &BitMapBackend::new(&png, SIZE_PX).into_drawing_area(),
            results,
            controllers,
            index,
            index_label,
        )
        .map_err(|e| fail(&png, &e))?;
        against_parameters(
            &SVGBackend::new(&svg, SIZE_PX).into_drawing_area(),
            results,
            controllers,
            index,
            index_label,
        )
        .map_err(|e| fail(&svg, &e))?;
        written.extend([png, svg]);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn the_built_in_font_has_every_character_the_campaign_figures_write() {
        use ab_glyph::Font as _;
        let font = ab_glyph::FontRef::try_from_slice(pamrig_report::figures::BUILTIN_FONT).unwrap();
        let spread = pamrig_sim::spread::SpreadFile::default_spread().unwrap();
        let drawn = spread
            .draw(&pamrig_sim::PlantFile::ideal_plant().unwrap(), 1, 0)
            .unwrap();
        let mut text = String::from("DIARC DARC 0123456789.-e median against the drawn values");
        text.push_str("Index spread over the drawn plants (line: median)");
        for (name, _) in INDEXES {
            text.push_str(&label(name));
        }
        for (_, l) in AGAINST_PARAMETERS {
            text.push_str(l);
        }
        for (key, _) in &drawn.values {
            text.push_str(key);
        }
        let missing: String = text
            .chars()
            .filter(|c| !c.is_whitespace() && font.glyph_id(*c).0 == 0)
            .collect();
        assert!(missing.is_empty(), "no glyph for {missing:?}");
    }

    /// Results whose drawn values span ranges from 10⁻⁹ to 10⁶ (the
    /// review's −0.38…0.41 among them) and whose indexes spread a little.
    fn results() -> Vec<PlantResult> {
        let spans = [
            (-0.38, 0.41),
            (0.0, 1e-9),
            (1.0, 1.0 + 2e-9),
            (-3e5, 1e6),
            (2e-6, 9e-6),
        ];
        let controllers = [ControllerKind::Diarc, ControllerKind::Darc];
        (0..40u64)
            .flat_map(|k| {
                let u = (k as f64 * 0.618_033_988_749_895).fract();
                controllers.map(move |controller| {
                    let drawn = spans
                        .iter()
                        .enumerate()
                        .map(|(i, (lo, hi))| (format!("value_{i}"), lo + (hi - lo) * u))
                        .collect();
                    let e = 0.05 + 0.01 * u;
                    PlantResult {
                        k,
                        controller,
                        plant_seed: k,
                        drawn,
                        indexes: Some(crate::campaign::ResultIndexes {
                            l2_e_deg: [e, 1.5 * e],
                            e_m_deg: [2.0 * e, 3.0 * e],
                            e_f_deg: [e, e],
                            l2_u: [0.1 + u * 1e-3; 3],
                            c_u: [1e-9 * u; 3],
                            samples: 1000,
                        }),
                        settled: true,
                        aborted: None,
                        error: None,
                        faults: Vec::new(),
                        max_pressure_pa: 4e5,
                        simulated_s: 0.0,
                    }
                })
            })
            .collect()
    }

    fn font_sizes(svg: &str) -> Vec<f64> {
        svg.split("font-size=\"")
            .skip(1)
            .map(|rest| rest.split('"').next().unwrap().parse().unwrap())
            .collect()
    }

    fn disjoint(a: PixelRect, b: PixelRect) -> bool {
        a.1.0 <= b.0.0 || b.1.0 <= a.0.0 || a.1.1 <= b.0.1 || b.1.1 <= a.0.1
    }

    /// Each drawn value's panel has at least three ticks on each axis, each
    /// written in the SVG, text of at least 12 px, and the controllers'
    /// legend off every panel's data.
    #[test]
    fn every_parameter_panel_has_ticks_and_the_legend_is_off_the_data() {
        ensure_font(None).unwrap();
        let results = results();
        let controllers = [ControllerKind::Diarc, ControllerKind::Darc];
        for (index, index_label) in AGAINST_PARAMETERS {
            let mut svg = String::new();
            let (layout, legend) = against_parameters(
                &SVGBackend::with_string(&mut svg, SIZE_PX).into_drawing_area(),
                &results,
                &controllers,
                index,
                index_label,
            )
            .unwrap();
            assert_eq!(layout.len(), 5);
            let legend = legend.unwrap();
            for l in &layout {
                assert!(l.x_ticks.len() >= 3, "{index}: x {:?}", l.x_ticks);
                assert!(l.y_ticks.len() >= 3, "{index}: y {:?}", l.y_ticks);
                for label in l.x_ticks.iter().chain(&l.y_ticks) {
                    assert!(
                        svg.contains(&format!(">\n{label}\n</text>")),
                        "{label} not drawn"
                    );
                }
                assert!(disjoint(legend, l.data), "{legend:?} on {l:?}");
            }
            assert_eq!(layout[0].x_ticks, ["-0.4", "-0.2", "0.0", "0.2", "0.4"]);
            let sizes = font_sizes(&svg);
            assert!(sizes.iter().all(|s| *s >= 12.0), "{sizes:?}");
        }
        let mut svg = String::new();
        let layout = distributions(
            &SVGBackend::with_string(&mut svg, SIZE_PX).into_drawing_area(),
            &results,
            &controllers,
        )
        .unwrap();
        assert_eq!(layout.len(), INDEXES.len().min(12));
        for l in &layout {
            assert!(l.y_ticks.len() >= 3, "{:?}", l.y_ticks);
            for label in &l.y_ticks {
                assert!(
                    svg.contains(&format!(">\n{label}\n</text>")),
                    "{label} not drawn"
                );
            }
        }
        assert!(font_sizes(&svg).iter().all(|s| *s >= 12.0));
    }

    #[test]
    fn index_labels_name_axis_and_muscle() {
        assert_eq!(label("l2_e_deg_y"), "L2[e] (°) θy");
        assert_eq!(label("c_u_3"), "c_u muscle 3");
    }
}
