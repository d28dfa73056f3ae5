//! The driver node's object dictionary: the one table its SDO server, the
//! EDS (`protocol/pamrig_node.eds`), the host's `pamrig node` commands and
//! the table in docs/nodes.md are all made from.
//!
//! Every entry has its index and subindex, a dotted name (`pressure_loop.k3`),
//! its CiA 301 data type, its access, the SI unit of its value, its valid
//! range (the server refuses a write outside it), its default (the value
//! of a node's default configuration) and whether it is control-critical:
//! such entries change how the node supervises or measures, and the node
//! takes a write to them only in pre-operational. The table is sorted by
//! index and subindex, so a lookup is a binary search.

use crate::sdo::AbortCode;

/// A CiA 301 basic data type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DataType {
    /// UNSIGNED8.
    Unsigned8,
    /// UNSIGNED16.
    Unsigned16,
    /// UNSIGNED32.
    Unsigned32,
    /// REAL32 (IEEE 754 single).
    Real32,
    /// VISIBLE_STRING (no terminator; the length is the transfer's).
    VisibleString,
    /// DOMAIN: bytes of any length, streamed (a program image).
    Domain,
}

impl DataType {
    /// The data type's index in the dictionary (the EDS's `DataType`).
    pub const fn code(self) -> u16 {
        match self {
            DataType::Unsigned8 => 0x0005,
            DataType::Unsigned16 => 0x0006,
            DataType::Unsigned32 => 0x0007,
            DataType::Real32 => 0x0008,
            DataType::VisibleString => 0x0009,
            DataType::Domain => 0x000F,
        }
    }

    /// Size of a value in bytes; `None` for strings and domains.
    pub const fn size(self) -> Option<usize> {
        match self {
            DataType::Unsigned8 => Some(1),
            DataType::Unsigned16 => Some(2),
            DataType::Unsigned32 | DataType::Real32 => Some(4),
            DataType::VisibleString | DataType::Domain => None,
        }
    }

    /// The CiA name, as tools print it.
    pub const fn name(self) -> &'static str {
        match self {
            DataType::Unsigned8 => "UNSIGNED8",
            DataType::Unsigned16 => "UNSIGNED16",
            DataType::Unsigned32 => "UNSIGNED32",
            DataType::Real32 => "REAL32",
            DataType::VisibleString => "VISIBLE_STRING",
            DataType::Domain => "DOMAIN",
        }
    }
}

/// Who may read and write an entry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Access {
    /// Read only, and never changes.
    Const,
    /// Read only; the node changes it (live values, the error register).
    ReadOnly,
    /// Read and write.
    ReadWrite,
}

impl Access {
    /// The EDS's `AccessType`.
    pub const fn eds(self) -> &'static str {
        match self {
            Access::Const => "const",
            Access::ReadOnly => "ro",
            Access::ReadWrite => "rw",
        }
    }

    /// Whether an SDO download may write it.
    pub const fn writable(self) -> bool {
        matches!(self, Access::ReadWrite)
    }
}

/// An entry's default value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DefaultValue {
    /// A number, in the entry's unit.
    Number(f64),
    /// A string.
    Text(&'static str),
}

