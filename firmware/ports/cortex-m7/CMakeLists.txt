# The Cortex-M7 images, both for the mps2-an500's memory map (linker.ld):
#   magstride-fw-m7       the boot's: the drivers on the SPI controllers, no
#                         emulator (tests/build/check_board_image.sh checks it)
#   magstride-fw-m7-qemu  the QEMU board: a SIL stream by semihosting through
#                         the emulators into the same drivers (runs in
#                         qemu-system-arm -M mps2-an500; tools/budgets, the
#                         QEMU tests and tools/soak use it)
function(magstride_m7_image name)
  add_executable(${name} startup.cpp semihosting.cpp cycle_loop.cpp ${ARGN})
  target_compile_options(${name} PRIVATE ${MAGSTRIDE_STRICT_WARNINGS} -fno-exceptions -fno-rtti)
  target_link_options(${name} PRIVATE
    -nostartfiles --specs=nano.specs
    -T${CMAKE_CURRENT_SOURCE_DIR}/linker.ld
    -Wl,--gc-sections -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/${name}.map
    -Wl,--print-memory-usage)
  set_target_properties(${name} PROPERTIES SUFFIX ".elf" LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/linker.ld)
endfunction()

magstride_m7_image(magstride-fw-m7 board_main.cpp board_spi.cpp)
target_link_libraries(magstride-fw-m7 PRIVATE magstride_app m)

magstride_m7_image(magstride-fw-m7-qemu qemu_main.cpp)
target_link_libraries(magstride-fw-m7-qemu PRIVATE magstride_sil m)
