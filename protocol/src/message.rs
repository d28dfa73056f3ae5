//! The message enum: decoding any frame, encoding into any `embedded_can::Frame`.

use embedded_can::{Frame, Id, StandardId};

use crate::emcy::Emergency;
use crate::error::{DecodeError, EncodeError};
use crate::heartbeat::Heartbeat;
use crate::kind::MessageKind;
use crate::nmt::NmtCommand;
use crate::node_id::NodeId;
use crate::sample::NodeSample;
use crate::sdo::SdoFrame;
use crate::setpoint::NodeSetpoint;
use crate::signal::{Quantized, SignalValue, SignalValues};
use crate::sync_counter::SyncCounter;

/// Most signals any message has.
const MAX_SIGNALS: usize = 10;

/// Any pamrig message, with the node it concerns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Message {
    /// NMT command from the host.
    Nmt(NmtCommand),
    /// SYNC from the host.
    Sync(SyncCounter),
    /// Emergency from a node.
    Emergency(NodeId, Emergency),
    /// Sample from a node.
    Sample(NodeId, NodeSample),
    /// Setpoint to a node.
    Setpoint(NodeId, NodeSetpoint),
    /// SDO response from a node's server (read it with
    /// [`SdoResponse::from_bytes`](crate::SdoResponse::from_bytes)).
    SdoResponse(NodeId, SdoFrame),
    /// SDO request to a node's server (read it with
    /// [`SdoRequest::from_bytes`](crate::SdoRequest::from_bytes)).
    SdoRequest(NodeId, SdoFrame),
    /// Heartbeat (or boot-up) from a node.
    Heartbeat(NodeId, Heartbeat),
}

/// Which signals of a message were saturated on encoding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Saturation {
    kind: MessageKind,
    mask: u16,
}

impl Saturation {
    /// Whether every value fitted its range.
    pub fn is_empty(&self) -> bool {
        self.mask == 0
    }

    /// Whether the signal with this DBC name was saturated.
    pub fn contains(&self, signal: &str) -> bool {
        self.signals().any(|s| s == signal)
    }

    /// DBC names of the saturated signals.
    pub fn signals(&self) -> impl Iterator<Item = &'static str> + use<> {
        let mask = self.mask;
        self.kind
            .signals()
            .iter()
            .enumerate()
            .filter(move |(i, _)| mask & (1 << i) != 0)
            .map(|(_, s)| s.name)
    }
}

/// A payload ready to send: at most 8 bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Payload {
    bytes: [u8; 8],
    len: u8,
}

impl Payload {
    /// The payload bytes.
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes
            .get(..usize::from(self.len))
            .unwrap_or(&self.bytes)
    }
}

/// A frame built from a message, with a note of what had to be saturated.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Encoded<F> {
    /// The frame to send.
    pub frame: F,
    /// Signals whose values were outside their range and were clamped.
    pub saturated: Saturation,
}

/// Copies a signal-value slice into a fixed array (zeros past its end), so
/// the typed decoders index without any chance of a panic.
pub(crate) fn fields<const N: usize>(raw: &[i64]) -> [i64; N] {
    let mut out = [0i64; N];
    for (o, r) in out.iter_mut().zip(raw) {
        *o = *r;
    }
    out
}

/// Bit `i` set where the `i`-th quantized value saturated.
pub(crate) fn saturation_mask(q: &[Quantized]) -> u16 {
    q.iter()
        .enumerate()
        .fold(0u16, |m, (i, v)| m | u16::from(v.saturated) << i)
}

impl Message {
    /// The message's kind.
    pub fn kind(&self) -> MessageKind {
        match self {
            Message::Nmt(_) => MessageKind::Nmt,
            Message::Sync(_) => MessageKind::Sync,
            Message::Emergency(..) => MessageKind::Emergency,
            Message::Sample(..) => MessageKind::Sample,
            Message::Setpoint(..) => MessageKind::Setpoint,
            Message::SdoResponse(..) => MessageKind::SdoResponse,
            Message::SdoRequest(..) => MessageKind::SdoRequest,
            Message::Heartbeat(..) => MessageKind::Heartbeat,
        }
    }

    /// The node a per-node message concerns; `None` for NMT and SYNC.
    pub fn node(&self) -> Option<NodeId> {
        match *self {
            Message::Nmt(_) | Message::Sync(_) => None,
            Message::Emergency(n, _)
            | Message::Sample(n, _)
            | Message::Setpoint(n, _)
            | Message::SdoResponse(n, _)
            | Message::SdoRequest(n, _)
            | Message::Heartbeat(n, _) => Some(n),
        }
    }

    /// The 11-bit COB-ID.
    pub fn cob_id(&self) -> u16 {
        let kind = self.kind();
        match self.node() {
            Some(n) => kind.cob_id(n),
            None => kind.cob_base(),
        }
    }

    /// The message's name in the DBC, e.g. `SAMPLE_3`.
    pub fn dbc_name(&self) -> heapless::String<16> {
        let mut name = heapless::String::new();
        // Longest name, "HEARTBEAT_16", is 12 bytes: pushes cannot fail.
        let _ = name.push_str(self.kind().dbc_prefix());
        if let Some(node) = self.node() {
            let _ = core::fmt::write(&mut name, format_args!("_{node}"));
        }
        name
    }

