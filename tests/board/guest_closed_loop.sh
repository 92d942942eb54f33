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
mkdir -p "$OUT"
rm -f "$OUT"/*.csv "$OUT"/*.json "$OUT"/*.log
candump -L "$IF" > "$OUT/candump.log" 2>/dev/null &
DUMP=$!
# the simulator answers a little longer than the follower runs
"$BIN/camtrack-bus-sim" --can "$IF" --scenario "$SCEN" --out "$OUT" --duration "$(awk "BEGIN{print $SECS+1.5}")" $BUS_ARGS > "$OUT/bus-sim.log" 2>&1 &
SIM=$!
sleep 0.3
"$BIN/camtrack-follower" --can "$IF" --duration "$SECS" --summary "$OUT/follower.json" --log "$OUT/follower-cycles.csv" $FOL_ARGS > "$OUT/follower.log" 2>&1
FRC=$?
wait $SIM
SRC=$?
sleep 0.2
kill $DUMP 2>/dev/null
wait $DUMP 2>/dev/null
cat "$OUT/follower.log" "$OUT/bus-sim.log"
echo "follower exit $FRC, bus-sim exit $SRC"
[ $FRC -eq 0 ] && [ $SRC -eq 0 ]
