//! Signal descriptions: where a value sits in a payload and how raw maps to physical.
//!
//! Each message's payload is a little-endian 64-bit word (DBC byte order `@1`,
//! "Intel"), and every signal is a bit field of it. The table of a message's
//! signals is the single source the codec packs with; `protocol/pamrig.dbc`
//! describes the same layout for other tools and a workspace test keeps the
//! two equal.

/// An unsigned, unscaled field of `bits` bits from `start_bit`: the DBC's
/// view of a frame whose bytes mean different things by command (SDO, LSS).
pub(crate) const fn raw_field(name: &'static str, start_bit: u8, bits: u8) -> Signal {
    Signal {
        name,
        unit: "",
        start_bit,
        bits,
        signed: false,
        scale: 1.0,
        offset: 0.0,
        raw_min: 0,
        raw_max: (1i64 << bits) - 1,
    }
}

/// One signal of a message: bit layout, scaling, unit and valid range.
///
/// `physical = raw * scale + offset`. The valid range is given in raw counts so
/// it is exact; the physical range is `raw_min * scale + offset ..= raw_max *
/// scale + offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Signal {
    /// Signal name, as in the DBC.
    pub name: &'static str,
    /// SI unit of the physical value (`""` for counts, ratios and enumerations).
    pub unit: &'static str,
    /// Bit position of the least significant bit in the little-endian payload.
    pub start_bit: u8,
    /// Width in bits, `1..=40`.
    pub bits: u8,
    /// Two's complement (`true`) or unsigned.
    pub signed: bool,
    /// Physical units per raw count (the resolution).
    pub scale: f64,
    /// Physical value of raw 0.
    pub offset: f64,
    /// Smallest valid raw value.
    pub raw_min: i64,
    /// Largest valid raw value.
    pub raw_max: i64,
}

/// Result of converting a physical value to raw counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Quantized {
    /// The raw value, inside the signal's range.
    pub raw: i64,
    /// `true` when the value was outside the range (or not a number) and was
    /// replaced by the nearest bound (or by the in-range value nearest zero).
    pub saturated: bool,
}

impl Signal {
    /// Smallest valid physical value.
    pub fn min(&self) -> f64 {
        self.physical(self.raw_min)
    }

    /// Largest valid physical value.
    pub fn max(&self) -> f64 {
        self.physical(self.raw_max)
    }

    /// Raw counts to physical value, in `f64` (host side).
    pub fn physical(&self, raw: i64) -> f64 {
        raw as f64 * self.scale + self.offset
    }

    /// Raw counts to physical value, in `f32` (fast on an FPU-equipped MCU).
    pub fn physical_f32(&self, raw: i64) -> f32 {
        raw as f32 * self.scale as f32 + self.offset as f32
    }

    /// Physical value to raw counts, rounding to nearest and saturating at the
    /// range. NaN maps to the valid raw value closest to zero and is flagged.
    pub fn quantize(&self, value: f32) -> Quantized {
        if value.is_nan() {
            return Quantized {
                raw: 0i64.clamp(self.raw_min, self.raw_max),
                saturated: true,
            };
        }
        let counts = (value - self.offset as f32) / self.scale as f32;
        // Round half away from zero. `as` truncates toward zero (saturating at
        // the i64 range); the fraction `counts - truncated` is exact in f32,
        // unlike `counts + 0.5`, which can round up a value just below .5.
        let truncated = counts as i64;
        let fraction = counts - truncated as f32;
        let rounded = if fraction >= 0.5 {
            truncated.saturating_add(1)
        } else if fraction <= -0.5 {
            truncated.saturating_sub(1)
        } else {
            truncated
        };
        let raw = rounded.clamp(self.raw_min, self.raw_max);
        Quantized {
            raw,
            saturated: raw != rounded,
        }
    }

    /// Whether `raw` lies in the valid range.
    pub fn in_range(&self, raw: i64) -> bool {
        (self.raw_min..=self.raw_max).contains(&raw)
    }

    /// Bit mask of the signal within the 64-bit payload word.
    pub const fn mask(&self) -> u64 {
        let width = if self.bits >= 64 {
            u64::MAX
        } else {
            (1u64 << self.bits) - 1
        };
        width << self.start_bit
    }

    /// Reads the signal's raw value from a payload word, sign-extending if signed.
    pub fn extract(&self, word: u64) -> i64 {
        let field = (word & self.mask()) >> self.start_bit;
        if self.signed && self.bits < 64 && field & (1u64 << (self.bits - 1)) != 0 {
            (field | !((1u64 << self.bits) - 1)) as i64
        } else {
            field as i64
        }
    }

    /// Writes `raw` into the signal's bits of a payload word (other bits untouched).
    pub fn insert(&self, word: u64, raw: i64) -> u64 {
        let field = ((raw as u64) << self.start_bit) & self.mask();
        (word & !self.mask()) | field
    }
}

/// A signal together with the raw value one message carries for it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SignalValue {
    /// Which signal.
    pub signal: &'static Signal,
    /// Its raw value in the payload.
    pub raw: i64,
}

impl SignalValue {
    /// The physical value in the signal's unit.
    pub fn value(&self) -> f64 {
        self.signal.physical(self.raw)
    }
}

/// The signal values of one message, in payload order.
pub type SignalValues = heapless::Vec<SignalValue, 12>;

#[cfg(test)]
mod tests {
    use super::*;

    const PRESSURE: Signal = Signal {
        name: "pressure",
        unit: "Pa",
        start_bit: 16,
        bits: 16,
        signed: true,
        scale: 20.0,
        offset: 0.0,
        raw_min: -5000,
        raw_max: 32500,
    };

    #[test]
    fn quantize_rounds_to_nearest_and_saturates_at_range() {
        assert_eq!(PRESSURE.quantize(250_009.0).raw, 12_500);
        assert_eq!(PRESSURE.quantize(250_011.0).raw, 12_501);
        assert_eq!(PRESSURE.quantize(-250.0).raw, -13);
        let high = PRESSURE.quantize(1.0e9);
        assert_eq!((high.raw, high.saturated), (32_500, true));
        let low = PRESSURE.quantize(f32::NEG_INFINITY);
        assert_eq!((low.raw, low.saturated), (-5000, true));
        let nan = PRESSURE.quantize(f32::NAN);
        assert_eq!((nan.raw, nan.saturated), (0, true));
        assert!(!PRESSURE.quantize(650_000.0).saturated);
    }

    #[test]
    fn insert_then_extract_returns_the_signed_value() {
        let word = PRESSURE.insert(u64::MAX, -5000);
        assert_eq!(PRESSURE.extract(word), -5000);
        assert_eq!(word & !PRESSURE.mask(), !PRESSURE.mask());
        let word = PRESSURE.insert(0, 32_500);
        assert_eq!(word, 32_500u64 << 16);
    }
}