/// What the node holds behind an entry. A [`Access::Const`] entry is served
/// from its default and needs no key beyond [`Key::Const`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[allow(missing_docs)]
pub enum Key {
    /// The entry's default, never changing.
    Const,
    ErrorRegister,
    /// Number of errors in the pre-defined error field; writing 0 clears it.
    ErrorCount,
    /// The n-th newest error (1 = newest).
    ErrorField(u8),
    HeartbeatTime,
    /// Store all parameters (write the signature "save").
    StoreAll,
    /// Restore the default parameters at the next reset (write "load").
    RestoreAll,
    K3,
    K3s,
    Eps3,
    Gamma,
    Dc2Max,
    DutyPerPeriod,
    EstimatorFilter,
    EstimatorForgetting,
    EstimatorNormalization,
    EstimatorGammaMax,
    EstimatorBetaRateMax,
    MaxPressure,
    OverpressureHysteresis,
    WatchdogCycles,
    SafeState,
    PressureZero,
    PressureSpan,
    LengthZero,
    LengthSpan,
    AdcOversampling,
    LivePressure,
    LiveContraction,
    LiveDutyCmd,
    LiveDc2,
    LiveBeta(u8),
    LivePd,
    /// Program data (0x1F50): a block download streams into the node's
    /// program store; reads give no bytes.
    ProgramData,
    /// Program control (0x1F51): the last command taken.
    ProgramControl,
    /// Program software identification (0x1F56) of the stored program.
    ProgramSoftwareId,
    /// Flash status identification (0x1F57).
    FlashStatus,
    /// The serial number (0x1018:4): the board's unique id, or a simulated
    /// node's seed.
    Serial,
}

/// How an object is built, as CiA 306 names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ObjectKind {
    /// One value at subindex 0.
    Var,
    /// Subindex 0 holds the highest subindex; values of one type follow.
    Array,
    /// Subindex 0 holds the highest subindex; values of any type follow.
    Record,
}

impl ObjectKind {
    /// The EDS's `ObjectType`.
    pub const fn code(self) -> u8 {
        match self {
            ObjectKind::Var => 0x7,
            ObjectKind::Array => 0x8,
            ObjectKind::Record => 0x9,
        }
    }
}

/// One object (an index) of the dictionary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Object {
    /// Its index.
    pub index: u16,
    /// Its name (a record's entries are named `<name>.<member>`).
    pub name: &'static str,
    /// Var, array or record.
    pub kind: ObjectKind,
}

/// One entry (an index and subindex) of the dictionary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entry {
    /// Object index.
    pub index: u16,
    /// Subindex.
    pub subindex: u8,
    /// Dotted name, e.g. `pressure_loop.k3`.
    pub name: &'static str,
    /// What it is, in one line.
    pub description: &'static str,
    /// Data type on the wire.
    pub data_type: DataType,
    /// Access.
    pub access: Access,
    /// SI unit of the value (`""` for counts, ratios and enumerations).
    pub unit: &'static str,
    /// Smallest value a write may set.
    pub min: Option<f64>,
    /// Largest value a write may set.
    pub max: Option<f64>,
    /// The default.
    pub default: DefaultValue,
    /// Writable only in pre-operational.
    pub critical: bool,
    /// What the node holds behind it.
    pub key: Key,
}

const fn entry(index: u16, subindex: u8, name: &'static str, data_type: DataType) -> Entry {
    Entry {
        index,
        subindex,
        name,
        description: "",
        data_type,
        access: Access::Const,
        unit: "",
        min: None,
        max: None,
        default: DefaultValue::Number(0.0),
        critical: false,
        key: Key::Const,
    }
}

impl Entry {
    const fn about(mut self, description: &'static str) -> Self {
        self.description = description;
        self
    }
    const fn rw(mut self, key: Key) -> Self {
        self.access = Access::ReadWrite;
        self.key = key;
        self
    }
    const fn ro(mut self, key: Key) -> Self {
        self.access = Access::ReadOnly;
        self.key = key;
        self
    }
    const fn unit(mut self, unit: &'static str) -> Self {
        self.unit = unit;
        self
    }
    const fn range(mut self, min: f64, max: f64) -> Self {
        self.min = Some(min);
        self.max = Some(max);
        self
    }
    const fn default(mut self, value: f64) -> Self {
        self.default = DefaultValue::Number(value);
        self
    }
    const fn text(mut self, value: &'static str) -> Self {
        self.default = DefaultValue::Text(value);
        self
    }
    const fn critical(mut self) -> Self {
        self.critical = true;
        self
    }
}

/// A number held by an entry, in its data type.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Number {
    /// UNSIGNED8, 16 or 32.
    Unsigned(u32),
    /// REAL32.
    Real(f32),
}

