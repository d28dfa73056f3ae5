//! The truth plant's realistic valves and transducers, as the plant file switches them on: what the plant's hooks call.
//!
//! Each of `[truth.valve_effects]`, `[truth.pressure_transducer]` and
//! `[truth.length_transducer]` switches its effect on; without them the
//! plant takes its ideal code paths and draws exactly what it drew before.
//! Each effect draws from a ChaCha8 stream of its own (the plant seed on a
//! stream number no other generator uses), so switching one on changes
//! none of the other random sequences.

use crate::params::PlantFile;
use crate::sensors::{AnalogFrontEnd, Reading, Transducers};
use crate::transducer_class::{LengthFrontEnd, PressureFrontEnd, effect_rng};
use crate::valve_dynamics::RigValves;

/// Stream numbers of the effects' generators.
const VALVE_STREAM: u64 = 0x10;
const PRESSURE_UNITS_STREAM: u64 = 0x11;
const PRESSURE_NOISE_STREAM: u64 = 0x12;
const LENGTH_STREAM: u64 = 0x13;

/// The realistic parts a plant file switched on.
#[derive(Clone, Debug)]
pub struct IoEffects {
    valves: Option<RigValves>,
    pressure: Option<PressureFrontEnd>,
    length: Option<LengthFrontEnd>,
    /// Subsonic exponent m of the valves' flow (0.5 without valve effects).
    subsonic_exponent: f64,
    /// Per muscle, the last fill and exhaust command (for the pick-up's edges).
    commanded: [[bool; 2]; 3],
}

impl IoEffects {
    /// The effects of `file`'s truth plant.
    pub fn new(file: &PlantFile) -> Self {
        let t = &file.truth;
        let valves = t.valve_effects.as_ref().map(|v| {
            RigValves::new(
                v,
                t.air.atmosphere_pa,
                &mut effect_rng(file.seed, VALVE_STREAM),
            )
        });
        let pressure = t.pressure_transducer.as_ref().map(|p| {
            PressureFrontEnd::new(
                p,
                &mut effect_rng(file.seed, PRESSURE_UNITS_STREAM),
                &mut effect_rng(file.seed, PRESSURE_NOISE_STREAM),
            )
        });
        let length = t
            .length_transducer
            .as_ref()
            .map(|l| LengthFrontEnd::new(l, &mut effect_rng(file.seed, LENGTH_STREAM)));
        Self {
            subsonic_exponent: t
                .valve_effects
                .as_ref()
                .map_or(0.5, |v| v.subsonic_exponent),
            valves,
            pressure,
            length,
            commanded: [[false; 2]; 3],
        }
    }

    /// Subsonic exponent m of the valves' flow.
    pub fn subsonic_exponent(&self) -> f64 {
        self.subsonic_exponent
    }

    /// The realistic valves, if switched on.
    pub fn valves(&self) -> Option<&RigValves> {
        self.valves.as_ref()
    }

    /// Whether the transducers are the ideal ones.
    pub fn ideal_transducers(&self) -> bool {
        self.pressure.is_none() && self.length.is_none()
    }

    /// Muscle `i`'s valves commanded at `t_s` (PWM mode), with `dp_pa`
    /// across the fill and the exhaust valve: records the coils' switching
    /// edges, and with realistic valves returns their openings over the
    /// step `h_s` (None: the ideal valves decide).
    pub fn command(
        &mut self,
        i: usize,
        fill: bool,
        exhaust: bool,
        t_s: f64,
        h_s: f64,
        dp_pa: [f64; 2],
    ) -> Option<(f64, f64)> {
        if let (Some(pressure), Some(was)) = (&mut self.pressure, self.commanded.get_mut(i)) {
            for (valve, now) in [fill, exhaust].into_iter().enumerate() {
                if now != was[valve] {
                    pressure.edge(i, valve, now, t_s);
                    was[valve] = now;
                }
            }
        }
        let valves = self.valves.as_mut()?;
        valves.command(i, fill, exhaust, t_s, dp_pa);
        Some(valves.openings(i, t_s, h_s))
    }

    /// The seats' leakage into a chamber at `p_pa` (None without valve effects), kg/s.
    pub fn seat_leak_kg_s(&self, supply_pa: f64, p_pa: f64, atmosphere_pa: f64) -> Option<f64> {
        self.valves
            .as_ref()
            .map(|v| v.seat_leak_kg_s(supply_pa, p_pa, atmosphere_pa))
    }

    /// Reads the transducers through the effects switched on; `t_s` is
    /// when the ADC's burst ends (the reading's time), so a coil edge of the
    /// last 128 µs lands inside it.
    pub fn read(
        &mut self,
        transducers: &mut Transducers,
        t_s: f64,
        contraction_m: [f64; 3],
        offset_m: [f64; 3],
        pressure_pa_gauge: [f64; 3],
        conversions: [u16; 3],
    ) -> [Reading; 3] {
        let mut x = contraction_m;
        if let Some(length) = &self.length {
            for (i, xi) in x.iter_mut().enumerate() {
                *xi += length.error_m(i, contraction_m[i]);
            }
        }
        match &mut self.pressure {
            Some(pressure) => {
                let mut p = pressure_pa_gauge;
                for (i, pi) in p.iter_mut().enumerate() {
                    *pi = pressure.element(i, *pi);
                }
                transducers.read_oversampled_with(
                    x,
                    offset_m,
                    p,
                    conversions,
                    &mut BurstAt { pressure, t_s },
                )
            }
            None => transducers.read_oversampled(x, offset_m, pressure_pa_gauge, conversions),
        }
    }
}

/// The pressure front end's bursts starting at one time.
struct BurstAt<'a> {
    pressure: &'a mut PressureFrontEnd,
    t_s: f64,
}

impl AnalogFrontEnd for BurstAt<'_> {
    fn burst(&mut self, i: usize, n: u16) -> &[f64] {
        self.pressure.burst_values(i, self.t_s, n)
    }

    fn burst_sum(&mut self, i: usize, n: u16) -> f64 {
        self.pressure.burst_sum(i, self.t_s, n)
    }
}
