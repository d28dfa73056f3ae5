//! The real binaries as separate processes on a kernel vcan0, next to can-utils.
//!
//! Every case here needs an interface `vcan0` that is up, and the release
//! binaries `pamrig` and `pamrig-sim` beside this test's executable (or in
//! `PAMRIG_BIN_DIR`); the CANopen case also `python3` (or `PAMRIG_PYTHON`)
//! with python-canopen 2.4.1. They are ignored in the normal suite; `.ci/run` runs
//! them with `tests/vcan/vm.sh`, which boots a small VM on a kernel without
//! CAN:
//!
//! ```sh
//! cargo build --release -p pamrig -p pamrig-sim
//! cargo test --release -p pamrig-tests --test vcan --no-run
//! tests/vcan/vm.sh -- target/release/deps/vcan-<hash> --ignored --test-threads=1
//! ```

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const IFACE: &str = "vcan0";

fn bin(name: &str) -> PathBuf {
    let dir = match std::env::var_os("PAMRIG_BIN_DIR") {
        Some(d) => PathBuf::from(d),
        None => {
            let exe = std::env::current_exe().unwrap();
            // target/<profile>/deps/vcan-<hash> → target/<profile>
            exe.parent().unwrap().parent().unwrap().to_path_buf()
        }
    };
    let path = dir.join(name);
    assert!(path.exists(), "{} not built", path.display());
    warm(&path);
    path
}

/// Reads a binary once, so that its pages are in the page cache before it
/// runs: in the VM the tree is a 9p mount, and code paged in from it for the
/// first time mid-run stalls a real-time process for 100 ms and more.
fn warm(path: &std::path::Path) {
    static WARMED: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());
    let mut warmed = WARMED.lock().unwrap();
    if !warmed.iter().any(|p| p == path) {
        let _ = std::fs::read(path);
        warmed.push(path.to_path_buf());
    }
}

/// A child process killed when dropped.
struct Proc {
    child: Child,
    name: &'static str,
    /// Readers of stdout and stderr, once started.
    drains: Option<(Drain, Drain)>,
}

type Drain = std::thread::JoinHandle<Vec<u8>>;

fn drain(pipe: Option<impl Read + Send + 'static>) -> Drain {
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        if let Some(mut p) = pipe {
            let _ = p.read_to_end(&mut buf);
        }
        buf
    })
}

impl Proc {
    fn spawn(name: &'static str, cmd: &mut Command) -> Self {
        let child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        Self {
            child,
            name,
            drains: None,
        }
    }

    /// Reads its output from now on, so that a full pipe never stops it.
    fn drained(mut self) -> Self {
        self.drains = Some((
            drain(self.child.stdout.take()),
            drain(self.child.stderr.take()),
        ));
        self
    }

