#!/usr/bin/env bash
# Compiles a tiny Cortex-M7 object that calls malloc and new, and expects
# check_target_objects.sh to reject it (so a passing check means something).
set -euo pipefail
src=${1:?usage: check_catches_malloc.sh SOURCE_DIR}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cat > "$tmp/bad.cpp" <<'CPP'
#include <cstdlib>
struct S { int x; };
int* leak() { return static_cast<int*>(std::malloc(4)); }
S* make() { return new S{1}; }
CPP
arm-none-eabi-g++ -mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb -fno-exceptions -fno-rtti \
  -c "$tmp/bad.cpp" -o "$tmp/bad.o"
arm-none-eabi-ar rcs "$tmp/libbad.a" "$tmp/bad.o"
if "$src/tests/build/check_target_objects.sh" "$tmp/libbad.a" 2>/dev/null; then
  echo "check_catches_malloc: FAIL: the checker accepted an object that calls malloc and new" >&2
  exit 1
fi
echo "check_catches_malloc: OK: the checker rejects malloc/new"
