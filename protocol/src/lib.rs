//! pamrig's CAN wire protocol.
//!
//! The host and the three muscle driver nodes talk with the messages of this
//! crate. Identifiers follow the CiA 301 (CANopen) predefined connection set,
//! so generic tools label the traffic; every value is a fixed-point signal
//! with a stated unit, resolution and range; `pamrig.dbc` beside this crate
//! describes every frame for cantools, SavvyCAN or Foxglove.
//!
//! The crate is `no_std`, allocates nothing and is generic over
//! [`embedded_can::Frame`], so the same code runs on socketcan, on an MCU's
//! CAN driver and on an in-memory bus.
//!
//! | message | COB-ID | length | content |
//! |---|---|---|---|
//! | [`NmtCommand`] | `0x000` | 2 | command specifier, node id (0 = all) |
//! | SYNC ([`SyncCounter`]) | `0x080` | 1 | counter 1..=240 |
//! | [`Emergency`] | `0x080 + n` | 8 | error code, error register, 5 bytes node data |
//! | [`NodeSample`] | `0x180 + n` | 8 | contraction, pressure, duty command, SYNC counter, flags |
//! | [`NodeSetpoint`] | `0x200 + n` | 8 | p_d, ṗ_dc, coupling f_tᵀz2, SYNC counter, mode |
//! | [`SdoResponse`] | `0x580 + n` | 8 | CiA 301 SDO, server → client ([`sdo`]) |
//! | [`SdoRequest`] | `0x600 + n` | 8 | CiA 301 SDO, client → server |
//! | [`Heartbeat`] | `0x700 + n` | 2 | NMT state, protocol version |
//!
//! Encoding saturates a value outside its range and says so in
//! [`Encoded::saturated`]; decoding refuses an unknown identifier, a wrong
//! length, reserved bits and out-of-range values with a [`DecodeError`], and
//! never panics. The object dictionary every node serves over SDO is the
//! one table of [`od`].
//!
//! ```
//! use pamrig_protocol::{MemFrame, Message, NodeId, NodeSetpoint, SetpointMode, SyncCounter};
//! let node = NodeId::new(2).unwrap();
//! let setpoint = NodeSetpoint {
//!     p_d_pa: 250_000.0,
//!     p_dot_dc_pa_s: 1.2e4,
//!     coupling_m3_s: -2.0e-4,
//!     sync: SyncCounter::FIRST,
//!     mode: SetpointMode::Control,
//! };
//! let encoded = Message::Setpoint(node, setpoint).encode::<MemFrame>().unwrap();
//! assert!(encoded.saturated.is_empty());
//! let decoded = Message::decode(&encoded.frame).unwrap();
//! assert_eq!(decoded.dbc_name().as_str(), "SETPOINT_2");
//! ```
#![no_std]

pub mod busload;
pub mod eds;
mod emcy;
mod error;
mod heartbeat;
pub mod image;
mod kind;
pub mod lss;
mod mem_frame;
mod message;
mod nmt;
mod node_id;
pub mod od;
mod owner;
mod sample;
pub mod sdo;
mod setpoint;
mod signal;
mod sync;
mod sync_counter;

pub use emcy::{Emergency, ErrorCode, ErrorRegister};
pub use error::{DecodeError, EncodeError};
pub use heartbeat::{Heartbeat, PROTOCOL_VERSION};
pub use kind::MessageKind;
pub use mem_frame::MemFrame;
pub use message::{Encoded, Message, Payload, Saturation};
pub use nmt::{NmtCommand, NmtCommandSpecifier, NmtState, NmtTarget};
pub use node_id::NodeId;
pub use owner::Owner;
pub use sample::{NodeSample, StatusFlags};
pub use sdo::{AbortCode, SdoFrame, SdoRequest, SdoResponse};
pub use setpoint::{MAX_SETPOINT_PA, NodeSetpoint, SetpointMode};
pub use signal::{Quantized, Signal, SignalValue, SignalValues};
pub use sync_counter::SyncCounter;

/// Re-export, so every crate names the same `embedded-can`.
pub use embedded_can;
