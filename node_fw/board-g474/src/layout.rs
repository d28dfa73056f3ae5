// The flash layout of a NUCLEO-G474RE node: one file, read by the image,
// by the bootloader and by both build scripts (which write each one's
// memory.x from it), so the three can never disagree.
//
// The STM32G474RE in dual-bank mode (the factory default, DBANK = 1) has
// 2 x 256 KiB of flash in 2 KiB pages, programmed a double word (8 bytes)
// at a time. Offsets are from the start of flash.
//
//   0x0000_0000  bootloader         24 KiB  embassy-boot-stm32
//   0x0000_6000  bootloader state    4 KiB  swap progress, trial flag
//   0x0000_8000  active slot       224 KiB  the image that runs (the rest of bank 1)
//   0x0004_0000  update slot (DFU) 226 KiB  bank 2: written while bank 1 runs
//   0x0007_F000  saved settings      4 KiB  node_fw/src/storage.rs's two pages

/// The flash's base address.
pub(crate) const FLASH_BASE: u32 = 0x0800_0000;
/// The whole flash, bytes.
pub(crate) const FLASH_LEN: u32 = 512 * 1024;
/// A page (the erase unit), bytes.
pub(crate) const PAGE: u32 = 2048;
/// The programming unit, bytes.
pub(crate) const WRITE: u32 = 8;

/// The bootloader.
pub(crate) const BOOTLOADER: (u32, u32) = (0, 24 * 1024);
/// embassy-boot's state partition.
pub(crate) const BOOT_STATE: (u32, u32) = (24 * 1024, 4 * 1024);
/// The active slot: the signed header's 64 bytes, padding, then the image.
pub(crate) const ACTIVE: (u32, u32) = (32 * 1024, 224 * 1024);
/// The update slot: one page larger than the active one, as embassy-boot's
/// swap needs; at the start of bank 2.
pub(crate) const DFU: (u32, u32) = (256 * 1024, 224 * 1024 + PAGE);
/// The two pages of saved settings, at the end of bank 2.
pub(crate) const SETTINGS: (u32, u32) = (FLASH_LEN - 2 * PAGE, 2 * PAGE);
/// Where the image's vector table sits in the active slot: after the
/// header's 64 bytes, on its 512-byte alignment (`Board::code_offset`).
pub(crate) const CODE_OFFSET: u32 = 512;

/// RAM: SRAM1, SRAM2 and CCM SRAM, contiguous from 0x2000_0000.
pub(crate) const RAM: (u32, u32) = (0x2000_0000, 128 * 1024);

const fn end(region: (u32, u32)) -> u32 {
    region.0 + region.1
}

// In order, without overlap, on page boundaries, inside the flash.
const _: () = assert!(end(BOOTLOADER) <= BOOT_STATE.0);
const _: () = assert!(end(BOOT_STATE) <= ACTIVE.0);
const _: () = assert!(end(ACTIVE) <= DFU.0);
const _: () = assert!(end(DFU) <= SETTINGS.0);
const _: () = assert!(end(SETTINGS) <= FLASH_LEN);
const _: () = assert!(
    BOOT_STATE.0.is_multiple_of(PAGE) && ACTIVE.0.is_multiple_of(PAGE) && DFU.0.is_multiple_of(PAGE) && SETTINGS.0.is_multiple_of(PAGE)
);
const _: () = assert!(BOOT_STATE.1.is_multiple_of(PAGE) && ACTIVE.1.is_multiple_of(PAGE) && DFU.1.is_multiple_of(PAGE));
// embassy-boot's own checks: the update slot is at least a page larger,
// and the state partition holds two words plus four per active page.
const _: () = assert!(DFU.1 >= ACTIVE.1 + PAGE);
const _: () = assert!(2 + 4 * (ACTIVE.1 / PAGE) <= BOOT_STATE.1 / WRITE);
// The update slot in the other bank from the running code.
const _: () = assert!(DFU.0 >= FLASH_LEN / 2 && end(ACTIVE) <= FLASH_LEN / 2);
