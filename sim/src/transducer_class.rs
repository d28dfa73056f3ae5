//! Transducers of an accuracy class: each unit's offset, gain, non-linearity and hysteresis, band-limited noise, switching pick-up.
//!
//! What the sensing element and its electronics put in front of the ADC.
//! The ADC's own white noise and quantum ([`crate::sensors`]) follow, per
//! conversion, as before.
//!
//! - Static errors, fixed per unit and drawn from the seed: an offset and a
//!   span error, each uniform within its limit, and a non-linearity
//!   `A·(α P₂(s) + β P₃(s)) / max|α P₂ + β P₃|` over the span (`s` from −1
//!   at zero to 1 at full scale, P₂ and P₃ Legendre polynomials, (α, β) on
//!   the unit circle at a drawn angle). P₂ and P₃ are orthogonal to every
//!   straight line, so the least-squares best-fit line of the deviation is
//!   zero and its largest distance from that line is `A`: each unit bows
//!   to the class limit, in a shape of its own.
//! - Hysteresis: a play (backlash) of width `H` on the pressure before the
//!   static map, rate independent: a reading rising lags by `H/2`, falling
//!   leads by `H/2`.
//! - Noise: white noise through the electronics' first-order low pass
//!   (an Ornstein–Uhlenbeck process of RMS σ and time constant
//!   τ = 1/(2π f_c)), sampled at each conversion: conversions Δ apart are
//!   correlated by φ = exp(−Δ/τ), so the mean of N of them keeps the
//!   variance σ²/N · [1 + 2φ/(1−φ) − 2φ(1−φᴺ)/(N(1−φ)²)] — at 2 µs apart
//!   and 117 Hz hardly less than σ² itself ([`mean_variance_factor`]).
//! - Pick-up: each switching edge of a muscle's valve coils adds a
//!   decaying spike `±A_p·exp(−(t − t_edge)/τ_p)` to that muscle's pressure
//!   reading (+ at switch-on, − at switch-off).
//! - Draw-wire length transducers: a linearity error of Legendre
//!   polynomials P₂…P₅ with drawn weights, scaled so that its largest
//!   deviation from the best-fit line over the range is the class limit.

use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

use crate::params::{LengthTransducer, PressureTransducer};
use crate::sensors::Xoshiro256PlusPlus;
use crate::valve_dynamics::unit;

/// Points over the span on which a drawn shape is normalised.
const SHAPE_GRID: u32 = 2000;
/// Beyond this many decay times a pick-up spike is taken as gone.
const PICKUP_SPAN: f64 = 40.0;

/// Legendre polynomials P₂…P₅ at `s`.
fn legendre_2_to_5(s: f64) -> [f64; 4] {
    let s2 = s * s;
    [
        1.5 * s2 - 0.5,
        s * (2.5 * s2 - 1.5),
        (35.0 * s2 * s2 - 30.0 * s2 + 3.0) / 8.0,
        s * (63.0 * s2 * s2 - 70.0 * s2 + 15.0) / 8.0,
    ]
}

/// A deviation shape over the span s ∈ [−1, 1], weights on P₂…P₅ scaled so
/// its largest magnitude over the span is `amplitude`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Shape([f64; 4]);

impl Shape {
    fn new(weights: [f64; 4], amplitude: f64) -> Self {
        let raw = |s: f64| {
            let p = legendre_2_to_5(s);
            (0..4).map(|k| weights[k] * p[k]).sum::<f64>()
        };
        let peak = (0..=SHAPE_GRID)
            .map(|j| raw(-1.0 + 2.0 * f64::from(j) / f64::from(SHAPE_GRID)).abs())
            .fold(0.0, f64::max);
        let scale = if peak > 0.0 { amplitude / peak } else { 0.0 };
        Self(weights.map(|w| w * scale))
    }

    fn at(&self, s: f64) -> f64 {
        let p = legendre_2_to_5(s);
        self.0[0] * p[0] + self.0[1] * p[1] + self.0[2] * p[2] + self.0[3] * p[3]
    }
}

/// One pressure transducer's fixed errors and its play.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PressureUnit {
    offset_pa: f64,
    gain: f64,
    shape: Shape,
    /// Output of the play, Pa (None until the first reading).
    play_pa: Option<f64>,
}

/// A switching edge of a valve coil.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Edge {
    t_s: f64,
    sign: f64,
}

