//! Firmware image of a pamrig driver node on the NUCLEO-G474RE (STM32G474RE).
//!
//! The node's logic is `pamrig-node-fw`, unchanged: this image is the glue
//! that gives [`hal::service`] its hardware and calls it from the main
//! loop. FDCAN1 at 1 Mbit/s ([`can`]), the two transducers on ADC1 and ADC2
//! with hardware oversampling ([`sensors`]), the two valves on GPIOs
//! ([`valves`]), embassy-time's 1 MHz clock, the independent watchdog, the
//! saved settings in the last two flash pages ([`flash_storage`]), the
//! update slot as the node's program store ([`update`]), and the node id
//! from jumpers. The pin map, the wiring and the flash layout
//! ([`layout`], shared with the bootloader in `bootloader/`) are in
//! docs/hardware.md.
//!
//! Order at boot: clocks, then the valves into the configured safe state
//! (they are closed by their gate pull-downs until then), the node id, the
//! ADCs, CAN, and last the independent watchdog. The safe state stays
//! forced until the host first starts the node (NMT start); a panic stops
//! the loop, the watchdog resets the MCU, and the boot starts over in the
//! safe state.
//!
//! The image runs behind the bootloader, from the active slot. A new image
//! runs on trial until the host first starts the node: only then does it
//! mark itself booted, so an image that never gets there is rolled back
//! at the next reset (the watchdog's, if it hangs).
#![no_std]
#![no_main]

mod can;
mod config;
mod flash_storage;
/// The node's flash layout.
#[allow(dead_code)]
mod layout {
    include!("layout.rs");
}
mod sensors;
mod update;
mod valves;

use core::future::poll_fn;

use defmt::{error, info, warn};
use defmt_rtt as _;
use embassy_executor::Spawner;
use embassy_futures::select::select;
use embassy_stm32::adc::Adc;
use embassy_stm32::flash::Flash;
use embassy_stm32::gpio::{Input, Level, Output, Pull, Speed};
use embassy_stm32::peripherals::FDCAN1;
use embassy_stm32::time::Hertz;
use embassy_stm32::wdg::IndependentWatchdog;
use embassy_stm32::{Config, bind_interrupts};
use embassy_time::{Instant, Timer};
use pamrig_node_fw::board::bus_off::{BusOffAction, BusOffMonitor};
use pamrig_node_fw::board::loop_timing::LoopTiming;
use pamrig_node_fw::board::node_id;
use pamrig_node_fw::config::NodeConfig;
use pamrig_node_fw::hal::{self, Hardware, MonotonicClock};
use pamrig_node_fw::node::Node;
use pamrig_node_fw::node::serial_from_uid;
use pamrig_node_fw::program::{NoProgramStore, ProgramSink};
use pamrig_protocol::NmtState;
use panic_probe as _;
use static_cell::StaticCell;

use crate::can::{CanPort, Plan, RxQueue, TxQueue};
use crate::config::{
    BUS_OFF, CAN_BITRATE, CAN_CLOCK_HZ, DEFAULT_NODE_ID, IWDG_TIMEOUT_US, LENGTH, OVERSAMPLER,
    PLACEHOLDER_NODE_ID, PRESSURE, SAFE_STATE, TIMING_REPORT_US,
};
use crate::flash_storage::FlashStorage;
use crate::sensors::{Length, Pressure, adc_config};
use crate::valves::{ValveOutput, safe_openings};

// The one place with `unsafe` in this crate's source: the interrupt
// vectors this macro defines (`#[unsafe(no_mangle)] unsafe extern "C" fn`)
// for the FDCAN driver's handlers.
bind_interrupts!(struct Irqs {
    FDCAN1_IT0 => embassy_stm32::can::IT0InterruptHandler<FDCAN1>;
    FDCAN1_IT1 => embassy_stm32::can::IT1InterruptHandler<FDCAN1>;
});

/// The CAN driver's queues, handed to it once at boot.
static CAN_TX_QUEUE: StaticCell<TxQueue> = StaticCell::new();
static CAN_RX_QUEUE: StaticCell<RxQueue> = StaticCell::new();

/// The node's microsecond clock: embassy-time's (1 MHz ticks), read once
/// at the start of each pass of the main loop, so that the loop and the
/// node agree on the time of the pass (and on when the next tick is due).
struct PassClock {
    now_us: u64,
}

impl PassClock {
    /// Reads embassy-time's clock for a new pass.
    fn start_pass(&mut self) -> u64 {
        self.now_us = Instant::now().as_micros();
        self.now_us
    }
}

impl MonotonicClock for PassClock {
    fn now_us(&mut self) -> u64 {
        self.now_us
    }
}

