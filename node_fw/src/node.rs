//! One driver node: NMT, SYNC answers, setpoints, supervision, the pressure loop and the valves.
//!
//! The node is driven from outside with time as an argument: frames go in
//! through [`Node::on_frame`], the control loop runs in [`Node::tick`] at
//! the node's rate, the valves follow [`Node::valve_commands`] (as often as
//! the PWM timer needs), and frames to send come out of the transmit queue.
//!
//! Whatever the host says, the node keeps its own safety rules: p_d is
//! clamped to [atmosphere, 0.6 MPa gauge]; above 0.6 MPa the exhaust opens;
//! a tripped watchdog latches the configured safe state until an NMT
//! command; a transducer out of range closes the valves.
//!
//! The node also listens on its own identifiers (EMCY_n, SAMPLE_n,
//! SDO_TX_n, HEARTBEAT_n): its CAN controller does not receive what it sends itself,
//! so a frame there comes from another transmitter. It is counted and
//! reported by EMCY ([`ErrorCode::FOREIGN_TRANSMITTER`]); the fault clears
//! after [`FOREIGN_QUIET_US`] without one.
//!
//! Its settings and live values are readable and writable over SDO
//! (`0x600 + n` requests, `0x580 + n` responses) through the object
//! dictionary of [`pamrig_protocol::od`]; [`objects`] maps the table's
//! entries to the node's configuration and state.

use heapless::Deque;
use pamrig_protocol::embedded_can::Id;
use pamrig_protocol::{
    DecodeError, Emergency, ErrorCode, ErrorRegister, Heartbeat, Message, MessageKind, NmtState,
    NodeSample, Owner, SetpointMode, StatusFlags, SyncCounter,
};

use crate::config::{NodeConfig, SafeState};
use crate::nmt::{Nmt, NmtEffect};
use crate::pressure_loop::{ActiveSetpoint, PressureLoop};
use crate::program::{NoProgramStore, ProgramSink};
use crate::pwm::{Override, Pwm, PwmOutput};
use crate::sdo_server::SdoServer;
use crate::watchdog::{SetpointCheck, TripCause, Watchdog};

mod lss;
pub mod objects;

pub use lss::{
    BitRateSwitch, DEFAULT_BIT_RATE_INDEX, LssRecord, lss_address, lss_response_id, serial_from_uid,
};
pub use objects::ErrorHistory;

/// Why a transducer gave no reading.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorFault {
    /// The reading lies outside the transducer's range.
    OutOfRange,
    /// The transducer did not answer.
    NotResponding,
}

/// Faults whose EMCY has been sent and not yet cleared.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct ActiveFaults {
    watchdog: bool,
    overpressure: bool,
    pressure_sensor: bool,
    length_sensor: bool,
    stale: bool,
    invalid: bool,
    foreign: bool,
}

impl ActiveFaults {
    fn any(&self) -> bool {
        self.watchdog
            || self.overpressure
            || self.pressure_sensor
            || self.length_sensor
            || self.stale
            || self.invalid
            || self.foreign
    }

    fn register(&self) -> ErrorRegister {
        let mut r = ErrorRegister::empty();
        if self.any() {
            r |= ErrorRegister::GENERIC;
        }
        if self.watchdog || self.stale || self.invalid || self.foreign {
            r |= ErrorRegister::COMMUNICATION;
        }
        if self.overpressure || self.pressure_sensor || self.length_sensor {
            r |= ErrorRegister::MANUFACTURER;
        }
        r
    }
}

/// Capacity of the transmit queue.
const TX_CAPACITY: usize = 16;

/// The foreign-transmitter fault clears after this long without a frame
/// on the node's own identifiers, µs; the next one reports it again.
pub const FOREIGN_QUIET_US: u64 = 1_000_000;

