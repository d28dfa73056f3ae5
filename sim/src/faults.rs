//! Fault injection: what can go wrong on the rig, scheduled from the plant file or switched at run time.
//!
//! Plant faults (a dithering length transducer, a supply pressure change) act
//! inside the plant; bus faults (frame loss, latency, a silent node, bursts of
//! random frames) act on the virtual CAN bus. [`FaultSchedule`] answers, for
//! any time, which are in force; run-time switches override the schedule.

use serde::{Deserialize, Serialize};

/// One scheduled fault, as written in a plant file's `[[faults]]` array.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultSpec {
    /// A square-wave dither added to one length transducer over `[start_s, end_s)`
    /// (the paper's Sec. V-C test).
    LengthDither {
        /// Muscle 1..=3.
        muscle: u8,
        /// Start, s.
        start_s: f64,
        /// End, s.
        end_s: f64,
        /// Peak amplitude, m.
        amplitude_m: f64,
        /// Square-wave frequency, Hz.
        frequency_hz: f64,
    },
    /// The supply pressure changes to `supply_pa_gauge` at `at_s`.
    SupplyStep {
        /// Time, s.
        at_s: f64,
        /// New supply pressure, Pa gauge.
        supply_pa_gauge: f64,
    },
    /// Each frame is lost with `probability` over `[start_s, end_s)`.
    FrameLoss {
        /// Start, s.
        start_s: f64,
        /// End, s.
        end_s: f64,
        /// Probability per frame, 0..=1.
        probability: f64,
    },
    /// Every frame is delayed by `latency_s` over `[start_s, end_s)`.
    Latency {
        /// Start, s.
        start_s: f64,
        /// End, s.
        end_s: f64,
        /// Added latency, s.
        latency_s: f64,
    },
    /// A node sends nothing over `[start_s, end_s)`.
    SilentNode {
        /// Node id 1..=3.
        node: u8,
        /// Start, s.
        start_s: f64,
        /// End, s.
        end_s: f64,
    },
    /// A burst of `count` random frames at `at_s`.
    RandomFrames {
        /// Time, s.
        at_s: f64,
        /// Number of frames.
        count: u32,
    },
}

type CheckError = (String, String, String);

fn window(start_s: f64, end_s: f64) -> Result<(), CheckError> {
    if !(start_s.is_finite() && start_s >= 0.0) {
        return Err(("start_s".into(), start_s.to_string(), "must be >= 0".into()));
    }
    if !(end_s.is_finite() && end_s > start_s) {
        return Err((
            "end_s".into(),
            end_s.to_string(),
            "must be after start_s".into(),
        ));
    }
    Ok(())
}

impl FaultSpec {
    /// Checks the values; on error, the key, the value and the rule.
    pub fn check(&self) -> Result<(), CheckError> {
        match *self {
            FaultSpec::LengthDither {
                muscle,
                start_s,
                end_s,
                amplitude_m,
                frequency_hz,
            } => {
                if !(1..=3).contains(&muscle) {
                    return Err((
                        "muscle".into(),
                        muscle.to_string(),
                        "must be 1, 2 or 3".into(),
                    ));
                }
                window(start_s, end_s)?;
                if !(amplitude_m.is_finite() && (0.0..=0.05).contains(&amplitude_m)) {
                    return Err((
                        "amplitude_m".into(),
                        amplitude_m.to_string(),
                        "must be in [0, 0.05]".into(),
                    ));
                }
                if !(frequency_hz.is_finite() && frequency_hz > 0.0 && frequency_hz <= 5000.0) {
                    return Err((
                        "frequency_hz".into(),
                        frequency_hz.to_string(),
                        "must be in (0, 5000]".into(),
                    ));
                }
                Ok(())
            }
            FaultSpec::SupplyStep {
                at_s,
                supply_pa_gauge,
            } => {
                if !(at_s.is_finite() && at_s >= 0.0) {
                    return Err(("at_s".into(), at_s.to_string(), "must be >= 0".into()));
                }
                if !(supply_pa_gauge.is_finite()
                    && supply_pa_gauge > 0.0
                    && supply_pa_gauge <= 1.0e6)
                {
                    return Err((
                        "supply_pa_gauge".into(),
                        supply_pa_gauge.to_string(),
                        "must be in (0, 1e6]".into(),
                    ));
                }
                Ok(())
            }
            FaultSpec::FrameLoss {
                start_s,
                end_s,
                probability,
            } => {
                window(start_s, end_s)?;
                if !(0.0..=1.0).contains(&probability) {
                    return Err((
                        "probability".into(),
                        probability.to_string(),
                        "must be in [0, 1]".into(),
                    ));
                }
                Ok(())
            }
            FaultSpec::Latency {
                start_s,
                end_s,
                latency_s,
            } => {
                window(start_s, end_s)?;
                if !(latency_s.is_finite() && (0.0..=1.0).contains(&latency_s)) {
                    return Err((
                        "latency_s".into(),
                        latency_s.to_string(),
                        "must be in [0, 1]".into(),
                    ));
                }
                Ok(())
            }
            FaultSpec::SilentNode {
                node,
                start_s,
                end_s,
            } => {
                if !(1..=3).contains(&node) {
                    return Err(("node".into(), node.to_string(), "must be 1, 2 or 3".into()));
                }
                window(start_s, end_s)
            }
            FaultSpec::RandomFrames { at_s, count } => {
                if !(at_s.is_finite() && at_s >= 0.0) {
                    return Err(("at_s".into(), at_s.to_string(), "must be >= 0".into()));
                }
                if count > 100_000 {
                    return Err((
                        "count".into(),
                        count.to_string(),
                        "must be at most 100000".into(),
                    ));
                }
                Ok(())
            }
        }
    }
}

