//! The controller's nominal model of the rig: kinematics, rigid body, muscle forces, and the regressors of β_t.
//!
//! β_t holds the constant task-space disturbance d_t0 and the corrections
//! ΔA, ΔF_r and ΔF_f of (3)–(4) in the centred basis of
//! [`crate::parameters`]; the rest is fixed at the nominal model.
//! With them (5) reads `M θ̈ + C θ̇ + G + Jᵀ F_f0 + Φ β_t = f_t p + g_t`.

use nalgebra::{Matrix2, Matrix2x3, Matrix3x2, SMatrix, Vector2, Vector3};
use pamrig_sim::dynamics::RigidBody;
use pamrig_sim::kinematics::Kinematics;
use pamrig_sim::muscle::MuscleModel;
use pamrig_sim::params::{Friction, Model};

use crate::parameters::Basis;

/// Number of estimated parameters.
pub const N_BETA: usize = 8;

/// β_t as a vector.
pub type Beta = SMatrix<f64, N_BETA, 1>;
/// Task-space regressor, 2 × 8.
pub type TaskRegressor = SMatrix<f64, 2, N_BETA>;
/// Muscle-space regressor, 3 × 8.
pub type MuscleRegressor = SMatrix<f64, 3, N_BETA>;

/// The model's terms at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Terms {
    /// Contractions, m.
    pub x: Vector3<f64>,
    /// Contraction rates, m/s.
    pub x_dot: Vector3<f64>,
    /// J = ∂x/∂θ.
    pub j: Matrix3x2<f64>,
    /// M(θ).
    pub m: Matrix2<f64>,
    /// C(θ, θ̇).
    pub c: Matrix2<f64>,
    /// G(θ).
    pub g: Vector2<f64>,
    /// f_t(θ) = Jᵀ diag(A(x)), N·m/Pa.
    pub f_t: Matrix2x3<f64>,
    /// g_t(θ) = Jᵀ F_r(x), N·m.
    pub g_t: Vector2<f64>,
    /// Jᵀ F_f0(x, ẋ, p): the nominal friction torque, N·m.
    pub friction: Vector2<f64>,
    /// Φ: the regressor of β_t in (5).
    pub phi: TaskRegressor,
    /// Regressor of ΔF_m0 (20).
    pub phi_force: MuscleRegressor,
    /// Regressor of ΔA (21).
    pub phi_area: MuscleRegressor,
}

/// The nominal model handed to the controller.
#[derive(Clone, Debug)]
pub struct NominalModel {
    kinematics: Kinematics,
    body: RigidBody,
    /// Muscles 1–3: each its own static force, one friction for all three.
    muscles: [MuscleModel; 3],
    friction: Friction,
    bias_contraction_m: f64,
    basis: Basis,
}

/// One muscle's deviation from the model's muscle, in the parameterisation
/// of the truth plant's `[truth.errors]`: `A_i = g A + ΔA`,
/// `F_r,i = g F_r + ΔF_r` (see [`MuscleModel::with_errors`]).
#[derive(Clone, Debug, PartialEq)]
pub struct MuscleCorrection {
    /// Gain g on the static force A(x) p + F_r(x).
    pub force_gain: f64,
    /// Extra area ΔA(x), cubic coefficients, m².
    pub area_m2: [f64; 4],
    /// Extra residual force ΔF_r(x), cubic coefficients, N.
    pub residual_force_n: [f64; 4],
}

impl MuscleCorrection {
    /// No correction: the model's muscle as it is.
    pub const NONE: Self = Self {
        force_gain: 1.0,
        area_m2: [0.0; 4],
        residual_force_n: [0.0; 4],
    };
}

impl NominalModel {
    /// From the `[nominal]` part of a plant file: the same muscle three times.
    pub fn new(model: &Model) -> Self {
        Self::with_corrections(model, &[MuscleCorrection::NONE; 3])
    }

