// camtrack-socketcan-selftest: SocketCanBus and the RT runtime on a real kernel
// with a vcan interface (the emulated board, see board_socketcan_test.sh).
//
// Two (three) SocketCanBus instances on one vcan interface exchange frames;
// error frames are injected with camtrack-can-inject; the interface is taken
// down, brought up, deleted and re-created with ip(8).  Prints PASS/FAIL/SKIP
// per check, "info:" lines with the measured numbers, and finally
// "selftest: N passed, M failed, K skipped".  Exit status 0 if nothing failed.
// Without root (or with --no-link) the ip(8) and clock-step checks are skipped.
#include <getopt.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <new>
#include <string>
#include <vector>

#include "rt_runtime.hpp"
#include "socketcan.hpp"

using namespace camtrack;
using namespace camtrack::platform;
using hal::BusState;
using hal::CanFrame;
using hal::IoResult;

// ---------------------------------------------------------------------------
// Allocation counter (to check that send/receive allocate nothing).
static std::atomic<unsigned long> g_allocs{0};
void* operator new(std::size_t n) {
    g_allocs.fetch_add(1, std::memory_order_relaxed);
    if (void* p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace {

int g_pass = 0, g_fail = 0, g_skip = 0;
bool g_verbose = false;
std::string g_if = "vcan0";
std::string g_injector;

void check(bool ok, const char* name, const char* fmt = nullptr, ...) __attribute__((format(printf, 3, 4)));
void check(bool ok, const char* name, const char* fmt, ...) {
    std::printf("%s: %s", ok ? "PASS" : "FAIL", name);
    if (fmt != nullptr && (!ok || g_verbose)) {
        std::printf(" -- ");
        va_list ap;
        va_start(ap, fmt);
        std::vprintf(fmt, ap);
        va_end(ap);
    }
    std::printf("\n");
    std::fflush(stdout);
    (ok ? g_pass : g_fail)++;
}

void skip(const char* name, const char* why) {
    std::printf("SKIP: %s -- %s\n", name, why);
    ++g_skip;
}

void info(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
void info(const char* fmt, ...) {
    std::printf("info: ");
    va_list ap;
    va_start(ap, fmt);
    std::vprintf(fmt, ap);
    va_end(ap);
    std::printf("\n");
    std::fflush(stdout);
}

std::uint64_t now() { return MonotonicClock::now(); }

void sleep_ms(unsigned ms) {
    MonotonicClock c;
    c.sleep_until(now() + ms * 1'000'000ull);
}

int sh(const std::string& cmd) {
    if (g_verbose) info("$ %s", cmd.c_str());
    const int st = std::system(cmd.c_str());
    if (st == -1) return -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}

int inject(const char* type, const char* extra = "") {
    return sh(g_injector + " --can " + g_if + " --type " + type + " --quiet " + extra);
}

CanFrame frame(std::uint32_t id, std::uint8_t len, std::uint8_t seed) {
    CanFrame f;
    f.id = id;
    f.len = len;
    for (std::uint8_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(seed + 17 * i);
    return f;
}

bool same(const CanFrame& a, const CanFrame& b) {
    return a.id == b.id && a.len == b.len && std::memcmp(a.data, b.data, 8) == 0;
}

// receive() until Ok or the timeout; waits in poll() between tries.
IoResult recv_wait(SocketCanBus& bus, CanFrame& out, unsigned timeout_ms = 1000) {
    const std::uint64_t end = now() + timeout_ms * 1'000'000ull;
    for (;;) {
        const IoResult r = bus.receive(out);
        if (r != IoResult::WouldBlock) return r;
        const std::uint64_t t = now();
        if (t >= end) return r;
        pollfd p{bus.fd(), POLLIN, 0};
        poll(&p, 1, static_cast<int>(std::min<std::uint64_t>((end - t) / 1'000'000ull + 1, 10)));
    }
}

// Read everything pending (also processes error frames); returns data frames read.
int drain(SocketCanBus& bus, unsigned settle_ms = 5) {
    int n = 0;
    CanFrame f;
    for (;;) {
        const IoResult r = recv_wait(bus, f, settle_ms);
        if (r != IoResult::Ok) break;
        ++n;
    }
    return n;
}

// Call receive() until the state is `want` (error frames are processed there).
bool wait_state(SocketCanBus& bus, BusState want, unsigned timeout_ms = 1000) {
    const std::uint64_t end = now() + timeout_ms * 1'000'000ull;
    CanFrame f;
    while (now() < end) {
        bus.receive(f);
        if (bus.state() == want) return true;
        pollfd p{bus.fd(), POLLIN, 0};
        poll(&p, 1, 2);
    }
    return bus.state() == want;
}

// Call send()/receive() until the bus reports `want` again (while Down only every
// probe_every-th call probes).  Returns the number of calls, or -1.
int calls_until_state(SocketCanBus& bus, BusState want, bool use_send, unsigned max_calls = 2000) {
    CanFrame f = frame(0x3F0, 1, 0);
    for (unsigned i = 1; i <= max_calls; ++i) {
        if (use_send)
            bus.send(f);
        else
            bus.receive(f);
        if (bus.state() == want) return static_cast<int>(i);
        if (i % 16 == 0) sleep_ms(1);
    }
    return -1;
}

struct Stats {
    std::vector<double> v;
    void add(double x) { v.push_back(x); }
    double pct(double p) {
        if (v.empty()) return 0;
        std::sort(v.begin(), v.end());
        return v[static_cast<std::size_t>(p * static_cast<double>(v.size() - 1))];
    }
    double max() { return v.empty() ? 0 : *std::max_element(v.begin(), v.end()); }
};

// A raw frame, for what hal::CanFrame cannot express (extended, remote).
bool raw_send(std::uint32_t can_id, std::uint8_t len) {
    const int fd = socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) return false;
    ifreq ifr{};
    std::strncpy(ifr.ifr_name, g_if.c_str(), IFNAMSIZ - 1);
    bool ok = false;
    if (ioctl(fd, SIOCGIFINDEX, &ifr) == 0) {
        sockaddr_can a{};
        a.can_family = AF_CAN;
        a.can_ifindex = ifr.ifr_ifindex;
        can_frame f{};
        f.can_id = can_id;
        f.len = len;
        ok = bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 && write(fd, &f, sizeof f) == sizeof f;
    }
    close(fd);
    return ok;
}

bool open_bus(SocketCanBus& bus, const CanFilter* f, std::size_t n, const SocketCanOptions& o = {}) {
    std::string err;
    const int r = SocketCanBus::open(g_if.c_str(), f, n, bus, err, o);
    if (r != 0) std::printf("      open %s: %d %s\n", g_if.c_str(), r, err.c_str());
    return r == 0;
}

// ---------------------------------------------------------------------------
void test_open_errors() {
    SocketCanBus b;
    std::string err;
    int r = SocketCanBus::open("nosuchcan0", filters::kController, 2, b, err);
    check(r == -ENODEV && err.find("no such network interface") != std::string::npos,
          "open: missing interface -> ENODEV, clear message", "r=%d '%s'", r, err.c_str());
    info("open(nosuchcan0): %s", err.c_str());
    r = SocketCanBus::open("lo", filters::kController, 2, b, err);
    check(r == -ENOTTY && err.find("not a CAN interface") != std::string::npos, "open: lo -> not a CAN interface",
          "r=%d '%s'", r, err.c_str());
    const CanFilter bad[] = {{0x900, 0x7FF}};
    r = SocketCanBus::open(g_if.c_str(), bad, 1, b, err);
    check(r == -EINVAL && err.find("filter 0") != std::string::npos, "open: invalid filter -> EINVAL naming it",
          "r=%d '%s'", r, err.c_str());
    SocketCanOptions o;
    o.allow_down = true;
    r = SocketCanBus::open("nosuchcan0", nullptr, 0, b, err, o);
    check(r == 0 && b.state() == BusState::Down, "open: allow_down on a missing interface -> open, state Down",
          "r=%d '%s'", r, err.c_str());
}

void test_exchange(SocketCanBus& a, SocketCanBus& b, int nframes) {
    drain(a);
    drain(b);
    Stats pre, post;
    int bad_data = 0, outside = 0, lost = 0;
    for (int i = 0; i < nframes; ++i) {
        const CanFrame f = frame(0x181u + static_cast<std::uint32_t>(i % 6), 6, static_cast<std::uint8_t>(i));
        const std::uint64_t t0 = now();
        if (b.send(f) != IoResult::Ok) {
            ++lost;
            continue;
        }
        CanFrame g;
        g.data[7] = 0xEE;  // must come back zeroed (len 6)
        const IoResult r = recv_wait(a, g, 1000);
        const std::uint64_t t1 = now();
        if (r != IoResult::Ok) {
            ++lost;
            continue;
        }
        if (!same(f, g)) ++bad_data;
        if (g.timestamp_ns < t0 || g.timestamp_ns > t1) ++outside;
        pre.add(static_cast<double>(static_cast<std::int64_t>(g.timestamp_ns - t0)) / 1000.0);
        post.add(static_cast<double>(static_cast<std::int64_t>(t1 - g.timestamp_ns)) / 1000.0);
    }
    check(lost == 0 && bad_data == 0, "exchange: frames sent by one bus arrive intact at the other",
          "%d lost, %d corrupted of %d", lost, bad_data, nframes);
    check(outside == 0, "timestamps: every kernel stamp lies between send() and receive()'s return (CLOCK_MONOTONIC)",
          "%d of %d outside", outside, nframes);
    info(
        "timestamps over %d frames: send() -> kernel stamp median %.1f us, p99 %.1f us, max %.1f us; "
        "stamp -> receive() return median %.1f us, max %.1f us; offset window %llu ns, realtime-monotonic %lld ns",
        nframes, pre.pct(0.5), pre.pct(0.99), pre.max(), post.pct(0.5), post.max(),
        static_cast<unsigned long long>(a.stats().offset_window_ns),
        static_cast<long long>(a.stats().realtime_minus_monotonic_ns));

    // The stamp is the kernel's, not the time receive() ran: read 30 ms late.
    const CanFrame f = frame(0x200, 8, 99);
    const std::uint64_t t0 = now();
    b.send(f);
    const std::uint64_t t_sent = now();
    sleep_ms(30);
    CanFrame g;
    const IoResult r = a.receive(g);
    const std::uint64_t t1 = now();
    check(r == IoResult::Ok && same(f, g) && g.timestamp_ns >= t0 && g.timestamp_ns <= t_sent + 2'000'000ull &&
              t1 - g.timestamp_ns >= 29'000'000ull,
          "timestamps: a frame read 30 ms late keeps its arrival time", "r=%s stamp-send %.1f us, read-stamp %.1f us",
          to_string(r), static_cast<double>(g.timestamp_ns - t0) / 1e3, static_cast<double>(t1 - g.timestamp_ns) / 1e3);

    // The other direction: the controller's CMD frame reaches the monitor (filter kAll).
    const CanFrame c = frame(0x100, 8, 7);
    CanFrame h;
    check(a.send(c) == IoResult::Ok && recv_wait(b, h) == IoResult::Ok && same(c, h),
          "exchange: the other direction (0x100)");
}

void test_filters(SocketCanBus& a, SocketCanBus& b) {
    drain(a);
    drain(b);
    const std::uint32_t pass[] = {0x180, 0x181, 0x182, 0x183, 0x184, 0x185, 0x186, 0x187, 0x200, 0x201};
    const std::uint32_t drop[] = {0x000, 0x080, 0x100, 0x101, 0x17F, 0x188, 0x1FF, 0x202, 0x300, 0x301, 0x381, 0x7FF};
    std::vector<std::uint32_t> sent_pass;
    bool ok_send = true;
    std::uint8_t seed = 0;
    for (std::uint32_t id : drop) ok_send &= b.send(frame(id, 2, seed++)) == IoResult::Ok;
    for (std::uint32_t id : pass) {
        ok_send &= b.send(frame(id, 2, seed++)) == IoResult::Ok;
        sent_pass.push_back(id);
        ok_send &= b.send(frame(drop[seed % 12], 2, seed)) == IoResult::Ok;  // interleave a dropped one
        ++seed;
    }
    // Extended and remote frames with ids inside the windows must not pass either.
    const bool raw_ok = raw_send(0x181u | CAN_EFF_FLAG, 2) && raw_send(0x181u | CAN_RTR_FLAG, 0) &&
                        raw_send(0x200u | CAN_EFF_FLAG | CAN_RTR_FLAG, 0) && raw_send(0x00000181u | CAN_EFF_FLAG, 8);
    const CanFrame marker = frame(0x186, 6, 0xAB);
    ok_send &= b.send(marker) == IoResult::Ok;
    std::vector<std::uint32_t> got;
    CanFrame g;
    while (recv_wait(a, g, 500) == IoResult::Ok) {
        if (same(g, marker)) break;
        got.push_back(g.id);
    }
    std::string gs;
    for (auto id : got) {
        char t[8];
        std::snprintf(t, sizeof t, "%03X ", id);
        gs += t;
    }
    check(ok_send && raw_ok, "filters: test frames sent (incl. raw extended/remote ones)");
    check(got == sent_pass,
          "filters: controller windows pass 0x180..0x187 and 0x200..0x201, drop the rest, extended and remote",
          "received: %s", gs.c_str());
    check(a.stats().rx_skipped == 0, "filters: the kernel dropped extended/remote frames (none reached user space)",
          "%u skipped", a.stats().rx_skipped);
}

void test_would_block(SocketCanBus& a) {
    drain(a);
    CanFrame g = frame(0x555, 3, 1);
    const CanFrame before = g;
    const IoResult r = a.receive(g);
    check(r == IoResult::WouldBlock && same(g, before) && g.timestamp_ns == before.timestamp_ns,
          "receive: empty queue -> WouldBlock at once, frame untouched", "r=%s", to_string(r));
    const std::uint64_t t0 = now();
    int wb = 0;
    for (int i = 0; i < 1000; ++i) wb += a.receive(g) == IoResult::WouldBlock;
    info("receive() on an empty queue: %.2f us per call (1000 calls, %d WouldBlock)",
         static_cast<double>(now() - t0) / 1000.0 / 1e3, wb);
}

void test_no_alloc(SocketCanBus& a, SocketCanBus& b) {
    drain(a);
    drain(b);
    CanFrame g;
    const unsigned long before = g_allocs.load();
    int ok = 0;
    for (int i = 0; i < 500; ++i) {
        ok += b.send(frame(0x183, 6, static_cast<std::uint8_t>(i))) == IoResult::Ok;
        while (a.receive(g) == IoResult::Ok) {
        }
        a.send(frame(0x101, 8, static_cast<std::uint8_t>(i)));
        while (b.receive(g) == IoResult::Ok) {
        }
    }
    (void)a.state();
    (void)a.counters();
    const unsigned long after = g_allocs.load();
    check(after == before && ok == 500, "no heap allocation in 2000 send()/receive() calls", "%lu allocations",
          after - before);
    drain(a);
    drain(b);
}

void test_overflow(SocketCanBus& b) {
    SocketCanBus c;
    SocketCanOptions o;
    o.rcvbuf_bytes = 1;  // the kernel's minimum
    const CanFilter f[] = {{0x3A0, 0x7FF}};
    if (!open_bus(c, f, 1, o)) {
        check(false, "overflow: open the small-buffer receiver");
        return;
    }
    const int n = 300;
    int sent = 0, wb = 0;
    for (int i = 0; i < n; ++i) {
        const IoResult r = b.send(frame(0x3A0, 8, static_cast<std::uint8_t>(i)));
        sent += r == IoResult::Ok;
        wb += r == IoResult::WouldBlock;
    }
    sleep_ms(5);
    int got = drain(c);
    const std::uint32_t ovf_before_marker = c.counters().rx_overflow;
    // Drops are reported with the next frame queued after them: send a marker.
    CanFrame m;
    const bool marker = b.send(frame(0x3A0, 1, 0xFF)) == IoResult::Ok && recv_wait(c, m) == IoResult::Ok;
    got += marker ? 1 : 0;
    const std::uint32_t ovf = c.counters().rx_overflow;
    check(ovf > 0 && static_cast<int>(ovf) + got == sent + 1,
          "overflow: a receiver that does not drain counts every dropped frame (SO_RXQ_OVFL)",
          "sent %d (+1 marker), received %d, rx_overflow %u", sent, got, ovf);
    info(
        "overflow: SO_RCVBUF %d bytes; %d frames sent (%d WouldBlock), %d received, %u counted as dropped "
        "(%u known before the marker frame); received + dropped = %d",
        c.stats().rcvbuf_bytes, sent, wb, got, ovf, ovf_before_marker, got + static_cast<int>(ovf));
}

void test_error_frames(SocketCanBus& a, SocketCanBus& b) {
    if (access(g_injector.c_str(), X_OK) != 0) {
        check(false, "error frames: injector present", "%s not executable", g_injector.c_str());
        return;
    }
    drain(a);
    drain(b);
    const hal::BusCounters a0 = a.counters(), b0 = b.counters();
    const int v = sh(g_injector + " --can " + g_if + " --type warning --verify --quiet");
    check(v == 0, "error frames: the kernel accepts an error frame from user space and loops it back (--verify)",
          "exit %d", v);
    check(wait_state(a, BusState::ErrorWarning), "error frames: injected warning -> ErrorWarning", "state %s",
          to_string(a.state()));
    check(inject("passive") == 0 && wait_state(a, BusState::ErrorPassive) &&
              a.counters().error_passive == a0.error_passive + 1,
          "error frames: injected passive -> ErrorPassive (counted)", "state %s, error_passive %u",
          to_string(a.state()), a.counters().error_passive);
    check(a.stats().tx_error_counter == 128, "error frames: CAN_ERR_CNT error counters read (TX 128)", "tx %u",
          a.stats().tx_error_counter);
    const std::uint32_t to0 = a.stats().tx_timeout;
    check(
        inject("tx-timeout") == 0 && (drain(a), a.stats().tx_timeout == to0 + 1) && a.state() == BusState::ErrorPassive,
        "error frames: TX timeout counted, state unchanged", "tx_timeout %u, state %s", a.stats().tx_timeout,
        to_string(a.state()));
    check(inject("active") == 0 && wait_state(a, BusState::ErrorActive),
          "error frames: injected active (recovered) -> ErrorActive", "state %s", to_string(a.state()));
    check(inject("busoff") == 0 && wait_state(a, BusState::BusOff) && a.counters().bus_off == a0.bus_off + 1,
          "error frames: injected bus-off -> BusOff (counted)", "state %s, bus_off %u", to_string(a.state()),
          a.counters().bus_off);
    const std::uint32_t tx0 = a.counters().tx_frames;
    const IoResult s = a.send(frame(0x100, 8, 1));
    check(s == IoResult::BusOff && a.counters().tx_frames == tx0,
          "error frames: send() while BusOff -> BusOff, nothing sent", "send %s", to_string(s));
    CanFrame g;
    check(
        b.send(frame(0x182, 6, 3)) == IoResult::Ok && recv_wait(a, g) == IoResult::Ok && a.state() == BusState::BusOff,
        "error frames: receive() still works during BusOff (so the restart frame is seen)");
    check(inject("restarted") == 0 && wait_state(a, BusState::ErrorActive) && a.stats().restarted >= 1,
          "error frames: injected restarted -> ErrorActive", "state %s", to_string(a.state()));
    check(a.send(frame(0x100, 8, 2)) == IoResult::Ok, "error frames: send() works again after the restart");
    const std::uint32_t ov0 = a.counters().rx_overflow;
    check(inject("rx-overflow") == 0 && (drain(a), a.counters().rx_overflow == ov0 + 1) &&
              a.state() == BusState::ErrorActive,
          "error frames: controller RX overflow counted in rx_overflow", "rx_overflow %u", a.counters().rx_overflow);
    check(inject("passive", "--count 3") == 0 && wait_state(a, BusState::ErrorPassive) &&
              a.counters().error_passive == a0.error_passive + 2,
          "error frames: repeated passive frames count one transition", "error_passive %u", a.counters().error_passive);
    inject("active");
    wait_state(a, BusState::ErrorActive);
    drain(a);
    drain(b);
    const std::uint32_t na = a.counters().error_frames - a0.error_frames,
                        nb = b.counters().error_frames - b0.error_frames;
    check(na == 11 && nb == 11 && a.counters().rx_frames - a0.rx_frames == 1,
          "error frames: every socket with the error filter sees each one; none is returned as data",
          "A saw %u, B saw %u error frames (11 injected); A data frames %u", na, nb,
          a.counters().rx_frames - a0.rx_frames);
    check(b.state() == BusState::ErrorActive, "error frames: B followed to ErrorActive", "B %s", to_string(b.state()));

    // A bus without the error filter ignores them.
    SocketCanBus q;
    SocketCanOptions o;
    o.error_mask = 0;
    if (open_bus(q, filters::kAll, 1, o)) {
        inject("busoff");
        drain(q);
        check(q.state() == BusState::ErrorActive && q.counters().error_frames == 0,
              "error frames: error_mask 0 -> not received", "state %s", to_string(q.state()));
    }
    inject("restarted");
    wait_state(a, BusState::ErrorActive);
    wait_state(b, BusState::ErrorActive);
}

void test_clock_step(SocketCanBus& a, SocketCanBus& b) {
    // r re-samples only every 60 s, so only the per-frame check can see the step;
    // a uses the default 100 ms refresh (either path may see it first).
    SocketCanBus r;
    SocketCanOptions o;
    o.offset_refresh_ns = 60'000'000'000ull;
    if (!open_bus(r, filters::kController, 2, o)) {
        check(false, "timestamps: open the long-refresh receiver");
        return;
    }
    drain(a);
    drain(b);
    bool all_ok = true;
    std::string detail;
    for (int step_s : {+5, -5}) {
        CanFrame g;
        b.send(frame(0x200, 8, 1));  // warm: a fresh sample on both receivers
        recv_wait(a, g);
        recv_wait(r, g);
        timespec rt{};
        clock_gettime(CLOCK_REALTIME, &rt);
        rt.tv_sec += step_s;
        if (clock_settime(CLOCK_REALTIME, &rt) != 0) {
            check(false, "timestamps: wall-clock step", "clock_settime: %s", std::strerror(errno));
            return;
        }
        const std::uint32_t sa = a.stats().offset_steps, sr = r.stats().offset_steps;
        const CanFrame f = frame(0x201, 8, 5);
        const std::uint64_t t0 = now();
        b.send(f);
        CanFrame ga, gr;
        const IoResult ra = recv_wait(a, ga), rr = recv_wait(r, gr);
        const std::uint64_t t1 = now();
        const bool ok = ra == IoResult::Ok && rr == IoResult::Ok && ga.timestamp_ns >= t0 && ga.timestamp_ns <= t1 &&
                        gr.timestamp_ns >= t0 && gr.timestamp_ns <= t1 && a.stats().offset_steps == sa + 1 &&
                        r.stats().offset_steps == sr + 1;
        all_ok &= ok;
        char b2[200];
        std::snprintf(b2, sizeof b2,
                      "step %+d s: stamp-send %.1f us / %.1f us (default / 60 s refresh), steps seen +%u / +%u; ",
                      step_s, static_cast<double>(static_cast<std::int64_t>(ga.timestamp_ns - t0)) / 1e3,
                      static_cast<double>(static_cast<std::int64_t>(gr.timestamp_ns - t0)) / 1e3,
                      a.stats().offset_steps - sa, r.stats().offset_steps - sr);
        detail += b2;
    }
    check(all_ok, "timestamps: a wall-clock step (+5 s, -5 s) is detected at the next frame; stamps stay right", "%s",
          detail.c_str());
    info("clock step: %s", detail.c_str());
}

void test_link(SocketCanBus& a, SocketCanBus& b) {
    drain(a);
    drain(b);
    const hal::BusCounters a0 = a.counters(), b0 = b.counters();
    if (sh("ip link set " + g_if + " down") != 0) {
        check(false, "link: ip link set down");
        return;
    }
    const IoResult s = a.send(frame(0x100, 8, 1));
    CanFrame g;
    const IoResult r = b.receive(g);
    check(s == IoResult::Down && a.state() == BusState::Down && a.counters().down == a0.down + 1,
          "link down: send() -> Down (ENETDOWN), counted", "send %s, state %s", to_string(s), to_string(a.state()));
    check(r == IoResult::Down && b.state() == BusState::Down && b.counters().down == b0.down + 1,
          "link down: receive() -> Down (socket error ENETDOWN), counted", "receive %s, state %s", to_string(r),
          to_string(b.state()));
    int downs = 0;
    const std::uint32_t probes0 = a.stats().probes;
    for (int i = 0; i < 160; ++i) {
        downs += a.send(frame(0x100, 8, 1)) == IoResult::Down;
        downs += b.receive(g) == IoResult::Down;
    }
    check(downs == 320 && a.counters().down == a0.down + 1, "link down: stays Down while down, counted once",
          "%d of 320 Down", downs);
    info("link down: 160 send() calls made %u interface probes (probe_every %u)", a.stats().probes - probes0, 16u);

    std::string err;
    SocketCanBus d;
    const int ro = SocketCanBus::open(g_if.c_str(), filters::kAll, 1, d, err);
    check(ro == -ENETDOWN && err.find("interface is down") != std::string::npos,
          "open on a down interface -> ENETDOWN, clear message", "r=%d '%s'", ro, err.c_str());
    info("open(down %s): %s", g_if.c_str(), err.c_str());
    SocketCanOptions od;
    od.allow_down = true;
    SocketCanBus e;
    const int re = SocketCanBus::open(g_if.c_str(), filters::kAll, 1, e, err, od);
    check(re == 0 && e.state() == BusState::Down, "open with allow_down on a down interface -> state Down");

    sh("ip link set " + g_if + " up");
    const int ca = calls_until_state(a, BusState::ErrorActive, true);
    const int cb = calls_until_state(b, BusState::ErrorActive, false);
    const int ce = calls_until_state(e, BusState::ErrorActive, false);
    check(ca > 0 && cb > 0 && ce > 0, "link up: send()/receive() bring the state back to ErrorActive",
          "after %d / %d / %d calls", ca, cb, ce);
    info("link up: back to ErrorActive after %d send() calls (A), %d receive() calls (B), %d (allow_down bus)", ca, cb,
         ce);
    drain(a);
    drain(b);
    drain(e);
    CanFrame h;
    const CanFrame f1 = frame(0x101, 8, 4), f2 = frame(0x184, 6, 5);
    check(a.send(f1) == IoResult::Ok && recv_wait(b, h) == IoResult::Ok && same(f1, h) && b.send(f2) == IoResult::Ok &&
              recv_wait(a, h) == IoResult::Ok && same(f2, h),
          "link up: frames flow both ways again");
    drain(a);
    check(a.counters().down == a0.down + 1 && b.counters().down == b0.down + 1 && a.state() == BusState::ErrorActive,
          "link up: the stale socket error of the down event is not reported again", "A down %u, B down %u",
          a.counters().down - a0.down, b.counters().down - b0.down);
}

void test_recreate(SocketCanBus& a, SocketCanBus& b) {
    drain(a);
    drain(b);
    const hal::BusCounters a0 = a.counters(), b0 = b.counters();
    const int idx0 = a.ifindex();
    if (sh("ip link delete " + g_if) != 0) {
        check(false, "recreate: ip link delete");
        return;
    }
    CanFrame g;
    const IoResult s = a.send(frame(0x100, 8, 1));
    const IoResult r = b.receive(g);
    check(s == IoResult::Down && r == IoResult::Down && a.counters().down == a0.down + 1 &&
              b.counters().down == b0.down + 1,
          "interface deleted: send()/receive() -> Down", "send %s, receive %s", to_string(s), to_string(r));
    SocketCanOptions od;
    od.allow_down = true;
    SocketCanBus e;
    std::string err;
    const int re = SocketCanBus::open(g_if.c_str(), filters::kController, 2, e, err, od);
    check(re == 0 && e.state() == BusState::Down, "open with allow_down on a missing interface -> state Down",
          "r=%d %s", re, err.c_str());
    int downs = 0;
    for (int i = 0; i < 64; ++i)
        downs += (a.send(frame(0x100, 8, 1)) == IoResult::Down) + (b.receive(g) == IoResult::Down);
    check(downs == 128, "interface missing: stays Down", "%d of 128", downs);

    if (sh("ip link add dev " + g_if + " type vcan && ip link set " + g_if + " up") != 0) {
        check(false, "recreate: ip link add/up");
        return;
    }
    const int ca = calls_until_state(a, BusState::ErrorActive, true);
    const int cb = calls_until_state(b, BusState::ErrorActive, false);
    const int ce = calls_until_state(e, BusState::ErrorActive, false);
    check(ca > 0 && cb > 0 && ce > 0 && a.stats().reopened == 1 && b.stats().reopened == 1 && a.ifindex() != idx0,
          "interface re-created: the sockets are re-opened on the new ifindex, state ErrorActive",
          "calls %d/%d/%d, reopened %u/%u, ifindex %d -> %d", ca, cb, ce, a.stats().reopened, b.stats().reopened, idx0,
          a.ifindex());
    info("re-create: ifindex %d -> %d; back after %d send() / %d receive() calls", idx0, a.ifindex(), ca, cb);
    drain(a);
    drain(b);
    drain(e);
    // Filters and the error filter came along.
    CanFrame h;
    const bool sent = b.send(frame(0x300, 8, 1)) == IoResult::Ok && b.send(frame(0x185, 6, 2)) == IoResult::Ok;
    const IoResult r1 = recv_wait(a, h);
    const bool first_is_pass = r1 == IoResult::Ok && h.id == 0x185;
    CanFrame h2;
    const IoResult r2 = recv_wait(e, h2);
    check(sent && first_is_pass && r2 == IoResult::Ok && h2.id == 0x185,
          "re-opened socket keeps its filters (0x300 dropped, 0x185 passed)", "A got %s id %03X", to_string(r1), h.id);
    check(inject("busoff") == 0 && wait_state(a, BusState::BusOff) && inject("restarted") == 0 &&
              wait_state(a, BusState::ErrorActive),
          "re-opened socket keeps its error filter (bus-off, restarted)");
    wait_state(b, BusState::ErrorActive);
    wait_state(e, BusState::ErrorActive);
}

void test_rt() {
    const bool root = geteuid() == 0;
    RtOptions o;
    o.priority = 80;
    o.cpu = sysconf(_SC_NPROCESSORS_ONLN) > 1 ? 1 : 0;
    o.lock_memory = true;
    const RtStatus st = apply_rt(o);
    int pol = -1;
    sched_param sp{};
    pthread_getschedparam(pthread_self(), &pol, &sp);
    cpu_set_t set;
    CPU_ZERO(&set);
    pthread_getaffinity_np(pthread_self(), sizeof set, &set);
    long vmlck = -1;
    if (FILE* f = std::fopen("/proc/self/status", "r")) {
        char line[256];
        while (std::fgets(line, sizeof line, f))
            if (std::sscanf(line, "VmLck: %ld kB", &vmlck) == 1) break;
        std::fclose(f);
    }
    if (root) {
        check(st.fifo && pol == SCHED_FIFO && sp.sched_priority == 80, "rt: SCHED_FIFO 80 applied",
              "policy %d prio %d errno %d", pol, sp.sched_priority, st.fifo_errno);
        check(st.memory_locked && vmlck > 0, "rt: mlockall(MCL_CURRENT|MCL_FUTURE) applied", "VmLck %ld kB errno %d",
              vmlck, st.mlock_errno);
        check(st.affinity && CPU_COUNT(&set) == 1 && CPU_ISSET(static_cast<std::size_t>(o.cpu), &set),
              "rt: CPU affinity applied", "cpu %d", o.cpu);
    } else {
        skip("rt: SCHED_FIFO/mlockall/affinity", "not root");
    }
    info("rt: fifo %d (errno %d), locked %d (VmLck %ld kB), affinity cpu %d: %d, stack pre-faulted %zu bytes", st.fifo,
         st.fifo_errno, st.memory_locked, vmlck, o.cpu, st.affinity, st.stack_prefaulted);

    MonotonicClock clock;
    const int n = 500;
    const std::uint64_t period = 1'000'000;
    std::uint64_t t = clock.now_ns();
    int early = 0, over1ms = 0;
    Stats late;
    for (int i = 0; i < n; ++i) {
        t += period;
        const std::uint64_t w = clock.sleep_until(t);
        if (w < t) ++early;
        const std::uint64_t l = w - t;
        if (l > 1'000'000) ++over1ms;
        late.add(static_cast<double>(l) / 1e3);
        if (w > t + period) t = w;  // do not try to catch up after a stall
    }
    check(early == 0, "rt: sleep_until (TIMER_ABSTIME) never wakes before its deadline", "%d of %d early", early, n);
    info(
        "rt: sleep_until 1 ms period x %d at %s: lateness median %.0f us, p99 %.0f us, max %.0f us, %d wake-ups > 1 ms "
        "late (TCG)",
        n, st.fifo ? "SCHED_FIFO 80" : "SCHED_OTHER", late.pct(0.5), late.pct(0.99), late.max(), over1ms);

    // Back to normal for whatever follows.
    sp.sched_priority = 0;
    pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);
}

std::string default_injector(const char* argv0) {
    char buf[4096];
    const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
    std::string self = n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string(argv0);
    const auto slash = self.rfind('/');
    const std::string dir = slash == std::string::npos ? "." : self.substr(0, slash);
    return dir + "/camtrack-can-inject";
}

void usage(FILE* f) {
    std::fprintf(f,
                 "Usage: camtrack-socketcan-selftest [--can IFACE] [--injector PATH] [--frames N] [--no-link] "
                 "[--no-rt] [--verbose]\n"
                 "\n"
                 "Tests SocketCanBus and the RT runtime on a vcan interface (default vcan0): frame exchange and\n"
                 "kernel timestamps, filters, WouldBlock, no allocation, RX overflow counting, injected error\n"
                 "frames (camtrack-can-inject, default: next to this program), wall-clock steps, link down/up and\n"
                 "delete/re-create (ip(8), needs root; the interface must be a vcan), SCHED_FIFO/mlockall and\n"
                 "sleep_until.  Prints PASS/FAIL/SKIP lines and 'selftest: N passed, M failed, K skipped';\n"
                 "exits 0 if nothing failed.\n");
}

}  // namespace

int main(int argc, char** argv) {
    bool link = true, rt = true;
    int nframes = 200;
    static const option longopts[] = {{"can", required_argument, nullptr, 'c'},
                                      {"injector", required_argument, nullptr, 'i'},
                                      {"frames", required_argument, nullptr, 'n'},
                                      {"no-link", no_argument, nullptr, 'L'},
                                      {"no-rt", no_argument, nullptr, 'R'},
                                      {"verbose", no_argument, nullptr, 'v'},
                                      {"help", no_argument, nullptr, 'h'},
                                      {"version", no_argument, nullptr, 'V'},
                                      {nullptr, 0, nullptr, 0}};
    int c;
    while ((c = getopt_long(argc, argv, "hv", longopts, nullptr)) != -1) {
        switch (c) {
            case 'c': g_if = optarg; break;
            case 'i': g_injector = optarg; break;
            case 'n': nframes = std::max(1, std::atoi(optarg)); break;
            case 'L': link = false; break;
            case 'R': rt = false; break;
            case 'v': g_verbose = true; break;
            case 'h': usage(stdout); return 0;
            case 'V': std::printf("camtrack-socketcan-selftest %s\n", CAMTRACK_VERSION); return 0;
            default: usage(stderr); return 2;
        }
    }
    if (g_injector.empty()) g_injector = default_injector(argv[0]);
    const bool root = geteuid() == 0;
    std::setvbuf(stdout, nullptr, _IOLBF, 0);
    info("interface %s, injector %s, %s", g_if.c_str(), g_injector.c_str(), root ? "root" : "not root");

    test_open_errors();
    SocketCanBus a, b;  // a: the controller's filters; b: a monitor that receives everything
    if (!open_bus(a, filters::kController, 2) || !open_bus(b, filters::kAll, 1)) {
        check(false, "open two SocketCanBus instances on the interface");
    } else {
        check(a.state() == BusState::ErrorActive && b.state() == BusState::ErrorActive,
              "open: two buses, state ErrorActive");
        info("open: ifindex %d, SO_RCVBUF %d bytes, offset sample window %llu ns", a.ifindex(), a.stats().rcvbuf_bytes,
             static_cast<unsigned long long>(a.stats().offset_window_ns));
        test_exchange(a, b, nframes);
        test_filters(a, b);
        test_would_block(a);
        test_no_alloc(a, b);
        test_overflow(b);
        test_error_frames(a, b);
        if (link && root) {
            test_clock_step(a, b);
            test_link(a, b);
            test_recreate(a, b);
        } else {
            skip("clock step, link down/up, delete/re-create", link ? "not root" : "--no-link");
        }
        const hal::BusCounters k = a.counters();
        info(
            "A counters: rx %u tx %u rx_overflow %u tx_would_block %u error_frames %u bus_off %u error_passive %u down "
            "%u; "
            "probes %u reopened %u offset samples %u (steps %u)",
            k.rx_frames, k.tx_frames, k.rx_overflow, k.tx_would_block, k.error_frames, k.bus_off, k.error_passive,
            k.down, a.stats().probes, a.stats().reopened, a.stats().offset_samples, a.stats().offset_steps);
    }
    if (rt)
        test_rt();
    else
        skip("rt", "--no-rt");
    std::printf("selftest: %d passed, %d failed, %d skipped\n", g_pass, g_fail, g_skip);
    return g_fail == 0 ? 0 : 1;
}
