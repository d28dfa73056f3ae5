//! The task-space half of DIARC (Step 1, (38)–(50)) and of DARC, with the pressure allocation (43).
//!
//! Each SYNC cycle: posture from the measured contractions, z1 = θ − θ_d,
//! z2 = ż1 + K_c z1 (38); τ_d = M θ̈_r + C θ̇_r + G + Jᵀ F_f0 + Φ β̂ − d̂c1
//! − K2 z2 − K2s tanh(z2/ε2) (42), (48); p_d = f_t⁺ (τ_d − g_t) +
//! (I − f_t⁺ f_t) p̄0 (43), kept inside [atmosphere, supply − margin]; ṗ_dc
//! of (51), p_d's rate by the chain rule along the measured and desired
//! motion (or, for comparison, filtered differentiation of p_d); and the
//! coupling term f_tᵀ z2 for each node. β̂ comes from the composite estimator (DIARC) or from the
//! gradient law β̂' = −Γ Φᵀ z2 on the muscle parameters (DARC).

use nalgebra::{Vector2, Vector3};

use crate::config::{
    ControllerConfig, ControllerKind, Dc1Bound, FrictionFlip, FrictionVelocity, PDot,
};
use crate::estimator::CompositeEstimator;
use crate::model::{Beta, N_BETA, NominalModel, TaskRegressor, Terms};
use crate::parameters::ParameterSpace;
use crate::posture::{Posture, PostureEstimator};
use crate::trajectory::Reference;
use crate::workspace::allocate;

/// One node's setpoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MuscleSetpoint {
    /// p_d, Pa gauge.
    pub p_d_pa: f64,
    /// ṗ_dc, Pa/s.
    pub p_dot_dc_pa_s: f64,
    /// (f_tᵀ z2)ᵢ, m³/s.
    pub coupling_m3_s: f64,
}

/// What one step produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput {
    /// The three setpoints.
    pub setpoints: [MuscleSetpoint; 3],
    /// The posture estimate.
    pub posture: Posture,
    /// z1 = θ − θ_d, rad.
    pub z1: Vector2<f64>,
    /// z2, rad/s.
    pub z2: Vector2<f64>,
    /// τ_d, N·m.
    pub tau_d: Vector2<f64>,
    /// d̂c1, N·m.
    pub dc1: Vector2<f64>,
    /// β̂_t.
    pub beta: Beta,
}

/// The controller.
#[derive(Clone, Debug)]
pub struct Controller {
    kind: ControllerKind,
    config: ControllerConfig,
    model: NominalModel,
    posture: PostureEstimator,
    estimator: CompositeEstimator,
    darc_beta: Beta,
    dc1: Vector2<f64>,
    supply_pa: f64,
    last_p_d: Option<Vector3<f64>>,
    p_dot_f: Vector3<f64>,
    last_beta: Option<Beta>,
    last_t_s: Option<f64>,
    flip_s: Option<Vector3<f64>>,
    dc1_prior_bound: Vector2<f64>,
    valve_saturation: [ValveSaturation; 3],
}

/// Which way a node's pressure loop is saturated, as its sample reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ValveSaturation {
    /// The loop's duty is within its range.
    #[default]
    Free,
    /// Full fill: the pressure cannot rise faster.
    Fill,
    /// Full exhaust: the pressure cannot fall faster.
    Exhaust,
}

impl ValveSaturation {
    /// From a sample's duty-saturated flag and the sign of its duty command.
    pub fn from_sample(saturated: bool, duty_cmd: f64) -> Self {
        match (saturated, duty_cmd) {
            (true, u) if u > 0.0 => Self::Fill,
            (true, u) if u < 0.0 => Self::Exhaust,
            _ => Self::Free,
        }
    }

    /// +1 for fill, −1 for exhaust, 0 when free: the sign of the pressure
    /// change the valve cannot deliver more of.
    fn sign(self) -> f64 {
        match self {
            Self::Free => 0.0,
            Self::Fill => 1.0,
            Self::Exhaust => -1.0,
        }
    }
}

