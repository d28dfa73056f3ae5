//! The recorded topics: their names, message types, schemas and encodings.
//!
//! Every topic is a ROS 2 message by default: a `ros2msg` schema (the message
//! definition, with the nested types after it as rosbag2 writes them) and CDR
//! messages, so Foxglove and Python's `mcap-ros2-support` decode the whole file
//! without a plugin. CDR is a few bytes per number and cheap to write. The
//! decoded topics can be written as JSON with a JSON schema instead
//! ([`Encoding::Json`], what older recordings hold); `/can/raw` is CDR in both.
//! SI units throughout.

use serde::{Deserialize, Deserializer, Serialize};
use socketcan::{CanAnyFrame, CanDataFrame, CanErrorFrame, CanFdFrame, CanRemoteFrame, Frame};

use pamrig_protocol::embedded_can::{ExtendedId, Frame as _, Id, StandardId};

/// How the decoded topics are encoded in a recording (`/can/raw` is always CDR).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Encoding {
    /// ROS 2 messages: `ros2msg` schemas, CDR (little endian) messages.
    #[default]
    Cdr,
    /// JSON messages with JSON schemas.
    Json,
}

impl Encoding {
    /// Both encodings.
    pub const ALL: [Encoding; 2] = [Encoding::Cdr, Encoding::Json];

    /// The name on the command line and in the run metadata.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Cdr => "cdr",
            Encoding::Json => "json",
        }
    }

    /// The encoding of a name written by [`Encoding::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|e| e.name() == name)
    }
}

/// One of the topics a recording holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    /// Every CAN frame the host sent or received.
    CanRaw,
    /// Posture, desired posture and errors of each control cycle.
    Posture,
    /// The three driver nodes' state in each control cycle.
    Nodes,
    /// The controller's estimates in each control cycle.
    Estimates,
    /// Bus statistics.
    Bus,
    /// The recorder's own counts, written by the recorder about once a second.
    Recorder,
}

impl Topic {
    /// Every topic, in the order of [`TopicCounts`].
    pub const ALL: [Topic; 6] = [
        Topic::CanRaw,
        Topic::Posture,
        Topic::Nodes,
        Topic::Estimates,
        Topic::Bus,
        Topic::Recorder,
    ];

