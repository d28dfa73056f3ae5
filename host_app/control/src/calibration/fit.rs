//! The calibration's fit: per-muscle force corrections, friction, gravity torque and a constant torque from static equilibrium.
//!
//! Each observation (a held posture, or a window of a constant-speed ramp)
//! gives the mean lengths and pressures of the three muscles and their
//! contraction rates. The posture comes from the nominal forward kinematics,
//! and the platform is in equilibrium (at rest, or moving slowly at constant
//! speed, where M θ̈ and C θ̇ are negligible):
//!
//! `Σ_i J_iᵀ(θ) [g_i F0(x_i, p_i) + a_i (x_i − x_b) p_i + r_i − F_f,i] = s G0(θ) + d_t0`
//!
//! with F0 the datasheet force A(x) p + F_r(x), F_f,i = (c0 + c1 p_i)
//! tanh(ẋ_i / v_s) + c_v ẋ_i the friction, G0 the nominal gravity torque.
//! The friction is taken at the measured rate on held postures too: a
//! platform held against tanh friction creeps (tenths of a mm/s), and that creep
//! carries friction (leaving it out makes the held residual 16× larger).
//! Unknowns: the gains g_i, area slopes a_i and residual offsets r_i per
//! muscle, c0, c1, c_v, the gravity scale s and d_t0; the equation is linear
//! and homogeneous in them. Three least-squares problems are solved with
//! nalgebra's SVD (columns scaled to unit norm), each showing what the
//! next pins: the unpinned one (the overall scale is free, and the
//! common-mode residual makes almost no torque), one with the mean gain and
//! the common residual pinned (d_t0 is nearly the residual differences'
//! torque), and the fit itself, with d_t0 pinned too; there the gravity
//! scale is pinned at 1 when its standard error exceeds 0.1.

use nalgebra::{DMatrix, DVector, Matrix3x2, Vector2, Vector3};
use pamrig_sim::dynamics::RigidBody;
use pamrig_sim::kinematics::Kinematics;
use pamrig_sim::muscle::MuscleModel;
use pamrig_sim::params::{Friction, Model};

use super::plan::WindowKind;
use crate::config::EstimatorPrior;
use crate::nominal_file::{CalibratedPrior, Corrections, Estimate, NominalFile, Pin, Provenance};

/// What one measurement window saw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// Held or ramping.
    pub kind: WindowKind,
    /// p̄0 during the window, Pa gauge.
    pub null_space_pa: f64,
    /// Mean measured contractions, m.
    pub x_m: [f64; 3],
    /// Mean measured pressures, Pa gauge.
    pub p_pa: [f64; 3],
    /// Contraction rates (the slope of the lengths over the window), m/s.
    pub x_dot_m_s: [f64; 3],
    /// Samples averaged.
    pub samples: u32,
}

/// Why the fit failed.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// Too few usable observations for the unknowns.
    #[error("{0} usable observations: too few for the fit")]
    TooFew(usize),
    /// The least-squares problem could not be solved.
    #[error("least squares failed: {0}")]
    Solve(String),
}

/// Standard error of the gravity scale above which it is pinned at 1.
const GRAVITY_STD_MAX: f64 = 0.1;

/// Zero-sum basis of three muscles: differences between them.
const ZERO_SUM: [[f64; 3]; 2] = [
    [
        std::f64::consts::FRAC_1_SQRT_2,
        -std::f64::consts::FRAC_1_SQRT_2,
        0.0,
    ],
    [
        0.408_248_290_463_863,
        0.408_248_290_463_863,
        -0.816_496_580_927_726,
    ],
];

/// The unknowns, in the order of the unpinned problem.
const FULL: [&str; 15] = [
    "gain_1",
    "gain_2",
    "gain_3",
    "area_slope_1_m2_per_m",
    "area_slope_2_m2_per_m",
    "area_slope_3_m2_per_m",
    "residual_offset_1_n",
    "residual_offset_2_n",
    "residual_offset_3_n",
    "coulomb_n",
    "coulomb_per_pa",
    "viscous_n_s_m",
    "gravity_scale",
    "d_t0x_n_m",
    "d_t0y_n_m",
];

