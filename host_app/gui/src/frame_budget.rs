//! How often the window repaints: a share of one core for drawing, and the frame times it saw.
//!
//! Drawing a frame costs CPU time (building the UI, tessellating, and with
//! software rendering rasterising too); repainting as often as the display
//! allows would let the renderer take a core the control loop needs. The
//! [`FrameBudget`] waits after each frame at least as long as a share of
//! the frame's cost: a frame of `c` seconds is followed by a pause of
//! `c · (1 − share) / share`, never less than the shortest interval. At
//! the default share of one half a 20 ms frame is shown every 40 ms, a
//! 5 ms one at the display's 60 Hz. The cost is smoothed over a few frames
//! so the rate does not flicker.
//!
//! A frame's cost is its CPU time as eframe measures it, or the whole time
//! to the next frame when painting held that one up ([`frame_cost_s`]):
//! with software rendering the rasteriser's threads do most of the work,
//! outside the frame's CPU time.
//!
//! The arithmetic takes the frame's cost as an argument and reads no clock.

use std::time::Duration;

/// The repaint policy of the window.
#[derive(Clone, Debug)]
pub struct FrameBudget {
    /// Shortest time between two repaints, s (the display's rate).
    pub min_interval_s: f64,
    /// Longest time between two repaints, s (the plots still roll).
    pub max_interval_s: f64,
    /// Share of one core drawing may take, 0–1.
    pub share: f64,
    smoothed_cost_s: Option<f64>,
}

impl Default for FrameBudget {
    fn default() -> Self {
        Self {
            min_interval_s: 1.0 / 60.0,
            max_interval_s: 1.0,
            share: 0.5,
            smoothed_cost_s: None,
        }
    }
}

impl FrameBudget {
    /// The pause before the next repaint after a frame that cost `cost_s`
    /// seconds of CPU (`None`: not known, the first frame).
    pub fn next_delay(&mut self, cost_s: Option<f64>) -> Duration {
        if let Some(c) = cost_s.filter(|c| c.is_finite() && *c >= 0.0) {
            self.smoothed_cost_s = Some(match self.smoothed_cost_s {
                None => c,
                // Up at once, down slowly: a slow frame is answered by the next pause.
                Some(s) if c > s => c,
                Some(s) => s + (c - s) * 0.2,
            });
        }
        let share = if self.share.is_finite() {
            self.share.clamp(0.05, 1.0)
        } else {
            0.5
        };
        let cost = self.smoothed_cost_s.unwrap_or(0.0);
        let pause = cost * (1.0 - share) / share;
        let lo = self.min_interval_s.max(0.0);
        let hi = self.max_interval_s.max(lo);
        Duration::from_secs_f64(pause.clamp(lo, hi))
    }
}

/// What the last frame cost, s: its CPU time `cpu_s` as eframe measured
/// it (building, tessellating, submitting), or, when the next frame came
/// later than that and the pause asked for (`delay_s`) allow, the whole
/// interval `interval_s`: painting held it up (a software rasteriser's own
/// threads, the presentation), and that is drawing's cost too.
pub fn frame_cost_s(cpu_s: Option<f64>, interval_s: Option<f64>, delay_s: f64) -> Option<f64> {
    /// Lateness below this is the scheduler's, not the painting's, s.
    const SLACK_S: f64 = 0.002;
    match (cpu_s, interval_s) {
        (Some(c), Some(i)) if i > c + delay_s + SLACK_S => Some(i),
        (Some(c), _) => Some(c),
        (None, _) => None,
    }
}

/// Frame costs the window saw, for its report on closing.
#[derive(Clone, Debug, Default)]
pub struct FrameStats {
    /// Cost of each frame ([`frame_cost_s`]), ms.
    pub cost_ms: Vec<f64>,
    /// Time from each frame's start to the next's, ms.
    pub interval_ms: Vec<f64>,
}

/// Frames kept for the statistics (an hour at 60 Hz); later ones are not counted.
const FRAMES_KEPT: usize = 216_000;

