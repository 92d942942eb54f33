// camtrack-socketcan-selftest's checks: the Catch2 test cases, in the order
// they run (declaration order; they share two buses and change the interface).
// The options, helpers and shared buses: socketcan_selftest.hpp; main(), the
// skips and the PASS/FAIL/SKIP lines: socketcan_selftest.cpp.
#include <linux/can.h>
#include <net/if.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "rt_runtime.hpp"
#include "socketcan.hpp"
#include "socketcan_selftest.hpp"

using namespace camtrack;
using namespace camtrack::platform;
using hal::BusState;
using hal::CanFrame;
using hal::IoResult;
using namespace camtrack::selftest;

// ---------------------------------------------------------------------------
// The test cases, in the order they run.
TEST_CASE("open: error cases (missing interface; not CAN; invalid filter; allow_down)", "[open]") {
    SocketCanBus b;
    std::string err;
    int r = SocketCanBus::open("nosuchcan0", filters::kController, 2, b, err);
    SELFTEST_CHECK(r == -ENODEV && err.find("no such network interface") != std::string::npos,
                   "open: missing interface -> ENODEV, clear message", strf("r=%d '%s'", r, err.c_str()));
    info("open(nosuchcan0): %s", err.c_str());
    r = SocketCanBus::open("lo", filters::kController, 2, b, err);
    SELFTEST_CHECK(r == -ENOTTY && err.find("not a CAN interface") != std::string::npos,
                   "open: lo -> not a CAN interface", strf("r=%d '%s'", r, err.c_str()));
    const CanFilter bad[] = {{0x900, 0x7FF}};
    r = SocketCanBus::open(g_if.c_str(), bad, 1, b, err);
    SELFTEST_CHECK(r == -EINVAL && err.find("filter 0") != std::string::npos,
                   "open: invalid filter -> EINVAL naming it", strf("r=%d '%s'", r, err.c_str()));
    SocketCanOptions o;
    o.allow_down = true;
    r = SocketCanBus::open("nosuchcan0", nullptr, 0, b, err, o);
    SELFTEST_CHECK(r == 0 && b.state() == BusState::Down, "open: allow_down on a missing interface -> open, state Down",
                   strf("r=%d '%s'", r, err.c_str()));
}

TEST_CASE("open: two buses on the interface; state ErrorActive", "[open][io]") {
    SharedBuses& s = shared_buses();
    SELFTEST_CHECK(s.a.state() == BusState::ErrorActive && s.b.state() == BusState::ErrorActive,
                   "open: two buses, state ErrorActive", "");
    info("open: ifindex %d, SO_RCVBUF %d bytes, offset sample window %llu ns", s.a.ifindex(), s.a.stats().rcvbuf_bytes,
         static_cast<unsigned long long>(s.a.stats().offset_window_ns));
}

TEST_CASE("exchange and kernel timestamps", "[io][timestamps]") {
    SocketCanBus& a = shared_buses().a;
    SocketCanBus& b = shared_buses().b;
    const int nframes = g_frames;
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
    SELFTEST_CHECK(lost == 0 && bad_data == 0, "exchange: frames sent by one bus arrive intact at the other",
                   strf("%d lost, %d corrupted of %d", lost, bad_data, nframes));
    SELFTEST_CHECK(outside == 0,
                   "timestamps: every kernel stamp lies between send() and receive()'s return (CLOCK_MONOTONIC)",
                   strf("%d of %d outside", outside, nframes));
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
    SELFTEST_CHECK(
        r == IoResult::Ok && same(f, g) && g.timestamp_ns >= t0 && g.timestamp_ns <= t_sent + 2'000'000ull &&
            t1 - g.timestamp_ns >= 29'000'000ull,
        "timestamps: a frame read 30 ms late keeps its arrival time",
        strf("r=%s stamp-send %.1f us, read-stamp %.1f us", to_string(r),
             static_cast<double>(g.timestamp_ns - t0) / 1e3, static_cast<double>(t1 - g.timestamp_ns) / 1e3));

    // The other direction: the controller's CMD frame reaches the monitor (filter kAll).
    const CanFrame c = frame(0x100, 8, 7);
    CanFrame h;
    SELFTEST_CHECK(a.send(c) == IoResult::Ok && recv_wait(b, h) == IoResult::Ok && same(c, h),
                   "exchange: the other direction (0x100)", "");
}

