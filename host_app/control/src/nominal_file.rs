//! Nominal-model files: the model the controller is given, a force correction per muscle, and where it came from.
//!
//! `pamrig calibrate` writes one; `pamrig run --nominal` and `pamrig gui
//! --nominal` read it in place of the plant file's `[nominal]`. `[model]`
//! has the schema of a plant file's `[nominal]`; `[corrections]` the
//! parameterisation of the truth plant's `[truth.errors]` (a gain on each
//! muscle's static force plus extra area and residual force polynomials);
//! `[provenance]` says what was fitted, what was pinned and the singular
//! values behind it. Unknown keys are refused and every value is checked,
//! with the full key named, as in plant files.

use serde::{Deserialize, Serialize};

use pamrig_sim::checked::{self, Checker, FileError};
use pamrig_sim::muscle::poly;
use pamrig_sim::params::Model;

use crate::config::EstimatorPrior;
use crate::model::{MuscleCorrection, NominalModel};

/// Why a nominal-model file was refused.
#[derive(Debug, thiserror::Error)]
pub enum NominalFileError {
    /// Not TOML, an unknown or missing key, a value out of range, or an
    /// unreadable file.
    #[error(transparent)]
    File(#[from] FileError),
    /// The file could not be written as TOML.
    #[error("writing the nominal model as TOML: {0}")]
    Serialize(#[from] toml::ser::Error),
}

/// A whole nominal-model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalFile {
    /// The model: platform, geometry, muscle, friction, valve, air.
    pub model: Model,
    /// Each muscle's deviation from `model.muscle`.
    pub corrections: Corrections,
    /// Where the file came from.
    pub provenance: Provenance,
    /// The estimator's box around this model, from the calibration's
    /// uncertainties (absent in files written before there was one: the
    /// configuration's prior then applies).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior: Option<CalibratedPrior>,
}

/// How far the estimator may move β_t from a calibrated model: each
/// half-width 3 standard errors of what the fit measured (never wider than
/// the configuration's prior, which was written for an uncalibrated model),
/// the friction's at least [`CalibratedPrior::FRICTION_FLOOR`] of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibratedPrior {
    /// |d_t0| per axis, N·m: 3 × the torque the fit left unexplained (RMS).
    pub disturbance_n_m: f64,
    /// |ΔA(x̄)|, m²: 3σ of the corrected area at the bias contraction, the largest muscle's.
    pub area_m2: f64,
    /// |ΔA's change over h|, m²: 3σ of the fitted area slope × h.
    pub area_shape_m2: f64,
    /// |ΔF_r(x̄)|, N: 3σ of the fitted residual offsets, the largest.
    pub residual_force_n: f64,
    /// The true Coulomb friction at p̄ lies between these multiples of the
    /// calibrated one: 1 ∓ 3σ_F / F.
    pub friction_factor: [f64; 2],
}

impl CalibratedPrior {
    /// The friction's half-width is at least this share of it: the fit's
    /// family (Coulomb + viscous) is not the rig's, and its σ is that of
    /// the family's best member.
    pub const FRICTION_FLOOR: f64 = 0.1;

    /// `base` with this box's half-widths, none wider than `base`'s.
    pub fn applied_to(&self, base: &EstimatorPrior) -> EstimatorPrior {
        EstimatorPrior {
            disturbance_n_m: self.disturbance_n_m.min(base.disturbance_n_m),
            area_m2: self.area_m2.min(base.area_m2),
            area_shape_m2: self.area_shape_m2.min(base.area_shape_m2),
            residual_force_n: self.residual_force_n.min(base.residual_force_n),
            friction_factor: self.friction_factor,
            ..base.clone()
        }
    }

    fn check_into(&self, c: &mut Checker<'_>) {
        c.non_negative("prior.disturbance_n_m", self.disturbance_n_m, 1e6);
        c.non_negative("prior.area_m2", self.area_m2, 1.0);
        c.non_negative("prior.area_shape_m2", self.area_shape_m2, 1.0);
        c.non_negative("prior.residual_force_n", self.residual_force_n, 1e6);
        let [lo, hi] = self.friction_factor;
        c.range("prior.friction_factor[0]", lo, 0.0, 1.0, false);
        c.range("prior.friction_factor[1]", hi, 1.0, 100.0, false);
    }
}