impl FrameStats {
    /// Adds one frame.
    pub fn push(&mut self, cost_ms: Option<f64>, interval_ms: Option<f64>) {
        if let Some(c) = cost_ms.filter(|c| c.is_finite())
            && self.cost_ms.len() < FRAMES_KEPT
        {
            self.cost_ms.push(c);
        }
        if let Some(i) = interval_ms.filter(|i| i.is_finite())
            && self.interval_ms.len() < FRAMES_KEPT
        {
            self.interval_ms.push(i);
        }
    }

    /// The `q`-quantile (0–1) of `values`, nearest rank; `None` when empty.
    pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = (q.clamp(0.0, 1.0) * (v.len() - 1) as f64).round() as usize;
        v.get(rank).copied()
    }

    /// In words: frames, median and p99 of the cost and of the interval.
    pub fn summary(&self) -> String {
        let q = |v: &[f64], q: f64| {
            Self::quantile(v, q).map_or("–".to_owned(), |x| format!("{x:.1}"))
        };
        format!(
            "{} frames, cost per frame median {} ms, p99 {} ms; between frames median {} ms, p99 {} ms",
            self.cost_ms.len(),
            q(&self.cost_ms, 0.5),
            q(&self.cost_ms, 0.99),
            q(&self.interval_ms, 0.5),
            q(&self.interval_ms, 0.99),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cheap_frame_repaints_at_the_display_rate_and_a_dear_one_waits_its_share() {
        let mut b = FrameBudget::default();
        assert_eq!(b.next_delay(None), Duration::from_secs_f64(1.0 / 60.0));
        assert_eq!(
            b.next_delay(Some(0.002)),
            Duration::from_secs_f64(1.0 / 60.0)
        );
        // Half a core: a 30 ms frame waits 30 ms.
        let d = b.next_delay(Some(0.030)).as_secs_f64();
        assert!((d - 0.030).abs() < 1e-9, "{d}");
        // Never longer than the longest interval.
        assert_eq!(b.next_delay(Some(10.0)), Duration::from_secs_f64(1.0));
    }

    #[test]
    fn the_cost_rises_at_once_and_falls_slowly() {
        let mut b = FrameBudget::default();
        b.next_delay(Some(0.040));
        let after_one_cheap = b.next_delay(Some(0.0)).as_secs_f64();
        assert!(after_one_cheap > 0.030, "{after_one_cheap}");
        for _ in 0..50 {
            b.next_delay(Some(0.0));
        }
        assert_eq!(b.next_delay(Some(0.0)), Duration::from_secs_f64(1.0 / 60.0));
    }

    #[test]
    fn nonsense_costs_and_shares_are_ignored_rather_than_a_panic() {
        let mut b = FrameBudget {
            share: f64::NAN,
            ..FrameBudget::default()
        };
        for c in [f64::NAN, -1.0, f64::INFINITY] {
            let d = b.next_delay(Some(c));
            assert_eq!(d, Duration::from_secs_f64(1.0 / 60.0));
        }
    }

    #[test]
    fn a_frame_held_up_by_painting_costs_its_whole_interval() {
        // On time: the CPU time is the cost.
        assert_eq!(frame_cost_s(Some(0.010), Some(0.027), 0.017), Some(0.010));
        // 300 ms between frames that asked for 17 ms and took 10 ms of CPU.
        assert_eq!(frame_cost_s(Some(0.010), Some(0.300), 0.017), Some(0.300));
        assert_eq!(frame_cost_s(None, Some(0.300), 0.017), None);
        assert_eq!(frame_cost_s(Some(0.010), None, 0.017), Some(0.010));
    }

    #[test]
    fn quantiles_are_by_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(FrameStats::quantile(&v, 0.5), Some(51.0));
        assert_eq!(FrameStats::quantile(&v, 0.99), Some(99.0));
        assert_eq!(FrameStats::quantile(&[], 0.5), None);
    }
}
