//! A poppet valve's switching as a real one's: Δp-dependent delays scattered per valve, ballistic short pulses, seat leakage.
//!
//! The coil's force follows the command after a dead time; then the poppet
//! travels its stroke at a constant rate, and stops at the seat or the
//! stop. A pulse too short for the poppet to reach its stop (shorter than
//! the minimum pulse) opens the valve only part of the way, and passes
//! proportionally less air than the ideal valve's delays would (the
//! opening is the lift: the curtain area of a poppet grows with it). The
//! dead time and the stroke time of each direction scale with a factor
//! drawn once per valve within the datasheet's tolerance band, and with the
//! pressure difference across the valve when it is commanded.
//!
//! A closed seat leaks as a narrow gap does: laminar and compressible
//! (isothermal Hagen–Poiseuille), `ṁ = G (p_up² − p_down²)`, with G set by
//! the standard leakage flow at 0.6 MPa gauge to the atmosphere.
//!
//! `[truth.valve_effects]` of a plant file ([`ValveEffects`]) sets them;
//! see `sim/plants/realistic_io.toml` for the numbers and their sources.

use rand_chacha::ChaCha8Rng;
use rand_core::Rng;

use crate::params::ValveEffects;
use crate::valve::RHO_ANR_KG_M3;

/// Smallest and largest factor the pressure difference may put on a delay
/// (a guard for a linear law far outside the range it was sized on).
const DP_FACTOR_RANGE: (f64, f64) = (0.2, 5.0);

/// How many coil-force changes may wait for their dead time at once. A
/// valve commanded faster than its dead time drops the oldest first; the
/// nodes' PWM never comes near it.
const PENDING: usize = 4;

/// A change of the coil's force, due after its dead time.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ForceChange {
    at_s: f64,
    on: bool,
    /// Lift per second while it holds (1 / stroke time).
    rate_per_s: f64,
}

/// One poppet valve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoppetValve {
    /// Dead time and stroke time of each direction, this valve's, at the reference Δp.
    dead_on_s: f64,
    dead_off_s: f64,
    stroke_on_s: f64,
    stroke_off_s: f64,
    on_per_pa: f64,
    off_per_pa: f64,
    reference_dp_pa: f64,
    commanded: bool,
    /// Coil force on (the poppet rises) or off (it falls).
    force_on: bool,
    rate_per_s: f64,
    /// Lift (0 closed, 1 fully open) at `lift_t_s`.
    lift: f64,
    lift_t_s: f64,
    pending: [ForceChange; PENDING],
    n_pending: usize,
}

impl PoppetValve {
    /// A closed valve of `effects`, whose delays are scaled by `on_factor`
    /// and `off_factor` (its draws within the tolerance band).
    pub fn new(effects: &ValveEffects, on_factor: f64, off_factor: f64) -> Self {
        let stroke = effects.stroke_s();
        let idle = ForceChange {
            at_s: 0.0,
            on: false,
            rate_per_s: 0.0,
        };
        Self {
            dead_on_s: (effects.on_delay_s - stroke) * on_factor,
            dead_off_s: (effects.off_delay_s - stroke) * off_factor,
            stroke_on_s: stroke * on_factor,
            stroke_off_s: stroke * off_factor,
            on_per_pa: effects.on_delay_per_mpa * 1e-6,
            off_per_pa: effects.off_delay_per_mpa * 1e-6,
            reference_dp_pa: effects.reference_dp_pa,
            commanded: false,
            force_on: false,
            rate_per_s: 1.0 / (stroke * off_factor),
            lift: 0.0,
            lift_t_s: 0.0,
            pending: [idle; PENDING],
            n_pending: 0,
        }
    }

    /// Command to fully open (`on`) or fully closed, s, at a pressure
    /// difference `dp_pa` across the valve: dead time plus stroke.
    pub fn delay_s(&self, on: bool, dp_pa: f64) -> f64 {
        let (dead, stroke, _) = self.timing(on, dp_pa);
        dead + stroke
    }

    /// Dead time, stroke time and the factor Δp puts on both.
    fn timing(&self, on: bool, dp_pa: f64) -> (f64, f64, f64) {
        let (dead, stroke, per_pa) = if on {
            (self.dead_on_s, self.stroke_on_s, self.on_per_pa)
        } else {
            (self.dead_off_s, self.stroke_off_s, self.off_per_pa)
        };
        let f = (1.0 + per_pa * (dp_pa - self.reference_dp_pa))
            .clamp(DP_FACTOR_RANGE.0, DP_FACTOR_RANGE.1);
        (dead * f, stroke * f, f)
    }

