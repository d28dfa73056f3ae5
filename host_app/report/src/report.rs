//! `pamrig report`: the Table I indexes and the paper's figures of a recorded run.
//!
//! The indexes are recomputed from the file with the run's own
//! [`IndexAccumulator`]: the same errors and duties, read back bit for bit, in
//! cycle order, so they equal what the run printed. The figures (tracking,
//! errors, disturbance and parameter estimates, pressures, duties) are drawn
//! with plotters, as PNG and SVG, in the style of the paper's Figs. 2–5 and 10–13.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use pamrig_control::indexes::{IndexAccumulator, Indexes};
use pamrig_record::fault_log::FaultLog;
use pamrig_record::read::{Entry, ReadError, RecordingReader};
use pamrig_record::{
    BusStatus, Estimates, Nodes, Posture, RECORDER_METADATA, RECORDER_MODE_KEY, RUN_METADATA,
    RecorderStatus, Topic, TopicCounts,
};

/// What to report of a recording and where.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// The recording.
    pub file: PathBuf,
    /// Folder for the figures (`None`: the file's name without .mcap, plus
    /// "-report", beside it).
    pub out: Option<PathBuf>,
    /// One JSON object instead of the table.
    pub json: bool,
    /// Leave out the figures.
    pub no_figures: bool,
    /// Font for the figures' text (`None`: the built-in one, the GUI's).
    pub font: Option<PathBuf>,
    /// Draw the settling hold before the trajectory too (at negative times);
    /// else the figures start at the trajectory's t = 0.
    pub with_settle: bool,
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
    /// The recording holds no cycle the indexes count: it ends before the
    /// trajectory started.
    #[error(
        "{file}: no counted cycle: the recording ends {where_} before the trajectory \
         started, so there are no indexes to report"
    )]
    NothingCounted {
        /// The file.
        file: String,
        /// Where it ends ("during the settle", "at the boot").
        where_: &'static str,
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
#[derive(Clone, Debug, Default)]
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
    /// The cycle the trajectory started at (its first counted `/posture`);
    /// `None` when the file ends before it.
    pub start_cycle: Option<u64>,
    /// Length of the settling hold before the start, s (0 when there was
    /// none or the file ends before the start).
    pub settle_s: f64,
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
        rec.time_the_settle();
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

    /// What was run, for a person: `DIARC on sim/plants/realistic.toml,
    /// 60 s of sine 3°/5°, 15 s period (pamrig 0.1.0)`. A recording from
    /// the GUI has no planned length: its recorded length is given.
    pub fn header(&self) -> String {
        let get = |k: &str| self.run.get(k).map(|v| v.trim()).filter(|v| !v.is_empty());
        let controller = match get("controller") {
            Some("diarc") => "DIARC".to_owned(),
            Some("darc") => "DARC".to_owned(),
            Some(other) => other.to_owned(),
            None => "no controller".to_owned(),
        };
        let rig = get("plant_name")
            .or_else(|| get("source"))
            .unwrap_or("an unnamed rig");
        let period_s = get("sync_period_s").and_then(|v| v.parse::<f64>().ok());
        let counted = self.posture.iter().filter(|p| p.counted).count() as f64;
        let length = match (get("duration_s"), period_s) {
            (Some(d), _) => format!("{d} s"),
            (None, Some(p)) => format!("{:.1} s recorded", counted * p),
            (None, None) => "an unknown length".to_owned(),
        };
        let what = get("trajectory").unwrap_or("no trajectory");
        let version = get("pamrig_version").unwrap_or("?");
        format!("{controller} on {rig}, {length} of {what} (pamrig {version})")
    }

    /// Gives the cycles before the trajectory's start their own time.
    ///
    /// The run records `t_s`, the trajectory's time, which is 0 all through
    /// the settling hold once its shortest length has passed (the hold has
    /// no end known in advance). Here the hold is timed back from the start
    /// instead, one SYNC period a cycle: negative and rising, so that it
    /// draws as the time it took and its faults keep their times.
    fn time_the_settle(&mut self) {
        self.start_cycle = self.posture.iter().find(|p| p.counted).map(|p| p.cycle);
        let period_s = self
            .run
            .get("sync_period_s")
            .and_then(|v| v.trim().parse::<f64>().ok())
            .filter(|p| p.is_finite() && *p > 0.0);
        let (Some(start), Some(period_s)) = (self.start_cycle, period_s) else {
            return;
        };
        let before = |cycle: u64| (cycle < start).then(|| -((start - cycle) as f64) * period_s);
        for p in &mut self.posture {
            if let Some(t) = before(p.cycle) {
                p.t_s = t;
            }
        }
        for e in &mut self.estimates {
            if let Some(t) = before(e.cycle) {
                e.t_s = t;
            }
        }
        for n in self.nodes.values_mut() {
            if let Some(t) = before(n.cycle) {
                n.t_s = t;
            }
        }
        let first = self.posture.first().map_or(start, |p| p.cycle);
        self.settle_s = (start - first.min(start)) as f64 * period_s;
    }

    /// The same recording from the trajectory's start on: the settle's
    /// cycles left out (what the figures draw unless asked for the settle).
    pub fn from_start(&self) -> Self {
        let start = self.start_cycle.unwrap_or(u64::MAX);
        let mut rec = self.clone();
        rec.posture.retain(|p| p.cycle >= start);
        rec.nodes.retain(|cycle, _| *cycle >= start);
        rec.estimates.retain(|e| e.cycle >= start);
        rec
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
    // Recordings older than the start from rest have no ramp.
    let start_ramp_s = number("trajectory_start_ramp_s", false)?.unwrap_or(0.0);
    let mut acc =
        IndexAccumulator::new(sync_period_s, trajectory_period_s).with_start_window(start_ramp_s);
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
pub fn run(args: &ReportOptions, mut out: impl Write) -> Result<(), ReportError> {
    let file = args.file.display().to_string();
    let rec = Recording::read(&args.file)?;
    let ix = indexes(&rec, &file)?;
    if rec.start_cycle.is_none() {
        let where_ = if rec.posture.is_empty() {
            "at the boot"
        } else {
            "during the settle"
        };
        return Err(ReportError::NothingCounted { file, where_ });
    }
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
        let drawn = if args.with_settle {
            None
        } else {
            Some(rec.from_start())
        };
        crate::figures::write_all(drawn.as_ref().unwrap_or(&rec), &dir, args.font.as_deref())?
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
            "settle_s": rec.settle_s,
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
        writeln!(out, "{file}: {}", rec.header()).map_err(io)?;
        if let Some(t) = &rec.truncation {
            writeln!(out, "truncated: {t}").map_err(io)?;
        }
        if rec.settle_s > 0.0 {
            writeln!(
                out,
                "settle: {:.3} s before the trajectory's start (not counted{})",
                rec.settle_s,
                if args.with_settle {
                    "; drawn at negative times"
                } else {
                    "; --with-settle draws it"
                }
            )
            .map_err(io)?;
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::Recording;
    use crate::figures::{BUILTIN_FONT, build, range};
    use pamrig_record::Posture;

    fn posture(cycle: u64, t_s: f64, counted: bool) -> Posture {
        Posture {
            cycle,
            t_s,
            counted,
            theta_rad: [0.0; 2],
            theta_d_rad: [0.0; 2],
            e_rad: [0.0; 2],
            z2: [0.0; 2],
        }
    }

    /// A run at 2 ms whose shortest hold is 4 cycles and whose hold took
    /// 10: the run records t_s rising to 0 over the first 4 cycles, then 0.
    #[test]
    fn the_settle_is_timed_back_from_the_start_and_left_out_of_the_figures() {
        let mut rec = Recording::default();
        rec.run.insert("sync_period_s".into(), "0.002".into());
        for c in 0..10u64 {
            let t = ((c as f64 - 4.0) * 0.002).min(0.0);
            rec.posture.push(posture(c, t, false));
        }
        for c in 10..15u64 {
            rec.posture.push(posture(c, (c - 10) as f64 * 0.002, true));
        }
        rec.time_the_settle();
        assert_eq!(rec.start_cycle, Some(10));
        assert!((rec.settle_s - 0.020).abs() < 1e-12, "{}", rec.settle_s);
        let t: Vec<f64> = rec.posture.iter().map(|p| p.t_s).collect();
        assert!(t.windows(2).all(|w| w[1] > w[0]), "{t:?}");
        assert!(
            (t[0] + 0.020).abs() < 1e-12 && (t[9] + 0.002).abs() < 1e-12,
            "{t:?}"
        );
        assert!(t[10] == 0.0 && (t[14] - 0.008).abs() < 1e-12, "{t:?}");
        let drawn = rec.from_start();
        assert_eq!(drawn.posture.len(), 5);
        assert!(drawn.posture.iter().all(|p| p.counted && p.t_s >= 0.0));
    }

    #[test]
    fn the_header_says_what_ran_in_words_even_for_a_gui_recording() {
        let mut rec = Recording::default();
        for (k, v) in [
            ("controller", "diarc"),
            ("plant_name", "realistic"),
            ("duration_s", "60"),
            ("trajectory", "sine 3°/5°, 15 s period"),
            ("pamrig_version", "0.1.0"),
        ] {
            rec.run.insert(k.into(), v.into());
        }
        assert_eq!(
            rec.header(),
            "DIARC on realistic, 60 s of sine 3°/5°, 15 s period (pamrig 0.1.0)"
        );
        // The GUI's recording: a source, no planned length.
        rec.run.remove("plant_name");
        rec.run.remove("duration_s");
        rec.run.insert("controller".into(), "darc".into());
        rec.run.insert("source".into(), "built-in rig".into());
        rec.run.insert("sync_period_s".into(), "0.002".into());
        for c in 0..500 {
            rec.posture.push(posture(c, c as f64 * 0.002, true));
        }
        assert_eq!(
            rec.header(),
            "DARC on built-in rig, 1.0 s recorded of sine 3°/5°, 15 s period (pamrig 0.1.0)"
        );
    }

    #[test]
    fn a_recording_that_ends_in_the_settle_has_no_start() {
        let mut rec = Recording::default();
        rec.run.insert("sync_period_s".into(), "0.002".into());
        rec.posture.push(posture(0, -0.004, false));
        rec.posture.push(posture(1, -0.002, false));
        rec.time_the_settle();
        assert_eq!(rec.start_cycle, None);
        assert!(rec.settle_s == 0.0);
        assert!(rec.from_start().posture.is_empty());
    }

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
            let labels = crate::ticks::Ticks::of((lo, hi), 11).labels((lo, hi));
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
