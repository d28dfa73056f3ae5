//! The node behind its object dictionary: which configuration field or
//! piece of state each entry of [`pamrig_protocol::od`] reads and writes.
//!
//! A write changes the node's configuration at once, so the next tick uses
//! it: the pressure loop's gains in any state, control-critical entries
//! (estimator, limits, watchdog, transducers, ADC) only in pre-operational,
//! where the loop and the watchdog are rebuilt from the new configuration.
//! "save" to 0x1010 makes the configuration the one a reset restores;
//! "load" to 0x1011 makes the defaults that one.

use pamrig_protocol::lss::AddressPart;
use pamrig_protocol::od::{
    self, Access, DataType, DefaultValue, Entry, Key, LOAD_SIGNATURE, MAX_VALUE_LEN, Number,
    SAVE_SIGNATURE,
};
use pamrig_protocol::{AbortCode, ErrorCode, Message, NmtState};

use super::Node;
use crate::config::{NodeConfig, SafeState};
use crate::pressure_loop::PressureLoop;
use crate::program::{ProgramCommand, ProgramSink};
use crate::sdo_server::Dictionary;
use crate::storage::Page;
use crate::watchdog::Watchdog;

/// The pre-defined error field (0x1003): the last eight EMCY codes, newest first.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ErrorHistory {
    codes: [u16; 8],
    count: u8,
}

impl ErrorHistory {
    /// Records an error.
    pub fn push(&mut self, code: ErrorCode) {
        self.codes.copy_within(0..7, 1);
        self.codes[0] = code.0;
        self.count = self.count.saturating_add(1).min(8);
    }

    /// Errors held, up to 8.
    pub fn len(&self) -> u8 {
        self.count
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The `n`-th newest error, 1-based.
    pub fn get(&self, n: u8) -> Option<u16> {
        if n == 0 || n > self.count {
            return None;
        }
        self.codes.get(usize::from(n - 1)).copied()
    }
}

impl Node {
    /// The SDO transfers' server state.
    pub fn sdo_busy(&self) -> bool {
        self.sdo.busy()
    }

    /// The pre-defined error field.
    pub fn error_history(&self) -> &ErrorHistory {
        &self.errors
    }

    /// The configuration a reset restores.
    pub fn stored_config(&self) -> &NodeConfig {
        &self.stored
    }

    /// The node's stored configuration as a node, to read entries from.
    pub(crate) fn stored_view(&self) -> Node {
        Node::new(self.stored)
    }

    pub(crate) fn set_factory(&mut self, factory: NodeConfig) {
        self.factory = factory;
    }

    /// Where the newest stored copy is; `fault`: report an unusable one.
    pub(crate) fn set_storage_state(&mut self, from: Option<(Page, u32)>, fault: bool) {
        self.storage = from;
        self.storage_fault = fault;
    }

    pub(crate) fn storage_page(&self) -> Option<(Page, u32)> {
        self.storage
    }

    pub(crate) fn take_save_request(&mut self) -> bool {
        core::mem::take(&mut self.save_requested)
    }

    pub(crate) fn report_storage_fault(&mut self) {
        self.emergency(ErrorCode::STORED_CONFIG_INVALID, 1);
    }

    pub(super) fn on_sdo(&mut self, bytes: &[u8; 8], now_us: u64, program: &mut dyn ProgramSink) {
        let mut server = self.sdo;
        let mut dict = WithProgram {
            node: self,
            sink: program,
        };
        let response = server.on_request(bytes, now_us, &mut dict);
        self.sdo = server;
        if let Some(r) = response {
            self.send(Message::SdoResponse(self.config.node_id, r.into()));
        }
    }

    /// The flash status (0x1F57): bit 0 a program download is under way,
    /// bits 1-7 the CiA 302-3 error code of the last one ([`flash_error`]).
    pub fn flash_status(&self) -> u32 {
        u32::from(self.sdo.block_download_active()) | u32::from(self.flash_error) << 1
    }

    /// The last program control command taken (0x1F51).
    pub fn program_command(&self) -> u8 {
        self.program_command
    }

