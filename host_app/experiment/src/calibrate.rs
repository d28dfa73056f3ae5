//! Offline calibration of the nominal model: a plan of held postures and ramps driven on any rig, and a fit of each muscle's force.
//!
//! The paper's nominal muscle forces are "offline estimated". [`calibrate_on`]
//! drives a rig through a [`plan::Plan`] with the DIARC controller holding and
//! following the plan's references, and averages the sample frames'
//! contractions and pressures over each measurement window. [`fit::fit`]
//! then fits the force corrections, the friction, the gravity torque and a
//! constant torque from those measurements alone, through the nominal
//! kinematics and static equilibrium, and says what it had to pin. It never
//! looks at the plant behind the link.
//!
//! Safety: the plan stays within 6° of tilt; the run is stopped (NMT Stop to
//! all) when the measured tilt passes `abort_tilt_deg`, when a pressure or a
//! setpoint passes `max_pressure_pa`, when the session loses a node, or when
//! `stop` is raised (Ctrl-C).

use std::sync::atomic::{AtomicBool, Ordering};

use pamrig_sim::params::Model;

use pamrig_control::calibration::fit::{self, Fit, FitError, Observation};
use pamrig_control::calibration::plan::{Plan, PlanSettings, WindowKind};
use pamrig_control::config::{ControllerConfig, ControllerKind};
use pamrig_control::controller::{ControlOutput, Controller};
use pamrig_control::model::NominalModel;
use pamrig_control::nominal_file::NominalFile;
use pamrig_control::trajectory::Reference;
use pamrig_session::{Cycle, Link, Session, SessionError, SessionState, Supervision};

use crate::stepper::control_cycle;

/// What to calibrate, and how.
#[derive(Clone, Debug)]
pub struct CalibrationSpec {
    /// The nominal model the plan is driven with and the fit starts from
    /// (the datasheet muscle).
    pub model: Model,
    /// Controller settings (p̄0 is the plan's).
    pub config: ControllerConfig,
    /// The plan.
    pub plan: PlanSettings,
    /// SYNC period, s.
    pub sync_period_s: f64,
    /// Consecutive missed samples of one node that stop the run.
    pub max_missed: u32,
    /// Measured tilt that stops the run, degrees.
    pub abort_tilt_deg: f64,
    /// Pressure (measured or commanded) that stops the run, Pa gauge.
    pub max_pressure_pa: f64,
}

impl CalibrationSpec {
    /// The default plan on `model` with the paper's gains, SYNC every 2 ms,
    /// stopping at 10° of tilt and at 0.6 MPa.
    pub fn new(model: Model, config: ControllerConfig) -> Self {
        Self {
            model,
            config,
            plan: PlanSettings::default(),
            sync_period_s: 0.002,
            max_missed: 10,
            abort_tilt_deg: 10.0,
            max_pressure_pa: 6.0e5,
        }
    }
}

/// How far the calibration is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Fraction of the plan done.
    pub fraction: f64,
    /// Plan time done, s.
    pub plan_s: f64,
    /// Plan length, s.
    pub plan_total_s: f64,
    /// What it is doing.
    pub phase: &'static str,
}

/// Why a calibration stopped.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// The plan or the settings are not usable.
    #[error("{0}")]
    Plan(String),
    /// The session failed (boot, link).
    #[error(transparent)]
    Session(#[from] SessionError),
    /// Stopped on request; every node was sent to its safe state.
    #[error(
        "stopped on request at {0:.1} s of the plan: every node sent to its safe state (NMT Stop)"
    )]
    Interrupted(f64),
    /// A safety limit was reached; every node was sent to its safe state.
    #[error("{0}: every node sent to its safe state (NMT Stop)")]
    Unsafe(String),
    /// The session lost a node; it sent every node to its safe state.
    #[error("session {state} at {at_s:.1} s of the plan: {faults}")]
    Fault {
        /// The session's state.
        state: &'static str,
        /// Plan time, s.
        at_s: f64,
        /// The session's faults.
        faults: String,
    },
    /// The fit failed.
    #[error(transparent)]
    Fit(#[from] FitError),
}

