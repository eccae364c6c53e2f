#!/usr/bin/env bash
# Fails if Cortex-M7 objects (common/, firmware/) reference the heap, exceptions or
# RTTI. Usage: check_target_objects.sh LIB.a [NM]
set -euo pipefail
lib=${1:?usage: check_target_objects.sh LIB.a [NM]}
nm_tool=${2:-arm-none-eabi-nm}
[ -f "$lib" ] || { echo "check_target_objects: no such library: $lib" >&2; exit 2; }
# malloc family, sbrk, operator new/delete (Itanium mangling, 32-bit size_t),
# exception machinery, RTTI (typeinfo objects and dynamic_cast).
forbidden='^(malloc|calloc|realloc|free|_sbrk|sbrk|_malloc_r|_free_r|_Znwj|_Znaj|_ZdlPv.*|_ZdaPv.*|_ZnwjRKSt9nothrow_t|__cxa_throw|__cxa_allocate_exception|__cxa_begin_catch|__cxa_end_catch|__gxx_personality_v0|__cxa_rethrow|_Unwind_Resume|__dynamic_cast|_ZTI.*|_ZTS.*)$'
undefined=$("$nm_tool" -u "$lib" | awk 'NF==2 {print $2}' | sort -u)
defined=$("$nm_tool" --defined-only "$lib" | awk 'NF==3 {print $3}' | sort -u)
bad=$(printf '%s\n%s\n' "$undefined" "$defined" | grep -E "$forbidden" || true)
if [ -n "$bad" ]; then
  echo "check_target_objects: FAIL: $lib references forbidden symbols:" >&2
  "$nm_tool" -A "$lib" | grep -E " ($(echo "$bad" | paste -sd'|'))$" >&2 || true
  exit 1
fi
n=$("$nm_tool" --defined-only "$lib" | grep -cE ' [TtWw] ' || true)
echo "check_target_objects: OK: $lib ($n code symbols) has no heap, exception or RTTI symbols"
