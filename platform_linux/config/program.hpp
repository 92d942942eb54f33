// What every camtrack program does with its configuration, in one place: the
// YAML file loaded with every error and note printed under the program's
// name; the robot model and the follower's configuration, refused with the
// reason (the --profile option: cli_profile.hpp).  Each returns false after
// printing; the program then exits with status 2 (a usage or configuration
// error, as platform::exit_status gives for the command line).
#pragma once

#include <string>

#include "camtrack/follower.hpp"
#include "config/app_config.hpp"

namespace camtrack::platform {

/// cfg from the YAML file at `path` (the built-in defaults if it is empty),
/// then `profile` (--profile) if it is not empty.
bool load_config(const char* program, const std::string& path, const std::string& profile, config::AppConfig& cfg);
/// The robot model of the configuration.
bool build_model(const char* program, const config::AppConfig& cfg, RobotModel& model);
/// Follower::configure with the drive bus of the configuration's profile, from `buses`.
bool configure_follower(const char* program, Follower& f, const RobotModel& model, const FollowerConfig& c,
                        DriveBuses& buses);

}  // namespace camtrack::platform
