//! Controller configuration: the paper's Sec. V gains as defaults, in TOML, checked key by key.
//!
//! Reading notes carried over from the paper (DESIGN.md): its "K1" is K_c
//! of (38); its γ_d2/γ_d3 are the rates of d̂c1 (46) and d̂c2 (55); β_t has
//! eight entries (d_t0 is a 2-vector) so β_t(0) and γ1(0) get eight; its
//! K_3s lists two entries for three muscles. The node-side gains (K3, K3s,
//! ε3, γ_d3) live in the node firmware's configuration.

use serde::{Deserialize, Serialize};

use pamrig_sim::checked::{self, Checker, FileError};

/// Which controller runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// Integrated direct/indirect adaptive robust control.
    Diarc,
    /// Direct adaptive robust control, the paper's baseline.
    Darc,
}

/// The paper's name: `DIARC`, `DARC`.
impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Diarc => "DIARC",
            Self::Darc => "DARC",
        })
    }
}

impl ControllerKind {
    /// Lower-case name, as on the command line: `diarc`, `darc`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Diarc => "diarc",
            Self::Darc => "darc",
        }
    }
}

/// The whole controller configuration (`pamrig run --config FILE`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Feedback gains shared by DIARC and DARC.
    pub gains: Gains,
    /// The composite-error estimator of DIARC.
    pub diarc: DiarcEstimator,
    /// The gradient adaptation of DARC.
    pub darc: DarcAdaptation,
    /// Pressure allocation (43).
    pub allocation: Allocation,
    /// Posture estimation from the lengths.
    pub posture: PostureFilter,
    /// What the session does about the bus (optional table).
    #[serde(default)]
    pub supervision: SupervisionConfig,
}

/// The session's supervision settings that live in the configuration file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisionConfig {
    /// What a foreign transmitter on the bus leads to (optional key,
    /// default `warn`).
    #[serde(default)]
    pub foreign_frames: ForeignPolicy,
}

/// What happens when another transmitter sends on an identifier the host or
/// a node owns (a frame the host receives on NMT, SYNC or a setpoint, or a
/// node's EMCY 0xFF30).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ForeignPolicy {
    /// Count the frames and report them as faults; the run goes on.
    #[default]
    Warn,
    /// Also send every node to its safe state (NMT Stop), as a lost node does.
    Stop,
}

impl ForeignPolicy {
    /// Lower-case name, as in the file: `warn`, `stop`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Warn => "warn",
            Self::Stop => "stop",
        }
    }
}

/// Step 1 gains, (38)–(48).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// K_c of (38) (the paper's "K1"), 1/s.
    pub kc: [f64; 2],
    /// K_2 of (42), N·m·s/rad.
    pub k2: [f64; 2],
    /// K_2s of (48), N·m.
    pub k2s: [f64; 2],
    /// ε_2 of (48), rad/s.
    pub eps2: f64,
    /// Rate of the fast adaptation d̂c1 (46) (the paper's γ_d2), per axis.
    pub gamma_dc1: [f64; 2],
    /// Bound of |d̂c1|, N·m, with `dc1_bound = "fixed"`.
    pub dc1_max_n_m: f64,
    /// Where the bound of |d̂c1| comes from (optional key, default `fixed`).
    #[serde(default)]
    pub dc1_bound: Dc1Bound,
    /// Whether d̂c1 stops integrating where it would ask more of a valve
    /// the node reports saturated (optional key, default `false`: measured
    /// worse than without on 4 of the 8 plant/calibration cases, better on
    /// 2; docs/realistic-plant.md).
    #[serde(default)]
    pub dc1_anti_windup: bool,
    /// The velocity the model compensation's friction, nominal and
    /// learned, is taken at (optional key, default `desired`).
    #[serde(default)]
    pub friction_velocity: FrictionVelocity,
    /// How sharply the desired compensation's friction changes sign at a
    /// reversal (optional key, default `model`).
    #[serde(default)]
    pub friction_flip: FrictionFlip,
}

