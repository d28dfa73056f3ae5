//! The recorder: the MCAP file, its writer thread, the handles that feed it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use socketcan::CanAnyFrame;

use crate::topics::{
    BusStatus, Direction, Encoding, Estimates, Nodes, Posture, RawFrame, RecorderStatus, Topic,
    TopicCounts, encode_cdr_message,
};

/// Name of the metadata record that describes the run.
pub const RUN_METADATA: &str = "run";
/// Name of the metadata record with the recorder's final counts.
pub const RECORDER_METADATA: &str = "recorder";

/// How long a [`RecordMode::Lossless`] handle sleeps before it tries a full queue again.
const LOSSLESS_RETRY: Duration = Duration::from_micros(200);

/// How long the writer sleeps when it has emptied the queue: at the rig's 5 000 items/s,
/// ten items, and 500 wake-ups a second.
const IDLE_POLL: Duration = Duration::from_millis(2);

/// Items the writer writes between two readings of the clock.
const CLOCK_EVERY: usize = 256;

/// Key of the run metadata that says the [`RecordMode`] (`lossless` or `realtime`).
pub const RECORDER_MODE_KEY: &str = "recorder_mode";

/// What a [`RecordHandle`] does when the queue is full.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RecordMode {
    /// Drop the item and count it: the caller never waits. For a real-time loop.
    #[default]
    Realtime,
    /// Wait for room: nothing is dropped and the caller goes as fast as the
    /// writer. For a lockstep run, where simulated time can wait.
    Lossless,
}

impl RecordMode {
    /// The mode's name in the run metadata.
    pub fn name(self) -> &'static str {
        match self {
            RecordMode::Realtime => "realtime",
            RecordMode::Lossless => "lossless",
        }
    }

    /// The mode of a name written by [`RecordMode::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        [RecordMode::Realtime, RecordMode::Lossless]
            .into_iter()
            .find(|m| m.name() == name)
    }
}

/// How the recorder compresses its chunks (MCAP's `zstd` or none: both are read by
/// Foxglove and by Python's `mcap`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChunkCompression {
    /// Uncompressed: about three times the size, and half the writer's time.
    None,
    /// zstd at `level`: 3 is zstd's default, up to 19 compresses more and slower,
    /// negative levels (zstd's `--fast=N` is level −N) faster and less.
    Zstd {
        /// The zstd level.
        level: i32,
    },
}

/// How the recorder queues and writes; [`RecordOptions::default`] is what a
/// real-time loop uses, [`RecordOptions::with_mode`] `(Lossless)` what a lockstep run uses.
#[derive(Clone, Debug)]
pub struct RecordOptions {
    /// Drop or wait when the queue is full.
    pub mode: RecordMode,
    /// Items the queue holds before it drops (realtime) or waits (lossless).
    pub queue_capacity: usize,
    /// Uncompressed size at which a chunk is closed, bytes.
    pub chunk_size_bytes: u64,
    /// How chunks are compressed.
    pub compression: ChunkCompression,
    /// Longest time a chunk stays open, and period of `/recorder`.
    pub flush_period: Duration,
    /// How the decoded topics are encoded.
    pub encoding: Encoding,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self {
            mode: RecordMode::Realtime,
            // About 18 s of the rig's 3 500 frames/s; an item is about 100 bytes.
            queue_capacity: 65_536,
            chunk_size_bytes: 64 * 1024,
            // zstd's `--fast=5`: the writer takes 14–30 % less time than at zstd's
            // default level 3 (the recorder benchmark), for files 1.5 times the size.
            compression: ChunkCompression::Zstd { level: -5 },
            flush_period: Duration::from_secs(1),
            encoding: Encoding::Cdr,
        }
    }
}

impl RecordOptions {
    /// The default options in `mode`.
    pub fn with_mode(mode: RecordMode) -> Self {
        Self {
            mode,
            ..Self::default()
        }
    }
}

