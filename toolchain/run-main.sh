#!/usr/bin/env bash
# camtrack's main job: the closed loop over SocketCAN.  camtrack-follower and
# camtrack-bus-sim (the six drives and the leader) run as separate processes
# on vcan0 — on this host if it has vcan0, else on the emulated arm64
# PREEMPT_RT board with the cross-compiled programs — and the results (CSV,
# JSON summary, follower summary, candump log, PNG plots) land in a folder.
#   bash toolchain/run-main.sh [--scenario NAME] [--out DIR] [--no-feedforward] [--config FILE] [--profile P]
# The built-in defaults (4 ms cycle) apply unless --config FILE is given. The
# drive bus speaks --profile camtrack (default; camtrack-v1, its old name, is taken too) or cia402 (CANopen CiA 402
# drives, docs/cia402.md). The emulated board runs on its instruction clock.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
SCEN=tracking OUT="" FOL_ARGS=() CONFIG="" BUS_ARGS=()
while (($#)); do
  case "$1" in
    -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --scenario) SCEN=$2; shift 2 ;;
    --out) (($# >= 2)) || { echo "run-main: --out needs a directory" >&2; exit 2; }
      case $2 in /*) OUT=$2 ;; *) OUT=$OLDPWD/$2 ;; esac; shift 2 ;;
    --no-feedforward) FOL_ARGS+=(--no-feedforward); shift ;;
    --profile) (($# >= 2)) || { echo "run-main: --profile needs camtrack or cia402" >&2; exit 2; }
      case $2 in camtrack|camtrack-v1|cia402) ;; *) echo "run-main: --profile must be camtrack or cia402, got '$2'" >&2; exit 2 ;; esac
      FOL_ARGS+=(--profile "$2"); BUS_ARGS+=(--profile "$2"); shift 2 ;;
    --config) (($# >= 2)) || { echo "run-main: --config needs a file" >&2; exit 2; }
      case $2 in /*) CONFIG=$2 ;; *) CONFIG=$OLDPWD/$2 ;; esac; shift 2 ;;
    *) echo "run-main: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
JOBS=${CAMTRACK_JOBS:-2}
BUILD=${CAMTRACK_BUILD_DIR:-$ROOT/build}
[ -n "$OUT" ] || OUT=$ROOT/results/$SCEN-$(date +%Y%m%d-%H%M%S)
bash toolchain/setup-host.sh
echo "== host build"
cmake -S . -B "$BUILD/host-main" -DCMAKE_BUILD_TYPE=Release -DCAMTRACK_BUILD_TESTS=OFF >/dev/null
cmake --build "$BUILD/host-main" -j "$JOBS" --target camtrack-simulate camtrack-follower camtrack-bus-sim
"$BUILD/host-main/platform_linux/camtrack-simulate" --list | awk -v s="$SCEN" '$1==s{f=1} END{exit !f}' || {
  echo "run-main: unknown scenario $SCEN; scenarios:" >&2; "$BUILD/host-main/platform_linux/camtrack-simulate" --list >&2; exit 2; }
DUR=$(case $SCEN in tracking) echo 30 ;; *) echo 6 ;; esac)
BOARD_ARGS=()
if ! ip link show vcan0 >/dev/null 2>&1; then
  echo "== no vcan0 on this host: cross-building for the emulated arm64 board"
  cmake -S . -B "$BUILD/aarch64-main" -DCMAKE_TOOLCHAIN_FILE="$ROOT/toolchain/aarch64-linux-gnu.cmake" \
    -DCMAKE_BUILD_TYPE=Release -DCAMTRACK_BUILD_TESTS=OFF -DCAMTRACK_ARM64_SYSROOT="$(bash toolchain/arm64-sysroot.sh)" >/dev/null
  cmake --build "$BUILD/aarch64-main" -j "$JOBS" --target camtrack-follower camtrack-bus-sim
  bash toolchain/board/board.sh prepare >/dev/null
  BOARD_ARGS=(--board-bin "$BUILD/aarch64-main")
fi
[ -z "$CONFIG" ] || { [ -f "$CONFIG" ] || { echo "run-main: no such configuration file: $CONFIG" >&2; exit 2; }; BOARD_ARGS+=(--config "$CONFIG"); echo "== configuration: $CONFIG"; }
mkdir -p "$(dirname "$OUT")"
echo "== closed loop: $SCEN for $DUR s"
bash tests/board/run_closed_loop.sh --out "$OUT" "${BOARD_ARGS[@]}" --host-bin "$BUILD/host-main/platform_linux" \
  "$SCEN" "$DUR" "${BUS_ARGS[@]}" ${FOL_ARGS:+-- "${FOL_ARGS[@]}"} >"$OUT.log" 2>&1 || { cat "$OUT.log"; echo "run-main: the closed loop failed (log: $OUT.log)" >&2; exit 1; }
mv "$OUT.log" "$OUT/run.log"
platform_linux/tools/camtrack-plot --out "$OUT" --title "$SCEN over SocketCAN" "$OUT/$SCEN.csv" >/dev/null
grep -E "^(camtrack-follower summary|  )" "$OUT/follower.log" | sed -n '1,20p' || true
grep -E "over vcan0" "$OUT/bus-sim.log" || true
/usr/bin/python3 - "$OUT/$SCEN.json" <<'PY' || true
import json, sys
r = json.load(open(sys.argv[1]))
print("from the bus: max error %.3f deg, rms %.3f deg, settle %s s, final %.4f deg, max joint speed %.0f %% of the limit, "
      "%d motion invariant violations" % (r["max_error_deg"], r["rms_error_deg"], r["settle_time_s"], r["final_error_deg"],
                                          100 * r["max_joint_speed_ratio"], r["invariant_violations"]))
PY
echo
echo "run-main: results in $OUT"
ls "$OUT" | sed 's/^/  /'