/// The three pressure transducers' analog front end.
#[derive(Clone, Debug)]
pub struct PressureFrontEnd {
    full_scale_pa: f64,
    half_play_pa: f64,
    units: [PressureUnit; 3],
    sigma_pa: f64,
    tau_s: f64,
    /// φ and the innovation's σ between two conversions of a burst.
    phi: f64,
    innovation_pa: f64,
    interval_s: f64,
    /// Per muscle: the noise's value and when it was taken (None: not yet).
    noise: [Option<(f64, f64)>; 3],
    rng: Xoshiro256PlusPlus,
    pickup_pa: f64,
    pickup_decay_s: f64,
    /// Per conversion, the pick-up's decay factor.
    pickup_step: f64,
    /// Per muscle, the last edge of the fill and of the exhaust coil.
    edges: [[Option<Edge>; 2]; 3],
    /// The last burst's values (grown once, then reused).
    values: Vec<f64>,
    /// The law of a burst's noise sum, for the last burst length drawn.
    law: Option<BurstLaw>,
}

impl PressureFrontEnd {
    /// The front end of `c`: the units' errors from `units_rng` (per unit
    /// offset, gain, shape angle), the noise from `noise_rng`.
    pub fn new(
        c: &PressureTransducer,
        units_rng: &mut ChaCha8Rng,
        noise_rng: &mut ChaCha8Rng,
    ) -> Self {
        let fs = c.full_scale_pa;
        let units = [0; 3].map(|_| {
            let offset_pa = (2.0 * unit(units_rng) - 1.0) * c.offset_fs * fs;
            let gain = 1.0 + (2.0 * unit(units_rng) - 1.0) * c.gain_fs;
            let angle = std::f64::consts::TAU * unit(units_rng);
            PressureUnit {
                offset_pa,
                gain,
                shape: Shape::new([angle.cos(), angle.sin(), 0.0, 0.0], c.nonlinearity_fs * fs),
                play_pa: None,
            }
        });
        let tau_s = 1.0 / (std::f64::consts::TAU * c.bandwidth_hz);
        let phi = (-c.conversion_interval_s / tau_s).exp();
        Self {
            full_scale_pa: fs,
            half_play_pa: 0.5 * c.hysteresis_fs * fs,
            units,
            sigma_pa: c.noise_pa,
            tau_s,
            phi,
            innovation_pa: c.noise_pa * (1.0 - phi * phi).max(0.0).sqrt(),
            interval_s: c.conversion_interval_s,
            noise: [None; 3],
            rng: Xoshiro256PlusPlus::from_rng(noise_rng),
            pickup_pa: c.pickup_pa,
            pickup_decay_s: c.pickup_decay_s,
            pickup_step: (-c.conversion_interval_s / c.pickup_decay_s).exp(),
            edges: [[None; 2]; 3],
            values: Vec::new(),
            law: None,
        }
    }

    /// [`burst`](Self::burst)'s values, in a buffer of the front end's own.
    pub fn burst_values(&mut self, i: usize, t_end_s: f64, n: u16) -> &[f64] {
        let mut values = std::mem::take(&mut self.values);
        values.clear();
        self.burst(i, t_end_s, n, |v| values.push(v));
        self.values = values;
        &self.values
    }

    /// Unit `i`'s static map (no play): offset, gain, non-linearity, Pa gauge.
    pub fn static_reading(&self, i: usize, p_pa: f64) -> f64 {
        let u = &self.units[i.min(2)];
        let s = 2.0 * p_pa / self.full_scale_pa - 1.0;
        u.offset_pa + u.gain * p_pa + u.shape.at(s)
    }

    /// What unit `i`'s element gives for the true gauge pressure `p_pa`:
    /// the play moved to it, then the static map.
    pub fn element(&mut self, i: usize, p_pa: f64) -> f64 {
        let h = self.half_play_pa;
        let i = i.min(2);
        let played = match self.units[i].play_pa {
            Some(y) => y.clamp(p_pa - h, p_pa + h),
            None => p_pa,
        };
        self.units[i].play_pa = Some(played);
        self.static_reading(i, played)
    }

    /// Records a switching edge of muscle `i`'s fill (`valve` 0) or exhaust
    /// (1) coil at `t_s`, switched on or off.
    pub fn edge(&mut self, i: usize, valve: usize, on: bool, t_s: f64) {
        if let Some(slot) = self.edges.get_mut(i).and_then(|e| e.get_mut(valve)) {
            *slot = Some(Edge {
                t_s,
                sign: if on { 1.0 } else { -1.0 },
            });
        }
    }