/// Everything p_d of (42)–(43) depends on but the measured pressure: a
/// state, or its rate along the run.
#[derive(Clone, Copy, Debug)]
struct LawState {
    theta: Vector2<f64>,
    theta_dot: Vector2<f64>,
    reference: Reference,
    beta: Beta,
    dc1: Vector2<f64>,
}

impl LawState {
    /// `self + h · rate`.
    fn advanced(&self, rate: &Self, h: f64) -> Self {
        let r = &self.reference;
        let dr = &rate.reference;
        Self {
            theta: self.theta + rate.theta * h,
            theta_dot: self.theta_dot + rate.theta_dot * h,
            reference: Reference {
                theta: r.theta + dr.theta * h,
                theta_dot: r.theta_dot + dr.theta_dot * h,
                theta_ddot: r.theta_ddot + dr.theta_ddot * h,
                theta_dddot: r.theta_dddot,
            },
            beta: self.beta + rate.beta * h,
            dc1: self.dc1 + rate.dc1 * h,
        }
    }
}

/// The narrowest sign width of the valve-sized friction flip, m/s: where
/// the reference barely accelerates (a hold, the start from rest) the sign
/// is still a smooth function of ẋ_d.
const SIGN_WIDTH_FLOOR_M_S: f64 = 1e-5;

/// Time step of the central difference that evaluates (51)'s chain rule, s:
/// p_d is smooth on this scale (its fastest feature, the robust term's
/// tanh(z2/ε2), needs ż2 ≈ ε2/h = 300 rad/s² to bend within it), and rounding
/// is ~1e-11 of p_d / h.
const CHAIN_RULE_STEP_S: f64 = 1e-4;

impl Controller {
    /// A controller of `kind` for a rig whose nominal model is `model`, fed by `supply_pa` gauge.
    pub fn new(
        kind: ControllerKind,
        config: &ControllerConfig,
        model: NominalModel,
        supply_pa: f64,
    ) -> Self {
        let space = ParameterSpace::for_model(&config.diarc, &model);
        let model = model.with_basis(space.basis);
        let dc1_prior_bound = prior_model_error_n_m(&model, &space);
        let posture = PostureEstimator::new(
            model.kinematics().clone(),
            config.posture.omega_rad_s,
            config.posture.damping,
        );
        Self {
            kind,
            config: config.clone(),
            estimator: CompositeEstimator::new(&config.diarc, space),
            darc_beta: Beta::zeros(),
            model,
            posture,
            dc1: Vector2::zeros(),
            supply_pa,
            last_p_d: None,
            p_dot_f: Vector3::zeros(),
            last_beta: None,
            last_t_s: None,
            flip_s: None,
            dc1_prior_bound,
            valve_saturation: [ValveSaturation::Free; 3],
        }
    }

    /// What the nodes' last samples said of their valves: d̂c1 holds (with
    /// `dc1_anti_windup`) where its next step would ask a saturated valve
    /// for more. Applies to the next [`Self::step`].
    pub fn set_valve_saturation(&mut self, saturation: [ValveSaturation; 3]) {
        self.valve_saturation = saturation;
    }

    /// The bound of |d̂c1| per axis, N·m, as the settings choose it.
    pub fn dc1_bound_n_m(&self) -> Vector2<f64> {
        match self.config.gains.dc1_bound {
            Dc1Bound::Prior => self.dc1_prior_bound,
            Dc1Bound::Fixed => Vector2::repeat(self.config.gains.dc1_max_n_m),
        }
    }

    /// Flips the desired compensation's friction sign over `flip_s` per
    /// muscle (see [`crate::workspace::Workspace::friction_flip_s`]) when
    /// the settings ask for `friction_flip = "valves"`; without it, or with
    /// `"model"`, the model's own widths apply.
    pub fn with_friction_flip_s(mut self, flip_s: [f64; 3]) -> Self {
        self.flip_s = Some(Vector3::from(flip_s));
        self
    }

