//! EMCY: a node reports a fault (or its clearing) with a CiA 301 error code.

use bitflags::bitflags;

use crate::error::DecodeError;
use crate::signal::Signal;

const fn register_bit(name: &'static str, bit: u8) -> Signal {
    Signal {
        name,
        unit: "",
        start_bit: 16 + bit,
        bits: 1,
        signed: false,
        scale: 1.0,
        offset: 0.0,
        raw_min: 0,
        raw_max: 1,
    }
}

/// Error code, the error register bit by bit (bit 6 is reserved), node data.
pub(crate) const EMCY_SIGNALS: [Signal; 9] = [
    Signal {
        name: "error_code",
        unit: "",
        start_bit: 0,
        bits: 16,
        signed: false,
        scale: 1.0,
        offset: 0.0,
        raw_min: 0,
        raw_max: 0xFFFF,
    },
    register_bit("er_generic", 0),
    register_bit("er_current", 1),
    register_bit("er_voltage", 2),
    register_bit("er_temperature", 3),
    register_bit("er_communication", 4),
    register_bit("er_device_profile", 5),
    register_bit("er_manufacturer", 7),
    Signal {
        name: "node_data",
        unit: "",
        start_bit: 24,
        bits: 40,
        signed: false,
        scale: 1.0,
        offset: 0.0,
        raw_min: 0,
        raw_max: (1 << 40) - 1,
    },
];

/// Bit positions in the error register of `EMCY_SIGNALS[1..8]`.
const REGISTER_BITS: [u8; 7] = [0, 1, 2, 3, 4, 5, 7];

/// CiA 301 reserves bit 6 of the error register (always 0).
pub(crate) const EMCY_RESERVED: u64 = 1 << (16 + 6);

/// A CiA 301 emergency error code.
///
/// Any 16-bit code decodes (a third-party device may send its own); the
/// constants are the codes pamrig's nodes send. Codes `0xFF00..=0xFFFF` are
/// CiA 301's device-specific range.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ErrorCode(pub u16);

impl ErrorCode {
    /// Error reset or no error: every fault has cleared.
    pub const NO_ERROR: ErrorCode = ErrorCode(0x0000);
    /// RPDO timeout: setpoints stopped arriving and the watchdog latched the safe state.
    pub const SETPOINT_TIMEOUT: ErrorCode = ErrorCode(0x8250);
    /// PDO not processed due to length error: a setpoint frame of the wrong length.
    pub const SETPOINT_LENGTH: ErrorCode = ErrorCode(0x8210);
    /// SYNC stopped arriving and the watchdog latched the safe state.
    pub const SYNC_TIMEOUT: ErrorCode = ErrorCode(0xFF01);
    /// A setpoint carried a SYNC counter other than the current cycle's.
    pub const SETPOINT_STALE: ErrorCode = ErrorCode(0xFF02);
    /// A setpoint carried a value outside its range or reserved bits.
    pub const SETPOINT_INVALID: ErrorCode = ErrorCode(0xFF03);
    /// The chamber pressure exceeded the 0.6 MPa gauge limit; the exhaust was opened.
    pub const OVERPRESSURE: ErrorCode = ErrorCode(0xFF10);
    /// The pressure transducer read outside its range.
    pub const PRESSURE_SENSOR_RANGE: ErrorCode = ErrorCode(0xFF20);
    /// The length transducer read outside its range.
    pub const LENGTH_SENSOR_RANGE: ErrorCode = ErrorCode(0xFF21);
    /// A frame arrived on one of the node's own identifiers (its EMCY,
    /// sample or heartbeat): another transmitter sends with the node's
    /// identity. Node data bytes 1–2 hold that identifier, bytes 3–4 how
    /// many such frames the node has received (saturating).
    pub const FOREIGN_TRANSMITTER: ErrorCode = ErrorCode(0xFF30);
    /// The stored configuration was unreadable (corrupt, or of another
    /// format version), or could not be written: the node runs on the
    /// defaults (CiA 301 class 0x63xx, data set).
    pub const STORED_CONFIG_INVALID: ErrorCode = ErrorCode(0x6310);
    /// A program download into 0x1F50 was refused: not a pamrig image, an
    /// image for another board, one too large, or a signature that does not
    /// verify against the bootloader's key (CiA 301 class 0x62xx, user
    /// software). Node data bytes 1–4 hold the SDO abort code the client
    /// was sent, little-endian; the running image stays.
    pub const PROGRAM_REFUSED: ErrorCode = ErrorCode(0x6201);

