/* The Cortex-M7 images' sections, shared by linker.ld (the application at
   the start of flash) and app_slot.ld (the same application in the
   bootloader's application slot): each of those only says where FLASH, RAM
   and STACK are. */
ENTRY(Reset_Handler)

SECTIONS
{
  .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
  .text : {
    *(.text*)
    *(.rodata*)
    . = ALIGN(4);
    __init_array_start = .;
    KEEP(*(.init_array*))
    __init_array_end = .;
    . = ALIGN(4);
  } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  __data_load = LOADADDR(.data);
  .data : { __data_start = .; *(.data*) . = ALIGN(4); __data_end = .; } > RAM AT > FLASH
  /* Survives a reset (not loaded, not zeroed): the reset cause. */
  .noinit (NOLOAD) : { . = ALIGN(4); *(.noinit*) . = ALIGN(4); } > RAM
  .bss (NOLOAD) : { __bss_start = .; *(.bss*) *(COMMON) . = ALIGN(4); __bss_end = .; } > RAM
  .stack (NOLOAD) : { __stack_bottom = .; . = . + LENGTH(STACK); __stack_top = .; } > STACK
}
