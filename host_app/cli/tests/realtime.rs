//! Real time on the built-in rig: SYNC paced on the wall clock, its timing
//! measured and consistent, an injected slow cycle counted, the results the
//! same as in lockstep, and real-time scheduling refused in words when the
//! permission is missing, by `run`, `gui` and `calibrate` alike.
//!
//! The thresholds are loose: these runs share a machine with whatever else
//! it does, and the statistics must agree with each other and with the wall
//! clock, not be small.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;
use std::time::{Duration, Instant};

use pamrig_control::config::ControllerKind;
use pamrig_control::trajectory::Trajectory;
use pamrig_experiment::runner::{RunResult, RunSpec, run_on};
use pamrig_experiment::stepper::Settle;
use pamrig_session::{BuiltinRig, Link, RigLink};
use pamrig_sim::PlantFile;
use pamrig_sim::transport::TransportError;
use pamrig_timing::pacing::{Pacer, Release, SyncTimingReport};
use socketcan::CanAnyFrame;

const PERIOD: Duration = Duration::from_millis(2);

fn spec(duration_s: f64) -> RunSpec {
    let mut spec = RunSpec::paper(
        ControllerKind::Diarc,
        Trajectory::Sine {
            amplitude_rad: [3f64.to_radians(), 5f64.to_radians()],
            period_s: 15.0,
            phase_rad: [0.0, 0.0],
            start_ramp_s: pamrig_control::trajectory::DEFAULT_START_RAMP_S,
        },
        PlantFile::ideal_plant().unwrap(),
        duration_s,
    )
    .unwrap();
    spec.settle = Settle::fixed(0.2);
    spec
}

fn paced_rig(spec: &RunSpec) -> BuiltinRig {
    BuiltinRig::new(&spec.plant, spec.sync_period_s).paced(Pacer::new(PERIOD, Duration::ZERO))
}

fn check_consistent(t: &SyncTimingReport) {
    let j = &t.sync_jitter_us;
    assert!(j.p50 >= 0.0, "{t:?}");
    assert!(
        j.p50 <= j.p99 && j.p99 <= j.p999 && j.p999 <= j.max,
        "{t:?}"
    );
    let w = &t.work_us;
    assert!(
        w.p50 <= w.p99 && w.p99 <= w.p999 && w.p999 <= w.max,
        "{t:?}"
    );
    assert_eq!(t.period_us, 2000.0);
    // Every slot from the first SYNC to the last either had its SYNC or is
    // counted as missed: the count matches the span within one period, plus
    // the release errors at its two ends (the span runs between actual
    // releases, the slots on the ideal grid; a loaded machine can wake the
    // last SYNC more than a period late).
    let slots = (t.syncs - 1 + t.missed_slots) as f64;
    let span_periods = t.span_us / t.period_us;
    let ends = t.sync_jitter_us.max / t.period_us;
    assert!(
        (slots - span_periods).abs() <= 1.0 + ends,
        "{slots} slots vs {span_periods:.2} periods of span: {t:?}"
    );
    // The longest gap is at least a period and bounds the largest error
    // from above by one period more than itself.
    assert!(t.max_sync_gap_us >= t.period_us * 0.99, "{t:?}");
    // An overrun is a cycle's work past the period: the largest work says so
    // (the histogram keeps three significant digits).
    if t.overruns > 0 {
        assert!(w.max >= t.period_us * 0.999, "{t:?}");
    } else {
        assert!(w.max <= t.period_us * 1.001, "{t:?}");
    }
}

