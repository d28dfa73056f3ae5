//! A node as the host sees it: boot-up, NMT, SYNC answers, setpoints, the
//! watchdog, EMCY, and the safety rules that hold whatever the host says.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig_node_fw::config::{NodeConfig, SafeState};
use pamrig_node_fw::node::{Node, SensorFault};
use pamrig_node_fw::watchdog::TripCause;
use pamrig_protocol::embedded_can::{Frame, Id, StandardId};
use pamrig_protocol::{
    ErrorCode, MemFrame, Message, NmtCommand, NmtCommandSpecifier, NmtState, NmtTarget, NodeId,
    NodeSetpoint, SetpointMode, StatusFlags, SyncCounter,
};

const ME: u8 = 2;

fn me() -> NodeId {
    NodeId::new(ME).unwrap()
}

fn deliver(node: &mut Node, m: Message, now_us: u64) {
    let f: MemFrame = m.encode().unwrap().frame;
    node.on_frame(f.id(), false, f.data(), now_us);
}

fn nmt(node: &mut Node, command: NmtCommandSpecifier, now_us: u64) {
    deliver(
        node,
        Message::Nmt(NmtCommand {
            command,
            target: NmtTarget::All,
        }),
        now_us,
    );
}

fn drain(node: &mut Node) -> Vec<Message> {
    std::iter::from_fn(|| node.pop_transmit()).collect()
}

fn setpoint(sync: SyncCounter, p_d_pa: f32, mode: SetpointMode) -> Message {
    Message::Setpoint(
        me(),
        NodeSetpoint {
            p_d_pa,
            p_dot_dc_pa_s: 0.0,
            coupling_m3_s: 0.0,
            sync,
            mode,
        },
    )
}

/// A node booted and started, ticked once.
fn operational(config: NodeConfig) -> Node {
    let mut node = Node::new(config);
    node.tick(0, Ok(2e5), Ok(0.06));
    nmt(&mut node, NmtCommandSpecifier::Start, 0);
    drain(&mut node);
    node
}

/// Runs `cycles` SYNC cycles of 2 ms with a 1 ms tick, answering each SYNC
/// with a current setpoint when `answer(k)` says so.
fn run_cycles(
    node: &mut Node,
    t0_us: u64,
    cycles: u32,
    p: f32,
    answer: impl Fn(u32) -> bool,
) -> (u64, Vec<Message>) {
    let mut sync = SyncCounter::FIRST;
    let mut out = Vec::new();
    let mut t = t0_us;
    for k in 0..cycles {
        deliver(node, Message::Sync(sync), t);
        if answer(k) {
            deliver(node, setpoint(sync, 2e5, SetpointMode::Control), t + 300);
        }
        for _ in 0..2 {
            node.tick(t, Ok(p), Ok(0.06));
            node.valve_commands(t);
            t += 1_000;
        }
        sync = sync.next();
        out.extend(drain(node));
    }
    (t, out)
}

#[test]
fn first_tick_sends_boot_up_with_the_protocol_version_then_heartbeats() {
    let mut node = Node::new(NodeConfig::new(me()));
    assert_eq!(node.nmt_state(), NmtState::BootUp);
    node.tick(0, Ok(0.0), Ok(0.06));
    let sent = drain(&mut node);
    assert!(
        matches!(sent.as_slice(), [Message::Heartbeat(n, h)] if *n == me() && h.is_boot_up()
        && h.protocol_version == pamrig_protocol::PROTOCOL_VERSION)
    );
    assert_eq!(node.nmt_state(), NmtState::PreOperational);
    node.tick(50_000, Ok(0.0), Ok(0.06));
    assert!(drain(&mut node).is_empty());
    node.tick(100_000, Ok(0.0), Ok(0.06));
    assert!(
        matches!(drain(&mut node).as_slice(), [Message::Heartbeat(_, h)] if h.state == NmtState::PreOperational)
    );
}

