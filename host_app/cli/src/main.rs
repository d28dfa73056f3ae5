//! `pamrig`: the host program of the pamrig rig.

use std::io::{self, BufWriter, ErrorKind};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// pamrig: host of a parallel manipulator driven by three pneumatic muscles.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Open the desktop GUI (also what plain `pamrig` does).
    Gui(pamrig_gui_args::GuiArgs),
    /// Run a closed-loop experiment (the built-in simulated rig unless --can)
    /// and print the paper's Table I indexes.
    Run(run_args::RunArgs),
    /// Calibrate the nominal model: drive the rig through held postures and
    /// ramps, fit each muscle's force, the friction and the gravity torque
    /// from the measured lengths and pressures, write a nominal-model file.
    Calibrate(pamrig_calibrate_args::CalibrateArgs),
    /// Run a robustness campaign: N plants drawn from a spread file around
    /// a base plant, each controller on each, in parallel; or merge shards.
    Campaign(pamrig_campaign_args::CampaignArgs),
    /// Decode candump output (log form `candump -L` or the default form) read
    /// from stdin, one message per line. Bad lines are reported and skipped.
    Decode(bus_tools::DecodeArgs),
    /// Recompute the Table I indexes of a recording (`run --log`) and draw
    /// its figures (PNG and SVG).
    Report(report_args::ReportArgs),
    /// Print a recording's CAN frames in candump log form, or re-send them
    /// to an interface with their recorded timing.
    Replay(crate::replay::ReplayArgs),
    /// Read and write a node's object dictionary over SDO: `info`, `get
    /// ENTRY`, `set ENTRY VALUE`, `save`, `restore` (ENTRY a name such as
    /// `pressure_loop.k3` or `INDEX[:SUB]` in hex).
    Node(node_cmd::NodeArgs),
    /// Worst-case bits of every frame of a control cycle and the bus load.
    Busload(bus_tools::BusloadArgs),
}

mod bus_tools;
mod firmware_cmd;
mod lss_cmd;
mod node_cmd;
mod pamrig_calibrate_args;
mod pamrig_campaign_args;
mod pamrig_gui_args;
mod replay;
mod report_args;
mod rt_args;
mod run_args;
mod signals;
mod trajectory_args;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) if signals::is_stopped_on_request(&e) => {
            eprintln!("pamrig: {}", message(&e));
            ExitCode::from(signals::EXIT_STOPPED)
        }
        Err(e) => {
            eprintln!("pamrig: {}", message(&e));
            ExitCode::FAILURE
        }
    }
}

/// An error and its causes, each said once: many of the libraries' errors
/// already end with their cause's words, which `{:#}` would repeat.
fn message(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let said = cause.to_string();
        if text.contains(&said) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&said);
    }
    text
}

/// A reader that went away (`pamrig decode | head`) is not an error.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<io::Error>()
            .is_some_and(|io| io.kind() == ErrorKind::BrokenPipe)
    })
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let stdout = io::stdout().lock();
    match cli.command {
        None => pamrig_gui_args::run(pamrig_gui_args::GuiArgs::default()),
        Some(Command::Gui(args)) => pamrig_gui_args::run(args),
        Some(Command::Run(args)) => run_args::run(args, stdout),
        Some(Command::Calibrate(args)) => pamrig_calibrate_args::run(args, stdout),
        Some(Command::Node(args)) => node_cmd::run(&args, BufWriter::new(stdout)),
        Some(Command::Campaign(args)) => pamrig_campaign_args::run(args, stdout),
        Some(Command::Report(args)) => {
            Ok(pamrig_report::run(&args.into(), BufWriter::new(stdout))?)
        }
        Some(Command::Replay(args)) => replay::main(&args, stdout),
        Some(Command::Decode(args)) => bus_tools::decode(&args, stdout),
        Some(Command::Busload(args)) => bus_tools::busload(&args, stdout),
    }
}
