//! `pamrig busload`: worst-case bits of each frame of a control cycle and the bus load.

use std::fmt::Write as _;

use pamrig_protocol::busload::{classic_bound_bits, classic_worst_case_bits, fd_worst_case_bits};
use pamrig_protocol::embedded_can::{Id, StandardId};
use pamrig_protocol::{MessageKind, NodeId};
use serde_json::json;

/// What to compute the load for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BusSetup {
    /// SYNC rate, Hz.
    pub rate_hz: f64,
    /// Nominal (arbitration) bit rate, bit/s.
    pub bitrate_bps: f64,
    /// CAN FD data-phase bit rate (with bit-rate switch), bit/s; `None` for classic CAN.
    pub fd_data_bitrate_bps: Option<f64>,
    /// Number of driver nodes, 1..=16.
    pub nodes: u8,
    /// Heartbeat period of each node, s; `None` leaves heartbeats out.
    pub heartbeat_period_s: Option<f64>,
    /// One expedited SDO exchange per cycle (a request `SDO_RX_n` and its
    /// response `SDO_TX_n`, 8 bytes each), with the node whose pair of
    /// frames is the longest: e.g. a configuration tool or the host polling
    /// a live value while the rig runs.
    pub sdo_per_cycle: bool,
}

/// Why a setup is refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// A rate that is not a positive finite number.
    #[error("{name} must be a positive number, got {value}")]
    NotPositive {
        /// Option name.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A node count outside 1..=16.
    #[error("--nodes must be 1..=16, got {0}")]
    Nodes(u8),
}

/// One frame's line of the report.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameLoad {
    /// DBC name.
    pub name: String,
    /// COB-ID.
    pub id: u16,
    /// Payload bytes.
    pub len: u8,
    /// Worst-case bits at the nominal rate, stuffing included.
    pub nominal_bits: u32,
    /// Worst-case bits at the data rate (CAN FD with bit-rate switch; else 0).
    pub data_bits: u32,
    /// Closed-form worst case (classic CAN only), for comparison.
    pub bound_bits: Option<u32>,
    /// Time on the bus, s.
    pub duration_s: f64,
}

/// The computed report.
#[derive(Clone, Debug, PartialEq)]
pub struct BusLoad {
    /// The setup it was computed for.
    pub setup: BusSetup,
    /// Frames sent once per SYNC cycle (the SDO exchange's last, if any).
    pub cycle: Vec<FrameLoad>,
    /// Heartbeat frames (one per node per heartbeat period).
    pub heartbeats: Vec<FrameLoad>,
    /// Bus time of one cycle's frames, s.
    pub cycle_time_s: f64,
    /// Load of the cycle frames, %.
    pub cycle_load_percent: f64,
    /// Load of the heartbeats, %.
    pub heartbeat_load_percent: f64,
}

impl BusLoad {
    /// Total worst-case load, %.
    pub fn total_percent(&self) -> f64 {
        self.cycle_load_percent + self.heartbeat_load_percent
    }
}

fn positive(name: &'static str, value: f64) -> Result<f64, SetupError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(SetupError::NotPositive { name, value })
    }
}

fn frame_load(setup: &BusSetup, kind: MessageKind, node: NodeId) -> FrameLoad {
    let cob = kind.cob_id(node);
    let len = kind.payload_len();
    let id = Id::Standard(StandardId::new(cob).unwrap_or(StandardId::ZERO));
    let name = if kind.per_node() {
        format!("{}_{node}", kind.dbc_prefix())
    } else {
        kind.dbc_prefix().to_string()
    };
    match setup.fd_data_bitrate_bps {
        None => {
            let bits = classic_worst_case_bits(id, usize::from(len));
            FrameLoad {
                name,
                id: cob,
                len,
                nominal_bits: bits,
                data_bits: 0,
                bound_bits: Some(classic_bound_bits(false, usize::from(len))),
                duration_s: f64::from(bits) / setup.bitrate_bps,
            }
        }
        Some(data_bps) => {
            let bits = fd_worst_case_bits(id, usize::from(len), true);
            FrameLoad {
                name,
                id: cob,
                len,
                nominal_bits: bits.nominal_bits,
                data_bits: bits.data_bits,
                bound_bits: None,
                duration_s: bits.duration_s(setup.bitrate_bps, data_bps),
            }
        }
    }
}

