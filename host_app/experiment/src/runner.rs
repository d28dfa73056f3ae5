//! A closed-loop experiment: boot, start, settle, follow the trajectory, and the Table I indexes.
//!
//! The cycle itself (SYNC, samples, supervision, setpoints) is the
//! [`Session`]'s and the experiment's cycle the [`Stepper`]'s; this module
//! runs one experiment to its end and reports what it measured. On the
//! built-in rig the run is in lockstep and deterministic.

use pamrig_sim::PlantFile;

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

use pamrig_control::config::{ControllerConfig, ControllerKind, ForeignPolicy};
use pamrig_control::indexes::Indexes;
use pamrig_control::nominal_file::NominalFile;
use pamrig_control::trajectory::Trajectory;
use pamrig_control::workspace::{Workspace, WorkspaceError};
use pamrig_record::fault_log::CountedFault;
use pamrig_record::{LogClock, RecordHandle};
use pamrig_session::{
    BuiltinRig, FrameTap, RigLink, Session, SessionError, SessionState, Supervision,
};
use pamrig_timing::pacing::SyncTimingReport;

use crate::stepper::{
    AppliedDuty, BetaSummary, Log, Nominal, Settle, Stepper, bus_status, foreign_by_name,
};

/// What to run.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// DIARC or DARC.
    pub controller: ControllerKind,
    /// Controller settings.
    pub config: ControllerConfig,
    /// Desired posture.
    pub trajectory: Trajectory,
    /// Length of the run, s.
    pub duration_s: f64,
    /// The rig.
    pub plant: PlantFile,
    /// The controller's nominal model, if not the plant file's `[nominal]`.
    pub nominal: Option<NominalFile>,
    /// SYNC period, s (default 2 ms).
    pub sync_period_s: f64,
    /// Consecutive missed samples of one node that stop the run.
    pub max_missed: u32,
    /// Keep a trace row every this many cycles (0: none).
    pub trace_every: u64,
    /// Settling before the trajectory starts, holding its initial posture
    /// (not counted in the indexes).
    pub settle: Settle,
}

impl RunSpec {
    /// A run with the paper's Sec. V settings: its gains, SYNC every 2 ms, a
    /// node lost after 10 missed samples, the start posture held until
    /// settled ([`Settle::default`]), no trace.
    pub fn paper(
        controller: ControllerKind,
        trajectory: Trajectory,
        plant: PlantFile,
        duration_s: f64,
    ) -> Result<Self, pamrig_control::config::ConfigError> {
        Ok(Self {
            controller,
            config: ControllerConfig::paper()?,
            trajectory,
            duration_s,
            plant,
            nominal: None,
            sync_period_s: 0.002,
            max_missed: 10,
            trace_every: 0,
            settle: Settle::default(),
        })
    }
}

impl RunSpec {
    /// The controller's nominal model: the nominal file's, else the plant file's `[nominal]`.
    pub fn nominal(&self) -> Nominal {
        Nominal::of(&self.plant, self.nominal.as_ref())
    }

    /// What the reference may ask of this rig, from the controller's nominal model.
    pub fn workspace(&self) -> Workspace {
        self.nominal().workspace(&self.config.allocation)
    }
}

/// One row of a run's trace.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TraceRow {
    /// Time, s.
    pub t_s: f64,
    /// Measured posture, rad.
    pub theta: [f64; 2],
    /// Desired posture, rad.
    pub theta_d: [f64; 2],
    /// Desired pressures, Pa gauge.
    pub p_d: [f64; 3],
    /// Measured pressures, Pa gauge.
    pub p: [f64; 3],
    /// Duty commands u of (61) the samples reported.
    pub duty: [f64; 3],
    /// d̂c1, N·m.
    pub dc1: [f64; 2],
    /// β̂_t.
    pub beta: [f64; 8],
}

