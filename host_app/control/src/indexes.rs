//! The paper's Table I performance indexes (Xu & Yao 2001): L2[e], e_M, e_F, L2[u] and c_u of a run.

use std::collections::VecDeque;

/// Which of the last samples make the final period.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Window {
    /// The last so many samples.
    Samples(usize),
    /// The last ⌈N/10⌉ samples of a run of N.
    TenthOfRun,
}

/// Accumulates a run sampled at a fixed period into its [`Indexes`].
///
/// Memory is bounded by the final window: running sums for L2 and e_M, and the |e| of the
/// samples of the last final period for e_F.
#[derive(Clone, Debug)]
pub struct IndexAccumulator {
    window: Window,
    sample_period_s: f64,
    samples: u64,
    rejected: u64,
    sum_e2_rad2: [f64; 2],
    max_e_rad: [f64; 2],
    start_samples: u64,
    max_e_after_start_rad: [f64; 2],
    sum_u2: [f64; 3],
    sum_du2: [f64; 3],
    last_duty: Option<[f64; 3]>,
    recent_e_rad: VecDeque<[f64; 2]>,
}

impl IndexAccumulator {
    /// An empty run sampled every `sample_period_s`. e_F looks at the last
    /// round(`final_period_s` / `sample_period_s`) samples (at least one); if `final_period_s` is
    /// `None`, or either period is not a positive finite number, at the last ⌈N/10⌉ samples.
    pub fn new(sample_period_s: f64, final_period_s: Option<f64>) -> Self {
        let ratio = final_period_s.map_or(f64::NAN, |p| p / sample_period_s);
        let window = if ratio.is_finite() && ratio > 0.0 && sample_period_s > 0.0 {
            // `as` saturates; a window longer than the run keeps the whole run.
            Window::Samples(ratio.round().max(1.0) as usize)
        } else {
            Window::TenthOfRun
        };
        Self {
            window,
            sample_period_s,
            samples: 0,
            rejected: 0,
            sum_e2_rad2: [0.0; 2],
            max_e_rad: [0.0; 2],
            start_samples: 0,
            max_e_after_start_rad: [0.0; 2],
            sum_u2: [0.0; 3],
            sum_du2: [0.0; 3],
            last_duty: None,
            recent_e_rad: VecDeque::new(),
        }
    }

    /// Leaves the first round(`start_s` / sample period) accepted samples
    /// (the trajectory's start from rest) out of `e_m_after_start_deg`; every
    /// other index still counts them.
    pub fn with_start_window(mut self, start_s: f64) -> Self {
        let n = start_s / self.sample_period_s;
        // `as` saturates; NaN gives 0.
        self.start_samples = if n.is_finite() && n > 0.0 {
            n.round() as u64
        } else {
            0
        };
        self
    }

    /// One sample: tracking error per axis (rad) and duty per valve (the nodes' duty
    /// command u of (61), as their samples report it). A sample with any
    /// non-finite value is counted as rejected and otherwise ignored; Δu then runs from the
    /// last accepted sample.
    pub fn push(&mut self, error_rad: [f64; 2], duty: [f64; 3]) {
        if !error_rad.iter().chain(&duty).all(|v| v.is_finite()) {
            self.rejected += 1;
            return;
        }
        self.samples += 1;
        let abs_e = error_rad.map(f64::abs);
        for ((sum, max), e) in self
            .sum_e2_rad2
            .iter_mut()
            .zip(&mut self.max_e_rad)
            .zip(abs_e)
        {
            *sum += e * e;
            *max = max.max(e);
        }
        if self.samples > self.start_samples {
            for (max, e) in self.max_e_after_start_rad.iter_mut().zip(abs_e) {
                *max = max.max(e);
            }
        }
        for (sum, u) in self.sum_u2.iter_mut().zip(duty) {
            *sum += u * u;
        }
        if let Some(last) = self.last_duty {
            for ((sum, u), u_last) in self.sum_du2.iter_mut().zip(duty).zip(last) {
                *sum += (u - u_last) * (u - u_last);
            }
        }
        self.last_duty = Some(duty);
        self.recent_e_rad.push_back(abs_e);
        // The tenth window only grows, so a sample dropped now is never needed later.
        let keep = match self.window {
            Window::Samples(n) => n,
            Window::TenthOfRun => usize::try_from(self.samples.div_ceil(10)).unwrap_or(usize::MAX),
        };
        while self.recent_e_rad.len() > keep {
            self.recent_e_rad.pop_front();
        }
    }

