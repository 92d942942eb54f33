#!/usr/bin/env bash
# camtrack: every test, from a fresh clone on Debian 12 (as root).
#   bash toolchain/test-all.sh
# Installs missing Debian packages, builds the host tree (Release), the
# aarch64 tree (static, for the emulated board) and the sanitizer tree, and
# runs all CTest suites (host unit/property/scenario/fault tests, protocol,
# URDF/config, install, bare-metal image, board tests over vcan, fuzzing).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
JOBS=${CAMTRACK_JOBS:-2}
BUILD=${CAMTRACK_BUILD_DIR:-$ROOT/build}

bash toolchain/setup-host.sh

echo "== aarch64 build (static, for the emulated RT board)"
SYSROOT=$(bash toolchain/arm64-sysroot.sh)
cmake -S . -B "$BUILD/aarch64" -DCMAKE_TOOLCHAIN_FILE="$ROOT/toolchain/aarch64-linux-gnu.cmake" \
  -DCMAKE_BUILD_TYPE=Release -DCAMTRACK_BUILD_TESTS=OFF -DCAMTRACK_ARM64_SYSROOT="$SYSROOT" >/dev/null
cmake --build "$BUILD/aarch64" -j "$JOBS" --target camtrack-follower camtrack-bus-sim camtrack-can-inject \
  camtrack-socketcan-selftest
echo "== emulated board"
bash toolchain/board/board.sh prepare

echo "== host build (Release)"
cmake -S . -B "$BUILD/host" -DCMAKE_BUILD_TYPE=Release -DCAMTRACK_BOARD_BUILD_DIR="$BUILD/aarch64" >/dev/null
cmake --build "$BUILD/host" -j "$JOBS"

echo "== host tests"
ctest --test-dir "$BUILD/host" --output-on-failure -j "$JOBS"

echo "== sanitizer build (AddressSanitizer + UndefinedBehaviorSanitizer) of the host tests"
cmake -S . -B "$BUILD/asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCAMTRACK_SANITIZE=ON >/dev/null
cmake --build "$BUILD/asan" -j "$JOBS"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir "$BUILD/asan" --output-on-failure -j "$JOBS" -E "^(board|install|baremetal|static|programs):"

echo "== fuzzing: frame decoder and whole cycle, 60 s each"
bash tests/fuzz/run_fuzz.sh "$BUILD/fuzz" "${CAMTRACK_FUZZ_SECONDS:-60}"
echo "test-all: every suite passed"
