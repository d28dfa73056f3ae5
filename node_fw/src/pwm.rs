//! Valve PWM of one muscle: turns a signed duty request into fill/exhaust valve commands.
//!
//! Each carrier period opens at most one valve with one pulse planned at the
//! period start. The plan compensates the valves' switching delays, never
//! emits a pulse (or a gap in a pulse train) shorter than the minimum pulse,
//! carries what it could not emit over to later periods so that the average
//! effective duty matches the request, and waits a dead time after one valve
//! closed before it opens the other. Whatever the calls, the two valve
//! commands are never true together.

/// Timing of the PWM and of the valves it drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PwmConfig {
    /// Carrier period, µs. 0 acts as 1.
    pub period_us: u32,
    /// Shortest pulse worth emitting, µs; also the shortest gap left between
    /// two pulses of one valve. At least the valve switching time.
    pub min_pulse_us: u32,
    /// Delay from an open command to the valve being open, µs.
    pub on_delay_us: u32,
    /// Delay from a close command to the valve being closed, µs.
    pub off_delay_us: u32,
    /// Time both valves stay commanded closed between one valve's close
    /// command and the other valve's open command, µs.
    pub reversal_dead_time_us: u32,
}

impl Default for PwmConfig {
    /// 50 Hz carrier for the Festo MHE2 (opens in 2 ms, closes in 2.5 ms).
    fn default() -> Self {
        let on_delay_us = 2_000;
        let off_delay_us = 2_500;
        Self {
            period_us: 20_000,
            min_pulse_us: 2_500,
            on_delay_us,
            off_delay_us,
            // The closing valve is shut 0.5 ms before the other one opens.
            reversal_dead_time_us: off_delay_us - on_delay_us + 500,
        }
    }
}

/// A safety override of the PWM.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Override {
    /// Both valves closed: the muscle holds its air.
    Hold,
    /// Exhaust open continuously, fill closed: the muscle empties.
    Vent,
}

/// Valve commands (`true` = commanded open).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct PwmOutput {
    /// Fill valve, from the supply into the muscle.
    pub fill: bool,
    /// Exhaust valve, from the muscle to atmosphere.
    pub exhaust: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Valve {
    Fill,
    Exhaust,
}

impl Valve {
    fn other(self) -> Self {
        match self {
            Self::Fill => Self::Exhaust,
            Self::Exhaust => Self::Fill,
        }
    }

    fn sign(self) -> f32 {
        match self {
            Self::Fill => 1.0,
            Self::Exhaust => -1.0,
        }
    }
}

/// The period's pulse: `valve` commanded open during `start_us..end_us`.
#[derive(Clone, Copy, Debug)]
struct Pulse {
    valve: Valve,
    start_us: u64,
    end_us: u64,
}

/// PWM of one muscle's fill and exhaust valves.
#[derive(Clone, Debug)]
pub struct Pwm {
    config: PwmConfig,
    /// Duty latched at the next period start.
    pending_duty: f32,
    /// Override asked for by the last `set_override`.
    requested: Option<Override>,
    /// Override in force (a release waits for the next period start).
    active: Option<Override>,
    /// Start of the current period; `None` before the first `update`.
    period_start_us: Option<u64>,
    last_now_us: u64,
    pulse: Option<Pulse>,
    applied: f32,
    /// Effective open time wanted but not yet delivered, µs (negative: delivered too much).
    carry_us: f32,
    /// Direction the carry belongs to.
    carry_valve: Option<Valve>,
    /// Last commands returned by `update`.
    out: PwmOutput,
    /// When each valve's command last went from open to closed.
    fill_closed_us: Option<u64>,
    exhaust_closed_us: Option<u64>,
}

impl Pwm {
    /// A PWM with both valves closed and duty 0; the first `update` starts the first period.
    pub fn new(config: PwmConfig) -> Self {
        Self {
            config,
            pending_duty: 0.0,
            requested: None,
            active: None,
            period_start_us: None,
            last_now_us: 0,
            pulse: None,
            applied: 0.0,
            carry_us: 0.0,
            carry_valve: None,
            out: PwmOutput::default(),
            fill_closed_us: None,
            exhaust_closed_us: None,
        }
    }

