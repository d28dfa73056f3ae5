//! Round trips of every topic through a file, and files that are not recordings.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Duration;

use pamrig_protocol::embedded_can::{ExtendedId, Frame as _, StandardId};
use socketcan::{CanAnyFrame, CanDataFrame, CanErrorFrame, CanFdFrame, CanRemoteFrame};

use super::read::{Entry, ReadError, RecordingReader};
use super::*;

/// A fresh path in the temporary directory, removed when dropped.
struct TempFile(PathBuf);

impl TempFile {
    fn new(tag: &str) -> Self {
        use std::sync::atomic::AtomicU32;
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let name = format!("pamrig-record-{}-{tag}-{n}.mcap", std::process::id());
        Self(std::env::temp_dir().join(name))
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn run_metadata() -> BTreeMap<String, String> {
    BTreeMap::from([
        ("controller".to_owned(), "diarc".to_owned()),
        ("sync_period_s".to_owned(), "0.002".to_owned()),
    ])
}

fn read_all(path: &Path) -> (Vec<Entry>, Option<String>) {
    let mut reader = RecordingReader::open(path).unwrap();
    let entries = reader.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
    (entries, reader.truncation().map(str::to_owned))
}

fn sample_frames() -> Vec<(Direction, &'static str, CanAnyFrame)> {
    let std = |raw| StandardId::new(raw).unwrap();
    let mut fd = CanFdFrame::new(std(0x181), &[7; 12]).unwrap();
    fd.set_brs(true);
    vec![
        (
            Direction::Tx,
            "vcan0",
            CanAnyFrame::Normal(CanDataFrame::new(std(0x080), &[5]).unwrap()),
        ),
        (
            Direction::Rx,
            "can1",
            CanAnyFrame::Normal(
                CanDataFrame::new(ExtendedId::new(0x1234_5678).unwrap(), &[1, 2, 3]).unwrap(),
            ),
        ),
        (
            Direction::Rx,
            "vcan0",
            CanAnyFrame::Remote(CanRemoteFrame::new_remote(std(0x701), 2).unwrap()),
        ),
        (Direction::Rx, "vcan0", CanAnyFrame::Fd(fd)),
        (
            Direction::Rx,
            "a-very-long-interface-name",
            CanAnyFrame::Error(CanErrorFrame::new_error(0x4, &[0, 8, 0, 0, 0, 0, 0, 0]).unwrap()),
        ),
        (
            Direction::Tx,
            "vcan0",
            CanAnyFrame::Normal(CanDataFrame::new(std(0x201), &[]).unwrap()),
        ),
    ]
}

fn node(n: u8) -> NodeStatus {
    NodeStatus {
        node: n,
        nmt: "operational".to_owned(),
        p_pa: 250_000.0 + f64::from(n),
        p_d_pa: 251_000.5,
        duty_cmd: 0.123_456_789_012_345_6 * f64::from(n),
        contraction_m: 0.06,
        heartbeat_age_s: 0.05,
        faults: if n == 2 {
            vec!["watchdog".to_owned()]
        } else {
            Vec::new()
        },
    }
}

#[test]
fn every_topic_round_trips_through_a_file_in_cdr() {
    every_topic_round_trips_through_a_file(Encoding::Cdr);
}

#[test]
fn every_topic_round_trips_through_a_file_in_json() {
    every_topic_round_trips_through_a_file(Encoding::Json);
}

fn every_topic_round_trips_through_a_file(encoding: Encoding) {
    let file = TempFile::new("roundtrip");
    let options = RecordOptions {
        encoding,
        ..RecordOptions::default()
    };
    let recorder = Recorder::create_with(&file.0, &run_metadata(), &options).unwrap();
    let h = recorder.handle();
    let frames = sample_frames();
    for (i, (dir, iface, f)) in frames.iter().enumerate() {
        h.frame(1_000 + i as u64, *dir, iface, f);
    }
    let posture = Posture {
        cycle: 7,
        t_s: 0.014,
        counted: true,
        theta_rad: [0.1, -0.2],
        theta_d_rad: [0.1 + 1e-17, 1.0 / 3.0],
        e_rad: [f64::NAN, 2.5e-300],
        z2: [f64::INFINITY, -0.0],
    };
    let nodes = Nodes {
        cycle: 7,
        t_s: 0.014,
        nodes: [node(1), node(2), node(3)],
    };
    let estimates = Estimates {
        cycle: 7,
        t_s: 0.014,
        dc1: [0.5, -0.25],
        dc2: [Some(1e4), None, Some(-3.0)],
        beta_t: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, std::f64::consts::PI],
        beta_p: Some([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]]),
    };
    let no_beta_p = Estimates {
        beta_p: None,
        ..estimates.clone()
    };
    let bus = BusStatus {
        t_s: 0.1,
        load_pct: 42.7,
        frames_rx: 10,
        frames_tx: 11,
        rejected_frames: 1,
        missed_samples: 2,
        error_frames: 3,
        foreign_frames: 5,
        foreign_by_id: [("SYNC".to_owned(), 4), ("SETPOINT_2".to_owned(), 1)].into(),
        sync_timing: Some(pamrig_timing::pacing::SyncTimingReport {
            syncs: 50,
            sync_jitter_us: pamrig_timing::pacing::Percentiles {
                p50: 48.5,
                p99: 301.0,
                p999: 911.0,
                max: 1204.5,
            },
            overruns: 1,
            max_sync_gap_us: 3_100.0,
            period_us: 2_000.0,
            ..Default::default()
        }),
        sync_release_us: vec![48.5, 60.25, 1204.5],
    };
    h.posture(2_000, posture.clone());
    h.nodes(2_001, nodes.clone());
    h.estimates(2_002, estimates.clone());
    h.estimates(2_003, no_beta_p.clone());
    h.bus(2_004, bus.clone());
    let stats = recorder.finish().unwrap();
    assert_eq!(stats.frames_written, frames.len() as u64);
    assert_eq!(stats.messages.posture, 1);
    assert_eq!(stats.messages.estimates, 2);
    assert_eq!(stats.dropped, TopicCounts::default());

