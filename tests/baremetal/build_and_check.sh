#!/usr/bin/env bash
# Configure, build and check the bare-metal Cortex-M7 image in BUILD_DIR.
#
#   tests/baremetal/build_and_check.sh BUILD_DIR [BUILD_TYPE]
#
# BUILD_TYPE defaults to Release; CAMTRACK_WERROR=ON makes warnings errors.  Steps: cmake -S firmware/baremetal with
# toolchain/arm-none-eabi-cortex-m7.cmake, build (CAMTRACK_JOBS jobs, default
# 2), tests/baremetal/check_image.sh on both ELFs (the image and its QEMU
# twin), then tests/baremetal/run_qemu.sh (skipped, saying so, if
# qemu-system-arm is not installed; CAMTRACK_REQUIRE_QEMU=1 makes that a
# failure).  Exit 0 only if all pass.
set -euo pipefail
if [[ $# -lt 1 || $# -gt 2 ]]; then
    echo "usage: $0 BUILD_DIR [BUILD_TYPE]" >&2
    exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
build=$1
type=${2:-Release}
jobs=${CAMTRACK_JOBS:-2}

echo "== bare-metal image: configure ($type) in $build"
cmake -S "$root/firmware/baremetal" -B "$build" \
    -DCMAKE_TOOLCHAIN_FILE="$root/toolchain/arm-none-eabi-cortex-m7.cmake" \
    -DCMAKE_BUILD_TYPE="$type" -DCAMTRACK_WERROR="${CAMTRACK_WERROR:-OFF}"
echo "== bare-metal image: build"
cmake --build "$build" -j "$jobs"
echo "== bare-metal image: symbol check"
"$here/check_image.sh" "$build/camtrack-cortex-m7.elf"
"$here/check_image.sh" "$build/camtrack-cortex-m7-qemu.elf"
if command -v "${QEMU:-qemu-system-arm}" >/dev/null; then
    "$here/run_qemu.sh" "$build"
elif [[ ${CAMTRACK_REQUIRE_QEMU:-0} == 1 ]]; then
    echo "== bare-metal image: qemu-system-arm not installed (CAMTRACK_REQUIRE_QEMU=1)" >&2
    exit 1
else
    echo "== bare-metal image: QEMU run SKIPPED (qemu-system-arm not installed)"
fi
