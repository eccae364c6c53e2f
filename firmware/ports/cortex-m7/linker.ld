/* Cortex-M7 image. The regions are the product's budget (256 KiB flash,
   64 KiB static RAM + 16 KiB stack): an image that outgrows them fails to
   link. Placed where QEMU's mps2-an500 has memory (ZBT SSRAM1 at 0, SSRAM2/3
   at 0x20000000); on the STM32F7 the same sizes fit its flash and DTCM.
   The sections are sections.ld's (app_slot.ld links the same image in the
   bootloader's application slot). */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 64K
  STACK (rw)  : ORIGIN = 0x20010000, LENGTH = 16K
}
INCLUDE sections.ld