/// What can go wrong while recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created.
    #[error("cannot create {path}: {source}")]
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The MCAP writer failed (a full disk, an I/O error).
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: mcap::McapError,
    },
    /// The writer thread could not be started.
    #[error("cannot start the recorder thread: {0}")]
    Thread(std::io::Error),
    /// The writer thread panicked.
    #[error("the recorder thread of {0} stopped unexpectedly")]
    ThreadPanicked(PathBuf),
}

/// What a finished recording holds.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RecordStats {
    /// Messages written on `/can/raw`.
    pub frames_written: u64,
    /// Messages written per topic.
    pub messages: TopicCounts,
    /// Messages dropped per topic because the queue was full (or the writer had stopped).
    pub dropped: TopicCounts,
    /// Whether the queue dropped or waited when full.
    pub mode: RecordMode,
}

/// One item on the queue.
enum Item {
    Frame(RawFrame),
    Posture(u64, Box<Posture>),
    Nodes(u64, Box<Nodes>),
    Estimates(u64, Box<Estimates>),
    Bus(u64, Box<BusStatus>),
    Finish,
}

/// Drop counters shared by the handles and the writer.
#[derive(Default)]
struct Dropped([AtomicU64; 6]);

impl Dropped {
    fn add(&self, topic: Topic) {
        self.0[topic as usize].fetch_add(1, Ordering::Relaxed);
    }

    fn snapshot(&self) -> TopicCounts {
        let mut counts = TopicCounts::default();
        for topic in Topic::ALL {
            *counts.get_mut(topic) = self.0[topic as usize].load(Ordering::Relaxed);
        }
        counts
    }
}

/// Puts frames and messages on a [`Recorder`]'s queue. Cheap to clone. In
/// [`RecordMode::Realtime`] it never blocks; in [`RecordMode::Lossless`] it waits
/// while the queue is full.
///
/// Calls after [`Recorder::finish`] are counted as dropped and go nowhere.
#[derive(Clone)]
pub struct RecordHandle {
    tx: SyncSender<Item>,
    dropped: Arc<Dropped>,
    mode: RecordMode,
}

impl std::fmt::Debug for RecordHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordHandle")
            .field("mode", &self.mode)
            .field("dropped", &self.dropped.snapshot())
            .finish()
    }
}

impl RecordHandle {
    fn put(&self, topic: Topic, item: Item) {
        let mut item = item;
        loop {
            match self.tx.try_send(item) {
                Ok(()) => return,
                Err(TrySendError::Full(back)) if self.mode == RecordMode::Lossless => {
                    // Wait for the writer by sleeping rather than in the queue's `send`:
                    // there a full queue wakes the handle for every item taken, a system
                    // call per message on the writer's side. Asleep, the handle lets the
                    // writer take hundreds of items undisturbed.
                    item = back;
                    std::thread::sleep(LOSSLESS_RETRY);
                }
                // Real time, or the writer has stopped (finished, or on an error).
                Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                    self.dropped.add(topic);
                    return;
                }
            }
        }
    }

    /// Whether this handle drops or waits when the queue is full.
    pub fn mode(&self) -> RecordMode {
        self.mode
    }

    /// Records a CAN frame on `/can/raw`, as the host saw it on interface `iface`
    /// (a name longer than 15 bytes is cut).
    pub fn frame(&self, log_time_ns: u64, dir: Direction, iface: &str, frame: &CanAnyFrame) {
        let raw = RawFrame::new(log_time_ns, dir, iface, frame);
        self.put(Topic::CanRaw, Item::Frame(raw));
    }

    /// Records one cycle's posture on `/posture`.
    pub fn posture(&self, log_time_ns: u64, msg: Posture) {
        self.put(Topic::Posture, Item::Posture(log_time_ns, Box::new(msg)));
    }

    /// Records one cycle's node states on `/nodes`.
    pub fn nodes(&self, log_time_ns: u64, msg: Nodes) {
        self.put(Topic::Nodes, Item::Nodes(log_time_ns, Box::new(msg)));
    }

    /// Records one cycle's estimates on `/estimates`.
    pub fn estimates(&self, log_time_ns: u64, msg: Estimates) {
        self.put(
            Topic::Estimates,
            Item::Estimates(log_time_ns, Box::new(msg)),
        );
    }

    /// Records bus statistics on `/bus`.
    pub fn bus(&self, log_time_ns: u64, msg: BusStatus) {
        self.put(Topic::Bus, Item::Bus(log_time_ns, Box::new(msg)));
    }

    /// Messages dropped so far, per topic.
    pub fn dropped(&self) -> TopicCounts {
        self.dropped.snapshot()
    }
}

