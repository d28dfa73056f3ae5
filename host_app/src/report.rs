//! `pamrig report`: the Table I indexes and the paper's figures of a recorded run.
//!
//! The indexes are recomputed from the file with the run's own
//! [`IndexAccumulator`]: the same errors and duties, read back bit for bit, in
//! cycle order, so they equal what the run printed. The figures (tracking,
//! errors, disturbance and parameter estimates, pressures, duties) are drawn
//! with plotters, as PNG and SVG, in the style of the paper's Figs. 2–5 and 10–13.

use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::control::indexes::{IndexAccumulator, Indexes};
use crate::fault_log::FaultLog;
use crate::record::read::{Entry, ReadError, RecordingReader};
use crate::record::{
    BusStatus, Estimates, Nodes, Posture, RECORDER_METADATA, RECORDER_MODE_KEY, RUN_METADATA,
    RecorderStatus, Topic, TopicCounts,
};

/// `pamrig report` options.
#[derive(clap::Args, Debug, Clone)]
pub struct ReportArgs {
    /// The recording (`pamrig run --log FILE.mcap`).
    pub file: PathBuf,
    /// Folder for the figures [default: FILE's name without .mcap, plus "-report", beside it].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Leave out the figures.
    #[arg(long)]
    pub no_figures: bool,
    /// TrueType/OpenType font for the figures' text [default: Ubuntu Light, built in (the GUI's
    /// font)].
    #[arg(long, value_name = "FILE.ttf")]
    pub font: Option<PathBuf>,
}

/// What can go wrong in a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The recording could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// A metadata value the indexes need is missing or not a number.
    #[error("metadata {key:?} of {file} is {value:?}: {reason}")]
    Metadata {
        /// The file.
        file: String,
        /// The key.
        key: &'static str,
        /// Its value, or empty if missing.
        value: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The font given for the figures is not usable.
    #[error(
        "font for the figures: {0}; pass another --font FILE.ttf, leave --font out for the \
         built-in one, or leave the figures out with --no-figures"
    )]
    Font(String),
    /// A figure could not be drawn or written.
    #[error("figure {path}: {reason}")]
    Figure {
        /// The figure file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The output folder could not be made, or stdout failed.
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: String,
        /// Why it failed.
        source: std::io::Error,
    },
}

/// A recording, read for the report.
#[derive(Debug, Default)]
pub struct Recording {
    /// The `"run"` metadata.
    pub run: BTreeMap<String, String>,
    /// The `"recorder"` metadata (absent in a truncated file).
    pub recorder: Option<BTreeMap<String, String>>,
    /// The last `/recorder` message.
    pub last_status: Option<RecorderStatus>,
    /// `/posture`, in cycle order.
    pub posture: Vec<Posture>,
    /// `/nodes` by cycle.
    pub nodes: BTreeMap<u64, Nodes>,
    /// `/estimates`, in cycle order.
    pub estimates: Vec<Estimates>,
    /// Messages read per topic.
    pub messages: TopicCounts,
    /// Messages on topics this pamrig does not know.
    pub other_messages: u64,
    /// Why the file ended early, if it did.
    pub truncation: Option<String>,
    /// The last `/bus` message.
    pub last_bus: Option<BusStatus>,
    /// Every SYNC release error `/bus` carries, µs, in order (empty for a
    /// run in lockstep).
    pub sync_release_us: Vec<f32>,
    /// The nodes' faults of `/nodes` ("node N: …"), counted: one count per
    /// cycle in which the fault was active, with its first and last time
    /// (`t_s` of the trajectory).
    pub faults: FaultLog,
}

