//! The recorder end to end: frames per second from `RecordHandle::frame` to a finished
//! file; a minute of the rig's 500 Hz three-node traffic (whose file size it prints), with
//! the chunk compression of a run and the alternatives; the writer's messages per second
//! per topic, on messages of a real closed-loop run; and what recording costs a lockstep
//! run (ten simulated seconds on the built-in rig without `--log`, and with it).

#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pamrig_control::config::{ControllerConfig, ControllerKind};
use pamrig_control::trajectory::Trajectory;
use pamrig_experiment::runner::{RunSpec, run_on};
use pamrig_protocol::embedded_can::{Frame as _, StandardId};
use pamrig_record::read::{Entry, RecordingReader};
use pamrig_record::synthetic::SyntheticRig;
use pamrig_record::{
    BusStatus, ChunkCompression, Direction, Encoding, Estimates, Nodes, Posture, RecordMode,
    RecordOptions, Recorder, Topic,
};
use pamrig_session::BuiltinRig;
use pamrig_sim::PlantFile;
use socketcan::{CanAnyFrame, CanDataFrame};

const FRAMES: u64 = 200_000;
/// One minute at 500 Hz.
const RIG_MINUTE_CYCLES: u64 = 30_000;

fn temp_path(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("pamrig-bench-{}-{tag}.mcap", std::process::id()))
}

fn metadata() -> BTreeMap<String, String> {
    BTreeMap::from([("sync_period_s".to_owned(), "0.002".to_owned())])
}

/// Room for everything queued: the time measured is the writer's, nothing is dropped.
fn options(items: u64) -> RecordOptions {
    RecordOptions {
        queue_capacity: usize::try_from(items).unwrap(),
        ..RecordOptions::default()
    }
}

/// The closed loop on the built-in rig's ideal plant: DIARC on the paper's sine, no settle.
fn run_spec(duration_s: f64) -> RunSpec {
    run_spec_on(duration_s, PlantFile::ideal_plant().unwrap())
}

/// The closed loop of [`run_spec`] on `plant`.
fn run_spec_on(duration_s: f64, plant: PlantFile) -> RunSpec {
    RunSpec {
        controller: ControllerKind::Diarc,
        config: ControllerConfig::paper().unwrap(),
        trajectory: Trajectory::paper_sine(),
        duration_s,
        plant,
        nominal: None,
        sync_period_s: 0.002,
        max_missed: 10,
        trace_every: 0,
        settle: pamrig_experiment::stepper::Settle::fixed(0.0),
    }
}

/// The options of a run's recording in `mode`: the defaults, or what the environment asks
/// for, to compare: `PAMRIG_BENCH_COMPRESSION` (`none` or a zstd level),
/// `PAMRIG_BENCH_CHUNK_KIB`, `PAMRIG_BENCH_QUEUE` (items), `PAMRIG_BENCH_ENCODING` (`cdr` or `json`).
fn run_options(mode: RecordMode) -> RecordOptions {
    let mut options = RecordOptions::with_mode(mode);
    if let Ok(c) = std::env::var("PAMRIG_BENCH_COMPRESSION") {
        options.compression = match c.as_str() {
            "none" => ChunkCompression::None,
            level => ChunkCompression::Zstd {
                level: level
                    .parse()
                    .expect("PAMRIG_BENCH_COMPRESSION: none or a zstd level"),
            },
        };
    }
    if let Ok(kib) = std::env::var("PAMRIG_BENCH_CHUNK_KIB") {
        options.chunk_size_bytes = kib.parse::<u64>().expect("PAMRIG_BENCH_CHUNK_KIB") * 1024;
    }
    if let Ok(items) = std::env::var("PAMRIG_BENCH_QUEUE") {
        options.queue_capacity = items.parse().expect("PAMRIG_BENCH_QUEUE: items");
    }
    if let Ok(e) = std::env::var("PAMRIG_BENCH_ENCODING") {
        options.encoding = Encoding::from_name(&e).expect("PAMRIG_BENCH_ENCODING: cdr or json");
    }
    options
}

/// Runs `spec` on the built-in rig, recording to `path` in `mode` if given, to the file's end.
fn run_recorded(spec: &RunSpec, record: Option<(&Path, RecordMode)>) -> u64 {
    let recorder = record
        .map(|(path, mode)| Recorder::create_with(path, &metadata(), &run_options(mode)).unwrap());
    let link = BuiltinRig::new(&spec.plant, spec.sync_period_s);
    let r = run_on(
        spec,
        link.into(),
        recorder.as_ref().map(Recorder::handle),
        |_| {},
    )
    .unwrap();
    std::hint::black_box(&r.indexes);
    match recorder {
        Some(rec) => rec.finish().unwrap().dropped.total(),
        None => 0,
    }
}

