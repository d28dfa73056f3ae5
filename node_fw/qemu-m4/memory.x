/* QEMU's mps2-an386 (the AN386 FPGA image: a Cortex-M4 on an MPS2 board):
   ZBT SSRAM1, 4 MB at 0x0000_0000, holds the code; ZBT SSRAM2/3, 4 MB at
   0x2000_0000, the data (hw/arm/mps2.c). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM : ORIGIN = 0x20000000, LENGTH = 4M
}