/// Computes the worst-case load of one setup.
pub fn compute(setup: BusSetup) -> Result<BusLoad, SetupError> {
    positive("--rate-hz", setup.rate_hz)?;
    positive("--bitrate", setup.bitrate_bps)?;
    if let Some(d) = setup.fd_data_bitrate_bps {
        positive("--data-bitrate", d)?;
    }
    if let Some(p) = setup.heartbeat_period_s {
        positive("--heartbeat-ms", p)?;
    }
    let nodes: Vec<NodeId> = (1..=setup.nodes).filter_map(NodeId::new).collect();
    if nodes.len() != usize::from(setup.nodes) || nodes.is_empty() {
        return Err(SetupError::Nodes(setup.nodes));
    }
    let first = nodes[0];
    let mut cycle = vec![frame_load(&setup, MessageKind::Sync, first)];
    cycle.extend(
        nodes
            .iter()
            .map(|&n| frame_load(&setup, MessageKind::Sample, n)),
    );
    cycle.extend(
        nodes
            .iter()
            .map(|&n| frame_load(&setup, MessageKind::Setpoint, n)),
    );
    if setup.sdo_per_cycle {
        // The pair with the most bits: in the worst case the identifier's
        // header stuffing differs from node to node.
        let pair = |&n: &NodeId| {
            [
                frame_load(&setup, MessageKind::SdoRequest, n),
                frame_load(&setup, MessageKind::SdoResponse, n),
            ]
        };
        let bits = |p: &[FrameLoad; 2]| p.iter().map(|f| f.duration_s).sum::<f64>();
        let mut costliest = pair(&first);
        for p in nodes.iter().skip(1).map(pair) {
            if bits(&p) > bits(&costliest) {
                costliest = p;
            }
        }
        cycle.extend(costliest);
    }
    let heartbeats: Vec<FrameLoad> = match setup.heartbeat_period_s {
        Some(_) => nodes
            .iter()
            .map(|&n| frame_load(&setup, MessageKind::Heartbeat, n))
            .collect(),
        None => Vec::new(),
    };
    let cycle_time_s: f64 = cycle.iter().map(|f| f.duration_s).sum();
    let heartbeat_time_s: f64 = heartbeats.iter().map(|f| f.duration_s).sum();
    let heartbeat_rate_hz = setup.heartbeat_period_s.map_or(0.0, |p| 1.0 / p);
    Ok(BusLoad {
        setup,
        cycle_load_percent: 100.0 * cycle_time_s * setup.rate_hz,
        heartbeat_load_percent: 100.0 * heartbeat_time_s * heartbeat_rate_hz,
        cycle,
        heartbeats,
        cycle_time_s,
    })
}

/// What a program download by CiA 301 block transfer (0x1F50, 127
/// segments of 7 bytes a sub-block, with CRC) costs the bus, sent at full
/// speed: every request right after the one before.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockDownloadLoad {
    /// The image's bytes.
    pub bytes: usize,
    /// Segments (7 bytes each, the last one fewer).
    pub segments: usize,
    /// Sub-blocks (up to 127 segments each).
    pub sub_blocks: usize,
    /// Frames from the host: the initiate, the segments and the end.
    pub requests: usize,
    /// Frames from the node: the initiate's answer, one acknowledgement a
    /// sub-block and the end's answer.
    pub responses: usize,
    /// Worst-case bits of one request and one response (8 bytes, stuffing
    /// and intermission included), for the node whose are the longest.
    pub request_bits: u32,
    /// See `request_bits`.
    pub response_bits: u32,
    /// Time the whole transfer takes on an otherwise idle bus, s.
    pub idle_time_s: f64,
    /// Frames per second it puts on the bus at full speed.
    pub frames_per_s: f64,
    /// Share of the bit rate it takes while it lasts, % (all of the idle bus).
    pub idle_share_percent: f64,
    /// The control cycle's and heartbeats' load at the same time, %.
    pub run_load_percent: f64,
    /// Time it would take next to that traffic (its identifiers win
    /// arbitration over the SDO's, but heartbeats lose to it), s; `None`
    /// when the cycle leaves no room.
    pub during_run_time_s: Option<f64>,
    /// How long a block-transfer frame already on the bus delays a SYNC,
    /// sample or setpoint (arbitration waits for the frame's end), µs.
    pub blocking_us: f64,
}

