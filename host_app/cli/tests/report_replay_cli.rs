//! `pamrig report` and `pamrig replay` as programs, on recordings made here.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use pamrig_control::indexes::IndexAccumulator;
use pamrig_protocol::embedded_can::{Frame as _, StandardId};
use pamrig_record::{Direction, NodeStatus, Nodes, Posture, Recorder};
use pamrig_session::candump::parse_line;
use socketcan::{CanAnyFrame, CanDataFrame, CanFdFrame, CanRemoteFrame};

struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("pamrig-cli-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn pamrig(args: &[&str]) -> (String, String, i32) {
    let out = Command::new(env!("CARGO_BIN_EXE_pamrig"))
        .args(args)
        .output()
        .unwrap();
    (
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
        out.status.code().unwrap_or(-1),
    )
}

fn run_metadata(trajectory_period_s: &str) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("controller".to_owned(), "diarc".to_owned()),
        ("sync_period_s".to_owned(), "0.002".to_owned()),
        (
            "trajectory_period_s".to_owned(),
            trajectory_period_s.to_owned(),
        ),
    ])
}

fn node(n: u8, duty: f64) -> NodeStatus {
    NodeStatus {
        node: n,
        nmt: "operational".to_owned(),
        p_pa: 2e5,
        p_d_pa: 2e5,
        duty_cmd: duty,
        contraction_m: 0.05,
        heartbeat_age_s: 0.01,
        faults: Vec::new(),
    }
}

/// Records `cycles` cycles with irregular errors and duties (a settle first, cycles written
/// out of order, a non-finite error) and returns what the run's accumulator makes of them.
fn record_run(path: &Path, period: &str, cycles: u64) -> pamrig_control::indexes::Indexes {
    let recorder = Recorder::create(path, &run_metadata(period)).unwrap();
    let h = recorder.handle();
    let period_s = period.parse().ok();
    let mut acc = IndexAccumulator::new(0.002, period_s);
    let mut x = 0x1234_5678_9abc_def0_u64;
    let mut rand = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut messages = Vec::new();
    for c in 0..cycles {
        let counted = c >= 20;
        let e = if c == 77 {
            [f64::NAN, 0.0]
        } else {
            [1e-3 * rand(), 2e-3 * rand() / 3.0]
        };
        let duty = [rand(), rand() * 0.1, f64::from(rand() as f32)];
        if counted {
            acc.push(e, duty);
        }
        let t_s = c as f64 * 0.002 - 0.04;
        let posture = Posture {
            cycle: c,
            t_s,
            counted,
            theta_rad: e,
            theta_d_rad: [0.0; 2],
            e_rad: e,
            z2: [0.0; 2],
        };
        let nodes = Nodes {
            cycle: c,
            t_s,
            nodes: [node(1, duty[0]), node(2, duty[1]), node(3, duty[2])],
        };
        messages.push((c, posture, nodes));
    }
    // The file's order need not be the cycles' order.
    messages.swap(30, 31);
    for (c, posture, nodes) in messages {
        h.posture(c * 2_000_000, posture);
        h.nodes(c * 2_000_000, nodes);
    }
    recorder.finish().unwrap();
    acc.finish()
}

