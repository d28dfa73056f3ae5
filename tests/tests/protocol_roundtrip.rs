//! Typed messages survive encode → frame → decode on every frame type the
//! project uses, within half a resolution step, and saturation is reported
//! exactly when a value lies outside its range.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig_protocol::MemFrame;
use pamrig_protocol::{Message, NodeSetpoint, Signal};
use pamrig_tests::arb;
use proptest::prelude::*;
use socketcan::{CanFdFrame, CanFrame};

/// Whether `value` had to be clamped into the signal's range.
fn outside(signal: &Signal, value: f32) -> bool {
    let half = signal.scale / 2.0;
    !(value.is_finite()
        && f64::from(value) >= signal.min() - half
        && f64::from(value) < signal.max() + half)
}

/// Half a resolution step, plus what f32 arithmetic on the value can add.
fn close(signal: &Signal, sent: f32, got: f32) -> bool {
    let f32_error = f64::from(sent.abs()) * 2.0 * f64::from(f32::EPSILON);
    (f64::from(sent) - f64::from(got)).abs() <= signal.scale * 0.5 + f32_error
}

/// Checks one field after a round trip; returns whether it was saturated.
fn check_field(
    signal: &Signal,
    name: &str,
    sent: f32,
    got: f32,
    saturated: &pamrig_protocol::Saturation,
) -> Result<bool, TestCaseError> {
    prop_assert_eq!(signal.name, name);
    let clamped = outside(signal, sent);
    prop_assert_eq!(saturated.contains(name), clamped, "{} = {}", name, sent);
    if !clamped {
        prop_assert!(close(signal, sent, got), "{name}: {sent} → {got}");
    }
    Ok(clamped)
}

proptest! {
    #![proptest_config(arb::seeded(20_000))]

    #[test]
    fn decode_of_encode_is_the_quantized_message(m in arb::message()) {
        let encoded = m.encode::<MemFrame>().unwrap();
        let decoded = Message::decode(&encoded.frame).unwrap();
        prop_assert_eq!(decoded.signal_values(), m.signal_values());
        // Encoding is idempotent: the decoded message re-encodes to the same frame.
        prop_assert_eq!(decoded.encode::<MemFrame>().unwrap().frame, encoded.frame);

        let classic = m.encode::<CanFrame>().unwrap();
        prop_assert_eq!(Message::decode(&classic.frame).unwrap(), decoded);
        let fd = m.encode::<CanFdFrame>().unwrap();
        prop_assert_eq!(Message::decode(&fd.frame).unwrap(), decoded);
    }

    #[test]
    fn sample_values_come_back_within_half_a_step_or_saturate(
        node in arb::node_id(),
        s in arb::sample(),
    ) {
        let m = Message::Sample(node, s);
        let encoded = m.encode::<MemFrame>().unwrap();
        let Ok(Message::Sample(n, back)) = Message::decode(&encoded.frame) else {
            return Err(TestCaseError::fail("not a sample"));
        };
        prop_assert_eq!(n, node);
        let sig = Message::Sample(node, s).kind().signals();
        let fields: [(&str, f32, f32); 3] = [
            ("contraction", s.contraction_m, back.contraction_m),
            ("pressure", s.pressure_pa, back.pressure_pa),
            ("duty_cmd", s.duty_cmd, back.duty_cmd),
        ];
        for ((name, sent, got), signal) in fields.into_iter().zip(sig) {
            if check_field(signal, name, sent, got, &encoded.saturated)? {
                prop_assert!(f64::from(got) >= signal.min() && f64::from(got) <= signal.max());
            }
        }
        prop_assert_eq!(back.sync, s.sync);
        prop_assert_eq!(back.status, s.status);
    }

    #[test]
    fn setpoint_values_come_back_within_half_a_step_or_saturate(
        node in arb::node_id(),
        s in arb::setpoint(),
    ) {
        let m = Message::Setpoint(node, s);
        let encoded = m.encode::<CanFrame>().unwrap();
        let Ok(Message::Setpoint(n, back)) = Message::decode(&encoded.frame) else {
            return Err(TestCaseError::fail("not a setpoint"));
        };
        prop_assert_eq!(n, node);
        let sig = m.kind().signals();
        let fields: [(&str, f32, f32); 3] = [
            ("p_d", s.p_d_pa, back.p_d_pa),
            ("p_dot_dc", s.p_dot_dc_pa_s, back.p_dot_dc_pa_s),
            ("coupling", s.coupling_m3_s, back.coupling_m3_s),
        ];
        for ((name, sent, got), signal) in fields.into_iter().zip(sig) {
            check_field(signal, name, sent, got, &encoded.saturated)?;
        }
        prop_assert_eq!(back.sync, s.sync);
        prop_assert_eq!(back.mode, s.mode);
    }
}

#[test]
fn a_setpoint_above_the_pressure_limit_is_clamped_to_it_and_flagged() {
    use pamrig_protocol::{MAX_SETPOINT_PA, NodeId, SetpointMode, SyncCounter};
    let node = NodeId::new(1).unwrap();
    let m = Message::Setpoint(
        node,
        NodeSetpoint {
            p_d_pa: 900_000.0,
            p_dot_dc_pa_s: 0.0,
            coupling_m3_s: 0.0,
            sync: SyncCounter::FIRST,
            mode: SetpointMode::Control,
        },
    );
    let encoded = m.encode::<MemFrame>().unwrap();
    assert_eq!(encoded.saturated.signals().collect::<Vec<_>>(), ["p_d"]);
    let Ok(Message::Setpoint(_, back)) = Message::decode(&encoded.frame) else {
        panic!("not a setpoint");
    };
    assert_eq!(back.p_d_pa, MAX_SETPOINT_PA);
}