/// The load of a block download of `bytes` bytes next to `load`'s traffic.
pub fn block_download(load: &BusLoad, bytes: usize) -> BlockDownloadLoad {
    let s = &load.setup;
    let segments = bytes.div_ceil(7).max(1);
    let sub_blocks = segments.div_ceil(127);
    let requests = segments + 2;
    let responses = sub_blocks + 2;
    let bits = |kind: MessageKind| {
        (1..=s.nodes)
            .filter_map(NodeId::new)
            .map(|n| {
                let id = Id::Standard(StandardId::new(kind.cob_id(n)).unwrap_or(StandardId::ZERO));
                classic_worst_case_bits(id, 8)
            })
            .max()
            .unwrap_or(0)
    };
    let request_bits = bits(MessageKind::SdoRequest);
    let response_bits = bits(MessageKind::SdoResponse);
    let total_bits =
        requests as f64 * f64::from(request_bits) + responses as f64 * f64::from(response_bits);
    let idle_time_s = total_bits / s.bitrate_bps;
    let frames = (requests + responses) as f64;
    // The heartbeats lose arbitration to the SDO: only the cycle's frames
    // take bus time from the transfer.
    let run_load_percent = load.total_percent();
    let left = 1.0 - load.cycle_load_percent / 100.0;
    BlockDownloadLoad {
        bytes,
        segments,
        sub_blocks,
        requests,
        responses,
        request_bits,
        response_bits,
        idle_time_s,
        frames_per_s: frames / idle_time_s,
        idle_share_percent: 100.0,
        run_load_percent,
        during_run_time_s: (left > 0.0).then(|| idle_time_s / left),
        blocking_us: f64::from(request_bits.max(response_bits)) / s.bitrate_bps * 1e6,
    }
}

/// The block download's lines of the report.
pub fn block_download_text(b: &BlockDownloadLoad) -> String {
    let mut out = String::new();
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "block download of {} bytes into 0x1F50 at full speed:",
        b.bytes
    );
    let _ = writeln!(
        out,
        "  {} segments in {} sub-blocks: {} frames from the host ({} bits each), {} from the node ({} bits each)",
        b.segments, b.sub_blocks, b.requests, b.request_bits, b.responses, b.response_bits
    );
    let _ = writeln!(
        out,
        "  idle bus: {:.3} s, {:.0} frames/s, {:.0} % of the bit rate while it lasts",
        b.idle_time_s, b.frames_per_s, b.idle_share_percent
    );
    match b.during_run_time_s {
        Some(t) => {
            let _ = writeln!(
                out,
                "  next to this cycle ({:.2} % with heartbeats): {t:.3} s; its frames delay a SYNC, sample or setpoint by up to {:.0} µs, and the heartbeats lose arbitration to it",
                b.run_load_percent, b.blocking_us
            );
        }
        None => {
            let _ = writeln!(out, "  next to this cycle: no room left on the bus");
        }
    }
    let _ = writeln!(
        out,
        "  (pamrig node flash refuses an operational node: no flash runs during an experiment)"
    );
    out
}