#[test]
fn sync_is_answered_with_a_sample_only_when_operational() {
    let mut node = Node::new(NodeConfig::new(me()));
    node.tick(0, Ok(123_000.0), Ok(0.061));
    drain(&mut node);
    deliver(&mut node, Message::Sync(SyncCounter::FIRST), 500);
    assert!(
        drain(&mut node).is_empty(),
        "pre-operational nodes send no samples"
    );
    nmt(&mut node, NmtCommandSpecifier::Start, 600);
    let sync = SyncCounter::new(7).unwrap();
    deliver(&mut node, Message::Sync(sync), 700);
    let sent = drain(&mut node);
    let [Message::Sample(n, s)] = sent.as_slice() else {
        panic!("{sent:?}")
    };
    assert_eq!(*n, me());
    assert_eq!(s.sync, sync);
    assert_eq!(s.pressure_pa, 123_000.0);
    assert!((s.contraction_m - 0.061).abs() < 1e-7);
    nmt(&mut node, NmtCommandSpecifier::Stop, 800);
    deliver(&mut node, Message::Sync(sync.next()), 900);
    assert!(drain(&mut node).is_empty(), "stopped nodes send no samples");
}

#[test]
fn commands_for_other_nodes_are_ignored() {
    let mut node = Node::new(NodeConfig::new(me()));
    node.tick(0, Ok(0.0), Ok(0.06));
    let other = NmtCommand {
        command: NmtCommandSpecifier::Start,
        target: NmtTarget::Node(NodeId::new(3).unwrap()),
    };
    deliver(&mut node, Message::Nmt(other), 10);
    assert_eq!(node.nmt_state(), NmtState::PreOperational);
    let mine = NmtCommand {
        command: NmtCommandSpecifier::Start,
        target: NmtTarget::Node(me()),
    };
    deliver(&mut node, Message::Nmt(mine), 20);
    assert_eq!(node.nmt_state(), NmtState::Operational);
}

#[test]
fn the_acceptance_filter_takes_nmt_sync_this_nodes_setpoint_and_sdo_requests_lss_and_its_own_identifiers()
 {
    let node = Node::new(NodeConfig::new(me()));
    let accepted: Vec<u16> = (0..0x800)
        .filter(|&raw| node.accepts(Id::Standard(StandardId::new(raw).unwrap())))
        .collect();
    let me = u16::from(ME);
    // NMT, SYNC, EMCY_2, SAMPLE_2, SETPOINT_2, SDO_TX_2, SDO_RX_2,
    // HEARTBEAT_2, and the LSS master's requests.
    assert_eq!(
        accepted,
        [
            0x000,
            0x080,
            0x080 + me,
            0x180 + me,
            0x200 + me,
            0x580 + me,
            0x600 + me,
            0x700 + me,
            0x7E5
        ]
    );
    let extended = pamrig_protocol::embedded_can::ExtendedId::new(0x080).unwrap();
    assert!(!node.accepts(Id::Extended(extended)));
}

#[test]
fn watchdog_trips_after_ten_missed_setpoints_latches_and_only_nmt_clears_it() {
    let mut node = operational(NodeConfig::new(me()));
    let (t, sent) = run_cycles(&mut node, 1_000, 50, 2e5, |k| k < 20);
    assert_eq!(node.tripped(), Some(TripCause::SetpointTimeout));
    let emcy: Vec<_> = sent
        .iter()
        .filter_map(|m| match m {
            Message::Emergency(_, e) => Some(e.code),
            _ => None,
        })
        .collect();
    assert_eq!(
        emcy,
        [ErrorCode::SETPOINT_TIMEOUT],
        "exactly one EMCY for the trip"
    );
    assert!(node.status().contains(StatusFlags::WATCHDOG));
    // Safe state (hold): both valves closed, and setpoints no longer move them.
    let (t, _) = run_cycles(&mut node, t, 20, 2e5, |_| true);
    assert_eq!(node.tripped(), Some(TripCause::SetpointTimeout), "latched");
    let out = node.valve_commands(t);
    assert!(!out.fill && !out.exhaust);
    nmt(&mut node, NmtCommandSpecifier::Start, t);
    assert_eq!(node.tripped(), None);
    let sent = drain(&mut node);
    assert!(
        sent.iter()
            .any(|m| matches!(m, Message::Emergency(_, e) if e.code == ErrorCode::NO_ERROR))
    );
}

