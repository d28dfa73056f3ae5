//! `pamrig node info|get|set|save|restore`: a node's object dictionary over
//! SDO, by name (`pressure_loop.k3`) or index (`2000:1`), with units;
//! `pamrig node list`: who is on the bus, from the heartbeats heard and each
//! node's identity objects.
//!
//! On the built-in rig (no `--can`) the commands run in process against a
//! freshly booted simulated rig, so they show the defaults and check what a
//! write would do, and say that nothing outlives the command; with `--can
//! IFACE` they talk to the nodes on the bus (`pamrig-sim --storage DIR --can
//! IFACE` is a simulated rig whose settings outlive it).

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context as _, bail};
use pamrig_protocol::{NodeId, od::DICTIONARY};
use pamrig_session::od_values::{Persist, Reading, check_value, find_entry};
use pamrig_session::sdo_client::{download, upload};
use pamrig_session::{BuiltinRig, CanLink, Pacing, Session, Supervision};
use pamrig_sim::PlantFile;

/// What to do with the node.
#[derive(clap::Subcommand, Debug, Clone)]
pub(crate) enum NodeAction {
    /// Every entry of the object dictionary with its value.
    Info,
    /// Read one entry.
    Get {
        /// A name (`pressure_loop.k3`) or `INDEX[:SUB]` in hex (`2000:1`).
        entry: String,
    },
    /// Write one entry (in its unit: `pamrig node set --node 2 pressure_loop.k3 6`).
    Set {
        /// A name or `INDEX[:SUB]`.
        entry: String,
        /// The value, a number in the entry's unit.
        value: String,
    },
    /// Store the present configuration: the one a node reset restores.
    Save,
    /// Restore the default configuration at the next node reset.
    Restore,
    /// Every node heard on the bus: id, device name, firmware, serial, NMT
    /// state, heartbeat age and error register. Only listens, then reads
    /// each node's identity by SDO: no SYNC or NMT is sent on `--can`.
    List {
        /// How long to listen for heartbeats and boot-ups, s (at least two
        /// heartbeat periods of the slowest node).
        #[arg(long, default_value_t = 1.0, value_name = "S")]
        listen_s: f64,
    },
    /// Make an ed25519 signing key: KEY (secret, hex) and KEY.pub (public).
    Keygen {
        /// The secret key's file; the public key goes to FILE.pub.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
    /// Sign a firmware payload (the board's binary, or a simulated node's
    /// firmware file) into a pamrig image.
    Sign {
        /// The secret key (`pamrig node keygen`).
        #[arg(long, value_name = "FILE")]
        key: PathBuf,
        /// The board the image is for.
        #[arg(long, value_enum)]
        board: crate::firmware_cmd::BoardArg,
        /// Its firmware version, as 100A and 1F56 will show it.
        #[arg(long, value_name = "TEXT")]
        firmware_version: String,
        /// Its build identity, up to 16 bytes in hex (a commit hash's first bytes).
        #[arg(long, value_name = "HEX")]
        build_id: Option<String>,
        /// The payload.
        payload: PathBuf,
        /// The signed image's file.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
    /// Update a node's firmware over the bus: checks the image (a pamrig
    /// image, signed for the key given, for the node's board), refuses a
    /// node that is operational, downloads by block transfer, resets the
    /// node into the new image and checks the version it then reports.
    Flash {
        /// The signed image (`pamrig node sign`).
        file: PathBuf,
        /// The public key the image must verify against (KEY.pub): checked
        /// before a byte is sent; the node checks against its own.
        #[arg(long, value_name = "FILE")]
        public_key: PathBuf,
        /// Leave the new image on trial: it is rolled back at the node's
        /// next reset unless the host starts the node first (by default the
        /// node is started once and put back in pre-operational, which
        /// keeps the image).
        #[arg(long)]
        no_confirm: bool,
    },
    /// Node ids by LSS (CiA 305): find the nodes waiting for one, give one.
    Lss {
        /// The LSS service.
        #[command(subcommand)]
        action: crate::lss_cmd::LssAction,
    },
    /// What a firmware image holds; with --public-key, whether its
    /// signature verifies (exit status 1 if not).
    Image {
        /// The image.
        file: PathBuf,
        /// The public key to check it against (KEY.pub).
        #[arg(long, value_name = "FILE")]
        public_key: Option<PathBuf>,
    },
}

/// `pamrig node`'s arguments.
#[derive(clap::Args, Debug, Clone)]
pub(crate) struct NodeArgs {
    /// What to do.
    #[command(subcommand)]
    action: NodeAction,
    /// The node, 1..=16 (1..=3 on the built-in rig).
    #[arg(long, global = true, default_value_t = 1)]
    node: u8,
    /// The CAN interface of the nodes (default: the built-in simulated rig).
    #[arg(long, global = true, value_name = "IFACE")]
    can: Option<String>,
    /// Print JSON lines instead of text.
    #[arg(long, global = true)]
    json: bool,
    /// Built-in rig only: keep its nodes' settings and flash in DIR (as
    /// `pamrig-sim --storage DIR`), so a change or a firmware update
    /// outlives the command.
    #[arg(long, global = true, value_name = "DIR", conflicts_with = "can")]
    storage: Option<PathBuf>,
    /// Built-in rig only: the public key its nodes' bootloaders trust
    /// (default: the simulated rig's development key).
    #[arg(long, global = true, value_name = "FILE", conflicts_with = "can")]
    trusted_key: Option<PathBuf>,
}

/// What a change to the built-in rig's nodes is worth.
const BUILT_IN_ONLY: &str = "(built-in rig: each `pamrig node` boots a fresh one, so this change \
     ends with this command; with `--storage DIR` its nodes' settings and firmware are kept in DIR, \
     as `pamrig-sim --storage DIR --can IFACE` keeps them)";

fn open_session(args: &NodeArgs) -> anyhow::Result<Session> {
    Ok(match &args.can {
        None => {
            let plant = PlantFile::ideal_plant().context("loading the default plant")?;
            let mut rig = BuiltinRig::new(&plant, 0.002);
            if let Some(dir) = &args.storage {
                let key = match &args.trusted_key {
                    Some(path) => crate::firmware_cmd::read_public(path)?,
                    None => pamrig_sim::program_store::dev_public_key(),
                };
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
                rig = rig.with_storage(dir, key)?;
            } else if args.trusted_key.is_some() {
                bail!(
                    "--trusted-key needs --storage DIR: without it the built-in rig ends with the command"
                );
            }
            let mut s = Session::new(Box::new(rig), Supervision::default());
            s.boot(1.0).context("booting the built-in rig")?;
            s
        }
        Some(iface) => {
            let link = CanLink::open(iface, 0.002, Pacing::Realtime)
                .with_context(|| format!("opening {iface}"))?;
            Session::new(Box::new(link), Supervision::default())
        }
    })
}

/// Runs `pamrig node`, writing to `out`.
pub(crate) fn run(args: &NodeArgs, mut out: impl Write) -> anyhow::Result<()> {
    match &args.action {
        NodeAction::List { listen_s } => return list(args, *listen_s, out),
        NodeAction::Lss { action } => {
            return crate::lss_cmd::run(action, args.can.as_deref(), args.json, out);
        }
        NodeAction::Keygen { out: path } => return crate::firmware_cmd::keygen(path, out),
        NodeAction::Sign {
            key,
            board,
            firmware_version,
            build_id,
            payload,
            out: path,
        } => {
            let spec = crate::firmware_cmd::SignSpec {
                key,
                board: *board,
                version: firmware_version,
                build_id: build_id.as_deref(),
                payload,
                out: path,
            };
            return crate::firmware_cmd::sign(&spec, out);
        }
        NodeAction::Image { file, public_key } => {
            return crate::firmware_cmd::show(file, public_key.as_deref(), args.json, out);
        }
        _ => {}
    }
    let node =
        NodeId::new(args.node).with_context(|| format!("node {} is not 1..=16", args.node))?;
    if args.can.is_none() && args.node > 3 {
        bail!("the built-in rig has nodes 1 to 3, not {}", args.node);
    }
    let mut session = open_session(args)?;
    let s = &mut session;
    let print = |r: &Reading, out: &mut dyn Write| -> anyhow::Result<()> {
        if args.json {
            writeln!(out, "{}", r.json(node))?;
        } else {
            writeln!(out, "{}", r.text())?;
        }
        Ok(())
    };
    match &args.action {
        NodeAction::Info => {
            for entry in &DICTIONARY {
                let bytes = upload(s, node, entry.index, entry.subindex)?;
                print(&Reading { entry, bytes }, &mut out)?;
            }
        }
        NodeAction::Get { entry } => {
            let entry = find_entry(entry)?;
            let bytes = upload(s, node, entry.index, entry.subindex)?;
            print(&Reading { entry, bytes }, &mut out)?;
        }
        NodeAction::Set { entry, value } => {
            let entry = find_entry(entry)?;
            // The dictionary's own limits first, in words; the node checks
            // them again and aborts the transfer if they differ.
            let bytes = check_value(entry, value).map_err(|e| {
                let text = e.to_string();
                if text.contains(entry.name) {
                    anyhow::anyhow!(text)
                } else {
                    anyhow::anyhow!("{}: {text}", entry.name)
                }
            })?;
            download(s, node, entry.index, entry.subindex, &bytes, false)?;
            let bytes = upload(s, node, entry.index, entry.subindex)?;
            print(&Reading { entry, bytes }, &mut out)?;
            if args.can.is_none() && args.storage.is_none() && !args.json {
                writeln!(out, "{BUILT_IN_ONLY}")?;
            }
        }
        NodeAction::Flash {
            file,
            public_key,
            no_confirm,
        } => {
            let spec = crate::firmware_cmd::FlashArgs {
                node,
                file,
                public_key,
                confirm: !*no_confirm,
                json: args.json,
            };
            crate::firmware_cmd::flash(s, &spec, &mut out)?;
        }
        // Answered before a node is chosen.
        NodeAction::List { .. }
        | NodeAction::Lss { .. }
        | NodeAction::Keygen { .. }
        | NodeAction::Sign { .. }
        | NodeAction::Image { .. } => {}
        NodeAction::Save | NodeAction::Restore => {
            let persist = match args.action {
                NodeAction::Save => Persist::Save,
                _ => Persist::Restore,
            };
            let (index, sub, signature) = persist.request();
            download(s, node, index, sub, &signature, false)?;
            let what = persist.done_text();
            let built_in = args.can.is_none() && args.storage.is_none();
            if args.json {
                writeln!(
                    out,
                    "{}",
                    serde_json::json!({"node": node.get(), "done": what, "lasts": if built_in { "this command" } else { "the node's storage" }})
                )?;
            } else {
                writeln!(out, "node {node}: {what}")?;
                if built_in {
                    writeln!(out, "{BUILT_IN_ONLY}")?;
                }
            }
        }
    }
    Ok(())
}

/// One line of `pamrig node list`.
struct Listed {
    node: NodeId,
    heard: pamrig_session::HeardNode,
    /// (entry name, its value or why it could not be read).
    values: Vec<(&'static str, Result<Reading, String>)>,
}

/// The identity objects `pamrig node list` reads, by name.
const LISTED: [&str; 8] = [
    "device_name",
    "software_version",
    "identity.serial",
    "error_register",
    "device_type",
    "identity.vendor_id",
    "identity.product_code",
    "identity.revision",
];

fn list(args: &NodeArgs, listen_s: f64, mut out: impl Write) -> anyhow::Result<()> {
    if !(listen_s.is_finite() && (0.0..=60.0).contains(&listen_s)) {
        bail!("--listen-s must be 0 to 60 s, got {listen_s}");
    }
    let mut session = open_session(args)?;
    let wait = std::time::Duration::from_secs_f64(listen_s);
    if args.can.is_some() {
        session.listen(wait)?;
    } else {
        // The built-in rig's clock moves with its SYNCs: it is this
        // command's own, so its cycles may run.
        let until = session.time_s() + listen_s;
        while session.time_s() < until {
            session.cycle()?;
        }
    }
    let now = session.time_s();
    let heard: Vec<(u8, pamrig_session::HeardNode)> =
        session.heard().iter().map(|(id, h)| (*id, *h)).collect();
    let mut listed = Vec::new();
    for (id, heard) in heard {
        let Some(node) = NodeId::new(id) else {
            continue;
        };
        let mut values = Vec::new();
        for name in LISTED {
            let entry = find_entry(name)?;
            let value = upload(&mut session, node, entry.index, entry.subindex)
                .map(|bytes| Reading { entry, bytes })
                .map_err(|e| e.to_string());
            values.push((name, value));
        }
        listed.push(Listed {
            node,
            heard,
            values,
        });
    }
    if args.json {
        for l in &listed {
            let mut v = serde_json::json!({
                "node": l.node.get(),
                "nmt": l.heard.nmt.name(),
                "heartbeat_age_s": (now - l.heard.at_s).max(0.0),
                "protocol_version": l.heard.protocol_version,
                "boot_ups": l.heard.boot_ups,
            });
            for (name, value) in &l.values {
                v[*name] = match value {
                    Ok(r) => r.json(l.node)["value"].clone(),
                    Err(e) => serde_json::json!({ "error": e }),
                };
            }
            writeln!(out, "{v}")?;
        }
        return Ok(());
    }
    if listed.is_empty() {
        writeln!(
            out,
            "no node heard in {listen_s} s{}",
            args.can
                .as_deref()
                .map(|iface| format!(" on {iface}"))
                .unwrap_or_default()
        )?;
        return Ok(());
    }
    let cell = |l: &Listed, name: &str| -> String {
        match l.values.iter().find(|(n, _)| *n == name).map(|(_, v)| v) {
            Some(Ok(r)) if r.entry.data_type == pamrig_protocol::od::DataType::VisibleString => {
                String::from_utf8_lossy(&r.bytes).into_owned()
            }
            Some(Ok(r)) if name == "identity.serial" => r.bytes.first_chunk::<4>().map_or_else(
                || r.value_text(),
                |b| format!("0x{:08X}", u32::from_le_bytes(*b)),
            ),
            Some(Ok(r)) if name == "error_register" => {
                format!("0x{:02X}", r.bytes.first().copied().unwrap_or_default())
            }
            Some(Ok(r)) => r.value_text(),
            Some(Err(_)) | None => "?".to_owned(),
        }
    };
    writeln!(
        out,
        "{:<4} {:<26} {:<10} {:<10} {:<15} {:>9} {:>5}",
        "node", "name", "firmware", "serial", "nmt", "heartbeat", "error"
    )?;
    for l in &listed {
        writeln!(
            out,
            "{:<4} {:<26} {:<10} {:<10} {:<15} {:>6.0} ms {:>5}",
            l.node.get(),
            cell(l, "device_name"),
            cell(l, "software_version"),
            cell(l, "identity.serial"),
            l.heard.nmt.name(),
            (now - l.heard.at_s).max(0.0) * 1e3,
            cell(l, "error_register"),
        )?;
    }
    for l in &listed {
        for (name, value) in &l.values {
            if let Err(e) = value {
                writeln!(out, "node {}: {name} not read: {e}", l.node)?;
            }
        }
    }
    Ok(())
}
