// Follower: the names of its enums, configure() and the receive filters.
#include <cmath>

#include "camtrack/follower.hpp"
#include "camtrack/param_ranges.hpp"

namespace camtrack {

const char* to_string(FaultCode f) {
    switch (f) {
        case FaultCode::None: return "none";
        case FaultCode::DriveTimeout: return "drive feedback timeout";
        case FaultCode::DriveFault: return "drive reported a fault";
        case FaultCode::FollowingError: return "following error";
        case FaultCode::BusOff: return "bus-off";
        case FaultCode::BusDown: return "interface down";
        case FaultCode::DeadlineOverrun: return "deadline overruns";
        case FaultCode::JointOutsideLimits: return "joint outside soft limits at start-up";
        case FaultCode::StopRequested: return "stop requested";
        case FaultCode::DriveDisabled: return "drive reported disabled";
        case FaultCode::OperatorStop: return "operator stop";
        case FaultCode::DriveStartup: return "drive bring-up failed";
        case FaultCode::DriveLost: return "drive lost (heartbeat)";
        case FaultCode::DriveEmergency: return "drive emergency message";
        case FaultCode::DriveRebooted: return "drive rebooted";
    }
    return "unknown";
}

const char* to_string(ControllerState s) {
    switch (s) {
        case ControllerState::Startup: return "startup";
        case ControllerState::Tracking: return "tracking";
        case ControllerState::Holding: return "holding";
        case ControllerState::Stopping: return "stopping";
        case ControllerState::Fault: return "fault";
    }
    return "unknown";
}

const char* to_string(ConfigError e) {
    switch (e) {
        case ConfigError::Ok: return "ok";
        case ConfigError::Controller: return "controller parameters refused";
        case ConfigError::Ids: return "CAN identifiers invalid (11-bit, distinct, distinguishable by the CRC)";
        case ConfigError::Watchdog: return "watchdog parameter out of range";
        case ConfigError::StatusPeriod: return "status period must be within [1, 10000] cycles";
        case ConfigError::IncrementRange: return "v_max * cycle exceeds the 0.13 rad a command frame carries";
        case ConfigError::Quantum: return "increment quantum must equal the protocol's 2e-6 rad";
        case ConfigError::Canopen: return "CANopen configuration refused";
        case ConfigError::IdCollision: return "a camtrack frame's identifier collides with a CANopen node's";
        case ConfigError::AutoRecovery:
            return "watchdog.auto_recovery is not available with the cia402 profile: its faults need the operator's "
                   "acknowledge";
        case ConfigError::Profile: return "unknown bus profile, or not the profile of the drive bus given";
        case ConfigError::Estimator: return "estimator parameter out of range";
    }
    return "unknown";
}

const char* to_string(BusProfile p) {
    switch (p) {
        case BusProfile::Camtrack: return "camtrack";
        case BusProfile::Cia402: return "cia402";
    }
    return "unknown";
}

ConfigError Follower::configure(const RobotModel& model, const FollowerConfig& c, DriveBus& drives) {
    configured_ = false;
    refusal_ = {};
    controller_error_ = controller_.configure(model, c.control);
    if (controller_error_ != ParamError::Ok) {
        refusal_ = controller_.refusal();
        return ConfigError::Controller;
    }
    if (!proto::valid(c.ids)) return ConfigError::Ids;
    const WatchdogParams& w = c.watchdog;
    // every value within its documented range (param_ranges.hpp), then the rules linking them
    if (const auto* row = params::first_refused(params::kFollowerRows, c, &refusal_)) return row->error;
    const double budget = camtrack::deadline_budget_s(c);  // (0: the profile's default)
    if (!(budget < c.control.cycle_s)) {
        refusal_ = {params::find("WatchdogParams::deadline_budget_s"), -1, budget, true};
        return ConfigError::Watchdog;
    }
    for (int i = 0; i < 3; ++i)
        if (!(w.leader_workspace_min[i] < w.leader_workspace_max[i])) {
            refusal_ = {params::find("WatchdogParams::leader_workspace_max"), i, w.leader_workspace_max[i], true};
            return ConfigError::Watchdog;
        }
    const double qmax = static_cast<double>(proto::kIncrementScale.raw_max) / proto::kIncrementScale.counts_per_unit;
    for (int i = 0; i < kJoints; ++i)
        if (controller_.max_increment()[i] > qmax) {
            refusal_ = {params::find("JointLimits::v_max"), i, model.limits.v_max[i], true};
            return ConfigError::IncrementRange;
        }
    if (std::abs(c.control.increment_quantum * proto::kIncrementScale.counts_per_unit - 1.0) > 1e-9) {
        refusal_ = {params::find("ControllerParams::increment_quantum"), -1, c.control.increment_quantum, true};
        return ConfigError::Quantum;
    }
    if (drives.profile() != c.profile) return ConfigError::Profile;
    const ConfigError be = drives.configure(model, c);  // the profile's own checks; starts the bus
    if (be != ConfigError::Ok) {
        refusal_ = drives.refusal();
        return be;
    }
    config_ = c;
    config_.watchdog.deadline_budget_s = budget;  // (what cycle() and deadline_budget_s() use)
    drives_ = &drives;
    traits_ = drives.traits();
    EstimatorBounds eb;
    eb.max_speed_mps = w.leader_max_speed_mps;
    eb.max_extrapolation_s = w.leader_max_extrapolation_s;
    eb.position_margin_m = w.leader_jump_margin_m;
    estimator_.configure(c.estimator, eb);
    alive_.reset();
    alive_.set_max_step(static_cast<std::uint8_t>(w.counter_max_step));
    view_every_ = static_cast<int>(std::lround(0.1 / c.control.cycle_s));
    if (view_every_ < 1) view_every_ = 1;
    view_window_ = static_cast<int>(std::lround(w.view_stuck_window_s / (view_every_ * c.control.cycle_s)));
    if (view_window_ < 1) view_window_ = 1;
    if (view_window_ > kViewRing - 1) view_window_ = kViewRing - 1;
    view_count_ = view_head_ = view_tick_ = 0;
    view_stuck_ = false;
    state_ = ControllerState::Startup;
    fault_ = FaultCode::None;
    configured_ = true;
    return ConfigError::Ok;
}
int Follower::rx_filters(RxFilter* out, int max) const {
    int n = drives_ ? drives_->rx_filters(out, max) : 0;
    for (std::uint32_t id : {config_.ids.leader_a, config_.ids.leader_b, config_.ids.operator_cmd}) {
        if (n < max) out[n] = {id, 0x7FF};  // the leader, and the operator's acknowledge and stop
        ++n;
    }
    return n;
}
}  // namespace camtrack
