//! A campaign's speed on one core and on two: eight runs (four plants, both
//! controllers, 3 s of the sine after a 0.5 s hold) with `jobs` 1 and 2,
//! each run on its own rig; and the memory one built-in rig holds (resident
//! set before and after building 64 before any run, from /proc/self/statm, printed).

#![allow(missing_docs, clippy::unwrap_used, clippy::print_stdout)]

use std::sync::atomic::AtomicBool;

use criterion::{Criterion, criterion_group, criterion_main};
use pamrig_control::config::{ControllerConfig, ControllerKind};
use pamrig_control::trajectory::Trajectory;
use pamrig_experiment::campaign::CampaignSpec;
use pamrig_experiment::stepper::Settle;
use pamrig_session::BuiltinRig;
use pamrig_sim::PlantFile;
use pamrig_sim::spread::SpreadFile;

const PLANTS: u64 = 4;
const RIGS: usize = 64;

fn spec() -> CampaignSpec {
    CampaignSpec {
        seed: 1,
        plants: PLANTS,
        base: PlantFile::ideal_plant().unwrap(),
        spread: SpreadFile::default_spread().unwrap(),
        nominal: None,
        config: ControllerConfig::paper().unwrap(),
        controllers: vec![ControllerKind::Diarc, ControllerKind::Darc],
        trajectory: Trajectory::Sine {
            amplitude_rad: [3f64.to_radians(), 5f64.to_radians()],
            period_s: 15.0,
            phase_rad: [0.0; 2],
            start_ramp_s: pamrig_control::trajectory::DEFAULT_START_RAMP_S,
        },
        duration_s: 3.0,
        settle: Settle::fixed(0.5),
        sync_period_s: 0.002,
    }
}

/// Resident set, bytes (Linux; 0 elsewhere).
fn resident_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1)?.parse::<u64>().ok())
        .map_or(0, |pages| pages * 4096)
}

fn campaign(c: &mut Criterion) {
    // Before any run, so the allocator has no freed memory to hand back.
    let plant = PlantFile::ideal_plant().unwrap();
    let before = resident_bytes();
    let rigs: Vec<BuiltinRig> = (0..RIGS).map(|_| BuiltinRig::new(&plant, 0.002)).collect();
    let after = resident_bytes();
    println!(
        "memory per built-in rig: {:.0} KiB (resident set over {RIGS} rigs)",
        after.saturating_sub(before) as f64 / RIGS as f64 / 1024.0
    );
    drop(rigs);
    let spec = spec();
    let stop = AtomicBool::new(false);
    let mut group = c.benchmark_group("campaign_8_runs");
    group.sample_size(10);
    for jobs in [1, 2] {
        group.bench_function(format!("jobs_{jobs}"), |b| {
            b.iter(|| {
                let results = spec.run([0, PLANTS], jobs, &stop, |_| {}).unwrap();
                assert_eq!(results.len(), 8);
                results
            });
        });
    }
    group.finish();
}

criterion_group!(benches, campaign);
criterion_main!(benches);
