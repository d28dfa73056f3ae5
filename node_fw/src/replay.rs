//! Replay of a recorded input sequence through [`hal::service`]: one node's outputs, as events, on any build.
//!
//! A recording holds what one node was given in a run of the simulated rig:
//! its configuration, then one record per pass of the main loop, with the
//! pass's time, the frames received in it and, when the node ticked, the
//! transducers' readings. [`Replay`] runs a fresh [`Node`] over it through
//! [`hal::service`] with in-memory transducers, valves, clock and CAN
//! controller, and reports what the node did: each change of the valve
//! commands and each frame sent, with its time. The host build and the MCU
//! build run the same code on the same bytes, so their event streams can
//! be compared one by one.
//!
//! # Format (all integers little-endian)
//!
//! ```text
//! header   "PNI1", u16 word count W, W × u32 configuration words
//! pass     u32 µs since the previous pass (the first: since 0)
//!          u8  flags: bit 0 the node ticked (readings follow);
//!              bits 1–2 the pressure reading, bits 3–4 the length reading:
//!              0 a value (f32 follows), 1 out of range, 2 not responding
//!          u8  frame count N
//!          [f32 pressure, Pa gauge] [f32 contraction, m]
//!          N × frame
//! frame    u32 identifier: bits 0–28 the id, bit 29 extended, bit 30 remote
//!          u8  data length L (≤ 64), L data bytes
//! ```
//!
//! The configuration words are [`NodeConfig`]'s fields in a fixed order
//! ([`config_words`]): integers as they are, `f32` by their bits.

use core::fmt;

use pamrig_protocol::MemFrame;
use pamrig_protocol::NodeId;
use pamrig_protocol::embedded_can::{self, ExtendedId, Frame, Id, StandardId};

use crate::config::{NodeConfig, SafeState};
use crate::hal::{self, Hardware, LengthSensor, MonotonicClock, PressureSensor, Valve};
use crate::node::{Node, SensorFault};
use crate::program::NoProgramStore;
use crate::storage::RamStorage;

/// The recording's first four bytes.
pub const MAGIC: [u8; 4] = *b"PNI1";

/// Number of configuration words [`config_words`] writes.
pub const CONFIG_WORDS: usize = 53;

/// Most frames one pass may carry, received or sent.
pub const MAX_FRAMES_PER_PASS: usize = 32;

/// Why a recording cannot be replayed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplayError {
    /// The bytes do not start with [`MAGIC`].
    BadMagic,
    /// The recording ends inside a record that starts at this offset.
    Truncated {
        /// Byte offset of the record.
        offset: usize,
    },
    /// The configuration block has the wrong size or an invalid value.
    BadConfig,
    /// A record at this offset holds a value the format does not allow.
    BadRecord {
        /// Byte offset of the record.
        offset: usize,
    },
    /// The node was due to tick at `now_us` but the pass has no readings,
    /// or it was not due and the pass has some: the recording was not made
    /// from this node logic.
    TickMismatch {
        /// Time of the pass, µs.
        now_us: u64,
    },
    /// A pass's time lies too far after the previous one to be encoded.
    TimeGap {
        /// Time of the pass, µs.
        now_us: u64,
    },
}

impl fmt::Display for ReplayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadMagic => write!(f, "not a node input recording"),
            Self::Truncated { offset } => {
                write!(f, "recording truncated in the record at {offset}")
            }
            Self::BadConfig => write!(f, "invalid configuration block"),
            Self::BadRecord { offset } => write!(f, "invalid record at byte {offset}"),
            Self::TickMismatch { now_us } => {
                write!(
                    f,
                    "the node's tick and the recorded readings disagree at {now_us} µs"
                )
            }
            Self::TimeGap { now_us } => write!(f, "pass at {now_us} µs too long after the last"),
        }
    }
}

impl core::error::Error for ReplayError {}

/// One transducer reading as recorded.
pub type Reading = Result<f32, SensorFault>;

