//! The control loop behind the GUI: owns the [`Session`], takes commands between cycles, publishes rows and a snapshot.
//!
//! [`LiveLoop`] is the control side. Each [`LiveLoop::step`] applies the
//! commands that arrived, runs one SYNC cycle (booting, holding or running
//! the controller), sends one [`Row`] down a bounded channel (dropped and
//! counted when the GUI does not keep up) and now and then refreshes the
//! shared [`Snapshot`], whose lock is held only to swap it. Nothing in a
//! step waits for the GUI.
//!
//! The snapshot tells the run as it is: the run clock stops when the
//! controller does (Stop, E-STOP, a fault), each node's sample and setpoint
//! carry their age, and once the nodes were sent to their safe state a
//! Start is refused until a [`Command::Acknowledge`].
//!
//! A calibration ([`Command::Calibrate`]) runs in the loop too, one plan
//! cycle per step, with the same [`Calibrator`] as `pamrig calibrate`: it
//! is refused while a run goes on, before the nodes booted and while an
//! E-STOP or a fault waits for its acknowledgement; Stop ends it as Ctrl-C
//! ends the CLI's (NMT Stop to all), and so does E-STOP. Its progress and
//! then its fit are in the snapshot ([`CalibrationSnapshot`]);
//! [`Command::SetNominal`] gives the controller another nominal model
//! from the next Start.
//!
//! SDO transfers the GUI asks for ([`Command::Sdo`]) run in the loop too,
//! between cycles and without waiting: one transfer at a time per node, at
//! most [`SDO_EXCHANGES_PER_CYCLE`] request frames per cycle in all, each
//! response taken when it has come (at once on the built-in rig, in a
//! later cycle on a bus). Their outcomes come back on a channel
//! ([`LiveHandle::drain_sdo`]).
//!
//! [`spawn`] runs a loop on its own thread and paces the built-in rig to the
//! wall clock (the simulated rig runs much faster than real time; a
//! `CanLink` in real time paces itself). A test drives the same loop in
//! lockstep instead, with [`LiveLoop::run_cycles`]: no wall clock at all.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender, SyncSender, TryRecvError, TrySendError};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use nalgebra::{Vector2, Vector3};
use pamrig_protocol::{NmtState, NodeId, NodeSample, SdoFrame, SdoRequest, StatusFlags};
use pamrig_sim::PlantFile;
use pamrig_sim::bus::{BusLoadMeter, frame_bits};
use pamrig_sim::faults::FaultOverrides;
use pamrig_sim::kinematics::Kinematics;

use pamrig_control::config::{ControllerConfig, ControllerKind, ForeignPolicy};
use pamrig_control::controller::ControlOutput;
use pamrig_control::indexes::Indexes;
use pamrig_control::nominal_file::NominalFile;
use pamrig_control::trajectory::{Reference, Trajectory};
use pamrig_control::workspace::Workspace;
use pamrig_record::fault_log::CountedFault;
use pamrig_record::{LogClock, Recorder};
use pamrig_session::sdo_client::{Progress, RESPONSE_TIMEOUT, SdoError, Transfer};
use pamrig_timing::pacing::{Pacer, SyncTimingReport};
use pamrig_timing::rt::{RtApplied, RtError, RtOptions};

use crate::calibrate::{Calibration, CalibrationSpec, Calibrator, Progress as CalibrationProgress};
use crate::stepper::{Log, Nominal, Settle, Stepper};
use pamrig_control::calibration::plan::PlanSettings;
use pamrig_session::{
    BuiltinRig, CanLink, Cycle, Direction, FrameTap, NODES, NodeView, Pacing, RigLink, Session,
    SessionError, SessionState, SessionStats, SimHandle, Supervision,
};

/// SYNC period of the GUI's sessions, s (500 Hz).
pub const SYNC_PERIOD_S: f64 = 0.002;

/// Rows the channel holds before new ones are dropped (8 s at 500 Hz).
pub const ROW_CHANNEL_CAPACITY: usize = 4096;

/// The snapshot is refreshed every this many cycles (50 Hz at 500 Hz).
const SNAPSHOT_EVERY: u64 = 10;

/// The bus load is measured over this much link time, s.
const LOAD_WINDOW_S: f64 = 0.5;

/// Faults kept in the snapshot, newest last.
const FAULTS_SHOWN: usize = 50;

/// SDO request frames the loop sends per cycle, all nodes together (as
/// many as uploads between two cycles that leave the cycle alone).
pub const SDO_EXCHANGES_PER_CYCLE: usize = 4;

/// Cycles an SDO response is waited for ([`RESPONSE_TIMEOUT`] at 500 Hz).
const SDO_TIMEOUT_CYCLES: u64 = 250;

/// How a Start refused for want of an acknowledgement begins.
const ACK_FIRST: &str = "acknowledge";

/// Where the nodes are.
#[derive(Clone, Debug)]
pub enum Source {
    /// The built-in simulated rig of this plant.
    Builtin,
    /// Nodes on a SocketCAN interface, SYNC on the wall clock.
    Can(String),
}

/// What a live loop needs to open.
#[derive(Clone, Debug)]
pub struct LiveOptions {
    /// Where the nodes are.
    pub source: Source,
    /// The plant: the built-in rig's truth, and the nominal model the
    /// controller uses on either source.
    pub plant: PlantFile,
    /// The controller's nominal model, if not the plant file's `[nominal]`.
    pub nominal: Option<NominalFile>,
    /// What that file is called (its path), as the GUI shows it.
    pub nominal_name: Option<String>,
    /// Controller settings at start.
    pub config: ControllerConfig,
}

/// What the GUI asks of the loop.
#[derive(Clone, Debug)]
pub enum Command {
    /// Start the nodes and run `kind` along `trajectory`.
    Start {
        /// DIARC or DARC.
        kind: ControllerKind,
        /// The desired posture.
        trajectory: Trajectory,
    },
    /// End the run: the valves are held closed.
    Stop,
    /// Every node to its safe state.
    EStop,
    /// The E-STOP or fault that stopped the nodes was seen: Start is taken again.
    Acknowledge,
    /// NMT Reset Node to one node (id 1..=3).
    ResetNode(u8),
    /// New controller settings (already checked), applied between cycles.
    SetConfig(Box<ControllerConfig>),
    /// The built-in rig's run-time faults.
    SimFaults(FaultOverrides),
    /// Start recording the bus to this MCAP file, or stop (`None`).
    Record(Option<PathBuf>),
    /// An SDO transfer, queued behind the node's others.
    Sdo(SdoJob),
    /// Run the calibration plan on the nodes (the plant file's `[nominal]`
    /// is the model it starts from, as `pamrig calibrate`'s is); Stop ends it.
    Calibrate(Box<PlanSettings>),
    /// The nominal model of the next Start: a nominal-model file (already
    /// read and checked) and its name.
    SetNominal {
        /// The file.
        file: Box<NominalFile>,
        /// Its name (its path), as the snapshot tells it.
        name: String,
    },
    /// End the loop: the nodes are stopped.
    Shutdown,
}

/// An SDO upload or download the GUI asks for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SdoJob {
    /// The asker's number for it, returned in its [`SdoReply`].
    pub id: u64,
    /// The node, 1..=3.
    pub node: u8,
    /// Object index.
    pub index: u16,
    /// Subindex.
    pub subindex: u8,
    /// The bytes to write (a download), or `None` (an upload).
    pub write: Option<Vec<u8>>,
}

/// What became of an [`SdoJob`].
#[derive(Debug)]
pub struct SdoReply {
    /// The job's id.
    pub id: u64,
    /// The node.
    pub node: u8,
    /// Object index.
    pub index: u16,
    /// Subindex.
    pub subindex: u8,
    /// The value read (empty for a download), or why the transfer failed.
    pub result: Result<Vec<u8>, SdoError>,
    /// The loop's cycle count when the job came.
    pub queued_at: u64,
    /// The loop's cycle count when it ended.
    pub done_at: u64,
}

/// A job in progress on one node.
struct ActiveSdo {
    job: SdoJob,
    queued_at: u64,
    transfer: Transfer,
    /// Cycle count when the last request went out.
    sent_at: u64,
}

/// One node's SDO jobs: the one in progress and those waiting.
#[derive(Default)]
struct SdoLane {
    active: Option<ActiveSdo>,
    queue: VecDeque<(SdoJob, u64)>,
}