/// The block download as JSON.
pub fn block_download_json(b: &BlockDownloadLoad) -> serde_json::Value {
    json!({
        "bytes": b.bytes,
        "segments": b.segments,
        "sub_blocks": b.sub_blocks,
        "requests": b.requests,
        "responses": b.responses,
        "request_bits": b.request_bits,
        "response_bits": b.response_bits,
        "idle_time_s": b.idle_time_s,
        "frames_per_s": b.frames_per_s,
        "idle_share_percent": b.idle_share_percent,
        "run_load_percent": b.run_load_percent,
        "during_run_time_s": b.during_run_time_s,
        "blocking_us": b.blocking_us,
    })
}

/// The report as a table.
pub fn to_text(load: &BusLoad) -> String {
    let s = &load.setup;
    let mut out = String::new();
    let bus = match s.fd_data_bitrate_bps {
        None => format!("classic CAN at {} bit/s", s.bitrate_bps),
        Some(d) => format!(
            "CAN FD at {} bit/s nominal, {} bit/s data (bit-rate switch)",
            s.bitrate_bps, d
        ),
    };
    let sdo = if s.sdo_per_cycle {
        ", one expedited SDO exchange per cycle"
    } else {
        ""
    };
    let _ = writeln!(
        out,
        "{bus}, SYNC at {} Hz, {} nodes{sdo}",
        s.rate_hz, s.nodes
    );
    let _ = writeln!(
        out,
        "worst case over all payloads, bit stuffing and 3-bit intermission included"
    );
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "{:<13} {:>5} {:>4} {:>8} {:>6} {:>7} {:>9}",
        "frame", "id", "len", "nominal", "data", "bound", "time µs"
    );
    for f in load.cycle.iter().chain(&load.heartbeats) {
        let bound = f.bound_bits.map_or("-".to_string(), |b| b.to_string());
        let _ = writeln!(
            out,
            "{:<13} 0x{:03X} {:>4} {:>8} {:>6} {:>7} {:>9.2}",
            f.name,
            f.id,
            f.len,
            f.nominal_bits,
            f.data_bits,
            bound,
            f.duration_s * 1e6
        );
    }
    let bits: u32 = load
        .cycle
        .iter()
        .map(|f| f.nominal_bits + f.data_bits)
        .sum();
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "per cycle: {} frames, {bits} bits, {:.2} µs of bus time",
        load.cycle.len(),
        load.cycle_time_s * 1e6
    );
    let _ = writeln!(out, "cycle load:      {:6.2} %", load.cycle_load_percent);
    if let Some(p) = s.heartbeat_period_s {
        let _ = writeln!(
            out,
            "heartbeat load:  {:6.2} % (every {} ms)",
            load.heartbeat_load_percent,
            p * 1e3
        );
    }
    let _ = writeln!(out, "total load:      {:6.2} %", load.total_percent());
    if load.total_percent() > 100.0 {
        let _ = writeln!(out, "the bus cannot carry this cycle");
    }
    out
}