/// A column of a pinned problem: its value at each row.
type Column<'a> = Box<dyn Fn(usize) -> f64 + 'a>;

/// One observation's torque rows: the 2 × 15 regressor of the unknowns.
struct Rows {
    a: nalgebra::SMatrix<f64, 2, 15>,
    moving: bool,
    /// Side a held posture was approached from (0 on a ramp).
    approach: i8,
}

/// A solved least-squares problem.
struct Solved {
    /// Singular values (unit-norm columns), largest first.
    singular: Vec<f64>,
    /// Right singular vectors of the three smallest, smallest first, in
    /// unit-norm coordinates.
    weakest: Vec<Vec<f64>>,
    /// Solution in physical units.
    w: Vec<f64>,
    /// Standard errors.
    std: Vec<f64>,
    /// RMS residual, N·m.
    rms: f64,
    /// The residual, N·m.
    residual: DVector<f64>,
}

/// Solves `a w ≈ b` with columns scaled to unit norm.
fn solve(a: &DMatrix<f64>, b: &DVector<f64>) -> Result<Solved, FitError> {
    let (m, n) = a.shape();
    let norms: Vec<f64> = (0..n).map(|j| a.column(j).norm().max(1e-300)).collect();
    let mut scaled = a.clone();
    for (j, s) in norms.iter().enumerate() {
        scaled.column_mut(j).unscale_mut(*s);
    }
    let svd = scaled.svd(true, true);
    let v_t = svd
        .v_t
        .as_ref()
        .ok_or_else(|| FitError::Solve("no right singular vectors".to_owned()))?;
    let y = svd
        .solve(b, 1e-12)
        .map_err(|e| FitError::Solve(e.to_owned()))?;
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
    let singular: Vec<f64> = order.iter().map(|&i| svd.singular_values[i]).collect();
    let weakest: Vec<Vec<f64>> = order
        .iter()
        .rev()
        .take(3)
        .map(|&row| (0..n).map(|j| v_t[(row, j)]).collect())
        .collect();
    let w: Vec<f64> = (0..n).map(|j| y[j] / norms[j]).collect();
    let residual = b - a * DVector::from_column_slice(&w);
    let dof = m.saturating_sub(n).max(1) as f64;
    let sigma = (residual.norm_squared() / dof).sqrt();
    let std = (0..n)
        .map(|j| {
            let var: f64 = (0..svd.singular_values.len())
                .map(|k| {
                    let s = svd.singular_values[k];
                    if s > 1e-12 {
                        (v_t[(k, j)] / s).powi(2)
                    } else {
                        f64::INFINITY
                    }
                })
                .sum();
            sigma * var.sqrt() / norms[j]
        })
        .collect();
    Ok(Solved {
        singular,
        weakest,
        w,
        std,
        rms: (residual.norm_squared() / m.max(1) as f64).sqrt(),
        residual,
    })
}