/// One cycle, as the plots draw it. Values not known are NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// Link time at the SYNC, s.
    pub t_s: f64,
    /// Measured posture (θx, θy), rad.
    pub theta_rad: [f64; 2],
    /// Desired posture, rad.
    pub theta_d_rad: [f64; 2],
    /// z1 = θ − θ_d, rad.
    pub error_rad: [f64; 2],
    /// d̂c1 (host), N·m.
    pub dc1_n_m: [f64; 2],
    /// d̂c2 of each node's pressure loop, Pa/s (NaN when not reported).
    pub dc2_pa_s: [f64; 3],
    /// β̂_t.
    pub beta: [f64; 8],
    /// Measured pressures, Pa gauge.
    pub p_pa: [f64; 3],
    /// Desired pressures, Pa gauge.
    pub p_d_pa: [f64; 3],
    /// Duty commands u of (61) the samples reported, −1..1.
    pub duty: [f64; 3],
    /// Contractions, m.
    pub contraction_m: [f64; 3],
}

/// How one node looks, in one word.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Health {
    /// Heard from, nothing wrong.
    Ok,
    /// Something to look at: not operational during a run, a sample
    /// missed, a stale setpoint, a saturated valve, sent to its safe state
    /// by an E-STOP or by another node's fault.
    Warning,
    /// Lost, tripped or in error.
    Fault,
    /// Not heard from yet.
    Unknown,
}

/// What the GUI shows of one node.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeSnapshot {
    /// Node id.
    pub id: u8,
    /// NMT state of its last heartbeat.
    pub nmt: Option<NmtState>,
    /// Age of its last heartbeat, s.
    pub heartbeat_age_s: Option<f64>,
    /// Its last sample.
    pub sample: Option<NodeSample>,
    /// How long ago its last sample came, s (`None`: none came in a cycle yet).
    pub sample_age_s: Option<f64>,
    /// p_d of the last setpoint sent to it, Pa gauge.
    pub p_d_pa: Option<f64>,
    /// How long ago that setpoint was sent, s.
    pub setpoint_age_s: Option<f64>,
    /// d̂c2 of its pressure loop, Pa/s (built-in rig only).
    pub dc2_pa_s: Option<f64>,
    /// Its faults now, in words.
    pub faults: Vec<String>,
    /// Its last emergency, in words.
    pub last_emergency: Option<String>,
    /// Boot-up messages heard from it (the GUI reads its identity again
    /// after each: a reset may have brought other firmware).
    pub boot_ups: u32,
    /// Overall.
    pub health: Health,
}

/// The built-in rig as the simulated-rig panel shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct SimSnapshot {
    /// Run-time fault switches in force.
    pub overrides: FaultOverrides,
    /// The plant's own supply pressure, Pa gauge.
    pub base_supply_pa: f64,
    /// Supply pressure in force, Pa gauge.
    pub supply_pa: f64,
    /// The rig's nodes' own NMT states (the truth, not the heartbeats).
    pub node_nmt: [NmtState; 3],
}

/// The run in progress.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSnapshot {
    /// Its controller.
    pub kind: ControllerKind,
    /// Its trajectory.
    pub trajectory: Trajectory,
    /// Time along the trajectory, s (negative while the shortest hold
    /// lasts, then 0 until the platform has settled).
    pub t_s: f64,
    /// Whether the start posture is still held ([`Settle`], as `pamrig run` holds it).
    pub settling: bool,
    /// The Table I indexes so far.
    pub indexes: Indexes,
    /// The nominal model it runs on ([`Snapshot::nominal`] when it started).
    pub nominal: String,
}

/// A calibration the loop ran or runs.
#[derive(Clone, Debug, PartialEq)]
pub enum CalibrationSnapshot {
    /// Under way: how far.
    Running(CalibrationProgress),
    /// Done: what it measured and fitted, and the nominal-model file that gives.
    Done(Arc<CalibrationResult>),
    /// Stopped (Stop, E-STOP) or failed, in words.
    Failed(String),
}

/// A calibration that ran to its end.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationResult {
    /// The measurements and the fit.
    pub calibration: Calibration,
    /// The nominal-model file of the fit (not checked yet: see
    /// [`NominalFile::check`]).
    pub file: NominalFile,
}

/// What the plant file's `[nominal]` is called in the snapshot.
pub const PLANT_NOMINAL: &str = "plant file's nominal";

/// The loop's state for the GUI, refreshed at about 50 Hz.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Where the nodes are, in words.
    pub source: String,
    /// Whether this is the built-in rig.
    pub builtin: bool,
    /// Session state.
    pub state: SessionState,
    /// Link time, s.
    pub time_s: f64,
    /// Session counters.
    pub stats: SessionStats,
    /// Bus load, percent (`None` until measured).
    pub bus_load_percent: Option<f64>,
    /// The three nodes.
    pub nodes: [NodeSnapshot; 3],
    /// Faults and emergencies, each counted once, most recent first.
    pub faults: Vec<CountedFault>,
    /// Frames from another transmitter on the host's identifiers, per
    /// identifier (DBC name, count); the total is in `stats`.
    pub foreign_by_id: Vec<(String, u64)>,
    /// The run, if one is on (also after Stop: its last indexes).
    pub run: Option<RunSnapshot>,
    /// Whether the controller runs now.
    pub running: bool,
    /// The calibration, if one was asked for (the last one's outcome after it ended).
    pub calibration: Option<CalibrationSnapshot>,
    /// The nominal model the next Start uses: [`PLANT_NOMINAL`] or a file's name.
    pub nominal: String,
    /// Link time the controller has run since the last Start, s: it stops
    /// with the run (Stop, E-STOP, a fault) and starts again from 0 at the
    /// next Start (`None` before the first).
    pub run_clock_s: Option<f64>,
    /// The nodes were sent to their safe state (E-STOP or a fault) and
    /// nobody has acknowledged it yet: Start is refused until
    /// [`Command::Acknowledge`].
    pub ack_needed: bool,
    /// Controller settings in force.
    pub config: ControllerConfig,
    /// The prior box of β̂_t, [lower, upper] per coordinate, while a
    /// controller is in place.
    pub beta_bounds: Option<[[f64; 2]; 8]>,
    /// The built-in rig, if this is it.
    pub sim: Option<SimSnapshot>,
    /// The answer to the last command that was refused or failed.
    pub message: Option<String>,
    /// The MCAP file being written.
    pub recording: Option<PathBuf>,
    /// Rows the GUI did not take in time.
    pub rows_dropped: u64,
    /// Cycles run by the loop.
    pub cycles: u64,
    /// How SYNC kept its time on the wall clock (`None` in lockstep).
    pub sync_timing: Option<SyncTimingReport>,
}

/// The GUI's end: send commands, drain rows, read the snapshot.
pub struct LiveHandle {
    commands: Sender<Command>,
    rows: Receiver<Row>,
    sdo: Receiver<SdoReply>,
    snapshot: Arc<Mutex<Snapshot>>,
    workspace: SharedWorkspace,
}

/// The workspace of the loop's nominal model, replaced when that changes.
type SharedWorkspace = Arc<Mutex<Arc<Workspace>>>;

