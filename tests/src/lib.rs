//! Cross-crate test suites of pamrig, and the helpers they share.
//!
//! The suites live in `tests/tests/`; this library holds what several of them
//! use: proptest strategies for every protocol message, and the comparison
//! of the node replay's event streams from two builds.

pub mod arb;
pub mod replay_compare;