    /// Whether this is one of the codes pamrig's nodes send (the constants
    /// above). Another code on a pamrig node's EMCY identifier came from a
    /// third-party device or another transmitter.
    pub const fn is_pamrig_code(self) -> bool {
        matches!(
            self,
            Self::NO_ERROR
                | Self::SETPOINT_TIMEOUT
                | Self::SETPOINT_LENGTH
                | Self::SYNC_TIMEOUT
                | Self::SETPOINT_STALE
                | Self::SETPOINT_INVALID
                | Self::OVERPRESSURE
                | Self::PRESSURE_SENSOR_RANGE
                | Self::LENGTH_SENSOR_RANGE
                | Self::FOREIGN_TRANSMITTER
                | Self::STORED_CONFIG_INVALID
                | Self::PROGRAM_REFUSED
        )
    }

    /// A short description of the codes pamrig's nodes send, else of the
    /// CiA 301 error class of the high byte.
    pub const fn describe(self) -> &'static str {
        match self {
            Self::NO_ERROR => "no error (fault cleared)",
            Self::SETPOINT_TIMEOUT => "setpoint timeout: watchdog latched the safe state",
            Self::SETPOINT_LENGTH => "setpoint of wrong length",
            Self::SYNC_TIMEOUT => "SYNC timeout: watchdog latched the safe state",
            Self::SETPOINT_STALE => "stale setpoint (wrong SYNC counter)",
            Self::SETPOINT_INVALID => "invalid setpoint value",
            Self::OVERPRESSURE => "overpressure: exhaust forced open",
            Self::PRESSURE_SENSOR_RANGE => "pressure sensor out of range",
            Self::LENGTH_SENSOR_RANGE => "length sensor out of range",
            Self::FOREIGN_TRANSMITTER => "another transmitter sends on this node's identifiers",
            Self::STORED_CONFIG_INVALID => {
                "stored configuration invalid or not written: defaults in use"
            }
            Self::PROGRAM_REFUSED => "firmware image refused: the running image stays",
            ErrorCode(code) => match code >> 12 {
                0x1 => "generic error",
                0x2 => "current",
                0x3 => "voltage",
                0x4 => "temperature",
                0x5 => "device hardware",
                0x6 => "device software",
                0x7 => "additional modules",
                0x8 => "monitoring",
                0x9 => "external error",
                0xF => "device specific",
                _ => "unassigned error code",
            },
        }
    }
}

bitflags! {
    /// CiA 301 error register (object 0x1001); bit 6 is reserved.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    pub struct ErrorRegister: u8 {
        /// Generic error: set whenever any error is present.
        const GENERIC = 1 << 0;
        /// Current.
        const CURRENT = 1 << 1;
        /// Voltage.
        const VOLTAGE = 1 << 2;
        /// Temperature.
        const TEMPERATURE = 1 << 3;
        /// Communication error (timeouts, invalid frames).
        const COMMUNICATION = 1 << 4;
        /// Device-profile-specific.
        const DEVICE_PROFILE = 1 << 5;
        /// Manufacturer-specific (pamrig: pressure and sensor faults).
        const MANUFACTURER = 1 << 7;
    }
}

/// An emergency message (COB-ID `0x080 + node`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Emergency {
    /// What happened.
    pub code: ErrorCode,
    /// The node's error register after the event.
    pub register: ErrorRegister,
    /// Five manufacturer-specific bytes; pamrig's nodes put the SYNC counter
    /// of the cycle in byte 0 and the offending raw value (little-endian
    /// `i16`) in bytes 1–2, and leave bytes 3–4 zero.
    pub data: [u8; 5],
}

impl Emergency {
    pub(crate) fn to_raw(self) -> [i64; 9] {
        let mut data = [0u8; 8];
        data[..5].copy_from_slice(&self.data);
        let mut raw = [0i64; 9];
        raw[0] = i64::from(self.code.0);
        for (slot, bit) in raw[1..8].iter_mut().zip(REGISTER_BITS) {
            *slot = i64::from((self.register.bits() >> bit) & 1);
        }
        raw[8] = i64::from_le_bytes(data);
        raw
    }

    pub(crate) fn from_raw(raw: &[i64]) -> Result<Self, DecodeError> {
        let raw = crate::message::fields::<9>(raw);
        let register = raw[1..8]
            .iter()
            .zip(REGISTER_BITS)
            .fold(0u8, |bits, (&v, bit)| bits | ((v as u8 & 1) << bit));
        let bytes = raw[8].to_le_bytes();
        let mut data = [0u8; 5];
        data.copy_from_slice(&bytes[..5]);
        Ok(Self {
            code: ErrorCode(raw[0] as u16),
            register: ErrorRegister::from_bits_retain(register),
            data,
        })
    }
}