/// What a run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    /// The controller that ran.
    pub controller: ControllerKind,
    /// Table I indexes over the run, measured posture against the reference.
    pub indexes: Indexes,
    /// L2[u], L2[Δu] and c_u of the duty the valves applied (the built-in
    /// rig only; the indexes' own are of the duty command the samples carry).
    pub applied_duty: Option<AppliedDuty>,
    /// Highest chamber pressure of the truth plant seen at any SYNC, Pa gauge.
    pub max_pressure_pa: f64,
    /// The same over the trajectory only (the boot and the hold left out), Pa gauge.
    pub max_pressure_trajectory_pa: f64,
    /// What the checks before the run found doubtful but not refused
    /// (a supply too low for the reference's postures), in words.
    pub warnings: Vec<String>,
    /// Samples that did not arrive in their cycle.
    pub missed_samples: u64,
    /// What went wrong, in words (EMCY, lost nodes, supervision, foreign
    /// transmitters), each distinct fault once with its count.
    pub faults: Vec<CountedFault>,
    /// Frames the host received on its own identifiers (NMT, SYNC,
    /// SETPOINT_n): another transmitter's.
    pub foreign_frames: u64,
    /// The same per identifier, by DBC name ("SYNC", "SETPOINT_2").
    pub foreign_by_id: BTreeMap<String, u64>,
    /// Simulated time over wall-clock time.
    pub sim_speed_x: f64,
    /// Simulated time actually run, s (the trajectory's part).
    pub duration_s: f64,
    /// How long the start posture was held before the trajectory, s.
    pub settle_s: f64,
    /// Whether the hold ended settled ([`Settle`]), not at its longest.
    pub settled: bool,
    /// Frames the host sent and received.
    pub frames: u64,
    /// How SYNC kept its time, when it was paced on the wall clock (`None`
    /// in lockstep).
    pub sync_timing: Option<SyncTimingReport>,
    /// Why the run ended before its time, if it did (see `faults`).
    pub aborted: Option<String>,
    /// Whether the run ended because its stop flag was raised (Ctrl-C);
    /// `aborted` then says when, and every node was sent to its safe state.
    pub stopped_on_request: bool,
    /// Trace rows, if asked for.
    pub trace: Vec<TraceRow>,
    /// What became of β̂_t.
    pub beta: BetaSummary,
}