#[test]
fn a_silent_bus_trips_the_sync_watchdog_into_the_vent_safe_state() {
    let mut config = NodeConfig::new(me());
    config.safe_state = SafeState::Vent;
    let mut node = operational(config);
    let (mut t, _) = run_cycles(&mut node, 1_000, 5, 2e5, |_| true);
    while t < 100_000 {
        node.tick(t, Ok(2e5), Ok(0.06));
        t += 1_000;
    }
    assert_eq!(node.tripped(), Some(TripCause::SyncTimeout));
    let out = node.valve_commands(t);
    assert!(
        out.exhaust && !out.fill,
        "vent safe state opens the exhaust only"
    );
}

#[test]
fn overpressure_opens_the_exhaust_whatever_the_setpoint_says() {
    let mut node = operational(NodeConfig::new(me()));
    let (t, sent) = run_cycles(&mut node, 1_000, 3, 650_000.0, |_| true);
    assert!(node.status().contains(StatusFlags::OVERPRESSURE));
    assert!(
        sent.iter()
            .any(|m| matches!(m, Message::Emergency(_, e) if e.code == ErrorCode::OVERPRESSURE))
    );
    let out = node.valve_commands(t);
    assert!(out.exhaust && !out.fill);
    // A setpoint above the limit is clamped to it.
    let (t, _) = run_cycles(&mut node, t, 3, 590_000.0, |_| true);
    deliver(
        &mut node,
        setpoint(SyncCounter::FIRST, 900_000.0, SetpointMode::Control),
        t,
    );
    assert!(node.p_d_pa() <= 600_000.0);
    // Back under the limit less the hysteresis, the loop is in charge again.
    let (_, _) = run_cycles(&mut node, t, 3, 580_000.0, |_| true);
    assert!(!node.status().contains(StatusFlags::OVERPRESSURE));
}

#[test]
fn a_transducer_out_of_range_closes_the_valves_and_reports_once() {
    let mut node = operational(NodeConfig::new(me()));
    let (mut t, _) = run_cycles(&mut node, 1_000, 3, 2e5, |_| true);
    for _ in 0..5 {
        node.tick(t, Err(SensorFault::NotResponding), Ok(0.06));
        t += 1_000;
    }
    let sent = drain(&mut node);
    let codes: Vec<_> = sent
        .iter()
        .filter_map(|m| match m {
            Message::Emergency(_, e) => Some(e.code),
            _ => None,
        })
        .collect();
    assert_eq!(codes, [ErrorCode::PRESSURE_SENSOR_RANGE]);
    assert!(node.status().contains(StatusFlags::SENSOR_FAULT));
    let out = node.valve_commands(t);
    assert!(!out.fill && !out.exhaust);
    node.tick(t, Ok(f32::NAN), Ok(0.06));
    node.tick(t + 1_000, Ok(2e5), Ok(1.0));
    assert!(
        node.status().contains(StatusFlags::SENSOR_FAULT),
        "a length of 1 m is out of range"
    );
}