impl LiveHandle {
    /// What a reference may ask of the rig on the nominal model of the next
    /// Start (the loop checks each Start against it too).
    pub fn workspace(&self) -> Arc<Workspace> {
        self.workspace
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// Sends a command; the loop applies it before its next cycle.
    pub fn send(&self, command: Command) {
        // A loop that ended has nothing left to command.
        let _ = self.commands.send(command);
    }

    /// The rows published since the last call, oldest first.
    pub fn drain_rows(&self, into: &mut Vec<Row>) {
        into.extend(self.rows.try_iter());
    }

    /// The SDO outcomes that came since the last call, oldest first.
    pub fn drain_sdo(&self) -> Vec<SdoReply> {
        self.sdo.try_iter().collect()
    }

    /// A copy of the latest snapshot.
    pub fn snapshot(&self) -> Snapshot {
        self.snapshot
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }
}

/// An open recording: the file's writer and what the stepper writes through.
struct Recording {
    recorder: Recorder,
    log: Log,
}

/// The control side: a session and what the GUI asked of it.
pub struct LiveLoop {
    session: Session,
    source: String,
    /// The simulated rig behind the session, if it is one.
    sim: Option<SimHandle>,
    iface: String,
    nominal: Nominal,
    /// Its name, as the snapshot tells it.
    nominal_name: String,
    /// The plant file (its `[nominal]`: the calibration's starting model).
    plant: PlantFile,
    /// What a reference may ask of the rig.
    workspace: Arc<Workspace>,
    /// The same, as the GUI's handle reads it.
    shared_workspace: SharedWorkspace,
    /// The calibration under way, and whether Stop asked it to end.
    calibrator: Option<Calibrator>,
    calibration_stop: bool,
    /// The last calibration's state, as the snapshot tells it.
    calibration: Option<CalibrationSnapshot>,
    /// The nominal model's name at the last Start.
    run_nominal: String,
    kinematics: Kinematics,
    config: ControllerConfig,
    /// The run in progress (also after Stop, for its last indexes).
    run: Option<Stepper>,
    commands: Receiver<Command>,
    rows: SyncSender<Row>,
    snapshot: Arc<Mutex<Snapshot>>,
    sdo: [SdoLane; 3],
    sdo_replies: Sender<SdoReply>,
    rows_dropped: u64,
    message: Option<String>,
    recording: Option<PathBuf>,
    recorder: Option<Recording>,
    bits: Arc<AtomicU64>,
    load: LoadGauge,
    guess: Vector2<f64>,
    shutdown: bool,
    cycles: u64,
    /// Link time of the last Start's first cycle, and of the last cycle the controller ran in.
    run_clock: Option<(f64, f64)>,
    /// The session's state after the last step, to see it change.
    last_state: SessionState,
    /// See [`Snapshot::ack_needed`].
    ack_needed: bool,
    /// Link time of each node's last sample that came in a cycle, and of its last setpoint.
    sample_at_s: [Option<f64>; 3],
    setpoint_at_s: [Option<f64>; 3],
}

/// Bus load over windows of link time.
enum LoadGauge {
    /// The built-in rig's bus counts every bit.
    Bus(BusLoadMeter, f64, Option<f64>),
    /// On an interface, the bits of the frames the host sees.
    Tap {
        last_bits: u64,
        last_t_s: f64,
        percent: Option<f64>,
    },
}

fn nan2() -> [f64; 2] {
    [f64::NAN; 2]
}

fn nan3() -> [f64; 3] {
    [f64::NAN; 3]
}

/// A node's faults in words and its health, from what the host knows.
pub fn node_health(
    view: &NodeView,
    now_s: f64,
    state: SessionState,
    supervision: &Supervision,
) -> (Vec<String>, Health) {
    let mut faults = Vec::new();
    let mut health = Health::Ok;
    let mut worse = |h: Health| {
        health = match (health, h) {
            (Health::Fault, _) | (_, Health::Fault) => Health::Fault,
            (Health::Warning, _) | (_, Health::Warning) => Health::Warning,
            (a, _) => a,
        };
    };
    match view.heartbeat_age_s(now_s) {
        None => {
            faults.push("not heard from".to_owned());
            worse(Health::Unknown);
            if state != SessionState::Booting {
                worse(Health::Fault);
            }
        }
        Some(age) if age > supervision.heartbeat_timeout_s => {
            faults.push(format!("no heartbeat for {:.0} ms", age * 1e3));
            worse(Health::Fault);
        }
        Some(_) => {}
    }
    if view.missed_run >= supervision.max_missed {
        faults.push(format!("{} samples missed in a row", view.missed_run));
        worse(Health::Fault);
    } else if view.missed_run > 0 {
        faults.push(format!("{} samples missed", view.missed_run));
        worse(Health::Warning);
    }
    if view.in_error {
        faults.push("in error (EMCY)".to_owned());
        worse(Health::Fault);
    }
    if view.foreign_reported > 0 {
        faults.push(format!(
            "{} foreign frames on its identifiers (its count)",
            view.foreign_reported
        ));
        worse(Health::Warning);
    }
    if let Some(s) = view.sample {
        let words = [
            (StatusFlags::WATCHDOG, "watchdog tripped", Health::Fault),
            (StatusFlags::OVERPRESSURE, "overpressure", Health::Fault),
            (StatusFlags::SENSOR_FAULT, "sensor fault", Health::Fault),
            (
                StatusFlags::SETPOINT_STALE,
                "stale setpoint",
                Health::Warning,
            ),
            (
                StatusFlags::SETPOINT_INVALID,
                "invalid setpoint",
                Health::Warning,
            ),
            (
                StatusFlags::DUTY_SATURATED,
                "valve saturated",
                Health::Warning,
            ),
        ];
        for (flag, word, h) in words {
            if s.status.contains(flag) {
                faults.push(word.to_owned());
                worse(h);
            }
        }
    }
    let running = matches!(state, SessionState::Holding | SessionState::Running);
    if running && view.nmt.is_some_and(|n| n != NmtState::Operational) {
        faults.push("not operational".to_owned());
        worse(Health::Warning);
    }
    // The host sent every node NMT Stop: none is controlled, whatever it reports.
    let stopped_by = match state {
        SessionState::EStopped => Some("the E-STOP"),
        SessionState::Faulted => Some("a fault"),
        _ => None,
    };
    if let Some(why) = stopped_by {
        faults.push(format!("stopped by {why}"));
        worse(Health::Warning);
    }
    (faults, health)
}

impl LiveLoop {
    /// Opens the source of `options` and boots nothing yet: the nodes are
    /// waited for by the first steps. An interface that cannot be opened is
    /// an error here, with the reason.
    pub fn open(options: &LiveOptions) -> Result<(LiveLoop, LiveHandle), SessionError> {
        Self::open_spinning(options, Duration::ZERO)
    }

    /// [`LiveLoop::open`], the pacer busy-waiting the last `spin` before
    /// each SYNC instead of sleeping through it (`Duration::ZERO`: off).
    pub fn open_spinning(
        options: &LiveOptions,
        spin: Duration,
    ) -> Result<(LiveLoop, LiveHandle), SessionError> {
        let rig: RigLink = match &options.source {
            // The GUI's rig runs in real time, paced like an interface.
            Source::Builtin => BuiltinRig::new(&options.plant, SYNC_PERIOD_S)
                .paced(Pacer::new(Duration::from_secs_f64(SYNC_PERIOD_S), spin))
                .into(),
            Source::Can(iface) => CanLink::open(iface, SYNC_PERIOD_S, Pacing::Realtime)?
                .with_spin(spin)
                .into(),
        };
        Ok(Self::on_link(rig, options))
    }

    /// A loop on `rig` (for tests: any link).
    pub fn on_link(rig: RigLink, options: &LiveOptions) -> (LiveLoop, LiveHandle) {
        let RigLink { link, sim } = rig;
        let source = link.describe();
        let iface = link.iface().to_owned();
        let load = match &sim {
            Some(sim) => LoadGauge::Bus(BusLoadMeter::new(sim.bus()), link.time_s(), None),
            None => LoadGauge::Tap {
                last_bits: 0,
                last_t_s: link.time_s(),
                percent: None,
            },
        };
        let mut session = Session::new(
            link,
            Supervision {
                sync_period_s: SYNC_PERIOD_S,
                stop_on_foreign: options.config.supervision.foreign_frames == ForeignPolicy::Stop,
                ..Supervision::default()
            },
        );
        let bits = Arc::new(AtomicU64::new(0));
        session.set_tap(Some(counting_tap(bits.clone(), None)));
        let (commands_tx, commands_rx) = mpsc::channel();
        let (rows_tx, rows_rx) = mpsc::sync_channel(ROW_CHANNEL_CAPACITY);
        let (sdo_tx, sdo_rx) = mpsc::channel();
        let nominal = Nominal::of(&options.plant, options.nominal.as_ref());
        let kinematics = nominal.model.kinematics().clone();
        let workspace = Arc::new(nominal.workspace(&options.config.allocation));
        let shared_workspace = Arc::new(Mutex::new(workspace.clone()));
        let nominal_name = match &options.nominal {
            None => PLANT_NOMINAL.to_owned(),
            Some(_) => options
                .nominal_name
                .clone()
                .unwrap_or_else(|| "nominal file".to_owned()),
        };
        let mut live = LiveLoop {
            workspace,
            shared_workspace: shared_workspace.clone(),
            run_nominal: nominal_name.clone(),
            nominal_name,
            plant: options.plant.clone(),
            calibrator: None,
            calibration_stop: false,
            calibration: None,
            session,
            source,
            sim,
            iface,
            nominal,
            kinematics,
            config: options.config.clone(),
            run: None,
            commands: commands_rx,
            rows: rows_tx,
            snapshot: Arc::new(Mutex::new(empty_snapshot(&options.config))),
            sdo: Default::default(),
            sdo_replies: sdo_tx,
            rows_dropped: 0,
            message: None,
            recording: None,
            recorder: None,
            bits,
            load,
            guess: Vector2::zeros(),
            shutdown: false,
            cycles: 0,
            run_clock: None,
            last_state: SessionState::Booting,
            ack_needed: false,
            sample_at_s: [None; 3],
            setpoint_at_s: [None; 3],
        };
        live.publish();
        let handle = LiveHandle {
            commands: commands_tx,
            rows: rows_rx,
            sdo: sdo_rx,
            snapshot: live.snapshot.clone(),
            workspace: shared_workspace,
        };
        (live, handle)
    }