/// A direction in words: its components of at least 0.2 (unit-norm columns).
fn describe(names: &[String], v: &[f64]) -> String {
    let mut parts: Vec<(f64, &String)> = v
        .iter()
        .zip(names)
        .filter(|(c, _)| c.abs() >= 0.2)
        .map(|(c, n)| (*c, n))
        .collect();
    parts.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
    let sign = parts.first().map_or(1.0, |p| p.0.signum());
    parts
        .iter()
        .map(|(c, n)| format!("{:+.2} {n}", c * sign))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The fitted model.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// Gain g_i on each muscle's datasheet force (mean pinned at 1).
    pub force_gain: [f64; 3],
    /// Area slope a_i, ΔA_i = a_i (x − x_b), m²/m.
    pub area_slope_m2_per_m: [f64; 3],
    /// Residual force offset r_i (mean pinned at 0), N.
    pub residual_offset_n: [f64; 3],
    /// The friction (the Stribeck velocity is the nominal one).
    pub friction: Friction,
    /// Gravity torque over the nominal model's.
    pub gravity_scale: f64,
    /// The bias contraction the slopes are taken about, m.
    pub bias_contraction_m: f64,
    /// The datasheet area at the bias contraction, m².
    pub area_at_bias_m2: f64,
    /// Every fitted value with its standard error.
    pub estimates: Vec<Estimate>,
    /// What was pinned and why.
    pub pins: Vec<Pin>,
    /// Columns and singular values of the unpinned problem.
    pub columns_full: Vec<String>,
    /// Singular values of the unpinned problem, largest first.
    pub singular_values_full: Vec<f64>,
    /// Columns of the problem solved.
    pub columns_fit: Vec<String>,
    /// Its singular values, largest first.
    pub singular_values_fit: Vec<f64>,
    /// Its condition number.
    pub condition_number_fit: f64,
    /// The weakest directions of each problem, in words.
    pub directions: Vec<String>,
    /// RMS torque residual, N·m.
    pub residual_rms_n_m: f64,
    /// RMS torque residual of the held postures and of the ramps, N·m.
    pub residual_rms_hold_ramp_n_m: [f64; 2],
    /// Half the difference of the residuals of a posture held after an
    /// approach from either side, RMS over the pairs, N·m: what the model
    /// leaves of the hysteresis at rest.
    pub rest_hysteresis_n_m: f64,
    /// Observations used.
    pub observations: usize,
    /// Smallest and largest mean contraction observed, m.
    pub x_range_m: [f64; 2],
    /// Smallest and largest mean pressure observed, Pa gauge.
    pub p_range_pa: [f64; 2],
    /// Observations whose posture could not be found (not used).
    pub skipped: usize,
}

