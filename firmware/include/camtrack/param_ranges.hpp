// The documented range of every numeric configuration parameter, in one place
// (issue #21): what Follower::configure(), Controller::configure(),
// Limiter::configure() and canopen::check() refuse, what the YAML loader
// (platform_linux/config) refuses, and what docs/configuration.md's tables
// say (tests/test_param_ranges.cpp checks the doc against these tables, and
// every field of every table with NaN, +-inf, -1, 0, 1e300 and the values just
// outside each end).  Portable, constexpr, no OS headers, no heap.
//
// A row: the parameter's C++ name, its YAML key (docs/configuration.md's
// table of keys; "" where there is none, then the doc's table "Parameters
// without a key" lists the C++ name), the unit the key takes (the getter
// converts the struct's field to it: the CANopen times are held in ms but
// given in s), the range [lo, hi] with open or closed ends and whether 0 is
// allowed besides, the error its unit's configure() returns, the number of
// elements (6 per joint, 3 per axis) and the getter.  Adding a parameter is
// one row in the table of the unit that checks it; rules that link two keys
// (kp <= 0.5 / cycle_s, deadline_budget_s < cycle_s, workspace min < max,
// lower < upper, a quantum small against a_max T^2, ...) stay in the unit's
// configure(), after the table; where such a rule bounds an end, the row's
// bound is that end's widest value and `hi_expr` names the rule as the doc
// writes it.
#pragma once

#include <cstddef>
#include <cstdint>

#include "camtrack/canopen_master.hpp"
#include "camtrack/controller.hpp"
#include "camtrack/follower_config.hpp"
#include "camtrack/limiter.hpp"
#include "camtrack/param_range.hpp"
#include "camtrack/robot.hpp"