/// DARC's default rates, picked on `realistic.toml` after calibration by a
/// sweep of one factor s over s·(0.1 w²), w the datasheet model's prior
/// half-widths (3e-4 m², 1e-4 m², 30 N, 15 N, 59 N, 16.9 N): s = 10 had the
/// lowest L2[e] there (docs/realistic-plant.md, "DARC's γ, in physical
/// units").
pub const DEFAULT_DARC_GAMMA_SI: [f64; 6] = [9e-8, 1e-8, 900.0, 225.0, 3500.0, 285.0];

fn default_darc_gamma_si() -> [f64; 6] {
    DEFAULT_DARC_GAMMA_SI
}

/// The bound of the fast adaptation d̂c1 (46).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dc1Bound {
    /// The largest model error the estimator's prior box admits at the
    /// operating point: d_t0's half-width plus |Φ| times the width of every
    /// muscle coordinate's interval, per axis (ARCHITECTURE.md, "The bound
    /// of d̂c1"). It narrows with the calibrated prior; measured worse than
    /// `fixed` on a plant outside the model's family.
    Prior,
    /// `dc1_max_n_m`, whatever the prior.
    #[default]
    Fixed,
}

/// The smoothing of sgn(ẋ_d) in the desired compensation's friction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionFlip {
    /// As fast as the valves can follow: tanh(ẋ_d / (|ẍ_d| t_flip)), the
    /// flip time t_flip from the largest Coulomb force the compensation may
    /// apply and the valves' pressure rate (ARCHITECTURE.md, "The friction
    /// flip"). Measured worse than `model` on the shipped plants.
    Valves,
    /// The model's own widths: the nominal friction's tanh(ẋ_d / v_s) and
    /// the correction's `sign_velocity_m_s`, whatever the trajectory's speed.
    #[default]
    Model,
}

/// Where the model compensation evaluates the nominal friction F_f0(x, ẋ, p).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionVelocity {
    /// At the filtered, measured θ̇: the paper's (42).
    Measured,
    /// At the reference's θ̇_d (Yao's desired compensation): the friction's
    /// sign then flips with the trajectory, not with the noisy and lagging
    /// velocity estimate. The estimator still sees the measured velocity.
    /// With the friction the estimator learns (two to four times the
    /// nominal), the measured rate's sign makes the loop chatter at every
    /// reversal; see docs/experiments.md, "DIARC's estimator".
    #[default]
    Desired,
}

/// DIARC's composite-error estimator (14)–(31), with Remark 3's gate (63).
///
/// Every number is in physical units or derived from ones that are; see
/// ARCHITECTURE.md ("The estimator's numbers") for the derivations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiarcEstimator {
    /// Weights ω1, ω2, ω3 of the three prediction errors (SI: 1/(N·m)²,
    /// 1/N², 1/m⁴).
    pub weights: [f64; 3],
    /// Forgetting factor α of (24), the same for the three errors (Remark 3
    /// ties the gate to the covariance bound only then), 1/s.
    pub forgetting_per_s: f64,
    /// Corner χ of the filter H_f = χ/(s + χ), rad/s.
    pub filter_rad_s: f64,
    /// The prior: the box β_t lives in.
    pub prior: EstimatorPrior,
    /// ρ_M: bound on λmax(γ1) in prior units (a coordinate's half-width is
    /// one unit). γ1(0) = ρ_M I, and the prior's information 1/ρ_M is never
    /// forgotten, so λmax(γ1) ≤ ρ_M always.
    pub covariance_max: f64,
    /// Rate limit (11): the estimate crosses its prior box, side to side,
    /// in no less than this time, s.
    pub sweep_time_s: f64,
    /// Window T of the excitation condition (63), s. Its threshold
    /// k_p = e^{αT}/ρ_M follows from ρ_M (Remark 3).
    pub excitation_window_s: f64,
    /// Hold β̂_t at zero (the nominal model) while the estimator still runs
    /// and reports: the baseline "DIARC without its indirect half".
    #[serde(default)]
    pub freeze: bool,
}

