//! The truth plant: platform, three muscles with their chambers and valves, sensors and disturbances.
//!
//! State: posture θ and rate θ̇, each chamber's absolute pressure and air
//! mass. One [`Plant::step`] advances one fixed step of the plant file's
//! method: ROS2 at 0.1 ms in the shipped files, or RK4. Valve openings, the
//! supply pressure, the disturbance torque and transducer faults hold over a
//! step. [`Plant::advance_steps`] advances many; with `"ros2_adaptive"` it
//! takes error-controlled steps of whole multiples of the fixed one between
//! the changes of those inputs (see `adaptive_step`, and docs/sim.md).
//!
//! Why ROS2: near zero contraction rate the friction's slope is about 10⁵
//! N·s/m per muscle, which puts an eigenvalue of the platform's velocity near
//! −5·10⁴ /s. An explicit method is stable only below about 2.8/5·10⁴ s
//! (RK4 at 0.1 ms chatters on a platform at rest at high pressure). The
//! linearly implicit ROS2 takes that damping into its matrix and stays
//! stable at any step; the step is then set by accuracy and by the valves'
//! switching edges, which land on the step grid (0.1 ms is 0.5 % of the
//! 20 ms PWM period). `cargo run --release -p pamrig-sim --example
//! step_accuracy` compares the methods and steps against RK4 at 10 µs.
//!
//! Optional effects (`crate::mech_params`; each off while its plant-file
//! section is absent, and then the arithmetic is the same as without it):
//! a tabulated static force law in place of `A p + F_r`
//! ([`crate::force_table`]); force/pressure hysteresis, whose anchors live
//! outside the ROS2 vector and move once a step from its end pressure, the
//! offset they give held over the next step ([`crate::hysteresis`]); LuGre
//! friction in the muscles and the joint, whose bristles are ROS2 states
//! with their Jacobian in W ([`crate::lugre`]); a regulator and receiver whose pressure the fill
//! valves draw from ([`crate::supply`]); and a tube per muscle between its
//! valves and its chamber, with a line delay ([`crate::tubing`]). The
//! valves' flows are computed as without them; only the pressures on their
//! two sides change (receiver, tube).
//!
//! Equations, per muscle i and for the platform:
//! - `ẋ = J(θ) θ̇`, tension `F_i = max(0, g_i (A p + F_r) + ΔA p + ΔF_r − F_f(ẋ, p))`;
//! - `M(θ) θ̈ + C(θ, θ̇) θ̇ + G(θ) + d(t) = Jᵀ F + τ_stop` (τ_stop: the joint's
//!   mechanical stop beyond the tilt limit);
//! - `ṁ_i = q_fill − q_exhaust` (ISO 6358), `ṗ_i = n/V (R T ṁ_i − p_i V'(x) ẋ_i)`.
//!
//! With the effects: the static force is the table's at `p + δ_i` (δ_i the
//! hysteresis offset), F_f the LuGre force with `ż = ẋ − σ0 |ẋ| z / g(ẋ)`
//! (and the joint's LuGre torque joins the platform's equation), the fill
//! valves draw from the receiver, `ṗ_r = R T / V_r (q_reg − Σ q_fill)`, and
//! the valves fill and vent the tube, `ṁ_t = q_fill − q_exhaust − q_line`,
//! while `ṁ_i` is the line's outflow of one line delay earlier.

use nalgebra::{Matrix2, Matrix3, Matrix3x2, SMatrix, SVector, Vector2, Vector3};

use crate::disturbance::{DisturbanceTorque, HOLD_S, HeldSequence};
use crate::dynamics::RigidBody;
use crate::faults::FaultSchedule;
use crate::force_table::ForceTable;
use crate::hysteresis::PressureHysteresis;
use crate::io_effects::IoEffects;
use crate::kinematics::{AngleTrig, Kinematics};
use crate::lugre::Contact;
use crate::muscle::MuscleModel;
use crate::params::{Air, Method, PlantFile, ValveMode};
use crate::sensors::{Reading, Transducers};
use crate::supply::Supply;
use crate::tubing::Tube;
use crate::valve::{Iso6358, SwitchingValve};

/// Stiffness of the joint's mechanical stop, N·m/rad.
const STOP_STIFFNESS_N_M_RAD: f64 = 2000.0;
/// Damping of the joint's mechanical stop, N·m·s/rad.
const STOP_DAMPING_N_M_S_RAD: f64 = 20.0;

/// The adaptive step's reference scale of each state (its error is
/// measured against the state's magnitude, or this where the state is
/// smaller): θ 0.01 rad, θ̇ 0.1 rad/s, pressures 100 kPa, chamber air 1 g,
/// bristles 0.1 mm and 0.1 mrad (about their presliding range), tube air
/// 10 mg, the receiver 100 kPa. What leaves a tube over the step (an
/// accumulator that starts at zero) ends in its chamber one line delay
/// later: its error counts against the chamber air's scale.
const ERROR_SCALE: [f64; 22] = [
    1e-2, 1e-2, 1e-1, 1e-1, 1e5, 1e5, 1e5, 1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-5,
    1e-5, 1e-5, 1e-3, 1e-3, 1e-3, 1e5,
];

/// What drives one muscle's two valves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ValveCommand {
    /// Each valve commanded open or closed (a node's PWM output).
    Switched {
        /// Fill valve commanded open.
        fill: bool,
        /// Exhaust valve commanded open.
        exhaust: bool,
    },
    /// A duty in −1..=1: positive fills, negative exhausts. In PWM mode the
    /// plant's own carrier turns it into switching; in averaged mode it
    /// weighs the flow.
    Duty(f64),
}

/// The plant's continuous state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// Posture (θx, θy), rad.
    pub theta_rad: Vector2<f64>,
    /// Posture rate, rad/s.
    pub theta_dot_rad_s: Vector2<f64>,
    /// Chamber pressures, Pa absolute.
    pub pressure_pa: Vector3<f64>,
    /// Chamber air masses, kg.
    pub air_mass_kg: Vector3<f64>,
    // The states of the optional effects; zero while their sections are absent.
    /// Bristle deflection of each muscle's LuGre contact, m (`[truth.lugre]`).
    pub bristle_m: Vector3<f64>,
    /// Bristle deflection of the joint's LuGre contacts about θx and θy, rad.
    pub joint_bristle_rad: Vector2<f64>,
    /// Air mass in each muscle's tube, kg (`[truth.tubing]`).
    pub tube_mass_kg: Vector3<f64>,
    /// Air that has left each tube towards its chamber during the current
    /// step, kg (reset at every step's start; it feeds the line delay).
    pub tube_outflow_kg: Vector3<f64>,
    /// Receiver pressure, Pa absolute (`[truth.supply]`).
    pub reservoir_pa: f64,
}

