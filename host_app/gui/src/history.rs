//! The GUI's rolling history of rows (ten minutes at 500 Hz), and min/max decimation for drawing.
//!
//! Every value of every row is kept, one column per quantity. A plot a
//! thousand pixels wide needs at most two points per pixel column (the
//! smallest and the largest value that fall in it), so every line costs
//! about the same to draw whatever the window. Scanning ten minutes of
//! rows for each line of each frame would cost more than the frame has,
//! so the history also keeps, for blocks of 16, 64, 256 and 1024
//! consecutive rows, which row holds each quantity's least and greatest
//! finite value. Decimation reads the coarsest blocks that still put
//! several into each pixel column, and the rows themselves at the ragged
//! ends: the points drawn are rows of the history, the extremes of each
//! column among them, whatever the level read.

use std::collections::VecDeque;

use pamrig_experiment::live::Row;

/// How much history is kept, s.
pub const HISTORY_S: f64 = 600.0;

/// Rows kept: [`HISTORY_S`] at 500 Hz.
pub const HISTORY_ROWS: usize = 300_000;

/// The quantities of a [`Row`] besides its time, one column each.
pub const CHANNELS: usize = 31;

/// Where each quantity of a row lives among the [`CHANNELS`]: the first of
/// its coordinates (θx at [`ch::THETA`], θy at `ch::THETA + 1`, …).
pub mod ch {
    /// θ, 2 coordinates.
    pub const THETA: usize = 0;
    /// θ_d, 2.
    pub const THETA_D: usize = 2;
    /// z1, 2.
    pub const ERROR: usize = 4;
    /// d̂c1, 2.
    pub const DC1: usize = 6;
    /// d̂c2, 3.
    pub const DC2: usize = 8;
    /// β̂_t, 8.
    pub const BETA: usize = 11;
    /// p, 3.
    pub const P: usize = 19;
    /// p_d, 3.
    pub const P_D: usize = 22;
    /// Duty, 3.
    pub const DUTY: usize = 25;
    /// Contraction, 3.
    pub const CONTRACTION: usize = 28;
}

fn to_channels(r: &Row) -> [f64; CHANNELS] {
    let mut v = [0.0; CHANNELS];
    let parts: [&[f64]; 10] = [
        &r.theta_rad,
        &r.theta_d_rad,
        &r.error_rad,
        &r.dc1_n_m,
        &r.dc2_pa_s,
        &r.beta,
        &r.p_pa,
        &r.p_d_pa,
        &r.duty,
        &r.contraction_m,
    ];
    let mut k = 0;
    for part in parts {
        for x in part {
            v[k] = *x;
            k += 1;
        }
    }
    v
}

fn from_channels(t_s: f64, v: &[f64; CHANNELS]) -> Row {
    let take = |at: usize, out: &mut [f64]| out.copy_from_slice(&v[at..at + out.len()]);
    let mut r = Row {
        t_s,
        theta_rad: [0.0; 2],
        theta_d_rad: [0.0; 2],
        error_rad: [0.0; 2],
        dc1_n_m: [0.0; 2],
        dc2_pa_s: [0.0; 3],
        beta: [0.0; 8],
        p_pa: [0.0; 3],
        p_d_pa: [0.0; 3],
        duty: [0.0; 3],
        contraction_m: [0.0; 3],
    };
    take(ch::THETA, &mut r.theta_rad);
    take(ch::THETA_D, &mut r.theta_d_rad);
    take(ch::ERROR, &mut r.error_rad);
    take(ch::DC1, &mut r.dc1_n_m);
    take(ch::DC2, &mut r.dc2_pa_s);
    take(ch::BETA, &mut r.beta);
    take(ch::P, &mut r.p_pa);
    take(ch::P_D, &mut r.p_d_pa);
    take(ch::DUTY, &mut r.duty);
    take(ch::CONTRACTION, &mut r.contraction_m);
    r
}

/// Block sizes of the summary levels, rows, finest first.
const LEVELS: [u64; 4] = [16, 64, 256, 1024];

/// One quantity's extremes over one block: the least and greatest finite
/// value and the rows (global indexes) that hold them; `None` when the
/// block has no finite value.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Extremes {
    lo: f64,
    lo_at: u64,
    hi: f64,
    hi_at: u64,
}

