//! The node's LSS slave (CiA 305): how a node with no node id gets one.
//!
//! A node whose jumpers are open (or in its factory state) has no node id:
//! it sends nothing but LSS responses and waits. The master finds it by its
//! LSS address (its identity object, 0x1018, with the serial from the
//! board's unique id), gives it a node id and a bit rate, and has it store
//! them; when the master switches every slave back to waiting, a node that
//! had no id takes the new one and boots with it.
//!
//! [`LssSlave::handle`] takes one request's data and returns the response to
//! send on [`LSS_SLAVE_ID`](pamrig_protocol::lss::LSS_SLAVE_ID), if any, and
//! what the node must do. It keeps no time: the node calls it from its frame
//! handler and owns the storage through [`LssStore`].
//!
//! pamrig's node ids are 1..=16 (the protocol's identifiers leave room for
//! no more), so "configure node id" refuses 17..=127 with CiA 305's "out of
//! range". The bit rates offered are those of the standard table the board's
//! FDCAN timing supports (see [`BIT_RATE_INDEXES`]).

use pamrig_protocol::NodeId;
use pamrig_protocol::lss::{
    AddressPart, IdentifyField, Inquire, LssAddress, LssRequest, LssResponse, UNCONFIGURED,
};

/// The standard-table bit-rate indexes a node accepts: 1 Mbit/s, 500, 250
/// and 125 kbit/s.
pub const BIT_RATE_INDEXES: [u8; 4] = [0, 2, 3, 4];

/// The slave's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LssState {
    /// Answers only what selects or finds it.
    Waiting,
    /// Takes a node id, a bit rate, "store" and "inquire".
    Configuration,
}

/// Where a node keeps what "store configuration" stores.
pub trait LssStore {
    /// Stores the node id ([`UNCONFIGURED`] for none) and bit-rate index the
    /// node boots with. `Err` if the storage could not be written.
    fn store(&mut self, node_id: u8, bit_rate_index: u8) -> Result<(), LssStoreError>;
}

/// The storage could not be written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LssStoreError;

/// What the node does after a request, besides answering.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LssAction {
    /// Take this node id and boot with it (NMT reset communication: a
    /// boot-up on the new id).
    TakeNodeId(NodeId),
    /// Switch the CAN controller to this standard-table bit rate after
    /// `delay_ms`, then wait `delay_ms` again before sending.
    SwitchBitRate {
        /// The standard-table index.
        index: u8,
        /// The switch delay, ms.
        delay_ms: u16,
    },
}

/// The slave: its address and what the master configured.
#[derive(Clone, Copy, Debug)]
pub struct LssSlave {
    address: LssAddress,
    state: LssState,
    active_id: u8,
    pending_id: u8,
    active_bit_rate: u8,
    pending_bit_rate: Option<u8>,
    /// Address parts matched so far by "switch state selective".
    selective: u8,
    /// Fields matched so far by "identify remote slave".
    identify: u8,
    /// The part fastscan compares next, while a scan includes this slave.
    fastscan: Option<AddressPart>,
}

fn is_pamrig_id(id: u8) -> bool {
    NodeId::new(id).is_some()
}

impl LssSlave {
    /// A slave with this address, the node id it runs with (`None`: it has
    /// none and waits) and its bit-rate index.
    pub fn new(address: LssAddress, node_id: Option<NodeId>, bit_rate_index: u8) -> Self {
        let id = node_id.map_or(UNCONFIGURED, NodeId::get);
        Self {
            address,
            state: LssState::Waiting,
            active_id: id,
            pending_id: id,
            active_bit_rate: bit_rate_index,
            pending_bit_rate: None,
            selective: 0,
            identify: 0,
            fastscan: None,
        }
    }

    /// Its state.
    pub fn state(&self) -> LssState {
        self.state
    }

    /// The node id it runs with, if any.
    pub fn node_id(&self) -> Option<NodeId> {
        NodeId::new(self.active_id)
    }

    /// Its LSS address.
    pub fn address(&self) -> LssAddress {
        self.address
    }

