//! Records what node 1 is given in a closed-loop run of the built-in rig, for the node replay:
//! `cargo run -p pamrig-tests --example record_node_inputs [-- OUT.pni DURATION_S]`.
//!
//! DIARC on the default plant: the nodes boot, the host starts them, they
//! vent and fill to the start posture for a 0.5 s hold, then track the
//! paper's 3°/5° sine at a 5 s period, so the valves switch by PWM. Every
//! frame node 1 receives, every tick's readings and every read of its
//! valve commands are grouped into passes of `hal::service` (one per time)
//! and written in `pamrig_node_fw::replay`'s format (default
//! `node_fw/qemu-m4/node1.pni`). Before writing, the recording is
//! replayed on this machine and must send exactly the frames the rig's
//! node sent, at the same times.
#![allow(clippy::print_stdout, missing_docs)]
use std::sync::{Arc, Mutex};

use anyhow::{Context, bail, ensure};
use pamrig_control::config::ControllerKind;
use pamrig_control::trajectory::Trajectory;
use pamrig_experiment::runner::{RunSpec, run_on};
use pamrig_experiment::stepper::Settle;
use pamrig_node_fw::replay::{Encoder, Event, PassInput, Recording, Replay};
use pamrig_protocol::MemFrame;
use pamrig_protocol::embedded_can::{Frame, Id};
use pamrig_session::BuiltinRig;
use pamrig_sim::PlantFile;
use pamrig_sim::rig::NodeInput;

/// A [`NodeInput`] that owns its data.
enum Input {
    Frame(u64, MemFrame),
    Tick(
        u64,
        pamrig_node_fw::replay::Reading,
        pamrig_node_fw::replay::Reading,
    ),
    Valves(u64),
    Sent(u64, Id, Vec<u8>),
}

fn mem_frame(id: Id, remote: bool, data: &[u8]) -> anyhow::Result<MemFrame> {
    if remote {
        MemFrame::new_remote(id, data.len())
    } else {
        MemFrame::new(id, data)
    }
    .context("a frame the replay format cannot hold")
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let out_path = args
        .first()
        .cloned()
        .unwrap_or_else(|| format!("{root}/node_fw/qemu-m4/node1.pni"));
    let duration_s: f64 = match args.get(1) {
        Some(a) => a.parse().context("DURATION_S")?,
        None => 2.0,
    };
    let plant = PlantFile::load(std::path::Path::new(&format!(
        "{root}/sim/plants/ideal.toml"
    )))?;
    let trajectory = Trajectory::Sine {
        amplitude_rad: [3f64.to_radians(), 5f64.to_radians()],
        period_s: 5.0,
        phase_rad: [0.0, 0.0],
        start_ramp_s: pamrig_control::trajectory::DEFAULT_START_RAMP_S,
    };
    let mut spec = RunSpec::paper(ControllerKind::Diarc, trajectory, plant, duration_s)?;
    spec.settle = Settle::fixed(0.5);

    let inputs = Arc::new(Mutex::new(Vec::new()));
    let sink = Arc::clone(&inputs);
    let link = BuiltinRig::new(&spec.plant, spec.sync_period_s);
    let sim = link.handle();
    let config = sim.with(|rig| *rig.nodes()[0].config());
    let mut failed = None;
    sim.with_mut(|rig| {
        rig.tap_node(
            0,
            Box::new(move |input| {
                let owned = match input {
                    NodeInput::Frame {
                        now_us,
                        id,
                        remote,
                        data,
                    } => mem_frame(id, remote, data).map(|f| Input::Frame(now_us, f)),
                    NodeInput::Tick {
                        now_us,
                        pressure,
                        length,
                    } => Ok(Input::Tick(now_us, pressure, length)),
                    NodeInput::Valves { now_us } => Ok(Input::Valves(now_us)),
                    NodeInput::Sent { now_us, id, data } => {
                        Ok(Input::Sent(now_us, id, data.to_vec()))
                    }
                };
                if let Ok(mut v) = sink.lock() {
                    v.push(owned.map_err(|e| e.to_string()));
                }
            }),
        )
    });
    run_on(&spec, link.into(), None, |_| {})?;
    let inputs = std::mem::take(&mut *inputs.lock().map_err(|_| anyhow::anyhow!("poisoned"))?);

    // Group into passes: at one time, frames, then at most one tick, then
    // the read of the valve commands that ends the pass.
    let mut passes = Vec::new();
    let mut sent = Vec::new();
    let mut pending = PassInput {
        now_us: 0,
        frames: heapless::Vec::new(),
        readings: None,
    };
    let mut open = false;
    for input in inputs {
        let input = input.map_err(|e| anyhow::anyhow!(e))?;
        let t = match &input {
            Input::Frame(t, _) | Input::Tick(t, ..) | Input::Valves(t) => *t,
            Input::Sent(t, id, data) => {
                sent.push((*t, *id, data.clone()));
                continue;
            }
        };
        if open && t != pending.now_us {
            bail!("inputs at {} µs without a valve read", pending.now_us);
        }
        if !open {
            pending.now_us = t;
            open = true;
        }
        match input {
            Input::Frame(_, f) => {
                if pending.readings.is_some() {
                    failed = Some(format!("a frame after the tick at {t} µs"));
                }
                pending
                    .frames
                    .push(f)
                    .map_err(|_| anyhow::anyhow!("too many frames at {t} µs"))?;
            }
            Input::Tick(_, p, x) => {
                if pending.readings.replace((p, x)).is_some() {
                    failed = Some(format!("two ticks at {t} µs"));
                }
            }
            Input::Valves(_) => {
                passes.push(std::mem::replace(
                    &mut pending,
                    PassInput {
                        now_us: 0,
                        frames: heapless::Vec::new(),
                        readings: None,
                    },
                ));
                open = false;
            }
            Input::Sent(..) => {}
        }
    }
    if let Some(why) = failed {
        bail!("the rig's calls do not form passes of hal::service: {why}");
    }
    let end_us = passes.last().map_or(0, |p| p.now_us);

    let mut bytes = Vec::new();
    let mut out = |b: &[u8]| bytes.extend_from_slice(b);
    let mut encoder = Encoder::start(&config, &mut out);
    for pass in &passes {
        encoder.pass(pass, &mut out)?;
    }

    // The replay must send what the rig's node sent up to the last pass.
    let recording = Recording::parse(&bytes)?;
    ensure!(
        recording.config() == &config,
        "the configuration does not round-trip"
    );
    let mut replay = Replay::new(&recording);
    let mut replayed = Vec::new();
    let mut valve_events = 0;
    while let Some(pass) = replay.step(&mut |_| {}) {
        for event in pass?.events {
            match event {
                Event::Sent { now_us, frame } => {
                    replayed.push((now_us, frame.id(), frame.data().to_vec()));
                }
                Event::Valves { .. } => valve_events += 1,
            }
        }
    }
    sent.retain(|(t, ..)| *t <= end_us);
    ensure!(
        replayed == sent,
        "the replay sent {} frames, the rig's node {}; first difference at {:?}",
        replayed.len(),
        sent.len(),
        replayed.iter().zip(&sent).position(|(a, b)| a != b)
    );
    std::fs::write(&out_path, &bytes).with_context(|| format!("writing {out_path}"))?;
    println!(
        "{out_path}: {} passes over {:.3} s, {} bytes; replayed: {} frames sent as the rig's node sent them, {valve_events} valve command changes",
        passes.len(),
        end_us as f64 * 1e-6,
        bytes.len(),
        replayed.len(),
    );
    Ok(())
}