    /// A unit-variance innovation between two conversions of a burst: the
    /// sum of four 16-bit uniforms of one output (Irwin–Hall, scaled to unit
    /// variance), a quarter of a normal deviate's cost. Its shape does not
    /// show: the noise is a weighted sum of some 1/(1 − φ) ≈ 700 of them,
    /// Gaussian to well within what a burst can tell; the variance is exact.
    #[inline]
    fn innovation(&mut self) -> f64 {
        use rand_core::Rng;
        let r = self.rng.next_u64();
        let sum = (r & 0xFFFF) + ((r >> 16) & 0xFFFF) + ((r >> 32) & 0xFFFF) + (r >> 48);
        // Each uniform on [0, 1) in steps of 2⁻¹⁶ (mean 1/2 − 2⁻¹⁷, variance
        // 1/12 − 2⁻³²/12); four of them, centred and scaled.
        const SCALE: f64 = 1.732_050_807_568_877_2 / 65_536.0; // √3 / 2¹⁶
        (sum as f64 - 2.0 * 65_535.0) * SCALE
    }

    #[inline]
    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    /// The noise and pick-up added to `n` conversions of muscle `i` in the
    /// burst that ends at `t_end_s` (conversion k at `t_end − (n−1−k)·Δ`:
    /// the reading a tick takes is the burst just converted), handed one by
    /// one to `each`.
    pub fn burst(&mut self, i: usize, t_end_s: f64, n: u16, mut each: impl FnMut(f64)) {
        let i = i.min(2);
        let n = n.max(1);
        let t0_s = t_end_s - f64::from(n - 1) * self.interval_s;
        // The noise at the first conversion, from where it was last
        // (readings closer together than a burst share none of it).
        let mut e = match self.noise[i] {
            None => self.sigma_pa * self.normal(),
            Some((e, at_s)) => {
                let gap_s = (t0_s - at_s).max(0.0);
                let phi = (-gap_s / self.tau_s).exp();
                phi * e + self.sigma_pa * (1.0 - phi * phi).max(0.0).sqrt() * self.normal()
            }
        };
        // Each recent edge's spike: from the first conversion at or after
        // it, decaying conversion by conversion.
        let mut spikes = [(u16::MAX, 0.0); 2];
        for (spike, edge) in spikes.iter_mut().zip(&self.edges[i]) {
            let Some(edge) = edge else { continue };
            let age_at_end_s = t_end_s - edge.t_s;
            if age_at_end_s < 0.0 || age_at_end_s > PICKUP_SPAN * self.pickup_decay_s {
                continue;
            }
            // First conversion k with t0 + kΔ ≥ t_edge.
            let k = ((edge.t_s - t0_s) / self.interval_s).ceil().max(0.0);
            let age_s = t0_s + k * self.interval_s - edge.t_s;
            *spike = (
                k as u16,
                edge.sign * self.pickup_pa * (-age_s / self.pickup_decay_s).exp(),
            );
        }
        if spikes.iter().all(|(from, _)| *from == u16::MAX) {
            // No edge near: the noise alone (most bursts).
            each(e);
            for _ in 1..n {
                e = self.phi * e + self.innovation_pa * self.innovation();
                each(e);
            }
        } else {
            for k in 0..n {
                if k > 0 {
                    e = self.phi * e + self.innovation_pa * self.innovation();
                }
                let mut pickup = 0.0;
                for (from, value) in &mut spikes {
                    if k >= *from {
                        pickup += *value;
                        *value *= self.pickup_step;
                    }
                }
                each(e + pickup);
            }
        }
        self.noise[i] = Some((e, t_end_s));
    }
}

/// What the conditional draw of a burst's noise sum needs, for one burst length.
#[derive(Clone, Copy, Debug, PartialEq)]
struct BurstLaw {
    n: u16,
    /// Σ φᵏ over the burst: the first conversion's weight in the sum.
    first_weight: f64,
    /// φⁿ⁻¹: its weight in the last conversion.
    first_to_last: f64,
    /// Given the first conversion's noise: the sum's standard deviation,
    /// and the last conversion's regression on the sum's normalised
    /// deviate and its remaining standard deviation.
    sum_sd: f64,
    last_on_sum: f64,
    last_rest_sd: f64,
}