/// The messages of a real run, by topic.
#[derive(Default)]
struct RunMessages {
    frames: Vec<(u64, Direction, CanAnyFrame)>,
    posture: Vec<(u64, Posture)>,
    nodes: Vec<(u64, Nodes)>,
    estimates: Vec<(u64, Estimates)>,
    bus: Vec<(u64, BusStatus)>,
}

impl RunMessages {
    /// Records `duration_s` of the closed loop and reads the file back.
    fn of_run(duration_s: f64, path: &Path) -> Self {
        assert_eq!(
            run_recorded(&run_spec(duration_s), Some((path, RecordMode::Lossless))),
            0
        );
        let mut m = RunMessages::default();
        for entry in RecordingReader::open(path).unwrap() {
            match entry.unwrap() {
                Entry::Frame(f) => {
                    m.frames
                        .push((f.timestamp_ns, f.direction, f.to_can_frame().unwrap()));
                }
                Entry::Posture(t, p) => m.posture.push((t, p)),
                Entry::Nodes(t, n) => m.nodes.push((t, n)),
                Entry::Estimates(t, e) => m.estimates.push((t, e)),
                Entry::Bus(t, b) => m.bus.push((t, b)),
                _ => {}
            }
        }
        m
    }

    /// Records `n` messages of `topic` (cycling through the run's) in lossless mode.
    fn record(&self, topic: Topic, n: usize, path: &Path, options: &RecordOptions) {
        let recorder = Recorder::create_with(path, &metadata(), options).unwrap();
        let h = recorder.handle();
        fn nth<T: Clone>(v: &[(u64, T)], i: usize) -> (u64, T) {
            v[i % v.len()].clone()
        }
        for i in 0..n {
            match topic {
                Topic::CanRaw => {
                    let (t, dir, f) = &self.frames[i % self.frames.len()];
                    h.frame(*t, *dir, "sim", f);
                }
                Topic::Posture => {
                    let (t, m) = nth(&self.posture, i);
                    h.posture(t, m);
                }
                Topic::Nodes => {
                    let (t, m) = nth(&self.nodes, i);
                    h.nodes(t, m);
                }
                Topic::Estimates => {
                    let (t, m) = nth(&self.estimates, i);
                    h.estimates(t, m);
                }
                Topic::Bus | Topic::Recorder => {
                    let (t, m) = nth(&self.bus, i);
                    h.bus(t, m);
                }
            }
        }
        let stats = recorder.finish().unwrap();
        assert_eq!(stats.dropped.total(), 0, "{stats:?}");
    }
}

