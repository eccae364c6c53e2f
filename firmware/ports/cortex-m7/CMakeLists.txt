# The Cortex-M7 image (runs in qemu-system-arm -M mps2-an500 with semihosting).
add_executable(magstride-fw-m7 startup.cpp semihosting.cpp main.cpp)
target_link_libraries(magstride-fw-m7 PRIVATE magstride_app)
target_compile_options(magstride-fw-m7 PRIVATE ${MAGSTRIDE_STRICT_WARNINGS} -fno-exceptions -fno-rtti)
target_link_options(magstride-fw-m7 PRIVATE
  -nostartfiles --specs=nano.specs
  -T${CMAKE_CURRENT_SOURCE_DIR}/linker.ld
  -Wl,--gc-sections -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/magstride-fw-m7.map
  -Wl,--print-memory-usage)
target_link_libraries(magstride-fw-m7 PRIVATE m)
set_target_properties(magstride-fw-m7 PROPERTIES SUFFIX ".elf" LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/linker.ld)
