/* The Cortex-M7 bootloader (magstride-boot-m7): its own flash region,
   firmware/bootloader/flash_map.h's kBoardLayout.bootloader (64 KiB at 0,
   where the core fetches its reset vector), and its own RAM above the
   application's (linker.ld, app_slot.ld: 0x20000000-0x20014000), so that
   nothing the bootloader writes touches the application's .noinit (the reset
   cause a watchdog reset leaves for the application's next start). On
   mps2-an500 both lie in SSRAM2/3; on the STM32F7 in DTCM/SRAM1. A bootloader
   that outgrows them fails to link. */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 64K
  RAM   (rwx) : ORIGIN = 0x20014000, LENGTH = 24K
  STACK (rw)  : ORIGIN = 0x2001A000, LENGTH = 8K
}
INCLUDE sections.ld
