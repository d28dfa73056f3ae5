//! Node sample (TPDO1): what a node measured in answer to one SYNC.

use bitflags::bitflags;

use crate::error::DecodeError;
use crate::kind::MessageKind;
use crate::signal::Signal;
use crate::sync::{counter_from_raw, counter_signal};
use crate::sync_counter::SyncCounter;

const fn flag(name: &'static str, bit: u8) -> Signal {
    Signal {
        name,
        unit: "",
        start_bit: 56 + bit,
        bits: 1,
        signed: false,
        scale: 1.0,
        offset: 0.0,
        raw_min: 0,
        raw_max: 1,
    }
}

pub(crate) const SAMPLE_SIGNALS: [Signal; 10] = [
    // 5 µm per count, 0 ..= 0.3 m (the stroke is at most 25 % of 0.6 m).
    Signal {
        name: "contraction",
        unit: "m",
        start_bit: 0,
        bits: 16,
        signed: false,
        scale: 5e-6,
        offset: 0.0,
        raw_min: 0,
        raw_max: 60_000,
    },
    // Gauge pressure, 20 Pa per count, -100 kPa ..= 650 kPa.
    Signal {
        name: "pressure",
        unit: "Pa",
        start_bit: 16,
        bits: 16,
        signed: true,
        scale: 20.0,
        offset: 0.0,
        raw_min: -5_000,
        raw_max: 32_500,
    },
    // Duty command u of the pressure loop (the paper's (61)), before the
    // PWM's minimum pulse and carry; 1e-4 per count, -1 (exhaust fully open)
    // ..= +1 (fill fully open).
    Signal {
        name: "duty_cmd",
        unit: "",
        start_bit: 32,
        bits: 16,
        signed: true,
        scale: 1e-4,
        offset: 0.0,
        raw_min: -10_000,
        raw_max: 10_000,
    },
    counter_signal("sync_counter", 48),
    flag("flag_watchdog", 0),
    flag("flag_overpressure", 1),
    flag("flag_sensor_fault", 2),
    flag("flag_setpoint_stale", 3),
    flag("flag_setpoint_invalid", 4),
    flag("flag_duty_saturated", 5),
];

/// Bits 62 and 63 are reserved.
pub(crate) const SAMPLE_RESERVED: u64 = 0b11 << 62;

bitflags! {
    /// Status flags a node reports with each sample.
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
    pub struct StatusFlags: u8 {
        /// The watchdog latched the safe state; only an NMT command clears it.
        const WATCHDOG = 1 << 0;
        /// Pressure above the 0.6 MPa gauge limit: the exhaust is forced open.
        const OVERPRESSURE = 1 << 1;
        /// A transducer reads outside its range.
        const SENSOR_FAULT = 1 << 2;
        /// The last setpoint carried the wrong SYNC counter.
        const SETPOINT_STALE = 1 << 3;
        /// The last setpoint was refused (out of range or reserved bits set).
        const SETPOINT_INVALID = 1 << 4;
        /// The pressure loop asked for more than full duty.
        const DUTY_SATURATED = 1 << 5;
    }
}

/// A node's sample for one SYNC cycle (COB-ID `0x180 + node`).
///
/// | field | signal | unit | resolution | range |
/// |---|---|---|---|---|
/// | `contraction_m` | `contraction` | m | 5 µm | 0 ..= 0.3 |
/// | `pressure_pa` | `pressure` | Pa (gauge) | 20 Pa | −100 000 ..= 650 000 |
/// | `duty_cmd` | `duty_cmd` | 1 | 1e-4 | −1 ..= 1 |
/// | `sync` | `sync_counter` | – | 1 | 1 ..= 240 |
/// | `status` | `flag_*` | – | bit | 6 flags |
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeSample {
    /// Muscle contraction measured by the length transducer, m.
    pub contraction_m: f32,
    /// Chamber gauge pressure, Pa.
    pub pressure_pa: f32,
    /// Duty command u of the pressure loop at its last tick (the paper's
    /// (61)), before the PWM turns it into pulses (minimum pulse, carry of
    /// the remainder, delay compensation): positive opens the fill valve,
    /// negative the exhaust valve; 0 while an override (hold, vent, safe
    /// state) drives the valves.
    pub duty_cmd: f32,
    /// The SYNC this sample answers.
    pub sync: SyncCounter,
    /// Node status.
    pub status: StatusFlags,
}

impl NodeSample {
    pub(crate) fn to_raw(self) -> ([i64; 10], u16) {
        let q = [
            SAMPLE_SIGNALS[0].quantize(self.contraction_m),
            SAMPLE_SIGNALS[1].quantize(self.pressure_pa),
            SAMPLE_SIGNALS[2].quantize(self.duty_cmd),
        ];
        let saturated = crate::message::saturation_mask(&q);
        let mut raw = [0i64; 10];
        raw[..4].copy_from_slice(&[q[0].raw, q[1].raw, q[2].raw, i64::from(self.sync.get())]);
        for (bit, slot) in raw[4..].iter_mut().enumerate() {
            *slot = i64::from((self.status.bits() >> bit) & 1);
        }
        (raw, saturated)
    }

    pub(crate) fn from_raw(raw: &[i64]) -> Result<Self, DecodeError> {
        let raw = crate::message::fields::<10>(raw);
        let status = raw[4..]
            .iter()
            .enumerate()
            .fold(0u8, |bits, (bit, &v)| bits | ((v as u8 & 1) << bit));
        Ok(Self {
            contraction_m: SAMPLE_SIGNALS[0].physical_f32(raw[0]),
            pressure_pa: SAMPLE_SIGNALS[1].physical_f32(raw[1]),
            duty_cmd: SAMPLE_SIGNALS[2].physical_f32(raw[2]),
            sync: counter_from_raw(MessageKind::Sample, "sync_counter", raw[3])?,
            status: StatusFlags::from_bits_retain(status),
        })
    }
}
