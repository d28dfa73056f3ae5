//! The mean of N oversampled ADC conversions, drawn from its distribution in one go.
//!
//! Each conversion is `Q(v + n)`: white Gaussian noise `n` of σ, then the
//! quantum `q`. In quanta, with `u = v/q` and `r = σ/q`, a conversion is the
//! lattice variable `L = round(u + r·z)`, and a reading is `q·S/N` with `S`
//! the sum of N of them. [`ChannelDraw`] draws `S` without drawing the N
//! conversions:
//!
//! - **Levels** (`r` below [`NORMAL_FROM_SIGMA_PER_QUANTUM`]): the counts of
//!   the N conversions per level are multinomial, with the level
//!   probabilities from the normal CDF. They are drawn exactly, as
//!   conditional binomials from the nearest level outwards: the count on
//!   the nearest level, the split of the rest between the levels below and
//!   above, then on each side level by level until no conversion is left.
//!   A few binomials for the length transducer's σ = q/3.
//! - **Normal** (`r` at or above it): `S` is drawn from a normal with the
//!   lattice variable's exact mean and variance, then rounded to an
//!   integer (its variance less 1/12, which the rounding adds back). The
//!   mean and variance of `L` are the level sums Σ j·P(j) and Σ j²·P(j) in
//!   their Poisson-summed form (their Fourier series in the offset `u`),
//!   whose terms fall as exp(−2π²k²r²): three terms are the sums to double
//!   precision for any `r` ≥ 0.5 (`level_sums` in the tests is the
//!   oracle). Here the offset's bias and the Sheppard-type variance
//!   `r² + 1/12` differ from the exact moments by terms of at most
//!   exp(−2π²r²) ≤ 6.4·10⁻⁷ of a quantum, and the lattice variable is a
//!   normal plus an independent uniform to that accuracy (the quantisation
//!   theorem): what is left of the normal's approximation is the sum of N
//!   uniforms' shape, a tenth of the variance at most at the switch-over.
//! - **Exact**: no quantum, so the mean of N conversions is the value plus
//!   a normal of σ/√N; no noise (with a quantum), so every conversion is
//!   `Q(v)`.
//!
//! With band-limited noise in front of the ADC (the pressure transducers'
//! electronics) the conversions are not identically distributed; given the
//! front end's values, the normal path takes their sum and evaluates the
//! lattice moments at their mean, which leaves the same bound per
//! conversion. The levels path needs identical conversions, so those
//! channels keep the per-conversion path (`Transducers` decides).

use rand_core::Rng;
use rand_distr::{Binomial, Distribution, StandardNormal};

/// σ/q from which the normal path draws the sum (below it, the levels path).
///
/// At 0.85 the Gaussian's characteristic function at the quantum's
/// frequency, exp(−2π²σ²/q²), is 6.4·10⁻⁷: the lattice variable is a normal
/// plus an independent uniform to that accuracy. Below it, the multinomial
/// costs a few binomials only while few levels carry probability, which is
/// where it is needed.
pub const NORMAL_FROM_SIGMA_PER_QUANTUM: f64 = 0.85;

/// How one channel's mean of N conversions is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    /// No quantum: value plus σ/√N of normal noise (σ may be 0).
    Unquantised,
    /// A quantum and no noise: every conversion the same.
    Noiseless,
    /// The counts per level, as conditional binomials.
    Levels,
    /// A normal of the lattice variable's exact moments, rounded.
    Normal,
}

/// One transducer channel's noise and quantum, ready for drawing means.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChannelDraw {
    kind: Kind,
    sigma: f64,
    quantum: f64,
    /// σ/q.
    r: f64,
    /// exp(−2π²k²r²) for k = 1, 2, 3.
    g: [f64; 3],
}

/// The lattice variable's mean offset `E[L] − u` and variance, from the
/// level sums' Fourier series; `f` is the offset from the nearest level.
fn lattice_moments(r: f64, g: [f64; 3], f: f64) -> (f64, f64) {
    use std::f64::consts::PI;
    let (s1, c1) = (2.0 * PI * f).sin_cos();
    let (s2, c2) = (2.0 * s1 * c1, 2.0 * c1 * c1 - 1.0);
    let (s3, c3) = (s1 * (3.0 - 4.0 * s1 * s1), c1 * (4.0 * c1 * c1 - 3.0));
    // E[L] − u = −E[saw(u + rz)], saw(w) = w − round(w) = Σ (−1)^{k+1} sin(2πkw)/(πk).
    let bias = (-s1 * g[0] + s2 * g[1] / 2.0 - s3 * g[2] / 3.0) / PI;
    // Var L = r² − 2 Cov(w, saw) + Var saw, Cov by Stein's lemma, E[saw²]
    // from saw² = 1/12 + Σ (−1)^k cos(2πkw)/(π²k²).
    let r2 = r * r;
    let term = |k: f64, c: f64, g: f64| c * g * (4.0 * r2 + 1.0 / (PI * PI * k * k));
    let var = r2 + 1.0 / 12.0 - term(1.0, c1, g[0]) + term(2.0, c2, g[1])
        - term(3.0, c3, g[2])
        - bias * bias;
    (bias, var)
}

