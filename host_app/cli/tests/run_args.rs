//! `pamrig run`'s arguments as a person types them: negative numbers reach
//! the range checks, and every refusal names the flag to change.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

/// Runs `pamrig run ARGS` and returns (success, stderr).
fn run(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_pamrig"))
        .arg("run")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn negative_numbers_reach_the_range_check_and_errors_name_the_flag() {
    for (args, says) in [
        (
            &["--duration-s", "-1"][..],
            "--duration-s must be positive, got -1",
        ),
        (
            &["--settle-s", "-2"][..],
            "--settle-s must be zero or positive, got -2",
        ),
        (&["--period-s", "0"][..], "--period-s must be > 0, got 0"),
        (
            &["--period-s", "-15"][..],
            "--period-s must be > 0, got -15",
        ),
        (
            &["--trajectory", "step", "--step-duration-s", "0"][..],
            "--step-duration-s must be > 0, got 0",
        ),
        (&["--amp-deg", "-3"][..], "--amp-deg takes two values X,Y"),
        (
            &["--supply-mpa", "-1"][..],
            "--supply-mpa must be in (0, 1], got -1",
        ),
        (
            &["--sync-period-ms", "-2"][..],
            "--sync-period-ms must be in [0.5, 100], got -2",
        ),
    ] {
        let (ok, stderr) = run(args);
        assert!(!ok, "{args:?} ran");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(
            !stderr.contains("unexpected argument"),
            "{args:?}: {stderr}"
        );
        assert!(!stderr.contains("trajectory."), "{args:?}: {stderr}");
    }
}

#[test]
fn a_negative_amplitude_runs_and_a_slow_step_is_set_by_its_flag() {
    let (ok, stderr) = run(&[
        "--amp-deg",
        "-3,5",
        "--duration-s",
        "0.5",
        "--settle-s",
        "0.2",
    ]);
    assert!(ok, "{stderr}");
    // 11° in the default 3 s is too fast for the valves; the refusal says
    // how long the step must take, and --step-duration-s gives it that.
    let (ok, stderr) = run(&[
        "--trajectory",
        "step",
        "--amp-deg",
        "11,11",
        "--duration-s",
        "1",
    ]);
    assert!(
        !ok && stderr.contains("the duration must be at least"),
        "{stderr}"
    );
    let (ok, stderr) = run(&[
        "--trajectory",
        "step",
        "--amp-deg",
        "11,11",
        "--step-duration-s",
        "6",
        "--duration-s",
        "0.5",
        "--settle-s",
        "0.2",
    ]);
    assert!(ok, "{stderr}");
}

#[test]
fn a_cause_is_printed_once() {
    let out = Command::new(env!("CARGO_BIN_EXE_pamrig"))
        .args(["report", "no-such-recording.mcap"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert_eq!(
        stderr.matches("No such file or directory").count(),
        1,
        "{stderr}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_pamrig"))
        .args(["run", "--plant", "no-such-plant.toml"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("no-such-plant.toml"), "{stderr}");
    assert_eq!(
        stderr.matches("No such file or directory").count(),
        1,
        "{stderr}"
    );
}

#[test]
fn a_supply_too_low_for_the_postures_is_warned_of_and_the_pressures_are_the_experiments() {
    let json = |args: &[&str]| -> serde_json::Value {
        let out = Command::new(env!("CARGO_BIN_EXE_pamrig"))
            .args(["run", "--json", "--duration-s", "2", "--settle-max-s", "3"])
            .args(args)
            .output()
            .unwrap();
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let low = json(&["--supply-mpa", "0.1"]);
    let warnings = low["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 1, "{low}");
    assert!(
        warnings[0]
            .as_str()
            .unwrap()
            .starts_with("the supply of 100 kPa cannot hold this reference"),
        "{warnings:?}"
    );
    let normal = json(&[]);
    assert_eq!(
        normal["warnings"].as_array().map(Vec::len),
        Some(0),
        "{normal}"
    );
    // The boot pressure (200 kPa in the plant file) is not the experiment's.
    let (all, run) = (
        normal["max_pressure_pa"].as_f64().unwrap(),
        normal["max_pressure_trajectory_pa"].as_f64().unwrap(),
    );
    assert!(run > 0.0 && run <= all, "{run} {all}");
    // On the built-in rig the duty the valves applied is reported beside
    // the command's: each PWM period's, so it differs from the command.
    let applied = normal["c_u_applied"].as_array().unwrap();
    let command = normal["c_u"].as_array().unwrap();
    assert_eq!(applied.len(), 3, "{normal}");
    assert!(
        applied
            .iter()
            .all(|c| c.as_f64().is_some_and(|c| c.is_finite() && c > 0.0)),
        "{applied:?}"
    );
    assert_ne!(applied, command, "{normal}");
    assert!(
        normal["l2_u_applied"][0].as_f64().unwrap() > 0.0,
        "{normal}"
    );
}
