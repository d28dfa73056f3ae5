//! The node's side of LSS (CiA 305): its LSS address, waiting without a
//! node id, and what "store configuration" keeps.
//!
//! A node with no node id (the board's jumpers open, a simulated node
//! configured without one, and no id stored by LSS) waits: it sends no
//! boot-up and no heartbeat, leaves its valves closed and answers nothing
//! but the LSS master (0x7E5), on 0x7E4. When the master gives it an id
//! and switches it back to waiting, it boots with that id: a boot-up
//! message at once, then heartbeats, as after power-up.
//!
//! "Store configuration" keeps the id and the bit rate in the node's
//! settings pages ([`crate::storage`]) and they are used at the next
//! power-up, unless the node was configured with an id of its own (the
//! jumpers, which win).

use pamrig_protocol::NodeId;
use pamrig_protocol::embedded_can::{Id, StandardId};
use pamrig_protocol::lss::{LSS_MASTER_ID, LssAddress, UNCONFIGURED};

use super::Node;
use crate::lss::{LssAction, LssSlave, LssStore, LssStoreError};

/// The standard-table bit-rate index of 1 Mbit/s, the rig's bit rate.
pub const DEFAULT_BIT_RATE_INDEX: u8 = 0;

/// What "store configuration" stored: the id and the bit rate the node
/// boots with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LssRecord {
    /// The node id, `None` for "unconfigured" (0xFF).
    pub node_id: Option<NodeId>,
    /// The CiA 305 standard-table bit-rate index.
    pub bit_rate_index: u8,
}

/// A request to switch the CAN controller's bit rate, from "activate bit
/// timing".
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BitRateSwitch {
    /// The standard-table index.
    pub index: u8,
    /// CiA 305's switch delay, ms: stop sending, wait this long, switch,
    /// wait this long again, then go on.
    pub delay_ms: u16,
}

/// The LSS address of a pamrig node with `serial` (the identity object's
/// four values).
pub fn lss_address(serial: u32) -> LssAddress {
    pamrig_protocol::lss::node_address(serial)
}

/// The serial number of a board from the STM32's 96-bit unique id, its 12
/// bytes as they lie in memory (UID[31:0] first, little-endian, as
/// `embassy_stm32::uid::uid` reads them): their CRC-32, which tells apart
/// ids that differ in any bit (lot, wafer, x-y position on the wafer) and
/// spreads them over the 32 bits the identity object has.
pub fn serial_from_uid(uid: [u8; 12]) -> u32 {
    crate::storage::crc32(&uid)
}

/// Whether `id` is the LSS master's identifier.
pub(crate) fn is_lss_request(id: Id) -> bool {
    matches!(id, Id::Standard(s) if s.as_raw() == LSS_MASTER_ID)
}

/// The identifier of the slaves' responses.
pub fn lss_response_id() -> Option<StandardId> {
    StandardId::new(pamrig_protocol::lss::LSS_SLAVE_ID)
}

/// "Store configuration" as the node does it: taken now, written to the
/// settings pages by the next [`Node::service_storage`].
#[derive(Default)]
struct Pending(Option<(u8, u8)>);

impl LssStore for Pending {
    fn store(&mut self, node_id: u8, bit_rate_index: u8) -> Result<(), LssStoreError> {
        self.0 = Some((node_id, bit_rate_index));
        Ok(())
    }
}

impl Node {
    /// A node that has just powered up without a node id: it waits in LSS
    /// until the master gives it one. `config.node_id` is not used until
    /// then.
    pub fn unconfigured(config: crate::config::NodeConfig) -> Self {
        let mut node = Node::new(config);
        node.lss = LssSlave::new(node.lss.address(), None, node.bit_rate_index);
        node.waiting = true;
        node
    }

    /// The same node with the serial number `serial` (0x1018:4, and the
    /// last part of its LSS address).
    pub fn with_serial(mut self, serial: u32) -> Self {
        self.lss = LssSlave::new(lss_address(serial), self.node_id(), self.bit_rate_index);
        self
    }

    /// The same node on the standard-table bit rate `index` (the one stored
    /// by LSS, read at power-up).
    pub fn with_bit_rate_index(mut self, index: u8) -> Self {
        self.bit_rate_index = index;
        self.lss = LssSlave::new(self.lss.address(), self.node_id(), index);
        self
    }

    /// Its node id; `None` while it waits in LSS for one.
    pub fn node_id(&self) -> Option<NodeId> {
        (!self.waiting).then_some(self.config.node_id)
    }

    /// Whether it waits in LSS for a node id.
    pub fn is_waiting_for_id(&self) -> bool {
        self.waiting
    }

    /// Its LSS slave (address and state).
    pub fn lss(&self) -> &LssSlave {
        &self.lss
    }

    /// What LSS stored last (read from the settings pages at power-up, or
    /// stored since).
    pub fn lss_record(&self) -> Option<LssRecord> {
        self.lss_record
    }

    pub(crate) fn set_lss_record(&mut self, record: Option<LssRecord>) {
        self.lss_record = record;
    }

    /// The standard-table bit-rate index it runs on.
    pub fn bit_rate_index(&self) -> u8 {
        self.bit_rate_index
    }

    /// A bit-rate switch the CAN controller must make, once.
    pub fn take_bit_rate_switch(&mut self) -> Option<BitRateSwitch> {
        self.bit_rate_switch.take()
    }

    /// Whether the node took a node id from LSS since the last call (a HAL
    /// whose acceptance filters were set for the old id sets them again).
    pub fn take_new_node_id(&mut self) -> bool {
        core::mem::take(&mut self.took_node_id)
    }

    /// The next LSS response to send on 0x7E4, removed from the queue.
    pub fn pop_lss_response(&mut self) -> Option<[u8; 8]> {
        self.lss_tx.pop_front()
    }

    /// The next LSS response to send, left in the queue.
    pub fn peek_lss_response(&self) -> Option<[u8; 8]> {
        self.lss_tx.front().copied()
    }

    /// One request of the LSS master.
    pub(crate) fn on_lss(&mut self, data: &[u8], now_us: u64) {
        let mut pending = Pending::default();
        let (response, action) = self.lss.handle(data, &mut pending);
        if let Some((id, bit_rate_index)) = pending.0 {
            self.lss_record = Some(LssRecord {
                node_id: if id == UNCONFIGURED {
                    None
                } else {
                    NodeId::new(id)
                },
                bit_rate_index,
            });
            self.save_requested = true;
        }
        if let Some(r) = response
            && self.lss_tx.push_back(r.encode()).is_err()
        {
            self.tx_dropped = self.tx_dropped.saturating_add(1);
        }
        match action {
            Some(LssAction::TakeNodeId(id)) if self.waiting => self.take_node_id(id, now_us),
            Some(LssAction::TakeNodeId(_)) | None => {}
            Some(LssAction::SwitchBitRate { index, delay_ms }) => {
                self.bit_rate_index = index;
                self.bit_rate_switch = Some(BitRateSwitch { index, delay_ms });
            }
        }
    }

    /// Leaves LSS waiting with `id`: the node resets as after power-up
    /// with it and sends its boot-up at once (CiA 305: the new id takes
    /// effect by a reset of communication).
    fn take_node_id(&mut self, id: NodeId, now_us: u64) {
        self.stored.node_id = id;
        self.factory.node_id = id;
        self.config.node_id = id;
        self.waiting = false;
        self.took_node_id = true;
        self.reset_application();
        self.heartbeat(now_us);
    }
}
