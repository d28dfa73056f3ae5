//! `pamrig node lss scan|assign`: the nodes that wait for a node id, found
//! by LSS fastscan (CiA 305), and an id (and a bit rate) given to one of
//! them by its serial.
//!
//! On the built-in rig (no `--can`) the three simulated nodes power up
//! without ids, as boards with their jumpers open, so the commands have
//! something to find; nothing outlives the command there. With `--can
//! IFACE` they talk to the bus (`pamrig-sim --can IFACE --unconfigured`
//! is a simulated rig whose nodes wait for ids).

use std::io::Write;
use std::time::Duration;

use anyhow::Context as _;
use pamrig_protocol::lss::{AddressPart, LssAddress};
use pamrig_session::lss_client::{self, RESPONSE_TIMEOUT};
use pamrig_session::{BuiltinRig, CanLink, Pacing, Session, Supervision};
use pamrig_sim::PlantFile;

/// What to do on LSS.
#[derive(clap::Subcommand, Debug, Clone)]
pub(crate) enum LssAction {
    /// Every node that waits for a node id, by fastscan over vendor id,
    /// product code, revision and serial.
    Scan {
        /// How long to wait for a node's answer, ms (on `--can`).
        #[arg(long, default_value_t = RESPONSE_TIMEOUT.as_millis() as u64, value_name = "MS")]
        response_ms: u64,
    },
    /// Give the node with this serial a node id, and store it.
    Assign {
        /// The node's serial, as `scan` shows it (0x… hex, or decimal).
        #[arg(long, value_name = "S", value_parser = parse_serial)]
        serial: u32,
        /// The node id to give it, 1..=16.
        #[arg(long, value_name = "N")]
        id: u8,
        /// A bit rate to store as well, kbit/s (1000, 500, 250 or 125);
        /// the node takes it at its next power-up.
        #[arg(long, value_name = "K")]
        bitrate: Option<u32>,
        /// How long to listen for the ids already on the bus first, s.
        #[arg(long, default_value_t = 0.5, value_name = "S")]
        listen_s: f64,
        /// How long to wait for the node's answer, ms (on `--can`).
        #[arg(long, default_value_t = RESPONSE_TIMEOUT.as_millis() as u64, value_name = "MS")]
        response_ms: u64,
    },
}

/// A serial as typed: `0x` and hex digits, or decimal.
fn parse_serial(text: &str) -> Result<u32, String> {
    let t = text.trim();
    let parsed = match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(hex) => u32::from_str_radix(hex, 16),
        None => t.parse(),
    };
    parsed.map_err(|_| format!("{text:?} is not a serial: 0x and up to 8 hex digits, or decimal"))
}

/// What a change to the built-in rig is worth.
const BUILT_IN_LSS: &str = "(built-in rig: its nodes power up without ids for each \
     `pamrig node lss`, so this ends with the command; `pamrig-sim --can IFACE --unconfigured \
     --storage DIR` is a simulated rig whose nodes keep what LSS stored)";

fn open(can: Option<&str>) -> anyhow::Result<Session> {
    Ok(match can {
        None => {
            let plant = PlantFile::ideal_plant().context("loading the default plant")?;
            let rig = BuiltinRig::new(&plant, 0.002);
            rig.handle()
                .with_mut(pamrig_sim::rig::Rig::unconfigure_nodes);
            Session::new(Box::new(rig), Supervision::default())
        }
        Some(iface) => {
            let link = CanLink::open(iface, 0.002, Pacing::Realtime)
                .with_context(|| format!("opening {iface}"))?;
            Session::new(Box::new(link), Supervision::default())
        }
    })
}

/// Heartbeats and boot-ups for `listen_s`: by SYNC cycles on the built-in
/// rig (its clock is this command's own), by listening alone on a bus.
fn hear(session: &mut Session, can: bool, listen_s: f64) -> anyhow::Result<()> {
    if can {
        session.listen(Duration::from_secs_f64(listen_s))?;
    } else {
        let until = session.time_s() + listen_s;
        while session.time_s() < until {
            session.cycle()?;
        }
    }
    Ok(())
}