#[test]
fn a_real_time_run_on_the_built_in_rig_keeps_the_wall_clock_and_reports_consistent_timing() {
    let spec = spec(2.0);
    let wall = Instant::now();
    let rt = run_on(&spec, paced_rig(&spec).into(), None, |_| {}).unwrap();
    let wall_s = wall.elapsed().as_secs_f64();
    let t = rt.sync_timing.expect("a paced run reports its timing");
    check_consistent(&t);
    // SYNCs over the wall time the run took: booting, the hold, the 2 s
    // trajectory and the shutdown's cycles, one period each, plus the slots
    // that passed without one.
    let expected_syncs = ((wall_s * 1e6) / t.period_us).floor();
    let counted = (t.syncs + t.missed_slots) as f64;
    assert!(
        counted <= expected_syncs + 1.0 && counted >= expected_syncs * 0.9,
        "{counted} SYNC slots in {wall_s:.3} s of wall time: {t:?}"
    );
    // The simulated rig ran one period per SYNC: the run is the lockstep
    // run, bit for bit.
    let lockstep = run_on(
        &spec,
        BuiltinRig::new(&spec.plant, spec.sync_period_s).into(),
        None,
        |_| {},
    )
    .unwrap();
    assert!(lockstep.sync_timing.is_none());
    assert_same_run(&rt, &lockstep);
}

fn assert_same_run(a: &RunResult, b: &RunResult) {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.indexes.l2_e_deg), bits(&b.indexes.l2_e_deg));
    assert_eq!(bits(&a.indexes.e_m_deg), bits(&b.indexes.e_m_deg));
    assert_eq!(bits(&a.indexes.c_u), bits(&b.indexes.c_u));
    assert_eq!(a.missed_samples, b.missed_samples);
    assert_eq!(a.frames, b.frames);
}

/// The built-in rig in real time, with one cycle made slow on purpose: the
/// rig's work after SYNC `slow_sync` takes `stall` longer.
struct SlowOnce {
    rig: BuiltinRig,
    syncs: u64,
    slow_sync: u64,
    stall: Duration,
}

impl Link for SlowOnce {
    fn describe(&self) -> String {
        self.rig.describe()
    }
    fn iface(&self) -> &str {
        self.rig.iface()
    }
    fn time_s(&self) -> f64 {
        self.rig.time_s()
    }
    fn send(&mut self, frame: &CanAnyFrame) -> Result<(), TransportError> {
        self.rig.send(frame)
    }
    fn settle(&mut self) -> Result<(), TransportError> {
        self.rig.settle()
    }
    fn recv(
        &mut self,
        deadline: Option<Instant>,
    ) -> Result<Option<(f64, CanAnyFrame)>, TransportError> {
        self.rig.recv(deadline)
    }
    fn sample_deadline(&self) -> Option<Instant> {
        self.rig.sample_deadline()
    }
    fn pace(&mut self) -> Option<Release> {
        self.syncs += 1;
        if self.syncs == self.slow_sync + 1 {
            // The cycle of SYNC `slow_sync` ends here, `stall` late.
            std::thread::sleep(self.stall);
        }
        self.rig.pace()
    }
}

#[test]
fn a_cycle_made_slow_on_purpose_is_an_overrun_and_its_missed_slots_are_counted() {
    let spec = spec(1.0);
    let stall = Duration::from_millis(9);
    let rig = paced_rig(&spec);
    let sim = Some(rig.handle());
    let link = SlowOnce {
        rig,
        syncs: 0,
        slow_sync: 300,
        stall,
    };
    let result = run_on(
        &spec,
        RigLink {
            link: Box::new(link),
            sim,
        },
        None,
        |_| {},
    )
    .unwrap();
    let t = result.sync_timing.unwrap();
    check_consistent(&t);
    assert!(t.overruns >= 1, "{t:?}");
    // 9 ms of work past a 2 ms period: at least three slots went by with
    // no SYNC, and the gap is at least the stall.
    assert!(t.missed_slots >= 3, "{t:?}");
    assert!(t.max_sync_gap_us >= 9000.0, "{t:?}");
    assert!(t.work_us.max >= 9000.0, "{t:?}");
    // The nodes' watchdog (10 periods, 20 ms) did not trip: no samples missed.
    assert_eq!(result.missed_samples, 0, "{:?}", result.faults);
}

fn pamrig() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pamrig"))
}

/// Runs pamrig with `args` (each an argument, paths too), which must
/// succeed, and reads the JSON it prints.
fn pamrig_json<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> serde_json::Value {
    let out = pamrig().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// [`SHORT`] followed by `more`.
fn short_run<'a>(more: &[&'a std::ffi::OsStr]) -> Vec<&'a std::ffi::OsStr> {
    SHORT
        .iter()
        .map(std::ffi::OsStr::new)
        .chain(more.iter().copied())
        .collect()
}

