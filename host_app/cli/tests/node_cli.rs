//! `pamrig node` on the built-in rig: names and indexes, units, JSON,
//! refusals in the GUI's words, and a plain note that the built-in rig
//! forgets a change when the command ends.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

fn pamrig(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_pamrig"))
        .args(args)
        .output()
        .expect("run pamrig");
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

#[test]
fn get_by_name_and_by_index_print_the_value_with_its_unit() {
    let (ok, by_name, _) = pamrig(&["node", "get", "--node", "2", "pressure_loop.k3"]);
    assert!(ok);
    assert_eq!(by_name, "2000:1 pressure_loop.k3 = 5 1/s\n");
    let (ok, by_index, _) = pamrig(&["node", "get", "--node", "2", "2000:1"]);
    assert!(ok);
    assert_eq!(by_index, by_name);
}

#[test]
fn set_writes_and_reads_back_and_json_carries_name_value_and_unit() {
    let (ok, out, err) = pamrig(&[
        "node",
        "set",
        "--node",
        "3",
        "pressure_loop.k3",
        "6",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["name"], "pressure_loop.k3");
    assert_eq!(v["value"], 6.0);
    assert_eq!(v["unit"], "1/s");
    assert_eq!(v["index"], "0x2000");
}

#[test]
fn refusals_name_the_limit_as_the_gui_does() {
    let (ok, _, err) = pamrig(&["node", "set", "--node", "1", "pressure_loop.k3", "1000"]);
    assert!(!ok);
    assert!(
        err.contains("pressure_loop.k3: 1000 is above the largest value 100 1/s"),
        "{err}"
    );
    let (ok, _, err) = pamrig(&["node", "set", "--node", "1", "live.pressure", "1"]);
    assert!(!ok);
    assert!(
        err.contains("live.pressure") && err.contains("read"),
        "{err}"
    );
    let (ok, _, err) = pamrig(&["node", "get", "--node", "1", "no.such.entry"]);
    assert!(!ok);
    assert!(err.contains("neither an entry's name"), "{err}");
}

#[test]
fn the_built_in_rig_says_a_change_ends_with_the_command() {
    let (ok, out, err) = pamrig(&["node", "set", "--node", "2", "pressure_loop.k3", "6"]);
    assert!(ok, "{err}");
    assert!(out.contains("ends with this command"), "{out}");
    let (ok, out, err) = pamrig(&["node", "save", "--node", "2"]);
    assert!(ok, "{err}");
    assert!(
        out.contains("stored") && out.contains("ends with this command"),
        "{out}"
    );
    let (ok, out, _) = pamrig(&["node", "save", "--node", "2", "--json"]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["lasts"], "this command");
}

#[test]
fn info_lists_every_entry() {
    let (ok, out, _) = pamrig(&["node", "info", "--node", "1"]);
    assert!(ok);
    assert_eq!(out.lines().count(), pamrig_protocol::od::DICTIONARY.len());
    assert!(out.contains("1008:0 device_name = \"pamrig muscle driver node\""));
}

#[test]
fn list_shows_who_is_on_the_bus() {
    let (ok, out, err) = pamrig(&["node", "list"]);
    assert!(ok, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 4, "{out}");
    assert!(lines[0].starts_with("node name"), "{out}");
    for (line, id) in lines[1..].iter().zip(["1", "2", "3"]) {
        let cells: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(cells[0], id, "{line}");
        assert!(line.contains("pamrig muscle driver node"), "{line}");
        assert!(line.contains("pre-operational"), "{line}");
        assert!(line.ends_with("0x00"), "{line}");
    }

    let (ok, out, err) = pamrig(&["node", "list", "--json"]);
    assert!(ok, "{err}");
    let nodes: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(nodes.len(), 3);
    for (v, id) in nodes.iter().zip(1..) {
        assert_eq!(v["node"], id);
        assert_eq!(v["nmt"], "pre-operational");
        assert_eq!(v["boot_ups"], 1);
        assert_eq!(v["software_version"], env!("CARGO_PKG_VERSION"));
        assert_eq!(v["identity.product_code"], 1);
        let age = v["heartbeat_age_s"].as_f64().unwrap();
        assert!((0.0..0.3).contains(&age), "{v}");
    }

    let (ok, _, err) = pamrig(&["node", "list", "--listen-s", "1e9"]);
    assert!(!ok);
    assert!(err.contains("--listen-s must be 0 to 60 s"), "{err}");
}