impl BurstLaw {
    /// The law of `n` conversions Δ apart of an AR(1) of coefficient `phi`
    /// and innovation σ `innovation`.
    fn new(n: u16, phi: f64, innovation: f64) -> Self {
        // e_k = φᵏ e₀ + σᵢ Σ_{j=1..k} φ^{k−j} ξ_j: innovation j weighs
        // c_j = Σ_{k=j..n−1} φ^{k−j} in the sum and φ^{n−1−j} in e_{n−1}.
        let (mut var_sum, mut cov, mut var_last) = (0.0, 0.0, 0.0);
        let (mut first_weight, mut power) = (0.0, 1.0);
        // m = n − j from 1 to n − 1: c = Σ_{i<m} φⁱ, the weight in e_{n−1} φ^{m−1}.
        let mut c = 0.0;
        let mut last_weight = 1.0;
        for _ in 1..n {
            c += power;
            var_sum += c * c;
            cov += c * last_weight;
            var_last += last_weight * last_weight;
            first_weight += power;
            power *= phi;
            last_weight *= phi;
        }
        first_weight += power; // the n-th term φⁿ⁻¹
        let s2 = innovation * innovation;
        let (var_sum, cov, var_last) = (s2 * var_sum, s2 * cov, s2 * var_last);
        let sum_sd = var_sum.max(0.0).sqrt();
        let last_on_sum = if sum_sd > 0.0 { cov / sum_sd } else { 0.0 };
        Self {
            n,
            first_weight,
            first_to_last: power,
            sum_sd,
            last_on_sum,
            last_rest_sd: (var_last - last_on_sum * last_on_sum).max(0.0).sqrt(),
        }
    }
}

impl PressureFrontEnd {
    /// The sum of what [`burst`](Self::burst) adds to `n` conversions of
    /// muscle `i`, drawn as one: the first conversion's noise as `burst`
    /// draws it, then the sum of the band-limited noise and its value at
    /// the last conversion jointly from their normal law given the first
    /// (so the next burst starts from a last value consistent with this
    /// sum), plus the pick-up's spikes summed in closed form. The
    /// innovations are exactly normal here (`burst`'s are Irwin–Hall sums
    /// of four uniforms, normal in their first two moments).
    pub fn burst_sum(&mut self, i: usize, t_end_s: f64, n: u16) -> f64 {
        let i = i.min(2);
        let n = n.max(1);
        let t0_s = t_end_s - f64::from(n - 1) * self.interval_s;
        let first = match self.noise[i] {
            None => self.sigma_pa * self.normal(),
            Some((e, at_s)) => {
                let gap_s = (t0_s - at_s).max(0.0);
                let phi = (-gap_s / self.tau_s).exp();
                phi * e + self.sigma_pa * (1.0 - phi * phi).max(0.0).sqrt() * self.normal()
            }
        };
        let law = match self.law {
            Some(law) if law.n == n => law,
            _ => {
                let law = BurstLaw::new(n, self.phi, self.innovation_pa);
                self.law = Some(law);
                law
            }
        };
        let (mut sum, mut last) = (law.first_weight * first, law.first_to_last * first);
        if n > 1 {
            let (a, b) = (self.normal(), self.normal());
            sum += law.sum_sd * a;
            last += law.last_on_sum * a + law.last_rest_sd * b;
        }
        for edge in self.edges[i].iter().flatten() {
            let age_at_end_s = t_end_s - edge.t_s;
            if age_at_end_s < 0.0 || age_at_end_s > PICKUP_SPAN * self.pickup_decay_s {
                continue;
            }
            // From the first conversion at or after the edge, as `burst` adds it.
            let k = ((edge.t_s - t0_s) / self.interval_s).ceil().max(0.0);
            let age_s = t0_s + k * self.interval_s - edge.t_s;
            let peak = edge.sign * self.pickup_pa * (-age_s / self.pickup_decay_s).exp();
            let count = f64::from(n) - k;
            if count <= 0.0 {
                continue;
            }
            let step = self.pickup_step;
            sum += if step < 1.0 {
                peak * (1.0 - step.powi(count as i32)) / (1.0 - step)
            } else {
                peak * count
            };
        }
        self.noise[i] = Some((last, t_end_s));
        sum
    }
}