    /// The topic name in the file.
    pub fn name(self) -> &'static str {
        match self {
            Topic::CanRaw => "/can/raw",
            Topic::Posture => "/posture",
            Topic::Nodes => "/nodes",
            Topic::Estimates => "/estimates",
            Topic::Bus => "/bus",
            Topic::Recorder => "/recorder",
        }
    }

    /// The topic of a name, if it is one of ours.
    pub fn from_name(name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The schema name in a file of `encoding`.
    pub fn schema_name(self, encoding: Encoding) -> &'static str {
        match (self, encoding) {
            (Topic::CanRaw, _) => "pamrig_msgs/msg/CanFrame",
            (Topic::Posture, Encoding::Cdr) => "pamrig_msgs/msg/Posture",
            (Topic::Nodes, Encoding::Cdr) => "pamrig_msgs/msg/Nodes",
            (Topic::Estimates, Encoding::Cdr) => "pamrig_msgs/msg/Estimates",
            (Topic::Bus, Encoding::Cdr) => "pamrig_msgs/msg/Bus",
            (Topic::Recorder, Encoding::Cdr) => "pamrig_msgs/msg/Recorder",
            (Topic::Posture, Encoding::Json) => "pamrig.Posture",
            (Topic::Nodes, Encoding::Json) => "pamrig.Nodes",
            (Topic::Estimates, Encoding::Json) => "pamrig.Estimates",
            (Topic::Bus, Encoding::Json) => "pamrig.Bus",
            (Topic::Recorder, Encoding::Json) => "pamrig.Recorder",
        }
    }

    /// Whether the topic is written in `encoding` (false only for `/can/raw` in JSON).
    fn in_cdr(self, encoding: Encoding) -> bool {
        self == Topic::CanRaw || encoding == Encoding::Cdr
    }

    /// The schema encoding in a file of `encoding` (MCAP well-known names).
    pub fn schema_encoding(self, encoding: Encoding) -> &'static str {
        if self.in_cdr(encoding) {
            "ros2msg"
        } else {
            "jsonschema"
        }
    }

    /// The message encoding in a file of `encoding` (MCAP well-known names).
    pub fn message_encoding(self, encoding: Encoding) -> &'static str {
        if self.in_cdr(encoding) { "cdr" } else { "json" }
    }

    /// The schema text in a file of `encoding`.
    pub fn schema(self, encoding: Encoding) -> String {
        if self.in_cdr(encoding) {
            self.ros2msg().to_owned()
        } else {
            self.json_schema()
        }
    }

    /// The `ros2msg` schema.
    pub fn ros2msg(self) -> &'static str {
        match self {
            Topic::CanRaw => CAN_FRAME_MSG,
            Topic::Posture => POSTURE_MSG,
            Topic::Nodes => NODES_MSG,
            Topic::Estimates => ESTIMATES_MSG,
            Topic::Bus => BUS_MSG,
            Topic::Recorder => RECORDER_MSG,
        }
    }

    /// The JSON schema of a decoded topic (`/can/raw` has none: it is always CDR).
    fn json_schema(self) -> String {
        match self {
            Topic::CanRaw => CAN_FRAME_MSG.to_owned(),
            Topic::Posture => json_schema(
                "Posture of one control cycle. Angles in rad.",
                serde_json::json!({
                    "cycle": uint("control cycle number"),
                    "t_s": num("time since the trajectory started, s"),
                    "counted": {"type": "boolean", "description": "counted in the Table I indexes (false during the settle)"},
                    "theta_rad": vec_of(2, "posture θx, θy, rad"),
                    "theta_d_rad": vec_of(2, "desired posture, rad"),
                    "e_rad": vec_of(2, "tracking error θ − θd, rad"),
                    "z2": vec_of(2, "sliding variable z2, rad/s"),
                }),
            ),
            Topic::Nodes => json_schema(
                "The three driver nodes in one control cycle.",
                serde_json::json!({
                    "cycle": uint("control cycle number"),
                    "t_s": num("time since the trajectory started, s"),
                    "nodes": {
                        "type": "array", "minItems": 3, "maxItems": 3,
                        "items": {
                            "type": "object",
                            "properties": {
                                "node": uint("node id"),
                                "nmt": {"type": "string", "description": "NMT state"},
                                "p_pa": num("measured pressure, Pa gauge"),
                                "p_d_pa": num("desired pressure, Pa gauge"),
                                "duty_cmd": num("duty command u of the pressure loop, −1..1 (+ fill, − exhaust): the duty the indexes use"),
                                "contraction_m": num("muscle contraction, m"),
                                "heartbeat_age_s": num("time since the last heartbeat, s"),
                                "faults": {"type": "array", "items": {"type": "string"}},
                            },
                        },
                    },
                }),
            ),
            Topic::Estimates => json_schema(
                "The controller's estimates in one control cycle.",
                serde_json::json!({
                    "cycle": uint("control cycle number"),
                    "t_s": num("time since the trajectory started, s"),
                    "dc1": vec_of(2, "lumped disturbance estimate d̂c1, N·m"),
                    "dc2": vec_of(3, "pressure disturbance estimate d̂c2 per muscle, Pa/s (null when not known)"),
                    "beta_t": vec_of(8, "task-space parameter estimates β̂_t"),
                    "beta_p": {
                        "type": ["array", "null"],
                        "items": vec_of(3, "actuator parameter estimates of one muscle"),
                        "description": "actuator parameter estimates β̂_p per muscle (null when not known)",
                    },
                }),
            ),
            Topic::Bus => json_schema(
                "Bus statistics.",
                serde_json::json!({
                    "t_s": num("time since the trajectory started, s"),
                    "load_pct": num("bus load, %"),
                    "frames_rx": uint("frames received so far"),
                    "frames_tx": uint("frames sent so far"),
                    "rejected_frames": uint("received frames that did not decode"),
                    "missed_samples": uint("samples missing at their cycle"),
                    "error_frames": uint("error frames received"),
                    "foreign_frames": uint("frames received on the host's own identifiers (NMT, SYNC, SETPOINT_n): another transmitter's"),
                    "foreign_by_id": {
                        "type": "object",
                        "additionalProperties": uint("frames"),
                        "description": "foreign_frames per identifier, by DBC name",
                    },
                    "sync_timing": {
                        "type": ["object", "null"],
                        "description": "how SYNC kept its time so far on the wall clock (null in lockstep)",
                        "properties": {
                            "syncs": uint("SYNCs released"),
                            "sync_jitter_us": percentiles("SYNC release error (actual - ideal), us"),
                            "work_us": percentiles("work per cycle (SYNC to the loop ready for the next), us"),
                            "overruns": uint("cycles whose work took longer than the period"),
                            "missed_slots": uint("slots that passed with no SYNC"),
                            "max_sync_gap_us": num("longest time between two SYNCs, us"),
                            "period_us": num("SYNC period, us"),
                            "span_us": num("first SYNC to the last, us"),
                        },
                    },
                    "sync_release_us": {
                        "type": "array",
                        "items": num("us"),
                        "description": "release error of every SYNC since the last /bus message, us",
                    },
                }),
            ),
            Topic::Recorder => {
                let counts = serde_json::json!({
                    "type": "object",
                    "properties": {
                        "can_raw": uint("/can/raw"), "posture": uint("/posture"),
                        "nodes": uint("/nodes"), "estimates": uint("/estimates"),
                        "bus": uint("/bus"), "recorder": uint("/recorder"),
                    },
                });
                json_schema(
                    "The recorder's counts so far.",
                    serde_json::json!({
                        "frames_written": uint("messages written on /can/raw"),
                        "messages": counts,
                        "dropped": counts,
                    }),
                )
            }
        }
    }
}