/// The prior of β_t: what the rig's corrections can be, in physical units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorPrior {
    /// |d_t0| per axis, N·m.
    pub disturbance_n_m: f64,
    /// |ΔA(x̄)|, m².
    pub area_m2: f64,
    /// |change of ΔA over h beyond proportion|, m².
    pub area_shape_m2: f64,
    /// |ΔF_r(x̄)|, N.
    pub residual_force_n: f64,
    /// |change of ΔF_r over h beyond proportion|, N.
    pub residual_shape_n: f64,
    /// The true Coulomb friction at (x̄, p̄) lies between these multiples of
    /// the nominal one.
    pub friction_factor: [f64; 2],
    /// |change of the friction correction over h|, as a multiple of the
    /// nominal Coulomb friction at p̄.
    pub friction_shape_factor: f64,
    /// h, the span of contraction over which the shapes are measured, m.
    pub shape_span_m: f64,
    /// p̄, the pressure at which the friction correction is measured, Pa gauge.
    pub reference_pressure_pa: f64,
    /// The friction columns take sgn(ẋ) as tanh(ẋ / this), m/s.
    pub sign_velocity_m_s: f64,
}

/// DARC's gradient adaptation on the tracking error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DarcAdaptation {
    /// Adaptation rates Γ of β̂' = −Γ Φ_dᵀ z2 over β_t's six muscle
    /// coordinates (the centred basis of [`crate::parameters`]: area level
    /// and shape, residual level and shape, friction level and shape), in
    /// physical units [β_k]²/(N·m·rad): m⁴/(N·m·rad) for the two area
    /// coordinates, N/(m·rad) for the four force ones. Φ_d is the regressor
    /// the compensation applies (at the desired rate). Physical units keep
    /// the gain where it was tuned when a calibration narrows the box.
    /// DARC leaves d_t0 to the fast adaptation d̂c1. Optional key, default
    /// [`DEFAULT_DARC_GAMMA_SI`].
    #[serde(default = "default_darc_gamma_si")]
    pub gamma_si: [f64; 6],
    /// The rates in prior units of earlier versions: refused with a note
    /// on how to convert (they scaled with the box's half-widths).
    #[serde(default, skip_serializing)]
    pub gamma: Option<[f64; 6]>,
}

/// The pressure allocation (43).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Allocation {
    /// Null-space pressure p̄0 of every muscle, Pa gauge (sets the stiffness).
    pub null_space_pa: f64,
    /// p_d is kept this far below the supply, Pa.
    pub supply_margin_pa: f64,
    /// How ṗ_dc of (51) is computed.
    #[serde(default)]
    pub p_dot: PDot,
    /// Corner of the filtered differentiation that gives ṗ_dc with
    /// `p_dot = "filtered"`, rad/s.
    pub p_dot_filter_rad_s: f64,
}

/// Where ṗ_dc, the calculable part of ṗ_d in (51), comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PDot {
    /// The chain rule of (51): p_d's rate along t, θ̂ (at θ̇̂), θ̇̂ (at θ̈̂),
    /// the reference (to θ⃛_d), β̂ and d̂c1 (at their last steps' rates); the
    /// measured pressure held. No lag.
    #[default]
    Analytic,
    /// p_d differentiated and low-passed at `p_dot_filter_rad_s`: lags by
    /// about 1/corner.
    Filtered,
}

/// The second-order differentiator that gives θ̇ and θ̈ from the posture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PostureFilter {
    /// Natural frequency, rad/s.
    pub omega_rad_s: f64,
    /// Damping ratio.
    pub damping: f64,
}

/// The shipped defaults, `host_app/config/paper.toml`.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../../config/paper.toml");

/// Why a configuration was refused: not TOML, an unknown or missing key,
/// a wrong type, a value outside its valid range, an unreadable file.
pub type ConfigError = FileError;

impl ControllerConfig {
    /// Parses and checks a configuration; `path` names it in errors.
    pub fn from_toml(text: &str, path: &str) -> Result<Self, ConfigError> {
        checked::parse(text, path, Self::check_into)
    }

