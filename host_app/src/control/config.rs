//! Controller configuration: the paper's Sec. V gains as defaults, in TOML, checked key by key.
//!
//! Reading notes carried over from the paper (DESIGN.md): its "K1" is K_c
//! of (38); its γ_d2/γ_d3 are the rates of d̂c1 (46) and d̂c2 (55); β_t has
//! eight entries (d_t0 is a 2-vector) so β_t(0) and γ1(0) get eight; its
//! K_3s lists two entries for three muscles. The node-side gains (K3, K3s,
//! ε3, γ_d3) live in the node firmware's configuration.

use serde::{Deserialize, Serialize};

/// Which controller runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// Integrated direct/indirect adaptive robust control.
    Diarc,
    /// Direct adaptive robust control, the paper's baseline.
    Darc,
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
    /// Bound of |d̂c1|, N·m.
    pub dc1_max_n_m: f64,
    /// The velocity the nominal friction of the model compensation is
    /// taken at (optional key, default `measured`, the paper's choice).
    #[serde(default)]
    pub friction_velocity: FrictionVelocity,
}

/// Where the model compensation evaluates the nominal friction F_f0(x, ẋ, p).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionVelocity {
    /// At the filtered, measured θ̇: the paper's (42).
    #[default]
    Measured,
    /// At the reference's θ̇_d (Yao's desired compensation): the friction's
    /// sign then flips with the trajectory, not with the noisy and lagging
    /// velocity estimate. The estimator still sees the measured velocity.
    Desired,
}

/// DIARC's composite-error estimator (14)–(31), with Remark 3's gate (63).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiarcEstimator {
    /// Weights ω1, ω2, ω3 of the three prediction errors.
    pub weights: [f64; 3],
    /// Forgetting factors α1, α2, α3, 1/s.
    pub forgetting: [f64; 3],
    /// Corner χ of the filter H_f = χ/(s + χ), rad/s.
    pub filter_rad_s: f64,
    /// Typical size of each parameter of β_t = [d_t0x, d_t0y, a1, a2, b1,
    /// b2, af1, af2]: the estimator works on β_t / scale.
    pub scale: [f64; 8],
    /// γ1(0), the initial rate matrix (diagonal), in units of `scale`.
    pub gamma0: [f64; 8],
    /// Bound ρ_M on λmax(γ1): forgetting is suspended beyond it.
    pub gamma_max: f64,
    /// β_t(0).
    pub beta0: [f64; 8],
    /// Lower bounds of β_t.
    pub beta_min: [f64; 8],
    /// Upper bounds of β_t.
    pub beta_max: [f64; 8],
    /// Rate limit of (11) on ‖dβ̂/dt‖.
    pub beta_rate_max: f64,
    /// Window T of the excitation gate (63), s.
    pub excitation_window_s: f64,
    /// k_p of (63): the estimate moves only after a window whose weighted
    /// information matrix has its smallest eigenvalue above this.
    pub excitation_min: f64,
}

/// DARC's gradient adaptation on the tracking error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DarcAdaptation {
    /// Adaptation rates over [a1, a2, b1, b2, af1, af2] (the paper's six);
    /// DARC leaves d_t0 to the fast adaptation d̂c1.
    pub gamma: [f64; 6],
}

/// The pressure allocation (43).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Allocation {
    /// Null-space pressure p̄0 of every muscle, Pa gauge (sets the stiffness).
    pub null_space_pa: f64,
    /// p_d is kept this far below the supply, Pa.
    pub supply_margin_pa: f64,
    /// Corner of the filtered differentiation that gives ṗ_dc, rad/s.
    pub p_dot_filter_rad_s: f64,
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

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Not TOML, an unknown or missing key, a wrong type.
    #[error("{path}: {message}")]
    Parse {
        /// Where it came from.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// A value outside its valid range.
    #[error("{path}: {key} = {value}: {rule}")]
    Invalid {
        /// Where it came from.
        path: String,
        /// The full key.
        key: String,
        /// The value.
        value: f64,
        /// What it must be.
        rule: &'static str,
    },
    /// The file could not be read.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        reason: std::io::Error,
    },
}