    /// The session (tests look at the rig's nodes through it).
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The simulated rig behind the session, if it is one.
    pub fn sim(&self) -> Option<&SimHandle> {
        self.sim.as_ref()
    }

    /// The controller of the run, if one was started (also after Stop).
    pub fn controller(&self) -> Option<&pamrig_control::controller::Controller> {
        self.run.as_ref().map(Stepper::controller)
    }

    /// Whether a [`Command::Shutdown`] came, or the GUI went away.
    pub fn is_shut_down(&self) -> bool {
        self.shutdown
    }

    /// The link's clock, s.
    pub fn time_s(&self) -> f64 {
        self.session.time_s()
    }

    /// The steps run so far (each one SYNC cycle, booting included).
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// Runs `n` steps back to back and refreshes the snapshot: lockstep,
    /// for tests and tools.
    pub fn run_cycles(&mut self, n: u64) -> Result<(), SessionError> {
        for _ in 0..n {
            if self.shutdown {
                break;
            }
            self.step()?;
        }
        self.publish();
        Ok(())
    }

    /// Applies the waiting commands, then runs one cycle.
    pub fn step(&mut self) -> Result<(), SessionError> {
        let mut changed = false;
        loop {
            match self.commands.try_recv() {
                Ok(c) => {
                    changed = true;
                    self.apply(c)?;
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    self.shut_down()?;
                    break;
                }
            }
        }
        if self.shutdown {
            self.publish();
            return Ok(());
        }
        self.apply_bus_faults();
        if self.session.state() == SessionState::Booting {
            // One SYNC cycle; "not yet" is the normal answer while booting.
            match self.session.boot(0.0) {
                Ok(()) | Err(SessionError::NoBootUp(..)) => {}
                Err(e) => return Err(e),
            }
        } else {
            self.cycle()?;
        }
        self.cycles += 1;
        self.note_state();
        self.step_sdo();
        self.measure_load();
        if changed || self.cycles.is_multiple_of(SNAPSHOT_EVERY) {
            self.publish();
        }
        Ok(())
    }

    fn shut_down(&mut self) -> Result<(), SessionError> {
        if !self.shutdown {
            self.shutdown = true;
            self.close_recording();
            self.session.hold();
            self.session.shutdown()?;
        }
        Ok(())
    }

    fn apply(&mut self, command: Command) -> Result<(), SessionError> {
        match command {
            Command::Start { kind, trajectory } => self.start(kind, trajectory)?,
            Command::Stop if self.calibrator.is_some() => self.calibration_stop = true,
            Command::Stop => {
                self.session.hold();
            }
            Command::EStop => {
                self.session.estop()?;
                if let Some(c) = self.calibrator.take() {
                    self.calibration = Some(CalibrationSnapshot::Failed(format!(
                        "calibration stopped by the E-STOP at {:.1} s of the plan: every node \
                         sent to its safe state (NMT Stop)",
                        c.progress().plan_s
                    )));
                }
                // Pressed again after an acknowledgement: acknowledged again.
                self.ack_needed = true;
            }
            Command::Acknowledge => {
                self.ack_needed = false;
                if self
                    .message
                    .as_deref()
                    .is_some_and(|m| m.starts_with(ACK_FIRST))
                {
                    self.message = None;
                }
            }
            Command::ResetNode(id) => {
                self.session.reset_node(id)?;
            }
            Command::SetConfig(config) => {
                self.config = *config;
                self.session.set_stop_on_foreign(
                    self.config.supervision.foreign_frames == ForeignPolicy::Stop,
                );
                if let Some(run) = &mut self.run {
                    run.controller_mut().set_config(&self.config);
                }
            }
            Command::SimFaults(overrides) => match &self.sim {
                Some(sim) => sim.with_mut(|rig| rig.plant_mut().faults_mut().overrides = overrides),
                None => self.message = Some("no simulated rig on this source".to_owned()),
            },
            Command::Record(path) => self.record(path),
            Command::Sdo(job) => match NODES.iter().position(|id| *id == job.node) {
                Some(i) => self.sdo[i].queue.push_back((job, self.cycles)),
                None => {
                    let node = job.node;
                    self.reply(job, self.cycles, Err(SdoError::NoNode { node }));
                }
            },
            Command::Calibrate(plan) => self.calibrate(&plan)?,
            Command::SetNominal { file, name } => self.set_nominal(&file, name),
            Command::Shutdown => self.shut_down()?,
        }
        Ok(())
    }

    /// Why a Start or a calibration cannot begin now, if it cannot.
    fn why_not_begin(&self, what: &str) -> Option<String> {
        if self.session.state() == SessionState::Booting {
            return Some("the nodes have not all booted yet".to_owned());
        }
        if self.ack_needed {
            let why = match self.session.state() {
                SessionState::Faulted => "the fault",
                _ => "the E-STOP",
            };
            return Some(format!("{ACK_FIRST} {why} before {what}"));
        }
        if self.calibrator.is_some() {
            return Some(format!("a calibration is going: Stop it before {what}"));
        }
        None
    }

    /// Begins the calibration of `plan` on the nodes, or says why not.
    fn calibrate(&mut self, plan: &PlanSettings) -> Result<(), SessionError> {
        if let Some(why) = self.why_not_begin("calibrating") {
            self.message = Some(format!("calibration refused: {why}"));
            return Ok(());
        }
        if self.session.state() == SessionState::Running {
            self.message =
                Some("calibration refused: a run is going: Stop it before calibrating".to_owned());
            return Ok(());
        }
        let mut spec = CalibrationSpec::new(self.plant.nominal.clone(), self.config.clone());
        spec.plan = plan.clone();
        spec.sync_period_s = SYNC_PERIOD_S;
        let mut calibrator = match Calibrator::new(&spec) {
            Ok(c) => c,
            Err(e) => {
                self.message = Some(format!("calibration refused: {e}"));
                return Ok(());
            }
        };
        self.session.hold();
        let first = calibrator.begin(&mut self.session)?;
        self.note_cycle(&first);
        self.publish_row(first.t_s, None, None);
        self.message = None;
        self.run = None;
        self.calibration_stop = false;
        self.calibration = Some(CalibrationSnapshot::Running(calibrator.progress()));
        self.calibrator = Some(calibrator);
        Ok(())
    }

    /// One cycle of the calibration under way; its end is in the snapshot.
    fn calibration_cycle(&mut self, mut calibrator: Calibrator) {
        let stop = std::mem::take(&mut self.calibration_stop);
        match calibrator.step(&mut self.session, stop) {
            Ok(Some(c)) => {
                self.note_cycle(&c.cycle);
                self.publish_row(c.cycle.t_s, c.output.as_ref(), Some(c.reference));
                if !calibrator.is_done() {
                    self.calibration = Some(CalibrationSnapshot::Running(calibrator.progress()));
                    self.calibrator = Some(calibrator);
                    return;
                }
            }
            Ok(None) => {}
            Err(e) => {
                self.calibration = Some(CalibrationSnapshot::Failed(format!("calibration {e}")));
                return;
            }
        }
        // The plan is done: the valves are held closed while it fits.
        self.session.hold();
        self.calibration = Some(match calibrator.finish(&self.session) {
            Ok(calibration) => {
                let file = calibration.nominal_file(&self.plant.nominal, &self.source);
                CalibrationSnapshot::Done(Arc::new(CalibrationResult { calibration, file }))
            }
            Err(e) => CalibrationSnapshot::Failed(format!("calibration: {e}")),
        });
    }

    /// The nominal model of the next Start.
    fn set_nominal(&mut self, file: &NominalFile, name: String) {
        self.nominal = Nominal::of(&self.plant, Some(file));
        self.nominal_name = name;
        self.kinematics = self.nominal.model.kinematics().clone();
        self.workspace = Arc::new(self.nominal.workspace(&self.config.allocation));
        *self
            .shared_workspace
            .lock()
            .unwrap_or_else(PoisonError::into_inner) = self.workspace.clone();
    }

