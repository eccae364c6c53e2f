cmake_minimum_required(VERSION 3.22)
project(magstride LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(MAGSTRIDE_TARGET "Cross build for the MCU (common/ only for now)" OFF)
option(MAGSTRIDE_SANITIZE "Build with ASan and UBSan" OFF)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

# Warnings that guard the embedded rules: implicit narrowing and float->double
# promotion are errors in common/ (float arithmetic unless written otherwise).
set(MAGSTRIDE_STRICT_WARNINGS
    -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion
    -Wdouble-promotion -Wcast-align -Wnull-dereference -Wno-psabi -Werror)

if(MAGSTRIDE_SANITIZE)
  # -fno-sanitize=vptr: UBSan's dynamic-type check needs RTTI in every
  # object, and common/ and firmware/ are built without it by rule.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize=vptr -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# Results must not change with the optimiser's mood (PX4 does the same).
# -ffp-contract=off: GCC fuses a*b+c into one FMA on the Cortex-M7 (and would
# on an FMA host) unless told not to; the image and the posix build must round
# the same way (the image had 765 VFMA instructions).
add_compile_options(-fno-associative-math -fno-fast-math -ffp-contract=off)

add_subdirectory(common)
add_subdirectory(firmware)

if(NOT MAGSTRIDE_TARGET)
  enable_testing()
  add_subdirectory(host)
  add_subdirectory(calib)
  add_subdirectory(tools)
  add_subdirectory(tests)
endif()