/// An MCAP file being written by its own thread.
pub struct Recorder {
    handle: RecordHandle,
    thread: Option<JoinHandle<Result<RecordStats, RecordError>>>,
    path: PathBuf,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// Creates the file at `path`, writes `metadata` as the metadata record
    /// [`RUN_METADATA`] and starts the writer thread, with [`RecordOptions::default`]
    /// (real time: a full queue drops).
    pub fn create(
        path: &Path,
        metadata: &BTreeMap<String, String>,
    ) -> Result<Recorder, RecordError> {
        Self::create_with(path, metadata, &RecordOptions::default())
    }

    /// [`create`](Self::create) with other options. The run metadata also gets
    /// [`RECORDER_MODE_KEY`], the options' mode.
    pub fn create_with(
        path: &Path,
        metadata: &BTreeMap<String, String>,
        options: &RecordOptions,
    ) -> Result<Recorder, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.to_owned(),
            source,
        })?;
        let mut metadata = metadata.clone();
        metadata.insert(RECORDER_MODE_KEY.to_owned(), options.mode.name().to_owned());
        let mut out = McapOut::new(file, path, options, &metadata)?;
        let (tx, rx) = mpsc::sync_channel(options.queue_capacity.max(1));
        let dropped = Arc::new(Dropped::default());
        let thread_dropped = Arc::clone(&dropped);
        let flush_period = options.flush_period;
        let thread = std::thread::Builder::new()
            .name("pamrig-recorder".into())
            .spawn(move || out.run(&rx, &thread_dropped, flush_period))
            .map_err(RecordError::Thread)?;
        Ok(Recorder {
            handle: RecordHandle {
                tx,
                dropped,
                mode: options.mode,
            },
            thread: Some(thread),
            path: path.to_owned(),
        })
    }

    /// A handle to record through.
    pub fn handle(&self) -> RecordHandle {
        self.handle.clone()
    }

    /// Writes what is queued, the final counts (`/recorder` and the metadata
    /// record [`RECORDER_METADATA`]) and the summary, and closes the file.
    pub fn finish(mut self) -> Result<RecordStats, RecordError> {
        self.stop()
    }

    fn stop(&mut self) -> Result<RecordStats, RecordError> {
        let Some(thread) = self.thread.take() else {
            return Ok(RecordStats::default());
        };
        // Waits for room; fails only if the thread has already stopped on an error.
        let _ = self.handle.tx.send(Item::Finish);
        thread
            .join()
            .map_err(|_| RecordError::ThreadPanicked(self.path.clone()))?
    }
}