/// Why a run could not start or go on.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The trajectory is invalid.
    #[error("{0}")]
    Trajectory(String),
    /// The settle rule is invalid.
    #[error("{0}")]
    Settle(String),
    /// The trajectory asks for more than the rig can do.
    #[error(transparent)]
    Workspace(#[from] WorkspaceError),
    /// The session failed (boot, link).
    #[error(transparent)]
    Session(#[from] SessionError),
}

/// Runs `spec` on the built-in rig in lockstep; `progress` gets the fraction done.
pub fn run_builtin(spec: &RunSpec, progress: impl FnMut(f64)) -> Result<RunResult, RunError> {
    let rig = BuiltinRig::new(&spec.plant, spec.sync_period_s);
    run_on(spec, rig.into(), None, progress)
}

/// The `"run"` metadata of a recording of `spec` (the keys `pamrig report` reads).
pub fn metadata(spec: &RunSpec, plant_name: &str) -> BTreeMap<String, String> {
    let mut m = crate::stepper::metadata(
        Some(spec.controller),
        &spec.config,
        Some(&spec.trajectory),
        &spec.nominal(),
        spec.sync_period_s,
    );
    for (k, v) in [
        ("settle_min_s", spec.settle.min_s.to_string()),
        (
            "settle_tolerance_deg",
            spec.settle.tolerance_deg.to_string(),
        ),
        ("settle_hold_s", spec.settle.hold_s.to_string()),
        ("settle_max_s", spec.settle.max_s.to_string()),
        ("duration_s", spec.duration_s.to_string()),
        ("plant_name", plant_name.to_owned()),
        (
            "plant_toml",
            toml::to_string(&spec.plant).unwrap_or_default(),
        ),
        (
            "nominal_toml",
            spec.nominal
                .as_ref()
                .and_then(|n| n.to_toml().ok())
                .unwrap_or_default(),
        ),
        ("seed", spec.plant.seed.to_string()),
    ] {
        m.insert(k.to_owned(), v);
    }
    m
}

/// Runs `spec` on `link`, recording to `record` if given; `progress` gets the fraction done.
///
/// The run stops early on a supervision fault (a lost node); the result
/// then says so in `faults` and `aborted`. [`run_until`] is the same with a
/// stop flag.
pub fn run_on(
    spec: &RunSpec,
    rig: RigLink,
    record: Option<RecordHandle>,
    progress: impl FnMut(f64),
) -> Result<RunResult, RunError> {
    run_until(spec, rig, record, &AtomicBool::new(false), progress)
}

/// [`run_on`] that also ends when `stop` is raised (Ctrl-C): checked before
/// every cycle, it sends every node to its safe state (NMT Stop), writes the
/// last `/bus` and returns the result so far with `stopped_on_request` set
/// and `aborted` saying when. The caller closes the recording as after any run.
pub fn run_until(
    spec: &RunSpec,
    rig: RigLink,
    record: Option<RecordHandle>,
    stop: &AtomicBool,
    mut progress: impl FnMut(f64),
) -> Result<RunResult, RunError> {
    let RigLink { link, sim } = rig;
    spec.trajectory.validate().map_err(RunError::Trajectory)?;
    spec.settle.validate().map_err(RunError::Settle)?;
    let workspace = spec.workspace();
    workspace.check(&spec.trajectory)?;
    let warnings: Vec<String> = workspace
        .supply_shortfall(&spec.trajectory)
        .map(|s| s.to_string())
        .into_iter()
        .collect();
    let wall = std::time::Instant::now();
    let mut session = Session::new(
        link,
        Supervision {
            sync_period_s: spec.sync_period_s,
            max_missed: spec.max_missed,
            stop_on_foreign: spec.config.supervision.foreign_frames == ForeignPolicy::Stop,
            ..Supervision::default()
        },
    );
    // Recorded times: the wall clock at the start plus the link's clock.
    let clock = LogClock::starting_at(session.time_s());
    let stamp = move |t_s: f64| clock.stamp(t_s);
    if let Some(rec) = &record {
        let rec = rec.clone();
        let iface = session.link().iface().to_owned();
        let tap: FrameTap =
            Box::new(move |dir, t_s, frame| rec.frame(stamp(t_s), dir, &iface, frame));
        session.set_tap(Some(tap));
    }
    session.boot(1.0)?;
    session.start()?;
    // The first cycle after Start brings the first samples.
    session.cycle()?;
    session.run();
    let controller = spec.nominal().controller(spec.controller, &spec.config);
    let mut stepper = Stepper::new(
        controller,
        spec.trajectory,
        &spec.settle,
        spec.sync_period_s,
        Some(spec.duration_s),
    )
    .with_sim(sim.clone());
    let log = record.map(|handle| Log { handle, clock });
    let t0 = session.time_s();
    let mut max_pressure_pa: f64 = 0.0;
    let mut max_pressure_trajectory_pa: f64 = 0.0;
    let mut trace = Vec::new();
    let mut aborted = None;
    let mut stopped_on_request = false;
    while !stepper.done() {
        if stop.load(Ordering::Relaxed) {
            session.estop()?;
            stopped_on_request = true;
            let when = if stepper.settling() {
                format!(
                    "during the start-posture hold, {:.1} s in",
                    stepper.settle_s()
                )
            } else {
                format!("at t = {:.3} s of the trajectory", stepper.t_s())
            };
            aborted = Some(format!(
                "run stopped on request {when}: every node sent to its safe state (NMT Stop)"
            ));
            break;
        }
        // The plant file's bus faults, as the GUI's loop applies them.
        if let Some(sim) = &sim {
            sim.apply_bus_faults(session.time_s());
        }
        let settling = stepper.settling();
        let step = stepper.step(&mut session, log.as_ref())?;
        if step.cycle.state != SessionState::Running {
            aborted = Some(format!(
                "run stopped at t = {:.3} s: session {}",
                step.t_s,
                step.cycle.state.name()
            ));
            break;
        }
        let (Some(out), [Some(a), Some(b), Some(c)]) = (step.output, step.cycle.samples) else {
            continue;
        };
        let p = [a.pressure_pa, b.pressure_pa, c.pressure_pa].map(f64::from);
        if spec.trace_every > 0 && step.k % spec.trace_every == 0 {
            trace.push(TraceRow {
                t_s: step.t_s,
                theta: [out.posture.theta.x, out.posture.theta.y],
                theta_d: [step.reference.theta.x, step.reference.theta.y],
                p_d: out.setpoints.map(|s| s.p_d_pa),
                p,
                duty: [a.duty_cmd, b.duty_cmd, c.duty_cmd].map(f64::from),
                dc1: [out.dc1.x, out.dc1.y],
                beta: std::array::from_fn(|i| out.beta[i]),
            });
        }
        // The truth plant's pressure where there is one, else the measured.
        let highest = match &sim {
            Some(sim) => sim.with(|rig| {
                let plant = rig.plant();
                let atm = plant.air().atmosphere_pa;
                plant
                    .state()
                    .pressure_pa
                    .iter()
                    .fold(f64::NEG_INFINITY, |m, p| m.max(p - atm))
            }),
            None => p.iter().fold(f64::NEG_INFINITY, |m, p| m.max(*p)),
        };
        max_pressure_pa = max_pressure_pa.max(highest);
        if !settling {
            max_pressure_trajectory_pa = max_pressure_trajectory_pa.max(highest);
        }
        if step.k % 500 == 0 {
            progress(stepper.progress());
        }
    }
    // The last `/bus`: the counts and SYNC timing of the whole run.
    if let Some(log) = &log {
        let t = stepper.t_s().max(0.0);
        log.handle.bus(
            log.clock.stamp(session.time_s()),
            bus_status(&mut session, sim.as_ref(), t),
        );
    }
    if session.state() == SessionState::Running {
        session.hold();
        session.shutdown()?;
    }
    progress(1.0);
    let simulated = session.time_s() - t0;
    let wall_s = wall.elapsed().as_secs_f64();
    let stats = session.stats();
    Ok(RunResult {
        controller: spec.controller,
        indexes: stepper.indexes(),
        applied_duty: stepper.applied_duty_indexes(),
        max_pressure_pa,
        max_pressure_trajectory_pa,
        warnings,
        missed_samples: stats.missed_samples,
        faults: session.faults().to_vec(),
        foreign_frames: stats.foreign_frames,
        foreign_by_id: foreign_by_name(&session),
        sim_speed_x: if wall_s > 0.0 {
            simulated / wall_s
        } else {
            0.0
        },
        duration_s: stepper.counted_s(),
        settle_s: stepper.settle_s(),
        settled: stepper.settled(),
        frames: stats.frames_rx + stats.frames_tx,
        sync_timing: session.sync_timing(),
        aborted,
        stopped_on_request,
        trace,
        beta: stepper.beta_summary(),
    })
}

/// Where `pamrig run` finds its nodes, and how it keeps time.
#[derive(Clone, Debug, PartialEq)]
pub enum RigChoice {
    /// The built-in simulated rig: in lockstep, or paced on the wall clock.
    Builtin {
        /// Paced on the wall clock.
        realtime: bool,
        /// Busy-wait this long before each SYNC when paced.
        spin: std::time::Duration,
    },
    /// Nodes on a SocketCAN interface.
    Can {
        /// The interface.
        iface: String,
        /// SYNC on the wall clock; otherwise each SYNC waits for the samples (lockstep).
        realtime: bool,
        /// Busy-wait this long before each SYNC.
        spin: std::time::Duration,
    },
}

impl RigChoice {
    /// The link to run `spec` on; an interface that cannot be opened is an error.
    pub fn open(&self, spec: &RunSpec) -> Result<RigLink, SessionError> {
        let period = spec.sync_period_s;
        Ok(match self {
            Self::Builtin {
                realtime: true,
                spin,
            } => BuiltinRig::new(&spec.plant, period)
                .paced(pamrig_timing::pacing::Pacer::new(
                    std::time::Duration::from_secs_f64(period),
                    *spin,
                ))
                .into(),
            Self::Builtin { .. } => BuiltinRig::new(&spec.plant, period).into(),
            Self::Can {
                iface,
                realtime,
                spin,
            } => {
                let pacing = if *realtime {
                    pamrig_session::Pacing::Realtime
                } else {
                    pamrig_session::Pacing::Lockstep {
                        timeout: std::time::Duration::from_secs(1),
                    }
                };
                pamrig_session::CanLink::open(iface, period, pacing)?
                    .with_spin(*spin)
                    .into()
            }
        })
    }
}

/// Why a change asked of a run's plant is refused.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct AdjustError(String);

impl RunSpec {
    /// Feeds the rig, the nominal model and the nominal file (if any) from
    /// `mpa` MPa gauge, in (0, 1].
    pub fn set_supply_mpa(&mut self, mpa: f64) -> Result<(), AdjustError> {
        if !(mpa.is_finite() && mpa > 0.0 && mpa <= 1.0) {
            return Err(AdjustError(format!(
                "--supply-mpa must be in (0, 1], got {mpa}"
            )));
        }
        self.plant.truth.air.supply_pa_gauge = mpa * 1e6;
        self.plant.nominal.air.supply_pa_gauge = mpa * 1e6;
        if let Some(n) = &mut self.nominal {
            n.model.air.supply_pa_gauge = mpa * 1e6;
        }
        Ok(())
    }

    /// Adds the dither experiment's fault: muscle 1's length reading shaken by 0.5 mm
    /// at 50 Hz for one second from `at_s`.
    pub fn add_dither_at(&mut self, at_s: f64) -> Result<(), AdjustError> {
        let dither = pamrig_sim::faults::FaultSpec::LengthDither {
            muscle: 1,
            start_s: at_s,
            end_s: at_s + 1.0,
            amplitude_m: 5e-4,
            frequency_hz: 50.0,
        };
        dither
            .check()
            .map_err(|(k, v, r)| AdjustError(format!("--dither-at-s: {k} = {v}: {r}")))?;
        self.plant.faults.push(dither);
        Ok(())
    }
}

impl RunResult {
    /// The result as `pamrig run --json` prints it; `realtime` and `rt` say
    /// how the run kept time and what the thread settings did.
    pub fn to_json(&self, realtime: bool, rt: &pamrig_timing::rt::RtApplied) -> serde_json::Value {
        let i = &self.indexes;
        let t = self.sync_timing;
        serde_json::json!({
            "complete": self.aborted.is_none(),
            "stopped_on_request": self.stopped_on_request,
            "aborted": self.aborted,
            "controller": self.controller.name(),
            "l2_e_deg": i.l2_e_deg, "e_m_deg": i.e_m_deg,
            "e_m_after_start_deg": i.e_m_after_start_deg, "e_f_deg": i.e_f_deg,
            "l2_u": i.l2_u, "l2_du": i.l2_du, "c_u": i.c_u,
            "l2_u_applied": self.applied_duty.map(|a| a.l2_u),
            "l2_du_applied": self.applied_duty.map(|a| a.l2_du),
            "c_u_applied": self.applied_duty.map(|a| a.c_u),
            "max_pressure_pa": self.max_pressure_pa,
            "max_pressure_trajectory_pa": self.max_pressure_trajectory_pa,
            "warnings": self.warnings,
            "missed_samples": self.missed_samples,
            "faults": self.faults,
            "foreign_frames": self.foreign_frames,
            "foreign_by_id": self.foreign_by_id,
            "sim_speed_x": self.sim_speed_x,
            "settle_s": self.settle_s,
            "settled": self.settled,
            "realtime": realtime,
            "sync_jitter_us": t.map(|t| t.sync_jitter_us),
            "overruns": t.map(|t| t.overruns),
            "max_sync_gap_us": t.map(|t| t.max_sync_gap_us),
            "sync_timing": t,
            "rt": rt,
            "beta_t_names": pamrig_control::parameters::BETA_NAMES,
            "beta_t_units": pamrig_control::parameters::BETA_UNITS,
            "beta_t_final": self.beta.last,
            "beta_t_lower": self.beta.lower,
            "beta_t_upper": self.beta.upper,
            "beta_t_final_period_motion": self.beta.final_period_motion,
            "beta_t_paper_names": pamrig_control::parameters::PAPER_NAMES,
            "beta_t_paper_final": self.beta.paper,
            "gate_open_fraction": self.beta.gate_open_fraction,
            "beta_t_least_squares": self.beta.least_squares,
        })
    }

    /// The result as `pamrig run` prints it: the indexes, the hold, the
    /// SYNC timing, pressures and faults.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        if let Some(why) = &self.aborted {
            s += &format!("INCOMPLETE: {why}; the indexes below cover the run so far\n");
        }
        s += &format!(
            "{}, {:.1} s simulated at {:.0}x real time\n",
            self.controller, self.duration_s, self.sim_speed_x
        );
        s += &format!(
            "start posture held {:.1} s{}\n",
            self.settle_s,
            if self.settled {
                ""
            } else if self.aborted.is_some() && self.duration_s == 0.0 {
                " (the run ended before the trajectory started)"
            } else {
                " (not settled: the trajectory started at the longest hold)"
            }
        );
        for w in &self.warnings {
            s += &format!("warning: {w}\n");
        }
        s += &self.indexes.table();
        if let Some(a) = &self.applied_duty {
            s += &format!(
                "c_u of the applied duty {:.3}, {:.3}, {:.3} (L2[u] {:.3}, {:.3}, {:.3}; L2[Δu] {:.4}, {:.4}, {:.4})\n",
                a.c_u[0],
                a.c_u[1],
                a.c_u[2],
                a.l2_u[0],
                a.l2_u[1],
                a.l2_u[2],
                a.l2_du[0],
                a.l2_du[1],
                a.l2_du[2]
            );
        }
        if let Some(t) = &self.sync_timing {
            s += &format!("{}\n", t.summary());
        }
        s += &format!(
            "max pressure {:.1} kPa over the trajectory ({:.1} kPa with the boot and the hold), \
             {} missed samples, {} foreign frames\n",
            self.max_pressure_trajectory_pa * 1e-3,
            self.max_pressure_pa * 1e-3,
            self.missed_samples,
            self.foreign_frames
        );
        for f in &self.faults {
            s += &format!("fault: {f}\n");
        }
        s
    }
}