    let (entries, truncation) = read_all(&file.0);
    assert_eq!(truncation, None);
    let got_frames: Vec<_> = entries
        .iter()
        .filter_map(|e| match e {
            Entry::Frame(f) => Some(f.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(got_frames.len(), frames.len());
    for (i, (got, (dir, iface, f))) in got_frames.iter().zip(&frames).enumerate() {
        assert_eq!(got.timestamp_ns, 1_000 + i as u64);
        assert_eq!(got.direction, *dir);
        let cut = &iface[..iface.len().min(15)];
        assert_eq!(got.interface, cut);
        assert_eq!(&got.to_can_frame().unwrap(), f, "frame {i}");
    }
    assert!(got_frames[3].fd && got_frames[3].brs && !got_frames[3].esi);
    assert!(got_frames[2].rtr && got_frames[2].dlc == 2);
    assert!(got_frames[4].error && got_frames[4].id == 0x4);

    let find = |pred: &dyn Fn(&Entry) -> bool| entries.iter().filter(|e| pred(e)).count();
    let Some(Entry::Posture(2_000, p)) = entries.iter().find(|e| matches!(e, Entry::Posture(..)))
    else {
        panic!("no /posture in {entries:?}");
    };
    // JSON gives non-finite values back as NaN, CDR as they were; finite ones bit for bit.
    assert!(p.e_rad[0].is_nan());
    match encoding {
        Encoding::Json => assert!(p.z2[0].is_nan()),
        Encoding::Cdr => assert_eq!(p.z2[0], f64::INFINITY),
    }
    assert_eq!(p.e_rad[1].to_bits(), posture.e_rad[1].to_bits());
    assert_eq!(p.theta_d_rad, posture.theta_d_rad);
    assert_eq!(
        p.z2[1].to_bits(),
        posture.z2[1].to_bits(),
        "-0.0 stays -0.0"
    );
    assert!(entries.contains(&Entry::Nodes(2_001, nodes)));
    assert!(entries.contains(&Entry::Estimates(2_002, estimates)));
    assert!(entries.contains(&Entry::Estimates(2_003, no_beta_p)));
    assert!(entries.contains(&Entry::Bus(2_004, bus)));
    // The run's metadata, and the recorder's mode with it.
    let mut metadata = run_metadata();
    metadata.insert(RECORDER_MODE_KEY.to_owned(), "realtime".to_owned());
    assert!(entries.contains(&Entry::Metadata {
        name: RUN_METADATA.to_owned(),
        metadata,
    }));
    let Some(Entry::Metadata { metadata, .. }) = entries
        .iter()
        .find(|e| matches!(e, Entry::Metadata { name, .. } if name == RECORDER_METADATA))
    else {
        panic!("no recorder metadata");
    };
    assert_eq!(metadata["messages /can/raw"], "6");
    assert_eq!(metadata["dropped /posture"], "0");
    let last_status = entries.iter().rev().find_map(|e| match e {
        Entry::Recorder(_, s) => Some(s.clone()),
        _ => None,
    });
    assert_eq!(last_status.unwrap().frames_written, 6);
    assert!(find(&|e| matches!(e, Entry::Recorder(..))) >= 1);
}

#[test]
fn a_full_queue_in_realtime_mode_drops_and_counts_what_it_drops_and_the_file_says_so() {
    let file = TempFile::new("drops");
    let options = RecordOptions {
        queue_capacity: 4,
        ..RecordOptions::default()
    };
    let recorder = Recorder::create_with(&file.0, &run_metadata(), &options).unwrap();
    let h = recorder.handle();
    let frame = CanAnyFrame::Normal(CanDataFrame::new(StandardId::ZERO, &[1]).unwrap());
    for i in 0..20_000 {
        h.frame(i, Direction::Rx, "vcan0", &frame);
    }
    let stats = recorder.finish().unwrap();
    assert_eq!(stats.frames_written + stats.dropped.can_raw, 20_000);
    assert!(stats.dropped.can_raw > 0, "{stats:?}");
    let (entries, _) = read_all(&file.0);
    let frames = entries
        .iter()
        .filter(|e| matches!(e, Entry::Frame(_)))
        .count() as u64;
    assert_eq!(frames, stats.frames_written);
    let dropped_in_file = entries.iter().find_map(|e| match e {
        Entry::Metadata { name, metadata } if name == RECORDER_METADATA => {
            metadata.get("dropped /can/raw").cloned()
        }
        _ => None,
    });
    assert_eq!(dropped_in_file, Some(stats.dropped.can_raw.to_string()));
}

/// The `"run"` metadata record of a file.
fn run_record(path: &Path) -> BTreeMap<String, String> {
    let (entries, _) = read_all(path);
    entries
        .into_iter()
        .find_map(|e| match e {
            Entry::Metadata { name, metadata } if name == RUN_METADATA => Some(metadata),
            _ => None,
        })
        .unwrap()
}

#[test]
fn a_full_queue_in_lossless_mode_waits_for_the_writer_and_drops_nothing() {
    let file = TempFile::new("lossless");
    // The same tiny queue that drops in real time (the test above).
    let options = RecordOptions {
        queue_capacity: 4,
        ..RecordOptions::with_mode(RecordMode::Lossless)
    };
    let recorder = Recorder::create_with(&file.0, &run_metadata(), &options).unwrap();
    let h = recorder.handle();
    assert_eq!(h.mode(), RecordMode::Lossless);
    let frame = CanAnyFrame::Normal(CanDataFrame::new(StandardId::ZERO, &[1]).unwrap());
    for i in 0..20_000 {
        h.frame(i, Direction::Rx, "vcan0", &frame);
    }
    let stats = recorder.finish().unwrap();
    assert_eq!(stats.mode, RecordMode::Lossless);
    assert_eq!(stats.dropped, TopicCounts::default(), "{stats:?}");
    assert_eq!(stats.frames_written, 20_000);
    let (entries, _) = read_all(&file.0);
    let frames = entries
        .iter()
        .filter(|e| matches!(e, Entry::Frame(_)))
        .count();
    assert_eq!(frames, 20_000);
    let run = run_record(&file.0);
    assert_eq!(run[RECORDER_MODE_KEY], "lossless");
    assert_eq!(run["controller"], "diarc");
}

#[test]
fn a_lossless_handle_used_after_finish_counts_the_item_and_does_not_wait() {
    let file = TempFile::new("lossless-after");
    let options = RecordOptions {
        queue_capacity: 1,
        ..RecordOptions::with_mode(RecordMode::Lossless)
    };
    let recorder = Recorder::create_with(&file.0, &run_metadata(), &options).unwrap();
    let h = recorder.handle();
    recorder.finish().unwrap();
    let frame = CanAnyFrame::Normal(CanDataFrame::new(StandardId::ZERO, &[1]).unwrap());
    for i in 0..3 {
        h.frame(i, Direction::Rx, "vcan0", &frame);
    }
    assert_eq!(h.dropped().can_raw, 3);
}

#[test]
fn the_run_metadata_says_the_recorder_mode_and_the_default_is_realtime() {
    let file = TempFile::new("mode");
    let recorder = Recorder::create(&file.0, &run_metadata()).unwrap();
    assert_eq!(recorder.handle().mode(), RecordMode::Realtime);
    assert_eq!(recorder.finish().unwrap().mode, RecordMode::Realtime);
    assert_eq!(run_record(&file.0)[RECORDER_MODE_KEY], "realtime");
    for mode in [RecordMode::Realtime, RecordMode::Lossless] {
        assert_eq!(RecordMode::from_name(mode.name()), Some(mode));
    }
    assert_eq!(RecordMode::from_name("sometimes"), None);
}

#[test]
fn uncompressed_and_zstd_chunks_read_back_the_same() {
    let frame = CanAnyFrame::Normal(CanDataFrame::new(StandardId::ZERO, &[1, 2, 3]).unwrap());
    let mut read = Vec::new();
    for compression in [
        ChunkCompression::None,
        ChunkCompression::Zstd { level: -5 },
        ChunkCompression::Zstd { level: 1 },
        ChunkCompression::Zstd { level: 3 },
    ] {
        let file = TempFile::new("compression");
        let options = RecordOptions {
            compression,
            chunk_size_bytes: 1024,
            ..RecordOptions::with_mode(RecordMode::Lossless)
        };
        let recorder = Recorder::create_with(&file.0, &run_metadata(), &options).unwrap();
        let h = recorder.handle();
        for i in 0..500 {
            h.frame(i, Direction::Tx, "can0", &frame);
        }
        assert_eq!(recorder.finish().unwrap().frames_written, 500);
        // Every chunk says the compression asked for (MCAP's names; empty for none).
        let bytes = std::fs::read(&file.0).unwrap();
        let names: std::collections::BTreeSet<String> = mcap::read::LinearReader::new(&bytes)
            .unwrap()
            .filter_map(|r| match r.unwrap() {
                mcap::records::Record::Chunk { header, .. } => Some(header.compression),
                _ => None,
            })
            .collect();
        let expected = match compression {
            ChunkCompression::None => "",
            ChunkCompression::Zstd { .. } => "zstd",
        };
        assert_eq!(
            names,
            std::collections::BTreeSet::from([expected.to_owned()])
        );
        let (entries, truncation) = read_all(&file.0);
        assert_eq!(truncation, None);
        let frames: Vec<RecordedFrame> = entries
            .into_iter()
            .filter_map(|e| match e {
                Entry::Frame(f) => Some(f),
                _ => None,
            })
            .collect();
        assert_eq!(frames.len(), 500);
        read.push(frames);
    }
    for r in &read[1..] {
        assert_eq!(*r, read[0]);
    }
}

#[test]
fn chunks_are_closed_on_time_even_when_not_full() {
    let file = TempFile::new("flush");
    let options = RecordOptions {
        flush_period: Duration::from_millis(50),
        ..RecordOptions::default()
    };
    let recorder = Recorder::create_with(&file.0, &run_metadata(), &options).unwrap();
    let frame = CanAnyFrame::Normal(CanDataFrame::new(StandardId::ZERO, &[1]).unwrap());
    recorder.handle().frame(1, Direction::Rx, "vcan0", &frame);
    // Not finished: the file must already hold the frame in a closed chunk.
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    loop {
        let (entries, truncation) = read_all(&file.0);
        if entries.iter().any(|e| matches!(e, Entry::Frame(_))) {
            assert!(
                truncation.is_some(),
                "an unfinished file reads as truncated"
            );
            break;
        }
        assert!(std::time::Instant::now() < deadline, "frame never flushed");
        std::thread::sleep(Duration::from_millis(20));
    }
    recorder.finish().unwrap();
}

#[test]
fn a_file_cut_anywhere_reads_up_to_the_cut_without_error() {
    let file = TempFile::new("cut");
    let recorder = Recorder::create(&file.0, &run_metadata()).unwrap();
    let h = recorder.handle();
    let frame = CanAnyFrame::Normal(CanDataFrame::new(StandardId::ZERO, &[1, 2]).unwrap());
    for i in 0..3_000 {
        h.frame(i, Direction::Rx, "vcan0", &frame);
    }
    recorder.finish().unwrap();
    let bytes = std::fs::read(&file.0).unwrap();
    let mut last = 0;
    for cut in (8..bytes.len()).step_by(97).chain([bytes.len() - 1]) {
        let mut reader = RecordingReader::new(&bytes[..cut], "cut").unwrap();
        let n = reader
            .by_ref()
            .collect::<Result<Vec<_>, _>>()
            .unwrap()
            .len();
        assert!(reader.truncation().is_some(), "cut at {cut} not noticed");
        assert!(n >= last, "cut at {cut}: {n} entries, fewer than {last}");
        last = n;
    }
    assert!(last > 3_000, "the last cut keeps every frame: {last}");
}

#[test]
fn files_that_are_not_recordings_give_clear_errors() {
    let empty = RecordingReader::new(&b""[..], "empty.mcap").err().unwrap();
    assert!(matches!(empty, ReadError::Empty(_)), "{empty}");
    assert!(empty.to_string().contains("empty"));
    for bytes in [
        &b"hello, world, not mcap"[..],
        b"\x89MCA",
        b"(1.0) can0 123#00\n",
    ] {
        let e = RecordingReader::new(bytes, "x.mcap").err().unwrap();
        assert!(matches!(e, ReadError::NotMcap(_)), "{e}");
        assert!(e.to_string().contains("not an MCAP file"), "{e}");
    }
    let missing = RecordingReader::open(Path::new("/nonexistent/dir/x.mcap"))
        .err()
        .unwrap();
    assert!(matches!(missing, ReadError::Io { .. }), "{missing}");
    // The magic and then garbage: a truncation, not a panic.
    let mut garbage = b"\x89MCAP0\r\n".to_vec();
    garbage.extend((0..5000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8));
    let mut reader = RecordingReader::new(&garbage[..], "garbage.mcap").unwrap();
    for entry in reader.by_ref() {
        let _ = entry;
    }
    assert!(reader.truncation().is_some());
}

/// Writes a file with `topic` under the given schema and one message.
fn foreign_file(topic: &str, schema: &str, encoding: &str, message: &[u8]) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::Writer::new(&mut out).unwrap();
        let s = w.add_schema(schema, encoding, b"{}").unwrap();
        let c = w.add_channel(s, topic, "json", &BTreeMap::new()).unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: c,
                sequence: 3,
                log_time: 0,
                publish_time: 0,
            },
            message,
        )
        .unwrap();
        w.finish().unwrap();
    }
    out.into_inner()
}

