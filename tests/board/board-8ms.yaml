# camtrack configuration for the closed-loop tests on the EMULATED board
# (qemu TCG on a shared 2-core host: system calls cost tens of microseconds
# and wake-ups are late by hundreds; see docs/performance.md).  Everything is
# the built-in default except the timing: an 8 ms cycle instead of 4 ms, and a
# deadline budget that fits the emulator, and a drive feedback timeout of 5
# cycles (40 ms) instead of 2: the emulated board stalls now and then for
# 20 to 40 ms as a whole (measured: the follower's wake-up latency max 23 to
# 40 ms in 30 s runs on an idle host), and a stalled bus simulator then
# misses 2 feedback windows in a row.  Real hardware uses the defaults.
version: 1
control:
  cycle_s: 0.008
estimator:
  lead_s: 0.008
watchdog:
  deadline_budget_s: 0.006
  overrun_fault_cycles: 25
  drive_timeout_cycles: 5
simulator:
  leader_period_s: 0.008
