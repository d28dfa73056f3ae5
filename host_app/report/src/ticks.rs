//! Axis ticks a person can read: steps of 1, 2 or 5 × 10ⁿ, and labels whose precision follows the step, for the GUI's plots and the report's figures.

/// The smallest step of 1, 2 or 5 × 10ⁿ that is at least `min_step`; `None`
/// unless `min_step` is a positive finite number.
pub fn nice_step(min_step: f64) -> Option<f64> {
    if !(min_step.is_finite() && min_step > 0.0) {
        return None;
    }
    // log10 may land a hair under an exact power of ten: the ×10 covers it.
    let decade = 10f64.powf(min_step.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * decade)
        .find(|s| *s >= min_step * (1.0 - 1e-9))
}

/// The ticks of one axis: where they are and the step between them.
#[derive(Clone, Debug, PartialEq)]
pub struct Ticks {
    /// The tick values, ascending, all inside the range.
    pub values: Vec<f64>,
    /// The step between neighbouring ticks (1, 2 or 5 × 10ⁿ).
    pub step: f64,
}

impl Ticks {
    /// The ticks of an axis over `range`: the widest 1-2-5 step that puts
    /// at least three ticks inside it and, where one does, at most
    /// `max_ticks`. A 1-2-5 ladder rises by up to 2.5 a rung, so a small
    /// `max_ticks` can be passed (never beyond 7 ticks). An empty or
    /// non-finite range has no ticks (and a step of 1).
    pub fn of(range: (f64, f64), max_ticks: usize) -> Self {
        let (lo, hi) = range;
        let none = Self {
            values: Vec::new(),
            step: 1.0,
        };
        let span = hi - lo;
        if !(lo.is_finite() && hi.is_finite() && span.is_finite() && span > 0.0) {
            return none;
        }
        let max_ticks = max_ticks.max(3);
        // n ticks a step apart span (n − 1) steps; a wider step gives fewer.
        let Some(mut step) = nice_step(span / (max_ticks - 1) as f64) else {
            return none;
        };
        // A range a hair wider than two steps may hold only two: halve down
        // the 1-2-5 ladder until three fit (a few rungs at most).
        for _ in 0..8 {
            let (first, last) = ((lo / step).ceil(), (hi / step).floor());
            if last - first >= 2.0 {
                let values = (0..=(last - first) as i64)
                    .map(|i| (first + i as f64) * step)
                    .collect();
                return Self { values, step };
            }
            step = smaller_step(step);
        }
        none
    }

    /// The label of each tick, as [`tick_label`] writes it.
    pub fn labels(&self, range: (f64, f64)) -> Vec<String> {
        self.values
            .iter()
            .map(|v| tick_label(*v, self.step, range))
            .collect()
    }
}

/// The next 1-2-5 step below `step` (itself a 1-2-5 step).
fn smaller_step(step: f64) -> f64 {
    let decade = 10f64.powf(step.log10().floor());
    let mantissa = (step / decade).round();
    if mantissa >= 5.0 {
        2.0 * decade
    } else if mantissa >= 2.0 {
        decade
    } else {
        0.5 * decade
    }
}

/// The text of the tick at `value` on an axis over `range` whose ticks are
/// `step` apart.
///
/// As many decimals as the step needs, so that ticks a step apart never read
/// the same; scientific notation on an axis that reaches 10⁶ or stays under
/// 10⁻³ (one notation for every tick of an axis). A tick at zero (or a
/// rounding error away from it) reads as zero, not "-0.0".
pub fn tick_label(value: f64, step: f64, range: (f64, f64)) -> String {
    let step = step.abs();
    if !value.is_finite() || !step.is_finite() || step <= 0.0 {
        return format!("{value}");
    }
    let value = if value.abs() < step * 1e-6 {
        0.0
    } else {
        value
    };
    let reach = range.0.abs().max(range.1.abs());
    if (1e-3..1e6).contains(&reach) || !reach.is_finite() {
        return format!("{value:.*}", decimals(step));
    }
    if value == 0.0 {
        return "0".to_owned();
    }
    // The mantissa's decimals: the step in units of the value's leading digit.
    let exponent = value.abs().log10().floor();
    format!("{value:.*e}", decimals(step / 10f64.powf(exponent)))
}

/// Decimals that write `step` (a positive finite number) without rounding it
/// away: 0 for 5, 1 for 0.2, 2 for 0.25, at most 17.
fn decimals(step: f64) -> usize {
    let mut d = (-step.log10().floor()).max(0.0) as usize;
    while d < 17 {
        let scaled = step * 10f64.powi(d as i32);
        if (scaled - scaled.round()).abs() <= 1e-6 * scaled {
            break;
        }
        d += 1;
    }
    d
}

#[cfg(test)]
mod tests {
    use super::{Ticks, nice_step, tick_label};

