//! `protocol/pamrig.dbc` describes exactly what the Rust codec puts on the wire.
//!
//! The DBC is read with the `can-dbc` parser and its signals are packed and
//! unpacked here by an implementation of the DBC rules of this file's own,
//! independent of the protocol crate's bit packing.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeSet;

use can_dbc::{ByteOrder, Dbc, MessageId, NumericValue, ValDescription, ValueType};
use pamrig_protocol::MemFrame;
use pamrig_protocol::lss::{self, LssRequest, LssResponse};
use pamrig_protocol::{Message, MessageKind, NodeId};
use pamrig_tests::arb;
use proptest::prelude::*;

fn dbc() -> Dbc {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../protocol/pamrig.dbc");
    let text = std::fs::read_to_string(path).expect("read pamrig.dbc");
    Dbc::try_from(text.as_str()).expect("parse pamrig.dbc")
}

fn numeric(v: &NumericValue) -> f64 {
    match *v {
        NumericValue::Uint(u) => u as f64,
        NumericValue::Int(i) => i as f64,
        NumericValue::Double(d) => d,
    }
}

/// Reads a signal's raw value from a payload, by the DBC's rules.
fn dbc_extract(s: &can_dbc::Signal, data: &[u8]) -> i64 {
    let bit = |pos: u64| -> u64 {
        let byte = data.get((pos / 8) as usize).copied().unwrap_or(0);
        u64::from(byte >> (pos % 8) & 1)
    };
    let mut raw = 0u64;
    match s.byte_order {
        ByteOrder::LittleEndian => {
            for k in 0..s.size {
                raw |= bit(s.start_bit + k) << k;
            }
        }
        ByteOrder::BigEndian => {
            let mut pos = s.start_bit;
            for _ in 0..s.size {
                raw = raw << 1 | bit(pos);
                pos = if pos.is_multiple_of(8) {
                    pos + 15
                } else {
                    pos - 1
                };
            }
        }
    }
    if s.value_type == ValueType::Signed && raw >> (s.size - 1) & 1 == 1 {
        (raw | !((1u64 << s.size) - 1)) as i64
    } else {
        raw as i64
    }
}

/// Writes a signal's raw value into a payload, by the DBC's rules.
fn dbc_insert(s: &can_dbc::Signal, data: &mut [u8], raw: i64) {
    let mut set = |pos: u64, v: u64| {
        if let Some(byte) = data.get_mut((pos / 8) as usize) {
            *byte = (*byte & !(1 << (pos % 8))) | ((v as u8) << (pos % 8));
        }
    };
    let raw = raw as u64;
    match s.byte_order {
        ByteOrder::LittleEndian => {
            for k in 0..s.size {
                set(s.start_bit + k, raw >> k & 1);
            }
        }
        ByteOrder::BigEndian => {
            let mut pos = s.start_bit;
            for k in (0..s.size).rev() {
                set(pos, raw >> k & 1);
                pos = if pos.is_multiple_of(8) {
                    pos + 15
                } else {
                    pos - 1
                };
            }
        }
    }
}

fn dbc_message(dbc: &Dbc, id: u16) -> &can_dbc::Message {
    dbc.messages
        .iter()
        .find(|m| m.id == MessageId::Standard(id))
        .unwrap_or_else(|| panic!("no DBC message for id 0x{id:03X}"))
}

