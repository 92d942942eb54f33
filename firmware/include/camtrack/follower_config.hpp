// The follower's configuration (FollowerConfig) and its refusals
// (ConfigError): what Follower::configure() and each drive bus's configure()
// check.  Portable, no OS headers.
#pragma once

#include "camtrack/canopen_master.hpp"
#include "camtrack/controller.hpp"
#include "camtrack/estimator.hpp"
#include "camtrack/protocol.hpp"

namespace camtrack {

/// watchdog.deadline_budget_s when it is 0 (its default), per bus profile: the
/// latest send after the cycle start at which every frame on that profile's bus
/// keeps 25 % of its deadline at the default 4 ms cycle (tests/tools/can_rta.py;
/// docs/protocol.md and docs/cia402.md, "Response times": at most 0.95 and
/// 0.545 ms), above the latest send the emulated board showed in three runs of
/// the cia402 board test (camtrack 0.346, cia402 0.530 ms; docs/cia402.md).
inline constexpr double kDeadlineBudgetCamtrackS = 0.0009;
inline constexpr double kDeadlineBudgetCia402S = 0.000545;

struct WatchdogParams {
    int leader_stale_cycles = 3;  ///< no new valid leader sample for more cycles: holding
    /// The leader's speed bound.  A sample further from the estimator's prediction at
    /// its measurement time than this speed times the time since the last accepted
    /// sample (plus leader_jump_margin_m) is a jump; the estimate's speed never exceeds it.
    double leader_max_speed_mps = 2.0;
    double leader_jump_margin_m = 0.01;  ///< plus this margin
    /// A sample whose measurement time is less than this after the last accepted
    /// one's, or that advanced less than half as much as the receive times did, is
    /// rejected (RejectCounters::leader_time): a leader clock that stalls or
    /// jitters would otherwise squeeze the fit's time base.
    double leader_min_interval_s = 0.001;
    /// The estimate is extrapolated at most this far beyond the newest sample.
    double leader_max_extrapolation_s = 0.1;
    /// An estimate outside this box (base frame, m) is not used: holding.
    Vec3 leader_workspace_min = Vec3(-4.0, -4.0, -2.0);
    Vec3 leader_workspace_max = Vec3(4.0, 4.0, 4.0);
    double hold_predict_s = 0.1;   ///< holding: follow the prediction this long, then stop (0: stop at once)
    int drive_timeout_cycles = 2;  ///< drive feedback missing this many consecutive cycles: fault
    /// The drives' own SYNC watchdog, in cycles: a drive that sees no SYNC for
    /// longer stops.  A gap between two of the follower's cycles longer than this
    /// is a stall (TimingStats::stalls): the follower takes the drives as at rest.
    double drive_sync_timeout_cycles = 1.5;
    /// A drive feedback whose position is further from that drive's last accepted
    /// one than v_max * (time between the two + one cycle) + this margin is
    /// rejected (RejectCounters::feedback_implausible): no drive moves that fast.
    double feedback_jump_margin_rad = 0.002;
    /// View supervision (a flag, not a fault): while tracking a target slower than
    /// view_stuck_target_speed_mps, a view error above view_stuck_deg that did not
    /// decrease by view_stuck_progress_deg over view_stuck_window_s (0.1 .. 6 s)
    /// raises CTRL_STATUS's ViewErrorStuck (e.g. a joint limit holds the camera).
    double view_stuck_deg = 10.0;
    double view_stuck_window_s = 2.0;
    double view_stuck_progress_deg = 2.0;
    double view_stuck_target_speed_mps = 0.1;
    /// Alive counters: a step of 1 .. counter_max_step is accepted (step - 1 frames
    /// lost); a repeat or any other step is rejected.  1 .. 8.
    int counter_max_step = 5;
    double following_error_rad = 0.02;    ///< allowed |reported - commanded| at rest, rad
    double following_error_lag_s = 0.05;  ///< plus this many seconds of the commanded speed
    /// A cycle whose frames leave later than this after its start overran; 0: the
    /// profile's own (kDeadlineBudgetCamtrackS, kDeadlineBudgetCia402S; deadline_budget_s()).
    double deadline_budget_s = 0.0;
    int overrun_fault_cycles = 3;  ///< this many consecutive overruns: controlled stop, fault
    /// Fault is left only on an operator's acknowledge (OPERATOR_CMD), unless this
    /// is set: then healthy for recovery_cycles means start-up again by itself
    /// (reported at start-up and in CTRL_STATUS).  Off by default.
    bool auto_recovery = false;
    int recovery_cycles = 250;  ///< auto_recovery: healthy this many cycles, then start-up again
    /// After an acknowledge, wait at most this many cycles for the drives to leave
    /// their fault (the reset is sent on SYNC); then the acknowledge is refused.
    int ack_timeout_cycles = 50;
};

/// Which protocol the drive bus speaks (docs/protocol.md, docs/cia402.md).
enum class BusProfile : std::uint8_t {
    Camtrack = 0,  ///< camtrack's own protocol (docs/protocol.md, version 2): CMD_A/CMD_B increments, DRIVE_FB, SYNC
                   ///< with state
    Cia402 = 1,    ///< CANopen CiA 402 drives in cyclic synchronous position (canopen::Master)
};
const char* to_string(BusProfile p);

struct FollowerConfig {
    BusProfile profile = BusProfile::Camtrack;
    /// cia402: the drives' node ids and scaling, heartbeat and bring-up bounds.
    /// cycle_us must equal control.cycle_s.
    canopen::MasterConfig canopen;
    ControllerParams control;
    EstimatorParams estimator;
    WatchdogParams watchdog;
    proto::Ids ids;
    int status_period_cycles = 25;  ///< CTRL_STATUS + one CTRL_DIAG page every this many cycles
};

enum class ConfigError : std::uint8_t {
    Ok = 0,
    Controller,      ///< ControllerParams refused (see Follower::controller_error())
    Ids,             ///< proto::valid(ids) is false
    Watchdog,        ///< a watchdog value out of range
    StatusPeriod,    ///< status_period_cycles not in [1, 10000]
    IncrementRange,  ///< v_max * T exceeds what a CMD frame can carry (0.13 rad)
    Quantum,         ///< control.increment_quantum differs from the protocol's 2e-6 rad
    Canopen,         ///< cia402: canopen::check() refused (see Follower::canopen_error()) or cycle_us != cycle
    IdCollision,     ///< cia402: a camtrack frame's id is in a node's predefined connection set (Follower::collision())
    AutoRecovery,    ///< cia402 with watchdog.auto_recovery: refused (CANopen faults latch until acknowledged)
    Profile,         ///< the bus profile is unknown, or not the profile of the drive bus given to configure()
    Estimator,       ///< an estimator parameter out of range (window, lead_s)
};
const char* to_string(ConfigError e);

/// The deadline budget `c` gives: watchdog.deadline_budget_s, or where that is 0
/// the default of c.profile.
inline double deadline_budget_s(const FollowerConfig& c) {
    if (c.watchdog.deadline_budget_s != 0.0) return c.watchdog.deadline_budget_s;
    return c.profile == BusProfile::Cia402 ? kDeadlineBudgetCia402S : kDeadlineBudgetCamtrackS;
}

}  // namespace camtrack