    fn number(&self, key: Key) -> Option<Number> {
        let c = &self.config;
        let real = Number::Real;
        let beta = self.pressure_loop.estimator().beta();
        Some(match key {
            Key::Const | Key::ErrorField(_) => return None,
            Key::ErrorRegister => Number::Unsigned(u32::from(self.faults.register().bits())),
            Key::ErrorCount => Number::Unsigned(u32::from(self.errors.len())),
            Key::HeartbeatTime => Number::Unsigned(c.heartbeat_period_us / 1000),
            Key::StoreAll | Key::RestoreAll => Number::Unsigned(1),
            Key::K3 => real(c.gains.k3_per_s),
            Key::K3s => real(c.gains.k3s_pa_s),
            Key::Eps3 => real(c.gains.eps3_pa),
            Key::Gamma => real(c.gains.gamma_dc2_per_s),
            Key::Dc2Max => real(c.gains.dc2_max_pa_s),
            Key::DutyPerPeriod => Number::Unsigned(u32::from(c.duty_per_period)),
            Key::EstimatorFilter => real(c.estimator.filter_rad_s),
            Key::EstimatorForgetting => real(c.estimator.forgetting_per_s),
            Key::EstimatorNormalization => real(c.estimator.normalization),
            Key::EstimatorGammaMax => real(c.estimator.gamma_max),
            Key::EstimatorBetaRateMax => real(c.estimator.beta_rate_max),
            Key::MaxPressure => real(c.limits.max_pressure_pa_gauge),
            Key::OverpressureHysteresis => real(c.limits.overpressure_hysteresis_pa),
            Key::WatchdogCycles => Number::Unsigned(u32::from(c.watchdog.max_missed_cycles)),
            Key::SafeState => Number::Unsigned(match c.safe_state {
                SafeState::Hold => 0,
                SafeState::Vent => 1,
            }),
            Key::PressureZero => real(c.transducers.pressure_zero_pa),
            Key::PressureSpan => real(c.transducers.pressure_span),
            Key::LengthZero => real(c.transducers.length_zero_m),
            Key::LengthSpan => real(c.transducers.length_span),
            Key::AdcOversampling => Number::Unsigned(u32::from(c.adc_oversampling)),
            Key::LivePressure => real(self.reading.map_or(f32::NAN, |(p, _)| p)),
            Key::LiveContraction => real(self.reading.map_or(f32::NAN, |(_, x)| x)),
            Key::LiveDutyCmd => real(self.duty_cmd),
            Key::LiveDc2 => real(self.pressure_loop.dc2_pa_s()),
            Key::LiveBeta(i) => real(beta.get(usize::from(i)).copied().unwrap_or(f32::NAN)),
            Key::LivePd => real(self.p_d_pa),
            Key::ProgramData => return None,
            Key::ProgramControl => Number::Unsigned(u32::from(self.program_command)),
            // Without a program store there is no program to identify.
            Key::ProgramSoftwareId => Number::Unsigned(0),
            Key::FlashStatus => Number::Unsigned(self.flash_status()),
            Key::Serial => Number::Unsigned(self.lss.address().part(AddressPart::Serial)),
        })
    }

    /// Applies a new configuration; `critical` rebuilds what was built from
    /// the old one (only in pre-operational, where neither runs).
    fn apply(&mut self, config: NodeConfig, critical: bool) {
        self.config = config;
        if critical {
            self.pressure_loop = PressureLoop::new(&config);
            self.watchdog = Watchdog::new(config.watchdog);
        } else {
            self.pressure_loop.set_gains(config.gains);
        }
    }
}

fn number_from_default(entry: &Entry) -> Option<Number> {
    let DefaultValue::Number(d) = entry.default else {
        return None;
    };
    Some(match entry.data_type {
        DataType::Real32 => Number::Real(d as f32),
        _ => Number::Unsigned(d as u32),
    })
}

impl Dictionary for Node {
    fn read(&self, entry: &Entry, out: &mut [u8; MAX_VALUE_LEN]) -> Result<usize, AbortCode> {
        if let (Key::Const, DefaultValue::Text(t)) = (entry.key, entry.default) {
            let bytes = t.as_bytes();
            let n = bytes.len().min(MAX_VALUE_LEN);
            for (o, b) in out.iter_mut().zip(bytes).take(n) {
                *o = *b;
            }
            return Ok(n);
        }
        if entry.key == Key::ProgramData {
            // Images are written, never read back.
            return Ok(0);
        }
        let number = match entry.key {
            Key::Const => number_from_default(entry),
            Key::ErrorField(n) => Some(Number::Unsigned(self.errors.get(n).map_or(0, u32::from))),
            key => self.number(key),
        }
        .ok_or(AbortCode::GENERAL)?;
        let mut word = [0u8; 4];
        let n = entry.encode(number, &mut word);
        for (o, b) in out.iter_mut().zip(&word).take(n) {
            *o = *b;
        }
        Ok(n)
    }

    fn check_write(&self, entry: &Entry) -> Result<(), AbortCode> {
        if entry.access != Access::ReadWrite {
            return Err(AbortCode::READ_ONLY);
        }
        if entry.critical && self.nmt.state() != NmtState::PreOperational {
            return Err(AbortCode::DEVICE_STATE);
        }
        Ok(())
    }

