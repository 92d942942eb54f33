// camtrack-socketcan-selftest: SocketCanBus and the RT runtime on a real kernel
// with a vcan interface (the emulated board, see board_socketcan_test.sh).
//
// Two (three) SocketCanBus instances on one vcan interface exchange frames;
// error frames are injected with camtrack-can-inject; the interface is taken
// down, brought up, deleted and re-created with ip(8).  The checks are Catch2
// test cases (tags [open] [io] [timestamps] [filters] [alloc] [overflow]
// [errors] [clock] [link] [rt], and [root] for those that need root), run in
// the order they are declared: they share two buses and change the interface.
// Prints one PASS/FAIL/SKIP line per test case, Catch2's report of each failed
// check, "info:" lines with the measured numbers, and finally
// "selftest: N passed, M failed, K skipped" (test cases).  Exit status 0 if
// nothing failed.  Without root (or with --no-link) the ip(8) and clock-step
// test cases are skipped, with --no-rt the [rt] ones.
//
// Catch2 2.13 (Debian 12) has no SKIP(): a test case that cannot run here is
// not run at all (the test spec handed to Catch2 leaves it out), listed as
// "SKIP: NAME -- REASON" before the run and counted as skipped, never as passed.
//
// This file: main(), the skips and the PASS/FAIL/SKIP lines.  The test cases:
// socketcan_selftest_checks.cpp; their helpers: socketcan_selftest.hpp.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

// Catch2 2.13 is header-only: its implementation is compiled here, without its main().
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include "rt_runtime.hpp"
#include "socketcan.hpp"
#include "socketcan_selftest.hpp"

using namespace camtrack;
using namespace camtrack::platform;
using namespace camtrack::selftest;

namespace {

std::string default_injector(const char* argv0) {
    char buf[4096];
    const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
    std::string self = n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string(argv0);
    const auto slash = self.rfind('/');
    const std::string dir = slash == std::string::npos ? "." : self.substr(0, slash);
    return dir + "/camtrack-can-inject";
}

// The description above Catch2's list of options (--help).
void print_description() {
    std::printf(
        "camtrack-socketcan-selftest: tests SocketCanBus and the RT runtime on a vcan interface (default vcan0):\n"
        "frame exchange and kernel timestamps, filters, WouldBlock, no allocation, RX overflow counting,\n"
        "injected error frames (camtrack-can-inject, default: next to this program), wall-clock steps, link\n"
        "down/up and delete/re-create (ip(8), needs root; the interface must be a vcan), SCHED_FIFO/mlockall\n"
        "and sleep_until.  Catch2 test cases with tags [open] [io] [timestamps] [filters] [alloc] [overflow]\n"
        "[errors] [clock] [link] [rt] [root]; a test spec selects some (e.g. '[filters]', '~[rt]'), but they\n"
        "share two buses and change the interface: run them in declaration order (the default).\n"
        "Prints PASS/FAIL/SKIP per test case (SKIP: not root, --no-link, --no-rt; never counted as passed)\n"
        "and 'selftest: N passed, M failed, K skipped'; exits 0 if nothing failed, 1 if something did,\n"
        "2 on bad usage.\n");
}

// Why a test case is not run here (nullptr: it runs).
const char* skip_reason(const Catch::TestCaseInfo& tc, bool root, bool no_link, bool no_rt) {
    const auto has = [&tc](const char* tag) {
        return std::find(tc.lcaseTags.begin(), tc.lcaseTags.end(), tag) != tc.lcaseTags.end();
    };
    if (no_rt && has("rt")) return "--no-rt";
    if (no_link && (has("link") || has("clock"))) return "--no-link";
    if (!root && has("root")) return "not root";
    return nullptr;
}

// "PASS: NAME" or "FAIL: NAME" after each test case, and the totals for the summary line.
Catch::Totals g_totals;
bool g_console = true;

struct SelftestListener : Catch::TestEventListenerBase {
    using TestEventListenerBase::TestEventListenerBase;
    void testCaseEnded(const Catch::TestCaseStats& s) override {
        const Catch::Counts& a = s.totals.assertions;
        if (g_console) {
            if (a.failed == 0)
                std::printf("PASS: %s\n", s.testInfo.name.c_str());
            else
                std::printf("FAIL: %s -- %zu of %zu checks failed\n", s.testInfo.name.c_str(), a.failed, a.total());
        }
        TestEventListenerBase::testCaseEnded(s);
    }
    void testRunEnded(const Catch::TestRunStats& s) override {
        g_totals = s.totals;
        TestEventListenerBase::testRunEnded(s);
    }
};

}  // namespace