fn num(description: &str) -> serde_json::Value {
    // serde_json writes a non-finite number as null.
    serde_json::json!({"type": ["number", "null"], "description": description})
}

fn uint(description: &str) -> serde_json::Value {
    serde_json::json!({"type": "integer", "minimum": 0, "description": description})
}

fn percentiles(description: &str) -> serde_json::Value {
    serde_json::json!({
        "type": "object",
        "description": description,
        "properties": {
            "p50": num("median"), "p99": num("99th percentile"),
            "p999": num("99.9th percentile"), "max": num("largest"),
        },
    })
}

fn vec_of(n: usize, description: &str) -> serde_json::Value {
    serde_json::json!({
        "type": "array", "minItems": n, "maxItems": n,
        "items": {"type": ["number", "null"]}, "description": description,
    })
}

fn json_schema(description: &str, properties: serde_json::Value) -> String {
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "type": "object",
        "description": description,
        "properties": properties,
    })
    .to_string()
}

/// The `ros2msg` schema of `/can/raw`.
pub const CAN_FRAME_MSG: &str = "\
# One CAN frame as the host saw it: sent (TX) or received (RX).
uint8 RX=0
uint8 TX=1
uint64 timestamp_ns  # log time, ns
uint8 direction      # RX or TX
string interface     # e.g. can0
uint32 id            # 11 or 29-bit identifier; the error class for an error frame
bool extended
bool fd
bool brs             # CAN FD bit-rate switch
bool esi             # CAN FD error state indicator
bool rtr             # remote frame
bool error           # error frame
uint8 dlc            # data length (the requested length for a remote frame)
uint8[] data
";

/// The separator rosbag2 writes between a message definition and each type it uses.
macro_rules! msg_separator {
    () => {
        "================================================================================\n"
    };
}

/// The `ros2msg` schema of `/posture`.
pub const POSTURE_MSG: &str = "\
# Posture of one control cycle. Angles in rad.
uint64 cycle            # control cycle number
float64 t_s             # time since the trajectory started, s
bool counted            # counted in the Table I indexes (false during the settle)
float64[2] theta_rad    # posture theta_x, theta_y, rad
float64[2] theta_d_rad  # desired posture, rad
float64[2] e_rad        # tracking error theta - theta_d, rad
float64[2] z2           # sliding variable z2, rad/s
";

/// The `ros2msg` schema of `/nodes`.
pub const NODES_MSG: &str = concat!(
    "\
# The three driver nodes in one control cycle.
uint64 cycle                      # control cycle number
float64 t_s                       # time since the trajectory started, s
pamrig_msgs/NodeStatus[3] nodes   # nodes 1, 2, 3
",
    msg_separator!(),
    "\
MSG: pamrig_msgs/NodeStatus
uint8 node                # node id
string nmt                # NMT state
float64 p_pa              # measured pressure, Pa gauge
float64 p_d_pa            # desired pressure, Pa gauge
float64 duty_cmd          # duty command u of the pressure loop, -1..1 (+ fill, - exhaust)
float64 contraction_m     # muscle contraction, m
float64 heartbeat_age_s   # time since the last heartbeat, s
string[] faults           # active faults
"
);

