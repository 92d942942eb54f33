// The application's one configuration file (YAML), loaded and checked
// completely at start-up, before the real-time loop.  docs/configuration.md is
// the key reference; docs/camtrack.example.yaml lists every key with its default.
//
// Rules: SI units everywhere, plain numbers only (no unit suffixes: "4 ms" is
// refused with a hint to write 0.004); every unknown key, duplicate key, wrong
// type and out-of-range value is one message naming the full key path (and
// the file and line); all messages are collected; a missing key keeps its
// built-in default; a missing file section keeps all its defaults.
#pragma once

#include <string>
#include <vector>

#include "camtrack/follower.hpp"
#include "camtrack/robot.hpp"
#include "config/urdf_loader.hpp"

namespace camtrack::config {

struct AppConfig {
    /// The robot the controller uses: kr16_spec() unless robot.urdf is set;
    /// camera mount, acceleration limits and position limits as configured.
    RobotSpec robot = kr16_spec();
    /// Names of robot's joints (from the URDF; "A1".."A6" for the built-in KR16-2).
    JointNames joint_names{{"A1", "A2", "A3", "A4", "A5", "A6"}};
    /// Which joints are continuous and where each joint's position range comes
    /// from (the URDF / built-in model, the drive protocol, robot.position_limits).
    JointRanges joint_ranges{};
    /// Lines for the user, not errors: the range each continuous joint got and
    /// each robot.position_limits override, from where (range_note()).  The
    /// programs print them to stderr as "PROGRAM: note: ...".
    std::vector<std::string> notes;
    std::string urdf;  ///< "" = built-in KR16-2; else the path as resolved
    std::string base_link = "base_link";
    std::string tip_link = "tool0";
    FollowerConfig follower;
    std::string can_interface = "vcan0";
    /// can.ids was given in the file (else the profile's defaults: proto::Ids{} for
    /// camtrack, cia402_default_ids() for cia402).
    bool ids_given = false;
    int rt_priority = 80;     ///< SCHED_FIFO priority 1..99
    int cpu = -1;             ///< CPU to pin the control thread to, -1 = none
    bool lock_memory = true;  ///< mlockall(MCL_CURRENT | MCL_FUTURE)
    struct Simulator {
        double servo_tau_s = 0.006;      ///< drives' first-order position lag, s
        double leader_period_s = 0.004;  ///< leader publishing period, s
        double leader_delay_s = 0.008;   ///< age of a leader sample when it arrives, s
    } simulator;
};

/// Switch the bus profile (e.g. from a program's --profile): unless can.ids was
/// given, the camtrack frames take the profile's default ids.
void select_profile(AppConfig& cfg, BusProfile profile);

/// Load and check a configuration file.  Relative robot.urdf paths are taken
/// relative to the configuration file's directory.  Returns true (and
/// overwrites `out`) if there is no error; otherwise returns false, leaves
/// `out` unchanged and appends one message per problem to `errors`.
bool load_config(const std::string& path, AppConfig& out, std::vector<std::string>& errors);

/// The same from YAML text.  `source_name` stands for the file in messages;
/// relative robot.urdf paths are taken relative to `base_dir` ("" = the
/// current directory).
bool load_config_string(const std::string& yaml, const std::string& source_name, const std::string& base_dir,
                        AppConfig& out, std::vector<std::string>& errors);

}  // namespace camtrack::config