/// The ROS2 vector: θ (0..2), θ̇ (2..4), p (4..7), m (7..10), then the
/// effects' states: muscle bristles (10..13), joint bristles (13..15), tube
/// masses (15..18), tube outflows (18..21), receiver pressure (21).
type Vector22 = SVector<f64, 22>;

impl State {
    fn to_vector(self) -> Vector22 {
        let mut v = Vector22::zeros();
        v.fixed_rows_mut::<2>(0).copy_from(&self.theta_rad);
        v.fixed_rows_mut::<2>(2).copy_from(&self.theta_dot_rad_s);
        v.fixed_rows_mut::<3>(4).copy_from(&self.pressure_pa);
        v.fixed_rows_mut::<3>(7).copy_from(&self.air_mass_kg);
        v.fixed_rows_mut::<3>(10).copy_from(&self.bristle_m);
        v.fixed_rows_mut::<2>(13).copy_from(&self.joint_bristle_rad);
        v.fixed_rows_mut::<3>(15).copy_from(&self.tube_mass_kg);
        v.fixed_rows_mut::<3>(18).copy_from(&self.tube_outflow_kg);
        v[21] = self.reservoir_pa;
        v
    }

    fn from_vector(v: &Vector22) -> Self {
        Self {
            theta_rad: v.fixed_rows::<2>(0).into(),
            theta_dot_rad_s: v.fixed_rows::<2>(2).into(),
            pressure_pa: v.fixed_rows::<3>(4).into(),
            air_mass_kg: v.fixed_rows::<3>(7).into(),
            bristle_m: v.fixed_rows::<3>(10).into(),
            joint_bristle_rad: v.fixed_rows::<2>(13).into(),
            tube_mass_kg: v.fixed_rows::<3>(15).into(),
            tube_outflow_kg: v.fixed_rows::<3>(18).into(),
            reservoir_pa: v[21],
        }
    }
}

/// The truth plant's optional mechanical and air-volume effects (None: off).
#[derive(Clone, Debug, Default)]
struct Effects {
    force_table: Option<ForceTable>,
    hysteresis: Option<PressureHysteresis>,
    /// Muscle contact, joint contact.
    lugre: Option<(Contact, Contact)>,
    supply: Option<Supply>,
    tubes: Option<[Tube; 3]>,
}

/// The LuGre Jacobian over θ̇ and the bristles (rows 2, 3 and 10..15 of the
/// vector), by its blocks: the bristles' own block is diagonal, and joint
/// bristle k depends on θ̇_k alone. The zero entries of the 7×7 matrix are
/// not stored, so nothing is multiplied by them.
#[derive(Clone, Copy, Debug)]
struct LuGreJacobian {
    /// ∂θ̈/∂θ̇.
    vv: Matrix2<f64>,
    /// ∂θ̈/∂z, the three muscle bristles then the two joint bristles.
    vz: SMatrix<f64, 2, 5>,
    /// ∂ż/∂θ̇ of the muscle bristles.
    zv_muscle: Matrix3x2<f64>,
    /// ∂ż_k/∂θ̇_k of joint bristle k.
    zv_joint: Vector2<f64>,
    /// ∂ż/∂z of each bristle (the diagonal).
    zz: SVector<f64, 5>,
}

impl LuGreJacobian {
    fn zeros() -> Self {
        Self {
            vv: Matrix2::zeros(),
            vz: SMatrix::zeros(),
            zv_muscle: Matrix3x2::zeros(),
            zv_joint: Vector2::zeros(),
            zz: SVector::zeros(),
        }
    }
}

/// `W = I − γhA` over θ̇ and the bristles (rows 2, 3 and 10..15 of the
/// vector), solved by its structure: the bristles' block of A is diagonal,
/// so W reduces to a 2×2 Schur complement on θ̇ (`S = W_vv − W_vz D⁻¹ W_zv`)
/// and a division per bristle.
#[derive(Clone, Copy, Debug)]
struct LuGreSolve {
    d_inv: SVector<f64, 5>,
    w_vz_d_inv: SMatrix<f64, 2, 5>,
    w_zv: SMatrix<f64, 5, 2>,
    s_inv: Matrix2<f64>,
}

impl LuGreSolve {
    fn new(a: &LuGreJacobian, gamma_h: f64) -> Self {
        // D ≥ 1: each bristle's ∂ż/∂z is ≤ 0.
        let d_inv = a.zz.map(|zz| 1.0 / (1.0 - zz * gamma_h));
        let w_vz_d_inv =
            SMatrix::<f64, 2, 5>::from_fn(|r, m| (0.0 - a.vz[(r, m)] * gamma_h) * d_inv[m]);
        let mut w_zv = SMatrix::<f64, 5, 2>::zeros();
        for i in 0..3 {
            for c in 0..2 {
                w_zv[(i, c)] = 0.0 - a.zv_muscle[(i, c)] * gamma_h;
            }
        }
        for k in 0..2 {
            w_zv[(3 + k, k)] = 0.0 - a.zv_joint[k] * gamma_h;
        }
        // S = W_vv − W_vz D⁻¹ W_zv, the sum over the bristles in their
        // order; joint bristle k enters column k only.
        let s = Matrix2::from_fn(|r, c| {
            let w_vv = f64::from(u8::from(r == c)) - a.vv[(r, c)] * gamma_h;
            let mut sum = w_vz_d_inv[(r, 0)] * w_zv[(0, c)];
            sum += w_vz_d_inv[(r, 1)] * w_zv[(1, c)];
            sum += w_vz_d_inv[(r, 2)] * w_zv[(2, c)];
            sum += w_vz_d_inv[(r, 3 + c)] * w_zv[(3 + c, c)];
            w_vv - sum
        });
        Self {
            d_inv,
            w_vz_d_inv,
            w_zv,
            // Falls back to explicit on θ̇ if rounding ever made S singular.
            s_inv: s.try_inverse().unwrap_or_else(Matrix2::identity),
        }
    }

    /// The θ̇ and bristle parts of `W⁻¹ b`.
    fn solve(
        &self,
        rate: &Vector2<f64>,
        bristles: &SVector<f64, 5>,
    ) -> (Vector2<f64>, SVector<f64, 5>) {
        let v = self.s_inv * (rate - self.w_vz_d_inv * bristles);
        let z = (bristles - self.w_zv * v).component_mul(&self.d_inv);
        (v, z)
    }
}

/// What the ROS2 step treats implicitly, as the derivative computes it.
#[derive(Clone, Copy, Debug)]
struct Stiffness {
    /// The tanh friction's share of ∂θ̇/∂θ̇ (without LuGre).
    damping: Matrix2<f64>,
    /// With LuGre: the Jacobian over θ̇ and the bristles (rows 2, 3 and 10..15 of the vector).
    lugre: LuGreJacobian,
    /// ∂q_line/∂m_tube of each tube, 1/s.
    tube: Vector3<f64>,
}

impl Stiffness {
    fn zeros() -> Self {
        Self {
            damping: Matrix2::zeros(),
            lugre: LuGreJacobian::zeros(),
            tube: Vector3::zeros(),
        }
    }
}