/// Run-time switches (from the GUI's simulated-rig panel); `None` leaves the schedule in charge.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultOverrides {
    /// Supply pressure, Pa gauge.
    pub supply_pa_gauge: Option<f64>,
    /// Dither on one length transducer: (muscle index 0..3, amplitude m, frequency Hz).
    pub length_dither: Option<(usize, f64, f64)>,
    /// Frame loss probability.
    pub frame_loss: Option<f64>,
    /// Added latency, s.
    pub latency_s: Option<f64>,
    /// Silenced nodes (index 0..3).
    pub silent: [Option<bool>; 3],
}

/// What the plant must apply at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantFaults {
    /// Supply pressure in force, Pa gauge.
    pub supply_pa_gauge: f64,
    /// Offset added to each length transducer, m.
    pub length_offset_m: [f64; 3],
}

/// What the bus must apply at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BusFaults {
    /// Frame loss probability.
    pub frame_loss: f64,
    /// Added latency, s.
    pub latency_s: f64,
    /// Which nodes are silent (index 0..3).
    pub silent: [bool; 3],
}

/// The scheduled faults of a run plus the run-time overrides.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultSchedule {
    specs: Vec<FaultSpec>,
    /// Run-time switches.
    pub overrides: FaultOverrides,
    bursts_done: Vec<bool>,
}

fn square_wave(t_s: f64, start_s: f64, amplitude: f64, frequency_hz: f64) -> f64 {
    let phase = ((t_s - start_s) * frequency_hz).fract();
    if phase < 0.5 { amplitude } else { -amplitude }
}

impl FaultSchedule {
    /// A schedule of checked fault specifications.
    pub fn new(specs: Vec<FaultSpec>) -> Self {
        let bursts_done = vec![false; specs.len()];
        Self {
            specs,
            overrides: FaultOverrides::default(),
            bursts_done,
        }
    }

    /// The first scheduled supply step after `t_s`, s (`None`: none is left).
    pub fn next_supply_step_s(&self, t_s: f64) -> Option<f64> {
        self.specs
            .iter()
            .filter_map(|spec| match *spec {
                FaultSpec::SupplyStep { at_s, .. } if at_s > t_s => Some(at_s),
                _ => None,
            })
            .reduce(f64::min)
    }

    /// Plant faults in force at `t_s`, given the plant's own supply pressure.
    pub fn plant(&self, t_s: f64, base_supply_pa_gauge: f64) -> PlantFaults {
        let mut supply = base_supply_pa_gauge;
        let mut latest_step = f64::NEG_INFINITY;
        let mut offset = [0.0; 3];
        for spec in &self.specs {
            match *spec {
                FaultSpec::SupplyStep {
                    at_s,
                    supply_pa_gauge,
                } if t_s >= at_s && at_s >= latest_step => {
                    latest_step = at_s;
                    supply = supply_pa_gauge;
                }
                FaultSpec::LengthDither {
                    muscle,
                    start_s,
                    end_s,
                    amplitude_m,
                    frequency_hz,
                } if (start_s..end_s).contains(&t_s) => {
                    if let Some(o) = offset.get_mut(usize::from(muscle).wrapping_sub(1)) {
                        *o += square_wave(t_s, start_s, amplitude_m, frequency_hz);
                    }
                }
                _ => {}
            }
        }
        if let Some(s) = self.overrides.supply_pa_gauge {
            supply = s;
        }
        if let Some((muscle, amplitude, frequency)) = self.overrides.length_dither
            && let Some(o) = offset.get_mut(muscle)
        {
            *o += square_wave(t_s, 0.0, amplitude, frequency.max(1e-6));
        }
        PlantFaults {
            supply_pa_gauge: supply,
            length_offset_m: offset,
        }
    }