impl Number {
    /// The value as `f64` (exact for every `u32` and `f32`).
    pub fn as_f64(self) -> f64 {
        match self {
            Number::Unsigned(u) => f64::from(u),
            Number::Real(r) => f64::from(r),
        }
    }
}

impl Entry {
    /// Reads a written value: the length must be the type's, the value a
    /// number (not NaN) inside the entry's range.
    pub fn parse(&self, bytes: &[u8]) -> Result<Number, AbortCode> {
        let size = self.data_type.size().ok_or(AbortCode::UNSUPPORTED_ACCESS)?;
        if bytes.len() > size {
            return Err(AbortCode::LENGTH_TOO_HIGH);
        }
        if bytes.len() < size {
            return Err(AbortCode::LENGTH_TOO_LOW);
        }
        let mut word = [0u8; 4];
        for (w, b) in word.iter_mut().zip(bytes) {
            *w = *b;
        }
        let number = match self.data_type {
            DataType::Real32 => {
                let r = f32::from_le_bytes(word);
                if !r.is_finite() {
                    return Err(AbortCode::INVALID_VALUE);
                }
                Number::Real(r)
            }
            _ => Number::Unsigned(u32::from_le_bytes(word)),
        };
        let v = number.as_f64();
        if self.min.is_some_and(|min| v < min) {
            return Err(AbortCode::VALUE_TOO_LOW);
        }
        if self.max.is_some_and(|max| v > max) {
            return Err(AbortCode::VALUE_TOO_HIGH);
        }
        Ok(number)
    }

    /// Writes `number` in the entry's data type into `out`; returns the
    /// length (0 for a string entry). Integers saturate at the type's range.
    pub fn encode(&self, number: Number, out: &mut [u8; 4]) -> usize {
        let size = self.data_type.size().unwrap_or(0);
        *out = match (self.data_type, number) {
            (DataType::Real32, Number::Real(r)) => r.to_le_bytes(),
            (DataType::Real32, Number::Unsigned(u)) => (u as f32).to_le_bytes(),
            (_, Number::Unsigned(u)) => u.to_le_bytes(),
            (_, Number::Real(r)) => (r.max(0.0) as u32).to_le_bytes(),
        };
        let max = match self.data_type {
            DataType::Unsigned8 => u32::from(u8::MAX),
            DataType::Unsigned16 => u32::from(u16::MAX),
            _ => u32::MAX,
        };
        if self.data_type != DataType::Real32 {
            let u = u32::from_le_bytes(*out).min(max);
            *out = u.to_le_bytes();
        }
        size
    }

    /// The value of bytes read from the node, for display.
    pub fn number_of(&self, bytes: &[u8]) -> Option<Number> {
        let size = self.data_type.size()?;
        if bytes.len() != size {
            return None;
        }
        let mut word = [0u8; 4];
        for (w, b) in word.iter_mut().zip(bytes) {
            *w = *b;
        }
        Some(match self.data_type {
            DataType::Real32 => Number::Real(f32::from_le_bytes(word)),
            _ => Number::Unsigned(u32::from_le_bytes(word)),
        })
    }
}

/// The CiA 301 "save" signature for 0x1010.
pub const SAVE_SIGNATURE: u32 = u32::from_le_bytes(*b"save");
/// The CiA 301 "load" signature for 0x1011.
pub const LOAD_SIGNATURE: u32 = u32::from_le_bytes(*b"load");

/// Longest value of any entry, bytes (the device name).
pub const MAX_VALUE_LEN: usize = 32;

/// The node's name (0x1008).
pub const DEVICE_NAME: &str = "pamrig muscle driver node";

/// The driver board's hardware version (0x1009): the NUCLEO-G474RE board.
/// A simulated node reports [`crate::image::Board::Simulated`]'s instead.
pub const HARDWARE_VERSION: &str = "pamrig driver A";

/// The identity's vendor id (0x1018:1): none is assigned to pamrig, so 0.
pub const VENDOR_ID: u32 = 0;

