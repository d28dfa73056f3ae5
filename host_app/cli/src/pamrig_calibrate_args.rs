//! `pamrig calibrate` options and how they run the calibration.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context as _;
use pamrig_control::config::ControllerConfig;
use pamrig_experiment::calibrate::{CalibrateError, CalibrationSpec, calibrate_on};
use pamrig_session::{BuiltinRig, CanLink, Link, Pacing};
use pamrig_sim::PlantFile;
use pamrig_timing::pacing::Pacer;

/// `pamrig calibrate` options.
#[derive(clap::Args, Debug)]
pub(crate) struct CalibrateArgs {
    /// Plant file: the built-in rig (unless --can), and the nominal model
    /// the calibration starts from (on --can too) [default:
    /// sim/plants/realistic.toml, built in].
    #[arg(long, value_name = "FILE")]
    plant: Option<PathBuf>,
    /// Calibrate the nodes on this SocketCAN interface instead of the built-in rig.
    #[arg(long, value_name = "IFACE")]
    can: Option<String>,
    /// SYNC on the wall clock instead of in lockstep: with --can for a real
    /// rig (else a simulated rig on the interface keeps step); on the
    /// built-in rig the simulated rig then runs one period per SYNC of the
    /// wall clock.
    #[arg(long)]
    realtime: bool,
    /// Real-time scheduling of the control thread (each needs --realtime).
    #[command(flatten)]
    rt: crate::rt_args::RtArgs,
    /// Where to write the nominal-model file.
    #[arg(long, value_name = "FILE.toml")]
    out: PathBuf,
    /// Seed of the built-in rig's random sources.
    #[arg(long)]
    seed: Option<u64>,
    /// Controller configuration file (else the paper's); p̄0 is the plan's.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
}

pub(crate) fn run(args: CalibrateArgs, mut out: impl Write) -> anyhow::Result<()> {
    let mut plant = match &args.plant {
        Some(path) => PlantFile::load(path)?,
        None => PlantFile::realistic_plant()?,
    };
    if let Some(seed) = args.seed {
        plant.seed = seed;
    }
    let config = match &args.config {
        Some(path) => ControllerConfig::load(path)?,
        None => ControllerConfig::paper()?,
    };
    args.rt.refuse_unless(args.realtime, "--realtime")?;
    let spec = CalibrationSpec::new(plant.nominal.clone(), config);
    let plant_name = args
        .plant
        .as_ref()
        .map_or_else(|| "realistic".to_owned(), |p| p.display().to_string());
    let (link, rig): (Box<dyn Link>, String) = match &args.can {
        None => {
            let rig = BuiltinRig::new(&plant, spec.sync_period_s);
            let rig = if args.realtime {
                rig.paced(Pacer::new(
                    std::time::Duration::from_secs_f64(spec.sync_period_s),
                    args.rt.spin(),
                ))
            } else {
                rig
            };
            (
                Box::new(rig),
                format!(
                    "built-in simulated rig, plant {plant_name}, seed {}",
                    plant.seed
                ),
            )
        }
        Some(iface) => {
            let pacing = if args.realtime {
                Pacing::Realtime
            } else {
                Pacing::Lockstep {
                    timeout: std::time::Duration::from_secs(1),
                }
            };
            let link = CanLink::open(iface, spec.sync_period_s, pacing)
                .with_context(|| format!("--can {iface}"))?
                .with_spin(args.rt.spin());
            (Box::new(link), format!("nodes on {iface}"))
        }
    };
    // Refuse an output that cannot be written before the rig moves.
    let dir = match args.out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        anyhow::bail!(
            "--out {}: no directory {}",
            args.out.display(),
            dir.display()
        );
    }
    // The calibration runs on this thread: it is the control thread.
    args.rt.options().apply()?;
    let signals = crate::signals::StopSignals::install()?;
    let bar = indicatif::ProgressBar::new(1000);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:<24} [{bar:40}] {percent:>3}% plan {prefix} ({eta} left)",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let wall = std::time::Instant::now();
    let result = calibrate_on(&spec, link, signals.flag(), |p| {
        bar.set_position((p.fraction * 1000.0) as u64);
        bar.set_prefix(format!("{:.0}/{:.0} s", p.plan_s, p.plan_total_s));
        bar.set_message(p.phase);
    });
    bar.finish_and_clear();
    if let Err(e @ CalibrateError::Interrupted(_)) = &result {
        writeln!(
            out,
            "calibration INCOMPLETE on the {rig}: {e}; {} not written",
            args.out.display()
        )?;
        out.flush()?;
        return Err(crate::signals::StoppedOnRequest(format!("calibration {e}")).into());
    }
    let calibration = result.context("calibration")?;
    let wall_s = wall.elapsed().as_secs_f64();
    let file = calibration.nominal_file(&plant.nominal, &rig);
    // A fit `run --nominal` would refuse is not written: the controller
    // would never see it.
    file.check(&args.out.display().to_string())
        .context("the calibration's fit is not a usable nominal model; nothing written")?;
    let text = file.to_toml()?;
    std::fs::write(&args.out, text).with_context(|| format!("writing {}", args.out.display()))?;
    writeln!(
        out,
        "calibrated on the {rig}: {:.0} s of plan in {wall_s:.1} s, {} missed samples",
        calibration.duration_s, calibration.missed_samples
    )?;
    write!(out, "{}", calibration.fit.summary())?;
    writeln!(out, "wrote {}", args.out.display())?;
    out.flush()?;
    Ok(())
}
