// Follower::supervise: the cycle's conditions (follower_receive.cpp collects
// the drives' and the leader's), the bus state, overruns and the operator's
// commands; the reactions every state shares, then the handler of the current
// state (docs/safety.md's table).
#include <algorithm>
#include <cmath>

#include "camtrack/follower.hpp"

namespace camtrack {

FaultCode Follower::bus_fault() const {
    switch (drives_->fault()) {
        case BusFault::None: return FaultCode::None;
        case BusFault::Startup: return FaultCode::DriveStartup;
        case BusFault::Lost: return FaultCode::DriveLost;
        case BusFault::Emergency: return FaultCode::DriveEmergency;
        case BusFault::Rebooted: return FaultCode::DriveRebooted;
    }
    return FaultCode::DriveStartup;
}

void Follower::supervise(std::uint64_t t_ns, hal::CanBus& bus) {
    Conditions c;
    collect_drives(t_ns, c);
    collect_leader(t_ns, c);
    // bus
    const hal::BusCounters bc = bus.counters();
    rejects_.bus_errors += bc.error_frames - last_bus_.error_frames;
    rejects_.rx_overflow += bc.rx_overflow - last_bus_.rx_overflow;
    last_bus_ = bc;
    const hal::BusState bs = bus.state();
    const bool off = bs == hal::BusState::BusOff, down = bs == hal::BusState::Down;
    c.overrun = timing_.consecutive_overruns >= static_cast<std::uint32_t>(config_.watchdog.overrun_fault_cycles);

    // the operator's commands of this cycle: taken now, so that none is left over
    // to act later (e.g. after a bus-off)
    c.op_stop = op_stop_received_;
    c.ack = ack_received_;
    op_stop_received_ = ack_received_ = false;
    fault_reset_ = false;
    if (c.ack && (state_ != ControllerState::Fault || off || down)) ++rejects_.operator_ignored;

    // reactions, most severe first
    if (off || down) {
        // nothing reaches the drives: their own watchdog stops them (docs/safety.md)
        if (state_ != ControllerState::Fault)
            enter(ControllerState::Fault, off ? FaultCode::BusOff : FaultCode::BusDown);
        at_rest_ = true;
        dq_prev_ = ddq_prev_ = VecJ::Zero();
        healthy_cycles_ = 0;
        return;
    }
    // a latched fault of the drive bus is cleared only by an acknowledge the
    // follower accepts.  One that left the drives unconfigured or unaccounted
    // for (reboot, lost, bring-up) restarts the whole bring-up, which is then
    // its health check (a drive still missing fails it, named); an emergency is
    // cleared only when nothing else holds but the drive's own fault (reset next)
    if (c.ack && state_ == ControllerState::Fault && drives_->fault() != BusFault::None) {
        const bool emcy = drives_->fault() == BusFault::Emergency;
        if (c.overrun || (emcy && (c.timeout || c.following))) {
            ++rejects_.operator_refused;  // another fault condition still holds: the latch stays
            c.ack = false;
        } else if (drives_->acknowledge()) {
            ++acknowledges_;
            estimator_.reset();
            for (int i = 0; i < kJoints; ++i) {
                fb_seen_[i] = false;  // the bring-up starts afresh: no status or position from before it
                target_known_[i] = false;
                drive_status_[i] = DriveState::Disabled;
            }
            enter(ControllerState::Startup);
            return;
        }
    }
    // the fault priority: the first condition that holds names the fault
    c.bus = bus_fault();
    c.drive = c.timeout                  ? FaultCode::DriveTimeout
              : c.bus != FaultCode::None ? c.bus
              : c.drive_fault            ? FaultCode::DriveFault
              : c.drive_disabled && state_ != ControllerState::Startup && state_ != ControllerState::Fault
                  ? FaultCode::DriveDisabled
              : c.following ? FaultCode::FollowingError
              : c.overrun   ? FaultCode::DeadlineOverrun
                            : FaultCode::None;
    switch (state_) {
        case ControllerState::Startup: on_startup(c); return;
        case ControllerState::Tracking:
        case ControllerState::Holding: on_moving(t_ns, c); return;
        case ControllerState::Stopping: on_stopping(c); return;
        case ControllerState::Fault: on_fault(c); return;
    }
}

void Follower::on_startup(const Conditions& c) {
    if (stop_requested_) return;
    if (c.op_stop) {
        enter(ControllerState::Fault, FaultCode::OperatorStop);
        return;
    }
    if (c.drive == FaultCode::DriveFault || c.drive == FaultCode::DeadlineOverrun || c.bus != FaultCode::None) {
        enter(ControllerState::Fault, c.drive);
        return;
    }
    if (traits_.enable_once) {
        // a drive that was enabled in this start-up and left it (stopped by
        // itself) is not walked up again without the operator
        for (int i = 0; i < kJoints; ++i) {
            if (!fb_seen_[i] || fb_missing_[i] != 0) continue;  // only a status that answers this cycle
            if (drive_status_[i] == DriveState::Enabled)
                enabled_in_startup_[i] = true;
            else if (enabled_in_startup_[i]) {
                enter(ControllerState::Fault, FaultCode::DriveDisabled);
                return;
            }
        }
    }
    bool ready = !c.leader_stale && estimator_.count() > 0 && c.drives_expected;
    for (int i = 0; i < kJoints; ++i)
        ready = ready && fb_seen_[i] && fb_missing_[i] == 0 && drive_status_[i] == DriveState::Enabled;
    if (!ready) return;
    for (int i = 0; i < kJoints; ++i) {
        if (!(q_fb_[i] >= controller_.soft_min()[i] && q_fb_[i] <= controller_.soft_max()[i])) {
            enter(ControllerState::Fault, FaultCode::JointOutsideLimits);
            return;
        }
    }
    if (!traits_.absolute_targets) q_cmd_ = q_fb_;  // (else q_cmd_ is the target the enabled drives hold)
    dq_prev_ = ddq_prev_ = VecJ::Zero();
    enter(ControllerState::Tracking);
}

void Follower::on_moving(std::uint64_t t_ns, const Conditions& c) {
    if (c.drive != FaultCode::None) {
        enter(ControllerState::Stopping, c.drive);
        return;
    }
    if (c.op_stop) {
        enter(ControllerState::Stopping, FaultCode::OperatorStop);
        return;
    }
    if (stop_requested_) {
        enter(ControllerState::Stopping, FaultCode::StopRequested);
        return;
    }
    if (state_ == ControllerState::Tracking && c.leader_stale) {
        enter(ControllerState::Holding);
        hold_since_ns_ = t_ns;
    } else if (state_ == ControllerState::Holding && leader_missing_ == 0 && !c.outside) {
        enter(ControllerState::Tracking);
    }
}

void Follower::on_stopping(const Conditions& c) {
    // a fault while stopping is reported (and latched) but the ramp goes on
    if (c.drive != FaultCode::None && !is_fault(fault_)) raise_fault(c.drive);
    if (c.op_stop && !is_fault(fault_)) raise_fault(FaultCode::OperatorStop);
    if (at_rest_) {
        if (fault_ == FaultCode::StopRequested)
            enter(ControllerState::Startup);
        else
            enter(ControllerState::Fault, fault_);
    }
}

void Follower::on_fault(const Conditions& c) {
    const WatchdogParams& w = config_.watchdog;
    // healthy: no fault condition holds (a feedback missing for fewer than
    // drive_timeout_cycles is not one), and every drive has answered
    bool healthy = c.drive == FaultCode::None;
    bool drive_faulted = false, all_seen = true;
    for (int i = 0; i < kJoints; ++i) {
        all_seen = all_seen && fb_seen_[i];
        drive_faulted = drive_faulted || drive_status_[i] == DriveState::Fault;
    }
    healthy = healthy && all_seen;
    if (stop_requested_) return;
    // the only condition left is a drive's own fault (it needs the reset)
    const bool drive_only = c.drive == FaultCode::DriveFault && all_seen;
    if (w.auto_recovery) {
        // configured: restart by itself after recovery_cycles of health (a
        // drive's fault is reset first, by the SYNC's fault-reset bit)
        if (healthy || drive_only) {
            if (++healthy_cycles_ >= w.recovery_cycles) {
                if (drive_faulted) {
                    fault_reset_ = true;
                } else {
                    estimator_.reset();
                    enter(ControllerState::Startup);
                }
            }
        } else {
            healthy_cycles_ = 0;
        }
        return;
    }
    // latched: only an operator's acknowledge restarts.  A drive's fault is
    // reset on that acknowledge by the SYNC's fault-reset bit (one rising edge).
    if (c.ack) {
        if (healthy || drive_only) {
            // one still waiting for the drive did not restart: refused, and counted
            if (ack_wait_ > 0) ++rejects_.operator_refused;
            ack_wait_ = w.ack_timeout_cycles;
            fault_reset_ = drive_faulted;
        } else {
            ++rejects_.operator_refused;  // a fault condition still holds
        }
    }
    if (ack_wait_ > 0) {
        if (healthy) {
            ++acknowledges_;
            estimator_.reset();
            enter(ControllerState::Startup);
        } else if (!drive_only || --ack_wait_ == 0) {
            ack_wait_ = 0;  // the drive did not leave its fault, or another fault came
            ++rejects_.operator_refused;
        }
    }
}

}  // namespace camtrack