/// The identity's product code (0x1018:2): the muscle driver node.
pub const PRODUCT_CODE: u32 = 1;

use DataType::{Domain, Real32, Unsigned8, Unsigned16, Unsigned32, VisibleString};

/// The objects, in index order.
pub static OBJECTS: [Object; 22] = [
    obj(0x1000, "device_type", ObjectKind::Var),
    obj(0x1001, "error_register", ObjectKind::Var),
    obj(0x1003, "error_history", ObjectKind::Array),
    obj(0x1008, "device_name", ObjectKind::Var),
    obj(0x1009, "hardware_version", ObjectKind::Var),
    obj(0x100A, "software_version", ObjectKind::Var),
    obj(0x1010, "store", ObjectKind::Array),
    obj(0x1011, "restore", ObjectKind::Array),
    obj(0x1017, "heartbeat_time", ObjectKind::Var),
    obj(0x1018, "identity", ObjectKind::Record),
    obj(0x1F50, "program_data", ObjectKind::Array),
    obj(0x1F51, "program_control", ObjectKind::Array),
    obj(0x1F56, "program_software_id", ObjectKind::Array),
    obj(0x1F57, "flash_status", ObjectKind::Array),
    obj(0x2000, "pressure_loop", ObjectKind::Record),
    obj(0x2001, "estimator", ObjectKind::Record),
    obj(0x2002, "limits", ObjectKind::Record),
    obj(0x2003, "watchdog", ObjectKind::Record),
    obj(0x2004, "transducers", ObjectKind::Record),
    obj(0x2005, "adc_oversampling", ObjectKind::Var),
    obj(0x2100, "live", ObjectKind::Record),
    obj(0x2101, "live_setpoint", ObjectKind::Var),
];

const fn obj(index: u16, name: &'static str, kind: ObjectKind) -> Object {
    Object { index, name, kind }
}

const fn highest(index: u16, name: &'static str, n: u8) -> Entry {
    entry(index, 0, name, Unsigned8)
        .default(n as f64)
        .about("Highest subindex")
}

const fn error_field(n: u8, name: &'static str) -> Entry {
    entry(0x1003, n, name, Unsigned32)
        .ro(Key::ErrorField(n))
        .about("EMCY error code (low 16 bits), newest first")
}