    /// Bus faults in force at `t_s`.
    pub fn bus(&self, t_s: f64) -> BusFaults {
        let mut f = BusFaults {
            frame_loss: 0.0,
            latency_s: 0.0,
            silent: [false; 3],
        };
        for spec in &self.specs {
            match *spec {
                FaultSpec::FrameLoss {
                    start_s,
                    end_s,
                    probability,
                } if (start_s..end_s).contains(&t_s) => {
                    f.frame_loss = f.frame_loss.max(probability)
                }
                FaultSpec::Latency {
                    start_s,
                    end_s,
                    latency_s,
                } if (start_s..end_s).contains(&t_s) => f.latency_s = f.latency_s.max(latency_s),
                FaultSpec::SilentNode {
                    node,
                    start_s,
                    end_s,
                } if (start_s..end_s).contains(&t_s) => {
                    if let Some(s) = f.silent.get_mut(usize::from(node).wrapping_sub(1)) {
                        *s = true;
                    }
                }
                _ => {}
            }
        }
        let o = &self.overrides;
        f.frame_loss = o.frame_loss.unwrap_or(f.frame_loss);
        f.latency_s = o.latency_s.unwrap_or(f.latency_s);
        for (s, o) in f.silent.iter_mut().zip(o.silent) {
            *s = o.unwrap_or(*s);
        }
        f
    }

    /// Random-frame bursts that fall due at or before `t_s` and were not yet
    /// taken: the total frame count. Each burst is returned once.
    pub fn take_bursts(&mut self, t_s: f64) -> u32 {
        let mut count = 0;
        for (spec, done) in self.specs.iter().zip(self.bursts_done.iter_mut()) {
            if let FaultSpec::RandomFrames { at_s, count: n } = *spec
                && !*done
                && t_s >= at_s
            {
                *done = true;
                count += n;
            }
        }
        count
    }
}

impl FaultSchedule {
    /// Applies the bus faults in force at `t_s` to `bus`, and injects the
    /// random-frame bursts that fell due. `node_endpoints` names the
    /// endpoints of nodes 1..=3, which a silent-node fault mutes.
    pub fn apply_to_bus(
        &mut self,
        t_s: f64,
        bus: &crate::bus::VirtualBus,
        node_endpoints: [&str; 3],
    ) {
        let f = self.bus(t_s);
        bus.set_loss_probability(f.frame_loss);
        bus.set_latency_s(f.latency_s);
        for (name, silent) in node_endpoints.iter().zip(f.silent) {
            bus.set_muted(name, silent);
        }
        let burst = self.take_bursts(t_s);
        if burst > 0 {
            bus.inject_random_burst(burst as usize);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dither_is_active_only_in_its_window_and_on_its_muscle() {
        let s = FaultSchedule::new(vec![FaultSpec::LengthDither {
            muscle: 2,
            start_s: 55.0,
            end_s: 56.0,
            amplitude_m: 5e-4,
            frequency_hz: 50.0,
        }]);
        assert_eq!(s.plant(54.9, 5e5).length_offset_m, [0.0; 3]);
        let on = s.plant(55.001, 5e5).length_offset_m;
        assert_eq!(on[0], 0.0);
        assert_eq!(on[1].abs(), 5e-4);
        assert_eq!(s.plant(56.0, 5e5).length_offset_m, [0.0; 3]);
    }

    #[test]
    fn supply_step_holds_from_its_time_and_overrides_win() {
        let mut s = FaultSchedule::new(vec![FaultSpec::SupplyStep {
            at_s: 30.0,
            supply_pa_gauge: 3.9e5,
        }]);
        assert_eq!(s.plant(29.9, 5e5).supply_pa_gauge, 5e5);
        assert_eq!(s.plant(30.0, 5e5).supply_pa_gauge, 3.9e5);
        s.overrides.supply_pa_gauge = Some(4.5e5);
        assert_eq!(s.plant(40.0, 5e5).supply_pa_gauge, 4.5e5);
    }

    #[test]
    fn bus_faults_follow_their_windows_and_bursts_fire_once() {
        let mut s = FaultSchedule::new(vec![
            FaultSpec::FrameLoss {
                start_s: 1.0,
                end_s: 2.0,
                probability: 0.2,
            },
            FaultSpec::SilentNode {
                node: 3,
                start_s: 1.5,
                end_s: 3.0,
            },
            FaultSpec::RandomFrames {
                at_s: 2.0,
                count: 50,
            },
        ]);
        assert_eq!(s.bus(0.5).frame_loss, 0.0);
        assert_eq!(s.bus(1.5).frame_loss, 0.2);
        assert_eq!(s.bus(1.5).silent, [false, false, true]);
        assert_eq!(s.take_bursts(1.9), 0);
        assert_eq!(s.take_bursts(2.1), 50);
        assert_eq!(s.take_bursts(2.2), 0);
    }

    #[test]
    fn bad_fault_values_name_their_key() {
        let bad = FaultSpec::FrameLoss {
            start_s: 1.0,
            end_s: 2.0,
            probability: 1.5,
        };
        assert_eq!(bad.check().unwrap_err().0, "probability");
        let bad = FaultSpec::SilentNode {
            node: 4,
            start_s: 0.0,
            end_s: 1.0,
        };
        assert_eq!(bad.check().unwrap_err().0, "node");
    }
}