/// What a calibration measured and fitted.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// Every observation, in plan order.
    pub observations: Vec<Observation>,
    /// The fit.
    pub fit: Fit,
    /// Link time the experiment took, s.
    pub duration_s: f64,
    /// Samples that did not arrive in their cycle.
    pub missed_samples: u64,
    /// The configuration's estimator prior (its span and reference
    /// pressure frame the box the file gets).
    pub prior: pamrig_control::config::EstimatorPrior,
}

impl Calibration {
    /// The nominal-model file for `base`, measured on `rig`.
    pub fn nominal_file(&self, base: &Model, rig: &str) -> NominalFile {
        self.fit.nominal_file(
            base,
            &self.prior,
            &format!(
                "pamrig calibrate {}: held postures at several null-space pressures and quasi-static ramps, static equilibrium fit",
                env!("CARGO_PKG_VERSION")
            ),
            rig,
        )
    }
}

/// Samples of the open window.
#[derive(Clone, Default)]
struct WindowSamples {
    t: Vec<f64>,
    x: Vec<[f64; 3]>,
    p: Vec<[f64; 3]>,
}

impl WindowSamples {
    fn observation(&self, kind: WindowKind, null_space_pa: f64) -> Option<Observation> {
        let n = self.t.len();
        if n < 5 {
            return None;
        }
        let nf = n as f64;
        let mean = |v: &[[f64; 3]], i: usize| v.iter().map(|s| s[i]).sum::<f64>() / nf;
        let t_mean = self.t.iter().sum::<f64>() / nf;
        let stt: f64 = self.t.iter().map(|t| (t - t_mean).powi(2)).sum();
        let x_m = [0, 1, 2].map(|i| mean(&self.x, i));
        let slope = |i: usize| {
            let sxt: f64 = self
                .t
                .iter()
                .zip(&self.x)
                .map(|(t, x)| (t - t_mean) * (x[i] - x_m[i]))
                .sum();
            if stt > 0.0 { sxt / stt } else { 0.0 }
        };
        Some(Observation {
            kind,
            null_space_pa,
            x_m,
            p_pa: [0, 1, 2].map(|i| mean(&self.p, i)),
            x_dot_m_s: [0, 1, 2].map(slope),
            samples: u32::try_from(n).unwrap_or(u32::MAX),
        })
    }
}

/// A calibration in progress on a session someone else owns: one SYNC
/// cycle per [`Calibrator::step`], so that a loop which also does other
/// things between cycles (the GUI's) runs the same plan, the same checks
/// and the same fit as [`calibrate_on`].
pub struct Calibrator {
    spec: CalibrationSpec,
    plan: Plan,
    abort_deg: f64,
    config: ControllerConfig,
    controller: Controller,
    /// Link time when the plan began, s.
    t0: f64,
    /// Missed samples when the plan began.
    missed0: u64,
    /// The segment being driven, and its cycle.
    seg: usize,
    k: u64,
    /// The segment's measurement window, and its samples so far.
    window: usize,
    samples: WindowSamples,
    observations: Vec<Observation>,
    /// Plan time of the segments done, s.
    done_s: f64,
    cycles: u64,
    progress: Progress,
}

/// One cycle of a [`Calibrator`].
#[derive(Clone, Debug)]
pub struct CalibrationCycle {
    /// The session's cycle.
    pub cycle: Cycle,
    /// What the controller did, if it ran.
    pub output: Option<ControlOutput>,
    /// The plan's reference in this cycle.
    pub reference: Reference,
}