/// Every entry, sorted by index and subindex.
pub static DICTIONARY: [Entry; 67] = [
    entry(0x1000, 0, "device_type", Unsigned32).about("Device type: no CiA device profile"),
    entry(0x1001, 0, "error_register", Unsigned8)
        .ro(Key::ErrorRegister)
        .about("Error register of the EMCY messages"),
    entry(0x1003, 0, "error_history.count", Unsigned8)
        .rw(Key::ErrorCount)
        .about("Errors in the history (up to 8); write 0 to clear it"),
    error_field(1, "error_history.1"),
    error_field(2, "error_history.2"),
    error_field(3, "error_history.3"),
    error_field(4, "error_history.4"),
    error_field(5, "error_history.5"),
    error_field(6, "error_history.6"),
    error_field(7, "error_history.7"),
    error_field(8, "error_history.8"),
    entry(0x1008, 0, "device_name", VisibleString)
        .text(DEVICE_NAME)
        .about("Device name"),
    entry(0x1009, 0, "hardware_version", VisibleString)
        .text(HARDWARE_VERSION)
        .about("Hardware version"),
    entry(0x100A, 0, "software_version", VisibleString)
        .text(env!("CARGO_PKG_VERSION"))
        .about("Firmware version"),
    highest(0x1010, "store.highest", 1),
    entry(0x1010, 1, "store.all", Unsigned32)
        .rw(Key::StoreAll)
        .default(1.0)
        .about("Write \"save\" (0x65766173) to store every parameter; reads 1: stores on command"),
    highest(0x1011, "restore.highest", 1),
    entry(0x1011, 1, "restore.all", Unsigned32)
        .rw(Key::RestoreAll)
        .default(1.0)
        .about("Write \"load\" (0x64616F6C) to restore the defaults at the next reset; reads 1"),
    entry(0x1017, 0, "heartbeat_time", Unsigned16)
        .rw(Key::HeartbeatTime)
        .unit("ms")
        .range(10.0, 10_000.0)
        .default(100.0)
        .about("Producer heartbeat time"),
    highest(0x1018, "identity.highest", 4),
    entry(0x1018, 1, "identity.vendor_id", Unsigned32)
        .default(VENDOR_ID as f64)
        .about("Vendor id (none assigned)"),
    entry(0x1018, 2, "identity.product_code", Unsigned32)
        .default(PRODUCT_CODE as f64)
        .about("Product code: the muscle driver node"),
    entry(0x1018, 3, "identity.revision", Unsigned32)
        .default(crate::heartbeat::PROTOCOL_VERSION as f64)
        .about("Revision number: the wire protocol version"),
    entry(0x1018, 4, "identity.serial", Unsigned32)
        .ro(Key::Serial)
        .about("Serial number: from the board's 96-bit unique id (a simulated node's from its seed)"),
    highest(0x1F50, "program_data.highest", 1),
    entry(0x1F50, 1, "program_data.program_1", Domain)
        .rw(Key::ProgramData)
        .text("")
        .critical()
        .about("Program image: block download (with CRC) into the node's program store; reads no bytes"),
    highest(0x1F51, "program_control.highest", 1),
    entry(0x1F51, 1, "program_control.program_1", Unsigned8)
        .rw(Key::ProgramControl)
        .range(0.0, 3.0)
        .default(1.0)
        .critical()
        .about("CiA 302-3 program control: 0 stop, 1 start, 2 reset, 3 clear; reads the last command taken"),
    highest(0x1F56, "program_software_id.highest", 1),
    entry(0x1F56, 1, "program_software_id.program_1", Unsigned32)
        .ro(Key::ProgramSoftwareId)
        .about("Identification of the program in the store (0: none)"),
    highest(0x1F57, "flash_status.highest", 1),
    entry(0x1F57, 1, "flash_status.program_1", Unsigned32)
        .ro(Key::FlashStatus)
        .about("CiA 302-3 flash status: bit 0 download in progress, bits 1-7 error code (docs/nodes.md)"),
    highest(0x2000, "pressure_loop.highest", 6),
    entry(0x2000, 1, "pressure_loop.k3", Real32)
        .rw(Key::K3)
        .unit("1/s")
        .range(0.1, 100.0)
        .default(5.0)
        .about("K3 of (52): pressure error gain"),
    entry(0x2000, 2, "pressure_loop.k3s", Real32)
        .rw(Key::K3s)
        .unit("Pa/s")
        .range(0.0, 1.0e6)
        .default(20_000.0)
        .about("K3s of (57): robust term gain"),
    entry(0x2000, 3, "pressure_loop.eps3", Real32)
        .rw(Key::Eps3)
        .unit("Pa")
        .range(10.0, 1.0e5)
        .default(2_000.0)
        .about("eps3 of (57): boundary layer of the robust term"),
    entry(0x2000, 4, "pressure_loop.gamma", Real32)
        .rw(Key::Gamma)
        .unit("1/s")
        .range(0.0, 1_000.0)
        .default(5.0)
        .about("gamma of (55): rate of the fast adaptation dc2"),
    entry(0x2000, 5, "pressure_loop.dc2_max", Real32)
        .rw(Key::Dc2Max)
        .unit("Pa/s")
        .range(0.0, 1.0e7)
        .default(200_000.0)
        .about("Bound of the magnitude of dc2"),
    entry(0x2000, 6, "pressure_loop.duty_per_period", Unsigned8)
        .rw(Key::DutyPerPeriod)
        .range(0.0, 1.0)
        .default(0.0)
        .about("1: the duty once per PWM period from the period-averaged pressure; 0: every tick"),
    highest(0x2001, "estimator.highest", 5),
    entry(0x2001, 1, "estimator.filter", Real32)
        .rw(Key::EstimatorFilter)
        .unit("rad/s")
        .range(1.0, 1_000.0)
        .default(30.0)
        .critical()
        .about("Corner frequency chi of the filter H_f"),
    entry(0x2001, 2, "estimator.forgetting", Real32)
        .rw(Key::EstimatorForgetting)
        .unit("1/s")
        .range(0.0, 10.0)
        .default(0.2)
        .critical()
        .about("Forgetting factor alpha of (37)"),
    entry(0x2001, 3, "estimator.normalization", Real32)
        .rw(Key::EstimatorNormalization)
        .range(0.01, 100.0)
        .default(1.0)
        .critical()
        .about("Normalisation nu of (36)-(37)"),
    entry(0x2001, 4, "estimator.gamma_max", Real32)
        .rw(Key::EstimatorGammaMax)
        .range(1.0e-12, 1.0e-3)
        .default(1.0e-7)
        .critical()
        .about("Bound rho_M of the covariance trace"),
    entry(0x2001, 5, "estimator.beta_rate_max", Real32)
        .rw(Key::EstimatorBetaRateMax)
        .unit("1/s")
        .range(0.0, 100.0)
        .default(1.0)
        .critical()
        .about("Rate limit of (11) on the estimate beta_p"),
    highest(0x2002, "limits.highest", 2),
    entry(0x2002, 1, "limits.max_pressure", Real32)
        .rw(Key::MaxPressure)
        .unit("Pa")
        .range(100_000.0, 600_000.0)
        .default(600_000.0)
        .critical()
        .about("Highest chamber gauge pressure; above it the exhaust opens"),
    entry(0x2002, 2, "limits.overpressure_hysteresis", Real32)
        .rw(Key::OverpressureHysteresis)
        .unit("Pa")
        .range(1_000.0, 100_000.0)
        .default(10_000.0)
        .critical()
        .about("The exhaust stays open until the pressure is this far below the limit"),
    highest(0x2003, "watchdog.highest", 2),
    entry(0x2003, 1, "watchdog.cycles", Unsigned8)
        .rw(Key::WatchdogCycles)
        .range(1.0, 100.0)
        .default(10.0)
        .critical()
        .about("SYNC cycles without a current setpoint before the watchdog trips"),
    entry(0x2003, 2, "watchdog.safe_state", Unsigned8)
        .rw(Key::SafeState)
        .range(0.0, 1.0)
        .default(0.0)
        .critical()
        .about("What a tripped watchdog leaves the valves in: 0 hold, 1 vent"),
    highest(0x2004, "transducers.highest", 4),
    entry(0x2004, 1, "transducers.pressure_zero", Real32)
        .rw(Key::PressureZero)
        .unit("Pa")
        .range(-50_000.0, 50_000.0)
        .default(0.0)
        .critical()
        .about("Pressure transducer zero: its reading at 0 Pa gauge"),
    entry(0x2004, 2, "transducers.pressure_span", Real32)
        .rw(Key::PressureSpan)
        .range(0.5, 2.0)
        .default(1.0)
        .critical()
        .about("Pressure transducer span: pressure = span * (reading - zero)"),
    entry(0x2004, 3, "transducers.length_zero", Real32)
        .rw(Key::LengthZero)
        .unit("m")
        .range(-0.05, 0.05)
        .default(0.0)
        .critical()
        .about("Length transducer zero: its reading at rest length"),
    entry(0x2004, 4, "transducers.length_span", Real32)
        .rw(Key::LengthSpan)
        .range(0.5, 2.0)
        .default(1.0)
        .critical()
        .about("Length transducer span: contraction = span * (reading - zero)"),
    entry(0x2005, 0, "adc_oversampling", Unsigned16)
        .rw(Key::AdcOversampling)
        .range(1.0, 256.0)
        .default(64.0)
        .critical()
        .about("ADC conversions averaged into each transducer reading"),
    highest(0x2100, "live.highest", 8),
    entry(0x2100, 1, "live.pressure", Real32)
        .ro(Key::LivePressure)
        .unit("Pa")
        .about("Chamber gauge pressure at the last tick"),
    entry(0x2100, 2, "live.contraction", Real32)
        .ro(Key::LiveContraction)
        .unit("m")
        .about("Muscle contraction at the last tick"),
    entry(0x2100, 3, "live.duty_cmd", Real32)
        .ro(Key::LiveDutyCmd)
        .about("Duty command u of (61): + fill, - exhaust"),
    entry(0x2100, 4, "live.dc2", Real32)
        .ro(Key::LiveDc2)
        .unit("Pa/s")
        .about("Fast adaptation dc2 of (55)"),
    entry(0x2100, 5, "live.beta_flow", Real32)
        .ro(Key::LiveBeta(0))
        .about("Estimate beta_p: flow-gain factor"),
    entry(0x2100, 6, "live.beta_compressibility", Real32)
        .ro(Key::LiveBeta(1))
        .about("Estimate beta_p: compressibility factor"),
    entry(0x2100, 7, "live.beta_dp0", Real32)
        .ro(Key::LiveBeta(2))
        .unit("1e4 Pa/s")
        .about("Estimate beta_p: d_p0"),
    entry(0x2100, 8, "live.error_register", Unsigned8)
        .ro(Key::ErrorRegister)
        .about("Error register (the same as 0x1001)"),
    entry(0x2101, 0, "live_setpoint", Real32)
        .ro(Key::LivePd)
        .unit("Pa")
        .about("Desired gauge pressure p_d the loop followed at the last tick"),
];

