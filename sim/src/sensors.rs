//! Length and pressure transducers: seeded white noise, then quantisation, per ADC conversion.
//!
//! The noise and the quantum in a plant file are those of one conversion.
//! A node whose ADC oversamples (`NodeConfig::adc_oversampling` in the
//! node firmware) reads the mean of N conversions: each is drawn with its
//! own noise and quantised after it, so the mean's noise falls as about
//! 1/√N only as far as the noise dithers the quantum, as on a real ADC.
//!
//! A single conversion draws from the transducers' ChaCha8 stream. An
//! oversampled reading draws from a xoshiro256++ stream seeded from it.
//! By default (`oversampling = "distribution"` in `[truth.sensors]`) it
//! draws the mean of its N conversions from that mean's distribution, a
//! few draws per reading ([`crate::oversampling`]); with `"conversions"`
//! it draws each conversion's noise and quantises it, the reference the
//! default is tested against.

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng, TryRng};
use rand_distr::{Distribution, Normal};

use crate::oversampling::ChannelDraw;
use crate::params::{Oversampling, Sensors};

/// What one muscle's transducers read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reading {
    /// Contraction, m.
    pub contraction_m: f64,
    /// Gauge pressure, Pa.
    pub pressure_pa_gauge: f64,
}

/// The six transducers of the rig, with their own random streams.
#[derive(Clone, Debug)]
pub struct Transducers {
    config: Sensors,
    rng: ChaCha8Rng,
    conversions: Xoshiro256PlusPlus,
    /// The length and the pressure channel's draws of a mean (None: conversion by conversion).
    draws: Option<[ChannelDraw; 2]>,
    /// The pressure channel's stream when drawing means (the length's is
    /// `conversions`): how many numbers a draw takes depends on the value,
    /// and a change to one channel's values leaves the other's readings alone.
    pressure_draws: Xoshiro256PlusPlus,
}

/// The xoshiro256++ generator of Blackman and Vigna (2019): 256 bits of
/// state, a period of 2²⁵⁶ − 1, a few instructions per 64-bit output.
#[derive(Clone, Debug)]
pub(crate) struct Xoshiro256PlusPlus([u64; 4]);

impl Xoshiro256PlusPlus {
    /// Seeded from four outputs of `rng` (never the all-zero state).
    pub(crate) fn from_rng(rng: &mut ChaCha8Rng) -> Self {
        let mut s = [
            rng.next_u64(),
            rng.next_u64(),
            rng.next_u64(),
            rng.next_u64(),
        ];
        if s == [0; 4] {
            s[0] = 1;
        }
        Self(s)
    }
}

impl TryRng for Xoshiro256PlusPlus {
    type Error = core::convert::Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        Ok((self.try_next_u64()? >> 32) as u32)
    }

    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        let s = &mut self.0;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        Ok(result)
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        for chunk in dst.chunks_mut(8) {
            let bytes = self.try_next_u64()?.to_le_bytes();
            chunk.copy_from_slice(&bytes[..chunk.len()]);
        }
        Ok(())
    }
}

/// What a transducer's electronics add to the conversions of one ADC burst.
pub trait AnalogFrontEnd {
    /// What the electronics add to each of muscle `i`'s `n` conversions, in order.
    fn burst(&mut self, i: usize, n: u16) -> &[f64];

    /// The sum of what [`burst`](Self::burst) would add, drawn as one
    /// (the front end's state left as after that burst); by default the
    /// sum of a burst.
    fn burst_sum(&mut self, i: usize, n: u16) -> f64 {
        self.burst(i, n).iter().sum()
    }
}

/// Rounds to the nearest multiple of `quantum` (unchanged when `quantum` is 0).
pub fn quantize(value: f64, quantum: f64) -> f64 {
    if quantum > 0.0 {
        (value / quantum).round() * quantum
    } else {
        value
    }
}

fn noise<R: Rng + ?Sized>(rng: &mut R, sigma: f64) -> f64 {
    match Normal::new(0.0, sigma) {
        Ok(n) if sigma > 0.0 => n.sample(rng),
        _ => 0.0,
    }
}

