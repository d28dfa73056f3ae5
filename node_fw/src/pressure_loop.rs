//! The node's pressure loop: the paper's Step 2–3, (51)–(57) and (61), with the actuator estimator.
//!
//! Each tick, with z3 = p − p_d (p_d interpolated between setpoints with
//! ṗ_dc), the desired mean flow is
//!
//! q_md = f̂_p⁻¹ (−(f_tᵀz2)ᵢ − ĝ_p − d̂_p0 + ṗ_dc − d̂c2 − K3 z3 − K3s tanh(z3/ε3))
//!
//! — (52) with the fast adaptation d̂c2 of (55) and the robust term (57);
//! f̂_p, ĝ_p and d̂_p0 come from the estimator's β̂_p — and the duty is
//! u = K̂_q(p)⁻¹ q_md (61). d̂c2 is not integrated while the duty is
//! saturated in the direction z3 asks for (anti-windup). K3s multiplies a pressure rate (Pa/s), so it
//! is divided by f̂_p like the other terms. The coupling term (f_tᵀz2)ᵢ
//! arrives from the host in m³/s and enters as that number of Pa/s: the
//! unit weighting of the paper's V3 = V2 + ½ z3ᵀz3.

use crate::config::{ChamberModel, LoopGains, NodeConfig};
use crate::estimator::{ActuatorEstimator, Regressor};
use crate::flow;

/// The setpoint the loop follows, as received.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActiveSetpoint {
    /// p_d at reception, Pa gauge.
    pub p_d_pa: f32,
    /// ṗ_dc, Pa/s.
    pub p_dot_dc_pa_s: f32,
    /// (f_tᵀ z2) of this muscle, m³/s.
    pub coupling_m3_s: f32,
    /// When it was received, µs.
    pub received_us: u64,
}

/// What one tick computed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopOutput {
    /// Duty for the PWM, −1..=1.
    pub duty: f32,
    /// The duty was clamped at ±1.
    pub saturated: bool,
    /// The interpolated, clamped p_d, Pa gauge.
    pub p_d_pa: f32,
    /// z3 = p − p_d, Pa.
    pub z3_pa: f32,
    /// ẋ estimate, m/s.
    pub x_dot_m_s: f32,
}

/// Second-order differentiator of the contraction: ẍ_f = ω²(x − x_f) − 2ω ẋ_f.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityFilter {
    omega_rad_s: f32,
    x_f: f32,
    v_f: f32,
    started: bool,
}

impl VelocityFilter {
    /// A critically damped differentiator of corner `omega_rad_s`.
    pub fn new(omega_rad_s: f32) -> Self {
        Self {
            omega_rad_s,
            x_f: 0.0,
            v_f: 0.0,
            started: false,
        }
    }

    /// Feeds one sample taken `dt_s` after the previous one; returns ẋ, m/s.
    pub fn update(&mut self, dt_s: f32, x_m: f32) -> f32 {
        if !self.started {
            self.x_f = x_m;
            self.started = true;
            return 0.0;
        }
        let w = self.omega_rad_s;
        // Semi-implicit Euler: stable for ω dt < 1.
        self.v_f += dt_s * (w * w * (x_m - self.x_f) - 2.0 * w * self.v_f);
        self.x_f += dt_s * self.v_f;
        self.v_f
    }
}

/// The pressure loop of one muscle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PressureLoop {
    gains: LoopGains,
    chamber: ChamberModel,
    max_pressure_pa: f32,
    nominal_dt_s: f32,
    dc2_pa_s: f32,
    estimator: ActuatorEstimator,
    velocity: VelocityFilter,
    last_us: Option<u64>,
    window: Window,
}

/// Pressure and p_d summed over the ticks since the last per-period step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Window {
    p_sum: f32,
    p_d_sum: f32,
    dt_sum: f32,
    ticks: u32,
}

