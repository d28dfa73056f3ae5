//! FDCAN1 in classic mode at 1 Mbit/s, seen by the node as an `embedded_can::nb::Can`.
//!
//! embassy's FDCAN driver offers async and buffered interfaces and its
//! frames implement `embedded_can::Frame`, but no driver implements
//! `embedded_can::nb::Can`, the trait [`hal::service`] takes. [`CanPort`]
//! is that adapter over the buffered driver: the interrupt moves received
//! frames into a queue and queued frames into the controller's transmit
//! buffers, and the port's `receive` and `transmit` only touch the queues,
//! so they never block.
//!
//! The acceptance filters come from [`Node::accepts`] through
//! [`FilterPlan`]; non-matching standard frames and every extended frame
//! are rejected in hardware. Bus-off recovery is the firmware's (the
//! driver's automatic recovery is off), so the main loop can count it and
//! stop it when it repeats.
//!
//! [`hal::service`]: pamrig_node_fw::hal::service
//! [`Node::accepts`]: pamrig_node_fw::node::Node::accepts

use core::num::{NonZeroU8, NonZeroU16};
use core::task::{Context, Poll};

use embassy_stm32::can::config::{GlobalFilter, NominalBitTiming, NonMatchingFilter};
use embassy_stm32::can::enums::BusErrorMode;
use embassy_stm32::can::filter::{
    Action, EXTENDED_FILTER_MAX, ExtendedFilter, Filter, FilterType, STANDARD_FILTER_MAX,
    StandardFilter,
};
use embassy_stm32::can::{
    BufferedCan, BufferedCanReceiver, BufferedCanSender, CanConfigurator, Frame, OperatingMode,
    RxBuf, TxBuf,
};
use pamrig_node_fw::board::can_filter::FilterPlan;
use pamrig_protocol::embedded_can::{self, ErrorKind};

use crate::config::{CAN_PRESCALER, CAN_SEG1, CAN_SEG2, CAN_SJW};

/// Frames the transmit queue holds (the node's own queue holds 16 more).
pub(crate) const TX_QUEUE: usize = 16;
/// Frames (or bus errors) the receive queue holds between two passes of
/// the main loop.
pub(crate) const RX_QUEUE: usize = 32;

/// Standard filter elements of the FDCAN, two identifiers each.
const STANDARD_ELEMENTS: usize = STANDARD_FILTER_MAX as usize;

/// The acceptance plan the hardware can hold.
pub(crate) type Plan = FilterPlan<{ 2 * STANDARD_ELEMENTS }>;

/// The driver's transmit queue.
pub(crate) type TxQueue = TxBuf<TX_QUEUE>;
/// The driver's receive queue.
pub(crate) type RxQueue = RxBuf<RX_QUEUE>;

/// The nominal bit timing of [`crate::config`].
fn bit_timing() -> NominalBitTiming {
    NominalBitTiming {
        prescaler: NonZeroU16::MIN.saturating_add(CAN_PRESCALER - 1),
        seg1: NonZeroU8::MIN.saturating_add(CAN_SEG1 - 1),
        seg2: NonZeroU8::MIN.saturating_add(CAN_SEG2 - 1),
        sync_jump_width: NonZeroU8::MIN.saturating_add(CAN_SJW - 1),
    }
}

/// The standard filter elements of `plan` and how the controller treats
/// frames that match none.
fn filters(plan: &Plan) -> ([StandardFilter; STANDARD_ELEMENTS], GlobalFilter) {
    let mut elements = [StandardFilter::disable(); STANDARD_ELEMENTS];
    for (element, (a, b)) in elements.iter_mut().zip(plan.pairs()) {
        *element = Filter {
            filter: FilterType::DedicatedDual(a, b),
            action: Action::StoreInFifo0,
        };
    }
    let standard = match plan {
        FilterPlan::Only(_) => NonMatchingFilter::Reject,
        FilterPlan::AllStandard => NonMatchingFilter::IntoRxFifo0,
    };
    // Remote frames go through the same filters as data frames: the node
    // decides what a remote frame on one of its identifiers means.
    let global = GlobalFilter::reject_all()
        .set_handle_standard_frames(standard)
        .set_reject_remote_standard_frames(false);
    (elements, global)
}

