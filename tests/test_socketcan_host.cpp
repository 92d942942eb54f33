// Host tests of the Linux platform layer that need no CAN in the kernel:
// filter building, error-frame decoding and the bus-state mapping, the
// realtime -> monotonic timestamp conversion, SocketCanBus's behaviour when not
// open, the RT runtime's clock, notices and the non-blocking diagnostics ring.
// The SocketCAN I/O itself is tested on the board (camtrack-socketcan-selftest).
//
// Error-frame constants are written out with the names they have in
// <linux/can/error.h> (kept out of the tests on purpose: the values are the
// kernel ABI, so the test pins them independently of the header).
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <string>
#include <thread>
#include <vector>

#include "rt_runtime.hpp"
#include "socketcan.hpp"

using namespace camtrack;
using namespace camtrack::platform;
using hal::BusState;
using hal::IoResult;

namespace {

// <linux/can.h>
constexpr std::uint32_t CAN_EFF_FLAG = 0x80000000u, CAN_RTR_FLAG = 0x40000000u, CAN_ERR_FLAG = 0x20000000u;
// <linux/can/error.h>: classes in can_id
constexpr std::uint32_t TX_TIMEOUT = 0x001, LOSTARB = 0x002, CRTL = 0x004, PROT = 0x008, BUSOFF = 0x040,
                        BUSERROR = 0x080, RESTARTED = 0x100, CNT = 0x200;
// data[1] of CAN_ERR_CRTL
constexpr std::uint8_t RX_OVERFLOW = 0x01, TX_OVERFLOW = 0x02, RX_WARNING = 0x04, TX_WARNING = 0x08, RX_PASSIVE = 0x10,
                       TX_PASSIVE = 0x20, CRTL_ACTIVE = 0x40;

ErrorFrameEvent crtl(std::uint8_t d1) {
    const std::uint8_t d[8] = {0, d1, 0, 0, 0, 0, 0, 0};
    return decode_error_frame(CAN_ERR_FLAG | CRTL, d, 8);
}

std::int64_t ts_ns(clockid_t c) {
    timespec t{};
    clock_gettime(c, &t);
    return static_cast<std::int64_t>(t.tv_sec) * 1000000000LL + t.tv_nsec;
}

struct Collect : hal::DiagOut {
    std::vector<std::string> lines;
    bool line(const char* t) override {
        lines.emplace_back(t);
        return true;
    }
};

std::string read_all(int fd) {
    std::string s;
    char b[4096];
    for (;;) {
        const ssize_t n = read(fd, b, sizeof b);
        if (n <= 0) break;
        s.append(b, static_cast<std::size_t>(n));
    }
    return s;
}

}  // namespace

// ---------------------------------------------------------------------------
TEST_CASE("kernel filters: protocol windows get EFF|RTR in the mask", "[socketcan][filters]") {
    KernelFilter k[kMaxFilters];
    REQUIRE(build_kernel_filters(filters::kController, 2, k, kMaxFilters) == 2);
    CHECK(k[0].can_id == 0x180);
    CHECK(k[0].can_mask == 0xC00007F8u);  // docs/protocol.md gives this full mask
    CHECK(k[1].can_id == 0x200);
    CHECK(k[1].can_mask == (0x7FEu | CAN_EFF_FLAG | CAN_RTR_FLAG));

    REQUIRE(build_kernel_filters(filters::kDrive, 2, k, kMaxFilters) == 2);
    CHECK(k[0].can_id == 0x080);
    CHECK(k[0].can_mask == 0xC00007FFu);
    CHECK(k[1].can_mask == 0xC00007FEu);
    REQUIRE(build_kernel_filters(filters::kMonitor, 1, k, kMaxFilters) == 1);
    CHECK(k[0].can_id == 0x300);
    REQUIRE(build_kernel_filters(filters::kAll, 1, k, kMaxFilters) == 1);
    CHECK(k[0].can_id == 0);
    CHECK(k[0].can_mask == (CAN_EFF_FLAG | CAN_RTR_FLAG));  // standard data frames only
}