/// The entry at `index`:`subindex`, by binary search: the abort code for
/// an unknown object or an unknown subindex of a known one otherwise.
pub fn find(index: u16, subindex: u8) -> Result<&'static Entry, AbortCode> {
    match DICTIONARY.binary_search_by_key(&(index, subindex), |e| (e.index, e.subindex)) {
        Ok(i) => DICTIONARY.get(i).ok_or(AbortCode::NO_OBJECT),
        Err(i) => {
            // The entry after the gap, or the one before it, shares the index
            // if the object exists.
            let near = |j: usize| DICTIONARY.get(j).is_some_and(|e| e.index == index);
            if near(i) || i.checked_sub(1).is_some_and(near) {
                Err(AbortCode::NO_SUBINDEX)
            } else {
                Err(AbortCode::NO_OBJECT)
            }
        }
    }
}

/// The entry with this dotted name (or an object's name, for its subindex 0).
pub fn by_name(name: &str) -> Option<&'static Entry> {
    DICTIONARY.iter().find(|e| e.name == name).or_else(|| {
        let object = OBJECTS.iter().find(|o| o.name == name)?;
        find(object.index, 0).ok()
    })
}

/// The object at `index`.
pub fn object(index: u16) -> Option<&'static Object> {
    OBJECTS.iter().find(|o| o.index == index)
}

