//! The protocol's message kinds and their CiA 301 identifier layout.

use core::fmt;

use embedded_can::Id;

use crate::error::DecodeError;
use crate::node_id::NodeId;
use crate::signal::Signal;

/// The eight kinds of message on the bus.
///
/// Identifiers follow the CiA 301 predefined connection set, so generic
/// CANopen tools label the traffic correctly:
///
/// | kind | COB-ID | direction | length |
/// |---|---|---|---|
/// | [`Nmt`](MessageKind::Nmt) | `0x000` | host → nodes | 2 |
/// | [`Sync`](MessageKind::Sync) | `0x080` | host → nodes | 1 |
/// | [`Emergency`](MessageKind::Emergency) | `0x080 + node` | node → host | 8 |
/// | [`Sample`](MessageKind::Sample) (TPDO1) | `0x180 + node` | node → host | 8 |
/// | [`Setpoint`](MessageKind::Setpoint) (RPDO1) | `0x200 + node` | host → node | 8 |
/// | [`SdoResponse`](MessageKind::SdoResponse) (TSDO) | `0x580 + node` | node → host | 8 |
/// | [`SdoRequest`](MessageKind::SdoRequest) (RSDO) | `0x600 + node` | host → node | 8 |
/// | [`Heartbeat`](MessageKind::Heartbeat) | `0x700 + node` | node → host | 2 |
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MessageKind {
    /// NMT node control.
    Nmt,
    /// SYNC with counter.
    Sync,
    /// Emergency (EMCY).
    Emergency,
    /// Node sample, sent in answer to each SYNC.
    Sample,
    /// Host setpoint for one node.
    Setpoint,
    /// SDO response from a node's SDO server.
    SdoResponse,
    /// SDO request to a node's SDO server.
    SdoRequest,
    /// Heartbeat, including the boot-up message.
    Heartbeat,
}

impl MessageKind {
    /// Every kind, in identifier order.
    pub const ALL: [MessageKind; 8] = [
        MessageKind::Nmt,
        MessageKind::Sync,
        MessageKind::Emergency,
        MessageKind::Sample,
        MessageKind::Setpoint,
        MessageKind::SdoResponse,
        MessageKind::SdoRequest,
        MessageKind::Heartbeat,
    ];

    /// The identifier base: the COB-ID itself for broadcasts, or the function
    /// code to which the node id is added.
    pub const fn cob_base(self) -> u16 {
        match self {
            MessageKind::Nmt => 0x000,
            MessageKind::Sync | MessageKind::Emergency => 0x080,
            MessageKind::Sample => 0x180,
            MessageKind::Setpoint => 0x200,
            MessageKind::SdoResponse => 0x580,
            MessageKind::SdoRequest => 0x600,
            MessageKind::Heartbeat => 0x700,
        }
    }

    /// Whether each node has its own identifier for this kind.
    pub const fn per_node(self) -> bool {
        !matches!(self, MessageKind::Nmt | MessageKind::Sync)
    }

    /// The COB-ID of this kind for `node` (ignored for broadcasts).
    pub const fn cob_id(self, node: NodeId) -> u16 {
        if self.per_node() {
            self.cob_base() + node.get() as u16
        } else {
            self.cob_base()
        }
    }

    /// Fixed payload length in bytes.
    pub const fn payload_len(self) -> u8 {
        match self {
            MessageKind::Sync => 1,
            MessageKind::Nmt | MessageKind::Heartbeat => 2,
            MessageKind::Emergency
            | MessageKind::Sample
            | MessageKind::Setpoint
            | MessageKind::SdoResponse
            | MessageKind::SdoRequest => 8,
        }
    }

