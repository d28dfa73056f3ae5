//! Reference trajectories of the posture θ = (θx, θy) with analytic derivatives up to the third.

use std::f64::consts::TAU;

use nalgebra::Vector2;

/// Desired posture and its derivatives at one instant (rad, rad/s, rad/s², rad/s³).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference {
    /// Posture θ, rad.
    pub theta: Vector2<f64>,
    /// First derivative θ̇, rad/s.
    pub theta_dot: Vector2<f64>,
    /// Second derivative θ̈, rad/s².
    pub theta_ddot: Vector2<f64>,
    /// Third derivative, rad/s³.
    pub theta_dddot: Vector2<f64>,
}

impl Reference {
    /// At rest at `theta_rad`.
    pub fn still(theta_rad: [f64; 2]) -> Self {
        Self::from_axes([theta_rad[0], 0.0, 0.0, 0.0], [theta_rad[1], 0.0, 0.0, 0.0])
    }

    /// From each axis's value and first three derivatives.
    fn from_axes(x: [f64; 4], y: [f64; 4]) -> Self {
        let v = |k: usize| Vector2::new(x[k], y[k]);
        Self {
            theta: v(0),
            theta_dot: v(1),
            theta_ddot: v(2),
            theta_dddot: v(3),
        }
    }
}

/// How long the sines take to start from rest unless told otherwise, s.
pub const DEFAULT_START_RAMP_S: f64 = 2.0;

fn default_start_ramp_s() -> f64 {
    DEFAULT_START_RAMP_S
}

/// A trajectory: analytic derivatives up to the third.
///
/// The sines start from rest: over their first `start_ramp_s` seconds the
/// deviation from the posture at t = 0 is weighted by the smooth step s(t /
/// `start_ramp_s`) (the one of [`Trajectory::SmoothStep`]), so the reference
/// and its first three derivatives are continuous at t = 0 and at the ramp's
/// end, and bounded throughout (Theorem 1 of the paper assumes a bounded
/// reference with bounded higher derivatives). Before t = 0 a sine holds its
/// posture at t = 0.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Trajectory {
    /// θ_k(t) = A_k sin(2π t / T + φ_k) per axis.
    Sine {
        /// A_k, rad.
        amplitude_rad: [f64; 2],
        /// T, s.
        period_s: f64,
        /// φ_k, rad.
        phase_rad: [f64; 2],
        /// Length of the C³ start from rest, s ([`Trajectory::at`]); 0 starts the sine at once.
        #[serde(default = "default_start_ramp_s")]
        start_ramp_s: f64,
    },
    /// From `from_rad` to `to_rad` starting at `start_s` over `duration_s`, continuous up to
    /// the third derivative: θ = from + (to − from) s(τ), s(τ) = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷,
    /// τ = (t − start)/duration clamped to [0, 1].
    SmoothStep {
        /// Posture until `start_s`, rad.
        from_rad: [f64; 2],
        /// Posture from `start_s + duration_s` on, rad.
        to_rad: [f64; 2],
        /// Start of the move, s.
        start_s: f64,
        /// Length of the move, s.
        duration_s: f64,
    },
    /// The paper's Sec. V-D time-varying sine θ_k = A_k sin(2π t / T): amplitudes `before_rad`
    /// for t < `switch_s`, `after_rad` from then on. The posture is continuous at the switch
    /// only if sin(2π switch / T) = 0; the derivatives jump (as in the paper).
    VaryingSine {
        /// A_k before the switch, rad.
        before_rad: [f64; 2],
        /// A_k from the switch on, rad.
        after_rad: [f64; 2],
        /// T, s.
        period_s: f64,
        /// Time of the switch, s.
        switch_s: f64,
        /// Length of the C³ start from rest, s ([`Trajectory::at`]); 0 starts the sine at once.
        #[serde(default = "default_start_ramp_s")]
        start_ramp_s: f64,
    },
    /// A constant posture.
    Hold {
        /// The posture, rad.
        theta_rad: [f64; 2],
    },
}