impl Drop for Recorder {
    /// Finishes the file as [`Recorder::finish`] would; errors are lost, so call `finish`.
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

/// The writer thread's side: the MCAP writer and what it has written.
struct McapOut {
    writer: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    channels: [u16; 6],
    sequence: [u32; 6],
    written: TopicCounts,
    last_log_time_ns: u64,
    buf: Vec<u8>,
    mode: RecordMode,
    encoding: Encoding,
}

impl McapOut {
    fn new(
        file: File,
        path: &Path,
        options: &RecordOptions,
        metadata: &BTreeMap<String, String>,
    ) -> Result<Self, RecordError> {
        let err = |source| RecordError::Write {
            path: path.to_owned(),
            source,
        };
        let mut writer = mcap::WriteOptions::new()
            .profile("")
            .library(format!("pamrig {}", env!("CARGO_PKG_VERSION")))
            .compression(match options.compression {
                ChunkCompression::None => None,
                ChunkCompression::Zstd { .. } => Some(mcap::Compression::Zstd),
            })
            .compression_level(match options.compression {
                // The crate takes the level as a u32 and hands it to zstd `as i32`:
                // a negative level goes through in two's complement. Zero would mean
                // the crate's default.
                ChunkCompression::Zstd { level } => level as u32,
                // The library's default.
                ChunkCompression::None => 0,
            })
            .chunk_size(Some(options.chunk_size_bytes))
            .compression_threads(0)
            .create(BufWriter::with_capacity(64 * 1024, file))
            .map_err(err)?;
        writer
            .write_metadata(&mcap::records::Metadata {
                name: RUN_METADATA.to_owned(),
                metadata: metadata.clone(),
            })
            .map_err(err)?;
        let mut channels = [0; 6];
        for topic in Topic::ALL {
            let schema = writer
                .add_schema(
                    topic.schema_name(options.encoding),
                    topic.schema_encoding(options.encoding),
                    topic.schema(options.encoding).as_bytes(),
                )
                .map_err(err)?;
            channels[topic as usize] = writer
                .add_channel(
                    schema,
                    topic.name(),
                    topic.message_encoding(options.encoding),
                    &BTreeMap::new(),
                )
                .map_err(err)?;
        }
        // The metadata, schemas and channels are on disk before any message.
        writer.flush().map_err(err)?;
        Ok(Self {
            writer,
            path: path.to_owned(),
            channels,
            sequence: [0; 6],
            written: TopicCounts::default(),
            last_log_time_ns: 0,
            buf: Vec::with_capacity(4096),
            mode: options.mode,
            encoding: options.encoding,
        })
    }

    fn err(&self, source: mcap::McapError) -> RecordError {
        RecordError::Write {
            path: self.path.clone(),
            source,
        }
    }