TEST_CASE("kernel filters: what passes (the kernel's rule, applied to the built entries)", "[socketcan][filters]") {
    KernelFilter k[kMaxFilters];
    REQUIRE(build_kernel_filters(filters::kController, 2, k, kMaxFilters) == 2);
    auto passes = [&](std::uint32_t can_id) {
        for (int i = 0; i < 2; ++i)
            if ((can_id & k[i].can_mask) == (k[i].can_id & k[i].can_mask)) return true;
        return false;
    };
    for (std::uint32_t id = 0x180; id <= 0x187; ++id) CHECK(passes(id));
    CHECK(passes(0x200));
    CHECK(passes(0x201));
    for (std::uint32_t id : {0x17Fu, 0x188u, 0x100u, 0x101u, 0x080u, 0x202u, 0x1FFu, 0x300u, 0x381u})
        CHECK_FALSE(passes(id));
    CHECK_FALSE(passes(0x181u | CAN_EFF_FLAG));  // extended frame with the same low bits
    CHECK_FALSE(passes(0x181u | CAN_RTR_FLAG));  // remote frame
    CHECK_FALSE(passes(0x200u | CAN_EFF_FLAG | CAN_RTR_FLAG));
}

TEST_CASE("kernel filters: invalid input is refused with the offending index", "[socketcan][filters]") {
    KernelFilter k[kMaxFilters];
    std::size_t bad = 99;
    const CanFilter big_id[] = {{0x100, 0x7FF}, {0x800, 0x7FF}};
    CHECK(build_kernel_filters(big_id, 2, k, kMaxFilters, &bad) == -1);
    CHECK(bad == 1);
    const CanFilter big_mask[] = {{0x100, 0xFFF}};
    CHECK(build_kernel_filters(big_mask, 1, k, kMaxFilters, &bad) == -1);
    CHECK(bad == 0);
    const CanFilter outside[] = {{0x181, 0x7F8}};  // meant 0x180/0x7F8?
    CHECK(build_kernel_filters(outside, 1, k, kMaxFilters, &bad) == -1);
    CHECK(bad == 0);
    const CanFilter flags[] = {{0x100 | CAN_EFF_FLAG, 0x7FF}};
    CHECK(build_kernel_filters(flags, 1, k, kMaxFilters, &bad) == -1);
    CHECK(build_kernel_filters(filters::kController, 2, k, 1, &bad) == -1);  // capacity
    CHECK(bad == 2);
    CHECK(build_kernel_filters(nullptr, 1, k, kMaxFilters, &bad) == -1);
    CHECK(build_kernel_filters(nullptr, 0, k, kMaxFilters, &bad) == 0);  // no filter: no data frames
}

// ---------------------------------------------------------------------------
TEST_CASE("error frames: decoding", "[socketcan][errors]") {
    const std::uint8_t z[8] = {};
    const ErrorFrameEvent b = decode_error_frame(CAN_ERR_FLAG | BUSOFF, z, 8);
    CHECK(b.bus_off);
    CHECK_FALSE(b.controller);
    CHECK(b.classes == BUSOFF);

    CHECK(crtl(TX_PASSIVE).level == ControllerLevel::Passive);
    CHECK(crtl(RX_PASSIVE).level == ControllerLevel::Passive);
    CHECK(crtl(TX_WARNING).level == ControllerLevel::Warning);
    CHECK(crtl(RX_WARNING).level == ControllerLevel::Warning);
    CHECK(crtl(RX_WARNING | TX_PASSIVE).level == ControllerLevel::Passive);  // the worse of the two
    CHECK(crtl(CRTL_ACTIVE).level == ControllerLevel::Active);
    CHECK(crtl(0).level == ControllerLevel::None);  // CAN_ERR_CRTL_UNSPEC
    const ErrorFrameEvent ov = crtl(RX_OVERFLOW);
    CHECK(ov.controller_rx_overflow);
    CHECK_FALSE(ov.controller_tx_overflow);
    CHECK(ov.level == ControllerLevel::None);
    CHECK(crtl(TX_OVERFLOW).controller_tx_overflow);

    const std::uint8_t cnt[8] = {0, TX_PASSIVE, 0, 0, 0, 0, 130, 7};
    const ErrorFrameEvent c = decode_error_frame(CAN_ERR_FLAG | CRTL | CNT, cnt, 8);
    CHECK(c.has_error_counts);
    CHECK(c.tx_errors == 130);
    CHECK(c.rx_errors == 7);
    CHECK_FALSE(decode_error_frame(CAN_ERR_FLAG | CRTL, cnt, 8).has_error_counts);

    const ErrorFrameEvent m =
        decode_error_frame(CAN_ERR_FLAG | TX_TIMEOUT | LOSTARB | PROT | BUSERROR | RESTARTED, z, 8);
    CHECK(m.tx_timeout);
    CHECK(m.lost_arbitration);
    CHECK(m.protocol);
    CHECK(m.bus_error);
    CHECK(m.restarted);
    CHECK_FALSE(m.bus_off);

    // Short payloads (user-space injected frames) read as zero-padded; null is fine with len 0.
    const std::uint8_t two[2] = {0, TX_WARNING};
    CHECK(decode_error_frame(CAN_ERR_FLAG | CRTL, two, 2).level == ControllerLevel::Warning);
    CHECK(decode_error_frame(CAN_ERR_FLAG | CRTL, nullptr, 0).level == ControllerLevel::None);
    CHECK(decode_error_frame(CAN_ERR_FLAG | CRTL | CNT, two, 2).tx_errors == 0);
}