TEST_CASE("filters: the controller's windows in the kernel", "[filters]") {
    SocketCanBus& a = shared_buses().a;
    SocketCanBus& b = shared_buses().b;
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
    SELFTEST_CHECK(ok_send && raw_ok, "filters: test frames sent (incl. raw extended/remote ones)", "");
    SELFTEST_CHECK(got == sent_pass,
                   "filters: controller windows pass 0x180..0x187 and 0x200..0x201, drop the rest, extended and remote",
                   strf("received: %s", gs.c_str()));
    SELFTEST_CHECK(a.stats().rx_skipped == 0,
                   "filters: the kernel dropped extended/remote frames (none reached user space)",
                   strf("%u skipped", a.stats().rx_skipped));
}

TEST_CASE("receive: WouldBlock on an empty queue", "[io]") {
    SocketCanBus& a = shared_buses().a;
    drain(a);
    CanFrame g = frame(0x555, 3, 1);
    const CanFrame before = g;
    const IoResult r = a.receive(g);
    SELFTEST_CHECK(r == IoResult::WouldBlock && same(g, before) && g.timestamp_ns == before.timestamp_ns,
                   "receive: empty queue -> WouldBlock at once, frame untouched", strf("r=%s", to_string(r)));
    const std::uint64_t t0 = now();
    int wb = 0;
    for (int i = 0; i < 1000; ++i) wb += a.receive(g) == IoResult::WouldBlock;
    info("receive() on an empty queue: %.2f us per call (1000 calls, %d WouldBlock)",
         static_cast<double>(now() - t0) / 1000.0 / 1e3, wb);
}

TEST_CASE("no heap allocation in send() and receive()", "[io][alloc]") {
    SocketCanBus& a = shared_buses().a;
    SocketCanBus& b = shared_buses().b;
    drain(a);
    drain(b);
    CanFrame g;
    const unsigned long before = selftest::alloc_count();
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
    const unsigned long after = selftest::alloc_count();
    SELFTEST_CHECK(after == before && ok == 500, "no heap allocation in 2000 send()/receive() calls",
                   strf("%lu allocations", after - before));
    drain(a);
    drain(b);
}

