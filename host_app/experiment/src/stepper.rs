//! The experiment's cycle, written once: the controller on a session, the hold at the start posture, the trajectory clock, the indexes, β̂ and the recording.
//!
//! The [`Session`] runs the bus and knows no control law; [`control_cycle`]
//! is the one place where the controller meets it. [`Stepper`] builds an
//! experiment on that: it holds the trajectory's first posture until the
//! platform has settled ([`Settle`]), then follows the trajectory by cycle
//! count, accumulates the Table I indexes and the recent β̂, and records
//! each controlled cycle. `pamrig run` ([`crate::runner`]) steps it to the
//! end of the trajectory, the GUI's loop ([`crate::live`]) one cycle at a
//! time between the operator's commands; the calibration ([`crate::calibrate`])
//! follows its own plan with [`control_cycle`].

use std::collections::{BTreeMap, VecDeque};

use nalgebra::Vector3;
use pamrig_control::config::{Allocation, ControllerConfig, ControllerKind};
use pamrig_control::controller::{ControlOutput, Controller, ValveSaturation};
use pamrig_control::indexes::{IndexAccumulator, Indexes};
use pamrig_control::model::NominalModel;
use pamrig_control::nominal_file::{CalibratedPrior, NominalFile};
use pamrig_control::parameters::ParameterSpace;
use pamrig_control::trajectory::{Reference, Trajectory};
use pamrig_control::workspace::Workspace;
use pamrig_protocol::StatusFlags;
use pamrig_record::{BusStatus, Estimates, LogClock, NodeStatus, Nodes, Posture, RecordHandle};
use pamrig_session::{Cycle, PressureSetpoint, Session, SessionError, SessionState, SimHandle};
use pamrig_sim::PlantFile;
use pamrig_sim::params::Model;

/// The model the controller is given: a nominal file's, else the plant file's `[nominal]`.
#[derive(Clone, Debug)]
pub struct Nominal {
    /// The model with the file's per-muscle corrections.
    pub model: NominalModel,
    /// Its parameters as written.
    pub params: Model,
    /// Supply pressure the allocation may use, Pa gauge.
    pub supply_pa: f64,
    /// Where it came from, in words.
    pub source: &'static str,
    /// The estimator's box a calibration measured around it, if any.
    pub prior: Option<CalibratedPrior>,
}

impl Nominal {
    /// The nominal model of a run on `plant`, with `file` in place of its `[nominal]` if given.
    pub fn of(plant: &PlantFile, file: Option<&NominalFile>) -> Self {
        match file {
            Some(file) => Self {
                model: file.nominal_model(),
                params: file.model.clone(),
                supply_pa: file.model.air.supply_pa_gauge,
                source: "nominal file",
                prior: file.prior.clone(),
            },
            None => Self {
                model: NominalModel::new(&plant.nominal),
                params: plant.nominal.clone(),
                supply_pa: plant.nominal.air.supply_pa_gauge,
                source: "plant file's [nominal]",
                prior: None,
            },
        }
    }

    /// What a reference may ask of the rig under `allocation`.
    pub fn workspace(&self, allocation: &Allocation) -> Workspace {
        Workspace::new(self.model.clone(), &self.params, allocation, self.source)
    }

    /// `config` with the estimator's prior narrowed to the calibrated box, if there is one.
    pub fn config(&self, config: &ControllerConfig) -> ControllerConfig {
        let mut config = config.clone();
        if let Some(prior) = &self.prior {
            config.diarc.prior = prior.applied_to(&config.diarc.prior);
        }
        config
    }

    /// A fresh controller of `kind` on this model (with its calibrated box).
    pub fn controller(&self, kind: ControllerKind, config: &ControllerConfig) -> Controller {
        let config = &self.config(config);
        let controller = Controller::new(kind, config, self.model.clone(), self.supply_pa);
        let flip_s = self
            .workspace(&config.allocation)
            .friction_flip_s(controller.largest_coulomb_n());
        controller.with_friction_flip_s(flip_s)
    }
}