    fn reply(&self, job: SdoJob, queued_at: u64, result: Result<Vec<u8>, SdoError>) {
        // A GUI that went away wants no answer.
        let _ = self.sdo_replies.send(SdoReply {
            id: job.id,
            node: job.node,
            index: job.index,
            subindex: job.subindex,
            result,
            queued_at,
            done_at: self.cycles,
        });
    }

    /// SDO requests pending, waiting or in progress, of node `id`.
    pub fn sdo_pending(&self, id: u8) -> usize {
        NODES.iter().position(|n| *n == id).map_or(0, |i| {
            self.sdo[i].queue.len() + usize::from(self.sdo[i].active.is_some())
        })
    }

    /// Moves the SDO transfers on: node after node, one request frame at a
    /// time, until [`SDO_EXCHANGES_PER_CYCLE`] went out or every node waits.
    fn step_sdo(&mut self) {
        let mut budget = SDO_EXCHANGES_PER_CYCLE;
        while budget > 0 {
            let mut sent = false;
            for i in 0..NODES.len() {
                if budget > 0 && self.step_sdo_lane(i) {
                    budget -= 1;
                    sent = true;
                }
            }
            if !sent {
                break;
            }
        }
    }

    /// One step of node `i`'s transfer; whether a request went out.
    fn step_sdo_lane(&mut self, i: usize) -> bool {
        let Some(node) = NODES.get(i).and_then(|id| NodeId::new(*id)) else {
            return false;
        };
        loop {
            let Some(mut active) = self.sdo[i].active.take() else {
                let Some((job, queued_at)) = self.sdo[i].queue.pop_front() else {
                    return false;
                };
                if self.session.nodes()[i].nmt.is_none() {
                    let node = job.node;
                    self.reply(job, queued_at, Err(SdoError::NoNode { node }));
                    continue;
                }
                let (transfer, first) = match &job.write {
                    Some(data) => Transfer::download(node, job.index, job.subindex, data, false),
                    None => Transfer::upload(node, job.index, job.subindex),
                };
                let active = ActiveSdo {
                    job,
                    queued_at,
                    transfer,
                    sent_at: self.cycles,
                };
                return self.send_sdo(i, active, first);
            };
            let response = match self.session.sdo_poll(node) {
                Ok(r) => r,
                Err(e) => {
                    self.reply(active.job, active.queued_at, Err(e.into()));
                    return false;
                }
            };
            let Some(frame) = response else {
                if self.cycles.saturating_sub(active.sent_at) >= SDO_TIMEOUT_CYCLES {
                    let error = active.transfer.timed_out(RESPONSE_TIMEOUT);
                    self.reply(active.job, active.queued_at, Err(error));
                    // The node is not answering: what waits behind is not sent.
                    for (job, queued_at) in std::mem::take(&mut self.sdo[i].queue) {
                        let error = SdoError::Cancelled {
                            node,
                            index: job.index,
                            subindex: job.subindex,
                        };
                        self.reply(job, queued_at, Err(error));
                    }
                } else {
                    self.sdo[i].active = Some(active);
                }
                return false;
            };
            match active.transfer.on_response(&frame) {
                Progress::Next(request) => return self.send_sdo(i, active, request),
                Progress::Done(data) => self.reply(active.job, active.queued_at, Ok(data)),
                Progress::Failed { error, abort } => {
                    if let Some(abort) = abort {
                        // No response comes to an abort; a link error shows in the next cycle.
                        let _ = self.session.sdo_send(node, SdoFrame::from(abort));
                    }
                    self.reply(active.job, active.queued_at, Err(error));
                }
            }
        }
    }

    fn send_sdo(&mut self, i: usize, mut active: ActiveSdo, request: SdoRequest) -> bool {
        let node = active.transfer.node();
        match self.session.sdo_send(node, SdoFrame::from(request)) {
            Ok(()) => {
                active.sent_at = self.cycles;
                self.sdo[i].active = Some(active);
                true
            }
            Err(e) => {
                self.reply(active.job, active.queued_at, Err(e.into()));
                false
            }
        }
    }

    fn start(&mut self, kind: ControllerKind, trajectory: Trajectory) -> Result<(), SessionError> {
        if let Err(e) = trajectory.validate() {
            self.message = Some(format!("trajectory refused: {e}"));
            return Ok(());
        }
        if let Err(e) = self.workspace.check(&trajectory) {
            self.message = Some(format!("trajectory refused: {e}"));
            return Ok(());
        }
        if let Some(why) = self.why_not_begin("starting again") {
            self.message = Some(why);
            return Ok(());
        }
        self.session.hold();
        self.session.start()?;
        // The first cycle after Start brings the first samples.
        let first = self.session.cycle()?;
        self.note_cycle(&first);
        self.publish_row(first.t_s, None, None);
        self.session.run();
        self.run_clock = Some((first.t_s, first.t_s));
        self.message = None;
        self.run_nominal = self.nominal_name.clone();
        self.run = Some(
            Stepper::new(
                self.nominal.controller(kind, &self.config),
                trajectory,
                &Settle::default(),
                SYNC_PERIOD_S,
                None,
            )
            .with_sim(self.sim.clone()),
        );
        Ok(())
    }

    fn record(&mut self, path: Option<PathBuf>) {
        self.close_recording();
        let Some(path) = path else {
            self.session
                .set_tap(Some(counting_tap(self.bits.clone(), None)));
            return;
        };
        let run = self.run.as_ref();
        let mut metadata = crate::stepper::metadata(
            run.map(|r| r.controller().kind()),
            &self.config,
            run.map(Stepper::trajectory),
            &self.nominal,
            SYNC_PERIOD_S,
        );
        metadata.insert("source".to_owned(), self.source.clone());
        let recorder = match Recorder::create(&path, &metadata) {
            Ok(r) => r,
            Err(e) => {
                self.message = Some(format!("cannot record to {}: {e}", path.display()));
                return;
            }
        };
        let recording = Recording {
            log: Log {
                handle: recorder.handle(),
                clock: LogClock::starting_at(self.session.time_s()),
            },
            recorder,
        };
        let handle = recording.log.handle.clone();
        let clock = recording.log.clock;
        let iface = self.iface.clone();
        let frames: FrameTap = Box::new(move |dir, t_s, frame| {
            handle.frame(clock.stamp(t_s), dir, &iface, frame);
        });
        // The recording's release errors start with its first cycle.
        self.session.take_release_errors_us();
        self.recorder = Some(recording);
        self.recording = Some(path);
        self.session
            .set_tap(Some(counting_tap(self.bits.clone(), Some(frames))));
    }

    /// Closes the recording, if one is open; a failure is shown as the message.
    fn close_recording(&mut self) {
        self.session
            .set_tap(Some(counting_tap(self.bits.clone(), None)));
        if let Some(r) = self.recorder.take() {
            match r.recorder.finish() {
                Ok(stats) => {
                    self.message = Some(format!(
                        "recorded {} frames to {}",
                        stats.frames_written,
                        self.recording
                            .as_ref()
                            .map_or(String::new(), |p| p.display().to_string())
                    ));
                }
                Err(e) => self.message = Some(format!("recording: {e}")),
            }
        }
        self.recording = None;
    }

    fn apply_bus_faults(&mut self) {
        if let Some(sim) = &self.sim {
            sim.apply_bus_faults(self.session.time_s());
        }
    }

    fn cycle(&mut self) -> Result<(), SessionError> {
        if let Some(calibrator) = self.calibrator.take() {
            self.calibration_cycle(calibrator);
            return Ok(());
        }
        let running = self.session.state() == SessionState::Running;
        let log = self.recorder.as_ref().map(|r| &r.log);
        let (cycle, output, reference) = match &mut self.run {
            Some(run) => {
                let step = run.step(&mut self.session, log)?;
                (step.cycle, step.output, running.then_some(step.reference))
            }
            None => (self.session.cycle()?, None, None),
        };
        self.note_cycle(&cycle);
        if cycle.state == SessionState::Running
            && let Some((_, last_s)) = &mut self.run_clock
        {
            *last_s = cycle.t_s;
        }
        if matches!(cycle.state, SessionState::Holding | SessionState::Running) {
            self.publish_row(cycle.t_s, output.as_ref(), reference);
        }
        Ok(())
    }

    /// What came and went in `cycle`: each node's sample, the setpoints.
    fn note_cycle(&mut self, cycle: &Cycle) {
        for (at, fresh) in self.sample_at_s.iter_mut().zip(cycle.fresh) {
            if fresh {
                *at = Some(cycle.t_s);
            }
        }
        // The session sends every node a setpoint in each cycle it holds or runs.
        if matches!(cycle.state, SessionState::Holding | SessionState::Running) {
            self.setpoint_at_s = [Some(cycle.t_s); 3];
        }
    }