/// FDCAN1, started, as the node's CAN controller.
pub(crate) struct CanPort {
    bus: BufferedCan<'static, TX_QUEUE, RX_QUEUE>,
    tx: BufferedCanSender,
    rx: BufferedCanReceiver,
    bus_errors: u32,
}

impl CanPort {
    /// Configures the controller in `configurator` (classic CAN, the bit
    /// timing of [`crate::config`], the filters of `plan`, no automatic
    /// bus-off recovery) and starts it on the bus with the queues.
    pub(crate) fn start(
        mut configurator: CanConfigurator<'static>,
        plan: &Plan,
        tx_queue: &'static mut TxQueue,
        rx_queue: &'static mut RxQueue,
    ) -> Self {
        let (standard, global) = filters(plan);
        let config = configurator
            .config()
            .set_nominal_bit_timing(bit_timing())
            .set_global_filter(global)
            .set_automatic_bus_off_recovery(false);
        configurator.set_config(config);
        configurator.properties().set_standard_filters(&standard);
        configurator
            .properties()
            .set_extended_filters(&[ExtendedFilter::disable(); EXTENDED_FILTER_MAX as usize]);
        let bus = configurator
            .start(OperatingMode::NormalOperationMode)
            .buffered(tx_queue, rx_queue);
        let tx = bus.writer();
        let rx = bus.reader();
        Self {
            bus,
            tx,
            rx,
            bus_errors: 0,
        }
    }

    /// Whether the controller is bus-off.
    pub(crate) fn is_bus_off(&self) -> bool {
        matches!(self.bus.properties().bus_error_mode(), BusErrorMode::BusOff)
    }

    /// Starts the recovery from bus-off: the controller rejoins the bus
    /// after 128 occurrences of 11 recessive bits.
    pub(crate) fn recover(&mut self) {
        // The controller sets INIT when it goes bus-off; clearing it starts
        // the recovery sequence (RM0440, FDCAN bus-off recovery).
        embassy_stm32::pac::FDCAN1
            .cccr()
            .modify(|w| w.set_init(false));
    }

    /// The transmit and receive error counters.
    pub(crate) fn error_counters(&self) -> (u8, u8) {
        let p = self.bus.properties();
        (p.tx_error_count(), p.rx_error_count())
    }

    /// Bus errors the driver reported in the receive queue since start.
    pub(crate) fn bus_errors(&self) -> u32 {
        self.bus_errors
    }

    /// Ready once a frame (or a bus error) waits in the receive queue.
    pub(crate) fn poll_received(&self, cx: &mut Context<'_>) -> Poll<()> {
        self.rx.poll_ready_to_receive(cx)
    }
}

impl embedded_can::nb::Can for CanPort {
    type Frame = Frame;
    type Error = ErrorKind;

    /// Queues `frame`; `WouldBlock` while the queue is full (the node keeps
    /// the message for its next pass).
    fn transmit(&mut self, frame: &Frame) -> nb::Result<Option<Frame>, ErrorKind> {
        self.tx
            .try_write(*frame)
            .map(|()| None)
            .map_err(|_| nb::Error::WouldBlock)
    }

    /// The next received frame; bus errors in the queue are counted and
    /// skipped, `WouldBlock` once it is empty.
    fn receive(&mut self) -> nb::Result<Frame, ErrorKind> {
        loop {
            match self.rx.try_receive() {
                Ok(Ok(envelope)) => return Ok(envelope.frame),
                Ok(Err(_)) => self.bus_errors = self.bus_errors.saturating_add(1),
                Err(_) => return Err(nb::Error::WouldBlock),
            }
        }
    }
}