/// One SYNC cycle with `controller` following `reference`: the controller
/// runs when the session is running and every node's sample is there.
pub fn control_cycle(
    session: &mut Session,
    controller: &mut Controller,
    reference: &Reference,
) -> Result<(Cycle, Option<ControlOutput>), SessionError> {
    let mut output = None;
    let cycle = session.cycle_with(|t_s, samples| {
        let x = Vector3::from(samples.map(|s| f64::from(s.contraction_m)));
        let p = Vector3::from(samples.map(|s| f64::from(s.pressure_pa)));
        controller.set_valve_saturation(samples.map(|s| {
            ValveSaturation::from_sample(
                s.status.contains(StatusFlags::DUTY_SATURATED),
                f64::from(s.duty_cmd),
            )
        }));
        let out = controller.step(t_s, &x, &p, reference);
        output = Some(out);
        Some(out.setpoints.map(|s| PressureSetpoint {
            p_d_pa: s.p_d_pa,
            p_dot_dc_pa_s: s.p_dot_dc_pa_s,
            coupling_m3_s: s.coupling_m3_s,
        }))
    })?;
    Ok((cycle, output))
}

/// When the hold at the trajectory's first posture ends and the trajectory
/// starts: after `min_s`, once both axes' error has stayed within
/// `tolerance_deg` for `hold_s`; at `max_s` regardless (the result then
/// says it never settled).
///
/// The nodes boot with their muscles at whatever pressure they hold, and
/// venting to the start posture's pressures takes one to two seconds with
/// the valves saturated: a fixed hold shorter than that starts the
/// trajectory from a platform still moving, and the start's error is then
/// the run's e_M.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settle {
    /// Shortest hold, s.
    pub min_s: f64,
    /// Error bound on each axis that counts as settled, degrees (0: the
    /// hold is exactly `min_s`).
    pub tolerance_deg: f64,
    /// How long the error must stay within the bound, s.
    pub hold_s: f64,
    /// Longest hold, s.
    pub max_s: f64,
}

impl Default for Settle {
    /// At least 3 s, then until within 0.05° for 1 s, at most 30 s.
    fn default() -> Self {
        Self {
            min_s: 3.0,
            tolerance_deg: 0.05,
            hold_s: 1.0,
            max_s: 30.0,
        }
    }
}

impl Settle {
    /// A hold of exactly `seconds`, settled or not.
    pub fn fixed(seconds: f64) -> Self {
        Self {
            min_s: seconds,
            tolerance_deg: 0.0,
            hold_s: 0.0,
            max_s: seconds,
        }
    }

    /// Checks the numbers, naming the one that is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let checks = [
            ("minimum settle", self.min_s),
            ("settle tolerance", self.tolerance_deg),
            ("settle hold", self.hold_s),
            ("maximum settle", self.max_s),
        ];
        for (name, v) in checks {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("the {name} must be zero or positive, got {v}"));
            }
        }
        if self.max_s < self.min_s {
            return Err(format!(
                "the maximum settle ({} s) is shorter than the minimum ({} s)",
                self.max_s, self.min_s
            ));
        }
        Ok(())
    }
}

/// Counts the settle's cycles and decides when it is over.
#[derive(Clone, Debug)]
struct SettleClock {
    min_cycles: u64,
    hold_cycles: u64,
    max_cycles: u64,
    tolerance_rad: f64,
    cycles: u64,
    calm_cycles: u64,
}

impl SettleClock {
    fn new(rule: &Settle, period_s: f64) -> Self {
        let cycles = |s: f64| (s / period_s).round().max(0.0) as u64;
        Self {
            min_cycles: cycles(rule.min_s),
            hold_cycles: cycles(rule.hold_s),
            max_cycles: cycles(rule.max_s),
            tolerance_rad: rule.tolerance_deg.to_radians(),
            cycles: 0,
            calm_cycles: 0,
        }
    }

    /// Whether the hold is over: `Some(settled)` once it is.
    fn over(&self) -> Option<bool> {
        let calm = self.tolerance_rad == 0.0 || self.calm_cycles >= self.hold_cycles;
        if self.cycles >= self.min_cycles && calm {
            Some(true)
        } else if self.cycles >= self.max_cycles {
            Some(false)
        } else {
            None
        }
    }

