// The leader-speed sweep (issue #20, item 6; camtrack-simulate --scenario
// speed-sweep): the leader at constant speed on a circle (CirclePath,
// scenario.hpp), at each speed with and without feedforward, in the host
// closed loop of simulation.hpp; the view error over the lap at constant speed.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "simulation.hpp"

namespace camtrack::sim {

struct SweepOptions {
    std::vector<double> speeds_mps = {0.1, 0.2, 0.5, 1.0, 1.5, 2.0};  ///< each > 0
    CirclePath path;                                                  ///< speed_mps is each of speeds_mps
    double delay_s = Scenario{}.delay_s;                              ///< age of each leader position, s
    double leader_period_s = Scenario{}.leader_period_s;              ///< leader sampling period, s
    bool has_start = false;  ///< start at rest at `start`, the path moved with the camera (rebased())
    VecJ start = VecJ::Zero();
};

struct SweepRow {
    double speed_mps = 0;
    bool feedforward = true;
    Summary steady;                ///< over the laps at constant speed (from CirclePath::steady_from_s())
    double max_error_all_deg = 0;  ///< over the whole run, the ramp included
    double min_distance_m = 0;     ///< leader to lens
    double max_distance_m = 0;
    double leader_peak_accel_mps2 = 0;
    long speed_scaled_cycles = 0;  ///< cycles where the speed limit scaled the increment
    long damped_cycles = 0;
    bool invariants_ok = true;  ///< every increment within speed/accel/position limits
};

/// Run the sweep: for each speed, feedforward on then off (o.estimator.feedforward
/// is set per row; everything else of `o` as given).  false, with `err`, if a
/// speed is not > 0, the start lies outside the model's range or the
/// parameters are refused.
bool run_speed_sweep(const SweepOptions& so, const SimOptions& o, std::vector<SweepRow>& rows, std::string& err);

/// The rows as JSON (nlohmann-json; figures as sim::json_number).
nlohmann::ordered_json sweep_rows_json(const std::vector<SweepRow>& rows);

}  // namespace camtrack::sim