    /// Requested duty in −1..=1: > 0 fill, < 0 exhaust, the fraction of the
    /// period the valve should be effectively open. NaN or infinite → 0;
    /// clamped to ±1. Takes effect at the next period start.
    pub fn set_duty(&mut self, duty: f32) {
        self.pending_duty = if duty.is_finite() {
            duty.clamp(-1.0, 1.0)
        } else {
            0.0
        };
    }

    /// Safe-state / safety override, effective at once (from the next
    /// `update`); `None` returns to PWM at the next period start.
    pub fn set_override(&mut self, over: Option<Override>) {
        self.requested = over;
        if over.is_some() {
            self.active = over;
            self.pulse = None;
            self.applied = 0.0;
            self.carry_us = 0.0;
            self.carry_valve = None;
        }
    }

    /// Valve commands at `now_us`. At each period boundary latches the
    /// pending duty (or releases the override) and plans the period's pulse;
    /// skipped periods are dropped, time going backwards counts as none.
    pub fn update(&mut self, now_us: u64) -> PwmOutput {
        let now = now_us.max(self.last_now_us);
        self.last_now_us = now;
        let period = self.period();
        match self.period_start_us {
            None => self.start_period(now, now),
            Some(start) if now - start >= period => {
                self.start_period(start + (now - start) / period * period, now);
            }
            Some(_) => {}
        }
        let next = self.command(now);
        if let Some(p) = self.pulse
            && p.start_us <= now
            && now < p.end_us
        {
            if !next_is(next, p.valve) {
                // Reached too late to emit at least a minimum pulse.
                self.pulse = None;
                self.applied = 0.0;
            } else if !self.is_on(p.valve) && now > p.start_us {
                // Started late: only the rest of the pulse is delivered.
                self.applied = self.delivered_duty(p.valve, p.end_us - now, self.gain_us());
            }
        }
        if self.out.fill && !next.fill {
            self.fill_closed_us = Some(now);
        }
        if self.out.exhaust && !next.exhaust {
            self.exhaust_closed_us = Some(now);
        }
        self.out = next;
        next
    }

    /// The duty the current period delivers (after delay compensation,
    /// minimum pulse and error carry), in −1..=1; −1 under
    /// [`Override::Vent`], 0 under [`Override::Hold`].
    pub fn applied_duty(&self) -> f32 {
        match self.active {
            Some(Override::Vent) => -1.0,
            Some(Override::Hold) => 0.0,
            None => self.applied,
        }
    }

    /// Whether the next period start (where the pending duty is latched)
    /// lies after `now_us` and within `horizon_us` of it, or the PWM has not
    /// started. A period start at `now_us` that [`Self::update`] has not yet
    /// seen is not within: the duty pending for it is already set.
    pub fn latches_within(&self, now_us: u64, horizon_us: u64) -> bool {
        self.period_start_us.is_none_or(|start| {
            let next = start.saturating_add(self.period());
            next > now_us && next <= now_us.saturating_add(horizon_us)
        })
    }

    /// Time of the next output change at or after `now_us`: a pulse start or
    /// end, or the next period start (where `update` must be called to plan
    /// the next pulse, whether or not the output then changes). `now_us` if
    /// the output would change at `now_us` already (or before the first
    /// `update`); `u64::MAX` if an override holds the output for good.
    pub fn next_edge_us(&self, now_us: u64) -> u64 {
        let now = now_us.max(self.last_now_us);
        let Some(start) = self.period_start_us else {
            return now;
        };
        let period_end = start.saturating_add(self.period());
        if period_end <= now || self.command(now) != self.out {
            return now;
        }
        if self.active.is_some() {
            let release = if self.requested.is_some() {
                u64::MAX
            } else {
                period_end
            };
            return match (self.active, self.vent_open_at()) {
                (Some(Override::Vent), Some(t)) if !self.out.exhaust && t > now => t.min(release),
                _ => release,
            };
        }
        let edge = match self.pulse {
            Some(p) if self.is_on(p.valve) => p.end_us,
            Some(p) if now < p.start_us => p.start_us,
            _ => period_end,
        };
        edge.min(period_end)
    }

    fn period(&self) -> u64 {
        u64::from(self.config.period_us.max(1))
    }

    /// Effective minus commanded open time of a pulse, µs.
    fn gain_us(&self) -> f32 {
        self.config.off_delay_us as f32 - self.config.on_delay_us as f32
    }