    /// One cycle of the hold with the error `z1`, rad (`None`: no control output).
    fn push(&mut self, z1: Option<[f64; 2]>) {
        self.cycles += 1;
        let within = z1.is_some_and(|e| e.iter().all(|e| e.abs() <= self.tolerance_rad));
        self.calm_cycles = if within { self.calm_cycles + 1 } else { 0 };
    }

    /// Trajectory time of the hold's current cycle: negative until the
    /// shortest hold is over, then 0.
    fn t_s(&self, period_s: f64) -> f64 {
        ((self.cycles as f64 - self.min_cycles as f64) * period_s).min(0.0)
    }
}

/// An open recording as the stepper writes it: the handle and the map from
/// link time to log time.
#[derive(Clone)]
pub struct Log {
    /// Where the topics go.
    pub handle: RecordHandle,
    /// Link time to log time.
    pub clock: LogClock,
}

/// What one [`Stepper::step`] did.
#[derive(Clone, Debug)]
pub struct Step {
    /// The session's cycle.
    pub cycle: Cycle,
    /// This step's number in the run, from 0.
    pub k: u64,
    /// Trajectory time, s: negative while the shortest hold lasts, then 0
    /// until the platform has settled.
    pub t_s: f64,
    /// Whether the start posture was held in this step.
    pub settling: bool,
    /// What the controller followed.
    pub reference: Reference,
    /// The controller's output, if it ran.
    pub output: Option<ControlOutput>,
}

/// One experiment on a session: a controller, its trajectory and what it measured.
pub struct Stepper {
    controller: Controller,
    trajectory: Trajectory,
    period_s: f64,
    settle: SettleClock,
    settled: Option<bool>,
    /// Trajectory cycles to run (`None`: until stopped).
    trajectory_cycles: Option<u64>,
    trajectory_k: u64,
    k: u64,
    counted: u64,
    indexes: IndexAccumulator,
    /// The same over the duty the valves apply (the built-in rig's PWM).
    applied: IndexAccumulator,
    recent_beta: VecDeque<[f64; 8]>,
    final_samples: usize,
    /// The simulated rig behind the session, for the recording's node estimates.
    sim: Option<SimHandle>,
}

impl Stepper {
    /// `controller` along `trajectory` at one cycle every `period_s`, after
    /// the hold of `settle`, for `duration_s` of trajectory (`None`: until
    /// the caller stops).
    pub fn new(
        controller: Controller,
        trajectory: Trajectory,
        settle: &Settle,
        period_s: f64,
        duration_s: Option<f64>,
    ) -> Self {
        Self {
            controller,
            trajectory,
            period_s,
            settle: SettleClock::new(settle, period_s),
            settled: None,
            trajectory_cycles: duration_s.map(|d| (d / period_s).round().max(0.0) as u64),
            trajectory_k: 0,
            k: 0,
            counted: 0,
            indexes: IndexAccumulator::new(period_s, trajectory.period_s())
                .with_start_window(trajectory.start_ramp_s()),
            applied: IndexAccumulator::new(period_s, trajectory.period_s()),
            recent_beta: VecDeque::new(),
            final_samples: trajectory
                .period_s()
                .map_or(usize::MAX, |p| (p / period_s).round().max(1.0) as usize),
            sim: None,
        }
    }

    /// The same, recording the nodes' own estimates from `sim`, the
    /// simulated rig behind the session (nodes on a bus do not report them).
    pub fn with_sim(mut self, sim: Option<SimHandle>) -> Self {
        self.sim = sim;
        self
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The controller, to change its settings between cycles.
    pub fn controller_mut(&mut self) -> &mut Controller {
        &mut self.controller
    }

    /// The trajectory.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    fn update_settled(&mut self) {
        if self.settled.is_none() {
            self.settled = self.settle.over();
        }
    }

    /// Whether the trajectory's duration has been run.
    pub fn done(&mut self) -> bool {
        self.update_settled();
        self.settled.is_some()
            && self
                .trajectory_cycles
                .is_some_and(|n| self.trajectory_k >= n)
    }