#[test]
fn stale_and_invalid_setpoints_are_flagged_and_reported() {
    let mut node = operational(NodeConfig::new(me()));
    let s1 = SyncCounter::FIRST;
    deliver(&mut node, Message::Sync(s1), 1_000);
    deliver(
        &mut node,
        setpoint(s1.next().next(), 2e5, SetpointMode::Control),
        1_100,
    );
    assert!(node.status().contains(StatusFlags::SETPOINT_STALE));
    let sent = drain(&mut node);
    assert!(
        sent.iter()
            .any(|m| matches!(m, Message::Emergency(_, e) if e.code == ErrorCode::SETPOINT_STALE))
    );
    // Reserved bits set in a frame on this node's setpoint identifier.
    let id = Id::Standard(StandardId::new(0x200 + u16::from(ME)).unwrap());
    node.on_frame(id, false, &[0, 0, 0, 0, 0, 0, 1, 0xF1], 1_200);
    assert!(node.status().contains(StatusFlags::SETPOINT_INVALID));
    node.on_frame(id, false, &[0, 0, 0], 1_300);
    assert_eq!(node.rejected_frames(), 2);
    // The same garbage for another node is none of this node's business.
    let other = Id::Standard(StandardId::new(0x203).unwrap());
    node.on_frame(other, false, &[0, 0, 0], 1_400);
    assert_eq!(node.rejected_frames(), 2);
    // A current setpoint clears both.
    deliver(&mut node, setpoint(s1, 2e5, SetpointMode::Control), 1_500);
    assert!(
        !node
            .status()
            .intersects(StatusFlags::SETPOINT_STALE | StatusFlags::SETPOINT_INVALID)
    );
}

#[test]
fn reset_node_returns_to_boot_up_and_says_so_again() {
    let mut node = operational(NodeConfig::new(me()));
    nmt(&mut node, NmtCommandSpecifier::ResetNode, 5_000);
    assert_eq!(node.nmt_state(), NmtState::BootUp);
    node.tick(6_000, Ok(0.0), Ok(0.06));
    assert!(matches!(drain(&mut node).as_slice(), [Message::Heartbeat(_, h)] if h.is_boot_up()));
}

#[test]
fn any_bytes_on_any_identifier_never_panic_the_node() {
    let mut node = operational(NodeConfig::new(me()));
    let mut x: u64 = 0x1234_5678;
    for k in 0..50_000u64 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let raw = if k % 2 == 0 {
            (x % 0x800) as u16
        } else {
            [0x000, 0x080, 0x202, 0x182, 0x702][(x % 5) as usize]
        };
        let len = ((x >> 20) % 9) as usize;
        let data = (x >> 8).to_le_bytes();
        node.on_frame(
            Id::Standard(StandardId::new(raw).unwrap()),
            (x >> 40).is_multiple_of(50),
            &data[..len],
            k * 100,
        );
        if k % 10 == 0 {
            node.tick(k * 100, Ok(((x >> 24) % 700_000) as f32), Ok(0.06));
            let out = node.valve_commands(k * 100);
            assert!(!(out.fill && out.exhaust));
        }
        drain(&mut node);
    }
}

#[test]
fn samples_carry_the_loops_duty_command_not_the_pwms_applied_duty() {
    let mut node = operational(NodeConfig::new(me()));
    let mut sync = SyncCounter::FIRST;
    let mut t = 0u64;
    let mut differs = 0;
    let mut samples = 0;
    for k in 0..200u32 {
        // Expected: the command of the last tick before this SYNC.
        let (commanded, applied) = (node.duty_cmd(), node.applied_duty());
        deliver(&mut node, Message::Sync(sync), t);
        for m in drain(&mut node) {
            if let Message::Sample(_, s) = m {
                samples += 1;
                assert!(
                    (s.duty_cmd - commanded).abs() <= 0.5e-4 + 1e-6,
                    "cycle {k}: sample {} against command {commanded}",
                    s.duty_cmd
                );
                if (commanded - applied).abs() > 0.01 {
                    differs += 1;
                }
            }
        }
        // Just below p_d: a small fill command, below the PWM's minimum pulse.
        deliver(
            &mut node,
            setpoint(sync, 2e5, SetpointMode::Control),
            t + 300,
        );
        for _ in 0..2 {
            node.tick(t, Ok(2e5 - 300.0 * (k % 3) as f32), Ok(0.06));
            node.valve_commands(t);
            t += 1_000;
        }
        sync = sync.next();
    }
    assert_eq!(samples, 200);
    assert!(
        differs > 20,
        "the command and the applied duty differ in only {differs} of 200 samples"
    );
    // Under an override the command is 0, whatever the PWM does.
    deliver(&mut node, Message::Sync(sync), t);
    drain(&mut node);
    deliver(&mut node, setpoint(sync, 2e5, SetpointMode::Vent), t + 300);
    node.tick(t + 1_000, Ok(2e5), Ok(0.06));
    assert_eq!(node.duty_cmd(), 0.0);
    assert_eq!(node.applied_duty(), -1.0);
}

