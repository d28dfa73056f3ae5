//! The hardware-independent half of a board's firmware image.
//!
//! A board crate (the NUCLEO-G474RE image in `node_fw/board-g474`) is glue
//! between [`hal::service`](crate::hal::service) and its HAL. What that
//! glue decides without touching a register lives here, so the host's
//! tests cover it: transducer scaling and range checks, the ADC
//! oversampler's settings, the CAN acceptance filters derived from
//! [`Node::accepts`](crate::node::Node::accepts), the bus-off policy, the
//! node id from jumpers and the main loop's timing statistics.

pub mod bus_off;
pub mod can_filter;
pub mod loop_timing;
pub mod node_id;
pub mod transducer;