    fn write(&mut self, entry: &Entry, value: &[u8]) -> Result<(), AbortCode> {
        self.check_write(entry)?;
        let number = entry.parse(value)?;
        let unsigned = match number {
            Number::Unsigned(u) => u,
            Number::Real(r) => r as u32,
        };
        let mut c = self.config;
        match entry.key {
            Key::ErrorCount => {
                if unsigned != 0 {
                    return Err(AbortCode::INVALID_VALUE);
                }
                self.errors = super::ErrorHistory::default();
                return Ok(());
            }
            Key::StoreAll => {
                if unsigned != SAVE_SIGNATURE {
                    return Err(AbortCode::CANNOT_STORE);
                }
                self.stored = self.config;
                self.save_requested = true;
                return Ok(());
            }
            Key::RestoreAll => {
                if unsigned != LOAD_SIGNATURE {
                    return Err(AbortCode::CANNOT_STORE);
                }
                self.stored = self.factory;
                self.save_requested = true;
                return Ok(());
            }
            // Without a program store (see `WithProgram`).
            Key::ProgramData | Key::ProgramControl => return Err(AbortCode::CANNOT_STORE),
            key => set_config(&mut c, key, number)?,
        }
        self.apply(c, entry.critical);
        Ok(())
    }
}

/// CiA 302-3 flash status error codes (0x1F57 bits 1-7).
pub mod flash_error {
    /// No error: the last download completed with its CRC.
    pub const NONE: u8 = 0;
    /// No valid program: a download began and did not complete, or the
    /// store was cleared.
    pub const NO_VALID_PROGRAM: u8 = 1;
    /// Data format error or data CRC error: the CRC did not match.
    pub const CRC: u8 = 3;
    /// Flash write error: the store refused data or the end of a download.
    pub const WRITE: u8 = 5;
    /// Flash secured (write access denied): the store refused the download
    /// at its start (no store, an image too large).
    pub const SECURED: u8 = 7;
    /// Data format unknown: the store refused the image itself (not a
    /// pamrig image, for another board, too large).
    pub const FORMAT: u8 = 2;
    /// Manufacturer-specific (64): the image's signature does not verify
    /// against the bootloader's key.
    pub const SIGNATURE: u8 = 64;
}

/// What a refusal of the store says in the flash status (0x1F57).
fn refusal_flash_error(code: AbortCode) -> u8 {
    match code {
        AbortCode::INVALID_VALUE | AbortCode::OUT_OF_MEMORY => flash_error::FORMAT,
        AbortCode::CANNOT_STORE => flash_error::SIGNATURE,
        _ => flash_error::WRITE,
    }
}

/// The node's dictionary with its program store: what the SDO server is
/// handed. Program control goes to the store; the store's calls are
/// followed to keep the flash status.
struct WithProgram<'a> {
    node: &'a mut Node,
    sink: &'a mut dyn ProgramSink,
}

impl Dictionary for WithProgram<'_> {
    fn read(&self, entry: &Entry, out: &mut [u8; MAX_VALUE_LEN]) -> Result<usize, AbortCode> {
        let copy = |bytes: &[u8], out: &mut [u8; MAX_VALUE_LEN]| {
            let n = bytes.len().min(MAX_VALUE_LEN);
            for (o, b) in out.iter_mut().zip(bytes).take(n) {
                *o = *b;
            }
            n
        };
        // The running image's identity, where the store knows it.
        let text = match (entry.index, entry.subindex) {
            (0x100A, 0) => self.sink.software_version(),
            (0x1009, 0) => self.sink.hardware_version(),
            _ => None,
        };
        if let Some(text) = text {
            return Ok(copy(text.as_bytes(), out));
        }
        if entry.key == Key::ProgramSoftwareId {
            return Ok(copy(&self.sink.software_id().to_le_bytes(), out));
        }
        self.node.read(entry, out)
    }

    fn check_write(&self, entry: &Entry) -> Result<(), AbortCode> {
        self.node.check_write(entry)
    }

    fn write(&mut self, entry: &Entry, value: &[u8]) -> Result<(), AbortCode> {
        if entry.key != Key::ProgramControl {
            return self.node.write(entry, value);
        }
        self.node.check_write(entry)?;
        let value = match entry.parse(value)? {
            Number::Unsigned(u) => u,
            Number::Real(r) => r as u32,
        };
        let command = u8::try_from(value)
            .ok()
            .and_then(ProgramCommand::from_u8)
            .ok_or(AbortCode::INVALID_VALUE)?;
        self.sink.control(command)?;
        self.node.program_command = command.code();
        if command == ProgramCommand::Clear {
            self.node.flash_error = flash_error::NO_VALID_PROGRAM;
        }
        Ok(())
    }

    fn program(&mut self) -> Option<&mut dyn ProgramSink> {
        Some(self)
    }
}

