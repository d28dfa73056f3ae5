//! The host's side of the bus: SYNC producer, sample collection, supervision, NMT and e-stop.
//!
//! A [`Session`] owns a [`Link`] to the nodes (the built-in simulated rig in
//! lockstep, or a SocketCAN interface in lockstep or real time). Each
//! [`Session::cycle_with`] sends SYNC k, collects the samples that carry
//! counter k until the link's deadline (a missing one is replaced by the
//! node's last sample and counted), asks the caller's control law for the
//! three setpoints if a run is on, and sends them (`Hold` when no run is
//! on). The session knows no control law: the experiment hands it one per
//! cycle.
//!
//! Supervision: a node whose heartbeat is older than three heartbeat periods,
//! or that missed `max_missed` samples in a row, is lost; the session then
//! sends every node to its safe state (NMT Stop) and stays faulted until
//! [`Session::start`] is called again. [`Session::estop`] does the same on
//! request. A node whose heartbeat reports another protocol version than
//! the host's ([`PROTOCOL_VERSION`]) cannot be read: [`Session::boot`]
//! refuses it, its samples are counted as rejected, and one that appears
//! later (a node reflashed and booted again) is lost like a silent one.
//!
//! Foreign transmitters: the host owns NMT, SYNC and every SETPOINT_n
//! ([`Owner`]) and never receives its own frames back, so every frame it
//! receives on one of them came from another transmitter. Such frames are
//! counted per identifier ([`Session::foreign_by_id`]) and reported as a
//! fault; a node that sees its own identifiers used reports it by EMCY
//! (`0xFF30`). [`Supervision::foreign_policy`] says whether the session then
//! goes on (`warn`) or sends every node to its safe state (`stop`).
//!
//! Faults are counted, not repeated ([`FaultLog`]).
//!
//! Every frame sent and received passes the session's [`FrameTap`], which is
//! how the MCAP recorder sees the traffic.

use std::collections::{BTreeMap, VecDeque};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use pamrig_protocol::embedded_can::{Frame as _, Id};
use pamrig_protocol::{
    ErrorCode, Message, MessageKind, NmtCommand, NmtCommandSpecifier, NmtState, NmtTarget, NodeId,
    NodeSample, NodeSetpoint, Owner, PROTOCOL_VERSION, SdoFrame, SetpointMode, StatusFlags,
    SyncCounter,
};
use pamrig_sim::PlantFile;
use pamrig_sim::bus::{BusConfig, BusLoadMeter, VirtualBus, VirtualEndpoint};
use pamrig_sim::host_timing::SyncRelease;
use pamrig_sim::rig::Rig;
use pamrig_sim::transport::{SocketCanTransport, Transport, TransportError};
use socketcan::{CanAnyFrame, CanFrame};

use pamrig_record::fault_log::{CountedFault, FaultLog};
use pamrig_timing::pacing::{Pacer, Release, SyncTiming, SyncTimingReport};

/// The driver nodes' ids, muscle 1..3.
pub const NODES: [u8; 3] = [1, 2, 3];

/// The built-in rig's bus endpoints of nodes 1–3.
const NODE_ENDPOINTS: [&str; 3] = ["node1", "node2", "node3"];

/// Heartbeat period the nodes use, s.
pub const HEARTBEAT_PERIOD_S: f64 = 0.1;

pub use pamrig_record::Direction;

mod lss;

/// Sees every frame the session sends and receives: direction, time (s, the
/// link's clock) and the frame.
pub type FrameTap = Box<dyn FnMut(Direction, f64, &CanAnyFrame) + Send>;

/// The host's connection to the nodes.
pub trait Link: Send {
    /// Where the nodes are, in words: "built-in simulated rig", "can0".
    fn describe(&self) -> String;
    /// Interface name for records ("sim" on the built-in rig).
    fn iface(&self) -> &str;
    /// The link's clock, s: simulated time on the built-in rig, time since
    /// opening on an interface.
    fn time_s(&self) -> f64;
    /// Sends one frame.
    fn send(&mut self, frame: &CanAnyFrame) -> Result<(), TransportError>;
    /// Lets the other side handle what was sent: on the built-in rig the
    /// rig runs (a SYNC advances it one period); on an interface nothing.
    fn settle(&mut self) -> Result<(), TransportError>;
    /// The next received frame with its time, waiting at most until
    /// `deadline` (`None`: do not wait).
    fn recv(
        &mut self,
        deadline: Option<Instant>,
    ) -> Result<Option<(f64, CanAnyFrame)>, TransportError>;
    /// Until when the samples of a SYNC sent now are waited for (`None`:
    /// take what is there, the lockstep rig has answered already).
    fn sample_deadline(&self) -> Option<Instant>;
    /// Waits until the next SYNC is due and says how its release went
    /// (real time), or returns `None` at once (lockstep).
    fn pace(&mut self) -> Option<Release>;
}

/// A link to the nodes and, when they are the built-in rig's, the view of
/// the simulated rig behind it: what a caller may look at or switch that a
/// real rig does not offer (the truth plant, the nodes' internals, faults).
pub struct RigLink {
    /// The link the session runs on.
    pub link: Box<dyn Link>,
    /// The simulated rig behind it, if it is one.
    pub sim: Option<SimHandle>,
}

impl From<BuiltinRig> for RigLink {
    fn from(rig: BuiltinRig) -> Self {
        Self {
            sim: Some(rig.handle()),
            link: Box::new(rig),
        }
    }
}

impl From<CanLink> for RigLink {
    fn from(link: CanLink) -> Self {
        Self {
            link: Box::new(link),
            sim: None,
        }
    }
}

