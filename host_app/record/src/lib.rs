//! Recording a run to an MCAP file: raw CAN frames and decoded topics, written by a thread.
//!
//! [`Recorder::create`] opens the file, writes the run's metadata and starts a
//! writer thread behind a bounded queue. [`RecordHandle`]s, cheap to clone and
//! to send, put frames and messages on the queue. What happens when the queue
//! is full is the [`RecordMode`]: in real time ([`RecordMode::Realtime`]) the
//! item is dropped and counted per topic, so the control loop never waits; in
//! lockstep ([`RecordMode::Lossless`]) the handle waits for room, so nothing is
//! lost and simulated time waits for the disk. The counts go into the file
//! (`/recorder` about once a second, and the `"recorder"` metadata record at
//! the end), and the mode into the run's metadata ([`RECORDER_MODE_KEY`]). The
//! writer closes its chunk at least once a second, so a process killed
//! outright leaves a file that is readable up to about the last second (see
//! [`read::RecordingReader`]).
//!
//! Each CAN frame is recorded once, in the direction the host saw it: `Tx`
//! when the host sent it, `Rx` when it received it. The host does not receive
//! its own frames back, so each frame on the bus appears exactly once.

pub mod fault_log;
pub mod read;
pub mod synthetic;
pub mod topics;
mod writer;

pub use topics::{
    BusStatus, Direction, Encoding, Estimates, NodeStatus, Nodes, Posture, RecordedFrame,
    RecorderStatus, Topic, TopicCounts,
};
pub use writer::{
    ChunkCompression, LogClock, RECORDER_METADATA, RECORDER_MODE_KEY, RUN_METADATA, RecordError,
    RecordHandle, RecordMode, RecordOptions, RecordStats, Recorder,
};

#[cfg(test)]
mod tests;
