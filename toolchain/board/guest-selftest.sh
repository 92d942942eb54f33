#!/bin/sh
# The guest side of `board.sh selftest` (lib/selftest.sh copies it into the share as selftest.sh
# and runs `sh ./selftest.sh` on the board): POSIX sh under the arm64 busybox sh.  One PASS/FAIL
# line per check, "selftest: N passed, M failed"; exit 0 only if every check passed.
# The sh -c '...' scripts of the checks expand their $(...) and $VARS in that sh, on purpose:
# shellcheck disable=SC2016
pass=0 fail=0
t_start=$(cut -d' ' -f1 /proc/uptime)
ok() { echo "PASS: $1"; pass=$((pass + 1)); }
ko() { echo "FAIL: $1"; fail=$((fail + 1)); }
check() { n=$1; shift; if "$@" >check.out 2>&1; then ok "$n"; else ko "$n"; sed 's/^/    /' check.out; fi; }

echo "kernel: $(uname -r) $(uname -m) $(uname -v)"
check "PREEMPT_RT kernel" sh -c 'case "$(uname -v)" in *PREEMPT_RT*) [ "$(cat /sys/kernel/realtime)" = 1 ] ;; *) false ;; esac'
check "vcan0 exists and is up" sh -c 'case "$(ip link show vcan0)" in *UP*) [ "$(cat /sys/class/net/vcan0/tx_queue_len)" = 1000 ] ;; *) false ;; esac'
check "cwd is the share" sh -c '[ "$(pwd -P)" = "$BOARD_SHARE" ] && [ -f hello.cpp ]'

rm -f dump.txt
candump -L -n 1 vcan0 >dump.txt 2>&1 &
cd_pid=$!
i=0
while kill -0 "$cd_pid" 2>/dev/null && [ "$i" -lt 50 ]; do
  cansend vcan0 123#DEADBEEF
  sleep 0.1
  i=$((i + 1))
done
kill "$cd_pid" 2>/dev/null
wait "$cd_pid" 2>/dev/null
echo "candump: $(cat dump.txt)"
check "cansend 123#DEADBEEF received by candump -L -n 1" grep -Eq '^\([0-9.]+\) vcan0 123#DEADBEEF$' dump.txt

check "cyclictest --help" sh -c 'case "$(cyclictest --help 2>&1)" in *[Uu][Ss][Aa][Gg][Ee]*) true ;; *) false ;; esac'
check "cyclictest 1 s run" sh -c 'cyclictest -q -m -p 80 -t 1 -i 1000 -D 1 >ct.txt 2>&1; rc=$?; cat ct.txt; [ $rc = 0 ] && grep -q "Max:" ct.txt'
sed -n 's/^T:/cyclictest: T:/p' ct.txt
check "static aarch64 C++ hello-world" sh -c './hello | tee hello.txt && grep -q "hello from aarch64 thread=42" hello.txt'
echo "guest: command started at uptime ${t_start}s, checks took $(awk -v a="$t_start" '{printf "%.1f", $1 - a}' /proc/uptime)s"
echo "selftest: $pass passed, $fail failed"
[ "$fail" = 0 ]
