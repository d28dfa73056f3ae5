//! `pamrig node info|get|set|save|restore`: a node's object dictionary over
//! SDO, by name (`pressure_loop.k3`) or index (`2000:1`), with units.
//!
//! On the built-in rig (no `--can`) the commands run in process against a
//! freshly booted simulated rig, so they show the defaults and check what a
//! write would do; with `--can IFACE` they talk to the nodes on the bus.

use std::io::Write;

use anyhow::{Context as _, bail};
use pamrig_protocol::od::{self, DataType, Entry, LOAD_SIGNATURE, Number, SAVE_SIGNATURE};
use pamrig_protocol::{NodeId, od::DICTIONARY};
use pamrig_sim::PlantFile;

use crate::sdo_client::{download, upload};
use crate::session::{BuiltinRig, CanLink, Pacing, Session, Supervision};

/// What to do with the node.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum NodeAction {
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
}

/// `pamrig node`'s arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct NodeArgs {
    /// What to do.
    #[command(subcommand)]
    pub action: NodeAction,
    /// The node, 1..=16 (1..=3 on the built-in rig).
    #[arg(long, global = true, default_value_t = 1)]
    pub node: u8,
    /// The CAN interface of the nodes (default: the built-in simulated rig).
    #[arg(long, global = true, value_name = "IFACE")]
    pub can: Option<String>,
    /// Print JSON lines instead of text.
    #[arg(long, global = true)]
    pub json: bool,
}

/// Finds an entry by name or by `INDEX[:SUB]` (hex index, decimal or `0x` subindex).
pub fn find_entry(spec: &str) -> anyhow::Result<&'static Entry> {
    if let Some(e) = od::by_name(spec) {
        return Ok(e);
    }
    let (index, sub) = spec.split_once(':').unwrap_or((spec, "0"));
    let index = u16::from_str_radix(index.trim_start_matches("0x"), 16)
        .with_context(|| format!("{spec:?} is neither an entry's name nor INDEX[:SUB]"))?;
    let sub = match sub.strip_prefix("0x") {
        Some(hex) => u8::from_str_radix(hex, 16),
        None => sub.parse(),
    }
    .with_context(|| format!("{spec:?}: bad subindex"))?;
    od::find(index, sub).map_err(|code| anyhow::anyhow!("{index:04X}:{sub}: {code}"))
}

/// A value read from a node, in words and in JSON.
#[derive(Clone, Debug, PartialEq)]
pub struct Reading {
    /// The entry.
    pub entry: &'static Entry,
    /// Its raw bytes.
    pub bytes: Vec<u8>,
}

impl Reading {
    fn value_json(&self) -> serde_json::Value {
        match self.entry.number_of(&self.bytes) {
            Some(Number::Real(r)) => serde_json::json!(r),
            Some(Number::Unsigned(u)) => serde_json::json!(u),
            None => serde_json::json!(String::from_utf8_lossy(&self.bytes)),
        }
    }

    /// `2000:1 pressure_loop.k3 = 5 1/s`.
    pub fn text(&self) -> String {
        let e = self.entry;
        let value = match e.number_of(&self.bytes) {
            Some(Number::Real(r)) => format!("{r}"),
            Some(Number::Unsigned(u)) => format!("{u}"),
            None => format!("{:?}", String::from_utf8_lossy(&self.bytes)),
        };
        let unit = if e.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", e.unit)
        };
        format!("{:04X}:{} {} = {value}{unit}", e.index, e.subindex, e.name)
    }

    /// One JSON object.
    pub fn json(&self, node: NodeId) -> serde_json::Value {
        let e = self.entry;
        serde_json::json!({
            "node": node.get(),
            "index": format!("0x{:04X}", e.index),
            "subindex": e.subindex,
            "name": e.name,
            "value": self.value_json(),
            "unit": e.unit,
            "type": e.data_type.name(),
            "access": e.access.eds(),
        })
    }
}

/// The bytes of `value` for `entry`, from a number in the entry's unit.
pub fn encode_value(entry: &Entry, value: &str) -> anyhow::Result<Vec<u8>> {
    let number =
        match entry.data_type {
            DataType::Real32 => Number::Real(
                value
                    .parse::<f32>()
                    .with_context(|| format!("{}: {value:?} is not a number", entry.name))?,
            ),
            DataType::VisibleString => bail!("{} is a string: read only", entry.name),
            _ => Number::Unsigned(value.parse::<u32>().with_context(|| {
                format!("{}: {value:?} is not an unsigned integer", entry.name)
            })?),
        };
    let mut word = [0u8; 4];
    let n = entry.encode(number, &mut word);
    Ok(word.get(..n).unwrap_or_default().to_vec())
}

fn open_session(args: &NodeArgs) -> anyhow::Result<Session> {
    Ok(match &args.can {
        None => {
            let plant = PlantFile::default_plant().context("loading the default plant")?;
            let mut s = Session::new(
                Box::new(BuiltinRig::new(&plant, 0.002)),
                Supervision::default(),
            );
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
pub fn run(args: &NodeArgs, mut out: impl Write) -> anyhow::Result<()> {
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
            let bytes = encode_value(entry, value)?;
            download(s, node, entry.index, entry.subindex, &bytes, false)?;
            let bytes = upload(s, node, entry.index, entry.subindex)?;
            print(&Reading { entry, bytes }, &mut out)?;
        }
        NodeAction::Save | NodeAction::Restore => {
            let (index, signature) = match args.action {
                NodeAction::Save => (0x1010, SAVE_SIGNATURE),
                _ => (0x1011, LOAD_SIGNATURE),
            };
            download(s, node, index, 1, &signature.to_le_bytes(), false)?;
            let what = if index == 0x1010 {
                "stored: a node reset keeps the present configuration"
            } else {
                "the defaults come back at the next node reset"
            };
            if args.json {
                writeln!(
                    out,
                    "{}",
                    serde_json::json!({"node": node.get(), "done": what})
                )?;
            } else {
                writeln!(out, "node {node}: {what}")?;
            }
        }
    }
    Ok(())
}
