//! `pamrig campaign` options and how they run a campaign, one of its plants, or a merge.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use pamrig_control::config::{ControllerConfig, ControllerKind};
use pamrig_control::nominal_file::NominalFile;
use pamrig_experiment::campaign::merge::{merge_into, write_whole};
use pamrig_experiment::campaign::summary::{Summary, summarise};
use pamrig_experiment::campaign::{
    CampaignFile, CampaignSpec, PlantResult, ResultLog, SUMMARY_FILE, figures, shard_range,
    write_campaign_file,
};
use pamrig_sim::PlantFile;
use pamrig_sim::spread::SpreadFile;

use crate::trajectory_args::TrajectoryArgs;

/// `pamrig campaign` options.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub(crate) struct CampaignArgs {
    #[command(subcommand)]
    action: Option<CampaignCommand>,
    /// Number of plants N (plants 0 … N−1).
    #[arg(long, value_name = "N")]
    plants: Option<u64>,
    /// The campaign's seed: plant k is a function of (seed, k).
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// The plant the spread draws around [default: the default plant].
    #[arg(long, value_name = "FILE")]
    base: Option<PathBuf>,
    /// Spread file: the ranges of the drawn truth values [default:
    /// sim/spreads/default.toml, built in].
    #[arg(long, value_name = "FILE")]
    spread: Option<PathBuf>,
    /// Controllers run on every plant.
    #[arg(long, value_enum, value_delimiter = ',', default_values = ["diarc", "darc"])]
    controllers: Vec<ControllerArg>,
    #[command(flatten)]
    trajectory: TrajectoryArgs,
    /// Nominal-model file (`pamrig calibrate`) for the controller, in place
    /// of the base plant's [nominal].
    #[arg(long, value_name = "FILE")]
    nominal: Option<PathBuf>,
    /// Controller configuration file.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Runs at once [default: the number of cores].
    #[arg(long, value_name = "J")]
    jobs: Option<usize>,
    /// Folder for campaign.json, results.jsonl, summary.json and the figures
    /// (with --only: where plant-K.toml goes, else stdout).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the summary as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Run only shard I of N (from 0): a contiguous share of the plants;
    /// `pamrig campaign merge` joins the shards.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Write plant K's plant file (for `pamrig run --plant`) instead of running.
    #[arg(long, value_name = "K")]
    only: Option<u64>,
    /// Leave out the figures.
    #[arg(long)]
    no_figures: bool,
}

#[derive(clap::Subcommand, Debug)]
enum CampaignCommand {
    /// Join shards of one campaign into its whole results and summary, the
    /// same as one run of every plant gives.
    Merge {
        /// The shards' folders.
        #[arg(required = true, value_name = "DIR")]
        dirs: Vec<PathBuf>,
        /// Folder for the whole campaign's files.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Print the summary as JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// Leave out the figures.
        #[arg(long)]
        no_figures: bool,
        /// Replace the whole campaign's files in an --out that already holds them.
        #[arg(long)]
        force: bool,
    },
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum ControllerArg {
    Diarc,
    Darc,
}

impl ControllerArg {
    fn kind(self) -> ControllerKind {
        match self {
            Self::Diarc => ControllerKind::Diarc,
            Self::Darc => ControllerKind::Darc,
        }
    }
}

/// `I/N` → `(I, N)`.
fn parse_shard(text: &str) -> anyhow::Result<(u64, u64)> {
    let parsed = text
        .split_once('/')
        .and_then(|(i, n)| Some((i.trim().parse().ok()?, n.trim().parse().ok()?)));
    parsed.ok_or_else(|| anyhow::anyhow!("--shard takes I/N (e.g. 0/4), got {text:?}"))
}

pub(crate) fn run(args: CampaignArgs, out: impl Write) -> anyhow::Result<()> {
    if let Some(CampaignCommand::Merge {
        dirs,
        out: dir,
        json,
        no_figures,
        force,
    }) = &args.action
    {
        let summary = merge_into(dirs, dir, *force)?;
        let (_, results) = pamrig_experiment::campaign::read_dir(dir)?;
        if !no_figures {
            figures::write_all(dir, &results, &summary.identity.controllers, None)?;
        }
        return print_summary(&summary, *json, out);
    }
    let seed = args
        .seed
        .ok_or_else(|| anyhow::anyhow!("--seed S is needed: plant k is drawn from (S, k)"))?;
    let base = match &args.base {
        Some(path) => PlantFile::load(path)?,
        None => PlantFile::ideal_plant()?,
    };
    let spread = match &args.spread {
        Some(path) => SpreadFile::load(path)?,
        None => SpreadFile::default_spread()?,
    };
    if let Some(k) = args.only {
        if let Some(n) = args.plants
            && k >= n
        {
            anyhow::bail!(
                "--only {k}: the campaign's plants are 0 … {}",
                n.saturating_sub(1)
            );
        }
        let drawn = spread.draw(&base, seed, k)?;
        let hash = pamrig_sim::spread::content_hash;
        let text = format!(
            "# Plant {k} of the campaign with seed {seed}, spread {}, base plant {}.\n{}",
            hash(&spread.to_toml()?),
            hash(&base.to_toml()?),
            drawn.plant.to_toml()?
        );
        return write_plant(&text, k, args.out.as_deref(), out);
    }
    let plants = args
        .plants
        .ok_or_else(|| anyhow::anyhow!("--plants N is needed"))?;
    let dir = args
        .out
        .clone()
        .ok_or_else(|| anyhow::anyhow!("--out DIR is needed: the campaign's files go there"))?;
    let mut controllers: Vec<ControllerKind> = Vec::new();
    for c in &args.controllers {
        if !controllers.contains(&c.kind()) {
            controllers.push(c.kind());
        }
    }
    let spec = CampaignSpec {
        seed,
        plants,
        base,
        spread,
        nominal: match &args.nominal {
            Some(path) => Some(NominalFile::load(path)?),
            None => None,
        },
        config: match &args.config {
            Some(path) => ControllerConfig::load(path)?,
            None => ControllerConfig::paper()?,
        },
        controllers,
        trajectory: args.trajectory.trajectory()?,
        duration_s: args.trajectory.duration_s()?,
        settle: args.trajectory.settle()?,
        sync_period_s: 0.002,
    };
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    let range = match shard {
        Some((i, n)) => shard_range(plants, i, n)?,
        None => [0, plants],
    };
    let jobs = match args.jobs {
        Some(0) => anyhow::bail!("--jobs must be at least 1"),
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, usize::from),
    };
    let identity = spec.identity()?;
    spec.check(range)?;
    std::fs::create_dir_all(&dir).with_context(|| format!("--out {}", dir.display()))?;
    let log = ResultLog::create(&dir)?;
    let mut file = CampaignFile {
        identity: identity.clone(),
        shard: shard.map(|(i, n)| [i, n]),
        plant_range: range,
        complete: false,
    };
    write_campaign_file(&dir, &file)?;