    /// The largest Coulomb force, N, the compensation may apply to a muscle
    /// at the prior's reference pressure: the nominal friction and the
    /// correction at its box's upper bounds.
    pub fn largest_coulomb_n(&self) -> f64 {
        let space = self.estimator.space();
        let p = self.config.diarc.prior.reference_pressure_pa;
        self.model.coulomb_friction_n(p) + space.upper[6].max(0.0) + space.upper[7].abs()
    }

    /// Which controller this is.
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// The settings it runs with.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// Takes new settings between cycles: the gains, the DARC rates, the
    /// allocation and the β bounds apply from the next step; the DIARC
    /// estimator and the posture filter keep the settings they were made
    /// with until the next run.
    pub fn set_config(&mut self, config: &ControllerConfig) {
        self.config = config.clone();
    }

    /// DIARC's estimator (DARC keeps one too, idle, for its box).
    pub fn estimator(&self) -> &CompositeEstimator {
        &self.estimator
    }

    /// Forward-kinematics failures so far.
    pub fn fk_failures(&self) -> u64 {
        self.posture.fk_failures()
    }

    /// One cycle at `t_s` with the measured contractions and gauge pressures.
    pub fn step(
        &mut self,
        t_s: f64,
        x_m: &Vector3<f64>,
        p_pa: &Vector3<f64>,
        reference: &Reference,
    ) -> ControlOutput {
        let dt = self
            .last_t_s
            .map_or(0.0, |last| (t_s - last).clamp(0.0, 0.1));
        self.last_t_s = Some(t_s);
        let g = &self.config.gains;
        let posture = self.posture.update(dt, x_m);
        let kc = Vector2::new(g.kc[0], g.kc[1]);
        let z1 = posture.theta - reference.theta;
        let z1_dot = posture.theta_dot - reference.theta_dot;
        let z2 = z1_dot + kc.component_mul(&z1);
        let terms = self.model.terms(&posture.theta, &posture.theta_dot, p_pa);
        let beta = match self.kind {
            ControllerKind::Diarc => {
                let tau = terms.f_t * p_pa + terms.g_t;
                self.estimator.update(dt, &terms, &tau, &posture.theta_dot);
                self.estimator.beta()
            }
            ControllerKind::Darc => {
                // Gradient law on the tracking error over the six muscle
                // parameters, β̂' = −Γ Φ_dᵀ z2, projected on the prior box.
                // Φ_d is the regressor τ_d applies (at the desired rate by
                // default), so the adaptation cancels the cross term
                // z2ᵀ Φ_d β̃ of the Lyapunov function's derivative.
                let phi = self.compensation(reference, p_pa, &terms).1;
                let grad = phi.transpose() * z2;
                let space = self.estimator.space();
                for k in 2..N_BETA {
                    let step = -self.config.darc.gamma_si[k - 2] * grad[k] * dt;
                    if step.is_finite() {
                        self.darc_beta[k] =
                            (self.darc_beta[k] + step).clamp(space.lower[k], space.upper[k]);
                    }
                }
                self.darc_beta
            }
        };
        // (46): d̂c1' = γ z2, held at its bound when pushed outwards, and
        // (anti-windup) where the step would ask a saturated valve for more.
        let dc1_before = self.dc1;
        let bound = self.dc1_bound_n_m();
        let windup = g
            .dc1_anti_windup
            .then(|| allocation_inverse(&terms.f_t))
            .flatten();
        for k in 0..2 {
            let pushing_out = self.dc1[k].abs() >= bound[k] && self.dc1[k] * z2[k] > 0.0;
            let step = g.gamma_dc1[k] * z2[k] * dt;
            // τ_d carries −d̂c1, so p_d moves by −f_t⁺ e_k · step.
            let winding_up = windup.is_some_and(|inverse| {
                (0..3).any(|i| -inverse[(i, k)] * step * self.valve_saturation[i].sign() > 0.0)
            });
            if !pushing_out && !winding_up && step.is_finite() {
                self.dc1[k] = (self.dc1[k] + step).clamp(-bound[k], bound[k]);
            }
        }
        let now = LawState {
            theta: posture.theta,
            theta_dot: posture.theta_dot,
            reference: *reference,
            beta,
            dc1: self.dc1,
        };
        let (tau_d, p_d) = self.law(&now, p_pa, &terms);
        let p_dot = match self.config.allocation.p_dot {
            PDot::Analytic => {
                let rate = LawState {
                    theta: posture.theta_dot,
                    theta_dot: posture.theta_ddot,
                    reference: Reference {
                        theta: reference.theta_dot,
                        theta_dot: reference.theta_ddot,
                        theta_ddot: reference.theta_dddot,
                        theta_dddot: Vector2::zeros(),
                    },
                    beta: self.last_beta.map_or(Beta::zeros(), |last| {
                        if dt > 0.0 {
                            (beta - last) / dt
                        } else {
                            Beta::zeros()
                        }
                    }),
                    dc1: if dt > 0.0 {
                        (self.dc1 - dc1_before) / dt
                    } else {
                        Vector2::zeros()
                    },
                };
                self.p_dot_along(&now, &rate, p_pa)
            }
            PDot::Filtered => {
                if let (Some(last), true) = (self.last_p_d, dt > 0.0) {
                    let w = (self.config.allocation.p_dot_filter_rad_s * dt).min(1.0);
                    self.p_dot_f += ((p_d - last) / dt - self.p_dot_f) * w;
                }
                self.p_dot_f
            }
        };
        self.last_p_d = Some(p_d);
        self.last_beta = Some(beta);
        let f_t = terms.f_t;
        let coupling = f_t.transpose() * z2;
        let setpoints = [0, 1, 2].map(|i| MuscleSetpoint {
            p_d_pa: p_d[i],
            p_dot_dc_pa_s: p_dot[i],
            coupling_m3_s: coupling[i],
        });
        ControlOutput {
            setpoints,
            posture,
            z1,
            z2,
            tau_d,
            dc1: self.dc1,
            beta,
        }
    }

