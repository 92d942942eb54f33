// camtrack-socketcan-selftest: the definitions of socketcan_selftest.hpp (the
// options, the helpers the test cases use, the two shared buses).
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
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "socketcan_selftest.hpp"

using namespace camtrack;
using namespace camtrack::platform;
using hal::BusState;
using hal::CanFrame;
using hal::IoResult;

namespace camtrack::selftest {

bool g_verbose = false;
std::string g_if = "vcan0";
std::string g_injector;
int g_frames = 200;

std::string strf(const char* format, ...) {
    va_list ap;
    va_start(ap, format);
    char buf[512];
    const int n = std::vsnprintf(buf, sizeof buf, format, ap);
    va_end(ap);
    if (n < 0) return "(format error)";
    if (static_cast<std::size_t>(n) < sizeof buf) return std::string(buf, static_cast<std::size_t>(n));
    std::string s(static_cast<std::size_t>(n) + 1, '\0');
    va_start(ap, format);
    std::vsnprintf(&s[0], s.size(), format, ap);
    va_end(ap);
    s.resize(static_cast<std::size_t>(n));
    return s;
}

std::string msg(const char* name, const std::string& detail) {
    return detail.empty() ? std::string(name) : std::string(name) + " -- " + detail;
}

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

int inject(const char* type, const char* extra) {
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

IoResult recv_wait(SocketCanBus& bus, CanFrame& out, unsigned timeout_ms) {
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

int drain(SocketCanBus& bus, unsigned settle_ms) {
    int n = 0;
    CanFrame f;
    for (;;) {
        const IoResult r = recv_wait(bus, f, settle_ms);
        if (r != IoResult::Ok) break;
        ++n;
    }
    return n;
}

bool wait_state(SocketCanBus& bus, BusState want, unsigned timeout_ms) {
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

int calls_until_state(SocketCanBus& bus, BusState want, bool use_send, unsigned max_calls) {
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

bool open_bus(SocketCanBus& bus, const CanFilter* f, std::size_t n, const SocketCanOptions& o) {
    std::string err;
    const int r = SocketCanBus::open(g_if.c_str(), f, n, bus, err, o);
    if (r != 0) std::printf("      open %s: %d %s\n", g_if.c_str(), r, err.c_str());
    return r == 0;
}

SharedBuses g_buses;

SharedBuses& shared_buses() {
    if (!g_buses.tried) {
        g_buses.tried = true;
        g_buses.ok = open_bus(g_buses.a, filters::kController, 2) && open_bus(g_buses.b, filters::kAll, 1);
    }
    if (!g_buses.ok) FAIL("open two SocketCanBus instances on " << g_if);
    return g_buses;
}

RtStatus apply_test_rt(int& cpu) {
    RtOptions o;
    o.priority = 80;
    o.cpu = sysconf(_SC_NPROCESSORS_ONLN) > 1 ? 1 : 0;
    o.lock_memory = true;
    cpu = o.cpu;
    return apply_rt(o);
}

void back_to_sched_other() {
    sched_param sp{};
    sp.sched_priority = 0;
    pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);
}

}  // namespace camtrack::selftest