/// What the built-in rig shares with its [`SimHandle`]s.
struct Shared {
    rig: Rig,
    /// Bus load over the last 100 ms of simulated time, percent.
    load_pct: f64,
}

/// The built-in rig seen from outside its link: the plant and its nodes,
/// the in-process bus and its load. Cloned freely; each call takes the
/// rig's lock for its own length only (the link's calls take it too, so a
/// caller never sees the rig in the middle of a period).
#[derive(Clone)]
pub struct SimHandle {
    shared: Arc<Mutex<Shared>>,
    bus: VirtualBus,
}

impl SimHandle {
    fn lock(&self) -> MutexGuard<'_, Shared> {
        self.shared.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// `f` of the plant and its nodes.
    pub fn with<R>(&self, f: impl FnOnce(&Rig) -> R) -> R {
        f(&self.lock().rig)
    }

    /// `f` of the plant and its nodes, to switch faults at run time.
    pub fn with_mut<R>(&self, f: impl FnOnce(&mut Rig) -> R) -> R {
        f(&mut self.lock().rig)
    }

    /// The in-process bus (frame loss, muted nodes, counters).
    pub fn bus(&self) -> &VirtualBus {
        &self.bus
    }

    /// Bus load over the last 100 ms of simulated time, percent of 1 Mbit/s.
    pub fn load_percent(&self) -> f64 {
        self.lock().load_pct
    }

    /// Puts the plant's bus faults in force at `t_s` (frame loss, latency,
    /// silenced nodes, random frames: the plant file's and those switched
    /// at run time); whoever drives the rig calls it every cycle.
    pub fn apply_bus_faults(&self, t_s: f64) {
        self.lock()
            .rig
            .plant_mut()
            .faults_mut()
            .apply_to_bus(t_s, &self.bus, NODE_ENDPOINTS);
    }
}

/// The built-in simulated rig: plant, three nodes and the host's port on one in-process bus.
pub struct BuiltinRig {
    bus: VirtualBus,
    port: VirtualEndpoint,
    shared: Arc<Mutex<Shared>>,
    meter: BusLoadMeter,
    load_sampled_s: f64,
    pacer: Option<Pacer>,
    /// With `[truth.bus_timing]`: the SYNC slots and release errors.
    release: Option<SyncRelease>,
}

impl BuiltinRig {
    /// The rig with its nodes' files in `dir` ([`Rig::with_storage`]):
    /// settings and flash outlive the rig; the bootloaders trust
    /// `trusted_key`.
    pub fn with_storage(
        self,
        dir: &std::path::Path,
        trusted_key: [u8; 32],
    ) -> Result<Self, pamrig_sim::program_store::FirmwareFileError> {
        self.lock().rig.use_storage(dir, trusted_key)?;
        Ok(self)
    }

    /// The rig of `plant`, for a host that sends SYNC every `sync_period_s`.
    pub fn new(plant: &PlantFile, sync_period_s: f64) -> Self {
        let bus = VirtualBus::new(BusConfig {
            seed: plant.seed,
            ..BusConfig::default()
        });
        let port = bus.endpoint("host");
        let ports: Vec<Box<dyn Transport>> = NODE_ENDPOINTS
            .iter()
            .map(|name| Box::new(bus.endpoint(name)) as Box<dyn Transport>)
            .collect();
        let rig = Rig::new(plant, ports, sync_period_s).with_wire_clock(plant, &bus);
        let release = plant
            .truth
            .bus_timing
            .as_ref()
            .map(|spec| SyncRelease::new(spec, plant.seed, sync_period_s));
        let meter = BusLoadMeter::new(&bus);
        Self {
            bus,
            port,
            shared: Arc::new(Mutex::new(Shared { rig, load_pct: 0.0 })),
            meter,
            load_sampled_s: 0.0,
            pacer: None,
            release,
        }
    }

    /// The same rig in real time: each SYNC waits for its slot of `pacer`
    /// on the wall clock, and the rig still runs one period per SYNC.
    pub fn paced(mut self, pacer: Pacer) -> Self {
        self.pacer = Some(pacer);
        self
    }