/// `round` as the per-conversion path rounds (half away from zero), as a cast.
#[inline]
fn round_to_i64(q: f64) -> i64 {
    (q + 0.5f64.copysign(q)) as i64
}

/// P(Z ≤ t) and P(Z > t) of a standard normal, each accurate in its tail.
#[inline]
fn lower_tail(t: f64) -> f64 {
    0.5 * libm::erfc(-t * std::f64::consts::FRAC_1_SQRT_2)
}

#[inline]
fn upper_tail(t: f64) -> f64 {
    0.5 * libm::erfc(t * std::f64::consts::FRAC_1_SQRT_2)
}

/// A binomial count of `n` trials at probability `p` (clamped into [0, 1]).
#[inline]
fn binomial<R: Rng + ?Sized>(rng: &mut R, n: u64, p: f64) -> u64 {
    if n == 0 || p.is_nan() || p <= 0.0 {
        return 0;
    }
    if p >= 1.0 {
        return n;
    }
    match Binomial::new(n, p) {
        Ok(b) => b.sample(rng).min(n),
        Err(_) => 0,
    }
}

/// Beyond this many levels from the nearest one, what is left goes to the
/// last level (never reached: the tail is 0 in f64 some 38σ out).
const MAX_LEVELS_OUT: i64 = 4096;

impl ChannelDraw {
    /// The channel of noise `sigma` and quantum `quantum` per conversion.
    pub fn new(sigma: f64, quantum: f64) -> Self {
        let sigma = if sigma > 0.0 { sigma } else { 0.0 };
        let (kind, r) = if quantum.is_nan() || quantum <= 0.0 {
            (Kind::Unquantised, 0.0)
        } else if sigma == 0.0 {
            (Kind::Noiseless, 0.0)
        } else {
            let r = sigma / quantum;
            if r >= NORMAL_FROM_SIGMA_PER_QUANTUM {
                (Kind::Normal, r)
            } else {
                (Kind::Levels, r)
            }
        };
        let a = 2.0 * std::f64::consts::PI * std::f64::consts::PI * r * r;
        Self {
            kind,
            sigma,
            quantum,
            r,
            g: [(-a).exp(), (-4.0 * a).exp(), (-9.0 * a).exp()],
        }
    }

    /// The normal path whatever σ/q (for showing what the levels path is for).
    #[cfg(test)]
    pub(crate) fn forced_normal(sigma: f64, quantum: f64) -> Self {
        Self {
            kind: Kind::Normal,
            ..Self::new(sigma.max(f64::MIN_POSITIVE), quantum)
        }
    }

    /// Whether [`mean_of_sum`](Self::mean_of_sum) draws this channel's mean
    /// for conversions that are not identically distributed.
    pub fn takes_sums(&self) -> bool {
        matches!(self.kind, Kind::Unquantised | Kind::Normal)
    }

    /// The mean of `n` conversions of `value`, each with its own noise.
    pub fn mean<R: Rng + ?Sized>(&self, rng: &mut R, value: f64, n: u16) -> f64 {
        match self.kind {
            Kind::Noiseless => {
                // As the per-conversion path sums it, to the bit.
                let count = n.max(1);
                let level = round_to_i64(value / self.quantum);
                (level * i64::from(count)) as f64 * self.quantum / f64::from(count)
            }
            Kind::Levels => self.mean_by_levels(rng, value, n),
            Kind::Unquantised | Kind::Normal => self.mean_of_sum(rng, value, 0.0, n),
        }
    }