/// A driver node's whole state.
#[derive(Debug)]
pub struct Node {
    config: NodeConfig,
    /// The configuration a reset restores: the power-up one, or the last
    /// one stored over SDO (0x1010).
    stored: NodeConfig,
    /// The configuration of [`Node::new`], which 0x1011 restores.
    factory: NodeConfig,
    sdo: SdoServer,
    /// The last program control command taken (0x1F51).
    program_command: u8,
    /// The CiA 302-3 error code of the flash status (0x1F57 bits 1-7).
    flash_error: u8,
    errors: ErrorHistory,
    /// A save or restore waits to be written to the storage.
    save_requested: bool,
    /// The storage page holding the newest copy, and its sequence number.
    storage: Option<(crate::storage::Page, u32)>,
    /// The stored configuration was unusable: EMCY at the next tick.
    storage_fault: bool,
    nmt: Nmt,
    watchdog: Watchdog,
    pwm: Pwm,
    pressure_loop: PressureLoop,
    setpoint: Option<(ActiveSetpoint, SetpointMode)>,
    faults: ActiveFaults,
    duty_saturated: bool,
    overpressure: bool,
    tx: Deque<Message, TX_CAPACITY>,
    tx_dropped: u32,
    rejected_frames: u32,
    foreign_frames: u32,
    last_foreign_us: u64,
    next_tick_us: u64,
    next_heartbeat_us: u64,
    boot_sent: bool,
    reading: Option<(f32, f32)>,
    p_d_pa: f32,
    duty_cmd: f32,
    /// The LSS slave, with the node's LSS address.
    lss: crate::lss::LssSlave,
    /// No node id: the node waits in LSS and sends only LSS responses.
    waiting: bool,
    /// What LSS stored (kept in the settings pages).
    lss_record: Option<LssRecord>,
    /// The standard-table bit-rate index the node runs on.
    bit_rate_index: u8,
    /// A bit-rate switch the CAN controller has yet to make.
    bit_rate_switch: Option<BitRateSwitch>,
    /// The node took a node id from LSS (for the HAL's filters).
    took_node_id: bool,
    /// LSS responses to send on 0x7E4.
    lss_tx: Deque<[u8; 8], 4>,
}

impl Node {
    /// A node that has just powered up; its first tick sends the boot-up message.
    pub fn new(config: NodeConfig) -> Self {
        Self {
            config,
            stored: config,
            factory: config,
            sdo: SdoServer::new(),
            program_command: crate::program::ProgramCommand::Start.code(),
            flash_error: 0,
            errors: ErrorHistory::default(),
            save_requested: false,
            storage: None,
            storage_fault: false,
            nmt: Nmt::new(),
            watchdog: Watchdog::new(config.watchdog),
            pwm: Pwm::new(config.pwm),
            pressure_loop: PressureLoop::new(&config),
            setpoint: None,
            faults: ActiveFaults::default(),
            duty_saturated: false,
            overpressure: false,
            tx: Deque::new(),
            tx_dropped: 0,
            rejected_frames: 0,
            foreign_frames: 0,
            last_foreign_us: 0,
            next_tick_us: 0,
            next_heartbeat_us: 0,
            boot_sent: false,
            reading: None,
            p_d_pa: 0.0,
            duty_cmd: 0.0,
            lss: crate::lss::LssSlave::new(
                lss_address(0),
                Some(config.node_id),
                DEFAULT_BIT_RATE_INDEX,
            ),
            waiting: false,
            lss_record: None,
            bit_rate_index: DEFAULT_BIT_RATE_INDEX,
            bit_rate_switch: None,
            took_node_id: false,
            lss_tx: Deque::new(),
        }
    }

    /// Its configuration.
    pub fn config(&self) -> &NodeConfig {
        &self.config
    }

    /// Its NMT state.
    pub fn nmt_state(&self) -> NmtState {
        self.nmt.state()
    }

    /// The latched watchdog trip, if any.
    pub fn tripped(&self) -> Option<TripCause> {
        self.watchdog.tripped()
    }

    /// The status flags it reports.
    pub fn status(&self) -> StatusFlags {
        let f = &self.faults;
        let mut s = StatusFlags::empty();
        s.set(StatusFlags::WATCHDOG, self.watchdog.tripped().is_some());
        s.set(StatusFlags::OVERPRESSURE, self.overpressure);
        s.set(
            StatusFlags::SENSOR_FAULT,
            f.pressure_sensor || f.length_sensor,
        );
        s.set(StatusFlags::SETPOINT_STALE, f.stale);
        s.set(StatusFlags::SETPOINT_INVALID, f.invalid);
        s.set(StatusFlags::DUTY_SATURATED, self.duty_saturated);
        s
    }

    /// The pressure loop (its estimates).
    pub fn pressure_loop(&self) -> &PressureLoop {
        &self.pressure_loop
    }