    /// The view of this rig that stays with the caller once the rig is a
    /// session's link.
    pub fn handle(&self) -> SimHandle {
        SimHandle {
            shared: self.shared.clone(),
            bus: self.bus.clone(),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Shared> {
        self.shared.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Link for BuiltinRig {
    fn describe(&self) -> String {
        if self.pacer.is_some() {
            "built-in simulated rig (real time)".to_owned()
        } else {
            "built-in simulated rig".to_owned()
        }
    }

    fn iface(&self) -> &str {
        "sim"
    }

    fn time_s(&self) -> f64 {
        // With bus timing the host's clock is its SYNC slots: the plant
        // runs on past each slot by the cycle's frame times.
        match self.release.as_ref().and_then(SyncRelease::last_slot_s) {
            Some(slot_s) => slot_s,
            None => self.lock().rig.plant().time_s(),
        }
    }

    fn send(&mut self, frame: &CanAnyFrame) -> Result<(), TransportError> {
        if let Some(release) = &mut self.release
            && is_sync(frame)
        {
            self.bus
                .set_time_s(release.next_release_s(self.bus.time_s()));
        }
        self.port.send(frame)
    }

    fn settle(&mut self) -> Result<(), TransportError> {
        let mut shared = self.shared.lock().unwrap_or_else(PoisonError::into_inner);
        let t_s = shared.rig.plant().time_s();
        self.bus.set_time_s(t_s);
        shared.rig.service_timed()?;
        if t_s - self.load_sampled_s >= 0.1 {
            shared.load_pct = self.meter.sample(&self.bus);
            self.load_sampled_s = t_s;
        }
        Ok(())
    }

    fn recv(
        &mut self,
        _deadline: Option<Instant>,
    ) -> Result<Option<(f64, CanAnyFrame)>, TransportError> {
        Ok(self.port.try_recv().map(|item| (item.t_s, item.frame)))
    }

    fn sample_deadline(&self) -> Option<Instant> {
        None
    }

    fn pace(&mut self) -> Option<Release> {
        self.pacer.as_mut().map(Pacer::wait)
    }
}

/// How the host keeps time on an interface.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pacing {
    /// SYNC every period of the wall clock; samples are waited for until
    /// three quarters of a period after their SYNC (the controller and the
    /// setpoints take the rest).
    Realtime,
    /// The next SYNC goes out as soon as the samples of the last one are in
    /// (or `timeout` passed): for a simulated rig in lockstep on the other
    /// side of the interface.
    Lockstep {
        /// How long to wait for a cycle's samples.
        timeout: Duration,
    },
}

/// The nodes on a SocketCAN interface.
pub struct CanLink {
    transport: SocketCanTransport,
    iface: String,
    opened: Instant,
    period: Duration,
    pacing: Pacing,
    pacer: Pacer,
    last_sync: Instant,
    syncs: u64,
}

impl CanLink {
    /// Opens `iface` (classic CAN) for a SYNC period of `sync_period_s`.
    pub fn open(iface: &str, sync_period_s: f64, pacing: Pacing) -> Result<Self, TransportError> {
        let transport = SocketCanTransport::open(iface, false)?;
        let now = Instant::now();
        let period = Duration::from_secs_f64(sync_period_s.max(1e-4));
        Ok(Self {
            transport,
            iface: iface.to_owned(),
            opened: now,
            period,
            pacing,
            pacer: Pacer::new(period, Duration::ZERO),
            last_sync: now,
            syncs: 0,
        })
    }

    /// In real time, busy-waits the last `spin` before each SYNC's slot
    /// instead of sleeping through it ([`Pacer::new`]).
    pub fn with_spin(mut self, spin: Duration) -> Self {
        self.pacer = Pacer::new(self.period, spin);
        self
    }
}

impl Link for CanLink {
    fn describe(&self) -> String {
        match self.pacing {
            Pacing::Realtime => format!("{} (real time)", self.iface),
            Pacing::Lockstep { .. } => format!("{} (lockstep)", self.iface),
        }
    }

    fn iface(&self) -> &str {
        &self.iface
    }

    fn time_s(&self) -> f64 {
        match self.pacing {
            Pacing::Realtime => self.opened.elapsed().as_secs_f64(),
            // The rig on the other side advances one period per SYNC: its
            // clock, not the wall's, is the one its heartbeats follow.
            Pacing::Lockstep { .. } => self.syncs as f64 * self.period.as_secs_f64(),
        }
    }

    fn send(&mut self, frame: &CanAnyFrame) -> Result<(), TransportError> {
        if is_sync(frame) {
            self.last_sync = Instant::now();
            self.syncs += 1;
        }
        self.transport.send(frame)
    }

    fn settle(&mut self) -> Result<(), TransportError> {
        Ok(())
    }

    fn recv(
        &mut self,
        deadline: Option<Instant>,
    ) -> Result<Option<(f64, CanAnyFrame)>, TransportError> {
        let item = match deadline {
            None => self.transport.try_recv()?,
            Some(d) => {
                let left = d.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    self.transport.try_recv()?
                } else {
                    self.transport.recv_timeout(left)?
                }
            }
        };
        Ok(item.map(|item| (self.time_s(), item.frame)))
    }

    fn sample_deadline(&self) -> Option<Instant> {
        Some(match self.pacing {
            Pacing::Realtime => self.last_sync + self.period * 3 / 4,
            Pacing::Lockstep { timeout } => self.last_sync + timeout,
        })
    }

    fn pace(&mut self) -> Option<Release> {
        (self.pacing == Pacing::Realtime).then(|| self.pacer.wait())
    }
}

/// A protocol identifier's DBC name ("SYNC", "SETPOINT_2"), or its hex
/// value for one outside the protocol.
pub fn id_name(raw: u16) -> String {
    use pamrig_protocol::lss;
    match raw {
        lss::LSS_MASTER_ID => return lss::LSS_MASTER_NAME.to_owned(),
        lss::LSS_SLAVE_ID => return lss::LSS_SLAVE_NAME.to_owned(),
        _ => {}
    }
    let id = pamrig_protocol::embedded_can::StandardId::new(raw).map(Id::Standard);
    match id.map(MessageKind::classify) {
        Some(Ok((kind, Some(node)))) => format!("{}_{node}", kind.dbc_prefix()),
        Some(Ok((kind, None))) => kind.dbc_prefix().to_owned(),
        _ => format!("0x{raw:03X}"),
    }
}

/// Emergencies kept per node for the GUI (the fault log counts them all).
const MAX_EMERGENCIES_KEPT: usize = 32;

fn is_sync(frame: &CanAnyFrame) -> bool {
    !matches!(frame, CanAnyFrame::Error(_))
        && matches!(Message::decode(frame), Ok(Message::Sync(_)))
}

/// Where a session stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SessionState {
    /// Waiting for every node's boot-up or heartbeat.
    Booting,
    /// Every node is there, none started.
    Ready,
    /// Nodes operational, valves held closed, no controller.
    Holding,
    /// The controller runs.
    Running,
    /// Every node was sent to its safe state on request.
    EStopped,
    /// Every node was sent to its safe state after a supervision fault.
    Faulted,
}

impl SessionState {
    /// The state in words.
    pub fn name(self) -> &'static str {
        match self {
            Self::Booting => "booting",
            Self::Ready => "ready",
            Self::Holding => "holding",
            Self::Running => "running",
            Self::EStopped => "e-stopped",
            Self::Faulted => "faulted",
        }
    }