    /// Name in the DBC; per-node messages append `_<node id>` to it.
    pub const fn dbc_prefix(self) -> &'static str {
        match self {
            MessageKind::Nmt => "NMT",
            MessageKind::Sync => "SYNC",
            MessageKind::Emergency => "EMCY",
            MessageKind::Sample => "SAMPLE",
            MessageKind::Setpoint => "SETPOINT",
            MessageKind::SdoResponse => "SDO_TX",
            MessageKind::SdoRequest => "SDO_RX",
            MessageKind::Heartbeat => "HEARTBEAT",
        }
    }

    /// The signals of this kind, in payload order.
    pub const fn signals(self) -> &'static [Signal] {
        match self {
            MessageKind::Nmt => &crate::nmt::NMT_SIGNALS,
            MessageKind::Sync => &crate::sync::SYNC_SIGNALS,
            MessageKind::Emergency => &crate::emcy::EMCY_SIGNALS,
            MessageKind::Sample => &crate::sample::SAMPLE_SIGNALS,
            MessageKind::Setpoint => &crate::setpoint::SETPOINT_SIGNALS,
            MessageKind::SdoResponse | MessageKind::SdoRequest => &crate::sdo::SDO_SIGNALS,
            MessageKind::Heartbeat => &crate::heartbeat::HEARTBEAT_SIGNALS,
        }
    }

    /// Payload bits the protocol reserves; a frame with any of them set is refused.
    pub const fn reserved_mask(self) -> u64 {
        match self {
            MessageKind::Emergency => crate::emcy::EMCY_RESERVED,
            MessageKind::Sample => crate::sample::SAMPLE_RESERVED,
            MessageKind::Setpoint => crate::setpoint::SETPOINT_RESERVED,
            MessageKind::Nmt
            | MessageKind::Sync
            | MessageKind::Heartbeat
            | MessageKind::SdoResponse
            | MessageKind::SdoRequest => 0,
        }
    }

    /// Classifies an identifier: which kind, and for per-node kinds which node.
    pub fn classify(id: Id) -> Result<(MessageKind, Option<NodeId>), DecodeError> {
        let raw = match id {
            Id::Standard(s) => s.as_raw(),
            Id::Extended(e) => {
                return Err(DecodeError::UnknownId {
                    id: e.as_raw(),
                    extended: true,
                });
            }
        };
        let unknown = DecodeError::UnknownId {
            id: u32::from(raw),
            extended: false,
        };
        match raw {
            0x000 => Ok((MessageKind::Nmt, None)),
            0x080 => Ok((MessageKind::Sync, None)),
            _ => {
                let base = raw & !0x7F;
                let node = NodeId::new((raw & 0x7F) as u8).ok_or(unknown)?;
                let kind = match base {
                    0x080 => MessageKind::Emergency,
                    0x180 => MessageKind::Sample,
                    0x200 => MessageKind::Setpoint,
                    0x580 => MessageKind::SdoResponse,
                    0x600 => MessageKind::SdoRequest,
                    0x700 => MessageKind::Heartbeat,
                    _ => return Err(unknown),
                };
                Ok((kind, Some(node)))
            }
        }
    }
}

impl fmt::Display for MessageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.dbc_prefix())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::{ExtendedId, StandardId};

    fn std_id(raw: u16) -> Id {
        Id::Standard(StandardId::new(raw).unwrap())
    }

    #[test]
    fn every_kind_and_node_round_trips_through_its_cob_id() {
        for kind in MessageKind::ALL {
            for node in NodeId::all() {
                let (k, n) = MessageKind::classify(std_id(kind.cob_id(node))).unwrap();
                assert_eq!(k, kind);
                assert_eq!(n, kind.per_node().then_some(node));
            }
        }
    }

    #[test]
    fn identifiers_of_node_zero_and_nodes_above_16_are_unknown() {
        for raw in [
            0x180, 0x191, 0x200, 0x27F, 0x580, 0x611, 0x700, 0x711, 0x100, 0x7FF,
        ] {
            assert!(matches!(
                MessageKind::classify(std_id(raw)),
                Err(DecodeError::UnknownId { .. })
            ));
        }
        let ext = Id::Extended(ExtendedId::new(0x181).unwrap());
        assert_eq!(
            MessageKind::classify(ext),
            Err(DecodeError::UnknownId {
                id: 0x181,
                extended: true
            })
        );
    }

    #[test]
    fn signals_fit_their_payload_and_do_not_overlap() {
        for kind in MessageKind::ALL {
            let mut used = kind.reserved_mask();
            for s in kind.signals() {
                assert!(s.start_bit as u32 + s.bits as u32 <= kind.payload_len() as u32 * 8);
                assert_eq!(
                    used & s.mask() & !kind.reserved_mask(),
                    0,
                    "{kind} {}",
                    s.name
                );
                used |= s.mask();
            }
        }
    }
}