namespace camtrack::params {

/// A row of a unit's table: the range, the error the unit returns, the
/// number of elements and the getter (element i, in the key's unit).
template <class S, class E>
struct Row {
    Range range;
    E error;
    int count;
    double (*get)(const S&, int);
    /// writes element i (in the key's unit; an integer field takes the nearest
    /// value it can hold: store()); for the tests, which set every field out of range
    void (*set)(S&, int, double);
};

/// The first value of `s` outside its row's range, in table order; nullptr if
/// none.  `why` (optional) names it.
template <class S, class E, std::size_t N>
constexpr const Row<S, E>* first_refused(const Row<S, E> (&rows)[N], const S& s, Refusal* why = nullptr) {
    for (const Row<S, E>& r : rows)
        for (int i = 0; i < r.count; ++i) {
            const double v = r.get(s, i);
            if (!r.range.contains(v)) {
                if (why) *why = Refusal{&r.range, r.count > 1 ? i : -1, v};
                return &r;
            }
        }
    return nullptr;
}

// ---------------------------------------------------------------------------
// The ranges shared by two units (the Limiter takes cycle, margin and quantum loose).

inline constexpr Range kCycle = closed("ControllerParams::cycle_s", "control.cycle_s", "s", 0.0005, 0.1);

inline constexpr Range kLimitMargin = closed("ControllerParams::limit_margin", "control.limit_margin", "rad", 0.0, 0.5);
/// 0: not quantised; else at least 1e-9 rad (the quantiser's rounding margin,
/// limiter.hpp) and below a quarter of a_max T^2 (Limiter::configure)
inline constexpr Range kIncrementQuantum =
    zero_or(closed("ControllerParams::increment_quantum", "", "rad", 1e-9, 0.01));

// ---------------------------------------------------------------------------
// Limiter::configure: the model's per-joint limits (RobotModel::limits).

/// |q| of the joint limits: the drive protocol's position range (DRIVE_FB), the
/// range robot.position_limits takes
inline constexpr double kJointRangeMax = 7.0;

/// 0: not given (the Controller's default, kDefaultJerkPerAccel a_max); at
/// least 2 a_max / (64 T) and j_max T^3 above four quanta: Limiter::configure
inline constexpr Range kJerk = zero_or(above("JointLimits::j_max", "robot.jerk", "rad/s^3", 0.0, 1e6));

inline constexpr Row<JointLimits, LimiterError> kLimitRows[] = {
    {closed("JointLimits::q_min", "robot.position_limits", "rad", -kJointRangeMax, kJointRangeMax),
     LimiterError::BadLimits, kJoints, [](const JointLimits& l, int i) { return l.q_min[i]; },
     [](JointLimits& l, int i, double v) { l.q_min[i] = v; }},
    {closed("JointLimits::q_max", "robot.position_limits", "rad", -kJointRangeMax, kJointRangeMax),
     LimiterError::BadLimits, kJoints, [](const JointLimits& l, int i) { return l.q_max[i]; },
     [](JointLimits& l, int i, double v) { l.q_max[i] = v; }},
    {above("JointLimits::v_max", "", "rad/s", 0.0, 100.0), LimiterError::BadLimits, kJoints,
     [](const JointLimits& l, int i) { return l.v_max[i]; }, [](JointLimits& l, int i, double v) { l.v_max[i] = v; }},
    {above("JointLimits::a_max", "robot.acceleration", "rad/s^2", 0.0, 1000.0), LimiterError::BadLimits, kJoints,
     [](const JointLimits& l, int i) { return l.a_max[i]; }, [](JointLimits& l, int i, double v) { l.a_max[i] = v; }},
    {kJerk, LimiterError::BadLimits, kJoints, [](const JointLimits& l, int i) { return l.j_max[i]; },
     [](JointLimits& l, int i, double v) { l.j_max[i] = v; }},
};

// ---------------------------------------------------------------------------
// Controller::configure: ControllerParams (the limits: the Limiter's rows).

inline constexpr Row<ControllerParams, ParamError> kControllerRows[] = {
    {kCycle, ParamError::CycleOutOfRange, 1, [](const ControllerParams& p, int) { return p.cycle_s; },
     [](ControllerParams& p, int, double v) { p.cycle_s = v; }},
    // <= 0.5 / cycle_s: Controller::configure
    {with_hi_expr(above("ControllerParams::kp", "control.kp", "1/s", 0.0, 0.5 / 0.0005), "0.5/cycle_s", false),
     ParamError::GainOutOfRange, 1, [](const ControllerParams& p, int) { return p.kp; },
     [](ControllerParams& p, int, double v) { p.kp = v; }},
    // at least 2 > 0: Controller::configure
    {closed("ControllerParams::mobility", "control.mobility", "", 0.0, 1.0), ParamError::BadMobility, kJoints,
     [](const ControllerParams& p, int i) { return p.mobility[i]; },
     [](ControllerParams& p, int i, double v) { p.mobility[i] = v; }},
    {closed("ControllerParams::task_decel", "control.task_decel", "rad/s^2", 0.0, 1000.0), ParamError::BadTaskDecel, 1,
     [](const ControllerParams& p, int) { return p.task_decel; },
     [](ControllerParams& p, int, double v) { p.task_decel = v; }},
    {closed("ControllerParams::damping_sigma", "control.damping_sigma", "", 0.0, 1.0), ParamError::BadDamping, 1,
     [](const ControllerParams& p, int) { return p.damping_sigma; },
     [](ControllerParams& p, int, double v) { p.damping_sigma = v; }},
    {closed("ControllerParams::damping_max", "control.damping_max", "", 0.0, 1.0), ParamError::BadDamping, 1,
     [](const ControllerParams& p, int) { return p.damping_max; },
     [](ControllerParams& p, int, double v) { p.damping_max = v; }},
    {closed("ControllerParams::nullspace_gain", "control.nullspace_gain", "rad/s", 0.0, 10.0), ParamError::BadNullspace,
     1, [](const ControllerParams& p, int) { return p.nullspace_gain; },
     [](ControllerParams& p, int, double v) { p.nullspace_gain = v; }},
    {above("ControllerParams::limit_band", "control.limit_band", "rad", 0.0, kPi), ParamError::BadNullspace, 1,
     [](const ControllerParams& p, int) { return p.limit_band; },
     [](ControllerParams& p, int, double v) { p.limit_band = v; }},
    {above("TaskGeometry::min_distance", "control.min_distance", "m", 0.0, 10.0), ParamError::BadGeometry, 1,
     [](const ControllerParams& p, int) { return p.geometry.min_distance; },
     [](ControllerParams& p, int, double v) { p.geometry.min_distance = v; }},
    {above("TaskGeometry::escape_rho", "", "", 0.0, 0.5), ParamError::BadGeometry, 1,
     [](const ControllerParams& p, int) { return p.geometry.escape_rho; },
     [](ControllerParams& p, int, double v) { p.geometry.escape_rho = v; }},
    {above("TaskGeometry::singular_eps", "", "", 0.0, 0.1), ParamError::BadGeometry, 1,
     [](const ControllerParams& p, int) { return p.geometry.singular_eps; },
     [](ControllerParams& p, int, double v) { p.geometry.singular_eps = v; }},
    {closed("ControllerParams::distance_min", "control.distance_min", "m", 0.0, 10.0), ParamError::BadDistance, 1,
     [](const ControllerParams& p, int) { return p.distance_min; },
     [](ControllerParams& p, int, double v) { p.distance_min = v; }},
    {closed("ControllerParams::distance_decel", "control.distance_decel", "m/s^2", 0.1, 100.0), ParamError::BadDistance,
     1, [](const ControllerParams& p, int) { return p.distance_decel; },
     [](ControllerParams& p, int, double v) { p.distance_decel = v; }},
    {closed("ControllerParams::distance_speed", "control.distance_speed", "m/s", 0.01, 10.0), ParamError::BadDistance,
     1, [](const ControllerParams& p, int) { return p.distance_speed; },
     [](ControllerParams& p, int, double v) { p.distance_speed = v; }},
    // room between the soft limits: Limiter::configure
    {kLimitMargin, ParamError::BadMargin, 1, [](const ControllerParams& p, int) { return p.limit_margin; },
     [](ControllerParams& p, int, double v) { p.limit_margin = v; }},
    {kIncrementQuantum, ParamError::BadQuantum, 1, [](const ControllerParams& p, int) { return p.increment_quantum; },
     [](ControllerParams& p, int, double v) { p.increment_quantum = v; }},
};

// ---------------------------------------------------------------------------
// Follower::configure: the watchdog, the estimator and the status period.

inline constexpr Row<FollowerConfig, ConfigError> kFollowerRows[] = {
    {ints("WatchdogParams::leader_stale_cycles", "watchdog.leader_stale_cycles", "cycles", 1, 10000),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return double(c.watchdog.leader_stale_cycles); },
     [](FollowerConfig& c, int, double v) {
         c.watchdog.leader_stale_cycles = store<decltype(c.watchdog.leader_stale_cycles)>(v);
     }},
    {above("WatchdogParams::leader_max_speed_mps", "watchdog.leader_max_speed_mps", "m/s", 0.0, 100.0),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return c.watchdog.leader_max_speed_mps; },
     [](FollowerConfig& c, int, double v) { c.watchdog.leader_max_speed_mps = v; }},
    {closed("WatchdogParams::leader_jump_margin_m", "watchdog.leader_jump_margin_m", "m", 0.0, 1.0),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return c.watchdog.leader_jump_margin_m; },
     [](FollowerConfig& c, int, double v) { c.watchdog.leader_jump_margin_m = v; }},
    {closed("WatchdogParams::hold_predict_s", "watchdog.hold_predict_s", "s", 0.0, 10.0), ConfigError::Watchdog, 1,
     [](const FollowerConfig& c, int) { return c.watchdog.hold_predict_s; },
     [](FollowerConfig& c, int, double v) { c.watchdog.hold_predict_s = v; }},
    {ints("WatchdogParams::drive_timeout_cycles", "watchdog.drive_timeout_cycles", "cycles", 1, 1000),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return double(c.watchdog.drive_timeout_cycles); },
     [](FollowerConfig& c, int, double v) {
         c.watchdog.drive_timeout_cycles = store<decltype(c.watchdog.drive_timeout_cycles)>(v);
     }},
    {above("WatchdogParams::following_error_rad", "watchdog.following_error_rad", "rad", 0.0, 1.0),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return c.watchdog.following_error_rad; },
     [](FollowerConfig& c, int, double v) { c.watchdog.following_error_rad = v; }},
    {closed("WatchdogParams::following_error_lag_s", "watchdog.following_error_lag_s", "s", 0.0, 10.0),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return c.watchdog.following_error_lag_s; },
     [](FollowerConfig& c, int, double v) { c.watchdog.following_error_lag_s = v; }},
    // < control.cycle_s: Follower::configure (0: the profile's default, which must be too)
    {zero_or(with_hi_expr(above("WatchdogParams::deadline_budget_s", "watchdog.deadline_budget_s", "s", 0.0, 0.1),
                          "cycle_s", true)),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return c.watchdog.deadline_budget_s; },
     [](FollowerConfig& c, int, double v) { c.watchdog.deadline_budget_s = v; }},
    {ints("WatchdogParams::overrun_fault_cycles", "watchdog.overrun_fault_cycles", "cycles", 1, 10000),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return double(c.watchdog.overrun_fault_cycles); },
     [](FollowerConfig& c, int, double v) {
         c.watchdog.overrun_fault_cycles = store<decltype(c.watchdog.overrun_fault_cycles)>(v);
     }},
    {ints("WatchdogParams::recovery_cycles", "watchdog.recovery_cycles", "cycles", 1, 1000000), ConfigError::Watchdog,
     1, [](const FollowerConfig& c, int) { return double(c.watchdog.recovery_cycles); },
     [](FollowerConfig& c, int, double v) {
         c.watchdog.recovery_cycles = store<decltype(c.watchdog.recovery_cycles)>(v);
     }},
    {ints("WatchdogParams::ack_timeout_cycles", "watchdog.ack_timeout_cycles", "cycles", 1, 100000),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return double(c.watchdog.ack_timeout_cycles); },
     [](FollowerConfig& c, int, double v) {
         c.watchdog.ack_timeout_cycles = store<decltype(c.watchdog.ack_timeout_cycles)>(v);
     }},
    {closed("WatchdogParams::leader_min_interval_s", "watchdog.leader_min_interval_s", "s", 1e-6, 1.0),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return c.watchdog.leader_min_interval_s; },
     [](FollowerConfig& c, int, double v) { c.watchdog.leader_min_interval_s = v; }},
    {closed("WatchdogParams::leader_max_extrapolation_s", "watchdog.leader_max_extrapolation_s", "s", 1e-3, 1.0),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return c.watchdog.leader_max_extrapolation_s; },
     [](FollowerConfig& c, int, double v) { c.watchdog.leader_max_extrapolation_s = v; }},
    // min < max: Follower::configure
    {closed("WatchdogParams::leader_workspace_min", "watchdog.leader_workspace_min_m", "m", -8.0, 8.0),
     ConfigError::Watchdog, 3, [](const FollowerConfig& c, int i) { return c.watchdog.leader_workspace_min[i]; },
     [](FollowerConfig& c, int i, double v) { c.watchdog.leader_workspace_min[i] = v; }},
    {closed("WatchdogParams::leader_workspace_max", "watchdog.leader_workspace_max_m", "m", -8.0, 8.0),
     ConfigError::Watchdog, 3, [](const FollowerConfig& c, int i) { return c.watchdog.leader_workspace_max[i]; },
     [](FollowerConfig& c, int i, double v) { c.watchdog.leader_workspace_max[i] = v; }},
    {closed("WatchdogParams::drive_sync_timeout_cycles", "watchdog.drive_sync_timeout_cycles", "cycles", 1.0, 100.0),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return c.watchdog.drive_sync_timeout_cycles; },
     [](FollowerConfig& c, int, double v) { c.watchdog.drive_sync_timeout_cycles = v; }},
    {closed("WatchdogParams::feedback_jump_margin_rad", "watchdog.feedback_jump_margin_rad", "rad", 0.0, 1.0),
     ConfigError::Watchdog, 1, [](const FollowerConfig& c, int) { return c.watchdog.feedback_jump_margin_rad; },
     [](FollowerConfig& c, int, double v) { c.watchdog.feedback_jump_margin_rad = v; }},
    {ints("WatchdogParams::counter_max_step", "watchdog.counter_max_step", "", 1, 8), ConfigError::Watchdog, 1,
     [](const FollowerConfig& c, int) { return double(c.watchdog.counter_max_step); },
     [](FollowerConfig& c, int, double v) {
         c.watchdog.counter_max_step = store<decltype(c.watchdog.counter_max_step)>(v);
     }},
    {closed("WatchdogParams::view_stuck_deg", "", "deg", 0.0, 180.0), ConfigError::Watchdog, 1,
     [](const FollowerConfig& c, int) { return c.watchdog.view_stuck_deg; },
     [](FollowerConfig& c, int, double v) { c.watchdog.view_stuck_deg = v; }},
    {closed("WatchdogParams::view_stuck_window_s", "", "s", 0.1, 6.0), ConfigError::Watchdog, 1,
     [](const FollowerConfig& c, int) { return c.watchdog.view_stuck_window_s; },
     [](FollowerConfig& c, int, double v) { c.watchdog.view_stuck_window_s = v; }},
    {closed("WatchdogParams::view_stuck_progress_deg", "", "deg", 0.0, 180.0), ConfigError::Watchdog, 1,
     [](const FollowerConfig& c, int) { return c.watchdog.view_stuck_progress_deg; },
     [](FollowerConfig& c, int, double v) { c.watchdog.view_stuck_progress_deg = v; }},
    {closed("WatchdogParams::view_stuck_target_speed_mps", "", "m/s", 0.0, 100.0), ConfigError::Watchdog, 1,
     [](const FollowerConfig& c, int) { return c.watchdog.view_stuck_target_speed_mps; },
     [](FollowerConfig& c, int, double v) { c.watchdog.view_stuck_target_speed_mps = v; }},
    {ints("EstimatorParams::window", "estimator.window", "samples", 2, LeaderEstimator::kMaxWindow),
     ConfigError::Estimator, 1, [](const FollowerConfig& c, int) { return double(c.estimator.window); },
     [](FollowerConfig& c, int, double v) { c.estimator.window = store<decltype(c.estimator.window)>(v); }},
    {closed("EstimatorParams::lead_s", "estimator.lead_s", "s", 0.0, 0.5), ConfigError::Estimator, 1,
     [](const FollowerConfig& c, int) { return c.estimator.lead_s; },
     [](FollowerConfig& c, int, double v) { c.estimator.lead_s = v; }},
    {ints("FollowerConfig::status_period_cycles", "can.status_period_cycles", "cycles", 1, 10000),
     ConfigError::StatusPeriod, 1, [](const FollowerConfig& c, int) { return double(c.status_period_cycles); },
     [](FollowerConfig& c, int, double v) { c.status_period_cycles = store<decltype(c.status_period_cycles)>(v); }},
};