const SHORT: [&str; 7] = [
    "run",
    "--duration-s",
    "0.5",
    "--settle-s",
    "0.2",
    "--settle-tolerance-deg",
    "0",
];

#[test]
fn run_json_carries_the_sync_timing_in_real_time_and_nulls_in_lockstep() {
    let v = pamrig_json(&short_run(&["--realtime".as_ref(), "--json".as_ref()]));
    let j = &v["sync_jitter_us"];
    for k in ["p50", "p99", "p999", "max"] {
        assert!(j[k].as_f64().is_some(), "{k}: {v}");
    }
    assert!(v["overruns"].as_u64().is_some(), "{v}");
    assert!(v["max_sync_gap_us"].as_f64().unwrap() >= 1900.0, "{v}");
    assert_eq!(v["realtime"], true);

    let v = pamrig_json(&short_run(&["--json".as_ref()]));
    assert!(
        v["sync_jitter_us"].is_null() && v["overruns"].is_null(),
        "{v}"
    );
}

#[test]
fn real_time_options_need_realtime_and_a_priority_in_range() {
    for bad in [
        &["--rt-priority", "50"][..],
        &["--spin-us", "50"],
        &["--cpu", "0"],
        &["--realtime", "--rt-priority", "0"],
        &["--realtime", "--rt-priority", "100"],
        &["--realtime", "--cpu", "100000"],
    ] {
        let out = pamrig().args(SHORT).args(bad).output().unwrap();
        assert!(!out.status.success(), "{bad:?} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.contains("--rt-priority")
                || err.contains("--cpu")
                || err.contains("--spin-us")
                || err.contains("--realtime"),
            "{bad:?}: {err}"
        );
    }
}

#[test]
fn a_recorded_real_time_run_gives_the_report_its_timing_and_a_histogram() {
    let dir = std::env::temp_dir().join(format!("pamrig-rt-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("run.mcap");
    let run = pamrig_json(&short_run(&[
        "--realtime".as_ref(),
        "--json".as_ref(),
        "--log".as_ref(),
        log.as_os_str(),
    ]));
    let figures = dir.join("report");
    let report = pamrig_json(&[
        "report".as_ref(),
        "--json".as_ref(),
        "--out".as_ref(),
        figures.as_os_str(),
        log.as_os_str(),
    ]);
    // The last /bus holds the whole run's timing.
    assert_eq!(report["sync_timing"], run["sync_timing"], "{report}");
    for name in ["sync_jitter.png", "sync_jitter.svg"] {
        let len = std::fs::metadata(figures.join(name)).unwrap().len();
        assert!(len > 5_000, "{name}: {len} bytes");
    }
    // A lockstep recording has no timing and no histogram.
    let run = pamrig_json(&short_run(&[
        "--json".as_ref(),
        "--log".as_ref(),
        log.as_os_str(),
    ]));
    assert!(run["sync_timing"].is_null(), "{run}");
    let lockstep = dir.join("lockstep");
    let report = pamrig_json(&[
        "report".as_ref(),
        "--json".as_ref(),
        "--out".as_ref(),
        lockstep.as_os_str(),
        log.as_os_str(),
    ]);
    assert!(report["sync_timing"].is_null(), "{report}");
    assert!(!lockstep.join("sync_jitter.png").exists());
    std::fs::remove_dir_all(&dir).ok();
}

fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .map(|l| l.split_whitespace().nth(1) == Some("0"))
        })
        .unwrap_or(false)
}

/// pamrig as root with CAP_SYS_NICE dropped from its bounding set (the
/// rtprio limit stays what it is, 0 by default); otherwise as this user.
fn without_sys_nice() -> Command {
    if is_root() && std::path::Path::new("/usr/bin/setpriv").exists() {
        let mut c = Command::new("/usr/bin/setpriv");
        c.args([
            "--bounding-set",
            "-sys_nice",
            "--inh-caps",
            "-sys_nice",
            "--",
        ])
        .arg(env!("CARGO_BIN_EXE_pamrig"));
        c
    } else {
        pamrig()
    }
}