/// One sample message of each kind for each node, to name all the protocol's messages.
fn every_protocol_message() -> Vec<Message> {
    use pamrig_protocol::*;
    let sync = SyncCounter::FIRST;
    let mut all = vec![
        Message::Nmt(NmtCommand {
            command: NmtCommandSpecifier::Start,
            target: NmtTarget::All,
        }),
        Message::Sync(sync),
    ];
    for n in NodeId::all() {
        all.push(Message::Emergency(
            n,
            Emergency {
                code: ErrorCode::NO_ERROR,
                register: ErrorRegister::empty(),
                data: [0; 5],
            },
        ));
        all.push(Message::Sample(
            n,
            NodeSample {
                contraction_m: 0.0,
                pressure_pa: 0.0,
                duty_cmd: 0.0,
                sync,
                status: StatusFlags::empty(),
            },
        ));
        all.push(Message::Setpoint(
            n,
            NodeSetpoint {
                p_d_pa: 0.0,
                p_dot_dc_pa_s: 0.0,
                coupling_m3_s: 0.0,
                sync,
                mode: SetpointMode::Hold,
            },
        ));
        all.push(Message::SdoResponse(n, SdoFrame([0; 8])));
        all.push(Message::SdoRequest(n, SdoFrame([0; 8])));
        all.push(Message::Heartbeat(n, Heartbeat::new(NmtState::BootUp)));
    }
    all
}

#[test]
fn dbc_has_exactly_one_message_per_protocol_identifier_with_name_and_length() {
    let dbc = dbc();
    let mut rust: BTreeSet<(u32, String, u64)> = every_protocol_message()
        .iter()
        .map(|m| {
            (
                u32::from(m.cob_id()),
                m.dbc_name().to_string(),
                u64::from(m.kind().payload_len()),
            )
        })
        .collect();
    let protocol_messages = rust.len();
    for (id, name) in LSS_FRAMES {
        rust.insert((u32::from(id), name.to_owned(), 8));
    }
    let file: BTreeSet<(u32, String, u64)> = dbc
        .messages
        .iter()
        .map(|m| (m.id.raw(), m.name.clone(), m.size))
        .collect();
    assert_eq!(protocol_messages, 2 + 6 * usize::from(NodeId::MAX));
    assert_eq!(file, rust);
}

/// The LSS frames (CiA 305) the DBC names beside the protocol's messages.
const LSS_FRAMES: [(u16, &str); 2] = [
    (lss::LSS_MASTER_ID, lss::LSS_MASTER_NAME),
    (lss::LSS_SLAVE_ID, lss::LSS_SLAVE_NAME),
];

fn is_lss(id: u16) -> bool {
    LSS_FRAMES.iter().any(|(lss_id, _)| *lss_id == id)
}

/// Whether LSS's own codec takes an LSS frame's bytes.
fn lss_decodes(id: u16, data: &[u8]) -> bool {
    if id == lss::LSS_MASTER_ID {
        LssRequest::decode(data).is_ok()
    } else {
        LssResponse::decode(data).is_ok()
    }
}

#[test]
fn dbc_lss_signals_are_the_ones_pamrig_decode_reads() {
    let dbc = dbc();
    for (id, name) in LSS_FRAMES {
        let file = dbc_message(&dbc, id);
        assert_eq!(file.name, name);
        assert_eq!(file.signals.len(), lss::LSS_SIGNALS.len(), "{name}");
        for (f, r) in file.signals.iter().zip(&lss::LSS_SIGNALS) {
            assert_eq!(f.name, r.name, "{name}");
            assert_eq!(
                (f.start_bit, f.size),
                (u64::from(r.start_bit), u64::from(r.bits))
            );
            assert_eq!(f.byte_order, ByteOrder::LittleEndian);
            assert_eq!(f.value_type, ValueType::Unsigned);
            assert_eq!(
                (numeric(&f.min), numeric(&f.max)),
                (r.min(), r.max()),
                "{name}.{}",
                f.name
            );
        }
        // Every frame either side sends has the signals' values.
        let frames: Vec<[u8; 8]> = if id == lss::LSS_MASTER_ID {
            vec![
                LssRequest::FastScan {
                    id_number: 0x0102_0304,
                    bit_checked: 0x80,
                    sub: lss::AddressPart::VendorId,
                    next: lss::AddressPart::ProductCode,
                }
                .encode(),
                LssRequest::ConfigureNodeId { node_id: 3 }.encode(),
            ]
        } else {
            vec![
                LssResponse::IdentifySlave.encode(),
                LssResponse::Inquired {
                    what: lss::Inquire::Address(lss::AddressPart::Serial),
                    value: 0xCAFE_F00D,
                }
                .encode(),
            ]
        };
        for data in frames {
            let rust = lss::signal_values(&data).expect("8 bytes");
            for (f, v) in file.signals.iter().zip(&rust) {
                assert_eq!(dbc_extract(f, &data), v.raw, "{name}.{}", f.name);
            }
        }
    }
}

