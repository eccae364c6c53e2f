# firmware/: the magnetometer boot's application, drivers and ports.
get_target_property(_eigen_inc_fw Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
add_library(magstride_drivers STATIC drivers/adis16470.cpp drivers/lis3mdl.cpp)
target_include_directories(magstride_drivers PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(magstride_drivers PRIVATE ${MAGSTRIDE_STRICT_WARNINGS} -fno-exceptions -fno-rtti)

# The emulators are the sensors of software in the loop (posix and the QEMU
# board) and of the host tests; the boot's image links the drivers alone.
add_library(magstride_emul STATIC drivers/emul/adis16470_emul.cpp drivers/emul/lis3mdl_emul.cpp)
target_link_libraries(magstride_emul PUBLIC magstride_drivers)
target_compile_options(magstride_emul PRIVATE ${MAGSTRIDE_STRICT_WARNINGS} -fno-exceptions -fno-rtti)

add_library(magstride_app STATIC app/nav_app.cpp app/sensor_io.cpp)
target_include_directories(magstride_app PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_app PUBLIC magstride_common magstride_drivers)
target_compile_options(magstride_app PRIVATE ${MAGSTRIDE_STRICT_WARNINGS} -fno-exceptions -fno-rtti)

# Software in the loop: a SIL stream through the emulators into the drivers
# (SilSensorSource), for the QEMU board, the posix port and the host tests.
add_library(magstride_sil STATIC app/sil_source.cpp)
target_link_libraries(magstride_sil PUBLIC magstride_app magstride_emul)
target_compile_options(magstride_sil PRIVATE ${MAGSTRIDE_STRICT_WARNINGS} -fno-exceptions -fno-rtti)

# The CAN bootloader's logic (and, on the host, its posix port).
add_subdirectory(bootloader)

if(MAGSTRIDE_TARGET)
  add_subdirectory(ports/cortex-m7)
else()
  # The posix port is built against its own scalar copy of the pipeline
  # (EIGEN_DONT_VECTORIZE, as on the MCU, which has no SIMD): Eigen's SSE
  # kernels sum in another order, and the port must give the image's bits.
  get_target_property(_common_src magstride_common SOURCES)
  list(TRANSFORM _common_src PREPEND ${PROJECT_SOURCE_DIR}/common/)
  add_library(magstride_common_scalar STATIC ${_common_src})
  add_library(magstride_app_scalar STATIC app/nav_app.cpp app/sensor_io.cpp app/sil_source.cpp
              drivers/adis16470.cpp drivers/lis3mdl.cpp
              drivers/emul/adis16470_emul.cpp drivers/emul/lis3mdl_emul.cpp)
  foreach(_t magstride_common_scalar magstride_app_scalar)
    target_include_directories(${_t} PUBLIC ${PROJECT_SOURCE_DIR})
    target_include_directories(${_t} SYSTEM PUBLIC ${_eigen_inc_fw})
    target_compile_definitions(${_t} PUBLIC EIGEN_DONT_VECTORIZE)
    target_compile_options(${_t} PRIVATE -fno-exceptions -fno-rtti)
  endforeach()
  target_link_libraries(magstride_app_scalar PUBLIC magstride_common_scalar)
  # The executable itself is a host process, with exceptions (CLI11); the
  # libraries it links keep the embedded rules.
  find_package(CLI11 CONFIG REQUIRED)
  # The posix ports' SocketCAN socket (the application and the bootloader).
  add_library(magstride_posix_socketcan STATIC ports/posix/socketcan.cpp)
  target_include_directories(magstride_posix_socketcan PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_options(magstride_posix_socketcan PRIVATE -Wall -Wextra -Werror)
  add_executable(magstride-fw-posix ports/posix/main.cpp)
  target_link_libraries(magstride-fw-posix PRIVATE magstride_app_scalar magstride_posix_socketcan CLI11::CLI11)
  target_compile_options(magstride-fw-posix PRIVATE -Wall -Wextra -Werror)
  # The posix boot's board: RESET and BOOT select on two GPIO lines (gpio-sim
  # in the flashing test's VM) around the posix bootloader process.
  add_executable(magstride-board-posix ports/posix/board_main.cpp)
  target_link_libraries(magstride-board-posix PRIVATE CLI11::CLI11)
  target_compile_options(magstride-board-posix PRIVATE -Wall -Wextra -Werror)
endif()
