#include "run_summary.hpp"

#include <cmath>
#include <cstdlib>

#include <nlohmann/json.hpp>

namespace camtrack::platform {

double histogram_quantile_ns(const Histogram& h, double q) {
    std::uint64_t n = 0;
    for (int i = 0; i < Histogram::kBins; ++i) n += h.count[i];
    if (n == 0) return 0;
    const double target = q * static_cast<double>(n);
    std::uint64_t c = 0;
    for (int i = 0; i < Histogram::kBins; ++i) {
        c += h.count[i];
        if (static_cast<double>(c) >= target) return static_cast<double>(Histogram::upper_ns(i));
    }
    return static_cast<double>(Histogram::upper_ns(Histogram::kBins - 1));
}

namespace {
template <typename F>
void each_counter(const Follower& fw, const hal::CanBus& bus, F f) {
    const RejectCounters& r = fw.rejects();
    f("rejected_unknown_id", r.unknown_id);
    f("rejected_wrong_length", r.wrong_length);
    f("rejected_crc", r.crc_mismatch);
    f("rejected_counter_repeated", r.counter_repeated);
    f("counter_gaps_frames", r.counter_skipped);
    f("rejected_counter_window", r.counter_out_of_window);
    f("rejected_feedback_not_current", r.feedback_not_current);
    f("rejected_leader_time", r.leader_time);
    f("leader_outside_workspace_cycles", r.leader_outside_workspace);
    f("rejected_feedback_implausible", r.feedback_implausible);
    f("loop_stalls", fw.timing().stalls);
    f("view_stuck_samples", fw.timing().view_stuck_samples);
    f("rejected_out_of_range", r.out_of_range);
    f("rejected_leader_jump", r.leader_jump);
    f("leader_incomplete", r.leader_incomplete);
    f("leader_b_missing", r.leader_b_missing);
    f("drive_timeout_cycles", r.drive_timeouts);
    f("bus_error_events", r.bus_errors);
    f("rx_overflow", r.rx_overflow);
    f("tx_failed", r.tx_failed);
    f("own_frames_seen", r.not_for_us);
    f("operator_refused", r.operator_refused);
    f("operator_ignored", r.operator_ignored);
    const hal::BusCounters b = bus.counters();
    f("bus_rx_frames", b.rx_frames);
    f("bus_tx_frames", b.tx_frames);
    f("bus_off_events", b.bus_off);
    f("bus_passive_events", b.error_passive);
    f("bus_down_events", b.down);
}
}  // namespace

namespace {
/// v rounded to `decimals` decimal places, as the summary's printf formats wrote it
/// before (%.3f, %.6f): the same value, written by nlohmann-json in the shortest
/// form that reads back as it.  NaN and infinity stay as they are and become null.
double rounded(double v, int decimals) {
    if (!std::isfinite(v)) return v;
    char b[64];
    std::snprintf(b, sizeof b, "%.*f", decimals, v);
    return std::strtod(b, nullptr);
}
/// A histogram quantile (the upper edge of a bin, whole nanoseconds) as an integer.
std::uint64_t quantile_ns(const Histogram& h, double q) {
    return static_cast<std::uint64_t>(histogram_quantile_ns(h, q));
}
}  // namespace

namespace {
/// The CANopen master's phase, fault and counters, as the summaries report them.
nlohmann::ordered_json cia402_fields(const canopen::Master& m) {
    nlohmann::ordered_json j;
    char d[256];
    canopen::describe(m.fault(), d, sizeof d);
    j["cia402_phase"] = to_string(m.phase());
    j["cia402_bringup_s"] = rounded(static_cast<double>(m.bringup_ns()) * 1e-9, 6);
    j["cia402_fault"] = d;
    j["cia402_fault_kind"] = to_string(m.fault().kind);
    j["cia402_fault_node"] = static_cast<unsigned>(m.fault().node);
    j["cia402_sdo_transfers"] = m.counters().sdo_transfers;
    j["cia402_sdo_retries"] = m.counters().sdo_retries;
    j["cia402_mode_display_rereads"] = m.counters().mode_display_rereads;
    j["cia402_emcy"] = m.counters().emcy;
    j["cia402_last_emcy_node"] = static_cast<unsigned>(m.last_emcy().node);
    j["cia402_last_emcy_code"] = static_cast<unsigned>(m.last_emcy().error_code);
    j["cia402_last_emcy_register"] = static_cast<unsigned>(m.last_emcy().error_register);
    j["cia402_heartbeats"] = m.counters().heartbeats;
    j["cia402_bringups"] = m.counters().bringups;
    j["cia402_own_frames"] = m.counters().own_frames;
    j["cia402_tx_failed"] = m.counters().tx_failed;
    return j;
}
}  // namespace

void print_follower_summary(std::FILE* f, const Follower& fw, const hal::CanBus& bus, const FollowerRunInfo& info) {
    const TimingStats& t = fw.timing();
    std::fprintf(f, "camtrack-follower summary (%s, %.1f s, SCHED_FIFO %s, memory locked %s)\n", info.iface.c_str(),
                 info.duration_s, info.rt_fifo ? "yes" : "no", info.rt_locked ? "yes" : "no");
    std::fprintf(f, "  state %s, active fault: %s, faults %u, last fault: %s, acknowledges %u, state changes %u\n",
                 to_string(fw.state()), to_string(fw.fault()), fw.fault_count(), to_string(fw.last_fault()),
                 fw.acknowledges(), fw.state_changes());
    std::fprintf(f, "  cycles %llu, deadline overruns %u, missed periods %llu\n",
                 static_cast<unsigned long long>(t.cycles), t.overruns,
                 static_cast<unsigned long long>(info.missed_cycles));
    std::fprintf(f, "  step execution time: max %.1f us, p50 <= %.1f us, p99.9 <= %.1f us\n",
                 static_cast<double>(t.step_ns_hwm) * 1e-3, histogram_quantile_ns(t.step_hist, 0.5) * 1e-3,
                 histogram_quantile_ns(t.step_hist, 0.999) * 1e-3);
    std::fprintf(f, "  receive-to-send time: max %.1f us, p50 <= %.1f us, p99.9 <= %.1f us\n",
                 static_cast<double>(t.cycle_ns_hwm) * 1e-3, histogram_quantile_ns(t.cycle_hist, 0.5) * 1e-3,
                 histogram_quantile_ns(t.cycle_hist, 0.999) * 1e-3);
    std::fprintf(f, "  wake-up latency (cycle jitter): max %.1f us, p50 <= %.1f us, p99.9 <= %.1f us\n",
                 static_cast<double>(t.wake_late_ns_hwm) * 1e-3, histogram_quantile_ns(t.wake_hist, 0.5) * 1e-3,
                 histogram_quantile_ns(t.wake_hist, 0.999) * 1e-3);
    std::fprintf(
        f,
        "  cycle start to last frame sent (deadline budget %.3f ms): max %.1f us, p50 <= %.1f us, p99.9 <= %.1f us\n",
        fw.deadline_budget_s() * 1e3, static_cast<double>(t.send_late_ns_hwm) * 1e-3,
        histogram_quantile_ns(t.send_hist, 0.5) * 1e-3, histogram_quantile_ns(t.send_hist, 0.999) * 1e-3);
    std::fprintf(f, "  counters:");
    int n = 0;
    each_counter(fw, bus, [&](const char* k, std::uint64_t v) {
        std::fprintf(f, "%s %s=%llu", (n++ % 4 == 0) ? "\n   " : "", k, static_cast<unsigned long long>(v));
    });
    std::fprintf(f, "\n  log records dropped %llu\n", static_cast<unsigned long long>(info.log_dropped));
    if (info.master) {
        // the same fields as the JSON summary's, from one place
        std::fprintf(f, "  cia402:");
        int k = 0;
        const nlohmann::ordered_json fields = cia402_fields(*info.master);
        for (const auto& x : fields.items())
            std::fprintf(f, "%s %s=%s", (k++ % 3 == 0) ? "\n   " : "", x.key().c_str(), x.value().dump().c_str());
        std::fprintf(f, "\n");
    }
}

std::string follower_json(const Follower& fw, const hal::CanBus& bus, const FollowerRunInfo& info) {
    // Built once, after the run (never in the control cycle).  Key order is the
    // file's order (ordered_json), as before.  Doubles that are NaN or infinite
    // are written as null by nlohmann-json (duration_s, cia402_bringup_s: the
    // only floating-point fields; the quantiles are whole nanoseconds).
    nlohmann::ordered_json j;
    const TimingStats& t = fw.timing();
    j["interface"] = info.iface;
    j["duration_s"] = rounded(info.duration_s, 3);
    j["sched_fifo"] = info.rt_fifo;
    j["memory_locked"] = info.rt_locked;
    j["final_state"] = to_string(fw.state());
    j["active_fault"] = to_string(fw.fault());
    j["last_fault"] = to_string(fw.last_fault());
    j["fault_count"] = fw.fault_count();
    j["acknowledges"] = fw.acknowledges();
    j["state_changes"] = fw.state_changes();
    j["cycles"] = t.cycles;
    j["deadline_overruns"] = t.overruns;
    j["missed_periods"] = info.missed_cycles;
    j["step_ns_max"] = t.step_ns_hwm;
    j["step_ns_p50"] = quantile_ns(t.step_hist, 0.5);
    j["step_ns_p999"] = quantile_ns(t.step_hist, 0.999);
    j["cycle_ns_max"] = t.cycle_ns_hwm;
    j["cycle_ns_p50"] = quantile_ns(t.cycle_hist, 0.5);
    j["cycle_ns_p999"] = quantile_ns(t.cycle_hist, 0.999);
    j["wake_late_ns_max"] = t.wake_late_ns_hwm;
    j["wake_late_ns_p50"] = quantile_ns(t.wake_hist, 0.5);
    j["wake_late_ns_p999"] = quantile_ns(t.wake_hist, 0.999);
    j["deadline_budget_ns"] = static_cast<std::uint64_t>(std::llround(fw.deadline_budget_s() * 1e9));
    j["send_late_ns_max"] = t.send_late_ns_hwm;
    j["send_late_ns_p50"] = quantile_ns(t.send_hist, 0.5);
    j["send_late_ns_p999"] = quantile_ns(t.send_hist, 0.999);
    nlohmann::ordered_json lower = nlohmann::ordered_json::array();
    for (int i = 0; i < Histogram::kBins; ++i) lower.push_back(static_cast<std::uint64_t>(Histogram::lower_ns(i)));
    j["histogram_bin_lower_ns"] = std::move(lower);
    const struct {
        const char* name;
        const Histogram* h;
    } hs[] = {{"step_hist", &t.step_hist},
              {"cycle_hist", &t.cycle_hist},
              {"wake_late_hist", &t.wake_hist},
              {"send_late_hist", &t.send_hist}};
    for (const auto& x : hs) {
        nlohmann::ordered_json a = nlohmann::ordered_json::array();
        for (int i = 0; i < Histogram::kBins; ++i) a.push_back(x.h->count[i]);
        j[x.name] = std::move(a);
    }
    j["log_dropped"] = info.log_dropped;
    each_counter(fw, bus, [&](const char* k, std::uint64_t v) { j[k] = v; });
    j["profile"] = to_string(fw.config_profile());
    if (info.master) j.update(cia402_fields(*info.master));
    // strict UTF-8 would throw on an interface name that is not valid UTF-8:
    // replace such bytes with U+FFFD instead (the name is still recognisable)
    return j.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
}

bool write_follower_json(const std::string& path, const Follower& fw, const hal::CanBus& bus,
                         const FollowerRunInfo& info) {
    const std::string text = follower_json(fw, bus, info);
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (!f) return false;
    const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
    return std::fclose(f) == 0 && ok;
}

}  // namespace camtrack::platform