impl Extremes {
    fn add(this: &mut Option<Self>, v: f64, at: u64) {
        if !v.is_finite() {
            return;
        }
        match this {
            None => {
                *this = Some(Self {
                    lo: v,
                    lo_at: at,
                    hi: v,
                    hi_at: at,
                })
            }
            Some(e) => {
                if v < e.lo {
                    e.lo = v;
                    e.lo_at = at;
                }
                if v > e.hi {
                    e.hi = v;
                    e.hi_at = at;
                }
            }
        }
    }

    fn merge(this: &mut Option<Self>, other: &Self) {
        match this {
            None => *this = Some(*other),
            Some(e) => {
                if other.lo < e.lo {
                    e.lo = other.lo;
                    e.lo_at = other.lo_at;
                }
                if other.hi > e.hi {
                    e.hi = other.hi;
                    e.hi_at = other.hi_at;
                }
            }
        }
    }
}

/// The blocks of one size: block `first_block + k` covers the global rows
/// `[(first_block + k)·size, (first_block + k + 1)·size)`; the newest may
/// still be filling.
#[derive(Debug)]
struct Level {
    size: u64,
    first_block: u64,
    blocks: [VecDeque<Option<Extremes>>; CHANNELS],
}

impl Level {
    fn new(size: u64) -> Self {
        Self {
            size,
            first_block: 0,
            blocks: std::array::from_fn(|_| VecDeque::new()),
        }
    }

    fn clear(&mut self, first_row: u64) {
        self.first_block = first_row / self.size;
        self.blocks.iter_mut().for_each(VecDeque::clear);
    }

    fn push(&mut self, at: u64, values: &[f64; CHANNELS]) {
        let block = at / self.size;
        let open = self.first_block + self.blocks[0].len() as u64;
        for (c, q) in self.blocks.iter_mut().enumerate() {
            if block >= open {
                q.push_back(None);
            }
            if let Some(last) = q.back_mut() {
                Extremes::add(last, values[c], at);
            }
        }
    }

    /// Forgets the blocks that end at or before the global row `first_row`.
    fn forget_before(&mut self, first_row: u64) {
        while self.first_block < first_row / self.size && !self.blocks[0].is_empty() {
            self.blocks.iter_mut().for_each(|q| {
                q.pop_front();
            });
            self.first_block += 1;
        }
    }

    fn get(&self, channel: usize, block: u64) -> Option<&Extremes> {
        let k = block.checked_sub(self.first_block)?;
        self.blocks[channel].get(k as usize)?.as_ref()
    }
}

/// The last [`HISTORY_ROWS`] rows, oldest first.
#[derive(Debug)]
pub struct History {
    /// Global index of the oldest row kept (rows since the last restart).
    first: u64,
    t_s: VecDeque<f64>,
    columns: [VecDeque<f64>; CHANNELS],
    last: Option<Row>,
    levels: [Level; LEVELS.len()],
    capacity: usize,
}

impl Default for History {
    fn default() -> Self {
        Self::new()
    }
}

impl History {
    /// An empty history of [`HISTORY_ROWS`].
    pub fn new() -> Self {
        Self::with_capacity(HISTORY_ROWS)
    }

    /// An empty history that keeps the last `rows` rows (at least one).
    pub fn with_capacity(rows: usize) -> Self {
        let capacity = rows.max(1);
        Self {
            first: 0,
            t_s: VecDeque::with_capacity(capacity),
            columns: std::array::from_fn(|_| VecDeque::with_capacity(capacity)),
            last: None,
            levels: LEVELS.map(Level::new),
            capacity,
        }
    }

    /// Appends rows, forgetting the oldest beyond the capacity. A row
    /// older than the newest (a new session's clock) starts afresh.
    pub fn extend(&mut self, rows: impl IntoIterator<Item = Row>) {
        for row in rows {
            self.push(row);
        }
    }