// ---------------------------------------------------------------------------
// canopen::check: the CANopen master (profile cia402).  Its times are held in
// whole ms (CANopen objects) and given in s: the getters convert.

/// A time the drives hold in whole ms: 1 .. 65535 ms.
constexpr Range millis(const char* name, const char* key) { return closed(name, key, "s", 0.001, 65.535); }

inline constexpr Row<canopen::MasterConfig, canopen::MasterConfigError> kCanopenRows[] = {
    {ints("MasterConfig::master_node", "bus.cia402.master_node", "", 1, canopen::kMaxNode),
     canopen::MasterConfigError::NodeId, 1, [](const canopen::MasterConfig& c, int) { return double(c.master_node); },
     [](canopen::MasterConfig& c, int, double v) { c.master_node = store<decltype(c.master_node)>(v); }},
    // all distinct: canopen::check
    {ints("DriveNode::node", "bus.cia402.drives", "", 1, canopen::kMaxNode), canopen::MasterConfigError::NodeId,
     kJoints, [](const canopen::MasterConfig& c, int i) { return double(c.drives[i].node); },
     [](canopen::MasterConfig& c, int i, double v) { c.drives[i].node = store<decltype(c.drives[i].node)>(v); }},
    // the joint range in int32 counts: canopen::scaling_valid
    {above("DriveScaling::counts_per_rev", "bus.cia402.drives", "", 0.0, 1e12), canopen::MasterConfigError::Scaling,
     kJoints, [](const canopen::MasterConfig& c, int i) { return c.drives[i].scaling.counts_per_rev; },
     [](canopen::MasterConfig& c, int i, double v) { c.drives[i].scaling.counts_per_rev = v; }},
    {above("DriveScaling::gear_ratio", "bus.cia402.drives", "", 0.0, 1e6), canopen::MasterConfigError::Scaling, kJoints,
     [](const canopen::MasterConfig& c, int i) { return c.drives[i].scaling.gear_ratio; },
     [](canopen::MasterConfig& c, int i, double v) { c.drives[i].scaling.gear_ratio = v; }},
    // control.cycle_s's range, and what 0x60C2 can say: canopen::check
    {closed("MasterConfig::cycle_us", "", "s", 0.0005, 0.1), canopen::MasterConfigError::CyclePeriod, 1,
     [](const canopen::MasterConfig& c, int) { return c.cycle_us * 1e-6; },
     [](canopen::MasterConfig& c, int, double v) { c.cycle_us = store<decltype(c.cycle_us)>(v * 1e6); }},
    {millis("MasterConfig::drive_heartbeat_ms", "bus.cia402.drive_heartbeat_s"), canopen::MasterConfigError::Heartbeat,
     1, [](const canopen::MasterConfig& c, int) { return c.drive_heartbeat_ms * 1e-3; },
     [](canopen::MasterConfig& c, int, double v) {
         c.drive_heartbeat_ms = store<decltype(c.drive_heartbeat_ms)>(v * 1e3);
     }},
    // above the heartbeat: canopen::check
    {millis("MasterConfig::drive_lost_ms", "bus.cia402.drive_lost_s"), canopen::MasterConfigError::Heartbeat, 1,
     [](const canopen::MasterConfig& c, int) { return c.drive_lost_ms * 1e-3; },
     [](canopen::MasterConfig& c, int, double v) { c.drive_lost_ms = store<decltype(c.drive_lost_ms)>(v * 1e3); }},
    {millis("MasterConfig::master_heartbeat_ms", "bus.cia402.master_heartbeat_s"),
     canopen::MasterConfigError::Heartbeat, 1,
     [](const canopen::MasterConfig& c, int) { return c.master_heartbeat_ms * 1e-3; },
     [](canopen::MasterConfig& c, int, double v) {
         c.master_heartbeat_ms = store<decltype(c.master_heartbeat_ms)>(v * 1e3);
     }},
    {millis("MasterConfig::master_lost_ms", "bus.cia402.master_lost_s"), canopen::MasterConfigError::Heartbeat, 1,
     [](const canopen::MasterConfig& c, int) { return c.master_lost_ms * 1e-3; },
     [](canopen::MasterConfig& c, int, double v) { c.master_lost_ms = store<decltype(c.master_lost_ms)>(v * 1e3); }},
    // in each drive's counts below 2^32: canopen::check
    {above("MasterConfig::following_error_window_rad", "bus.cia402.following_error_window_rad", "rad", 0.0, 2.0 * kPi),
     canopen::MasterConfigError::FollowingWindow, 1,
     [](const canopen::MasterConfig& c, int) { return c.following_error_window_rad; },
     [](canopen::MasterConfig& c, int, double v) { c.following_error_window_rad = v; }},
    {millis("MasterConfig::sdo_timeout_ms", "bus.cia402.sdo_timeout_s"), canopen::MasterConfigError::Timeouts, 1,
     [](const canopen::MasterConfig& c, int) { return c.sdo_timeout_ms * 1e-3; },
     [](canopen::MasterConfig& c, int, double v) { c.sdo_timeout_ms = store<decltype(c.sdo_timeout_ms)>(v * 1e3); }},
    {ints("MasterConfig::sdo_retries", "bus.cia402.sdo_retries", "", 0, 10), canopen::MasterConfigError::Timeouts, 1,
     [](const canopen::MasterConfig& c, int) { return double(c.sdo_retries); },
     [](canopen::MasterConfig& c, int, double v) { c.sdo_retries = store<decltype(c.sdo_retries)>(v); }},
    {millis("MasterConfig::boot_timeout_ms", "bus.cia402.boot_timeout_s"), canopen::MasterConfigError::Timeouts, 1,
     [](const canopen::MasterConfig& c, int) { return c.boot_timeout_ms * 1e-3; },
     [](canopen::MasterConfig& c, int, double v) { c.boot_timeout_ms = store<decltype(c.boot_timeout_ms)>(v * 1e3); }},
    {millis("MasterConfig::enable_timeout_ms", "bus.cia402.enable_timeout_s"), canopen::MasterConfigError::Timeouts, 1,
     [](const canopen::MasterConfig& c, int) { return c.enable_timeout_ms * 1e-3; },
     [](canopen::MasterConfig& c, int, double v) {
         c.enable_timeout_ms = store<decltype(c.enable_timeout_ms)>(v * 1e3);
     }},
    // (not MasterConfig::tpdo_hold_cycles: no configuration value but derived,
    // watchdog.drive_timeout_cycles - 1, by Cia402Bus::configure, which asserts it)
};

/// Call f(range) for every row of every table, in table order.
template <class F>
constexpr void for_each_range(F&& f) {
    for (const auto& r : kLimitRows) f(r.range);
    for (const auto& r : kControllerRows) f(r.range);
    for (const auto& r : kFollowerRows) f(r.range);
    for (const auto& r : kCanopenRows) f(r.range);
}

constexpr bool same_text(const char* a, const char* b) {
    while (*a != '\0' && *a == *b) ++a, ++b;
    return *a == *b;
}

/// The range of the parameter named `name` (its C++ name, Range::name); nullptr if none.
constexpr const Range* find(const char* name) {
    const Range* found = nullptr;
    for_each_range([&](const Range& r) {
        if (found == nullptr && same_text(r.name, name)) found = &r;
    });
    return found;
}

}  // namespace camtrack::params