#[test]
fn an_unknown_schema_on_our_topic_is_named_and_other_topics_are_skipped() {
    let bytes = foreign_file("/posture", "geometry_msgs/Pose", "jsonschema", b"{}");
    let e = RecordingReader::new(&bytes[..], "f.mcap")
        .unwrap()
        .find_map(Result::err)
        .unwrap();
    assert!(matches!(e, ReadError::UnknownSchema { .. }), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("geometry_msgs/Pose") && text.contains("pamrig.Posture"),
        "{text}"
    );

    let bytes = foreign_file("/camera", "foo", "jsonschema", b"{}");
    let entries: Vec<_> = RecordingReader::new(&bytes[..], "f.mcap")
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(
        entries,
        [Entry::Other {
            topic: "/camera".to_owned()
        }]
    );
}

#[test]
fn a_message_that_does_not_decode_is_named() {
    let bytes = foreign_file(
        "/posture",
        "pamrig.Posture",
        "jsonschema",
        b"{\"cycle\": -1}",
    );
    let e = RecordingReader::new(&bytes[..], "f.mcap")
        .unwrap()
        .find_map(Result::err)
        .unwrap();
    assert!(
        matches!(
            e,
            ReadError::BadMessage {
                topic: "/posture",
                sequence: 3,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn cdr_frames_that_are_cut_or_wrong_are_refused() {
    let frame = CanAnyFrame::Normal(CanDataFrame::new(StandardId::ZERO, &[1, 2, 3]).unwrap());
    let mut buf = Vec::new();
    topics::RawFrame::new(5, Direction::Tx, "vcan0", &frame).encode_cdr(&mut buf);
    assert!(topics::decode_can_frame(&buf).is_ok());
    for cut in 0..buf.len() {
        assert!(
            topics::decode_can_frame(&buf[..cut]).is_err(),
            "cut at {cut}"
        );
    }
    let mut bad = buf.clone();
    bad[1] = 0x00; // big-endian CDR
    assert!(topics::decode_can_frame(&bad).is_err());
}

/// The decoded messages of a file (frames and the decoded topics, not metadata or counts).
fn messages_of(entries: Vec<Entry>) -> Vec<Entry> {
    entries
        .into_iter()
        .filter(|e| !matches!(e, Entry::Metadata { .. } | Entry::Recorder(..)))
        .collect()
}

/// Records `cycles` of the synthetic rig as `record_synthetic` does.
fn synthetic_file(cycles: u64, encoding: Encoding) -> TempFile {
    let file = TempFile::new(encoding.name());
    let options = RecordOptions {
        encoding,
        ..RecordOptions::with_mode(RecordMode::Lossless)
    };
    let recorder = Recorder::create_with(&file.0, &run_metadata(), &options).unwrap();
    let h = recorder.handle();
    let mut rig = synthetic::SyntheticRig::new(1_700_000_000_000_000_000);
    for _ in 0..cycles {
        rig.record_cycle(&h);
    }
    assert_eq!(recorder.finish().unwrap().dropped.total(), 0);
    file
}

#[test]
fn a_json_recording_of_an_older_pamrig_reads_as_a_new_cdr_one_does() {
    // Written by `record_synthetic --cycles 20` before the decoded topics were CDR.
    let old = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/synthetic-json.mcap"
    );
    let (old_entries, truncation) = read_all(Path::new(old));
    assert_eq!(truncation, None);
    let old = messages_of(old_entries);
    let count =
        |entries: &[Entry], pred: fn(&Entry) -> bool| entries.iter().filter(|e| pred(e)).count();
    assert_eq!(count(&old, |e| matches!(e, Entry::Frame(_))), 143);
    assert_eq!(count(&old, |e| matches!(e, Entry::Posture(..))), 20);
    assert_eq!(count(&old, |e| matches!(e, Entry::Nodes(..))), 20);
    assert_eq!(count(&old, |e| matches!(e, Entry::Estimates(..))), 20);
    assert_eq!(count(&old, |e| matches!(e, Entry::Bus(..))), 1);
    for encoding in Encoding::ALL {
        let file = synthetic_file(20, encoding);
        let (entries, truncation) = read_all(&file.0);
        assert_eq!(truncation, None);
        // PartialEq on f64: a NaN would make this fail, and the synthetic rig has none.
        assert_eq!(messages_of(entries), old, "{encoding:?}");
    }
}

#[test]
fn the_default_encoding_is_cdr_and_the_channels_say_which() {
    assert_eq!(RecordOptions::default().encoding, Encoding::Cdr);
    for encoding in Encoding::ALL {
        assert_eq!(Encoding::from_name(encoding.name()), Some(encoding));
        let file = synthetic_file(2, encoding);
        let bytes = std::fs::read(&file.0).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        for channel in summary.channels.values() {
            let topic = Topic::from_name(&channel.topic).unwrap();
            let schema = channel.schema.as_ref().unwrap();
            assert_eq!(channel.message_encoding, topic.message_encoding(encoding));
            assert_eq!(schema.name, topic.schema_name(encoding));
            assert_eq!(schema.encoding, topic.schema_encoding(encoding));
            let want = if topic == Topic::CanRaw || encoding == Encoding::Cdr {
                "cdr"
            } else {
                "json"
            };
            assert_eq!(channel.message_encoding, want);
        }
    }
    assert_eq!(Encoding::from_name("protobuf"), None);
}

#[test]
fn cdr_messages_of_the_decoded_topics_that_are_cut_or_wrong_are_refused() {
    let file = synthetic_file(2, Encoding::Cdr);
    let bytes = std::fs::read(&file.0).unwrap();
    let mut checked = std::collections::BTreeSet::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let topic = Topic::from_name(&message.channel.topic).unwrap();
        if topic == Topic::CanRaw {
            continue;
        }
        checked.insert(topic);
        let data = &message.data[..];
        assert!(read::decode_message(topic, Encoding::Cdr, 0, data).is_ok());
        // Cut anywhere: the writer pads nothing after the last field.
        for cut in 0..data.len() {
            assert!(
                read::decode_message(topic, Encoding::Cdr, 0, &data[..cut]).is_err(),
                "{topic:?} cut at {cut} of {}",
                data.len()
            );
        }
        let mut long = data.to_vec();
        long.extend_from_slice(&[0; 8]);
        assert!(read::decode_message(topic, Encoding::Cdr, 0, &long).is_err());
        let mut big_endian = data.to_vec();
        big_endian[1] = 0x00;
        assert!(read::decode_message(topic, Encoding::Cdr, 0, &big_endian).is_err());
        // JSON is not CDR, nor the other way round.
        assert!(read::decode_message(topic, Encoding::Json, 0, data).is_err());
    }
    assert_eq!(checked.len(), 5, "{checked:?}");
}