/// 170 MHz from the board's 24 MHz crystal (HSE / 6 × 85 / 2), the ADCs on
/// the system clock (the driver divides it by 4, to 42.5 MHz), FDCAN on
/// the crystal itself.
fn clocks() -> Config {
    use embassy_stm32::rcc::{
        Hse, HseMode, Pll, PllMul, PllPreDiv, PllRDiv, PllSource, Sysclk, mux,
    };
    let mut config = Config::default();
    config.rcc.hse = Some(Hse {
        freq: Hertz(CAN_CLOCK_HZ),
        mode: HseMode::Oscillator,
    });
    config.rcc.pll = Some(Pll {
        source: PllSource::HSE,
        prediv: PllPreDiv::DIV6,
        mul: PllMul::MUL85,
        divp: None,
        divq: None,
        divr: Some(PllRDiv::DIV2),
    });
    config.rcc.sys = Sysclk::PLL1_R;
    // Range 1 boost mode, required above 150 MHz.
    config.rcc.boost = true;
    config.rcc.mux.fdcansel = mux::Fdcansel::HSE;
    config.rcc.mux.adc12sel = mux::Adcsel::SYS;
    config
}

/// Whether the last reset came from the independent watchdog (a hung loop
/// or a panic); clears the reset flags.
fn reset_by_watchdog() -> bool {
    let rcc = embassy_stm32::pac::RCC;
    let by_watchdog = rcc.csr().read().iwdgrstf();
    rcc.csr().modify(|w| w.set_rmvf(true));
    by_watchdog
}