    fn expects_samples(self) -> bool {
        matches!(self, Self::Holding | Self::Running)
    }
}

/// Supervision settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Supervision {
    /// SYNC period, s.
    pub sync_period_s: f64,
    /// Consecutive missed samples of one node that stop the run.
    pub max_missed: u32,
    /// Heartbeat age that makes a node lost, s.
    pub heartbeat_timeout_s: f64,
    /// Whether a foreign transmitter sends every node to its safe state
    /// (while the nodes are ready, holding or running); otherwise it is
    /// only counted and reported.
    pub stop_on_foreign: bool,
}

impl Default for Supervision {
    fn default() -> Self {
        Self {
            sync_period_s: 0.002,
            max_missed: 10,
            heartbeat_timeout_s: 3.0 * HEARTBEAT_PERIOD_S,
            stop_on_foreign: false,
        }
    }
}

/// What the host knows of one node.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeView {
    /// The node's id.
    pub id: u8,
    /// NMT state from its last heartbeat.
    pub nmt: Option<NmtState>,
    /// Time of its last heartbeat, s (link clock).
    pub heartbeat_at_s: Option<f64>,
    /// The protocol version its last heartbeat reported.
    pub protocol_version: Option<u8>,
    /// Its last sample.
    pub sample: Option<NodeSample>,
    /// Whether the sample of this cycle arrived.
    pub fresh: bool,
    /// Consecutive cycles without its sample.
    pub missed_run: u32,
    /// Its last emergencies, in words (at most 32; a repeat of the last
    /// one is not added again: the session's fault log counts them all).
    pub emergencies: Vec<String>,
    /// The node's error code is non-zero (its last EMCY reported a fault).
    pub in_error: bool,
    /// The last setpoint sent to it.
    pub setpoint: Option<NodeSetpoint>,
    /// The most frames on its own identifiers from another transmitter its
    /// EMCYs (`0xFF30`) reported.
    pub foreign_reported: u16,
}

impl NodeView {
    /// What is wrong with the node, in words: its last sample's status
    /// flags and whether its last EMCY reported an error.
    pub fn faults_in_words(&self) -> Vec<String> {
        let mut words = Vec::new();
        if let Some(s) = self.sample {
            for (flag, text) in [
                (StatusFlags::WATCHDOG, "watchdog tripped"),
                (StatusFlags::OVERPRESSURE, "overpressure"),
                (StatusFlags::SENSOR_FAULT, "sensor fault"),
                (StatusFlags::SETPOINT_STALE, "stale setpoint"),
                (StatusFlags::SETPOINT_INVALID, "invalid setpoint"),
                (StatusFlags::DUTY_SATURATED, "duty saturated"),
            ] {
                if s.status.contains(flag) {
                    words.push(text.to_owned());
                }
            }
        }
        if self.in_error
            && let Some(last) = self.emergencies.last()
        {
            words.push(last.clone());
        }
        words
    }

    /// Heartbeat age at `now_s`, s.
    pub fn heartbeat_age_s(&self, now_s: f64) -> Option<f64> {
        self.heartbeat_at_s.map(|t| (now_s - t).max(0.0))
    }

    /// The protocol version the node reported, if it is not the host's.
    pub fn foreign_protocol(&self) -> Option<u8> {
        self.protocol_version.filter(|v| *v != PROTOCOL_VERSION)
    }
}

/// Counters of the session.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SessionStats {
    /// SYNC cycles run.
    pub cycles: u64,
    /// Frames received.
    pub frames_rx: u64,
    /// Frames sent.
    pub frames_tx: u64,
    /// Received frames that are not of the protocol (bad id, length or
    /// content); frames on the host's own identifiers are counted in
    /// `foreign_frames` instead.
    pub rejected_frames: u64,
    /// Received frames on the host's own identifiers (NMT, SYNC,
    /// SETPOINT_n): another transmitter's.
    pub foreign_frames: u64,
    /// Error frames received.
    pub error_frames: u64,
    /// Samples that did not arrive in their cycle.
    pub missed_samples: u64,
}

/// What one cycle did.
#[derive(Clone, Debug, PartialEq)]
pub struct Cycle {
    /// Link time at the SYNC, s.
    pub t_s: f64,
    /// The SYNC counter.
    pub sync: SyncCounter,
    /// The session's state after the cycle.
    pub state: SessionState,
    /// Whether the control law ran and its setpoints went out.
    pub controlled: bool,
    /// The last sample of each node (this cycle's if fresh).
    pub samples: [Option<NodeSample>; 3],
    /// Whether each sample is this cycle's.
    pub fresh: [bool; 3],
}

/// What the control law asks of one node's pressure loop in one cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PressureSetpoint {
    /// p_d, Pa gauge.
    pub p_d_pa: f64,
    /// ṗ_dc, Pa/s.
    pub p_dot_dc_pa_s: f64,
    /// (f_tᵀ z2)ᵢ, m³/s.
    pub coupling_m3_s: f64,
}

/// Why the session cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// A node did not boot.
    #[error("node {0} sent no boot-up message or heartbeat within {1:.1} s")]
    NoBootUp(u8, f64),
    /// A node speaks another version of the wire protocol.
    #[error(
        "node {node} speaks protocol version {node_version}, this host version {}: \
         update the node's firmware or the host",
        PROTOCOL_VERSION
    )]
    ProtocolVersion {
        /// The node.
        node: u8,
        /// The version its heartbeat reported.
        node_version: u8,
    },
    /// The link failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// The host's session with the three nodes.