/// A person's description: `sine 3°/5°, 15 s period`, angles in degrees.
impl std::fmt::Display for Trajectory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let deg = |v: [f64; 2]| {
            format!(
                "{}°/{}°",
                round(v[0].to_degrees()),
                round(v[1].to_degrees())
            )
        };
        match *self {
            Self::Sine {
                amplitude_rad,
                period_s,
                phase_rad,
                start_ramp_s,
            } => {
                write!(
                    f,
                    "sine {}, {} s period",
                    deg(amplitude_rad),
                    round(period_s)
                )?;
                if phase_rad != [0.0, 0.0] {
                    write!(f, ", phase {}", deg(phase_rad))?;
                }
                write_ramp(f, start_ramp_s)
            }
            Self::SmoothStep {
                from_rad,
                to_rad,
                start_s,
                duration_s,
            } => write!(
                f,
                "smooth step {} to {} from {} s over {} s",
                deg(from_rad),
                deg(to_rad),
                round(start_s),
                round(duration_s)
            ),
            Self::VaryingSine {
                before_rad,
                after_rad,
                period_s,
                switch_s,
                start_ramp_s,
            } => {
                write!(
                    f,
                    "varying sine {} then {} from {} s, {} s period",
                    deg(before_rad),
                    deg(after_rad),
                    round(switch_s),
                    round(period_s)
                )?;
                write_ramp(f, start_ramp_s)
            }
            Self::Hold { theta_rad } => write!(f, "hold at {}", deg(theta_rad)),
        }
    }
}

/// The start from rest, when there is one.
fn write_ramp(f: &mut std::fmt::Formatter<'_>, start_ramp_s: f64) -> std::fmt::Result {
    if start_ramp_s > 0.0 {
        write!(f, ", from rest over {} s", round(start_ramp_s))
    } else {
        Ok(())
    }
}

/// A number as a person writes it: at most four decimals, no trailing zeros.
fn round(v: f64) -> String {
    let text = format!("{v:.4}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" {
        "0".to_owned()
    } else {
        text.to_owned()
    }
}

/// s(τ) and its first three derivatives with respect to τ, for τ in [0, 1].
fn smooth_step(tau: f64) -> [f64; 4] {
    let (t2, u) = (tau * tau, 1.0 - tau);
    [
        t2 * t2 * (35.0 - 84.0 * tau + 70.0 * t2 - 20.0 * t2 * tau),
        140.0 * t2 * tau * u * u * u,
        420.0 * t2 * u * u * (1.0 - 2.0 * tau),
        840.0 * tau * (1.0 - 6.0 * tau + 10.0 * t2 - 5.0 * t2 * tau),
    ]
}

/// A sin(ω t + φ) and its first three derivatives.
fn sine(amplitude: f64, omega: f64, phase: f64, t_s: f64) -> [f64; 4] {
    let (s, c) = (omega * t_s + phase).sin_cos();
    let (a1, a2) = (amplitude * omega, amplitude * omega * omega);
    [amplitude * s, a1 * c, -a2 * s, -a2 * omega * c]
}

/// The reference `raw` gives, started from rest over `ramp_s`: θ₀ + e(t)·(θ(t) − θ₀)
/// with θ₀ = θ(0) and e(t) = s(t / ramp_s), derivatives by Leibniz's rule.
fn started(raw: impl Fn(f64) -> Reference, ramp_s: f64, t_s: f64) -> Reference {
    // A NaN ramp (refused by `validate`) counts as none.
    if ramp_s.is_nan() || ramp_s <= 0.0 || t_s >= ramp_s {
        return raw(t_s);
    }
    let origin = raw(0.0).theta;
    if t_s <= 0.0 {
        return Reference::still([origin.x, origin.y]);
    }
    let s = smooth_step(t_s / ramp_s);
    let e = [
        s[0],
        s[1] / ramp_s,
        s[2] / (ramp_s * ramp_s),
        s[3] / (ramp_s * ramp_s * ramp_s),
    ];
    let r = raw(t_s);
    let g = [r.theta - origin, r.theta_dot, r.theta_ddot, r.theta_dddot];
    Reference {
        theta: origin + g[0] * e[0],
        theta_dot: g[0] * e[1] + g[1] * e[0],
        theta_ddot: g[0] * e[2] + g[1] * (2.0 * e[1]) + g[2] * e[0],
        theta_dddot: g[0] * e[3] + g[1] * (3.0 * e[2]) + g[2] * (3.0 * e[1]) + g[3] * e[0],
    }
}

/// Refuses a non-finite value.
fn finite(name: &str, value: f64) -> Result<(), String> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(format!("trajectory.{name} must be finite, got {value}"))
    }
}

