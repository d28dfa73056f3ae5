//! Tubing: a second air volume between each muscle's valves and its chamber, a line restriction and a line delay.
//!
//! The default plant lumps the tube's air into the chamber (`dead_volume_m3`).
//! On the rig the valves fill and vent the tube, and the tube feeds the
//! chamber through its own resistance, the pressure wave arriving after the
//! line's transit time. Richer & Hurmuzlu (J. Dyn. Sys. Meas. Control
//! 122(3), 2000) model a pneumatic line as a delay L/c with a laminar
//! resistance `32 μ / D²` per unit length. Here, per muscle:
//!
//! - the tube's air is an isothermal volume `V_t = π D² L / 4` (its wall is
//!   close to every molecule), a state of the ROS2 vector: `p_t = m_t R T / V_t`;
//! - the flow from tube to chamber obeys `ρ Δp = a q + b q|q|`, a laminar
//!   Hagen–Poiseuille part `a = 128 μ L / (π D⁴)` and a turbulent Darcy part
//!   `b = f (L/D) / (2 A²)`, `ρ` the mean density (at the valves' flows the
//!   Reynolds number of a 4 mm line is 10⁴ or more, where the laminar law
//!   alone would understate the loss many times; the two parts are equal
//!   at Re = 64/f, near the laminar–turbulent transition for f ≈ 0.03);
//! - what leaves the tube reaches the chamber `L/c` later (rounded to whole
//!   plant steps, at least one): the air in transit is held in a delay line,
//!   so no mass is created or lost.
//!
//! Stiffness: a small tube behind a low resistance equalises in well under a
//! millisecond (`τ_t = V_t / (R T ∂q/∂Δp)`), so the plant puts `∂ṁ_t/∂m_t`
//! into the ROS2 W matrix; with the delay the chamber's side is an input
//! held over the step and adds nothing stiff.

use crate::mech_params::TubingSpec;

/// The longest line delay, in plant steps (the plant file's check refuses longer).
pub const MAX_DELAY_STEPS: usize = 1_000_000;

/// One muscle's tube.
#[derive(Clone, Debug, PartialEq)]
pub struct Tube {
    volume_m3: f64,
    inv_volume_m3: f64,
    /// Laminar coefficient a, Pa·s/m³.
    laminar: f64,
    /// Turbulent coefficient b, 1/m⁴.
    turbulent: f64,
    delay: DelayLine,
}

/// A restriction's flow and its slope.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestrictionFlow {
    /// Mass flow from tube to chamber, kg/s.
    pub flow_kg_s: f64,
    /// ∂flow/∂(p_tube − p_chamber), kg/(s·Pa).
    pub slope_kg_s_pa: f64,
}

impl Tube {
    /// Muscle `i`'s tube of a checked `[truth.tubing]`, for plant step `step_s`.
    pub fn new(spec: &TubingSpec, i: usize, step_s: f64) -> Self {
        let l = spec.length_m[i.min(2)];
        let d = spec.inner_diameter_m;
        let area = std::f64::consts::PI * d * d / 4.0;
        let delay_steps =
            ((l / spec.sound_speed_m_s / step_s).round() as usize).clamp(1, MAX_DELAY_STEPS);
        Self {
            volume_m3: area * l,
            inv_volume_m3: 1.0 / (area * l),
            laminar: 128.0 * spec.viscosity_pa_s * l / (std::f64::consts::PI * d.powi(4)),
            turbulent: spec.darcy_friction_factor * (l / d) / (2.0 * area * area),
            delay: DelayLine::new(delay_steps),
        }
    }

    /// Tube volume, m³.
    pub fn volume_m3(&self) -> f64 {
        self.volume_m3
    }

    /// 1 / tube volume, 1/m³.
    pub fn inv_volume_m3(&self) -> f64 {
        self.inv_volume_m3
    }

    /// The line delay in plant steps.
    pub fn delay_steps(&self) -> usize {
        self.delay.len()
    }

    /// Flow through the line from the tube at `p_tube_pa` to the chamber at
    /// `p_chamber_pa` (absolute), with `rt` = R·T.
    pub fn restriction(&self, p_tube_pa: f64, p_chamber_pa: f64, rt: f64) -> RestrictionFlow {
        let rho = (0.5 * (p_tube_pa + p_chamber_pa) / rt).max(1e-6);
        let dp = p_tube_pa - p_chamber_pa;
        let (a, b) = (self.laminar, self.turbulent);
        let q = 2.0 * rho * dp.abs() / (a + (a * a + 4.0 * b * rho * dp.abs()).sqrt());
        RestrictionFlow {
            flow_kg_s: q.copysign(dp),
            slope_kg_s_pa: rho / (a + 2.0 * b * q),
        }
    }