#[test]
fn dbc_version_names_the_protocol_version_the_nodes_report() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../protocol/pamrig.dbc");
    let text = std::fs::read_to_string(path).expect("read pamrig.dbc");
    let first = text.lines().next().unwrap_or_default();
    let expected = format!(
        "VERSION \"pamrig-protocol {}\"",
        pamrig_protocol::PROTOCOL_VERSION
    );
    assert_eq!(first, expected);
}

#[test]
fn dbc_signals_have_the_rust_names_units_and_ranges() {
    let dbc = dbc();
    for m in every_protocol_message() {
        let file = dbc_message(&dbc, m.cob_id());
        let names: Vec<&str> = file.signals.iter().map(|s| s.name.as_str()).collect();
        let rust: Vec<&str> = m.kind().signals().iter().map(|s| s.name).collect();
        assert_eq!(names, rust, "signal names of {}", file.name);
        for (f, r) in file.signals.iter().zip(m.kind().signals()) {
            let ctx = format!("{}.{}", file.name, f.name);
            assert_eq!(f.unit, r.unit, "{ctx} unit");
            let tol = r.scale * 1e-9;
            assert!((numeric(&f.min) - r.min()).abs() <= tol, "{ctx} min");
            assert!((numeric(&f.max) - r.max()).abs() <= tol, "{ctx} max");
        }
    }
}