/// Inputs held constant over one step.
#[derive(Clone, Copy, Debug)]
struct StepInputs {
    /// Opening of each muscle's fill and exhaust valve, 0..=1.
    fill: [f64; 3],
    exhaust: [f64; 3],
    supply_pa: f64,
    /// Disturbance torque, N·m (held over the step).
    disturbance_n_m: Vector2<f64>,
    /// With tubing: the flow reaching each chamber from its line, kg/s.
    arriving_kg_s: [f64; 3],
}

/// What the plant computes alongside the state derivative (for logs and tests).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs {
    /// Contractions, m.
    pub contraction_m: Vector3<f64>,
    /// Contraction rates, m/s.
    pub contraction_rate_m_s: Vector3<f64>,
    /// Muscle tensions, N.
    pub tension_n: Vector3<f64>,
    /// Air mass flow into each chamber, kg/s.
    pub mass_flow_kg_s: Vector3<f64>,
}

/// The simulated rig's physics.
#[derive(Clone, Debug)]
pub struct Plant {
    kinematics: Kinematics,
    body: RigidBody,
    muscles: [MuscleModel; 3],
    flow: [Iso6358; 3],
    valves: [[SwitchingValve; 2]; 3],
    commands: [ValveCommand; 3],
    pwm_period_s: f64,
    on_delay_s: f64,
    off_delay_s: f64,
    mode: ValveMode,
    air: Air,
    tilt_limit_rad: f64,
    disturbance: HeldSequence,
    transducers: Transducers,
    faults: FaultSchedule,
    step_s: f64,
    method: Method,
    /// Fixed steps of `step_s` since the start (the plant's clock).
    steps: u64,
    /// Integration steps taken (a `"ros2_adaptive"` step spans several fixed ones).
    substeps: u64,
    /// Adaptive steps rejected by the error control and retried shorter.
    rejected: u64,
    /// `"ros2_adaptive"`: relative tolerance, the longest step in fixed
    /// steps, and the length the controller proposes for the next step.
    tolerance: f64,
    max_steps: u64,
    next_steps: u64,
    state: State,
    locked: bool,
    /// R·T of the air, J/kg.
    rt: f64,
    /// Mechanical and air-volume effects.
    fx: Effects,
    /// Realistic valves and transducers, where the plant file asks for them.
    io: IoEffects,
}

impl Plant {
    /// The truth plant of a (checked) plant file, at its initial state.
    pub fn new(file: &PlantFile) -> Self {
        let t = &file.truth;
        let muscles = [0, 1, 2].map(|i| {
            MuscleModel::new(&t.muscle, &t.friction).with_errors(
                t.errors.force_gain[i],
                &t.errors.area_m2[i],
                &t.errors.residual_force_n[i],
            )
        });
        let flow = [0, 1, 2].map(|i| Iso6358 {
            conductance_m3_s_pa: t.valve.sonic_conductance_m3_s_pa * t.errors.flow_gain[i],
            critical_ratio: t.valve.critical_ratio,
        });
        let valve = SwitchingValve::new(t.valve.on_delay_s, t.valve.off_delay_s);
        let kinematics = Kinematics::new(&t.geometry);
        let theta = Vector2::new(
            t.initial.theta_deg[0].to_radians(),
            t.initial.theta_deg[1].to_radians(),
        );
        let x = kinematics.contractions(&theta);
        let p = t.initial.pressure_pa_gauge + t.air.atmosphere_pa;
        let rt = t.air.gas_constant_j_kg_k * t.air.temperature_k;
        let fx = Effects {
            force_table: t
                .muscle_force
                .as_ref()
                .map(|f| ForceTable::new(f, t.muscle.rest_length_m)),
            hysteresis: t
                .hysteresis
                .as_ref()
                .map(|h| PressureHysteresis::new(h, t.initial.pressure_pa_gauge)),
            lugre: t
                .lugre
                .as_ref()
                .map(|l| (Contact::muscle(&l.muscle), Contact::joint(&l.joint))),
            supply: t.supply.as_ref().map(Supply::new),
            tubes: t
                .tubing
                .as_ref()
                .map(|s| [0, 1, 2].map(|i| Tube::new(s, i, t.integration.step_s))),
        };
        let state = State {
            theta_rad: theta,
            theta_dot_rad_s: Vector2::zeros(),
            pressure_pa: Vector3::repeat(p),
            air_mass_kg: Vector3::from_fn(|i, _| p * muscles[i].volume_m3(x[i]) / rt),
            bristle_m: Vector3::zeros(),
            joint_bristle_rad: Vector2::zeros(),
            tube_mass_kg: fx.tubes.as_ref().map_or(Vector3::zeros(), |tubes| {
                Vector3::from_fn(|i, _| p * tubes[i].volume_m3() / rt)
            }),
            tube_outflow_kg: Vector3::zeros(),
            reservoir_pa: if fx.supply.is_some() {
                t.air.supply_pa_gauge + t.air.atmosphere_pa
            } else {
                0.0
            },
        };
        let io = IoEffects::new(file);
        // Independent streams for the sensors and the disturbance.
        Self {
            kinematics,
            body: RigidBody::new(&t.platform, &t.geometry),
            muscles,
            flow,
            valves: [[valve; 2]; 3],
            commands: [ValveCommand::Switched {
                fill: false,
                exhaust: false,
            }; 3],
            pwm_period_s: t.valve.pwm_period_s,
            on_delay_s: t.valve.on_delay_s,
            off_delay_s: t.valve.off_delay_s,
            mode: t.integration.valve_mode,
            air: t.air.clone(),
            tilt_limit_rad: t.geometry.tilt_limit_deg.to_radians(),
            disturbance: HeldSequence::new(DisturbanceTorque::new(
                &t.disturbance,
                file.seed ^ 0xD157_0000,
            )),
            transducers: Transducers::new(&t.sensors, file.seed ^ 0x5E45_0000),
            faults: FaultSchedule::new(file.faults.clone()),
            step_s: t.integration.step_s,
            method: t.integration.method,
            steps: 0,
            substeps: 0,
            rejected: 0,
            tolerance: t.integration.tolerance,
            max_steps: t.integration.max_steps(),
            next_steps: 1,
            state,
            locked: false,
            rt,
            fx,
            io,
        }
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.step_s
    }

    /// Simulated time after `n` more fixed steps, s (the same rounding as
    /// [`Plant::time_s`] will give there).
    pub fn time_after_s(&self, n: u64) -> f64 {
        self.steps.saturating_add(n) as f64 * self.step_s
    }

    /// Integration steps taken so far (with `"ros2"` and `"rk4"` one per
    /// fixed step; with `"ros2_adaptive"` each spans one or more).
    pub fn integration_steps(&self) -> u64 {
        self.substeps
    }

    /// Adaptive steps the error control rejected and retried shorter.
    pub fn rejected_steps(&self) -> u64 {
        self.rejected
    }

