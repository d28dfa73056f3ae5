//! The node's two storage pages (`pamrig_node_fw::storage`) in the last two
//! 2 KiB pages of the STM32G474's flash (`layout::SETTINGS`), a partition
//! of the flash the update slot shares.
//!
//! Only erasing, programming and reading are here; the page layout
//! (magic, format version, sequence number, CRC-32) and the choice of page
//! are `node_fw/src/storage.rs`'s. A write erases the 2 KiB flash page and
//! programs the 256-byte storage page into its start, 32 double words
//! (64-bit programming, as the part requires). Blocking: the main loop
//! stands still for the erase (about 22 ms typical on this part) and the
//! programming. Never run on hardware.

use embassy_embedded_hal::flash::partition::Error;
use embassy_stm32::flash::Error as FlashError;
use embedded_storage::nor_flash::{NorFlash, ReadNorFlash};
use pamrig_node_fw::storage::{PAGE_LEN, Page, Storage};

use crate::layout;
use crate::update::Part;

/// Bytes programmed at once.
const DOUBLE_WORD: usize = layout::WRITE as usize;

// A storage page fits a flash page and is a whole number of double words.
const _: () = assert!(PAGE_LEN as u32 <= layout::PAGE && PAGE_LEN.is_multiple_of(DOUBLE_WORD));
const _: () = assert!(layout::SETTINGS.1 == 2 * layout::PAGE);

/// The two storage pages in flash.
pub(crate) struct FlashStorage {
    flash: Part,
}

impl FlashStorage {
    /// Over the settings partition.
    pub(crate) fn new(flash: Part) -> Self {
        Self { flash }
    }

    /// Offset of a storage page in the partition.
    const fn offset(page: Page) -> u32 {
        match page {
            Page::A => 0,
            Page::B => layout::PAGE,
        }
    }
}

impl Storage for FlashStorage {
    type Error = Error<FlashError>;

    fn read_page(&mut self, page: Page, out: &mut [u8; PAGE_LEN]) -> Result<(), Self::Error> {
        self.flash.read(Self::offset(page), out)
    }

    fn write_page(&mut self, page: Page, data: &[u8; PAGE_LEN]) -> Result<(), Self::Error> {
        let at = Self::offset(page);
        self.flash.erase(at, at + layout::PAGE)?;
        self.flash.write(at, data)
    }
}
