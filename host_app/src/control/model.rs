//! The controller's nominal model of the rig: kinematics, rigid body, muscle forces, and the regressors of β_t.
//!
//! β_t = [d_t0x, d_t0y, a1, a2, b1, b2, af1, af2]: the constant task-space
//! disturbance and the corrections ΔA = a1 x + a2 x², ΔF_r = b1 x + b2 x²
//! and ΔF_f = (af1 x + af2 x²) p·sgn(ẋ) of (3)–(4), the rest fixed at the
//! nominal model. With them (5) reads
//! `M θ̈ + C θ̇ + G + Jᵀ F_f0 + Φ β_t = f_t p + g_t`.

use nalgebra::{Matrix2, Matrix2x3, Matrix3x2, SMatrix, Vector2, Vector3};
use pamrig_sim::dynamics::RigidBody;
use pamrig_sim::kinematics::Kinematics;
use pamrig_sim::muscle::MuscleModel;
use pamrig_sim::params::Model;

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
    stribeck_m_s: f64,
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
            stribeck_m_s: model.friction.stribeck_m_s,
        }
    }

    /// The three muscles' models.
    pub fn muscles(&self) -> &[MuscleModel; 3] {
        &self.muscles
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
        let sgn = Vector3::from_fn(|i, _| (x_dot[i] / self.stribeck_m_s).tanh());
        let col = |f: &dyn Fn(usize) -> f64| jt * Vector3::from_fn(|i, _| f(i));
        let mut phi = TaskRegressor::zeros();
        phi[(0, 0)] = 1.0;
        phi[(1, 1)] = 1.0;
        let columns = [
            -col(&|i| x[i] * p_pa[i]),
            -col(&|i| x[i] * x[i] * p_pa[i]),
            -col(&|i| x[i]),
            -col(&|i| x[i] * x[i]),
            col(&|i| x[i] * p_pa[i] * sgn[i]),
            col(&|i| x[i] * x[i] * p_pa[i] * sgn[i]),
        ];
        for (k, c) in columns.iter().enumerate() {
            phi.set_column(k + 2, c);
        }
        let mut phi_force = MuscleRegressor::zeros();
        let mut phi_area = MuscleRegressor::zeros();
        for i in 0..3 {
            phi_force[(i, 2)] = x[i] * p_pa[i];
            phi_force[(i, 3)] = x[i] * x[i] * p_pa[i];
            phi_force[(i, 4)] = x[i];
            phi_force[(i, 5)] = x[i] * x[i];
            phi_area[(i, 2)] = x[i];
            phi_area[(i, 3)] = x[i] * x[i];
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
