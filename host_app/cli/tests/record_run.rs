//! `pamrig run --log` records the run; `pamrig report` on the file prints the run's indexes.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

fn pamrig(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_pamrig"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "pamrig {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn the_report_of_a_recorded_run_prints_the_runs_indexes() {
    let dir = std::env::temp_dir().join(format!("pamrig-record-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("run.mcap");
    let file_s = file.to_str().unwrap();
    let run = pamrig(&[
        "run",
        "--duration-s",
        "2",
        "--settle-s",
        "0.5",
        "--json",
        "--log",
        file_s,
    ]);
    let ran: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    // "N frames sent and received, M recorded (K messages dropped)"
    let stderr = String::from_utf8_lossy(&run.stderr);
    let line = stderr
        .lines()
        .find(|l| l.contains("frames sent and received"))
        .unwrap_or_else(|| panic!("{stderr}"));
    let numbers: Vec<u64> = line
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|w| w.parse().ok())
        .collect();
    assert_eq!(numbers[0], numbers[1], "{line}");
    assert_eq!(numbers[2], 0, "{line}");
    assert!(numbers[0] > 1000 * 7, "{line}");

    let report = pamrig(&["report", file_s, "--json", "--no-figures"]);
    let reported: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    for key in [
        "controller",
        "l2_e_deg",
        "e_m_deg",
        "e_f_deg",
        "l2_u",
        "c_u",
    ] {
        assert_eq!(reported[key], ran[key], "{key}");
    }
    assert_eq!(reported["messages"]["can_raw"].as_u64(), Some(numbers[0]));
    assert!(reported["truncated"].is_null());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_json_counts_foreign_frames_and_faults_and_stop_ends_the_run() {
    let dir = std::env::temp_dir().join(format!("pamrig-foreign-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut plant = pamrig_sim::PlantFile::ideal_plant().unwrap();
    plant
        .faults
        .push(pamrig_sim::faults::FaultSpec::RandomFrames {
            at_s: 0.4,
            count: 3000,
        });
    let plant_path = dir.join("storm.toml");
    std::fs::write(&plant_path, toml::to_string(&plant).unwrap()).unwrap();
    let plant_s = plant_path.to_str().unwrap();
    let args = [
        "run",
        "--duration-s",
        "1",
        "--settle-s",
        "0.2",
        "--settle-tolerance-deg",
        "0",
        "--json",
        "--plant",
        plant_s,
    ];
    let warn = pamrig(&args);
    let v: serde_json::Value = serde_json::from_slice(&warn.stdout).unwrap();
    let foreign = v["foreign_frames"].as_u64().unwrap();
    assert!(foreign > 0, "{v}");
    let by_id: u64 = v["foreign_by_id"]
        .as_object()
        .unwrap()
        .values()
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert_eq!(by_id, foreign, "{v}");
    let faults = v["faults"].as_array().unwrap();
    assert!(!faults.is_empty(), "{v}");
    for f in faults {
        let mut keys: Vec<&str> = f.as_object().unwrap().keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["count", "fault", "first_s", "last_s"], "{f}");
        assert!(f["first_s"].as_f64().unwrap() <= f["last_s"].as_f64().unwrap());
    }

    let mut stop_args = args.to_vec();
    stop_args.extend(["--foreign-frames", "stop"]);
    let stop = Command::new(env!("CARGO_BIN_EXE_pamrig"))
        .args(&stop_args)
        .output()
        .unwrap();
    assert_eq!(stop.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&stop.stdout).unwrap();
    assert!(
        v["faults"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f["fault"].as_str().unwrap().contains("foreign transmitter")),
        "{v}"
    );
}

/// The numbers of "N frames sent and received, M recorded (K messages dropped)".
fn recorded_counts(stderr: &[u8]) -> [u64; 3] {
    let stderr = String::from_utf8_lossy(stderr);
    let line = stderr
        .lines()
        .find(|l| l.contains("frames sent and received"))
        .unwrap_or_else(|| panic!("{stderr}"));
    let numbers: Vec<u64> = line
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|w| w.parse().ok())
        .collect();
    numbers
        .try_into()
        .unwrap_or_else(|n| panic!("{line}: {n:?}"))
}

/// Ten minutes of the lockstep rig produce about 3 million messages, far more than the
/// recorder's queue holds: the run waits for the writer instead of dropping.
#[test]
fn a_ten_minute_lockstep_run_records_every_message_and_its_report_has_the_runs_indexes() {
    let dir = std::env::temp_dir().join(format!("pamrig-record-600-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("run.mcap");
    let file_s = file.to_str().unwrap();
    let run = pamrig(&[
        "run",
        "--duration-s",
        "600",
        "--settle-s",
        "1",
        "--settle-tolerance-deg",
        "0",
        "--json",
        "--log",
        file_s,
    ]);
    let ran: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let [frames, recorded, dropped] = recorded_counts(&run.stderr);
    assert_eq!(dropped, 0);
    assert_eq!(frames, recorded);
    // 7 frames per 2 ms cycle at least.
    assert!(frames > 7 * 300_000, "{frames}");

    let report = pamrig(&["report", file_s, "--json", "--no-figures"]);
    let reported: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    assert_eq!(reported["recorder_mode"], "lossless");
    assert!(reported["truncated"].is_null());
    assert_eq!(reported["counted_without_nodes"], 0);
    for (topic, count) in reported["dropped"].as_object().unwrap() {
        assert_eq!(count, 0, "dropped on {topic}");
    }
    let messages = &reported["messages"];
    assert_eq!(messages["can_raw"].as_u64(), Some(frames));
    // One of each decoded topic per cycle of the settle and the run (1 s + 600 s at 2 ms).
    for topic in ["posture", "nodes", "estimates"] {
        assert_eq!(messages[topic].as_u64(), Some(300_500), "{topic}");
    }
    // serde_json prints the shortest text that reads back as the same f64: equal text is
    // equal bits.
    for key in ["l2_e_deg", "e_m_deg", "e_f_deg", "l2_u", "c_u"] {
        assert_eq!(reported[key].to_string(), ran[key].to_string(), "{key}");
        assert!(ran[key].is_array(), "{key}: {}", ran[key]);
    }
    assert_eq!(reported["controller"], ran["controller"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A hold longer than its shortest length (the settle waits for the error
/// to come within a tolerance) draws at negative, rising times, not as a
/// line at t = 0; a file cut before the trajectory's start is refused, not
/// reported as perfect tracking.
#[test]
fn the_report_times_the_settle_and_refuses_a_file_with_nothing_counted() {
    let dir = std::env::temp_dir().join(format!("pamrig-record-settle-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("run.mcap");
    let file_s = file.to_str().unwrap();
    let plant =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sim/plants/ideal.toml");
    pamrig(&[
        "run",
        "--plant",
        plant.to_str().unwrap(),
        "--duration-s",
        "1",
        "--settle-s",
        "0.2",
        "--settle-tolerance-deg",
        "0.0001",
        "--settle-max-s",
        "1",
        "--log",
        file_s,
    ]);
    let report = pamrig(&["report", file_s, "--json", "--no-figures"]);
    let reported: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    let settle_s = reported["settle_s"].as_f64().unwrap();
    assert!((0.2..=1.0 + 1e-9).contains(&settle_s), "{settle_s}");
    let text = pamrig(&["report", file_s, "--no-figures"]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("settle: ") && text.contains("--with-settle"),
        "{text}"
    );
    let figures = dir.join("figures");
    let fig_s = figures.to_str().unwrap();
    pamrig(&["report", file_s, "--with-settle", "--out", fig_s]);
    assert!(figures.join("tracking.png").exists());

    // The first 16 KiB: the run's metadata (about 7 KB with the plant file)
    // and the boot at most.
    let bytes = std::fs::read(&file).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len().min(16384)]).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_pamrig"))
        .args(["report", cut.to_str().unwrap(), "--no-figures"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("no counted cycle"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_uncompressed_recording_reports_the_same_run_and_is_larger() {
    let dir = std::env::temp_dir().join(format!("pamrig-record-none-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let record = |name: &str, compression: &str| {
        let file = dir.join(name);
        let file_s = file.to_str().unwrap().to_owned();
        pamrig(&[
            "run",
            "--duration-s",
            "1",
            "--settle-s",
            "0.5",
            "--json",
            "--log",
            &file_s,
            "--log-compression",
            compression,
        ]);
        let report = pamrig(&["report", &file_s, "--json", "--no-figures"]);
        let reported: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
        (reported, std::fs::metadata(&file).unwrap().len())
    };
    let (zstd, zstd_len) = record("zstd.mcap", "zstd");
    let (none, none_len) = record("none.mcap", "none");
    assert_eq!(zstd["l2_e_deg"], none["l2_e_deg"]);
    assert_eq!(zstd["l2_u"], none["l2_u"]);
    assert!(none_len > zstd_len * 3 / 2, "{none_len} vs {zstd_len}");
    std::fs::remove_dir_all(&dir).unwrap();
}
