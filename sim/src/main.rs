//! `pamrig-sim`: the simulated rig's command line.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use pamrig_sim::PlantFile;
use pamrig_sim::params::IDEAL_PLANT_TOML;
use pamrig_sim::rig::Rig;
use pamrig_sim::transport::{SocketCanTransport, Transport};

/// The simulated pamrig rig: plant physics and three driver nodes behind a CAN interface.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Cli {
    /// Print the default plant file (truth, nominal model, faults) and exit.
    #[arg(long)]
    dump_plant: bool,
    /// Plant file to load instead of the default (checked, with every
    /// refused key named).
    #[arg(long, value_name = "FILE")]
    plant: Option<PathBuf>,
    /// CAN interface to serve the three driver nodes on (e.g. vcan0), one socket per node.
    #[arg(long, value_name = "IFACE")]
    can: Option<String>,
    /// Follow the wall clock instead of advancing one SYNC period per SYNC received.
    #[arg(long, requires = "can")]
    realtime: bool,
    /// The host's SYNC period, ms (lockstep advances this much per SYNC).
    #[arg(long, default_value_t = 2.0, value_name = "MS")]
    sync_period_ms: f64,
    /// Stop after this much simulated time, s.
    #[arg(long, value_name = "S")]
    duration_s: Option<f64>,
    /// Directory of the nodes' files: their settings (`node1.nvm` …), where
    /// their SDO saves go, and their flash with both firmware slots and the
    /// bootloader's state (`node1.flash` …), which a firmware update
    /// changes. A missing file is a node fresh from the factory.
    #[arg(long, value_name = "DIR", requires = "can")]
    storage: Option<PathBuf>,
    /// Power the nodes up without node ids (jumpers open): each waits in
    /// LSS for `pamrig node lss assign` (or takes the id LSS stored in
    /// --storage).
    #[arg(long, requires = "can")]
    unconfigured: bool,
    /// The public key (`KEY.pub` of `pamrig node keygen`) the nodes'
    /// bootloaders check firmware images against; default: the simulated
    /// rig's development key, whose secret is public.
    #[arg(long, value_name = "FILE")]
    trusted_key: Option<PathBuf>,
}

/// Reads a public key file: 32 bytes in hex.
fn read_public_key(path: &std::path::Path) -> anyhow::Result<[u8; 32]> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?;
    let bytes = hex::decode(text.trim()).map_err(|e| {
        anyhow::anyhow!(
            "{}: not a public key (32 bytes in hex, as `pamrig node keygen` writes KEY.pub): {e}",
            path.display()
        )
    })?;
    bytes.try_into().map_err(|b: Vec<u8>| {
        anyhow::anyhow!(
            "{}: a public key has 32 bytes, this file holds {}",
            path.display(),
            b.len()
        )
    })
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pamrig-sim: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    if cli.dump_plant {
        out.write_all(IDEAL_PLANT_TOML.as_bytes())?;
        return Ok(());
    }
    let (file, name) = match &cli.plant {
        Some(path) => (PlantFile::load(path)?, path.display().to_string()),
        None => (PlantFile::ideal_plant()?, "the ideal plant".to_string()),
    };
    let t = &file.truth;
    writeln!(
        out,
        "{name}: ok (seed {}, {} scheduled faults, {:?} step {} µs, {:?} valves, supply {} kPa)",
        file.seed,
        file.faults.len(),
        t.integration.method,
        t.integration.step_s * 1e6,
        t.integration.valve_mode,
        t.air.supply_pa_gauge * 1e-3
    )?;
    let Some(iface) = cli.can else {
        return Ok(());
    };
    if !(cli.sync_period_ms.is_finite() && cli.sync_period_ms > 0.0) {
        anyhow::bail!(
            "--sync-period-ms must be positive, got {}",
            cli.sync_period_ms
        );
    }
    let mut ports: Vec<Box<dyn Transport>> = Vec::new();
    for _ in 0..3 {
        ports.push(Box::new(SocketCanTransport::open(&iface, false)?));
    }
    let trusted_key = match &cli.trusted_key {
        Some(path) => read_public_key(path)?,
        None => pamrig_sim::program_store::dev_public_key(),
    };
    let mut rig = Rig::new(&file, ports, cli.sync_period_ms * 1e-3);
    rig.set_trusted_key(trusted_key);
    if let Some(dir) = &cli.storage {
        std::fs::create_dir_all(dir)?;
        rig = rig.with_storage(dir, trusted_key)?;
    }
    for i in 0..3 {
        if let Some(Ok(b)) = rig.firmware(i).map(|f| f.running()) {
            writeln!(
                out,
                "node {}: firmware {} ({:?} boot)",
                i + 1,
                b.header.version_str(),
                b.boot
            )?;
        }
    }
    if cli.unconfigured {
        rig.unconfigure_nodes();
        for (i, serial) in pamrig_sim::rig::node_serials(file.seed).iter().enumerate() {
            let state = match rig.nodes().get(i).and_then(|n| n.node_id()) {
                Some(id) => format!("node {id} (stored by LSS)"),
                None => "waiting in LSS".to_owned(),
            };
            writeln!(
                out,
                "node at muscle {}: serial {serial:08X}, {state}",
                i + 1
            )?;
        }
    }
    let mode = if cli.realtime {
        "real time"
    } else {
        "lockstep"
    };
    writeln!(out, "serving nodes 1-3 on {iface} ({mode})")?;
    out.flush()?;
    let end_s = cli.duration_s.unwrap_or(f64::INFINITY);
    let started = Instant::now();
    // Receive stamps are seconds since the UNIX epoch; plant time 0 is now.
    let epoch_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    let mut reported = [false; 3];
    let mut next_status_s = 1.0;
    while rig.plant().time_s() < end_s {
        if cli.realtime {
            rig.service_realtime_stamped(epoch_s)?;
            let wall_s = started.elapsed().as_secs_f64();
            while rig.plant().time_s() + 1e-3 <= wall_s {
                rig.advance(1e-3)?;
                rig.service_realtime_stamped(epoch_s)?;
            }
            std::thread::sleep(Duration::from_micros(200));
        } else {
            rig.wait_lockstep(Duration::from_millis(100))?;
        }
        for e in rig.take_storage_errors() {
            writeln!(out, "flash file not written: {e}")?;
        }
        for (i, node) in rig.nodes().iter().enumerate() {
            let tripped = node.tripped();
            if tripped.is_some() != reported[i] {
                reported[i] = tripped.is_some();
                match tripped {
                    Some(cause) => writeln!(
                        out,
                        "node {}: watchdog tripped ({cause:?}), valves in the safe state ({:?})",
                        i + 1,
                        node.config().safe_state
                    )?,
                    None => writeln!(out, "node {}: watchdog cleared", i + 1)?,
                }
                out.flush()?;
            }
        }
        if rig.plant().time_s() >= next_status_s {
            writeln!(out, "{}", rig.describe())?;
            out.flush()?;
            next_status_s += 1.0;
        }
    }
    Ok(())
}