/// Per-muscle force corrections, muscles 1–3: `A_i = g_i A + ΔA_i`,
/// `F_r,i = g_i F_r + ΔF_r,i`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Corrections {
    /// Gain g_i on the static force A(x) p + F_r(x).
    pub force_gain: [f64; 3],
    /// Extra area ΔA_i(x) (cubic coefficients), m².
    pub area_m2: [[f64; 4]; 3],
    /// Extra residual force ΔF_r,i(x) (cubic coefficients), N.
    pub residual_force_n: [[f64; 4]; 3],
}

impl Corrections {
    /// No correction.
    pub fn none() -> Self {
        Self {
            force_gain: [1.0; 3],
            area_m2: [[0.0; 4]; 3],
            residual_force_n: [[0.0; 4]; 3],
        }
    }

    /// Muscle `i`'s correction.
    pub fn muscle(&self, i: usize) -> MuscleCorrection {
        MuscleCorrection {
            force_gain: self.force_gain[i],
            area_m2: self.area_m2[i],
            residual_force_n: self.residual_force_n[i],
        }
    }
}

/// Where a nominal model came from and what stands behind it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// What made the file, in words.
    pub source: String,
    /// The rig it was measured on.
    pub rig: String,
    /// Observations (held postures and ramp windows) the fit used.
    pub observations: u32,
    /// RMS of the fit's torque residual, N·m.
    pub residual_rms_n_m: f64,
    /// Half the residual difference of a posture held after an approach
    /// from either side, RMS, N·m: the hysteresis at rest the model leaves.
    #[serde(default)]
    pub rest_hysteresis_n_m: f64,
    /// Columns of the unpinned problem, in the order of `singular_values_full`.
    pub columns_full: Vec<String>,
    /// Singular values of the unpinned problem (columns scaled to unit norm).
    pub singular_values_full: Vec<f64>,
    /// Columns of the problem that was solved.
    pub columns_fit: Vec<String>,
    /// Its singular values (columns scaled to unit norm).
    pub singular_values_fit: Vec<f64>,
    /// Largest over smallest of `singular_values_fit`.
    pub condition_number_fit: f64,
    /// The weakest direction of each problem, in words.
    #[serde(default)]
    pub directions: Vec<String>,
    /// Fitted parameters.
    #[serde(default)]
    pub fitted: Vec<Estimate>,
    /// What the measurements cannot fix, and what it was pinned to.
    #[serde(default)]
    pub pinned: Vec<Pin>,
}

/// One fitted parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Estimate {
    /// Name (with its unit).
    pub name: String,
    /// Fitted value.
    pub value: f64,
    /// Standard error from the residual, taking the observations as independent.
    pub std_error: f64,
}

impl Estimate {
    /// Its value as `pamrig calibrate` prints it, e.g. `1.11729e0`.
    pub fn value_text(&self) -> String {
        format!("{:.5e}", self.value)
    }

    /// Its standard error as `pamrig calibrate` prints it, e.g. `± 6.4e-5`.
    pub fn std_error_text(&self) -> String {
        format!("± {:.1e}", self.std_error)
    }
}

/// A direction the measurements do not fix, and how it is fixed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pin {
    /// What is pinned, in words.
    pub what: String,
    /// To what.
    pub to: String,
    /// The evidence: the singular value of the direction (unit-norm columns)
    /// in the unpinned problem, or why it is not measured at all.
    pub evidence: String,
}

impl Pin {
    /// What is pinned and to what, in one line: `what → to`.
    pub fn text(&self) -> String {
        format!("{} → {}", self.what, self.to)
    }
}

/// Each muscle's contraction range over the postures within the geometry's
/// tilt limit, m, clamped to [0, the stroke] (the whole stroke if the
/// geometry gives none).
fn reachable_contractions_m(model: &Model) -> [(f64, f64); 3] {
    let stroke = model.muscle.max_contraction_m;
    let kinematics = pamrig_sim::kinematics::Kinematics::new(&model.geometry);
    let limit = model.geometry.tilt_limit_deg.to_radians();
    let mut reach = [(f64::INFINITY, f64::NEG_INFINITY); 3];
    for a in 0..=20 {
        for b in 0..=20 {
            let theta = nalgebra::Vector2::new(
                limit * (f64::from(a) / 10.0 - 1.0),
                limit * (f64::from(b) / 10.0 - 1.0),
            );
            let x = kinematics.contractions(&theta);
            for (r, x) in reach.iter_mut().zip(x.iter()) {
                if x.is_finite() {
                    *r = (r.0.min(*x), r.1.max(*x));
                }
            }
        }
    }
    reach.map(|(lo, hi)| {
        if lo <= hi {
            (lo.clamp(0.0, stroke), hi.clamp(0.0, stroke))
        } else {
            (0.0, stroke)
        }
    })
}

