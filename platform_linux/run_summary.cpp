#include "run_summary.hpp"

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
    std::fprintf(f, "  step execution time: max %.1f us, p50 <= %.1f us, p99.9 <= %.1f us\n", static_cast<double>(t.step_ns_hwm) * 1e-3,
                 histogram_quantile_ns(t.step_hist, 0.5) * 1e-3, histogram_quantile_ns(t.step_hist, 0.999) * 1e-3);
    std::fprintf(f, "  receive-to-send time: max %.1f us, p50 <= %.1f us, p99.9 <= %.1f us\n", static_cast<double>(t.cycle_ns_hwm) * 1e-3,
                 histogram_quantile_ns(t.cycle_hist, 0.5) * 1e-3, histogram_quantile_ns(t.cycle_hist, 0.999) * 1e-3);
    std::fprintf(f, "  wake-up latency (cycle jitter): max %.1f us, p50 <= %.1f us, p99.9 <= %.1f us\n",
                 static_cast<double>(t.wake_late_ns_hwm) * 1e-3, histogram_quantile_ns(t.wake_hist, 0.5) * 1e-3,
                 histogram_quantile_ns(t.wake_hist, 0.999) * 1e-3);
    std::fprintf(f, "  counters:");
    int n = 0;
    each_counter(fw, bus, [&](const char* k, std::uint64_t v) {
        std::fprintf(f, "%s %s=%llu", (n++ % 4 == 0) ? "\n   " : "", k, static_cast<unsigned long long>(v));
    });
    std::fprintf(f, "\n  log records dropped %llu\n", static_cast<unsigned long long>(info.log_dropped));
    if (fw.cia402()) {
        const canopen::Master& m = fw.master();
        char d[256];
        canopen::describe(m.fault(), d, sizeof d);
        std::fprintf(f, "  cia402: %s, bring-up %.3f s, CANopen fault: %s\n", to_string(m.phase()),
                     static_cast<double>(m.bringup_ns()) * 1e-9, d);
        std::fprintf(f, "  cia402: SDO transfers %u, retries %u, EMCY %u (last: node %u, code 0x%04X, register 0x%02X), "
                        "heartbeats %u, bring-ups %u\n",
                     m.counters().sdo_transfers, m.counters().sdo_retries, m.counters().emcy,
                     static_cast<unsigned>(m.last_emcy().node), m.last_emcy().error_code, m.last_emcy().error_register,
                     m.counters().heartbeats, m.counters().bringups);
    }
}

