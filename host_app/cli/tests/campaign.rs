//! `pamrig campaign`, as separate processes: the summary does not depend on
//! the number of jobs or on the shards it was run in; bad spread files and
//! foreign, overlapping or missing shards are refused by name; a run that
//! faults is a result; Ctrl-C keeps what finished.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use pamrig_sim::PlantFile;
use pamrig_sim::spread::{DEFAULT_SPREAD_TOML, SpreadFile};

fn pamrig(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pamrig"))
        .args(args)
        .output()
        .expect("pamrig runs")
}

fn ok(args: &[&str]) -> Output {
    let out = pamrig(args);
    assert!(
        out.status.success(),
        "pamrig {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn refused(args: &[&str]) -> String {
    let out = pamrig(args);
    assert!(!out.status.success(), "pamrig {args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pamrig-campaign-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Short runs: 3 s of the paper's sine after exactly 0.5 s of hold.
const SHORT: [&str; 6] = [
    "--duration-s",
    "3",
    "--settle-s",
    "0.5",
    "--settle-tolerance-deg",
    "0",
];

fn campaign(plants: &str, seed: &str, out: &Path, extra: &[&str]) -> Output {
    let out = out.to_str().unwrap();
    let mut args = vec!["campaign", "--plants", plants, "--seed", seed, "--out", out];
    args.extend(SHORT);
    args.extend(extra);
    ok(&args)
}

#[test]
fn twenty_plants_give_one_summary_with_one_job_two_jobs_and_two_shards_merged() {
    let root = scratch("twenty");
    let (one, two) = (root.join("one"), root.join("two"));
    let (s0, s1, merged) = (root.join("s0"), root.join("s1"), root.join("merged"));
    campaign("20", "11", &one, &["--jobs", "1", "--no-figures"]);
    let printed = campaign("20", "11", &two, &["--jobs", "2", "--json"]);
    campaign("20", "11", &s0, &["--jobs", "2", "--shard", "0/2"]);
    campaign("20", "11", &s1, &["--jobs", "2", "--shard", "1/2"]);
    assert!(
        !s0.join("summary.json").exists(),
        "a shard alone has no summary"
    );
    ok(&[
        "campaign",
        "merge",
        s1.to_str().unwrap(),
        s0.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
        "--no-figures",
    ]);

    let summary = read(&one.join("summary.json"));
    assert_eq!(summary, read(&two.join("summary.json")), "--jobs 2");
    assert_eq!(summary, read(&merged.join("summary.json")), "merged shards");
    assert_eq!(
        summary,
        String::from_utf8(printed.stdout).unwrap(),
        "--json"
    );
    let results = read(&one.join("results.jsonl"));
    assert_eq!(results, read(&two.join("results.jsonl")));
    assert_eq!(results, read(&merged.join("results.jsonl")));
    assert_eq!(results.lines().count(), 40);

    // The throughput, from the runs' simulated time: 40 runs of 3.5 s.
    let stderr = String::from_utf8_lossy(&printed.stderr);
    assert!(
        stderr.contains("throughput: 140 simulated s in "),
        "{stderr}"
    );
    assert!(stderr.contains("× real time, "), "{stderr}");

    // A second merge into the same folder is refused, and --force replaces it.
    let merge_again = |force: bool| {
        let mut args = vec![
            "campaign",
            "merge",
            s0.to_str().unwrap(),
            s1.to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
            "--no-figures",
        ];
        if force {
            args.push("--force");
        }
        pamrig(&args)
    };
    let again = merge_again(false);
    assert!(!again.status.success());
    let e = String::from_utf8_lossy(&again.stderr);
    assert!(
        e.contains("already holds a campaign (campaign.json)") && e.contains("--force"),
        "{e}"
    );
    assert_eq!(
        summary,
        read(&merged.join("summary.json")),
        "kept as it was"
    );
    assert!(merge_again(true).status.success());
    assert_eq!(summary, read(&merged.join("summary.json")), "--force");

    // The summary is of real runs: every plant completed under both
    // controllers, the plants differ, and so do the controllers.
    let v: serde_json::Value = serde_json::from_str(&summary).unwrap();
    assert_eq!(v["identity"]["plants"], 20);
    assert_eq!(v["identity"]["seed"], 11);
    for c in ["diarc", "darc"] {
        let s = &v["controllers"][c];
        assert_eq!(s["runs"], 20, "{c}");
        assert_eq!(s["completed"], 20, "{c}");
        let l2 = &s["indexes"]["l2_e_deg_y"];
        let (median, worst) = (
            l2["median"].as_f64().unwrap(),
            l2["worst"].as_f64().unwrap(),
        );
        assert!(0.0 < median && median < worst && worst < 5.0, "{c}: {l2}");
        assert!(l2["worst_k"].as_u64().unwrap() < 20);
    }
    assert_ne!(
        v["controllers"]["diarc"]["indexes"],
        v["controllers"]["darc"]["indexes"]
    );
    for figure in [
        "distributions",
        "l2_e_deg_y_vs_parameters",
        "e_m_deg_y_vs_parameters",
    ] {
        for ext in ["png", "svg"] {
            let path = two.join(format!("{figure}.{ext}"));
            assert!(std::fs::metadata(&path).unwrap().len() > 1000, "{path:?}");
        }
    }

    // A shard twice, or one missing, is refused by name.
    let again = root.join("again");
    let e = refused(&[
        "campaign",
        "merge",
        s0.to_str().unwrap(),
        s0.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(e.contains("plant 0 under darc is in both"), "{e}");
    let e = refused(&[
        "campaign",
        "merge",
        s0.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(e.contains("20 runs are in no shard, first plant 10"), "{e}");
    let e = refused(&[
        "campaign",
        "merge",
        s0.to_str().unwrap(),
        s1.to_str().unwrap(),
        "--out",
        s1.to_str().unwrap(),
    ]);
    assert!(e.contains("is one of the shards"), "{e}");
    // A folder that already holds results is not overwritten.
    let e = refused(&[
        "campaign",
        "--plants",
        "20",
        "--seed",
        "11",
        "--out",
        one.to_str().unwrap(),
    ]);
    assert!(e.contains("already holds a campaign's results"), "{e}");
}

#[test]
fn shards_of_another_campaign_are_refused_naming_what_differs() {
    let root = scratch("foreign");
    let tiny = ["--controllers", "diarc", "--no-figures", "--jobs", "1"];
    let a = root.join("a");
    campaign("2", "1", &a, &[&tiny[..], &["--shard", "0/2"]].concat());
    let merge = |other: &Path| {
        refused(&[
            "campaign",
            "merge",
            a.to_str().unwrap(),
            other.to_str().unwrap(),
            "--out",
            root.join("m").to_str().unwrap(),
        ])
    };
    let seed = root.join("seed");
    campaign("2", "2", &seed, &[&tiny[..], &["--shard", "1/2"]].concat());
    let e = merge(&seed);
    assert!(e.contains("seed is 2 there, 1 in"), "{e}");

    let spread_file = root.join("spread.toml");
    std::fs::write(
        &spread_file,
        DEFAULT_SPREAD_TOML.replace("mass_kg = [6.4, 9.6]", "mass_kg = [6.0, 10.0]"),
    )
    .unwrap();
    let spread = root.join("spread");
    campaign(
        "2",
        "1",
        &spread,
        &[
            &tiny[..],
            &["--shard", "1/2", "--spread", spread_file.to_str().unwrap()],
        ]
        .concat(),
    );
    let e = merge(&spread);
    assert!(e.contains("spread_hash is"), "{e}");

    let longer = root.join("longer");
    let mut args = vec![
        "campaign",
        "--plants",
        "2",
        "--seed",
        "1",
        "--out",
        longer.to_str().unwrap(),
        "--duration-s",
        "4",
        "--settle-s",
        "0.5",
        "--settle-tolerance-deg",
        "0",
        "--shard",
        "1/2",
    ];
    args.extend(tiny);
    ok(&args);
    let e = merge(&longer);
    assert!(e.contains("duration_s is 4.0 there, 3.0 in"), "{e}");
}

#[test]
fn bad_spread_files_are_refused_by_name_before_anything_runs() {
    let root = scratch("spread");
    for (name, text, expected) in [
        (
            "reversed",
            DEFAULT_SPREAD_TOML.replace("coulomb_n = [15.0, 45.0]", "coulomb_n = [45.0, 15.0]"),
            "friction.coulomb_n = [45, 15]: the low end 45 is above the high end 15",
        ),
        (
            "outside",
            DEFAULT_SPREAD_TOML.replace("flow_gain = [0.85, 1.15]", "flow_gain = [0.85, 1.9]"),
            "errors.flow_gain = [0.85, 1.9]: must lie in [0.5, 1.5]",
        ),
        (
            "unknown",
            DEFAULT_SPREAD_TOML.replace("[friction]", "[friction]\nstiction_n = [0.0, 1.0]"),
            "unknown field `stiction_n`",
        ),
        (
            "missing",
            DEFAULT_SPREAD_TOML.replace("com_height_m = [0.024, 0.036]", ""),
            "missing field `com_height_m`",
        ),
    ] {
        let file = root.join(format!("{name}.toml"));
        std::fs::write(&file, &text).unwrap();
        let out = root.join(name);
        let e = refused(&[
            "campaign",
            "--plants",
            "2",
            "--seed",
            "1",
            "--spread",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(e.contains(expected), "{name}: {e}");
        assert!(e.contains(file.to_str().unwrap()), "{name}: {e}");
        assert!(!out.join("results.jsonl").exists(), "{name}: something ran");
    }
    let e = refused(&[
        "campaign", "--plants", "2", "--seed", "1", "--out", "x", "--shard", "2/2",
    ]);
    assert!(e.contains("shard 2/2"), "{e}");
    let e = refused(&["campaign", "--plants", "2", "--out", "x"]);
    assert!(e.contains("--seed"), "{e}");
}

#[test]
fn a_plant_whose_run_faults_is_a_result_with_its_fault() {
    let root = scratch("fault");
    let mut base = PlantFile::ideal_plant().unwrap();
    // Node 2 falls silent 1 s into the trajectory (boot, then the 0.5 s hold).
    base.faults.push(pamrig_sim::faults::FaultSpec::SilentNode {
        node: 2,
        start_s: 2.5,
        end_s: 3.5,
    });
    let base_file = root.join("base.toml");
    std::fs::write(&base_file, base.to_toml().unwrap()).unwrap();
    let out = root.join("out");
    campaign(
        "2",
        "5",
        &out,
        &[
            "--controllers",
            "diarc",
            "--base",
            base_file.to_str().unwrap(),
            "--no-figures",
        ],
    );
    let lines = read(&out.join("results.jsonl"));
    let results: Vec<serde_json::Value> = lines
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(results.len(), 2);
    for (k, r) in results.iter().enumerate() {
        assert_eq!(r["k"], k as u64);
        assert!(r["aborted"].is_string(), "{r}");
        let faults = r["faults"].as_array().unwrap();
        assert!(
            faults
                .iter()
                .any(|f| f["fault"].as_str().unwrap().contains("node 2")),
            "{r}"
        );
        assert_eq!(r["drawn"].as_object().unwrap().len(), 26, "{r}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    let diarc = &summary["controllers"]["diarc"];
    assert_eq!(diarc["completed"], 0);
    assert_eq!(diarc["aborted_k"], serde_json::json!([0, 1]));
    assert_eq!(diarc["faulted_k"], serde_json::json!([0, 1]));
}

#[test]
fn only_k_writes_the_plant_the_campaign_draws_for_k() {
    let spread = SpreadFile::default_spread().unwrap();
    let base = PlantFile::ideal_plant().unwrap();
    for k in 0..8u64 {
        let out = ok(&[
            "campaign",
            "--plants",
            "8",
            "--seed",
            "9",
            "--only",
            &k.to_string(),
        ]);
        let text = String::from_utf8(out.stdout).unwrap();
        let written = PlantFile::from_toml(&text, "stdout").unwrap();
        assert_eq!(
            written,
            spread.draw(&base, 9, k).unwrap().plant,
            "plant {k}"
        );
        assert_eq!(written.nominal, base.nominal);
        assert_ne!(written.truth, base.truth);
    }
    let e = refused(&["campaign", "--plants", "8", "--seed", "9", "--only", "8"]);
    assert!(e.contains("--only 8"), "{e}");
}

#[test]
fn ctrl_c_stops_the_campaign_keeps_what_finished_and_prints_and_writes_the_summary_so_far() {
    let root = scratch("sigint");
    let out = root.join("out");
    let child = Command::new(env!("CARGO_BIN_EXE_pamrig"))
        .args([
            "campaign",
            "--plants",
            "40",
            "--seed",
            "3",
            "--jobs",
            "1",
            "--controllers",
            "diarc",
            "--no-figures",
            "--out",
            out.to_str().unwrap(),
        ])
        .args(SHORT)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let results = out.join("results.jsonl");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while std::fs::read_to_string(&results).map_or(0, |t| t.lines().count()) < 1 {
        assert!(std::time::Instant::now() < deadline, "no run finished");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("stopped on request"), "{stderr}");
    let kept = read(&results);
    let n = kept.lines().count();
    assert!((1..40).contains(&n), "{n} runs kept");
    let ks: Vec<u64> = kept
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["k"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert!(
        ks.windows(2).all(|w| w[0] < w[1]),
        "sorted, each once: {ks:?}"
    );
    let file: serde_json::Value = serde_json::from_str(&read(&out.join("campaign.json"))).unwrap();
    assert_eq!(file["complete"], false);
    // The summary of the runs kept, marked incomplete, printed and written.
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("INCOMPLETE"), "{stdout}");
    assert!(
        stdout.contains(&format!("diarc: {n} runs, ")),
        "{n} runs kept: {stdout}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(summary["complete"], false);
    assert_eq!(summary["controllers"]["diarc"]["runs"], n as u64);
}