    /// The p_d the loop followed at the last tick, Pa gauge.
    pub fn p_d_pa(&self) -> f32 {
        self.p_d_pa
    }

    /// The pressure loop's duty command u of (61) at the last tick, before
    /// the PWM's minimum pulse and carry; 0 while an override drives the
    /// valves. This is the duty the samples report.
    pub fn duty_cmd(&self) -> f32 {
        self.duty_cmd
    }

    /// Duty the valves deliver in the current PWM period.
    pub fn applied_duty(&self) -> f32 {
        self.pwm.applied_duty()
    }

    /// Frames on its setpoint identifier it could not decode.
    pub fn rejected_frames(&self) -> u32 {
        self.rejected_frames
    }

    /// Frames received on the node's own identifiers (EMCY_n, SAMPLE_n,
    /// SDO_TX_n, HEARTBEAT_n) since power-up or reset: another transmitter's.
    pub fn foreign_frames(&self) -> u32 {
        self.foreign_frames
    }

    /// Messages dropped because the transmit queue was full.
    pub fn tx_dropped(&self) -> u32 {
        self.tx_dropped
    }

    fn send(&mut self, message: Message) {
        if let Message::Emergency(_, e) = message
            && e.code != ErrorCode::NO_ERROR
        {
            self.errors.push(e.code);
        }
        if self.tx.push_back(message).is_err() {
            self.tx_dropped = self.tx_dropped.saturating_add(1);
        }
    }

    /// The next message to send, left in the queue.
    pub fn peek_transmit(&self) -> Option<Message> {
        self.tx.front().copied()
    }

    /// Removes and returns the next message to send.
    pub fn pop_transmit(&mut self) -> Option<Message> {
        self.tx.pop_front()
    }

    fn emergency(&mut self, code: ErrorCode, raw: i16) {
        self.emergency_data(code, raw.to_le_bytes(), [0, 0]);
    }

    /// An EMCY with node data: the SYNC counter, `raw`, `extra`.
    fn emergency_data(&mut self, code: ErrorCode, raw: [u8; 2], extra: [u8; 2]) {
        let sync = self.watchdog.current_cycle().map_or(0, SyncCounter::get);
        let emcy = Emergency {
            code,
            register: self.faults.register(),
            data: [sync, raw[0], raw[1], extra[0], extra[1]],
        };
        self.send(Message::Emergency(self.config.node_id, emcy));
    }

    /// Sets or clears one fault; an EMCY goes out when it appears, and an
    /// "error reset" EMCY when the last one clears.
    fn set_fault(
        &mut self,
        which: fn(&mut ActiveFaults) -> &mut bool,
        active: bool,
        code: ErrorCode,
        raw: i16,
    ) {
        let was_any = self.faults.any();
        let flag = which(&mut self.faults);
        if *flag == active {
            return;
        }
        *flag = active;
        if active {
            self.emergency(code, raw);
        } else if was_any && !self.faults.any() {
            self.emergency(ErrorCode::NO_ERROR, 0);
        }
    }

    fn trip(&mut self, cause: TripCause) {
        self.set_fault(|f| &mut f.watchdog, true, cause.error_code(), 0);
    }

    /// Back to the state after power-up (NMT reset node), with the stored
    /// configuration.
    fn reset_application(&mut self) {
        let (stored, factory, storage) = (self.stored, self.factory, self.storage);
        let save_requested = self.save_requested;
        let (program_command, flash_error) = (self.program_command, self.flash_error);
        let (lss, waiting, lss_record) = (self.lss, self.waiting, self.lss_record);
        let (bit_rate_index, took_node_id) = (self.bit_rate_index, self.took_node_id);
        let lss_tx = self.lss_tx.clone();
        *self = Self::new(stored);
        self.lss = lss;
        self.waiting = waiting;
        self.lss_record = lss_record;
        self.bit_rate_index = bit_rate_index;
        self.took_node_id = took_node_id;
        self.lss_tx = lss_tx;
        self.factory = factory;
        self.storage = storage;
        self.save_requested = save_requested;
        self.program_command = program_command;
        self.flash_error = flash_error;
    }

    /// A reset of the application (NMT reset node, or a bootloader that
    /// started a new image): the node boots again with its stored
    /// configuration and sends its boot-up at the next tick.
    pub fn reset(&mut self) {
        self.reset_application();
    }

