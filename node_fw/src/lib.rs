//! Firmware logic of a pamrig muscle driver node.
//!
//! One node per muscle: it samples the muscle's pressure and length
//! transducers on every SYNC, runs the pressure loop of the paper's Step 2–3
//! at its own rate, drives the fill and exhaust valves by PWM, and follows
//! NMT with a watchdog that latches a safe state. `no_std`, no heap, `f32`
//! arithmetic; the hardware sits behind the traits of [`hal`], so the same
//! code runs on a Cortex-M4F, in unit tests and inside the simulated rig.
#![cfg_attr(not(test), no_std)]

pub mod board;
pub mod config;
pub mod estimator;
pub mod flow;
pub mod hal;
pub mod lss;
pub mod nmt;
pub mod node;
pub mod pressure_loop;
pub mod program;
pub mod pwm;
#[cfg(feature = "replay")]
pub mod replay;
pub mod sdo_server;
pub mod storage;
pub mod update;
pub mod watchdog;

/// The wire protocol version this firmware speaks.
pub const PROTOCOL_VERSION: u8 = pamrig_protocol::PROTOCOL_VERSION;
