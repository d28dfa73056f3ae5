//! The node id from board jumpers, with a configured default.
//!
//! Four jumpers give a binary number, bit 0 first; a fitted jumper is a 1.
//! No jumper fitted (0) means "use the firmware's configured id", so a board
//! without jumpers runs as the image was built; 1 to 15 select that id. An
//! image built with no id of its own (`None`) has a board without jumpers
//! wait in LSS for one ([`crate::node::Node::boot_lss`]).

use pamrig_protocol::NodeId;

/// Jumper inputs read at boot.
pub const JUMPERS: usize = 4;

/// The node id that `fitted` (jumper i fitted, bit i of the id) selects, or
/// `default` when none is fitted (`None`: no id, the node waits in LSS).
pub fn from_jumpers(fitted: [bool; JUMPERS], default: Option<NodeId>) -> Option<NodeId> {
    let value = fitted
        .iter()
        .enumerate()
        .fold(0u8, |acc, (bit, &on)| acc | (u8::from(on) << bit));
    NodeId::new(value).or(default)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_jumper_keeps_the_configured_id() {
        let default = NodeId::new(3);
        assert_eq!(from_jumpers([false; JUMPERS], default), default);
    }

    #[test]
    fn no_jumper_and_no_configured_id_is_none() {
        assert_eq!(from_jumpers([false; JUMPERS], None), None);
        let fitted = [true, false, true, false];
        assert_eq!(from_jumpers(fitted, None), NodeId::new(5));
    }

    #[test]
    fn jumpers_select_ids_one_to_fifteen() {
        let default = NodeId::new(1);
        for value in 1..16u8 {
            let fitted = core::array::from_fn(|bit| value & (1 << bit) != 0);
            assert_eq!(from_jumpers(fitted, default).map(NodeId::get), Some(value));
        }
    }
}