pub struct Session {
    link: Box<dyn Link>,
    tap: Option<FrameTap>,
    supervision: Supervision,
    sync: SyncCounter,
    state: SessionState,
    nodes: [NodeView; 3],
    stats: SessionStats,
    faults: FaultLog,
    foreign_by_id: BTreeMap<u16, u64>,
    foreign_new: bool,
    start_cycle: u64,
    timing: Option<SyncTiming>,
    /// SDO responses of each node received outside [`Session::sdo_exchange`].
    sdo_inbox: [VecDeque<SdoFrame>; 3],
    /// Every node id heard on the bus (not only the rig's three).
    heard: BTreeMap<u8, HeardNode>,
}

/// What the bus said of one node id: its last heartbeat and its boot-ups.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeardNode {
    /// NMT state of its last heartbeat (or boot-up).
    pub nmt: NmtState,
    /// Time of its last heartbeat, s (link clock).
    pub at_s: f64,
    /// The protocol version its last heartbeat reported.
    pub protocol_version: u8,
    /// Boot-up messages heard.
    pub boot_ups: u32,
}

/// SDO responses kept per node for [`Session::sdo_poll`]; older ones are dropped.
const SDO_INBOX: usize = 8;

impl Session {
    /// A session on `link`.
    pub fn new(link: Box<dyn Link>, supervision: Supervision) -> Self {
        Self {
            link,
            tap: None,
            supervision,
            sync: SyncCounter::FIRST,
            state: SessionState::Booting,
            nodes: NODES.map(|id| NodeView {
                id,
                ..NodeView::default()
            }),
            stats: SessionStats::default(),
            faults: FaultLog::new(),
            foreign_by_id: BTreeMap::new(),
            foreign_new: false,
            start_cycle: 0,
            timing: None,
            sdo_inbox: Default::default(),
            heard: BTreeMap::new(),
        }
    }

    /// Every node id whose boot-up or heartbeat the session has received,
    /// by id: the rig's own nodes and any other.
    pub fn heard(&self) -> &BTreeMap<u8, HeardNode> {
        &self.heard
    }

    /// Takes in every frame for `duration` of wall-clock time without
    /// sending any (a bus census next to another host's experiment must not
    /// add a SYNC). Frames are handled as in a cycle.
    pub fn listen(&mut self, duration: Duration) -> Result<(), SessionError> {
        let deadline = Instant::now() + duration;
        let mut fresh = [false; 3];
        while let Some((t, frame)) = self.link.recv(Some(deadline))? {
            self.handle(t, &frame, &mut fresh);
        }
        Ok(())
    }

    /// Sets the tap that sees every frame.
    pub fn set_tap(&mut self, tap: Option<FrameTap>) {
        self.tap = tap;
    }

    /// The link.
    pub fn link(&self) -> &dyn Link {
        self.link.as_ref()
    }

    /// The link, for the built-in rig's run-time faults.
    pub fn link_mut(&mut self) -> &mut dyn Link {
        self.link.as_mut()
    }

    /// Ends the session and gives its link back (to a run that opens its
    /// own session on the same nodes, after LSS gave them their ids).
    pub fn into_link(self) -> Box<dyn Link> {
        self.link
    }

    /// Where the session stands.
    pub fn state(&self) -> SessionState {
        self.state
    }

    /// The nodes as the host sees them.
    pub fn nodes(&self) -> &[NodeView; 3] {
        &self.nodes
    }

    /// Counters.
    pub fn stats(&self) -> SessionStats {
        self.stats
    }

    /// How SYNC kept its time so far, when the link paces it on the wall
    /// clock (`None` in lockstep).
    pub fn sync_timing(&self) -> Option<SyncTimingReport> {
        self.timing.as_ref().map(SyncTiming::report)
    }

    /// The SYNC release errors, µs, since the last call (for the recorder).
    pub fn take_release_errors_us(&mut self) -> Vec<f32> {
        self.timing
            .as_mut()
            .map(SyncTiming::take_recent_errors_us)
            .unwrap_or_default()
    }

    /// Faults and emergencies so far, each counted once, in the order they
    /// first occurred.
    pub fn faults(&self) -> &[CountedFault] {
        self.faults.entries()
    }

    /// The fault log.
    pub fn fault_log(&self) -> &FaultLog {
        &self.faults
    }

    /// Frames received on the host's own identifiers, per identifier (raw
    /// 11-bit COB-ID; see [`id_name`]).
    pub fn foreign_by_id(&self) -> &BTreeMap<u16, u64> {
        &self.foreign_by_id
    }

    /// Whether a foreign transmitter stops the nodes from now on.
    pub fn set_stop_on_foreign(&mut self, stop: bool) {
        self.supervision.stop_on_foreign = stop;
    }

    /// The link's clock, s.
    pub fn time_s(&self) -> f64 {
        self.link.time_s()
    }

    fn send(&mut self, m: Message) -> Result<(), SessionError> {
        // Every message the host sends is in range by construction; one that
        // is not is saturated by the encoder, never refused.
        let Ok(e) = m.encode::<CanFrame>() else {
            return Ok(());
        };
        let frame = CanAnyFrame::from(e.frame);
        self.link.send(&frame)?;
        self.stats.frames_tx += 1;
        if let Some(tap) = &mut self.tap {
            tap(Direction::Tx, self.link.time_s(), &frame);
        }
        Ok(())
    }

    fn nmt(&mut self, command: NmtCommandSpecifier, target: NmtTarget) -> Result<(), SessionError> {
        self.send(Message::Nmt(NmtCommand { command, target }))
    }