    /// From a model and a force correction per muscle (a calibration).
    pub fn with_corrections(model: &Model, corrections: &[MuscleCorrection; 3]) -> Self {
        let base = MuscleModel::new(&model.muscle, &model.friction);
        Self {
            kinematics: Kinematics::new(&model.geometry),
            body: RigidBody::new(&model.platform, &model.geometry),
            muscles: corrections.each_ref().map(|c| {
                base.clone()
                    .with_errors(c.force_gain, &c.area_m2, &c.residual_force_n)
            }),
            friction: model.friction.clone(),
            bias_contraction_m: model.geometry.bias_contraction_m,
            basis: Basis {
                contraction_m: model.geometry.bias_contraction_m,
                span_m: 0.02,
                pressure_pa: 150e3,
                sign_velocity_m_s: model.friction.stribeck_m_s,
            },
        }
    }

    /// The three muscles' models.
    pub fn muscles(&self) -> &[MuscleModel; 3] {
        &self.muscles
    }

    /// The same model with the correction columns in `basis`.
    pub fn with_basis(mut self, basis: Basis) -> Self {
        self.basis = basis;
        self
    }

    /// The basis of the correction columns.
    pub fn basis(&self) -> &Basis {
        &self.basis
    }

    /// The bias contraction x̄ of the geometry, m.
    pub fn bias_contraction_m(&self) -> f64 {
        self.bias_contraction_m
    }

    /// The nominal Coulomb friction of one muscle at gauge pressure `p_pa`, N.
    pub fn coulomb_friction_n(&self, p_pa: f64) -> f64 {
        self.friction.coulomb_n + self.friction.coulomb_per_pa * p_pa.max(0.0)
    }

    /// The kinematics.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    /// The nominal friction torque Jᵀ F_f0 at the posture of `terms` but
    /// at rate `theta_dot` (the desired compensation), N·m.
    pub fn friction_torque(
        &self,
        terms: &Terms,
        theta_dot: &Vector2<f64>,
        p_pa: &Vector3<f64>,
    ) -> Vector2<f64> {
        self.friction_at(&terms.j, &(terms.j * theta_dot), p_pa)
    }

    /// Jᵀ F_f0(ẋ, p) for the Jacobian `j` and contraction rates `x_dot`.
    fn friction_at(
        &self,
        j: &Matrix3x2<f64>,
        x_dot: &Vector3<f64>,
        p_pa: &Vector3<f64>,
    ) -> Vector2<f64> {
        let m = &self.muscles;
        j.transpose() * Vector3::from_fn(|i, _| m[i].friction_n(x_dot[i], p_pa[i]))
    }

    /// Φ of `terms` with its friction columns taken at rate `theta_dot`
    /// instead (the desired compensation).
    pub fn regressor_at_rate(
        &self,
        terms: &Terms,
        theta_dot: &Vector2<f64>,
        p_pa: &Vector3<f64>,
    ) -> TaskRegressor {
        let mut phi = terms.phi;
        let jt = terms.j.transpose();
        self.set_friction_columns(&mut phi, &jt, &terms.x, &(terms.j * theta_dot), p_pa);
        phi
    }

    /// The desired compensation's friction at rate `theta_dot` with the
    /// sign of each muscle's ẋ smoothed as tanh(ẋ / `sign_width_m_s`ᵢ): the
    /// nominal torque Jᵀ F_f0 and Φ with its friction columns so taken.
    pub fn friction_with_sign_width(
        &self,
        terms: &Terms,
        theta_dot: &Vector2<f64>,
        p_pa: &Vector3<f64>,
        sign_width_m_s: &Vector3<f64>,
    ) -> (Vector2<f64>, TaskRegressor) {
        let x_dot = terms.j * theta_dot;
        let sign = Vector3::from_fn(|i, _| (x_dot[i] / sign_width_m_s[i]).tanh());
        let f = &self.friction;
        let force = Vector3::from_fn(|i, _| {
            self.coulomb_friction_n(p_pa[i]) * sign[i] + f.viscous_n_s_m * x_dot[i]
        });
        let jt = terms.j.transpose();
        let mut phi = terms.phi;
        self.set_friction_columns_signed(&mut phi, &jt, &terms.x, &sign, p_pa);
        (jt * force, phi)
    }

