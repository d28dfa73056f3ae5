//! The host's side of the bus: a [`Session`] over a [`Link`] (the built-in
//! simulated rig or SocketCAN) that sends SYNC, collects the nodes' samples,
//! supervises them and sends NMT; the SDO client; and the CAN tools
//! (candump reading and decoding, the bus-load budget, object-dictionary
//! values as typed and shown).

pub mod busload_report;
pub mod candump;
pub mod decode;
pub mod flash;
pub mod lss_client;
pub mod od_values;
pub mod sdo_client;
mod session;

pub use session::*;