    fn handle(&mut self, t_s: f64, frame: &CanAnyFrame, fresh: &mut [bool; 3]) {
        self.stats.frames_rx += 1;
        if let Some(tap) = &mut self.tap {
            tap(Direction::Rx, t_s, frame);
        }
        if matches!(frame, CanAnyFrame::Error(_)) {
            self.stats.error_frames += 1;
            return;
        }
        if let id @ Id::Standard(raw) = frame.id()
            && Owner::of(id) == Some(Owner::Host)
        {
            self.on_foreign(t_s, raw.as_raw());
            return;
        }
        let Ok(m) = Message::decode(frame) else {
            self.stats.rejected_frames += 1;
            return;
        };
        if let Message::Heartbeat(n, h) = &m {
            let heard = self.heard.entry(n.get()).or_insert(HeardNode {
                nmt: h.state,
                at_s: t_s,
                protocol_version: h.protocol_version,
                boot_ups: 0,
            });
            heard.nmt = h.state;
            heard.at_s = t_s;
            heard.protocol_version = h.protocol_version;
            if h.state == NmtState::BootUp {
                heard.boot_ups += 1;
            }
        }
        let index = m
            .node()
            .and_then(|n| NODES.iter().position(|id| *id == n.get()));
        match (m, index) {
            // A sample of an earlier SYNC came too late for its cycle.
            // A node of another protocol version lays its sample out differently.
            (Message::Sample(..), Some(i)) if self.nodes[i].foreign_protocol().is_some() => {
                self.stats.rejected_frames += 1;
            }
            (Message::Sample(_, s), Some(i)) if s.sync == self.sync => {
                self.nodes[i].sample = Some(s);
                fresh[i] = true;
            }
            (Message::Heartbeat(_, h), Some(i)) => {
                self.nodes[i].nmt = Some(h.state);
                self.nodes[i].heartbeat_at_s = Some(t_s);
                self.nodes[i].protocol_version = Some(h.protocol_version);
            }
            (Message::Emergency(n, e), Some(i)) => {
                let in_error = e.code != ErrorCode::NO_ERROR;
                self.nodes[i].in_error = in_error;
                if e.code == ErrorCode::FOREIGN_TRANSMITTER {
                    let count = u16::from_le_bytes([e.data[3], e.data[4]]);
                    let node = &mut self.nodes[i];
                    node.foreign_reported = node.foreign_reported.max(count);
                    self.foreign_new = true;
                }
                if in_error {
                    // A code pamrig's nodes never send is likely another
                    // transmitter's, but the host cannot tell: it says so.
                    let origin = if e.code.is_pamrig_code() {
                        ""
                    } else {
                        " (not a code pamrig's nodes send)"
                    };
                    let text = format!(
                        "node {n}: EMCY 0x{:04X} {}{origin}",
                        e.code.0,
                        e.code.describe()
                    );
                    let emergencies = &mut self.nodes[i].emergencies;
                    if emergencies.last() != Some(&text) {
                        if emergencies.len() >= MAX_EMERGENCIES_KEPT {
                            emergencies.remove(0);
                        }
                        emergencies.push(text.clone());
                    }
                    self.faults.record(&text, t_s);
                }
            }
            // Kept for a transfer stepped between cycles (`sdo_poll`).
            (Message::SdoResponse(_, response), Some(i)) => {
                let inbox = &mut self.sdo_inbox[i];
                if inbox.len() >= SDO_INBOX {
                    inbox.pop_front();
                }
                inbox.push_back(response);
            }
            // Messages of nodes that are not ours, and host messages another
            // master sends, are not the host's business.
            _ => {}
        }
    }

    /// Sends one SDO request to `node` and waits up to `timeout` (wall
    /// clock; the lockstep rig has answered once the request has settled)
    /// for its response. Every other frame that arrives meanwhile is
    /// handled as in a cycle. `None`: no response in time.
    pub fn sdo_exchange(
        &mut self,
        node: NodeId,
        request: SdoFrame,
        timeout: Duration,
    ) -> Result<Option<SdoFrame>, SessionError> {
        self.sdo_send_burst(node, &[request], timeout)
    }

    /// Sends SDO request frames to `node` one after another without
    /// waiting (the segments of a sub-block), then waits up to `timeout`
    /// for the node's first response. Further responses of the node that
    /// have come by then are dropped: after an abort, the segments still
    /// on their way draw "command invalid" aborts of a server no longer
    /// in the transfer. Every other frame is handled as in a cycle.
    pub fn sdo_send_burst(
        &mut self,
        node: NodeId,
        requests: &[SdoFrame],
        timeout: Duration,
    ) -> Result<Option<SdoFrame>, SessionError> {
        for r in requests {
            self.send(Message::SdoRequest(node, *r))?;
        }
        self.link.settle()?;
        let deadline = Instant::now() + timeout;
        let mut fresh = [false; 3];
        let mut first = None;
        loop {
            let wait = if first.is_some() {
                None
            } else {
                Some(deadline)
            };
            let Some((t, frame)) = self.link.recv(wait)? else {
                return Ok(first);
            };
            if !matches!(frame, CanAnyFrame::Error(_))
                && let Ok(Message::SdoResponse(n, response)) = Message::decode(&frame)
                && n == node
            {
                self.stats.frames_rx += 1;
                if let Some(tap) = &mut self.tap {
                    tap(Direction::Rx, t, &frame);
                }
                first.get_or_insert(response);
                continue;
            }
            self.handle(t, &frame, &mut fresh);
        }
    }