    fn push(&mut self, row: Row) {
        if self.last.is_some_and(|last| row.t_s < last.t_s) {
            self.clear();
        }
        if self.t_s.len() == self.capacity {
            self.t_s.pop_front();
            self.columns.iter_mut().for_each(|c| {
                c.pop_front();
            });
            self.first += 1;
            let first = self.first;
            self.levels.iter_mut().for_each(|l| l.forget_before(first));
        }
        let at = self.first + self.t_s.len() as u64;
        let values = to_channels(&row);
        self.t_s.push_back(row.t_s);
        for (c, v) in self.columns.iter_mut().zip(values) {
            c.push_back(v);
        }
        self.levels.iter_mut().for_each(|l| l.push(at, &values));
        self.last = Some(row);
    }

    /// Rows kept.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether no row is kept.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// The time of the oldest row kept, s.
    pub fn first_t_s(&self) -> Option<f64> {
        self.t_s.front().copied()
    }

    /// The rows at or after `t_min_s`, oldest first, every `step`-th (1: all).
    pub fn rows_since(&self, t_min_s: f64, step: usize) -> impl Iterator<Item = Row> + '_ {
        let start = self.t_s.partition_point(|t| *t < t_min_s);
        (start..self.t_s.len())
            .step_by(step.max(1))
            .map(move |i| self.row(i))
    }

    /// The row at `i` (0: the oldest kept).
    fn row(&self, i: usize) -> Row {
        let values = std::array::from_fn(|c| self.columns[c][i]);
        from_channels(self.t_s[i], &values)
    }

    /// The newest row.
    pub fn last(&self) -> Option<&Row> {
        self.last.as_ref()
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        let next = self.first + self.t_s.len() as u64;
        self.first = next;
        self.t_s.clear();
        self.columns.iter_mut().for_each(VecDeque::clear);
        self.levels.iter_mut().for_each(|l| l.clear(next));
        self.last = None;
    }

    /// Points `[t, scale·value]` of quantity `channel` (see [`ch`]) over the
    /// rows in `[t_min_s, t_max_s]`, for a line `columns` pixels wide: all
    /// of them when they are few, else the rows with the smallest and the
    /// largest finite value of each column, in time order. One row either
    /// side of the range is added so the line reaches the edges.
    /// Non-finite values are left out; a channel out of range draws nothing.
    pub fn decimate(
        &self,
        t_min_s: f64,
        t_max_s: f64,
        columns: usize,
        channel: usize,
        scale: f64,
        out: &mut Vec<[f64; 2]>,
    ) {
        out.clear();
        let (t, Some(values)) = (&self.t_s, self.columns.get(channel)) else {
            return;
        };
        if t.is_empty() || t_max_s.partial_cmp(&t_min_s) != Some(std::cmp::Ordering::Greater) {
            return;
        }
        let start = t.partition_point(|x| *x < t_min_s).saturating_sub(1);
        let end = (t.partition_point(|x| *x <= t_max_s) + 1).min(t.len());
        let columns = columns.max(1);
        let mut emit = |i: usize| {
            let v = values[i];
            if v.is_finite() {
                out.push([t[i], v * scale]);
            }
        };
        let n = end.saturating_sub(start);
        if n <= 2 * columns {
            (start..end).for_each(&mut emit);
            return;
        }
        // The coarsest level that still puts two blocks or more in a column.
        let rows_per_column = n as u64 / columns as u64;
        let top = LEVELS.iter().rposition(|size| 2 * size <= rows_per_column);
        let mut d = Decimator {
            t,
            values,
            levels: &self.levels,
            channel,
            first: self.first,
            t_min_s,
            width_s: (t_max_s - t_min_s) / columns as f64,
            column: f64::NAN,
            acc: None,
            scale,
            out,
        };
        d.visit(self.first + start as u64, self.first + end as u64, top);
        d.flush();
    }
}

/// One decimation's walk over the rows and blocks of a range, in time
/// order, collecting each pixel column's extremes.
struct Decimator<'a> {
    t: &'a VecDeque<f64>,
    values: &'a VecDeque<f64>,
    levels: &'a [Level; LEVELS.len()],
    channel: usize,
    /// Global index of `t[0]`.
    first: u64,
    t_min_s: f64,
    width_s: f64,
    /// The column being collected, and its extremes so far.
    column: f64,
    acc: Option<Extremes>,
    scale: f64,
    out: &'a mut Vec<[f64; 2]>,
}

