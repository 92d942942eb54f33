#!/bin/sh
# On the board, one boot: cyclictest (the platform's own wake-up latency at the
# follower's priority and period), then the closed loop, so that the
# follower's cycle jitter can be read beside it.
#   guest_jitter.sh BIN_DIR OUT_DIR PERIOD_US SECONDS
set -u
BIN=$1 OUT=$2 PERIOD=$3 SECS=$4
mkdir -p "$OUT"
cyclictest -m -p 80 -a 1 -t 1 -i "$PERIOD" -D "$SECS" -q -h 20000 > "$OUT/cyclictest.txt" 2>&1
echo "cyclictest exit $?"
grep -E "^# (Min|Avg|Max) Latencies" "$OUT/cyclictest.txt"
sh "$BIN/guest_closed_loop.sh" "$BIN" "$OUT" approach "$SECS"