    /// Commands the valve at `t_s` with `dp_pa` across it. The coil's force
    /// follows after the dead time; a change due later than this one's is
    /// overtaken by it (a pulse shorter than the difference of the dead
    /// times never moves the poppet).
    pub fn command(&mut self, open: bool, t_s: f64, dp_pa: f64) {
        if open == self.commanded {
            return;
        }
        self.commanded = open;
        let (dead, stroke, _) = self.timing(open, dp_pa);
        let change = ForceChange {
            at_s: t_s + dead,
            on: open,
            rate_per_s: 1.0 / stroke,
        };
        while self.n_pending > 0 && self.pending[self.n_pending - 1].at_s >= change.at_s {
            self.n_pending -= 1;
        }
        if self.n_pending == PENDING {
            self.pending.copy_within(1.., 0);
            self.n_pending -= 1;
        }
        self.pending[self.n_pending] = change;
        self.n_pending += 1;
    }

    /// Moves the lift to `t_s` under the present force; returns its integral, s.
    fn travel(&mut self, t_s: f64) -> f64 {
        let dt = t_s - self.lift_t_s;
        if dt <= 0.0 {
            return 0.0;
        }
        self.lift_t_s = t_s;
        let y0 = self.lift;
        let (target, sign) = if self.force_on {
            (1.0, 1.0)
        } else {
            (0.0, -1.0)
        };
        let to_stop_s = (target - y0).abs() / self.rate_per_s;
        if to_stop_s >= dt {
            let y1 = y0 + sign * self.rate_per_s * dt;
            self.lift = y1;
            0.5 * (y0 + y1) * dt
        } else {
            self.lift = target;
            0.5 * (y0 + target) * to_stop_s + target * (dt - to_stop_s)
        }
    }

    /// Advances to `t_s`; returns the integral of the lift over the way, s.
    pub fn advance(&mut self, t_s: f64) -> f64 {
        let mut integral = 0.0;
        while self.n_pending > 0 && self.pending[0].at_s <= t_s {
            let change = self.pending[0];
            integral += self.travel(change.at_s);
            self.force_on = change.on;
            self.rate_per_s = change.rate_per_s;
            self.pending.copy_within(1.., 0);
            self.n_pending -= 1;
        }
        integral + self.travel(t_s)
    }

    /// Whether nothing moves: no change pending and the poppet at rest.
    fn at_rest(&self) -> bool {
        self.n_pending == 0 && self.lift == if self.force_on { 1.0 } else { 0.0 }
    }

    /// Advances to `t_s` and returns the mean lift over the coming step `h_s`
    /// (without advancing over it).
    pub fn mean_lift(&mut self, t_s: f64, h_s: f64) -> f64 {
        // A poppet at rest with nothing pending stays (most steps of most valves).
        if self.at_rest() {
            return self.lift;
        }
        self.advance(t_s);
        if self.at_rest() || h_s <= 0.0 {
            return self.lift;
        }
        let mut ahead = *self;
        ahead.advance(t_s + h_s) / h_s
    }