/// What one pass of the main loop was given.
#[derive(Clone, Debug, PartialEq)]
pub struct PassInput {
    /// Time of the pass, µs.
    pub now_us: u64,
    /// Frames received in the pass, in order.
    pub frames: heapless::Vec<MemFrame, MAX_FRAMES_PER_PASS>,
    /// The readings of the tick, if the node ticked.
    pub readings: Option<(Reading, Reading)>,
}

/// Something the node did.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// The valve commands changed (`true`: commanded open).
    Valves {
        /// Time, µs.
        now_us: u64,
        /// Fill valve.
        fill: bool,
        /// Exhaust valve.
        exhaust: bool,
    },
    /// A frame was sent.
    Sent {
        /// Time, µs.
        now_us: u64,
        /// The frame.
        frame: MemFrame,
    },
}

impl fmt::Display for Event {
    /// One line: `V <µs> <fill 0|1> <exhaust 0|1>` or
    /// `F <µs> <id, hex> <d|r> <data, hex>` (no trailing newline).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Valves {
                now_us,
                fill,
                exhaust,
            } => write!(f, "V {now_us} {} {}", u8::from(*fill), u8::from(*exhaust)),
            Self::Sent { now_us, frame } => {
                let id = match frame.id() {
                    Id::Standard(s) => u32::from(s.as_raw()),
                    Id::Extended(e) => e.as_raw() | 1 << 29,
                };
                let kind = if frame.is_remote_frame() { 'r' } else { 'd' };
                write!(f, "F {now_us} {id:x} {kind} ")?;
                for b in frame.data() {
                    write!(f, "{b:02x}")?;
                }
                Ok(())
            }
        }
    }
}

/// A field of [`NodeConfig`] stored as one word.
trait Word {
    fn get(&self) -> u32;
    fn set(&mut self, w: u32);
}

impl Word for u32 {
    fn get(&self) -> u32 {
        *self
    }
    fn set(&mut self, w: u32) {
        *self = w;
    }
}

impl Word for u16 {
    fn get(&self) -> u32 {
        u32::from(*self)
    }
    fn set(&mut self, w: u32) {
        *self = w as u16;
    }
}

impl Word for u8 {
    fn get(&self) -> u32 {
        u32::from(*self)
    }
    fn set(&mut self, w: u32) {
        *self = w as u8;
    }
}

impl Word for f32 {
    fn get(&self) -> u32 {
        self.to_bits()
    }
    fn set(&mut self, w: u32) {
        *self = f32::from_bits(w);
    }
}

/// Visits every numeric field of `c` after the node id and the safe state,
/// in the format's order: the one list both [`config_words`] and the
/// decoder follow.
fn visit(c: &mut NodeConfig, v: &mut dyn FnMut(&mut dyn Word)) {
    v(&mut c.control_period_us);
    v(&mut c.adc_oversampling);
    v(&mut c.heartbeat_period_us);
    v(&mut c.velocity_filter_rad_s);
    let p = &mut c.pwm;
    v(&mut p.period_us);
    v(&mut p.min_pulse_us);
    v(&mut p.on_delay_us);
    v(&mut p.off_delay_us);
    v(&mut p.reversal_dead_time_us);
    v(&mut c.watchdog.max_missed_cycles);
    v(&mut c.watchdog.sync_period_us);
    let m = &mut c.chamber;
    for w in &mut m.volume_m3 {
        v(w);
    }
    v(&mut m.dead_volume_m3);
    v(&mut m.polytropic_index);
    v(&mut m.gas_constant_j_kg_k);
    v(&mut m.temperature_k);
    v(&mut m.atmosphere_pa);
    v(&mut m.supply_pa_gauge);
    v(&mut m.sonic_conductance_m3_s_pa);
    v(&mut m.critical_ratio);
    let g = &mut c.gains;
    v(&mut g.k3_per_s);
    v(&mut g.k3s_pa_s);
    v(&mut g.eps3_pa);
    v(&mut g.gamma_dc2_per_s);
    v(&mut g.dc2_max_pa_s);
    let e = &mut c.estimator;
    v(&mut e.filter_rad_s);
    v(&mut e.forgetting_per_s);
    v(&mut e.normalization);
    for w in e
        .gamma0
        .iter_mut()
        .chain(core::iter::once(&mut e.gamma_max))
        .chain(&mut e.beta_min)
        .chain(&mut e.beta_max)
        .chain(&mut e.beta0)
    {
        v(w);
    }
    v(&mut e.beta_rate_max);
    let l = &mut c.limits;
    v(&mut l.max_pressure_pa_gauge);
    v(&mut l.overpressure_hysteresis_pa);
    v(&mut l.pressure_sensor_pa.0);
    v(&mut l.pressure_sensor_pa.1);
    v(&mut l.length_sensor_m.0);
    v(&mut l.length_sensor_m.1);
}