/// pamrig with `args`, as root without CAP_SYS_NICE in its bounding set
/// (the rtprio limit stays what it is, 0 by default); otherwise as this
/// user. No display, so a window that got as far as opening fails.
fn pamrig_without_sys_nice(args: &[&std::ffi::OsStr]) -> std::process::Output {
    let mut cmd = without_sys_nice();
    cmd.args(args)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap()
}

/// The refusal of SCHED_FIFO, in the words `run` uses: the permission,
/// the limit and how to grant them.
fn assert_refused_in_words(err: &str) {
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        (err.contains("CAP_SYS_NICE") && err.contains("rtprio"))
            || (err.contains("CAP_IPC_LOCK") && err.contains("memlock")),
        "{err}"
    );
    assert!(err.contains("limits.conf"), "{err}");
}

#[test]
fn without_the_permission_the_gui_refuses_sched_fifo_in_words_before_its_window() {
    let out = pamrig_without_sys_nice(&["gui".as_ref(), "--rt-priority".as_ref(), "50".as_ref()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    if err.contains("the window failed") {
        // The priority was granted (an rtprio limit), then no display.
        eprintln!("this user may use SCHED_FIFO: the refusal could not be shown here");
        assert!(!err.contains("panicked"), "{err}");
    } else {
        assert_refused_in_words(&err);
        assert!(err.contains("--rt-priority 50"), "{err}");
    }
}

#[test]
fn without_the_permission_calibrate_refuses_sched_fifo_in_words_and_writes_nothing() {
    let dir = std::env::temp_dir().join(format!("pamrig-rt-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_file = dir.join("nominal.toml");
    let out = pamrig_without_sys_nice(&[
        "calibrate".as_ref(),
        "--realtime".as_ref(),
        "--rt-priority".as_ref(),
        "50".as_ref(),
        "--out".as_ref(),
        out_file.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    if out.status.success() {
        eprintln!("this user may use SCHED_FIFO: the refusal could not be shown here");
    } else {
        assert_refused_in_words(&err);
        assert!(!out_file.exists(), "{err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn real_time_options_of_calibrate_need_realtime_and_a_priority_in_range() {
    for bad in [
        &["--rt-priority", "50"][..],
        &["--spin-us", "50"],
        &["--cpu", "0"],
        &["--realtime", "--rt-priority", "0"],
        &["--realtime", "--rt-priority", "100"],
        &["--realtime", "--cpu", "100000"],
    ] {
        // A file in a directory that exists, so the refusal is of the option.
        let out = pamrig()
            .arg("calibrate")
            .arg("--out")
            .arg(std::env::temp_dir().join("pamrig-rt-never-written.toml"))
            .args(bad)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{bad:?} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.contains("--rt-priority") || err.contains("--cpu") || err.contains("--spin-us"),
            "{bad:?}: {err}"
        );
    }
}

#[test]
fn without_the_permission_sched_fifo_is_refused_in_words_and_nothing_is_recorded() {
    let dir = std::env::temp_dir().join(format!("pamrig-rt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("run.mcap");
    let run_args = |cmd: &mut Command| {
        cmd.args(SHORT)
            .args(["--realtime", "--rt-priority", "50", "--json", "--log"])
            .arg(&log);
    };
    let mut cmd = without_sys_nice();
    run_args(&mut cmd);
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    if out.status.success() {
        // This user may use SCHED_FIFO (an rtprio limit): then it was applied.
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["rt"]["priority"], 50, "{v}");
        assert_eq!(v["rt"]["memory_locked"], true, "{v}");
        eprintln!("this user may use SCHED_FIFO: the refusal could not be shown here");
    } else {
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            (err.contains("CAP_SYS_NICE") && err.contains("rtprio"))
                || (err.contains("CAP_IPC_LOCK") && err.contains("memlock")),
            "{err}"
        );
        assert!(err.contains("limits.conf"), "{err}");
        // The run never started: the log it would have written is not there.
        assert!(!log.exists(), "{err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