    /// The next time the lift's course bends, s, from its last advance:
    /// the next force change, or the end of the present travel (`None`:
    /// it rests with nothing pending). Between two bends the lift is linear in time.
    pub fn next_bend_s(&self) -> Option<f64> {
        let target = if self.force_on { 1.0 } else { 0.0 };
        let pending = (self.n_pending > 0).then(|| self.pending[0].at_s);
        let stop = (self.lift != target)
            .then(|| self.lift_t_s + (target - self.lift).abs() / self.rate_per_s);
        match (pending, stop) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// The lift at `t_s` (at or after the last advance), without advancing.
    pub fn lift_at(&self, t_s: f64) -> f64 {
        let mut ahead = *self;
        ahead.advance(t_s);
        ahead.lift
    }

    /// Lift now (after the last [`advance`](Self::advance)).
    pub fn lift(&self) -> f64 {
        self.lift
    }
}

/// The six valves of the rig (per muscle fill, exhaust) and their leakage.
#[derive(Clone, Debug)]
pub struct RigValves {
    valves: [[PoppetValve; 2]; 3],
    /// Seat leakage G of `ṁ = G (p_up² − p_down²)`, kg/(s·Pa²).
    leak_kg_s_pa2: f64,
    /// Subsonic exponent m.
    subsonic_exponent: f64,
}

impl RigValves {
    /// The rig's valves, each with its delay factors drawn from `rng`
    /// (uniform in the tolerance band; per valve the on factor, then the
    /// off factor; muscle by muscle, fill before exhaust), with `flow` the
    /// atmosphere's pressure setting the leakage's reference.
    pub fn new(effects: &ValveEffects, atmosphere_pa: f64, rng: &mut ChaCha8Rng) -> Self {
        let [lo, hi] = effects.delay_scatter;
        let mut draw = || 1.0 + lo + (hi - lo) * unit(rng);
        let mut valves = [[PoppetValve::new(effects, 1.0, 1.0); 2]; 3];
        for pair in &mut valves {
            for v in pair {
                let on = draw();
                let off = draw();
                *v = PoppetValve::new(effects, on, off);
            }
        }
        // The leakage, a standard flow at 0.6 MPa gauge to the atmosphere.
        let leak_kg_s = effects.seat_leakage_l_min / 60_000.0 * RHO_ANR_KG_M3;
        let p_up = 6.0e5 + atmosphere_pa;
        let leak_kg_s_pa2 = leak_kg_s / (p_up * p_up - atmosphere_pa * atmosphere_pa);
        Self {
            valves,
            leak_kg_s_pa2,
            subsonic_exponent: effects.subsonic_exponent,
        }
    }

    /// Commands muscle `i`'s fill and exhaust valve at `t_s`, with
    /// `dp_pa` across each.
    pub fn command(&mut self, i: usize, fill: bool, exhaust: bool, t_s: f64, dp_pa: [f64; 2]) {
        if let Some([f, e]) = self.valves.get_mut(i) {
            f.command(fill, t_s, dp_pa[0]);
            e.command(exhaust, t_s, dp_pa[1]);
        }
    }

    /// Muscle `i`'s fill and exhaust openings (mean lifts) over the step `[t_s, t_s + h_s]`.
    pub fn openings(&mut self, i: usize, t_s: f64, h_s: f64) -> (f64, f64) {
        match self.valves.get_mut(i) {
            Some([f, e]) => (f.mean_lift(t_s, h_s), e.mean_lift(t_s, h_s)),
            None => (0.0, 0.0),
        }
    }

    /// Muscle `i`'s fill and exhaust openings (lifts) now.
    pub fn openings_now(&self, i: usize) -> (f64, f64) {
        self.valves
            .get(i)
            .map_or((0.0, 0.0), |[f, e]| (f.lift(), e.lift()))
    }

    /// Air leaking into a chamber at `p_pa` through its fill valve's seat
    /// from `supply_pa` and out through its exhaust valve's seat to
    /// `atmosphere_pa` (absolute pressures), kg/s. The seats leak in
    /// parallel with the opening, which passes some 10⁴ times more.
    pub fn seat_leak_kg_s(&self, supply_pa: f64, p_pa: f64, atmosphere_pa: f64) -> f64 {
        self.leak_kg_s_pa2
            * (supply_pa * supply_pa + atmosphere_pa * atmosphere_pa - 2.0 * p_pa * p_pa)
    }

    /// Whether muscle `i`'s fill and exhaust poppets are off their seats.
    pub fn lifted(&self, i: usize) -> (bool, bool) {
        self.valves
            .get(i)
            .map_or((false, false), |[f, e]| (f.lift() > 0.0, e.lift() > 0.0))
    }

    /// The valves (per muscle fill, exhaust).
    pub fn valves(&self) -> &[[PoppetValve; 2]; 3] {
        &self.valves
    }

    /// The subsonic exponent m of their flow.
    pub fn subsonic_exponent(&self) -> f64 {
        self.subsonic_exponent
    }
}

/// A uniform draw in [0, 1) from the top 53 bits of one output.
pub(crate) fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use rand_core::SeedableRng;

    use super::*;
    use crate::valve::Iso6358;