/// The `ros2msg` schema of `/estimates`.
pub const ESTIMATES_MSG: &str = concat!(
    "\
# The controller's estimates in one control cycle.
uint64 cycle          # control cycle number
float64 t_s           # time since the trajectory started, s
float64[2] dc1        # lumped disturbance estimate dc1, N m
float64[3] dc2        # pressure disturbance estimate dc2 per muscle, Pa/s (NaN when not known)
float64[8] beta_t     # task-space parameter estimates beta_t
pamrig_msgs/ActuatorEstimates[<=1] beta_p  # actuator parameter estimates (empty when not known)
",
    msg_separator!(),
    "\
MSG: pamrig_msgs/ActuatorEstimates
float64[3] muscle_1   # beta_p of muscle 1
float64[3] muscle_2   # beta_p of muscle 2
float64[3] muscle_3   # beta_p of muscle 3
"
);

/// The `ros2msg` schema of `/bus`.
pub const BUS_MSG: &str = concat!(
    "\
# Bus statistics.
float64 t_s               # time since the trajectory started, s
float64 load_pct          # bus load, %
uint64 frames_rx          # frames received so far
uint64 frames_tx          # frames sent so far
uint64 rejected_frames    # received frames that did not decode
uint64 missed_samples     # samples missing at their cycle
uint64 error_frames       # error frames received
uint64 foreign_frames     # frames received on the host's own identifiers: another transmitter's
pamrig_msgs/ForeignCount[] foreign_by_id   # foreign_frames per identifier
pamrig_msgs/SyncTiming[<=1] sync_timing    # SYNC timing on the wall clock (empty in lockstep)
float32[] sync_release_us # release error of every SYNC since the last /bus message, us
",
    msg_separator!(),
    "\
MSG: pamrig_msgs/ForeignCount
string id                 # DBC name of the identifier
uint64 frames             # frames
",
    msg_separator!(),
    "\
MSG: pamrig_msgs/SyncTiming
uint64 syncs                          # SYNCs released
pamrig_msgs/Percentiles sync_jitter_us  # SYNC release error (actual - ideal), us
pamrig_msgs/Percentiles work_us       # work per cycle, us
uint64 overruns                       # cycles whose work took longer than the period
uint64 missed_slots                   # slots that passed with no SYNC
float64 max_sync_gap_us               # longest time between two SYNCs, us
float64 period_us                     # SYNC period, us
float64 span_us                       # first SYNC to the last, us
",
    msg_separator!(),
    "\
MSG: pamrig_msgs/Percentiles
float64 p50
float64 p99
float64 p999
float64 max
"
);

/// The `ros2msg` schema of `/recorder`.
pub const RECORDER_MSG: &str = concat!(
    "\
# The recorder's counts so far.
uint64 frames_written                 # messages written on /can/raw
pamrig_msgs/TopicCounts messages      # messages written per topic
pamrig_msgs/TopicCounts dropped       # messages dropped per topic
",
    msg_separator!(),
    "\
MSG: pamrig_msgs/TopicCounts
uint64 can_raw
uint64 posture
uint64 nodes
uint64 estimates
uint64 bus
uint64 recorder
"
);

/// The 4-byte encapsulation header of a CDR message: plain CDR, little endian.
pub(crate) const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Appends the CDR encoding of `msg` (header and body) to `out`.
pub(crate) fn encode_cdr_message(
    msg: &impl Serialize,
    out: &mut Vec<u8>,
) -> Result<(), cdr_encoding::Error> {
    out.extend_from_slice(&CDR_LE_HEADER);
    // The serializer counts alignment from its first byte: the body, after the header.
    cdr_encoding::to_writer::<_, byteorder::LittleEndian, _>(&mut *out, msg)
}

/// Decodes a CDR message (header and body) of one of the decoded topics.
pub(crate) fn decode_cdr_message<T: serde::de::DeserializeOwned>(
    message: &[u8],
) -> Result<T, String> {
    let (header, body) = message
        .split_at_checked(4)
        .ok_or("message shorter than its CDR header")?;
    if header[..2] != CDR_LE_HEADER[..2] {
        return Err("not little-endian plain CDR".to_owned());
    }
    let (msg, used) =
        cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body).map_err(|e| e.to_string())?;
    // A writer may pad the body to a multiple of 4; anything longer is not this message.
    if body.len() - used > 3 {
        return Err(format!(
            "{} bytes after the end of the message",
            body.len() - used
        ));
    }
    Ok(msg)
}