/// The report as JSON.
pub fn to_json(load: &BusLoad) -> serde_json::Value {
    let frame = |f: &FrameLoad| {
        json!({
            "name": f.name, "id": f.id, "len": f.len,
            "nominal_bits": f.nominal_bits, "data_bits": f.data_bits,
            "bound_bits": f.bound_bits, "duration_s": f.duration_s,
        })
    };
    json!({
        "rate_hz": load.setup.rate_hz,
        "bitrate_bps": load.setup.bitrate_bps,
        "fd_data_bitrate_bps": load.setup.fd_data_bitrate_bps,
        "nodes": load.setup.nodes,
        "sdo_per_cycle": load.setup.sdo_per_cycle,
        "cycle": load.cycle.iter().map(frame).collect::<Vec<_>>(),
        "heartbeats": load.heartbeats.iter().map(frame).collect::<Vec<_>>(),
        "cycle_time_s": load.cycle_time_s,
        "cycle_load_percent": load.cycle_load_percent,
        "heartbeat_load_percent": load.heartbeat_load_percent,
        "total_load_percent": load.total_percent(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn classic(rate_hz: f64) -> BusSetup {
        BusSetup {
            rate_hz,
            bitrate_bps: 1e6,
            fd_data_bitrate_bps: None,
            nodes: 3,
            heartbeat_period_s: None,
            sdo_per_cycle: false,
        }
    }

    #[test]
    fn the_cycle_has_a_sync_and_a_sample_and_setpoint_per_node() {
        let load = compute(classic(500.0)).unwrap();
        let names: Vec<&str> = load.cycle.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "SYNC",
                "SAMPLE_1",
                "SAMPLE_2",
                "SAMPLE_3",
                "SETPOINT_1",
                "SETPOINT_2",
                "SETPOINT_3"
            ]
        );
        for f in &load.cycle {
            assert!(f.nominal_bits <= f.bound_bits.unwrap());
        }
    }

    #[test]
    fn load_scales_with_the_rate_and_stays_under_the_closed_form_bound() {
        let at_500 = compute(classic(500.0)).unwrap();
        let at_1000 = compute(classic(1000.0)).unwrap();
        assert!((at_1000.cycle_load_percent - 2.0 * at_500.cycle_load_percent).abs() < 1e-9);
        // The closed-form bound for SYNC + 6 eight-byte frames: 65 + 6·135 = 875 bits.
        let bound: u32 = at_500.cycle.iter().filter_map(|f| f.bound_bits).sum();
        assert_eq!(bound, 875);
        assert!(at_500.cycle_load_percent <= 875.0 * 500.0 / 1e6 * 100.0);
        assert!(at_500.cycle_load_percent > 35.0);
    }

    #[test]
    fn fd_with_a_fast_data_phase_takes_less_bus_time() {
        let classic = compute(classic(1000.0)).unwrap();
        let fd = compute(BusSetup {
            fd_data_bitrate_bps: Some(5e6),
            ..classic.setup
        })
        .unwrap();
        assert!(fd.cycle_load_percent < classic.cycle_load_percent);
        assert!(fd.cycle.iter().all(|f| f.data_bits > 0));
    }

    #[test]
    fn a_100_kib_block_download_counts_the_frames_the_transfer_sends() {
        let load = compute(classic(500.0)).unwrap();
        let b = block_download(&load, 100 * 1024);
        // 14 629 segments of 7 bytes in 116 sub-blocks of 127 (the last of
        // 24): the host's client sends 14 631 frames, the node 118.
        assert_eq!((b.segments, b.sub_blocks), (14_629, 116));
        assert_eq!((b.requests, b.responses), (14_631, 118));
        // Worst-case stuffing of an 8-byte frame is at most the 135-bit bound.
        assert!(
            b.request_bits <= 135 && b.request_bits > 111,
            "{}",
            b.request_bits
        );
        let bits = 14_631.0 * f64::from(b.request_bits) + 118.0 * f64::from(b.response_bits);
        assert!((b.idle_time_s - bits * 1e-6).abs() < 1e-12);
        // Next to a 500 Hz cycle it takes longer by the cycle's share.
        let t = b.during_run_time_s.unwrap();
        assert!((t * (1.0 - load.cycle_load_percent / 100.0) - b.idle_time_s).abs() < 1e-9);
        assert!(block_download_text(&b).contains("14631 frames from the host"));
        // A cycle that fills the bus leaves no room.
        let full = compute(classic(2000.0)).unwrap();
        assert!(full.cycle_load_percent > 100.0);
        assert_eq!(block_download(&full, 1000).during_run_time_s, None);
    }

    #[test]
    fn bad_setups_are_refused_by_name() {
        let bad = |setup: BusSetup| compute(setup).unwrap_err().to_string();
        assert!(
            bad(BusSetup {
                rate_hz: 0.0,
                ..classic(1.0)
            })
            .contains("--rate-hz")
        );
        assert!(
            bad(BusSetup {
                bitrate_bps: f64::NAN,
                ..classic(1.0)
            })
            .contains("--bitrate")
        );
        assert!(
            bad(BusSetup {
                nodes: 0,
                ..classic(1.0)
            })
            .contains("--nodes")
        );
        assert!(
            bad(BusSetup {
                nodes: 17,
                ..classic(1.0)
            })
            .contains("--nodes")
        );
        assert!(
            bad(BusSetup {
                fd_data_bitrate_bps: Some(-1.0),
                ..classic(1.0)
            })
            .contains("--data-bitrate")
        );
    }

    #[test]
    fn an_sdo_exchange_per_cycle_adds_its_two_frames_as_counted_by_hand() {
        let plain = compute(classic(500.0)).unwrap();
        let with_sdo = compute(BusSetup {
            sdo_per_cycle: true,
            ..classic(500.0)
        })
        .unwrap();
        let names: Vec<&str> = with_sdo.cycle[7..]
            .iter()
            .map(|f| f.name.as_str())
            .collect();
        assert_eq!(names, ["SDO_RX_1", "SDO_TX_1"]);
        // SDO_RX_1 (0x601), by hand: SOF 0, identifier 110 0000 0001,
        // RTR IDE r0 000, DLC 1000: 19 header bits. The identifier's eight
        // zeros take one stuff bit (a 1) after the fifth; the header then
        // ends "... 1 000 1 000", on a run of three zeros. The 64 data and
        // 15 CRC bits are taken as free: two more zeros complete that run
        // (a stuff bit), and every stuff bit then starts a run that four
        // free bits complete: 1 + floor((79 - 2) / 4) = 20 stuff bits.
        // With the 13 unstuffed trailer bits: 19 + 1 + 79 + 20 + 13 = 132.
        // SDO_TX_1 (0x581 = 101 1000 0001): its six zeros stuff once too,
        // and it ends on the same three zeros: 132 as well.
        let rx = &with_sdo.cycle[7];
        let tx = &with_sdo.cycle[8];
        assert_eq!((rx.id, rx.len, rx.nominal_bits), (0x601, 8, 132));
        assert_eq!((tx.id, tx.len, tx.nominal_bits), (0x581, 8, 132));
        // The bound for an 8-byte frame, 135 bits, is above both.
        assert_eq!(rx.bound_bits, Some(135));
        // 264 more bits per cycle: at 1 Mbit/s and 500 Hz, 13.2 points of load.
        let added = with_sdo.cycle_load_percent - plain.cycle_load_percent;
        assert!(
            (added - 264.0 * 500.0 / 1e6 * 100.0).abs() < 1e-9,
            "{added}"
        );
        let bits = |l: &BusLoad| l.cycle.iter().map(|f| f.nominal_bits).sum::<u32>();
        assert_eq!(bits(&with_sdo), bits(&plain) + 264);
        assert!(to_text(&with_sdo).contains("SDO_TX_1"));
        assert!(to_text(&with_sdo).contains("one expedited SDO exchange per cycle"));
        let j = to_json(&with_sdo);
        assert_eq!(j["sdo_per_cycle"], true);
        assert_eq!(j["cycle"].as_array().unwrap().len(), 9);
        assert_eq!(j["cycle_load_percent"], with_sdo.cycle_load_percent);
    }

    #[test]
    fn the_sdo_exchange_is_the_costliest_nodes_on_any_bus() {
        for nodes in 1..=16 {
            for fd in [None, Some(2e6)] {
                let setup = BusSetup {
                    nodes,
                    fd_data_bitrate_bps: fd,
                    sdo_per_cycle: true,
                    ..classic(500.0)
                };
                let load = compute(setup).unwrap();
                let [rx, tx] = [
                    &load.cycle[1 + 2 * usize::from(nodes)],
                    load.cycle.last().unwrap(),
                ];
                let chosen = rx.duration_s + tx.duration_s;
                for n in (1..=nodes).filter_map(NodeId::new) {
                    let other = frame_load(&setup, MessageKind::SdoRequest, n).duration_s
                        + frame_load(&setup, MessageKind::SdoResponse, n).duration_s;
                    assert!(other <= chosen, "node {n}, {nodes} nodes, fd {fd:?}");
                }
                assert_eq!(rx.id - 0x600, tx.id - 0x580);
            }
        }
    }
}