impl ControllerConfig {
    /// Parses and checks a configuration; `path` names it in errors.
    pub fn from_toml(text: &str, path: &str) -> Result<Self, ConfigError> {
        let c: ControllerConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_string(),
            message: e.to_string(),
        })?;
        c.check()
            .map_err(|(key, value, rule)| ConfigError::Invalid {
                path: path.to_string(),
                key,
                value,
                rule,
            })?;
        Ok(c)
    }

    /// Reads and checks a configuration file.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|reason| ConfigError::Io {
            path: shown.clone(),
            reason,
        })?;
        Self::from_toml(&text, &shown)
    }

    /// The paper's settings.
    pub fn paper() -> Result<Self, ConfigError> {
        Self::from_toml(DEFAULT_CONFIG_TOML, "host_app/config/paper.toml")
    }

    fn check(&self) -> Result<(), (String, f64, &'static str)> {
        let positive = |key: String, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((key, v, "must be a positive number"))
            }
        };
        let non_negative = |key: String, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err((key, v, "must be zero or positive"))
            }
        };
        let g = &self.gains;
        for i in 0..2 {
            positive(format!("gains.kc[{i}]"), g.kc[i])?;
            positive(format!("gains.k2[{i}]"), g.k2[i])?;
            non_negative(format!("gains.k2s[{i}]"), g.k2s[i])?;
            non_negative(format!("gains.gamma_dc1[{i}]"), g.gamma_dc1[i])?;
        }
        positive("gains.eps2".into(), g.eps2)?;
        non_negative("gains.dc1_max_n_m".into(), g.dc1_max_n_m)?;
        let d = &self.diarc;
        for i in 0..3 {
            non_negative(format!("diarc.weights[{i}]"), d.weights[i])?;
            non_negative(format!("diarc.forgetting[{i}]"), d.forgetting[i])?;
        }
        positive("diarc.filter_rad_s".into(), d.filter_rad_s)?;
        for i in 0..8 {
            positive(format!("diarc.gamma0[{i}]"), d.gamma0[i])?;
            positive(format!("diarc.scale[{i}]"), d.scale[i])?;
            let (lo, hi, b0) = (d.beta_min[i], d.beta_max[i], d.beta0[i]);
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err((
                    format!("diarc.beta_max[{i}]"),
                    hi,
                    "must be finite and at least beta_min",
                ));
            }
            if !(lo..=hi).contains(&b0) {
                return Err((
                    format!("diarc.beta0[{i}]"),
                    b0,
                    "must lie between beta_min and beta_max",
                ));
            }
        }
        positive("diarc.gamma_max".into(), d.gamma_max)?;
        positive("diarc.beta_rate_max".into(), d.beta_rate_max)?;
        positive("diarc.excitation_window_s".into(), d.excitation_window_s)?;
        non_negative("diarc.excitation_min".into(), d.excitation_min)?;
        for i in 0..6 {
            non_negative(format!("darc.gamma[{i}]"), self.darc.gamma[i])?;
        }
        let a = &self.allocation;
        non_negative("allocation.null_space_pa".into(), a.null_space_pa)?;
        non_negative("allocation.supply_margin_pa".into(), a.supply_margin_pa)?;
        positive("allocation.p_dot_filter_rad_s".into(), a.p_dot_filter_rad_s)?;
        positive("posture.omega_rad_s".into(), self.posture.omega_rad_s)?;
        positive("posture.damping".into(), self.posture.damping)?;
        Ok(())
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
        let e = edited("forgetting = [0.1,", "forgetting = [-0.1,").unwrap_err();
        assert!(e.to_string().contains("diarc.forgetting[0]"), "{e}");
        let e = edited("kc = [80.0,", "kc = [0.0,").unwrap_err();
        assert!(
            e.to_string().starts_with("test.toml: gains.kc[0] = 0"),
            "{e}"
        );
    }

    #[test]
    fn the_friction_velocity_is_measured_unless_asked_and_checked() {
        let paper = ControllerConfig::paper().unwrap();
        assert_eq!(paper.gains.friction_velocity, FrictionVelocity::Measured);
        let absent = edited("friction_velocity = \"measured\"", "").unwrap();
        assert_eq!(absent, paper);
        let desired = edited("\"measured\"", "\"desired\"").unwrap();
        assert_eq!(desired.gains.friction_velocity, FrictionVelocity::Desired);
        let e = edited("\"measured\"", "\"sideways\"").unwrap_err();
        assert!(e.to_string().contains("sideways"), "{e}");
    }
}
