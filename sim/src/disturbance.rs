//! Disturbance torques on the platform: a constant plus a seeded, band-limited signal.
//!
//! The band-limited part is a sum of sinusoids with seeded frequencies in the
//! band and seeded phases, scaled to the requested RMS, so the same seed gives
//! the same signal. The plant holds it over [`HOLD_S`] windows (sampled at each
//! window's middle): for a band of a few hertz the hold changes nothing a
//! controller could notice, and it keeps the 32 sines off every RK4 stage.

use std::f64::consts::TAU;

use nalgebra::Vector2;
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

use crate::params::Disturbance;

/// Sinusoids per axis.
const COMPONENTS: usize = 16;

/// Hold time of the band-limited torque in the plant, s.
pub const HOLD_S: f64 = 1e-3;

/// A disturbance torque as a function of time.
#[derive(Clone, Debug, PartialEq)]
pub struct DisturbanceTorque {
    constant_n_m: Vector2<f64>,
    /// Per axis: (amplitude N·m, angular frequency rad/s, phase rad).
    components: [[(f64, f64, f64); COMPONENTS]; 2],
}

fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

impl DisturbanceTorque {
    /// The disturbance of a plant file, drawn from `seed`.
    pub fn new(d: &Disturbance, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let [lo, hi] = d.band_hz;
        let mut components = [[(0.0, 0.0, 0.0); COMPONENTS]; 2];
        for (axis, comps) in components.iter_mut().enumerate() {
            // K sinusoids of amplitude a with independent phases have RMS a·√(K/2).
            let a = d.band_rms_n_m[axis] * (2.0 / COMPONENTS as f64).sqrt();
            for c in comps.iter_mut() {
                let f = lo + (hi - lo) * unit(&mut rng);
                *c = (a, TAU * f, TAU * unit(&mut rng));
            }
        }
        Self {
            constant_n_m: Vector2::new(d.constant_n_m[0], d.constant_n_m[1]),
            components,
        }
    }

    /// Torque held over the [`HOLD_S`] window that contains `t_s`, N·m: the
    /// value at the window's middle. A function of time alone.
    pub fn held(&self, t_s: f64) -> Vector2<f64> {
        self.at(((t_s / HOLD_S).floor() + 0.5) * HOLD_S)
    }

    /// Torque at `t_s`, N·m.
    pub fn at(&self, t_s: f64) -> Vector2<f64> {
        let band = |axis: usize| -> f64 {
            self.components[axis]
                .iter()
                .map(|(a, w, phi)| a * (w * t_s + phi).sin())
                .sum()
        };
        self.constant_n_m + Vector2::new(band(0), band(1))
    }
}

/// Windows a [`HeldSequence`] advances by rotation before it recomputes
/// its sines directly; keeps the rounding of the rotations near 1e-13.
const RESYNC_WINDOWS: u32 = 1000;

/// The held torque of [`DisturbanceTorque::held`] for a plant that walks
/// through time window by window: each next window turns every component's
/// (sin, cos) by its fixed angle per window (four multiplications) instead
/// of a new `sin`. A jump to any other window, and every
/// [`RESYNC_WINDOWS`]th window, recomputes them directly, so the value
/// depends on the window alone to within rounding (about 1e-13 of the
/// amplitude), and the same run gives the same values.
#[derive(Clone, Debug, PartialEq)]
pub struct HeldSequence {
    torque: DisturbanceTorque,
    /// Per component, (sin, cos) of its angle per window.
    turn: [[(f64, f64); COMPONENTS]; 2],
    /// Per component, (sin, cos) of its phase at the current window's middle.
    phase: [[(f64, f64); COMPONENTS]; 2],
    window: i64,
    value: Vector2<f64>,
    until_resync: u32,
}