fn bench(c: &mut Criterion) {
    let path = temp_path("frames");
    let mut group = c.benchmark_group("recorder");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));

    group.throughput(Throughput::Elements(FRAMES));
    group.bench_function("frames_end_to_end", |b| {
        let frames: Vec<CanAnyFrame> = (0..64u16)
            .map(|i| {
                let id = StandardId::new(0x180 + (i % 4)).unwrap();
                let data = [i as u8, 0x12, 0x34, (i * 7) as u8, 0, 0x40, 0x1F, 0x80];
                CanAnyFrame::Normal(CanDataFrame::new(id, &data).unwrap())
            })
            .collect();
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let recorder = Recorder::create_with(&path, &metadata(), &options(FRAMES)).unwrap();
                let h = recorder.handle();
                let start = Instant::now();
                for i in 0..FRAMES {
                    let f = &frames[(i % 64) as usize];
                    h.frame(
                        1_700_000_000_000_000_000 + i * 140_000,
                        Direction::Rx,
                        "can0",
                        f,
                    );
                }
                let stats = recorder.finish().unwrap();
                total += start.elapsed();
                assert_eq!(stats.frames_written, FRAMES, "{stats:?}");
            }
            total
        });
    });

    // The same through a queue of 1 024 in lossless mode: the queue is full almost all
    // the time, so this is the cost of the handle waiting for the writer.
    group.bench_function("frames_end_to_end/lossless_full_queue", |b| {
        let frame = CanAnyFrame::Normal(
            CanDataFrame::new(StandardId::new(0x181).unwrap(), &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap(),
        );
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let opts = RecordOptions {
                    queue_capacity: 1024,
                    ..RecordOptions::with_mode(RecordMode::Lossless)
                };
                let recorder = Recorder::create_with(&path, &metadata(), &opts).unwrap();
                let h = recorder.handle();
                let start = Instant::now();
                for i in 0..FRAMES {
                    h.frame(
                        1_700_000_000_000_000_000 + i * 140_000,
                        Direction::Rx,
                        "can0",
                        &frame,
                    );
                }
                let stats = recorder.finish().unwrap();
                total += start.elapsed();
                assert_eq!(stats.frames_written, FRAMES, "{stats:?}");
            }
            total
        });
    });

    let rig_path = temp_path("rig");
    group.throughput(Throughput::Elements(RIG_MINUTE_CYCLES));
    let mut sizes = Vec::new();
    for (name, compression, chunk_kib) in [
        ("zstd3_64k", ChunkCompression::Zstd { level: 3 }, 64),
        ("zstd-1_64k", ChunkCompression::Zstd { level: -1 }, 64),
        ("zstd-5_64k", ChunkCompression::Zstd { level: -5 }, 64),
        ("none_64k", ChunkCompression::None, 64),
    ] {
        let mut frames_per_minute = 0;
        group.bench_function(format!("rig_minute_500hz/{name}"), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let opts = RecordOptions {
                        compression,
                        chunk_size_bytes: chunk_kib * 1024,
                        ..options(RIG_MINUTE_CYCLES * 12)
                    };
                    let recorder = Recorder::create_with(&rig_path, &metadata(), &opts).unwrap();
                    let h = recorder.handle();
                    let mut rig = SyntheticRig::new(1_700_000_000_000_000_000);
                    let start = Instant::now();
                    for _ in 0..RIG_MINUTE_CYCLES {
                        rig.record_cycle(&h);
                    }
                    let stats = recorder.finish().unwrap();
                    total += start.elapsed();
                    assert_eq!(stats.dropped.total(), 0, "{stats:?}");
                    frames_per_minute = stats.frames_written;
                }
                total
            });
        });
        let size = std::fs::metadata(&rig_path).map(|m| m.len()).unwrap_or(0);
        sizes.push((name, frames_per_minute, size));
    }
    group.finish();
    // A bench the filter left out wrote nothing: no line for it.
    for (name, frames, size) in sizes.into_iter().filter(|(_, frames, _)| *frames > 0) {
        eprintln!(
            "a minute of 500 Hz three-node traffic, {name}: {frames} frames, file {size} bytes \
             ({:.2} MiB/min)",
            size as f64 / (1024.0 * 1024.0)
        );
    }
    let _ = std::fs::remove_file(&path);
    let _ = std::fs::remove_file(&rig_path);
}

/// The writer's messages per second per topic: each topic alone, in lossless mode
/// (the handle waits for the writer), on the messages of two seconds of a real run.
fn topics(c: &mut Criterion) {
    let path = temp_path("topics");
    let run = RunMessages::of_run(2.0, &path);
    let mut group = c.benchmark_group("recorder_topic");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(5));
    for (topic, n) in [
        (Topic::CanRaw, 100_000),
        (Topic::Posture, 30_000),
        (Topic::Nodes, 30_000),
        (Topic::Estimates, 30_000),
        (Topic::Bus, 30_000),
    ] {
        let options = RecordOptions::with_mode(RecordMode::Lossless);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(
            topic.name().trim_start_matches('/').replace('/', "_"),
            |b| {
                b.iter(|| run.record(topic, n, &path, &options));
            },
        );
    }
    group.finish();
    let _ = std::fs::remove_file(&path);
}

/// Ten simulated seconds of the lockstep closed loop on the built-in rig (boot and start
/// included), without recording and recording every topic to a finished file.
fn closed_loop_log(c: &mut Criterion) {
    let path = temp_path("closed-loop");
    let spec = run_spec(10.0);
    let mut group = c.benchmark_group("closed_loop_log");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    group.bench_function("ten_simulated_seconds/no_log", |b| {
        b.iter(|| run_recorded(&spec, None));
    });
    group.bench_function("ten_simulated_seconds/log_lossless", |b| {
        b.iter(|| assert_eq!(run_recorded(&spec, Some((&path, RecordMode::Lossless))), 0));
    });
    // A minute: long enough that the writer falls behind and the queue fills, so the
    // run waits for it.
    let spec = run_spec(60.0);
    group.bench_function("sixty_simulated_seconds/no_log", |b| {
        b.iter(|| run_recorded(&spec, None));
    });
    group.bench_function("sixty_simulated_seconds/log_lossless", |b| {
        b.iter(|| assert_eq!(run_recorded(&spec, Some((&path, RecordMode::Lossless))), 0));
    });
    group.finish();
    let _ = std::fs::remove_file(&path);
}

