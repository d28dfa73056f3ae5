//! The rig's nodes on LSS (CiA 305): their serial numbers, starting them
//! without node ids, and the bit rate each one runs on.
//!
//! Each simulated node's serial (0x1018:4, the last part of its LSS
//! address) is drawn from the plant file's seed, as a board's comes from
//! its chip: the same seed gives the same serials, another seed others.
//!
//! A node's bit rate can be changed by LSS ("activate bit timing"). The
//! virtual bus has one bit rate, [`Rig::bus_bit_rate_index`] (1 Mbit/s
//! unless set); a node on another one neither hears the bus nor is heard,
//! as a real node would see only error frames, until the bus is switched
//! to its rate too.

use pamrig_node_fw::node::{DEFAULT_BIT_RATE_INDEX, Node};
use pamrig_protocol::embedded_can::Frame as _;
use pamrig_protocol::lss::AddressPart;
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

use super::Rig;

/// The serials of the rig's three nodes for a plant file's `seed`.
pub fn node_serials(seed: u64) -> [u32; 3] {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x155E_0000);
    [rng.next_u32(), rng.next_u32(), rng.next_u32()]
}

/// The serial of a node.
pub(super) fn serial_of(node: &Node) -> u32 {
    node.lss().address().part(AddressPart::Serial)
}

impl Rig {
    /// Powers the three nodes up again without node ids (a board with its
    /// jumpers open): each waits in LSS until it is given an id, unless its
    /// storage ([`Rig::with_storage`]) holds one LSS stored. They keep their
    /// serials and settings. Meant for before the host starts; it holds
    /// from now on, for the storage too.
    pub fn unconfigure_nodes(&mut self) {
        self.unconfigured = true;
        for i in 0..self.nodes.len() {
            self.power_up(i);
        }
    }

    /// Powers node `i` up as the rig is configured: its serial, its id
    /// (none when [`Rig::unconfigure_nodes`] was called), its storage.
    pub(super) fn power_up(&mut self, i: usize) {
        let (Some(node), Some(edge)) = (self.nodes.get_mut(i), self.valve_edge_us.get_mut(i))
        else {
            return;
        };
        let config = *node.config();
        let serial = serial_of(node);
        let configured = (!self.unconfigured).then_some(config.node_id);
        let booted = match self.storage.as_mut().and_then(|s| s.get_mut(i)) {
            Some(storage) => Node::boot_lss(config, configured, storage),
            None if self.unconfigured => Node::unconfigured(config),
            None => Node::new(config),
        };
        *node = booted.with_serial(serial);
        *edge = 0;
    }

    /// The standard-table bit-rate index of the virtual bus (0: 1 Mbit/s).
    pub fn bus_bit_rate_index(&self) -> u8 {
        self.bus_bit_rate
    }

    /// Switches the virtual bus to a standard-table bit rate (as the host
    /// does after an LSS "activate bit timing"): the nodes on another rate
    /// are off the bus from now on.
    pub fn set_bus_bit_rate_index(&mut self, index: u8) {
        self.bus_bit_rate = index;
    }

    /// Whether node `i` runs on the bus's bit rate (else it hears nothing
    /// and nothing it sends gets through).
    pub(super) fn on_bus_rate(&self, i: usize) -> bool {
        self.nodes
            .get(i)
            .is_some_and(|n| n.bit_rate_index() == self.bus_bit_rate)
    }

    /// Sends node `i`'s LSS responses on its port (0x7E4); those of a node
    /// off the bus's bit rate are lost.
    pub(super) fn flush_lss(&mut self, i: usize) -> Result<(), super::TransportError> {
        let on_bus = self.on_bus_rate(i);
        let Some(node) = self.nodes.get_mut(i) else {
            return Ok(());
        };
        // A switch of bit rate is the node's own: the rig only compares rates.
        node.take_bit_rate_switch();
        node.take_new_node_id();
        while let Some(data) = self.nodes.get_mut(i).and_then(Node::pop_lss_response) {
            let frame = pamrig_node_fw::node::lss_response_id()
                .and_then(|id| socketcan::CanFrame::new(id, &data));
            let (true, Some(frame)) = (on_bus, frame) else {
                continue;
            };
            // Sent as the node's other frames are: the tap sees it go out.
            self.report(
                i,
                super::NodeInput::Sent {
                    now_us: super::micros(self.plant.time_s()),
                    id: frame.id(),
                    data: frame.data(),
                },
            );
            if let Some(port) = self.ports.get_mut(i) {
                port.send(&socketcan::CanAnyFrame::from(frame))?;
            }
        }
        Ok(())
    }
}

/// The bit-rate index of a node that LSS never changed.
pub(super) const DEFAULT_BUS_BIT_RATE: u8 = DEFAULT_BIT_RATE_INDEX;