impl Transducers {
    /// Transducers with noise drawn from `seed`.
    pub fn new(config: &Sensors, seed: u64) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(seed);
        // Seeded apart, so a single conversion draws from `rng` exactly
        // what it drew before oversampling existed.
        let conversions = Xoshiro256PlusPlus::from_rng(&mut ChaCha8Rng::seed_from_u64(
            seed ^ 0xADC0_0000_0000_0000,
        ));
        let draws = match config.oversampling {
            Oversampling::Distribution => Some([
                ChannelDraw::new(config.length_noise_m, config.length_quantum_m),
                ChannelDraw::new(config.pressure_noise_pa, config.pressure_quantum_pa),
            ]),
            Oversampling::Conversions => None,
        };
        let pressure_draws = Xoshiro256PlusPlus::from_rng(&mut ChaCha8Rng::seed_from_u64(
            seed ^ 0xADC1_0000_0000_0000,
        ));
        Self {
            config: config.clone(),
            rng,
            conversions,
            draws,
            pressure_draws,
        }
    }

    /// Reads the true contractions (plus an injected offset) and gauge
    /// pressures with one conversion each.
    pub fn read(
        &mut self,
        contraction_m: [f64; 3],
        offset_m: [f64; 3],
        pressure_pa_gauge: [f64; 3],
    ) -> [Reading; 3] {
        self.read_oversampled(contraction_m, offset_m, pressure_pa_gauge, [1; 3])
    }

    /// Reads as [`read`](Self::read) does, muscle `i`'s two transducers
    /// with the mean of `conversions[i]` conversions each (0 counts as 1).
    /// The conversions of one reading see the same true value: a burst
    /// takes some µs, far less than a plant step.
    ///
    /// The random streams are drawn in a fixed order (per muscle, the length
    /// conversions, then the pressure conversions); one conversion per
    /// reading draws exactly what [`read`](Self::read) does.
    pub fn read_oversampled(
        &mut self,
        contraction_m: [f64; 3],
        offset_m: [f64; 3],
        pressure_pa_gauge: [f64; 3],
        conversions: [u16; 3],
    ) -> [Reading; 3] {
        self.read_conversions::<NoFrontEnd>(
            contraction_m,
            offset_m,
            pressure_pa_gauge,
            conversions,
            None,
        )
    }

    /// Reads as [`read_oversampled`](Self::read_oversampled) does, with
    /// `front_end` adding what the pressure transducers' electronics put
    /// on each conversion. The ADC's noise and quantum follow per
    /// conversion from the same streams, drawn in the same order.
    pub fn read_oversampled_with<F: AnalogFrontEnd>(
        &mut self,
        contraction_m: [f64; 3],
        offset_m: [f64; 3],
        pressure_pa_gauge: [f64; 3],
        conversions: [u16; 3],
        front_end: &mut F,
    ) -> [Reading; 3] {
        self.read_conversions(
            contraction_m,
            offset_m,
            pressure_pa_gauge,
            conversions,
            Some(front_end),
        )
    }

    /// Both reads: without a front end each conversion's addition is 0.
    fn read_conversions<F: AnalogFrontEnd>(
        &mut self,
        contraction_m: [f64; 3],
        offset_m: [f64; 3],
        pressure_pa_gauge: [f64; 3],
        conversions: [u16; 3],
        mut front_end: Option<&mut F>,
    ) -> [Reading; 3] {
        let c = &self.config;
        let mut out = [Reading {
            contraction_m: 0.0,
            pressure_pa_gauge: 0.0,
        }; 3];
        for i in 0..3 {
            let n = conversions[i].max(1);
            let x = contraction_m[i] + offset_m[i];
            let p = pressure_pa_gauge[i];
            let (x_mean, p_mean) = if n == 1 {
                let x1 = quantize(
                    x + noise(&mut self.rng, c.length_noise_m),
                    c.length_quantum_m,
                );
                let p1 = match front_end.as_deref_mut() {
                    Some(f) => {
                        let extra = f.burst(i, 1).first().copied().unwrap_or(0.0);
                        quantize(
                            p + extra + noise(&mut self.rng, c.pressure_noise_pa),
                            c.pressure_quantum_pa,
                        )
                    }
                    None => quantize(
                        p + noise(&mut self.rng, c.pressure_noise_pa),
                        c.pressure_quantum_pa,
                    ),
                };
                (x1, p1)
            } else if let Some([length, pressure]) = &self.draws {
                let x_mean = length.mean(&mut self.conversions, x, n);
                let fast = &mut self.pressure_draws;
                let p_mean = match front_end.as_deref_mut() {
                    Some(f) if pressure.takes_sums() => {
                        let added = f.burst_sum(i, n);
                        pressure.mean_of_sum(fast, p, added, n)
                    }
                    // Conversions that differ and a quantum the noise does
                    // not dither: only conversion by conversion is exact.
                    Some(f) => mean_of_conversions(
                        fast,
                        f.burst(i, n).iter().copied(),
                        p,
                        c.pressure_noise_pa,
                        c.pressure_quantum_pa,
                    ),
                    None => pressure.mean(fast, p, n),
                };
                (x_mean, p_mean)
            } else {
                let fast = &mut self.conversions;
                let x_mean = mean_of_conversions(
                    fast,
                    Zeros(usize::from(n)),
                    x,
                    c.length_noise_m,
                    c.length_quantum_m,
                );
                let p_mean = match front_end.as_deref_mut() {
                    Some(f) => mean_of_conversions(
                        fast,
                        f.burst(i, n).iter().copied(),
                        p,
                        c.pressure_noise_pa,
                        c.pressure_quantum_pa,
                    ),
                    None => mean_of_conversions(
                        fast,
                        Zeros(usize::from(n)),
                        p,
                        c.pressure_noise_pa,
                        c.pressure_quantum_pa,
                    ),
                };
                (x_mean, p_mean)
            };
            out[i] = Reading {
                contraction_m: x_mean,
                pressure_pa_gauge: p_mean,
            };
        }
        out
    }
}