impl Recording {
    /// Reads the recording at `path`, leniently: a truncated file is read up to where it breaks.
    pub fn read(path: &Path) -> Result<Self, ReadError> {
        let mut reader = RecordingReader::open(path)?;
        let mut rec = Recording::default();
        let mut run = None;
        for entry in reader.by_ref() {
            match entry? {
                Entry::Metadata { name, metadata } if name == RUN_METADATA => run = Some(metadata),
                Entry::Metadata { name, metadata } if name == RECORDER_METADATA => {
                    rec.recorder = Some(metadata);
                }
                Entry::Metadata { .. } => {}
                Entry::Frame(_) => rec.messages.can_raw += 1,
                Entry::Posture(_, p) => {
                    rec.messages.posture += 1;
                    rec.posture.push(p);
                }
                Entry::Nodes(_, n) => {
                    rec.messages.nodes += 1;
                    rec.nodes.insert(n.cycle, n);
                }
                Entry::Estimates(_, e) => {
                    rec.messages.estimates += 1;
                    rec.estimates.push(e);
                }
                Entry::Bus(_, mut b) => {
                    rec.messages.bus += 1;
                    rec.sync_release_us.append(&mut b.sync_release_us);
                    rec.last_bus = Some(b);
                }
                Entry::Recorder(_, s) => {
                    rec.messages.recorder += 1;
                    rec.last_status = Some(s);
                }
                Entry::Other { .. } => rec.other_messages += 1,
            }
        }
        rec.run = run.ok_or_else(|| ReadError::MissingMetadata {
            path: path.display().to_string(),
            name: RUN_METADATA,
        })?;
        rec.truncation = reader.truncation().map(str::to_owned);
        // Stable: messages of one cycle keep their file order.
        rec.posture.sort_by_key(|p| p.cycle);
        rec.estimates.sort_by_key(|e| e.cycle);
        for n in rec.nodes.values() {
            for node in &n.nodes {
                for f in &node.faults {
                    rec.faults
                        .record(&format!("node {}: {f}", node.node), n.t_s);
                }
            }
        }
        Ok(rec)
    }

    /// Messages the recorder dropped per topic, from its final counts or, in a truncated
    /// file, from its last `/recorder` message.
    pub fn dropped(&self) -> Option<TopicCounts> {
        if let Some(meta) = &self.recorder {
            let mut counts = TopicCounts::default();
            for topic in Topic::ALL {
                let key = format!("dropped {}", topic.name());
                *counts.get_mut(topic) = meta.get(&key).and_then(|v| v.parse().ok()).unwrap_or(0);
            }
            return Some(counts);
        }
        self.last_status.as_ref().map(|s| s.dropped)
    }
}

/// The indexes of a recording and what may make them differ from the run's.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexReport {
    /// Table I indexes.
    pub indexes: Indexes,
    /// Counted `/posture` messages without a `/nodes` message of their cycle (left out).
    pub counted_without_nodes: u64,
}

/// Recomputes the Table I indexes: the run's sample and final periods from the
/// `"run"` metadata, then every counted `/posture` in cycle order with the duties of the
/// `/nodes` of its cycle.
pub fn indexes(rec: &Recording, file: &str) -> Result<IndexReport, ReportError> {
    let number = |key: &'static str, required: bool| -> Result<Option<f64>, ReportError> {
        let value = rec.run.get(key).map(|v| v.trim()).unwrap_or_default();
        if value.is_empty() {
            return if required {
                Err(ReportError::Metadata {
                    file: file.to_owned(),
                    key,
                    value: String::new(),
                    reason: "missing; the indexes need it",
                })
            } else {
                Ok(None)
            };
        }
        value
            .parse::<f64>()
            .map(Some)
            .map_err(|_| ReportError::Metadata {
                file: file.to_owned(),
                key,
                value: value.to_owned(),
                reason: "not a number",
            })
    };
    let sync_period_s = number("sync_period_s", true)?.unwrap_or(f64::NAN);
    let trajectory_period_s = number("trajectory_period_s", false)?;
    let mut acc = IndexAccumulator::new(sync_period_s, trajectory_period_s);
    let mut counted_without_nodes = 0;
    for p in rec.posture.iter().filter(|p| p.counted) {
        match rec.nodes.get(&p.cycle) {
            Some(n) => acc.push(p.e_rad, n.nodes.each_ref().map(|s| s.duty_cmd)),
            None => counted_without_nodes += 1,
        }
    }
    Ok(IndexReport {
        indexes: acc.finish(),
        counted_without_nodes,
    })
}

