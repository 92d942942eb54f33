// camtrack on Linux: the real-time runtime — the monotonic clock, the RT setup
// of the control thread (SCHED_FIFO, mlockall, stack pre-faulting, CPU
// affinity) and a diagnostics outlet that never blocks.
//
// Typical start-up of the controller process:
//
//     camtrack::platform::StderrDiag diag;          // first: its drain thread must not inherit RT settings
//     camtrack::platform::RtOptions rt;             // priority 80, any CPU, lock memory
//     camtrack::platform::apply_rt(rt, &diag);      // in the control thread, before the loop
//     camtrack::platform::MonotonicClock clock;
//     for (std::uint64_t t = clock.now_ns();; ) { t += period; clock.sleep_until(t); ... }
//
// apply_rt() degrades instead of failing: whatever the process may not do
// (no CAP_SYS_NICE / RLIMIT_RTPRIO, RLIMIT_MEMLOCK too small, CPU not present)
// is reported ONCE per process and kind, as one line, e.g.
//     camtrack: SCHED_FIFO 80 not permitted (EPERM; RLIMIT_RTPRIO 0); running SCHED_OTHER
// and the process carries on.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <thread>

#include "camtrack/hal/clock.hpp"

namespace camtrack::platform {

/// CLOCK_MONOTONIC; the time base of SocketCanBus's receive timestamps.
class MonotonicClock final : public hal::Clock {
  public:
    std::uint64_t now_ns() noexcept override { return now(); }
    /// clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME), resumed after signals
    /// (EINTR).  Returns now_ns() at wake-up (>= deadline_ns).
    std::uint64_t sleep_until(std::uint64_t deadline_ns) noexcept override;
    static std::uint64_t now() noexcept;
};

struct RtOptions {
    int priority = 80;        ///< SCHED_FIFO priority 1..99 for the calling thread; <= 0: leave scheduling alone
    int cpu = -1;             ///< pin the calling thread to this CPU; < 0: no affinity change
    bool lock_memory = true;  ///< mlockall(MCL_CURRENT | MCL_FUTURE) and malloc tuning (no trim, no mmap)
    std::size_t stack_prefault_bytes = 256 * 1024;  ///< touch this much of the calling thread's stack
                                                    ///< (clamped to what the stack has, minus 64 KiB)
};

/// What apply_rt() achieved.  `*_errno` is 0 on success or when not requested.
struct RtStatus {
    bool fifo = false;  ///< the thread runs SCHED_FIFO at the priority
    bool memory_locked = false;
    bool affinity = false;
    std::size_t stack_prefaulted = 0;  ///< bytes
    int fifo_errno = 0, mlock_errno = 0, affinity_errno = 0;
    /// Everything requested was done.
    bool ok(const RtOptions& o) const noexcept {
        return (o.priority <= 0 || fifo) && (!o.lock_memory || memory_locked) && (o.cpu < 0 || affinity);
    }
};

/// Apply `o` to the calling thread (scheduling, affinity, stack) and the process
/// (memory locking).  Order: mlockall, stack pre-fault, affinity, SCHED_FIFO.
/// Failures are reported once per process and kind through `diag` (or straight
/// to stderr with write(2) when diag is null) and do not stop the others.
/// Not real-time itself: call it before the loop.
RtStatus apply_rt(const RtOptions& o, hal::DiagOut* diag = nullptr);

/// Forget which apply_rt() failures were already reported (for tests).
void reset_rt_notices() noexcept;

/// A hal::DiagOut that never blocks the caller: line() copies the text into a
/// fixed ring (lock-free, several producers allowed) and returns; a drain
/// thread (SCHED_OTHER, any CPU, started by the constructor unless told not to)
/// writes the lines to `fd` every `period_ms`.  Lines longer than kLineMax - 1
/// bytes are cut and end in "...".  When the ring is full a line is dropped and
/// counted; the drainer then writes "camtrack: diag: N lines dropped".  The
/// destructor stops the drainer and writes what is left.
/// Construct it before apply_rt(): threads inherit their creator's policy
/// (the drainer also resets its own scheduling and affinity to be safe).
class StderrDiag final : public hal::DiagOut {
  public:
    static constexpr std::size_t kSlots = 64;     ///< power of two
    static constexpr std::size_t kLineMax = 200;  ///< bytes per line including the terminating 0

    explicit StderrDiag(int fd = 2, bool start_drainer = true, unsigned period_ms = 20);
    ~StderrDiag() override;
    StderrDiag(const StderrDiag&) = delete;
    StderrDiag& operator=(const StderrDiag&) = delete;

    /// Never blocks, never allocates; false if the ring was full (line dropped).
    bool line(const char* text) noexcept override;

    /// Write every pending line to the fd now (from a non-real-time thread);
    /// returns the number written.  The drain thread calls this.
    std::size_t drain();

    std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
    std::uint64_t written() const noexcept { return written_.load(std::memory_order_relaxed); }

  private:
    struct Slot {
        std::atomic<std::size_t> seq{0};
        char text[kLineMax];
    };
    void run(unsigned period_ms);

    int fd_;
    Slot slots_[kSlots];
    alignas(64) std::atomic<std::size_t> head_{0};  // next slot to fill (producers)
    alignas(64) std::size_t tail_ = 0;              // next slot to drain (under drain_mu_)
    std::atomic<std::uint64_t> dropped_{0};
    std::uint64_t reported_dropped_ = 0;
    std::atomic<std::uint64_t> written_{0};
    std::mutex drain_mu_;
    std::mutex stop_mu_;
    std::condition_variable stop_cv_;
    bool stop_ = false;
    std::thread thread_;
};

}  // namespace camtrack::platform