    /// The indexes of the samples so far (all zero for an empty run). L2 values divide by the
    /// number of accepted samples N, L2[Δu] too (the paper's 1/N), although Δu has N − 1 terms.
    pub fn finish(&self) -> Indexes {
        let n = self.samples as f64;
        let rms = |sum: f64| {
            if self.samples == 0 {
                0.0
            } else {
                (sum / n).sqrt()
            }
        };
        let e_f_rad = self
            .recent_e_rad
            .iter()
            .fold([0.0_f64; 2], |m, e| [m[0].max(e[0]), m[1].max(e[1])]);
        let l2_u = self.sum_u2.map(rms);
        let l2_du = self.sum_du2.map(rms);
        Indexes {
            l2_e_deg: self.sum_e2_rad2.map(|s| rms(s).to_degrees()),
            e_m_deg: self.max_e_rad.map(f64::to_degrees),
            e_m_after_start_deg: self.max_e_after_start_rad.map(f64::to_degrees),
            e_f_deg: e_f_rad.map(f64::to_degrees),
            l2_u,
            l2_du,
            c_u: std::array::from_fn(|i| {
                if l2_u[i] > 0.0 {
                    l2_du[i] / l2_u[i]
                } else {
                    0.0
                }
            }),
            samples: self.samples,
            rejected: self.rejected,
        }
    }
}

/// A run's performance indexes, per axis (θx, θy) and per valve.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Indexes {
    /// L2[e] = RMS of the tracking error, degrees.
    pub l2_e_deg: [f64; 2],
    /// e_M = max |e| over the run, degrees.
    pub e_m_deg: [f64; 2],
    /// e_M after the trajectory's start from rest (the whole run's e_M when
    /// it has none), degrees.
    pub e_m_after_start_deg: [f64; 2],
    /// e_F = max |e| over the final period, degrees.
    pub e_f_deg: [f64; 2],
    /// L2[u] = RMS of the duty command u.
    pub l2_u: [f64; 3],
    /// L2[Δu] = the RMS of the duty command's change from sample to sample
    /// (over N, as the paper's 1/N).
    pub l2_du: [f64; 3],
    /// c_u = L2[Δu] / L2[u], the duty command's chattering (0 when L2[u] = 0).
    pub c_u: [f64; 3],
    /// Accepted samples N.
    pub samples: u64,
    /// Samples ignored because a value was not finite.
    pub rejected: u64,
}