/// Which way a frame went, seen from the host.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Direction {
    /// Received by the host.
    Rx,
    /// Sent by the host.
    Tx,
}

/// Longest interface name kept, bytes (Linux `IFNAMSIZ` less the NUL).
pub const MAX_IFACE_BYTES: usize = 15;

/// A CAN frame as it is recorded, with its flags and up to 64 data bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordedFrame {
    /// Log time, ns.
    pub timestamp_ns: u64,
    /// Sent or received by the host.
    pub direction: Direction,
    /// Interface name (at most [`MAX_IFACE_BYTES`]).
    pub interface: String,
    /// Identifier without flags; the error class for an error frame.
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// CAN FD frame.
    pub fd: bool,
    /// CAN FD bit-rate switch.
    pub brs: bool,
    /// CAN FD error state indicator.
    pub esi: bool,
    /// Remote (RTR) frame.
    pub rtr: bool,
    /// Error frame.
    pub error: bool,
    /// Data length; for a remote frame the length it asks for.
    pub dlc: u8,
    /// The payload.
    pub data: Vec<u8>,
}

/// Why a recorded frame cannot be made into a CAN frame again.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("recorded frame id {id:#x} is not a valid CAN frame: {reason}")]
pub struct FrameError {
    /// The recorded identifier.
    pub id: u32,
    /// What is wrong.
    pub reason: &'static str,
}

impl RecordedFrame {
    /// The CAN frame this record describes.
    pub fn to_can_frame(&self) -> Result<CanAnyFrame, FrameError> {
        let bad = |reason| FrameError {
            id: self.id,
            reason,
        };
        if self.error {
            return CanErrorFrame::new_error(self.id, &self.data)
                .map(CanAnyFrame::Error)
                .map_err(|_| bad("bad error frame"));
        }
        let id = if self.extended {
            ExtendedId::new(self.id).map(Id::Extended)
        } else {
            u16::try_from(self.id)
                .ok()
                .and_then(StandardId::new)
                .map(Id::Standard)
        }
        .ok_or(bad("identifier out of range"))?;
        if self.fd {
            let mut flags = socketcan::id::FdFlags::empty();
            flags.set(socketcan::id::FdFlags::BRS, self.brs);
            flags.set(socketcan::id::FdFlags::ESI, self.esi);
            CanFdFrame::with_flags(id, &self.data, flags)
                .map(CanAnyFrame::Fd)
                .ok_or(bad("more than 64 data bytes"))
        } else if self.rtr {
            CanRemoteFrame::new_remote(id, usize::from(self.dlc))
                .map(CanAnyFrame::Remote)
                .ok_or(bad("remote frame longer than 8"))
        } else {
            CanDataFrame::new(id, &self.data)
                .map(CanAnyFrame::Normal)
                .ok_or(bad("classic frame with more than 8 data bytes"))
        }
    }
}

/// The fields of a frame the recorder keeps, without allocation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RawFrame {
    pub(crate) timestamp_ns: u64,
    pub(crate) direction: Direction,
    pub(crate) iface: [u8; MAX_IFACE_BYTES],
    pub(crate) iface_len: u8,
    pub(crate) id: u32,
    /// Bits 0..6: extended, fd, brs, esi, rtr, error.
    pub(crate) flags: u8,
    pub(crate) dlc: u8,
    pub(crate) len: u8,
    pub(crate) data: [u8; 64],
}

const F_EXTENDED: u8 = 1;
const F_FD: u8 = 2;
const F_BRS: u8 = 4;
const F_ESI: u8 = 8;
const F_RTR: u8 = 16;
const F_ERROR: u8 = 32;

