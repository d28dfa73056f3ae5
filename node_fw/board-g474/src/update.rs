//! The image's side of a firmware update: the flash shared by the saved
//! settings and embassy-boot's partitions, the update slot as the node's
//! program store ([`pamrig_node_fw::update::SlotStore`]), and what the
//! running image knows of itself (the signed header in front of it).
//!
//! The public key updates are checked against is compiled in
//! (`PAMRIG_UPDATE_KEY` at build time, see build.rs); an image built
//! without one takes no update and answers a download with "out of
//! memory", as before. Never run on hardware.

use core::cell::RefCell;

use embassy_boot_stm32::{AlignedBuffer, BlockingFirmwareUpdater, FirmwareUpdaterConfig};
use embassy_embedded_hal::flash::partition::BlockingPartition;
use embassy_stm32::flash::{Blocking, Flash};
use embassy_sync::blocking_mutex::Mutex;
use embassy_sync::blocking_mutex::raw::NoopRawMutex;
use embedded_storage::nor_flash::ReadNorFlash;
use pamrig_node_fw::update::SlotStore;
use pamrig_protocol::image::{Board, HEADER_LEN, ImageHeader, SIGNED_HEADER_LEN};
use static_cell::StaticCell;

use crate::layout;

include!(concat!(env!("OUT_DIR"), "/update_key.rs"));

/// The flash, shared by the settings and the update partitions.
pub(crate) type SharedFlash = Mutex<NoopRawMutex, RefCell<Flash<'static, Blocking>>>;
/// A partition of it.
pub(crate) type Part = BlockingPartition<'static, NoopRawMutex, Flash<'static, Blocking>>;
/// The program store over the update slot.
pub(crate) type Store =
    SlotStore<BlockingFirmwareUpdater<'static, Part, Part>, { layout::PAGE as usize }>;

static FLASH: StaticCell<SharedFlash> = StaticCell::new();
static WORD: StaticCell<AlignedBuffer<{ layout::WRITE as usize }>> = StaticCell::new();

/// The flash driver, shared; once at boot.
pub(crate) fn share(flash: Flash<'static, Blocking>) -> &'static SharedFlash {
    FLASH.init(Mutex::new(RefCell::new(flash)))
}

/// A partition of `region` (offset, length) of the shared flash.
pub(crate) fn partition(flash: &'static SharedFlash, (start, len): (u32, u32)) -> Part {
    BlockingPartition::new(flash, start, len)
}

/// The running image's header, if it was booted from a signed image (an
/// image flashed by a probe straight to its address has none).
pub(crate) fn running_header(flash: &'static SharedFlash) -> Option<ImageHeader> {
    let mut bytes = [0u8; HEADER_LEN];
    let mut active = partition(flash, layout::ACTIVE);
    active.read(0, &mut bytes[..SIGNED_HEADER_LEN]).ok()?;
    // The slot keeps the signed part; the signature itself is not needed
    // to read the fields.
    ImageHeader::decode(&bytes)
        .ok()
        .filter(|h| h.board == Board::NucleoG474)
}

/// The program store, if the image carries an update key; once at boot.
pub(crate) fn store(flash: &'static SharedFlash, running: Option<ImageHeader>) -> Option<Store> {
    let key = UPDATE_KEY?;
    let word = WORD.init(AlignedBuffer([0; layout::WRITE as usize]));
    let updater = BlockingFirmwareUpdater::new(
        FirmwareUpdaterConfig {
            dfu: partition(flash, layout::DFU),
            state: partition(flash, layout::BOOT_STATE),
        },
        &mut word.0,
    );
    Some(SlotStore::new(
        updater,
        Board::NucleoG474,
        layout::ACTIVE.1 as usize,
        key,
        running,
    ))
}