impl PressureLoop {
    /// A loop at rest with the node's configuration.
    pub fn new(config: &NodeConfig) -> Self {
        Self {
            gains: config.gains,
            chamber: config.chamber,
            max_pressure_pa: config.limits.max_pressure_pa_gauge,
            nominal_dt_s: config.control_period_us as f32 * 1e-6,
            dc2_pa_s: 0.0,
            estimator: ActuatorEstimator::new(config.estimator),
            velocity: VelocityFilter::new(config.velocity_filter_rad_s),
            last_us: None,
            window: Window::default(),
        }
    }

    /// New gains, used from the next step.
    pub fn set_gains(&mut self, gains: LoopGains) {
        self.gains = gains;
    }

    /// d̂c2, Pa/s.
    pub fn dc2_pa_s(&self) -> f32 {
        self.dc2_pa_s
    }

    /// The actuator estimator.
    pub fn estimator(&self) -> &ActuatorEstimator {
        &self.estimator
    }

    /// Clears the fast adaptation and the period's sums (when the loop is
    /// not in charge of the valves).
    pub fn reset_adaptation(&mut self) {
        self.dc2_pa_s = 0.0;
        self.window = Window::default();
    }

    /// Tracks the measurements while the loop is not driving the valves, so
    /// the estimator and the velocity filter are warm when it takes over.
    pub fn observe(&mut self, now_us: u64, p_pa: f32, x_m: f32, applied_duty: f32) -> f32 {
        self.observe_dt(now_us, p_pa, x_m, applied_duty).0
    }

    /// [`PressureLoop::observe`], also returning the time since the last tick, s.
    fn observe_dt(&mut self, now_us: u64, p_pa: f32, x_m: f32, applied_duty: f32) -> (f32, f32) {
        let dt = self.dt(now_us);
        let x_dot = self.velocity.update(dt, x_m);
        let regressor = Regressor {
            flow_term_pa_s: self.chamber.f_p(x_m)
                * flow::averaged_flow(&self.chamber, p_pa, applied_duty),
            volume_term_pa_s: self.chamber.g_p(x_m, x_dot, p_pa),
        };
        self.estimator.update(dt, p_pa, regressor);
        (x_dot, dt)
    }

    fn dt(&mut self, now_us: u64) -> f32 {
        let dt = match self.last_us {
            Some(last) => now_us.saturating_sub(last) as f32 * 1e-6,
            None => self.nominal_dt_s,
        };
        self.last_us = Some(now_us);
        dt.min(0.1)
    }

    /// p_d at `now_us`: the setpoint carried forward along ṗ_dc, kept within
    /// [atmosphere, the pressure limit] (the safety invariant).
    fn p_d_at(&self, now_us: u64, setpoint: &ActiveSetpoint) -> f32 {
        let since_s = now_us.saturating_sub(setpoint.received_us) as f32 * 1e-6;
        (setpoint.p_d_pa + setpoint.p_dot_dc_pa_s * since_s).clamp(0.0, self.max_pressure_pa)
    }

    /// One tick: measured gauge pressure and contraction, the setpoint in
    /// force, and the duty applied since the last tick (for the estimator).
    pub fn step(
        &mut self,
        now_us: u64,
        p_pa: f32,
        x_m: f32,
        setpoint: &ActiveSetpoint,
        applied_duty: f32,
    ) -> LoopOutput {
        let (x_dot, dt) = self.observe_dt(now_us, p_pa, x_m, applied_duty);
        let p_d = self.p_d_at(now_us, setpoint);
        self.window = Window::default();
        self.control(p_pa, p_d, x_m, x_dot, dt, setpoint)
    }

    /// A tick of the per-period duty that is not the period's last: the
    /// estimator and the velocity filter follow the reading, the pressure
    /// and p_d join the period's sums. Returns p_d, Pa gauge.
    pub fn accumulate(
        &mut self,
        now_us: u64,
        p_pa: f32,
        x_m: f32,
        setpoint: &ActiveSetpoint,
        applied_duty: f32,
    ) -> f32 {
        self.observe_into_window(now_us, p_pa, x_m, setpoint, applied_duty)
            .1
    }