/// Fits `observations` against the datasheet model `model`.
pub fn fit(model: &Model, observations: &[Observation]) -> Result<Fit, FitError> {
    let kinematics = Kinematics::new(&model.geometry);
    let body = RigidBody::new(&model.platform, &model.geometry);
    let muscle = MuscleModel::new(&model.muscle, &model.friction);
    let x_b = model.geometry.bias_contraction_m;
    let v_s = model.friction.stribeck_m_s;
    // The friction columns need a ramp; without one the friction is the nominal.
    let ramps = observations
        .iter()
        .any(|o| o.kind == WindowKind::Ramp && o.x_dot_m_s.iter().any(|v| v.abs() > v_s));
    let mut rows = Vec::new();
    let mut skipped = 0;
    let mut guess = Vector2::zeros();
    for o in observations {
        let x = Vector3::from(o.x_m);
        let Ok(theta) = kinematics.forward(&x, &guess) else {
            skipped += 1;
            continue;
        };
        guess = theta;
        let (_, j): (_, Matrix3x2<f64>) = kinematics.contractions_and_jacobian(&theta);
        let g0 = body.gravity(&theta);
        let mut a = nalgebra::SMatrix::<f64, 2, 15>::zeros();
        let moving = o.kind == WindowKind::Ramp;
        for i in 0..3 {
            let ji = Vector2::new(j[(i, 0)], j[(i, 1)]);
            let (xi, pi, vi) = (o.x_m[i], o.p_pa[i], o.x_dot_m_s[i]);
            a.set_column(i, &(ji * muscle.static_force_n(xi, pi)));
            a.set_column(3 + i, &(ji * ((xi - x_b) * pi)));
            a.set_column(6 + i, &ji);
            if ramps {
                let sgn = (vi / v_s).tanh();
                let c0 = a.column(9) - ji * sgn;
                a.set_column(9, &c0);
                let c1 = a.column(10) - ji * (sgn * pi.max(0.0));
                a.set_column(10, &c1);
                let cv = a.column(11) - ji * vi;
                a.set_column(11, &cv);
            }
        }
        a.set_column(12, &(-g0));
        a[(0, 13)] = -1.0;
        a[(1, 14)] = -1.0;
        let approach = match o.kind {
            WindowKind::Hold { approach } => approach,
            WindowKind::Ramp => 0,
        };
        rows.push(Rows {
            a,
            moving,
            approach,
        });
    }
    let range = |f: &dyn Fn(&Observation) -> [f64; 3]| {
        observations
            .iter()
            .flat_map(f)
            .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], v| {
                [lo.min(v), hi.max(v)]
            })
    };
    let x_range_m = range(&|o| o.x_m);
    let p_range_pa = range(&|o| o.p_pa);
    let max_gravity_n_m = rows
        .iter()
        .map(|r| r.a.column(12).norm())
        .fold(0.0, f64::max);
    if rows.len() < 10 {
        return Err(FitError::TooFew(rows.len()));
    }
    let m = 2 * rows.len();
    let full = DMatrix::from_fn(m, 15, |r, c| rows[r / 2].a[(r % 2, c)]);

    // 1. Unpinned: homogeneous, so a ≈ 0 has its solution only up to scale.
    let names_full: Vec<String> = FULL.iter().map(|s| (*s).to_owned()).collect();
    let cols_full: Vec<usize> = if ramps {
        (0..15).collect()
    } else {
        (0..15).filter(|c| !(9..12).contains(c)).collect()
    };
    let sub = |cols: &[usize]| DMatrix::from_fn(m, cols.len(), |r, c| full[(r, cols[c])]);
    let names_of =
        |cols: &[usize]| -> Vec<String> { cols.iter().map(|&c| names_full[c].clone()).collect() };
    let unpinned = solve(&sub(&cols_full), &DVector::zeros(m))?;
    let mut directions: Vec<String> = unpinned
        .weakest
        .iter()
        .enumerate()
        .map(|(k, v)| {
            format!(
                "unpinned, weak direction {} (σ = {:.3e}): {}",
                k + 1,
                unpinned.singular[unpinned.singular.len() - 1 - k],
                describe(&names_of(&cols_full), v)
            )
        })
        .collect();

    // Pinned parameterisation: g = 1 + B u, r = B v (zero mean); the
    // columns are 2 gain differences, 3 slopes, 2 residual differences,
    // friction, (s), (d_t0). A pinned s = 1 moves G0 to the right-hand side.
    let gain_torque = |r: usize| -> [f64; 3] { [0, 1, 2].map(|i| full[(r, i)]) };
    let mut friction_cols: Vec<usize> = if ramps { vec![9, 10, 11] } else { vec![] };
    let mut pins = Vec::new();
    let b = DVector::from_fn(m, |r, _| -gain_torque(r).iter().sum::<f64>());
    let b_gravity = DVector::from_fn(m, |r, _| b[r] - full[(r, 12)]);
    let build = |with_gravity: bool, with_d: bool, friction_cols: &[usize]| {
        let full: &DMatrix<f64> = &full;
        let mut cols: Vec<(String, Column<'_>)> = Vec::new();
        for k in 0..2 {
            let name = ["gain_diff_1_2", "gain_diff_12_3"][k].to_owned();
            cols.push((
                name,
                Box::new(move |r| {
                    let g = gain_torque(r);
                    (0..3).map(|i| ZERO_SUM[k][i] * g[i]).sum()
                }),
            ));
        }
        for k in 0..3 {
            cols.push((
                names_full[3 + k].clone(),
                Box::new(move |r| full[(r, 3 + k)]),
            ));
        }
        for k in 0..2 {
            let name = ["residual_diff_1_2_n", "residual_diff_12_3_n"][k].to_owned();
            cols.push((
                name,
                Box::new(move |r| (0..3).map(|i| ZERO_SUM[k][i] * full[(r, 6 + i)]).sum()),
            ));
        }
        for &c in friction_cols {
            cols.push((names_full[c].clone(), Box::new(move |r| full[(r, c)])));
        }
        let first = if with_gravity { 12 } else { 13 };
        let last = if with_d { 15 } else { 13 };
        for c in first..last {
            cols.push((names_full[c].clone(), Box::new(move |r| full[(r, c)])));
        }
        let a = DMatrix::from_fn(m, cols.len(), |r, c| (cols[c].1)(r));
        let names: Vec<String> = cols.into_iter().map(|(n, _)| n).collect();
        (a, names)
    };
    // 2. Mean gain and common residual pinned, d_t0 fitted.
    let (a_free, names_free) = build(true, true, &friction_cols);
    let free = solve(&a_free, &b)?;
    for (k, v) in free.weakest.iter().enumerate() {
        directions.push(format!(
            "mean gain and common residual pinned, weak direction {} (σ = {:.3e}): {}",
            k + 1,
            free.singular[free.singular.len() - 1 - k],
            describe(&names_free, v)
        ));
    }
    // 3. The fit: d_t0 pinned too; the gravity scale pinned at 1 when the
    // data leave it uncertain by more than `GRAVITY_STD_MAX`; a friction
    // coefficient the data push below zero pinned at zero.
    let f0 = 7;
    let mut with_gravity = true;
    let mut gravity_std = f64::NAN;
    let mut gravity_fit = f64::NAN;
    let mut result = None;
    for _ in 0..5 {
        let (a_fit, names_fit) = build(with_gravity, false, &friction_cols);
        let rhs = if with_gravity { &b } else { &b_gravity };
        let solved = solve(&a_fit, rhs)?;
        let tail = f0 + friction_cols.len();
        if with_gravity && solved.std[tail] > GRAVITY_STD_MAX {
            gravity_fit = solved.w[tail];
            gravity_std = solved.std[tail];
            with_gravity = false;
            continue;
        }
        let negative: Vec<usize> = friction_cols
            .iter()
            .enumerate()
            .filter(|(k, _)| solved.w[f0 + k] < 0.0)
            .map(|(_, &c)| c)
            .collect();
        if negative.is_empty() {
            result = Some((solved, names_fit));
            break;
        }
        for c in negative {
            let k = friction_cols.iter().position(|&x| x == c).unwrap_or(0);
            pins.push(Pin {
                what: names_full[c].clone(),
                to: "0".to_owned(),
                evidence: format!(
                    "fitted {:.4e} ± {:.1e} (negative, not physical)",
                    solved.w[f0 + k],
                    solved.std[f0 + k]
                ),
            });
            friction_cols.retain(|&x| x != c);
        }
    }
    let Some((solved, names_fit)) = result else {
        return Err(FitError::Solve(
            "friction coefficients stayed negative".to_owned(),
        ));
    };
    directions.push(format!(
        "fitted problem, weakest (σ = {:.3e}): {}",
        solved.singular.last().copied().unwrap_or(0.0),
        describe(
            &names_fit,
            solved.weakest.first().map_or(&[][..], |v| &v[..])
        )
    ));
    // The fitted vector in the unpinned problem: how far from a null vector.
    let rayleigh = {
        let w = &solved.w;
        let mut full_w = vec![0.0; 15];
        for i in 0..3 {
            full_w[i] = 1.0 + ZERO_SUM[0][i] * w[0] + ZERO_SUM[1][i] * w[1];
            full_w[3 + i] = w[2 + i];
            full_w[6 + i] = ZERO_SUM[0][i] * w[5] + ZERO_SUM[1][i] * w[6];
        }
        for (k, &c) in friction_cols.iter().enumerate() {
            full_w[c] = w[f0 + k];
        }
        full_w[12] = if with_gravity {
            w[f0 + friction_cols.len()]
        } else {
            1.0
        };
        let y: Vec<f64> = (0..15).map(|c| full_w[c] * full.column(c).norm()).collect();
        let y = DVector::from_vec(y);
        (&full * DVector::from_vec(full_w)).norm() / y.norm().max(1e-300)
    };
    let w = &solved.w;
    let du = [w[0], w[1]];
    let dv = [w[5], w[6]];
    let force_gain = [0, 1, 2].map(|i| 1.0 + ZERO_SUM[0][i] * du[0] + ZERO_SUM[1][i] * du[1]);
    let residual_offset_n = [0, 1, 2].map(|i| ZERO_SUM[0][i] * dv[0] + ZERO_SUM[1][i] * dv[1]);
    let area_slope_m2_per_m = [w[2], w[3], w[4]];
    let mut friction = model.friction.clone();
    if ramps {
        friction.coulomb_n = 0.0;
        friction.coulomb_per_pa = 0.0;
        friction.viscous_n_s_m = 0.0;
    }
    for (k, &c) in friction_cols.iter().enumerate() {
        match c {
            9 => friction.coulomb_n = w[f0 + k],
            10 => friction.coulomb_per_pa = w[f0 + k],
            _ => friction.viscous_n_s_m = w[f0 + k],
        }
    }
    let tail = f0 + friction_cols.len();
    let gravity_scale = if with_gravity { w[tail] } else { 1.0 };

    // Standard errors of the per-muscle values from those of the differences.
    let std_of = |k0: usize, i: usize| {
        ((ZERO_SUM[0][i] * solved.std[k0]).powi(2) + (ZERO_SUM[1][i] * solved.std[k0 + 1]).powi(2))
            .sqrt()
    };
    let mut estimates = Vec::new();
    for (i, g) in force_gain.iter().enumerate() {
        estimates.push(Estimate {
            name: format!("gain_{}", i + 1),
            value: *g,
            std_error: std_of(0, i),
        });
    }
    for i in 0..3 {
        estimates.push(Estimate {
            name: names_full[3 + i].clone(),
            value: area_slope_m2_per_m[i],
            std_error: solved.std[2 + i],
        });
    }
    for i in 0..3 {
        estimates.push(Estimate {
            name: names_full[6 + i].clone(),
            value: residual_offset_n[i],
            std_error: std_of(5, i),
        });
    }
    for (k, &c) in friction_cols.iter().enumerate() {
        estimates.push(Estimate {
            name: names_full[c].clone(),
            value: w[f0 + k],
            std_error: solved.std[f0 + k],
        });
    }
    if with_gravity {
        estimates.push(Estimate {
            name: names_full[12].clone(),
            value: gravity_scale,
            std_error: solved.std[tail],
        });
    } else {
        pins.push(Pin {
            what: "gravity torque scale (platform mass × centre-of-mass height against the nominal)".to_owned(),
            to: "1 (the nominal platform)".to_owned(),
            evidence: format!(
                "fitted {gravity_fit:.3} ± {gravity_std:.3}: the gravity torque over the postures is at most {:.3} N·m against a torque residual of {:.3} N·m RMS",
                max_gravity_n_m, solved.rms
            ),
        });
    }
    let smallest = |s: &[f64]| s.last().copied().unwrap_or(0.0);
    let largest = |s: &[f64]| s.first().copied().unwrap_or(0.0);
    let weak = |k: usize| {
        let v = unpinned.weakest.get(k).map_or(&[][..], |v| &v[..]);
        format!(
            "σ = {:.3e}: {}",
            unpinned.singular[unpinned.singular.len().saturating_sub(1 + k)],
            describe(&names_of(&cols_full), v)
        )
    };
    let free_weak = |k: usize| {
        let v = free.weakest.get(k).map_or(&[][..], |v| &v[..]);
        format!(
            "σ = {:.3e}: {}",
            free.singular[free.singular.len().saturating_sub(1 + k)],
            describe(&names_free, v)
        )
    };
    pins.insert(
        0,
        Pin {
            what: "overall force scale: all gains, slopes, residuals, the friction, the gravity torque and d_t0 scaled together leave the equilibrium unchanged (the equation is homogeneous)".to_owned(),
            to: "mean of the three gains = 1 (the datasheet force)".to_owned(),
            evidence: format!(
                "exact; the fitted vector has |A w|/|w| = {rayleigh:.3e} in the unpinned problem (unit-norm columns, largest singular value {:.3e})",
                largest(&unpinned.singular)
            ),
        },
    );
    pins.insert(
        1,
        Pin {
            what: "common-mode residual force (the same offset on all three muscles): Σ J_i(θ) ≈ 0 over the postures, the joint carries it".to_owned(),
            to: "mean residual offset = 0 N (the datasheet F_r)".to_owned(),
            evidence: format!("weakest direction of the unpinned problem, {}", weak(0)),
        },
    );
    pins.insert(
        2,
        Pin {
            what: "constant torque d_t0 against the residual force differences: J(θ)ᵀ r changes little over ±6°".to_owned(),
            to: "d_t0 = 0: a constant torque is taken up by the residual differences (the controller's estimator and d̂c1 take what is left)".to_owned(),
            evidence: format!(
                "with the mean gain pinned, the weakest directions are {} and {}; with d_t0 pinned too the smallest is {:.3e}",
                free_weak(0),
                free_weak(1),
                smallest(&solved.singular)
            ),
        },
    );
    pins.push(Pin {
        what: "shape beyond the fitted family: area curvature, residual force slope and curvature".to_owned(),
        to: "the datasheet polynomials".to_owned(),
        evidence: format!(
            "not in the fitted model; the observations span contractions of {:.1}–{:.1} mm and pressures of {:.0}–{:.0} kPa, where the fitted family leaves a torque residual of {:.3} N·m RMS",
            x_range_m[0] * 1e3,
            x_range_m[1] * 1e3,
            p_range_pa[0] * 1e-3,
            p_range_pa[1] * 1e-3,
            solved.rms
        ),
    });
    pins.push(Pin {
        what: "friction's Stribeck velocity".to_owned(),
        to: format!("{} m/s (nominal)", v_s),
        evidence:
            "not fitted: the ramps run at mm/s, where tanh(ẋ/v_s) is close to ±1, but held postures creep at tenths of a mm/s, where it is not; a wrong v_s shows as held-posture residual"
                .to_owned(),
    });
    if with_gravity {
        pins.push(Pin {
        what: "mass against centre-of-mass height: G(θ) depends on m·g·h only".to_owned(),
        to: "com_height_m nominal; the gravity scale goes into mass_kg (mass enters nothing else in the model)".to_owned(),
        evidence: "structural: one column (gravity_scale) for the product".to_owned(),
    });
    }
    if !ramps {
        pins.push(Pin {
            what: "friction".to_owned(),
            to: "nominal".to_owned(),
            evidence: "no ramp observations".to_owned(),
        });
    }
    let condition = largest(&solved.singular) / smallest(&solved.singular).max(1e-300);
    Ok(Fit {
        force_gain,
        area_slope_m2_per_m,
        residual_offset_n,
        friction,
        gravity_scale,
        bias_contraction_m: x_b,
        area_at_bias_m2: pamrig_sim::muscle::poly(&model.muscle.area_m2, x_b),
        estimates,
        pins,
        columns_full: names_of(&cols_full),
        singular_values_full: unpinned.singular,
        columns_fit: names_fit,
        singular_values_fit: solved.singular,
        condition_number_fit: condition,
        directions,
        residual_rms_n_m: solved.rms,
        residual_rms_hold_ramp_n_m: [false, true].map(|moving| {
            let (sum, n) = (0..m)
                .filter(|r| rows[r / 2].moving == moving)
                .fold((0.0, 0usize), |(s, n), r| {
                    (s + solved.residual[r].powi(2), n + 1)
                });
            if n > 0 { (sum / n as f64).sqrt() } else { 0.0 }
        }),
        rest_hysteresis_n_m: {
            let (sum, n) = (0..rows.len().saturating_sub(1))
                .filter(|&k| rows[k].approach == -1 && rows[k + 1].approach == 1)
                .fold((0.0, 0usize), |(s, n), k| {
                    let d = Vector2::new(
                        solved.residual[2 * k + 2] - solved.residual[2 * k],
                        solved.residual[2 * k + 3] - solved.residual[2 * k + 1],
                    ) * 0.5;
                    (s + d.norm_squared(), n + 1)
                });
            if n > 0 { (sum / n as f64).sqrt() } else { 0.0 }
        },
        observations: rows.len(),
        x_range_m,
        p_range_pa,
        skipped,
    })
}