    /// The mean of `n` conversions of `value` plus additions that sum to
    /// `added_sum`, each conversion with its own noise, for a channel that
    /// [`takes_sums`](Self::takes_sums) (another channel's mean comes from
    /// the normal path too, an approximation there).
    pub fn mean_of_sum<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
        value: f64,
        added_sum: f64,
        n: u16,
    ) -> f64 {
        let count = f64::from(n.max(1));
        let mean_value = value + added_sum / count;
        match self.kind {
            Kind::Unquantised => {
                if self.sigma > 0.0 {
                    let z: f64 = StandardNormal.sample(rng);
                    mean_value + self.sigma / count.sqrt() * z
                } else {
                    mean_value
                }
            }
            Kind::Noiseless => (mean_value / self.quantum).round() * self.quantum,
            Kind::Levels | Kind::Normal => {
                let u = mean_value / self.quantum;
                let f = u - u.round();
                let (bias, var) = lattice_moments(self.r, self.g, f);
                let z: f64 = StandardNormal.sample(rng);
                // The rounding below adds 1/12 of a quantum² to the sum's variance.
                let spread = (count * var - 1.0 / 12.0).max(0.0).sqrt();
                let sum = round_to_i64(count * (u + bias) + spread * z);
                sum as f64 * self.quantum / count
            }
        }
    }

    /// The multinomial counts per level, from the nearest level outwards.
    fn mean_by_levels<R: Rng + ?Sized>(&self, rng: &mut R, value: f64, n: u16) -> f64 {
        let n = n.max(1);
        let u = value / self.quantum;
        let nearest = u.round();
        let f = u - nearest;
        let r = self.r;
        // P(L ≤ nearest − k) and P(L ≥ nearest + k), k ≥ 1, each from its own tail.
        let below = |k: i64| lower_tail((0.5 - k as f64 - f) / r);
        let above = |k: i64| upper_tail((k as f64 - 0.5 - f) / r);
        let (b1, a1) = (below(1), above(1));
        // Off the nearest level first: its probability is the accurate one.
        let off = binomial(rng, u64::from(n), b1 + a1);
        let n_below = if b1 + a1 > 0.0 {
            binomial(rng, off, b1 / (b1 + a1))
        } else {
            0
        };
        let mut offset_sum: i64 = 0;
        // One side: `left` conversions at or beyond level 1 of that side,
        // whose tail from level k is `tail(k)` (`first`, tail(1), is known).
        let mut side = |mut left: u64, tail: &dyn Fn(i64) -> f64, first: f64, sign: i64| {
            let mut k = 1;
            let mut here = first;
            while left > 0 {
                let beyond = if k >= MAX_LEVELS_OUT {
                    0.0
                } else {
                    tail(k + 1)
                };
                let at_k = if here > 0.0 {
                    binomial(rng, left, (here - beyond) / here)
                } else {
                    left
                };
                offset_sum += sign * k * at_k as i64;
                left -= at_k;
                here = beyond;
                k += 1;
            }
        };
        side(n_below, &below, b1, -1);
        side(off - n_below, &above, a1, 1);
        let sum = nearest * f64::from(n) + offset_sum as f64;
        sum * self.quantum / f64::from(n)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    /// Mean offset and variance of L from the level sums themselves, over
    /// every level within 14σ + 2 quanta.
    pub(crate) fn level_sums(r: f64, f: f64) -> (f64, f64) {
        let span = (14.0 * r).ceil() as i64 + 2;
        let (mut m1, mut m2) = (0.0, 0.0);
        for j in -span..=span {
            let lo = (j as f64 - 0.5 - f) / r;
            let hi = (j as f64 + 0.5 - f) / r;
            let p = if lo >= 0.0 {
                upper_tail(lo) - upper_tail(hi)
            } else {
                lower_tail(hi) - lower_tail(lo)
            };
            m1 += j as f64 * p;
            m2 += (j * j) as f64 * p;
        }
        (m1 - f, m2 - m1 * m1)
    }

    #[test]
    fn the_fourier_form_of_the_moments_is_the_level_sums() {
        for r in [0.5, 0.6, 0.85, 1.0, 1.2, 2.0, 5.0] {
            let d = ChannelDraw::new(r, 1.0);
            for j in 0..=20 {
                let f = -0.5 + f64::from(j) / 20.0;
                let (b, v) = lattice_moments(r, d.g, f);
                let (b0, v0) = level_sums(r, f);
                assert!((b - b0).abs() < 1e-12, "r {r} f {f}: bias {b} vs {b0}");
                assert!(
                    (v - v0).abs() < 1e-11 * v0.max(1.0),
                    "r {r} f {f}: {v} vs {v0}"
                );
            }
        }
        // The Sheppard variance and no bias are not assumed: at r = 0.5 the
        // bias is 2.3·10⁻³ of a quantum at its largest.
        let (b, _) = level_sums(0.5, 0.25);
        assert!(b.abs() > 2e-3, "{b}");
    }

    #[test]
    fn the_switch_over_is_where_the_quantisation_theorem_holds_to_a_millionth() {
        let g1 = |r: f64| (-2.0 * std::f64::consts::PI.powi(2) * r * r).exp();
        assert!(g1(NORMAL_FROM_SIGMA_PER_QUANTUM) < 1e-6);
        assert!(g1(NORMAL_FROM_SIGMA_PER_QUANTUM - 0.05) > 1e-6);
        assert_eq!(ChannelDraw::new(0.84, 1.0).kind, Kind::Levels);
        assert_eq!(ChannelDraw::new(0.85, 1.0).kind, Kind::Normal);
        assert_eq!(ChannelDraw::new(0.0, 1.0).kind, Kind::Noiseless);
        assert_eq!(ChannelDraw::new(1.0, 0.0).kind, Kind::Unquantised);
        assert_eq!(ChannelDraw::new(f64::NAN, f64::NAN).kind, Kind::Unquantised);
    }
}
