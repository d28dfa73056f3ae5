//! Robustness campaigns: one experiment on each of N drawn plants, for each controller.
//!
//! Plant `k` of a campaign is drawn from a spread file around a base plant
//! ([`pamrig_sim::spread`]), a pure function of the campaign's seed and
//! `k`. Every (plant, controller) pair is one task on its own built-in rig;
//! the tasks run in parallel on a rayon pool. A run that faults or stops
//! early is a result with its faults. The summary is computed from the
//! results sorted by (k, controller), so it does not depend on which task
//! finished first, on the number of jobs or on how the plants were split
//! into shards ([`merge`]).

pub mod figures;
pub mod merge;
pub mod summary;

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use pamrig_sim::PlantFile;
use pamrig_sim::spread::{SpreadError, SpreadFile, content_hash};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::runner::{RunSpec, run_builtin};
use crate::stepper::Settle;
use pamrig_control::config::{ControllerConfig, ControllerKind};
use pamrig_control::indexes::Indexes;
use pamrig_control::nominal_file::NominalFile;
use pamrig_control::trajectory::Trajectory;
use pamrig_record::fault_log::CountedFault;

/// The campaign description file of an output folder.
pub const CAMPAIGN_FILE: &str = "campaign.json";
/// One JSON line per plant and controller.
pub const RESULTS_FILE: &str = "results.jsonl";
/// The statistics of a whole campaign.
pub const SUMMARY_FILE: &str = "summary.json";

/// What makes two runs parts of the same campaign: shards and merges must agree on all of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Identity {
    /// The pamrig that ran it.
    pub pamrig_version: String,
    /// The campaign's seed.
    pub seed: u64,
    /// Number of plants N (k = 0 … N−1).
    pub plants: u64,
    /// Hash of the spread file's canonical form.
    pub spread_hash: String,
    /// Hash of the base plant's canonical form.
    pub base_hash: String,
    /// Hash of the nominal-model file, or `plant` for the base plant's `[nominal]`.
    pub nominal_hash: String,
    /// Hash of the controller configuration.
    pub config_hash: String,
    /// The controllers run on every plant.
    pub controllers: Vec<ControllerKind>,
    /// The desired posture, exactly (its serde form; shown by its `Display`).
    pub trajectory: Trajectory,
    /// Length of each run, s.
    pub duration_s: f64,
    /// The hold at the start posture: min, tolerance (°), hold, max.
    pub settle: [f64; 4],
    /// SYNC period, s.
    pub sync_period_s: f64,
}

/// `campaign.json`: the identity and which plants this folder holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignFile {
    /// The campaign.
    pub identity: Identity,
    /// The shard `[index, count]`, if the plants were split.
    pub shard: Option<[u64; 2]>,
    /// The plants this folder was to run, `[first, end)`.
    pub plant_range: [u64; 2],
    /// Whether every task of the range finished (false after a Ctrl-C).
    pub complete: bool,
}

/// Everything a campaign runs.
#[derive(Clone, Debug)]
pub struct CampaignSpec {
    /// The campaign's seed.
    pub seed: u64,
    /// Number of plants.
    pub plants: u64,
    /// The plant the spread draws around; its `[nominal]` is the controller's
    /// model unless `nominal` is given.
    pub base: PlantFile,
    /// The ranges.
    pub spread: SpreadFile,
    /// The controller's nominal model, if not the base plant's `[nominal]`.
    pub nominal: Option<NominalFile>,
    /// Controller settings.
    pub config: ControllerConfig,
    /// The controllers run on every plant.
    pub controllers: Vec<ControllerKind>,
    /// Desired posture.
    pub trajectory: Trajectory,
    /// Length of each run, s.
    pub duration_s: f64,
    /// The hold before the trajectory.
    pub settle: Settle,
    /// SYNC period, s.
    pub sync_period_s: f64,
}

