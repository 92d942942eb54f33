// camtrack HAL: time.  No OS header; the platform supplies the implementation.
#pragma once

#include <cstdint>

namespace camtrack::hal {

/// A monotonic clock in nanoseconds and a wait until an absolute deadline.
class Clock {
  public:
    virtual ~Clock() = default;

    /// Monotonic time in ns.  Never decreases.  Cannot fail.
    virtual std::uint64_t now_ns() = 0;

    /// Block until now_ns() >= deadline_ns (returns at once if it already is).
    /// Returns the time at wake-up.  Cannot fail; a late wake-up is the caller's
    /// to detect by comparing the result with the deadline.
    virtual std::uint64_t sleep_until(std::uint64_t deadline_ns) = 0;
};

/// An outlet for diagnostics: short text lines, best effort, never blocking.
class DiagOut {
  public:
    virtual ~DiagOut() = default;
    /// Hand over one line (without newline).  May drop it if the outlet is
    /// full; must not block or allocate.  Returns true if it was taken.
    virtual bool line(const char* text) = 0;
};

}  // namespace camtrack::hal