/// The ratio of the variance of the mean of `n` consecutive samples of a
/// stationary AR(1) process with coefficient `phi` to the process's
/// variance (1/n for white noise, 1 for a constant).
pub fn mean_variance_factor(phi: f64, n: u32) -> f64 {
    let nf = f64::from(n);
    if phi == 0.0 || n <= 1 {
        return 1.0 / nf.max(1.0);
    }
    (1.0 + 2.0 * phi / (1.0 - phi)
        - 2.0 * phi * (1.0 - phi.powi(n as i32)) / (nf * (1.0 - phi).powi(2)))
        / nf
}

/// The three draw-wire length transducers' linearity errors.
#[derive(Clone, Debug)]
pub struct LengthFrontEnd {
    full_scale_m: f64,
    mount_m: f64,
    shapes: [Shape; 3],
}

impl LengthFrontEnd {
    /// The transducers of `c`, each unit's shape from `rng` (four normal
    /// weights per unit).
    pub fn new(c: &LengthTransducer, rng: &mut ChaCha8Rng) -> Self {
        let mut normal = Xoshiro256PlusPlus::from_rng(rng);
        let shapes = [0; 3].map(|_| {
            let w: [f64; 4] = [0; 4].map(|_| StandardNormal.sample(&mut normal));
            Shape::new(w, c.linearity_fs * c.full_scale_m)
        });
        Self {
            full_scale_m: c.full_scale_m,
            mount_m: c.mount_m,
            shapes,
        }
    }

    /// Unit `i`'s linearity error at contraction `x_m`, m.
    pub fn error_m(&self, i: usize, x_m: f64) -> f64 {
        let s = 2.0 * (x_m + self.mount_m) / self.full_scale_m - 1.0;
        self.shapes[i.min(2)].at(s)
    }
}