/// Why a campaign could not run, or its files could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The spread or a drawn plant was refused.
    #[error(transparent)]
    Spread(#[from] SpreadError),
    /// A number of the campaign is wrong.
    #[error("{0}")]
    Invalid(String),
    /// The trajectory or settle rule cannot run on the controller's model.
    #[error(transparent)]
    Run(#[from] crate::runner::RunError),
    /// A file could not be written or read.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// Table I of one run, as a result line carries it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResultIndexes {
    /// L2[e] about x and y, degrees.
    pub l2_e_deg: [f64; 2],
    /// e_M about x and y, degrees.
    pub e_m_deg: [f64; 2],
    /// e_F about x and y, degrees.
    pub e_f_deg: [f64; 2],
    /// L2[u] of muscles 1–3.
    pub l2_u: [f64; 3],
    /// c_u of muscles 1–3.
    pub c_u: [f64; 3],
    /// Samples counted.
    pub samples: u64,
}

impl ResultIndexes {
    /// The indexes of a run, if every one is a finite number.
    fn of(i: &Indexes) -> Option<Self> {
        let r = Self {
            l2_e_deg: i.l2_e_deg,
            e_m_deg: i.e_m_deg,
            e_f_deg: i.e_f_deg,
            l2_u: i.l2_u,
            c_u: i.c_u,
            samples: i.samples,
        };
        summary::INDEXES
            .iter()
            .all(|(_, get)| get(&r).is_finite())
            .then_some(r)
    }
}

/// One line of `results.jsonl`: one plant under one controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantResult {
    /// The plant's number.
    pub k: u64,
    /// The controller.
    pub controller: ControllerKind,
    /// The drawn plant's noise seed.
    pub plant_seed: u64,
    /// The drawn truth values by spread key.
    pub drawn: BTreeMap<String, f64>,
    /// Table I, if the run produced finite indexes.
    pub indexes: Option<ResultIndexes>,
    /// Whether the start posture settled within its longest hold.
    pub settled: bool,
    /// Why the run stopped before its time, if it did.
    pub aborted: Option<String>,
    /// Why the run could not run at all, if it could not.
    pub error: Option<String>,
    /// Every distinct fault with its count.
    pub faults: Vec<CountedFault>,
    /// Highest chamber pressure of the truth plant, Pa gauge.
    pub max_pressure_pa: f64,
    /// Simulated time of the hold and the trajectory, s: for the
    /// campaign's throughput. It is not written to `results.jsonl` (whose
    /// format stays as it was), so a result read back holds 0.
    #[serde(skip)]
    pub simulated_s: f64,
}

impl PlantResult {
    /// Ran to its end with finite indexes.
    pub fn completed(&self) -> bool {
        self.indexes.is_some() && self.aborted.is_none() && self.error.is_none()
    }
}

/// Plants `[first, end)` of shard `index` of `count` over `plants`: contiguous, balanced.
pub fn shard_range(plants: u64, index: u64, count: u64) -> Result<[u64; 2], CampaignError> {
    if count == 0 || index >= count {
        return Err(CampaignError::Invalid(format!(
            "shard {index}/{count}: the index must be below the count (shards are numbered from 0)"
        )));
    }
    let at = |i: u64| (u128::from(i) * u128::from(plants) / u128::from(count)) as u64;
    Ok([at(index), at(index + 1)])
}

impl CampaignSpec {
    /// The campaign's identity.
    pub fn identity(&self) -> Result<Identity, CampaignError> {
        let ser = |what: &str, r: Result<String, String>| {
            r.map_err(|e| CampaignError::Invalid(format!("serialising the {what}: {e}")))
        };
        let spread = ser("spread", self.spread.to_toml().map_err(|e| e.to_string()))?;
        let base = ser("base plant", self.base.to_toml().map_err(|e| e.to_string()))?;
        let config = ser(
            "configuration",
            toml::to_string(&self.config).map_err(|e| e.to_string()),
        )?;
        let nominal_hash = match &self.nominal {
            None => "plant".to_owned(),
            Some(n) => content_hash(&ser(
                "nominal model",
                n.to_toml().map_err(|e| e.to_string()),
            )?),
        };
        let s = &self.settle;
        Ok(Identity {
            pamrig_version: env!("CARGO_PKG_VERSION").to_owned(),
            seed: self.seed,
            plants: self.plants,
            spread_hash: content_hash(&spread),
            base_hash: content_hash(&base),
            nominal_hash,
            config_hash: content_hash(&config),
            controllers: self.controllers.clone(),
            trajectory: self.trajectory,
            duration_s: self.duration_s,
            settle: [s.min_s, s.tolerance_deg, s.hold_s, s.max_s],
            sync_period_s: self.sync_period_s,
        })
    }