impl Fit {
    /// The per-muscle corrections in the file's parameterisation.
    pub fn corrections(&self) -> Corrections {
        let x_b = self.bias_contraction_m;
        Corrections {
            force_gain: self.force_gain,
            area_m2: self.area_slope_m2_per_m.map(|a| [-a * x_b, a, 0.0, 0.0]),
            residual_force_n: self.residual_offset_n.map(|r| [r, 0.0, 0.0, 0.0]),
        }
    }

    /// The estimator's box around the fitted model (see
    /// [`CalibratedPrior`]), with the span h and the reference pressure p̄ of
    /// `prior`.
    pub fn prior(&self, prior: &EstimatorPrior) -> CalibratedPrior {
        let std = |name: &str| {
            self.estimates
                .iter()
                .find(|e| e.name == name)
                .map_or(0.0, |e| e.std_error)
        };
        let largest = |f: &dyn Fn(usize) -> f64| (0..3).map(f).fold(0.0, f64::max);
        let area_at_bias = self.area_at_bias_m2;
        let p = prior.reference_pressure_pa;
        let f = &self.friction;
        let coulomb = f.coulomb_n + f.coulomb_per_pa * p;
        let sigma_f = std("coulomb_n").hypot(p * std("coulomb_per_pa"));
        let half = (3.0 * sigma_f / coulomb).max(CalibratedPrior::FRICTION_FLOOR);
        let half = if half.is_finite() { half.min(0.9) } else { 0.9 };
        CalibratedPrior {
            disturbance_n_m: 3.0 * self.residual_rms_n_m,
            area_m2: largest(&|i| 3.0 * std(&format!("gain_{}", i + 1)) * area_at_bias),
            area_shape_m2: largest(&|i| {
                3.0 * std(&format!("area_slope_{}_m2_per_m", i + 1)) * prior.shape_span_m
            }),
            residual_force_n: largest(&|i| 3.0 * std(&format!("residual_offset_{}_n", i + 1))),
            friction_factor: [1.0 - half, 1.0 + half],
        }
    }