impl RawFrame {
    /// Copies what is recorded of `frame`. An interface name longer than
    /// [`MAX_IFACE_BYTES`] is cut at a character boundary.
    pub(crate) fn new(
        timestamp_ns: u64,
        direction: Direction,
        iface: &str,
        frame: &CanAnyFrame,
    ) -> Self {
        let mut cut = iface.len().min(MAX_IFACE_BYTES);
        while !iface.is_char_boundary(cut) {
            cut -= 1;
        }
        let mut name = [0; MAX_IFACE_BYTES];
        name[..cut].copy_from_slice(&iface.as_bytes()[..cut]);
        let mut flags = 0;
        if frame.is_extended() {
            flags |= F_EXTENDED;
        }
        let (id, dlc, payload): (u32, usize, &[u8]) = match frame {
            CanAnyFrame::Normal(f) => (f.raw_id(), f.dlc(), f.data()),
            CanAnyFrame::Remote(f) => {
                flags |= F_RTR;
                (f.raw_id(), f.dlc(), &[])
            }
            CanAnyFrame::Error(f) => {
                flags |= F_ERROR;
                (f.error_bits(), f.dlc(), f.data())
            }
            CanAnyFrame::Fd(f) => {
                flags |= F_FD;
                if f.is_brs() {
                    flags |= F_BRS;
                }
                if f.is_esi() {
                    flags |= F_ESI;
                }
                (f.raw_id(), f.len(), f.data())
            }
        };
        let len = payload.len().min(64);
        let mut data = [0; 64];
        data[..len].copy_from_slice(&payload[..len]);
        Self {
            timestamp_ns,
            direction,
            iface: name,
            iface_len: cut as u8,
            id,
            flags,
            dlc: dlc.min(64) as u8,
            len: len as u8,
            data,
        }
    }

    /// Appends the CDR encoding (little endian, plain CDR) of the frame to `out`.
    pub(crate) fn encode_cdr(&self, out: &mut Vec<u8>) {
        // Encapsulation header: CDR, little endian. Alignment counts from after it.
        out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        let iface = &self.iface[..usize::from(self.iface_len)];
        out.extend_from_slice(&self.timestamp_ns.to_le_bytes()); // offset 0
        out.push(match self.direction {
            Direction::Rx => 0,
            Direction::Tx => 1,
        }); // offset 8
        out.extend_from_slice(&[0; 3]); // align 4: string length at 12
        out.extend_from_slice(&(iface.len() as u32 + 1).to_le_bytes());
        out.extend_from_slice(iface);
        out.push(0);
        align(out, 4);
        out.extend_from_slice(&self.id.to_le_bytes());
        for bit in [F_EXTENDED, F_FD, F_BRS, F_ESI, F_RTR, F_ERROR] {
            out.push(u8::from(self.flags & bit != 0));
        }
        out.push(self.dlc);
        align(out, 4);
        out.extend_from_slice(&u32::from(self.len).to_le_bytes());
        out.extend_from_slice(&self.data[..usize::from(self.len)]);
    }
}

/// Pads `out` so that the CDR body (after the 4-byte header) is aligned to `n`.
fn align(out: &mut Vec<u8>, n: usize) {
    while !(out.len() - 4).is_multiple_of(n) {
        out.push(0);
    }
}

/// A bounds-checked reader of a CDR body.
struct Cdr<'a> {
    body: &'a [u8],
    pos: usize,
}

impl<'a> Cdr<'a> {
    fn take(&mut self, n: usize, align: usize) -> Result<&'a [u8], &'static str> {
        self.pos = self.pos.next_multiple_of(align);
        let end = self.pos.checked_add(n).ok_or("length overflow")?;
        let bytes = self.body.get(self.pos..end).ok_or("message too short")?;
        self.pos = end;
        Ok(bytes)
    }

    fn u8(&mut self) -> Result<u8, &'static str> {
        Ok(self.take(1, 1)?[0])
    }

    fn bool(&mut self) -> Result<bool, &'static str> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err("bool that is neither 0 nor 1"),
        }
    }

    fn u32(&mut self) -> Result<u32, &'static str> {
        let b = self.take(4, 4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn u64(&mut self) -> Result<u64, &'static str> {
        let b = self.take(8, 8)?;
        let mut w = [0; 8];
        w.copy_from_slice(b);
        Ok(u64::from_le_bytes(w))
    }
}