    fn is_on(&self, valve: Valve) -> bool {
        next_is(self.out, valve)
    }

    fn closed_us(&self, valve: Valve) -> Option<u64> {
        match valve {
            Valve::Fill => self.fill_closed_us,
            Valve::Exhaust => self.exhaust_closed_us,
        }
    }

    /// Whether a pending override release at the period end would cut a
    /// pulse opened now shorter than the minimum.
    fn release_too_soon(&self, now: u64) -> bool {
        let period_end = self
            .period_start_us
            .map(|s| s.saturating_add(self.period()));
        self.requested.is_none()
            && period_end
                .is_some_and(|end| end.saturating_sub(now) < u64::from(self.config.min_pulse_us))
    }

    /// Whether the dead time since the fill valve was last commanded closed has passed.
    fn vent_may_open(&self, now: u64) -> bool {
        self.vent_open_at().is_none_or(|t| now >= t)
    }

    /// When venting may open the exhaust, if the fill closed recently enough to matter.
    fn vent_open_at(&self) -> Option<u64> {
        self.fill_closed_us
            .map(|t| t.saturating_add(u64::from(self.config.reversal_dead_time_us)))
    }

    /// Signed effective duty of `width_us` of commanded opening plus `gain_us`.
    fn delivered_duty(&self, valve: Valve, width_us: u64, gain_us: f32) -> f32 {
        let fraction = (width_us as f32 + gain_us) / self.period() as f32;
        valve.sign() * fraction.clamp(0.0, 1.0)
    }

    /// Commands at `now` from the override or the planned pulse, without side effects.
    fn command(&self, now: u64) -> PwmOutput {
        match self.active {
            Some(Override::Hold) => PwmOutput::default(),
            // The fill closes at once; the exhaust opens once the fill has
            // had the dead time to close, so the two never overlap on the
            // valves themselves (their closing delay exceeds the opening one).
            Some(Override::Vent) => PwmOutput {
                fill: false,
                exhaust: !self.out.fill
                    && self.vent_may_open(now)
                    && (self.out.exhaust || !self.release_too_soon(now)),
            },
            None => {
                let on = self.pulse.filter(|p| {
                    p.start_us <= now
                        && now < p.end_us
                        && (self.is_on(p.valve)
                            || p.end_us - now >= u64::from(self.config.min_pulse_us))
                });
                PwmOutput {
                    fill: on.is_some_and(|p| p.valve == Valve::Fill),
                    exhaust: on.is_some_and(|p| p.valve == Valve::Exhaust),
                }
            }
        }
    }

    /// Starts the period beginning at `t0` (≤ `now`): releases or keeps the
    /// override, latches the duty and plans the pulse.
    fn start_period(&mut self, t0: u64, now: u64) {
        self.period_start_us = Some(t0);
        self.active = self.requested;
        self.pulse = None;
        self.applied = 0.0;
        if self.active.is_some() {
            return;
        }
        let duty = self.pending_duty;
        let valve = if duty > 0.0 {
            Valve::Fill
        } else if duty < 0.0 {
            Valve::Exhaust
        } else {
            return;
        };
        if self.carry_valve != Some(valve) {
            self.carry_us = 0.0;
            self.carry_valve = Some(valve);
        }
        let period = self.period();
        let period_f = period as f32;
        let min_pulse = self.config.min_pulse_us as f32;
        self.carry_us += libm::fabsf(duty) * period_f;

        // A valve already open continues its run; one to be opened waits the
        // dead time after the other valve's close command (now, if it is
        // still open: this update closes it).
        let continuing = self.is_on(valve);
        let other = valve.other();
        let other_closed = if self.is_on(other) {
            Some(now)
        } else {
            self.closed_us(other)
        };
        let start = match other_closed {
            Some(closed) if !continuing => closed
                .saturating_add(u64::from(self.config.reversal_dead_time_us))
                .max(t0),
            _ => t0,
        };
        let end = t0.saturating_add(period);
        if start < end {
            let room = (end - start) as f32;
            // The delays lengthen a new run's opening by `gain`; a run
            // carried on from the last period has had its share.
            let gain = if continuing { 0.0 } else { self.gain_us() };
            let wanted = self.carry_us - gain;
            // A new pulse is emitted once the carry reaches half of the
            // shortest pulse's effective time (rounding, so the residual
            // stays centred on zero) and is then at least the minimum pulse.
            let emit = if continuing {
                wanted >= 0.5
            } else {
                self.carry_us > 0.0 && self.carry_us >= 0.5 * (min_pulse + gain)
            };
            if emit {
                let width = if continuing {
                    wanted
                } else {
                    wanted.max(min_pulse)
                };
                // Too short a gap before the period end: fill the period.
                let pulse_end = if room - width < min_pulse {
                    end
                } else {
                    start + libm::roundf(width) as u64
                };
                if continuing || (pulse_end - start) as f32 >= min_pulse {
                    let width_us = pulse_end - start;
                    self.pulse = Some(Pulse {
                        valve,
                        start_us: start,
                        end_us: pulse_end,
                    });
                    self.carry_us -= width_us as f32 + gain;
                    self.applied = self.delivered_duty(valve, width_us, gain);
                }
            }
        }
        self.carry_us = self.carry_us.clamp(-period_f, period_f);
    }
}

