//! The node replay's event streams from two builds, compared event by event.
//!
//! Both builds run `pamrig_node_fw::replay` on the same recording and write
//! the same lines: `V` (valve commands changed), `F` (a frame sent), `D`
//! (the pressure loop's `f32` results after a tick, as bits) and `E` (the
//! end, with the number of passes). The MCU build adds `C` (its
//! calibration) and `I` (its SysTick counts per tick), which are measures,
//! not behaviour, and are set aside here.
//!
//! # Why the bound is zero
//!
//! The two builds are held to the same bits, not to a tolerance. The node
//! logic's arithmetic is `f32` +, −, ×, ÷, comparisons, conversions to and
//! from integers, and `libm`'s `sqrtf`, `fabsf`, `roundf` and `tanhf`; no
//! `f64`, no `mul_add`. IEEE 754 rounds +, −, ×, ÷ and √ correctly in
//! round-to-nearest on both x86-64 (SSE) and the Cortex-M4's FPv4-SP (its
//! reset state: round to nearest, subnormals kept, default NaN off; QEMU
//! emulates it with softfloat, bit-exact to the architecture). Rust never
//! contracts `a * b + c` into a fused multiply-add, which the two FPUs would
//! round differently: it emits one only for an explicit `mul_add`. `fabsf`
//! and `roundf` are exact; `tanhf` is `libm`'s software routine, the same
//! source on both builds, built from those correctly rounded operations,
//! so it returns the same bits. Float-to-integer `as` casts saturate by
//! the language's definition on every target. So any difference means the
//! builds do not run the same logic (a miscompilation, a target-specific
//! code path, an uninitialised FPU, an emulator bug), and it fails.
//!
//! A difference is reported at the first event that differs, with what
//! differs (kind, time, identifier, payload, or which loop values and by
//! how many units in the last place).

use std::fmt;

use pamrig_node_fw::replay::{Recording, Replay, ReplayError};

/// The lines both builds write, from the host build of the replay.
pub fn host_lines(recording: &[u8]) -> Result<Vec<String>, ReplayError> {
    let recording = Recording::parse(recording)?;
    let mut replay = Replay::new(&recording);
    let mut lines = Vec::new();
    let mut passes = 0u32;
    while let Some(pass) = replay.step(&mut |_| {}) {
        let pass = pass?;
        passes += 1;
        lines.extend(pass.events.iter().map(ToString::to_string));
        lines.extend(pass.loop_state.map(|s| s.to_string()));
    }
    lines.push(format!("E {passes}"));
    Ok(lines)
}

/// What the MCU build printed, sorted out.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TargetRun {
    /// The behaviour lines (`V`, `F`, `D`, `E`), in order.
    pub lines: Vec<String>,
    /// The calibration: instructions of the delay loop, SysTick counts it took.
    pub calibration: Option<(u64, u64)>,
    /// SysTick counts of each pass that ticked, with its time (µs).
    pub tick_counts: Vec<(u64, u64)>,
    /// `X` lines: the build could not replay.
    pub errors: Vec<String>,
    /// The `U` line: image bytes, SysTick counts of the download and of
    /// the signature check.
    pub update: Option<(u64, u64, u64)>,
}

fn two_numbers(rest: &str) -> Option<(u64, u64)> {
    let mut it = rest.split_whitespace().map(str::parse::<u64>);
    match (it.next(), it.next(), it.next()) {
        (Some(Ok(a)), Some(Ok(b)), None) => Some((a, b)),
        _ => None,
    }
}

impl TargetRun {
    /// Sorts the MCU build's standard output; an unknown line is an error.
    pub fn parse(output: &str) -> Self {
        let mut run = Self::default();
        for line in output.lines() {
            match line.split_once(' ') {
                Some(("V" | "F" | "D" | "E", _)) => run.lines.push(line.to_owned()),
                Some(("C", rest)) => run.calibration = two_numbers(rest),
                Some(("I", rest)) => match two_numbers(rest) {
                    Some(c) => run.tick_counts.push(c),
                    None => run.errors.push(format!("bad line: {line}")),
                },
                Some(("U", rest)) => {
                    let v: Vec<u64> = rest
                        .split_whitespace()
                        .filter_map(|w| w.parse().ok())
                        .collect();
                    match v[..] {
                        [bytes, write, verify] => run.update = Some((bytes, write, verify)),
                        _ => run.errors.push(format!("bad line: {line}")),
                    }
                }
                Some(("X", rest)) => run.errors.push(rest.to_owned()),
                _ => run.errors.push(format!("unknown line: {line}")),
            }
        }
        run
    }

    /// Instructions per control tick (`hal::service` of a pass that
    /// ticked): median and maximum, from the SysTick counts and the
    /// calibration. `None` without a calibration or ticks.
    pub fn instructions_per_tick(&self) -> Option<TickBudget> {
        let (instructions, counts) = self.calibration?;
        if counts == 0 || self.tick_counts.is_empty() {
            return None;
        }
        let per_count = instructions as f64 / counts as f64;
        let mut v: Vec<f64> = self
            .tick_counts
            .iter()
            .map(|(_, c)| *c as f64 * per_count)
            .collect();
        v.sort_by(f64::total_cmp);
        let max = v.last().copied().unwrap_or(0.0);
        let (max_at_us, _) = self
            .tick_counts
            .iter()
            .max_by_key(|(_, c)| *c)
            .copied()
            .unwrap_or_default();
        Some(TickBudget {
            ticks: v.len(),
            median: v[v.len() / 2],
            max,
            max_at_us,
            resolution: per_count,
        })
    }
}