    /// Whether the next step holds the start posture.
    pub fn settling(&self) -> bool {
        self.settled.is_none() && self.settle.over().is_none()
    }

    /// Trajectory time of the next step, s (see [`Step::t_s`]).
    pub fn t_s(&self) -> f64 {
        if self.settling() {
            self.settle.t_s(self.period_s)
        } else {
            self.trajectory_k as f64 * self.period_s
        }
    }

    /// The fraction of the run done: the shortest hold and the trajectory.
    pub fn progress(&self) -> f64 {
        let n = self.trajectory_cycles.unwrap_or(0);
        let expected = self.settle.min_cycles + n;
        ((self.settle.cycles.min(self.settle.min_cycles) + self.trajectory_k) as f64
            / expected.max(1) as f64)
            .min(1.0)
    }

    /// How long the start posture was held, s.
    pub fn settle_s(&self) -> f64 {
        self.settle.cycles as f64 * self.period_s
    }

    /// Whether the hold ended settled ([`Settle`]), not at its longest.
    pub fn settled(&self) -> bool {
        self.settled.unwrap_or(false)
    }

    /// Trajectory time counted in the indexes, s.
    pub fn counted_s(&self) -> f64 {
        self.counted as f64 * self.period_s
    }

    /// The Table I indexes so far.
    pub fn indexes(&self) -> Indexes {
        self.indexes.finish()
    }

    /// L2[u], L2[Δu] and c_u of the duty the valves applied (each PWM
    /// period's, after the minimum pulse, the carry and the delay
    /// compensation), sampled at every SYNC like the command's: only on
    /// the built-in rig, whose nodes the stepper can see (`None` on a bus).
    pub fn applied_duty_indexes(&self) -> Option<AppliedDuty> {
        self.sim.as_ref()?;
        let i = self.applied.finish();
        Some(AppliedDuty {
            l2_u: i.l2_u,
            l2_du: i.l2_du,
            c_u: i.c_u,
        })
    }

    /// One cycle: the hold or the trajectory, the controller, the indexes,
    /// and the recording to `log` if given. The clocks move only while the
    /// session runs.
    pub fn step(&mut self, session: &mut Session, log: Option<&Log>) -> Result<Step, SessionError> {
        self.update_settled();
        let settling = self.settled.is_none();
        let t_s = self.t_s();
        let reference = if settling {
            let start = self.trajectory.at(0.0);
            Reference::still([start.theta.x, start.theta.y])
        } else {
            self.trajectory.at(t_s)
        };
        let (cycle, output) = control_cycle(session, &mut self.controller, &reference)?;
        let k = self.k;
        self.k += 1;
        if cycle.state == SessionState::Running {
            if settling {
                self.settle.push(output.as_ref().map(|o| [o.z1.x, o.z1.y]));
            } else {
                self.trajectory_k += 1;
            }
        }
        if let Some(out) = &output {
            let duty = cycle
                .samples
                .map(|s| s.map_or(f64::NAN, |s| f64::from(s.duty_cmd)));
            if !settling {
                self.indexes.push([out.z1.x, out.z1.y], duty);
                if let Some(sim) = &self.sim {
                    let applied =
                        sim.with(|rig| rig.nodes().each_ref().map(|n| f64::from(n.applied_duty())));
                    self.applied.push([out.z1.x, out.z1.y], applied);
                }
                self.counted += 1;
                if self.recent_beta.len() == self.final_samples {
                    self.recent_beta.pop_front();
                }
                self.recent_beta
                    .push_back(std::array::from_fn(|i| out.beta[i]));
            }
            if let Some(log) = log {
                let counted = !settling;
                let at = At { k, t_s, counted };
                record_cycle(
                    log,
                    session,
                    self.sim.as_ref(),
                    &cycle,
                    at,
                    out,
                    &reference,
                    duty,
                );
            }
        }
        Ok(Step {
            cycle,
            k,
            t_s,
            settling,
            reference,
            output,
        })
    }