impl HeldSequence {
    /// Walks `torque`'s held values; no window yet.
    pub fn new(torque: DisturbanceTorque) -> Self {
        let turn = torque
            .components
            .map(|axis| axis.map(|(_, w, _)| (w * HOLD_S).sin_cos()));
        Self {
            torque,
            turn,
            phase: [[(0.0, 1.0); COMPONENTS]; 2],
            window: i64::MIN,
            value: Vector2::zeros(),
            until_resync: 0,
        }
    }

    /// The torque held over the window that contains `t_s`, N·m.
    pub fn at(&mut self, t_s: f64) -> Vector2<f64> {
        let window = (t_s / HOLD_S).floor() as i64;
        if window == self.window {
            return self.value;
        }
        if self.window.checked_add(1) == Some(window) && self.until_resync > 0 {
            for (phases, turns) in self.phase.iter_mut().zip(&self.turn) {
                for ((s, c), (ts, tc)) in phases.iter_mut().zip(turns) {
                    (*s, *c) = (*s * tc + *c * ts, *c * tc - *s * ts);
                }
            }
            self.until_resync -= 1;
        } else {
            let middle = (window as f64 + 0.5) * HOLD_S;
            for (phases, comps) in self.phase.iter_mut().zip(&self.torque.components) {
                for (sc, (_, w, phi)) in phases.iter_mut().zip(comps) {
                    *sc = (w * middle + phi).sin_cos();
                }
            }
            self.until_resync = RESYNC_WINDOWS;
        }
        let band = |axis: usize| -> f64 {
            self.torque.components[axis]
                .iter()
                .zip(&self.phase[axis])
                .map(|((a, _, _), (s, _))| a * s)
                .sum()
        };
        self.window = window;
        self.value = self.torque.constant_n_m + Vector2::new(band(0), band(1));
        self.value
    }

    /// [`HeldSequence::at`] without moving: the current window's value if
    /// `t_s` is in it, else computed directly.
    pub fn peek(&self, t_s: f64) -> Vector2<f64> {
        if (t_s / HOLD_S).floor() as i64 == self.window {
            self.value
        } else {
            self.torque.held(t_s)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_part_has_the_requested_rms_and_the_seed_fixes_it() {
        let d = Disturbance {
            constant_n_m: [0.5, -0.3],
            band_rms_n_m: [0.3, 0.1],
            band_hz: [0.1, 2.0],
        };
        let a = DisturbanceTorque::new(&d, 7);
        let n = 200_000;
        let (mut sx, mut sy) = (0.0, 0.0);
        for k in 0..n {
            let v = a.at(k as f64 * 0.01) - Vector2::new(0.5, -0.3);
            sx += v.x * v.x;
            sy += v.y * v.y;
        }
        let (rx, ry) = ((sx / n as f64).sqrt(), (sy / n as f64).sqrt());
        assert!((rx - 0.3).abs() < 0.03, "rms x {rx}");
        assert!((ry - 0.1).abs() < 0.01, "rms y {ry}");
        assert_eq!(a, DisturbanceTorque::new(&d, 7));
        assert_ne!(a, DisturbanceTorque::new(&d, 8));
    }

    #[test]
    fn the_walked_sequence_keeps_to_the_direct_values() {
        let d = Disturbance {
            constant_n_m: [0.5, -0.3],
            band_rms_n_m: [0.3, 0.1],
            band_hz: [0.1, 20.0],
        };
        let direct = DisturbanceTorque::new(&d, 3);
        let mut walk = HeldSequence::new(direct.clone());
        let mut worst = 0.0_f64;
        // 100 s window by window, four plant steps per window, then jumps.
        for k in 0..400_000_u32 {
            let t = f64::from(k) * 0.25e-3;
            worst = worst.max((walk.at(t) - direct.held(t)).amax());
        }
        for t in [7.0001, 3.5, 3.5011, 1e4] {
            assert!(
                (walk.at(t) - direct.held(t)).amax() < 1e-14,
                "a jump recomputes"
            );
            assert_eq!(walk.peek(t), walk.at(t));
        }
        assert!(worst < 1e-12, "worst {worst:e}");
        assert_eq!(walk.peek(0.0), direct.held(0.0));
    }
}