    /// Integration step, s.
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// Current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Replaces the state (tests and scenario set-up).
    pub fn set_state(&mut self, state: State) {
        self.state = state;
    }

    /// The plant's kinematics.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    /// The platform's rigid-body model.
    pub fn body(&self) -> &RigidBody {
        &self.body
    }

    /// The muscle models (truth, errors included).
    pub fn muscles(&self) -> &[MuscleModel; 3] {
        &self.muscles
    }

    /// Air properties.
    pub fn air(&self) -> &Air {
        &self.air
    }

    /// The fault schedule, whose overrides switch faults at run time.
    pub fn faults_mut(&mut self) -> &mut FaultSchedule {
        &mut self.faults
    }

    /// The fault schedule.
    pub fn faults(&self) -> &FaultSchedule {
        &self.faults
    }

    /// Locks the platform at its current posture (a blocked-muscle test
    /// fixture) or releases it.
    pub fn lock_platform(&mut self, locked: bool) {
        self.locked = locked;
        if locked {
            self.state.theta_dot_rad_s = Vector2::zeros();
        }
    }

    /// Sets what drives muscle `i`'s valves (`i` in 0..3; others are ignored).
    pub fn command(&mut self, i: usize, command: ValveCommand) {
        if let Some(c) = self.commands.get_mut(i) {
            *c = match command {
                ValveCommand::Duty(d) if d.is_finite() => ValveCommand::Duty(d.clamp(-1.0, 1.0)),
                ValveCommand::Duty(_) => ValveCommand::Duty(0.0),
                switched => switched,
            };
        }
    }

    /// Whether muscle `i`'s fill and exhaust valves are open now (PWM mode).
    pub fn valves_open(&self, i: usize) -> (bool, bool) {
        if let Some(v) = self.io.valves() {
            return v.lifted(i);
        }
        self.valves
            .get(i)
            .map_or((false, false), |[f, e]| (f.is_open(), e.is_open()))
    }

    /// Fraction of a PWM period a valve is open for a duty of magnitude
    /// `duty` (0..=1), switching delays included: a pulse of width w opens
    /// after the on delay and closes the off delay after it ends, and a pulse
    /// shorter than the on delay never opens the valve.
    pub fn averaged_opening(&self, duty: f64) -> f64 {
        let width = duty.abs().min(1.0) * self.pwm_period_s;
        if width <= self.on_delay_s {
            0.0
        } else {
            ((width + self.off_delay_s - self.on_delay_s) / self.pwm_period_s).min(1.0)
        }
    }

    /// Valve openings for the coming step, advancing the valves to `t_s`.
    fn openings(&mut self, t_s: f64) -> ([f64; 3], [f64; 3]) {
        let mut fill = [0.0; 3];
        let mut exhaust = [0.0; 3];
        // The pressures across the valves, for the realistic valves' delays:
        // the receiver's (or the supply's) upstream of the fill valve, the
        // tube's (or the chamber's) between the two valves.
        let valve_effects = self.io.valves().is_some();
        let supply_pa = if valve_effects {
            self.valve_supply_pa_at(t_s)
        } else {
            0.0
        };
        for i in 0..3 {
            let command = self.commands[i];
            if self.mode == ValveMode::Averaged {
                let duty = match command {
                    ValveCommand::Duty(d) => d,
                    ValveCommand::Switched {
                        fill: f,
                        exhaust: e,
                    } => f64::from(u8::from(f)) - f64::from(u8::from(e)),
                };
                let opening = self.averaged_opening(duty);
                if duty > 0.0 {
                    fill[i] = opening;
                } else if duty < 0.0 {
                    exhaust[i] = opening;
                }
                continue;
            }
            let (f, e) = match command {
                ValveCommand::Switched { fill, exhaust } => (fill, exhaust),
                ValveCommand::Duty(d) => {
                    // The plant's own carrier: the pulse starts each period.
                    let phase = (t_s / self.pwm_period_s).fract() * self.pwm_period_s;
                    let on = phase < d.abs() * self.pwm_period_s;
                    (on && d > 0.0, on && d < 0.0)
                }
            };
            let p = if valve_effects {
                self.valve_port_pa(i)
            } else {
                self.state.pressure_pa[i]
            };
            let dp = [supply_pa - p, p - self.air.atmosphere_pa];
            if let Some((fo, eo)) = self.io.command(i, f, e, t_s, self.step_s, dp) {
                (fill[i], exhaust[i]) = (fo, eo);
                continue;
            }
            let [fv, ev] = &mut self.valves[i];
            fv.command(f, t_s);
            ev.command(e, t_s);
            fill[i] = f64::from(u8::from(fv.update(t_s)));
            exhaust[i] = f64::from(u8::from(ev.update(t_s)));
        }
        (fill, exhaust)
    }

    /// Torque of the joint's mechanical stop, N·m (zero inside the tilt limit).
    fn stop_torque(&self, theta: &Vector2<f64>, theta_dot: &Vector2<f64>) -> Vector2<f64> {
        Vector2::from_fn(|k, _| {
            let excess = theta[k].abs() - self.tilt_limit_rad;
            if excess > 0.0 {
                -theta[k].signum() * STOP_STIFFNESS_N_M_RAD * excess
                    - STOP_DAMPING_N_M_S_RAD * theta_dot[k]
            } else {
                0.0
            }
        })
    }

    /// State derivative and the outputs computed on the way.
    fn derivative(&self, s: &State, u: &StepInputs) -> (State, Outputs) {
        self.derivative_with(s, u, None)
    }

    /// [`Plant::derivative`], and with `stiff` the stiff part of the
    /// dynamics, which the ROS2 step treats implicitly: without LuGre the
    /// tanh friction's share of ∂θ̈/∂θ̇, `−M⁻¹ Jᵀ diag(∂F_f/∂ẋ) J` (muscles in
    /// tension only); with LuGre the Jacobian over θ̇ and the bristles; with
    /// tubing each line's `∂q/∂m_tube`.
    fn derivative_with(
        &self,
        s: &State,
        u: &StepInputs,
        stiff: Option<&mut Stiffness>,
    ) -> (State, Outputs) {
        self.derivative_trig(s, &AngleTrig::new(&s.theta_rad), u, stiff)
    }