/// Decodes a `/can/raw` message.
pub fn decode_can_frame(message: &[u8]) -> Result<RecordedFrame, &'static str> {
    let (header, body) = message
        .split_at_checked(4)
        .ok_or("message shorter than its CDR header")?;
    if header[..2] != [0x00, 0x01] {
        return Err("not little-endian plain CDR");
    }
    let mut r = Cdr { body, pos: 0 };
    let timestamp_ns = r.u64()?;
    let direction = match r.u8()? {
        0 => Direction::Rx,
        1 => Direction::Tx,
        _ => return Err("unknown direction"),
    };
    let n = r.u32()? as usize;
    let name = r.take(n, 1)?;
    let name = name
        .strip_suffix(&[0])
        .ok_or("interface name without its NUL")?;
    let interface = std::str::from_utf8(name)
        .map_err(|_| "interface name is not UTF-8")?
        .to_owned();
    let id = r.u32()?;
    let [extended, fd, brs, esi, rtr, error] = [
        r.bool()?,
        r.bool()?,
        r.bool()?,
        r.bool()?,
        r.bool()?,
        r.bool()?,
    ];
    let dlc = r.u8()?;
    let n = r.u32()? as usize;
    if n > 64 {
        return Err("more than 64 data bytes");
    }
    let data = r.take(n, 1)?.to_vec();
    Ok(RecordedFrame {
        timestamp_ns,
        direction,
        interface,
        id,
        extended,
        fd,
        brs,
        esi,
        rtr,
        error,
        dlc,
        data,
    })
}

/// Posture of one control cycle (`/posture`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Posture {
    /// Control cycle number.
    pub cycle: u64,
    /// Time since the trajectory started, s.
    #[serde(deserialize_with = "nullable")]
    pub t_s: f64,
    /// Counted in the Table I indexes (false during the settle before the run).
    pub counted: bool,
    /// Posture θx, θy, rad.
    #[serde(deserialize_with = "nullable_array")]
    pub theta_rad: [f64; 2],
    /// Desired posture, rad.
    #[serde(deserialize_with = "nullable_array")]
    pub theta_d_rad: [f64; 2],
    /// Tracking error θ − θd, rad.
    #[serde(deserialize_with = "nullable_array")]
    pub e_rad: [f64; 2],
    /// Sliding variable z2, rad/s.
    #[serde(deserialize_with = "nullable_array")]
    pub z2: [f64; 2],
}

/// One driver node in one control cycle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NodeStatus {
    /// Node id.
    pub node: u8,
    /// NMT state as text.
    pub nmt: String,
    /// Measured pressure, Pa gauge.
    #[serde(deserialize_with = "nullable")]
    pub p_pa: f64,
    /// Desired pressure, Pa gauge.
    #[serde(deserialize_with = "nullable")]
    pub p_d_pa: f64,
    /// The node's duty command u of (61), −1..1 (+ fill, − exhaust), as its
    /// sample reported it: exactly the duty fed to the Table I indexes.
    #[serde(deserialize_with = "nullable")]
    pub duty_cmd: f64,
    /// Muscle contraction, m.
    #[serde(deserialize_with = "nullable")]
    pub contraction_m: f64,
    /// Time since the node's last heartbeat, s.
    #[serde(deserialize_with = "nullable")]
    pub heartbeat_age_s: f64,
    /// Active faults, as text.
    pub faults: Vec<String>,
}

/// The three driver nodes in one control cycle (`/nodes`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Nodes {
    /// Control cycle number.
    pub cycle: u64,
    /// Time since the trajectory started, s.
    #[serde(deserialize_with = "nullable")]
    pub t_s: f64,
    /// Nodes 1, 2, 3.
    pub nodes: [NodeStatus; 3],
}

/// The controller's estimates in one control cycle (`/estimates`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimates {
    /// Control cycle number.
    pub cycle: u64,
    /// Time since the trajectory started, s.
    #[serde(deserialize_with = "nullable")]
    pub t_s: f64,
    /// Lumped disturbance estimate d̂c1, N·m.
    #[serde(deserialize_with = "nullable_array")]
    pub dc1: [f64; 2],
    /// Pressure disturbance estimate d̂c2 per muscle, Pa/s; `None` when not known
    /// (JSON writes a NaN as `null` and CDR writes `None` as NaN: either reads back as `None`).
    #[serde(serialize_with = "ser_optional", deserialize_with = "de_optional")]
    pub dc2: [Option<f64>; 3],
    /// Task-space parameter estimates β̂_t.
    #[serde(deserialize_with = "nullable_array")]
    pub beta_t: [f64; 8],
    /// Actuator parameter estimates β̂_p per muscle, when known.
    pub beta_p: Option<[[f64; 3]; 3]>,
}

