#!/usr/bin/env bash
# Negative self-test of check_image.sh: it must really reject heap and
# exception machinery, and it must accept a clean image.
#
#   tests/baremetal/check_image_selftest.sh [WORK_DIR]
#
# Links tiny Cortex-M7 images with the bare-metal start-up file and linker
# script (firmware/baremetal/) and the same code-generation flags as the
# toolchain file, then runs check_image.sh on each:
#   clean    arithmetic only                          -> must pass (exit 0)
#   malloc   C, calls malloc/free                     -> must fail naming malloc
#   new      C++, new/delete of an object             -> must fail naming _Znwj
#   throw    C++ with exceptions, throw and catch     -> must fail naming __cxa_throw
# (The dirty images get newlib's _sbrk from libnosys, and `end` and __dso_handle on the
# command line; the real image has neither, see cortex-m7.ld.)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
check=$here/check_image.sh
CC=${CC_ARM:-arm-none-eabi-gcc}
CXX=${CXX_ARM:-arm-none-eabi-g++}
command -v "$CC" >/dev/null && command -v "$CXX" >/dev/null || { echo "selftest: $CC/$CXX not found" >&2; exit 2; }

if [[ $# -ge 1 ]]; then
    work=$1
    mkdir -p "$work"
else
    work=$(mktemp -d)
    trap 'rm -rf "$work"' EXIT
fi

arch=(-mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb)
common=("${arch[@]}" -O2 -ffunction-sections -fdata-sections)
# commas inside -Wl,... are the linker's syntax, not array separators
# shellcheck disable=SC2054
ld=(-nostartfiles --specs=nano.specs -L"$root/firmware/baremetal" -T"$root/firmware/baremetal/cortex-m7.ld" -Wl,--gc-sections
    -Wl,--no-warn-rwx-segments)
# shellcheck disable=SC2054
dirty_ld=(--specs=nosys.specs -Wl,--defsym=end=_ebss -Wl,--defsym=__dso_handle=0)

"$CC" "${common[@]}" -c "$root/firmware/baremetal/startup.c" -fno-tree-loop-distribute-patterns -o "$work/startup.o"

cat >"$work/clean.c" <<'SRC'
volatile double sink;
int main(void) {
    double a = 1.0;
    for (int i = 0; i < 100; ++i) a = a * 1.0001 + (double)i;
    sink = a;
    return 0;
}
SRC
cat >"$work/malloc.c" <<'SRC'
#include <stdlib.h>
volatile int sink;
int main(void) {
    int* p = malloc(16 * sizeof *p);
    if (p) { p[3] = 42; sink = p[3]; }
    free(p);
    return 0;
}
SRC
cat >"$work/new.cpp" <<'SRC'
struct Big { int v[64]; };
Big* volatile keep;  // escapes: the compiler may not elide the allocation
int main() {
    keep = new Big();
    keep->v[7] = 42;
    delete keep;
    return 0;
}
SRC
cat >"$work/throw.cpp" <<'SRC'
volatile int sink;
__attribute__((noinline)) static void f(int x) { if (x > 0) throw x; }
int main() {
    try { f(sink + 1); } catch (int e) { sink = e; }
    return 0;
}
SRC

fails=0
# expect NAME EXPECTED_RC SYMBOL_IN_OUTPUT
expect() {
    local name=$1 want=$2 sym=$3 out rc=0
    out=$("$check" "$work/$name.elf" 2>&1) || rc=$?
    if [[ $rc -ne $want ]]; then
        echo "selftest: FAIL: $name: check_image.sh exit $rc, expected $want"
        echo "$out" | sed 's/^/    /'
        fails=$((fails + 1))
        return
    fi
    if [[ -n $sym ]] && ! grep -q -- "$sym" <<<"$out"; then
        echo "selftest: FAIL: $name: rejected, but $sym is not named"
        echo "$out" | sed 's/^/    /'
        fails=$((fails + 1))
        return
    fi
    echo "selftest: ok: $name: exit $rc${sym:+, names $sym}"
}

"$CC" "${common[@]}" "$work/clean.c" "$work/startup.o" "${ld[@]}" -o "$work/clean.elf"
"$CC" "${common[@]}" "$work/malloc.c" "$work/startup.o" "${ld[@]}" "${dirty_ld[@]}" -o "$work/malloc.elf"
"$CXX" "${common[@]}" -fno-exceptions -fno-rtti "$work/new.cpp" "$work/startup.o" "${ld[@]}" "${dirty_ld[@]}" \
    -o "$work/new.elf"
"$CXX" "${common[@]}" "$work/throw.cpp" "$work/startup.o" "${ld[@]}" "${dirty_ld[@]}" -o "$work/throw.elf"

# the dirty images really contain what they should (else the test proves nothing)
for pair in malloc.elf:malloc new.elf:_Znwj throw.elf:__cxa_throw; do
    elf=${pair%%:*} sym=${pair#*:}
    # nm's whole output is read before the match (no early-exiting reader in a pipe under pipefail)
    syms=$(arm-none-eabi-nm "$work/$elf" | awk '{print $NF}')
    if ! grep -qx -- "$sym" <<<"$syms"; then
        echo "selftest: FAIL: $elf does not contain $sym: the negative test is void"
        fails=$((fails + 1))
    fi
done

expect clean 0 ""
expect malloc 1 malloc
expect new 1 _Znwj
expect throw 1 __cxa_throw

if [[ $fails -ne 0 ]]; then
    echo "selftest: $fails failure(s)"
    exit 1
fi
echo "selftest: check_image.sh accepts the clean image and rejects malloc, operator new and throw"