    /// [`Plant::derivative_with`] with the sines and cosines of `s.theta_rad` given.
    fn derivative_trig(
        &self,
        s: &State,
        trig: &AngleTrig,
        u: &StepInputs,
        stiff: Option<&mut Stiffness>,
    ) -> (State, Outputs) {
        let trig = *trig;
        let fx = &self.fx;
        let (x, j) = self.kinematics.contractions_and_jacobian_trig(&trig);
        let x_dot = j * s.theta_dot_rad_s;
        let atm = self.air.atmosphere_pa;
        let mut tension = Vector3::zeros();
        let mut slope = Vector3::zeros();
        let mut mass_flow = Vector3::zeros();
        let mut p_dot = Vector3::zeros();
        // The effects' rates and partials (stay zero while they are off).
        let mut bristle_dot = Vector3::zeros();
        let mut dforce_dz = Vector3::zeros();
        let mut dzdot_dv = Vector3::zeros();
        let mut dzdot_dz = Vector3::zeros();
        let mut tube_dot = Vector3::zeros();
        let mut outflow = Vector3::zeros();
        let mut tube_slope = Vector3::zeros();
        let mut draw_kg_s = 0.0;
        let supply_pa = if fx.supply.is_some() {
            s.reservoir_pa
        } else {
            u.supply_pa
        };
        let want_slopes = stiff.is_some();
        for i in 0..3 {
            let m = &self.muscles[i];
            let p = s.pressure_pa[i];
            let p_gauge = p - atm;
            let p_force = match &fx.hysteresis {
                Some(h) => p_gauge + h.held_offset_pa(i),
                None => p_gauge,
            };
            let force = match &fx.force_table {
                Some(t) => t.force_n(i, x[i], p_force),
                None => m.static_force_n(x[i], p_force),
            };
            if let Some((contact, _)) = &fx.lugre {
                if want_slopes {
                    let e = contact.eval(x_dot[i], s.bristle_m[i], p_gauge);
                    bristle_dot[i] = e.z_dot;
                    dzdot_dv[i] = e.dzdot_dv;
                    dzdot_dz[i] = e.dzdot_dz;
                    let t = force - e.force;
                    if t > 0.0 {
                        tension[i] = t;
                        slope[i] = e.dforce_dv;
                        dforce_dz[i] = e.dforce_dz;
                    }
                } else {
                    let (friction, z_dot) =
                        contact.force_and_rate(x_dot[i], s.bristle_m[i], p_gauge);
                    bristle_dot[i] = z_dot;
                    tension[i] = (force - friction).max(0.0);
                }
            } else if want_slopes {
                let (friction, friction_slope) = m.friction_and_slope(x_dot[i], p_gauge);
                let t = force - friction;
                if t > 0.0 {
                    tension[i] = t;
                    slope[i] = friction_slope;
                }
            } else {
                tension[i] = (force - m.friction_n(x_dot[i], p_gauge)).max(0.0);
            }
            // The valves work on the tube with tubing, else on the chamber.
            let p_valve = match &fx.tubes {
                Some(tubes) => s.tube_mass_kg[i] * self.rt * tubes[i].inv_volume_m3(),
                None => p,
            };
            // A closed valve passes nothing: skip its flow (two square roots).
            let q_fill = if u.fill[i] == 0.0 {
                0.0
            } else {
                u.fill[i]
                    * self.flow[i].mass_flow_with_exponent(
                        supply_pa,
                        p_valve,
                        self.air.temperature_k,
                        self.io.subsonic_exponent(),
                    )
            };
            let q_exhaust = if u.exhaust[i] == 0.0 {
                0.0
            } else {
                u.exhaust[i]
                    * self.flow[i].mass_flow_with_exponent(
                        p_valve,
                        atm,
                        self.air.temperature_k,
                        self.io.subsonic_exponent(),
                    )
            };
            draw_kg_s += q_fill;
            // The valves' net flow into the volume behind them, with the
            // closed seats' leakage where the plant file has one.
            let mut valve_net = q_fill - q_exhaust;
            if let Some(leak) = self.io.seat_leak_kg_s(supply_pa, p_valve, atm) {
                valve_net += leak;
            }
            mass_flow[i] = match &fx.tubes {
                Some(tubes) => {
                    let line = tubes[i].restriction(p_valve, p, self.rt);
                    tube_dot[i] = valve_net - line.flow_kg_s;
                    outflow[i] = line.flow_kg_s;
                    tube_slope[i] = line.slope_kg_s_pa * self.rt * tubes[i].inv_volume_m3();
                    u.arriving_kg_s[i]
                }
                None => valve_net,
            };
            let v_dot = m.volume_slope_m2(x[i]) * x_dot[i];
            p_dot[i] = self.air.polytropic_index / m.volume_m3(x[i])
                * (self.rt * mass_flow[i] - p * v_dot);
        }
        let theta_dot = &s.theta_dot_rad_s;
        let mut joint_bristle_dot = Vector2::zeros();
        let mut joint_torque = Vector2::zeros();
        let mut joint = [None; 2];
        if let Some((_, contact)) = &fx.lugre {
            for k in 0..2 {
                if want_slopes {
                    let e = contact.eval(theta_dot[k], s.joint_bristle_rad[k], 0.0);
                    joint_bristle_dot[k] = e.z_dot;
                    joint_torque[k] = e.force;
                    joint[k] = Some(e);
                } else {
                    let (torque, z_dot) =
                        contact.force_and_rate(theta_dot[k], s.joint_bristle_rad[k], 0.0);
                    joint_bristle_dot[k] = z_dot;
                    joint_torque[k] = torque;
                }
            }
        }
        let theta_ddot = if self.locked {
            Vector2::zeros()
        } else {
            let terms = self.body.terms_trig(&trig, theta_dot);
            let mut torque =
                j.transpose() * tension - terms.coriolis_torque - terms.gravity - u.disturbance_n_m
                    + self.stop_torque(&s.theta_rad, theta_dot);
            if fx.lugre.is_some() {
                torque -= joint_torque;
            }
            // M is symmetric positive definite for any θ (det = Ixx·(Iyy cos²θx
            // + Izz sin²θx) > 0 for principal moments), so the inverse exists.
            let inverse = terms
                .mass_matrix
                .try_inverse()
                .unwrap_or_else(Matrix2::zeros);
            if let Some(d) = stiff {
                d.damping = -(inverse * j.transpose() * Matrix3::from_diagonal(&slope) * j);
                d.tube = tube_slope;
                if fx.lugre.is_some() {
                    d.lugre = self.lugre_jacobian(
                        &inverse,
                        &j,
                        &d.damping,
                        [&dforce_dz, &dzdot_dv, &dzdot_dz],
                        &joint,
                    );
                }
            }
            inverse * torque
        };
        let reservoir_dot = match &fx.supply {
            Some(supply) => {
                supply.pressure_rate_pa_s(u.supply_pa, s.reservoir_pa, draw_kg_s, self.rt)
            }
            None => 0.0,
        };
        let derivative = State {
            theta_rad: *theta_dot,
            theta_dot_rad_s: theta_ddot,
            pressure_pa: p_dot,
            air_mass_kg: mass_flow,
            bristle_m: bristle_dot,
            joint_bristle_rad: joint_bristle_dot,
            tube_mass_kg: tube_dot,
            tube_outflow_kg: outflow,
            reservoir_pa: reservoir_dot,
        };
        let outputs = Outputs {
            contraction_m: x,
            contraction_rate_m_s: x_dot,
            tension_n: tension,
            mass_flow_kg_s: mass_flow,
        };
        (derivative, outputs)
    }