/// No electronics: what [`Transducers::read_oversampled`] reads through.
enum NoFrontEnd {}

impl AnalogFrontEnd for NoFrontEnd {
    fn burst(&mut self, _i: usize, _n: u16) -> &[f64] {
        match *self {}
    }
}

/// Conversions with nothing added: the value goes in as it is (adding a
/// zero would round the same, but costs an addition per conversion).
#[derive(Clone, Copy)]
struct Zeros(usize);

/// What is added to each conversion of a burst.
trait Additions {
    /// Conversions in the burst.
    fn count(&self) -> usize;
    /// `value` plus the `k`-th addition.
    fn add_to(&mut self, value: f64) -> f64;
}

impl Additions for Zeros {
    fn count(&self) -> usize {
        self.0
    }
    fn add_to(&mut self, value: f64) -> f64 {
        value
    }
}

impl<I: ExactSizeIterator<Item = f64>> Additions for I {
    fn count(&self) -> usize {
        self.len()
    }
    fn add_to(&mut self, value: f64) -> f64 {
        value + self.next().unwrap_or(0.0)
    }
}

/// The mean of conversions of `value` plus each of `added`, each with its
/// own noise and then quantised.
fn mean_of_conversions(
    rng: &mut Xoshiro256PlusPlus,
    mut added: impl Additions,
    value: f64,
    sigma: f64,
    quantum: f64,
) -> f64 {
    let n = added.count().max(1);
    let count = n as f64;
    if quantum <= 0.0 {
        let sum: f64 = (0..n)
            .map(|_| added.add_to(value) + noise(rng, sigma))
            .sum();
        return sum / count;
    }
    // The same rounding as `quantize`, summed in quanta: this runs a few
    // hundred thousand times per simulated second, and `f64::round` is a
    // library call on the baseline x86-64 target while a cast is one
    // instruction. Values here are far inside the range where the cast is exact.
    let per_quantum = 1.0 / quantum;
    let counts: i64 = (0..n)
        .map(|_| {
            let q = (added.add_to(value) + noise(rng, sigma)) * per_quantum;
            (q + 0.5f64.copysign(q)) as i64
        })
        .sum();
    counts as f64 * quantum / count
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    /// The rig's transducers: 20 µm and 300 Pa of noise per conversion,
    /// quanta of 0.06 mm and 0.25 kPa.
    fn rig_sensors() -> Sensors {
        Sensors {
            length_quantum_m: 6.0e-5,
            length_noise_m: 2.0e-5,
            pressure_quantum_pa: 250.0,
            pressure_noise_pa: 300.0,
            oversampling: Oversampling::Distribution,
        }
    }

    // Off the quantum grid, so the quantisation matters.
    const X: [f64; 3] = [0.061_234, 0.058_77, 0.070_01];
    const P: [f64; 3] = [200_123.4, 150_077.7, 99_960.1];

    /// Electronics that add nothing.
    struct Silent(Vec<f64>);

    impl AnalogFrontEnd for Silent {
        fn burst(&mut self, _i: usize, n: u16) -> &[f64] {
            self.0.clear();
            self.0.resize(usize::from(n), 0.0);
            &self.0
        }
    }

    #[test]
    fn through_electronics_that_add_nothing_a_read_is_the_plain_read_to_the_bit() {
        for sensors in [
            rig_sensors(),
            Sensors {
                pressure_noise_pa: 0.0,
                ..rig_sensors()
            },
        ] {
            let mut plain = Transducers::new(&sensors, 5);
            let mut through = Transducers::new(&sensors, 5);
            let mut silent = Silent(Vec::new());
            for conversions in [[1, 1, 1], [1, 16, 64], [64, 2, 1]] {
                for _ in 0..50 {
                    let a = plain.read_oversampled(X, [0.0; 3], P, conversions);
                    let b = through.read_oversampled_with(X, [0.0; 3], P, conversions, &mut silent);
                    for (a, b) in a.iter().zip(&b) {
                        assert_eq!(a.contraction_m.to_bits(), b.contraction_m.to_bits());
                        assert_eq!(a.pressure_pa_gauge.to_bits(), b.pressure_pa_gauge.to_bits());
                    }
                }
            }
        }
    }

    fn std_dev(v: &[f64]) -> (f64, f64) {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    }

    #[test]
    fn one_conversion_draws_the_noise_and_quantum_of_a_single_reading_as_before() {
        let c = rig_sensors();
        let mut t = Transducers::new(&c, 7);
        // The single-conversion model written out: noise, then quantum, length before pressure.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let length = Normal::new(0.0, c.length_noise_m).unwrap();
        let pressure = Normal::new(0.0, c.pressure_noise_pa).unwrap();
        for _ in 0..500 {
            let r = t.read_oversampled(X, [0.0; 3], P, [1; 3]);
            for i in 0..3 {
                let x = quantize(X[i] + length.sample(&mut rng), c.length_quantum_m);
                let p = quantize(P[i] + pressure.sample(&mut rng), c.pressure_quantum_pa);
                assert_eq!(r[i].contraction_m, x);
                assert_eq!(r[i].pressure_pa_gauge, p);
            }
        }
    }

    #[test]
    fn the_mean_of_n_conversions_has_about_one_over_root_n_of_one_conversions_noise() {
        for oversampling in [Oversampling::Distribution, Oversampling::Conversions] {
            one_over_root_n(Sensors {
                oversampling,
                ..rig_sensors()
            });
        }
    }

    fn one_over_root_n(c: Sensors) {
        let reads = 4_000;
        let spread = |n: u16| {
            let mut t = Transducers::new(&c, 11);
            let mut x = Vec::with_capacity(reads);
            let mut p = Vec::with_capacity(reads);
            for _ in 0..reads {
                let r = t.read_oversampled(X, [0.0; 3], P, [n; 3]);
                x.push(r[0].contraction_m);
                p.push(r[0].pressure_pa_gauge);
            }
            (std_dev(&x), std_dev(&p))
        };
        let ((_, x1), (_, p1)) = spread(1);
        // One conversion: the noise and the quantum's error, which is uniform
        // and independent of the value where the noise dithers the quantum
        // (the pressure: σ = 1.2 quanta). The length's σ of a third of a
        // quantum does not: its spread depends on where the value sits, and
        // lies between the noise's and the noise's with the largest error.
        let expect_p1 = (c.pressure_noise_pa.powi(2) + c.pressure_quantum_pa.powi(2) / 12.0).sqrt();
        assert!(
            (p1 / expect_p1 - 1.0).abs() < 0.1,
            "pressure σ {p1} vs {expect_p1}"
        );
        let x_widest = c.length_noise_m + c.length_quantum_m / 2.0;
        assert!(x1 > c.length_noise_m && x1 < x_widest, "length σ {x1}");
        for n in [4u16, 16, 64] {
            let ((x_mean, xn), (p_mean, pn)) = spread(n);
            let root_n = f64::from(n).sqrt();
            // About 2 % statistical error on each σ over 4000 reads.
            assert!(
                (xn * root_n / x1 - 1.0).abs() < 0.12,
                "N = {n}: length σ {xn} against {x1}/√N"
            );
            assert!(
                (pn * root_n / p1 - 1.0).abs() < 0.12,
                "N = {n}: pressure σ {pn} against {p1}/√N"
            );
            // The mean is only as unbiased as the noise dithers the quantum:
            // Gaussian noise σ leaves at most about (q/π)·exp(−2π²σ²/q²),
            // 2.1 µm for the length (σ = q/3), nothing for the pressure.
            let reads = reads as f64;
            let bias_bound = |sigma: f64, q: f64| {
                1.05 * q / std::f64::consts::PI
                    * (-2.0 * std::f64::consts::PI.powi(2) * (sigma / q).powi(2)).exp()
            };
            let x_bound =
                bias_bound(c.length_noise_m, c.length_quantum_m) + 4.0 * xn / reads.sqrt();
            let p_bound =
                bias_bound(c.pressure_noise_pa, c.pressure_quantum_pa) + 4.0 * pn / reads.sqrt();
            assert!(
                (x_mean - X[0]).abs() < x_bound,
                "N = {n}: length bias {}",
                x_mean - X[0]
            );
            assert!(
                (p_mean - P[0]).abs() < p_bound,
                "N = {n}: pressure bias {}",
                p_mean - P[0]
            );
        }
    }

    #[test]
    fn xoshiro256_plus_plus_gives_the_reference_outputs() {
        // The first outputs of the reference implementation from the state (1, 2, 3, 4).
        let mut x = Xoshiro256PlusPlus([1, 2, 3, 4]);
        let got: Vec<u64> = (0..4).map(|_| x.next_u64()).collect();
        assert_eq!(
            got,
            [
                41_943_041,
                58_720_359,
                3_588_806_011_781_223,
                3_591_011_842_654_386
            ]
        );
    }

    #[test]
    fn without_noise_to_dither_it_averaging_keeps_the_quantum() {
        let c = Sensors {
            length_noise_m: 0.0,
            pressure_noise_pa: 0.0,
            ..rig_sensors()
        };
        let mut t = Transducers::new(&c, 3);
        let r = t.read_oversampled(X, [0.0; 3], P, [64; 3]);
        for i in 0..3 {
            assert_eq!(r[i].contraction_m, quantize(X[i], c.length_quantum_m));
            assert_eq!(
                r[i].pressure_pa_gauge,
                quantize(P[i], c.pressure_quantum_pa)
            );
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_oversampled_readings() {
        let c = rig_sensors();
        let run = |seed: u64| {
            let mut t = Transducers::new(&c, seed);
            (0..200)
                .map(|_| t.read_oversampled(X, [0.0; 3], P, [1, 16, 64]))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }

    /// A channel of quantum 1 and noise `r` on both transducers, read `n`
    /// conversions at a time: the length at `j + f_x`, the pressure at `j + f_p`.
    fn lattice_reads(
        oversampling: Oversampling,
        r: f64,
        [f_x, f_p]: [f64; 2],
        n: u16,
        reads: usize,
        seed: u64,
    ) -> [Vec<f64>; 2] {
        let c = Sensors {
            length_quantum_m: 1.0,
            length_noise_m: r,
            pressure_quantum_pa: 1.0,
            pressure_noise_pa: r,
            oversampling,
        };
        let mut t = Transducers::new(&c, seed);
        let mut out = [Vec::with_capacity(reads), Vec::with_capacity(reads)];
        for _ in 0..reads {
            let v = t.read_oversampled([7.0 + f_x; 3], [0.0; 3], [-3.0 + f_p; 3], [n; 3]);
            out[0].push(v[0].contraction_m - 7.0);
            out[1].push(v[0].pressure_pa_gauge + 3.0);
        }
        out
    }

    /// Mean, variance, and the variance's standard error (from the fourth moment).
    fn moments(v: &[f64]) -> (f64, f64, f64) {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let m2 = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let m4 = v.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n;
        (mean, m2, ((m4 - m2 * m2).max(0.0) / n).sqrt())
    }

    #[test]
    fn drawn_means_match_the_conversions_and_the_level_sums_in_mean_and_variance() {
        // 4.5 standard errors for each comparison: with some 400 of them, a
        // chance of about 3·10⁻³ that a correct draw fails one (the seeds are fixed).
        const K: f64 = 4.5;
        let reads = 12_000;
        let mut seed = 100;
        for r in [0.05, 0.2, 1.0 / 3.0, 0.6, 0.85, 1.2, 5.0] {
            for offsets in [[0.0, 0.45], [0.3, -0.2]] {
                for n in [1u16, 4, 64] {
                    seed += 1;
                    let fast =
                        lattice_reads(Oversampling::Distribution, r, offsets, n, reads, seed);
                    let slow =
                        lattice_reads(Oversampling::Conversions, r, offsets, n, reads, seed + 7);
                    for ch in 0..2 {
                        let f = offsets[ch];
                        let (b, v) = crate::oversampling::tests::level_sums(r, f);
                        let (mean, var) = (f + b, v / f64::from(n));
                        let (mf, vf, sf) = moments(&fast[ch]);
                        let (ms, vs, ss) = moments(&slow[ch]);
                        let case = format!("r {r:.3} f {f} N {n} channel {ch}");
                        let se = (var / reads as f64).sqrt();
                        // Where conversions rarely leave a level, the sample
                        // fourth moment says little: the variance of a rare
                        // count's estimate, about var/reads/N², is the floor.
                        let floor = se / f64::from(n);
                        let (sf, ss) = (sf.max(floor), ss.max(floor));
                        assert!(
                            (mf - mean).abs() <= K * se + 1e-12,
                            "{case}: mean {mf} vs {mean}"
                        );
                        assert!(
                            (ms - mean).abs() <= K * se + 1e-12,
                            "{case}: ref mean {ms} vs {mean}"
                        );
                        assert!(
                            (mf - ms).abs() <= K * se * 2f64.sqrt() + 1e-12,
                            "{case}: mean {mf} vs reference {ms}"
                        );
                        assert!(
                            (vf - var).abs() <= K * sf + 1e-12,
                            "{case}: var {vf} vs {var}"
                        );
                        assert!(
                            (vs - var).abs() <= K * ss + 1e-12,
                            "{case}: ref var {vs} vs {var}"
                        );
                        assert!(
                            (vf - vs).abs() <= K * (sf * sf + ss * ss).sqrt() + 1e-12,
                            "{case}: var {vf} vs reference {vs}"
                        );
                    }
                }
            }
        }
    }

    /// The two-sample χ² statistic over the lattice of reading values (bins
    /// merged up to 20 readings of both samples), and its 0.1 % critical
    /// value (Wilson–Hilferty).
    fn chi_square(a: &[f64], b: &[f64]) -> (f64, f64) {
        use std::collections::BTreeMap;
        let mut bins: BTreeMap<i64, (f64, f64)> = BTreeMap::new();
        // Readings lie on a lattice of 1/N; keyed by N·value, rounded.
        for (v, which) in a.iter().map(|v| (v, 0)).chain(b.iter().map(|v| (v, 1))) {
            let e = bins.entry((v * 256.0).round() as i64).or_default();
            if which == 0 {
                e.0 += 1.0;
            } else {
                e.1 += 1.0;
            }
        }
        let mut merged = Vec::new();
        let (mut x, mut y) = (0.0, 0.0);
        for (p, q) in bins.values() {
            x += p;
            y += q;
            if x + y >= 20.0 {
                merged.push((x, y));
                (x, y) = (0.0, 0.0);
            }
        }
        if let Some(last) = merged.last_mut() {
            last.0 += x;
            last.1 += y;
        }
        let (na, nb) = (a.len() as f64, b.len() as f64);
        let stat: f64 = merged
            .iter()
            .map(|(p, q)| {
                let (ka, kb) = ((nb / na).sqrt(), (na / nb).sqrt());
                (ka * p - kb * q).powi(2) / (p + q)
            })
            .sum();
        let df = (merged.len().max(2) - 1) as f64;
        let h = 2.0 / (9.0 * df);
        (stat, df * (1.0 - h + 3.09 * h.sqrt()).powi(3))
    }

    #[test]
    fn drawn_means_have_the_conversions_distribution_on_the_lattice() {
        let reads = 40_000;
        for (r, f, n) in [
            (0.2, [0.45, 0.45], 4u16),
            (1.0 / 3.0, [0.3, 0.1], 64),
            (0.6, [0.5, 0.25], 4),
            (0.85, [0.5, 0.0], 4),
            (1.2, [0.1, 0.4], 64),
        ] {
            let fast = lattice_reads(Oversampling::Distribution, r, f, n, reads, 3);
            let slow = lattice_reads(Oversampling::Conversions, r, f, n, reads, 4);
            for ch in 0..2 {
                let (stat, critical) = chi_square(&fast[ch], &slow[ch]);
                assert!(
                    stat < critical,
                    "r {r} f {f:?} N {n} ch {ch}: χ² {stat} ≥ {critical}"
                );
            }
        }
    }

    #[test]
    fn the_lattice_test_tells_a_normal_draw_from_the_levels_below_the_switch_over() {
        // The normal path at σ = 0.2 q, two levels carrying the conversions:
        // its mean and variance are exact, its shape is not, and the test sees it.
        let (r, f, n, reads) = (0.2, 0.45, 4u16, 40_000);
        let normal = crate::oversampling::ChannelDraw::forced_normal(r, 1.0);
        let mut rng = Xoshiro256PlusPlus([9, 8, 7, 6]);
        let drawn: Vec<f64> = (0..reads).map(|_| normal.mean(&mut rng, f, n)).collect();
        let slow = lattice_reads(Oversampling::Conversions, r, [f, f], n, reads, 4);
        let (stat, critical) = chi_square(&drawn, &slow[0]);
        assert!(stat > 10.0 * critical, "χ² {stat} against {critical}");
    }

    #[test]
    fn one_conversion_reads_the_same_either_way() {
        let fast = Sensors {
            oversampling: Oversampling::Distribution,
            ..rig_sensors()
        };
        let slow = Sensors {
            oversampling: Oversampling::Conversions,
            ..rig_sensors()
        };
        let (mut a, mut b) = (Transducers::new(&fast, 12), Transducers::new(&slow, 12));
        for _ in 0..300 {
            assert_eq!(
                a.read_oversampled(X, [0.0; 3], P, [1; 3]),
                b.read_oversampled(X, [0.0; 3], P, [1; 3])
            );
        }
    }
}