/// Refuses both components' non-finite values, naming the index.
fn finite_pair(name: &str, values: [f64; 2]) -> Result<(), String> {
    values
        .iter()
        .enumerate()
        .try_for_each(|(k, v)| finite(&format!("{name}[{k}]"), *v))
}

/// Refuses a value that is not finite and > 0.
fn positive(name: &str, value: f64) -> Result<(), String> {
    finite(name, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(format!("trajectory.{name} must be > 0, got {value}"))
    }
}

/// Refuses a value that is not finite and ≥ 0.
fn non_negative(name: &str, value: f64) -> Result<(), String> {
    finite(name, value)?;
    if value >= 0.0 {
        Ok(())
    } else {
        Err(format!("trajectory.{name} must be ≥ 0, got {value}"))
    }
}

impl Trajectory {
    /// The reference at `t_s`. A NaN time gives a NaN reference (except for `Hold`); it never panics.
    pub fn at(&self, t_s: f64) -> Reference {
        match *self {
            Self::Sine {
                amplitude_rad: a,
                period_s,
                phase_rad: p,
                start_ramp_s,
            } => {
                let w = TAU / period_s;
                let raw = |t| Reference::from_axes(sine(a[0], w, p[0], t), sine(a[1], w, p[1], t));
                started(raw, start_ramp_s, t_s)
            }
            Self::SmoothStep {
                from_rad,
                to_rad,
                start_s,
                duration_s,
            } => {
                let tau = (t_s - start_s) / duration_s;
                if tau <= 0.0 {
                    return Reference::still(from_rad);
                }
                if tau >= 1.0 {
                    return Reference::still(to_rad);
                }
                let s = smooth_step(tau);
                let axis = |k: usize| {
                    let d = to_rad[k] - from_rad[k];
                    let (d1, d2) = (d / duration_s, d / (duration_s * duration_s));
                    [
                        from_rad[k] + d * s[0],
                        d1 * s[1],
                        d2 * s[2],
                        d2 / duration_s * s[3],
                    ]
                };
                Reference::from_axes(axis(0), axis(1))
            }
            Self::VaryingSine {
                before_rad,
                after_rad,
                period_s,
                switch_s,
                start_ramp_s,
            } => {
                let w = TAU / period_s;
                let raw = |t| {
                    let a = if t < switch_s { before_rad } else { after_rad };
                    Reference::from_axes(sine(a[0], w, 0.0, t), sine(a[1], w, 0.0, t))
                };
                started(raw, start_ramp_s, t_s)
            }
            Self::Hold { theta_rad } => Reference::still(theta_rad),
        }
    }

    /// The paper's sine: θx = 3° sin(2πt/15 s), θy = 5° sin(2πt/15 s), no phase shift.
    pub fn paper_sine() -> Self {
        Self::Sine {
            amplitude_rad: [3f64.to_radians(), 5f64.to_radians()],
            period_s: 15.0,
            phase_rad: [0.0, 0.0],
            start_ramp_s: DEFAULT_START_RAMP_S,
        }
    }

    /// The paper's Sec. V-D sine: (3°, −6°) sin(2πt/15 s) until 45 s, then (6°, 1°).
    pub fn paper_varying() -> Self {
        Self::VaryingSine {
            before_rad: [3f64.to_radians(), (-6f64).to_radians()],
            after_rad: [6f64.to_radians(), 1f64.to_radians()],
            period_s: 15.0,
            switch_s: 45.0,
            start_ramp_s: DEFAULT_START_RAMP_S,
        }
    }