    /// The LuGre Jacobian over (θ̇x, θ̇y, three muscle bristles, two joint
    /// bristles), given M⁻¹, J, the muscles' share of ∂θ̈/∂θ̇ and the
    /// contacts' partials (a slack muscle's ∂F/∂z is zero).
    fn lugre_jacobian(
        &self,
        inverse: &Matrix2<f64>,
        j: &Matrix3x2<f64>,
        damping: &Matrix2<f64>,
        [dforce_dz, dzdot_dv, dzdot_dz]: [&Vector3<f64>; 3],
        joint: &[Option<crate::lugre::Eval>; 2],
    ) -> LuGreJacobian {
        let mut a = LuGreJacobian::zeros();
        let mut joint_dz = Vector2::zeros();
        let mut joint_dv = Vector2::zeros();
        for (k, e) in joint.iter().enumerate() {
            if let Some(e) = e {
                joint_dv[k] = e.dforce_dv;
                joint_dz[k] = e.dforce_dz;
                a.zv_joint[k] = e.dzdot_dv;
                a.zz[3 + k] = e.dzdot_dz;
            }
        }
        // −M⁻¹ Jᵀ diag(∂F/∂z), −M⁻¹ diag(∂τ_j/∂θ̇), −M⁻¹ diag(∂τ_j/∂z):
        // with a diagonal factor each entry is one product.
        let inverse_jt = inverse * j.transpose();
        for r in 0..2 {
            for c in 0..2 {
                a.vv[(r, c)] = damping[(r, c)] - inverse[(r, c)] * joint_dv[c];
                a.vz[(r, 3 + c)] = -(inverse[(r, c)] * joint_dz[c]);
            }
            for i in 0..3 {
                a.vz[(r, i)] = -(inverse_jt[(r, i)] * dforce_dz[i]);
            }
        }
        for i in 0..3 {
            for c in 0..2 {
                a.zv_muscle[(i, c)] = dzdot_dv[i] * j[(i, c)];
            }
            a.zz[i] = dzdot_dz[i];
        }
        a
    }

    /// Outputs at the current state (contractions, tensions, flows at the current openings).
    pub fn outputs(&self) -> Outputs {
        let (mut fill, mut exhaust) = (
            self.valves.map(|[f, _]| f64::from(u8::from(f.is_open()))),
            self.valves.map(|[_, e]| f64::from(u8::from(e.is_open()))),
        );
        if let Some(v) = self.io.valves() {
            for i in 0..3 {
                (fill[i], exhaust[i]) = v.openings_now(i);
            }
        }
        let u = StepInputs {
            fill,
            exhaust,
            supply_pa: self.supply_pa(self.time_s()),
            disturbance_n_m: self.disturbance.peek(self.time_s()),
            arriving_kg_s: self.arriving_kg_s(),
        };
        self.derivative(&self.state, &u).1
    }

    /// With tubing, the flow each line delivers to its chamber over the coming step, kg/s.
    fn arriving_kg_s(&self) -> [f64; 3] {
        match &self.fx.tubes {
            Some(tubes) => [0, 1, 2].map(|i| tubes[i].arriving_kg_s()),
            None => [0.0; 3],
        }
    }

    /// With tubing, the pressure in each muscle's tube, Pa absolute.
    pub fn tube_pressure_pa(&self) -> Option<Vector3<f64>> {
        self.fx.tubes.as_ref().map(|tubes| {
            Vector3::from_fn(|i, _| self.state.tube_mass_kg[i] * self.rt / tubes[i].volume_m3())
        })
    }

    /// With tubing, the air in transit in each line, kg.
    pub fn line_air_kg(&self) -> Option<Vector3<f64>> {
        self.fx
            .tubes
            .as_ref()
            .map(|tubes| Vector3::from_fn(|i, _| tubes[i].in_transit_kg(self.step_s)))
    }

    /// The pressure the fill valves draw from, Pa absolute: the receiver's
    /// with `[truth.supply]`, else the (fault-scheduled) supply.
    pub fn valve_supply_pa(&self) -> f64 {
        self.valve_supply_pa_at(self.time_s())
    }

    /// [`Plant::valve_supply_pa`] with the supply's fault schedule read at `t_s`.
    fn valve_supply_pa_at(&self, t_s: f64) -> f64 {
        if self.fx.supply.is_some() {
            self.state.reservoir_pa
        } else {
            self.supply_pa(t_s)
        }
    }

    /// The pressure between muscle `i`'s fill and exhaust valves, Pa
    /// absolute: its tube's at the valve end with `[truth.tubing]`, else
    /// its chamber's.
    pub fn valve_port_pa(&self, i: usize) -> f64 {
        let chamber_pa = self.state.pressure_pa.get(i).copied().unwrap_or(0.0);
        match &self.fx.tubes {
            Some(tubes) => tubes.get(i).map_or(chamber_pa, |t| {
                self.state.tube_mass_kg[i] * self.rt * t.inv_volume_m3()
            }),
            None => chamber_pa,
        }
    }

    /// With `[truth.hysteresis]`, the gauge pressure muscle `i`'s force law
    /// sees at its current pressure.
    pub fn hysteresis_pressure_pa(&self, i: usize) -> Option<f64> {
        let p = self.state.pressure_pa.get(i)? - self.air.atmosphere_pa;
        self.fx.hysteresis.as_ref().map(|h| h.effective_pa(i, p))
    }

    fn supply_pa(&self, t_s: f64) -> f64 {
        self.faults
            .plant(t_s, self.air.supply_pa_gauge)
            .supply_pa_gauge
            + self.air.atmosphere_pa
    }

    /// Advances one fixed step of the plant file's method.
    pub fn step(&mut self) {
        let t = self.time_s();
        let (fill, exhaust) = self.openings(t);
        let u = StepInputs {
            fill,
            exhaust,
            supply_pa: self.supply_pa(t),
            disturbance_n_m: self.disturbance.at(t),
            arriving_kg_s: self.arriving_kg_s(),
        };
        let h = self.step_s;
        let y = self.state.to_vector();
        let next = match self.method {
            Method::Rk4 => {
                let f = |y: &Vector22| self.derivative(&State::from_vector(y), &u).0.to_vector();
                let k1 = f(&y);
                let k2 = f(&(y + k1 * (0.5 * h)));
                let k3 = f(&(y + k2 * (0.5 * h)));
                let k4 = f(&(y + k3 * h));
                y + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
            }
            Method::Ros2 | Method::Ros2Adaptive => {
                let (k1, k2) = self.ros2_stages(&y, &u, &u, h);
                y + (k1 * 3.0 + k2) * (0.5 * h)
            }
        };
        self.state = State::from_vector(&next);
        self.steps += 1;
        self.substeps += 1;
        self.after_step(h, 1);
    }

