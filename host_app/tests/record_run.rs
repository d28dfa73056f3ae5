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