#[embassy_executor::main]
async fn main(_spawner: Spawner) {
    let p = embassy_stm32::init(clocks());

    // First the valves: the configured safe state, forced until the host
    // starts the node.
    let (fill_open, exhaust_open) = safe_openings(SAFE_STATE);
    let mut fill = ValveOutput::forced(Output::new(p.PB10, Level::Low, Speed::Low), fill_open);
    let mut exhaust = ValveOutput::forced(Output::new(p.PA8, Level::Low, Speed::Low), exhaust_open);
    let mut safe_state_forced = true;
    if reset_by_watchdog() {
        warn!("reset by the independent watchdog (a hung loop or a panic)");
    }

    // The node id: jumpers to ground on PC0..PC3, read once.
    let id_node = {
        let jumpers = [
            Input::new(p.PC0, Pull::Up),
            Input::new(p.PC1, Pull::Up),
            Input::new(p.PC2, Pull::Up),
            Input::new(p.PC3, Pull::Up),
        ];
        // Let the pull-ups charge the pins.
        Timer::after_micros(100).await;
        node_id::from_jumpers(jumpers.map(|pin| pin.is_low()), DEFAULT_NODE_ID)
    };
    let mut node_config = NodeConfig::new(id_node.unwrap_or(PLACEHOLDER_NODE_ID));
    node_config.safe_state = SAFE_STATE;
    // The saved settings, in the two flash pages the layout reserves; with
    // no jumper, the id LSS stored there, else none: it waits in LSS.
    let flash = update::share(Flash::new_blocking(p.FLASH));
    let mut storage = FlashStorage::new(update::partition(flash, layout::SETTINGS));
    let running = update::running_header(flash);
    match &running {
        Some(h) => info!(
            "image {} (signed, build {:02x})",
            h.version_str(),
            h.build_id
        ),
        None => warn!("no signed header in front of the image (flashed by a probe?)"),
    }
    let mut slot = update::store(flash, running);
    if slot.is_none() {
        warn!("built without an update key: program downloads are refused");
    }
    let mut no_store = NoProgramStore;
    // Whether the image has been started by the host since boot.
    let mut confirmed = false;
    let serial = serial_from_uid(embassy_stm32::uid::uid());
    let mut node = Node::boot_lss(node_config, id_node, &mut storage).with_serial(serial);
    match node.node_id() {
        Some(id) => info!(
            "pamrig node {}: serial {:08X}, protocol {}, {} conversions per reading",
            id.get(),
            serial,
            pamrig_node_fw::PROTOCOL_VERSION,
            OVERSAMPLER.ratio
        ),
        None => info!(
            "pamrig node without an id: serial {:08X}, waiting in LSS",
            serial
        ),
    }

    let mut pressure = Pressure::new(
        Adc::new(p.ADC1, adc_config(OVERSAMPLER)),
        p.PA0,
        OVERSAMPLER,
        PRESSURE,
    );
    let mut length = Length::new(
        Adc::new(p.ADC2, adc_config(OVERSAMPLER)),
        p.PA1,
        OVERSAMPLER,
        LENGTH,
    );

    // A node waiting in LSS does not know its identifiers yet: the
    // controller takes every standard frame and `Node::on_frame` filters
    // them, also once LSS has given the id (until the next power-up).
    let plan = if node.is_waiting_for_id() {
        Plan::AllStandard
    } else {
        Plan::from_predicate(|id| node.accepts(id))
    };
    if matches!(plan, Plan::AllStandard) {
        warn!("more accepted identifiers than filter elements: filtering in software");
    }
    let configurator = embassy_stm32::can::CanConfigurator::new(p.FDCAN1, p.PA11, p.PA12, Irqs);
    let mut can = CanPort::start(
        configurator,
        &plan,
        CAN_TX_QUEUE.init(TxQueue::new()),
        CAN_RX_QUEUE.init(RxQueue::new()),
    );
    let mut bus_off = BusOffMonitor::new(BUS_OFF);

    let mut led = Output::new(p.PA5, Level::Low, Speed::Low);
    let mut clock = PassClock { now_us: 0 };
    let mut timing = LoopTiming::new(node_config.control_period_us);
    let mut next_report_us = clock.start_pass().saturating_add(TIMING_REPORT_US);
    let mut next_tick_us = 0;

    let mut watchdog = IndependentWatchdog::new(p.IWDG, IWDG_TIMEOUT_US);
    watchdog.unleash();
    info!("running");

    loop {
        let now_us = clock.start_pass();
        if node.tick_due(now_us) {
            timing.record(now_us);
            // `hal::service` ticks the node at `now_us`, and `Node::tick`
            // schedules the next tick one period later.
            next_tick_us = now_us.saturating_add(u64::from(node_config.control_period_us));
        }

        match bus_off.update(can.is_bus_off(), now_us) {
            BusOffAction::None => {}
            BusOffAction::Recover => {
                let (tec, rec) = can.error_counters();
                warn!(
                    "CAN bus-off #{} (TEC {}, REC {}): recovering",
                    bus_off.total(),
                    tec,
                    rec
                );
                can.recover();
            }
            BusOffAction::SafeState => {
                error!(
                    "CAN bus-off #{}, {} within {} s: off the bus, valves in the safe state until reset",
                    bus_off.total(),
                    BUS_OFF.max_bus_offs,
                    BUS_OFF.window_us / 1_000_000
                );
                fill.force(fill_open);
                exhaust.force(exhaust_open);
            }
        }

        // A pass that writes a save stands still for a flash page erase:
        // the watchdog's whole timeout is left for it.
        watchdog.pet();
        let program: &mut dyn ProgramSink = match slot.as_mut() {
            Some(store) => store,
            None => &mut no_store,
        };
        hal::service(
            &mut node,
            Hardware {
                pressure: &mut pressure,
                length: &mut length,
                fill: &mut fill,
                exhaust: &mut exhaust,
                clock: &mut clock,
                can: &mut can,
                storage: &mut storage,
            },
            program,
        );
        watchdog.pet();
        if node.take_new_node_id()
            && let Some(id) = node.node_id()
        {
            info!("LSS gave node id {}: booted with it", id.get());
        }
        if let Some(switch) = node.take_bit_rate_switch() {
            // Not applied live: the FDCAN timing is set once at start-up.
            warn!(
                "LSS bit rate index {} activated: this image keeps {} bit/s until reset",
                switch.index, CAN_BITRATE
            );
        }

        let operational = node.nmt_state() == NmtState::Operational;
        if safe_state_forced && operational && !bus_off.latched() {
            fill.release();
            exhaust.release();
            safe_state_forced = false;
            info!("started: the node drives the valves");
        }
        led.set_level(Level::from(operational));

        if let Some(store) = slot.as_mut() {
            // Started by the host: this image is good, no rollback.
            if operational && !confirmed {
                confirmed = true;
                if matches!(store.on_trial(), Ok(true)) {
                    match store.mark_booted() {
                        Ok(()) => info!("started by the host: image marked booted"),
                        Err(e) => error!(
                            "marking the image booted failed (abort code 0x{:08x})",
                            e.abort_code().0
                        ),
                    }
                }
            }
            // 0x1F51 = start after a verified download: the SDO answer
            // goes out, then the bootloader swaps the new image in.
            if store.take_reset() {
                info!("resetting into the new image");
                Timer::after_millis(20).await;
                cortex_m::peripheral::SCB::sys_reset();
            }
        }

        if now_us >= next_report_us {
            next_report_us = now_us.saturating_add(TIMING_REPORT_US);
            if let Some(s) = timing.take() {
                info!(
                    "loop: {} periods, mean {} us, min {} us, max {} us, jitter max {} us rms {} us, {} overruns; CAN bus errors {}, bus-offs {}",
                    s.periods,
                    s.mean_us,
                    s.min_us,
                    s.max_us,
                    s.max_jitter_us,
                    s.rms_jitter_us,
                    s.overruns,
                    can.bus_errors(),
                    bus_off.total()
                );
            }
        }

        // Sleep until the next tick or valve edge, or until a frame arrives.
        let wake_us = next_tick_us.min(node.next_valve_edge_us(now_us));
        select(
            Timer::at(Instant::from_micros(wake_us)),
            poll_fn(|cx| can.poll_received(cx)),
        )
        .await;
    }
}