    /// Handles one received frame, on a node without a program store: a
    /// program download is refused ([`NoProgramStore`]).
    pub fn on_frame(&mut self, id: Id, remote: bool, data: &[u8], now_us: u64) {
        self.on_frame_with_program(id, remote, data, now_us, &mut NoProgramStore);
    }

    /// Handles one received frame; a program download (0x1F50) and the
    /// program control commands (0x1F51) go to `program`.
    pub fn on_frame_with_program(
        &mut self,
        id: Id,
        remote: bool,
        data: &[u8],
        now_us: u64,
        program: &mut dyn ProgramSink,
    ) {
        if lss::is_lss_request(id) {
            self.on_lss(data, now_us);
            return;
        }
        if self.waiting || !self.accepts(id) {
            return;
        }
        let me = self.config.node_id;
        if Owner::of(id) == Some(Owner::Node(me)) {
            self.on_foreign(id, now_us);
            return;
        }
        let message = match Message::decode_parts(id, remote, data) {
            Ok(m) => m,
            Err(e) => {
                let setpoint_id = MessageKind::Setpoint.cob_id(me);
                if matches!(id, Id::Standard(s) if s.as_raw() == setpoint_id) {
                    self.on_bad_setpoint(e);
                }
                return;
            }
        };
        match message {
            Message::Nmt(command) => {
                if !command.target.addresses(me) {
                    return;
                }
                // Any NMT command addressed to the node clears a latched trip.
                self.watchdog.clear();
                self.set_fault(|f| &mut f.watchdog, false, ErrorCode::NO_ERROR, 0);
                match self.nmt.handle(&command, me) {
                    NmtEffect::ResetApplication => self.reset_application(),
                    NmtEffect::ResetCommunication => {
                        self.boot_sent = false;
                        self.watchdog.disarm();
                        self.setpoint = None;
                    }
                    NmtEffect::Entered(NmtState::Operational) => self.watchdog.arm(now_us),
                    NmtEffect::Entered(_) => {
                        self.watchdog.disarm();
                        self.setpoint = None;
                    }
                    NmtEffect::Unchanged => {
                        // A repeated Start after a trip restarts supervision from now.
                        if self.nmt.is_operational() {
                            self.watchdog.arm(now_us);
                        }
                    }
                }
            }
            Message::Sync(counter) if self.nmt.is_operational() => {
                if let Some(cause) = self.watchdog.on_sync(counter, now_us) {
                    self.trip(cause);
                }
                if let Some((p, x)) = self.reading {
                    let sample = NodeSample {
                        contraction_m: x,
                        pressure_pa: p,
                        duty_cmd: self.duty_cmd,
                        sync: counter,
                        status: self.status(),
                    };
                    self.send(Message::Sample(me, sample));
                }
            }
            Message::SdoRequest(node, frame)
                if node == me && self.nmt.state() != NmtState::Stopped =>
            {
                self.on_sdo(&frame.0, now_us, program);
            }
            Message::Setpoint(node, sp) if node == me && self.nmt.is_operational() => {
                match self.watchdog.on_setpoint(sp.sync) {
                    SetpointCheck::Current => {
                        self.set_fault(|f| &mut f.stale, false, ErrorCode::NO_ERROR, 0);
                        self.set_fault(|f| &mut f.invalid, false, ErrorCode::NO_ERROR, 0);
                        let active = ActiveSetpoint {
                            p_d_pa: sp.p_d_pa,
                            p_dot_dc_pa_s: sp.p_dot_dc_pa_s,
                            coupling_m3_s: sp.coupling_m3_s,
                            received_us: now_us,
                        };
                        self.setpoint = Some((active, sp.mode));
                    }
                    SetpointCheck::Stale => {
                        let raw = i16::from(sp.sync.get());
                        self.set_fault(|f| &mut f.stale, true, ErrorCode::SETPOINT_STALE, raw);
                    }
                }
            }
            _ => {}
        }
    }

