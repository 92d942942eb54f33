#!/usr/bin/env bash
# Reproduce docs/performance.md's board figures in one command:
#
#   platform_linux/bench/run_board_bench.sh AARCH64_BUILD_DIR [camtrack-bench options...]
#
# AARCH64_BUILD_DIR is a cross build (toolchain/aarch64-linux-gnu.cmake, Release)
# with the camtrack-bench target built.  Boots the emulated arm64 board
# (toolchain/board/board.sh) twice and runs the cross-compiled camtrack-bench:
#   1. as the board normally runs (qemu TCG, 2 vCPUs): emulated times, which are
#      NOT those of real silicon (every guest instruction is translated);
#   2. with qemu's -icount shift=0 (1 vCPU): the guest clock advances exactly
#      1 ns per guest instruction, so the bench's "ns" are AArch64 guest
#      instructions per call (timer resolution 16 instructions: the virt
#      board's 62.5 MHz generic timer; the batch column averages it away).
# Writes docs/results/bench-board.{json,txt} and bench-board-icount.{json,txt}.
# The KDL peer is not built for arm64 (no arm64 liborocos-kdl in the
# cross sysroot); the host run carries the comparison.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
usage() { sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; }
[[ $# -ge 1 ]] || { usage >&2; exit 2; }
case "$1" in -h|--help) usage; exit 0 ;; esac
build=$1; shift
bench=$build/platform_linux/camtrack-bench
[[ -x $bench ]] || { echo "run_board_bench.sh: no $bench (cmake --build $build --target camtrack-bench)" >&2; exit 1; }
[[ $(file "$bench" 2>/dev/null) == *aarch64* ]] || { echo "run_board_bench.sh: $bench is not an aarch64 program" >&2; exit 1; }
out="$repo/docs/results"
mkdir -p "$out"
share=$(mktemp -d)
trap 'rm -rf "$share"' EXIT
cp "$bench" "$share/"
run() {  # name qemu-args smp
  local name=$1 qargs=$2 smp=$3
  shift 3
  CAMTRACK_BOARD_QEMU_ARGS="$qargs" bash "$repo/toolchain/board/board.sh" run --share "$share" --smp "$smp" \
    --timeout 1800 -- ./camtrack-bench --json "$share/$name.json" "$@" >/dev/null 2>&1 || {
    tail -n 30 "$share/board-console.log" >&2; echo "run_board_bench.sh: the $name run failed" >&2; exit 1; }
  {
    echo "# $(date -u +%Y-%m-%dT%H:%M:%SZ) emulated arm64 board: qemu-system-aarch64 $(qemu-system-aarch64 --version | sed -n '1s/.*version \([^ ]*\).*/\1/p') -M virt -cpu cortex-a53 -smp $smp ${qargs:-(TCG)}, host $(lscpu | sed -n 's/^Model name: *//p'), git $(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo '?')"
    sed -n '/^camtrack-bench: /,/^wrote /p' "$share/board-console.log" | grep -v '^wrote '
  } | tee "$out/$name.txt"
  cp "$share/$name.json" "$out/$name.json"
}
shift_args=("$@")
run bench-board "" 2 "${shift_args[@]}"
run bench-board-icount "-icount shift=0" 1 "${shift_args[@]}"