    /// The run of plant `k` under `controller`.
    fn run_spec(&self, plant: PlantFile, controller: ControllerKind) -> RunSpec {
        RunSpec {
            controller,
            config: self.config.clone(),
            trajectory: self.trajectory,
            duration_s: self.duration_s,
            plant,
            nominal: self.nominal.clone(),
            sync_period_s: self.sync_period_s,
            max_missed: 10,
            trace_every: 0,
            settle: self.settle,
        }
    }

    /// Checks what every run shares before any runs: the numbers, the
    /// trajectory against the controller's model, and every plant's draw.
    pub fn check(&self, plants: [u64; 2]) -> Result<(), CampaignError> {
        if self.plants == 0 {
            return Err(CampaignError::Invalid(
                "--plants must be at least 1".to_owned(),
            ));
        }
        if self.controllers.is_empty() {
            return Err(CampaignError::Invalid(
                "--controllers names no controller".to_owned(),
            ));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(CampaignError::Invalid(format!(
                "--duration-s must be positive, got {}",
                self.duration_s
            )));
        }
        let probe = self.run_spec(self.base.clone(), self.controllers[0]);
        probe
            .trajectory
            .validate()
            .map_err(crate::runner::RunError::Trajectory)?;
        probe
            .settle
            .validate()
            .map_err(crate::runner::RunError::Settle)?;
        probe
            .workspace()
            .check(&probe.trajectory)
            .map_err(crate::runner::RunError::from)?;
        for k in plants[0]..plants[1] {
            self.spread.draw(&self.base, self.seed, k)?;
        }
        Ok(())
    }

    /// Runs plant `k` under `controller` on its own rig.
    pub fn run_one(
        &self,
        k: u64,
        controller: ControllerKind,
    ) -> Result<PlantResult, CampaignError> {
        let drawn = self.spread.draw(&self.base, self.seed, k)?;
        let plant_seed = drawn.plant.seed;
        let spec = self.run_spec(drawn.plant, controller);
        let outcome =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_builtin(&spec, |_| {})));
        let mut result = PlantResult {
            k,
            controller,
            plant_seed,
            drawn: drawn.values.into_iter().collect(),
            indexes: None,
            settled: false,
            aborted: None,
            error: None,
            faults: Vec::new(),
            max_pressure_pa: 0.0,
            simulated_s: 0.0,
        };
        match outcome {
            Ok(Ok(run)) => {
                result.simulated_s = run.settle_s + run.duration_s;
                result.indexes = ResultIndexes::of(&run.indexes);
                result.settled = run.settled;
                result.aborted = run.aborted;
                result.faults = run.faults;
                result.max_pressure_pa = run.max_pressure_pa;
            }
            Ok(Err(e)) => result.error = Some(e.to_string()),
            Err(panic) => {
                let why = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                    .unwrap_or_default();
                result.error = Some(format!("the run panicked: {why}"));
            }
        }
        Ok(result)
    }

    /// Runs every controller on plants `[first, end)` with `jobs` threads.
    /// `done` is called as each task finishes (in any order); `stop` raised
    /// starts no further task. The results come back sorted by (k, controller).
    pub fn run(
        &self,
        plants: [u64; 2],
        jobs: usize,
        stop: &AtomicBool,
        done: impl Fn(&PlantResult) + Sync,
    ) -> Result<Vec<PlantResult>, CampaignError> {
        self.check(plants)?;
        let tasks: Vec<(u64, ControllerKind)> = (plants[0]..plants[1])
            .flat_map(|k| self.controllers.iter().map(move |c| (k, *c)))
            .collect();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs.max(1))
            .build()
            .map_err(|e| CampaignError::Invalid(format!("starting {jobs} jobs: {e}")))?;
        let results: Vec<Option<Result<PlantResult, CampaignError>>> = pool.install(|| {
            tasks
                .par_iter()
                .with_max_len(1)
                .map(|(k, c)| {
                    if stop.load(Ordering::SeqCst) {
                        return None;
                    }
                    let r = self.run_one(*k, *c);
                    if let Ok(r) = &r {
                        done(r);
                    }
                    Some(r)
                })
                .collect()
        });
        let mut out = Vec::with_capacity(results.len());
        for r in results.into_iter().flatten() {
            out.push(r?);
        }
        sort(&mut out);
        Ok(out)
    }
}

