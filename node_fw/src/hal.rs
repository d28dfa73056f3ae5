//! The hardware a node runs on, as traits: transducers, valves, a monotonic clock and CAN.
//!
//! [`service`] is the body of the firmware's main loop: it reads the clock,
//! drains the CAN receiver, runs the node, drives the valves, sends what
//! the node has to say and then writes a save requested over SDO to the
//! storage. An MCU board implements these traits over its ADC, GPIO, timer,
//! CAN peripheral and flash; the tests implement them in memory.

use embedded_can::nb::Can;
use pamrig_protocol::embedded_can;
use pamrig_protocol::embedded_can::Frame;

use crate::node::{Node, SensorFault};
use crate::program::ProgramSink;
use crate::storage::Storage;

/// The pressure transducer.
///
/// A reading is the mean of [`NodeConfig::adc_oversampling`] conversions
/// taken at the start of the tick (on an STM32G4 the hardware oversampler
/// at that ratio, its sum divided by the ratio; see [`ADC_OVERSAMPLING`]);
/// a board sets its ADC up from the configuration before the first
/// [`service`].
///
/// [`NodeConfig::adc_oversampling`]: crate::config::NodeConfig::adc_oversampling
/// [`ADC_OVERSAMPLING`]: crate::config::ADC_OVERSAMPLING
pub trait PressureSensor {
    /// Chamber gauge pressure, Pa: the mean of the configured number of
    /// conversions, or why it cannot be read.
    fn read_pa(&mut self) -> Result<f32, SensorFault>;
}

/// The length transducer; its readings are oversampled like the pressure's
/// (see [`PressureSensor`]).
pub trait LengthSensor {
    /// Muscle contraction, m: the mean of the configured number of
    /// conversions, or why it cannot be read.
    fn read_contraction_m(&mut self) -> Result<f32, SensorFault>;
}

/// One solenoid valve.
pub trait Valve {
    /// Commands the valve open or closed.
    fn set_open(&mut self, open: bool);
}

/// A monotonic microsecond clock.
pub trait MonotonicClock {
    /// Microseconds since an arbitrary start; never decreases.
    fn now_us(&mut self) -> u64;
}

/// Everything [`service`] drives.
pub struct Hardware<'a, P, L, F, E, C, B, S> {
    /// Pressure transducer.
    pub pressure: &'a mut P,
    /// Length transducer.
    pub length: &'a mut L,
    /// Fill valve.
    pub fill: &'a mut F,
    /// Exhaust valve.
    pub exhaust: &'a mut E,
    /// Clock.
    pub clock: &'a mut C,
    /// CAN controller.
    pub can: &'a mut B,
    /// The two pages the node's settings are saved in (a flash page each on
    /// a board; [`RamStorage`](crate::storage::RamStorage) where a save
    /// only has to last until power-off).
    pub storage: &'a mut S,
}

/// One pass of the main loop. Frames the node cannot decode are counted by
/// the node; frames the controller refuses to send stay queued in the node
/// for the next pass. A save or restore requested over SDO is written last
/// ([`Node::service_storage`]), and only in a pass whose frames the
/// controller took in full, so its SDO response is on its way before the
/// write, which takes as long as the storage does (a flash page erase on a
/// board). A program download (0x1F50) and the program control commands
/// (0x1F51) go to `program`; a node without a program store passes
/// [`NoProgramStore`](crate::program::NoProgramStore). Returns the number
/// of frames received.
pub fn service<P, L, F, E, C, B, S>(
    node: &mut Node,
    hw: Hardware<'_, P, L, F, E, C, B, S>,
    program: &mut dyn ProgramSink,
) -> usize
where
    P: PressureSensor,
    L: LengthSensor,
    F: Valve,
    E: Valve,
    C: MonotonicClock,
    B: Can,
    S: Storage,
{
    let now_us = hw.clock.now_us();
    let mut received = 0;
    while let Ok(frame) = hw.can.receive() {
        node.on_frame_with_program(
            frame.id(),
            frame.is_remote_frame(),
            frame.data(),
            now_us,
            program,
        );
        received += 1;
    }
    if node.tick_due(now_us) {
        let p = hw.pressure.read_pa();
        let x = hw.length.read_contraction_m();
        node.tick(now_us, p, x);
    }
    let out = node.valve_commands(now_us);
    // Close before open, so the two are never commanded open together.
    if !out.fill {
        hw.fill.set_open(false);
    }
    if !out.exhaust {
        hw.exhaust.set_open(false);
    }
    if out.fill {
        hw.fill.set_open(true);
    }
    if out.exhaust {
        hw.exhaust.set_open(true);
    }
    while let Some(message) = node.peek_transmit() {
        let Ok(encoded) = message.encode::<B::Frame>() else {
            node.pop_transmit();
            continue;
        };
        match hw.can.transmit(&encoded.frame) {
            Ok(_) => {
                node.pop_transmit();
            }
            Err(_) => break,
        }
    }
    while let Some(data) = node.peek_lss_response() {
        let Some(frame) = crate::node::lss_response_id().and_then(|id| B::Frame::new(id, &data))
        else {
            node.pop_lss_response();
            continue;
        };
        match hw.can.transmit(&frame) {
            Ok(_) => {
                node.pop_lss_response();
            }
            Err(_) => break,
        }
    }
    if node.peek_transmit().is_none() && node.peek_lss_response().is_none() {
        node.service_storage(hw.storage);
    }
    received
}
