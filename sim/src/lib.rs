//! The simulated pamrig rig.
//!
//! Everything the rig needs to run without hardware: the plant (platform
//! dynamics, muscles, chambers, valves, sensors), its parameter files, fault
//! injection, the spread files campaigns draw plants from, the in-process
//! virtual CAN bus and the transports that host and
//! nodes use, on the virtual bus or on SocketCAN.

pub mod bus;
pub mod checked;
pub mod disturbance;
pub mod dynamics;
pub mod faults;
pub mod firmware;
pub mod force_table;
pub mod host_timing;
pub mod hysteresis;
pub mod io_effects;
pub mod kinematics;
pub mod lugre;
pub mod mech_params;
pub mod muscle;
pub mod node_storage;
pub mod oversampling;
pub mod params;
pub mod plant;
pub mod program_store;
pub mod rig;
pub mod sensors;
pub mod spread;
pub mod supply;
pub mod transducer_class;
pub mod transport;
pub mod tubing;
pub mod valve;
pub mod valve_dynamics;

pub use checked::FileError;
pub use params::PlantFile;
pub use plant::{Plant, State, ValveCommand};

/// The wire protocol version the simulated nodes speak.
pub const PROTOCOL_VERSION: u8 = pamrig_node_fw::PROTOCOL_VERSION;
