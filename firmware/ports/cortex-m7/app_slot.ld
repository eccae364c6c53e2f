/* The Cortex-M7 application linked into the bootloader's application slot
   (firmware/bootloader/flash_map.h: kBoardLayout.application at 0x24000; its
   512-byte image header first, the vector table at kBoardAppVectorsAddress
   = 0x24200, which VTOR's 128-byte alignment allows). The same budget as
   linker.ld (256 KiB flash, 64 KiB static RAM + 16 KiB stack) and the same
   RAM: the bootloader's own RAM (bootloader.ld) lies above it, so the
   application's .noinit (the reset cause) survives the bootloader's run. */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00024200, LENGTH = 256K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 64K
  STACK (rw)  : ORIGIN = 0x20010000, LENGTH = 16K
}
INCLUDE sections.ld
