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
