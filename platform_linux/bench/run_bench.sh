#!/usr/bin/env bash
# Reproduce docs/performance.md's host figures in one command:
#
#   platform_linux/bench/run_bench.sh BUILD_DIR [camtrack-bench options...]
#
# BUILD_DIR is a Release build of the repository with the camtrack-bench target
# built (cmake -S . -B BUILD_DIR -DCMAKE_BUILD_TYPE=Release &&
# cmake --build BUILD_DIR -j2 --target camtrack-bench).  Runs callgrind.sh
# (instructions per call, exact) and then camtrack-bench (times of the step,
# the cycle and the KDL peer) with those counts in the same table, and writes
# docs/results/bench.json and docs/results/bench.txt (the printed tables).
# Options after BUILD_DIR go to camtrack-bench (e.g. --steps 200000 --cpu 1);
# RESULTS=NAME writes docs/results/NAME.json/.txt instead (e.g. for a second
# build with other compile flags).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
[[ $# -ge 1 ]] || { sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
case "$1" in -h|--help) sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;; esac
build=$1; shift
bench=""
for c in "$build/platform_linux/camtrack-bench" "$build/camtrack-bench"; do
  [[ -x $c ]] && { bench=$c; break; }
done
[[ -n $bench ]] || { echo "run_bench.sh: no camtrack-bench in $build (cmake --build $build --target camtrack-bench)" >&2; exit 1; }
name=${RESULTS:-bench}
out="$repo/docs/results"
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
irargs=()
if command -v valgrind >/dev/null; then
  "$here/callgrind.sh" "$build" --out "$tmp/ir.txt" | tee "$tmp/callgrind.txt"
  irargs=(--ir "$tmp/ir.txt")
else
  echo "run_bench.sh: valgrind not installed: no instruction counts (apt-get install valgrind)" >&2
fi
{
  echo "# $(date -u +%Y-%m-%dT%H:%M:%SZ) $(lscpu | sed -n 's/^Model name: *//p'), kernel $(uname -r), git $(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo '?')"
  "$bench" "${irargs[@]}" --json "$out/$name.json" "$@"
  [[ -f $tmp/callgrind.txt ]] && cat "$tmp/callgrind.txt"
} | tee "$out/$name.txt"