fn foreign_emcys(sent: &[Message]) -> Vec<pamrig_protocol::Emergency> {
    sent.iter()
        .filter_map(|m| match m {
            Message::Emergency(n, e) if *n == me() && e.code == ErrorCode::FOREIGN_TRANSMITTER => {
                Some(*e)
            }
            _ => None,
        })
        .collect()
}

#[test]
fn frames_on_its_own_identifiers_are_counted_reported_once_and_cleared_when_quiet() {
    // Pre-operational, so that a second without SYNC trips no watchdog.
    let mut node = Node::new(NodeConfig::new(me()));
    node.tick(0, Ok(2e5), Ok(0.06));
    drain(&mut node);
    let own_sample = Id::Standard(StandardId::new(0x180 + u16::from(ME)).unwrap());
    let own_heartbeat = Id::Standard(StandardId::new(0x700 + u16::from(ME)).unwrap());
    let own_emcy = Id::Standard(StandardId::new(0x080 + u16::from(ME)).unwrap());
    // Other nodes' identifiers are not this node's: not counted.
    for raw in [0x181, 0x183, 0x701, 0x083] {
        node.on_frame(
            Id::Standard(StandardId::new(raw).unwrap()),
            false,
            &[0; 8],
            500,
        );
    }
    assert_eq!(node.foreign_frames(), 0);
    assert!(foreign_emcys(&drain(&mut node)).is_empty());

    // A well-formed sample with this node's identity, then garbage on its
    // heartbeat and EMCY identifiers, remote frames included.
    node.on_frame(own_sample, false, &[1, 2, 3, 4, 5, 6, 7, 0], 1_000);
    let sent = drain(&mut node);
    let emcy = foreign_emcys(&sent);
    assert_eq!(emcy.len(), 1, "{sent:?}");
    assert_eq!(
        emcy[0].data[1..5],
        [0x82, 0x01, 1, 0],
        "identifier 0x182, count 1"
    );
    assert!(
        emcy[0]
            .register
            .contains(pamrig_protocol::ErrorRegister::COMMUNICATION)
    );
    node.on_frame(own_heartbeat, false, &[5], 2_000);
    node.on_frame(own_emcy, true, &[], 3_000);
    assert_eq!(node.foreign_frames(), 3);
    assert!(
        foreign_emcys(&drain(&mut node)).is_empty(),
        "reported once while it lasts"
    );
    // A foreign frame is not acted on: no state change, no trip.
    assert_eq!(node.nmt_state(), NmtState::PreOperational);
    assert_eq!(node.tripped(), None);

    // Quiet for less than the hold time: still active; then cleared.
    node.tick(
        3_000 + pamrig_node_fw::node::FOREIGN_QUIET_US - 1,
        Ok(2e5),
        Ok(0.06),
    );
    assert!(
        drain(&mut node)
            .iter()
            .all(|m| !matches!(m, Message::Emergency(..)))
    );
    let t = 3_000 + pamrig_node_fw::node::FOREIGN_QUIET_US;
    node.tick(t, Ok(2e5), Ok(0.06));
    let sent = drain(&mut node);
    assert!(
        sent.iter()
            .any(|m| matches!(m, Message::Emergency(_, e) if e.code == ErrorCode::NO_ERROR)),
        "{sent:?}"
    );
    // The next one is reported again, with the running count.
    node.on_frame(own_sample, false, &[0; 8], t + 10);
    let emcy = foreign_emcys(&drain(&mut node));
    assert_eq!(emcy.len(), 1);
    assert_eq!(emcy[0].data[3..5], [4, 0]);
}

