// The JSON the programs write (nlohmann-json): the follower's run summary
// (platform_linux/run_summary.cpp) and the simulation summary of
// camtrack-simulate / camtrack-bus-sim (platform_linux/sim/recorder.cpp),
// parsed back.  Strings that need escaping (an interface name with a quote, a
// backslash and control characters) must come back exactly: the hand-written
// fprintf JSON before wrote the interface name raw and the file did not parse.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include <nlohmann/json.hpp>

#include "camtrack/follower.hpp"
#include "camtrack/hal/loopback.hpp"
#include "run_summary.hpp"
#include "sim/recorder.hpp"

using namespace camtrack;
using nlohmann::json;

namespace {

const std::string kAwkward = std::string("vcan\"0\\") + "\x01" + "\t\n" + "\x1f" + "end";

std::string slurp(const std::string& path) {
    std::ifstream f(path);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
}

std::string scratch(const char* name) {
    return std::string("/tmp/camtrack-json-test-") + std::to_string(::getpid()) + "-" + name;
}

std::vector<std::string> keys(const nlohmann::ordered_json& j) {
    // (nlohmann::json sorts its keys: the file order needs ordered_json)
    std::vector<std::string> k;
    for (const auto& kv : j.items()) k.push_back(kv.key());
    return k;
}

}  // namespace

TEST_CASE("run summary: an interface name with a quote, a backslash and control characters reads back exactly") {
    Follower fw;
    hal::LoopbackBus bus;
    platform::FollowerRunInfo info;
    info.iface = kAwkward;
    info.duration_s = 12.34567;
    info.missed_cycles = 3;
    info.log_dropped = 7;
    info.rt_fifo = true;
    const std::string path = scratch("summary.json");
    REQUIRE(platform::write_follower_json(path, fw, bus, info));
    const std::string text = slurp(path);
    std::remove(path.c_str());
    CHECK(text == platform::follower_json(fw, bus, info));
    const auto j = nlohmann::ordered_json::parse(text);  // throws (test fails) on invalid JSON
    CHECK(j.at("interface").get<std::string>() == kAwkward);
    CHECK(j.at("duration_s").get<double>() == 12.346);  // 3 decimals, as before
    CHECK(j.at("sched_fifo") == true);
    CHECK(j.at("memory_locked") == false);
    CHECK(j.at("missed_periods") == 3);
    CHECK(j.at("log_dropped") == 7);
    CHECK(j.at("final_state").get<std::string>() == to_string(fw.state()));
    CHECK(j.at("step_ns_p50").is_number_unsigned());  // whole nanoseconds, as %.0f wrote them
    CHECK(j.at("histogram_bin_lower_ns").size() == static_cast<std::size_t>(Histogram::kBins));
    CHECK(j.at("step_hist").size() == static_cast<std::size_t>(Histogram::kBins));
    const std::vector<std::string> first = {"interface",     "duration_s",    "sched_fifo", "memory_locked",
                                            "final_state",   "active_fault",  "last_fault", "fault_count",
                                            "acknowledges",  "state_changes", "cycles",     "deadline_overruns",
                                            "missed_periods"};
    const std::vector<std::string> all = keys(j);
    REQUIRE(all.size() > first.size());
    CHECK(std::vector<std::string>(all.begin(), all.begin() + static_cast<long>(first.size())) == first);
    CHECK(all.back() == "profile");  // no CiA 402: the profile is the last key, as before
}

TEST_CASE("run summary: a duration that is not finite is written as null, and the file still parses") {
    Follower fw;
    hal::LoopbackBus bus;
    platform::FollowerRunInfo info;
    info.iface = "vcan0";
    info.duration_s = std::numeric_limits<double>::quiet_NaN();
    const auto j = json::parse(platform::follower_json(fw, bus, info));
    CHECK(j.at("duration_s").is_null());
    info.duration_s = std::numeric_limits<double>::infinity();
    CHECK(json::parse(platform::follower_json(fw, bus, info)).at("duration_s").is_null());
}