    /// The friction correction's columns of Φ: +Jᵀ ΔF_f per unit of each
    /// coordinate.
    fn set_friction_columns(
        &self,
        phi: &mut TaskRegressor,
        jt: &Matrix2x3<f64>,
        x: &Vector3<f64>,
        x_dot: &Vector3<f64>,
        p_pa: &Vector3<f64>,
    ) {
        let v = self.basis.sign_velocity_m_s;
        let sign = x_dot.map(|xd| (xd / v).tanh());
        self.set_friction_columns_signed(phi, jt, x, &sign, p_pa);
    }

    /// The same with the smoothed signs of ẋ given.
    fn set_friction_columns_signed(
        &self,
        phi: &mut TaskRegressor,
        jt: &Matrix2x3<f64>,
        x: &Vector3<f64>,
        sign: &Vector3<f64>,
        p_pa: &Vector3<f64>,
    ) {
        let b = &self.basis;
        let mut level = Vector3::zeros();
        let mut shape = Vector3::zeros();
        for i in 0..3 {
            let (l, s) = b.level_shape(x[i]);
            let sgn_p = sign[i] * p_pa[i].max(0.0) / b.pressure_pa;
            level[i] = l * sgn_p;
            shape[i] = s * sgn_p;
        }
        phi.set_column(6, &(jt * level));
        phi.set_column(7, &(jt * shape));
    }

    /// All terms at posture θ, rate θ̇ and gauge pressures p.
    pub fn terms(
        &self,
        theta: &Vector2<f64>,
        theta_dot: &Vector2<f64>,
        p_pa: &Vector3<f64>,
    ) -> Terms {
        let (x, j) = self.kinematics.contractions_and_jacobian(theta);
        let x_dot = j * theta_dot;
        let jt = j.transpose();
        let m = &self.muscles;
        let area = Vector3::from_fn(|i, _| m[i].area_m2(x[i]));
        let residual = Vector3::from_fn(|i, _| m[i].residual_force_n(x[i]));
        let ls: [(f64, f64); 3] = std::array::from_fn(|i| self.basis.level_shape(x[i]));
        // Forces per unit of each coordinate, muscle by muscle: ΔF_m0 enters
        // (5) as −Jᵀ ΔF_m0.
        let muscle_columns: [Vector3<f64>; 4] = [
            Vector3::from_fn(|i, _| -ls[i].0 * p_pa[i]),
            Vector3::from_fn(|i, _| -ls[i].1 * p_pa[i]),
            Vector3::from_fn(|i, _| -ls[i].0),
            Vector3::from_fn(|i, _| -ls[i].1),
        ];
        let mut phi = TaskRegressor::zeros();
        phi[(0, 0)] = 1.0;
        phi[(1, 1)] = 1.0;
        let mut phi_force = MuscleRegressor::zeros();
        let mut phi_area = MuscleRegressor::zeros();
        for (k, f) in muscle_columns.iter().take(4).enumerate() {
            phi.set_column(k + 2, &(jt * f));
            phi_force.set_column(k + 2, &(-f));
        }
        self.set_friction_columns(&mut phi, &jt, &x, &x_dot, p_pa);
        for i in 0..3 {
            phi_area[(i, 2)] = ls[i].0;
            phi_area[(i, 3)] = ls[i].1;
        }
        Terms {
            x,
            x_dot,
            j,
            m: self.body.mass_matrix(theta),
            c: self.body.coriolis(theta, theta_dot),
            g: self.body.gravity(theta),
            f_t: jt_diag(&jt, &area),
            g_t: jt * residual,
            friction: self.friction_at(&j, &x_dot, p_pa),
            phi,
            phi_force,
            phi_area,
        }
    }
}

/// Jᵀ diag(a).
fn jt_diag(jt: &Matrix2x3<f64>, a: &Vector3<f64>) -> Matrix2x3<f64> {
    Matrix2x3::from_fn(|r, c| jt[(r, c)] * a[c])
}
