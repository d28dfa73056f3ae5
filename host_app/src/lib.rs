//! pamrig's host application.
//!
//! The host runs the task-space half of the controller, supervises the driver
//! nodes over CAN and shows the rig in a desktop GUI. So far this crate holds
//! the CAN tools: decoding candump captures and computing the bus load.

pub mod busload_report;
pub mod candump;
pub mod control;
pub mod decode;
pub mod gui;
pub mod live;
pub mod runner;
pub mod session;