/// A configuration as the recording's words.
pub fn config_words(config: &NodeConfig) -> [u32; CONFIG_WORDS] {
    let mut words = [0; CONFIG_WORDS];
    words[0] = u32::from(config.node_id.get());
    // Bit 0 the safe state, bit 1 the per-period duty (absent, 0, in
    // recordings made before it existed).
    words[1] = match config.safe_state {
        SafeState::Hold => 0,
        SafeState::Vent => 1,
    } | u32::from(config.duty_per_period) << 1;
    let mut c = *config;
    let mut i = 2;
    visit(&mut c, &mut |w| {
        if let Some(slot) = words.get_mut(i) {
            *slot = w.get();
        }
        i += 1;
    });
    words
}

/// A configuration from the recording's words.
pub fn config_from_words(words: &[u32]) -> Result<NodeConfig, ReplayError> {
    if words.len() != CONFIG_WORDS {
        return Err(ReplayError::BadConfig);
    }
    let node_id = u8::try_from(words[0])
        .ok()
        .and_then(NodeId::new)
        .ok_or(ReplayError::BadConfig)?;
    let mut c = NodeConfig::new(node_id);
    c.safe_state = match words[1] & !0b10 {
        0 => SafeState::Hold,
        1 => SafeState::Vent,
        _ => return Err(ReplayError::BadConfig),
    };
    c.duty_per_period = words[1] & 0b10 != 0;
    let mut i = 2;
    visit(&mut c, &mut |w| {
        if let Some(&word) = words.get(i) {
            w.set(word);
        }
        i += 1;
    });
    if i != CONFIG_WORDS {
        return Err(ReplayError::BadConfig);
    }
    Ok(c)
}

/// Writes a recording: the header, then one pass at a time.
#[derive(Debug, Default)]
pub struct Encoder {
    last_us: u64,
}

fn reading_code(r: &Reading) -> u8 {
    match r {
        Ok(_) => 0,
        Err(SensorFault::OutOfRange) => 1,
        Err(SensorFault::NotResponding) => 2,
    }
}

fn frame_word(frame: &MemFrame) -> u32 {
    let id = match frame.id() {
        Id::Standard(s) => u32::from(s.as_raw()),
        Id::Extended(e) => e.as_raw() | 1 << 29,
    };
    id | u32::from(frame.is_remote_frame()) << 30
}

impl Encoder {
    /// Writes the header for a node of `config` and returns the encoder of its passes.
    pub fn start(config: &NodeConfig, out: &mut impl FnMut(&[u8])) -> Self {
        out(&MAGIC);
        out(&(CONFIG_WORDS as u16).to_le_bytes());
        for w in config_words(config) {
            out(&w.to_le_bytes());
        }
        Self { last_us: 0 }
    }