impl Decimator<'_> {
    fn column_of(&self, g: u64) -> f64 {
        ((self.t[(g - self.first) as usize] - self.t_min_s) / self.width_s).floor()
    }

    fn emit(&mut self, g: u64) {
        let i = (g - self.first) as usize;
        self.out.push([self.t[i], self.values[i] * self.scale]);
    }

    fn flush(&mut self) {
        if let Some(e) = self.acc.take() {
            let (a, b) = (e.lo_at.min(e.hi_at), e.lo_at.max(e.hi_at));
            self.emit(a);
            if a != b {
                self.emit(b);
            }
        }
    }

    /// Adds the extremes of rows starting at global row `g`, all in one column.
    fn unit(&mut self, g: u64, e: Option<&Extremes>) {
        let c = self.column_of(g);
        if c != self.column {
            self.flush();
            self.column = c;
        }
        if let Some(e) = e {
            Extremes::merge(&mut self.acc, e);
        }
    }

    /// Rows `[g0, g1)` through the blocks of `level` (`None`: row by row):
    /// a block all in one column is read whole, one that spans two is
    /// read through the finer level, as are the rows before the first
    /// whole block and after the last.
    fn visit(&mut self, g0: u64, g1: u64, level: Option<usize>) {
        let Some(l) = level else {
            for g in g0..g1 {
                let mut e = None;
                Extremes::add(&mut e, self.values[(g - self.first) as usize], g);
                self.unit(g, e.as_ref());
            }
            return;
        };
        let finer = l.checked_sub(1);
        let size = LEVELS[l];
        let b_first = g0.div_ceil(size);
        let b_end = (g1 / size).max(b_first);
        if b_first >= b_end {
            self.visit(g0, g1, finer);
            return;
        }
        self.visit(g0, b_first * size, finer);
        for b in b_first..b_end {
            let (r0, r1) = (b * size, (b + 1) * size);
            if self.column_of(r0) == self.column_of(r1 - 1) {
                let e = self.levels[l].get(self.channel, b).copied();
                self.unit(r0, e.as_ref());
            } else {
                self.visit(r0, r1, finer);
            }
        }
        self.visit(b_end * size, g1, finer);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t_s: f64, v: f64) -> Row {
        Row {
            t_s,
            theta_rad: [v, f64::NAN],
            theta_d_rad: [0.0; 2],
            error_rad: [0.0; 2],
            dc1_n_m: [0.0; 2],
            dc2_pa_s: [0.0; 3],
            beta: [0.0; 8],
            p_pa: [0.0; 3],
            p_d_pa: [0.0; 3],
            duty: [0.0; 3],
            contraction_m: [0.0; 3],
        }
    }

    /// Every column's extremes straight from the rows, for comparison.
    fn extremes_by_scan(h: &History, t0: f64, t1: f64, columns: usize) -> Vec<(f64, f64)> {
        let width = (t1 - t0) / columns as f64;
        let mut by_column: std::collections::BTreeMap<i64, (f64, f64)> = Default::default();
        for r in h.rows_since(t0, 1).filter(|r| r.t_s <= t1) {
            let v = r.theta_rad[0];
            if !v.is_finite() {
                continue;
            }
            let c = ((r.t_s - t0) / width).floor() as i64;
            let e = by_column.entry(c).or_insert((v, v));
            e.0 = e.0.min(v);
            e.1 = e.1.max(v);
        }
        by_column.into_values().collect()
    }

    #[test]
    fn history_keeps_ten_minutes_and_restarts_on_an_older_clock() {
        assert_eq!(HISTORY_ROWS as f64, HISTORY_S * 500.0);
        let mut h = History::with_capacity(1000);
        h.extend((0..1010).map(|k| row(k as f64 * 0.002, k as f64)));
        assert_eq!(h.len(), 1000);
        assert_eq!(h.first_t_s(), Some(10.0 * 0.002));
        let oldest = h.rows_since(f64::NEG_INFINITY, 1).next().unwrap();
        assert_eq!(oldest.theta_rad[0], 10.0);
        assert_eq!(h.last().unwrap().theta_rad[0], 1009.0);
        h.extend([row(0.0, 1.0)]);
        assert_eq!(h.len(), 1);
    }

    #[test]
    fn a_row_comes_back_as_it_went_in() {
        let mut r = row(1.5, 0.25);
        for (k, x) in r.beta.iter_mut().enumerate() {
            *x = k as f64 * 0.1;
        }
        r.p_d_pa = [1.0, 2.0, 3.0];
        r.contraction_m = [4.0, 5.0, 6.0];
        let mut h = History::new();
        h.extend([r]);
        let back = h.rows_since(0.0, 1).next().unwrap();
        assert_eq!(format!("{back:?}"), format!("{r:?}"));
    }

    #[test]
    fn decimation_keeps_every_column_extreme_in_time_order() {
        let mut h = History::new();
        // 10 s at 500 Hz of a sine with one spike.
        h.extend((0..5000).map(|k| {
            let t = k as f64 * 0.002;
            let v = if k == 2500 { 10.0 } else { (t * 3.0).sin() };
            row(t, v)
        }));
        let mut out = Vec::new();
        h.decimate(0.0, 10.0, 100, ch::THETA, 1.0, &mut out);
        assert!(out.len() <= 2 * 100 + 4, "{} points", out.len());
        assert!(out.iter().any(|p| p[1] == 10.0), "the spike survives");
        assert!(out.windows(2).all(|w| w[0][0] <= w[1][0]), "time order");
        let min = out.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
        assert!(min < -0.999);
        // Scaled as asked.
        h.decimate(0.0, 10.0, 100, ch::THETA, 2.0, &mut out);
        assert!(out.iter().any(|p| p[1] == 20.0));
    }

    #[test]
    fn the_block_levels_draw_the_extremes_a_scan_of_every_row_finds() {
        // Ten minutes of noise (a seeded xorshift) with spikes and gaps,
        // the oldest rows already forgotten so the first block is partial.
        let mut h = History::new();
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let n = HISTORY_ROWS + 12_345;
        h.extend((0..n).map(|k| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let noise = (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            let v = match k % 7919 {
                0 => 50.0,
                1 => -50.0,
                2 => f64::NAN,
                _ => (k as f64 * 1e-4).sin() + noise,
            };
            row(k as f64 * 0.002, v)
        }));
        let t_last = h.last().unwrap().t_s;
        let mut out = Vec::new();
        for (window_s, columns) in [(600.0, 1300), (300.0, 977), (60.0, 500), (20.0, 1300)] {
            let (t0, t1) = (t_last - window_s, t_last);
            h.decimate(t0, t1, columns, ch::THETA, 1.0, &mut out);
            assert!(
                out.len() <= 2 * columns + 4,
                "{window_s} s: {} points",
                out.len()
            );
            assert!(
                out.windows(2).all(|w| w[0][0] <= w[1][0]),
                "{window_s} s: time order"
            );
            // Each column's extremes, by scanning: all among the points drawn.
            let drawn: std::collections::HashSet<u64> =
                out.iter().map(|p| p[1].to_bits()).collect();
            let scanned = extremes_by_scan(&h, t0, t1, columns);
            let missing = scanned
                .iter()
                .flat_map(|(lo, hi)| [lo, hi])
                .filter(|v| !drawn.contains(&v.to_bits()))
                .count();
            assert_eq!(
                missing,
                0,
                "{window_s} s: of {} extremes",
                scanned.len() * 2
            );
            let all_lo = scanned.iter().map(|e| e.0).fold(f64::INFINITY, f64::min);
            let all_hi = scanned
                .iter()
                .map(|e| e.1)
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(drawn.contains(&all_lo.to_bits()) && drawn.contains(&all_hi.to_bits()));
        }
    }

    #[test]
    fn few_rows_are_drawn_as_they_are_and_non_finite_values_are_left_out() {
        let mut h = History::new();
        h.extend((0..10).map(|k| row(k as f64, k as f64)));
        let mut out = Vec::new();
        h.decimate(2.0, 5.0, 100, ch::THETA, 1.0, &mut out);
        // One row either side of the range.
        assert_eq!(out.first(), Some(&[1.0, 1.0]));
        assert_eq!(out.last(), Some(&[6.0, 6.0]));
        h.decimate(0.0, 9.0, 100, ch::THETA + 1, 1.0, &mut out);
        assert!(out.is_empty());
        h.decimate(0.0, 9.0, 100, CHANNELS, 1.0, &mut out);
        assert!(out.is_empty());
    }
}