fn address_json(a: &LssAddress) -> serde_json::Value {
    serde_json::json!({
        "vendor_id": a.part(AddressPart::VendorId),
        "product_code": a.part(AddressPart::ProductCode),
        "revision": a.part(AddressPart::Revision),
        "serial": a.part(AddressPart::Serial),
        "serial_hex": format!("0x{:08X}", a.part(AddressPart::Serial)),
    })
}

/// A response wait as typed: 1 ms to 10 s.
fn wait(ms: u64) -> anyhow::Result<Duration> {
    if !(1..=10_000).contains(&ms) {
        anyhow::bail!("--response-ms must be 1 to 10000 ms, got {ms}");
    }
    Ok(Duration::from_millis(ms))
}

/// Runs `pamrig node lss`.
pub(crate) fn run(
    action: &LssAction,
    can: Option<&str>,
    json: bool,
    mut out: impl Write,
) -> anyhow::Result<()> {
    let mut session = open(can)?;
    let where_ = can.map(|i| format!(" on {i}")).unwrap_or_default();
    match action {
        LssAction::Scan { response_ms } => {
            let found = lss_client::scan(&mut session, wait(*response_ms)?)?;
            if json {
                for a in &found {
                    writeln!(out, "{}", address_json(a))?;
                }
                return Ok(());
            }
            if found.is_empty() {
                writeln!(out, "no node waits for a node id{where_}")?;
                return Ok(());
            }
            writeln!(
                out,
                "{:<12} {:<10} {:<10} {:<10}",
                "serial", "vendor", "product", "revision"
            )?;
            for a in &found {
                writeln!(
                    out,
                    "0x{:08X}   0x{:08X} 0x{:08X} 0x{:08X}",
                    a.part(AddressPart::Serial),
                    a.part(AddressPart::VendorId),
                    a.part(AddressPart::ProductCode),
                    a.part(AddressPart::Revision)
                )?;
            }
            writeln!(out, "{} node(s) wait for a node id{where_}", found.len())?;
        }
        LssAction::Assign {
            serial,
            id,
            bitrate,
            listen_s,
            response_ms,
        } => {
            let response = wait(*response_ms)?;
            if !(listen_s.is_finite() && (0.0..=60.0).contains(listen_s)) {
                anyhow::bail!("--listen-s must be 0 to 60 s, got {listen_s}");
            }
            hear(&mut session, can.is_some(), *listen_s)?;
            let boot_ups_before = session.heard().get(id).map_or(0, |h| h.boot_ups);
            let done = lss_client::assign(&mut session, *serial, *id, *bitrate, response)?;
            // A node that had no id boots with the new one at once.
            hear(&mut session, can.is_some(), 0.3)?;
            let booted = session
                .heard()
                .get(id)
                .is_some_and(|h| h.boot_ups > boot_ups_before);
            if json {
                let mut v = address_json(&done.address);
                v["id"] = serde_json::json!(id);
                v["previous_id"] = serde_json::json!(done.previous_id.map(|n| n.get()));
                v["bit_rate_bps"] = serde_json::json!(done.bit_rate_bps);
                v["booted"] = serde_json::json!(booted);
                writeln!(out, "{v}")?;
                return Ok(());
            }
            let rate = done
                .bit_rate_bps
                .map(|b| format!(" and {} kbit/s (from its next power-up)", b / 1000))
                .unwrap_or_default();
            writeln!(out, "serial 0x{serial:08X}: node id {id}{rate} stored")?;
            match (booted, done.previous_id) {
                (true, _) => writeln!(out, "node {id} booted (boot-up heard)")?,
                (false, Some(old)) => writeln!(
                    out,
                    "it runs as node {old} until it powers up without an id of its own"
                )?,
                (false, None) => writeln!(out, "no boot-up of node {id} heard yet")?,
            }
            if can.is_none() {
                writeln!(out, "{BUILT_IN_LSS}")?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse_serial;

    #[test]
    fn serials_are_hex_with_0x_or_decimal() {
        assert_eq!(parse_serial("0x1A2B3C4D"), Ok(0x1A2B_3C4D));
        assert_eq!(parse_serial("42"), Ok(42));
        assert!(parse_serial("0xZZ").is_err());
        assert!(parse_serial("0x123456789").is_err());
        assert!(parse_serial("").is_err());
    }
}