/// Runs `pamrig report`: reads the file, writes the figures, prints the indexes to `out`.
pub fn run(args: &ReportArgs, mut out: impl Write) -> Result<(), ReportError> {
    let file = args.file.display().to_string();
    let rec = Recording::read(&args.file)?;
    let ix = indexes(&rec, &file)?;
    let figures = if args.no_figures {
        Vec::new()
    } else {
        let dir = args
            .out
            .clone()
            .unwrap_or_else(|| default_out_dir(&args.file));
        std::fs::create_dir_all(&dir).map_err(|source| ReportError::Io {
            context: format!("creating {}", dir.display()),
            source,
        })?;
        figures::write_all(&rec, &dir, args.font.as_deref())?
    };
    let dropped = rec.dropped();
    let io = |source| ReportError::Io {
        context: "writing the report".to_owned(),
        source,
    };
    let i = &ix.indexes;
    if args.json {
        let v = serde_json::json!({
            "file": file,
            "controller": rec.run.get("controller"),
            "l2_e_deg": i.l2_e_deg, "e_m_deg": i.e_m_deg, "e_f_deg": i.e_f_deg,
            "l2_u": i.l2_u, "c_u": i.c_u,
            "samples": i.samples, "rejected": i.rejected,
            "counted_without_nodes": ix.counted_without_nodes,
            "messages": rec.messages,
            "dropped": dropped,
            "recorder_mode": rec.run.get(RECORDER_MODE_KEY),
            "truncated": rec.truncation,
            "faults": rec.faults.entries(),
            "foreign_frames": rec.last_bus.as_ref().map(|b| b.foreign_frames),
            "foreign_by_id": rec.last_bus.as_ref().map(|b| &b.foreign_by_id),
            "sync_timing": rec.last_bus.as_ref().and_then(|b| b.sync_timing),
            "figures": figures,
        });
        writeln!(out, "{v}").map_err(io)?;
    } else {
        let get = |k: &str| rec.run.get(k).map_or("?", String::as_str);
        writeln!(
            out,
            "{file}: {} on {}, {} s of {} (pamrig {})",
            get("controller"),
            get("plant_name"),
            get("duration_s"),
            get("trajectory"),
            get("pamrig_version"),
        )
        .map_err(io)?;
        if let Some(t) = &rec.truncation {
            writeln!(out, "truncated: {t}").map_err(io)?;
        }
        let m = &rec.messages;
        writeln!(
            out,
            "messages: /can/raw {}, /posture {}, /nodes {}, /estimates {}, /bus {}, /recorder {}",
            m.can_raw, m.posture, m.nodes, m.estimates, m.bus, m.recorder
        )
        .map_err(io)?;
        match dropped {
            Some(d) if d.total() > 0 => writeln!(
                out,
                "the recorder dropped: /can/raw {}, /posture {}, /nodes {}, /estimates {}, /bus {}; \
                 the indexes may differ from the run's",
                d.can_raw, d.posture, d.nodes, d.estimates, d.bus
            )
            .map_err(io)?,
            Some(_) => writeln!(out, "the recorder dropped nothing").map_err(io)?,
            None => writeln!(out, "the recorder's counts are not in the file").map_err(io)?,
        }
        if ix.counted_without_nodes > 0 {
            writeln!(
                out,
                "{} counted cycles have no /nodes message and are left out of the indexes",
                ix.counted_without_nodes
            )
            .map_err(io)?;
        }
        write!(out, "{}", i.table()).map_err(io)?;
        if let Some(t) = rec.last_bus.as_ref().and_then(|b| b.sync_timing) {
            writeln!(out, "{}", t.summary()).map_err(io)?;
        }
        if let Some(b) = &rec.last_bus
            && b.foreign_frames > 0
        {
            let per_id: Vec<String> = b
                .foreign_by_id
                .iter()
                .map(|(name, n)| format!("{name} {n}"))
                .collect();
            writeln!(
                out,
                "{} foreign frames on the host's identifiers: {}",
                b.foreign_frames,
                per_id.join(", ")
            )
            .map_err(io)?;
        }
        for f in rec.faults.entries() {
            writeln!(
                out,
                "fault: {} in {} cycles, {:.3}–{:.3} s",
                f.fault, f.count, f.first_s, f.last_s
            )
            .map_err(io)?;
        }
        for f in &figures {
            writeln!(out, "figure: {}", f.display()).map_err(io)?;
        }
    }
    out.flush().map_err(io)
}

/// `runs/a.mcap` → `runs/a-report`.
fn default_out_dir(file: &Path) -> PathBuf {
    let stem = file
        .file_stem()
        .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
    file.with_file_name(format!("{stem}-report"))
}

pub(crate) mod figures {
    //! The figures, drawn with plotters.

    use std::path::{Path, PathBuf};
    use std::sync::OnceLock;

