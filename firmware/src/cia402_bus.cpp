#include "camtrack/cia402_bus.hpp"

#include <cmath>

#include "camtrack/param_ranges.hpp"

namespace camtrack {

proto::Ids cia402_default_ids() {
    // 0x1E0..0x1E4: TPDO1 of nodes 96..100 in the predefined connection set,
    // so free on a bus whose nodes are 1..95 and 127 (the master's default)
    proto::Ids ids;
    ids.operator_cmd = 0x1E0;
    ids.leader_a = 0x1E1;
    ids.leader_b = 0x1E2;
    ids.ctrl_status = 0x1E3;
    ids.ctrl_diag = 0x1E4;
    return ids;
}

bool find_collision(const proto::Ids& ids, const canopen::MasterConfig& c, IdCollision& out) {
    struct Own {
        const char* name;
        std::uint32_t id;
    };
    const Own own[] = {{"LEADER_A", ids.leader_a},
                       {"LEADER_B", ids.leader_b},
                       {"CTRL_STATUS", ids.ctrl_status},
                       {"CTRL_DIAG", ids.ctrl_diag},
                       {"OPERATOR_CMD", ids.operator_cmd}};
    for (const Own& o : own) {
        for (int i = 0; i <= kJoints; ++i) {
            const std::uint8_t node = i < kJoints ? c.drives[i].node : c.master_node;
            const canopen::PredefinedUse u = canopen::predefined_use(static_cast<std::uint16_t>(o.id), node);
            if (u == canopen::PredefinedUse::None) continue;
            out.frame = o.name;
            out.id = o.id;
            out.node = node;
            out.use = u;
            return true;
        }
    }
    return false;
}

ConfigError Cia402Bus::configure(const RobotModel& model, const FollowerConfig& c) {
    if (c.profile != BusProfile::Cia402) return ConfigError::Profile;
    double range = 0.0;  // every position the limits allow must map into the drives' counts
    for (int i = 0; i < kJoints; ++i)
        range = std::max(range, std::max(std::abs(model.limits.q_min[i]), std::abs(model.limits.q_max[i])));
    refusal_ = {};
    // derived, not configured: a missing TPDO is held as long as the follower
    // tolerates a missing report.  Whatever the caller left in the field is not
    // checked (it names no key the user wrote); drive_timeout_cycles' own range
    // (1..1000, Follower::configure checks it first) is what makes this fit.
    const int hold = c.watchdog.drive_timeout_cycles - 1;
    // (not a static_assert: the sanitizers' builds do not take the table's
    // pointer comparisons as constant; tests/test_param_ranges.cpp checks that
    // drive_timeout_cycles - 1 fits MasterConfig::tpdo_hold_cycles)
    const params::Range* const kTimeout = params::find("WatchdogParams::drive_timeout_cycles");
    if (!kTimeout->contains(static_cast<double>(c.watchdog.drive_timeout_cycles))) {
        // (only when called without Follower::configure: then the key the value comes from is named)
        refusal_ = {kTimeout, -1, static_cast<double>(c.watchdog.drive_timeout_cycles), false};
        return ConfigError::Watchdog;
    }
    canopen::MasterConfig given = c.canopen;
    given.tpdo_hold_cycles = static_cast<std::uint16_t>(hold);
    canopen_error_ = canopen::check(given, range, &refusal_);
    if (canopen_error_ != canopen::MasterConfigError::Ok) return ConfigError::Canopen;
    if (std::abs(static_cast<double>(c.canopen.cycle_us) * 1e-6 - c.control.cycle_s) > 1e-9) {
        canopen_error_ = canopen::MasterConfigError::CyclePeriod;
        refusal_ = {params::find("MasterConfig::cycle_us"), -1, static_cast<double>(c.canopen.cycle_us) * 1e-6, true};
        return ConfigError::Canopen;
    }
    collision_ = IdCollision{};
    if (find_collision(c.ids, c.canopen, collision_)) return ConfigError::IdCollision;
    if (c.watchdog.auto_recovery) return ConfigError::AutoRecovery;  // CANopen faults need the operator
    c_ = given;
    master_.configure(c_);
    master_.start();
    return ConfigError::Ok;
}

bool Cia402Bus::take_sample(int drive, DriveSample& s) {
    canopen::TpdoReport v;
    if (!master_.take_report(drive, v)) return false;
    const canopen::PowerState ps = canopen::power_state(v.statusword);
    s.drive = drive;
    s.q = canopen::to_rad(c_.drives[drive].scaling, v.actual);
    s.state = ps == canopen::PowerState::OperationEnabled ? DriveState::Enabled
              : ps == canopen::PowerState::Fault || ps == canopen::PowerState::FaultReactionActive
                  ? DriveState::Fault
                  : DriveState::Disabled;
    s.following_error = ps == canopen::PowerState::OperationEnabled && (v.statusword & canopen::sw::kFollowingError);
    s.fault_code = 0;
    s.rx_ns = v.rx_ns;
    return true;
}

BusFault Cia402Bus::fault() const {
    switch (master_.fault().kind) {
        case canopen::MasterFault::None: return BusFault::None;
        case canopen::MasterFault::HeartbeatLost:
        case canopen::MasterFault::NmtState: return BusFault::Lost;
        case canopen::MasterFault::Rebooted: return BusFault::Rebooted;
        case canopen::MasterFault::Emcy:
            // a drive that rebooted behind the latched EMCY needs bring-up again
            return master_.unconfigured_drive() ? BusFault::Rebooted : BusFault::Emergency;
        default: return BusFault::Startup;  // bring-up, SDO, enable timeout
    }
}

std::uint32_t Cia402Bus::send(const DriveOrder& o, hal::CanBus& bus) {
    // start-up walks the drives up to operation enabled; while moving a drive
    // that left it is never re-enabled behind the follower's back (its target
    // would jump from where it stopped to the commanded position)
    canopen::Demand d = canopen::Demand::Run;
    if (o.state == proto::ControllerState::Fault)
        d = o.fault_reset ? canopen::Demand::FaultReset : canopen::Demand::QuickStop;
    else if (o.state == proto::ControllerState::Startup)
        d = o.stop_requested ? canopen::Demand::QuickStop : canopen::Demand::Enable;
    std::int32_t targets[kJoints];
    for (int i = 0; i < kJoints; ++i) {
        if (!canopen::to_counts(c_.drives[i].scaling, (*o.q_cmd)[i], targets[i])) {
            targets[i] = 0;  // unreachable: configure() checked that the limits map into counts
            d = canopen::Demand::QuickStop;
        }
    }
    master_.cycle(o.t_ns, d, targets, bus, o.status_frames);
    return 0;  // the master counts its own (MasterCounters::tx_failed)
}

int Cia402Bus::rx_filters(RxFilter* out, int max) const {
    // every drive's EMCY, TPDO1, SDO answers and heartbeat / boot-up
    int n = 0;
    for (const canopen::DriveNode& d : c_.drives)
        for (std::uint32_t base : {canopen::kIdEmcyBase, canopen::kIdTpdo1, canopen::kIdSdoTx, canopen::kIdHeartbeat}) {
            if (n < max) out[n] = {base + d.node, 0x7FF};
            ++n;
        }
    return n;
}

}  // namespace camtrack