    /// The period's last tick of the per-period duty: the duty from the
    /// pressure and p_d averaged over the period's ticks (this one
    /// included), d̂c2 integrated over the period. The sums start again.
    pub fn step_averaged(
        &mut self,
        now_us: u64,
        p_pa: f32,
        x_m: f32,
        setpoint: &ActiveSetpoint,
        applied_duty: f32,
    ) -> LoopOutput {
        let (x_dot, _) = self.observe_into_window(now_us, p_pa, x_m, setpoint, applied_duty);
        let w = core::mem::take(&mut self.window);
        let n = w.ticks.max(1) as f32;
        self.control(w.p_sum / n, w.p_d_sum / n, x_m, x_dot, w.dt_sum, setpoint)
    }

    /// A tick of the per-period duty: the estimator and the velocity filter
    /// follow the reading, the pressure and p_d join the period's sums.
    /// Returns ẋ and p_d.
    fn observe_into_window(
        &mut self,
        now_us: u64,
        p_pa: f32,
        x_m: f32,
        setpoint: &ActiveSetpoint,
        applied_duty: f32,
    ) -> (f32, f32) {
        let (x_dot, dt) = self.observe_dt(now_us, p_pa, x_m, applied_duty);
        let p_d = self.p_d_at(now_us, setpoint);
        self.add_to_window(p_pa, p_d, dt);
        (x_dot, p_d)
    }

    fn add_to_window(&mut self, p_pa: f32, p_d: f32, dt: f32) {
        if p_pa.is_finite() {
            let w = &mut self.window;
            w.p_sum += p_pa;
            w.p_d_sum += p_d;
            w.dt_sum += dt;
            w.ticks += 1;
        }
    }

    /// (52)–(57) and (61) at pressure `p_pa` against `p_d`, d̂c2 integrated
    /// over `dt` s.
    fn control(
        &mut self,
        p_pa: f32,
        p_d: f32,
        x_m: f32,
        x_dot: f32,
        dt: f32,
        setpoint: &ActiveSetpoint,
    ) -> LoopOutput {
        let g = &self.gains;
        let z3 = p_pa - p_d;
        let [beta_f, beta_g, _] = self.estimator.beta();
        let f_p = beta_f * self.chamber.f_p(x_m);
        let g_p = beta_g * self.chamber.g_p(x_m, x_dot, p_pa);
        let d_p0 = self.estimator.d_p0_pa_s();
        // (52) with (55) and (57): the pressure rate wanted, Pa/s.
        let rate = -setpoint.coupling_m3_s - g_p - d_p0 + setpoint.p_dot_dc_pa_s
            - self.dc2_pa_s
            - g.k3_per_s * z3
            - g.k3s_pa_s * libm::tanhf(z3 / g.eps3_pa);
        let q_md = rate / f_p;
        let (duty, saturated) = flow::duty_for_flow(&self.chamber, p_pa, q_md);
        // (55): d̂c2 follows z3, held at its bound when pushed outwards. While
        // the valve is saturated the error is the valve's limit, not a
        // disturbance: d̂c2 is then held too (conditional integration), or a
        // large step would wind it up to its bound and overshoot.
        let pushing_out = self.dc2_pa_s.abs() >= g.dc2_max_pa_s && self.dc2_pa_s * z3 > 0.0;
        let winding_up = saturated && duty * z3 < 0.0;
        if !pushing_out && !winding_up && z3.is_finite() {
            self.dc2_pa_s = (self.dc2_pa_s + dt * g.gamma_dc2_per_s * z3)
                .clamp(-g.dc2_max_pa_s, g.dc2_max_pa_s);
        }
        LoopOutput {
            duty,
            saturated,
            p_d_pa: p_d,
            z3_pa: z3,
            x_dot_m_s: x_dot,
        }
    }
}