    // A second Ctrl-C ends at once; results.jsonl holds what finished.
    let signals = crate::signals::StopSignals::install()?;
    let tasks = (range[1] - range[0]) * spec.controllers.len() as u64;
    let bar = indicatif::ProgressBar::new(tasks);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} runs ({elapsed}, {eta} left)",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message(format!("plants {}…{} on {jobs} jobs", range[0], range[1]));
    let wall = std::time::Instant::now();
    let results = spec.run(range, jobs, signals.flag(), |r: &PlantResult| {
        log.append(r);
        bar.inc(1);
    });
    bar.finish_and_clear();
    let results = results?;
    let wall_s = wall.elapsed().as_secs_f64();
    log.finish(&results)?;
    file.complete = results.len() as u64 == tasks;
    write_campaign_file(&dir, &file)?;
    eprintln!(
        "{} runs of {tasks} in {wall_s:.1} s on {jobs} jobs; results in {}",
        results.len(),
        dir.join(pamrig_experiment::campaign::RESULTS_FILE)
            .display()
    );
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    eprintln!("{}", Throughput::of(&results, wall_s, jobs.min(cores)));
    if !file.complete {
        // The summary so far, marked incomplete, beside the finished runs.
        let summary = Summary {
            complete: false,
            ..summarise(&identity, &results)
        };
        let text = summary
            .to_json()
            .context("serialising the summary so far")?;
        let path = dir.join(SUMMARY_FILE);
        pamrig_experiment::campaign::write_atomically(&path, &text)?;
        print_summary(&summary, args.json, out)?;
        return Err(crate::signals::StoppedOnRequest(format!(
            "campaign INCOMPLETE, stopped on request: {} of {tasks} runs finished and are kept in {}, with the summary so far",
            results.len(),
            dir.display()
        ))
        .into());
    }
    if let Some((i, n)) = shard {
        eprintln!(
            "shard {i}/{n} (plants {}…{}) done: join the shards with `pamrig campaign merge DIR... --out DIR`",
            range[0],
            range[1] - 1
        );
        return Ok(());
    }
    let summary = summarise(&identity, &results);
    write_whole(&dir, &file, &results, &summary)?;
    if !args.no_figures {
        figures::write_all(&dir, &results, &identity.controllers, None)?;
    }
    print_summary(&summary, args.json, out)
}

/// How fast a campaign ran: the simulated time of its runs (hold and
/// trajectory; the nodes' boot before them is not counted) over the wall time.
struct Throughput {
    simulated_s: f64,
    wall_s: f64,
    cores: usize,
}

impl Throughput {
    fn of(results: &[PlantResult], wall_s: f64, cores: usize) -> Self {
        Self {
            simulated_s: results.iter().map(|r| r.simulated_s).sum(),
            wall_s,
            cores: cores.max(1),
        }
    }
}

impl std::fmt::Display for Throughput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = if self.wall_s > 0.0 {
            self.simulated_s / self.wall_s
        } else {
            0.0
        };
        write!(
            f,
            "throughput: {:.0} simulated s in {:.1} s of wall time, {x:.0}× real time, {:.0}× per core on {} cores",
            self.simulated_s,
            self.wall_s,
            x / self.cores as f64,
            self.cores
        )
    }
}

fn write_plant(text: &str, k: u64, dir: Option<&Path>, mut out: impl Write) -> anyhow::Result<()> {
    match dir {
        Some(dir) => {
            std::fs::create_dir_all(dir).with_context(|| format!("--out {}", dir.display()))?;
            let path = dir.join(format!("plant-{k}.toml"));
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            writeln!(out, "wrote {}", path.display())?;
        }
        None => out.write_all(text.as_bytes())?,
    }
    out.flush()?;
    Ok(())
}

fn print_summary(summary: &Summary, json: bool, mut out: impl Write) -> anyhow::Result<()> {
    if json {
        out.write_all(summary.to_json()?.as_bytes())?;
    } else {
        let id = &summary.identity;
        writeln!(
            out,
            "campaign: {} plants, seed {}, spread {}, {} s of {} (pamrig {}); {SUMMARY_FILE} beside the results",
            id.plants, id.seed, id.spread_hash, id.duration_s, id.trajectory, id.pamrig_version
        )?;
        write!(out, "{}", summary.table())?;
    }
    out.flush()?;
    Ok(())
}