fn next_is(out: PwmOutput, valve: Valve) -> bool {
    match valve {
        Valve::Fill => out.fill,
        Valve::Exhaust => out.exhaust,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: u64 = 20_000;

    /// A valve's commanded-open run: (valve is fill, rise time, fall time).
    type Run = (bool, u64, u64);

    /// Calls `update` every `step_us` in `from_us..to_us` and returns the
    /// runs of each valve (a run still open at `to_us` ends there), checking
    /// that the two valves are never commanded together.
    fn runs(pwm: &mut Pwm, from_us: u64, to_us: u64, step_us: u64) -> Vec<Run> {
        let mut done = Vec::new();
        let mut rise: [Option<u64>; 2] = [None, None];
        let mut t = from_us;
        while t < to_us {
            let out = pwm.update(t);
            assert!(!(out.fill && out.exhaust), "both valves at {t}");
            for (i, on) in [out.fill, out.exhaust].into_iter().enumerate() {
                match (rise[i], on) {
                    (None, true) => rise[i] = Some(t),
                    (Some(r), false) => {
                        done.push((i == 0, r, t));
                        rise[i] = None;
                    }
                    _ => {}
                }
            }
            t += step_us;
        }
        for (i, r) in rise.iter().enumerate() {
            if let Some(r) = r {
                done.push((i == 0, *r, to_us));
            }
        }
        done.sort_by_key(|&(_, r, _)| r);
        done
    }

    fn pwm_with(duty: f32) -> Pwm {
        let mut pwm = Pwm::new(PwmConfig::default());
        pwm.set_duty(duty);
        pwm
    }

    #[test]
    fn half_duty_commands_fill_for_9_5_ms_from_each_period_start() {
        let mut pwm = pwm_with(0.5);
        let got = runs(&mut pwm, 0, 3 * T, 100);
        assert_eq!(
            got,
            [
                (true, 0, 9_500),
                (true, T, T + 9_500),
                (true, 2 * T, 2 * T + 9_500)
            ]
        );
        assert!((pwm.applied_duty() - 0.5).abs() < 1e-6);
        // Exact edges, not just on the 100 µs grid.
        assert!(pwm.update(3 * T).fill);
        assert!(pwm.update(3 * T + 9_499).fill);
        assert!(!pwm.update(3 * T + 9_500).fill);
    }

    #[test]
    fn new_duty_takes_effect_only_at_next_period_start() {
        let mut pwm = pwm_with(0.5);
        pwm.update(0);
        pwm.set_duty(0.25);
        let got = runs(&mut pwm, 100, 2 * T, 100);
        // 0.25 · 20 ms − 0.5 ms = 4.5 ms from the second period on.
        assert_eq!(got, [(true, 100, 9_500), (true, T, T + 4_500)]);
    }

    #[test]
    fn negative_duty_commands_the_exhaust_valve_only() {
        let mut pwm = pwm_with(-0.5);
        let got = runs(&mut pwm, 0, 2 * T, 100);
        assert_eq!(got, [(false, 0, 9_500), (false, T, T + 9_500)]);
        assert!((pwm.applied_duty() + 0.5).abs() < 1e-6);
    }

    #[test]
    fn full_duty_keeps_the_valve_commanded_for_whole_periods() {
        for (duty, fill) in [(1.0, true), (-1.0, false)] {
            let mut pwm = pwm_with(duty);
            assert_eq!(runs(&mut pwm, 0, 10 * T, 100), [(fill, 0, 10 * T)]);
            assert_eq!(pwm.applied_duty(), duty);
        }
    }

    #[test]
    fn duty_just_below_one_leaves_no_gap_shorter_than_min_pulse() {
        let mut pwm = pwm_with(0.97);
        let got = runs(&mut pwm, 0, 100 * T, 100);
        for pair in got.windows(2) {
            assert!(pair[1].1 - pair[0].2 >= 2_500, "short gap {pair:?}");
        }
        let effective: u64 = got.iter().map(|&(_, r, f)| f - r + 500).sum();
        let average = effective as f32 / (100 * T) as f32;
        assert!((average - 0.97).abs() < 0.005, "average {average}");
    }

    #[test]
    fn small_duty_emits_min_pulses_in_some_periods_averaging_the_request() {
        let periods = 200;
        let mut pwm = pwm_with(0.05);
        let got = runs(&mut pwm, 0, periods * T, 100);
        assert!(got.iter().all(|&(fill, r, f)| fill && f - r >= 2_500));
        assert!(got.len() > 10 && got.len() < 100, "{} pulses", got.len());
        let effective: u64 = got.iter().map(|&(_, r, f)| f - r + 500).sum();
        let average = effective as f32 / (periods * T) as f32;
        assert!((average - 0.05).abs() < 0.01 * 0.05, "average {average}");
    }

    #[test]
    fn reversal_after_the_other_valve_was_open_to_the_boundary_waits_the_dead_time() {
        let mut pwm = pwm_with(1.0);
        pwm.update(0);
        pwm.set_duty(-0.5);
        let got = runs(&mut pwm, 0, 2 * T, 100);
        // Exhaust opens 1 ms after the fill closed; 9.5 ms fits in the period.
        assert_eq!(got, [(true, 0, T), (false, T + 1_000, T + 10_500)]);

        // A pulse wider than the room left ends at the period end.
        let mut pwm = pwm_with(-1.0);
        pwm.update(0);
        pwm.set_duty(0.98);
        let got = runs(&mut pwm, 0, 2 * T, 100);
        assert_eq!(got, [(false, 0, T), (true, T + 1_000, 2 * T)]);
        assert!((pwm.applied_duty() - 19_500.0 / 20_000.0).abs() < 1e-6);
    }

    #[test]
    fn reversal_long_after_the_other_valve_closed_starts_at_the_period_start() {
        let mut pwm = pwm_with(0.5);
        pwm.update(0);
        pwm.set_duty(-0.5);
        let got = runs(&mut pwm, 0, 2 * T, 100);
        assert_eq!(got, [(true, 0, 9_500), (false, T, T + 9_500)]);
    }

    #[test]
    fn direction_change_discards_the_carry() {
        // 0.05 carries 1 ms per period and emits once it reaches 1.5 ms.
        let mut pwm = pwm_with(0.05);
        pwm.update(0);
        pwm.set_duty(-0.05);
        let got = runs(&mut pwm, 0, 3 * T, 100);
        assert_eq!(got, [(false, 2 * T, 2 * T + 2_500)]);
    }

    #[test]
    fn override_discards_the_carry() {
        let mut pwm = pwm_with(0.05);
        pwm.update(0);
        pwm.set_override(Some(Override::Hold));
        pwm.set_override(None);
        let got = runs(&mut pwm, 0, 3 * T, 100);
        assert_eq!(got, [(true, 2 * T, 2 * T + 2_500)]);
    }

    #[test]
    fn vent_closes_the_fill_at_once_opens_the_exhaust_after_the_dead_time_and_fill_resumes_likewise()
     {
        let mut pwm = pwm_with(1.0);
        assert!(pwm.update(0).fill);
        pwm.set_override(Some(Override::Vent));
        let vent = PwmOutput {
            fill: false,
            exhaust: true,
        };
        // The fill drops at once, the exhaust follows after the dead time.
        assert_eq!(pwm.update(5_000), PwmOutput::default());
        assert_eq!(pwm.next_edge_us(5_000), 6_000);
        assert_eq!(pwm.update(5_999), PwmOutput::default());
        assert_eq!(pwm.update(6_000), vent);
        assert_eq!(pwm.applied_duty(), -1.0);
        pwm.set_override(None);
        // The release waits for the period start, the fill for the dead time.
        assert_eq!(pwm.update(T - 1), vent);
        assert_eq!(pwm.update(T), PwmOutput::default());
        assert_eq!(pwm.next_edge_us(T), T + 1_000);
        assert!(!pwm.update(T + 999).fill);
        assert!(pwm.update(T + 1_000).fill);
    }

    #[test]
    fn hold_acts_at_once_until_released_at_a_period_start() {
        let mut pwm = pwm_with(-1.0);
        assert!(pwm.update(0).exhaust);
        pwm.set_override(Some(Override::Hold));
        assert_eq!(pwm.update(5_000), PwmOutput::default());
        assert_eq!(pwm.applied_duty(), 0.0);
        assert_eq!(pwm.update(3 * T), PwmOutput::default());
        pwm.set_override(None);
        assert_eq!(pwm.update(4 * T - 1), PwmOutput::default());
        assert!(pwm.update(4 * T).exhaust);
        assert_eq!(pwm.applied_duty(), -1.0);
    }

    #[test]
    fn nan_and_infinite_duty_command_no_valve() {
        for duty in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut pwm = pwm_with(0.5);
            pwm.update(0);
            pwm.set_duty(duty);
            assert_eq!(runs(&mut pwm, T, 3 * T, 100), []);
            assert_eq!(pwm.applied_duty(), 0.0);
        }
    }

    #[test]
    fn next_edge_us_gives_pulse_start_end_and_period_start() {
        let mut pwm = pwm_with(0.5);
        assert_eq!(pwm.next_edge_us(7), 7);
        pwm.update(0);
        assert_eq!(pwm.next_edge_us(0), 9_500);
        assert_eq!(pwm.next_edge_us(9_000), 9_500);
        pwm.update(9_500);
        assert_eq!(pwm.next_edge_us(9_500), T);
        assert_eq!(pwm.next_edge_us(T + 3), T + 3, "update overdue");

        // Driven edge to edge, the output is the same as sampled finely.
        let mut pwm = pwm_with(1.0);
        let mut t = 0;
        let mut edges = Vec::new();
        pwm.update(0);
        loop {
            let next = pwm.next_edge_us(t);
            assert!(next > t, "no progress at {t}");
            if next >= 3 * T {
                break;
            }
            t = next;
            if t == T {
                pwm.set_duty(-0.3);
            }
            let before = pwm.out;
            if pwm.update(t) != before {
                edges.push(t);
            }
        }
        // Fill closes at T, exhaust runs 1 ms later for 5.5 ms, then at 2T.
        assert_eq!(edges, [T, T + 1_000, T + 6_500, 2 * T, 2 * T + 5_500]);

        pwm.set_override(Some(Override::Hold));
        pwm.update(t);
        assert_eq!(pwm.next_edge_us(t), u64::MAX);
    }

    #[test]
    fn missed_periods_are_skipped_on_the_original_grid() {
        let mut pwm = pwm_with(0.5);
        pwm.update(100);
        assert!(!pwm.update(9_600).fill);
        // Late into the period starting at 3T + 100: 4.5 ms of the pulse left.
        assert!(pwm.update(3 * T + 5_100).fill);
        assert_eq!(pwm.next_edge_us(3 * T + 5_100), 3 * T + 9_600);
        assert!((pwm.applied_duty() - 5_000.0 / 20_000.0).abs() < 1e-6);
        assert!(!pwm.update(3 * T + 9_600).fill);
        // Too late for a minimum pulse: nothing this period.
        assert!(!pwm.update(5 * T + 8_000).fill);
        assert_eq!(pwm.applied_duty(), 0.0);
        assert!(pwm.update(6 * T + 100).fill);
    }

    #[test]
    fn time_going_backwards_counts_as_no_time_passed() {
        let mut pwm = pwm_with(0.5);
        pwm.update(0);
        assert!(pwm.update(9_000).fill);
        assert!(pwm.update(1_000).fill);
        assert!(!pwm.update(9_500).fill);
        assert!(!pwm.update(0).fill);
        pwm.set_duty(0.0);
        assert!(!pwm.update(T + 100).fill);
        // Back across the boundary: the new period (duty 0) stays.
        assert!(!pwm.update(100).fill);
    }
}
