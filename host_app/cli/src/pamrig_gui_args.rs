//! `pamrig gui` options and how they open the window.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};

use anyhow::Context as _;
use pamrig_control::config::ControllerConfig;
use pamrig_control::nominal_file::NominalFile;
use pamrig_experiment::live::{LiveOptions, Source};
use pamrig_experiment::view::RtApplied;
use pamrig_gui::{AppOptions, ControlOptions, ScreenshotPlan};
use pamrig_sim::PlantFile;

/// `pamrig gui` options.
#[derive(clap::Args, Debug, Default)]
pub(crate) struct GuiArgs {
    /// Operate the nodes on this SocketCAN interface instead of the built-in rig.
    #[arg(long, value_name = "IFACE")]
    can: Option<String>,
    /// Plant file: the built-in rig, and the nominal model the controller uses
    /// [default: sim/plants/realistic.toml, built in].
    #[arg(long, value_name = "FILE")]
    plant: Option<PathBuf>,
    /// Nominal-model file (`pamrig calibrate`) for the controller, in place
    /// of the plant file's [nominal].
    #[arg(long, value_name = "FILE")]
    nominal: Option<PathBuf>,
    /// Controller configuration file (else the last gains applied, else the paper's).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Start a run as soon as the nodes are up.
    #[arg(long)]
    start: bool,
    /// Save a PNG screenshot of the window to FILE, then close it.
    #[arg(long, value_name = "FILE")]
    screenshot: Option<PathBuf>,
    /// When to take the screenshot, s after the window opens.
    #[arg(long, value_name = "N", default_value_t = 5.0, requires = "screenshot")]
    screenshot_after_s: f64,
    /// Write the status line, the file being recorded and where the Start,
    /// E-STOP, Acknowledge and Record buttons are (pixels in the window) to
    /// FILE as one JSON object whenever they change, renamed into place, for
    /// a script that drives the window.
    #[arg(long, value_name = "FILE")]
    status_file: Option<PathBuf>,
    /// Real-time scheduling of the control thread (the window keeps the normal one).
    #[command(flatten)]
    rt: crate::rt_args::RtArgs,
}

pub(crate) fn run(args: GuiArgs) -> anyhow::Result<()> {
    let plant = match &args.plant {
        Some(path) => PlantFile::load(path)?,
        None => PlantFile::realistic_plant()?,
    };
    let nominal = match &args.nominal {
        Some(path) => Some(NominalFile::load(path)?),
        None => None,
    };
    let config = match &args.config {
        Some(path) => ControllerConfig::load(path)?,
        None => ControllerConfig::paper()?,
    };
    if !(args.screenshot_after_s.is_finite() && args.screenshot_after_s >= 0.0) {
        anyhow::bail!(
            "--screenshot-after-s must be zero or positive, got {}",
            args.screenshot_after_s
        );
    }
    // Ctrl-C or SIGTERM closes the window as its close button does.
    let signals = crate::signals::StopSignals::install()?;
    let screenshot = args.screenshot.map(|path| ScreenshotPlan {
        after_s: args.screenshot_after_s,
        path,
        outcome: Arc::new(Mutex::new(None)),
    });
    let outcome = screenshot.as_ref().map(|s| s.outcome.clone());
    let options = AppOptions {
        geometry: nominal
            .as_ref()
            .map_or(&plant.nominal, |n| &n.model)
            .geometry
            .clone(),
        start_at_once: args.start,
        screenshot,
        config_from_file: args.config.is_some(),
        show_frame_time: true,
        close_on: Some(signals.shared()),
        status_file: args.status_file,
    };
    let live = LiveOptions {
        source: match args.can {
            Some(iface) => Source::Can(iface),
            None => Source::Builtin,
        },
        plant,
        nominal,
        nominal_name: args.nominal.as_ref().map(|p| p.display().to_string()),
        config,
    };
    let control = ControlOptions {
        rt: args.rt.options(),
        spin: args.rt.spin(),
    };
    let report = pamrig_gui::run(&live, options, control)?;
    // What the control loop kept and the window cost, for whoever reads the terminal.
    eprintln!("control thread: {}", rt_in_words(&report.rt));
    if let Some(t) = &report.sync_timing {
        eprintln!("control loop: {}", t.summary());
    }
    eprintln!("window: {}", report.frames.summary());
    if signals.raised() {
        return Err(crate::signals::StoppedOnRequest(
            "window closed on request: every node sent NMT Stop, the recording (if any) closed"
                .to_owned(),
        )
        .into());
    }
    if let Some(outcome) = outcome {
        match outcome
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take()
        {
            Some(result) => result.map_err(anyhow::Error::msg).context("screenshot")?,
            None => anyhow::bail!("the window closed before the screenshot was taken"),
        }
    }
    Ok(())
}

/// The control thread's scheduling, in words.
fn rt_in_words(rt: &RtApplied) -> String {
    let mut words = vec![match rt.priority {
        Some(p) => format!("SCHED_FIFO {p}"),
        None => "normal scheduling".to_owned(),
    }];
    if rt.memory_locked {
        words.push("memory locked".to_owned());
    }
    if let Some(cpu) = rt.cpu {
        words.push(format!("pinned to CPU {cpu}"));
    }
    words.join(", ")
}
