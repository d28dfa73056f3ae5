//! Transducer scaling: ADC counts to SI units from a zero and span calibration, with a range check.
//!
//! A reading is the mean of an oversampled burst in ADC counts (fractional
//! after the mean). The calibration is the instrument's usual pair: the
//! zero (counts at the lower range value) and the span (counts from the
//! lower to the upper range value). A reading further outside the
//! transducer's output range than the tolerance, or at the ADC's full
//! scale (the input is clipped there, whatever the signal), is
//! [`SensorFault::OutOfRange`]; the node's own limits
//! ([`Limits`](crate::config::Limits)) are checked after that.

use crate::node::SensorFault;

/// The calibration of one linear transducer read through an ADC.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// ADC counts at the lower range value (the zero).
    pub zero_counts: f32,
    /// ADC counts from the lower to the upper range value (the span);
    /// negative for a transducer whose output falls as the quantity rises.
    pub span_counts: f32,
    /// The quantity at the lower and at the upper range value, SI units.
    pub range_si: (f32, f32),
    /// How far beyond either end of the range, as a fraction of the span, a
    /// reading still counts as valid (transducer and divider tolerances).
    pub tolerance: f32,
    /// The ADC's full-scale reading, counts (4095 for 12 bits); a reading
    /// within half a count of it is clipped.
    pub full_scale_counts: f32,
}

impl Calibration {
    /// The nominal calibration of a transducer whose output goes from
    /// `output_v.0` to `output_v.1` volts over `range_si`, seen through a
    /// divider of ratio `divider` (pin voltage / transducer voltage) by an
    /// ADC of `full_scale_counts` at `vref_v`. A bench calibration replaces
    /// its zero and span with measured ones.
    pub const fn nominal(
        output_v: (f32, f32),
        divider: f32,
        vref_v: f32,
        full_scale_counts: f32,
        range_si: (f32, f32),
        tolerance: f32,
    ) -> Self {
        let counts_per_v = divider / vref_v * full_scale_counts;
        Self {
            zero_counts: output_v.0 * counts_per_v,
            span_counts: (output_v.1 - output_v.0) * counts_per_v,
            range_si,
            tolerance,
            full_scale_counts,
        }
    }

    /// The quantity a reading of `counts` stands for, SI units, or
    /// [`SensorFault::OutOfRange`] if the reading lies outside the
    /// transducer's range (by more than the tolerance), is clipped at the
    /// ADC's full scale, is not finite, or the calibration itself is unusable
    /// (a zero or non-finite span).
    pub fn to_si(&self, counts: f32) -> Result<f32, SensorFault> {
        let usable = self.span_counts.is_finite()
            && self.span_counts != 0.0
            && self.zero_counts.is_finite()
            && self.tolerance.is_finite();
        if !usable || !counts.is_finite() || counts >= self.full_scale_counts - 0.5 {
            return Err(SensorFault::OutOfRange);
        }
        let fraction = (counts - self.zero_counts) / self.span_counts;
        if fraction < -self.tolerance || fraction > 1.0 + self.tolerance {
            return Err(SensorFault::OutOfRange);
        }
        let (lo, hi) = self.range_si;
        let value = lo + fraction * (hi - lo);
        if value.is_finite() {
            Ok(value)
        } else {
            Err(SensorFault::OutOfRange)
        }
    }
}

/// Settings of a hardware oversampler that sums `ratio` conversions and
/// shifts the sum right by `shift` bits, as the STM32G4's ADC does (ratios
/// 2 to 256 in powers of two, shifts 0 to 8, a 16-bit result register).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Oversampler {
    /// Conversions summed into one result.
    pub ratio: u16,
    /// Right shift applied to the sum, bits.
    pub shift: u8,
}

impl Oversampler {
    /// Width of the converter's result, bits.
    pub const CONVERSION_BITS: u32 = 12;
    /// Width of the oversampler's result register, bits.
    pub const RESULT_BITS: u32 = 16;

    /// The settings that sum `ratio` conversions and keep as many bits as
    /// the 16-bit result holds: no shift up to 16 conversions, then
    /// log2(ratio) − 4 bits. `None` unless `ratio` is a power of two in
    /// 2..=256.
    pub const fn for_ratio(ratio: u16) -> Option<Self> {
        if ratio < 2 || ratio > 256 || !ratio.is_power_of_two() {
            return None;
        }
        let log2 = ratio.trailing_zeros();
        let spare = Self::RESULT_BITS - Self::CONVERSION_BITS;
        let shift = log2.saturating_sub(spare);
        Some(Self {
            ratio,
            shift: shift as u8,
        })
    }

    /// The STM32G4's OVSR field for this ratio (ratio = 2^(OVSR + 1)).
    pub const fn ratio_code(&self) -> u8 {
        (self.ratio.trailing_zeros() - 1) as u8
    }