    /// Sees the session enter its safe state (an E-STOP or a fault): an
    /// acknowledgement is needed before the next Start.
    fn note_state(&mut self) {
        let state = self.session.state();
        if state != self.last_state
            && matches!(state, SessionState::EStopped | SessionState::Faulted)
        {
            self.ack_needed = true;
        }
        self.last_state = state;
    }

    fn publish_row(
        &mut self,
        t_s: f64,
        control: Option<&ControlOutput>,
        reference: Option<Reference>,
    ) {
        let nodes = self.session.nodes();
        let samples = nodes.each_ref().map(|n| n.sample);
        let f =
            |g: fn(&NodeSample) -> f32| samples.map(|s| s.map_or(f64::NAN, |s| f64::from(g(&s))));
        let contraction_m = f(|s| s.contraction_m);
        let p_pa = f(|s| s.pressure_pa);
        let duty = f(|s| s.duty_cmd);
        let p_d_pa = nodes
            .each_ref()
            .map(|n| n.setpoint.map_or(f64::NAN, |s| f64::from(s.p_d_pa)));
        let theta_rad = match control {
            Some(out) => [out.posture.theta.x, out.posture.theta.y],
            None => {
                let x = Vector3::from(contraction_m);
                match self.kinematics.forward(&x, &self.guess) {
                    Ok(theta) => {
                        self.guess = theta;
                        [theta.x, theta.y]
                    }
                    Err(_) => nan2(),
                }
            }
        };
        let theta_d_rad = reference.map_or_else(nan2, |r| [r.theta.x, r.theta.y]);
        let row = Row {
            t_s,
            theta_rad,
            theta_d_rad,
            error_rad: control.map_or_else(nan2, |o| [o.z1.x, o.z1.y]),
            dc1_n_m: control.map_or_else(nan2, |o| [o.dc1.x, o.dc1.y]),
            dc2_pa_s: self.dc2().map_or_else(nan3, |d| d.map(f64::from)),
            beta: control.map_or([f64::NAN; 8], |o| std::array::from_fn(|i| o.beta[i])),
            p_pa,
            p_d_pa,
            duty,
            contraction_m,
        };
        match self.rows.try_send(row) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => self.rows_dropped += 1,
            Err(TrySendError::Disconnected(_)) => self.shutdown = true,
        }
    }

    /// d̂c2 of the rig's nodes: only the built-in rig can be asked.
    fn dc2(&self) -> Option<[f32; 3]> {
        let sim = self.sim.as_ref()?;
        Some(sim.with(|rig| rig.nodes().each_ref().map(|n| n.pressure_loop().dc2_pa_s())))
    }

    fn measure_load(&mut self) {
        let t_s = self.session.time_s();
        match &mut self.load {
            LoadGauge::Bus(meter, last_t_s, percent) => {
                if t_s - *last_t_s >= LOAD_WINDOW_S
                    && let Some(sim) = &self.sim
                {
                    *percent = Some(meter.sample(sim.bus()));
                    *last_t_s = t_s;
                }
            }
            LoadGauge::Tap {
                last_bits,
                last_t_s,
                percent,
            } => {
                let dt = t_s - *last_t_s;
                if dt >= LOAD_WINDOW_S {
                    let bits = self.bits.load(Ordering::Relaxed);
                    // 1 Mbit/s, the rig's bit rate.
                    *percent = Some(bits.saturating_sub(*last_bits) as f64 / (dt * 1e6) * 100.0);
                    *last_bits = bits;
                    *last_t_s = t_s;
                }
            }
        }
    }

    fn publish(&mut self) {
        let snapshot = self.build_snapshot();
        *self.snapshot.lock().unwrap_or_else(PoisonError::into_inner) = snapshot;
    }

    fn build_snapshot(&self) -> Snapshot {
        let s = &self.session;
        let now = s.time_s();
        let running = s.state() == SessionState::Running;
        let supervision = Supervision {
            sync_period_s: SYNC_PERIOD_S,
            ..Supervision::default()
        };
        let dc2 = self.dc2();
        let nodes = std::array::from_fn(|i| {
            let v = &s.nodes()[i];
            let (faults, health) = node_health(v, now, s.state(), &supervision);
            NodeSnapshot {
                id: v.id,
                nmt: v.nmt,
                heartbeat_age_s: v.heartbeat_age_s(now),
                sample: v.sample,
                sample_age_s: self.sample_at_s[i].map(|t| now - t),
                p_d_pa: v.setpoint.map(|p| f64::from(p.p_d_pa)),
                setpoint_age_s: self.setpoint_at_s[i].map(|t| now - t),
                dc2_pa_s: dc2.map(|d| f64::from(d[i])),
                faults,
                last_emergency: v.emergencies.last().cloned(),
                boot_ups: s.heard().get(&v.id).map_or(0, |h| h.boot_ups),
                health,
            }
        });
        let sim = self.sim.as_ref().map(|sim| {
            sim.with(|rig| {
                let plant = rig.plant();
                let base = plant.air().supply_pa_gauge;
                SimSnapshot {
                    overrides: plant.faults().overrides.clone(),
                    base_supply_pa: base,
                    supply_pa: plant.faults().plant(now, base).supply_pa_gauge,
                    node_nmt: rig.nodes().each_ref().map(|n| n.nmt_state()),
                }
            })
        });
        let mut faults = s.fault_log().latest_first();
        faults.truncate(FAULTS_SHOWN);
        Snapshot {
            source: self.source.clone(),
            builtin: self.sim.is_some(),
            state: s.state(),
            time_s: now,
            stats: s.stats(),
            bus_load_percent: match &self.load {
                LoadGauge::Bus(_, _, p) => *p,
                LoadGauge::Tap { percent, .. } => *percent,
            },
            nodes,
            faults,
            foreign_by_id: s
                .foreign_by_id()
                .iter()
                .map(|(raw, n)| (pamrig_session::id_name(*raw), *n))
                .collect(),
            run: self.run.as_ref().map(|r| RunSnapshot {
                kind: r.controller().kind(),
                trajectory: *r.trajectory(),
                t_s: r.t_s(),
                settling: r.settling(),
                indexes: r.indexes(),
                nominal: self.run_nominal.clone(),
            }),
            running,
            calibration: self.calibration.clone(),
            nominal: self.nominal_name.clone(),
            run_clock_s: self.run_clock.map(|(start, last)| last - start),
            ack_needed: self.ack_needed,
            config: self.config.clone(),
            beta_bounds: self.run.as_ref().filter(|_| running).map(|r| {
                let space = r.controller().estimator().space();
                std::array::from_fn(|i| [space.lower[i], space.upper[i]])
            }),
            sim,
            message: self.message.clone(),
            recording: self.recording.clone(),
            rows_dropped: self.rows_dropped,
            cycles: self.cycles,
            sync_timing: s.sync_timing(),
        }
    }
}

fn counting_tap(bits: Arc<AtomicU64>, mut inner: Option<FrameTap>) -> FrameTap {
    Box::new(move |direction: Direction, t_s, frame| {
        bits.fetch_add(u64::from(frame_bits(frame)), Ordering::Relaxed);
        if let Some(tap) = &mut inner {
            tap(direction, t_s, frame);
        }
    })
}

fn empty_snapshot(config: &ControllerConfig) -> Snapshot {
    Snapshot {
        source: String::new(),
        builtin: false,
        state: SessionState::Booting,
        time_s: 0.0,
        stats: SessionStats::default(),
        bus_load_percent: None,
        nodes: NODES.map(|id| NodeSnapshot {
            id,
            nmt: None,
            heartbeat_age_s: None,
            sample: None,
            sample_age_s: None,
            p_d_pa: None,
            setpoint_age_s: None,
            dc2_pa_s: None,
            faults: Vec::new(),
            last_emergency: None,
            boot_ups: 0,
            health: Health::Unknown,
        }),
        faults: Vec::new(),
        foreign_by_id: Vec::new(),
        run: None,
        running: false,
        calibration: None,
        nominal: PLANT_NOMINAL.to_owned(),
        run_clock_s: None,
        ack_needed: false,
        config: config.clone(),
        beta_bounds: None,
        sim: None,
        message: None,
        recording: None,
        rows_dropped: 0,
        cycles: 0,
        sync_timing: None,
    }
}

/// The loop running on its own thread.
pub struct LiveThread {
    join: Option<std::thread::JoinHandle<()>>,
    stop: Sender<Command>,
}