    /// p_d's rate along `rate` from `state` at the measured pressures: the
    /// calculable ṗ_dc of (51), by a central difference of the law itself
    /// (one formula for p_d and its derivative, nothing to keep in step).
    fn p_dot_along(&self, state: &LawState, rate: &LawState, p_pa: &Vector3<f64>) -> Vector3<f64> {
        let h = CHAIN_RULE_STEP_S;
        let at = |s: LawState| {
            let terms = self.model.terms(&s.theta, &s.theta_dot, p_pa);
            self.law(&s, p_pa, &terms).1
        };
        let (ahead, behind) = (at(state.advanced(rate, h)), at(state.advanced(rate, -h)));
        let rate = (ahead - behind) / (2.0 * h);
        rate.map(|r| if r.is_finite() { r } else { 0.0 })
    }

    /// The model compensation's nominal friction torque and regressor Φ_d,
    /// at the measured rate (that of `terms`) or at the reference's, as the
    /// settings choose: what τ_d applies and DARC adapts along.
    fn compensation(
        &self,
        reference: &Reference,
        p_pa: &Vector3<f64>,
        terms: &Terms,
    ) -> (Vector2<f64>, TaskRegressor) {
        let g = &self.config.gains;
        match g.friction_velocity {
            // `terms` were evaluated at the measured rate.
            FrictionVelocity::Measured => (terms.friction, terms.phi),
            FrictionVelocity::Desired => match (g.friction_flip, self.flip_s) {
                (FrictionFlip::Valves, Some(flip_s)) => {
                    // ẍ_d ≈ J θ̈_d (J̇ θ̇_d is second order in the tilt rate).
                    let x_ddot = terms.j * reference.theta_ddot;
                    let width = Vector3::from_fn(|i, _| {
                        (x_ddot[i].abs() * flip_s[i]).max(SIGN_WIDTH_FLOOR_M_S)
                    });
                    self.model
                        .friction_with_sign_width(terms, &reference.theta_dot, p_pa, &width)
                }
                _ => (
                    self.model
                        .friction_torque(terms, &reference.theta_dot, p_pa),
                    self.model
                        .regressor_at_rate(terms, &reference.theta_dot, p_pa),
                ),
            },
        }
    }