    /// The node's acceptance filter: the LSS master's requests (only those
    /// while the node waits for an id), NMT, SYNC, its own setpoint and SDO
    /// requests, and its own EMCY, sample, SDO response and heartbeat
    /// identifiers, on which only another transmitter's frames arrive. The other nodes' frames are none of its
    /// business; [`Node::on_frame`] drops them undecoded, and a HAL whose
    /// CAN controller has filter banks can program them from this.
    pub fn accepts(&self, id: Id) -> bool {
        let Id::Standard(id) = id else { return false };
        let raw = id.as_raw();
        let me = self.config.node_id;
        if raw == pamrig_protocol::lss::LSS_MASTER_ID {
            return true;
        }
        if self.waiting {
            return false;
        }
        raw == MessageKind::Nmt.cob_base()
            || raw == MessageKind::Sync.cob_base()
            || raw == MessageKind::Setpoint.cob_id(me)
            || raw == MessageKind::SdoRequest.cob_id(me)
            || raw == MessageKind::SdoResponse.cob_id(me)
            || raw == MessageKind::Emergency.cob_id(me)
            || raw == MessageKind::Sample.cob_id(me)
            || raw == MessageKind::Heartbeat.cob_id(me)
    }

    /// A frame on one of the node's own identifiers: counted, and reported
    /// by EMCY when the fault appears (node data: the identifier, the count).
    fn on_foreign(&mut self, id: Id, now_us: u64) {
        self.foreign_frames = self.foreign_frames.saturating_add(1);
        self.last_foreign_us = now_us;
        if !self.faults.foreign {
            self.faults.foreign = true;
            let raw = match id {
                Id::Standard(s) => s.as_raw(),
                Id::Extended(_) => 0,
            };
            let count = u16::try_from(self.foreign_frames).unwrap_or(u16::MAX);
            self.emergency_data(
                ErrorCode::FOREIGN_TRANSMITTER,
                raw.to_le_bytes(),
                count.to_le_bytes(),
            );
        }
    }

    /// A frame on this node's setpoint identifier that did not decode:
    /// counted and reported by EMCY.
    fn on_bad_setpoint(&mut self, error: DecodeError) {
        self.rejected_frames = self.rejected_frames.saturating_add(1);
        let code = match error {
            DecodeError::WrongLength { .. } => ErrorCode::SETPOINT_LENGTH,
            _ => ErrorCode::SETPOINT_INVALID,
        };
        self.set_fault(|f| &mut f.invalid, true, code, 0);
    }

    /// Whether the control loop is due at `now_us`.
    pub fn tick_due(&self, now_us: u64) -> bool {
        now_us >= self.next_tick_us
    }