    /// What became of β̂_t: its last value and its motion over the final period.
    pub fn beta_summary(&self) -> BetaSummary {
        let recent = &self.recent_beta;
        let last = recent.back().copied().unwrap_or([0.0; 8]);
        let estimator = self.controller.estimator();
        let space = estimator.space();
        let beta = nalgebra::SVector::<f64, 8>::from(last);
        let final_period_motion = std::array::from_fn(|i| {
            let (lo, hi) = recent
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), b| {
                    (lo.min(b[i]), hi.max(b[i]))
                });
            if recent.is_empty() {
                0.0
            } else {
                (hi - lo) / (space.upper[i] - space.lower[i])
            }
        });
        BetaSummary {
            last,
            paper: space.paper_coefficients(&beta),
            lower: space.lower.into(),
            upper: space.upper.into(),
            final_period_motion,
            gate_open_fraction: (self.controller.kind() == ControllerKind::Diarc)
                .then(|| estimator.gate_open_fraction()),
            least_squares: estimator.least_squares_beta().into(),
        }
    }
}

/// Table I's duty indexes over the duty the valves applied.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AppliedDuty {
    /// L2[u].
    pub l2_u: [f64; 3],
    /// L2[Δu].
    pub l2_du: [f64; 3],
    /// c_u = L2[Δu] / L2[u].
    pub c_u: [f64; 3],
}

/// β̂_t at the end of a run (DIARC's estimate, or DARC's gradient law's).
#[derive(Clone, Debug, PartialEq)]
pub struct BetaSummary {
    /// The last β̂_t, in the coordinates' units
    /// ([`pamrig_control::parameters::BETA_NAMES`]).
    pub last: [f64; 8],
    /// The same as the paper's coefficients d_t0, a1, a2, b1, b2, af1, af2.
    pub paper: [f64; 8],
    /// The prior box's lower bounds.
    pub lower: [f64; 8],
    /// Its upper bounds.
    pub upper: [f64; 8],
    /// How far each component moved over the final period (max − min), as
    /// a fraction of its bound range.
    pub final_period_motion: [f64; 8],
    /// DIARC: the fraction of samples in which the estimator moved β̂.
    pub gate_open_fraction: Option<f64>,
    /// Where the data alone put β_t at the end (the unconstrained
    /// least-squares minimiser with the prior).
    pub least_squares: [f64; 8],
}

impl BetaSummary {
    /// The largest of [`BetaSummary::final_period_motion`].
    pub fn largest_final_period_motion(&self) -> f64 {
        self.final_period_motion.iter().fold(0.0, |m, v| m.max(*v))
    }
}

/// What an experiment's recording says of itself, the keys `pamrig report`
/// reads: the controller, its settings, the trajectory, the SYNC period,
/// the bounds of β̂_t and the versions. A run adds its plant and settle.
pub fn metadata(
    kind: Option<ControllerKind>,
    config: &ControllerConfig,
    trajectory: Option<&Trajectory>,
    nominal: &Nominal,
    sync_period_s: f64,
) -> BTreeMap<String, String> {
    let space = ParameterSpace::for_model(&nominal.config(config).diarc, &nominal.model);
    let list =
        |v: &nalgebra::SVector<f64, 8>| serde_json::to_string(v.as_slice()).unwrap_or_default();
    [
        (
            "controller",
            kind.map_or("", ControllerKind::name).to_owned(),
        ),
        ("config_toml", toml::to_string(config).unwrap_or_default()),
        (
            "trajectory",
            trajectory.map_or(String::new(), ToString::to_string),
        ),
        (
            "trajectory_json",
            trajectory
                .and_then(|t| serde_json::to_string(t).ok())
                .unwrap_or_default(),
        ),
        (
            "trajectory_period_s",
            trajectory
                .and_then(Trajectory::period_s)
                .map_or(String::new(), |p| p.to_string()),
        ),
        (
            "trajectory_start_ramp_s",
            trajectory
                .map(|t| t.start_ramp_s().to_string())
                .unwrap_or_default(),
        ),
        ("sync_period_s", sync_period_s.to_string()),
        ("beta_t_lower", list(&space.lower)),
        ("beta_t_upper", list(&space.upper)),
        ("pamrig_version", env!("CARGO_PKG_VERSION").to_owned()),
        (
            "protocol_version",
            pamrig_protocol::PROTOCOL_VERSION.to_string(),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v))
    .collect()
}

