//! The decoder on arbitrary frames: it never panics, refuses what is not a
//! valid message with the right error, and what it accepts re-encodes to the
//! same bytes.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use embedded_can::{ExtendedId, Id, StandardId};
use pamrig_protocol::{DecodeError, Message, MessageKind, NodeId};
use proptest::prelude::*;

fn std_id(raw: u16) -> Id {
    Id::Standard(StandardId::new(raw).unwrap())
}

/// Identifiers: mostly the protocol's own neighbourhoods, sometimes anything.
fn any_id() -> impl Strategy<Value = Id> {
    let near = prop_oneof![
        Just(0x000u16),
        Just(0x080),
        Just(0x180),
        Just(0x200),
        Just(0x580),
        Just(0x600),
        Just(0x700)
    ]
    .prop_flat_map(|base| (0u16..0x80).prop_map(move |n| base + n));
    prop_oneof![
        6 => near.prop_map(std_id),
        2 => (0u16..=StandardId::MAX.as_raw()).prop_map(std_id),
        1 => (0u32..=ExtendedId::MAX.as_raw())
            .prop_map(|raw| Id::Extended(ExtendedId::new(raw).unwrap())),
    ]
}

/// Payload lengths: the classic 0–8 most of the time, up to 64 (CAN FD) sometimes.
fn any_payload() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        8 => proptest::collection::vec(any::<u8>(), 0..=8),
        1 => proptest::collection::vec(any::<u8>(), 0..=64),
    ]
}

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5EED_0002),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config(100_000))]

    #[test]
    fn any_frame_decodes_or_is_refused_and_valid_ones_reencode_identically(
        id in any_id(),
        remote in proptest::bool::weighted(0.02),
        data in any_payload(),
    ) {
        match Message::decode_parts(id, remote, &data) {
            Ok(message) => {
                prop_assert!(!remote);
                let (payload, saturated) = message.payload();
                prop_assert!(saturated.is_empty());
                prop_assert_eq!(payload.as_bytes(), &data[..]);
                prop_assert_eq!(std_id(message.cob_id()), id);
            }
            Err(DecodeError::UnknownId { .. }) => {
                prop_assert!(MessageKind::classify(id).is_err());
            }
            Err(DecodeError::RemoteFrame { .. }) => prop_assert!(remote),
            Err(DecodeError::WrongLength { kind, expected, actual }) => {
                prop_assert_eq!(kind.payload_len(), expected);
                prop_assert_eq!(actual, data.len());
                prop_assert_ne!(actual, usize::from(expected));
            }
            Err(DecodeError::ReservedBits { kind, bits }) => {
                prop_assert_ne!(bits & kind.reserved_mask(), 0);
            }
            Err(DecodeError::OutOfRange { kind, signal, .. }) => {
                prop_assert!(kind.signals().iter().any(|s| s.name == signal));
            }
        }
    }
}

#[test]
fn errors_name_what_is_wrong() {
    let sample = std_id(0x183);
    let valid = [0x60, 0xEA, 0xD4, 0x30, 0x00, 0x00, 0x07, 0x00];
    assert!(Message::decode_parts(sample, false, &valid).is_ok());

    assert_eq!(
        Message::decode_parts(sample, false, &valid[..7]),
        Err(DecodeError::WrongLength {
            kind: MessageKind::Sample,
            expected: 8,
            actual: 7
        })
    );
    let mut reserved = valid;
    reserved[7] = 0x80;
    assert_eq!(
        Message::decode_parts(sample, false, &reserved),
        Err(DecodeError::ReservedBits {
            kind: MessageKind::Sample,
            bits: 1 << 63
        })
    );
    let mut stale_counter = valid;
    stale_counter[6] = 0;
    assert_eq!(
        Message::decode_parts(sample, false, &stale_counter),
        Err(DecodeError::OutOfRange {
            kind: MessageKind::Sample,
            signal: "sync_counter",
            raw: 0
        })
    );
    let mut too_much_pressure = valid;
    too_much_pressure[2..4].copy_from_slice(&32_501i16.to_le_bytes());
    assert_eq!(
        Message::decode_parts(sample, false, &too_much_pressure),
        Err(DecodeError::OutOfRange {
            kind: MessageKind::Sample,
            signal: "pressure",
            raw: 32_501
        })
    );
    assert_eq!(
        Message::decode_parts(std_id(0x191), false, &valid),
        Err(DecodeError::UnknownId {
            id: 0x191,
            extended: false
        })
    );
    assert_eq!(
        Message::decode_parts(sample, true, &[]),
        Err(DecodeError::RemoteFrame { id: 0x183 })
    );
}

#[test]
fn enumerations_refuse_values_they_do_not_define() {
    let nmt = std_id(0x000);
    assert!(Message::decode_parts(nmt, false, &[0x01, 0x00]).is_ok());
    assert!(matches!(
        Message::decode_parts(nmt, false, &[0x03, 0x00]),
        Err(DecodeError::OutOfRange {
            signal: "command",
            ..
        })
    ));
    assert!(matches!(
        Message::decode_parts(nmt, false, &[0x01, 17]),
        Err(DecodeError::OutOfRange {
            signal: "node_id",
            ..
        })
    ));
    let heartbeat = std_id(0x701);
    assert!(Message::decode_parts(heartbeat, false, &[0x05, 1]).is_ok());
    assert!(matches!(
        Message::decode_parts(heartbeat, false, &[0x06, 1]),
        Err(DecodeError::OutOfRange {
            signal: "nmt_state",
            ..
        })
    ));
    let setpoint = std_id(0x201);
    let mut data = [0u8, 0, 0, 0, 0, 0, 1, 3];
    assert!(matches!(
        Message::decode_parts(setpoint, false, &data),
        Err(DecodeError::OutOfRange { signal: "mode", .. })
    ));
    data[7] = 0x12;
    assert!(matches!(
        Message::decode_parts(setpoint, false, &data),
        Err(DecodeError::ReservedBits { .. })
    ));
    let emcy = std_id(0x081);
    assert!(matches!(
        Message::decode_parts(emcy, false, &[0, 0x50, 0x40, 0, 0, 0, 0, 0]),
        Err(DecodeError::ReservedBits { .. })
    ));
    let sync = std_id(0x080);
    assert!(matches!(
        Message::decode_parts(sync, false, &[]),
        Err(DecodeError::WrongLength { .. })
    ));
    assert!(matches!(
        Message::decode_parts(sync, false, &[241]),
        Err(DecodeError::OutOfRange {
            signal: "counter",
            ..
        })
    ));
}

#[test]
fn every_node_has_its_own_identifiers() {
    for node in NodeId::all() {
        let data = [0x05, 1];
        let Ok(Message::Heartbeat(n, _)) =
            Message::decode_parts(std_id(0x700 + u16::from(node.get())), false, &data)
        else {
            panic!("heartbeat of node {node} not decoded");
        };
        assert_eq!(n, node);
    }
}