    /// Flow arriving at the chamber over the coming step, kg/s.
    pub fn arriving_kg_s(&self) -> f64 {
        self.delay.oldest()
    }

    /// Mean flow arriving at the chamber over the coming `k` steps, kg/s
    /// (`k` at most the delay: what arrives has left the tube already).
    pub fn arriving_mean_kg_s(&self, k: usize) -> f64 {
        self.delay.oldest_mean(k)
    }

    /// Records the mean flow that left the tube over the `k` steps just taken.
    pub fn departed_over(&mut self, flow_kg_s: f64, k: usize) {
        for _ in 0..k {
            self.delay.push(flow_kg_s);
        }
    }

    /// Records the mean flow that left the tube over the step just taken.
    pub fn departed(&mut self, flow_kg_s: f64) {
        self.delay.push(flow_kg_s);
    }

    /// Air in transit in the line, kg, for a step of `step_s`.
    pub fn in_transit_kg(&self, step_s: f64) -> f64 {
        self.delay.sum() * step_s
    }
}

/// A fixed delay of whole steps (a ring of the last `n` values).
#[derive(Clone, Debug, PartialEq)]
struct DelayLine {
    values: Vec<f64>,
    head: usize,
}

impl DelayLine {
    fn new(n: usize) -> Self {
        Self {
            values: vec![0.0; n.max(1)],
            head: 0,
        }
    }

    fn len(&self) -> usize {
        self.values.len()
    }

    /// The value pushed `n` pushes ago (zero at first).
    fn oldest(&self) -> f64 {
        self.values[self.head]
    }

    /// The mean of the `k` oldest values (`k` clamped to 1..=len).
    fn oldest_mean(&self, k: usize) -> f64 {
        let n = self.values.len();
        let k = k.clamp(1, n);
        let mut sum = 0.0;
        let mut at = self.head;
        for _ in 0..k {
            sum += self.values[at];
            at += 1;
            if at == n {
                at = 0;
            }
        }
        sum / k as f64
    }

    fn push(&mut self, v: f64) {
        self.values[self.head] = v;
        // A wrap in place of a remainder (an integer division) each step.
        self.head += 1;
        if self.head == self.values.len() {
            self.head = 0;
        }
    }

    fn sum(&self) -> f64 {
        self.values.iter().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> TubingSpec {
        TubingSpec {
            length_m: [1.0, 2.0, 0.5],
            inner_diameter_m: 4e-3,
            darcy_friction_factor: 0.03,
            viscosity_pa_s: 1.8e-5,
            sound_speed_m_s: 344.0,
        }
    }

    #[test]
    fn the_line_delay_is_l_over_c_in_whole_steps() {
        let tube = Tube::new(&spec(), 1, 1e-4);
        assert_eq!(tube.delay_steps(), 58); // 2 m / 344 m/s = 5.81 ms
        let mut tube = Tube::new(&spec(), 0, 1e-4);
        let n = tube.delay_steps();
        tube.departed(1.0);
        for _ in 1..n {
            assert_eq!(tube.arriving_kg_s(), 0.0);
            tube.departed(0.0);
        }
        assert_eq!(tube.arriving_kg_s(), 1.0);
    }

    #[test]
    fn the_restriction_is_laminar_when_small_and_its_slope_is_right() {
        let tube = Tube::new(&spec(), 0, 1e-4);
        let rt = 287.0 * 293.0;
        let small = tube.restriction(3e5 + 0.01, 3e5, rt);
        let rho = 3e5 / rt;
        let laminar =
            0.01 * rho / (128.0 * 1.8e-5 * 1.0 / (std::f64::consts::PI * 4e-3_f64.powi(4)));
        assert!((small.flow_kg_s - laminar).abs() < 1e-3 * laminar);
        // The slope is ∂q/∂Δp at a fixed mean pressure (fixed density).
        let at = tube.restriction(3.2e5, 3e5, rt);
        let next = tube.restriction(3.2e5 + 0.5, 3e5 - 0.5, rt);
        let numeric = next.flow_kg_s - at.flow_kg_s;
        assert!(
            (numeric - at.slope_kg_s_pa).abs() < 1e-3 * numeric,
            "{numeric} vs {}",
            at.slope_kg_s_pa
        );
        let back = tube.restriction(3e5, 3.2e5, rt);
        assert!((back.flow_kg_s + at.flow_kg_s).abs() < 1e-12);
    }
}
