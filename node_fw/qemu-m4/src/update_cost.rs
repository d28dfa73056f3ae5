//! What a firmware update costs the core: a signed image for the
//! NUCLEO-G474RE downloaded through `pamrig_node_fw::update::SlotStore`
//! into an update slot of the board's size, then verified (SHA-512 over
//! the slot, the ed25519 check) and marked. The flash is RAM here, so the
//! counts are the node's own work (header checks, page buffering, hashing,
//! the curve arithmetic), without the flash's erase and programming
//! times, which only a board can show.

use core::cell::RefCell;

use embassy_boot::{AlignedBuffer, BlockingFirmwareUpdater, FirmwareUpdaterConfig};
use embassy_embedded_hal::flash::partition::BlockingPartition;
use embassy_sync::blocking_mutex::Mutex;
use embassy_sync::blocking_mutex::raw::NoopRawMutex;
use pamrig_node_fw::program::ProgramSink;
use pamrig_node_fw::update::{RamFlash, SlotStore};
use pamrig_protocol::image::Board;

/// The signed image (build.rs).
static IMAGE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/timed.pfw"));
/// Its public key.
static KEY: &[u8; 32] = include_bytes!(concat!(env!("OUT_DIR"), "/timed.key"));

/// The STM32G474's page and programming unit.
const PAGE: usize = 2048;
/// The board's active slot, and the update slot one page larger.
const ACTIVE: usize = 224 * 1024;
const DFU: usize = ACTIVE + PAGE;
/// The bootloader's state partition.
const STATE: usize = 4 * 1024;
/// Bytes a block download's full sub-block carries (127 segments of 7).
const SUB_BLOCK: usize = 127 * 7;

/// What the update cost, in the clock's counts (see the `C` line).
pub(crate) struct Cost {
    /// Image bytes.
    pub(crate) bytes: usize,
    /// The download: every sub-block's bytes into the store.
    pub(crate) write: u32,
    /// The end of the download: the signature check and the mark.
    pub(crate) verify: u32,
}

/// Downloads the signed image and checks it; `now` reads the clock's
/// down-counter. `None` if the store refused it (a failure to report).
pub(crate) fn measure(now: &mut dyn FnMut() -> u32, elapsed: fn(u32, u32) -> u32) -> Option<Cost> {
    let memory = cortex_m::singleton!(: [u8; DFU + STATE] = [0; DFU + STATE])?;
    memory.fill(0xFF);
    let flash: Mutex<NoopRawMutex, _> = Mutex::new(RefCell::new(RamFlash::<PAGE>(memory)));
    let mut word = AlignedBuffer([0u8; 8]);
    let mut updater = BlockingFirmwareUpdater::new(
        FirmwareUpdaterConfig {
            dfu: BlockingPartition::new(&flash, 0, DFU as u32),
            state: BlockingPartition::new(&flash, DFU as u32, STATE as u32),
        },
        &mut word.0,
    );
    updater.mark_booted().ok()?;
    let mut store: SlotStore<_, PAGE> =
        SlotStore::new(updater, Board::NucleoG474, ACTIVE, *KEY, None);
    store.begin(Some(IMAGE.len() as u32)).ok()?;
    let start = now();
    let mut offset = 0u32;
    for piece in IMAGE.chunks(SUB_BLOCK) {
        store.write(offset, piece).ok()?;
        offset += piece.len() as u32;
    }
    let written = now();
    store.finish(offset, true).ok()?;
    let verified = now();
    store.staged()?;
    Some(Cost {
        bytes: IMAGE.len(),
        write: elapsed(start, written),
        verify: elapsed(written, verified),
    })
}