    /// Sends one SDO request to `node` without waiting for its response:
    /// the response is taken by [`sdo_poll`](Self::sdo_poll), or, if it
    /// comes later, by a cycle that keeps it for the next poll. Responses
    /// of the node not yet taken are dropped first (they belong to no
    /// transfer in progress).
    pub fn sdo_send(&mut self, node: NodeId, request: SdoFrame) -> Result<(), SessionError> {
        if let Some(i) = NODES.iter().position(|id| *id == node.get()) {
            self.sdo_inbox[i].clear();
        }
        self.send(Message::SdoRequest(node, request))?;
        self.link.settle()?;
        Ok(())
    }

    /// The oldest SDO response of `node` received since the last
    /// [`sdo_send`](Self::sdo_send) to it, after taking in every frame
    /// there is now (handled as in a cycle). Never waits.
    pub fn sdo_poll(&mut self, node: NodeId) -> Result<Option<SdoFrame>, SessionError> {
        let mut fresh = [false; 3];
        while let Some((t, frame)) = self.link.recv(None)? {
            self.handle(t, &frame, &mut fresh);
        }
        Ok(NODES
            .iter()
            .position(|id| *id == node.get())
            .and_then(|i| self.sdo_inbox[i].pop_front()))
    }

    /// A frame on one of the host's identifiers: another transmitter's.
    fn on_foreign(&mut self, t_s: f64, raw: u16) {
        self.stats.foreign_frames += 1;
        *self.foreign_by_id.entry(raw).or_insert(0) += 1;
        self.foreign_new = true;
        self.faults.record(
            &format!(
                "another transmitter sends {} (0x{raw:03X}), an identifier of the host",
                id_name(raw)
            ),
            t_s,
        );
    }

    /// Sends SYNCs until every node has sent its boot-up or a heartbeat, for
    /// at most `timeout_s` of link time and of wall clock both (a lockstep
    /// rig's clock runs as fast as SYNCs are sent; a process on the other
    /// side of an interface takes wall-clock time to answer).
    pub fn boot(&mut self, timeout_s: f64) -> Result<(), SessionError> {
        let wall = Instant::now();
        let t0 = self.link.time_s();
        loop {
            self.cycle()?;
            if self.nodes.iter().all(|n| n.nmt.is_some()) {
                if let Some((node, node_version)) = self
                    .nodes
                    .iter()
                    .find_map(|n| n.foreign_protocol().map(|v| (n.id, v)))
                {
                    return Err(SessionError::ProtocolVersion { node, node_version });
                }
                self.state = SessionState::Ready;
                return Ok(());
            }
            let waited = (self.link.time_s() - t0).min(wall.elapsed().as_secs_f64());
            if waited > timeout_s {
                let missing = self.nodes.iter().find(|n| n.nmt.is_none());
                return Err(SessionError::NoBootUp(
                    missing.map_or(0, |n| n.id),
                    timeout_s,
                ));
            }
        }
    }

    /// Starts every node and holds (valves closed) until [`run`](Self::run).
    pub fn start(&mut self) -> Result<(), SessionError> {
        self.nmt(NmtCommandSpecifier::Start, NmtTarget::All)?;
        self.link.settle()?;
        for n in &mut self.nodes {
            n.missed_run = 0;
        }
        self.state = SessionState::Holding;
        self.start_cycle = self.stats.cycles;
        Ok(())
    }

    /// Sends the control law's setpoints from the next
    /// [`cycle_with`](Self::cycle_with) on (the nodes must be started).
    pub fn run(&mut self) {
        if self.state == SessionState::Holding {
            self.state = SessionState::Running;
        }
    }

    /// Ends the run: the valves are held closed.
    pub fn hold(&mut self) {
        if self.state == SessionState::Running {
            self.state = SessionState::Holding;
        }
    }

    /// Sends every node to its safe state (NMT Stop to all, twice) and ends the run.
    pub fn estop(&mut self) -> Result<(), SessionError> {
        self.stop_all(SessionState::EStopped)
    }

    fn stop_all(&mut self, state: SessionState) -> Result<(), SessionError> {
        self.state = state;
        // The second copy covers a frame lost on a noisy bus.
        for _ in 0..2 {
            self.nmt(NmtCommandSpecifier::Stop, NmtTarget::All)?;
        }
        self.link.settle()?;
        Ok(())
    }

    /// Sends one NMT command to `node` alone and lets the link deliver it.
    pub fn nmt_node(
        &mut self,
        command: NmtCommandSpecifier,
        node: NodeId,
    ) -> Result<(), SessionError> {
        self.nmt(command, NmtTarget::Node(node))?;
        self.link.settle()?;
        Ok(())
    }

    /// Sends a node NMT Reset Node; it boots again and stays pre-operational
    /// until the next [`start`](Self::start). A run on ends: the session is
    /// ready again and sends no setpoints, so the other nodes' watchdogs put
    /// them in their safe state until the next start.
    pub fn reset_node(&mut self, id: u8) -> Result<(), SessionError> {
        let Some(node) = NodeId::new(id) else {
            return Ok(());
        };
        if matches!(self.state, SessionState::Holding | SessionState::Running) {
            self.state = SessionState::Ready;
        }
        self.nmt(NmtCommandSpecifier::ResetNode, NmtTarget::Node(node))?;
        self.link.settle()?;
        Ok(())
    }

    /// Stops the nodes at the end of a session (NMT Stop), keeping the state.
    pub fn shutdown(&mut self) -> Result<(), SessionError> {
        self.nmt(NmtCommandSpecifier::Stop, NmtTarget::All)?;
        self.link.settle()?;
        Ok(())
    }

    /// One SYNC cycle with the valves held closed.
    pub fn cycle(&mut self) -> Result<Cycle, SessionError> {
        self.cycle_with(|_, _| None)
    }