/// CPU time of the whole process so far (every thread, finished ones included), s.
fn process_cpu_s() -> f64 {
    use nix::sys::resource::{UsageWho, getrusage};
    let u = getrusage(UsageWho::RUSAGE_SELF).unwrap();
    let s = |t: nix::sys::time::TimeVal| t.tv_sec() as f64 + t.tv_usec() as f64 * 1e-6;
    s(u.user_time()) + s(u.system_time())
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// What a lossless recording costs a lockstep run in CPU time and in wall time: pairs of
/// sixty simulated seconds of the sine on the built-in rig, one without recording and one
/// recording every topic to a finished file with the default options, in turn. The plant
/// is `PAMRIG_BENCH_PLANT`: `realistic` (the default, `pamrig run`'s) or `ideal`. CPU time
/// is the process's (the writer thread's included), so the ratio is what a one-core
/// machine would see. Prints medians over the pairs (`PAMRIG_BENCH_PAIRS`, default 7)
/// and the ratios of the medians. Not a criterion measurement: criterion times the wall
/// clock only.
fn closed_loop_cpu(_: &mut Criterion) {
    // Criterion's filter, if one was given: run only when it selects this bench.
    let name = "closed_loop_cpu/sixty_simulated_seconds";
    let filters: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    if !filters.is_empty() && !filters.iter().any(|f| name.contains(f.as_str())) {
        return;
    }
    let pairs: usize = std::env::var("PAMRIG_BENCH_PAIRS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(7)
        .max(1);
    // `PAMRIG_BENCH_SECONDS` shortens the runs, for a profiler.
    let seconds: f64 = std::env::var("PAMRIG_BENCH_SECONDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(60.0);
    let plant_name = std::env::var("PAMRIG_BENCH_PLANT").unwrap_or_else(|_| "realistic".to_owned());
    let plant = match plant_name.as_str() {
        "realistic" => Some(PlantFile::realistic_plant()),
        "ideal" => Some(PlantFile::ideal_plant()),
        _ => None,
    }
    .expect("PAMRIG_BENCH_PLANT: realistic or ideal")
    .unwrap();
    eprintln!("{name}: the {plant_name} plant");
    let path = temp_path("cpu");
    let spec = run_spec_on(seconds, plant);
    let measure = |record: bool| {
        let (cpu0, wall0) = (process_cpu_s(), Instant::now());
        let dropped = run_recorded(&spec, record.then_some((&path, RecordMode::Lossless)));
        let (cpu, wall) = (process_cpu_s() - cpu0, wall0.elapsed().as_secs_f64());
        assert_eq!(dropped, 0);
        (cpu, wall)
    };
    // One of each first, not counted: caches, page faults of the first file.
    measure(false);
    measure(true);
    let (mut cpu_off, mut wall_off, mut cpu_on, mut wall_on) = (vec![], vec![], vec![], vec![]);
    let mut ratios = vec![];
    for _ in 0..pairs {
        let (c0, w0) = measure(false);
        let (c1, w1) = measure(true);
        eprintln!(
            "{name}: pair: no_log cpu {c0:.3} s wall {w0:.3} s; log_lossless cpu {c1:.3} s \
             wall {w1:.3} s; cpu ratio {:.2}",
            c1 / c0
        );
        cpu_off.push(c0);
        wall_off.push(w0);
        cpu_on.push(c1);
        wall_on.push(w1);
        ratios.push(c1 / c0);
    }
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let (c0, w0, c1, w1) = (
        median(&mut cpu_off),
        median(&mut wall_off),
        median(&mut cpu_on),
        median(&mut wall_on),
    );
    eprintln!(
        "{name}: medians over {pairs} pairs: no_log cpu {c0:.3} s wall {w0:.3} s; \
         log_lossless cpu {c1:.3} s wall {w1:.3} s; CPU ratio {:.2}x (median of the pairs' \
         ratios {:.2}x), wall ratio {:.2}x; file {size} bytes",
        c1 / c0,
        median(&mut ratios),
        w1 / w0
    );
    let _ = std::fs::remove_file(&path);
}

criterion_group!(benches, bench, topics, closed_loop_log, closed_loop_cpu);
criterion_main!(benches);
