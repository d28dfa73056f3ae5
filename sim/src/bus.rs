//! In-process virtual CAN bus with vcan semantics: deterministic sim time, counters and seeded faults.
//!
//! A [`VirtualBus`] carries [`CanAnyFrame`]s between [`VirtualEndpoint`]s in
//! one process, so host, nodes and plant run and are tested without hardware.
//! Nothing in it reads a clock or an unseeded random source:
//!
//! - Time is what the caller says it is ([`VirtualBus::set_time_s`]); every
//!   frame is stamped with the bus time when it is sent, plus the latency.
//! - A frame sent by one endpoint goes, in global send order, into the receive
//!   queue of every other endpoint (and the sender's own with
//!   [`BusConfig::loopback`]). A full queue drops the frame for that receiver
//!   only, and counts it.
//! - Faults are plain setters for a fault schedule: loss probability (drawn
//!   from the bus's seeded RNG), latency, muted endpoints, injected frames.
//! - Counters: frames, on-wire bits (exact, from
//!   [`pamrig_protocol::busload`]), and per endpoint sent, received and
//!   dropped; [`BusLoadMeter`] turns them into a bus load.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use pamrig_protocol::busload::{classic_bound_bits, classic_frame_bits, fd_worst_case_bits};
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use socketcan::{CanAnyFrame, CanDataFrame, EmbeddedFrame, Id, StandardId};

use crate::transport::TransportError;

/// Bits counted for an error frame: error flag with the worst superposition
/// of the other nodes' flags (12), error delimiter (8) and intermission (3).
pub const ERROR_FRAME_BITS: u32 = 23;

/// Identifier ranges of the pamrig protocol that random frames sometimes use:
/// SYNC and EMCY, samples, setpoints (first id, count).
const PROTOCOL_ID_RANGES: [(u16, u16); 3] = [(0x080, 0x10), (0x181, 0x0F), (0x201, 0x0F)];

/// How a [`VirtualBus`] behaves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BusConfig {
    /// Receive queue length per endpoint; a frame that finds the queue full
    /// is dropped for that endpoint. Default 1024.
    pub queue_capacity: usize,
    /// Whether a sender also receives its own frames. Default `false`.
    pub loopback: bool,
    /// Nominal bit rate, for the bus load figure only. Default 1 Mbit/s.
    pub bitrate_bps: f64,
    /// Seed of the bus's RNG (loss fault, random frames). Default 0.
    pub seed: u64,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            queue_capacity: 1024,
            loopback: false,
            bitrate_bps: 1e6,
            seed: 0,
        }
    }
}

/// Wire timing of a [`VirtualBus`] ([`VirtualBus::set_wire_timing`]): each
/// frame occupies the bus for its length in bits ([`frame_bits`], stuffing
/// and intermission included) at `bitrate_bps` and is receivable at its end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WireTiming {
    /// Bit rate, bit/s.
    pub bitrate_bps: f64,
    /// Whether frames waiting for the bus at the same time go lowest
    /// identifier first (CAN arbitration); else in send order.
    pub arbitration: bool,
}

/// A frame waiting for the bus under [`WireTiming`].
#[derive(Clone, Copy, Debug)]
struct Contender {
    ready_s: f64,
    seq: u64,
    from: Option<u64>,
    frame: CanAnyFrame,
    /// Its on-wire length, [`frame_bits`], worked out once.
    bits: u32,
}

/// Arbitration order of a frame: the 11-bit base identifier, then a
/// standard frame before an extended one, then the extension.
fn arbitration_key(frame: &CanAnyFrame) -> (u32, bool, u32) {
    match frame {
        CanAnyFrame::Error(_) => (0, false, 0),
        other => match other.id() {
            Id::Standard(s) => (u32::from(s.as_raw()), false, 0),
            Id::Extended(e) => (e.as_raw() >> 18, true, e.as_raw() & 0x3_FFFF),
        },
    }
}

/// A received frame and the bus time it became receivable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timestamped {
    /// Bus time when the frame was sent plus the latency then in force, in
    /// seconds (on SocketCAN: the kernel receive time since the UNIX epoch).
    pub t_s: f64,
    /// The frame.
    pub frame: CanAnyFrame,
}

/// Bus-wide counters since the bus was made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Frames carried: sent and not lost or muted, plus injected ones.
    pub frames: u64,
    /// On-wire bits of the carried frames (see [`frame_bits`]).
    pub bits: u64,
    /// Carried error frames (also counted in `frames`).
    pub error_frames: u64,
    /// Sent frames lost for every receiver by the loss fault.
    pub lost: u64,
    /// Sent frames discarded because their sender was muted.
    pub muted: u64,
    /// Frames injected with [`VirtualBus::inject`] (also counted in `frames`).
    pub injected: u64,
}