    /// One SYNC cycle. While running, with a sample of every node, `law`
    /// gets the link time of the SYNC and the samples and returns the three
    /// setpoints to send (`None`: hold). In any other case the valves are
    /// held closed and `law` is not called.
    pub fn cycle_with(
        &mut self,
        law: impl FnOnce(f64, &[NodeSample; 3]) -> Option<[PressureSetpoint; 3]>,
    ) -> Result<Cycle, SessionError> {
        if let Some(release) = self.link.pace() {
            let period_s = self.supervision.sync_period_s;
            self.timing
                .get_or_insert_with(|| SyncTiming::new(Duration::from_secs_f64(period_s.max(1e-6))))
                .record(&release);
        }
        let sync = self.sync;
        let t_s = self.link.time_s();
        self.send(Message::Sync(sync))?;
        self.link.settle()?;
        let deadline = self.link.sample_deadline();
        let expecting = self.state.expects_samples() && self.stats.cycles > self.start_cycle;
        let mut fresh = [false; 3];
        loop {
            while let Some((t, frame)) = self.link.recv(None)? {
                self.handle(t, &frame, &mut fresh);
            }
            // Booting, a cycle waits for every node's first heartbeat (a
            // lockstep rig on an interface answers its first SYNC with the
            // boot-ups; SYNCs sent faster than it answers would queue up).
            let done = if self.state == SessionState::Booting {
                self.nodes.iter().all(|n| n.nmt.is_some())
            } else {
                !expecting || fresh.iter().all(|f| *f)
            };
            if done || deadline.is_none_or(|d| Instant::now() >= d) {
                break;
            }
            if let Some((t, frame)) = self.link.recv(deadline)? {
                self.handle(t, &frame, &mut fresh);
            }
        }
        self.stats.cycles += 1;
        self.supervise(t_s, expecting, fresh)?;

        let samples = self.nodes.each_ref().map(|n| n.sample);
        let mut controlled = false;
        if self.state.expects_samples() {
            let setpoints = match samples {
                [Some(a), Some(b), Some(c)] if self.state == SessionState::Running => {
                    law(t_s, &[a, b, c])
                }
                _ => None,
            };
            for (i, id) in NODES.into_iter().enumerate() {
                let Some(node) = NodeId::new(id) else {
                    continue;
                };
                let setpoint = match &setpoints {
                    Some(sp) => NodeSetpoint {
                        p_d_pa: sp[i].p_d_pa as f32,
                        p_dot_dc_pa_s: sp[i].p_dot_dc_pa_s as f32,
                        coupling_m3_s: sp[i].coupling_m3_s as f32,
                        sync,
                        mode: SetpointMode::Control,
                    },
                    None => NodeSetpoint {
                        p_d_pa: 0.0,
                        p_dot_dc_pa_s: 0.0,
                        coupling_m3_s: 0.0,
                        sync,
                        mode: SetpointMode::Hold,
                    },
                };
                self.nodes[i].setpoint = Some(setpoint);
                self.send(Message::Setpoint(node, setpoint))?;
            }
            self.link.settle()?;
            controlled = setpoints.is_some();
        }
        self.sync = sync.next();
        Ok(Cycle {
            t_s,
            sync,
            state: self.state,
            controlled,
            samples,
            fresh,
        })
    }

    fn supervise(
        &mut self,
        t_s: f64,
        expecting: bool,
        fresh: [bool; 3],
    ) -> Result<(), SessionError> {
        for (n, f) in self.nodes.iter_mut().zip(fresh) {
            n.fresh = f;
            if !expecting {
                continue;
            }
            if f {
                n.missed_run = 0;
            } else {
                n.missed_run += 1;
                self.stats.missed_samples += 1;
            }
        }
        let foreign = std::mem::take(&mut self.foreign_new);
        if !matches!(
            self.state,
            SessionState::Ready | SessionState::Holding | SessionState::Running
        ) {
            return Ok(());
        }
        let mut lost = Vec::new();
        for n in &self.nodes {
            if n.missed_run >= self.supervision.max_missed {
                lost.push(format!(
                    "node {}: {} consecutive samples missed",
                    n.id, n.missed_run
                ));
            }
            if let Some(v) = n.foreign_protocol() {
                lost.push(format!(
                    "node {}: speaks protocol version {v}, the host {PROTOCOL_VERSION}, node lost",
                    n.id
                ));
            }
            match n.heartbeat_age_s(t_s) {
                Some(age) if age > self.supervision.heartbeat_timeout_s => lost.push(format!(
                    "node {}: no heartbeat for {:.0} ms, node lost",
                    n.id,
                    age * 1e3
                )),
                _ => {}
            }
        }
        if foreign && self.supervision.stop_on_foreign {
            lost.push("a foreign transmitter on the bus (policy stop)".to_owned());
        }
        if !lost.is_empty() {
            for text in &lost {
                self.faults.record(text, t_s);
            }
            self.faults
                .record("every node sent to its safe state (NMT Stop)", t_s);
            self.stop_all(SessionState::Faulted)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_are_named_as_in_the_dbc_and_others_in_hex() {
        assert_eq!(id_name(0x000), "NMT");
        assert_eq!(id_name(0x080), "SYNC");
        assert_eq!(id_name(0x202), "SETPOINT_2");
        assert_eq!(id_name(0x710), "HEARTBEAT_16");
        assert_eq!(id_name(0x7E5), "LSS_MASTER");
        assert_eq!(id_name(0x7E4), "LSS_SLAVE");
        assert_eq!(id_name(0x123), "0x123");
        assert_eq!(id_name(0x7FF), "0x7FF");
        assert_eq!(id_name(0xFFFF), "0xFFFF");
    }
}
