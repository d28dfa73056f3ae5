//! `pamrig run`: one closed-loop experiment on the built-in rig or on `--can IFACE`, its
//! indexes printed and its traffic optionally recorded.

use std::io::Write;

use anyhow::Context as _;

use crate::{rt_args, signals, trajectory_args};

/// `pamrig run` options.
#[derive(clap::Args, Debug)]
pub(crate) struct RunArgs {
    /// Controller.
    #[arg(long, value_enum, default_value = "diarc")]
    controller: ControllerArg,
    #[command(flatten)]
    trajectory: trajectory_args::TrajectoryArgs,
    /// Run against nodes on this SocketCAN interface instead of the built-in rig.
    #[arg(long, value_name = "IFACE")]
    can: Option<String>,
    /// Send SYNC on the wall clock (real time, on absolute deadlines)
    /// instead of in lockstep: with --can for real nodes; on the built-in
    /// rig the simulated rig then runs one period per SYNC of the wall clock.
    #[arg(long)]
    realtime: bool,
    /// Real-time scheduling of the control thread (each needs --realtime).
    #[command(flatten)]
    rt: rt_args::RtArgs,
    /// SYNC period, ms (the rig on the other side of --can must use the same).
    #[arg(
        long,
        default_value_t = 2.0,
        value_name = "MS",
        allow_negative_numbers = true
    )]
    sync_period_ms: f64,
    /// Plant file of the built-in rig [default: sim/plants/realistic.toml, built in].
    #[arg(long, value_name = "FILE")]
    plant: Option<std::path::PathBuf>,
    /// Controller configuration file.
    #[arg(long, value_name = "FILE")]
    config: Option<std::path::PathBuf>,
    /// What a foreign transmitter on the bus leads to, in place of the
    /// configuration's `supervision.foreign_frames`: warn (count and
    /// report) or stop (also every node to its safe state).
    #[arg(long, value_enum, value_name = "POLICY")]
    foreign_frames: Option<ForeignArg>,
    /// Nominal-model file (`pamrig calibrate`) for the controller, in place
    /// of the plant file's [nominal].
    #[arg(long, value_name = "FILE")]
    nominal: Option<std::path::PathBuf>,
    /// Supply pressure of the rig, MPa gauge.
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    supply_mpa: Option<f64>,
    /// Dither one length transducer for 1 s from this time, s.
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    dither_at_s: Option<f64>,
    /// Seed of the plant's random sources.
    #[arg(long)]
    seed: Option<u64>,
    /// Record the CAN traffic to an MCAP file.
    #[arg(long, value_name = "FILE.mcap")]
    log: Option<std::path::PathBuf>,
    /// Encoding of the decoded topics in the --log file: ROS 2 CDR, or JSON (as
    /// recordings of older versions; larger, and slower to write). /can/raw is CDR in both.
    #[arg(long, value_enum, default_value = "cdr", requires = "log")]
    log_encoding: LogEncodingArg,
    /// Compression of the --log file's chunks: zstd (the default), or none
    /// (twice the file, and about 0.2× the run's CPU time less: docs/recording.md).
    #[arg(long, value_enum, default_value = "zstd", requires = "log")]
    log_compression: LogCompressionArg,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum LogEncodingArg {
    Cdr,
    Json,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum LogCompressionArg {
    Zstd,
    None,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum ForeignArg {
    Warn,
    Stop,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum ControllerArg {
    Diarc,
    Darc,
}

pub(crate) fn run(args: RunArgs, mut out: impl Write) -> anyhow::Result<()> {
    use pamrig_control::config::{ControllerConfig, ControllerKind, ForeignPolicy};
    use pamrig_experiment::runner::{RigChoice, RunSpec, metadata, run_until};
    use pamrig_record::{RecordMode, Recorder};
    use pamrig_sim::PlantFile;

    let plant = match &args.plant {
        Some(path) => PlantFile::load(path)?,
        None => PlantFile::realistic_plant()?,
    };
    let nominal = match &args.nominal {
        Some(path) => Some(pamrig_control::nominal_file::NominalFile::load(path)?),
        None => None,
    };
    let mut config = match &args.config {
        Some(path) => ControllerConfig::load(path)?,
        None => ControllerConfig::paper()?,
    };
    match args.foreign_frames {
        Some(ForeignArg::Warn) => config.supervision.foreign_frames = ForeignPolicy::Warn,
        Some(ForeignArg::Stop) => config.supervision.foreign_frames = ForeignPolicy::Stop,
        None => {}
    }
    let controller = match args.controller {
        ControllerArg::Diarc => ControllerKind::Diarc,
        ControllerArg::Darc => ControllerKind::Darc,
    };
    if !(args.sync_period_ms.is_finite() && (0.5..=100.0).contains(&args.sync_period_ms)) {
        anyhow::bail!(
            "--sync-period-ms must be in [0.5, 100], got {}",
            args.sync_period_ms
        );
    }
    args.rt.refuse_unless(args.realtime, "--realtime")?;
    let duration_s = args.trajectory.duration_s()?;
    let mut spec = RunSpec {
        controller,
        config,
        trajectory: args.trajectory.trajectory()?,
        duration_s,
        plant,
        nominal,
        sync_period_s: args.sync_period_ms * 1e-3,
        max_missed: 10,
        trace_every: 0,
        settle: args.trajectory.settle()?,
    };
    if let Some(mpa) = args.supply_mpa {
        spec.set_supply_mpa(mpa)?;
    }
    if let Some(at_s) = args.dither_at_s {
        spec.add_dither_at(at_s)?;
    }
    if let Some(seed) = args.seed {
        spec.plant.seed = seed;
    }
    // Installed before the rig is opened, so a Ctrl-C from here on stops safely.
    let signals = signals::StopSignals::install()?;
    let bar = (duration_s > 5.0).then(|| {
        let bar = indicatif::ProgressBar::new(1000);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {percent}% ({eta})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_message(match &args.can {
            None => format!("{controller} on the built-in rig"),
            Some(iface) => format!("{controller} on {iface}"),
        });
        bar
    });
    let progress = |f: f64| {
        if let Some(b) = &bar {
            b.set_position((f * 1000.0) as u64);
        }
    };
    let plant_name = args
        .plant
        .as_ref()
        .map_or_else(|| "realistic".to_owned(), |p| p.display().to_string());
    // In lockstep simulated time waits for the recorder, so nothing is
    // dropped; in real time (either link) a full queue drops.
    let mode = if args.realtime {
        RecordMode::Realtime
    } else {
        RecordMode::Lossless
    };
    let log_is_new = args.log.as_ref().is_some_and(|p| !p.exists());
    let recorder = match &args.log {
        Some(path) => Some(
            Recorder::create_with(
                path,
                &metadata(&spec, &plant_name),
                &log_options(mode, args.log_encoding, args.log_compression),
            )
            .with_context(|| format!("--log {}", path.display()))?,
        ),
        None => None,
    };
    let spin = args.rt.spin();
    let rig = match &args.can {
        None => RigChoice::Builtin {
            realtime: args.realtime,
            spin,
        },
        Some(iface) => RigChoice::Can {
            iface: iface.clone(),
            realtime: args.realtime,
            spin,
        },
    };
    let link = rig.open(&spec)?;
    // The recorder's writer thread is running already and keeps the normal
    // scheduling; the settings apply to this thread, which runs the loop.
    let rt = match args.rt.options().apply() {
        Ok(rt) => rt,
        Err(e) => {
            // Nothing ran: a log file this run created holds nothing.
            if let Some(r) = recorder {
                let _ = r.finish();
                if let (Some(path), true) = (&args.log, log_is_new) {
                    let _ = std::fs::remove_file(path);
                }
            }
            return Err(e.into());
        }
    };
    let result = run_until(
        &spec,
        link,
        recorder.as_ref().map(Recorder::handle),
        signals.flag(),
        progress,
    );
    // The recording is closed whatever the run did, so what it holds is readable.
    let recorded = recorder.map(Recorder::finish).transpose();
    let result = result?;
    if let Some(stats) = recorded.context("closing the recording")? {
        let dropped = stats.dropped.can_raw
            + stats.dropped.posture
            + stats.dropped.nodes
            + stats.dropped.estimates
            + stats.dropped.bus;
        eprintln!(
            "{} frames sent and received, {} recorded ({} messages dropped)",
            result.frames, stats.frames_written, dropped
        );
        eprintln!(
            "the recording holds {} messages and its index",
            stats.messages.total()
        );
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if args.json {
        writeln!(out, "{}", result.to_json(args.realtime, &rt))?;
    } else {
        write!(out, "{}", result.to_text())?;
    }
    out.flush()?;
    match &result.aborted {
        Some(why) if result.stopped_on_request => Err(signals::StoppedOnRequest(match &args.log {
            Some(path) => format!("{why}; {} closed and indexed", path.display()),
            None => why.clone(),
        })
        .into()),
        Some(why) => {
            let faults: Vec<String> = result.faults.iter().map(ToString::to_string).collect();
            anyhow::bail!("{why}: {}", faults.join("; "))
        }
        None => Ok(()),
    }
}

/// The recorder's options for `--log-encoding` and `--log-compression`.
/// Uncompressed chunks are closed at 1 MiB: the writer then calls the
/// file seven times less often than at the 64 KiB a zstd chunk closes at.
fn log_options(
    mode: pamrig_record::RecordMode,
    encoding: LogEncodingArg,
    compression: LogCompressionArg,
) -> pamrig_record::RecordOptions {
    let defaults = pamrig_record::RecordOptions::with_mode(mode);
    let (compression, chunk_size_bytes) = match compression {
        LogCompressionArg::Zstd => (defaults.compression, defaults.chunk_size_bytes),
        LogCompressionArg::None => (pamrig_record::ChunkCompression::None, 1024 * 1024),
    };
    pamrig_record::RecordOptions {
        encoding: match encoding {
            LogEncodingArg::Cdr => pamrig_record::Encoding::Cdr,
            LogEncodingArg::Json => pamrig_record::Encoding::Json,
        },
        compression,
        chunk_size_bytes,
        ..defaults
    }
}