#[test]
fn report_json_indexes_equal_the_runs_exactly() {
    let dir = TempDir::new("exact");
    for period in ["0.5", ""] {
        let path = dir.0.join("run.mcap");
        let expected = record_run(&path, period, 900);
        let (out, err, code) =
            pamrig(&["report", path.to_str().unwrap(), "--json", "--no-figures"]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let arr = |k: &str| -> Vec<f64> {
            v[k].as_array()
                .unwrap_or_else(|| panic!("{k} missing in {out}"))
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        };
        assert_eq!(arr("l2_e_deg"), expected.l2_e_deg, "period {period:?}");
        assert_eq!(arr("e_m_deg"), expected.e_m_deg);
        assert_eq!(arr("e_f_deg"), expected.e_f_deg);
        assert_eq!(arr("l2_u"), expected.l2_u);
        assert_eq!(arr("c_u"), expected.c_u);
        assert_eq!(v["samples"], expected.samples);
        assert_eq!(v["rejected"], 1);
        assert_eq!(v["truncated"], serde_json::Value::Null);
    }
}

#[test]
fn report_draws_the_figures_as_png_and_svg() {
    let dir = TempDir::new("figures");
    let path = dir.0.join("run.mcap");
    record_run(&path, "0.5", 300);
    let out_dir = dir.0.join("figs");
    let (out, err, code) = pamrig(&[
        "report",
        path.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("L2[e]") && out.contains("the recorder dropped nothing"),
        "{out}"
    );
    for stem in [
        "tracking",
        "errors",
        "disturbance",
        "parameters",
        "pressures",
        "duties",
    ] {
        let png = std::fs::read(out_dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png");
        let svg = std::fs::read_to_string(out_dir.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("t (s)"), "{stem}.svg");
    }
}

#[test]
fn report_of_a_truncated_file_says_so_and_still_gives_the_indexes() {
    let dir = TempDir::new("trunc");
    let path = dir.0.join("run.mcap");
    record_run(&path, "0.5", 400);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let (out, err, code) = pamrig(&["report", path.to_str().unwrap(), "--no-figures"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("truncated:"), "{out}");
    assert!(out.contains("L2[e]"), "{out}");
}

#[test]
fn report_refuses_bad_files_with_a_clear_error() {
    let dir = TempDir::new("bad");
    let not_mcap = dir.0.join("capture.log");
    std::fs::write(&not_mcap, "(1700000000.000000) can0 080#01\n").unwrap();
    let empty = dir.0.join("empty.mcap");
    std::fs::write(&empty, "").unwrap();
    let no_run = dir.0.join("norun.mcap");
    {
        let mut w = mcap::Writer::new(std::fs::File::create(&no_run).unwrap()).unwrap();
        w.finish().unwrap();
    }
    let bad_period = dir.0.join("badperiod.mcap");
    Recorder::create(
        &bad_period,
        &BTreeMap::from([("sync_period_s".into(), "fast".into())]),
    )
    .unwrap()
    .finish()
    .unwrap();
    for (file, message) in [
        (&not_mcap, "is not an MCAP file"),
        (&empty, "is empty"),
        (&no_run, "has no \"run\" metadata record"),
        (&bad_period, "\"sync_period_s\""),
        (&dir.0.join("missing.mcap"), "cannot read"),
    ] {
        let (_, err, code) = pamrig(&["report", file.to_str().unwrap(), "--no-figures"]);
        assert_eq!(code, 1, "{file:?}: {err}");
        assert!(
            err.starts_with("pamrig: ") && err.contains(message),
            "{file:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn replay_prints_candump_log_lines_that_read_back_as_the_frames() {
    let dir = TempDir::new("replay");
    let path = dir.0.join("frames.mcap");
    let std = |raw| StandardId::new(raw).unwrap();
    let mut fd = CanFdFrame::new(std(0x123), &[0xAA; 12]).unwrap();
    fd.set_brs(true);
    let frames = [
        (
            Direction::Tx,
            CanAnyFrame::Normal(CanDataFrame::new(std(0x123), &[0xDE, 0xAD, 0xBE, 0xEF]).unwrap()),
        ),
        (
            Direction::Rx,
            CanAnyFrame::Remote(CanRemoteFrame::new_remote(std(0x123), 0).unwrap()),
        ),
        (Direction::Rx, CanAnyFrame::Fd(fd)),
    ];
    let recorder = Recorder::create(&path, &run_metadata("")).unwrap();
    let h = recorder.handle();
    for (i, (dir, f)) in frames.iter().enumerate() {
        h.frame(1_700_000_000_123_456_000 + i as u64 * 1000, *dir, "can0", f);
    }
    recorder.finish().unwrap();
    let (out, err, code) = pamrig(&["replay", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(
        lines,
        [
            "(1700000000.123456) can0 123#DEADBEEF",
            "(1700000000.123457) can0 123#R",
            // Flags nibble: BRS (1) and FDF (4), as can-utils writes them since Linux 5.14.
            "(1700000000.123458) can0 123##5AAAAAAAAAAAAAAAAAAAAAAAA",
        ]
    );
    for (line, (_, frame)) in lines.iter().zip(&frames) {
        let rec = parse_line(line).unwrap();
        assert_eq!(rec.frame.id, frame.id(), "{line}");
        assert_eq!(rec.frame.data, frame.data(), "{line}");
        assert_eq!(rec.frame.remote, frame.is_remote_frame(), "{line}");
    }
}

#[test]
fn replay_to_an_interface_that_cannot_be_opened_says_why() {
    let dir = TempDir::new("replay-can");
    let path = dir.0.join("frames.mcap");
    Recorder::create(&path, &run_metadata(""))
        .unwrap()
        .finish()
        .unwrap();
    let (_, err, code) = pamrig(&["replay", path.to_str().unwrap(), "--can", "pamrignone0"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("cannot open CAN interface \"pamrignone0\""),
        "{err}"
    );
    let (_, err, code) = pamrig(&[
        "replay",
        path.to_str().unwrap(),
        "--can",
        "vcan0",
        "--speed",
        "0",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("--speed must be a positive number"), "{err}");
}

#[test]
fn report_counts_the_nodes_faults_and_shows_the_foreign_frames() {
    let dir = TempDir::new("faults");
    let path = dir.0.join("run.mcap");
    let recorder = Recorder::create(&path, &run_metadata("")).unwrap();
    let h = recorder.handle();
    for c in 0..300u64 {
        let t_s = c as f64 * 0.002;
        let mut nodes = [node(1, 0.0), node(2, 0.0), node(3, 0.0)];
        if (100..200).contains(&c) {
            nodes[1].faults = vec!["stale setpoint".to_owned(), "in error (EMCY)".to_owned()];
        }
        let posture = Posture {
            cycle: c,
            t_s,
            counted: true,
            theta_rad: [0.0; 2],
            theta_d_rad: [0.0; 2],
            e_rad: [0.0; 2],
            z2: [0.0; 2],
        };
        h.posture(c * 2_000_000, posture);
        h.nodes(
            c * 2_000_000,
            Nodes {
                cycle: c,
                t_s,
                nodes,
            },
        );
    }
    h.bus(
        600_000_000,
        pamrig_record::BusStatus {
            t_s: 0.6,
            load_pct: 40.0,
            frames_rx: 1000,
            frames_tx: 1000,
            rejected_frames: 0,
            missed_samples: 0,
            error_frames: 0,
            foreign_frames: 12,
            foreign_by_id: [("SYNC".to_owned(), 12)].into(),
            sync_timing: None,
            sync_release_us: Vec::new(),
        },
    );
    recorder.finish().unwrap();
    let (out, err, code) = pamrig(&["report", path.to_str().unwrap(), "--json", "--no-figures"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        v["faults"],
        serde_json::json!([
            {"fault": "node 2: stale setpoint", "count": 100, "first_s": 0.2, "last_s": 0.398},
            {"fault": "node 2: in error (EMCY)", "count": 100, "first_s": 0.2, "last_s": 0.398},
        ]),
        "{out}"
    );
    assert_eq!(v["foreign_frames"], 12, "{out}");
    assert_eq!(v["foreign_by_id"]["SYNC"], 12, "{out}");
    let (text, err, code) = pamrig(&["report", path.to_str().unwrap(), "--no-figures"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("fault: node 2: stale setpoint in 100 cycles, 0.200–0.398 s"),
        "{text}"
    );
    assert!(
        text.contains("12 foreign frames on the host's identifiers: SYNC 12"),
        "{text}"
    );
}

#[test]
fn report_and_replay_read_an_older_json_recording_as_they_read_a_new_cdr_one() {
    // Written by `record_synthetic --cycles 20` of a pamrig whose decoded topics were JSON.
    let old = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../record/tests/data/synthetic-json.mcap"
    );
    let dir = TempDir::new("old-json");
    let new = dir.0.join("new.mcap");
    let options = pamrig_record::RecordOptions::with_mode(pamrig_record::RecordMode::Lossless);
    assert_eq!(options.encoding, pamrig_record::Encoding::Cdr);
    let recorder = Recorder::create_with(&new, &run_metadata("15"), &options).unwrap();
    let mut rig = pamrig_record::synthetic::SyntheticRig::new(1_700_000_000_000_000_000);
    let h = recorder.handle();
    for _ in 0..20 {
        rig.record_cycle(&h);
    }
    drop(h);
    recorder.finish().unwrap();
    let new = new.to_str().unwrap();
    let report = |path: &str| {
        let (out, err, code) = pamrig(&["report", path, "--json", "--no-figures"]);
        assert_eq!(code, 0, "{path}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["truncated"], serde_json::Value::Null, "{path}");
        assert_eq!(v["samples"], 20, "{path}: {out}");
        v["l2_e_deg"].clone()
    };
    assert_eq!(report(old), report(new));
    let (old_lines, err, code) = pamrig(&["replay", old]);
    assert_eq!(code, 0, "{err}");
    let (new_lines, err, code) = pamrig(&["replay", new]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(old_lines.lines().count(), 143);
    assert_eq!(old_lines, new_lines);
}