    /// The nominal-model file: `base` with the fitted friction and gravity
    /// torque, the corrections, the estimator's box from `prior`'s span and
    /// reference pressure, and the provenance.
    pub fn nominal_file(
        &self,
        base: &Model,
        prior: &EstimatorPrior,
        source: &str,
        rig: &str,
    ) -> NominalFile {
        let mut model = base.clone();
        model.friction = self.friction.clone();
        model.platform.mass_kg *= self.gravity_scale;
        NominalFile {
            prior: Some(self.prior(prior)),
            model,
            corrections: self.corrections(),
            provenance: Provenance {
                source: source.to_owned(),
                rig: rig.to_owned(),
                observations: u32::try_from(self.observations).unwrap_or(u32::MAX),
                residual_rms_n_m: self.residual_rms_n_m,
                rest_hysteresis_n_m: self.rest_hysteresis_n_m,
                columns_full: self.columns_full.clone(),
                singular_values_full: self.singular_values_full.clone(),
                columns_fit: self.columns_fit.clone(),
                singular_values_fit: self.singular_values_fit.clone(),
                condition_number_fit: self.condition_number_fit,
                directions: self.directions.clone(),
                fitted: self.estimates.clone(),
                pinned: self.pins.clone(),
            },
        }
    }

    /// The fit in words, for the terminal.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        let sv = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.3e}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        s.push_str(&format!(
            "{} observations ({} without a posture), torque residual RMS {:.4} N·m (held {:.4}, ramps {:.4})\n",
            self.observations,
            self.skipped,
            self.residual_rms_n_m,
            self.residual_rms_hold_ramp_n_m[0],
            self.residual_rms_hold_ramp_n_m[1]
        ));
        s.push_str(&format!(
            "held postures, half the difference between the two approach sides: {:.4} N·m RMS\n",
            self.rest_hysteresis_n_m
        ));
        s.push_str("fitted:\n");
        for e in &self.estimates {
            s.push_str(&format!(
                "  {:<24} {:>12} {}\n",
                e.name,
                e.value_text(),
                e.std_error_text()
            ));
        }
        s.push_str(&format!(
            "singular values, unpinned ({}): {}\n",
            self.columns_full.join(", "),
            sv(&self.singular_values_full)
        ));
        s.push_str(&format!(
            "singular values, fitted ({}): {}\ncondition number {:.1}\n",
            self.columns_fit.join(", "),
            sv(&self.singular_values_fit),
            self.condition_number_fit
        ));
        for d in &self.directions {
            s.push_str(&format!("{d}\n"));
        }
        s.push_str("not identifiable from posture and pressure, pinned:\n");
        for p in &self.pins {
            s.push_str(&format!("  {}\n    → {} [{}]\n", p.what, p.to, p.evidence));
        }
        s
    }
}
