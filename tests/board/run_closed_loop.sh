#!/usr/bin/env bash
# Host side of a closed-loop test over SocketCAN: on the host's vcan0 if it
# exists, else on the emulated arm64 board (toolchain/board/board.sh) with the
# cross-compiled programs.  Leaves the results in OUT_DIR.
#   run_closed_loop.sh --out OUT_DIR [--config FILE [--with FILE]...] [--board-bin DIR] [--host-bin DIR] SCENARIO SECONDS [bus-sim options] [-- follower options]
# --config FILE is copied into OUT_DIR as camtrack.yaml; each --with FILE is copied next to it
# (e.g. the URDF that the configuration names relative to its own directory).
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
OUT="" BOARD_BIN="" HOST_BIN="" CONFIG=""
WITH=()
while (($#)); do
  case "$1" in
    --config) CONFIG=$2; shift 2 ;;
    --with) WITH+=("$2"); shift 2 ;;
    --out) OUT=$2; shift 2 ;;
    --board-bin) BOARD_BIN=$2; shift 2 ;;
    --host-bin) HOST_BIN=$2; shift 2 ;;
    *) break ;;
  esac
done
[ -n "$OUT" ] && (($# >= 2)) && { [ -n "$CONFIG" ] || ((${#WITH[@]} == 0)); } || { echo "usage: $0 --out DIR [--config FILE [--with FILE]...] [--board-bin DIR] [--host-bin DIR] SCENARIO SECONDS [args]" >&2; exit 2; }
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
if [ -n "$CONFIG" ]; then
  cp "$CONFIG" "$OUT/camtrack.yaml"
  for f in "${WITH[@]}"; do cp "$f" "$OUT/"; done
  export CAMTRACK_LOOP_CONFIG="$OUT/camtrack.yaml"
else
  unset CAMTRACK_LOOP_CONFIG  # (one from the caller's environment is not this run's)
fi
if [ -z "${CAMTRACK_FORCE_BOARD:-}" ] && ip link show vcan0 >/dev/null 2>&1 && [ -n "$HOST_BIN" ]; then
  echo "run_closed_loop: vcan0 exists on this host: running natively"
  sh "$HERE/guest_closed_loop.sh" "$HOST_BIN" "$OUT" "$@"
  exit $?
fi
[ -n "$BOARD_BIN" ] || { echo "run_closed_loop: no vcan0 here and no --board-bin given" >&2; exit 2; }
# the share holds the programs, the guest script and the results
mkdir -p "$OUT/bin"
for p in camtrack-follower camtrack-bus-sim camtrack-can-inject camtrack-ack; do
  [ -x "$BOARD_BIN/platform_linux/$p" ] && cp "$BOARD_BIN/platform_linux/$p" "$OUT/bin/"
done
cp "$HERE"/guest_*.sh "$OUT/bin/"
[ -x "$OUT/bin/camtrack-follower" ] || { echo "run_closed_loop: $BOARD_BIN has no aarch64 camtrack-follower" >&2; exit 2; }
set +e
ENVS=()
for v in CAMTRACK_INJECT CAMTRACK_INJECT_AFTER CAMTRACK_LOOP_CONFIG; do
  [ -n "${!v:-}" ] && ENVS+=(--env "$v=${!v}")
done
# The board's clock: by default qemu's -icount shift=0,sleep=off, i.e. the
# guest's time advances 1 ns per executed guest instruction (a CPU of 1e9
# instructions per second) and jumps ahead while every CPU is idle, so the
# closed loop sees the timing of its own code and kernel, not the host's load
# (on a shared 2-core host a wall-clock emulator stalls for 10 to 40 ms now and
# then). CAMTRACK_BOARD_QEMU_ARGS= (set, empty) runs on the wall clock instead.
export CAMTRACK_BOARD_QEMU_ARGS=${CAMTRACK_BOARD_QEMU_ARGS-"-icount shift=0,sleep=off"}
bash "$ROOT/toolchain/board/board.sh" run --share "$OUT" --timeout "${CAMTRACK_BOARD_TIMEOUT:-900}" --smp "${CAMTRACK_BOARD_SMP:-2}" \
  --memory "${CAMTRACK_BOARD_MEMORY:-512}" "${ENVS[@]}" -- \
  sh "$OUT/bin/guest_closed_loop.sh" "$OUT/bin" "$OUT" "$@"
rc=$?
set -e
tail -n 40 "$OUT/board-console.log" 2>/dev/null || true
exit $rc