impl Indexes {
    /// A small text table like the paper's Table I.
    pub fn table(&self) -> String {
        let row = |name: &str, v: &[f64]| {
            let cells: String = v.iter().map(|x| format!(" {x:>10.4}")).collect();
            format!("{name:<6}{cells}\n")
        };
        let mut s = format!("{:<6} {:>10} {:>10}\n", "", "θx (°)", "θy (°)");
        s += &row("L2[e]", &self.l2_e_deg);
        s += &row("e_M", &self.e_m_deg);
        if self.e_m_after_start_deg != self.e_m_deg {
            s += &row("  late", &self.e_m_after_start_deg);
        }
        s += &row("e_F", &self.e_f_deg);
        s += &format!(
            "{:<6} {:>10} {:>10} {:>10}\n",
            "", "valve 1", "valve 2", "valve 3"
        );
        s += &row("L2[u]", &self.l2_u);
        s += &row("L2[Δu]", &self.l2_du);
        s += &row("c_u", &self.c_u);
        s + &format!("{} samples, {} rejected\n", self.samples, self.rejected)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + b.abs())
    }

    #[test]
    fn sine_error_of_amplitude_a_gives_l2_a_over_root_2_and_e_m_a() {
        // 2° amplitude, 3 periods of 40 samples (the peaks fall on samples).
        let a_rad = 2f64.to_radians();
        let mut acc = IndexAccumulator::new(0.025, Some(1.0));
        for j in 0..120 {
            let e = a_rad * (std::f64::consts::TAU * f64::from(j) / 40.0).sin();
            acc.push([e, -0.5 * e], [0.0; 3]);
        }
        let ix = acc.finish();
        assert!(close(ix.l2_e_deg[0], 2f64.sqrt()), "{ix:?}");
        assert!(close(ix.l2_e_deg[1], 0.5 * 2f64.sqrt()), "{ix:?}");
        assert!(
            close(ix.e_m_deg[0], 2.0) && close(ix.e_m_deg[1], 1.0),
            "{ix:?}"
        );
        assert!(close(ix.e_f_deg[0], 2.0), "{ix:?}");
        assert_eq!(ix.samples, 120);
    }

    #[test]
    fn errors_are_reported_in_degrees() {
        let mut acc = IndexAccumulator::new(0.01, None);
        for _ in 0..10 {
            acc.push([0.01, -std::f64::consts::PI / 180.0], [0.5; 3]);
        }
        let ix = acc.finish();
        // 0.01 rad = 0.572 957 795 130 823 2°.
        for v in [ix.l2_e_deg[0], ix.e_m_deg[0], ix.e_f_deg[0]] {
            assert!(close(v, 0.572_957_795_130_823_2), "{v}");
        }
        for v in [ix.l2_e_deg[1], ix.e_m_deg[1], ix.e_f_deg[1]] {
            assert!(close(v, 1.0), "{v}");
        }
    }

    #[test]
    fn e_f_sees_only_the_last_final_period() {
        // 1 s at 10 ms = the last 100 samples; sample 399, just before them, is still large.
        let mut acc = IndexAccumulator::new(0.01, Some(1.0));
        for j in 0..500 {
            let e = match j {
                10 => 0.5,
                0..400 => 0.1,
                _ => 0.01,
            };
            acc.push([e, -e], [0.0; 3]);
        }
        let ix = acc.finish();
        assert_eq!(ix.e_f_deg, [0.01f64.to_degrees(); 2]);
        assert_eq!(ix.e_m_deg, [0.5f64.to_degrees(); 2]);
    }

    #[test]
    fn without_a_period_e_f_sees_the_last_tenth_of_the_run() {
        let mut acc = IndexAccumulator::new(0.01, None);
        for j in 0..1000 {
            acc.push([if j < 900 { 0.2 } else { 0.02 }, 0.0], [0.0; 3]);
            if j == 899 {
                // Mid-run the tenth is still the large errors.
                assert_eq!(acc.finish().e_f_deg[0], 0.2f64.to_degrees());
            }
        }
        assert_eq!(acc.finish().e_f_deg[0], 0.02f64.to_degrees());
    }

    #[test]
    fn a_run_shorter_than_the_final_period_has_e_f_equal_to_e_m() {
        let mut acc = IndexAccumulator::new(0.01, Some(15.0));
        for e in [0.3, 0.1, 0.05] {
            acc.push([e, e], [0.0; 3]);
        }
        let ix = acc.finish();
        assert_eq!(ix.e_f_deg, ix.e_m_deg);
    }

    #[test]
    fn constant_duty_has_no_chattering() {
        let mut acc = IndexAccumulator::new(0.01, None);
        for _ in 0..50 {
            acc.push([0.0; 2], [0.3, 0.7, 0.0]);
        }
        let ix = acc.finish();
        assert!(close(ix.l2_u[0], 0.3) && close(ix.l2_u[1], 0.7), "{ix:?}");
        assert_eq!(ix.c_u, [0.0; 3]);
        assert_eq!(ix.l2_u[2], 0.0);
    }

    #[test]
    fn alternating_duty_has_l2_d_and_c_u_near_2_with_the_papers_one_over_n() {
        let mut acc = IndexAccumulator::new(0.01, None);
        for j in 0..100 {
            let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
            acc.push([0.0; 2], [0.4 * sign, 0.1 * sign, 0.0]);
        }
        let ix = acc.finish();
        assert!(close(ix.l2_u[0], 0.4) && close(ix.l2_u[1], 0.1), "{ix:?}");
        // 99 jumps of 2d over N = 100: c_u = 2 √(99/100) = 1.989 974 874 213 …
        for c in &ix.c_u[..2] {
            assert!(close(*c, 1.989_974_874_213_239_8), "{c}");
        }
        assert_eq!(ix.c_u[2], 0.0, "L2[u] = 0 gives c_u = 0, not NaN");
    }

    #[test]
    fn non_finite_samples_are_rejected_and_leave_the_indexes_unchanged() {
        let (mut clean, mut dirty) = (
            IndexAccumulator::new(0.01, None),
            IndexAccumulator::new(0.01, None),
        );
        for j in 0..20 {
            let (e, u) = (0.001 * f64::from(j), [0.1 * f64::from(j % 3), 0.5, 0.2]);
            clean.push([e, e], u);
            dirty.push([e, e], u);
            if j == 7 {
                dirty.push([f64::NAN, 0.0], u);
                dirty.push([0.0, 0.0], [0.0, f64::INFINITY, 0.0]);
            }
        }
        let (c, d) = (clean.finish(), dirty.finish());
        assert_eq!(d.rejected, 2);
        assert_eq!(Indexes { rejected: 0, ..d }, c);
    }

    #[test]
    fn the_start_window_leaves_its_samples_out_of_the_late_e_m_only() {
        // 0.1 s at 0.01 s: the first 10 samples are the start.
        let mut acc = IndexAccumulator::new(0.01, None).with_start_window(0.1);
        let mut whole = IndexAccumulator::new(0.01, None);
        for j in 0..40 {
            let e = if j < 10 {
                0.02
            } else {
                0.005 * f64::from(j % 2)
            };
            acc.push([e, -e], [0.1, 0.2, 0.3]);
            whole.push([e, -e], [0.1, 0.2, 0.3]);
        }
        let (ix, w) = (acc.finish(), whole.finish());
        assert!(close(ix.e_m_deg[0], 0.02f64.to_degrees()), "{ix:?}");
        assert!(
            close(ix.e_m_after_start_deg[1], 0.005f64.to_degrees()),
            "{ix:?}"
        );
        assert_eq!(ix.l2_e_deg, w.l2_e_deg);
        assert_eq!(w.e_m_after_start_deg, w.e_m_deg, "no window: the whole run");
    }

    #[test]
    fn l2_du_over_l2_u_is_c_u() {
        let mut acc = IndexAccumulator::new(0.01, None);
        for j in 0..4 {
            acc.push([0.0; 2], [0.5 + 0.1 * f64::from(j % 2), 0.5, -0.5]);
        }
        let ix = acc.finish();
        // Three changes of 0.1 over N = 4.
        assert!(close(ix.l2_du[0], (3.0 * 0.01f64 / 4.0).sqrt()), "{ix:?}");
        assert_eq!(ix.l2_du[1], 0.0);
        assert!(close(ix.c_u[0], ix.l2_du[0] / ix.l2_u[0]));
    }

    #[test]
    fn an_empty_run_gives_zeros_not_nan() {
        let ix = IndexAccumulator::new(0.0, Some(f64::NAN)).finish();
        let zeros = Indexes {
            l2_e_deg: [0.0; 2],
            e_m_deg: [0.0; 2],
            e_m_after_start_deg: [0.0; 2],
            e_f_deg: [0.0; 2],
            l2_u: [0.0; 3],
            l2_du: [0.0; 3],
            c_u: [0.0; 3],
            samples: 0,
            rejected: 0,
        };
        assert_eq!(ix, zeros);
    }

    #[test]
    fn table_has_the_five_rows_with_their_values() {
        let mut acc = IndexAccumulator::new(0.01, None);
        acc.push([0.01, 0.0], [0.25, 0.5, 0.75]);
        let table = acc.finish().table();
        for row in [
            "L2[e]      0.5730     0.0000",
            "e_M",
            "e_F",
            "L2[u]      0.2500     0.5000     0.7500",
            "c_u",
        ] {
            assert!(
                table.lines().any(|l| l.starts_with(row)),
                "{row} missing in\n{table}"
            );
        }
        assert!(table.contains("1 samples, 0 rejected"));
    }
}