    /// One control tick with the transducers' readings.
    pub fn tick(
        &mut self,
        now_us: u64,
        pressure: Result<f32, SensorFault>,
        length: Result<f32, SensorFault>,
    ) {
        self.next_tick_us = now_us.saturating_add(u64::from(self.config.control_period_us));
        if self.waiting {
            // No id: nothing to say, and the valves stay closed.
            self.pwm.set_duty(0.0);
            self.pwm.set_override(Some(Override::Hold));
            return;
        }
        self.heartbeat(now_us);
        if core::mem::take(&mut self.storage_fault) {
            self.emergency(ErrorCode::STORED_CONFIG_INVALID, 0);
        }
        if let Some(abort) = self.sdo.poll(now_us) {
            self.send(Message::SdoResponse(self.config.node_id, abort.into()));
        }
        let limits = self.config.limits;
        let cal = self.config.transducers;
        let pressure = pressure
            .map(|p| cal.pressure_pa(p))
            .and_then(|p| in_range(p, limits.pressure_sensor_pa));
        let length = length
            .map(|x| cal.contraction_m(x))
            .and_then(|x| in_range(x, limits.length_sensor_m));
        let p_raw = pressure.map_or(i16::MAX, |p| (p / 20.0) as i16);
        self.set_fault(
            |f| &mut f.pressure_sensor,
            pressure.is_err(),
            ErrorCode::PRESSURE_SENSOR_RANGE,
            p_raw,
        );
        let x_raw = length.map_or(i16::MAX, |x| (x / 5e-6) as i16);
        self.set_fault(
            |f| &mut f.length_sensor,
            length.is_err(),
            ErrorCode::LENGTH_SENSOR_RANGE,
            x_raw,
        );
        self.reading = match (pressure, length) {
            (Ok(p), Ok(x)) => Some((p, x)),
            _ => None,
        };
        if let Some(cause) = self.watchdog.poll(now_us) {
            self.trip(cause);
        }
        if self.faults.foreign && now_us.saturating_sub(self.last_foreign_us) >= FOREIGN_QUIET_US {
            self.set_fault(|f| &mut f.foreign, false, ErrorCode::NO_ERROR, 0);
        }
        // Overpressure, whatever the setpoint: the exhaust opens above the limit.
        if let Ok(p) = pressure {
            if p > limits.max_pressure_pa_gauge {
                self.overpressure = true;
            } else if p < limits.max_pressure_pa_gauge - limits.overpressure_hysteresis_pa {
                self.overpressure = false;
            }
        }
        let over = self.overpressure;
        self.set_fault(
            |f| &mut f.overpressure,
            over,
            ErrorCode::OVERPRESSURE,
            p_raw,
        );
        let action = self.valve_action();
        let per_period = self.config.duty_per_period;
        match (action, self.reading, self.setpoint) {
            (None, Some((p, x)), Some((setpoint, SetpointMode::Control)))
                if per_period
                    && !self
                        .pwm
                        .latches_within(now_us, u64::from(self.config.control_period_us)) =>
            {
                // Not the period's last tick: the duty of the period
                // computed last (already latched, or pending) stands.
                self.p_d_pa =
                    self.pressure_loop
                        .accumulate(now_us, p, x, &setpoint, self.pwm.applied_duty());
                self.pwm.set_override(None);
            }
            (None, Some((p, x)), Some((setpoint, SetpointMode::Control))) => {
                let applied = self.pwm.applied_duty();
                let out = if per_period {
                    self.pressure_loop
                        .step_averaged(now_us, p, x, &setpoint, applied)
                } else {
                    self.pressure_loop.step(now_us, p, x, &setpoint, applied)
                };
                self.p_d_pa = out.p_d_pa;
                self.duty_saturated = out.saturated;
                self.duty_cmd = out.duty;
                self.pwm.set_override(None);
                self.pwm.set_duty(out.duty);
            }
            (action, reading, _) => {
                self.duty_saturated = false;
                if let Some((p, x)) = reading {
                    self.pressure_loop
                        .observe(now_us, p, x, self.pwm.applied_duty());
                }
                self.pressure_loop.reset_adaptation();
                self.duty_cmd = 0.0;
                self.pwm.set_duty(0.0);
                self.pwm
                    .set_override(Some(action.unwrap_or(Override::Hold)));
            }
        }
    }

    /// The override the valves must obey now, or `None` when the loop is in charge.
    fn valve_action(&self) -> Option<Override> {
        if self.overpressure {
            return Some(Override::Vent);
        }
        if self.watchdog.tripped().is_some() {
            return Some(match self.config.safe_state {
                SafeState::Hold => Override::Hold,
                SafeState::Vent => Override::Vent,
            });
        }
        if !self.nmt.is_operational() || self.reading.is_none() {
            return Some(Override::Hold);
        }
        match self.setpoint {
            Some((_, SetpointMode::Control)) => None,
            Some((_, SetpointMode::Vent)) => Some(Override::Vent),
            Some((_, SetpointMode::Hold)) | None => Some(Override::Hold),
        }
    }

    fn heartbeat(&mut self, now_us: u64) {
        if !self.boot_sent {
            self.send(Message::Heartbeat(
                self.config.node_id,
                Heartbeat::new(NmtState::BootUp),
            ));
            self.nmt.boot_complete();
            self.boot_sent = true;
            self.next_heartbeat_us =
                now_us.saturating_add(u64::from(self.config.heartbeat_period_us));
        } else if now_us >= self.next_heartbeat_us {
            self.send(Message::Heartbeat(
                self.config.node_id,
                Heartbeat::new(self.nmt.state()),
            ));
            self.next_heartbeat_us =
                now_us.saturating_add(u64::from(self.config.heartbeat_period_us));
        }
    }

    /// Valve commands at `now_us` (call at the PWM timer's resolution).
    pub fn valve_commands(&mut self, now_us: u64) -> PwmOutput {
        self.pwm.update(now_us)
    }

    /// When the valve commands next change, µs.
    pub fn next_valve_edge_us(&self, now_us: u64) -> u64 {
        self.pwm.next_edge_us(now_us)
    }
}

fn in_range(v: f32, (lo, hi): (f32, f32)) -> Result<f32, SensorFault> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(SensorFault::OutOfRange)
    }
}