    /// (42) and (43): τ_d and p_d at `state`, with the model's `terms` there.
    fn law(
        &self,
        state: &LawState,
        p_pa: &Vector3<f64>,
        terms: &Terms,
    ) -> (Vector2<f64>, Vector3<f64>) {
        let g = &self.config.gains;
        let reference = &state.reference;
        let kc = Vector2::new(g.kc[0], g.kc[1]);
        let z1 = state.theta - reference.theta;
        let z1_dot = state.theta_dot - reference.theta_dot;
        let z2 = z1_dot + kc.component_mul(&z1);
        let theta_r_dot = reference.theta_dot - kc.component_mul(&z1);
        let theta_r_ddot = reference.theta_ddot - kc.component_mul(&z1_dot);
        let (friction, phi) = self.compensation(reference, p_pa, terms);
        let correction = phi * state.beta;
        let k2 = Vector2::new(g.k2[0], g.k2[1]);
        let k2s = Vector2::new(g.k2s[0], g.k2s[1]);
        let robust = Vector2::from_fn(|k, _| k2s[k] * (z2[k] / g.eps2).tanh());
        let tau_d =
            terms.m * theta_r_ddot + terms.c * theta_r_dot + terms.g + friction + correction
                - state.dc1
                - k2.component_mul(&z2)
                - robust;
        // (43): pseudo-inverse plus the null-space pressure.
        let a = &self.config.allocation;
        let p_d = allocate(&terms.f_t, &(tau_d - terms.g_t), a.null_space_pa);
        let p_max = (self.supply_pa - a.supply_margin_pa).max(0.0);
        let p_d = p_d.map(|p| {
            if p.is_finite() {
                p.clamp(0.0, p_max)
            } else {
                a.null_space_pa.min(p_max)
            }
        });
        (tau_d, p_d)
    }
}

/// f_t⁺ = f_tᵀ (f_t f_tᵀ)⁻¹, the map of a torque change to the pressure
/// change the allocation (43) makes of it; `None` at a singular f_t.
fn allocation_inverse(f_t: &nalgebra::Matrix2x3<f64>) -> Option<nalgebra::Matrix3x2<f64>> {
    (f_t * f_t.transpose())
        .try_inverse()
        .map(|inverse| f_t.transpose() * inverse)
        .filter(|m| m.iter().all(|v| v.is_finite()))
}