    /// A step of our choosing (not the paper's): from 0 to (2°, 3°), starting at 1 s, over 3 s.
    pub fn paper_step() -> Self {
        Self::SmoothStep {
            from_rad: [0.0, 0.0],
            to_rad: [2f64.to_radians(), 3f64.to_radians()],
            start_s: 1.0,
            duration_s: 3.0,
        }
    }

    /// Length of the final period for the e_F index, s: the period for sines, `None` otherwise.
    pub fn period_s(&self) -> Option<f64> {
        match *self {
            Self::Sine { period_s, .. } | Self::VaryingSine { period_s, .. } => Some(period_s),
            Self::SmoothStep { .. } | Self::Hold { .. } => None,
        }
    }

    /// How long the start from rest lasts, s (0 for the step and the hold,
    /// which start at rest by themselves).
    pub fn start_ramp_s(&self) -> f64 {
        match *self {
            Self::Sine { start_ramp_s, .. } | Self::VaryingSine { start_ramp_s, .. } => {
                start_ramp_s
            }
            Self::SmoothStep { .. } | Self::Hold { .. } => 0.0,
        }
    }

    /// The same trajectory started from rest over `start_ramp_s` (the step and the hold are unchanged).
    pub fn with_start_ramp_s(mut self, ramp_s: f64) -> Self {
        if let Self::Sine { start_ramp_s, .. } | Self::VaryingSine { start_ramp_s, .. } = &mut self
        {
            *start_ramp_s = ramp_s;
        }
        self
    }

