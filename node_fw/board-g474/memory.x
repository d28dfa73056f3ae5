/* STM32G474RE in dual-bank mode (the factory default, DBANK = 1): 2 x 256 KiB
   of flash in 2 KiB pages. The last two pages (0x0807_F000..0x0808_0000, the
   end of bank 2) hold the node's saved settings (src/flash_storage.rs) and
   are left out of FLASH, so the image can never be linked into them. RAM is
   SRAM1, SRAM2 and CCM SRAM, contiguous from 0x2000_0000. */
MEMORY
{
    FLASH : ORIGIN = 0x08000000, LENGTH = 512K - 4K
    RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