    /// Raw values of every signal, in payload order, and which saturated.
    fn raw_values(&self) -> (heapless::Vec<i64, MAX_SIGNALS>, u16) {
        let (raw, saturated): (&[i64], u16) = match *self {
            Message::Nmt(m) => (&m.to_raw(), 0),
            Message::Sync(c) => (&[i64::from(c.get())], 0),
            Message::Emergency(_, e) => (&e.to_raw(), 0),
            Message::Sample(_, s) => {
                let (r, m) = s.to_raw();
                return (heapless::Vec::from_slice(&r).unwrap_or_default(), m);
            }
            Message::Setpoint(_, s) => {
                let (r, m) = s.to_raw();
                return (heapless::Vec::from_slice(&r).unwrap_or_default(), m);
            }
            Message::Heartbeat(_, h) => (&h.to_raw(), 0),
            Message::SdoResponse(_, f) | Message::SdoRequest(_, f) => (&f.to_raw(), 0),
        };
        (
            heapless::Vec::from_slice(raw).unwrap_or_default(),
            saturated,
        )
    }

    /// Every signal with the raw value this message carries, in payload order.
    ///
    /// Values are those on the wire: after quantisation and saturation.
    pub fn signal_values(&self) -> SignalValues {
        let (raw, _) = self.raw_values();
        self.kind()
            .signals()
            .iter()
            .zip(raw)
            .map(|(signal, raw)| SignalValue { signal, raw })
            .collect()
    }

    /// Encodes the payload, saturating out-of-range values.
    pub fn payload(&self) -> (Payload, Saturation) {
        let kind = self.kind();
        let (raw, mask) = self.raw_values();
        let word = kind
            .signals()
            .iter()
            .zip(raw)
            .fold(0u64, |w, (s, r)| s.insert(w, r));
        let payload = Payload {
            bytes: word.to_le_bytes(),
            len: kind.payload_len(),
        };
        (payload, Saturation { kind, mask })
    }

    /// Builds a frame of any `embedded_can::Frame` type.
    pub fn encode<F: Frame>(&self) -> Result<Encoded<F>, EncodeError> {
        let (payload, saturated) = self.payload();
        let id = self.cob_id();
        let rejected = EncodeError::FrameRejected {
            id,
            len: payload.len,
        };
        let std_id = StandardId::new(id).ok_or(rejected)?;
        let frame = F::new(std_id, payload.as_bytes()).ok_or(rejected)?;
        Ok(Encoded { frame, saturated })
    }

    /// Decodes any `embedded_can::Frame`.
    pub fn decode<F: Frame>(frame: &F) -> Result<Message, DecodeError> {
        Self::decode_parts(frame.id(), frame.is_remote_frame(), frame.data())
    }

    /// Decodes a frame given as identifier, remote flag and payload (0–64
    /// bytes; only the exact length of the identifier's message is accepted).
    pub fn decode_parts(id: Id, remote: bool, data: &[u8]) -> Result<Message, DecodeError> {
        let (kind, node) = MessageKind::classify(id)?;
        if remote {
            return Err(DecodeError::RemoteFrame {
                id: u32::from(kind.cob_id_or_base(node)),
            });
        }
        if data.len() != usize::from(kind.payload_len()) {
            return Err(DecodeError::WrongLength {
                kind,
                expected: kind.payload_len(),
                actual: data.len(),
            });
        }
        let mut bytes = [0u8; 8];
        for (b, d) in bytes.iter_mut().zip(data) {
            *b = *d;
        }
        let word = u64::from_le_bytes(bytes);
        let reserved = word & kind.reserved_mask();
        if reserved != 0 {
            return Err(DecodeError::ReservedBits {
                kind,
                bits: reserved,
            });
        }
        let mut raw = heapless::Vec::<i64, MAX_SIGNALS>::new();
        for signal in kind.signals() {
            let value = signal.extract(word);
            if !signal.in_range(value) {
                return Err(DecodeError::OutOfRange {
                    kind,
                    signal: signal.name,
                    raw: value,
                });
            }
            // Capacity is the largest signal count: cannot fail.
            let _ = raw.push(value);
        }
        // `classify` returns a node for exactly the per-node kinds.
        let message = match kind {
            MessageKind::Nmt => Some(Message::Nmt(NmtCommand::from_raw(&raw)?)),
            MessageKind::Sync => Some(Message::Sync(crate::sync::counter_from_raw(
                kind,
                "counter",
                raw.first().copied().unwrap_or(0),
            )?)),
            MessageKind::Emergency => {
                let e = Emergency::from_raw(&raw)?;
                node.map(|n| Message::Emergency(n, e))
            }
            MessageKind::Sample => {
                let s = NodeSample::from_raw(&raw)?;
                node.map(|n| Message::Sample(n, s))
            }
            MessageKind::Setpoint => {
                let s = NodeSetpoint::from_raw(&raw)?;
                node.map(|n| Message::Setpoint(n, s))
            }
            MessageKind::Heartbeat => {
                let h = Heartbeat::from_raw(&raw)?;
                node.map(|n| Message::Heartbeat(n, h))
            }
            MessageKind::SdoResponse => {
                node.map(|n| Message::SdoResponse(n, SdoFrame::from_raw(&raw)))
            }
            MessageKind::SdoRequest => {
                node.map(|n| Message::SdoRequest(n, SdoFrame::from_raw(&raw)))
            }
        };
        message.ok_or(DecodeError::UnknownId {
            id: u32::from(kind.cob_base()),
            extended: false,
        })
    }
}

impl MessageKind {
    fn cob_id_or_base(self, node: Option<NodeId>) -> u16 {
        node.map_or(self.cob_base(), |n| self.cob_id(n))
    }
}