    #[test]
    fn nice_steps_are_one_two_or_five_times_a_power_of_ten() {
        for (min, step) in [
            (0.15, 0.2),
            (0.2, 0.2),
            (0.21, 0.5),
            (0.7, 1.0),
            (1.0, 1.0),
            (1000.0, 1000.0),
            (3.0e-7, 5.0e-7),
            (4.1e4, 5.0e4),
        ] {
            let got = nice_step(min).unwrap();
            assert!((got - step).abs() <= 1e-12 * step, "{min}: {got}");
        }
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(nice_step(bad), None, "{bad}");
        }
    }

    /// Five ticks across ranges from 10⁻⁹ to 10⁸, each a 1-2-5 step apart
    /// and placed where a plot would put them (around zero, far from it in
    /// units of the range, or near 1).
    #[test]
    fn neighbouring_ticks_read_differently_at_every_range() {
        for span in [1e-9, 1e-6, 0.25, 0.5, 1.0, 2.0, 100.0, 3e5, 1e8] {
            for centre in [0.0, -0.3 * span, 7.0 * span, 200.0 * span, 1.0] {
                let step = nice_step(span / 4.0).unwrap();
                let first = ((centre - span / 2.0) / step).ceil();
                let range = (centre - span / 2.0, centre + span / 2.0);
                let labels: Vec<String> = (0..5)
                    .map(|i| tick_label((first + f64::from(i)) * step, step, range))
                    .collect();
                for pair in labels.windows(2) {
                    assert_ne!(pair[0], pair[1], "span {span}, centre {centre}: {labels:?}");
                }
                for (i, l) in labels.iter().enumerate() {
                    let back: f64 = l.parse().unwrap();
                    let value = (first + i as f64) * step;
                    assert!(
                        (back - value).abs() <= 0.01 * step,
                        "span {span}: {l} for {value}"
                    );
                }
            }
        }
    }

    /// Every axis a figure draws, from 10⁻⁹ to 10⁶ wide, around zero, off
    /// it and far from it (the campaign's −0.38…0.41 among them): three to
    /// `max` ticks inside the range, a 1-2-5 step apart, labels distinct
    /// and reading back as their value.
    #[test]
    fn an_axis_gets_three_to_max_ticks_at_every_range() {
        let mut ranges = vec![(-0.38, 0.41), (0.0, 1e-9), (1.0, 1.0 + 1e-9), (-1e6, 1e6)];
        let mut span = 1e-9;
        while span <= 1e6 {
            for centre in [0.0, 0.37 * span, -3.3 * span, 250.0 * span, 1.0] {
                ranges.push((centre - span / 2.0, centre + span / 2.0));
            }
            span *= 1.9;
        }
        for max in [3, 4, 6, 11] {
            for &range in &ranges {
                let ticks = Ticks::of(range, max);
                let n = ticks.values.len();
                assert!(n >= 3, "{range:?}, max {max}: {ticks:?}");
                // More than `max` only where the next wider step fits two.
                let wider = nice_step(ticks.step * 1.01).unwrap();
                let fit = (range.1 / wider).floor() - (range.0 / wider).ceil() + 1.0;
                assert!(n <= max || fit < 3.0, "{range:?}, max {max}: {ticks:?}");
                assert!(
                    ticks.values.iter().all(|v| (range.0..=range.1).contains(v)),
                    "{range:?}: {ticks:?}"
                );
                let nice = nice_step(ticks.step).unwrap();
                assert!(
                    (nice - ticks.step).abs() <= 1e-9 * nice,
                    "{range:?}: {ticks:?}"
                );
                let labels = ticks.labels(range);
                for pair in labels.windows(2) {
                    assert_ne!(pair[0], pair[1], "{range:?}, max {max}: {labels:?}");
                }
                for (l, v) in labels.iter().zip(&ticks.values) {
                    let back: f64 = l.parse().unwrap();
                    assert!(
                        (back - v).abs() <= 0.01 * ticks.step,
                        "{range:?}: {l} for {v}"
                    );
                }
            }
        }
        let campaign = Ticks::of((-0.38, 0.41), 4);
        assert_eq!(
            campaign.labels((-0.38, 0.41)),
            ["-0.2", "0.0", "0.2", "0.4"]
        );
    }

    #[test]
    fn an_empty_or_broken_range_has_no_ticks() {
        for range in [
            (1.0, 1.0),
            (1.0, 0.0),
            (f64::NAN, 1.0),
            (0.0, f64::INFINITY),
        ] {
            assert!(Ticks::of(range, 5).values.is_empty(), "{range:?}");
        }
    }

    #[test]
    fn labels_read_as_a_person_writes_them() {
        let unit = (-1.0, 1.0);
        assert_eq!(tick_label(0.2, 0.1, unit), "0.2");
        assert_eq!(tick_label(-0.25, 0.05, unit), "-0.25");
        assert_eq!(tick_label(0.30000000000000004, 0.1, unit), "0.3");
        assert_eq!(tick_label(-1e-17, 0.1, unit), "0.0");
        assert_eq!(tick_label(0.75, 0.25, unit), "0.75");
        assert_eq!(tick_label(150.0, 50.0, (0.0, 300.0)), "150");
        let pressure = (3.0e5, 4.0e5);
        assert_eq!(tick_label(350_000.0, 50_000.0, pressure), "350000");
        let near_one = (0.9999, 1.0004);
        assert_eq!(tick_label(1.00005, 5e-5, near_one), "1.00005");
        let tiny = (-5e-7, 1.3e-6);
        assert_eq!(tick_label(1.2e-6, 2e-7, tiny), "1.2e-6");
        assert_eq!(tick_label(-4e-7, 2e-7, tiny), "-4e-7");
        assert_eq!(tick_label(0.0, 2e-7, tiny), "0");
        assert_eq!(tick_label(2.5e6, 5e5, (0.0, 3e6)), "2.5e6");
        assert_eq!(tick_label(0.0, 5e5, (0.0, 3e6)), "0");
        assert_eq!(tick_label(f64::NAN, 1.0, unit), "NaN");
    }
}
