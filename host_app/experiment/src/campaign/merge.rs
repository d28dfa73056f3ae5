//! `pamrig campaign merge`: shards of one campaign into the summary a single run gives.
//!
//! Every shard must carry the same identity (seed, plants, spread, base
//! plant, nominal model, configuration, controllers, trajectory, pamrig
//! version); together they must hold every plant under every controller
//! exactly once.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::summary::{Summary, summarise};
use super::{CampaignFile, PlantResult, read_dir, sort};

/// Why shards were refused.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// No folder given.
    #[error("nothing to merge: name the shards' folders")]
    Empty,
    /// A shard could not be read.
    #[error(transparent)]
    Read(#[from] super::CampaignError),
    /// A shard is of another campaign.
    #[error(
        "{shard} is not of the campaign of {first}: {field} is {theirs} there, {ours} in {first}"
    )]
    Foreign {
        /// The first shard.
        first: PathBuf,
        /// The shard that differs.
        shard: PathBuf,
        /// The identity's field that differs.
        field: String,
        /// Its value in the first shard.
        ours: String,
        /// Its value in the other.
        theirs: String,
    },
    /// A plant and controller appear in two shards (or twice in one).
    #[error("plant {k} under {controller} is in both {a} and {b}")]
    Overlap {
        /// The plant.
        k: u64,
        /// The controller.
        controller: &'static str,
        /// One folder.
        a: PathBuf,
        /// The other.
        b: PathBuf,
    },
    /// Plants are missing from every shard.
    #[error("{count} runs are in no shard, first plant {first_k} under {controller}")]
    Missing {
        /// How many (plant, controller) runs are missing.
        count: u64,
        /// The lowest missing plant.
        first_k: u64,
        /// Its controller.
        controller: &'static str,
    },
    /// The output folder is one of the shards.
    #[error("--out {0} is one of the shards: merge into another folder")]
    OutIsShard(PathBuf),
    /// The output folder already holds a campaign.
    #[error(
        "--out {0} already holds a campaign ({1}): merge into another folder, or pass --force to replace it"
    )]
    OutExists(PathBuf, &'static str),
    /// A result is of a plant or controller outside the campaign.
    #[error("{dir}: plant {k} under {controller} is not part of the campaign")]
    Outside {
        /// The folder.
        dir: PathBuf,
        /// The plant.
        k: u64,
        /// The controller.
        controller: &'static str,
    },
}

/// The identity's fields that differ between two campaigns: the first.
fn first_difference(a: &CampaignFile, b: &CampaignFile) -> Option<(String, String, String)> {
    let fields = |f: &CampaignFile| match serde_json::to_value(&f.identity) {
        Ok(serde_json::Value::Object(m)) => m,
        _ => serde_json::Map::new(),
    };
    let (fa, fb) = (fields(a), fields(b));
    fa.iter().find_map(|(key, va)| {
        let vb = fb.get(key).cloned().unwrap_or(serde_json::Value::Null);
        (*va != vb).then(|| (key.clone(), va.to_string(), vb.to_string()))
    })
}

/// Reads the shards in `dirs` and checks they make one whole campaign:
/// its description and every result, sorted by (k, controller).
pub fn merge(dirs: &[PathBuf]) -> Result<(CampaignFile, Vec<PlantResult>), MergeError> {
    let mut shards = Vec::new();
    for dir in dirs {
        shards.push((dir.as_path(), read_dir(dir)?));
    }
    let Some((first_dir, (first, _))) = shards.first() else {
        return Err(MergeError::Empty);
    };
    let (first_dir, first) = (first_dir.to_path_buf(), first.clone());
    let id = &first.identity;
    let mut seen: BTreeMap<(u64, &'static str), &Path> = BTreeMap::new();
    let mut all = Vec::new();
    for (dir, (file, results)) in &shards {
        if let Some((field, ours, theirs)) = first_difference(&first, file) {
            return Err(MergeError::Foreign {
                first: first_dir,
                shard: dir.to_path_buf(),
                field,
                ours,
                theirs,
            });
        }
        for r in results {
            let name = r.controller.name();
            if r.k >= id.plants || !id.controllers.contains(&r.controller) {
                return Err(MergeError::Outside {
                    dir: dir.to_path_buf(),
                    k: r.k,
                    controller: name,
                });
            }
            if let Some(other) = seen.insert((r.k, name), dir) {
                return Err(MergeError::Overlap {
                    k: r.k,
                    controller: name,
                    a: other.to_path_buf(),
                    b: dir.to_path_buf(),
                });
            }
            all.push(r.clone());
        }
    }
    let expected = id.plants * id.controllers.len() as u64;
    if (all.len() as u64) < expected {
        let missing = (0..id.plants)
            .flat_map(|k| id.controllers.iter().map(move |c| (k, c.name())))
            .find(|key| !seen.contains_key(key));
        if let Some((first_k, controller)) = missing {
            return Err(MergeError::Missing {
                count: expected - all.len() as u64,
                first_k,
                controller,
            });
        }
    }
    sort(&mut all);
    let file = CampaignFile {
        identity: id.clone(),
        shard: None,
        plant_range: [0, id.plants],
        complete: true,
    };
    Ok((file, all))
}

/// Merges `dirs` and writes the whole campaign's `campaign.json`,
/// `results.jsonl` and `summary.json` into `out`. An `out` that already
/// holds one of those files is refused unless `force`, as `pamrig campaign`
/// refuses a used `--out`; the shards are checked before anything is written.
pub fn merge_into(dirs: &[PathBuf], out: &Path, force: bool) -> Result<Summary, MergeError> {
    if let Ok(out_dir) = out.canonicalize()
        && dirs
            .iter()
            .any(|d| d.canonicalize().is_ok_and(|d| d == out_dir))
    {
        return Err(MergeError::OutIsShard(out.to_owned()));
    }
    if !force
        && let Some(name) = [
            super::CAMPAIGN_FILE,
            super::RESULTS_FILE,
            super::SUMMARY_FILE,
        ]
        .into_iter()
        .find(|name| out.join(name).exists())
    {
        return Err(MergeError::OutExists(out.to_owned(), name));
    }
    let (file, results) = merge(dirs)?;
    let summary = summarise(&file.identity, &results);
    write_whole(out, &file, &results, &summary)?;
    Ok(summary)
}

/// Writes a whole campaign's files into `dir` (made if missing).
pub fn write_whole(
    dir: &Path,
    file: &CampaignFile,
    results: &[PlantResult],
    summary: &Summary,
) -> Result<(), super::CampaignError> {
    std::fs::create_dir_all(dir).map_err(|e| super::CampaignError::Io {
        path: dir.to_owned(),
        reason: e.to_string(),
    })?;
    super::write_campaign_file(dir, file)?;
    super::write_atomically(
        &dir.join(super::RESULTS_FILE),
        &super::results_text(results)?,
    )?;
    let text = summary
        .to_json()
        .map_err(|e| super::CampaignError::Invalid(format!("serialising the summary: {e}")))?;
    super::write_atomically(&dir.join(super::SUMMARY_FILE), &text)
}
