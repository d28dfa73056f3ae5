//! Proptest strategies that produce every kind of protocol message.
//!
//! Physical values range past the signals' limits (and include NaN and the
//! infinities) so saturation is exercised as well as the normal range.

use pamrig_protocol::{
    Emergency, ErrorCode, ErrorRegister, Heartbeat, Message, NmtCommand, NmtCommandSpecifier,
    NmtState, NmtTarget, NodeId, NodeSample, NodeSetpoint, SetpointMode, StatusFlags, SyncCounter,
};
use proptest::prelude::*;

/// Any node id, 1..=16.
pub fn node_id() -> impl Strategy<Value = NodeId> {
    (NodeId::MIN..=NodeId::MAX).prop_filter_map("node id", NodeId::new)
}

/// Any SYNC counter, 1..=240.
pub fn sync_counter() -> impl Strategy<Value = SyncCounter> {
    (1u8..=SyncCounter::OVERFLOW).prop_filter_map("counter", SyncCounter::new)
}

/// A physical value mostly in `lo..hi`, sometimes far outside, NaN or infinite.
pub fn physical(lo: f32, hi: f32) -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => lo..hi,
        1 => -1.0e9f32..1.0e9,
        1 => prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY)],
    ]
}

/// Any NMT command.
pub fn nmt() -> impl Strategy<Value = NmtCommand> {
    (
        proptest::sample::select(NmtCommandSpecifier::ALL.to_vec()),
        proptest::option::of(node_id()),
    )
        .prop_map(|(command, node)| NmtCommand {
            command,
            target: node.map_or(NmtTarget::All, NmtTarget::Node),
        })
}

/// Any emergency.
pub fn emergency() -> impl Strategy<Value = Emergency> {
    (any::<u16>(), any::<u8>(), any::<[u8; 5]>()).prop_map(|(code, register, data)| Emergency {
        code: ErrorCode(code),
        register: ErrorRegister::from_bits_truncate(register),
        data,
    })
}

/// Any sample, including out-of-range values.
pub fn sample() -> impl Strategy<Value = NodeSample> {
    (
        physical(-0.05, 0.35),
        physical(-150_000.0, 700_000.0),
        physical(-1.2, 1.2),
        sync_counter(),
        any::<u8>(),
    )
        .prop_map(
            |(contraction_m, pressure_pa, duty_cmd, sync, status)| NodeSample {
                contraction_m,
                pressure_pa,
                duty_cmd,
                sync,
                status: StatusFlags::from_bits_truncate(status),
            },
        )
}

/// Any setpoint, including out-of-range values.
pub fn setpoint() -> impl Strategy<Value = NodeSetpoint> {
    (
        physical(-50_000.0, 700_000.0),
        physical(-4.0e6, 4.0e6),
        physical(-4.0e-3, 4.0e-3),
        sync_counter(),
        proptest::sample::select(vec![
            SetpointMode::Hold,
            SetpointMode::Control,
            SetpointMode::Vent,
        ]),
    )
        .prop_map(
            |(p_d_pa, p_dot_dc_pa_s, coupling_m3_s, sync, mode)| NodeSetpoint {
                p_d_pa,
                p_dot_dc_pa_s,
                coupling_m3_s,
                sync,
                mode,
            },
        )
}

/// Any heartbeat.
pub fn heartbeat() -> impl Strategy<Value = Heartbeat> {
    (
        proptest::sample::select(NmtState::ALL.to_vec()),
        any::<u8>(),
    )
        .prop_map(|(state, protocol_version)| Heartbeat {
            state,
            protocol_version,
        })
}

/// Any message of any kind for any node.
pub fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        nmt().prop_map(Message::Nmt),
        sync_counter().prop_map(Message::Sync),
        (node_id(), emergency()).prop_map(|(n, e)| Message::Emergency(n, e)),
        (node_id(), sample()).prop_map(|(n, s)| Message::Sample(n, s)),
        (node_id(), setpoint()).prop_map(|(n, s)| Message::Setpoint(n, s)),
        (node_id(), heartbeat()).prop_map(|(n, h)| Message::Heartbeat(n, h)),
        (node_id(), any::<[u8; 8]>())
            .prop_map(|(n, b)| Message::SdoResponse(n, pamrig_protocol::SdoFrame(b))),
        (node_id(), any::<[u8; 8]>())
            .prop_map(|(n, b)| Message::SdoRequest(n, pamrig_protocol::SdoFrame(b))),
    ]
}

/// Proptest configuration with a fixed seed, so a run is repeatable.
pub fn seeded(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x9A3_2026),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}