/// Bus statistics (`/bus`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BusStatus {
    /// Time since the trajectory started, s.
    #[serde(deserialize_with = "nullable")]
    pub t_s: f64,
    /// Bus load, %.
    #[serde(deserialize_with = "nullable")]
    pub load_pct: f64,
    /// Frames received so far.
    pub frames_rx: u64,
    /// Frames sent so far.
    pub frames_tx: u64,
    /// Received frames that did not decode.
    pub rejected_frames: u64,
    /// Samples missing at their cycle.
    pub missed_samples: u64,
    /// Error frames received.
    pub error_frames: u64,
    /// Frames received on the host's own identifiers (NMT, SYNC,
    /// SETPOINT_n): another transmitter's (0 in older recordings).
    #[serde(default)]
    pub foreign_frames: u64,
    /// The same per identifier, by DBC name ("SYNC", "SETPOINT_2").
    #[serde(default)]
    pub foreign_by_id: std::collections::BTreeMap<String, u64>,
    /// How SYNC kept its time so far, when it is paced on the wall clock
    /// (`None` in lockstep and in older recordings).
    #[serde(default)]
    pub sync_timing: Option<pamrig_timing::pacing::SyncTimingReport>,
    /// The release error of every SYNC since the last `/bus` message, µs
    /// (empty in lockstep).
    #[serde(default)]
    pub sync_release_us: Vec<f32>,
}

/// A count per topic.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TopicCounts {
    /// `/can/raw`.
    pub can_raw: u64,
    /// `/posture`.
    pub posture: u64,
    /// `/nodes`.
    pub nodes: u64,
    /// `/estimates`.
    pub estimates: u64,
    /// `/bus`.
    pub bus: u64,
    /// `/recorder`.
    pub recorder: u64,
}

impl TopicCounts {
    /// The count of `topic`.
    pub fn get(&self, topic: Topic) -> u64 {
        match topic {
            Topic::CanRaw => self.can_raw,
            Topic::Posture => self.posture,
            Topic::Nodes => self.nodes,
            Topic::Estimates => self.estimates,
            Topic::Bus => self.bus,
            Topic::Recorder => self.recorder,
        }
    }

    /// The count of `topic`, to change.
    pub fn get_mut(&mut self, topic: Topic) -> &mut u64 {
        match topic {
            Topic::CanRaw => &mut self.can_raw,
            Topic::Posture => &mut self.posture,
            Topic::Nodes => &mut self.nodes,
            Topic::Estimates => &mut self.estimates,
            Topic::Bus => &mut self.bus,
            Topic::Recorder => &mut self.recorder,
        }
    }

    /// The sum over all topics.
    pub fn total(&self) -> u64 {
        Topic::ALL.into_iter().map(|t| self.get(t)).sum()
    }
}

/// The recorder's counts so far (`/recorder`).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecorderStatus {
    /// Messages written on `/can/raw`.
    pub frames_written: u64,
    /// Messages written per topic.
    pub messages: TopicCounts,
    /// Messages dropped per topic because the queue was full.
    pub dropped: TopicCounts,
}

/// An `f64` that serde_json wrote as `null` because it was not finite reads back as NaN.
/// A binary format (CDR) holds the NaN itself.
fn nullable<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    if d.is_human_readable() {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    } else {
        f64::deserialize(d)
    }
}

/// [`nullable`] for arrays.
fn nullable_array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error>
where
    [Option<f64>; N]: Deserialize<'de>,
    [f64; N]: Deserialize<'de>,
{
    if d.is_human_readable() {
        Ok(<[Option<f64>; N]>::deserialize(d)?.map(|v| v.unwrap_or(f64::NAN)))
    } else {
        <[f64; N]>::deserialize(d)
    }
}

/// Optional numbers as themselves in JSON (`null` when absent); in a binary format
/// (CDR's `float64[3]`) as plain numbers with NaN for an absent one.
fn ser_optional<S: serde::Serializer>(v: &[Option<f64>; 3], s: S) -> Result<S::Ok, S::Error> {
    if s.is_human_readable() {
        v.serialize(s)
    } else {
        v.map(|x| x.unwrap_or(f64::NAN)).serialize(s)
    }
}

/// Reads what [`ser_optional`] writes; a NaN (or JSON's `null`) is `None`.
fn de_optional<'de, D: Deserializer<'de>>(d: D) -> Result<[Option<f64>; 3], D::Error> {
    let v = if d.is_human_readable() {
        <[Option<f64>; 3]>::deserialize(d)?
    } else {
        <[f64; 3]>::deserialize(d)?.map(Some)
    };
    Ok(v.map(|x| x.filter(|x| !x.is_nan())))
}
