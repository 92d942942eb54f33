// Exit summaries of the follower (text and JSON).
#pragma once

#include <cstdio>
#include <string>

#include "camtrack/follower.hpp"

namespace camtrack::platform {

/// Upper edge (ns) of the bin holding quantile q of a histogram; 0 if empty.
double histogram_quantile_ns(const Histogram& h, double q);

struct FollowerRunInfo {
    std::uint64_t missed_cycles = 0;  ///< periods skipped because the loop fell behind by a whole cycle
    std::uint64_t log_dropped = 0;
    std::string iface;
    bool rt_fifo = false, rt_locked = false;
    double duration_s = 0;
    /// cia402: the drive bus's CANopen master (its phase, fault and counters are reported), else nullptr
    const canopen::Master* master = nullptr;
};

/// The JSON summary (nlohmann-json; strings escaped, NaN/inf as null), as written by write_follower_json.
std::string follower_json(const Follower& fw, const hal::CanBus& bus, const FollowerRunInfo& info);
void print_follower_summary(std::FILE* f, const Follower& fw, const hal::CanBus& bus, const FollowerRunInfo& info);
bool write_follower_json(const std::string& path, const Follower& fw, const hal::CanBus& bus,
                         const FollowerRunInfo& info);

}  // namespace camtrack::platform