impl LiveThread {
    /// Asks the loop to stop the nodes and end, and waits for it.
    pub fn shutdown(mut self) {
        self.end();
    }

    fn end(&mut self) {
        let _ = self.stop.send(Command::Shutdown);
        if let Some(j) = self.join.take() {
            // A loop that panicked has nothing more to say here.
            let _ = j.join();
        }
    }
}

impl Drop for LiveThread {
    fn drop(&mut self) {
        self.end();
    }
}

/// Runs `live` on its own thread. The link paces SYNC on the wall clock
/// (the built-in rig opened by [`LiveLoop::open`] as an interface does:
/// absolute deadlines, [`Pacer`]). `on_cycle` is called after every eighth
/// step (the GUI asks for a repaint there). A link error is shown in the
/// snapshot and the loop tries again 0.1 s later.
pub fn spawn(
    live: LiveLoop,
    handle: &LiveHandle,
    on_cycle: impl Fn() + Send + 'static,
) -> std::io::Result<LiveThread> {
    match spawn_rt(live, handle, RtOptions::default(), on_cycle) {
        Ok((thread, _)) => Ok(thread),
        Err(SpawnError::Thread(e)) => Err(e),
        // Nothing asked cannot be refused.
        Err(SpawnError::Realtime(e)) => Err(std::io::Error::other(e)),
    }
}