    /// Checks the parameters: all finite, periods and durations > 0. The error names the field.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            Self::Sine {
                amplitude_rad,
                period_s,
                phase_rad,
                start_ramp_s,
            } => {
                finite_pair("amplitude_rad", amplitude_rad)?;
                finite_pair("phase_rad", phase_rad)?;
                positive("period_s", period_s)?;
                non_negative("start_ramp_s", start_ramp_s)
            }
            Self::SmoothStep {
                from_rad,
                to_rad,
                start_s,
                duration_s,
            } => {
                finite_pair("from_rad", from_rad)?;
                finite_pair("to_rad", to_rad)?;
                finite("start_s", start_s)?;
                positive("duration_s", duration_s)
            }
            Self::VaryingSine {
                before_rad,
                after_rad,
                period_s,
                switch_s,
                start_ramp_s,
            } => {
                finite_pair("before_rad", before_rad)?;
                finite_pair("after_rad", after_rad)?;
                positive("period_s", period_s)?;
                finite("switch_s", switch_s)?;
                non_negative("start_ramp_s", start_ramp_s)
            }
            Self::Hold { theta_rad } => finite_pair("theta_rad", theta_rad),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trajectory_reads_as_a_person_writes_it() {
        let sine = Trajectory::Sine {
            amplitude_rad: [3f64.to_radians(), 5f64.to_radians()],
            period_s: 15.0,
            phase_rad: [0.0, 0.0],
            start_ramp_s: 0.0,
        };
        assert_eq!(sine.to_string(), "sine 3°/5°, 15 s period");
        assert_eq!(
            Trajectory::paper_sine().to_string(),
            "sine 3°/5°, 15 s period, from rest over 2 s"
        );
        assert_eq!(
            Trajectory::paper_step().to_string(),
            "smooth step 0°/0° to 2°/3° from 1 s over 3 s"
        );
        assert_eq!(
            Trajectory::paper_varying().to_string(),
            "varying sine 3°/-6° then 6°/1° from 45 s, 15 s period, from rest over 2 s"
        );
        let hold = Trajectory::Hold {
            theta_rad: [0.0, -0.0],
        };
        assert_eq!(hold.to_string(), "hold at 0°/0°");
    }

    fn levels(r: &Reference) -> [Vector2<f64>; 4] {
        [r.theta, r.theta_dot, r.theta_ddot, r.theta_dddot]
    }

    /// Upper bounds of |s⁽ᵏ⁾(τ)| for τ in [0, 1], k = 0..=4.
    const S_MAX: [f64; 5] = [1.0, 2.1875, 7.52, 52.5, 840.0];

    /// Upper bounds of |dᵏθ/dtᵏ| for k = 0..=4 over all time.
    fn bounds(tr: &Trajectory) -> [f64; 5] {
        let max = |v: &[f64]| v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        // A sine of amplitude a started over r: Leibniz's rule on e·(θ − θ₀),
        // |θ − θ₀| ≤ 2a.
        let started = |a: f64, w: f64, r: f64| -> [f64; 5] {
            let g = [2.0 * a, a * w, a * w.powi(2), a * w.powi(3), a * w.powi(4)];
            if r <= 0.0 {
                return [a, g[1], g[2], g[3], g[4]];
            }
            let e: [f64; 5] = std::array::from_fn(|j| S_MAX[j] / r.powi(j as i32));
            let binomial = [
                [1.0, 0.0, 0.0, 0.0, 0.0],
                [1.0, 1.0, 0.0, 0.0, 0.0],
                [1.0, 2.0, 1.0, 0.0, 0.0],
                [1.0, 3.0, 3.0, 1.0, 0.0],
                [1.0, 4.0, 6.0, 4.0, 1.0],
            ];
            std::array::from_fn(|k| {
                let ramp: f64 = (0..=k).map(|j| binomial[k][j] * e[j] * g[k - j]).sum();
                ramp.max(g[k]) + if k == 0 { a } else { 0.0 }
            })
        };
        match *tr {
            Trajectory::Sine {
                amplitude_rad: a,
                period_s,
                start_ramp_s,
                ..
            } => started(max(&a), TAU / period_s, start_ramp_s),
            Trajectory::VaryingSine {
                before_rad: b,
                after_rad: a,
                period_s,
                start_ramp_s,
                ..
            } => started(max(&[a[0], a[1], b[0], b[1]]), TAU / period_s, start_ramp_s),
            Trajectory::SmoothStep {
                from_rad: f,
                to_rad: t,
                duration_s: d,
                ..
            } => {
                let step = max(&[t[0] - f[0], t[1] - f[1]]);
                std::array::from_fn(|k| step * S_MAX[k] / d.powi(k as i32))
            }
            Trajectory::Hold { .. } => [0.0; 5],
        }
    }

    fn examples() -> Vec<Trajectory> {
        vec![
            Trajectory::paper_sine(),
            Trajectory::Sine {
                amplitude_rad: [0.1, -0.05],
                period_s: 2.0,
                phase_rad: [0.3, -1.2],
                start_ramp_s: 0.0,
            },
            Trajectory::Sine {
                amplitude_rad: [0.1, -0.05],
                period_s: 2.0,
                phase_rad: [0.3, -1.2],
                start_ramp_s: 0.7,
            },
            Trajectory::paper_varying(),
            Trajectory::paper_step(),
            Trajectory::SmoothStep {
                from_rad: [0.02, -0.01],
                to_rad: [-0.03, 0.04],
                start_s: 10.0,
                duration_s: 0.5,
            },
            Trajectory::Hold {
                theta_rad: [0.01, -0.02],
            },
        ]
    }

    #[test]
    fn each_derivative_matches_the_finite_difference_of_the_one_below() {
        let h = 1e-4;
        for tr in examples() {
            let b = bounds(&tr);
            for j in 0..600 {
                let t = -3.0 + 0.1037 * f64::from(j);
                if let Trajectory::VaryingSine { switch_s, .. } = tr
                    && (t - switch_s).abs() <= h
                {
                    continue;
                }
                let (lo, mid, hi) = (
                    levels(&tr.at(t - h)),
                    levels(&tr.at(t)),
                    levels(&tr.at(t + h)),
                );
                for k in 0..3 {
                    // Central difference of a C¹ function: error ≤ h/2 · sup|f''|, plus rounding.
                    let tol = h * b[k + 2] + 1e-12 * (1.0 + b[k] / h);
                    let fd = (hi[k] - lo[k]) / (2.0 * h);
                    let err = (fd - mid[k + 1]).amax();
                    assert!(
                        err <= tol,
                        "{tr:?} t={t} level {}: error {err} > {tol}",
                        k + 1
                    );
                }
            }
        }
    }

    #[test]
    fn smooth_step_is_continuous_to_the_third_derivative_at_both_ends() {
        let tr = Trajectory::paper_step();
        let b = bounds(&tr);
        let eps = 1e-7;
        for edge in [1.0, 4.0] {
            let (before, after) = (levels(&tr.at(edge - eps)), levels(&tr.at(edge + eps)));
            for k in 0..4 {
                let jump = (after[k] - before[k]).amax();
                assert!(jump <= 1e-6 * b[k], "edge {edge} level {k}: jump {jump}");
            }
        }
    }

    #[test]
    fn a_started_sine_leaves_rest_and_joins_the_sine_continuously_to_the_third_derivative() {
        for tr in examples() {
            let ramp = tr.start_ramp_s();
            if ramp == 0.0 {
                continue;
            }
            let b = bounds(&tr);
            let eps = 1e-7;
            let rest = levels(&tr.at(-eps));
            for level in &rest[1..] {
                assert_eq!(*level, Vector2::zeros(), "{tr:?}: at rest before t = 0");
            }
            for edge in [0.0, ramp] {
                let (before, after) = (levels(&tr.at(edge - eps)), levels(&tr.at(edge + eps)));
                for k in 0..4 {
                    let jump = (after[k] - before[k]).amax();
                    assert!(
                        jump <= 1e-5 * b[k].max(1e-9),
                        "{tr:?} edge {edge} level {k}: jump {jump}"
                    );
                }
            }
        }
        // After the ramp, the sine itself.
        let plain = Trajectory::Sine {
            amplitude_rad: [0.1, -0.05],
            period_s: 2.0,
            phase_rad: [0.3, -1.2],
            start_ramp_s: 0.0,
        };
        let started = Trajectory::Sine {
            amplitude_rad: [0.1, -0.05],
            period_s: 2.0,
            phase_rad: [0.3, -1.2],
            start_ramp_s: 0.7,
        };
        for t in [0.7, 1.3, 50.0] {
            assert_eq!(plain.at(t), started.at(t), "t={t}");
        }
    }

    #[test]
    fn smooth_step_holds_from_before_and_reaches_to_exactly_after_the_end() {
        let to = [2f64.to_radians(), 3f64.to_radians()];
        let tr = Trajectory::paper_step();
        for t in [4.0, 4.0 + 1e-9, 100.0, f64::INFINITY] {
            assert_eq!(tr.at(t), Reference::still(to), "t={t}");
        }
        assert_eq!(tr.at(0.5), Reference::still([0.0, 0.0]));
        let mid = tr.at(2.5).theta;
        assert!(
            (mid - Vector2::new(to[0], to[1]) / 2.0).amax() < 1e-15,
            "s(1/2) = 1/2"
        );
        assert!(tr.at(2.5).theta_dot.x > 0.0);
    }

    #[test]
    fn varying_sine_switches_amplitudes_at_switch_s() {
        let tr = Trajectory::paper_varying();
        let w = TAU / 15.0;
        let (b, a) = (
            [3f64.to_radians(), (-6f64).to_radians()],
            [6f64.to_radians(), 1f64.to_radians()],
        );
        let (before, after) = (tr.at(45.0 - 1e-9), tr.at(45.0));
        for k in 0..2 {
            // sin(2π·3) = 0, cos = 1: θ̇ = A ω on either side, with the side's amplitude.
            assert!((before.theta_dot[k] - b[k] * w).abs() < 1e-9);
            assert!((after.theta_dot[k] - a[k] * w).abs() < 1e-9);
            assert!(
                (before.theta[k] - after.theta[k]).abs() < 1e-9,
                "posture continuous"
            );
            assert!(
                (tr.at(45.0 - 3.75).theta[k] + b[k]).abs() < 1e-12,
                "sin(5.5π) = −1"
            );
            assert!(
                (tr.at(45.0 + 3.75).theta[k] - a[k]).abs() < 1e-12,
                "sin(6.5π) = 1"
            );
        }
    }

    #[test]
    fn paper_sine_peaks_at_3_and_5_degrees_a_quarter_period_in() {
        let r = Trajectory::paper_sine().at(3.75);
        assert!((r.theta.x.to_degrees() - 3.0).abs() < 1e-12);
        assert!((r.theta.y.to_degrees() - 5.0).abs() < 1e-12);
        assert_eq!(Trajectory::paper_sine().period_s(), Some(15.0));
        assert_eq!(Trajectory::paper_varying().period_s(), Some(15.0));
        assert_eq!(Trajectory::paper_step().period_s(), None);
    }

    #[test]
    fn validate_accepts_the_defaults_and_names_the_bad_field() {
        for tr in examples() {
            assert_eq!(tr.validate(), Ok(()), "{tr:?}");
        }
        let sine = |period_s, a1| Trajectory::Sine {
            amplitude_rad: [0.1, a1],
            period_s,
            phase_rad: [0.0; 2],
            start_ramp_s: 1.0,
        };
        let ramp = |start_ramp_s| Trajectory::Sine {
            amplitude_rad: [0.1, 0.1],
            period_s: 1.0,
            phase_rad: [0.0; 2],
            start_ramp_s,
        };
        assert_eq!(
            ramp(-0.5).validate(),
            Err("trajectory.start_ramp_s must be ≥ 0, got -0.5".into())
        );
        assert!(
            ramp(f64::NAN)
                .validate()
                .is_err_and(|e| e.starts_with("trajectory.start_ramp_s "))
        );
        assert_eq!(
            sine(-1.0, 0.1).validate(),
            Err("trajectory.period_s must be > 0, got -1".into())
        );
        assert_eq!(
            sine(0.0, 0.1).validate(),
            Err("trajectory.period_s must be > 0, got 0".into())
        );
        assert_eq!(
            sine(1.0, f64::NAN).validate(),
            Err("trajectory.amplitude_rad[1] must be finite, got NaN".into())
        );
        assert_eq!(
            sine(f64::INFINITY, 0.1).validate(),
            Err("trajectory.period_s must be finite, got inf".into())
        );
        let step = |start_s, duration_s| Trajectory::SmoothStep {
            from_rad: [0.0; 2],
            to_rad: [0.1; 2],
            start_s,
            duration_s,
        };
        assert!(
            step(0.0, 0.0)
                .validate()
                .is_err_and(|e| e.starts_with("trajectory.duration_s must be > 0"))
        );
        assert!(
            step(f64::NAN, 1.0)
                .validate()
                .is_err_and(|e| e.starts_with("trajectory.start_s "))
        );
        let varying = Trajectory::VaryingSine {
            before_rad: [0.0; 2],
            after_rad: [0.0; 2],
            period_s: 1.0,
            switch_s: f64::NAN,
            start_ramp_s: 0.0,
        };
        assert!(
            varying
                .validate()
                .is_err_and(|e| e.starts_with("trajectory.switch_s "))
        );
        let hold = Trajectory::Hold {
            theta_rad: [f64::NEG_INFINITY, 0.0],
        };
        assert!(
            hold.validate()
                .is_err_and(|e| e.starts_with("trajectory.theta_rad[0] "))
        );
    }

    #[test]
    fn nan_time_gives_a_nan_reference_without_panicking() {
        for tr in examples() {
            let r = tr.at(f64::NAN);
            if let Trajectory::Hold { theta_rad } = tr {
                assert_eq!(r, Reference::still(theta_rad));
            } else {
                assert!(r.theta.x.is_nan() && r.theta.y.is_nan(), "{tr:?}: {r:?}");
            }
        }
    }
}
