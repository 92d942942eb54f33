// camtrack-socketcan-selftest's shared state and helpers: the options main()
// sets (socketcan_selftest.cpp), the named check SELFTEST_CHECK, and what the
// test cases (socketcan_selftest_checks.cpp) use to drive a vcan interface;
// defined in socketcan_selftest_support.cpp.
#pragma once

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "rt_runtime.hpp"
#include "socketcan.hpp"

namespace camtrack::selftest {

// Allocation counter (to check that send/receive allocate nothing).  Catch2
// allocates too (for every assertion and message): the counter is read only
// right before and right after the code under test, with no Catch2 macro in
// between (test case "no heap allocation in send() and receive()").
// (socketcan_selftest_alloc.cpp: every global operator new counts)
unsigned long alloc_count();

// The options (main() sets them from the command line)
extern bool g_verbose;
extern std::string g_if;
extern std::string g_injector;
extern int g_frames;

std::string strf(const char* format, ...) __attribute__((format(printf, 1, 2)));
std::string msg(const char* name, const std::string& detail);

// One named check: one Catch2 assertion that passes or fails with the check's
// name, and the measured details (DETAIL, a std::string, evaluated after COND)
// when it fails or with --verbose.  A failed check does not end the test case.
#define SELFTEST_CHECK(cond, name, detail)             \
    do {                                               \
        const bool selftest_ok_ = (cond);              \
        const std::string selftest_detail_ = (detail); \
        if (!selftest_ok_)                             \
            FAIL_CHECK(msg(name, selftest_detail_));   \
        else if (g_verbose)                            \
            SUCCEED(msg(name, selftest_detail_));      \
        else                                           \
            SUCCEED(name);                             \
    } while (false)

void info(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::uint64_t now();
void sleep_ms(unsigned ms);
// Runs a shell command (shown with --verbose): its exit status, -1 if not run, 128 if killed
int sh(const std::string& cmd);
// camtrack-can-inject on the interface
int inject(const char* type, const char* extra = "");
hal::CanFrame frame(std::uint32_t id, std::uint8_t len, std::uint8_t seed);
bool same(const hal::CanFrame& a, const hal::CanFrame& b);
// receive() until Ok or the timeout; waits in poll() between tries.
hal::IoResult recv_wait(platform::SocketCanBus& bus, hal::CanFrame& out, unsigned timeout_ms = 1000);
// Read everything pending (also processes error frames); returns data frames read.
int drain(platform::SocketCanBus& bus, unsigned settle_ms = 5);
// Call receive() until the state is `want` (error frames are processed there).
bool wait_state(platform::SocketCanBus& bus, hal::BusState want, unsigned timeout_ms = 1000);
// Call send()/receive() until the bus reports `want` again (while Down only every
// probe_every-th call probes).  Returns the number of calls, or -1.
int calls_until_state(platform::SocketCanBus& bus, hal::BusState want, bool use_send, unsigned max_calls = 2000);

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
bool raw_send(std::uint32_t can_id, std::uint8_t len);
bool open_bus(platform::SocketCanBus& bus, const platform::CanFilter* f, std::size_t n,
              const platform::SocketCanOptions& o = {});

// The two buses most test cases share, opened by the first test case that needs
// them: a has the controller's filters, b is a monitor that receives everything.
struct SharedBuses {
    platform::SocketCanBus a, b;
    bool tried = false, ok = false;
};
extern SharedBuses g_buses;
SharedBuses& shared_buses();

// SCHED_FIFO 80 on CPU 1 (0 on one CPU) with mlockall, as the follower's RT thread.
platform::RtStatus apply_test_rt(int& cpu);
void back_to_sched_other();

}  // namespace camtrack::selftest