    /// The MHE2 figures of `realistic_io.toml`.
    fn mhe2() -> ValveEffects {
        ValveEffects {
            on_delay_s: 1.9e-3,
            off_delay_s: 1.7e-3,
            reference_dp_pa: 6.0e5,
            on_delay_per_mpa: 0.4,
            off_delay_per_mpa: -0.25,
            delay_scatter: [-0.3, 0.1],
            min_pulse_s: 1.0e-3,
            seat_leakage_l_min: 0.01,
            subsonic_exponent: 0.6,
        }
    }

    const FLOW: Iso6358 = Iso6358 {
        conductance_m3_s_pa: 3.7e-9,
        critical_ratio: 0.4,
    };

    #[test]
    fn at_the_reference_dp_the_delays_are_the_configured_ones_scaled_by_the_valve_factor() {
        let e = mhe2();
        let v = PoppetValve::new(&e, 1.0, 1.0);
        assert!((v.delay_s(true, 6.0e5) - 1.9e-3).abs() < 1e-15);
        assert!((v.delay_s(false, 6.0e5) - 1.7e-3).abs() < 1e-15);
        let v = PoppetValve::new(&e, 0.8, 1.1);
        assert!((v.delay_s(true, 6.0e5) - 0.8 * 1.9e-3).abs() < 1e-15);
        assert!((v.delay_s(false, 6.0e5) - 1.1 * 1.7e-3).abs() < 1e-15);
        // Against a smaller Δp it opens sooner and closes later.
        assert!((v.delay_s(true, 1.0e5) / v.delay_s(true, 6.0e5) - 0.8).abs() < 1e-12);
        assert!((v.delay_s(false, 1.0e5) / v.delay_s(false, 6.0e5) - 1.125).abs() < 1e-12);
    }

    #[test]
    fn a_valve_opens_fully_after_its_on_delay_and_closes_after_its_off_delay() {
        let e = mhe2();
        let mut v = PoppetValve::new(&e, 1.0, 1.0);
        v.command(true, 0.0, 6.0e5);
        v.advance(1.1e-3 - 1e-9);
        assert_eq!(v.lift(), 0.0, "dead time");
        v.advance(1.5e-3);
        assert!((v.lift() - 0.5).abs() < 1e-9, "half the stroke");
        v.advance(1.9e-3);
        assert!((v.lift() - 1.0).abs() < 1e-9);
        v.command(false, 10e-3, 6.0e5);
        v.advance(10.9e-3);
        assert_eq!(v.lift(), 1.0, "off dead time");
        v.advance(11.7e-3);
        assert!(v.lift().abs() < 1e-9);
    }

