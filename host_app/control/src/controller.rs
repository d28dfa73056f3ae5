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

use crate::config::{ControllerConfig, ControllerKind, FrictionFlip, FrictionVelocity, PDot};
use crate::estimator::CompositeEstimator;
use crate::model::{Beta, N_BETA, NominalModel, Terms};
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
                // Gradient law on the tracking error on the six muscle
                // parameters, in prior units: ξ' = −γ Φ_nᵀ z2 with
                // Φ_n = Φ diag(w), w the prior's half-widths, i.e.
                // β̂' = −γ w² ∘ Φᵀ z2.
                let grad = terms.phi.transpose() * z2;
                let space = self.estimator.space();
                let w = space.scale();
                for k in 2..N_BETA {
                    let step = -self.config.darc.gamma[k - 2] * w[k] * w[k] * grad[k] * dt;
                    self.darc_beta[k] =
                        (self.darc_beta[k] + step).clamp(space.lower[k], space.upper[k]);
                }
                self.darc_beta
            }
        };
        // (46): d̂c1' = γ z2, held at its bound when pushed outwards.
        let dc1_before = self.dc1;
        for k in 0..2 {
            let pushing_out = self.dc1[k].abs() >= g.dc1_max_n_m && self.dc1[k] * z2[k] > 0.0;
            if !pushing_out && z2[k].is_finite() {
                self.dc1[k] = (self.dc1[k] + g.gamma_dc1[k] * z2[k] * dt)
                    .clamp(-g.dc1_max_n_m, g.dc1_max_n_m);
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
        // The friction, nominal and corrected, at the measured or the desired rate.
        let (friction, correction) = match g.friction_velocity {
            FrictionVelocity::Measured => (terms.friction, terms.phi * state.beta),
            FrictionVelocity::Desired => match (g.friction_flip, self.flip_s) {
                (FrictionFlip::Valves, Some(flip_s)) => {
                    // ẍ_d ≈ J θ̈_d (J̇ θ̇_d is second order in the tilt rate).
                    let x_ddot = terms.j * reference.theta_ddot;
                    let width = Vector3::from_fn(|i, _| {
                        (x_ddot[i].abs() * flip_s[i]).max(SIGN_WIDTH_FLOOR_M_S)
                    });
                    let (friction, phi) = self.model.friction_with_sign_width(
                        terms,
                        &reference.theta_dot,
                        p_pa,
                        &width,
                    );
                    (friction, phi * state.beta)
                }
                _ => (
                    self.model
                        .friction_torque(terms, &reference.theta_dot, p_pa),
                    self.model
                        .regressor_at_rate(terms, &reference.theta_dot, p_pa)
                        * state.beta,
                ),
            },
        };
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
}