TEST_CASE("error frames: bus-state mapping", "[socketcan][errors]") {
    const std::uint8_t z[8] = {};
    const auto busoff = decode_error_frame(CAN_ERR_FLAG | BUSOFF, z, 8);
    const auto restarted = decode_error_frame(CAN_ERR_FLAG | RESTARTED, z, 8);
    const auto passive = crtl(TX_PASSIVE), warning = crtl(TX_WARNING), active = crtl(CRTL_ACTIVE);
    const auto timeout = decode_error_frame(CAN_ERR_FLAG | TX_TIMEOUT, z, 8);
    const auto overflow = crtl(RX_OVERFLOW);

    for (BusState s : {BusState::ErrorActive, BusState::ErrorWarning, BusState::ErrorPassive, BusState::BusOff}) {
        CHECK(bus_state_after(s, busoff) == BusState::BusOff);
        CHECK(bus_state_after(s, restarted) == BusState::ErrorActive);
        CHECK(bus_state_after(s, passive) == BusState::ErrorPassive);
        CHECK(bus_state_after(s, warning) == BusState::ErrorWarning);
        CHECK(bus_state_after(s, active) == BusState::ErrorActive);
        CHECK(bus_state_after(s, timeout) == s);  // no state information
        CHECK(bus_state_after(s, overflow) == s);
    }
    // The kernel's can_change_state() reports a way down as well: passive -> warning.
    CHECK(bus_state_after(BusState::ErrorPassive, warning) == BusState::ErrorWarning);
    // Bus-off wins over anything else in the same frame.
    const auto both = decode_error_frame(CAN_ERR_FLAG | BUSOFF | RESTARTED | CRTL, z, 8);
    CHECK(bus_state_after(BusState::ErrorActive, both) == BusState::BusOff);
    // Down is left only by a working interface, never by an error frame.
    for (const auto& e : {busoff, restarted, passive, warning, active, timeout})
        CHECK(bus_state_after(BusState::Down, e) == BusState::Down);
    CHECK(std::string(to_string(BusState::ErrorPassive)) == "ErrorPassive");
    CHECK(std::string(to_string(IoResult::WouldBlock)) == "WouldBlock");
}