    #[test]
    fn the_delay_factors_over_many_valves_fill_the_tolerance_band_uniformly() {
        let e = mhe2();
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let mut factors = Vec::new();
        for _ in 0..2000 {
            let valves = RigValves::new(&e, 101_300.0, &mut rng);
            for pair in valves.valves() {
                for v in pair {
                    factors.push(v.delay_s(true, 6.0e5) / e.on_delay_s);
                    factors.push(v.delay_s(false, 6.0e5) / e.off_delay_s);
                }
            }
        }
        let n = factors.len() as f64;
        let mean = factors.iter().sum::<f64>() / n;
        let var = factors.iter().map(|f| (f - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let (lo, hi) = (0.7, 1.1);
        // Uniform on [0.7, 1.1]: mean 0.9, σ = 0.4/√12 = 0.1155.
        assert!((mean - 0.9).abs() < 0.003, "mean {mean}");
        assert!(
            (var.sqrt() / ((hi - lo) / 12f64.sqrt()) - 1.0).abs() < 0.02,
            "σ {}",
            var.sqrt()
        );
        let min = factors.iter().copied().fold(f64::INFINITY, f64::min);
        let max = factors.iter().copied().fold(0.0, f64::max);
        assert!(min >= lo - 1e-12 && min < lo + 0.002, "min {min}");
        assert!(max <= hi + 1e-12 && max > hi - 0.002, "max {max}");
        // Each tenth of the band holds a tenth of the draws (±1.5 % of n, ≈ 5σ).
        for bin in 0..10 {
            let a = lo + 0.04 * f64::from(bin);
            let count = factors
                .iter()
                .filter(|f| **f >= a && **f < a + 0.04)
                .count();
            assert!((count as f64 / n - 0.1).abs() < 0.015, "bin {bin}: {count}");
        }
    }

    /// Mass through a valve at a fixed choked Δp for a pulse of `width_s`.
    fn pulse_mass(width_s: f64) -> f64 {
        let e = ValveEffects {
            seat_leakage_l_min: 0.0,
            ..mhe2()
        };
        let mut valves = RigValves::new(&e, 101_300.0, &mut ChaCha8Rng::seed_from_u64(1));
        let valves_unscattered = PoppetValve::new(&e, 1.0, 1.0);
        valves.valves[0][0] = valves_unscattered;
        let q_open = FLOW.mass_flow_with_exponent(6.0e5, 1.0e5, 293.0, 0.6);
        let h = 1e-5;
        let mut mass = 0.0;
        for k in 0..2000 {
            let t = f64::from(k) * h;
            valves.command(0, t < width_s - 1e-12, false, t, [6.0e5, 0.0]);
            mass += valves.openings(0, t, h).0 * q_open * h;
        }
        mass
    }

    #[test]
    fn pulses_shorter_than_the_minimum_give_proportionally_less_mass() {
        let e = mhe2();
        let stroke = e.stroke_s();
        let q_open = FLOW.mass_flow_with_exponent(6.0e5, 1.0e5, 293.0, 0.6);
        // The ideal delays' mass of a pulse w: open for w + dead_off − dead_on.
        let ideal = |w: f64| (w + (e.off_delay_s - stroke) - (e.on_delay_s - stroke)) * q_open;
        for w in [1.0e-3, 1.5e-3, 3.0e-3] {
            let m = pulse_mass(w);
            assert!(
                (m / ideal(w) - 1.0).abs() < 2e-3,
                "w = {w}: {m} vs {}",
                ideal(w)
            );
        }
        for w in [0.4e-3, 0.6e-3, 0.8e-3] {
            // The poppet reaches lift d/stroke and falls back: mass d²/stroke,
            // the ideal's times the peak lift.
            let d = w - (e.on_delay_s - e.off_delay_s);
            let peak = d / stroke;
            let m = pulse_mass(w);
            assert!(
                (m / (ideal(w) * peak) - 1.0).abs() < 5e-3,
                "w = {w}: {m} against {}",
                ideal(w) * peak
            );
        }
        // Below the difference of the dead times nothing moves.
        assert_eq!(pulse_mass(0.15e-3), 0.0);
    }

    #[test]
    fn a_closed_valve_leaks_its_seat_leakage_laminar_in_the_squares_of_the_pressures() {
        let e = mhe2();
        let atm = 101_300.0;
        let valves = RigValves::new(&e, atm, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(valves.openings_now(1), (0.0, 0.0));
        let l_min = |kg_s: f64| kg_s / RHO_ANR_KG_M3 * 60_000.0;
        // A chamber at the atmosphere: only the fill seat leaks, from 6 bar.
        let from_6_bar = valves.seat_leak_kg_s(6.0e5 + atm, atm, atm);
        assert!(
            (l_min(from_6_bar) - 0.01).abs() < 1e-12,
            "{} l/min",
            l_min(from_6_bar)
        );
        // A chamber at the supply: only the exhaust seat leaks, the same flow out.
        let to_atm = valves.seat_leak_kg_s(6.0e5 + atm, 6.0e5 + atm, atm);
        assert!((to_atm + from_6_bar).abs() < 1e-20);
        // Half-way in the squares, nothing flows: in and out balance.
        let p_mid = ((((6.0e5 + atm) * (6.0e5 + atm)) + atm * atm) / 2.0).sqrt();
        assert!(valves.seat_leak_kg_s(6.0e5 + atm, p_mid, atm).abs() < 1e-20);
        // At 3 bar gauge with the supply vented: out through both seats, as (p² − p_atm²).
        let out_3 = -valves.seat_leak_kg_s(atm, 3.0e5 + atm, atm);
        let ratio = ((4.013e5f64).powi(2) - atm * atm) / ((7.013e5f64).powi(2) - atm * atm);
        assert!((out_3 / from_6_bar - 2.0 * ratio).abs() < 1e-12);
        // The leak is small beside the open valve's flow (some 10⁻⁴).
        let open = FLOW.mass_flow_with_exponent(6.0e5 + atm, atm, crate::valve::T_ANR_K, 0.6);
        assert!(from_6_bar / open < 1e-4 && from_6_bar / open > 1e-5);
    }
}
