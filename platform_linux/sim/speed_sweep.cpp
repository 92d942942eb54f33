#include "speed_sweep.hpp"

#include <cstdio>

namespace camtrack::sim {

bool run_speed_sweep(const SweepOptions& so, const SimOptions& o, std::vector<SweepRow>& rows, std::string& err) {
    rows.clear();
    for (const double v : so.speeds_mps) {
        if (!(v > 0.0)) {
            char b[96];
            std::snprintf(b, sizeof b, "speed-sweep: every speed must be > 0 m/s, got %g", v);
            err = b;
            return false;
        }
        CirclePath c = so.path;
        c.speed_mps = v;
        Scenario scripted = circle_scenario(c);
        scripted.delay_s = so.delay_s;
        scripted.leader_period_s = so.leader_period_s;
        Scenario s;
        if (!scenario_for(scripted, o.model, so.has_start ? &so.start : nullptr, s, err)) return false;
        for (const bool ff : {true, false}) {
            SimOptions oo = o;
            oo.estimator.feedforward = ff;
            SimResult r;
            if (!run(s, oo, r, err)) return false;
            SweepRow row;
            row.speed_mps = v;
            row.feedforward = ff;
            row.steady = r.recorder.summarize(c.steady_from_s());
            row.max_error_all_deg = r.summary.max_error_deg;
            row.min_distance_m = r.min_distance;
            row.max_distance_m = r.max_distance;
            row.leader_peak_accel_mps2 = r.leader_peak_accel;
            row.speed_scaled_cycles = r.speed_scaled_cycles;
            row.damped_cycles = r.damped_cycles;
            row.invariants_ok = r.invariants_ok;
            rows.push_back(row);
        }
    }
    return true;
}

nlohmann::ordered_json sweep_rows_json(const std::vector<SweepRow>& rows) {
    nlohmann::ordered_json a = nlohmann::ordered_json::array();
    for (const SweepRow& r : rows)
        a.push_back({
            {"speed_mps", json_number(r.speed_mps)},
            {"feedforward", r.feedforward},
            {"max_error_deg", json_number(r.steady.max_error_deg)},
            {"rms_error_deg", json_number(r.steady.rms_error_deg)},
            {"max_error_with_ramp_deg", json_number(r.max_error_all_deg)},
            {"max_joint_speed_ratio", json_number(r.steady.max_joint_speed_ratio)},
            {"cycles", r.steady.cycles},
            {"leader_min_distance_m", json_number(r.min_distance_m)},
            {"leader_max_distance_m", json_number(r.max_distance_m)},
            {"leader_peak_accel_mps2", json_number(r.leader_peak_accel_mps2)},
            {"speed_scaled_cycles", r.speed_scaled_cycles},
            {"damped_cycles", r.damped_cycles},
            {"invariants_ok", r.invariants_ok},
        });
    return a;
}

}  // namespace camtrack::sim