// ---------------------------------------------------------------------------
TEST_CASE("timestamps: realtime -> monotonic conversion", "[socketcan][time]") {
    const std::int64_t offset = 1'700'000'000'000'000'000LL;  // realtime - monotonic, ~2023
    const std::uint64_t now = 5'000'000'000ull;               // monotonic now: 5 s after boot
    CHECK(realtime_to_monotonic_ns(offset + 4'999'000'000LL, offset, now) == 4'999'000'000ull);
    CHECK(realtime_to_monotonic_ns(offset + 5'000'000'000LL, offset, now) == now);
    CHECK(realtime_to_monotonic_ns(offset + 6'000'000'000LL, offset, now) == now);  // future: clamped
    CHECK(realtime_to_monotonic_ns(offset - 1, offset, now) == 0);                  // before boot: 0
    CHECK(realtime_to_monotonic_ns(0, offset, now) == 0);
    CHECK(realtime_to_monotonic_ns(0, 0, 0) == 0);
    // A wall clock before the epoch (negative offset) still converts.
    CHECK(realtime_to_monotonic_ns(-1'000'000'000LL, -3'000'000'000LL, now) == 2'000'000'000ull);
}

TEST_CASE("timestamps: the sampled offset maps CLOCK_REALTIME onto CLOCK_MONOTONIC", "[socketcan][time]") {
    const ClockOffset o = sample_clock_offset(3);
    CHECK(o.window_ns < 10'000'000ull);  // 3 tries; even a loaded host gets one under 10 ms
    CHECK(o.sampled_at_ns > 0);
    const std::int64_t rt = ts_ns(CLOCK_REALTIME);
    const auto mono = static_cast<std::uint64_t>(ts_ns(CLOCK_MONOTONIC));
    const std::uint64_t conv = realtime_to_monotonic_ns(rt, o.realtime_minus_monotonic_ns, mono);
    CHECK(conv <= mono);
    CHECK(mono - conv < 5'000'000ull + o.window_ns);
    CHECK(MonotonicClock::now() >= mono);
}

// ---------------------------------------------------------------------------
TEST_CASE("SocketCanBus: closed bus and refused opens", "[socketcan]") {
    SocketCanBus bus;
    CHECK_FALSE(bus.is_open());
    CHECK(bus.state() == BusState::Down);
    hal::CanFrame f;
    f.id = 0x123;
    f.len = 2;
    CHECK(bus.send(f) == IoResult::Down);
    CHECK(bus.receive(f) == IoResult::Down);
    f.id = 0x800;
    CHECK(bus.send(f) == IoResult::Invalid);
    f.id = 0x7FF;
    f.len = 9;
    CHECK(bus.send(f) == IoResult::Invalid);
    CHECK(bus.counters().tx_frames == 0);

    std::string err;
    CHECK(SocketCanBus::open("", nullptr, 0, bus, err) == -EINVAL);
    CHECK(err.find("name") != std::string::npos);
    CHECK(SocketCanBus::open("a_very_long_interface_name", nullptr, 0, bus, err) == -EINVAL);
    const CanFilter bad[] = {{0x181, 0x7F8}};
    CHECK(SocketCanBus::open("vcan0", bad, 1, bus, err) == -EINVAL);
    CHECK(err.find("filter 0 (id 0x181, mask 0x7F8)") != std::string::npos);
    SocketCanOptions o;
    o.probe_every = 0;
    CHECK(SocketCanBus::open("vcan0", nullptr, 0, bus, err, o) == -EINVAL);

    // On this host the kernel may have no CAN at all (EAFNOSUPPORT), or no such
    // interface (ENODEV): either way a clear, negative answer naming the interface.
    const int r = SocketCanBus::open("nosuchcan7", filters::kController, 2, bus, err);
    CHECK(r < 0);
    CHECK(err.find("nosuchcan7") != std::string::npos);
    if (r == -EAFNOSUPPORT) CHECK(err.find("no CAN support") != std::string::npos);
    if (r == -ENODEV) CHECK(err.find("no such network interface") != std::string::npos);
    CHECK_FALSE(bus.is_open());
    INFO(err);
    SUCCEED(err);
}

// ---------------------------------------------------------------------------
TEST_CASE("MonotonicClock: sleep_until never wakes early", "[rt]") {
    MonotonicClock c;
    const std::uint64_t t0 = c.now_ns();
    CHECK(c.now_ns() >= t0);
    for (int i = 1; i <= 5; ++i) {
        const std::uint64_t deadline = t0 + static_cast<std::uint64_t>(i) * std::uint64_t{2'000'000};
        const std::uint64_t woke = c.sleep_until(deadline);
        CHECK(woke >= deadline);
        CHECK(woke - deadline < 200'000'000ull);  // generous on a shared host
    }
    const std::uint64_t past = c.now_ns() - 1'000'000ull;
    const std::uint64_t t1 = c.now_ns();
    const std::uint64_t r = c.sleep_until(past);  // already due: returns at once
    CHECK(r >= t1);
    CHECK(r - t1 < 50'000'000ull);
}

TEST_CASE("apply_rt: what may not be done is said once, and the rest carries on", "[rt]") {
    reset_rt_notices();
    Collect diag;
    RtOptions o;
    o.priority = 150;       // out of SCHED_FIFO's range
    o.cpu = 1000;           // no such CPU here
    o.lock_memory = false;  // not touching this test process
    o.stack_prefault_bytes = 64 * 1024;
    RtStatus st{};
    std::thread([&] { st = apply_rt(o, &diag); }).join();
    CHECK_FALSE(st.fifo);
    CHECK(st.fifo_errno == EINVAL);
    CHECK_FALSE(st.affinity);
    CHECK(st.affinity_errno == EINVAL);
    CHECK(st.stack_prefaulted == 64 * 1024);
    CHECK_FALSE(st.ok(o));
    REQUIRE(diag.lines.size() == 2);
    CHECK(diag.lines[0].find("camtrack: CPU affinity 1000 not possible (EINVAL") == 0);
    CHECK(diag.lines[1] == "camtrack: SCHED_FIFO 150 invalid (EINVAL; allowed 1..99); running SCHED_OTHER");
    std::thread([&] { st = apply_rt(o, &diag); }).join();
    CHECK(diag.lines.size() == 2);  // once per process

    // SCHED_FIFO 80 in a helper thread: either permitted (then nothing is said)
    // or refused with one EPERM line.
    reset_rt_notices();
    Collect d2;
    RtOptions p;
    p.priority = 80;
    p.lock_memory = false;
    p.stack_prefault_bytes = 0;
    std::thread([&] {
        st = apply_rt(p, &d2);
        if (st.fifo) {
            int pol = -1;
            sched_param sp{};
            pthread_getschedparam(pthread_self(), &pol, &sp);
            CHECK(pol == SCHED_FIFO);
            CHECK(sp.sched_priority == 80);
            sp.sched_priority = 0;
            pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);
        }
    }).join();
    if (st.fifo) {
        CHECK(d2.lines.empty());
    } else {
        REQUIRE(d2.lines.size() == 1);
        CHECK(d2.lines[0].find("camtrack: SCHED_FIFO 80 not permitted (EPERM; RLIMIT_RTPRIO ") == 0);
        CHECK(d2.lines[0].find("running SCHED_OTHER") != std::string::npos);
    }
    reset_rt_notices();
}

// ---------------------------------------------------------------------------
TEST_CASE("StderrDiag: fixed ring, drops counted, drained in order", "[rt][diag]") {
    int p[2];
    REQUIRE(pipe2(p, O_NONBLOCK | O_CLOEXEC) == 0);
    {
        StderrDiag d(p[1], /*start_drainer=*/false);
        for (std::size_t i = 0; i < StderrDiag::kSlots; ++i) CHECK(d.line(("line " + std::to_string(i)).c_str()));
        CHECK_FALSE(d.line("one too many"));
        CHECK_FALSE(d.line("two too many"));
        CHECK(d.dropped() == 2);
        CHECK(d.drain() == StderrDiag::kSlots);
        const std::string out = read_all(p[0]);
        CHECK(out.find("line 0\nline 1\n") == 0);
        CHECK(out.find("line 63\n") != std::string::npos);
        CHECK(out.find("too many") == std::string::npos);
        CHECK(out.find("camtrack: diag: 2 lines dropped") != std::string::npos);
        CHECK(d.drain() == 0);
        CHECK(read_all(p[0]).empty());  // the drop notice is given once

        // Room again after draining; a long line is cut and marked.
        const std::string long_line(500, 'x');
        CHECK(d.line(long_line.c_str()));
        CHECK(d.line(nullptr));
        CHECK(d.drain() == 2);
        const std::string cut = read_all(p[0]);
        CHECK(cut == std::string(StderrDiag::kLineMax - 4, 'x') + "...\n\n");
        CHECK(d.written() == StderrDiag::kSlots + 2);
        CHECK(d.line("left for the destructor"));
    }
    CHECK(read_all(p[0]) == "left for the destructor\n");
    close(p[0]);
    close(p[1]);
}

TEST_CASE("StderrDiag: the drain thread writes lines from several producers", "[rt][diag]") {
    int p[2];
    REQUIRE(pipe2(p, O_CLOEXEC) == 0);
    REQUIRE(fcntl(p[0], F_SETFL, O_NONBLOCK) == 0);
    std::string out;
    {
        StderrDiag d(p[1], /*start_drainer=*/true, /*period_ms=*/2);
        std::thread a([&] {
            for (int i = 0; i < 20; ++i) d.line("from a");
        });
        std::thread b([&] {
            for (int i = 0; i < 20; ++i) d.line("from b");
        });
        a.join();
        b.join();
        for (int i = 0; i < 500 && d.written() + d.dropped() < 40; ++i) usleep(2000);
        CHECK(d.written() + d.dropped() == 40);
        CHECK(d.dropped() == 0);  // 40 < 64 slots
    }
    out = read_all(p[0]);
    std::size_t na = 0, nb = 0;
    for (std::size_t pos = 0; (pos = out.find("from a\n", pos)) != std::string::npos; ++pos) ++na;
    for (std::size_t pos = 0; (pos = out.find("from b\n", pos)) != std::string::npos; ++pos) ++nb;
    CHECK(na == 20);
    CHECK(nb == 20);
    close(p[0]);
    close(p[1]);
}