    /// Writes one pass (times never decrease).
    pub fn pass(
        &mut self,
        pass: &PassInput,
        out: &mut impl FnMut(&[u8]),
    ) -> Result<(), ReplayError> {
        let dt = pass
            .now_us
            .checked_sub(self.last_us)
            .and_then(|dt| u32::try_from(dt).ok())
            .ok_or(ReplayError::TimeGap {
                now_us: pass.now_us,
            })?;
        self.last_us = pass.now_us;
        let mut flags = 0u8;
        if let Some((p, x)) = &pass.readings {
            flags = 1 | reading_code(p) << 1 | reading_code(x) << 3;
        }
        out(&dt.to_le_bytes());
        out(&[flags, pass.frames.len() as u8]);
        if let Some((p, x)) = &pass.readings {
            for v in [p, x].into_iter().flatten() {
                out(&v.to_le_bytes());
            }
        }
        for frame in &pass.frames {
            out(&frame_word(frame).to_le_bytes());
            out(&[frame.data().len() as u8]);
            out(frame.data());
        }
        Ok(())
    }
}

/// A recording's bytes, checked header and all.
#[derive(Clone, Copy, Debug)]
pub struct Recording<'a> {
    config: NodeConfig,
    passes: &'a [u8],
    passes_offset: usize,
}

impl<'a> Recording<'a> {
    /// Reads the header of `bytes`.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, ReplayError> {
        let (magic, rest) = bytes.split_at_checked(4).ok_or(ReplayError::BadMagic)?;
        if magic != MAGIC {
            return Err(ReplayError::BadMagic);
        }
        let truncated = ReplayError::Truncated { offset: 0 };
        let (n, rest) = rest.split_at_checked(2).ok_or(truncated)?;
        let n = usize::from(u16::from_le_bytes([n[0], n[1]]));
        if n != CONFIG_WORDS {
            return Err(ReplayError::BadConfig);
        }
        let (block, passes) = rest.split_at_checked(4 * n).ok_or(truncated)?;
        let mut words = [0u32; CONFIG_WORDS];
        for (w, b) in words.iter_mut().zip(block.chunks_exact(4)) {
            *w = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
        Ok(Self {
            config: config_from_words(&words)?,
            passes,
            passes_offset: 6 + 4 * n,
        })
    }

    /// The node's configuration.
    pub fn config(&self) -> &NodeConfig {
        &self.config
    }

    /// Its passes, in order.
    pub fn passes(&self) -> Passes<'a> {
        Passes {
            bytes: self.passes,
            at: 0,
            base: self.passes_offset,
            now_us: 0,
        }
    }
}

/// The passes of a [`Recording`]; stops at the first error.
#[derive(Clone, Debug)]
pub struct Passes<'a> {
    bytes: &'a [u8],
    at: usize,
    base: usize,
    now_us: u64,
}