    /// The thread's body: writes items until [`Item::Finish`], closing the chunk every
    /// `flush_period`, then finishes the file.
    fn run(
        &mut self,
        rx: &Receiver<Item>,
        dropped: &Dropped,
        flush_period: Duration,
    ) -> Result<RecordStats, RecordError> {
        let mut next_flush = Instant::now() + flush_period;
        'run: loop {
            // Everything queued, reading the clock only every so many items: reading it
            // for every item would cost more than writing a frame.
            let mut drained = false;
            for _ in 0..CLOCK_EVERY {
                match rx.try_recv() {
                    Ok(Item::Finish) | Err(TryRecvError::Disconnected) => break 'run,
                    Ok(item) => self.write_item(item)?,
                    Err(TryRecvError::Empty) => {
                        drained = true;
                        break;
                    }
                }
            }
            let now = Instant::now();
            if now >= next_flush {
                self.write_status(dropped)?;
                self.writer.flush().map_err(|e| self.err(e))?;
                next_flush = now + flush_period;
            }
            if drained {
                // Poll rather than block in the queue's `recv`: a blocked receiver makes
                // every handle's send a system call to wake it, on the control loop's
                // thread. Asleep, the writer costs a wake-up per period, and the queue
                // holds what comes meanwhile.
                std::thread::sleep(IDLE_POLL.min(next_flush.saturating_duration_since(now)));
            }
        }
        // Whatever a handle queued after the finish request is not written: count it.
        while let Ok(item) = rx.try_recv() {
            let topic = match item {
                Item::Frame(_) => Topic::CanRaw,
                Item::Posture(..) => Topic::Posture,
                Item::Nodes(..) => Topic::Nodes,
                Item::Estimates(..) => Topic::Estimates,
                Item::Bus(..) => Topic::Bus,
                Item::Finish => continue,
            };
            dropped.add(topic);
        }
        self.write_status(dropped)?;
        let stats = RecordStats {
            frames_written: self.written.can_raw,
            messages: self.written,
            dropped: dropped.snapshot(),
            mode: self.mode,
        };
        let mut counts = BTreeMap::new();
        for topic in Topic::ALL {
            counts.insert(
                format!("messages {}", topic.name()),
                stats.messages.get(topic).to_string(),
            );
            counts.insert(
                format!("dropped {}", topic.name()),
                stats.dropped.get(topic).to_string(),
            );
        }
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: RECORDER_METADATA.to_owned(),
                metadata: counts,
            })
            .map_err(|e| self.err(e))?;
        self.writer.finish().map_err(|e| self.err(e))?;
        Ok(stats)
    }

    fn write_item(&mut self, item: Item) -> Result<(), RecordError> {
        self.buf.clear();
        let (topic, log_time_ns) = match item {
            Item::Frame(f) => {
                f.encode_cdr(&mut self.buf);
                (Topic::CanRaw, f.timestamp_ns)
            }
            Item::Posture(t, m) => (Topic::Posture, self.encode(t, &*m)),
            Item::Nodes(t, m) => (Topic::Nodes, self.encode(t, &*m)),
            Item::Estimates(t, m) => (Topic::Estimates, self.encode(t, &*m)),
            Item::Bus(t, m) => (Topic::Bus, self.encode(t, &*m)),
            Item::Finish => return Ok(()),
        };
        self.write_buf(topic, log_time_ns)
    }

    /// Serialises `msg` into the buffer in the recording's encoding; returns `log_time_ns`.
    fn encode(&mut self, log_time_ns: u64, msg: &impl serde::Serialize) -> u64 {
        // Writing plain structs of numbers, strings, arrays and maps (all of known
        // length) into a Vec fails in neither format.
        match self.encoding {
            Encoding::Cdr => {
                let _ = encode_cdr_message(msg, &mut self.buf);
            }
            Encoding::Json => {
                let _ = serde_json::to_writer(&mut self.buf, msg);
            }
        }
        log_time_ns
    }

    fn write_buf(&mut self, topic: Topic, log_time_ns: u64) -> Result<(), RecordError> {
        let i = topic as usize;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[i],
            sequence: self.sequence[i],
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(|e| self.err(e))?;
        self.sequence[i] = self.sequence[i].wrapping_add(1);
        *self.written.get_mut(topic) += 1;
        self.last_log_time_ns = self.last_log_time_ns.max(log_time_ns);
        Ok(())
    }

    /// Writes `/recorder`, stamped with the latest log time written so far.
    fn write_status(&mut self, dropped: &Dropped) -> Result<(), RecordError> {
        let mut messages = self.written;
        // This message counts itself.
        messages.recorder += 1;
        let status = RecorderStatus {
            frames_written: self.written.can_raw,
            messages,
            dropped: dropped.snapshot(),
        };
        self.buf.clear();
        let t = self.encode(self.last_log_time_ns, &status);
        self.write_buf(Topic::Recorder, t)
    }
}

/// Maps a link's clock (s) to recorded log times (ns since the UNIX epoch):
/// link time `t_now_s` is the wall clock now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogClock {
    base_ns: u64,
}

impl LogClock {
    /// The clock on which link time `t_now_s` is now.
    pub fn starting_at(t_now_s: f64) -> Self {
        let now_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
        Self {
            base_ns: now_ns.saturating_sub(Self::ns(t_now_s)),
        }
    }

    /// The log time of link time `t_s`.
    pub fn stamp(self, t_s: f64) -> u64 {
        self.base_ns.saturating_add(Self::ns(t_s))
    }

    fn ns(t_s: f64) -> u64 {
        // `as` saturates; a negative or NaN time is the clock's start.
        (t_s.max(0.0) * 1e9) as u64
    }
}