    /// Updates what lives outside the integrator from the step's end state,
    /// for a step of `h` spanning `k` fixed steps: the hysteresis anchors,
    /// and the lines' delay (the step's mean outflow enters it for each of
    /// the `k` fixed steps; the accumulator restarts).
    fn after_step(&mut self, h: f64, k: usize) {
        if let Some(hyst) = &mut self.fx.hysteresis {
            for i in 0..3 {
                hyst.update(i, self.state.pressure_pa[i] - self.air.atmosphere_pa);
            }
        }
        if let Some(tubes) = &mut self.fx.tubes {
            for (i, tube) in tubes.iter_mut().enumerate() {
                if k == 1 {
                    tube.departed(self.state.tube_outflow_kg[i] / h);
                } else {
                    tube.departed_over(self.state.tube_outflow_kg[i] / h, k);
                }
            }
            self.state.tube_outflow_kg = Vector3::zeros();
        }
    }

    /// Advances `n` fixed steps. With `"ros2"` and `"rk4"` that is `n`
    /// calls of [`Plant::step`]; with `"ros2_adaptive"` the error control
    /// takes as few steps as its tolerance allows, each a whole number of
    /// fixed steps and none across a change of the plant's inputs.
    pub fn advance_steps(&mut self, n: u64) {
        if self.method != Method::Ros2Adaptive {
            for _ in 0..n {
                self.step();
            }
            return;
        }
        let mut left = n;
        while left > 0 {
            left -= self.adaptive_step(left).clamp(1, left);
        }
    }

    /// The smallest `j` in `1..=cap` whose time `time_after_s(j)` has
    /// `reached`, or `cap` (`reached` must hold from some time on;
    /// `estimate_s` is where to start looking).
    fn steps_until(&self, estimate_s: f64, reached: impl Fn(f64) -> bool, cap: u64) -> u64 {
        let guess = ((estimate_s - self.time_s()) / self.step_s).ceil();
        // NaN and negative guesses give 0, huge ones saturate.
        let mut j = (guess as u64).clamp(1, cap.max(1));
        while j > 1 && reached(self.time_after_s(j - 1)) {
            j -= 1;
        }
        while j < cap && !reached(self.time_after_s(j)) {
            j += 1;
        }
        j
    }

    /// How many fixed steps (1..=cap) the inputs of the coming step hold
    /// for, once [`Plant::openings`] has brought the valves to now: the
    /// valves' next switching or poppet force change, the disturbance's
    /// next window, the next supply fault, and with tubing the shortest
    /// line delay (what arrives over the step must have left already).
    /// With valve effects a poppet's lift is linear in time between its
    /// bends (force changes, travel ends), and the span ends at the next
    /// bend; a bend inside the first fixed step makes it that one step,
    /// with the fixed step's mean lift. Where an input changes within every
    /// fixed step (the plant's own PWM carrier) it is one. Returns the span
    /// and whether the step evaluates the lifts at its stages' times (else
    /// the openings hold over it).
    fn steps_inputs_hold(&self, cap: u64) -> (u64, bool) {
        let t = self.time_s();
        let mut cap = cap.max(1);
        let mut linear = false;
        if self.mode == ValveMode::Pwm {
            if self
                .commands
                .iter()
                .any(|c| matches!(c, ValveCommand::Duty(_)))
            {
                return (1, false);
            }
            if let Some(v) = self.io.valves() {
                linear = true;
                for valve in v.valves().iter().flatten() {
                    if let Some(at) = valve.next_bend_s() {
                        if at < self.time_after_s(1) {
                            return (1, false);
                        }
                        // Every fixed step of the span ends by `at`.
                        let after = self.steps_until(at, |tj| tj > at, cap.saturating_add(1));
                        cap = cap.min(after.saturating_sub(1).max(1));
                    }
                }
            } else {
                for valve in self.valves.iter().flatten() {
                    if let Some(at) = valve.switch_at_s() {
                        cap = cap.min(self.steps_until(at, |tj| tj >= at, cap));
                    }
                }
            }
        }
        if let Some(tubes) = &self.fx.tubes {
            for tube in tubes {
                cap = cap.min(tube.delay_steps() as u64);
            }
        }
        let window = (t / HOLD_S).floor();
        cap = cap.min(self.steps_until(
            (window + 1.0) * HOLD_S,
            |tj| (tj / HOLD_S).floor() != window,
            cap,
        ));
        if let Some(at) = self.faults.next_supply_step_s(t) {
            cap = cap.min(self.steps_until(at, |tj| tj >= at, cap));
        }
        (cap.max(1), linear)
    }

    /// With valve effects, each muscle's fill and exhaust lift at `t_s`
    /// (the valves advanced to now or earlier; nothing advances).
    fn lifts_at(&self, t_s: f64) -> ([f64; 3], [f64; 3]) {
        let mut fill = [0.0; 3];
        let mut exhaust = [0.0; 3];
        if let Some(v) = self.io.valves() {
            // A poppet at rest with nothing pending keeps its lift.
            let at = |valve: &crate::valve_dynamics::PoppetValve| match valve.next_bend_s() {
                Some(_) => valve.lift_at(t_s),
                None => valve.lift(),
            };
            for (i, [f, e]) in v.valves().iter().enumerate() {
                fill[i] = at(f);
                exhaust[i] = at(e);
            }
        }
        (fill, exhaust)
    }

    /// One error-controlled step of at most `left` fixed steps; returns how
    /// many it took. The embedded solution is ROS2's first stage, the
    /// linearly implicit Euler step `y + h k1`; their difference
    /// `h (k1 + k2) / 2` estimates the first-order solution's local error,
    /// which the step keeps within the tolerance (the second-order result
    /// is kept, as usual). A step over the error is retried shorter, down to
    /// one fixed step, which is taken whatever its error (as `"ros2"` would).
    fn adaptive_step(&mut self, left: u64) -> u64 {
        let t = self.time_s();
        let (mut fill, mut exhaust) = self.openings(t);
        let supply_pa = self.supply_pa(t);
        let disturbance_n_m = self.disturbance.at(t);
        let (cap, linear) = self.steps_inputs_hold(left.min(self.max_steps));
        if linear {
            (fill, exhaust) = self.lifts_at(t);
        }
        let proposed = self.next_steps.clamp(1, self.max_steps);
        let capped = cap < proposed;
        let mut k = proposed.min(cap);
        let y = self.state.to_vector();
        loop {
            let u = StepInputs {
                fill,
                exhaust,
                supply_pa,
                disturbance_n_m,
                arriving_kg_s: self.arriving_mean_kg_s(k as usize),
            };
            let h = k as f64 * self.step_s;
            // The second stage sees the lifts at the step's end.
            let mut u1 = u;
            if linear {
                (u1.fill, u1.exhaust) = self.lifts_at(self.time_after_s(k));
            }
            let (k1, k2) = self.ros2_stages(&y, &u, &u1, h);
            let next = y + (k1 * 3.0 + k2) * (0.5 * h);
            let err = self.error_norm(&y, &next, &((k1 + k2) * (0.5 * h)));
            // Hairer's controller for an error of order 2 in h: ratio
            // 0.9 err^(-1/2), between 0.2 and 5.
            let ratio = if err > 0.0 {
                (0.9 / err.sqrt()).clamp(0.2, 5.0)
            } else {
                5.0
            };
            if err <= 1.0 || k == 1 {
                self.state = State::from_vector(&next);
                self.steps += k;
                self.substeps += 1;
                self.after_step(h, k as usize);
                let grown = ((k as f64 * ratio) as u64).clamp(1, self.max_steps);
                self.next_steps = if capped {
                    // The inputs, not the error, cut this step short: keep
                    // the proposal unless the error says it is too long.
                    let scaled = ((proposed as f64 * ratio) as u64).max(1);
                    proposed.min(scaled.max(grown))
                } else {
                    grown
                };
                return k;
            }
            self.rejected += 1;
            k = ((k as f64 * ratio) as u64).clamp(1, k - 1);
        }
    }

