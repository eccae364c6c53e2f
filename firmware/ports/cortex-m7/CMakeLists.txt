# The Cortex-M7 images, both for the mps2-an500's memory map (linker.ld):
#   magstride-fw-m7       the boot's: the drivers on the SPI controllers, no
#                         emulator (tests/build/check_board_image.sh checks it)
#   magstride-fw-m7-qemu  the QEMU board: a SIL stream by semihosting through
#                         the emulators into the same drivers (runs in
#                         qemu-system-arm -M mps2-an500; tools/budgets, the
#                         QEMU tests and tools/soak use it)
#   magstride-fw-m7-qemu-slot.elf
#                         the QEMU board's image linked in the bootloader's
#                         application slot (app_slot.ld), for
#                         magstride-boot-m7 to check and start
#   magstride-boot-m7     the bootloader (bootloader.ld, bootloader_main.cpp)
# Each linker script gives the regions; the sections are sections.ld's.
# magstride_m7_executable(name script.ld sources...)
function(magstride_m7_executable name script)
  add_executable(${name} ${ARGN})
  target_compile_options(${name} PRIVATE ${MAGSTRIDE_STRICT_WARNINGS} -fno-exceptions -fno-rtti)
  target_link_options(${name} PRIVATE
    -nostartfiles --specs=nano.specs
    -L${CMAKE_CURRENT_SOURCE_DIR} -T${CMAKE_CURRENT_SOURCE_DIR}/${script}
    -Wl,--gc-sections -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/${name}.map
    -Wl,--print-memory-usage)
  set_target_properties(${name} PROPERTIES SUFFIX ".elf"
    LINK_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${script};${CMAKE_CURRENT_SOURCE_DIR}/sections.ld")
endfunction()

function(magstride_m7_image name)
  magstride_m7_executable(${name} linker.ld startup.cpp semihosting.cpp cycle_loop.cpp ${ARGN})
endfunction()

magstride_m7_image(magstride-fw-m7 board_main.cpp board_spi.cpp)
target_link_libraries(magstride-fw-m7 PRIVATE magstride_app m)

magstride_m7_image(magstride-fw-m7-qemu qemu_main.cpp)
target_link_libraries(magstride-fw-m7-qemu PRIVATE magstride_sil m)

# The same QEMU board image, linked at kBoardAppVectorsAddress (0x24200): its
# 512-byte image header goes in front at 0x24000 (the payload is this ELF's
# binary; tests/integration/test_bootloader_qemu.py signs it).
magstride_m7_executable(magstride-fw-m7-qemu-slot app_slot.ld startup.cpp semihosting.cpp cycle_loop.cpp qemu_main.cpp)
target_link_libraries(magstride-fw-m7-qemu-slot PRIVATE magstride_sil m)

# The bootloader: SHA-256 and Ed25519 verify from libsodium's Debian source
# (cmake/libsodium_target.cmake; scripts/fetch-sources fetches it), the public
# key compiled in by firmware/bootloader (MAGSTRIDE_SIGNING_PUBLIC_KEY).
include(${PROJECT_SOURCE_DIR}/cmake/libsodium_target.cmake)

# The logic is firmware/bootloader's magstride_boot_logic (which links this
# libsodium in the cross build).
magstride_m7_executable(magstride-boot-m7 bootloader.ld startup.cpp semihosting.cpp bootloader_main.cpp)
target_link_libraries(magstride-boot-m7 PRIVATE magstride_boot_logic magstride_sodium_target)
