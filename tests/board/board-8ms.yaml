# camtrack configuration for the closed-loop tests on the EMULATED board
# (qemu TCG on a shared 2-core host: system calls cost tens of microseconds
# and wake-ups are late by hundreds; see docs/performance.md).  Everything is
# the built-in default except the timing: an 8 ms cycle instead of 4 ms, and a
# deadline budget that fits the emulator.  Real hardware uses the defaults.
version: 1
control:
  cycle_s: 0.008
estimator:
  lead_s: 0.008
watchdog:
  deadline_budget_s: 0.006
  overrun_fault_cycles: 25
simulator:
  leader_period_s: 0.008
