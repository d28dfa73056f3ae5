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

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pamrig-node-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn keygen_sign_and_image_make_and_check_a_signed_image() {
    let dir = scratch("sign");
    let path = |name: &str| dir.join(name).to_str().unwrap().to_owned();
    let (ok, _, err) = pamrig(&["node", "keygen", "--out", &path("dev.key")]);
    assert!(ok, "{err}");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        let mode = std::fs::metadata(path("dev.key"))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o077, 0, "the secret key is its owner's alone");
    }
    let (ok, _, err) = pamrig(&["node", "keygen", "--out", &path("dev.key")]);
    assert!(!ok && err.contains("a key is never overwritten"), "{err}");
    assert!(pamrig(&["node", "keygen", "--out", &path("other.key")]).0);

    std::fs::write(path("payload.bin"), vec![0x5Au8; 3000]).unwrap();
    let sign = |payload: &str, out: &str| {
        pamrig(&[
            "node",
            "sign",
            "--key",
            &path("dev.key"),
            "--board",
            "sim",
            "--firmware-version",
            "0.2.0",
            "--build-id",
            "c0ffee",
            &path(payload),
            "--out",
            &path(out),
        ])
    };
    let (ok, out, err) = sign("payload.bin", "fw.pfw");
    assert!(ok, "{err}");
    assert!(
        out.contains("firmware 0.2.0 for the sim board, 3000 payload bytes, signed"),
        "{out}"
    );

    let (ok, out, err) = pamrig(&[
        "node",
        "image",
        &path("fw.pfw"),
        "--public-key",
        &path("dev.key.pub"),
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["board"], "sim");
    assert_eq!(v["firmware_version"], "0.2.0");
    assert_eq!(v["build_id"], "c0ffee00000000000000000000000000");
    assert_eq!(v["payload_bytes"], 3000);
    assert_eq!(v["signature"], "valid");

    // A board image's code starts on its vector table's boundary in the
    // slot: 448 bytes of 0xFF go in front of the binary.
    let (ok, out, err) = pamrig(&[
        "node",
        "sign",
        "--key",
        &path("dev.key"),
        "--board",
        "nucleo-g474",
        "--firmware-version",
        "0.2.0",
        &path("payload.bin"),
        "--out",
        &path("board.pfw"),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("3448 payload bytes"), "{out}");
    let board = std::fs::read(path("board.pfw")).unwrap();
    assert!(board[128..128 + 448].iter().all(|&b| b == 0xFF));
    assert_eq!(&board[128 + 448..], &vec![0x5Au8; 3000][..]);

    // Another key, a changed byte, a file that is no image: refused in words.
    let (ok, _, err) = pamrig(&[
        "node",
        "image",
        &path("fw.pfw"),
        "--public-key",
        &path("other.key.pub"),
    ]);
    assert!(
        !ok && err.contains("does not verify against the trusted public key"),
        "{err}"
    );
    let mut bytes = std::fs::read(path("fw.pfw")).unwrap();
    *bytes.last_mut().unwrap() ^= 1;
    std::fs::write(path("tampered.pfw"), &bytes).unwrap();
    let (ok, _, err) = pamrig(&[
        "node",
        "image",
        &path("tampered.pfw"),
        "--public-key",
        &path("dev.key.pub"),
    ]);
    assert!(!ok && err.contains("does not verify"), "{err}");
    let (ok, _, err) = pamrig(&["node", "image", &path("payload.bin")]);
    assert!(!ok && err.contains("not a pamrig firmware image"), "{err}");
    let (ok, _, err) = sign("fw.pfw", "twice.pfw");
    assert!(!ok && err.contains("already a pamrig image"), "{err}");
    std::fs::write(path("garbage.key"), "not hex\n").unwrap();
    let (ok, _, err) = pamrig(&[
        "node",
        "image",
        &path("fw.pfw"),
        "--public-key",
        &path("garbage.key"),
    ]);
    assert!(!ok && err.contains("not a public key"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn flash_updates_a_built_in_node_kept_in_a_storage_directory_and_refuses_in_words() {
    let dir = scratch("flash");
    let path = |name: &str| dir.join(name).to_str().unwrap().to_owned();
    assert!(pamrig(&["node", "keygen", "--out", &path("lab.key")]).0);
    assert!(pamrig(&["node", "keygen", "--out", &path("other.key")]).0);
    std::fs::write(path("payload.bin"), vec![0x33u8; 5000]).unwrap();
    let sign = |key: &str, board: &str, out: &str| {
        let (ok, _, err) = pamrig(&[
            "node",
            "sign",
            "--key",
            &path(key),
            "--board",
            board,
            "--firmware-version",
            "0.2.0",
            "--build-id",
            "0badc0de",
            &path("payload.bin"),
            "--out",
            &path(out),
        ]);
        assert!(ok, "{err}");
    };
    sign("lab.key", "sim", "v2.pfw");
    sign("other.key", "sim", "forged.pfw");
    sign("lab.key", "nucleo-g474", "board.pfw");
    let storage = path("storage");
    let flash = |file: &str, extra: &[&str]| {
        let mut args = vec![
            "node",
            "flash",
            "--node",
            "2",
            file,
            "--public-key",
            "",
            "--storage",
            &storage,
            "--trusted-key",
            "",
        ];
        let key = path("lab.key.pub");
        args[6] = &key;
        args[10] = &key;
        args.extend_from_slice(extra);
        pamrig(&args)
    };
    let (ok, _, err) = flash(&path("forged.pfw"), &[]);
    assert!(
        !ok && err.contains("refused before sending a byte"),
        "{err}"
    );
    let (ok, _, err) = flash(&path("board.pfw"), &[]);
    assert!(
        !ok && err.contains("the image is for the nucleo-g474 board, node 2 is a sim node"),
        "{err}"
    );
    let (ok, _, err) = flash(&path("payload.bin"), &[]);
    assert!(!ok && err.contains("not a pamrig firmware image"), "{err}");
    let (ok, out, err) = flash(&path("v2.pfw"), &[]);
    assert!(ok, "{err}");
    assert!(
        out.contains("node 2: firmware 0.1.0 -> 0.2.0 (software id 0x0BADC0DE)")
            && out.contains("the image is kept"),
        "{out}"
    );
    // Plain progress lines when stderr is no terminal.
    assert!(err.contains("flashing: 5128 of 5128 bytes (100%)"), "{err}");
    // The next command boots the rig from the same directory.
    let (ok, out, err) = pamrig(&["node", "get", "--node", "2", "100A", "--storage", &storage]);
    assert!(ok, "{err}");
    assert!(out.contains("0.2.0"), "{out}");
    let (ok, out, _) = pamrig(&["node", "get", "--node", "1", "100A", "--storage", &storage]);
    assert!(ok && out.contains("0.1.0"), "{out}");
}

#[test]
fn lss_scan_lists_the_built_in_rigs_waiting_nodes_and_assign_gives_an_id() {
    let (ok, out, err) = pamrig(&["node", "lss", "scan", "--json"]);
    assert!(ok, "{err}");
    let found: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(found.len(), 3, "{out}");
    let serials: Vec<u64> = found
        .iter()
        .map(|v| v["serial"].as_u64().unwrap())
        .collect();
    assert!(
        serials.windows(2).all(|w| w[0] < w[1]),
        "lowest first: {serials:?}"
    );
    for v in &found {
        assert_eq!(v["product_code"], 1);
        assert_eq!(v["revision"], u64::from(pamrig_protocol::PROTOCOL_VERSION));
    }
    let serial = found[1]["serial_hex"].as_str().unwrap();
    let (ok, out, err) = pamrig(&["node", "lss", "assign", "--serial", serial, "--id", "7"]);
    assert!(ok, "{err}");
    assert!(
        out.contains(&format!("serial {serial}: node id 7 stored")),
        "{out}"
    );
    assert!(out.contains("node 7 booted"), "{out}");
    assert!(out.contains("built-in rig"), "{out}");
    // Refused in words.
    for (args, words) in [
        (["--serial", serial, "--id", "17"], "out of range"),
        (
            ["--serial", "0x1", "--id", "4"],
            "no node answers to serial 0x00000001",
        ),
        (["--serial", "banana", "--id", "4"], "is not a serial"),
    ] {
        let (ok, _, err) = pamrig(&[&["node", "lss", "assign"][..], &args[..]].concat());
        assert!(!ok, "{args:?}");
        assert!(err.contains(words), "{args:?}: {err}");
    }
}
