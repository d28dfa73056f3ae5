//! pamrig's host application.
//!
//! The host runs the task-space half of the controller, supervises the driver
//! nodes over CAN and shows the rig in a desktop GUI: the CAN tools (decoding
//! candump captures, the bus load), the controller, the session and the
//! runner, SYNC pacing on absolute deadlines and real-time scheduling
//! (`pacing`, `rt`), robustness campaigns over drawn plants (`campaign`), the GUI's
//! control loop (`live`) and the GUI (`gui`).

pub mod busload_report;
pub mod calibrate;
pub mod campaign;
pub mod candump;
pub mod control;
pub mod decode;
pub mod fault_log;
pub mod gui;
pub mod live;
pub mod node_cmd;
pub mod nominal_file;
pub mod pacing;
pub mod record;
pub mod replay;
pub mod report;
pub mod rt;
pub mod runner;
pub mod sdo_client;
pub mod session;
pub mod ticks;