impl BusStats {
    /// Bits carried between an `earlier` snapshot and this one.
    pub fn bits_since(&self, earlier: &BusStats) -> u64 {
        self.bits.saturating_sub(earlier.bits)
    }
}

/// Per-endpoint counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EndpointStats {
    /// Frames this endpoint sent, muted and lost ones included.
    pub sent: u64,
    /// Frames put into its receive queue (read or not yet).
    pub received: u64,
    /// Frames dropped for it because its queue was full.
    pub dropped: u64,
}

/// Handle to an in-process virtual CAN bus; clones share the same bus.
///
/// `Send + Sync`; a poisoned lock is recovered, never a panic.
#[derive(Clone, Debug)]
pub struct VirtualBus {
    inner: Arc<Mutex<Inner>>,
}

/// One endpoint (a node's or the host's CAN port) on a [`VirtualBus`].
///
/// Dropping it detaches it: later frames are not queued for it.
#[derive(Debug)]
pub struct VirtualEndpoint {
    bus: VirtualBus,
    id: u64,
    name: String,
}

/// Turns the bit counter into a bus load over bus time.
///
/// Every bit is counted at [`BusConfig::bitrate_bps`], also the data phase of
/// a CAN FD frame with bit-rate switching: a simplification that overstates
/// FD load (pamrig's own frames are classic).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BusLoadMeter {
    last: BusStats,
    last_t_s: f64,
}

#[derive(Debug)]
struct Inner {
    config: BusConfig,
    rng: ChaCha8Rng,
    time_s: f64,
    latency_s: f64,
    /// Delivery time of the last frame, so no frame overtakes an earlier one.
    last_delivery_s: f64,
    loss_probability: f64,
    closed: bool,
    next_id: u64,
    endpoints: BTreeMap<u64, Slot>,
    muted: BTreeSet<String>,
    stats: BusStats,
    /// Wire timing; none: a frame is receivable when it is sent (plus the latency).
    wire: Option<WireTiming>,
    /// Under wire timing, the frames sent and not yet on the wire.
    contending: Vec<Contender>,
    /// Under wire timing, when the frame last put on the wire ends.
    bus_free_s: f64,
    next_seq: u64,
}

#[derive(Debug)]
struct Slot {
    name: String,
    queue: VecDeque<Timestamped>,
    stats: EndpointStats,
}

impl Inner {
    /// Stamps `frame` and queues it for every endpoint but `from` (unless
    /// loopback); under wire timing it first waits for the bus.
    fn deliver(&mut self, from: Option<u64>, frame: CanAnyFrame) {
        let bits = frame_bits(&frame);
        if self.wire.is_some() {
            let seq = self.next_seq;
            self.next_seq += 1;
            self.contending.push(Contender {
                ready_s: self.time_s,
                seq,
                from,
                frame,
                bits,
            });
        } else {
            self.queue(from, frame, bits, self.time_s);
        }
    }

    /// Puts waiting frames on the wire, one at a time as the bus frees,
    /// while the next one would start before `until_s` (at `until_s` too
    /// when `inclusive`): every frame that could still contend with it has
    /// been sent by then.
    fn arbitrate(&mut self, until_s: f64, inclusive: bool) {
        let Some(wire) = self.wire else {
            return;
        };
        loop {
            let Some(first_ready_s) = self.contending.iter().map(|c| c.ready_s).reduce(f64::min)
            else {
                return;
            };
            let start_s = self.bus_free_s.max(first_ready_s);
            if start_s > until_s || (start_s == until_s && !inclusive) {
                return;
            }
            let waiting = self
                .contending
                .iter()
                .enumerate()
                .filter(|(_, c)| c.ready_s <= start_s);
            let winner = if wire.arbitration {
                waiting.min_by_key(|(_, c)| (arbitration_key(&c.frame), c.seq))
            } else {
                waiting.min_by_key(|(_, c)| c.seq)
            };
            let Some((index, _)) = winner else {
                return;
            };
            let c = self.contending.remove(index);
            let end_s = start_s + f64::from(c.bits) / wire.bitrate_bps;
            self.bus_free_s = end_s;
            self.queue(c.from, c.frame, c.bits, end_s);
        }
    }