/// Checks one encoded message against the DBC: every signal the DBC reads
/// from the frame has the raw and physical value the encoder says it wrote.
fn check_against_dbc(dbc: &Dbc, m: &Message) -> Result<(), TestCaseError> {
    let encoded = m.encode::<MemFrame>().expect("encode");
    let data = pamrig_protocol::embedded_can::Frame::data(&encoded.frame);
    let file = dbc_message(dbc, m.cob_id());
    prop_assert_eq!(data.len() as u64, file.size);
    let values = m.signal_values();
    prop_assert_eq!(values.len(), file.signals.len());
    for (f, v) in file.signals.iter().zip(&values) {
        prop_assert_eq!(&f.name, v.signal.name);
        let raw = dbc_extract(f, data);
        prop_assert_eq!(raw, v.raw, "{}.{} raw", file.name, f.name);
        let physical = raw as f64 * f.factor + f.offset;
        let tol = f.factor.abs() * 1e-9;
        prop_assert!(
            (physical - v.value()).abs() <= tol,
            "{}.{}: DBC reads {physical}, encoder wrote {}",
            file.name,
            f.name,
            v.value()
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(arb::seeded(20_000))]

    #[test]
    fn dbc_reads_every_signal_the_encoder_writes(m in arb::message()) {
        check_against_dbc(&DBC, &m)?;
    }
}

static DBC: std::sync::LazyLock<Dbc> = std::sync::LazyLock::new(dbc);

/// Valid raw values of a DBC signal: its value table if it has one, else its range.
fn dbc_raw_strategy(dbc: &Dbc, id: MessageId, s: &can_dbc::Signal) -> BoxedStrategy<i64> {
    if let Some(table) = dbc.value_descriptions_for_signal(id, &s.name) {
        let ids: Vec<i64> = table.iter().map(|v| v.id).collect();
        return proptest::sample::select(ids).boxed();
    }
    let lo = ((numeric(&s.min) - s.offset) / s.factor).round() as i64;
    let hi = ((numeric(&s.max) - s.offset) / s.factor).round() as i64;
    (lo..=hi).boxed()
}

#[test]
fn every_payload_the_dbc_allows_decodes_to_the_same_raw_values() {
    let dbc = dbc();
    let mut runner = proptest::test_runner::TestRunner::new(arb::seeded(300));
    for file in &dbc.messages {
        let MessageId::Standard(id) = file.id else {
            panic!("{} uses an extended id", file.name)
        };
        let raws: Vec<BoxedStrategy<i64>> = file
            .signals
            .iter()
            .map(|s| dbc_raw_strategy(&dbc, file.id, s))
            .collect();
        runner
            .run(&raws, |raws| {
                let mut data = vec![0u8; file.size as usize];
                for (s, raw) in file.signals.iter().zip(&raws) {
                    dbc_insert(s, &mut data, *raw);
                }
                let frame = <MemFrame as pamrig_protocol::embedded_can::Frame>::new(
                    pamrig_protocol::embedded_can::StandardId::new(id).expect("id"),
                    &data,
                )
                .expect("frame");
                if is_lss(id) {
                    let rust = lss::signal_values(&data).ok_or_else(|| {
                        TestCaseError::fail(format!("{}: not 8 bytes", file.name))
                    })?;
                    for (s, v) in file.signals.iter().zip(&rust) {
                        prop_assert_eq!(dbc_extract(s, &data), v.raw, "{}.{}", file.name, s.name);
                    }
                    return Ok(());
                }
                let kind = MessageKind::classify(pamrig_protocol::embedded_can::Frame::id(&frame))
                    .map(|(k, _)| k)
                    .map_err(|e| TestCaseError::fail(e.to_string()))?;
                // Reserved bits are zero on the wire; the DBC does not list them.
                let word = u64::from_le_bytes({
                    let mut b = [0u8; 8];
                    b[..data.len()].copy_from_slice(&data);
                    b
                }) & !kind.reserved_mask();
                let data = word.to_le_bytes()[..data.len()].to_vec();
                let frame = <MemFrame as pamrig_protocol::embedded_can::Frame>::new(
                    pamrig_protocol::embedded_can::StandardId::new(id).expect("id"),
                    &data,
                )
                .expect("frame");
                let decoded = Message::decode(&frame)
                    .map_err(|e| TestCaseError::fail(format!("{}: {e}", file.name)))?;
                let name = decoded.dbc_name();
                prop_assert_eq!(name.as_str(), file.name.as_str());
                for (s, v) in file.signals.iter().zip(decoded.signal_values()) {
                    prop_assert_eq!(dbc_extract(s, &data), v.raw, "{}.{}", file.name, s.name);
                }
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{}: {e}", file.name));
    }
}

#[test]
fn dbc_value_tables_name_every_enumerated_value_the_decoder_accepts() {
    let dbc = dbc();
    for file in &dbc.messages {
        for s in &file.signals {
            let Some(table) = dbc.value_descriptions_for_signal(file.id, &s.name) else {
                continue;
            };
            let listed: BTreeSet<i64> = table.iter().map(|v: &ValDescription| v.id).collect();
            let accepted: BTreeSet<i64> = (0..1i64 << s.size.min(8))
                .filter(|raw| {
                    let mut data = vec![0u8; file.size as usize];
                    dbc_insert(s, &mut data, *raw);
                    // Other signals at valid values: a SYNC counter of 1 where there is one.
                    for other in file.signals.iter().filter(|o| o.name.ends_with("counter")) {
                        dbc_insert(other, &mut data, 1);
                    }
                    let MessageId::Standard(id) = file.id else {
                        return false;
                    };
                    if is_lss(id) {
                        return lss_decodes(id, &data);
                    }
                    pamrig_protocol::embedded_can::StandardId::new(id)
                        .map(|sid| Message::decode_parts(sid.into(), false, &data).is_ok())
                        .unwrap_or(false)
                })
                .collect();
            assert_eq!(listed, accepted, "{}.{}", file.name, s.name);
        }
    }
}
