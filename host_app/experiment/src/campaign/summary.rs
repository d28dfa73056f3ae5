//! A campaign's statistics per index and controller: median, p90, p99, the worst and its plant.
//!
//! Quantiles are nearest-rank (the value of an actual run: the ⌈q·n⌉-th
//! smallest), over the runs that completed; runs that stopped early or
//! could not run are listed by plant instead. Everything is computed from
//! the results sorted by (k, controller), so equal results give an equal
//! summary, bit for bit.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{Identity, PlantResult, ResultIndexes};
use pamrig_control::config::ControllerKind;

/// An index's accessor.
pub type IndexFn = fn(&ResultIndexes) -> f64;

/// Every scalar index of a result, by name.
pub const INDEXES: [(&str, IndexFn); 12] = [
    ("l2_e_deg_x", |i| i.l2_e_deg[0]),
    ("l2_e_deg_y", |i| i.l2_e_deg[1]),
    ("e_m_deg_x", |i| i.e_m_deg[0]),
    ("e_m_deg_y", |i| i.e_m_deg[1]),
    ("e_f_deg_x", |i| i.e_f_deg[0]),
    ("e_f_deg_y", |i| i.e_f_deg[1]),
    ("l2_u_1", |i| i.l2_u[0]),
    ("l2_u_2", |i| i.l2_u[1]),
    ("l2_u_3", |i| i.l2_u[2]),
    ("c_u_1", |i| i.c_u[0]),
    ("c_u_2", |i| i.c_u[1]),
    ("c_u_3", |i| i.c_u[2]),
];

/// The statistics of one index under one controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IndexStats {
    /// Nearest-rank median.
    pub median: f64,
    /// Nearest-rank 90th percentile.
    pub p90: f64,
    /// Nearest-rank 99th percentile.
    pub p99: f64,
    /// The largest value.
    pub worst: f64,
    /// The plant that gave it (the lowest k on a tie).
    pub worst_k: u64,
}

/// One controller's part of the summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerSummary {
    /// Runs of this controller.
    pub runs: u64,
    /// Runs that ran to their end with finite indexes (the statistics' runs).
    pub completed: u64,
    /// Plants whose run stopped early.
    pub aborted_k: Vec<u64>,
    /// Plants whose run could not run.
    pub error_k: Vec<u64>,
    /// Plants whose run reported any fault.
    pub faulted_k: Vec<u64>,
    /// Plants whose start posture did not settle.
    pub unsettled_k: Vec<u64>,
    /// Statistics per index (absent when no run completed).
    pub indexes: BTreeMap<String, IndexStats>,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The campaign.
    pub identity: Identity,
    /// Per controller, by name.
    pub controllers: BTreeMap<String, ControllerSummary>,
    /// Whether every run of the campaign (or shard) is in it: `false` for
    /// the summary so far of a campaign stopped on request. Written only
    /// when `false`, so a whole campaign's file is as it always was.
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub complete: bool,
}

fn yes() -> bool {
    true
}

// serde's `skip_serializing_if` passes a reference.
#[allow(clippy::trivially_copy_pass_by_ref)]
fn is_true(b: &bool) -> bool {
    *b
}

/// The nearest-rank `q` quantile of sorted `v` (not empty).
fn nearest_rank(v: &[(f64, u64)], q: f64) -> f64 {
    let rank = (q * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1].0
}

/// The summary of `results` (any order) of the campaign `identity`.
pub fn summarise(identity: &Identity, results: &[PlantResult]) -> Summary {
    let mut sorted = results.to_vec();
    super::sort(&mut sorted);
    let mut controllers = BTreeMap::new();
    for kind in &identity.controllers {
        controllers.insert(kind.name().to_owned(), of_controller(*kind, &sorted));
    }
    Summary {
        identity: identity.clone(),
        controllers,
        complete: true,
    }
}

fn of_controller(kind: ControllerKind, sorted: &[PlantResult]) -> ControllerSummary {
    let mine: Vec<&PlantResult> = sorted.iter().filter(|r| r.controller == kind).collect();
    let ks = |pred: &dyn Fn(&PlantResult) -> bool| -> Vec<u64> {
        mine.iter().filter(|r| pred(r)).map(|r| r.k).collect()
    };
    let complete: Vec<(&ResultIndexes, u64)> = mine
        .iter()
        .filter(|r| r.completed())
        .filter_map(|r| r.indexes.as_ref().map(|i| (i, r.k)))
        .collect();
    let mut indexes = BTreeMap::new();
    if !complete.is_empty() {
        for (name, get) in INDEXES {
            let mut v: Vec<(f64, u64)> = complete.iter().map(|(i, k)| (get(i), *k)).collect();
            // By value, then by plant: the worst's k is the lowest on a tie.
            v.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)));
            let (worst, worst_k) = v[v.len() - 1];
            indexes.insert(
                name.to_owned(),
                IndexStats {
                    median: nearest_rank(&v, 0.5),
                    p90: nearest_rank(&v, 0.9),
                    p99: nearest_rank(&v, 0.99),
                    worst,
                    worst_k,
                },
            );
        }
    }
    ControllerSummary {
        runs: mine.len() as u64,
        completed: complete.len() as u64,
        aborted_k: ks(&|r| r.aborted.is_some()),
        error_k: ks(&|r| r.error.is_some()),
        faulted_k: ks(&|r| !r.faults.is_empty()),
        unsettled_k: ks(&|r| r.error.is_none() && !r.settled),
        indexes,
    }
}

