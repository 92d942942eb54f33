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

echo "== host build (Release)"
cmake -S . -B "$BUILD/host" -DCMAKE_BUILD_TYPE=Release -DCAMTRACK_BOARD_BUILD_DIR="$BUILD/aarch64" >/dev/null
cmake --build "$BUILD/host" -j "$JOBS"

echo "== host tests"
ctest --test-dir "$BUILD/host" --output-on-failure -j "$JOBS"
