//! The image's configuration: node id, safe state, transducer calibrations, CAN and timing constants.
//!
//! Everything a builder of a node might change is here. The transducer
//! calibrations are the nominal ones computed from the data-sheet output
//! ranges and the divider on the board (docs/hardware.md); a bench
//! calibration of the fitted transducers replaces their zero and span.

use embassy_stm32::adc::SampleTime;
use pamrig_node_fw::board::bus_off::BusOffConfig;
use pamrig_node_fw::board::transducer::{Calibration, Oversampler};
use pamrig_node_fw::config::{ADC_OVERSAMPLING, SafeState};
use pamrig_protocol::NodeId;

/// The node id when no id jumper is fitted: `None`, so a board with its
/// jumpers open waits in LSS (CiA 305) for an id from
/// `pamrig node lss assign`, and boots with the one LSS stored after that.
/// An image built with `Some(id)` runs as that node instead.
pub(crate) const DEFAULT_NODE_ID: Option<NodeId> = None;

/// The id the node's configuration carries while it waits in LSS (not
/// used on the bus until LSS gives the real one).
#[allow(
    clippy::panic,
    reason = "evaluated at compile time: an invalid id fails the build"
)]
pub(crate) const PLACEHOLDER_NODE_ID: NodeId = match NodeId::new(1) {
    Some(id) => id,
    None => panic!("1 is a node id"),
};

/// What the valves do when the node is not in control: from reset until the
/// host first starts the node, after a tripped watchdog, and after repeated
/// bus-offs.
///
/// Before the start the node logic itself holds, and its estimator tracks
/// the measurements with the valves closed; with `Vent` the board opens the
/// exhaust behind the logic's back until the start, so while the muscle
/// empties the estimator is fed a duty that is not the valves' and its
/// estimates may drift (not measured; `Hold` has no such mismatch).
pub(crate) const SAFE_STATE: SafeState = SafeState::Hold;

/// The ADC's full-scale reading, counts (12 bits).
pub(crate) const ADC_FULL_SCALE: f32 = 4095.0;

/// The ADC's reference: VREF+ is tied to VDDA, 3.3 V on the NUCLEO board.
pub(crate) const VREF_V: f32 = 3.3;

/// Sample time of each conversion: 24.5 ADC clocks at 42.5 MHz, 0.58 µs,
/// ample for a source behind the filter capacitor (docs/hardware.md).
/// With the 12.5 clocks of the conversion, 64 conversions take 56 µs.
pub(crate) const SAMPLE_TIME: SampleTime = SampleTime::CYCLES24_5;

/// Pressure transducer: a 0–10 V output for 0–1 MPa gauge, through a
/// 22 kΩ / 10 kΩ divider (10 V at the transducer is 3.125 V at the pin).
/// A reading 2 % of the span beyond either end is a fault.
pub(crate) const PRESSURE: Calibration = Calibration::nominal(
    (0.0, 10.0),
    10.0 / 32.0,
    VREF_V,
    ADC_FULL_SCALE,
    (0.0, 1.0e6),
    0.02,
);

/// Length transducer: a draw-wire potentiometer supplied from VREF+, so its
/// wiper is ratiometric and needs no divider. Mounted so that the wire is
/// drawn out to 80 % of its travel with the muscle at rest (no contraction)
/// and to 20 % at 0.15 m of contraction (a quarter of the 0.6 m muscle),
/// with a 250 mm measuring range that is 150 mm over 60 % of the travel.
/// Readings more than 7 % of the span (10.5 mm) beyond either end are a
/// fault; a broken wiper or wire reads at a rail, far outside.
pub(crate) const LENGTH: Calibration = Calibration {
    zero_counts: 0.8 * ADC_FULL_SCALE,
    span_counts: -0.6 * ADC_FULL_SCALE,
    range_si: (0.0, 0.15),
    tolerance: 0.07,
    full_scale_counts: ADC_FULL_SCALE,
};

/// The CAN bit rate, bit/s.
pub(crate) const CAN_BITRATE: u32 = 1_000_000;

/// The FDCAN kernel clock: the board's 24 MHz crystal (HSE), whose
/// accuracy CAN needs (the internal RC oscillator's 1 % is too coarse at
/// 1 Mbit/s).
pub(crate) const CAN_CLOCK_HZ: u32 = 24_000_000;

/// Nominal bit timing at [`CAN_CLOCK_HZ`]: a prescaler of 3 gives 8 time
/// quanta per bit (1 + 6 + 1), sampled at 87.5 %, with a resynchronisation
/// jump width of 1 quantum.
pub(crate) const CAN_PRESCALER: u16 = 3;
/// Time quanta of the bit's first segment (propagation and phase 1).
pub(crate) const CAN_SEG1: u8 = 6;
/// Time quanta of the bit's second segment (phase 2).
pub(crate) const CAN_SEG2: u8 = 1;
/// Resynchronisation jump width, time quanta.
pub(crate) const CAN_SJW: u8 = 1;

const _: () = assert!(
    CAN_CLOCK_HZ / (CAN_PRESCALER as u32 * (1 + CAN_SEG1 as u32 + CAN_SEG2 as u32)) == CAN_BITRATE
);

/// Bus-offs that latch the safe state (see
/// [`bus_off`](pamrig_node_fw::board::bus_off)).
pub(crate) const BUS_OFF: BusOffConfig = BusOffConfig {
    max_bus_offs: 3,
    window_us: 10_000_000,
};

/// Timeout of the independent watchdog, µs: the main loop passes at least
/// once per 1 ms control tick, so 30 missed ticks mean it hangs. It is also
/// how long the valves may keep their last command after a panic before the
/// reset closes them.
pub(crate) const IWDG_TIMEOUT_US: u32 = 30_000;

/// How often the loop's timing is logged, µs.
pub(crate) const TIMING_REPORT_US: u64 = 10_000_000;

/// The ADCs' oversampler for the node's ratio.
#[allow(
    clippy::panic,
    reason = "evaluated at compile time: a ratio the ADC cannot do fails the build"
)]
pub(crate) const OVERSAMPLER: Oversampler = match Oversampler::for_ratio(ADC_OVERSAMPLING) {
    Some(o) => o,
    None => panic!("ADC_OVERSAMPLING must be a power of two in 2..=256"),
};