impl TargetRun {
    /// What the signed update cost in instructions, from the `U` line and
    /// the calibration.
    pub fn update_cost(&self) -> Option<UpdateCost> {
        let (instructions, counts) = self.calibration?;
        let (bytes, write, verify) = self.update?;
        if counts == 0 {
            return None;
        }
        let per_count = instructions as f64 / counts as f64;
        Some(UpdateCost {
            bytes,
            write: write as f64 * per_count,
            verify: verify as f64 * per_count,
        })
    }
}

/// A signed image's download and check on the emulated M4, in
/// instructions (the flash is RAM there: no erase or programming time).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpdateCost {
    /// Image bytes.
    pub bytes: u64,
    /// Instructions to take the download's bytes (header checks, pages).
    pub write: f64,
    /// Instructions of the end: SHA-512 over the slot, the ed25519 check.
    pub verify: f64,
}

impl fmt::Display for UpdateCost {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ms = |i: f64| i / 170_000.0;
        write!(
            f,
            "a signed {} KiB update: {:.2} M instructions to take the download ({:.1} per byte), \
             {:.2} M to check the signature ({:.1} ms at one instruction per cycle at 170 MHz; \
             flash reads, erases and programming not included)",
            self.bytes / 1024,
            self.write / 1e6,
            self.write / self.bytes as f64,
            self.verify / 1e6,
            ms(self.verify),
        )
    }
}

/// Instructions per control tick on the emulated M4.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickBudget {
    /// Ticks measured.
    pub ticks: usize,
    /// Median instructions per tick.
    pub median: f64,
    /// Most instructions in one tick.
    pub max: f64,
    /// When that tick ran, µs.
    pub max_at_us: u64,
    /// Instructions per SysTick count: the measure's resolution.
    pub resolution: f64,
}

/// Cycles of a 170 MHz core in one 1 ms control tick.
pub const CYCLES_PER_TICK_170_MHZ: f64 = 170_000.0;

impl fmt::Display for TickBudget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "instructions per control tick over {} ticks: median {:.0}, max {:.0} (at {} µs), \
             resolution {:.0}; that is {:.1} % and {:.1} % of the {:.0} cycles of a 1 ms tick at 170 MHz \
             (instructions, not cycles: the M4 takes one or more cycles per instruction)",
            self.ticks,
            self.median,
            self.max,
            self.max_at_us,
            self.resolution,
            100.0 * self.median / CYCLES_PER_TICK_170_MHZ,
            100.0 * self.max / CYCLES_PER_TICK_170_MHZ,
            CYCLES_PER_TICK_170_MHZ,
        )
    }
}

/// The first event where two streams differ.
#[derive(Clone, Debug, PartialEq)]
pub struct Mismatch {
    /// Index of the event (0-based).
    pub index: usize,
    /// The host build's line there, if any.
    pub host: Option<String>,
    /// The MCU build's line there, if any.
    pub target: Option<String>,
    /// What differs.
    pub what: String,
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let none = "(none)".to_owned();
        write!(
            f,
            "event {}: {}\n  host:   {}\n  target: {}",
            self.index,
            self.what,
            self.host.as_ref().unwrap_or(&none),
            self.target.as_ref().unwrap_or(&none)
        )
    }
}

/// Names of the `D` line's values, in order.
const LOOP_VALUES: [&str; 7] = [
    "duty_cmd", "p_d", "dc2", "beta0", "beta1", "beta2", "pred_err",
];

/// Units in the last place between two `f32` given by their bits (same sign).
fn ulps(a: u32, b: u32) -> Option<u32> {
    ((a ^ b) >> 31 == 0).then(|| a.abs_diff(b))
}

/// What differs between two lines.
fn difference(host: &str, target: &str) -> String {
    let h: Vec<&str> = host.split_whitespace().collect();
    let t: Vec<&str> = target.split_whitespace().collect();
    if h.first() != t.first() {
        return "different kinds of event".to_owned();
    }
    if h.get(1) != t.get(1) {
        return "same kind, different time".to_owned();
    }
    match h.first().copied() {
        Some("F") if h.get(2) != t.get(2) => "a frame with a different identifier".to_owned(),
        Some("F") => "a frame with a different payload".to_owned(),
        Some("V") => "different valve commands".to_owned(),
        Some("D") => {
            let parts: Vec<String> = LOOP_VALUES
                .iter()
                .zip(h.iter().skip(2).zip(t.iter().skip(2)))
                .filter(|(_, (a, b))| a != b)
                .map(|(name, (a, b))| {
                    let a = u32::from_str_radix(a, 16).ok();
                    let b = u32::from_str_radix(b, 16).ok();
                    match a.zip(b).and_then(|(a, b)| ulps(a, b)) {
                        Some(n) => format!("{name} by {n} ulp"),
                        None => format!("{name} (sign or format)"),
                    }
                })
                .collect();
            format!(
                "the loop's f32 results differ: {} (the bound is 0 ulp)",
                parts.join(", ")
            )
        }
        _ => "different lines".to_owned(),
    }
}

/// Compares the two builds' behaviour lines one by one; returns how many
/// matched, or the first mismatch.
pub fn compare(host: &[String], target: &[String]) -> Result<usize, Mismatch> {
    for index in 0..host.len().max(target.len()) {
        let (h, t) = (host.get(index), target.get(index));
        if h == t {
            continue;
        }
        let what = match (h, t) {
            (Some(h), Some(t)) => difference(h, t),
            (Some(_), None) => "the target's stream ends early".to_owned(),
            _ => "the target's stream goes on".to_owned(),
        };
        return Err(Mismatch {
            index,
            host: h.cloned(),
            target: t.cloned(),
            what,
        });
    }
    Ok(host.len())
}