    /// Handles one frame's data from the LSS master: the response to send,
    /// and what the node must do. A malformed frame is ignored (CiA 305
    /// slaves do not answer what they do not understand).
    pub fn handle(
        &mut self,
        data: &[u8],
        store: &mut impl LssStore,
    ) -> (Option<LssResponse>, Option<LssAction>) {
        let Ok(request) = LssRequest::decode(data) else {
            return (None, None);
        };
        let configuring = self.state == LssState::Configuration;
        match request {
            LssRequest::SwitchStateGlobal { configuration } => {
                self.selective = 0;
                if configuration {
                    self.state = LssState::Configuration;
                    return (None, None);
                }
                let was = self.state;
                self.state = LssState::Waiting;
                // A node that had no id takes the one configured, and boots.
                if was == LssState::Configuration
                    && self.active_id == UNCONFIGURED
                    && let Some(id) = NodeId::new(self.pending_id)
                {
                    self.active_id = id.get();
                    return (None, Some(LssAction::TakeNodeId(id)));
                }
                (None, None)
            }
            LssRequest::SwitchStateSelective { part, value } => {
                if configuring {
                    return (None, None);
                }
                let matches = self.address.part(part) == value;
                self.selective = match (part as u8 == self.selective, matches) {
                    (true, true) => self.selective + 1,
                    // A vendor id restarts the selection.
                    _ if part == AddressPart::VendorId && matches => 1,
                    _ => 0,
                };
                if self.selective == 4 {
                    self.selective = 0;
                    self.state = LssState::Configuration;
                    return (Some(LssResponse::SwitchStateSelective), None);
                }
                (None, None)
            }
            LssRequest::ConfigureNodeId { node_id } if configuring => {
                let error = if node_id == UNCONFIGURED || is_pamrig_id(node_id) {
                    self.pending_id = node_id;
                    0
                } else {
                    1
                };
                (
                    Some(LssResponse::ConfigureNodeId { error, specific: 0 }),
                    None,
                )
            }
            LssRequest::ConfigureBitTiming { table, index } if configuring => {
                let error = if table == 0 && BIT_RATE_INDEXES.contains(&index) {
                    self.pending_bit_rate = Some(index);
                    0
                } else {
                    1
                };
                (
                    Some(LssResponse::ConfigureBitTiming { error, specific: 0 }),
                    None,
                )
            }
            LssRequest::ActivateBitTiming { delay_ms } if configuring => {
                match self.pending_bit_rate.take() {
                    Some(index) => {
                        self.active_bit_rate = index;
                        (None, Some(LssAction::SwitchBitRate { index, delay_ms }))
                    }
                    None => (None, None),
                }
            }
            LssRequest::StoreConfiguration if configuring => {
                let bit_rate = self.pending_bit_rate.unwrap_or(self.active_bit_rate);
                let error = match store.store(self.pending_id, bit_rate) {
                    Ok(()) => 0,
                    Err(LssStoreError) => 2,
                };
                (
                    Some(LssResponse::StoreConfiguration { error, specific: 0 }),
                    None,
                )
            }
            LssRequest::Inquire(what) if configuring => {
                let value = match what {
                    Inquire::Address(part) => self.address.part(part),
                    Inquire::NodeId => u32::from(self.active_id),
                };
                (Some(LssResponse::Inquired { what, value }), None)
            }
            LssRequest::IdentifyRemoteSlave { field, value } => {
                let a = &self.address;
                let (step, ok) = match field {
                    IdentifyField::VendorId => (0, a.part(AddressPart::VendorId) == value),
                    IdentifyField::ProductCode => (1, a.part(AddressPart::ProductCode) == value),
                    IdentifyField::RevisionLow => (2, a.part(AddressPart::Revision) >= value),
                    IdentifyField::RevisionHigh => (3, a.part(AddressPart::Revision) <= value),
                    IdentifyField::SerialLow => (4, a.part(AddressPart::Serial) >= value),
                    IdentifyField::SerialHigh => (5, a.part(AddressPart::Serial) <= value),
                };
                self.identify = if ok && (step == self.identify || step == 0) {
                    step + 1
                } else {
                    0
                };
                if self.identify == 6 {
                    self.identify = 0;
                    return (Some(LssResponse::IdentifySlave), None);
                }
                (None, None)
            }
            LssRequest::IdentifyNonConfigured => (
                (self.active_id == UNCONFIGURED).then_some(LssResponse::IdentifyNonConfigured),
                None,
            ),
            LssRequest::FastScan {
                id_number,
                bit_checked,
                sub,
                next,
            } => {
                // Only a waiting slave with no node id takes part.
                if configuring || self.active_id != UNCONFIGURED {
                    return (None, None);
                }
                if bit_checked == 0x80 {
                    self.fastscan = Some(AddressPart::VendorId);
                    return (Some(LssResponse::IdentifySlave), None);
                }
                if self.fastscan != Some(sub) {
                    return (None, None);
                }
                let mask = u32::MAX.checked_shl(u32::from(bit_checked)).unwrap_or(0);
                if (self.address.part(sub) ^ id_number) & mask != 0 {
                    return (None, None);
                }
                if bit_checked == 0 {
                    if (next as u8) < (sub as u8) {
                        // The whole address matched: this slave alone.
                        self.fastscan = None;
                        self.state = LssState::Configuration;
                    } else {
                        self.fastscan = Some(next);
                    }
                }
                (Some(LssResponse::IdentifySlave), None)
            }
            // Configuration requests reach a waiting slave too: not for it.
            LssRequest::ConfigureNodeId { .. }
            | LssRequest::ConfigureBitTiming { .. }
            | LssRequest::ActivateBitTiming { .. }
            | LssRequest::StoreConfiguration
            | LssRequest::Inquire(_) => (None, None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pamrig_protocol::lss::fastscan;

    #[derive(Default)]
    struct Stored(Option<(u8, u8)>, bool);

    impl LssStore for Stored {
        fn store(&mut self, node_id: u8, bit_rate_index: u8) -> Result<(), LssStoreError> {
            if self.1 {
                return Err(LssStoreError);
            }
            self.0 = Some((node_id, bit_rate_index));
            Ok(())
        }
    }

    /// A bus of slaves: every request reaches each; the answers merge.
    struct Bus {
        slaves: Vec<(LssSlave, Stored)>,
        actions: Vec<(usize, LssAction)>,
    }

    impl Bus {
        fn new(serials: &[u32]) -> Self {
            Self {
                slaves: serials
                    .iter()
                    .map(|s| {
                        (
                            LssSlave::new(LssAddress::new(0, 1, 2, *s), None, 0),
                            Stored::default(),
                        )
                    })
                    .collect(),
                actions: Vec::new(),
            }
        }

        fn send(&mut self, r: LssRequest) -> Vec<LssResponse> {
            let data = r.encode();
            let mut out = Vec::new();
            for (i, (slave, store)) in self.slaves.iter_mut().enumerate() {
                let (response, action) = slave.handle(&data, store);
                out.extend(response);
                if let Some(a) = action {
                    self.actions.push((i, a));
                }
            }
            out
        }
    }

    fn id(n: u8) -> NodeId {
        NodeId::new(n).unwrap_or_else(|| unreachable!())
    }

    #[test]
    fn fastscan_finds_three_unconfigured_nodes_and_assigns_ids_1_to_3() {
        // Serials as a seeded draw would give them, in no order.
        let serials = [0xC0FF_EE01, 0x1234_5678, 0x8BAD_F00D];
        let mut bus = Bus::new(&serials);
        let mut found = Vec::new();
        for n in 1..=3u8 {
            let address = fastscan::<()>(|r| Ok(bus.send(r).contains(&LssResponse::IdentifySlave)))
                .unwrap_or_default();
            let Some(address) = address else {
                unreachable!("scan {n} found nothing")
            };
            found.push(address.part(AddressPart::Serial));
            // The one found is alone in the configuration state.
            let configuring: Vec<u32> = bus
                .slaves
                .iter()
                .filter(|(s, _)| s.state() == LssState::Configuration)
                .map(|(s, _)| s.address().part(AddressPart::Serial))
                .collect();
            assert_eq!(configuring, [address.part(AddressPart::Serial)]);
            assert_eq!(
                bus.send(LssRequest::ConfigureNodeId { node_id: n }),
                [LssResponse::ConfigureNodeId {
                    error: 0,
                    specific: 0
                }]
            );
            assert_eq!(
                bus.send(LssRequest::StoreConfiguration),
                [LssResponse::StoreConfiguration {
                    error: 0,
                    specific: 0
                }]
            );
            assert!(
                bus.send(LssRequest::SwitchStateGlobal {
                    configuration: false
                })
                .is_empty()
            );
        }
        // The lowest serial first, each found once.
        assert_eq!(found, [0x1234_5678, 0x8BAD_F00D, 0xC0FF_EE01]);
        // Each took its id and stored it.
        let by_serial = |s: u32| serials.iter().position(|x| *x == s).unwrap_or(usize::MAX);
        let expected: Vec<(usize, LssAction)> = found
            .iter()
            .zip(1..)
            .map(|(s, n)| (by_serial(*s), LssAction::TakeNodeId(id(n))))
            .collect();
        assert_eq!(bus.actions, expected);
        for (s, n) in found.iter().zip(1u8..) {
            let (slave, stored) = &bus.slaves[by_serial(*s)];
            assert_eq!(slave.node_id(), Some(id(n)));
            assert_eq!(stored.0, Some((n, 0)));
        }
        // With every node configured, a fourth scan finds nothing.
        let again = fastscan::<()>(|r| Ok(bus.send(r).contains(&LssResponse::IdentifySlave)));
        assert_eq!(again, Ok(None));
    }

    #[test]
    fn selection_by_the_whole_address_then_configuration() {
        let mut bus = Bus::new(&[5, 6]);
        let select = |bus: &mut Bus, serial: u32| {
            let mut last = Vec::new();
            for (part, value) in AddressPart::ALL.into_iter().zip([0, 1, 2, serial]) {
                last = bus.send(LssRequest::SwitchStateSelective { part, value });
            }
            last
        };
        assert_eq!(select(&mut bus, 6), [LssResponse::SwitchStateSelective]);
        assert_eq!(bus.slaves[0].0.state(), LssState::Waiting);
        assert_eq!(bus.slaves[1].0.state(), LssState::Configuration);
        // Inquiries answer in the configuration state only.
        assert_eq!(
            bus.send(LssRequest::Inquire(Inquire::Address(AddressPart::Serial))),
            [LssResponse::Inquired {
                what: Inquire::Address(AddressPart::Serial),
                value: 6
            }]
        );
        assert_eq!(
            bus.send(LssRequest::Inquire(Inquire::NodeId)),
            [LssResponse::Inquired {
                what: Inquire::NodeId,
                value: u32::from(UNCONFIGURED)
            }]
        );
        // Ids beyond pamrig's 16 and unknown bit rates are refused.
        assert_eq!(
            bus.send(LssRequest::ConfigureNodeId { node_id: 17 }),
            [LssResponse::ConfigureNodeId {
                error: 1,
                specific: 0
            }]
        );
        assert_eq!(
            bus.send(LssRequest::ConfigureBitTiming { table: 0, index: 1 }),
            [LssResponse::ConfigureBitTiming {
                error: 1,
                specific: 0
            }]
        );
        assert_eq!(
            bus.send(LssRequest::ConfigureBitTiming { table: 0, index: 3 }),
            [LssResponse::ConfigureBitTiming {
                error: 0,
                specific: 0
            }]
        );
        assert!(
            bus.send(LssRequest::ActivateBitTiming { delay_ms: 50 })
                .is_empty()
        );
        assert_eq!(
            bus.actions,
            [(
                1,
                LssAction::SwitchBitRate {
                    index: 3,
                    delay_ms: 50
                }
            )]
        );
        // A storage that fails says so.
        bus.slaves[1].1.1 = true;
        assert_eq!(
            bus.send(LssRequest::StoreConfiguration),
            [LssResponse::StoreConfiguration {
                error: 2,
                specific: 0
            }]
        );
        // A wrong serial selects nobody.
        bus.send(LssRequest::SwitchStateGlobal {
            configuration: false,
        });
        assert!(select(&mut bus, 7).is_empty());
    }

    #[test]
    fn a_configured_node_stays_out_of_fastscan_but_answers_identify() {
        let mut slave = LssSlave::new(LssAddress::new(0, 1, 2, 9), Some(id(2)), 0);
        let mut store = Stored::default();
        let start = LssRequest::FastScan {
            id_number: 0,
            bit_checked: 0x80,
            sub: AddressPart::VendorId,
            next: AddressPart::VendorId,
        };
        assert_eq!(slave.handle(&start.encode(), &mut store), (None, None));
        assert_eq!(
            slave.handle(&LssRequest::IdentifyNonConfigured.encode(), &mut store),
            (None, None)
        );
        let fields = [
            (IdentifyField::VendorId, 0),
            (IdentifyField::ProductCode, 1),
            (IdentifyField::RevisionLow, 0),
            (IdentifyField::RevisionHigh, 5),
            (IdentifyField::SerialLow, 1),
            (IdentifyField::SerialHigh, 10),
        ];
        let mut last = (None, None);
        for (field, value) in fields {
            last = slave.handle(
                &LssRequest::IdentifyRemoteSlave { field, value }.encode(),
                &mut store,
            );
        }
        assert_eq!(last, (Some(LssResponse::IdentifySlave), None));
        // Garbage is ignored.
        assert_eq!(slave.handle(&[0x51, 1, 2], &mut store), (None, None));
        assert_eq!(slave.state(), LssState::Waiting);
    }
}
