// camtrack real-time runtime on Linux (see rt_runtime.hpp).
#include "rt_runtime.hpp"

#include <malloc.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <string>

namespace camtrack::platform {

// ---------------------------------------------------------------------------
// MonotonicClock

std::uint64_t MonotonicClock::now() noexcept {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ull + static_cast<std::uint64_t>(ts.tv_nsec);
}

std::uint64_t MonotonicClock::sleep_until(std::uint64_t deadline_ns) noexcept {
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(deadline_ns / 1'000'000'000ull);
    ts.tv_nsec = static_cast<long>(deadline_ns % 1'000'000'000ull);
    // An absolute sleep on the clock that now() reads never ends early; a signal
    // (EINTR) resumes it with the same deadline.  (EINVAL/EFAULT cannot happen
    // with these arguments; a past deadline returns at once.)
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    return MonotonicClock::now();
}

// ---------------------------------------------------------------------------
// apply_rt

namespace {

std::atomic<bool> g_told_fifo{false}, g_told_mlock{false}, g_told_affinity{false}, g_told_stack{false};

const char* err_name(int e) noexcept {
    const char* n = strerrorname_np(e);
    return n ? n : "E?";
}

void tell_once(std::atomic<bool>& told, hal::DiagOut* diag, const char* text) {
    if (told.exchange(true)) return;
    if (diag != nullptr && diag->line(text)) return;
    char buf[StderrDiag::kLineMax + 2];
    const int n = std::snprintf(buf, sizeof buf, "%s\n", text);
    if (n > 0) {
        ssize_t w =
            ::write(2, buf, static_cast<std::size_t>(n) < sizeof buf ? static_cast<std::size_t>(n) : sizeof buf - 1);
        (void)w;
    }
}

std::string limit_text(int resource, const char* unit_scale_name, unsigned long long scale) {
    rlimit rl{};
    if (getrlimit(resource, &rl) != 0) return "?";
    if (rl.rlim_cur == RLIM_INFINITY) return "unlimited";
    char b[64];
    std::snprintf(b, sizeof b, "%llu%s", static_cast<unsigned long long>(rl.rlim_cur) / scale, unit_scale_name);
    return b;
}

// Touch `want` bytes of stack below the caller's frame so that the pages are
// mapped (and, after mlockall, locked) before the real-time loop needs them.
__attribute__((noinline)) std::size_t prefault_stack(std::size_t want) {
    if (want == 0) return 0;
    pthread_attr_t attr;
    if (pthread_getattr_np(pthread_self(), &attr) != 0) return 0;
    void* base = nullptr;
    std::size_t size = 0;
    const int r = pthread_attr_getstack(&attr, &base, &size);
    pthread_attr_destroy(&attr);
    if (r != 0 || base == nullptr) return 0;
    volatile unsigned char here = 0;
    const auto sp = reinterpret_cast<std::uintptr_t>(&here);
    const auto low = reinterpret_cast<std::uintptr_t>(base);
    constexpr std::size_t kMargin = 64 * 1024;
    if (sp <= low + kMargin) return 0;
    const std::size_t avail = sp - low - kMargin;
    const std::size_t n = want < avail ? want : avail;
    auto* p = static_cast<volatile unsigned char*>(__builtin_alloca(n));
    const long page = sysconf(_SC_PAGESIZE);
    const std::size_t step = page > 0 ? static_cast<std::size_t>(page) : 4096;
    for (std::size_t i = 0; i < n; i += step) p[i] = 0;
    p[n - 1] = 0;
    return n;
}

}  // namespace

void reset_rt_notices() noexcept {
    g_told_fifo = false;
    g_told_mlock = false;
    g_told_affinity = false;
    g_told_stack = false;
}

RtStatus apply_rt(const RtOptions& o, hal::DiagOut* diag) {
    RtStatus st;
    char msg[StderrDiag::kLineMax];

    if (o.lock_memory) {
        if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
            st.memory_locked = true;
            // Keep freed memory and never mmap() per allocation, so that the
            // locked heap stays mapped (the loop itself allocates nothing).
            mallopt(M_TRIM_THRESHOLD, -1);
            mallopt(M_MMAP_MAX, 0);
        } else {
            st.mlock_errno = errno;
            std::snprintf(msg, sizeof msg,
                          "camtrack: mlockall(MCL_CURRENT|MCL_FUTURE) not possible (%s; RLIMIT_MEMLOCK %s); "
                          "memory not locked, page faults may add latency",
                          err_name(st.mlock_errno), limit_text(RLIMIT_MEMLOCK, " KiB", 1024).c_str());
            tell_once(g_told_mlock, diag, msg);
        }
    }

    st.stack_prefaulted = prefault_stack(o.stack_prefault_bytes);
    if (o.stack_prefault_bytes > 0 && st.stack_prefaulted < o.stack_prefault_bytes) {
        std::snprintf(msg, sizeof msg, "camtrack: stack pre-fault limited to %zu of %zu bytes (thread stack too small)",
                      st.stack_prefaulted, o.stack_prefault_bytes);
        tell_once(g_told_stack, diag, msg);
    }

    if (o.cpu >= 0) {
        int e = 0;
        if (o.cpu >= CPU_SETSIZE) {
            e = EINVAL;
        } else {
            cpu_set_t set;
            CPU_ZERO(&set);
            CPU_SET(static_cast<std::size_t>(o.cpu), &set);
            e = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
        }
        if (e == 0) {
            st.affinity = true;
        } else {
            st.affinity_errno = e;
            std::snprintf(msg, sizeof msg, "camtrack: CPU affinity %d not possible (%s%s); running on any CPU", o.cpu,
                          err_name(e), e == EINVAL ? ": no such CPU or not allowed by the cpuset" : "");
            tell_once(g_told_affinity, diag, msg);
        }
    }

    if (o.priority > 0) {
        const int lo = sched_get_priority_min(SCHED_FIFO), hi = sched_get_priority_max(SCHED_FIFO);
        int e = 0;
        if (o.priority < lo || o.priority > hi) {
            e = EINVAL;
        } else {
            sched_param sp{};
            sp.sched_priority = o.priority;
            e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
        }
        if (e == 0) {
            st.fifo = true;
        } else {
            st.fifo_errno = e;
            if (e == EINVAL)
                std::snprintf(msg, sizeof msg,
                              "camtrack: SCHED_FIFO %d invalid (EINVAL; allowed %d..%d); running SCHED_OTHER",
                              o.priority, lo, hi);
            else
                std::snprintf(msg, sizeof msg,
                              "camtrack: SCHED_FIFO %d not permitted (%s; RLIMIT_RTPRIO %s); running SCHED_OTHER",
                              o.priority, err_name(e), limit_text(RLIMIT_RTPRIO, "", 1).c_str());
            tell_once(g_told_fifo, diag, msg);
        }
    }
    return st;
}

// ---------------------------------------------------------------------------
// StderrDiag: a bounded multi-producer queue (D. Vyukov's sequence-numbered
// ring) with one consumer under drain_mu_.

static_assert((StderrDiag::kSlots & (StderrDiag::kSlots - 1)) == 0, "kSlots must be a power of two");

StderrDiag::StderrDiag(int fd, bool start_drainer, unsigned period_ms) : fd_(fd) {
    for (std::size_t i = 0; i < kSlots; ++i) slots_[i].seq.store(i, std::memory_order_relaxed);
    if (start_drainer) thread_ = std::thread([this, period_ms] { run(period_ms); });
}

StderrDiag::~StderrDiag() {
    if (thread_.joinable()) {
        {
            std::lock_guard<std::mutex> lk(stop_mu_);
            stop_ = true;
        }
        stop_cv_.notify_all();
        thread_.join();
    }
    drain();
}

bool StderrDiag::line(const char* text) noexcept {
    std::size_t pos = head_.load(std::memory_order_relaxed);
    Slot* s = nullptr;
    for (;;) {
        s = &slots_[pos & (kSlots - 1)];
        const std::size_t seq = s->seq.load(std::memory_order_acquire);
        const auto diff = static_cast<std::ptrdiff_t>(seq - pos);
        if (diff == 0) {
            if (head_.compare_exchange_weak(pos, pos + 1, std::memory_order_relaxed)) break;
        } else if (diff < 0) {
            dropped_.fetch_add(1, std::memory_order_relaxed);  // full
            return false;
        } else {
            pos = head_.load(std::memory_order_relaxed);
        }
    }
    const char* t = text ? text : "";
    const std::size_t n = ::strnlen(t, kLineMax);
    if (n < kLineMax) {
        std::memcpy(s->text, t, n + 1);
    } else {
        std::memcpy(s->text, t, kLineMax - 4);
        std::memcpy(s->text + kLineMax - 4, "...", 4);
    }
    s->seq.store(pos + 1, std::memory_order_release);
    return true;
}

std::size_t StderrDiag::drain() {
    std::lock_guard<std::mutex> lk(drain_mu_);
    std::size_t count = 0;
    char buf[kLineMax + 1];
    auto put = [this](const char* p, std::size_t n) {
        while (n > 0) {
            const ssize_t w = ::write(fd_, p, n);
            if (w < 0 && errno == EINTR) continue;
            if (w <= 0) return;  // EAGAIN on a non-blocking fd, or a closed fd: give up on this line
            p += w;
            n -= static_cast<std::size_t>(w);
        }
    };
    for (;;) {
        Slot& s = slots_[tail_ & (kSlots - 1)];
        if (s.seq.load(std::memory_order_acquire) != tail_ + 1) break;  // empty (or being written)
        const std::size_t n = ::strnlen(s.text, kLineMax - 1);
        std::memcpy(buf, s.text, n);
        buf[n] = '\n';
        s.seq.store(tail_ + kSlots, std::memory_order_release);
        ++tail_;
        put(buf, n + 1);
        ++count;
    }
    written_.fetch_add(count, std::memory_order_relaxed);
    const std::uint64_t d = dropped_.load(std::memory_order_relaxed);
    if (d != reported_dropped_) {
        const int n = std::snprintf(buf, sizeof buf, "camtrack: diag: %llu lines dropped (ring of %zu full)\n",
                                    static_cast<unsigned long long>(d - reported_dropped_), kSlots);
        if (n > 0) put(buf, static_cast<std::size_t>(n) < sizeof buf ? static_cast<std::size_t>(n) : sizeof buf - 1);
        reported_dropped_ = d;
    }
    return count;
}

void StderrDiag::run(unsigned period_ms) {
    // Never real-time, never pinned, whatever the creating thread was.
    sched_param sp{};
    sp.sched_priority = 0;
    (void)pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);
    cpu_set_t all;
    CPU_ZERO(&all);
    for (int i = 0; i < CPU_SETSIZE; ++i) CPU_SET(static_cast<std::size_t>(i), &all);
    (void)pthread_setaffinity_np(pthread_self(), sizeof all, &all);
    std::unique_lock<std::mutex> lk(stop_mu_);
    while (!stop_) {
        stop_cv_.wait_for(lk, std::chrono::milliseconds(period_ms ? period_ms : 1), [this] { return stop_; });
        lk.unlock();
        drain();
        lk.lock();
    }
}

}  // namespace camtrack::platform
