//! Statistics of the main loop's period: mean, extremes, jitter and overruns.
//!
//! The firmware records the time of every control tick; a summary over the
//! last reporting interval tells whether the loop keeps its period on the
//! hardware (the executor's wake-up latency, interrupts, the ADC burst and
//! the node's own computation all show up as jitter).

/// Timing of the ticks since the last [`LoopTiming::take`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopStats {
    /// Periods measured.
    pub periods: u32,
    /// Mean period, µs.
    pub mean_us: f32,
    /// Shortest period, µs.
    pub min_us: u64,
    /// Longest period, µs.
    pub max_us: u64,
    /// Largest deviation from the nominal period, µs.
    pub max_jitter_us: u64,
    /// RMS deviation from the nominal period, µs.
    pub rms_jitter_us: f32,
    /// Periods longer than twice the nominal one.
    pub overruns: u32,
}

/// Accumulates tick times.
#[derive(Clone, Debug)]
pub struct LoopTiming {
    nominal_us: u64,
    last_us: Option<u64>,
    periods: u32,
    sum_us: u64,
    sum_sq_dev_us2: u64,
    min_us: u64,
    max_us: u64,
    max_jitter_us: u64,
    overruns: u32,
}

impl LoopTiming {
    /// Statistics against a nominal period of `nominal_us`.
    pub fn new(nominal_us: u32) -> Self {
        Self {
            nominal_us: u64::from(nominal_us),
            last_us: None,
            periods: 0,
            sum_us: 0,
            sum_sq_dev_us2: 0,
            min_us: u64::MAX,
            max_us: 0,
            max_jitter_us: 0,
            overruns: 0,
        }
    }

    /// Records a tick at `now_us`; the first tick only starts the count, and
    /// a time before the previous tick restarts it.
    pub fn record(&mut self, now_us: u64) {
        let last = self.last_us.replace(now_us);
        let Some(period) = last.and_then(|last| now_us.checked_sub(last)) else {
            return;
        };
        self.periods = self.periods.saturating_add(1);
        self.sum_us = self.sum_us.saturating_add(period);
        let dev = period.abs_diff(self.nominal_us);
        self.sum_sq_dev_us2 = self.sum_sq_dev_us2.saturating_add(dev.saturating_mul(dev));
        self.min_us = self.min_us.min(period);
        self.max_us = self.max_us.max(period);
        self.max_jitter_us = self.max_jitter_us.max(dev);
        if period > 2 * self.nominal_us {
            self.overruns = self.overruns.saturating_add(1);
        }
    }

    /// The statistics since the last call (`None` if no period was
    /// measured), and a fresh start that keeps the last tick's time.
    pub fn take(&mut self) -> Option<LoopStats> {
        let stats = (self.periods > 0).then(|| {
            let n = self.periods as f32;
            LoopStats {
                periods: self.periods,
                mean_us: self.sum_us as f32 / n,
                min_us: self.min_us,
                max_us: self.max_us,
                max_jitter_us: self.max_jitter_us,
                rms_jitter_us: libm::sqrtf(self.sum_sq_dev_us2 as f32 / n),
                overruns: self.overruns,
            }
        });
        let (nominal_us, last_us) = (self.nominal_us, self.last_us);
        *self = Self {
            nominal_us,
            last_us,
            ..Self::new(0)
        };
        stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_steady_loop_has_no_jitter() {
        let mut t = LoopTiming::new(1000);
        for i in 0..=100 {
            t.record(5_000 + i * 1000);
        }
        let s = t.take().unwrap();
        assert_eq!(
            (s.periods, s.min_us, s.max_us, s.max_jitter_us),
            (100, 1000, 1000, 0)
        );
        assert_eq!((s.mean_us, s.rms_jitter_us, s.overruns), (1000.0, 0.0, 0));
    }

    #[test]
    fn late_and_early_ticks_show_as_jitter_and_overruns() {
        let mut t = LoopTiming::new(1000);
        for now in [0, 1000, 2010, 2990, 6000, 7000] {
            t.record(now);
        }
        let s = t.take().unwrap();
        // Periods 1000, 1010, 980, 3010, 1000.
        assert_eq!((s.periods, s.min_us, s.max_us), (5, 980, 3010));
        assert_eq!((s.max_jitter_us, s.overruns), (2010, 1));
        assert!((s.mean_us - 1400.0).abs() < 1e-3, "{}", s.mean_us);
        let rms = ((100.0 + 400.0 + 2010.0f32 * 2010.0) / 5.0).sqrt();
        assert!((s.rms_jitter_us - rms).abs() < 1e-2, "{}", s.rms_jitter_us);
    }

    #[test]
    fn take_starts_a_new_interval_from_the_last_tick() {
        let mut t = LoopTiming::new(1000);
        assert_eq!(t.take(), None);
        t.record(0);
        assert_eq!(t.take(), None);
        t.record(1000);
        assert_eq!(t.take().map(|s| s.periods), Some(1));
        t.record(2500);
        let s = t.take().unwrap();
        assert_eq!((s.periods, s.max_us, s.max_jitter_us), (1, 1500, 500));
    }

    #[test]
    fn time_going_backwards_restarts_the_count_without_a_panic() {
        let mut t = LoopTiming::new(1000);
        t.record(10_000);
        t.record(5_000);
        assert_eq!(t.take(), None);
        t.record(6_000);
        assert_eq!(t.take().map(|s| s.min_us), Some(1000));
    }
}
