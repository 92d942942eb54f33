// The host closed loop without a bus: controller + estimator + simulated
// drives + scripted leader, at the controller's cycle.
#pragma once

#include "camtrack/estimator.hpp"
#include "plant.hpp"
#include "recorder.hpp"
#include "scenario.hpp"

namespace camtrack::sim {

struct SimOptions {
    RobotModel model;         ///< default: KR16
    ControllerParams params;  ///< task is taken from the scenario unless task_override
    bool task_override = false;
    EstimatorParams estimator;  ///< feedforward on by default
    DriveParams drives;
    SimOptions();
};

struct SimResult {
    Summary summary;
    Recorder recorder;
    long undefined_cycles = 0;  ///< steps where the task had no value
    long escaped_cycles = 0;
    long damped_cycles = 0;
    long speed_scaled_cycles = 0;
    double leader_peak_speed = 0;                 ///< m/s, from the scripted path at the cycle rate
    double leader_peak_accel = 0;                 ///< m/s^2
    double min_distance = 1e9, max_distance = 0;  ///< leader to lens, m
    bool invariants_ok = true;                    ///< every increment within speed/accel/position limits
};

/// Run a scenario.  Returns false with a message in `error` if the
/// parameters are refused.
bool run(const Scenario& s, const SimOptions& o, SimResult& out, std::string& error);

}  // namespace camtrack::sim