    use plotters::coord::Shift;
    use plotters::coord::types::RangedCoordf64;
    use plotters::prelude::*;

    use super::{BTreeMap, HashMap, Recording, ReportError};
    use crate::control::parameters::{BETA_NAMES, BETA_UNITS};

    /// Longest series drawn; longer ones are thinned by a stride.
    const MAX_POINTS: usize = 6000;
    const SIZE_PX: (u32, u32) = (1200, 800);
    pub(crate) const COLORS: [RGBColor; 8] = [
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
    pub(crate) const BUILTIN_FONT: &[u8] = epaint_default_fonts::UBUNTU_LIGHT;
    /// Most tick labels on an axis (plotters' default is 11 on y, 10 on x).
    pub(crate) const Y_TICKS: usize = 11;
    pub(crate) const X_TICKS: usize = 10;

    pub(super) struct Series {
        pub(super) name: String,
        points: Vec<(f64, f64)>,
        dashed: bool,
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
    pub(crate) fn ensure_font(font: Option<&Path>) -> Result<(), ReportError> {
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

    fn series(name: &str, points: impl Iterator<Item = (f64, f64)>, dashed: bool) -> Series {
        let points: Vec<_> = points
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let stride = points.len().div_ceil(MAX_POINTS).max(1);
        Series {
            name: name.to_owned(),
            points: points.into_iter().step_by(stride).collect(),
            dashed,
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
                        ),
                        series(
                            "actual",
                            post.iter().map(|p| (p.t_s, deg(p.theta_rad[k]))),
                            false,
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
                )];
                for (name, b) in [("lower bound", &lower), ("upper bound", &upper)] {
                    if let Some(b) = b {
                        let v = b[k] * factor;
                        lines.push(series(
                            name,
                            [(t_range.0, v), (t_range.1, v)].into_iter(),
                            true,
                        ));
                    }
                }
                panel(&format!("{} ({unit})", BETA_NAMES[k]), lines)
            })
            .collect();
        let t_of: HashMap<u64, f64> = post.iter().map(|p| (p.cycle, p.t_s)).collect();
        let node_t = |n: &super::Nodes| t_of.get(&n.cycle).copied().unwrap_or(n.t_s);
        let nodes: Vec<&super::Nodes> = rec.nodes.values().collect();
        let pressures = (0..3)
            .map(|k| {
                panel(
                    &format!("p{} (kPa)", k + 1),
                    vec![
                        series(
                            "desired",
                            nodes.iter().map(|n| (node_t(n), n.nodes[k].p_d_pa * 1e-3)),
                            true,
                        ),
                        series(
                            "measured",
                            nodes.iter().map(|n| (node_t(n), n.nodes[k].p_pa * 1e-3)),
                            false,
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

    pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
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

    /// The step between the ticks plotters puts on `range` with at most
    /// `max_ticks` of them: the labels' precision follows it.
    pub(crate) fn tick_step(range: (f64, f64), max_ticks: usize) -> f64 {
        let ticks = RangedCoordf64::from(range.0..range.1).key_points(max_ticks);
        match ticks.as_slice() {
            [a, b, ..] => b - a,
            _ => range.1 - range.0,
        }
    }

    /// The tick labels plotters draws on `range` with at most `max_ticks` of them.
    #[cfg(test)]
    pub(super) fn tick_labels(range: (f64, f64), max_ticks: usize) -> Vec<String> {
        let step = tick_step(range, max_ticks);
        RangedCoordf64::from(range.0..range.1)
            .key_points(max_ticks)
            .into_iter()
            .map(|v| crate::ticks::tick_label(v, step, range))
            .collect()
    }

    /// The series' legend in the upper right corner, in a white box, its
    /// labels `font_px` high: the same on every figure.
    pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
        chart: &mut ChartContext<'a, DB, CT>,
        font_px: u32,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", font_px))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
    }

    fn draw<DB: DrawingBackend>(
        root: &DrawingArea<DB, Shift>,
        fig: &Figure,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let root = root.titled(fig.title, ("sans-serif", 24))?;
        let areas = root.split_evenly(fig.grid);
        let all_x = || {
            fig.panels
                .iter()
                .flat_map(|p| &p.series)
                .flat_map(|s| s.points.iter().map(|p| p.0))
        };
        let (x0, x1) = range(all_x());
        for (area, panel) in areas.iter().zip(&fig.panels) {
            let (y0, y1) = range(
                panel
                    .series
                    .iter()
                    .flat_map(|s| s.points.iter().map(|p| p.1)),
            );
            let (x_step, y_step) = (tick_step((x0, x1), X_TICKS), tick_step((y0, y1), Y_TICKS));
            let mut chart = ChartBuilder::on(area)
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(panel.y_label.as_str())
                .x_labels(X_TICKS)
                .y_labels(Y_TICKS)
                .x_label_formatter(&|x| crate::ticks::tick_label(*x, x_step, (x0, x1)))
                .y_label_formatter(&|y| crate::ticks::tick_label(*y, y_step, (y0, y1)))
                .label_style(("sans-serif", 13))
                .light_line_style(WHITE.mix(0.0))
                .draw()?;
            for (i, s) in panel.series.iter().enumerate() {
                let color = COLORS[i % COLORS.len()];
                let style = color.stroke_width(if s.dashed { 2 } else { 1 });
                if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(s.points.iter().copied(), 6, 4, style))?
                        .label(s.name.as_str())
                        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color));
                } else {
                    chart
                        .draw_series(LineSeries::new(s.points.iter().copied(), style))?
                        .label(s.name.as_str())
                        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color));
                }
            }
            if panel.series.len() > 1 {
                legend(&mut chart, 13)?;
            }
        }
        root.present()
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
        timing: Option<&crate::pacing::SyncTimingReport>,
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
        let mut chart = ChartBuilder::on(&root)
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d((1.0..x_hi).log_scale(), (0.8..y_hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("release error, actual − ideal (µs)")
            .y_desc("SYNCs")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .label_style(("sans-serif", 13))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        let bar = COLORS[0];
        chart
            .draw_series(
                hist.bins
                    .iter()
                    .map(|&(lo, hi, n)| Rectangle::new([(lo, 0.8), (hi, n as f64)], bar.filled())),
            )?
            .label("SYNCs per bin (10 per decade)")
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], bar.filled()));
        let red = COLORS[1];
        chart
            .draw_series(DashedLineSeries::new(
                [(period_us, 0.8), (period_us, y_hi)],
                6,
                4,
                red.stroke_width(2),
            ))?
            .label(format!(
                "one period ({:.1} ms): later, a slot passes without SYNC",
                period_us * 1e-3
            ))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], red));
        legend(&mut chart, 13)?;
        root.present()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::Recording;
    use super::figures::{BUILTIN_FONT, build, range, tick_labels};

    #[test]
    fn the_built_in_font_has_every_character_the_figures_write() {
        use ab_glyph::Font as _;
        let font = ab_glyph::FontRef::try_from_slice(BUILTIN_FONT).unwrap();
        let mut text = String::from("t (s) 0123456789.-e");
        for fig in build(&Recording::default()) {
            text.push_str(fig.title);
            for panel in &fig.panels {
                text.push_str(&panel.y_label);
                for s in &panel.series {
                    text.push_str(&s.name);
                }
            }
        }
        let missing: String = text
            .chars()
            .filter(|c| !c.is_whitespace() && font.glyph_id(*c).0 == 0)
            .collect();
        assert!(missing.is_empty(), "no glyph for {missing:?}");
    }

    /// The data ranges of a figure's panel, from a constant zero (a β̂ that
    /// has not moved) to a pressure in Pa, each padded as a panel pads it.
    #[test]
    fn every_axis_of_a_figure_labels_its_ticks_with_distinct_values() {
        for data in [
            vec![0.0, 0.0],
            vec![-1e-9, -1e-9],
            vec![1.0, 1.0004],
            vec![2e-7, 1.2e-6],
            vec![-0.25, 0.25],
            vec![-100.0, 100.0],
            vec![3.0e5, 3.0001e5],
            vec![0.0, 3.0e5],
        ] {
            let (lo, hi) = range(data.iter().copied());
            let labels = tick_labels((lo, hi), 11);
            assert!(labels.len() >= 3, "{data:?}: {labels:?}");
            for pair in labels.windows(2) {
                assert_ne!(pair[0], pair[1], "{data:?}: {labels:?}");
            }
            assert!(
                labels
                    .iter()
                    .all(|l| !l.starts_with("-0") || l.parse::<f64>().unwrap() != 0.0),
                "{data:?}: {labels:?}"
            );
        }
    }
}