TEST_CASE("simulation summary: string extras with quotes, backslashes and control characters read back exactly") {
    sim::Summary s;
    s.max_error_deg = 1.23456789;
    s.rms_error_deg = std::numeric_limits<double>::quiet_NaN();
    s.settle_time_s = -1;  // never settled
    s.final_error_deg = 0.5;
    s.max_joint_speed_ratio = 8.0;
    s.cycles = 4321;
    const nlohmann::ordered_json extra = {{"scenario", kAwkward},
                                          {"interface", "can\\1\"x\""},
                                          {"servo_tau_s", sim::json_number(0.0123456789)},
                                          {"leader_delay_s", sim::json_number(std::numeric_limits<double>::infinity())},
                                          {"syncs", std::uint64_t{18446744073709551615ull}},
                                          {"invariants_ok", true}};
    const std::string path = scratch("sim.json");
    REQUIRE(sim::Recorder::write_json(path, s, extra));
    const std::string text = slurp(path);
    std::remove(path.c_str());
    const auto j = nlohmann::ordered_json::parse(text);
    CHECK(j.at("scenario").get<std::string>() == kAwkward);
    CHECK(j.at("interface").get<std::string>() == "can\\1\"x\"");
    CHECK(j.at("max_error_deg").get<double>() == 1.23457);  // 6 significant digits, as %.6g
    CHECK(j.at("rms_error_deg").is_null());                 // NaN
    CHECK(j.at("settle_time_s").is_null());                 // never settled
    CHECK(j.at("final_error_deg").get<double>() == 0.5);
    CHECK(j.at("max_joint_speed_ratio").is_number_integer());  // %.6g wrote "8"
    CHECK(j.at("max_joint_speed_ratio") == 8);
    CHECK(j.at("cycles") == 4321);
    CHECK(j.at("servo_tau_s").get<double>() == 0.0123457);
    CHECK(j.at("leader_delay_s").is_null());  // infinity
    CHECK(j.at("syncs").get<std::uint64_t>() == 18446744073709551615ull);
    CHECK(j.at("invariants_ok") == true);
    const std::vector<std::string> want = {
        "max_error_deg",   "rms_error_deg",         "settle_time_s",  "settle_threshold_deg",
        "final_error_deg", "max_joint_speed_ratio", "cycles",         "scenario",
        "interface",       "servo_tau_s",           "leader_delay_s", "syncs",
        "invariants_ok"};
    CHECK(keys(j) == want);
}

TEST_CASE("simulation summary: json_number keeps 6 significant digits and writes NaN and infinity as null") {
    CHECK(sim::json_number(3.14159265).get<double>() == 3.14159);
    CHECK(sim::json_number(-2.5e-7).get<double>() == -2.5e-7);
    CHECK(sim::json_number(1234567.0).get<double>() == 1234570.0);
    CHECK(sim::json_number(2000.0).is_number_integer());
    CHECK(sim::json_number(-1.0) == -1);
    CHECK(sim::json_number(std::nan("")).is_null());
    CHECK(sim::json_number(-std::numeric_limits<double>::infinity()).is_null());
    CHECK(sim::json_number(0.004).dump() == "0.004");
}

// A name that is not valid UTF-8 (an interface or scenario name is only bytes):
// the byte becomes U+FFFD and the file still parses.  The old writers copied
// the byte into the file, which no JSON parser then reads.
TEST_CASE("a name that is not valid UTF-8 is written with U+FFFD, and the file parses") {
    const std::string bad = std::string("can") + "\xff" + "0";
    const std::string replaced = std::string("can") + "\xef\xbf\xbd" + "0";
    Follower fw;
    hal::LoopbackBus bus;
    platform::FollowerRunInfo info;
    info.iface = bad;
    CHECK(json::parse(platform::follower_json(fw, bus, info)).at("interface").get<std::string>() == replaced);
    const std::string path = scratch("utf8.json");
    REQUIRE(sim::Recorder::write_json(path, sim::Summary{}, {{"scenario", "approach"}, {"interface", bad}}));
    const std::string text = slurp(path);
    std::remove(path.c_str());
    const auto j = json::parse(text);
    CHECK(j.at("interface").get<std::string>() == replaced);
    CHECK(j.at("scenario").get<std::string>() == "approach");
}