impl Passes<'_> {
    fn take(&mut self, n: usize, start: usize) -> Result<&[u8], ReplayError> {
        let end = self.at.checked_add(n);
        let slice =
            end.and_then(|end| self.bytes.get(self.at..end))
                .ok_or(ReplayError::Truncated {
                    offset: self.base + start,
                })?;
        self.at += n;
        Ok(slice)
    }

    fn u32(&mut self, start: usize) -> Result<u32, ReplayError> {
        let b = self.take(4, start)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn reading(&mut self, code: u8, start: usize) -> Result<Reading, ReplayError> {
        match code {
            0 => Ok(Ok(f32::from_bits(self.u32(start)?))),
            1 => Ok(Err(SensorFault::OutOfRange)),
            2 => Ok(Err(SensorFault::NotResponding)),
            _ => Err(ReplayError::BadRecord {
                offset: self.base + start,
            }),
        }
    }

    fn frame(&mut self, start: usize) -> Result<MemFrame, ReplayError> {
        let bad = ReplayError::BadRecord {
            offset: self.base + start,
        };
        let word = self.u32(start)?;
        let len = usize::from(self.take(1, start)?[0]);
        let data = self.take(len, start)?;
        let raw = word & 0x1fff_ffff;
        let id = if word & 1 << 29 != 0 {
            ExtendedId::new(raw).map(Id::Extended)
        } else {
            u16::try_from(raw)
                .ok()
                .and_then(StandardId::new)
                .map(Id::Standard)
        }
        .ok_or(bad)?;
        if word & 1 << 30 != 0 {
            MemFrame::new_remote(id, len)
        } else {
            MemFrame::new(id, data)
        }
        .ok_or(bad)
    }

    fn next_pass(&mut self) -> Result<PassInput, ReplayError> {
        let start = self.at;
        let dt = self.u32(start)?;
        let head = self.take(2, start)?;
        let (flags, n) = (head[0], usize::from(head[1]));
        if flags & !0x1f != 0 || n > MAX_FRAMES_PER_PASS {
            return Err(ReplayError::BadRecord {
                offset: self.base + start,
            });
        }
        let readings = if flags & 1 != 0 {
            let p = self.reading(flags >> 1 & 3, start)?;
            let x = self.reading(flags >> 3 & 3, start)?;
            Some((p, x))
        } else {
            None
        };
        let mut frames = heapless::Vec::new();
        for _ in 0..n {
            let frame = self.frame(start)?;
            // n ≤ the capacity, checked above.
            let _ = frames.push(frame);
        }
        self.now_us = self.now_us.saturating_add(u64::from(dt));
        Ok(PassInput {
            now_us: self.now_us,
            frames,
            readings,
        })
    }
}

impl Iterator for Passes<'_> {
    type Item = Result<PassInput, ReplayError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.at >= self.bytes.len() {
            return None;
        }
        let pass = self.next_pass();
        if pass.is_err() {
            self.at = self.bytes.len();
        }
        Some(pass)
    }
}

/// A transducer that returns the pass's recorded reading, and notes whether it was read.
struct Recorded {
    reading: Option<Reading>,
    read: bool,
}

impl Recorded {
    fn take(&mut self) -> Reading {
        self.read = true;
        self.reading.unwrap_or(Err(SensorFault::NotResponding))
    }
}

impl PressureSensor for Recorded {
    fn read_pa(&mut self) -> Result<f32, SensorFault> {
        self.take()
    }
}

impl LengthSensor for Recorded {
    fn read_contraction_m(&mut self) -> Result<f32, SensorFault> {
        self.take()
    }
}

/// A valve that remembers its last command.
#[derive(Default)]
struct Solenoid {
    open: bool,
}

impl Valve for Solenoid {
    fn set_open(&mut self, open: bool) {
        self.open = open;
    }
}

struct Fixed(u64);

impl MonotonicClock for Fixed {
    fn now_us(&mut self) -> u64 {
        self.0
    }
}

/// The in-memory CAN controller never fails; it only refuses to send more
/// than a pass can hold.
#[derive(Debug)]
pub struct NoError;

impl embedded_can::Error for NoError {
    fn kind(&self) -> embedded_can::ErrorKind {
        embedded_can::ErrorKind::Other
    }
}

/// The pass's received frames in, the frames sent out.
struct Port<'a> {
    received: core::slice::Iter<'a, MemFrame>,
    sent: heapless::Vec<MemFrame, MAX_FRAMES_PER_PASS>,
}

impl embedded_can::nb::Can for Port<'_> {
    type Frame = MemFrame;
    type Error = NoError;

    fn transmit(&mut self, frame: &MemFrame) -> nb::Result<Option<MemFrame>, NoError> {
        self.sent
            .push(frame.clone())
            .map(|()| None)
            .map_err(|_| nb::Error::WouldBlock)
    }

    fn receive(&mut self) -> nb::Result<MemFrame, NoError> {
        self.received.next().cloned().ok_or(nb::Error::WouldBlock)
    }
}

/// The pressure loop's `f32` results after a tick, to the bit: the duty
/// command, p_d, the fast adaptation d̂c2, β̂_p and the estimator's
/// prediction error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoopState {
    /// Time of the tick, µs.
    pub now_us: u64,
    /// The values' bits, in the order above.
    pub bits: [u32; 7],
}

