//! Heartbeat: each node's periodic "alive, in this state" (and its boot-up message).

use crate::error::DecodeError;
use crate::kind::MessageKind;
use crate::nmt::NmtState;
use crate::signal::Signal;

/// Version of this wire protocol; a node reports it in every heartbeat.
///
/// Bump it whenever a layout, scale, range or meaning of any message changes.
///
/// | version | change |
/// |---|---|
/// | 1 | first version; the sample's `duty` was the duty the PWM applied in its current period |
/// | 2 | the sample carries the pressure loop's duty command `duty_cmd` instead (same bits and scale) |
pub const PROTOCOL_VERSION: u8 = 2;

pub(crate) const HEARTBEAT_SIGNALS: [Signal; 2] = [
    Signal {
        name: "nmt_state",
        unit: "",
        start_bit: 0,
        bits: 8,
        signed: false,
        scale: 1.0,
        offset: 0.0,
        raw_min: 0,
        raw_max: 0x7F,
    },
    Signal {
        name: "protocol_version",
        unit: "",
        start_bit: 8,
        bits: 8,
        signed: false,
        scale: 1.0,
        offset: 0.0,
        raw_min: 0,
        raw_max: 0xFF,
    },
];

/// A heartbeat (COB-ID `0x700 + node`).
///
/// Byte 0 is the CiA 301 NMT state, so CANopen tools read it as usual; byte 1
/// carries the node's [`PROTOCOL_VERSION`]. The boot-up message is the
/// heartbeat with state [`NmtState::BootUp`], so the host learns a node's
/// protocol version the moment it appears (and again if it is reflashed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Heartbeat {
    /// The node's NMT state.
    pub state: NmtState,
    /// The protocol version the node speaks.
    pub protocol_version: u8,
}

impl Heartbeat {
    /// The heartbeat of a node speaking this crate's protocol version.
    pub const fn new(state: NmtState) -> Self {
        Self {
            state,
            protocol_version: PROTOCOL_VERSION,
        }
    }

    /// Whether this is the boot-up message.
    pub fn is_boot_up(&self) -> bool {
        self.state == NmtState::BootUp
    }

    pub(crate) fn to_raw(self) -> [i64; 2] {
        [
            i64::from(self.state as u8),
            i64::from(self.protocol_version),
        ]
    }

    pub(crate) fn from_raw(raw: &[i64]) -> Result<Self, DecodeError> {
        let [state, version] = crate::message::fields::<2>(raw);
        let state = NmtState::from_raw(state as u8).ok_or(DecodeError::OutOfRange {
            kind: MessageKind::Heartbeat,
            signal: "nmt_state",
            raw: state,
        })?;
        Ok(Self {
            state,
            protocol_version: version as u8,
        })
    }
}