/// Why [`spawn_rt`] started no loop.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// The thread could not be started.
    #[error("starting the control thread: {0}")]
    Thread(#[from] std::io::Error),
    /// The control thread's real-time settings were refused (the loop
    /// never ran a cycle).
    #[error(transparent)]
    Realtime(#[from] RtError),
}

/// [`spawn`], the control thread (only it: not the caller, not the
/// recorder's writer) first put under `rt`. A refusal ends the thread
/// before its first cycle and is returned here, in the words of
/// [`RtError`]; otherwise what was applied.
pub fn spawn_rt(
    mut live: LiveLoop,
    handle: &LiveHandle,
    rt: RtOptions,
    on_cycle: impl Fn() + Send + 'static,
) -> Result<(LiveThread, RtApplied), SpawnError> {
    let stop = handle.commands.clone();
    let (applied_tx, applied_rx) = mpsc::sync_channel(1);
    let join = std::thread::Builder::new()
        .name("pamrig-control".to_owned())
        .spawn(move || {
            let applied = rt.apply();
            let refused = applied.is_err();
            // The caller waits for this answer; it is gone only if the caller is.
            let _ = applied_tx.send(applied);
            if refused {
                return;
            }
            let mut n = 0u64;
            while !live.is_shut_down() {
                if let Err(e) = live.step() {
                    live.message = Some(format!("link: {e}"));
                    live.publish();
                    std::thread::sleep(Duration::from_millis(100));
                }
                n += 1;
                if n.is_multiple_of(8) {
                    on_cycle();
                }
            }
            on_cycle();
        })?;
    let thread = LiveThread {
        join: Some(join),
        stop,
    };
    match applied_rx.recv() {
        Ok(Ok(applied)) => Ok((thread, applied)),
        Ok(Err(e)) => Err(e.into()),
        Err(_) => Err(SpawnError::Thread(std::io::Error::other(
            "the control thread ended before it started",
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn builtin() -> (LiveLoop, LiveHandle) {
        let plant = PlantFile::ideal_plant().unwrap();
        let options = LiveOptions {
            source: Source::Builtin,
            plant: plant.clone(),
            nominal: None,
            nominal_name: None,
            config: ControllerConfig::paper().unwrap(),
        };
        LiveLoop::on_link(BuiltinRig::new(&plant, SYNC_PERIOD_S).into(), &options)
    }

    fn run_rows(cycles: u64) -> Vec<Row> {
        let (mut live, handle) = builtin();
        live.run_cycles(20).unwrap();
        handle.send(Command::Start {
            kind: ControllerKind::Diarc,
            trajectory: Trajectory::paper_sine(),
        });
        live.run_cycles(cycles).unwrap();
        let mut rows = Vec::new();
        handle.drain_rows(&mut rows);
        rows
    }

    #[test]
    fn record_writes_the_frames_and_the_run_that_report_reads() {
        let dir = std::env::temp_dir().join(format!("pamrig-live-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("gui.mcap");
        let (mut live, handle) = builtin();
        live.run_cycles(20).unwrap();
        handle.send(Command::Start {
            kind: ControllerKind::Diarc,
            trajectory: Trajectory::paper_sine(),
        });
        live.run_cycles(10).unwrap();
        handle.send(Command::Record(Some(path.clone())));
        let before = live.session.stats();
        // The hold until settled (7 s or so on this plant) and a few seconds of the trajectory.
        live.run_cycles(6000).unwrap();
        handle.send(Command::Record(None));
        live.step().unwrap();
        let after = live.session.stats();
        let s = handle.snapshot();
        assert!(s.recording.is_none());
        assert!(s.message.unwrap().starts_with("recorded"));
        let rec = pamrig_report::Recording::read(&path).unwrap();
        assert!(rec.truncation.is_none());
        // Every frame of the recorded cycles, sent and received (give or take
        // the cycle in which recording started and stopped).
        let frames = (after.frames_rx + after.frames_tx) - (before.frames_rx + before.frames_tx);
        let raw = rec.messages.can_raw;
        assert!(
            raw <= frames && raw + 20 >= frames,
            "{raw} recorded of {frames}"
        );
        assert!(
            rec.posture.len() >= 1000,
            "{} posture messages",
            rec.posture.len()
        );
        let report = pamrig_report::indexes(&rec, "gui.mcap").unwrap();
        assert!(report.indexes.samples > 400, "{:?}", report.indexes);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_loop_in_lockstep_gives_the_same_rows_twice() {
        let a = run_rows(600);
        let b = run_rows(600);
        assert!(a.len() > 500, "{} rows", a.len());
        // NaN-aware: compare the bits.
        let bits = |rows: &[Row]| -> Vec<u64> {
            rows.iter()
                .flat_map(|r| {
                    [
                        r.t_s,
                        r.theta_rad[0],
                        r.theta_rad[1],
                        r.p_pa[0],
                        r.duty[2],
                        r.beta[3],
                    ]
                })
                .map(f64::to_bits)
                .collect()
        };
        assert_eq!(bits(&a), bits(&b));
    }

    #[test]
    fn start_before_boot_is_refused_in_words_and_a_full_row_channel_counts_drops() {
        let (mut live, handle) = builtin();
        handle.send(Command::Start {
            kind: ControllerKind::Darc,
            trajectory: Trajectory::paper_sine(),
        });
        live.step().unwrap();
        let s = handle.snapshot();
        assert!(s.message.unwrap().contains("booted"));
        assert!(s.run.is_none());
        live.run_cycles(20).unwrap();
        handle.send(Command::Start {
            kind: ControllerKind::Darc,
            trajectory: Trajectory::paper_sine(),
        });
        // Nobody drains: past the channel's capacity rows are dropped, not waited for.
        live.run_cycles(ROW_CHANNEL_CAPACITY as u64 + 100).unwrap();
        let s = handle.snapshot();
        assert!(s.running);
        assert!(s.rows_dropped >= 100, "{} dropped", s.rows_dropped);
    }

    #[test]
    fn sdo_jobs_run_between_cycles_one_node_at_a_time_without_a_missed_sample() {
        let (mut live, handle) = builtin();
        live.run_cycles(20).unwrap();
        handle.send(Command::Start {
            kind: ControllerKind::Diarc,
            trajectory: Trajectory::paper_sine(),
        });
        live.run_cycles(200).unwrap();
        let missed = live.session.stats().missed_samples;
        let n = pamrig_protocol::od::DICTIONARY.len();
        for (id, e) in pamrig_protocol::od::DICTIONARY.iter().enumerate() {
            for node in [1, 3] {
                handle.send(Command::Sdo(SdoJob {
                    id: id as u64 * 10 + u64::from(node),
                    node,
                    index: e.index,
                    subindex: e.subindex,
                    write: None,
                }));
            }
        }
        handle.send(Command::Sdo(SdoJob {
            id: 999,
            node: 4,
            index: 0x1000,
            subindex: 0,
            write: None,
        }));
        let mut replies = Vec::new();
        let mut cycles = 0;
        while replies.len() < 2 * n + 1 {
            live.run_cycles(1).unwrap();
            cycles += 1;
            replies.extend(handle.drain_sdo());
            assert!(cycles < 200, "{} of {} replies", replies.len(), 2 * n + 1);
        }
        // Two nodes share the frames of a cycle: twice the cycles of one.
        assert!(cycles <= 40, "{cycles} cycles");
        assert_eq!(live.session.stats().missed_samples, missed);
        assert_eq!(live.sdo_pending(1) + live.sdo_pending(3), 0);
        let no_node = replies.iter().find(|r| r.id == 999).unwrap();
        assert!(matches!(no_node.result, Err(SdoError::NoNode { node: 4 })));
        let name = replies
            .iter()
            .find(|r| r.node == 3 && r.index == 0x1008)
            .unwrap();
        assert_eq!(
            name.result.as_deref().unwrap(),
            pamrig_protocol::od::DEVICE_NAME.as_bytes()
        );
        assert!(replies.iter().all(|r| r.id == 999 || r.result.is_ok()));
        assert_eq!(live.session.state(), SessionState::Running);
    }

    #[test]
    fn a_silent_node_is_a_fault_in_words_and_the_others_are_only_stopped() {
        let (mut live, handle) = builtin();
        live.run_cycles(20).unwrap();
        handle.send(Command::Start {
            kind: ControllerKind::Diarc,
            trajectory: Trajectory::paper_sine(),
        });
        // Past the start, where the valves saturate while the pressures leave
        // the rig's initial 200 kPa for the controller's null-space pressure.
        live.run_cycles(1000).unwrap();
        let nodes = handle.snapshot().nodes;
        assert!(nodes.iter().all(|n| n.health == Health::Ok), "{nodes:?}");
        handle.send(Command::SimFaults(FaultOverrides {
            silent: [None, None, Some(true)],
            ..FaultOverrides::default()
        }));
        live.run_cycles(200).unwrap();
        let s = handle.snapshot();
        assert_eq!(s.state, SessionState::Faulted);
        assert_eq!(s.nodes[2].health, Health::Fault);
        assert!(
            s.nodes[2].faults.iter().any(|f| f.contains("missed")),
            "{:?}",
            s.nodes[2].faults
        );
        assert_eq!(s.nodes[0].health, Health::Warning);
        assert_eq!(s.nodes[0].faults, vec!["stopped by a fault".to_owned()]);
    }

    /// A plan of a few simulated seconds, for the loop's own checks.
    fn short_plan() -> Box<PlanSettings> {
        Box::new(PlanSettings {
            null_space_pa: vec![1.5e5, 3.0e5],
            rings: vec![(2.5, 3)],
            ramp_speeds_deg_s: vec![2.0, 4.0],
            ..PlanSettings::default()
        })
    }

    fn calibration(s: &Snapshot) -> CalibrationSnapshot {
        s.calibration.clone().expect("a calibration")
    }

    #[test]
    fn a_calibration_is_refused_during_a_run_and_stop_ends_it_with_every_node_stopped() {
        let (mut live, handle) = builtin();
        live.run_cycles(20).unwrap();
        handle.send(Command::Start {
            kind: ControllerKind::Diarc,
            trajectory: Trajectory::paper_sine(),
        });
        live.run_cycles(10).unwrap();
        handle.send(Command::Calibrate(short_plan()));
        live.run_cycles(1).unwrap();
        let s = handle.snapshot();
        assert_eq!(
            s.message.as_deref(),
            Some("calibration refused: a run is going: Stop it before calibrating")
        );
        assert!(s.calibration.is_none());
        handle.send(Command::Stop);
        handle.send(Command::Calibrate(short_plan()));
        live.run_cycles(500).unwrap();
        let s = handle.snapshot();
        assert!(s.run.is_none() && s.running, "{:?}", s.state);
        let CalibrationSnapshot::Running(p) = calibration(&s) else {
            panic!("{:?}", s.calibration)
        };
        assert!(p.fraction > 0.0 && p.plan_s > 0.9, "{p:?}");
        // A Start waits for the calibration.
        handle.send(Command::Start {
            kind: ControllerKind::Diarc,
            trajectory: Trajectory::paper_sine(),
        });
        live.run_cycles(1).unwrap();
        assert_eq!(
            handle.snapshot().message.as_deref(),
            Some("a calibration is going: Stop it before starting again")
        );
        handle.send(Command::Stop);
        live.run_cycles(5).unwrap();
        let s = handle.snapshot();
        assert_eq!(s.state, SessionState::EStopped);
        assert!(s.ack_needed);
        let CalibrationSnapshot::Failed(why) = calibration(&s) else {
            panic!("{:?}", s.calibration)
        };
        assert!(
            why.starts_with("calibration stopped on request at 1.0 s"),
            "{why}"
        );
        let nmt = live
            .sim()
            .unwrap()
            .with(|rig| rig.nodes().each_ref().map(|n| n.nmt_state()));
        assert_eq!(nmt, [NmtState::Stopped; 3]);
        handle.send(Command::Calibrate(short_plan()));
        live.run_cycles(1).unwrap();
        assert_eq!(
            handle.snapshot().message.as_deref(),
            Some("calibration refused: acknowledge the E-STOP before calibrating")
        );
    }

    #[test]
    fn a_calibration_runs_to_a_checked_nominal_file_that_the_next_start_uses() {
        let (mut live, handle) = builtin();
        live.run_cycles(20).unwrap();
        handle.send(Command::Calibrate(short_plan()));
        let mut fractions = Vec::new();
        let done = loop {
            live.run_cycles(1000).unwrap();
            match calibration(&handle.snapshot()) {
                CalibrationSnapshot::Running(p) => fractions.push(p.fraction),
                CalibrationSnapshot::Done(done) => break done,
                CalibrationSnapshot::Failed(why) => panic!("{why}"),
            }
            assert!(fractions.len() < 1000, "{fractions:?}");
        };
        assert!(fractions.windows(2).all(|w| w[0] < w[1]), "{fractions:?}");
        eprintln!("{} s of plan", done.calibration.duration_s);
        let s = handle.snapshot();
        assert_eq!(s.state, SessionState::Holding);
        assert!(!s.ack_needed);
        assert!(!done.calibration.fit.estimates.is_empty());
        assert!(!done.calibration.fit.pins.is_empty());
        done.file.check("the fit").unwrap();
        assert_eq!(s.nominal, PLANT_NOMINAL);
        handle.send(Command::SetNominal {
            file: Box::new(done.file.clone()),
            name: "cal.toml".to_owned(),
        });
        handle.send(Command::Start {
            kind: ControllerKind::Diarc,
            trajectory: Trajectory::paper_sine(),
        });
        live.run_cycles(10).unwrap();
        let s = handle.snapshot();
        assert_eq!(s.nominal, "cal.toml");
        assert_eq!(s.run.unwrap().nominal, "cal.toml");
    }

    #[test]
    fn a_start_after_an_estop_is_refused_until_acknowledged_and_the_clock_stops_meanwhile() {
        let (mut live, handle) = builtin();
        live.run_cycles(20).unwrap();
        let start = || Command::Start {
            kind: ControllerKind::Diarc,
            trajectory: Trajectory::paper_sine(),
        };
        handle.send(start());
        live.run_cycles(500).unwrap();
        let clock = handle.snapshot().run_clock_s.unwrap();
        // 500 cycles run, give or take Start's own first one.
        assert!(
            (clock - 500.0 * SYNC_PERIOD_S).abs() <= SYNC_PERIOD_S,
            "{clock}"
        );
        handle.send(Command::EStop);
        live.run_cycles(300).unwrap();
        let s = handle.snapshot();
        assert_eq!(s.state, SessionState::EStopped);
        assert!(s.ack_needed);
        assert_eq!(s.run_clock_s, Some(clock));
        // No sample came since: each node's is from the cycle before the
        // E-STOP's, and the link's clock is at the next SYNC.
        for n in &s.nodes {
            let age = n.sample_age_s.unwrap();
            assert!((age - 301.0 * SYNC_PERIOD_S).abs() < 1e-9, "{age}");
        }
        handle.send(start());
        live.run_cycles(10).unwrap();
        let s = handle.snapshot();
        assert_eq!(s.state, SessionState::EStopped);
        assert_eq!(
            s.message.as_deref(),
            Some("acknowledge the E-STOP before starting again")
        );
        handle.send(Command::Acknowledge);
        handle.send(start());
        live.run_cycles(100).unwrap();
        let s = handle.snapshot();
        assert_eq!(s.state, SessionState::Running);
        assert!(!s.ack_needed && s.message.is_none());
        assert!(s.run_clock_s.unwrap() < clock);
    }
}