    /// Reads and checks a configuration file.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        let (text, shown) = checked::read(path)?;
        Self::from_toml(&text, &shown)
    }

    /// The paper's settings.
    pub fn paper() -> Result<Self, ConfigError> {
        Self::from_toml(DEFAULT_CONFIG_TOML, "host_app/config/paper.toml")
    }

    fn check_into(&self, c: &mut Checker<'_>) {
        let positive = |c: &mut Checker<'_>, key: String, v: f64| {
            c.require(
                v.is_finite() && v > 0.0,
                key,
                v,
                "must be a positive number",
            );
        };
        let non_negative = |c: &mut Checker<'_>, key: String, v: f64| {
            c.require(
                v.is_finite() && v >= 0.0,
                key,
                v,
                "must be zero or positive",
            );
        };
        let g = &self.gains;
        for i in 0..2 {
            positive(c, format!("gains.kc[{i}]"), g.kc[i]);
            positive(c, format!("gains.k2[{i}]"), g.k2[i]);
            non_negative(c, format!("gains.k2s[{i}]"), g.k2s[i]);
            non_negative(c, format!("gains.gamma_dc1[{i}]"), g.gamma_dc1[i]);
        }
        positive(c, "gains.eps2".into(), g.eps2);
        non_negative(c, "gains.dc1_max_n_m".into(), g.dc1_max_n_m);
        let d = &self.diarc;
        for i in 0..3 {
            non_negative(c, format!("diarc.weights[{i}]"), d.weights[i]);
        }
        non_negative(c, "diarc.forgetting_per_s".into(), d.forgetting_per_s);
        positive(c, "diarc.filter_rad_s".into(), d.filter_rad_s);
        positive(c, "diarc.covariance_max".into(), d.covariance_max);
        positive(c, "diarc.sweep_time_s".into(), d.sweep_time_s);
        positive(c, "diarc.excitation_window_s".into(), d.excitation_window_s);
        let pr = &d.prior;
        for (key, v) in [
            ("disturbance_n_m", pr.disturbance_n_m),
            ("area_m2", pr.area_m2),
            ("area_shape_m2", pr.area_shape_m2),
            ("residual_force_n", pr.residual_force_n),
            ("residual_shape_n", pr.residual_shape_n),
            ("friction_shape_factor", pr.friction_shape_factor),
            ("shape_span_m", pr.shape_span_m),
            ("reference_pressure_pa", pr.reference_pressure_pa),
            ("sign_velocity_m_s", pr.sign_velocity_m_s),
        ] {
            positive(c, format!("diarc.prior.{key}"), v);
        }
        let [lo, hi] = pr.friction_factor;
        c.require(
            lo.is_finite() && (0.0..=1.0).contains(&lo),
            "diarc.prior.friction_factor[0]",
            lo,
            "must lie in [0, 1]: the nominal friction is inside the prior",
        );
        c.require(
            hi.is_finite() && hi >= 1.0,
            "diarc.prior.friction_factor[1]",
            hi,
            "must be at least 1: the nominal friction is inside the prior",
        );
        if let Some(old) = self.darc.gamma {
            c.fail(
                "darc.gamma",
                format!("{old:?}"),
                "is no longer read: give darc.gamma_si, the rates in physical units \
                 (γ_si = γ · w², w the prior box's half-widths: the old default 0.1 is \
                 gamma_si = [9e-9, 1e-9, 90, 22.5, 350, 28.5] on the datasheet model)",
            );
        }
        for i in 0..6 {
            non_negative(c, format!("darc.gamma_si[{i}]"), self.darc.gamma_si[i]);
        }
        let a = &self.allocation;
        non_negative(c, "allocation.null_space_pa".into(), a.null_space_pa);
        non_negative(c, "allocation.supply_margin_pa".into(), a.supply_margin_pa);
        positive(
            c,
            "allocation.p_dot_filter_rad_s".into(),
            a.p_dot_filter_rad_s,
        );
        positive(c, "posture.omega_rad_s".into(), self.posture.omega_rad_s);
        positive(c, "posture.damping".into(), self.posture.damping);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn edited(from: &str, to: &str) -> Result<ControllerConfig, ConfigError> {
        assert!(DEFAULT_CONFIG_TOML.contains(from), "{from}");
        ControllerConfig::from_toml(&DEFAULT_CONFIG_TOML.replacen(from, to, 1), "test.toml")
    }

    #[test]
    fn unknown_keys_and_invalid_values_are_refused_by_name() {
        let e = edited("eps2 = 0.03", "eps2 = 0.03\nesp2 = 1.0").unwrap_err();
        assert!(e.to_string().contains("esp2"), "{e}");
        let e = edited("weights = [1.0,", "weights = [-1.0,").unwrap_err();
        assert!(e.to_string().contains("diarc.weights[0]"), "{e}");
        let e = edited("forgetting_per_s = 0.05", "forgetting_per_s = -0.05").unwrap_err();
        assert!(e.to_string().contains("diarc.forgetting_per_s"), "{e}");
        let e = edited("friction_factor = [0.5,", "friction_factor = [1.5,").unwrap_err();
        assert!(
            e.to_string().contains("diarc.prior.friction_factor[0]"),
            "{e}"
        );
        let e = edited("sweep_time_s", "sweep_time").unwrap_err();
        assert!(e.to_string().contains("sweep_time"), "{e}");
        let e = edited("kc = [80.0,", "kc = [0.0,").unwrap_err();
        assert!(
            e.to_string().starts_with("test.toml: gains.kc[0] = 0"),
            "{e}"
        );
    }

    #[test]
    fn darc_rates_in_prior_units_are_refused_with_how_to_convert() {
        let paper = ControllerConfig::paper().unwrap();
        assert_eq!(paper.darc.gamma_si, DEFAULT_DARC_GAMMA_SI);
        let e = edited(
            "[darc]\n",
            "[darc]\ngamma = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n",
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("darc.gamma") && e.to_string().contains("gamma_si"),
            "{e}"
        );
        let e = edited("gamma_si = [9.0e-8,", "gamma_si = [-9.0e-8,").unwrap_err();
        assert!(e.to_string().contains("darc.gamma_si[0]"), "{e}");
        let bound = edited("\ndc1_bound = \"fixed\"", "\ndc1_bound = \"prior\"").unwrap();
        assert_eq!(bound.gains.dc1_bound, Dc1Bound::Prior);
        assert_eq!(paper.gains.dc1_bound, Dc1Bound::Fixed);
        assert!(!paper.gains.dc1_anti_windup);
        let e = edited("\ndc1_bound = \"fixed\"", "\ndc1_bound = \"both\"").unwrap_err();
        assert!(e.to_string().contains("both"), "{e}");
    }

    #[test]
    fn the_friction_velocity_is_desired_unless_asked_and_checked() {
        let paper = ControllerConfig::paper().unwrap();
        assert_eq!(paper.gains.friction_velocity, FrictionVelocity::Desired);
        let absent = edited("friction_velocity = \"desired\"", "").unwrap();
        assert_eq!(absent, paper);
        let measured = edited("\"desired\"", "\"measured\"").unwrap();
        assert_eq!(measured.gains.friction_velocity, FrictionVelocity::Measured);
        let e = edited("\"desired\"", "\"sideways\"").unwrap_err();
        assert!(e.to_string().contains("sideways"), "{e}");
    }

    #[test]
    fn the_foreign_frame_policy_is_warn_unless_asked_and_checked_by_name() {
        let paper = ControllerConfig::paper().unwrap();
        assert_eq!(paper.supervision.foreign_frames, ForeignPolicy::Warn);
        let absent = edited("[supervision]\nforeign_frames = \"warn\"", "").unwrap();
        assert_eq!(absent, paper);
        let stop = edited("foreign_frames = \"warn\"", "foreign_frames = \"stop\"").unwrap();
        assert_eq!(stop.supervision.foreign_frames, ForeignPolicy::Stop);
        let e = edited("foreign_frames = \"warn\"", "foreign_frames = \"ignore\"").unwrap_err();
        assert!(
            e.to_string().contains("ignore") && e.to_string().contains("foreign_frames"),
            "{e}"
        );
        let e = edited("foreign_frames = ", "foreign_fames = ").unwrap_err();
        assert!(e.to_string().contains("foreign_fames"), "{e}");
    }
}
