#!/usr/bin/env bash
# Fails if the boot's Cortex-M7 image holds anything of software in the loop:
# the sensor emulators (firmware/drivers/emul) or the SIL sensor source
# (firmware/app/sil_source), which only the QEMU board links. Run on the QEMU
# image with --expect-found, it must find them there (the check can fail).
# Usage: check_board_image.sh [--expect-found] IMAGE.elf [NM]
set -euo pipefail
expect_found=0
if [ "${1:-}" = "--expect-found" ]; then expect_found=1; shift; fi
elf=${1:?usage: check_board_image.sh [--expect-found] IMAGE.elf [NM]}
nm_tool=${2:-arm-none-eabi-nm}
[ -f "$elf" ] || { echo "check_board_image: no such image: $elf" >&2; exit 2; }
# Demangled: the emulator classes' namespace, the SIL source and its hook type.
forbidden='magstride::emul::|SilSensorSource|SilEmulators'
found=$("$nm_tool" -C "$elf" | grep -E "$forbidden" || true)
n=$(printf '%s' "$found" | grep -c . || true)
if [ "$expect_found" = 1 ]; then
  [ "$n" -gt 0 ] || { echo "check_board_image: FAIL: no emulator symbol in $elf, which should hold them" >&2; exit 1; }
  echo "check_board_image: OK: $elf holds the emulators ($n symbols), as the QEMU board must"
  exit 0
fi
if [ "$n" -gt 0 ]; then
  echo "check_board_image: FAIL: $elf holds $n emulator or SIL symbols:" >&2
  echo "$found" | head -20 >&2
  exit 1
fi
drivers=$("$nm_tool" -C "$elf" | grep -cE 'magstride::(Adis16470|Lis3mdl)::' || true)
[ "$drivers" -gt 0 ] || { echo "check_board_image: FAIL: $elf holds no driver either (is it the board's image?)" >&2; exit 1; }
echo "check_board_image: OK: $elf holds the drivers ($drivers symbols) and no emulator"