/// The largest model error the prior box admits at the operating point,
/// per axis, N·m: |d_t0|'s half-width plus Σ_k |Φ_k| (upper_k − lower_k)
/// over the muscle coordinates, Φ at the level posture, every muscle at the
/// box's reference pressure and moving (the friction columns at full sign).
/// With the β estimate anywhere in the box and the truth anywhere in it,
/// this bounds what d̂c1 must make up for at that posture.
fn prior_model_error_n_m(model: &NominalModel, space: &ParameterSpace) -> Vector2<f64> {
    let theta = Vector2::zeros();
    // Fast enough that tanh(ẋ/v_s) is 1 in every friction column.
    let theta_dot = Vector2::new(1.0, 1.0);
    let p = Vector3::repeat(space.basis.pressure_pa);
    let phi = model.terms(&theta, &theta_dot, &p).phi;
    let width = space.upper - space.lower;
    Vector2::from_fn(|axis, _| {
        let muscles: f64 = (2..N_BETA).map(|k| (phi[(axis, k)] * width[k]).abs()).sum();
        let bound = space.upper[axis].max(-space.lower[axis]) + muscles;
        if bound.is_finite() { bound } else { 0.0 }
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::config::PDot;
    use crate::trajectory::Trajectory;
    use pamrig_sim::PlantFile;

    /// ṗ_dc along a smooth motion (a slow sine the platform follows
    /// exactly), against the central difference of the p_d sequence the
    /// controller itself produced.
    fn p_dot_error(p_dot: PDot) -> f64 {
        let plant = PlantFile::ideal_plant().unwrap();
        let mut config = ControllerConfig::paper().unwrap();
        config.diarc.freeze = true;
        config.allocation.p_dot = p_dot;
        let model = NominalModel::new(&plant.nominal);
        let kinematics = model.kinematics().clone();
        let mut c = Controller::new(ControllerKind::Diarc, &config, model, 500e3);
        let reference = Trajectory::Sine {
            amplitude_rad: [0.04, 0.06],
            period_s: 5.0,
            phase_rad: [0.0, 0.0],
            start_ramp_s: 0.0,
        };
        // The platform lags the reference a little, so z1, z2 and d̂c1 move too.
        let actual = |t: f64| 0.9 * reference.at(t - 0.05).theta;
        let dt = 0.002;
        let p = Vector3::repeat(150e3);
        let outputs: Vec<ControlOutput> = (0..2000)
            .map(|k| {
                let t = dt * f64::from(k);
                c.step(
                    t,
                    &kinematics.contractions(&actual(t)),
                    &p,
                    &reference.at(t),
                )
            })
            .collect();
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for k in 1000..1999 {
            for i in 0..3 {
                let fd = (outputs[k + 1].setpoints[i].p_d_pa - outputs[k - 1].setpoints[i].p_d_pa)
                    / (2.0 * dt);
                worst = worst.max((outputs[k].setpoints[i].p_dot_dc_pa_s - fd).abs());
                scale = scale.max(fd.abs());
            }
        }
        worst / scale
    }

    #[test]
    fn the_chain_rule_gives_p_ds_rate_without_the_filters_lag() {
        let analytic = p_dot_error(PDot::Analytic);
        let filtered = p_dot_error(PDot::Filtered);
        assert!(
            analytic < 0.05,
            "analytic ṗ_dc off by {analytic} of its peak"
        );
        assert!(
            filtered > 4.0 * analytic,
            "filtered {filtered} vs analytic {analytic}"
        );
    }

    /// A controller on the level platform at rest against a reference held
    /// `offset` rad away on θx, stepped `n` cycles with the given valve
    /// saturation; returns d̂c1.
    fn dc1_after(
        config: &ControllerConfig,
        saturation: [ValveSaturation; 3],
        n: u32,
    ) -> Vector2<f64> {
        let plant = PlantFile::ideal_plant().unwrap();
        let model = NominalModel::new(&plant.nominal);
        let kinematics = model.kinematics().clone();
        let mut c = Controller::new(ControllerKind::Diarc, config, model, 500e3);
        let x = kinematics.contractions(&Vector2::zeros());
        let p = Vector3::repeat(150e3);
        let reference = Trajectory::Hold {
            theta_rad: [0.01, 0.0],
        };
        for k in 0..n {
            c.set_valve_saturation(saturation);
            c.step(0.002 * f64::from(k), &x, &p, &reference.at(0.0));
        }
        c.dc1
    }

    #[test]
    fn dc1_holds_where_it_would_ask_a_saturated_valve_for_more() {
        let mut config = ControllerConfig::paper().unwrap();
        config.diarc.freeze = true;
        config.gains.dc1_anti_windup = true;
        let free = dc1_after(&config, [ValveSaturation::Free; 3], 200);
        assert!(free[0].abs() > 1e-3, "d̂c1 must integrate the error: {free}");
        // Find which way the step moves each muscle's p_d, and saturate
        // every valve in that direction: d̂c1 must hold.
        let plant = PlantFile::ideal_plant().unwrap();
        let model = NominalModel::new(&plant.nominal);
        let terms = model.terms(
            &Vector2::zeros(),
            &Vector2::zeros(),
            &Vector3::repeat(150e3),
        );
        let inverse = allocation_inverse(&terms.f_t).unwrap();
        let toward = |i: usize| {
            // p_d moves by −f_t⁺ Δd̂c1.
            if -inverse[(i, 0)] * free[0] > 0.0 {
                ValveSaturation::Fill
            } else {
                ValveSaturation::Exhaust
            }
        };
        let blocked = dc1_after(&config, [0, 1, 2].map(toward), 200);
        assert_eq!(
            blocked[0], 0.0,
            "d̂c1 wound up against saturated valves: {blocked}"
        );
        // Saturated the other way, the step unloads the valves: it goes on.
        let away = [0, 1, 2].map(|i| match toward(i) {
            ValveSaturation::Fill => ValveSaturation::Exhaust,
            _ => ValveSaturation::Fill,
        });
        assert_eq!(dc1_after(&config, away, 200), free);
        config.gains.dc1_anti_windup = false;
        assert_eq!(dc1_after(&config, [0, 1, 2].map(toward), 200), free);
    }

    #[test]
    fn the_prior_bound_of_dc1_narrows_with_the_box_and_holds_the_estimate() {
        let plant = PlantFile::ideal_plant().unwrap();
        let mut config = ControllerConfig::paper().unwrap();
        config.gains.dc1_bound = Dc1Bound::Prior;
        let model = NominalModel::new(&plant.nominal);
        let wide =
            Controller::new(ControllerKind::Diarc, &config, model.clone(), 500e3).dc1_bound_n_m();
        // d_t0's half-width is in it, and the muscle coordinates add to it.
        for axis in 0..2 {
            assert!(wide[axis] > config.diarc.prior.disturbance_n_m, "{wide}");
            assert!(wide[axis] < 1e3, "{wide}");
        }
        config.diarc.prior.disturbance_n_m = 5.0;
        config.diarc.prior.residual_force_n = 3.0;
        config.diarc.prior.friction_factor = [0.9, 1.1];
        let narrow =
            Controller::new(ControllerKind::Diarc, &config, model.clone(), 500e3).dc1_bound_n_m();
        assert!(
            narrow[0] < 0.5 * wide[0] && narrow[1] < 0.5 * wide[1],
            "{narrow} vs {wide}"
        );
        // A large, held error drives d̂c1 to the bound and no further.
        config.diarc.freeze = true;
        config.gains.gamma_dc1 = [1e5, 1e5];
        let dc1 = dc1_after(&config, [ValveSaturation::Free; 3], 500);
        assert!(
            (dc1[0].abs() - narrow[0]).abs() < 1e-9,
            "{dc1} vs bound {narrow}"
        );
        config.gains.dc1_bound = Dc1Bound::Fixed;
        let dc1 = dc1_after(&config, [ValveSaturation::Free; 3], 500);
        assert!(
            (dc1[0].abs() - config.gains.dc1_max_n_m).abs() < 1e-9,
            "{dc1}"
        );
    }

    /// DARC's rates are physical: the same rates give the same adaptation
    /// whatever the prior box (which only bounds it).
    #[test]
    fn darc_rates_do_not_scale_with_the_box() {
        let plant = PlantFile::ideal_plant().unwrap();
        let model = NominalModel::new(&plant.nominal);
        let kinematics = model.kinematics().clone();
        let beta_after = |config: &ControllerConfig| {
            let mut c = Controller::new(ControllerKind::Darc, config, model.clone(), 500e3);
            let reference = Trajectory::Sine {
                amplitude_rad: [0.04, 0.06],
                period_s: 5.0,
                phase_rad: [0.0, 0.0],
                start_ramp_s: 0.0,
            };
            let p = Vector3::repeat(150e3);
            let mut beta = Beta::zeros();
            for k in 0..100 {
                let t = 0.002 * f64::from(k);
                let x = kinematics.contractions(&(0.9 * reference.at(t - 0.05).theta));
                beta = c.step(t, &x, &p, &reference.at(t)).beta;
            }
            beta
        };
        let config = ControllerConfig::paper().unwrap();
        let mut wider = config.clone();
        wider.diarc.prior.area_m2 *= 10.0;
        wider.diarc.prior.residual_force_n *= 10.0;
        wider.diarc.prior.residual_shape_n *= 10.0;
        wider.diarc.prior.area_shape_m2 *= 10.0;
        let (a, b) = (beta_after(&config), beta_after(&wider));
        assert!(a.norm() > 0.0, "DARC must adapt: {a}");
        // Within both boxes the estimates agree (the friction box is the
        // same; the others are wider).
        for k in 2..6 {
            assert!((a[k] - b[k]).abs() <= 1e-9 * a[k].abs(), "{k}: {a} vs {b}");
        }
    }
}
