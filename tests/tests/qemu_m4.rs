//! The node logic on an emulated Cortex-M4 (QEMU mps2-an386) against the host build, event by event.
//!
//! `node_fw/qemu-m4` replays `node1.pni` (node 1's inputs from a closed
//! loop of the simulated rig) on the MCU target; the host build replays
//! the same bytes. The ignored test needs `qemu-system-arm` and the target
//! binary (`cargo build --release --locked` in `node_fw/qemu-m4`); `.ci/run`
//! runs it. The others check the recording and that the comparison fails
//! when one input or one output changes.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::print_stdout
)]

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use pamrig_node_fw::replay::{Encoder, Recording};
use pamrig_tests::replay_compare::{TargetRun, compare, host_lines};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn recording() -> Vec<u8> {
    std::fs::read(format!("{ROOT}/node_fw/qemu-m4/node1.pni")).unwrap()
}

/// The recording with one pass's pressure reading moved up by one ulp.
fn with_one_reading_perturbed(bytes: &[u8], pass_index: usize) -> Vec<u8> {
    let rec = Recording::parse(bytes).unwrap();
    let mut out = Vec::new();
    let mut w = |b: &[u8]| out.extend_from_slice(b);
    let mut enc = Encoder::start(rec.config(), &mut w);
    let mut done = false;
    for (i, pass) in rec.passes().enumerate() {
        let mut pass = pass.unwrap();
        if i >= pass_index
            && !done
            && let Some((Ok(p), _)) = &mut pass.readings
        {
            *p = f32::from_bits(p.to_bits() + 1);
            done = true;
        }
        enc.pass(&pass, &mut w).unwrap();
    }
    assert!(done, "no reading at or after pass {pass_index}");
    out
}

#[test]
fn the_recording_boots_starts_and_drives_both_valves_in_the_host_replay() {
    let lines = host_lines(&recording()).unwrap();
    let count = |prefix: &str| lines.iter().filter(|l| l.starts_with(prefix)).count();
    // The boot-up heartbeat, then operational heartbeats (0x05) once started.
    assert!(lines.iter().any(|l| l.starts_with("F 0 701 d 00")));
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("F ") && l.contains(" 701 d 05"))
    );
    // A sample (0x181) for each SYNC once operational; a tick a millisecond.
    assert!(count("F ") > 1000, "{} frames", count("F "));
    assert!(count("D ") >= 2500, "{} ticks", count("D "));
    // The PWM switches both valves.
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("V ") && l.ends_with(" 1 0"))
    );
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("V ") && l.ends_with(" 0 1"))
    );
    assert!(count("V ") > 20, "{} valve changes", count("V "));
    assert_eq!(compare(&lines, &lines), Ok(lines.len()));
}

#[test]
fn one_ulp_on_one_pressure_reading_fails_the_comparison() {
    let bytes = recording();
    let reference = host_lines(&bytes).unwrap();
    let perturbed = host_lines(&with_one_reading_perturbed(&bytes, 1500)).unwrap();
    let mismatch = compare(&reference, &perturbed).unwrap_err();
    assert!(mismatch.what.contains("ulp"), "{mismatch}");
}

#[test]
fn one_changed_output_event_fails_the_comparison() {
    let reference = host_lines(&recording()).unwrap();
    let frame = reference.iter().rposition(|l| l.starts_with("F ")).unwrap();
    let valve = reference.iter().position(|l| l.starts_with("V 1")).unwrap();
    type Change = fn(&str) -> String;
    let cases: [(usize, Change, &str); 3] = [
        (frame, |l| format!("{}0", &l[..l.len() - 1]), "payload"),
        (
            valve,
            |l| {
                let mut p: Vec<String> = l.split(' ').map(str::to_owned).collect();
                p[1] = (p[1].parse::<u64>().unwrap() + 1).to_string();
                p.join(" ")
            },
            "time",
        ),
        (frame, |_| "V 0 0 0".to_owned(), "kinds"),
    ];
    for (index, change, what) in cases {
        let mut target = reference.clone();
        target[index] = change(&target[index]);
        if target[index] == reference[index] {
            target[index].push('1');
        }
        let mismatch = compare(&reference, &target).unwrap_err();
        assert_eq!(mismatch.index, index);
        assert!(mismatch.what.contains(what), "{mismatch}");
    }
    let mut short = reference.clone();
    short.pop();
    assert!(compare(&reference, &short).is_err());
}

/// Runs the target binary on QEMU; its standard output.
fn run_qemu(elf: &str) -> String {
    let mut child = Command::new("qemu-system-arm")
        .args(["-M", "mps2-an386", "-nographic", "-icount", "shift=0"])
        .args([
            "-semihosting-config",
            "enable=on,target=native",
            "-kernel",
            elf,
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .expect("qemu-system-arm (Debian: apt-get install qemu-system-arm)");
    let mut stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).map(|_| s)
    });
    let deadline = Instant::now() + Duration::from_secs(120);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("QEMU did not exit within 120 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let output = reader.join().unwrap().unwrap();
    assert!(status.success(), "QEMU exited with {status}:\n{output}");
    output
}

#[test]
#[ignore = "needs qemu-system-arm and the node_fw/qemu-m4 binary"]
fn the_emulated_cortex_m4_replays_the_node_exactly_as_the_host_build() {
    let elf = std::env::var("PAMRIG_QEMU_M4_ELF").unwrap_or_else(|_| {
        format!(
            "{ROOT}/node_fw/qemu-m4/target/thumbv7em-none-eabihf/release/pamrig-node-fw-qemu-m4"
        )
    });
    assert!(
        std::path::Path::new(&elf).exists(),
        "{elf} missing: run `cargo build --release --locked` in node_fw/qemu-m4"
    );
    let run = TargetRun::parse(&run_qemu(&elf));
    assert!(
        run.errors.is_empty(),
        "the target reported: {:?}",
        run.errors
    );
    let host = host_lines(&recording()).unwrap();
    match compare(&host, &run.lines) {
        Ok(n) => {
            let kinds = |p: &str| host.iter().filter(|l| l.starts_with(p)).count();
            println!(
                "{n} events identical on the emulated Cortex-M4 and the host: {} valve changes, \
                 {} frames sent, {} ticks' loop results to the bit",
                kinds("V "),
                kinds("F "),
                kinds("D ")
            );
        }
        Err(mismatch) => panic!("the builds differ at the first mismatch:\n{mismatch}"),
    }
    let budget = run
        .instructions_per_tick()
        .expect("a calibration and tick counts");
    assert_eq!(
        budget.ticks,
        host.iter().filter(|l| l.starts_with("D ")).count()
    );
    println!("{budget}");
    let update = run
        .update_cost()
        .expect("the emulated core reports the signed update's cost");
    println!("{update}");
}
