//! The bootloader of a pamrig driver node on the NUCLEO-G474RE.
//!
//! It is embassy-boot-stm32, configured with the node's flash layout
//! (`../src/layout.rs`). At every reset it reads its state partition. If
//! the running image asked for an update (its `SlotStore` verified the
//! new image's signature and marked it), it swaps the update slot into the
//! active slot page by page, keeping its progress in the state partition,
//! so a power cut resumes the swap at the next reset. The new image then
//! runs on trial: unless it marks itself booted (it does once the host has
//! started it, NMT start), the next reset swaps the old one back. Last, it
//! jumps to the active slot's vector table, 512 bytes into the slot,
//! behind the image's signed header.
//!
//! Never run on hardware: it is built and sized in CI only.

#![no_std]
#![no_main]

use core::cell::RefCell;

use cortex_m_rt::entry;
use defmt_rtt as _;
use embassy_boot_stm32::{BootLoader, BootLoaderConfig, State};
use embassy_embedded_hal::flash::partition::BlockingPartition;
use embassy_stm32::flash::Flash;
use embassy_sync::blocking_mutex::Mutex;
use embassy_sync::blocking_mutex::raw::NoopRawMutex;

/// The node's flash layout.
#[allow(dead_code)]
mod layout {
    include!("../../src/layout.rs");
}

/// The swap's page buffer: one flash page.
const PAGE: usize = layout::PAGE as usize;

#[entry]
fn main() -> ! {
    let p = embassy_stm32::init(Default::default());
    let flash: Mutex<NoopRawMutex, _> = Mutex::new(RefCell::new(Flash::new_blocking(p.FLASH)));
    let part = |(start, len): (u32, u32)| BlockingPartition::new(&flash, start, len);
    let config = BootLoaderConfig {
        active: part(layout::ACTIVE),
        dfu: part(layout::DFU),
        state: part(layout::BOOT_STATE),
    };
    match BootLoader::try_prepare::<_, _, _, PAGE>(config) {
        Ok(loader) => {
            match loader.state {
                State::Swap => defmt::info!("boot: the new image, on trial"),
                State::Revert => defmt::warn!("boot: the image before, rolled back"),
                _ => {}
            }
            let start = layout::FLASH_BASE + layout::ACTIVE.0 + layout::CODE_OFFSET;
            // The one unsafe step: VTOR, the stack pointer and the reset
            // vector are the active slot's from here on. The slot holds a
            // verified image (or the factory one), linked for `start`.
            #[allow(unsafe_code)]
            unsafe {
                loader.load(start)
            }
        }
        Err(e) => {
            // A flash operation failed mid-swap: the progress is in the
            // state partition, so the next reset goes on from there.
            defmt::error!("boot: {}; resetting", defmt::Debug2Format(&e));
            cortex_m::peripheral::SCB::sys_reset()
        }
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    cortex_m::peripheral::SCB::sys_reset()
}
