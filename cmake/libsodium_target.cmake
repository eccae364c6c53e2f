# libsodium for the Cortex-M7 bootloader, compiled from Debian's own source
# of the host's libsodium-dev (1.0.18-1+deb12u1, with Debian's patches: the
# CVE-2025-69277 fix in ed25519_ref10.c), which scripts/fetch-sources unpacks
# into the user's cache. The host and the target then verify images with the
# same code.
#
# Only what the bootloader calls is compiled:
#   crypto_hash_sha256_{init,update,final}   the payload digest
#   crypto_sign_ed25519_verify_detached      the header's signature
# and what those need:
#   crypto_hash/sha256/cp/hash_sha256_cp.c   SHA-256 (portable C)
#   crypto_hash/sha512/cp/hash_sha512_cp.c   SHA-512 (Ed25519's hash)
#   crypto_sign/ed25519/ref10/open.c         verify_detached
#   crypto_sign/ed25519/ref10/sign.c         for _crypto_sign_ed25519_ref10_hinit alone
#                                            (the signing code is dropped at link)
#   crypto_core/ed25519/ref10/ed25519_ref10.c the curve arithmetic (ref10)
#   crypto_verify/sodium/verify.c            crypto_verify_32
#   sodium/utils.c                           sodium_memcmp, sodium_memzero
# Every function and table gets its own section (the toolchain's
# -ffunction-sections -fdata-sections), so --gc-sections keeps only what
# verify reaches: neither signing's 30 KiB base-point table, nor
# sodium_malloc (the heap), nor randombytes is linked.
#
# The defines configure would have found for arm-none-eabi (newlib):
#   CONFIGURED=1             the build is a configured one (silences the warning)
#   NATIVE_LITTLE_ENDIAN=1   the M7 is little-endian: load/store helpers are memcpy
#   HAVE_WEAK_SYMBOLS=1, HAVE_INLINE_ASM=1
#                            sodium_memzero's barrier against dead-store removal
#   HAVE_C_VARARRAYS=1       sodium_stackzero (unused, but compiled)
#   no HAVE_TI_MODE          no 128-bit integers on a 32-bit core: field
#                            arithmetic in fe_25_5 (ten 25/26-bit limbs, 32x32->64
#                            multiplies) instead of fe_51
#   no HAVE_MMAP, HAVE_MLOCK, HAVE_MPROTECT, HAVE_SYS_MMAN_H: no MMU, no OS
#   no HAVE_AMD64_ASM, HAVE_AVX*: portable C only
# -Os: the bootloader's flash is 64 KiB; the cost in verify time is measured
# (tests/integration/test_bootloader_qemu.py prints it).
#
# Defines magstride_sodium_target (static, C). Include it only in the
# cross build.

set(MAGSTRIDE_SODIUM_VERSION "1.0.18" CACHE STRING "libsodium upstream version compiled for the target")
if(DEFINED ENV{XDG_CACHE_HOME} AND NOT "$ENV{XDG_CACHE_HOME}" STREQUAL "")
  set(_sodium_cache "$ENV{XDG_CACHE_HOME}")
else()
  set(_sodium_cache "$ENV{HOME}/.cache")
endif()
set(MAGSTRIDE_SODIUM_SOURCE_DIR "${_sodium_cache}/magstride/src/libsodium-${MAGSTRIDE_SODIUM_VERSION}"
    CACHE PATH "libsodium's unpacked Debian source (scripts/fetch-sources)")

set(_sodium ${MAGSTRIDE_SODIUM_SOURCE_DIR}/src/libsodium)
set(_sodium_sources
    crypto_hash/sha256/cp/hash_sha256_cp.c
    crypto_hash/sha512/cp/hash_sha512_cp.c
    crypto_sign/ed25519/ref10/open.c
    crypto_sign/ed25519/ref10/sign.c
    crypto_core/ed25519/ref10/ed25519_ref10.c
    crypto_verify/sodium/verify.c
    sodium/utils.c)
list(TRANSFORM _sodium_sources PREPEND ${_sodium}/)
foreach(_f ${_sodium_sources} ${_sodium}/include/sodium/version.h.in)
  if(NOT EXISTS ${_f})
    message(FATAL_ERROR
      "libsodium's source for the Cortex-M7 bootloader is missing (${_f}).\n"
      "Run scripts/fetch-sources (scripts/install-deps runs it too): it downloads Debian's libsodium "
      "${MAGSTRIDE_SODIUM_VERSION} source into ${_sodium_cache}/magstride/src. Or point "
      "-DMAGSTRIDE_SODIUM_SOURCE_DIR=... at an unpacked libsodium-${MAGSTRIDE_SODIUM_VERSION} tree.")
  endif()
endforeach()

# version.h is configure's output; sodium.h includes it.
set(_sodium_gen ${CMAKE_BINARY_DIR}/sodium_target_include)
set(VERSION ${MAGSTRIDE_SODIUM_VERSION})
set(SODIUM_LIBRARY_VERSION_MAJOR 10)
set(SODIUM_LIBRARY_VERSION_MINOR 3)
set(SODIUM_LIBRARY_MINIMAL_DEF "")
configure_file(${_sodium}/include/sodium/version.h.in ${_sodium_gen}/sodium/version.h @ONLY)
# version.h includes "export.h" from its own directory.
configure_file(${_sodium}/include/sodium/export.h ${_sodium_gen}/sodium/export.h COPYONLY)

add_library(magstride_sodium_target STATIC ${_sodium_sources})
target_include_directories(magstride_sodium_target SYSTEM PUBLIC ${_sodium}/include ${_sodium_gen})
target_include_directories(magstride_sodium_target PRIVATE ${_sodium}/include/sodium
                           ${_sodium}/crypto_sign/ed25519/ref10)
target_compile_definitions(magstride_sodium_target PRIVATE
    CONFIGURED=1 NATIVE_LITTLE_ENDIAN=1 HAVE_WEAK_SYMBOLS=1 HAVE_INLINE_ASM=1 HAVE_C_VARARRAYS=1)
# Third-party code: its own warnings are not ours to fix (-w), the language
# is C99 as upstream's.
set_target_properties(magstride_sodium_target PROPERTIES C_STANDARD 99 C_EXTENSIONS ON)
target_compile_options(magstride_sodium_target PRIVATE -Os -w)