impl WithProgram<'_> {
    /// The store refused the image (its data or its end): the flash status
    /// says why, and an EMCY carries the abort code the client is sent.
    fn refused(&mut self, code: AbortCode) {
        self.node.flash_error = refusal_flash_error(code);
        let [a, b, c, d] = code.0.to_le_bytes();
        self.node
            .emergency_data(ErrorCode::PROGRAM_REFUSED, [a, b], [c, d]);
    }
}

impl ProgramSink for WithProgram<'_> {
    fn begin(&mut self, size: Option<u32>) -> Result<(), AbortCode> {
        self.node.flash_error = flash_error::NO_VALID_PROGRAM;
        self.sink
            .begin(size)
            .inspect_err(|_| self.node.flash_error = flash_error::SECURED)
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), AbortCode> {
        self.sink
            .write(offset, bytes)
            .inspect_err(|&code| self.refused(code))
    }

    fn finish(&mut self, len: u32, crc_ok: bool) -> Result<(), AbortCode> {
        let r = self.sink.finish(len, crc_ok);
        match (r, crc_ok) {
            (Err(code), _) => self.refused(code),
            (Ok(()), false) => self.node.flash_error = flash_error::CRC,
            (Ok(()), true) => self.node.flash_error = flash_error::NONE,
        }
        r
    }

    fn control(&mut self, command: ProgramCommand) -> Result<(), AbortCode> {
        self.sink.control(command)
    }

    fn software_id(&self) -> u32 {
        self.sink.software_id()
    }
}

/// Sets the configuration field behind `key` (already range-checked):
/// what a download and a stored page both write.
pub(crate) fn set_config(c: &mut NodeConfig, key: Key, number: Number) -> Result<(), AbortCode> {
    let real = match number {
        Number::Real(r) => r,
        Number::Unsigned(u) => u as f32,
    };
    let unsigned = match number {
        Number::Unsigned(u) => u,
        Number::Real(r) => r as u32,
    };
    match key {
        Key::HeartbeatTime => c.heartbeat_period_us = unsigned.saturating_mul(1000),
        Key::K3 => c.gains.k3_per_s = real,
        Key::K3s => c.gains.k3s_pa_s = real,
        Key::Eps3 => c.gains.eps3_pa = real,
        Key::Gamma => c.gains.gamma_dc2_per_s = real,
        Key::Dc2Max => c.gains.dc2_max_pa_s = real,
        Key::DutyPerPeriod => c.duty_per_period = unsigned != 0,
        Key::EstimatorFilter => c.estimator.filter_rad_s = real,
        Key::EstimatorForgetting => c.estimator.forgetting_per_s = real,
        Key::EstimatorNormalization => c.estimator.normalization = real,
        Key::EstimatorGammaMax => c.estimator.gamma_max = real,
        Key::EstimatorBetaRateMax => c.estimator.beta_rate_max = real,
        Key::MaxPressure => c.limits.max_pressure_pa_gauge = real,
        Key::OverpressureHysteresis => c.limits.overpressure_hysteresis_pa = real,
        Key::WatchdogCycles => {
            c.watchdog.max_missed_cycles = u8::try_from(unsigned).unwrap_or(u8::MAX);
        }
        Key::SafeState => {
            c.safe_state = if unsigned == 0 {
                SafeState::Hold
            } else {
                SafeState::Vent
            };
        }
        Key::PressureZero => c.transducers.pressure_zero_pa = real,
        Key::PressureSpan => c.transducers.pressure_span = real,
        Key::LengthZero => c.transducers.length_zero_m = real,
        Key::LengthSpan => c.transducers.length_span = real,
        Key::AdcOversampling => {
            c.adc_oversampling = u16::try_from(unsigned).unwrap_or(u16::MAX);
        }
        Key::Const
        | Key::ErrorRegister
        | Key::ErrorField(_)
        | Key::LivePressure
        | Key::LiveContraction
        | Key::LiveDutyCmd
        | Key::LiveDc2
        | Key::LiveBeta(_)
        | Key::LivePd
        | Key::ErrorCount
        | Key::StoreAll
        | Key::RestoreAll
        | Key::ProgramData
        | Key::ProgramControl
        | Key::ProgramSoftwareId
        | Key::FlashStatus
        | Key::Serial => return Err(AbortCode::READ_ONLY),
    }
    Ok(())
}

/// Reads an entry of a node as the SDO server would (for tests and the
/// in-process host tools).
pub fn read_entry(
    node: &Node,
    index: u16,
    subindex: u8,
) -> Result<heapless::Vec<u8, MAX_VALUE_LEN>, AbortCode> {
    let entry = od::find(index, subindex)?;
    let mut buf = [0u8; MAX_VALUE_LEN];
    let n = node.read(entry, &mut buf)?;
    heapless::Vec::from_slice(buf.get(..n).unwrap_or_default()).map_err(|_| AbortCode::GENERAL)
}