impl Calibrator {
    /// Checks `spec`'s plan against the model's workspace and the pressure
    /// limit; nothing is sent yet.
    pub fn new(spec: &CalibrationSpec) -> Result<Self, CalibrateError> {
        let plan =
            Plan::new(&spec.plan, spec.model.geometry.angles_deg).map_err(CalibrateError::Plan)?;
        let tilt_limit_deg = spec.model.geometry.tilt_limit_deg;
        let abort_deg = spec.abort_tilt_deg.min(tilt_limit_deg);
        let margin_deg = pamrig_control::workspace::TRACKING_MARGIN_DEG;
        if plan.max_tilt_rad().to_degrees() > abort_deg - margin_deg {
            return Err(CalibrateError::Plan(format!(
                "the plan reaches {:.1}° of tilt, beyond the workspace's ±{:.1}°: the lesser of the \
                 model's tilt_limit_deg = {tilt_limit_deg}° and the abort tilt {:.1}°, less \
                 {margin_deg}° for the tracking error",
                plan.max_tilt_rad().to_degrees(),
                abort_deg - margin_deg,
                spec.abort_tilt_deg
            )));
        }
        let p_top = spec.model.air.supply_pa_gauge - spec.config.allocation.supply_margin_pa;
        if p_top > spec.max_pressure_pa || plan.max_null_space_pa() > spec.max_pressure_pa {
            return Err(CalibrateError::Plan(format!(
                "the controller could command up to {:.0} kPa (supply less margin), above the {:.0} kPa limit",
                p_top.max(plan.max_null_space_pa()) * 1e-3,
                spec.max_pressure_pa * 1e-3
            )));
        }
        let mut config = spec.config.clone();
        // The controller only holds and moves the platform here: β̂ stays at the
        // nominal model so what the calibration sees does not depend on what an
        // estimator learned on the way.
        config.diarc.freeze = true;
        config.allocation.null_space_pa = plan.segments.first().map_or(1e5, |s| s.null_space_pa[0]);
        let nominal = crate::stepper::Nominal {
            model: NominalModel::new(&spec.model),
            params: spec.model.clone(),
            supply_pa: spec.model.air.supply_pa_gauge,
            source: "nominal model",
            prior: None,
        };
        let controller = nominal.controller(ControllerKind::Diarc, &config);
        let total_s = plan.duration_s();
        let progress = Progress {
            fraction: 0.0,
            plan_s: 0.0,
            plan_total_s: total_s,
            phase: plan.segments.first().map_or("fitting", |s| s.phase),
        };
        Ok(Self {
            spec: spec.clone(),
            plan,
            abort_deg,
            config,
            controller,
            t0: 0.0,
            missed0: 0,
            seg: 0,
            k: 0,
            window: 0,
            samples: WindowSamples::default(),
            observations: Vec::new(),
            done_s: 0.0,
            cycles: 0,
            progress,
        })
    }

    /// Starts the booted nodes (NMT Start), runs the first cycle (it brings
    /// the first samples) and lets the session run: the plan's first cycle
    /// is the next [`Calibrator::step`].
    pub fn begin(&mut self, session: &mut Session) -> Result<Cycle, SessionError> {
        session.start()?;
        let first = session.cycle()?;
        session.run();
        self.t0 = session.time_s();
        self.missed0 = session.stats().missed_samples;
        Ok(first)
    }

    /// How far the plan is.
    pub fn progress(&self) -> Progress {
        self.progress
    }

    /// Whether every cycle of the plan has run: [`Calibrator::finish`] fits.
    pub fn is_done(&self) -> bool {
        self.seg >= self.plan.segments.len()
    }