/// Where a cycle is in its run.
#[derive(Clone, Copy)]
struct At {
    /// The step's number.
    k: u64,
    /// Trajectory time, s.
    t_s: f64,
    /// Whether the indexes count it.
    counted: bool,
}

/// Writes one controlled cycle's decoded topics; `/bus` every 50 cycles.
#[allow(clippy::too_many_arguments)]
fn record_cycle(
    log: &Log,
    session: &mut Session,
    sim: Option<&SimHandle>,
    cycle: &Cycle,
    At { k, t_s, counted }: At,
    out: &ControlOutput,
    reference: &Reference,
    duty: [f64; 3],
) {
    let rec = &log.handle;
    let log_time_ns = log.clock.stamp(cycle.t_s);
    rec.posture(
        log_time_ns,
        Posture {
            cycle: k,
            t_s,
            counted,
            theta_rad: [out.posture.theta.x, out.posture.theta.y],
            theta_d_rad: [reference.theta.x, reference.theta.y],
            e_rad: [out.z1.x, out.z1.y],
            z2: [out.z2.x, out.z2.y],
        },
    );
    let now_s = session.time_s();
    let views = session.nodes();
    let nodes = std::array::from_fn(|i| {
        let v = &views[i];
        let sample = v.sample;
        NodeStatus {
            node: v.id,
            nmt: v.nmt.map_or("unknown", |s| s.name()).to_owned(),
            p_pa: sample.map_or(f64::NAN, |s| f64::from(s.pressure_pa)),
            p_d_pa: out.setpoints[i].p_d_pa,
            duty_cmd: duty[i],
            contraction_m: sample.map_or(f64::NAN, |s| f64::from(s.contraction_m)),
            heartbeat_age_s: v.heartbeat_age_s(now_s).unwrap_or(f64::NAN),
            faults: v.faults_in_words(),
        }
    });
    rec.nodes(
        log_time_ns,
        Nodes {
            cycle: k,
            t_s,
            nodes,
        },
    );
    // The built-in rig's nodes can be asked directly; nodes on a bus do not
    // report their estimates.
    let node_estimates = sim.map(|sim| {
        sim.with(|rig| {
            let loops = rig.nodes().each_ref().map(|n| n.pressure_loop());
            (
                loops.map(|l| f64::from(l.dc2_pa_s())),
                loops.map(|l| l.estimator().beta().map(f64::from)),
            )
        })
    });
    rec.estimates(
        log_time_ns,
        Estimates {
            cycle: k,
            t_s,
            dc1: [out.dc1.x, out.dc1.y],
            dc2: std::array::from_fn(|i| node_estimates.map(|(dc2, _)| dc2[i])),
            beta_t: std::array::from_fn(|i| out.beta[i]),
            beta_p: node_estimates.map(|(_, beta)| beta),
        },
    );
    if k.is_multiple_of(50) {
        rec.bus(log_time_ns, bus_status(session, sim, t_s));
    }
}

/// The session's `/bus` message at `t_s` (the bus load where `sim` can
/// tell it); takes the SYNC release errors since the last one.
pub fn bus_status(session: &mut Session, sim: Option<&SimHandle>, t_s: f64) -> BusStatus {
    let stats = session.stats();
    BusStatus {
        t_s,
        load_pct: sim.map_or(f64::NAN, SimHandle::load_percent),
        frames_rx: stats.frames_rx,
        frames_tx: stats.frames_tx,
        rejected_frames: stats.rejected_frames,
        missed_samples: stats.missed_samples,
        error_frames: stats.error_frames,
        foreign_frames: stats.foreign_frames,
        foreign_by_id: foreign_by_name(session),
        sync_timing: session.sync_timing(),
        sync_release_us: session.take_release_errors_us(),
    }
}

/// The session's foreign frames per identifier, by DBC name.
pub fn foreign_by_name(session: &Session) -> BTreeMap<String, u64> {
    session
        .foreign_by_id()
        .iter()
        .map(|(raw, n)| (pamrig_session::id_name(*raw), *n))
        .collect()
}