/// Sorts results by (k, controller name).
pub fn sort(results: &mut [PlantResult]) {
    results.sort_by(|a, b| (a.k, a.controller.name()).cmp(&(b.k, b.controller.name())));
}

fn io_error(path: &Path, e: impl std::fmt::Display) -> CampaignError {
    CampaignError::Io {
        path: path.to_owned(),
        reason: e.to_string(),
    }
}

/// Writes `text` to `path` through a temporary file, so a reader never sees half of it.
pub fn write_atomically(path: &Path, text: &str) -> Result<(), CampaignError> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, text).map_err(|e| io_error(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| io_error(path, e))
}

/// The text of `results.jsonl`: one line per result, in the order given.
pub fn results_text(results: &[PlantResult]) -> Result<String, CampaignError> {
    let mut text = String::new();
    for r in results {
        let line = serde_json::to_string(r)
            .map_err(|e| CampaignError::Invalid(format!("serialising plant {}: {e}", r.k)))?;
        text.push_str(&line);
        text.push('\n');
    }
    Ok(text)
}

/// Writes `campaign.json`.
pub fn write_campaign_file(dir: &Path, file: &CampaignFile) -> Result<(), CampaignError> {
    let text = serde_json::to_string_pretty(file)
        .map_err(|e| CampaignError::Invalid(format!("serialising the campaign: {e}")))?;
    write_atomically(&dir.join(CAMPAIGN_FILE), &(text + "\n"))
}

/// Appends each finished result to `results.jsonl` as it comes, so an
/// interrupted campaign keeps what finished; [`ResultLog::finish`] rewrites
/// the file sorted.
pub struct ResultLog {
    path: PathBuf,
    file: Mutex<Option<std::fs::File>>,
}

impl ResultLog {
    /// Creates `dir/results.jsonl`, refusing a folder that already holds one.
    pub fn create(dir: &Path) -> Result<Self, CampaignError> {
        let path = dir.join(RESULTS_FILE);
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::AlreadyExists {
                    io_error(
                        &path,
                        "already holds a campaign's results: choose another --out or remove it",
                    )
                } else {
                    io_error(&path, e)
                }
            })?;
        Ok(Self {
            path,
            file: Mutex::new(Some(file)),
        })
    }

    /// Appends one result; a failed write closes the log (the sorted rewrite
    /// at the end still holds everything).
    pub fn append(&self, result: &PlantResult) {
        let Ok(mut guard) = self.file.lock() else {
            return;
        };
        let Some(file) = guard.as_mut() else {
            return;
        };
        let ok = serde_json::to_string(result)
            .ok()
            .is_some_and(|line| writeln!(file, "{line}").and_then(|()| file.flush()).is_ok());
        if !ok {
            *guard = None;
        }
    }

    /// Rewrites the file with `results` in order.
    pub fn finish(self, results: &[PlantResult]) -> Result<(), CampaignError> {
        drop(self.file);
        write_atomically(&self.path, &results_text(results)?)
    }
}

/// Reads `dir/campaign.json` and `dir/results.jsonl`.
pub fn read_dir(dir: &Path) -> Result<(CampaignFile, Vec<PlantResult>), CampaignError> {
    let path = dir.join(CAMPAIGN_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| io_error(&path, e))?;
    let file: CampaignFile = serde_json::from_str(&text).map_err(|e| io_error(&path, e))?;
    let path = dir.join(RESULTS_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| io_error(&path, e))?;
    let mut results = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let r: PlantResult = serde_json::from_str(line)
            .map_err(|e| io_error(&path, format!("line {}: {e}", i + 1)))?;
        results.push(r);
    }
    Ok((file, results))
}