impl LoopState {
    /// The state of `node`'s loop after its tick at `now_us`.
    pub fn of(node: &Node, now_us: u64) -> Self {
        let l = node.pressure_loop();
        let e = l.estimator();
        let [b0, b1, b2] = e.beta();
        let values = [
            node.duty_cmd(),
            node.p_d_pa(),
            l.dc2_pa_s(),
            b0,
            b1,
            b2,
            e.prediction_error_pa_s(),
        ];
        Self {
            now_us,
            bits: values.map(f32::to_bits),
        }
    }
}

impl fmt::Display for LoopState {
    /// One line: `D <µs>` and the seven values' bits in hex.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "D {}", self.now_us)?;
        for b in self.bits {
            write!(f, " {b:08x}")?;
        }
        Ok(())
    }
}

/// What one replayed pass did.
#[derive(Clone, Debug, Default)]
pub struct PassOutput {
    /// Time of the pass, µs.
    pub now_us: u64,
    /// Whether the node ran its control tick in it.
    pub ticked: bool,
    /// The loop's state after the tick, if the node ticked.
    pub loop_state: Option<LoopState>,
    /// The valve command change, then the frames sent, in order.
    pub events: heapless::Vec<Event, { MAX_FRAMES_PER_PASS + 1 }>,
}

/// A node driven through [`hal::service`] by a recording.
pub struct Replay<'a> {
    node: Node,
    passes: Passes<'a>,
    fill: Solenoid,
    exhaust: Solenoid,
    /// Where its saves go: RAM. Writing a page sends nothing, so the events
    /// stay those of the host build's rig, whose nodes without storage
    /// files keep a save in memory only.
    storage: RamStorage,
    last: Option<(bool, bool)>,
}

impl<'a> Replay<'a> {
    /// A freshly powered node of the recording's configuration, before its first pass.
    pub fn new(recording: &Recording<'a>) -> Self {
        Self {
            node: Node::new(*recording.config()),
            passes: recording.passes(),
            fill: Solenoid::default(),
            exhaust: Solenoid::default(),
            storage: RamStorage::new(),
            last: None,
        }
    }

    /// The node.
    pub fn node(&self) -> &Node {
        &self.node
    }