impl Summary {
    /// The summary as `summary.json` holds it.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self).map(|s| s + "\n")
    }

    /// A text table: one row per index, median / p90 / worst (plant) per controller.
    pub fn table(&self) -> String {
        // In the campaign's order (`--controllers`), not the map's.
        let names: Vec<&String> = self
            .identity
            .controllers
            .iter()
            .filter_map(|c| self.controllers.get_key_value(c.name()).map(|(k, _)| k))
            .collect();
        let mut s = String::new();
        if !self.complete {
            s += "INCOMPLETE: the summary of the runs finished so far\n";
        }
        s += &format!("{:<12}", "index");
        for n in &names {
            s += &format!(" {:>34}", format!("{n}: median / p90 / worst (k)"));
        }
        s.push('\n');
        for (index, _) in INDEXES {
            s += &format!("{index:<12}");
            for n in &names {
                let cell = self.controllers[*n].indexes.get(index).map_or_else(
                    || "-".to_owned(),
                    |st| {
                        format!(
                            "{:.4} / {:.4} / {:.4} ({})",
                            st.median, st.p90, st.worst, st.worst_k
                        )
                    },
                );
                s += &format!(" {cell:>34}");
            }
            s.push('\n');
        }
        for n in names {
            let c = &self.controllers[n];
            s += &format!(
                "{n}: {} runs, {} completed, aborted {:?}, could not run {:?}, faulted {:?}, not settled {:?}\n",
                c.runs, c.completed, c.aborted_k, c.error_k, c.faulted_k, c.unsettled_k
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn result(k: u64, controller: ControllerKind, l2: f64) -> PlantResult {
        PlantResult {
            k,
            controller,
            plant_seed: k,
            drawn: BTreeMap::new(),
            indexes: Some(ResultIndexes {
                l2_e_deg: [l2, l2],
                e_m_deg: [l2; 2],
                e_f_deg: [l2; 2],
                l2_u: [l2; 3],
                c_u: [l2; 3],
                samples: 10,
            }),
            settled: true,
            aborted: None,
            error: None,
            faults: Vec::new(),
            max_pressure_pa: 0.0,
            simulated_s: 0.0,
        }
    }

    fn identity() -> Identity {
        Identity {
            pamrig_version: "0".into(),
            seed: 1,
            plants: 10,
            spread_hash: String::new(),
            base_hash: String::new(),
            nominal_hash: String::new(),
            config_hash: String::new(),
            controllers: vec![ControllerKind::Diarc],
            trajectory: pamrig_control::trajectory::Trajectory::paper_sine(),
            duration_s: 1.0,
            settle: [0.0; 4],
            sync_period_s: 0.002,
        }
    }

    #[test]
    fn quantiles_are_nearest_rank_and_the_worst_names_its_plant() {
        // Values 1..=10 on plants 9..=0.
        let mut rs: Vec<_> = (0..10)
            .map(|k| result(k, ControllerKind::Diarc, (10 - k) as f64))
            .collect();
        rs[3].aborted = Some("stopped".into());
        let s = summarise(&identity(), &rs);
        let c = &s.controllers["diarc"];
        assert_eq!((c.runs, c.completed, c.aborted_k.clone()), (10, 9, vec![3]));
        let st = &c.indexes["l2_e_deg_x"];
        // Completed values: 1, 2, 3, 4, 5, 6, 8, 9, 10.
        assert_eq!((st.median, st.p90, st.p99), (5.0, 10.0, 10.0));
        assert_eq!((st.worst, st.worst_k), (10.0, 0));
    }

    #[test]
    fn the_summary_does_not_depend_on_the_order_of_the_results() {
        let rs: Vec<_> = (0..7)
            .map(|k| result(k, ControllerKind::Diarc, ((k * 37) % 11) as f64))
            .collect();
        let mut reversed = rs.clone();
        reversed.reverse();
        assert_eq!(
            summarise(&identity(), &rs).to_json().unwrap(),
            summarise(&identity(), &reversed).to_json().unwrap()
        );
    }

    #[test]
    fn only_an_incomplete_summary_says_complete_false_and_it_reads_back() {
        let rs: Vec<_> = (0..3)
            .map(|k| result(k, ControllerKind::Diarc, k as f64))
            .collect();
        let whole = summarise(&identity(), &rs);
        assert!(!whole.to_json().unwrap().contains("\"complete\""));
        assert!(!whole.table().contains("INCOMPLETE"));
        let partial = Summary {
            complete: false,
            ..whole
        };
        let text = partial.to_json().unwrap();
        assert!(text.contains("\"complete\": false"), "{text}");
        assert!(partial.table().starts_with("INCOMPLETE"));
        let back: Summary = serde_json::from_str(&text).unwrap();
        assert_eq!(back, partial);
        let read_whole: Summary =
            serde_json::from_str(&summarise(&identity(), &rs).to_json().unwrap()).unwrap();
        assert!(read_whole.complete);
    }
}