    /// Waits at most `timeout` for the process to end; its output, read while
    /// it runs (a full pipe would stop it).
    fn wait(mut self, timeout: Duration) -> Output {
        let (stdout, stderr) = match self.drains.take() {
            Some(d) => d,
            None => (
                drain(self.child.stdout.take()),
                drain(self.child.stderr.take()),
            ),
        };
        let start = Instant::now();
        loop {
            if self.child.try_wait().unwrap().is_some() {
                break;
            }
            assert!(
                start.elapsed() < timeout,
                "{} did not finish within {timeout:?}",
                self.name
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let status = self.child.wait().unwrap();
        Output {
            status,
            stdout: stdout.join().unwrap(),
            stderr: stderr.join().unwrap(),
        }
    }

    /// Lets what is on the way arrive (0.5 s), sends SIGTERM, waits for the
    /// exit; the output.
    fn terminate(self) -> Output {
        std::thread::sleep(Duration::from_millis(500));
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        self.wait(Duration::from_secs(30))
    }

    /// Stdout lines as they come, on a channel.
    fn lines(&mut self) -> mpsc::Receiver<String> {
        let (tx, rx) = mpsc::channel();
        let out = self.child.stdout.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        rx
    }

    fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Waits for a line containing `needle`, at most `timeout`; all lines seen.
fn wait_line(rx: &mpsc::Receiver<String>, needle: &str, timeout: Duration) -> Vec<String> {
    let end = Instant::now() + timeout;
    let mut seen = Vec::new();
    while let Some(left) = end.checked_duration_since(Instant::now()) {
        match rx.recv_timeout(left) {
            Ok(line) => {
                let hit = line.contains(needle);
                seen.push(line);
                if hit {
                    return seen;
                }
            }
            Err(_) => break,
        }
    }
    panic!("no line with {needle:?} within {timeout:?}; saw {seen:#?}");
}

fn sim(extra: &[&str]) -> Proc {
    let mut cmd = Command::new(bin("pamrig-sim"));
    cmd.args(["--can", IFACE]).args(extra);
    Proc::spawn("pamrig-sim", &mut cmd)
}

/// `pamrig-sim --can vcan0` with `extra`, once it says it serves; its stdout lines.
fn serving_sim(extra: &[&str]) -> (Proc, mpsc::Receiver<String>) {
    let mut s = sim(extra);
    let rx = s.lines();
    wait_line(&rx, "serving nodes", Duration::from_secs(10));
    (s, rx)
}

/// `candump -L vcan0`, listening, with a socket buffer large enough for a
/// lockstep run's bursts. Stop it with [`Proc::terminate`]: a killed
/// candump loses what it buffered.
fn candump() -> Proc {
    let p = Proc::spawn(
        "candump",
        Command::new("candump").args(["-L", "-r", "16777216", IFACE]),
    )
    .drained();
    std::thread::sleep(Duration::from_millis(500));
    p
}

/// `pamrig run` on the ideal plant, the one `pamrig-sim` serves by default
/// (so an in-process run is the same rig as the served one).
fn host(args: &[&str]) -> Proc {
    let ideal = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../sim/plants/ideal.toml");
    let mut cmd = Command::new(bin("pamrig"));
    cmd.arg("run").arg("--plant").arg(ideal).args(args);
    Proc::spawn("pamrig run", &mut cmd)
}

fn json(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!(
            "not JSON ({e}): {text}\nstderr: {}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// The frames of a recording, which must read to its end: `pamrig replay`
/// prints each and says on stderr where a file breaks off. (A run stopped
/// in its start-posture hold has no index to report: `pamrig report`
/// refuses it by design.)
fn recorded_frames(log: &std::path::Path) -> usize {
    let replay = Command::new(bin("pamrig"))
        .args(["replay", log.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&replay.stderr);
    assert!(replay.status.success(), "{stderr}");
    assert!(!stderr.contains("pamrig replay:"), "{stderr}");
    String::from_utf8_lossy(&replay.stdout).lines().count()
}

fn pair(v: &serde_json::Value, key: &str) -> [f64; 2] {
    let a = v[key].as_array().unwrap();
    [a[0].as_f64().unwrap(), a[1].as_f64().unwrap()]
}

/// Asserts that run `a`'s L2[e] and e_M are at most `factor` times run `b`'s, per axis.
fn errors_at_most(
    a: &serde_json::Value,
    a_name: &str,
    factor: f64,
    b: &serde_json::Value,
    b_name: &str,
) {
    for key in ["l2_e_deg", "e_m_deg"] {
        let (x, y) = (pair(a, key), pair(b, key));
        for k in 0..2 {
            assert!(
                x[k] <= factor * y[k],
                "{key}[{k}]: {} {a_name}, {} {b_name}",
                x[k],
                y[k]
            );
        }
    }
}

/// 10 s of the paper's sine after a fixed 3 s settle, in which the pressures
/// go from the rig's initial 200 kPa to the controller's null-space pressure
/// (1 s is not enough for that at 100 kPa). Fixed, not "until settled": the
/// cases compare runs, and a fixed hold keeps the VM's time short.
const RUN: [&str; 6] = [
    "--duration-s",
    "10",
    "--settle-s",
    "3",
    "--settle-tolerance-deg",
    "0",
];

/// SYNC period of the real-time cases (`real_time_*`), ms: the host's default
/// rate, 500 Hz. In the VM they need `vm.sh --counted-clock`: on the host's
/// wall clock an emulated guest is descheduled for 100 ms and more now and
/// then, which trips the nodes' watchdogs for reasons that are not pamrig's.
const RT_PERIOD_MS: &str = "2";

#[test]
#[ignore = "needs vcan0: tests/vcan/vm.sh"]
fn lockstep_over_vcan_matches_the_in_process_run() {
    let (_s, _rx) = serving_sim(&[]);
    let mut args = vec!["--can", IFACE, "--json"];
    args.extend(RUN);
    let over_can = host(&args).wait(Duration::from_secs(300));
    assert!(
        over_can.status.success(),
        "{}",
        String::from_utf8_lossy(&over_can.stderr)
    );
    let mut args = vec!["--json"];
    args.extend(RUN);
    let in_process = host(&args).wait(Duration::from_secs(300));
    assert!(in_process.status.success());
    let (a, b) = (json(&over_can), json(&in_process));
    assert_eq!(a["faults"].as_array().unwrap().len(), 0, "{a}");
    for key in ["l2_e_deg", "e_m_deg", "e_f_deg"] {
        let (x, y) = (pair(&a, key), pair(&b, key));
        for k in 0..2 {
            assert!(
                (x[k] - y[k]).abs() <= 0.01 * y[k],
                "{key}[{k}]: {} over vcan, {} in process",
                x[k],
                y[k]
            );
        }
    }
}

#[test]
#[ignore = "needs vcan0: tests/vcan/vm.sh"]
fn real_time_over_vcan_runs_without_a_fault() {
    let (_s, _rx) = serving_sim(&["--realtime", "--sync-period-ms", RT_PERIOD_MS]);
    let mut args = vec![
        "--can",
        IFACE,
        "--realtime",
        "--sync-period-ms",
        RT_PERIOD_MS,
        "--json",
    ];
    args.extend(RUN);
    let out = host(&args).wait(Duration::from_secs(60));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v["faults"].as_array().unwrap().len(), 0, "{v}");
    assert_eq!(v["missed_samples"].as_u64(), Some(0), "{v}");
    // The acceptance levels of the in-process suite (host_app/experiment/tests/acceptance.rs).
    let l2 = pair(&v, "l2_e_deg");
    assert!(l2[0] <= 0.15 && l2[1] <= 0.15, "{v}");
    assert!(v["max_pressure_pa"].as_f64().unwrap() <= 600e3, "{v}");
    // And close to the lockstep run of the same configuration in one process:
    // real time moves when each sample is taken within its period, not the loop.
    let mut args = vec!["--sync-period-ms", RT_PERIOD_MS, "--json"];
    args.extend(RUN);
    let in_process = json(&host(&args).wait(Duration::from_secs(300)));
    eprintln!("real time over vcan: {v}\nin process: {in_process}");
    errors_at_most(
        &v,
        "in real time over vcan",
        1.25,
        &in_process,
        "in process",
    );
}

#[test]
#[ignore = "needs vcan0: tests/vcan/vm.sh"]
fn a_storm_of_random_frames_is_survived() {
    let (s, _rx) = serving_sim(&[]);
    let mut args = vec!["--can", IFACE, "--json"];
    args.extend(RUN);
    let calm = json(&host(&args).wait(Duration::from_secs(300)));
    drop(s);

    let (mut s, _rx) = serving_sim(&[]);
    // Random identifiers (the protocol's among them), lengths and data, every 2 ms.
    let _storm = Proc::spawn(
        "cangen",
        Command::new("cangen").args([IFACE, "-g", "2", "-I", "r", "-L", "r", "-D", "r"]),
    );
    let out = host(&args).wait(Duration::from_secs(300));
    assert!(
        s.child.try_wait().unwrap().is_none(),
        "the sim died in the storm"
    );
    let stormy = json(&out);
    eprintln!("calm: {calm}\nstorm: {stormy}");
    assert!(out.status.success() || !stormy["faults"].as_array().unwrap().is_empty());
    errors_at_most(&stormy, "in the storm", 2.0, &calm, "without");
    // The storm sends on the host's identifiers: detected and counted.
    assert_eq!(calm["foreign_frames"].as_u64(), Some(0), "{calm}");
    let foreign = stormy["foreign_frames"].as_u64().unwrap();
    assert!(foreign > 0, "the spoofing went unnoticed: {stormy}");
    let by_id: u64 = stormy["foreign_by_id"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(by_id, foreign, "{stormy}");
    // Faults are counted, not repeated: the output stays small.
    let faults = stormy["faults"].as_array().unwrap();
    assert!(
        faults
            .iter()
            .all(|f| f["count"].as_u64().is_some_and(|c| c >= 1)),
        "{stormy}"
    );
    let bytes = String::from_utf8_lossy(&out.stdout).len();
    assert!(bytes < 20_000, "{bytes} bytes of JSON");
    // The nodes' own limit holds whatever setpoints they took.
    let p_max = stormy["max_pressure_pa"].as_f64().unwrap();
    assert!(p_max < 600e3, "{p_max} Pa");
}

#[test]
#[ignore = "needs vcan0: tests/vcan/vm.sh"]
fn real_time_a_killed_sim_is_noticed_and_the_host_exits_with_an_error() {
    let (mut s, _rx) = serving_sim(&["--realtime", "--sync-period-ms", RT_PERIOD_MS]);
    let dir = scratch("killed-sim");
    let log = dir.join("run.mcap");
    let mut h = host(&[
        "--can",
        IFACE,
        "--realtime",
        "--sync-period-ms",
        RT_PERIOD_MS,
        "--duration-s",
        "30",
        "--log",
        log.to_str().unwrap(),
    ]);
    std::thread::sleep(Duration::from_secs(4));
    s.kill();
    let killed = Instant::now();
    let out = std::mem::replace(&mut h, host(&["--help"])).wait(Duration::from_secs(10));
    let noticed = killed.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "exit status {:?}", out.status);
    assert!(
        stderr.contains("missed") || stderr.contains("no heartbeat"),
        "{stderr}"
    );
    // Three heartbeat periods, plus the time to stop and exit.
    assert!(noticed < Duration::from_secs(2), "took {noticed:?}");
    // The recording was closed on the way out and reads to its end.
    let frames = recorded_frames(&log);
    assert!(frames > 1000, "{frames} frames");
    let _ = std::fs::remove_dir_all(&dir);
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pamrig-vcan-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `id#data` of every candump log line, sorted (the interface and time left out).
fn frames_of(candump_log: &str) -> Vec<String> {
    let mut v: Vec<String> = candump_log
        .lines()
        .filter_map(|l| l.split_whitespace().nth(2).map(str::to_owned))
        .collect();
    v.sort();
    v
}

#[test]
#[ignore = "needs vcan0: tests/vcan/vm.sh"]
fn the_recording_holds_exactly_what_candump_saw() {
    let dir = scratch("mcap");
    let log = dir.join("run.mcap");
    let (s, _rx) = serving_sim(&[]);
    let dump = candump();
    let out = host(&[
        "--can",
        IFACE,
        "--duration-s",
        "2",
        "--settle-s",
        "0.5",
        "--settle-tolerance-deg",
        "0",
        "--log",
        log.to_str().unwrap(),
    ])
    .wait(Duration::from_secs(300));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let captured = String::from_utf8(dump.terminate().stdout).unwrap();
    drop(s);
    let replayed = Command::new(bin("pamrig"))
        .args(["replay", log.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(replayed.status.success());
    let (seen, recorded) = (
        frames_of(&captured),
        frames_of(&String::from_utf8(replayed.stdout).unwrap()),
    );
    assert!(seen.len() > 1250 * 7, "only {} frames captured", seen.len());
    assert_eq!(
        seen.len(),
        recorded.len(),
        "candump saw {}, the file has {}",
        seen.len(),
        recorded.len()
    );
    assert!(seen == recorded, "the same count but not the same frames");

    // `pamrig replay --can` puts them back on the bus, and they decode.
    let listen = candump();
    let sent = Proc::spawn(
        "pamrig replay",
        Command::new(bin("pamrig")).args([
            "replay",
            log.to_str().unwrap(),
            "--can",
            IFACE,
            "--speed",
            "4",
        ]),
    )
    .wait(Duration::from_secs(120));
    assert!(
        sent.status.success(),
        "{}",
        String::from_utf8_lossy(&sent.stderr)
    );
    let heard = String::from_utf8(listen.terminate().stdout).unwrap();
    assert_eq!(frames_of(&heard), recorded);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[ignore = "needs vcan0: tests/vcan/vm.sh"]
fn real_time_a_killed_host_trips_every_watchdog() {
    let (_s, rx) = serving_sim(&["--realtime", "--sync-period-ms", RT_PERIOD_MS]);
    let mut h = host(&[
        "--can",
        IFACE,
        "--realtime",
        "--sync-period-ms",
        RT_PERIOD_MS,
        "--duration-s",
        "30",
    ]);
    std::thread::sleep(Duration::from_secs(4));
    h.kill();
    let mut tripped = [false; 3];
    let end = Instant::now() + Duration::from_secs(5);
    while !tripped.iter().all(|t| *t) {
        let left = end
            .checked_duration_since(Instant::now())
            .expect("not every watchdog tripped within 5 s");
        let line = rx.recv_timeout(left).unwrap();
        for (n, t) in tripped.iter_mut().enumerate() {
            if line.starts_with(&format!("node {}: watchdog tripped", n + 1)) {
                assert!(line.contains("safe state"), "{line}");
                *t = true;
            }
        }
    }
}

#[test]
#[ignore = "needs vcan0: tests/vcan/vm.sh"]
fn real_time_sigint_to_the_host_stops_every_node_without_a_watchdog_trip() {
    let (_s, rx) = serving_sim(&["--realtime", "--sync-period-ms", RT_PERIOD_MS]);
    let dir = scratch("sigint");
    let log = dir.join("run.mcap");
    let h = host(&[
        "--can",
        IFACE,
        "--realtime",
        "--sync-period-ms",
        RT_PERIOD_MS,
        "--duration-s",
        "30",
        "--log",
        log.to_str().unwrap(),
    ]);
    wait_line(
        &rx,
        "nodes 1:operational 2:operational 3:operational",
        Duration::from_secs(20),
    );
    let _ = Command::new("kill")
        .args(["-INT", &h.child.id().to_string()])
        .status();
    let out = h.wait(Duration::from_secs(20));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("stopped on request"), "{stderr}");
    // The nodes heard NMT Stop: the sim's next status line says so, and no
    // watchdog tripped on the way.
    let seen = wait_line(
        &rx,
        "nodes 1:stopped 2:stopped 3:stopped",
        Duration::from_secs(5),
    );
    assert!(
        !seen.iter().any(|l| l.contains("watchdog tripped")),
        "{seen:#?}"
    );
    // The recording was closed with its index on the way out.
    recorded_frames(&log);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[ignore = "needs vcan0: tests/vcan/vm.sh"]
fn canplayer_replays_a_capture_that_pamrig_decodes() {
    let dir = scratch("canplayer");
    let log = dir.join("capture.log");
    let (s, _rx) = serving_sim(&[]);
    let dump = candump();
    let out = host(&[
        "--can",
        IFACE,
        "--duration-s",
        "1",
        "--settle-s",
        "0",
        "--settle-tolerance-deg",
        "0",
    ])
    .wait(Duration::from_secs(120));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let captured = String::from_utf8(dump.terminate().stdout).unwrap();
    drop(s);
    let frames = captured.lines().count();
    assert!(frames > 500 * 6, "only {frames} frames captured");
    std::fs::write(&log, &captured).unwrap();

    // Play it back while a second candump listens, and decode what it heard.
    let listen = candump();
    // -t: one frame a millisecond rather than the capture's own timing (a
    // lockstep run's stamps follow the emulated machine's pace).
    let played = Proc::spawn(
        "canplayer",
        Command::new("canplayer").args(["-t", "-g", "1", "-I", log.to_str().unwrap()]),
    )
    .wait(Duration::from_secs(120));
    assert!(played.status.success());
    let heard = String::from_utf8(listen.terminate().stdout).unwrap();
    assert_eq!(heard.lines().count(), frames);
    let mut decode = Command::new(bin("pamrig"))
        .args(["decode", "--json"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Fed from a thread: decode's output is read meanwhile, or both would wait.
    let mut stdin = decode.stdin.take().unwrap();
    let input = heard.clone();
    let feeder = std::thread::spawn(move || {
        use std::io::Write;
        stdin.write_all(input.as_bytes()).unwrap();
    });
    let decoded = decode.wait_with_output().unwrap();
    feeder.join().unwrap();
    let text = String::from_utf8_lossy(&decoded.stdout);
    let errors = text.lines().filter(|l| l.starts_with("{\"error\"")).count();
    assert_eq!(text.lines().count(), frames);
    assert_eq!(errors, 0, "{}", String::from_utf8_lossy(&decoded.stderr));
    assert!(text.contains("\"msg\":\"SAMPLE_1\""));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `pamrig node ARGS --can vcan0`, run to its end.
fn pamrig_node(args: &[&str]) -> Output {
    let mut cmd = Command::new(bin("pamrig"));
    cmd.arg("node").args(args).args(["--can", IFACE]);
    Proc::spawn("pamrig node", &mut cmd).wait(Duration::from_secs(60))
}

/// `pamrig node ARGS --can vcan0`, which must succeed: its JSON lines.
fn pamrig_node_json_lines(args: &[&str]) -> Vec<serde_json::Value> {
    let out = pamrig_node(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The value of `pamrig node get --node N ENTRY --json`.
fn node_value(node: &str, entry: &str) -> f64 {
    let out = pamrig_node(&["get", "--node", node, entry, "--json"]);
    assert!(
        out.status.success(),
        "node {node} {entry}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    json(&out)["value"]
        .as_f64()
        .unwrap_or_else(|| panic!("node {node} {entry}: {}", json(&out)))
}

#[test]
#[ignore = "needs vcan0: tests/vcan/vm.sh"]
fn canopen_and_pamrig_node_configure_the_nodes_and_a_power_cycle_keeps_what_was_saved() {
    let dir = scratch("canopen");
    let storage = dir.join("nvm");
    let storage = storage.to_str().unwrap();
    // Real time: the nodes boot and send heartbeats on their own, as boards do.
    let sim_args = ["--realtime", "--storage", storage];
    let (s, _rx) = serving_sim(&sim_args);

    // python-canopen, from the EDS: transfers, aborts, store, reset, read-back (node 2).
    let python = std::env::var_os("PAMRIG_PYTHON").unwrap_or_else(|| "python3".into());
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("vcan/canopen_check.py");
    let started = Instant::now();
    let out = Proc::spawn(
        "canopen_check.py",
        Command::new(python)
            .arg(&script)
            .args(["--iface", IFACE, "--node", "2"]),
    )
    .wait(Duration::from_secs(120));
    eprintln!(
        "{}{}canopen_check.py took {:?}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
        started.elapsed()
    );
    assert!(out.status.success(), "canopen_check.py failed");

    // pamrig's own client over the bus (node 3): set, a refused set, save.
    let set = pamrig_node(&["set", "--node", "3", "pressure_loop.k3", "6.5", "--json"]);
    assert!(
        set.status.success(),
        "{}",
        String::from_utf8_lossy(&set.stderr)
    );
    assert_eq!(json(&set)["value"].as_f64(), Some(6.5), "{}", json(&set));
    let refused = pamrig_node(&["set", "--node", "3", "pressure_loop.k3", "600"]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success(), "k3 = 600 was taken");
    // Refused before it is sent, in the dictionary's words.
    assert!(
        stderr.contains("600 is above the largest value 100"),
        "{stderr}"
    );
    let saved = pamrig_node(&["save", "--node", "3"]);
    assert!(
        saved.status.success(),
        "{}",
        String::from_utf8_lossy(&saved.stderr)
    );
    assert_eq!(node_value("3", "pressure_loop.k3"), 6.5);

    // Power off and on: the nodes boot from their storage files.
    drop(s);
    let (_s, _rx) = serving_sim(&sim_args);
    // What python-canopen stored on node 2 (9.0 was written after the store).
    assert_eq!(node_value("2", "pressure_loop.k3"), 7.5);
    assert_eq!(node_value("2", "pressure_loop.k3s"), 12_500.0);
    // What pamrig node saved on node 3; node 1 never saved: its default.
    assert_eq!(node_value("3", "pressure_loop.k3"), 6.5);
    assert_eq!(node_value("1", "pressure_loop.k3"), 5.0);

    // Who is on the bus: listened to, not commanded (no SYNC, no NMT).
    let nodes = pamrig_node_json_lines(&["list", "--json"]);
    assert_eq!(
        nodes.iter().map(|v| v["node"].as_u64()).collect::<Vec<_>>(),
        [Some(1), Some(2), Some(3)],
        "{nodes:?}"
    );
    for v in &nodes {
        assert_eq!(v["nmt"], "pre-operational", "{v}");
        assert_eq!(v["device_name"], "pamrig muscle driver node", "{v}");
        assert!(v["heartbeat_age_s"].as_f64().unwrap() < 0.5, "{v}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `pamrig node ARGS` (no interface), run to its end; it must succeed.
fn pamrig_offline(args: &[&str]) -> Output {
    let mut cmd = Command::new(bin("pamrig"));
    cmd.arg("node").args(args);
    let out = Proc::spawn("pamrig node", &mut cmd).wait(Duration::from_secs(30));
    assert!(
        out.status.success(),
        "pamrig node {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The serials `pamrig node lss scan --json` finds, lowest first.
fn lss_scan_serials() -> Vec<u64> {
    pamrig_node_json_lines(&["lss", "scan", "--json"])
        .iter()
        .map(|v| v["serial"].as_u64().unwrap())
        .collect()
}

#[test]
#[ignore = "needs vcan0: tests/vcan/vm.sh"]
fn pamrig_node_flash_and_canopen_block_download_update_the_simulated_nodes() {
    let dir = scratch("flash");
    let p = |name: &str| dir.join(name).to_str().unwrap().to_owned();
    let storage = p("storage");
    // A lab's key and images: the simulated bootloaders trust its public half.
    pamrig_offline(&["keygen", "--out", &p("lab.key")]);
    pamrig_offline(&["keygen", "--out", &p("other.key")]);
    std::fs::write(p("payload"), vec![0x5Au8; 10_000]).unwrap();
    let sign = |key: &str, version: &str, out: &str| {
        pamrig_offline(&[
            "sign",
            "--key",
            &p(key),
            "--board",
            "sim",
            "--firmware-version",
            version,
            "--build-id",
            "c0ffee02",
            &p("payload"),
            "--out",
            &p(out),
        ]);
    };
    sign("lab.key", "0.2.0", "v2.img");
    sign("lab.key", "0.3.0", "v3.img");
    sign("other.key", "6.6.6", "forged.img");
    let sim_args = [
        "--realtime",
        "--storage",
        &storage,
        "--trusted-key",
        &p("lab.key.pub"),
    ];
    let (s, _rx) = serving_sim(&sim_args);

    // pamrig node flash, watched by candump.
    let dump = candump();
    let refused = pamrig_node(&[
        "flash",
        "--node",
        "2",
        &p("forged.img"),
        "--public-key",
        &p("lab.key.pub"),
    ]);
    assert!(!refused.status.success(), "a forged image was flashed");
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("signature does not verify"), "{stderr}");
    let started = Instant::now();
    let flashed = pamrig_node(&[
        "flash",
        "--node",
        "2",
        &p("v2.img"),
        "--public-key",
        &p("lab.key.pub"),
        "--json",
    ]);
    eprintln!(
        "pamrig node flash took {:?}: {}{}",
        started.elapsed(),
        String::from_utf8_lossy(&flashed.stdout),
        String::from_utf8_lossy(&flashed.stderr)
    );
    assert!(flashed.status.success(), "pamrig node flash failed");
    let v = json(&flashed);
    assert_eq!(v["firmware_version"], "0.2.0", "{v}");
    assert_eq!(v["previous_version"], "0.1.0", "{v}");
    assert_eq!(v["software_id"], "0xC0FFEE02", "{v}");
    assert_eq!(v["kept"], true, "{v}");
    let log = String::from_utf8_lossy(&dump.terminate().stdout).into_owned();
    // candump saw the block transfer: the initiate with size and CRC
    // (0xC6), the segments, the node's initiate answer (0xA4), its
    // sub-block acknowledgements (0xA2) and the end (0xA1).
    let frames = frames_of(&log);
    let from = |id: &str, first: &str| {
        frames
            .iter()
            .filter(|f| f.starts_with(&format!("{id}#{first}")))
            .count()
    };
    let image_len = 128 + 10_000;
    let segments = usize::div_ceil(image_len, 7);
    let requests = frames.iter().filter(|f| f.starts_with("602#")).count();
    assert_eq!(from("602", "C6"), 1, "no block download initiate");
    assert_eq!(from("582", "A4"), 1, "no initiate answer");
    assert!(from("582", "A2") >= segments.div_ceil(127), "too few acks");
    assert_eq!(from("582", "A1"), 1, "no end answer");
    assert!(
        requests >= segments + 2,
        "{requests} requests for {segments} segments"
    );
    eprintln!(
        "candump: {requests} frames to node 2, {} block acks",
        from("582", "A2")
    );

    // python-canopen's BlockDownloadStream: a forged image refused, then v3.
    let python = std::env::var_os("PAMRIG_PYTHON").unwrap_or_else(|| "python3".into());
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("vcan/canopen_flash.py");
    let out = Proc::spawn(
        "canopen_flash.py",
        Command::new(python).arg(&script).args([
            "--iface",
            IFACE,
            "--node",
            "3",
            "--image",
            &p("v3.img"),
            "--version",
            "0.3.0",
            "--forged",
            &p("forged.img"),
        ]),
    )
    .wait(Duration::from_secs(120));
    eprintln!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "canopen_flash.py failed");

    // Power off and on: each node boots what its flash file holds.
    drop(s);
    let (_s, _rx) = serving_sim(&sim_args);
    let list = pamrig_node(&["list", "--json"]);
    assert!(
        list.status.success(),
        "{}",
        String::from_utf8_lossy(&list.stderr)
    );
    let versions: Vec<(u64, String)> = String::from_utf8_lossy(&list.stdout)
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .map(|v| {
            (
                v["node"].as_u64().unwrap(),
                v["software_version"].as_str().unwrap_or("?").to_owned(),
            )
        })
        .collect();
    assert_eq!(
        versions,
        [
            (1, "0.1.0".to_owned()),
            (2, "0.2.0".to_owned()),
            (3, "0.3.0".to_owned())
        ]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[ignore = "needs vcan0: tests/vcan/vm.sh"]
fn lss_scan_finds_the_nodes_python_canopen_sees_and_assign_gives_ids_that_outlive_a_power_cycle() {
    let dir = scratch("lss");
    let storage = dir.join("nvm");
    let storage = storage.to_str().unwrap();
    let sim_args = ["--realtime", "--unconfigured", "--storage", storage];
    let (s, _rx) = serving_sim(&sim_args);

    // python-canopen's LSS master: its own fastscan, and inquiries.
    let python = std::env::var_os("PAMRIG_PYTHON").unwrap_or_else(|| "python3".into());
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("vcan/lss_check.py");
    let started = Instant::now();
    let out = Proc::spawn(
        "lss_check.py",
        Command::new(python).arg(&script).args(["--iface", IFACE]),
    )
    .wait(Duration::from_secs(120));
    eprintln!(
        "{}{}lss_check.py took {:?}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
        started.elapsed()
    );
    assert!(out.status.success(), "lss_check.py failed");
    let seen = json(&out);
    let mut python_serials: Vec<u64> = seen["found"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            let a = a.as_array().unwrap();
            // pamrig's vendor id, product code and revision.
            assert_eq!(a[0].as_u64(), Some(0), "{seen}");
            assert_eq!(a[1].as_u64(), Some(1), "{seen}");
            assert_eq!(
                a[2].as_u64(),
                Some(u64::from(pamrig_protocol::PROTOCOL_VERSION)),
                "{seen}"
            );
            a[3].as_u64().unwrap()
        })
        .collect();
    python_serials.sort_unstable();
    assert_eq!(python_serials.len(), 3, "{seen}");

    // pamrig's own scan finds the same three (python-canopen left them waiting).
    let started = Instant::now();
    let ours = lss_scan_serials();
    eprintln!("pamrig node lss scan took {:?}", started.elapsed());
    assert_eq!(ours, python_serials);

    // Ids 1 to 3, lowest serial first; each node boots with its id.
    for (i, serial) in ours.iter().enumerate() {
        let id = (i + 1).to_string();
        let serial = format!("0x{serial:08X}");
        let out = pamrig_node(&["lss", "assign", "--serial", &serial, "--id", &id, "--json"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(json(&out)["booted"], true, "{}", json(&out));
    }
    // An id already on the bus is refused, in words.
    let taken = pamrig_node(&["lss", "assign", "--serial", "0x1", "--id", "2"]);
    assert!(!taken.status.success());
    assert!(
        String::from_utf8_lossy(&taken.stderr).contains("already on the bus"),
        "{}",
        String::from_utf8_lossy(&taken.stderr)
    );
    assert!(lss_scan_serials().is_empty(), "none waits any more");

    // Power off and on, still without ids of their own: they boot with
    // what LSS stored, and tell their serials.
    drop(s);
    let (_s, _rx) = serving_sim(&sim_args);
    let nodes = pamrig_node_json_lines(&["list", "--json"]);
    let listed: Vec<(Option<u64>, Option<u64>)> = nodes
        .iter()
        .map(|v| (v["node"].as_u64(), v["identity.serial"].as_u64()))
        .collect();
    let expected: Vec<(Option<u64>, Option<u64>)> = ours
        .iter()
        .zip(1..)
        .map(|(s, n)| (Some(n), Some(*s)))
        .collect();
    assert_eq!(listed, expected, "{nodes:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
