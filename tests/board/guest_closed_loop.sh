#!/bin/sh
# Runs ON the board (or natively where vcan0 exists): the follower and the
# drive/leader simulator as separate processes over vcan0, the bus recorded
# with candump -L.  POSIX sh (busybox).
#   guest_closed_loop.sh BIN_DIR OUT_DIR SCENARIO SECONDS [bus-sim options...] [-- follower options...]
set -u
BIN=$1 OUT=$2 SCEN=$3 SECS=$4
shift 4
BUS_ARGS=""
FOL_ARGS=""
while [ $# -gt 0 ]; do
  if [ "$1" = "--" ]; then shift; FOL_ARGS="$*"; break; fi
  BUS_ARGS="$BUS_ARGS $1"; shift
done
IF=${CAMTRACK_CAN:-vcan0}
CFG=""
[ -n "${CAMTRACK_LOOP_CONFIG:-}" ] && CFG="--config $CAMTRACK_LOOP_CONFIG"
mkdir -p "$OUT"
rm -f "$OUT"/*.csv "$OUT"/*.json "$OUT"/*.log
# everything is written to local memory while the loop runs (the shared folder
# is slow) and copied over afterwards
RUN=${TMPDIR:-/tmp}/camtrack-run.$$
mkdir -p "$RUN"
CPUS=$(grep -c ^processor /proc/cpuinfo 2>/dev/null || echo 1)
if [ "$CPUS" -ge 2 ]; then SIM_CPU=0; FOL_CPU=1; else SIM_CPU=-1; FOL_CPU=-1; fi
candump -L -r 4194304 "$IF,0:0,#FFFFFFFF" > "$RUN/candump.log" 2>"$RUN/candump.err" &
DUMP=$!
# the simulator (the drives: they answer at once, like real drives) runs at a
# higher real-time priority than the follower, on the other CPU; it answers a
# little longer than the follower runs
"$BIN/camtrack-bus-sim" $CFG --can "$IF" --scenario "$SCEN" --out "$RUN" --duration "$(awk "BEGIN{print $SECS+1.5}")" \
  --priority 85 --cpu $SIM_CPU $BUS_ARGS > "$RUN/bus-sim.log" 2>&1 &
SIM=$!
# the follower starts once the simulator listens (it says so when its socket is
# open and its storage reserved; a fixed pause was once too short for a long
# run's reservation, and the first SYNC went unanswered)
i=0
until grep -q "waiting for the follower" "$RUN/bus-sim.log" 2>/dev/null; do
  i=$((i + 1))
  if [ $i -gt 300 ] || ! kill -0 $SIM 2>/dev/null; then echo "guest: camtrack-bus-sim not ready" >&2; break; fi
  sleep 0.1
done
if [ -n "${CAMTRACK_INJECT:-}" ]; then
  # in-run fault injection (a shell command line), CAMTRACK_INJECT_AFTER seconds in;
  # the injection times (CLOCK_MONOTONIC as /proc/uptime shows it) go to inject.log
  ( sleep "${CAMTRACK_INJECT_AFTER:-3}"; echo "start $(cut -d' ' -f1 /proc/uptime)" > "$RUN/inject.log";
    PATH="$BIN:$PATH" sh -c "$CAMTRACK_INJECT" >> "$RUN/inject.log" 2>&1; echo "end $(cut -d' ' -f1 /proc/uptime)" >> "$RUN/inject.log" ) &
  INJ=$!
fi
"$BIN/camtrack-follower" $CFG --can "$IF" --duration "$SECS" --priority 80 --cpu $FOL_CPU --summary "$RUN/follower.json" \
  --log "$RUN/follower-cycles.csv" $FOL_ARGS > "$RUN/follower.log" 2>&1
FRC=$?
wait $SIM
SRC=$?
[ -n "${INJ:-}" ] && wait $INJ
sleep 0.2
kill $DUMP 2>/dev/null
wait $DUMP 2>/dev/null
cp "$RUN"/* "$OUT"/
rm -rf "$RUN"
cat "$OUT/follower.log" "$OUT/bus-sim.log"
echo "follower exit $FRC, bus-sim exit $SRC"
[ $FRC -eq 0 ] && [ $SRC -eq 0 ]
