//! `pamrig decode` and `pamrig busload`: the CAN tools that need no rig.

use std::io::{self, BufWriter, StdoutLock, Write};

use anyhow::Context as _;
use pamrig_session::busload_report::{self, BusSetup};
use pamrig_session::decode::{self, Format};

/// `pamrig decode` options.
#[derive(clap::Args, Debug)]
pub(crate) struct DecodeArgs {
    /// Print JSON lines: {"t","iface","id","msg","node","fields"}, or
    /// {"error","line"} for a line that does not decode.
    #[arg(long)]
    json: bool,
}

/// `pamrig busload` options.
#[derive(clap::Args, Debug)]
pub(crate) struct BusloadArgs {
    /// SYNC rate, Hz.
    #[arg(long, default_value_t = 500.0, allow_negative_numbers = true)]
    rate_hz: f64,
    /// Nominal bit rate, bit/s.
    #[arg(long, default_value_t = 1_000_000.0, allow_negative_numbers = true)]
    bitrate: f64,
    /// Compute for CAN FD with bit-rate switching.
    #[arg(long, requires = "data_bitrate")]
    fd: bool,
    /// CAN FD data-phase bit rate, bit/s.
    #[arg(long, requires = "fd", allow_negative_numbers = true)]
    data_bitrate: Option<f64>,
    /// Number of driver nodes.
    #[arg(long, default_value_t = 3)]
    nodes: u8,
    /// Heartbeat period of each node, ms (0 leaves heartbeats out).
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    heartbeat_ms: f64,
    /// Add one expedited SDO exchange (request and response) to every cycle.
    #[arg(long)]
    sdo_per_cycle: bool,
    /// Add what a block download of BYTES into 0x1F50 (a firmware image,
    /// `pamrig node flash`) at full speed costs the bus.
    #[arg(long, value_name = "BYTES")]
    block_download: Option<usize>,
    /// Print JSON instead of the table.
    #[arg(long)]
    json: bool,
}

/// Decodes candump lines from stdin; bad lines are reported and skipped.
pub(crate) fn decode(args: &DecodeArgs, stdout: StdoutLock<'_>) -> anyhow::Result<()> {
    let format = if args.json {
        Format::Json
    } else {
        Format::Text
    };
    let summary = decode::run(io::stdin().lock(), BufWriter::new(stdout), format)
        .context("decoding stdin")?;
    if summary.errors > 0 {
        eprintln!(
            "pamrig decode: {} lines decoded, {} not",
            summary.decoded, summary.errors
        );
    }
    Ok(())
}

/// Prints the bus load of one control cycle.
pub(crate) fn busload(args: &BusloadArgs, mut out: StdoutLock<'_>) -> anyhow::Result<()> {
    let setup = BusSetup {
        rate_hz: args.rate_hz,
        bitrate_bps: args.bitrate,
        fd_data_bitrate_bps: if args.fd { args.data_bitrate } else { None },
        nodes: args.nodes,
        heartbeat_period_s: (args.heartbeat_ms != 0.0).then_some(args.heartbeat_ms * 1e-3),
        sdo_per_cycle: args.sdo_per_cycle,
    };
    let load = busload_report::compute(setup)?;
    if args.fd && args.block_download.is_some() {
        anyhow::bail!(
            "--block-download is for classic CAN: the SDO block transfer sends 8-byte classic frames"
        );
    }
    let block = args
        .block_download
        .map(|bytes| busload_report::block_download(&load, bytes));
    let text = if args.json {
        let mut v = busload_report::to_json(&load);
        if let Some(b) = &block {
            v["block_download"] = busload_report::block_download_json(b);
        }
        format!("{v}\n")
    } else {
        let mut text = busload_report::to_text(&load);
        if let Some(b) = &block {
            text.push_str(&busload_report::block_download_text(b));
        }
        text
    };
    out.write_all(text.as_bytes())?;
    out.flush()?;
    Ok(())
}