#[test]
fn any_setpoint_the_node_takes_is_clamped_to_its_configured_pressure_limit() {
    // Whoever sent it (the host, or a transmitter that guessed the SYNC
    // counter): the loop never follows a p_d above the node's own limit.
    let mut config = NodeConfig::new(me());
    config.limits.max_pressure_pa_gauge = 300_000.0;
    let mut node = operational(config);
    let mut sync = SyncCounter::FIRST;
    let mut t = 1_000u64;
    let mut highest: f32 = 0.0;
    for _ in 0..100 {
        deliver(&mut node, Message::Sync(sync), t);
        let sp = NodeSetpoint {
            p_d_pa: 600_000.0,
            p_dot_dc_pa_s: 3.0e6,
            coupling_m3_s: 0.0,
            sync,
            mode: SetpointMode::Control,
        };
        deliver(&mut node, Message::Setpoint(me(), sp), t + 300);
        for _ in 0..2 {
            node.tick(t, Ok(2e5), Ok(0.06));
            highest = highest.max(node.p_d_pa());
            t += 1_000;
        }
        sync = sync.next();
        drain(&mut node);
    }
    assert!(highest > 0.0, "the loop never ran");
    assert!(
        highest <= 300_000.0,
        "p_d {highest} Pa above the 300 kPa limit"
    );
}

/// The duty commands of 400 ticks (1 ms) at p_d = 2 bar with a pressure
/// reading that carries a ripple at the PWM frequency (50 Hz) and a slower
/// offset, SYNC and setpoint every 2 ms.
fn duty_under_ripple(per_period: bool) -> Vec<f32> {
    let mut config = NodeConfig::new(me());
    config.duty_per_period = per_period;
    let mut node = operational(config);
    let mut sync = SyncCounter::FIRST;
    let mut t = 1_000u64;
    let mut duties = Vec::new();
    for k in 0..200u32 {
        deliver(&mut node, Message::Sync(sync), t);
        deliver(
            &mut node,
            setpoint(sync, 2e5, SetpointMode::Control),
            t + 300,
        );
        for _ in 0..2 {
            let phase = (t % 20_000) as f32 / 20_000.0 * core::f32::consts::TAU;
            let slow = if k < 100 { -2_000.0 } else { -4_000.0 };
            node.tick(t, Ok(2e5 + slow + 3_000.0 * phase.sin()), Ok(0.06));
            node.valve_commands(t);
            duties.push(node.duty_cmd());
            t += 1_000;
        }
        sync = sync.next();
        drain(&mut node);
    }
    duties
}

#[test]
fn the_per_period_duty_changes_once_a_pwm_period_and_ignores_the_pwm_ripple() {
    let every_tick = duty_under_ripple(false);
    let per_period = duty_under_ripple(true);
    let changes = |d: &[f32]| d.windows(2).filter(|w| w[0] != w[1]).count();
    // 400 ticks are 20 PWM periods.
    assert!(
        changes(&per_period) <= 20,
        "per-period duty changed {} times in 20 periods",
        changes(&per_period)
    );
    assert!(changes(&every_tick) > 100, "{}", changes(&every_tick));
    // The ripple averages out over a period: within each half of the run
    // (one offset each) the per-period duty barely moves after its first
    // periods, where the every-tick duty follows the ripple.
    let spread = |d: &[f32]| {
        let (lo, hi) = d
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
        hi - lo
    };
    let (late_first, late_second) = (&per_period[120..200], &per_period[320..400]);
    let (tick_first, tick_second) = (&every_tick[120..200], &every_tick[320..400]);
    assert!(
        spread(late_first) < 0.2 * spread(tick_first)
            && spread(late_second) < 0.2 * spread(tick_second),
        "per-period spread {} / {}, every tick {} / {}",
        spread(late_first),
        spread(late_second),
        spread(tick_first),
        spread(tick_second)
    );
    // Both fill: the pressure is below p_d on average.
    assert!(per_period[399] > 0.0 && every_tick[399] > 0.0);
}