impl NominalFile {
    /// The plant file's `[nominal]` as a nominal file: no corrections.
    pub fn uncorrected(model: &Model, source: &str) -> Self {
        Self {
            model: model.clone(),
            corrections: Corrections::none(),
            provenance: Provenance {
                source: source.to_owned(),
                ..Provenance::default()
            },
            prior: None,
        }
    }

    /// The controller's model.
    pub fn nominal_model(&self) -> NominalModel {
        let c = &self.corrections;
        NominalModel::with_corrections(&self.model, &[0, 1, 2].map(|i| c.muscle(i)))
    }

    /// Parses and checks a nominal-model file; `path` names it in errors.
    pub fn from_toml(text: &str, path: &str) -> Result<Self, NominalFileError> {
        Ok(checked::parse(text, path, Self::check_into)?)
    }

    /// Reads and checks a nominal-model file from disk.
    pub fn load(path: &std::path::Path) -> Result<Self, NominalFileError> {
        let (text, shown) = checked::read(path)?;
        Self::from_toml(&text, &shown)
    }

    /// The file as TOML, with a header saying what it is.
    pub fn to_toml(&self) -> Result<String, NominalFileError> {
        let body = toml::to_string(self)?;
        Ok(format!(
            "# pamrig nominal model: the model the controller is given (`pamrig run --nominal`).\n\
             # [model] as a plant file's [nominal]; [corrections] per muscle as [truth.errors]:\n\
             # A_i = force_gain_i * A + area_m2_i, F_r,i = force_gain_i * F_r + residual_force_n_i.\n\
             # SI units; pressures in Pa gauge.\n\n{body}"
        ))
    }

    /// Checks every value, naming the first one out of range.
    pub fn check(&self, path: &str) -> Result<(), NominalFileError> {
        let mut c = Checker::new(path);
        self.check_into(&mut c);
        Ok(c.finish()?)
    }