CATCH_REGISTER_LISTENER(SelftestListener)

int main(int argc, char** argv) {
    std::setvbuf(stdout, nullptr, _IOLBF, 0);
    Catch::Session session;
    bool no_link = false, no_rt = false, version = false;
    int frames = g_frames;
    using Catch::clara::Opt;
    session.cli(session.cli() | Opt(g_if, "IFACE")["--can"]("the vcan interface (default vcan0)") |
                Opt(g_injector, "PATH")["--injector"]("camtrack-can-inject (default: next to this program)") |
                Opt(frames, "N")["--frames"]("frames exchanged in 'exchange and kernel timestamps' (default 200)") |
                Opt(no_link)["--no-link"]("skip the test cases that change the system: wall-clock steps, link "
                                          "down/up, delete/re-create ([clock], [link])") |
                Opt(no_rt)["--no-rt"]("skip the [rt] test cases (SCHED_FIFO, mlockall, sleep_until)") |
                Opt(g_verbose)["--verbose"]("the details of every check, passed ones too, and the shell commands") |
                Opt(version)["--version"]("print the version and exit"));
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "-h" || a == "--help" || a == "-?") {
            print_description();
            break;
        }
    }
    // No colour codes in the board's console log (the guest's stdout is its serial console, a
    // tty) unless asked for (--use-colour yes).
    session.configData().useColour = Catch::UseColour::No;
    if (session.applyCommandLine(argc, argv) != 0) return 2;  // Catch2 said what is wrong
    Catch::ConfigData data = session.configData();
    if (data.showHelp || data.libIdentify) return 0;
    if (version) {
        std::printf("camtrack-socketcan-selftest %s\n", CAMTRACK_VERSION);
        return 0;
    }
    if (data.listTests || data.listTestNamesOnly || data.listTags || data.listReporters) {
        session.run();  // (Catch2 2.13 returns the number of test cases listed)
        return 0;
    }
    g_frames = std::max(1, frames);
    if (g_verbose) data.showSuccessfulTests = true;
    g_console = data.reporterName == "console";
    if (g_injector.empty()) g_injector = default_injector(argv[0]);
    const bool root = geteuid() == 0;

    // The test cases the test spec selects (all but hidden ones without a spec), less those that
    // cannot run here: the spec handed to Catch2 then names the remaining ones (the names hold
    // none of the test spec's special characters).
    std::vector<std::string> run, skipped;
    const Catch::TestSpec& spec = session.config().testSpec();
    for (const Catch::TestCase& tc : Catch::getAllTestCasesSorted(session.config())) {
        if (tc.name.find_first_of("[],*~\"\\") != std::string::npos) {  // checked on every run
            std::fprintf(stderr, "camtrack-socketcan-selftest: test case name '%s' cannot be named in a test spec\n",
                         tc.name.c_str());
            return 1;
        }
        if (spec.hasFilters() ? !spec.matches(tc) : tc.isHidden()) continue;
        if (const char* why = skip_reason(tc, root, no_link, no_rt))
            skipped.push_back(tc.name + " -- " + why);
        else
            run.push_back(tc.name);
    }
    if (!skipped.empty()) {
        std::string names;
        for (const std::string& n : run) names += (names.empty() ? "" : ",") + n;
        data.testsOrTags = {names};
    }
    session.useConfigData(data);

    info("interface %s, injector %s, %s", g_if.c_str(), g_injector.c_str(), root ? "root" : "not root");
    for (const std::string& s : skipped) std::printf("SKIP: %s\n", s.c_str());
    const int rc = run.empty() ? 0 : session.run();
    if (g_buses.ok) {
        const SocketCanBus& a = g_buses.a;
        const hal::BusCounters k = a.counters();
        info(
            "A counters: rx %u tx %u rx_overflow %u tx_would_block %u error_frames %u bus_off %u error_passive %u down "
            "%u; probes %u reopened %u offset samples %u (steps %u)",
            k.rx_frames, k.tx_frames, k.rx_overflow, k.tx_would_block, k.error_frames, k.bus_off, k.error_passive,
            k.down, a.stats().probes, a.stats().reopened, a.stats().offset_samples, a.stats().offset_steps);
    }
    const Catch::Counts& t = g_totals.testCases;
    const Catch::Counts& c = g_totals.assertions;
    std::printf("selftest: %zu passed, %zu failed, %zu skipped (test cases; checks: %zu passed, %zu failed)\n",
                t.passed, t.failed, skipped.size(), c.passed, c.failed);
    return rc == 0 && t.failed == 0 ? 0 : 1;
}
