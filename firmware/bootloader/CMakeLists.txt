# firmware/bootloader/: the CAN bootloader's logic (embedded rules: no heap,
# no exceptions, no RTTI), linked by the Cortex-M7 bootloader image, the posix
# port (magstride-boot-posix), the unit tests and tools/flash-faults.
add_library(magstride_boot_logic STATIC image_check.cpp journal.cpp bootloader.cpp)
target_include_directories(magstride_boot_logic PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(magstride_boot_logic PUBLIC magstride_common)
target_compile_options(magstride_boot_logic PRIVATE ${MAGSTRIDE_STRICT_WARNINGS} -fno-exceptions -fno-rtti)

# The public key images are checked with, compiled in (one setting for every
# bootloader of the build: the M7 image, the posix port, the tests and
# tools/flash-faults): firmware/bootloader/signing_public_key.h.
set(MAGSTRIDE_SIGNING_PUBLIC_KEY "${CMAKE_CURRENT_SOURCE_DIR}/keys/dev-ed25519.public" CACHE FILEPATH
    "Ed25519 public key (64 hex digits) the bootloader trusts; default: the development key")
file(READ "${MAGSTRIDE_SIGNING_PUBLIC_KEY}" _key_hex)
string(STRIP "${_key_hex}" _key_hex)
string(LENGTH "${_key_hex}" _key_len)
if(NOT _key_len EQUAL 64 OR NOT _key_hex MATCHES "^[0-9a-fA-F]+$")
  message(FATAL_ERROR "${MAGSTRIDE_SIGNING_PUBLIC_KEY}: expected 64 hex digits (an Ed25519 public key)")
endif()
string(REGEX REPLACE "([0-9a-fA-F][0-9a-fA-F])" "0x\\1u, " MAGSTRIDE_SIGNING_PUBLIC_KEY_BYTES "${_key_hex}")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${MAGSTRIDE_SIGNING_PUBLIC_KEY}")
configure_file(signing_public_key.h.in
               ${CMAKE_CURRENT_BINARY_DIR}/generated/firmware/bootloader/signing_public_key.h @ONLY)
target_include_directories(magstride_boot_logic PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/generated)

# libsodium (SHA-256, Ed25519 verify), in this one place. The host: Debian's,
# through pkg-config. The target: the M7 port's build of the same source,
# target magstride_sodium_target, wherever in the tree it is defined (so the
# decision waits for the end of the configure step); without it the logic is
# left out of the cross build's default targets (no libsodium for the MCU).
function(magstride_boot_link_sodium)
  if(MAGSTRIDE_TARGET)
    if(TARGET magstride_sodium_target)
      target_link_libraries(magstride_boot_logic PUBLIC magstride_sodium_target)
    else()
      message(STATUS "magstride_boot_logic: no magstride_sodium_target; not built by default")
      set_target_properties(magstride_boot_logic PROPERTIES EXCLUDE_FROM_ALL TRUE)
    endif()
  else()
    find_package(PkgConfig REQUIRED)
    pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET GLOBAL libsodium)
    target_link_libraries(magstride_boot_logic PUBLIC PkgConfig::SODIUM)
  endif()
endfunction()
if(MAGSTRIDE_TARGET)
  cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL magstride_boot_link_sodium)
else()
  magstride_boot_link_sodium()

  # Host only (they allocate): the simulated NOR flash of the tests and the
  # fault tool, the posix port's file flash.
  add_library(magstride_boot_host STATIC sim_flash.cpp file_flash.cpp)
  target_link_libraries(magstride_boot_host PUBLIC magstride_boot_logic)
  target_compile_options(magstride_boot_host PRIVATE -Wall -Wextra -Werror)

  find_package(CLI11 CONFIG REQUIRED)
  add_executable(magstride-boot-posix ${PROJECT_SOURCE_DIR}/firmware/ports/posix/bootloader_main.cpp)
  target_link_libraries(magstride-boot-posix PRIVATE magstride_boot_host magstride_posix_socketcan CLI11::CLI11)
  target_compile_options(magstride-boot-posix PRIVATE -Wall -Wextra -Werror)
endif()