/// A ChaCha8 stream of its own for one effect: the plant seed on a stream
/// number no other generator of the plant uses (they all use stream 0).
pub fn effect_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    /// The SPAU-P10R stand-in of `realistic_io.toml`.
    fn spau() -> PressureTransducer {
        PressureTransducer {
            full_scale_pa: 1.0e6,
            offset_fs: 0.003,
            gain_fs: 0.003,
            nonlinearity_fs: 0.0025,
            hysteresis_fs: 0.001,
            noise_pa: 300.0,
            bandwidth_hz: 117.0,
            conversion_interval_s: 2.0e-6,
            pickup_pa: 1000.0,
            pickup_decay_s: 3.0e-5,
        }
    }

    fn front_end(c: &PressureTransducer, seed: u64) -> PressureFrontEnd {
        PressureFrontEnd::new(c, &mut effect_rng(seed, 1), &mut effect_rng(seed, 2))
    }

    #[test]
    fn the_error_envelope_stays_within_the_class_and_reaches_it() {
        let c = spau();
        let fs = c.full_scale_pa;
        let limit = c.offset_fs + c.gain_fs + c.nonlinearity_fs + 0.5 * c.hysteresis_fs;
        let mut worst: f64 = 0.0;
        for seed in 0..200 {
            let mut f = front_end(&c, seed);
            for i in 0..3 {
                // Up the span and down again.
                let ramp = (0..=200).chain((0..=200).rev());
                for j in ramp {
                    let p = fs * f64::from(j) / 200.0;
                    let err = (f.element(i, p) - p).abs() / fs;
                    worst = worst.max(err);
                }
            }
        }
        // 0.9 % FS worst case of the configured limits, inside the SPAU's ±1.5 % FS.
        // (The play's half width passes through the gain: 1.5·10⁻⁶ FS more at most.)
        assert!(worst <= limit * (1.0 + 1e-3), "worst {worst}");
        assert!(worst > 0.8 * limit, "worst {worst} of {limit}");
        assert!(limit < 0.015);
    }

    #[test]
    fn each_unit_bows_to_the_best_fit_limit_in_a_shape_of_its_own() {
        let c = PressureTransducer {
            offset_fs: 0.0,
            gain_fs: 0.0,
            hysteresis_fs: 0.0,
            ..spau()
        };
        let fs = c.full_scale_pa;
        let f = front_end(&c, 3);
        let mut shapes = Vec::new();
        for i in 0..3 {
            let pts: Vec<(f64, f64)> = (0..=1000)
                .map(|j| {
                    let p = fs * f64::from(j) / 1000.0;
                    (p, f.static_reading(i, p) - p)
                })
                .collect();
            // Least-squares line through the deviation: zero.
            let n = pts.len() as f64;
            let (mx, my) = (
                pts.iter().map(|q| q.0).sum::<f64>() / n,
                pts.iter().map(|q| q.1).sum::<f64>() / n,
            );
            let slope = pts.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum::<f64>()
                / pts.iter().map(|q| (q.0 - mx).powi(2)).sum::<f64>();
            let a = c.nonlinearity_fs * fs;
            assert!(my.abs() < 0.01 * a, "mean {my}");
            assert!((slope * fs).abs() < 0.02 * a, "slope {slope}");
            let peak = pts
                .iter()
                .map(|q| (q.1 - my - slope * (q.0 - mx)).abs())
                .fold(0.0, f64::max);
            assert!(
                (peak / (c.nonlinearity_fs * fs) - 1.0).abs() < 0.01,
                "peak {peak}"
            );
            shapes.push(f.static_reading(i, 0.25 * fs) - 0.25 * fs);
        }
        assert!(shapes[0] != shapes[1] && shapes[1] != shapes[2]);
    }

    #[test]
    fn the_play_makes_rising_and_falling_readings_differ_by_its_width() {
        let c = PressureTransducer {
            offset_fs: 0.0,
            gain_fs: 0.0,
            nonlinearity_fs: 0.0,
            ..spau()
        };
        let mut f = front_end(&c, 1);
        let mut rising = 0.0;
        for j in 0..=50 {
            rising = f.element(0, 5000.0 * f64::from(j));
        }
        for j in 50..=100 {
            f.element(0, 5000.0 * f64::from(j));
        }
        let mut falling = 0.0;
        for j in (50..=100).rev() {
            falling = f.element(0, 5000.0 * f64::from(j));
        }
        assert!(
            (falling - rising - 1000.0).abs() < 1e-9,
            "{rising} {falling}"
        );
        assert!((rising - 249_500.0).abs() < 1e-9);
    }

    /// Variance of the mean of `n` conversions, over reads far apart.
    fn mean_variance(c: &PressureTransducer, n: u16, reads: u32) -> f64 {
        let mut f = front_end(c, 21);
        let means: Vec<f64> = (0..reads)
            .map(|r| {
                let mut sum = 0.0;
                // 20 ms apart: 0.8·10⁻⁶ correlation between reads.
                f.burst(0, 0.02 * f64::from(r), n, |v| sum += v);
                sum / f64::from(n)
            })
            .collect();
        let m = means.iter().sum::<f64>() / f64::from(reads);
        means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / f64::from(reads - 1)
    }

    #[test]
    fn averaging_band_limited_noise_gains_what_the_ar1_formula_says() {
        let c = PressureTransducer {
            pickup_pa: 0.0,
            ..spau()
        };
        let tau = 1.0 / (std::f64::consts::TAU * c.bandwidth_hz);
        let phi = (-c.conversion_interval_s / tau).exp();
        let reads = 20_000;
        for n in [1u16, 4, 16, 64, 256] {
            let measured = mean_variance(&c, n, reads) / c.noise_pa.powi(2);
            let expected = mean_variance_factor(phi, u32::from(n));
            // The variance of a variance estimate over 20 000 reads: ±2 % at 1σ.
            assert!(
                (measured / expected - 1.0).abs() < 0.06,
                "N = {n}: {measured} vs {expected}"
            );
        }
        // Amplitude gain of 64 conversions: about 1.05, not √64 = 8.
        let gain = 1.0 / mean_variance_factor(phi, 64).sqrt();
        assert!(gain > 1.0 && gain < 1.1, "{gain}");
        // A bandwidth far above the conversion rate (τ = 1.6 µs, φ = 0.29):
        // nearly white, nearly √N, and still the formula.
        let wide = PressureTransducer {
            bandwidth_hz: 1.0e5,
            pickup_pa: 0.0,
            ..spau()
        };
        let phi_wide =
            (-wide.conversion_interval_s * std::f64::consts::TAU * wide.bandwidth_hz).exp();
        let measured = mean_variance(&wide, 64, reads) / wide.noise_pa.powi(2);
        let expected = mean_variance_factor(phi_wide, 64);
        assert!(
            (measured / expected - 1.0).abs() < 0.06,
            "{measured} vs {expected}"
        );
        assert!(expected * 64.0 < 2.0);
    }

    #[test]
    fn a_drawn_burst_sum_adds_the_pickup_as_the_conversions_do() {
        let c = PressureTransducer {
            noise_pa: 0.0,
            ..spau()
        };
        let (mut a, mut b) = (front_end(&c, 5), front_end(&c, 5));
        for (edge_s, on, t_end) in [
            (0.001901, true, 0.002),
            (0.002874, false, 0.003),
            (0.0039999, true, 0.004),
            (0.0041, false, 0.005),
            (0.0049, true, 0.0049),
        ] {
            for f in [&mut a, &mut b] {
                f.edge(2, usize::from(on), on, edge_s);
            }
            for n in [1u16, 4, 64] {
                let mut summed = 0.0;
                a.burst(2, t_end, n, |v| summed += v);
                let drawn = b.burst_sum(2, t_end, n);
                assert!(
                    (drawn - summed).abs() < 1e-9,
                    "{t_end} {n}: {drawn} vs {summed}"
                );
            }
        }
    }

    /// Means of `n`-conversion bursts of muscle 0 every `period_s`, drawn as
    /// sums or conversion by conversion.
    fn burst_means(
        c: &PressureTransducer,
        n: u16,
        period_s: f64,
        reads: u32,
        drawn: bool,
    ) -> Vec<f64> {
        let mut f = front_end(c, 31);
        (1..=reads)
            .map(|r| {
                let t = period_s * f64::from(r);
                let sum = if drawn {
                    f.burst_sum(0, t, n)
                } else {
                    let mut sum = 0.0;
                    f.burst(0, t, n, |v| sum += v);
                    sum
                };
                sum / f64::from(n)
            })
            .collect()
    }

    /// Variance and lag-1 covariance of a series.
    fn variance_and_lag1(v: &[f64]) -> (f64, f64) {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
        let lag = v.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / (n - 1.0);
        (var, lag)
    }

    #[test]
    fn drawn_burst_sums_keep_the_noise_variance_and_the_correlation_from_burst_to_burst() {
        let c = PressureTransducer {
            pickup_pa: 0.0,
            ..spau()
        };
        let tau = 1.0 / (std::f64::consts::TAU * c.bandwidth_hz);
        let phi = (-c.conversion_interval_s / tau).exp();
        let reads = 200_000;
        for (n, period_s) in [(64u16, 0.001), (4, 0.001), (64, 0.0003)] {
            // Readings 1 ms apart, as the nodes take them: each burst's noise
            // starts from where the last one left it, so consecutive means
            // correlate by some exp(−1 ms/τ) ≈ 0.48.
            let drawn = variance_and_lag1(&burst_means(&c, n, period_s, reads, true));
            let reference = variance_and_lag1(&burst_means(&c, n, period_s, reads, false));
            let s2 = c.noise_pa.powi(2);
            let var = s2 * mean_variance_factor(phi, u32::from(n));
            let times = |end: f64| {
                (0..n).map(move |k| end - f64::from(n - 1 - k) * c.conversion_interval_s)
            };
            let lag: f64 = times(0.0)
                .flat_map(|a| times(period_s).map(move |b| (-(b - a).abs() / tau).exp()))
                .sum::<f64>()
                * s2
                / f64::from(n).powi(2);
            // Correlated reads: the estimates' errors are a few times the
            // independent ones, about ±0.8 % at 1σ for 200 000 reads; 4 % allowed.
            for (what, got) in [("drawn", drawn), ("per conversion", reference)] {
                assert!(
                    (got.0 / var - 1.0).abs() < 0.04,
                    "N {n}: {what} var {} vs {var}",
                    got.0
                );
                assert!(
                    (got.1 / lag - 1.0).abs() < 0.04,
                    "N {n}: {what} lag {} vs {lag}",
                    got.1
                );
            }
        }
    }

    #[test]
    fn pickup_appears_only_after_a_switching_edge_and_decays() {
        let c = PressureTransducer {
            noise_pa: 0.0,
            ..spau()
        };
        let mut f = front_end(&c, 5);
        let burst = |f: &mut PressureFrontEnd, t_end: f64| {
            let mut v = Vec::new();
            f.burst(1, t_end, 64, |x| v.push(x));
            v
        };
        assert!(
            burst(&mut f, 0.001).iter().all(|x| *x == 0.0),
            "before any edge"
        );
        // A switch-on 99 µs before the burst's end (which runs from
        // 2.0 ms − 126 µs), between conversions 13 and 14: nothing before, a
        // spike after.
        f.edge(1, 0, true, 0.001901);
        let v = burst(&mut f, 0.002);
        let t0 = 0.002 - 63.0 * 2e-6;
        let first = ((0.001901 - t0) / 2e-6f64).ceil() as usize;
        assert_eq!(first, 14);
        assert!(v[..first].iter().all(|x| *x == 0.0), "{:?}", &v[..first]);
        let age = t0 + first as f64 * 2e-6 - 0.001901;
        assert!(
            (v[first] - 1000.0 * (-age / 3e-5f64).exp()).abs() < 1e-9,
            "{}",
            v[first]
        );
        assert!(
            (v[63] - 1000.0 * (-99e-6 / 3e-5f64).exp()).abs() < 1e-9,
            "{}",
            v[63]
        );
        assert!(v[first..].windows(2).all(|w| w[1] < w[0]));
        // The other muscles see nothing.
        let mut other = Vec::new();
        f.burst(0, 0.002, 64, |x| other.push(x));
        assert!(other.iter().all(|x| *x == 0.0));
        // A millisecond later it has gone; a switch-off kicks the other way.
        assert!(burst(&mut f, 0.003).iter().all(|x| x.abs() < 1e-9));
        f.edge(1, 1, false, 0.004 - 127e-6);
        let v = burst(&mut f, 0.004);
        assert!(
            (v[0] + 1000.0 * (-1e-6 / 3e-5f64).exp()).abs() < 1e-9,
            "{}",
            v[0]
        );
        // An edge after the burst (not yet happened) shows nowhere in it.
        f.edge(1, 0, false, 0.0051);
        assert!(burst(&mut f, 0.005).iter().all(|x| x.abs() < 1e-9));
    }

    #[test]
    fn the_band_limited_noise_is_gaussian_with_the_configured_rms() {
        let c = PressureTransducer {
            pickup_pa: 0.0,
            ..spau()
        };
        let mut f = front_end(&c, 8);
        let mut v = Vec::new();
        // One conversion per burst, 20 ms apart: independent draws of the
        // stationary noise, each reached by a normal step from the last; and
        // the last conversion of 256-conversion bursts, reached by 255
        // innovations from the first.
        for r in 0..40_000u32 {
            f.burst(0, 0.02 * f64::from(r), 256, |x| v.push(x));
        }
        let last: Vec<f64> = v.iter().skip(255).step_by(256).copied().collect();
        let n = last.len() as f64;
        let mean = last.iter().sum::<f64>() / n;
        let m2 = last.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let m4 = last.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n;
        assert!(
            (m2.sqrt() / c.noise_pa - 1.0).abs() < 0.02,
            "rms {}",
            m2.sqrt()
        );
        // Kurtosis of a normal: 3 (±0.05 at 2σ over 40 000 draws).
        let kurtosis = m4 / (m2 * m2);
        assert!((kurtosis - 3.0).abs() < 0.06, "kurtosis {kurtosis}");
    }

    #[test]
    fn the_draw_wire_linearity_error_stays_within_its_limit_and_reaches_it() {
        let c = LengthTransducer {
            full_scale_m: 0.25,
            mount_m: 0.05,
            linearity_fs: 0.001,
        };
        let limit = c.linearity_fs * c.full_scale_m;
        let mut shapes = Vec::new();
        for seed in 0..50 {
            let f = LengthFrontEnd::new(&c, &mut effect_rng(seed, 3));
            for i in 0..3 {
                // Over the whole range (contraction −mount .. FS − mount).
                let errors: Vec<f64> = (0..=2000)
                    .map(|j| f.error_m(i, -c.mount_m + c.full_scale_m * f64::from(j) / 2000.0))
                    .collect();
                let peak = errors.iter().map(|e| e.abs()).fold(0.0, f64::max);
                assert!(peak <= limit * (1.0 + 1e-9), "seed {seed}: {peak}");
                assert!(peak > 0.999 * limit, "seed {seed}: {peak}");
                shapes.push(errors[1000]);
            }
        }
        shapes.sort_by(f64::total_cmp);
        shapes.dedup();
        assert_eq!(shapes.len(), 150, "every unit its own shape");
    }
}