    /// Stamps `frame` receivable at `at_s` plus the latency (never before
    /// the frame queued last) and queues it for every endpoint but `from`
    /// (unless loopback); `bits` is its [`frame_bits`].
    fn queue(&mut self, from: Option<u64>, frame: CanAnyFrame, bits: u32, at_s: f64) {
        let t_s = (at_s + self.latency_s).max(self.last_delivery_s);
        self.last_delivery_s = t_s;
        self.stats.frames += 1;
        self.stats.bits += u64::from(bits);
        if matches!(frame, CanAnyFrame::Error(_)) {
            self.stats.error_frames += 1;
        }
        let item = Timestamped { t_s, frame };
        for (&id, slot) in &mut self.endpoints {
            if from == Some(id) && !self.config.loopback {
                continue;
            }
            if slot.queue.len() >= self.config.queue_capacity {
                slot.stats.dropped += 1;
            } else {
                slot.queue.push_back(item);
                slot.stats.received += 1;
            }
        }
    }

    /// Whether the loss fault takes the next frame.
    fn lose(&mut self) -> bool {
        self.loss_probability > 0.0 && unit_f64(&mut self.rng) < self.loss_probability
    }
}

impl VirtualBus {
    /// A new bus at time 0 with no endpoints and no faults.
    pub fn new(config: BusConfig) -> Self {
        let inner = Inner {
            config,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            time_s: 0.0,
            latency_s: 0.0,
            last_delivery_s: f64::NEG_INFINITY,
            loss_probability: 0.0,
            closed: false,
            next_id: 0,
            endpoints: BTreeMap::new(),
            muted: BTreeSet::new(),
            stats: BusStats::default(),
            wire: None,
            contending: Vec::new(),
            bus_free_s: f64::NEG_INFINITY,
            next_seq: 0,
        };
        Self {
            inner: Arc::new(Mutex::new(inner)),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Attaches a new endpoint; it receives every frame sent from now on.
    /// Names need not be unique (muting goes by name).
    pub fn endpoint(&self, name: &str) -> VirtualEndpoint {
        let mut inner = self.lock();
        let id = inner.next_id;
        inner.next_id += 1;
        let slot = Slot {
            name: name.to_owned(),
            queue: VecDeque::new(),
            stats: EndpointStats::default(),
        };
        inner.endpoints.insert(id, slot);
        VirtualEndpoint {
            bus: self.clone(),
            id,
            name: name.to_owned(),
        }
    }

    /// The configuration the bus was made with.
    pub fn config(&self) -> BusConfig {
        self.lock().config
    }

    /// Sets the bus time that stamps every frame sent afterwards, in seconds.
    /// Time only moves forward: a smaller or non-finite value is ignored.
    pub fn set_time_s(&self, t_s: f64) {
        let mut inner = self.lock();
        if t_s.is_finite() && t_s > inner.time_s {
            inner.arbitrate(t_s, false);
            inner.time_s = t_s;
        }
    }

    /// Switches wire timing on (or off with `None`): from now on each frame
    /// waits for the bus, takes its length in bits at the bit rate, and is
    /// receivable when it ends. Frames sent at one bus time contend for the
    /// bus together; they are put on the wire when the bus time moves on
    /// or [`next_arrival_s`](Self::next_arrival_s) is asked. A rate that is
    /// not positive and finite is ignored.
    pub fn set_wire_timing(&self, wire: Option<WireTiming>) {
        let mut inner = self.lock();
        let now_s = inner.time_s;
        inner.arbitrate(now_s, true);
        match wire {
            Some(w) if !(w.bitrate_bps.is_finite() && w.bitrate_bps > 0.0) => {}
            _ => inner.wire = wire,
        }
    }

    /// The earliest time after the bus time at which a frame becomes
    /// receivable somewhere (or, under wire timing, a waiting frame goes on
    /// the wire); none when nothing is on its way. Under wire timing the
    /// frames sent so far at the bus time are arbitrated first: the caller
    /// says by asking that no more will be sent at this time.
    pub fn next_arrival_s(&self) -> Option<f64> {
        let mut inner = self.lock();
        let now_s = inner.time_s;
        inner.arbitrate(now_s, true);
        let queued = inner
            .endpoints
            .values()
            .filter_map(|slot| slot.queue.iter().map(|item| item.t_s).find(|t| *t > now_s));
        let waiting = inner
            .contending
            .iter()
            .map(|c| c.ready_s.max(inner.bus_free_s));
        queued.chain(waiting).reduce(f64::min)
    }

    /// The bus time, in seconds.
    pub fn time_s(&self) -> f64 {
        self.lock().time_s
    }

    /// Closes the bus: every later send fails with [`TransportError::Closed`],
    /// nothing more is injected, and a [`Transport`](crate::transport::Transport)
    /// receive returns `Closed` once its queue is empty.
    pub fn close(&self) {
        self.lock().closed = true;
    }

    /// Whether [`close`](Self::close) was called.
    pub fn is_closed(&self) -> bool {
        self.lock().closed
    }

    /// Bus-wide counters.
    pub fn stats(&self) -> BusStats {
        self.lock().stats
    }

    /// Counters of every attached endpoint, in the order they were attached.
    pub fn endpoint_stats(&self) -> Vec<(String, EndpointStats)> {
        let inner = self.lock();
        let slots = inner.endpoints.values();
        slots.map(|s| (s.name.clone(), s.stats)).collect()
    }

    /// Bus load in percent of `bits_delta` bits carried over `dt_s` seconds at
    /// [`BusConfig::bitrate_bps`]; 0 when `dt_s` or the bit rate is not positive.
    pub fn load_percent(&self, bits_delta: u64, dt_s: f64) -> f64 {
        let capacity_bits = self.lock().config.bitrate_bps * dt_s;
        if capacity_bits > 0.0 {
            100.0 * bits_delta as f64 / capacity_bits
        } else {
            0.0
        }
    }

    /// Fault: each frame sent from now on is lost for every receiver with
    /// probability `p`, drawn from the bus's seeded RNG. Values outside 0..=1
    /// are clamped; NaN is ignored. Injected frames are never lost.
    pub fn set_loss_probability(&self, p: f64) {
        if !p.is_nan() {
            self.lock().loss_probability = p.clamp(0.0, 1.0);
        }
    }

    /// Fault: frames sent from now on become receivable only when the bus
    /// time reaches their send time plus `latency_s`. Order is kept: after a
    /// latency decrease a frame waits for the ones sent before it. A negative
    /// value counts as 0; a non-finite one is ignored.
    pub fn set_latency_s(&self, latency_s: f64) {
        if latency_s.is_finite() {
            self.lock().latency_s = latency_s.max(0.0);
        }
    }

    /// Fault: a muted endpoint's sends are discarded (and counted in
    /// [`BusStats::muted`]); it still receives. Applies to every endpoint with
    /// that name, also ones attached later.
    pub fn set_muted(&self, endpoint_name: &str, muted: bool) {
        let mut inner = self.lock();
        if muted {
            inner.muted.insert(endpoint_name.to_owned());
        } else {
            inner.muted.remove(endpoint_name);
        }
    }

    /// Fault: puts a frame from nowhere on the bus, for every endpoint.
    /// Counted in `injected`, `frames` and `bits`; ignored on a closed bus.
    pub fn inject(&self, frame: CanAnyFrame) {
        let mut inner = self.lock();
        if !inner.closed {
            inner.stats.injected += 1;
            inner.deliver(None, frame);
        }
    }

    /// Fault: injects `count` [`random_frame`]s drawn from the bus's seeded
    /// RNG, and returns them in the order they were put on the bus.
    pub fn inject_random_burst(&self, count: usize) -> Vec<CanAnyFrame> {
        let mut inner = self.lock();
        let frames: Vec<CanAnyFrame> = (0..count).map(|_| random_frame(&mut inner.rng)).collect();
        if !inner.closed {
            for &frame in &frames {
                inner.stats.injected += 1;
                inner.deliver(None, frame);
            }
        }
        frames
    }
}

impl VirtualEndpoint {
    /// The name it was attached with.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The bus it is attached to.
    pub fn bus(&self) -> &VirtualBus {
        &self.bus
    }

    /// Sends a frame to every other endpoint (subject to the faults).
    ///
    /// A muted or lost frame still succeeds, as on a real bus the sender
    /// cannot tell. Fails only with [`TransportError::Closed`].
    pub fn send(&mut self, frame: &CanAnyFrame) -> Result<(), TransportError> {
        let mut guard = self.bus.lock();
        let inner = &mut *guard;
        if inner.closed {
            return Err(TransportError::Closed);
        }
        let slot = inner
            .endpoints
            .get_mut(&self.id)
            .ok_or(TransportError::Closed)?;
        slot.stats.sent += 1;
        if inner.muted.contains(&slot.name) {
            inner.stats.muted += 1;
        } else if inner.lose() {
            inner.stats.lost += 1;
        } else {
            inner.deliver(Some(self.id), *frame);
        }
        Ok(())
    }

    /// The oldest queued frame, if the bus time has reached its timestamp.
    pub fn try_recv(&mut self) -> Option<Timestamped> {
        self.recv_checked().ok().flatten()
    }

    /// As [`try_recv`](Self::try_recv), but [`TransportError::Closed`] once
    /// the bus is closed and the queue is empty.
    pub(crate) fn recv_checked(&mut self) -> Result<Option<Timestamped>, TransportError> {
        let mut inner = self.bus.lock();
        let time_s = inner.time_s;
        let closed = inner.closed;
        let queue = match inner.endpoints.get_mut(&self.id) {
            Some(slot) => &mut slot.queue,
            None => return Err(TransportError::Closed),
        };
        match queue.front() {
            Some(item) if item.t_s <= time_s => Ok(queue.pop_front()),
            None if closed => Err(TransportError::Closed),
            _ => Ok(None),
        }
    }

    /// Number of frames receivable now.
    pub fn pending(&self) -> usize {
        let inner = self.bus.lock();
        let time_s = inner.time_s;
        let slot = inner.endpoints.get(&self.id);
        slot.map_or(0, |s| s.queue.partition_point(|item| item.t_s <= time_s))
    }

    /// Number of frames in the queue, receivable now or still delayed.
    pub fn queued(&self) -> usize {
        let inner = self.bus.lock();
        inner.endpoints.get(&self.id).map_or(0, |s| s.queue.len())
    }

    /// Its counters.
    pub fn stats(&self) -> EndpointStats {
        let inner = self.bus.lock();
        inner
            .endpoints
            .get(&self.id)
            .map_or_else(EndpointStats::default, |s| s.stats)
    }
}

impl Drop for VirtualEndpoint {
    fn drop(&mut self) {
        self.bus.lock().endpoints.remove(&self.id);
    }
}

impl BusLoadMeter {
    /// Starts measuring from the bus's current counters and time.
    pub fn new(bus: &VirtualBus) -> Self {
        let inner = bus.lock();
        Self {
            last: inner.stats,
            last_t_s: inner.time_s,
        }
    }

    /// Bus load in percent since the previous sample (or `new`), over bus
    /// time; 0 when no bus time has passed.
    pub fn sample(&mut self, bus: &VirtualBus) -> f64 {
        let (stats, t_s) = {
            let inner = bus.lock();
            (inner.stats, inner.time_s)
        };
        let load = bus.load_percent(stats.bits_since(&self.last), t_s - self.last_t_s);
        self.last = stats;
        self.last_t_s = t_s;
        load
    }
}

/// On-wire length in bits that the bus counts for `frame`.
///
/// - classic data frame: exact, [`classic_frame_bits`];
/// - CAN FD frame: [`fd_worst_case_bits`] for its length and BRS flag,
///   nominal plus data-phase bits;
/// - remote frame: [`classic_bound_bits`] for no data (55 standard, 80
///   extended), which a remote frame, a data frame without data field, cannot
///   exceed;
/// - error frame: [`ERROR_FRAME_BITS`].
pub fn frame_bits(frame: &CanAnyFrame) -> u32 {
    match frame {
        CanAnyFrame::Normal(f) => classic_frame_bits(f.id(), f.data()),
        CanAnyFrame::Remote(f) => classic_bound_bits(f.is_extended(), 0),
        CanAnyFrame::Error(_) => ERROR_FRAME_BITS,
        CanAnyFrame::Fd(f) => {
            let bits = fd_worst_case_bits(f.id(), f.data().len(), f.is_brs());
            bits.nominal_bits + bits.data_bits
        }
    }
}

/// A random classic data frame: 11-bit identifier, 0..=8 random data bytes.
///
/// Half of the identifiers are drawn from pamrig's own ranges (0x080..0x090
/// SYNC and EMCY, 0x181..0x190 samples, 0x201..0x210 setpoints), the others
/// from all 2048.
pub fn random_frame<R: Rng + ?Sized>(rng: &mut R) -> CanAnyFrame {
    let raw = if rng.next_u32() & 1 == 0 {
        let (first, count) = PROTOCOL_ID_RANGES[(rng.next_u32() % 3) as usize];
        first + (rng.next_u32() % u32::from(count)) as u16
    } else {
        (rng.next_u32() & 0x7FF) as u16
    };
    let len = (rng.next_u32() % 9) as usize;
    let mut data = [0u8; 8];
    rng.fill_bytes(&mut data[..len]);
    let id = StandardId::new(raw).unwrap_or(StandardId::ZERO);
    CanAnyFrame::Normal(CanDataFrame::new(id, &data[..len]).unwrap_or_default())
}

/// Uniform in [0, 1), from the top 53 bits of a `u64`.
fn unit_f64<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}
