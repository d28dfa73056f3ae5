//! Who may transmit on each identifier: the one owner every identifier has.
//!
//! CAN carries no sender, so ownership is the protocol's only handle on a
//! foreign transmitter. The host owns NMT, SYNC, every SETPOINT_n and every
//! SDO request SDO_RX_n; node n owns EMCY_n, SAMPLE_n, its SDO responses
//! SDO_TX_n and HEARTBEAT_n. A CAN controller does not receive
//! the frames it sends itself (unless loopback is switched on), so a frame an
//! owner receives on one of its own identifiers came from another transmitter.

use embedded_can::Id;

use crate::kind::MessageKind;
use crate::node_id::NodeId;

/// The transmitter that owns an identifier.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Owner {
    /// The host: NMT, SYNC, SETPOINT_n, SDO_RX_n.
    Host,
    /// A driver node: its EMCY_n, SAMPLE_n, SDO_TX_n and HEARTBEAT_n.
    Node(NodeId),
}

impl MessageKind {
    /// The owner of this kind's identifier for `node` (ignored for broadcasts).
    pub const fn owner(self, node: NodeId) -> Owner {
        match self {
            MessageKind::Nmt
            | MessageKind::Sync
            | MessageKind::Setpoint
            | MessageKind::SdoRequest => Owner::Host,
            MessageKind::Emergency
            | MessageKind::Sample
            | MessageKind::SdoResponse
            | MessageKind::Heartbeat => Owner::Node(node),
        }
    }
}

impl Owner {
    /// The owner of identifier `id`, or `None` for one outside the protocol
    /// (an extended identifier, a node id outside 1..=16, another function code).
    pub fn of(id: Id) -> Option<Owner> {
        let (kind, node) = MessageKind::classify(id).ok()?;
        Some(match node {
            Some(n) => kind.owner(n),
            None => Owner::Host,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::{ExtendedId, StandardId};

    fn owner(raw: u16) -> Option<Owner> {
        Owner::of(Id::Standard(StandardId::new(raw).unwrap()))
    }

    #[test]
    fn the_host_owns_nmt_sync_setpoints_and_sdo_requests_and_each_node_its_own_four() {
        assert_eq!(owner(0x000), Some(Owner::Host));
        assert_eq!(owner(0x080), Some(Owner::Host));
        for n in NodeId::all() {
            let raw = u16::from(n.get());
            assert_eq!(owner(0x200 + raw), Some(Owner::Host));
            assert_eq!(owner(0x600 + raw), Some(Owner::Host));
            for base in [0x080, 0x180, 0x580, 0x700] {
                assert_eq!(owner(base + raw), Some(Owner::Node(n)), "{:#x}", base + raw);
            }
        }
    }

    #[test]
    fn identifiers_outside_the_protocol_have_no_owner() {
        let owned = (0..0x800u16).filter(|raw| owner(*raw).is_some()).count();
        // NMT, SYNC and six identifiers for each of the 16 nodes.
        assert_eq!(owned, 2 + 6 * 16);
        for raw in [0x100, 0x191, 0x211, 0x580, 0x591, 0x600, 0x611, 0x7FF] {
            assert_eq!(owner(raw), None);
        }
        let ext = Id::Extended(ExtendedId::new(0x080).unwrap());
        assert_eq!(Owner::of(ext), None);
    }
}
