// The readers of the configuration file's sections (internal to camtrack_config).
//
// Each takes the file's top-level section, reads its own section (its known
// keys, their types and one-key ranges, through yaml_schema.hpp) and writes the
// valid values into the AppConfig; problems go to the top section's Ctx.
// Checks that involve more than one key are cross_checks.hpp's.  load_impl
// (app_config.cpp) calls them in this order, which is the order of the
// messages that have no line.
#pragma once

#include <string>

#include "config/app_config.hpp"
#include "config/yaml_schema.hpp"

namespace camtrack::config::detail {

/// robot: the URDF (loaded here, relative to `base_dir`) or the built-in KR16-2,
/// camera mount, acceleration and position limits, and cfg.notes about the
/// joints' ranges.  True if robot.acceleration was given (and valid).
bool read_robot(const schema::Section& top, const std::string& base_dir, AppConfig& cfg);
/// control: the controller's parameters (kp's upper bound is a cross-key check).
void read_control(const schema::Section& top, ControllerParams& p);
/// estimator: the leader estimator's parameters.
void read_estimator(const schema::Section& top, EstimatorParams& p);
/// watchdog: the supervision parameters (deadline_budget_s's upper bound and
/// the workspace box's order are cross-key checks).
void read_watchdog(const schema::Section& top, WatchdogParams& w);
/// bus: the profile and bus.cia402 (the CANopen master and its six drives).
void read_bus(const schema::Section& top, AppConfig& cfg);
/// can: the interface, the status period and can.ids (sets cfg.ids_given).
void read_can(const schema::Section& top, AppConfig& cfg);
/// realtime: priority, CPU and memory locking.
void read_realtime(const schema::Section& top, AppConfig& cfg);
/// simulator: the simulated drives and leader.
void read_simulator(const schema::Section& top, AppConfig::Simulator& sim);

}  // namespace camtrack::config::detail