TEST_CASE("overflow: dropped frames counted (SO_RXQ_OVFL)", "[io][overflow]") {
    SocketCanBus& b = shared_buses().b;
    SocketCanBus c;
    SocketCanOptions o;
    o.rcvbuf_bytes = 1;  // the kernel's minimum
    const CanFilter f[] = {{0x3A0, 0x7FF}};
    if (!open_bus(c, f, 1, o)) {
        FAIL("overflow: open the small-buffer receiver");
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
    SELFTEST_CHECK(ovf > 0 && static_cast<int>(ovf) + got == sent + 1,
                   "overflow: a receiver that does not drain counts every dropped frame (SO_RXQ_OVFL)",
                   strf("sent %d (+1 marker), received %d, rx_overflow %u", sent, got, ovf));
    info(
        "overflow: SO_RCVBUF %d bytes; %d frames sent (%d WouldBlock), %d received, %u counted as dropped "
        "(%u known before the marker frame); received + dropped = %d",
        c.stats().rcvbuf_bytes, sent, wb, got, ovf, ovf_before_marker, got + static_cast<int>(ovf));
}

TEST_CASE("error frames: injected states; counters and the error filter", "[errors]") {
    SocketCanBus& a = shared_buses().a;
    SocketCanBus& b = shared_buses().b;
    if (access(g_injector.c_str(), X_OK) != 0) {
        FAIL(msg("error frames: injector present", strf("%s not executable", g_injector.c_str())));
    }
    drain(a);
    drain(b);
    const hal::BusCounters a0 = a.counters(), b0 = b.counters();
    const int v = sh(g_injector + " --can " + g_if + " --type warning --verify --quiet");
    SELFTEST_CHECK(v == 0,
                   "error frames: the kernel accepts an error frame from user space and loops it back (--verify)",
                   strf("exit %d", v));
    SELFTEST_CHECK(wait_state(a, BusState::ErrorWarning), "error frames: injected warning -> ErrorWarning",
                   strf("state %s", to_string(a.state())));
    SELFTEST_CHECK(inject("passive") == 0 && wait_state(a, BusState::ErrorPassive) &&
                       a.counters().error_passive == a0.error_passive + 1,
                   "error frames: injected passive -> ErrorPassive (counted)",
                   strf("state %s, error_passive %u", to_string(a.state()), a.counters().error_passive));
    SELFTEST_CHECK(a.stats().tx_error_counter == 128, "error frames: CAN_ERR_CNT error counters read (TX 128)",
                   strf("tx %u", a.stats().tx_error_counter));
    const std::uint32_t to0 = a.stats().tx_timeout;
    SELFTEST_CHECK(
        inject("tx-timeout") == 0 && (drain(a), a.stats().tx_timeout == to0 + 1) && a.state() == BusState::ErrorPassive,
        "error frames: TX timeout counted, state unchanged",
        strf("tx_timeout %u, state %s", a.stats().tx_timeout, to_string(a.state())));
    SELFTEST_CHECK(inject("active") == 0 && wait_state(a, BusState::ErrorActive),
                   "error frames: injected active (recovered) -> ErrorActive", strf("state %s", to_string(a.state())));
    SELFTEST_CHECK(inject("busoff") == 0 && wait_state(a, BusState::BusOff) && a.counters().bus_off == a0.bus_off + 1,
                   "error frames: injected bus-off -> BusOff (counted)",
                   strf("state %s, bus_off %u", to_string(a.state()), a.counters().bus_off));
    const std::uint32_t tx0 = a.counters().tx_frames;
    const IoResult s = a.send(frame(0x100, 8, 1));
    SELFTEST_CHECK(s == IoResult::BusOff && a.counters().tx_frames == tx0,
                   "error frames: send() while BusOff -> BusOff, nothing sent", strf("send %s", to_string(s)));
    CanFrame g;
    SELFTEST_CHECK(
        b.send(frame(0x182, 6, 3)) == IoResult::Ok && recv_wait(a, g) == IoResult::Ok && a.state() == BusState::BusOff,
        "error frames: receive() still works during BusOff (so the restart frame is seen)", "");
    SELFTEST_CHECK(inject("restarted") == 0 && wait_state(a, BusState::ErrorActive) && a.stats().restarted >= 1,
                   "error frames: injected restarted -> ErrorActive", strf("state %s", to_string(a.state())));
    SELFTEST_CHECK(a.send(frame(0x100, 8, 2)) == IoResult::Ok, "error frames: send() works again after the restart",
                   "");
    const std::uint32_t ov0 = a.counters().rx_overflow;
    SELFTEST_CHECK(inject("rx-overflow") == 0 && (drain(a), a.counters().rx_overflow == ov0 + 1) &&
                       a.state() == BusState::ErrorActive,
                   "error frames: controller RX overflow counted in rx_overflow",
                   strf("rx_overflow %u", a.counters().rx_overflow));
    SELFTEST_CHECK(inject("passive", "--count 3") == 0 && wait_state(a, BusState::ErrorPassive) &&
                       a.counters().error_passive == a0.error_passive + 2,
                   "error frames: repeated passive frames count one transition",
                   strf("error_passive %u", a.counters().error_passive));
    inject("active");
    wait_state(a, BusState::ErrorActive);
    drain(a);
    drain(b);
    const std::uint32_t na = a.counters().error_frames - a0.error_frames,
                        nb = b.counters().error_frames - b0.error_frames;
    SELFTEST_CHECK(na == 11 && nb == 11 && a.counters().rx_frames - a0.rx_frames == 1,
                   "error frames: every socket with the error filter sees each one; none is returned as data",
                   strf("A saw %u, B saw %u error frames (11 injected); A data frames %u", na, nb,
                        a.counters().rx_frames - a0.rx_frames));
    SELFTEST_CHECK(b.state() == BusState::ErrorActive, "error frames: B followed to ErrorActive",
                   strf("B %s", to_string(b.state())));

    // A bus without the error filter ignores them.
    SocketCanBus q;
    SocketCanOptions o;
    o.error_mask = 0;
    if (open_bus(q, filters::kAll, 1, o)) {
        inject("busoff");
        drain(q);
        SELFTEST_CHECK(q.state() == BusState::ErrorActive && q.counters().error_frames == 0,
                       "error frames: error_mask 0 -> not received", strf("state %s", to_string(q.state())));
    }
    inject("restarted");
    wait_state(a, BusState::ErrorActive);
    wait_state(b, BusState::ErrorActive);
}

TEST_CASE("timestamps: wall-clock steps", "[clock][timestamps][root]") {
    SocketCanBus& a = shared_buses().a;
    SocketCanBus& b = shared_buses().b;
    // r re-samples only every 60 s, so only the per-frame check can see the step;
    // a uses the default 100 ms refresh (either path may see it first).
    SocketCanBus r;
    SocketCanOptions o;
    o.offset_refresh_ns = 60'000'000'000ull;
    if (!open_bus(r, filters::kController, 2, o)) {
        FAIL("timestamps: open the long-refresh receiver");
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
            FAIL(msg("timestamps: wall-clock step", strf("clock_settime: %s", std::strerror(errno))));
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
    SELFTEST_CHECK(all_ok,
                   "timestamps: a wall-clock step (+5 s, -5 s) is detected at the next frame; stamps stay right",
                   strf("%s", detail.c_str()));
    info("clock step: %s", detail.c_str());
}

TEST_CASE("link: down and up", "[link][root]") {
    SocketCanBus& a = shared_buses().a;
    SocketCanBus& b = shared_buses().b;
    drain(a);
    drain(b);
    const hal::BusCounters a0 = a.counters(), b0 = b.counters();
    if (sh("ip link set " + g_if + " down") != 0) {
        FAIL("link: ip link set down");
    }
    const IoResult s = a.send(frame(0x100, 8, 1));
    CanFrame g;
    const IoResult r = b.receive(g);
    SELFTEST_CHECK(s == IoResult::Down && a.state() == BusState::Down && a.counters().down == a0.down + 1,
                   "link down: send() -> Down (ENETDOWN), counted",
                   strf("send %s, state %s", to_string(s), to_string(a.state())));
    SELFTEST_CHECK(r == IoResult::Down && b.state() == BusState::Down && b.counters().down == b0.down + 1,
                   "link down: receive() -> Down (socket error ENETDOWN), counted",
                   strf("receive %s, state %s", to_string(r), to_string(b.state())));
    int downs = 0;
    const std::uint32_t probes0 = a.stats().probes;
    for (int i = 0; i < 160; ++i) {
        downs += a.send(frame(0x100, 8, 1)) == IoResult::Down;
        downs += b.receive(g) == IoResult::Down;
    }
    SELFTEST_CHECK(downs == 320 && a.counters().down == a0.down + 1, "link down: stays Down while down, counted once",
                   strf("%d of 320 Down", downs));
    info("link down: 160 send() calls made %u interface probes (probe_every %u)", a.stats().probes - probes0, 16u);

    std::string err;
    SocketCanBus d;
    const int ro = SocketCanBus::open(g_if.c_str(), filters::kAll, 1, d, err);
    SELFTEST_CHECK(ro == -ENETDOWN && err.find("interface is down") != std::string::npos,
                   "open on a down interface -> ENETDOWN, clear message", strf("r=%d '%s'", ro, err.c_str()));
    info("open(down %s): %s", g_if.c_str(), err.c_str());
    SocketCanOptions od;
    od.allow_down = true;
    SocketCanBus e;
    const int re = SocketCanBus::open(g_if.c_str(), filters::kAll, 1, e, err, od);
    SELFTEST_CHECK(re == 0 && e.state() == BusState::Down, "open with allow_down on a down interface -> state Down",
                   "");

    sh("ip link set " + g_if + " up");
    const int ca = calls_until_state(a, BusState::ErrorActive, true);
    const int cb = calls_until_state(b, BusState::ErrorActive, false);
    const int ce = calls_until_state(e, BusState::ErrorActive, false);
    SELFTEST_CHECK(ca > 0 && cb > 0 && ce > 0, "link up: send()/receive() bring the state back to ErrorActive",
                   strf("after %d / %d / %d calls", ca, cb, ce));
    info("link up: back to ErrorActive after %d send() calls (A), %d receive() calls (B), %d (allow_down bus)", ca, cb,
         ce);
    drain(a);
    drain(b);
    drain(e);
    CanFrame h;
    const CanFrame f1 = frame(0x101, 8, 4), f2 = frame(0x184, 6, 5);
    SELFTEST_CHECK(a.send(f1) == IoResult::Ok && recv_wait(b, h) == IoResult::Ok && same(f1, h) &&
                       b.send(f2) == IoResult::Ok && recv_wait(a, h) == IoResult::Ok && same(f2, h),
                   "link up: frames flow both ways again", "");
    drain(a);
    SELFTEST_CHECK(
        a.counters().down == a0.down + 1 && b.counters().down == b0.down + 1 && a.state() == BusState::ErrorActive,
        "link up: the stale socket error of the down event is not reported again",
        strf("A down %u, B down %u", a.counters().down - a0.down, b.counters().down - b0.down));
}

TEST_CASE("link: interface deleted and re-created", "[link][root]") {
    SocketCanBus& a = shared_buses().a;
    SocketCanBus& b = shared_buses().b;
    drain(a);
    drain(b);
    const hal::BusCounters a0 = a.counters(), b0 = b.counters();
    const int idx0 = a.ifindex();
    if (sh("ip link delete " + g_if) != 0) {
        FAIL("recreate: ip link delete");
    }
    CanFrame g;
    const IoResult s = a.send(frame(0x100, 8, 1));
    const IoResult r = b.receive(g);
    SELFTEST_CHECK(s == IoResult::Down && r == IoResult::Down && a.counters().down == a0.down + 1 &&
                       b.counters().down == b0.down + 1,
                   "interface deleted: send()/receive() -> Down",
                   strf("send %s, receive %s", to_string(s), to_string(r)));
    SocketCanOptions od;
    od.allow_down = true;
    SocketCanBus e;
    std::string err;
    const int re = SocketCanBus::open(g_if.c_str(), filters::kController, 2, e, err, od);
    SELFTEST_CHECK(re == 0 && e.state() == BusState::Down, "open with allow_down on a missing interface -> state Down",
                   strf("r=%d %s", re, err.c_str()));
    int downs = 0;
    for (int i = 0; i < 64; ++i)
        downs += (a.send(frame(0x100, 8, 1)) == IoResult::Down) + (b.receive(g) == IoResult::Down);
    SELFTEST_CHECK(downs == 128, "interface missing: stays Down", strf("%d of 128", downs));

    if (sh("ip link add dev " + g_if + " type vcan && ip link set " + g_if + " up") != 0) {
        FAIL("recreate: ip link add/up");
    }
    const int ca = calls_until_state(a, BusState::ErrorActive, true);
    const int cb = calls_until_state(b, BusState::ErrorActive, false);
    const int ce = calls_until_state(e, BusState::ErrorActive, false);
    SELFTEST_CHECK(
        ca > 0 && cb > 0 && ce > 0 && a.stats().reopened == 1 && b.stats().reopened == 1 && a.ifindex() != idx0,
        "interface re-created: the sockets are re-opened on the new ifindex, state ErrorActive",
        strf("calls %d/%d/%d, reopened %u/%u, ifindex %d -> %d", ca, cb, ce, a.stats().reopened, b.stats().reopened,
             idx0, a.ifindex()));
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
    SELFTEST_CHECK(sent && first_is_pass && r2 == IoResult::Ok && h2.id == 0x185,
                   "re-opened socket keeps its filters (0x300 dropped, 0x185 passed)",
                   strf("A got %s id %03X", to_string(r1), h.id));
    SELFTEST_CHECK(inject("busoff") == 0 && wait_state(a, BusState::BusOff) && inject("restarted") == 0 &&
                       wait_state(a, BusState::ErrorActive),
                   "re-opened socket keeps its error filter (bus-off, restarted)", "");
    wait_state(b, BusState::ErrorActive);
    wait_state(e, BusState::ErrorActive);
}

TEST_CASE("rt: SCHED_FIFO 80; mlockall and CPU affinity", "[rt][root]") {
    int cpu = 0;
    const RtStatus st = apply_test_rt(cpu);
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
    back_to_sched_other();
    SELFTEST_CHECK(st.fifo && pol == SCHED_FIFO && sp.sched_priority == 80, "rt: SCHED_FIFO 80 applied",
                   strf("policy %d prio %d errno %d", pol, sp.sched_priority, st.fifo_errno));
    SELFTEST_CHECK(st.memory_locked && vmlck > 0, "rt: mlockall(MCL_CURRENT|MCL_FUTURE) applied",
                   strf("VmLck %ld kB errno %d", vmlck, st.mlock_errno));
    SELFTEST_CHECK(st.affinity && CPU_COUNT(&set) == 1 && CPU_ISSET(static_cast<std::size_t>(cpu), &set),
                   "rt: CPU affinity applied", strf("cpu %d", cpu));
    info("rt: fifo %d (errno %d), locked %d (VmLck %ld kB), affinity cpu %d: %d, stack pre-faulted %zu bytes", st.fifo,
         st.fifo_errno, st.memory_locked, vmlck, cpu, st.affinity, st.stack_prefaulted);
}

// As root at SCHED_FIFO 80 (applied again here), otherwise at SCHED_OTHER.
TEST_CASE("rt: sleep_until never wakes before its deadline", "[rt]") {
    int cpu = 0;
    const bool fifo = geteuid() == 0 && apply_test_rt(cpu).fifo;
    MonotonicClock clock;
    const int n = 500;
    const std::uint64_t period = 1'000'000;
    std::uint64_t t = clock.now_ns();
    int early = 0, over1ms = 0;
    Stats late;
    late.v.reserve(n);
    for (int i = 0; i < n; ++i) {
        t += period;
        const std::uint64_t w = clock.sleep_until(t);
        if (w < t) ++early;
        const std::uint64_t l = w - t;
        if (l > 1'000'000) ++over1ms;
        late.add(static_cast<double>(l) / 1e3);
        if (w > t + period) t = w;  // do not try to catch up after a stall
    }
    back_to_sched_other();  // back to normal for whatever follows
    SELFTEST_CHECK(early == 0, "rt: sleep_until (TIMER_ABSTIME) never wakes before its deadline",
                   strf("%d of %d early", early, n));
    info(
        "rt: sleep_until 1 ms period x %d at %s: lateness median %.0f us, p99 %.0f us, max %.0f us, %d wake-ups > 1 ms "
        "late (TCG)",
        n, fifo ? "SCHED_FIFO 80" : "SCHED_OTHER", late.pct(0.5), late.pct(0.99), late.max(), over1ms);
}
