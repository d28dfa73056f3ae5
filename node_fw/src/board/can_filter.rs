//! CAN acceptance filters derived from a node's acceptance predicate.
//!
//! [`Node::accepts`](crate::node::Node::accepts) says which frames are the
//! node's business. A controller with filter elements (the STM32's FDCAN has
//! 28 standard ones, each matching one or two identifiers) can drop the rest
//! in hardware, so a busy bus does not wake the firmware for every frame.
//! The plan is computed by asking the predicate about every one of the 2048
//! standard identifiers, so it cannot drift from the node's logic. Extended
//! identifiers are rejected as a whole: the protocol uses none, and 2²⁹
//! identifiers cannot be enumerated at boot (`Node::accepts` refuses every
//! extended identifier by construction). Whatever the hardware lets
//! through, [`Node::on_frame`](crate::node::Node::on_frame) checks again.

use heapless::Vec;
use pamrig_protocol::embedded_can::{Id, StandardId};

/// The highest standard identifier.
const STANDARD_ID_MAX: u16 = 0x7FF;

/// Which standard identifiers the hardware passes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FilterPlan<const N: usize> {
    /// Exactly these identifiers, in ascending order.
    Only(Vec<StandardId, N>),
    /// More identifiers than `N`: all standard frames pass and the node's
    /// software check does the filtering.
    AllStandard,
}

impl<const N: usize> FilterPlan<N> {
    /// The plan for `accepts`: every standard identifier it accepts, if
    /// they are at most `N`.
    pub fn from_predicate(accepts: impl Fn(Id) -> bool) -> Self {
        let mut ids = Vec::new();
        for raw in 0..=STANDARD_ID_MAX {
            let Some(id) = StandardId::new(raw) else {
                continue;
            };
            if accepts(Id::Standard(id)) && ids.push(id).is_err() {
                return Self::AllStandard;
            }
        }
        Self::Only(ids)
    }

    /// Whether a standard identifier passes the plan.
    pub fn passes(&self, id: StandardId) -> bool {
        match self {
            Self::Only(ids) => ids.contains(&id),
            Self::AllStandard => true,
        }
    }

    /// The identifiers in pairs, one pair per dual-identifier filter
    /// element; an odd last identifier is paired with itself. Empty for
    /// [`FilterPlan::AllStandard`].
    pub fn pairs(&self) -> impl Iterator<Item = (StandardId, StandardId)> + '_ {
        let ids: &[StandardId] = match self {
            Self::Only(ids) => ids,
            Self::AllStandard => &[],
        };
        ids.chunks(2).filter_map(|pair| {
            let first = *pair.first()?;
            Some((first, pair.get(1).copied().unwrap_or(first)))
        })
    }
}

#[cfg(test)]
mod tests {
    use pamrig_protocol::{MessageKind, NodeId};

    use super::*;
    use crate::config::NodeConfig;
    use crate::node::Node;

    /// Filter elements of the STM32G4's FDCAN, each with two identifiers.
    const ELEMENTS: usize = 28;

    fn raw(ids: &[StandardId]) -> std::vec::Vec<u16> {
        ids.iter().map(|id| id.as_raw()).collect()
    }

    /// A node takes NMT, SYNC, its setpoint and its SDO requests, the LSS
    /// master's requests, and its own EMCY, SAMPLE, SDO response and
    /// HEARTBEAT identifiers, on which only a foreign transmitter can send.
    #[test]
    fn every_node_passes_its_inputs_and_its_own_identifiers_only() {
        for id in NodeId::all() {
            let node = Node::new(NodeConfig::new(id));
            let plan = FilterPlan::<{ 2 * ELEMENTS }>::from_predicate(|f| node.accepts(f));
            let FilterPlan::Only(ids) = &plan else {
                panic!("node {id:?}: {plan:?}");
            };
            assert_eq!(
                raw(ids),
                [
                    MessageKind::Nmt.cob_base(),
                    MessageKind::Sync.cob_base(),
                    MessageKind::Emergency.cob_id(id),
                    MessageKind::Sample.cob_id(id),
                    MessageKind::Setpoint.cob_id(id),
                    MessageKind::SdoResponse.cob_id(id),
                    MessageKind::SdoRequest.cob_id(id),
                    MessageKind::Heartbeat.cob_id(id),
                    pamrig_protocol::lss::LSS_MASTER_ID,
                ],
                "node {id:?}"
            );
            for raw in 0..=STANDARD_ID_MAX {
                let sid = StandardId::new(raw).unwrap();
                assert_eq!(
                    plan.passes(sid),
                    node.accepts(Id::Standard(sid)),
                    "{raw:#x}"
                );
            }
        }
    }

    #[test]
    fn nodes_refuse_extended_identifiers_even_with_an_accepted_standard_part() {
        use pamrig_protocol::embedded_can::ExtendedId;
        for id in NodeId::all() {
            let node = Node::new(NodeConfig::new(id));
            let accepted = [0x000, 0x080, u32::from(MessageKind::Setpoint.cob_id(id))];
            for low in accepted {
                for high in [0, 1, 0x3FF, 0x3_FFFF] {
                    let raw = (high << 11) | low;
                    let ext = ExtendedId::new(raw).unwrap();
                    assert!(!node.accepts(Id::Extended(ext)), "node {id:?}, {raw:#x}");
                }
            }
        }
    }

    #[test]
    fn pairs_cover_each_identifier_once_and_repeat_an_odd_last_one() {
        let node = Node::new(NodeConfig::new(NodeId::new(2).unwrap()));
        let plan = FilterPlan::<10>::from_predicate(|f| node.accepts(f));
        let pairs: std::vec::Vec<(u16, u16)> = plan
            .pairs()
            .map(|(a, b)| (a.as_raw(), b.as_raw()))
            .collect();
        assert_eq!(
            pairs,
            [
                (0x000, 0x080),
                (0x082, 0x182),
                (0x202, 0x582),
                (0x602, 0x702),
                (0x7E5, 0x7E5)
            ]
        );
        // An odd count repeats the last identifier in its pair.
        let odd = FilterPlan::<8>::from_predicate(
            |id| matches!(id, Id::Standard(s) if [0x001, 0x002, 0x003].contains(&s.as_raw())),
        );
        let pairs: std::vec::Vec<(u16, u16)> =
            odd.pairs().map(|(a, b)| (a.as_raw(), b.as_raw())).collect();
        assert_eq!(pairs, [(0x001, 0x002), (0x003, 0x003)]);
    }

    #[test]
    fn too_many_identifiers_fall_back_to_passing_all_standard_frames() {
        let plan =
            FilterPlan::<4>::from_predicate(|id| matches!(id, Id::Standard(s) if s.as_raw() < 5));
        assert_eq!(plan, FilterPlan::AllStandard);
        assert_eq!(plan.pairs().count(), 0);
        assert!(plan.passes(StandardId::MAX));
        let exact =
            FilterPlan::<5>::from_predicate(|id| matches!(id, Id::Standard(s) if s.as_raw() < 5));
        assert!(matches!(exact, FilterPlan::Only(ref ids) if ids.len() == 5));
    }

    #[test]
    fn a_predicate_that_accepts_nothing_gives_an_empty_plan() {
        let plan = FilterPlan::<4>::from_predicate(|_| false);
        assert_eq!(plan, FilterPlan::Only(Vec::new()));
        assert!(!plan.passes(StandardId::ZERO));
    }
}