/// The entries of object `index`.
pub fn entries_of(index: u16) -> impl Iterator<Item = &'static Entry> {
    DICTIONARY.iter().filter(move |e| e.index == index)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_sorted_without_duplicates_and_every_entry_has_an_object() {
        for pair in DICTIONARY.windows(2) {
            assert!(
                (pair[0].index, pair[0].subindex) < (pair[1].index, pair[1].subindex),
                "{} before {}",
                pair[0].name,
                pair[1].name
            );
        }
        for e in &DICTIONARY {
            let o = object(e.index).expect("object of every entry");
            assert!(
                e.name == o.name || e.name.starts_with(o.name),
                "{} in {}",
                e.name,
                o.name
            );
        }
        for o in &OBJECTS {
            let n = entries_of(o.index).count();
            match o.kind {
                ObjectKind::Var => assert_eq!(n, 1, "{}", o.name),
                // The error history's subindex 0 counts the errors it holds.
                _ if o.index == 0x1003 => assert_eq!(n, 9),
                _ => {
                    let highest = find(o.index, 0).expect("subindex 0");
                    assert_eq!(highest.default, DefaultValue::Number((n - 1) as f64));
                }
            }
        }
    }

    #[test]
    fn names_are_unique_and_defaults_lie_in_their_ranges() {
        for (i, a) in DICTIONARY.iter().enumerate() {
            for b in DICTIONARY.iter().skip(i + 1) {
                assert_ne!(a.name, b.name);
            }
            if let DefaultValue::Number(d) = a.default {
                assert!(a.min.is_none_or(|m| d >= m), "{}", a.name);
                assert!(a.max.is_none_or(|m| d <= m), "{}", a.name);
            }
            if let DefaultValue::Text(t) = a.default {
                assert!(t.len() <= MAX_VALUE_LEN, "{}", a.name);
            }
            assert_eq!(
                matches!(a.data_type, VisibleString | Domain),
                a.data_type.size().is_none()
            );
        }
    }

    #[test]
    fn lookups_tell_unknown_objects_from_unknown_subindexes() {
        assert_eq!(find(0x2000, 1).map(|e| e.key), Ok(Key::K3));
        assert_eq!(find(0x2000, 6).map(|e| e.key), Ok(Key::DutyPerPeriod));
        assert_eq!(find(0x2000, 7), Err(AbortCode::NO_SUBINDEX));
        assert_eq!(find(0x1008, 1), Err(AbortCode::NO_SUBINDEX));
        assert_eq!(find(0x2006, 0), Err(AbortCode::NO_OBJECT));
        assert_eq!(find(0x0000, 0), Err(AbortCode::NO_OBJECT));
        assert_eq!(find(0xFFFF, 0xFF), Err(AbortCode::NO_OBJECT));
        assert_eq!(by_name("pressure_loop.k3").map(|e| e.index), Some(0x2000));
        assert_eq!(by_name("device_name").map(|e| e.index), Some(0x1008));
        assert_eq!(find(0x1F50, 1).map(|e| e.key), Ok(Key::ProgramData));
        assert_eq!(find(0x1F51, 1).map(|e| e.key), Ok(Key::ProgramControl));
        assert_eq!(find(0x1F56, 1).map(|e| e.key), Ok(Key::ProgramSoftwareId));
        assert_eq!(find(0x1F57, 1).map(|e| e.key), Ok(Key::FlashStatus));
        assert_eq!(find(0x1F50, 2), Err(AbortCode::NO_SUBINDEX));
        assert_eq!(find(0x1F52, 0), Err(AbortCode::NO_OBJECT));
        assert_eq!(find(0x1F50, 1).map(|e| e.data_type.code()), Ok(0x000F));
    }

    #[test]
    fn parse_checks_length_and_range() {
        let k3 = find(0x2000, 1).unwrap();
        assert_eq!(k3.parse(&6.0f32.to_le_bytes()), Ok(Number::Real(6.0)));
        assert_eq!(k3.parse(&[0, 0]), Err(AbortCode::LENGTH_TOO_LOW));
        assert_eq!(k3.parse(&[0; 5]), Err(AbortCode::LENGTH_TOO_HIGH));
        assert_eq!(
            k3.parse(&1000.0f32.to_le_bytes()),
            Err(AbortCode::VALUE_TOO_HIGH)
        );
        assert_eq!(
            k3.parse(&0.0f32.to_le_bytes()),
            Err(AbortCode::VALUE_TOO_LOW)
        );
        assert_eq!(
            k3.parse(&f32::NAN.to_le_bytes()),
            Err(AbortCode::INVALID_VALUE)
        );
        let cycles = find(0x2003, 1).unwrap();
        assert_eq!(cycles.parse(&[0]), Err(AbortCode::VALUE_TOO_LOW));
        assert_eq!(cycles.parse(&[20]), Ok(Number::Unsigned(20)));
    }
}
