//! The desktop GUI: an eframe window over a [`LiveLoop`](pamrig_experiment::live::LiveLoop) running on its own thread.
//!
//! The GUI never touches the session: it drains the loop's rows into its
//! [`History`](history::History), reads the loop's snapshot and sends
//! [`Command`](pamrig_experiment::live::Command)s; the node-settings window's SDO
//! transfers are commands too, whose outcomes it drains each frame, and so
//! is the Calibrate panel's calibration.

pub mod app;
pub mod calibration_panel;
pub mod frame_budget;
pub mod gains;
pub mod history;
pub mod metrics;
pub mod node_panel;
pub mod plots;
pub mod posture;
pub mod settings;
pub mod sim_panel;
pub mod status;
pub mod status_file;

mod window;

pub use app::{AppOptions, PamrigApp, ScreenshotPlan};
pub use window::{ControlOptions, GuiError, WindowReport, run, run_over};
