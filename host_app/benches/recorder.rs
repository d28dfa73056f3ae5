//! The recorder end to end: frames per second from `RecordHandle::frame` to a finished
//! file, and a minute of the rig's 500 Hz three-node traffic (whose file size it prints).

#![allow(missing_docs, clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pamrig::record::synthetic::SyntheticRig;
use pamrig::record::{Direction, RecordOptions, Recorder};
use pamrig_protocol::embedded_can::{Frame as _, StandardId};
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

    let rig_path = temp_path("rig");
    let mut frames_per_minute = 0;
    group.throughput(Throughput::Elements(RIG_MINUTE_CYCLES));
    group.bench_function("rig_minute_500hz", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let recorder =
                    Recorder::create_with(&rig_path, &metadata(), &options(RIG_MINUTE_CYCLES * 12))
                        .unwrap();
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
    group.finish();
    let size = std::fs::metadata(&rig_path).map(|m| m.len()).unwrap_or(0);
    eprintln!(
        "a minute of 500 Hz three-node traffic: {frames_per_minute} frames, file {size} bytes \
         ({:.2} MiB/min)",
        size as f64 / (1024.0 * 1024.0)
    );
    let _ = std::fs::remove_file(&path);
    let _ = std::fs::remove_file(&rig_path);
}

criterion_group!(benches, bench);
criterion_main!(benches);