    /// The mean of the burst in conversion counts, from the oversampler's
    /// result register.
    pub fn mean_counts(&self, result: u16) -> f32 {
        f32::from(result) * f32::from(1u16 << self.shift) / f32::from(self.ratio)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 0–10 V pressure transducer for 0–1 MPa behind a 10 k / 32 k divider.
    const PRESSURE: Calibration =
        Calibration::nominal((0.0, 10.0), 10.0 / 32.0, 3.3, 4095.0, (0.0, 1.0e6), 0.02);

    fn counts_at(v: f32) -> f32 {
        v * 10.0 / 32.0 / 3.3 * 4095.0
    }

    #[test]
    fn nominal_calibration_maps_the_output_range_onto_the_quantity() {
        let mid = PRESSURE.to_si(counts_at(5.0)).unwrap();
        assert!((mid - 500_000.0).abs() < 1.0, "{mid}");
        let top = PRESSURE.to_si(counts_at(10.0)).unwrap();
        assert!((top - 1.0e6).abs() < 1.0, "{top}");
        assert_eq!(PRESSURE.to_si(0.0), Ok(0.0));
    }

    #[test]
    fn readings_beyond_the_tolerance_are_out_of_range() {
        // 2 % of a 1 MPa span: 20 kPa either side.
        assert!(PRESSURE.to_si(counts_at(10.15)).is_ok());
        assert_eq!(
            PRESSURE.to_si(counts_at(10.3)),
            Err(SensorFault::OutOfRange)
        );
        let offset = Calibration {
            zero_counts: 400.0,
            ..PRESSURE
        };
        assert!(offset.to_si(400.0 - 0.01 * PRESSURE.span_counts).is_ok());
        assert_eq!(
            offset.to_si(400.0 - 0.03 * PRESSURE.span_counts),
            Err(SensorFault::OutOfRange)
        );
    }

    #[test]
    fn a_clipped_reading_is_out_of_range_even_inside_a_wide_tolerance() {
        let wide = Calibration {
            tolerance: 1.0,
            ..PRESSURE
        };
        assert!(wide.to_si(4094.0).is_ok());
        assert_eq!(wide.to_si(4095.0), Err(SensorFault::OutOfRange));
        assert_eq!(wide.to_si(70_000.0), Err(SensorFault::OutOfRange));
    }

    #[test]
    fn a_falling_transducer_scales_with_a_negative_span() {
        // 0.25 m of contraction at 10 % of the potentiometer, none at 90 %.
        let length = Calibration {
            zero_counts: 0.9 * 4095.0,
            span_counts: -0.8 * 4095.0,
            range_si: (0.0, 0.25),
            tolerance: 0.02,
            full_scale_counts: 4095.0,
        };
        let x = length.to_si(0.5 * 4095.0).unwrap();
        assert!((x - 0.125).abs() < 1e-6, "{x}");
        // A broken wiper pulled to ground reads 0: out of range.
        assert_eq!(length.to_si(0.0), Err(SensorFault::OutOfRange));
    }

    #[test]
    fn bad_readings_and_unusable_calibrations_are_faults_not_panics() {
        for counts in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -1.0e30] {
            assert_eq!(PRESSURE.to_si(counts), Err(SensorFault::OutOfRange));
        }
        for span in [0.0, f32::NAN, f32::INFINITY] {
            let bad = Calibration {
                span_counts: span,
                ..PRESSURE
            };
            assert_eq!(bad.to_si(100.0), Err(SensorFault::OutOfRange));
        }
    }

    #[test]
    fn oversampler_settings_fit_the_sum_in_sixteen_bits() {
        for log2 in 1..=8u32 {
            let ratio = 1u16 << log2;
            let o = Oversampler::for_ratio(ratio).unwrap();
            assert_eq!(1u32 << (o.ratio_code() + 1), u32::from(ratio));
            let max_sum = 4095u32 * u32::from(ratio);
            assert!(max_sum >> o.shift <= 0xFFFF, "ratio {ratio}");
            // Not more shift than needed: one bit less would overflow or be none.
            if o.shift > 0 {
                assert!(max_sum >> (o.shift - 1) > 0xFFFF, "ratio {ratio}");
            }
        }
        for bad in [0, 1, 3, 48, 512, 1024] {
            assert_eq!(Oversampler::for_ratio(bad), None, "{bad}");
        }
    }

    #[test]
    fn mean_counts_undo_the_sum_and_the_shift() {
        let o = Oversampler::for_ratio(crate::config::ADC_OVERSAMPLING).unwrap();
        assert_eq!((o.ratio, o.shift, o.ratio_code()), (64, 2, 5));
        // 64 conversions of 1000.5 counts on average: the sum 64 032, shifted by 2.
        assert_eq!(o.mean_counts(64_032 >> 2), 1000.5);
        let o16 = Oversampler::for_ratio(16).unwrap();
        assert_eq!(o16.mean_counts(16 * 4095), 4095.0);
    }
}
