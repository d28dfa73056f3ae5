//! The node's two storage pages (`pamrig_node_fw::storage`) in the last two
//! 2 KiB pages of the STM32G474's flash, which memory.x keeps out of the
//! image.
//!
//! Only erasing, programming and reading are here; the page layout
//! (magic, format version, sequence number, CRC-32) and the choice of page
//! are `node_fw/src/storage.rs`'s. A write erases the 2 KiB flash page and
//! programs the 256-byte storage page into its start, 32 double words
//! (64-bit programming, as the part requires). Blocking: the main loop
//! stands still for the erase (about 22 ms typical on this part) and the
//! programming. Never run on hardware.

use embassy_stm32::flash::{Blocking, Error, Flash};
use pamrig_node_fw::storage::{PAGE_LEN, Page, Storage};

/// A flash page of the STM32G474 in dual-bank mode, bytes.
const FLASH_PAGE: u32 = 2048;

/// Bytes programmed at once.
const DOUBLE_WORD: usize = 8;

/// Offset from the start of flash of the first storage page: the last two
/// flash pages of the 512 KiB, the end of bank 2 (memory.x ends FLASH there).
const STORAGE_OFFSET: u32 = 512 * 1024 - 2 * FLASH_PAGE;

// A storage page fits a flash page and is a whole number of double words.
const _: () = assert!(PAGE_LEN as u32 <= FLASH_PAGE && PAGE_LEN.is_multiple_of(DOUBLE_WORD));

/// The two storage pages in flash.
pub(crate) struct FlashStorage<'d> {
    flash: Flash<'d, Blocking>,
}

impl<'d> FlashStorage<'d> {
    /// Over the flash driver.
    pub(crate) fn new(flash: Flash<'d, Blocking>) -> Self {
        Self { flash }
    }

    /// Offset of a storage page from the start of flash.
    const fn offset(page: Page) -> u32 {
        match page {
            Page::A => STORAGE_OFFSET,
            Page::B => STORAGE_OFFSET + FLASH_PAGE,
        }
    }
}

impl Storage for FlashStorage<'_> {
    type Error = Error;

    fn read_page(&mut self, page: Page, out: &mut [u8; PAGE_LEN]) -> Result<(), Error> {
        self.flash.blocking_read(Self::offset(page), out)
    }

    fn write_page(&mut self, page: Page, data: &[u8; PAGE_LEN]) -> Result<(), Error> {
        let at = Self::offset(page);
        self.flash.blocking_erase(at, at + FLASH_PAGE)?;
        self.flash.blocking_write(at, data)
    }
}