    fn check_into(&self, c: &mut Checker<'_>) {
        self.model.check_into("model", c);
        if let Some(prior) = &self.prior {
            prior.check_into(c);
        }
        let co = &self.corrections;
        let mu = &self.model.muscle;
        let reach = reachable_contractions_m(&self.model);
        for (i, &(lo, hi)) in reach.iter().enumerate() {
            c.range(
                &format!("corrections.force_gain[{i}]"),
                co.force_gain[i],
                0.5,
                1.5,
                false,
            );
            c.finite(&format!("corrections.area_m2[{i}]"), &co.area_m2[i]);
            c.finite(
                &format!("corrections.residual_force_n[{i}]"),
                &co.residual_force_n[i],
            );
            // The corrected muscle must still pull wherever the rig can put
            // it: its effective area stays positive over the contractions the
            // postures within the tilt limit give (a fit need not hold out to
            // the muscle's full stroke, which the joint's stop never lets it
            // reach).
            for step in 0..=20 {
                let x = lo + (hi - lo) * f64::from(step) / 20.0;
                let a = co.force_gain[i] * poly(&mu.area_m2, x) + poly(&co.area_m2[i], x);
                if a.is_nan() || a <= 0.0 {
                    c.fail(
                        format!("corrections.area_m2[{i}]"),
                        format!("{:?}", co.area_m2[i]),
                        format!(
                            "the corrected area must stay positive over the contractions \
                             the rig reaches, {:.1}–{:.1} mm (A({:.1} mm) = {a:e} m²)",
                            lo * 1e3,
                            hi * 1e3,
                            x * 1e3
                        ),
                    );
                    break;
                }
            }
        }
        let p = &self.provenance;
        let closed = |c: &mut Checker<'_>, key: &str, v: f64, lo: f64, hi: f64| {
            c.range(key, v, lo, hi, false);
        };
        closed(
            c,
            "provenance.residual_rms_n_m",
            p.residual_rms_n_m,
            0.0,
            1e6,
        );
        closed(
            c,
            "provenance.rest_hysteresis_n_m",
            p.rest_hysteresis_n_m,
            0.0,
            1e6,
        );
        for (key, values, columns) in [
            (
                "provenance.singular_values_full",
                &p.singular_values_full,
                &p.columns_full,
            ),
            (
                "provenance.singular_values_fit",
                &p.singular_values_fit,
                &p.columns_fit,
            ),
        ] {
            for (k, v) in values.iter().enumerate() {
                closed(c, &format!("{key}[{k}]"), *v, 0.0, 1e12);
            }
            if values.len() > columns.len() {
                c.fail(
                    key,
                    format!("{} values", values.len()),
                    format!("at most one per column ({})", columns.len()),
                );
            }
        }
        if !p.singular_values_fit.is_empty() {
            closed(
                c,
                "provenance.condition_number_fit",
                p.condition_number_fit,
                1.0,
                f64::MAX,
            );
        }
        for (k, e) in p.fitted.iter().enumerate() {
            c.finite(&format!("provenance.fitted[{k}].value"), &[e.value]);
            closed(
                c,
                &format!("provenance.fitted[{k}].std_error"),
                e.std_error,
                0.0,
                f64::MAX,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector2, Vector3};
    use pamrig_sim::PlantFile;

    fn file() -> NominalFile {
        let plant = PlantFile::ideal_plant().unwrap();
        let mut f = NominalFile::uncorrected(&plant.nominal, "test");
        f.corrections.force_gain = [1.1, 0.9, 1.0];
        f.corrections.residual_force_n[2][0] = 15.0;
        f
    }

    #[test]
    fn a_written_file_reads_back_equal() {
        let f = file();
        let text = f.to_toml().unwrap();
        assert_eq!(NominalFile::from_toml(&text, "t.toml").unwrap(), f);
    }

    #[test]
    fn an_unknown_key_is_refused_by_name() {
        let text = file().to_toml().unwrap().replace(
            "[corrections]\n",
            "[corrections]\nforce_gian = [1.0, 1.0, 1.0]\n",
        );
        let e = NominalFile::from_toml(&text, "t.toml").unwrap_err();
        assert!(e.to_string().contains("force_gian"), "{e}");
    }

    #[test]
    fn a_gain_out_of_range_is_refused_by_its_full_key() {
        let mut f = file();
        f.corrections.force_gain[1] = 1.7;
        let e = NominalFile::from_toml(&f.to_toml().unwrap(), "t.toml").unwrap_err();
        assert!(
            e.to_string().contains("corrections.force_gain[1] = 1.7"),
            "{e}"
        );
        let mut f = file();
        f.model.platform.mass_kg = -1.0;
        let e = NominalFile::from_toml(&f.to_toml().unwrap(), "t.toml").unwrap_err();
        assert!(e.to_string().contains("model.platform.mass_kg"), "{e}");
    }

    #[test]
    fn corrections_reach_only_their_own_muscle() {
        let plain = NominalModel::new(&file().model);
        let corrected = file().nominal_model();
        let theta = Vector2::new(0.02, -0.03);
        let p = Vector3::new(2e5, 2.5e5, 1.5e5);
        let a = plain.terms(&theta, &Vector2::zeros(), &p);
        let b = corrected.terms(&theta, &Vector2::zeros(), &p);
        for r in 0..2 {
            assert!((b.f_t[(r, 0)] - 1.1 * a.f_t[(r, 0)]).abs() < 1e-12);
            assert!((b.f_t[(r, 1)] - 0.9 * a.f_t[(r, 1)]).abs() < 1e-12);
            assert!((b.f_t[(r, 2)] - a.f_t[(r, 2)]).abs() < 1e-12);
        }
        let m = plain.muscles();
        let (x, gain, extra) = (a.x, [1.1, 0.9, 1.0], [0.0, 0.0, 15.0]);
        let g_t = a.j.transpose()
            * Vector3::from_fn(|i, _| gain[i] * m[i].residual_force_n(x[i]) + extra[i]);
        assert!((b.g_t - g_t).norm() < 1e-9);
        assert_eq!(a.friction, b.friction);
    }
}