bool write_follower_json(const std::string& path, const Follower& fw, const hal::CanBus& bus,
                         const FollowerRunInfo& info) {
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (!f) return false;
    const TimingStats& t = fw.timing();
    std::fprintf(f, "{\n  \"interface\": \"%s\",\n  \"duration_s\": %.3f,\n", info.iface.c_str(), info.duration_s);
    std::fprintf(f, "  \"sched_fifo\": %s,\n  \"memory_locked\": %s,\n", info.rt_fifo ? "true" : "false",
                 info.rt_locked ? "true" : "false");
    std::fprintf(f, "  \"final_state\": \"%s\",\n  \"active_fault\": \"%s\",\n  \"last_fault\": \"%s\",\n"
                    "  \"fault_count\": %u,\n  \"acknowledges\": %u,\n  \"state_changes\": %u,\n",
                 to_string(fw.state()), to_string(fw.fault()), to_string(fw.last_fault()), fw.fault_count(),
                 fw.acknowledges(), fw.state_changes());
    std::fprintf(f, "  \"cycles\": %llu,\n  \"deadline_overruns\": %u,\n  \"missed_periods\": %llu,\n",
                 static_cast<unsigned long long>(t.cycles), t.overruns,
                 static_cast<unsigned long long>(info.missed_cycles));
    std::fprintf(f, "  \"step_ns_max\": %llu,\n  \"step_ns_p50\": %.0f,\n  \"step_ns_p999\": %.0f,\n",
                 static_cast<unsigned long long>(t.step_ns_hwm), histogram_quantile_ns(t.step_hist, 0.5),
                 histogram_quantile_ns(t.step_hist, 0.999));
    std::fprintf(f, "  \"cycle_ns_max\": %llu,\n  \"cycle_ns_p50\": %.0f,\n  \"cycle_ns_p999\": %.0f,\n",
                 static_cast<unsigned long long>(t.cycle_ns_hwm), histogram_quantile_ns(t.cycle_hist, 0.5),
                 histogram_quantile_ns(t.cycle_hist, 0.999));
    std::fprintf(f, "  \"wake_late_ns_max\": %llu,\n  \"wake_late_ns_p50\": %.0f,\n  \"wake_late_ns_p999\": %.0f,\n",
                 static_cast<unsigned long long>(t.wake_late_ns_hwm), histogram_quantile_ns(t.wake_hist, 0.5),
                 histogram_quantile_ns(t.wake_hist, 0.999));
    std::fprintf(f, "  \"histogram_bin_lower_ns\": [");
    for (int i = 0; i < Histogram::kBins; ++i)
        std::fprintf(f, "%s%llu", i ? "," : "", static_cast<unsigned long long>(Histogram::lower_ns(i)));
    const struct { const char* name; const Histogram* h; } hs[] = {
        {"step_hist", &t.step_hist}, {"cycle_hist", &t.cycle_hist}, {"wake_late_hist", &t.wake_hist}};
    for (const auto& x : hs) {
        std::fprintf(f, "],\n  \"%s\": [", x.name);
        for (int i = 0; i < Histogram::kBins; ++i) std::fprintf(f, "%s%u", i ? "," : "", x.h->count[i]);
    }
    std::fprintf(f, "],\n  \"log_dropped\": %llu", static_cast<unsigned long long>(info.log_dropped));
    each_counter(fw, bus, [&](const char* k, std::uint64_t v) {
        std::fprintf(f, ",\n  \"%s\": %llu", k, static_cast<unsigned long long>(v));
    });
    std::fprintf(f, ",\n  \"profile\": \"%s\"", to_string(fw.config_profile()));
    if (fw.cia402()) {
        const canopen::Master& m = fw.master();
        char d[256];
        canopen::describe(m.fault(), d, sizeof d);  // (no quotes or backslashes: node, object, names)
        std::fprintf(f, ",\n  \"cia402_phase\": \"%s\",\n  \"cia402_bringup_s\": %.6f,\n  \"cia402_fault\": \"%s\"",
                     to_string(m.phase()), static_cast<double>(m.bringup_ns()) * 1e-9, d);
        std::fprintf(f, ",\n  \"cia402_fault_kind\": \"%s\",\n  \"cia402_fault_node\": %u",
                     to_string(m.fault().kind), static_cast<unsigned>(m.fault().node));
        std::fprintf(f, ",\n  \"cia402_sdo_transfers\": %u,\n  \"cia402_sdo_retries\": %u,\n  \"cia402_emcy\": %u"
                        ",\n  \"cia402_last_emcy_node\": %u,\n  \"cia402_last_emcy_code\": %u,\n"
                        "  \"cia402_last_emcy_register\": %u,\n  \"cia402_heartbeats\": %u,\n  \"cia402_bringups\": %u"
                        ",\n  \"cia402_own_frames\": %u,\n  \"cia402_tx_failed\": %u",
                     m.counters().sdo_transfers, m.counters().sdo_retries, m.counters().emcy,
                     static_cast<unsigned>(m.last_emcy().node), m.last_emcy().error_code, m.last_emcy().error_register,
                     m.counters().heartbeats, m.counters().bringups, m.counters().own_frames, m.counters().tx_failed);
    }
    std::fprintf(f, "\n}\n");
    return std::fclose(f) == 0;
}

}  // namespace camtrack::platform
