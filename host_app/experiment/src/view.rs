//! What the GUI sees of the layers below: the live loop's commands and
//! snapshots (in [`crate::live`]) and the data types they carry, named here
//! once so that the GUI depends on this crate alone.
//!
//! Each item is the lower crate's own type, not a copy: a setting the GUI
//! edits is the controller's configuration, a posture it draws uses the
//! plant's kinematics.

pub use pamrig_control::calibration::plan::PlanSettings;
pub use pamrig_control::config::{ControllerConfig, ControllerKind, FrictionVelocity};
pub use pamrig_control::nominal_file::{Estimate, NominalFile, Pin};
pub use pamrig_control::parameters::BETA_NAMES;
pub use pamrig_control::trajectory::{DEFAULT_START_RAMP_S, Trajectory};
pub use pamrig_control::workspace::Workspace;
pub use pamrig_protocol::od::{DICTIONARY, Entry, Number};
pub use pamrig_session::od_values::{Persist, Reading, check_value};
pub use pamrig_session::sdo_client::SdoError;
pub use pamrig_session::{NODES, SessionError, SessionState};
pub use pamrig_sim::faults::FaultOverrides;
pub use pamrig_sim::kinematics::rotation_and_partials;
pub use pamrig_sim::params::Geometry;
pub use pamrig_timing::pacing::SyncTimingReport;
pub use pamrig_timing::rt::{RtApplied, RtError, RtOptions};