    /// One cycle of the plan (none once it is done). `stop` ends it safely:
    /// every node is sent to its safe state and the answer is
    /// [`CalibrateError::Interrupted`]; a safety limit or a lost node end
    /// it the same way with their own error.
    pub fn step(
        &mut self,
        session: &mut Session,
        stop: bool,
    ) -> Result<Option<CalibrationCycle>, CalibrateError> {
        let Some(seg) = self.plan.segments.get(self.seg) else {
            return Ok(None);
        };
        let spec = &self.spec;
        let t = self.k as f64 * spec.sync_period_s;
        let plan_s = self.done_s + t;
        if stop {
            session.estop()?;
            return Err(CalibrateError::Interrupted(plan_s));
        }
        let p0 = seg.null_space_pa(t);
        if p0 != self.config.allocation.null_space_pa {
            self.config.allocation.null_space_pa = p0;
            self.controller.set_config(&self.config);
        }
        let reference = seg.reference(t);
        let (cycle, output) = match control_cycle(session, &mut self.controller, &reference) {
            Ok(done) => done,
            Err(e) => {
                // The link failed: try to stop the nodes anyway; the
                // link's error is the one to report.
                let _ = session.estop();
                return Err(e.into());
            }
        };
        self.cycles += 1;
        if cycle.state != SessionState::Running {
            return Err(CalibrateError::Fault {
                state: cycle.state.name(),
                at_s: plan_s,
                faults: session
                    .faults()
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join("; "),
            });
        }
        if let (Some(out), [Some(a), Some(b), Some(c)]) = (output, cycle.samples) {
            let x = [a, b, c].map(|s| f64::from(s.contraction_m));
            let p = [a, b, c].map(|s| f64::from(s.pressure_pa));
            // Tilt of the platform normal: cos = cos θx cos θy.
            let th = out.posture.theta;
            let tilt_deg = (th.x.cos() * th.y.cos())
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees();
            let abort_deg = self.abort_deg;
            if !tilt_deg.is_finite() || tilt_deg > abort_deg {
                session.estop()?;
                return Err(CalibrateError::Unsafe(format!(
                    "measured tilt {tilt_deg:.2}° passed {abort_deg:.1}° at {plan_s:.1} s of the plan"
                )));
            }
            let p_d_max = out.setpoints.iter().map(|s| s.p_d_pa).fold(0.0, f64::max);
            let p_max = p.iter().copied().fold(0.0, f64::max);
            if !(p_d_max <= spec.max_pressure_pa && p_max <= spec.max_pressure_pa) {
                session.estop()?;
                return Err(CalibrateError::Unsafe(format!(
                    "pressure {:.0} kPa (measured) / {:.0} kPa (commanded) passed {:.0} kPa at {plan_s:.1} s of the plan",
                    p_max * 1e-3,
                    p_d_max * 1e-3,
                    spec.max_pressure_pa * 1e-3
                )));
            }
            while let Some(w) = seg.windows.get(self.window) {
                if t >= w.end_s {
                    self.observations
                        .extend(self.samples.observation(w.kind, p0));
                    self.samples = WindowSamples::default();
                    self.window += 1;
                } else {
                    break;
                }
            }
            if let Some(w) = seg.windows.get(self.window)
                && t >= w.start_s
                && cycle.fresh.iter().all(|f| *f)
            {
                self.samples.t.push(cycle.t_s);
                self.samples.x.push(x);
                self.samples.p.push(p);
            }
        }
        self.progress = Progress {
            fraction: plan_s / self.plan.duration_s(),
            plan_s,
            plan_total_s: self.plan.duration_s(),
            phase: seg.phase,
        };
        self.k += 1;
        let n = (seg.duration_s / spec.sync_period_s).round().max(1.0) as u64;
        if self.k >= n {
            if let Some(w) = seg.windows.get(self.window) {
                self.observations
                    .extend(self.samples.observation(w.kind, seg.null_space_pa[1]));
            }
            self.done_s += seg.duration_s;
            self.seg += 1;
            self.k = 0;
            self.window = 0;
            self.samples = WindowSamples::default();
            if self.is_done() {
                self.progress = Progress {
                    fraction: 1.0,
                    plan_s: self.plan.duration_s(),
                    plan_total_s: self.plan.duration_s(),
                    phase: "fitting",
                };
            }
        }
        Ok(Some(CalibrationCycle {
            cycle,
            output,
            reference,
        }))
    }

    /// Cycles of the plan run so far.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// Fits the nominal model to what the plan measured (the session is
    /// only read: its clock and counters).
    pub fn finish(self, session: &Session) -> Result<Calibration, CalibrateError> {
        let fit = fit::fit(&self.spec.model, &self.observations)?;
        Ok(Calibration {
            observations: self.observations,
            duration_s: session.time_s() - self.t0,
            missed_samples: session.stats().missed_samples - self.missed0,
            fit,
            prior: self.spec.config.diarc.prior.clone(),
        })
    }
}

/// Runs the calibration of `spec` on `link`; `stop` ends it safely, `progress`
/// hears how far it is.
pub fn calibrate_on(
    spec: &CalibrationSpec,
    link: Box<dyn Link>,
    stop: &AtomicBool,
    mut progress: impl FnMut(&Progress),
) -> Result<Calibration, CalibrateError> {
    let mut calibrator = Calibrator::new(spec)?;
    let mut session = Session::new(
        link,
        Supervision {
            sync_period_s: spec.sync_period_s,
            max_missed: spec.max_missed,
            ..Supervision::default()
        },
    );
    session.boot(1.0)?;
    calibrator.begin(&mut session)?;
    while calibrator
        .step(&mut session, stop.load(Ordering::Relaxed))?
        .is_some()
    {
        if calibrator.cycles().is_multiple_of(250) {
            progress(&calibrator.progress());
        }
    }
    session.hold();
    session.shutdown()?;
    progress(&calibrator.progress());
    calibrator.finish(&session)
}