    /// Runs the next pass; `around_service` is called with `true` just
    /// before [`hal::service`] and with `false` just after (a cycle counter
    /// reads there). `None` after the last pass.
    pub fn step(
        &mut self,
        around_service: &mut impl FnMut(bool),
    ) -> Option<Result<PassOutput, ReplayError>> {
        let input = match self.passes.next()? {
            Ok(input) => input,
            Err(e) => return Some(Err(e)),
        };
        let now_us = input.now_us;
        let (p, x) = input
            .readings
            .map_or((None, None), |(p, x)| (Some(p), Some(x)));
        let mut pressure = Recorded {
            reading: p,
            read: false,
        };
        let mut length = Recorded {
            reading: x,
            read: false,
        };
        let mut port = Port {
            received: input.frames.iter(),
            sent: heapless::Vec::new(),
        };
        around_service(true);
        hal::service(
            &mut self.node,
            Hardware {
                pressure: &mut pressure,
                length: &mut length,
                fill: &mut self.fill,
                exhaust: &mut self.exhaust,
                clock: &mut Fixed(now_us),
                can: &mut port,
                storage: &mut self.storage,
            },
            &mut NoProgramStore,
        );
        around_service(false);
        // The node ticked if it read its transducers (a frame of the pass,
        // an NMT reset, may have made it due): the recording must agree.
        let ticked = pressure.read;
        if ticked != input.readings.is_some() || length.read != ticked {
            return Some(Err(ReplayError::TickMismatch { now_us }));
        }
        let mut out = PassOutput {
            now_us,
            ticked,
            loop_state: ticked.then(|| LoopState::of(&self.node, now_us)),
            events: heapless::Vec::new(),
        };
        let valves = (self.fill.open, self.exhaust.open);
        if self.last != Some(valves) {
            self.last = Some(valves);
            let _ = out.events.push(Event::Valves {
                now_us,
                fill: valves.0,
                exhaust: valves.1,
            });
        }
        for frame in port.sent {
            // One valve event and at most MAX_FRAMES_PER_PASS frames: they fit.
            let _ = out.events.push(Event::Sent { now_us, frame });
        }
        Some(Ok(out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[allow(clippy::unwrap_used)]
    fn node(n: u8) -> NodeId {
        NodeId::new(n).unwrap()
    }

    #[test]
    fn config_words_round_trip_every_field() {
        let mut c = NodeConfig::new(node(2));
        c.safe_state = SafeState::Vent;
        c.control_period_us = 1234;
        c.pwm.reversal_dead_time_us = 777;
        c.watchdog.max_missed_cycles = 3;
        c.estimator.beta0[2] = 0.25;
        c.limits.length_sensor_m.1 = 0.3;
        c.chamber.volume_m3[3] = 1.5e-2;
        assert_eq!(config_from_words(&config_words(&c)), Ok(c));
    }

    #[test]
    fn config_words_fill_exactly_the_block() {
        let mut c = NodeConfig::new(node(1));
        let mut n = 2;
        visit(&mut c, &mut |_| n += 1);
        assert_eq!(n, CONFIG_WORDS);
    }

    #[test]
    #[allow(clippy::unwrap_used)]
    fn passes_decode_as_encoded() {
        let c = NodeConfig::new(node(1));
        let mut bytes = std::vec::Vec::new();
        let mut out = |b: &[u8]| bytes.extend_from_slice(b);
        let mut enc = Encoder::start(&c, &mut out);
        let sync = MemFrame::new(StandardId::new(0x80).unwrap(), &[7]).unwrap();
        let ext = MemFrame::new_remote(ExtendedId::new(0x1234_5678).unwrap(), 0).unwrap();
        let passes = [
            PassInput {
                now_us: 0,
                frames: heapless::Vec::from_slice(core::slice::from_ref(&sync)).unwrap(),
                readings: Some((Ok(101.5), Err(SensorFault::OutOfRange))),
            },
            PassInput {
                now_us: 1500,
                frames: heapless::Vec::from_slice(&[ext, sync]).unwrap(),
                readings: None,
            },
        ];
        for p in &passes {
            enc.pass(p, &mut out).unwrap();
        }
        let rec = Recording::parse(&bytes).unwrap();
        assert_eq!(rec.config(), &c);
        let back: std::vec::Vec<_> = rec.passes().map(Result::unwrap).collect();
        assert_eq!(back, passes);
        let cut = Recording::parse(&bytes[..bytes.len() - 1]).unwrap();
        assert!(matches!(
            cut.passes().last(),
            Some(Err(ReplayError::Truncated { .. }))
        ));
    }

    #[test]
    #[allow(clippy::unwrap_used)]
    fn a_pass_without_readings_where_the_node_ticks_is_refused() {
        let c = NodeConfig::new(node(1));
        let mut bytes = std::vec::Vec::new();
        let mut out = |b: &[u8]| bytes.extend_from_slice(b);
        let mut enc = Encoder::start(&c, &mut out);
        // A fresh node is due at once: its first pass must carry readings.
        let pass = PassInput {
            now_us: 0,
            frames: heapless::Vec::new(),
            readings: None,
        };
        enc.pass(&pass, &mut out).unwrap();
        let rec = Recording::parse(&bytes).unwrap();
        let mut replay = Replay::new(&rec);
        assert!(matches!(
            replay.step(&mut |_| {}),
            Some(Err(ReplayError::TickMismatch { now_us: 0 }))
        ));
    }
}
