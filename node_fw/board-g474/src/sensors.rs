//! The two transducers on ADC1 and ADC2, oversampled in hardware and scaled to SI units.
//!
//! Each transducer has its own ADC, set up for the node's oversampling
//! ratio ([`ADC_OVERSAMPLING`](pamrig_node_fw::config::ADC_OVERSAMPLING)):
//! one software trigger converts the whole burst and the result register
//! holds its sum, shifted to fit 16 bits. The reading is the burst's mean
//! in counts, scaled by the transducer's calibration, which also decides
//! whether it lies in the transducer's range.

use embassy_stm32::Peri;
use embassy_stm32::adc::{Adc, AdcConfig, Rovsm, Trovs};
use embassy_stm32::peripherals::{ADC1, ADC2, PA0, PA1};
use pamrig_node_fw::board::transducer::{Calibration, Oversampler};
use pamrig_node_fw::hal::{LengthSensor, PressureSensor};
use pamrig_node_fw::node::SensorFault;

use crate::config::SAMPLE_TIME;

/// The ADC configuration of `oversampler`: ratio and shift, every
/// conversion of the burst on one trigger.
pub(crate) fn adc_config(oversampler: Oversampler) -> AdcConfig {
    AdcConfig {
        oversampling_ratio: Some(oversampler.ratio_code()),
        oversampling_shift: Some(oversampler.shift),
        oversampling_mode: Some((Rovsm::RESUMED, Trovs::AUTOMATIC, true)),
        ..AdcConfig::default()
    }
}

/// The pressure transducer on PA0 (ADC1 channel 1).
pub(crate) struct Pressure {
    adc: Adc<'static, ADC1>,
    pin: Peri<'static, PA0>,
    oversampler: Oversampler,
    calibration: Calibration,
}

impl Pressure {
    /// The transducer on `pin`, read by `adc` set up with [`adc_config`]
    /// for the same `oversampler`.
    pub(crate) fn new(
        adc: Adc<'static, ADC1>,
        pin: Peri<'static, PA0>,
        oversampler: Oversampler,
        calibration: Calibration,
    ) -> Self {
        Self {
            adc,
            pin,
            oversampler,
            calibration,
        }
    }
}

impl PressureSensor for Pressure {
    fn read_pa(&mut self) -> Result<f32, SensorFault> {
        let result = self.adc.blocking_read(&mut self.pin, SAMPLE_TIME);
        self.calibration.to_si(self.oversampler.mean_counts(result))
    }
}

/// The length transducer on PA1 (ADC2 channel 2).
pub(crate) struct Length {
    adc: Adc<'static, ADC2>,
    pin: Peri<'static, PA1>,
    oversampler: Oversampler,
    calibration: Calibration,
}

impl Length {
    /// The transducer on `pin`, read by `adc` set up with [`adc_config`]
    /// for the same `oversampler`.
    pub(crate) fn new(
        adc: Adc<'static, ADC2>,
        pin: Peri<'static, PA1>,
        oversampler: Oversampler,
        calibration: Calibration,
    ) -> Self {
        Self {
            adc,
            pin,
            oversampler,
            calibration,
        }
    }
}

impl LengthSensor for Length {
    fn read_contraction_m(&mut self) -> Result<f32, SensorFault> {
        let result = self.adc.blocking_read(&mut self.pin, SAMPLE_TIME);
        self.calibration.to_si(self.oversampler.mean_counts(result))
    }
}