    /// The error estimate's largest component against the tolerance:
    /// `|e_i| / (tol · max(|y_i|, |y⁺_i|, s_i))`, with `s_i` each state's
    /// reference scale ([`ERROR_SCALE`]). NaN counts as too large.
    fn error_norm(&self, y: &Vector22, next: &Vector22, err: &Vector22) -> f64 {
        let mut worst = 0.0_f64;
        for i in 0..22 {
            let scale = y[i].abs().max(next[i].abs()).max(ERROR_SCALE[i]) * self.tolerance;
            let e = err[i].abs() / scale;
            if e.is_nan() {
                return f64::INFINITY;
            }
            worst = worst.max(e);
        }
        worst
    }

    /// With tubing, the mean flow each line delivers to its chamber over the coming `k` fixed steps, kg/s.
    fn arriving_mean_kg_s(&self, k: usize) -> [f64; 3] {
        match &self.fx.tubes {
            Some(tubes) => [0, 1, 2].map(|i| tubes[i].arriving_mean_kg_s(k)),
            None => [0.0; 3],
        }
    }

    /// One ROS2 step (Verwer, Spee, Blom, Hundsdorfer 1999), γ = 1 + 1/√2:
    /// `W k1 = f(y)`, `W k2 = f(y + h k1) − 2 k1`, `y⁺ = y + h (3 k1 + k2)/2`,
    /// with `W = I − γ h A`. A W-method keeps its order for any A; here A is
    /// the friction's damping of θ̇ (the only block where the default plant
    /// is stiff), so W is the identity but for a 2×2 block on θ̇. With LuGre
    /// the block grows to θ̇ and the bristles (7×7); with tubing each line
    /// adds a 2×2 block on its tube mass and outflow, whose inverse keeps
    /// their sum (the air) exact.
    /// Returns the stages k1 and k2; the second stage's derivative is taken
    /// with the inputs `u1` (the same as `u` but where they change linearly
    /// over the step, the poppets' lifts at its end).
    fn ros2_stages(
        &self,
        y: &Vector22,
        u: &StepInputs,
        u1: &StepInputs,
        h: f64,
    ) -> (Vector22, Vector22) {
        const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;
        let mut a = Stiffness::zeros();
        let s0 = State::from_vector(y);
        let trig0 = AngleTrig::new(&s0.theta_rad);
        let f0 = self
            .derivative_trig(&s0, &trig0, u, Some(&mut a))
            .0
            .to_vector();
        // I − γhA is invertible for the damping's A (its eigenvalues are ≤ 0);
        // if rounding ever made it singular, the step falls back to explicit.
        let w_inv = (Matrix2::identity() - a.damping * (GAMMA * h))
            .try_inverse()
            .unwrap_or_else(Matrix2::identity);
        let w_lugre = self
            .fx
            .lugre
            .as_ref()
            .map(|_| LuGreSolve::new(&a.lugre, GAMMA * h));
        let tube_gamma = a.tube * (GAMMA * h);
        let tubes = self.fx.tubes.is_some();
        let solve = |mut v: Vector22| {
            match &w_lugre {
                Some(w) => {
                    let rate = Vector2::new(v[2], v[3]);
                    let bristles = v.fixed_rows::<5>(10).into_owned();
                    let (rate, bristles) = w.solve(&rate, &bristles);
                    v.fixed_rows_mut::<2>(2).copy_from(&rate);
                    v.fixed_rows_mut::<5>(10).copy_from(&bristles);
                }
                None => {
                    let rate: Vector2<f64> = w_inv * v.fixed_rows::<2>(2);
                    v.fixed_rows_mut::<2>(2).copy_from(&rate);
                }
            }
            if tubes {
                for i in 0..3 {
                    let g = tube_gamma[i];
                    let mass = v[15 + i] / (1.0 + g);
                    v[15 + i] = mass;
                    v[18 + i] += g * mass;
                }
            }
            v
        };
        let k1 = solve(f0);
        let s1 = State::from_vector(&(y + k1 * h));
        // The second stage's angles are the first's turned by h θ̇.
        let trig1 = trig0.turned(&s0.theta_rad, &(s1.theta_rad - s0.theta_rad));
        let f1 = self.derivative_trig(&s1, &trig1, u1, None).0.to_vector();
        let k2 = solve(f1 - k1 * 2.0);
        (k1, k2)
    }

    /// Advances by `duration_s`, rounded to whole fixed steps.
    pub fn advance(&mut self, duration_s: f64) {
        let n = (duration_s / self.step_s).round().max(0.0) as u64;
        self.advance_steps(n);
    }

    /// What the six transducers read now with one conversion each (draws their noise).
    pub fn read_sensors(&mut self) -> [Reading; 3] {
        self.read_sensors_oversampled([1; 3])
    }

    /// What the six transducers read now, muscle `i`'s as the mean of
    /// `conversions[i]` conversions (an oversampling ADC; each conversion
    /// has its own noise and is quantised after it, and the mean is drawn
    /// as `[truth.sensors] oversampling` says: from its distribution by
    /// default, conversion by conversion with `"conversions"`).
    pub fn read_sensors_oversampled(&mut self, conversions: [u16; 3]) -> [Reading; 3] {
        let t = self.time_s();
        let x = self.kinematics.contractions(&self.state.theta_rad);
        let offsets = self
            .faults
            .plant(t, self.air.supply_pa_gauge)
            .length_offset_m;
        let p = self.state.pressure_pa.map(|p| p - self.air.atmosphere_pa);
        if !self.io.ideal_transducers() {
            return self.io.read(
                &mut self.transducers,
                t,
                [x[0], x[1], x[2]],
                offsets,
                [p[0], p[1], p[2]],
                conversions,
            );
        }
        self.transducers.read_oversampled(
            [x[0], x[1], x[2]],
            offsets,
            [p[0], p[1], p[2]],
            conversions,
        )
    }
}
