#include "camtrack/follower.hpp"

#include <algorithm>
#include <cmath>

namespace camtrack {

namespace {
constexpr int kMaxFramesPerCycle = 256;  // bound the receive loop; the rest waits in the queue

bool within(double v, double lo, double hi) { return v >= lo && v <= hi; }
}  // namespace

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
    }
    return "unknown";
}

const char* to_string(BusProfile p) {
    switch (p) {
        case BusProfile::CamtrackV1: return "camtrack-v1";
        case BusProfile::Cia402: return "cia402";
    }
    return "unknown";
}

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

ConfigError Follower::configure(const RobotModel& model, const FollowerConfig& c) {
    configured_ = false;
    controller_error_ = controller_.configure(model, c.control);
    if (controller_error_ != ParamError::Ok) return ConfigError::Controller;
    if (!proto::valid(c.ids)) return ConfigError::Ids;
    const WatchdogParams& w = c.watchdog;
    if (!(w.leader_stale_cycles >= 1 && w.leader_stale_cycles <= 10000) || !(w.leader_max_speed_mps > 0.0) ||
        !(w.leader_jump_margin_m >= 0.0) || !within(w.hold_predict_s, 0.0, 10.0) ||
        !(w.drive_timeout_cycles >= 1 && w.drive_timeout_cycles <= 1000) || !(w.following_error_rad > 0.0) ||
        !within(w.following_error_lag_s, 0.0, 10.0) || !(w.deadline_budget_s > 0.0) || !(w.overrun_fault_cycles >= 1) ||
        !(w.recovery_cycles >= 1) || !(w.ack_timeout_cycles >= 1 && w.ack_timeout_cycles <= 100000) ||
        !within(w.view_stuck_deg, 0.0, 180.0) || !within(w.view_stuck_window_s, 0.1, 6.0) ||
        !within(w.view_stuck_progress_deg, 0.0, 180.0) || !(w.view_stuck_target_speed_mps >= 0.0) ||
        !within(w.leader_min_interval_s, 1e-6, 1.0) || !within(w.leader_max_extrapolation_s, 1e-3, 1.0) ||
        !within(w.drive_sync_timeout_cycles, 1.0, 100.0) || !within(w.feedback_jump_margin_rad, 0.0, 1.0) ||
        !(w.counter_max_step >= 1 && w.counter_max_step <= 8) || !w.leader_workspace_min.allFinite() ||
        !w.leader_workspace_max.allFinite() || !(w.leader_workspace_min.array() < w.leader_workspace_max.array()).all())
        return ConfigError::Watchdog;
    if (!(c.status_period_cycles >= 1 && c.status_period_cycles <= 10000)) return ConfigError::StatusPeriod;
    const double qmax = static_cast<double>(proto::kIncrementScale.raw_max) / proto::kIncrementScale.counts_per_unit;
    for (int i = 0; i < kJoints; ++i)
        if (controller_.max_increment()[i] > qmax) return ConfigError::IncrementRange;
    if (std::abs(c.control.increment_quantum * proto::kIncrementScale.counts_per_unit - 1.0) > 1e-9)
        return ConfigError::Quantum;
    if (c.profile == BusProfile::Cia402) {
        double range = 0.0;  // every position the limits allow must map into the drives' counts
        for (int i = 0; i < kJoints; ++i)
            range = std::max(range, std::max(std::abs(model.limits.q_min[i]), std::abs(model.limits.q_max[i])));
        canopen_error_ = canopen::check(c.canopen, range);
        if (canopen_error_ != canopen::MasterConfigError::Ok) return ConfigError::Canopen;
        if (std::abs(static_cast<double>(c.canopen.cycle_us) * 1e-6 - c.control.cycle_s) > 1e-9) {
            canopen_error_ = canopen::MasterConfigError::CyclePeriod;
            return ConfigError::Canopen;
        }
        collision_ = IdCollision{};
        if (find_collision(c.ids, c.canopen, collision_)) return ConfigError::IdCollision;
        if (c.watchdog.auto_recovery) return ConfigError::AutoRecovery;  // CANopen faults need the operator
    } else if (c.profile != BusProfile::CamtrackV1) {
        return ConfigError::Ids;
    }
    config_ = c;
    if (c.profile == BusProfile::Cia402) {
        master_.configure(c.canopen);
        master_.start();
    }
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

double Follower::seconds(std::uint64_t t_ns) const {
    return static_cast<double>(static_cast<std::int64_t>(t_ns - t0_ns_)) * 1e-9;
}

namespace {
bool is_fault(FaultCode f) { return f != FaultCode::None && f != FaultCode::StopRequested; }
}  // namespace

void Follower::raise_fault(FaultCode f) {
    if (is_fault(f) && !is_fault(fault_)) {
        ++fault_count_;
        last_fault_ = f;
    }
    fault_ = f;
}

void Follower::enter(ControllerState s, FaultCode f) {
    if (s != state_) ++state_changes_;
    state_ = s;
    if (s == ControllerState::Startup) {
        fault_ = FaultCode::None;
        for (bool& e : enabled_in_startup_) e = false;
    } else if (f != FaultCode::None)
        raise_fault(f);
    healthy_cycles_ = 0;
    ack_wait_ = 0;
}

void Follower::receive_all(hal::CanBus& bus) {
    hal::CanFrame f;
    for (int n = 0; n < kMaxFramesPerCycle; ++n) {
        const hal::IoResult r = bus.receive(f);
        if (r != hal::IoResult::Ok) break;
        if (cia402() && master_.on_frame(f, f.timestamp_ns)) continue;
        proto::Message m;
        switch (proto::decode(config_.ids, f, m)) {
            case proto::DecodeResult::Ok: break;
            case proto::DecodeResult::UnknownId: ++rejects_.unknown_id; continue;
            case proto::DecodeResult::WrongLength: ++rejects_.wrong_length; continue;
            case proto::DecodeResult::CrcMismatch: ++rejects_.crc_mismatch; continue;
            case proto::DecodeResult::OutOfRange: ++rejects_.out_of_range; continue;
        }
        if (cia402() && (m.kind == proto::Kind::Sync || m.kind == proto::Kind::CommandA ||
                         m.kind == proto::Kind::CommandB || m.kind == proto::Kind::DriveFeedback)) {
            ++rejects_.unknown_id;  // protocol v1's drive frames are not part of this profile
            continue;
        }
        if (m.kind == proto::Kind::Sync || m.kind == proto::Kind::CommandA || m.kind == proto::Kind::CommandB ||
            m.kind == proto::Kind::CtrlStatus || m.kind == proto::Kind::CtrlDiag) {
            ++rejects_.not_for_us;
            continue;
        }
        if (m.kind == proto::Kind::DriveFeedback &&
            !(cycle_index_ > 0 && m.counter == (cycle_index_ - 1) % proto::kCounterModulo)) {
            // a feedback answers the last SYNC sent (cycle k - 1): an older one is a
            // replay, or too late to be of use (that drive then misses this cycle)
            ++rejects_.feedback_not_current;
            continue;
        }
        // the alive window first, storing nothing; the counter is stored only once
        // the content passed too, so a refused frame cannot move the window
        const std::size_t stream = proto::stream_of(m);
        const proto::AliveResult a = alive_.classify(stream, m.counter);
        if (a.status == proto::AliveStatus::Repeated) {
            ++rejects_.counter_repeated;
            continue;
        }
        if (a.status == proto::AliveStatus::OutOfWindow) {
            ++rejects_.counter_out_of_window;
            continue;
        }
        if (!handle(m, f)) continue;
        alive_.accept(stream, m.counter);
        if (a.status == proto::AliveStatus::Skipped) rejects_.counter_skipped += a.missed;
    }
}

bool Follower::in_workspace(const Vec3& p) const {
    const WatchdogParams& w = config_.watchdog;
    return (p.array() >= w.leader_workspace_min.array()).all() && (p.array() <= w.leader_workspace_max.array()).all();
}

bool Follower::leader_estimate(std::uint64_t t_ns, Vec3& p, Vec3& v) const {
    return estimator_.estimate(seconds(t_ns), p, v) && in_workspace(p);
}

bool Follower::handle(const proto::Message& m, const hal::CanFrame& f) {
    const std::uint64_t rx = f.timestamp_ns ? f.timestamp_ns : record_.t_ns;
    switch (m.kind) {
        case proto::Kind::DriveFeedback:
            return take_feedback(m.feedback.drive, m.feedback.position, m.feedback.status, m.feedback.fault_code, rx);
        case proto::Kind::LeaderA:
            if (leader_a_pending_) ++rejects_.leader_b_missing;  // the previous A never got its B
            leader_a_ = m.leader_a;
            leader_a_counter_ = m.counter;
            leader_a_pending_ = true;
            return true;
        case proto::Kind::LeaderB: {
            if (!leader_a_pending_ || m.counter != leader_a_counter_) {
                // a framing gap (its LEADER_A lost), not a refused content: the counter
                // is stored, so that a duplicate of this frame is still a repeat
                ++rejects_.leader_incomplete;
                leader_a_pending_ = false;
                return true;
            }
            leader_a_pending_ = false;
            if (!leader_a_.valid) return true;  // the leader says its data is not valid: as if missing
            const WatchdogParams& w = config_.watchdog;
            const double t_meas = seconds(rx) - m.leader_b.age;
            const Vec3 p(leader_a_.x, leader_a_.y, m.leader_b.z);
            if (estimator_.count() > 0) {
                const double dt = t_meas - estimator_.last_time();
                const double dt_rx = seconds(rx) - seconds(leader_rx_ns_);
                // measurement times must advance by the minimum, and at least half as
                // fast as the samples arrive (a leader clock that stalls or jitters)
                if (!(dt >= w.leader_min_interval_s) || !(dt >= 0.5 * dt_rx)) {
                    ++rejects_.leader_time;
                    return false;
                }
                // against the prediction, with an allowance that grows with the time since
                // the last accepted sample
                const double allowed = w.leader_max_speed_mps * dt + w.leader_jump_margin_m;
                if (!((p - estimator_.predict(t_meas)).norm() <= allowed)) {
                    ++rejects_.leader_jump;
                    return false;
                }
                // samples older than the extrapolation horizon cannot predict: start afresh
                if (dt > w.leader_max_extrapolation_s) estimator_.reset();
            }
            if (estimator_.push(t_meas, p)) {
                leader_fresh_ = true;
                leader_rx_ns_ = rx;
            }
            return true;
        }
        case proto::Kind::OperatorCmd:
            if (m.operator_cmd.action == proto::OperatorAction::Acknowledge)
                ack_received_ = true;
            else
                op_stop_received_ = true;
            return true;
        default: return true;
    }
}

bool Follower::take_feedback(int i, double q, proto::DriveStatus s, std::uint8_t code, std::uint64_t rx) {
    if (fb_seen_[i]) {
        // no drive moves faster than its v_max: a position further from the last
        // accepted one than that allows (one cycle of timing slack) is not its own
        const double dt = static_cast<double>(static_cast<std::int64_t>(rx - fb_rx_ns_[i])) * 1e-9;
        const double T = config_.control.cycle_s;
        const double vmax = (controller_.max_increment()[i] + config_.control.increment_quantum) / T;
        const double allowed = vmax * ((dt > 0.0 ? dt : 0.0) + T) + config_.watchdog.feedback_jump_margin_rad;
        if (!(std::abs(q - q_fb_[i]) <= allowed)) {
            ++rejects_.feedback_implausible;
            return false;
        }
    }
    q_fb_[i] = q;
    drive_status_[i] = s;
    drive_fault_code_[i] = code;
    fb_fresh_[i] = true;
    fb_seen_[i] = true;
    fb_rx_ns_[i] = rx;
    return true;
}

void Follower::take_master_feedback() {
    for (int i = 0; i < kJoints; ++i) {
        if (!master_.take_fresh(i)) continue;
        const canopen::DriveView& v = master_.drive(i);
        const canopen::PowerState ps = canopen::power_state(v.statusword);
        const proto::DriveStatus s =
            ps == canopen::PowerState::OperationEnabled ? proto::DriveStatus::Enabled
            : ps == canopen::PowerState::Fault || ps == canopen::PowerState::FaultReactionActive
                ? proto::DriveStatus::Fault
                : proto::DriveStatus::Disabled;
        const double q = canopen::to_rad(config_.canopen.drives[i].scaling, v.actual);
        if (take_feedback(i, q, s, 0, v.rx_ns))
            following_bit_[i] =
                ps == canopen::PowerState::OperationEnabled && (v.statusword & canopen::sw::kFollowingError);
    }
}

FaultCode Follower::master_fault() const {
    if (!cia402()) return FaultCode::None;
    switch (master_.fault().kind) {
        case canopen::MasterFault::None: return FaultCode::None;
        case canopen::MasterFault::HeartbeatLost:
        case canopen::MasterFault::NmtState: return FaultCode::DriveLost;
        case canopen::MasterFault::Rebooted: return FaultCode::DriveRebooted;
        case canopen::MasterFault::Emcy: return FaultCode::DriveEmergency;
        default: return FaultCode::DriveStartup;  // bring-up, SDO, enable timeout
    }
}

void Follower::supervise(std::uint64_t t_ns, hal::CanBus& bus) {
    const WatchdogParams& w = config_.watchdog;
    if (cia402()) {
        take_master_feedback();
        master_.supervise(t_ns);  // heartbeat bounds due now: raised in this cycle
    }
    // cia402: before the drives run (bring-up), no feedback is expected
    const bool drives_expected = !cia402() || master_.running();
    // drives
    bool timeout = false, drive_fault = false, drive_disabled = false, any_missing = false;
    for (int i = 0; i < kJoints; ++i) {
        if (!drives_expected) fb_fresh_[i] = true;  // (not counted as missing; fb_seen_ stays false)
        if (fb_fresh_[i])
            fb_missing_[i] = 0;
        else if (fb_missing_[i] < 1000000)
            ++fb_missing_[i];
        fb_fresh_[i] = false;
        if (fb_missing_[i] > 0) any_missing = true;
        if (fb_missing_[i] >= w.drive_timeout_cycles) {
            timeout = true;
            alive_.resync(3 + static_cast<std::size_t>(i));  // take the drive up again when it returns
        }
        if (drive_status_[i] == proto::DriveStatus::Fault) drive_fault = true;
        if (drive_status_[i] == proto::DriveStatus::Disabled) drive_disabled = true;
    }
    if (any_missing && cycle_index_ > 0) ++rejects_.drive_timeouts;
    bool following = false;
    if (state_ == ControllerState::Tracking || state_ == ControllerState::Holding ||
        state_ == ControllerState::Stopping) {
        for (int i = 0; i < kJoints; ++i) {
            // after a stall the first feedback still lags the motion before it
            const double dq_lag = std::max(std::abs(dq_prev_[i]), std::abs(dq_before_stall_[i]));
            const double bound = w.following_error_rad + dq_lag / config_.control.cycle_s * w.following_error_lag_s;
            if (std::abs(q_fb_[i] - q_cmd_[i]) > bound) following = true;
            if (following_bit_[i]) following = true;  // cia402: the drive's own following error window
        }
    }
    // leader
    if (leader_fresh_)
        leader_missing_ = 0;
    else if (leader_missing_ < 1000000)
        ++leader_missing_;
    leader_fresh_ = false;
    if (leader_missing_ > w.leader_stale_cycles) {
        alive_.resync(9);  // take LEADER_A and LEADER_B up again when the leader returns
        alive_.resync(10);
    }
    Vec3 lp, lv;
    const bool outside = estimator_.count() > 0 && !leader_estimate(t_ns, lp, lv);
    const bool leader_stale = leader_missing_ > w.leader_stale_cycles || outside;
    // bus
    const hal::BusCounters bc = bus.counters();
    rejects_.bus_errors += bc.error_frames - last_bus_.error_frames;
    rejects_.rx_overflow += bc.rx_overflow - last_bus_.rx_overflow;
    last_bus_ = bc;
    const hal::BusState bs = bus.state();
    const bool off = bs == hal::BusState::BusOff, down = bs == hal::BusState::Down;
    const bool overrun = timing_.consecutive_overruns >= static_cast<std::uint32_t>(w.overrun_fault_cycles);

    // the operator's commands of this cycle: taken now, so that none is left over
    // to act later (e.g. after a bus-off)
    const bool op_stop = op_stop_received_;
    bool ack = ack_received_;
    op_stop_received_ = ack_received_ = false;
    fault_reset_ = false;
    if (ack && (state_ != ControllerState::Fault || off || down)) ++rejects_.operator_ignored;

    // reactions, most severe first
    if (off || down) {
        // nothing reaches the drives: their own watchdog stops them (docs/safety.md)
        if (state_ != ControllerState::Fault)
            enter(ControllerState::Fault, off ? FaultCode::BusOff : FaultCode::BusDown);
        at_rest_ = true;
        dq_prev_ = VecJ::Zero();
        healthy_cycles_ = 0;
        return;
    }
    // cia402: a latched CANopen fault is cleared only by an acknowledge the
    // follower accepts.  One that left the drives unconfigured or unaccounted
    // for (reboot, lost, bring-up) restarts the whole bring-up, which is then
    // its health check (a drive still missing fails it, named); an EMCY is
    // cleared only when nothing else holds but the drive's own fault (reset next)
    if (cia402() && ack && state_ == ControllerState::Fault && master_fault() != FaultCode::None) {
        const bool emcy = master_.fault().kind == canopen::MasterFault::Emcy;
        if (overrun || (emcy && (timeout || following))) {
            ++rejects_.operator_refused;  // another fault condition still holds: the latch stays
            ack = false;
        } else if (master_.acknowledge()) {
            ++acknowledges_;
            estimator_.reset();
            for (int i = 0; i < kJoints; ++i) {
                fb_seen_[i] = false;  // the bring-up starts afresh: no status or position from before it
                drive_status_[i] = proto::DriveStatus::Disabled;
            }
            enter(ControllerState::Startup);
            return;
        }
    }
    const FaultCode mcode = master_fault();
    const FaultCode drive_code =
        timeout                    ? FaultCode::DriveTimeout
        : mcode != FaultCode::None ? mcode
        : drive_fault              ? FaultCode::DriveFault
        : drive_disabled && state_ != ControllerState::Startup && state_ != ControllerState::Fault
            ? FaultCode::DriveDisabled
        : following ? FaultCode::FollowingError
        : overrun   ? FaultCode::DeadlineOverrun
                    : FaultCode::None;
    switch (state_) {
        case ControllerState::Startup: {
            if (stop_requested_) return;
            if (op_stop) {
                enter(ControllerState::Fault, FaultCode::OperatorStop);
                return;
            }
            if (drive_code == FaultCode::DriveFault || drive_code == FaultCode::DeadlineOverrun ||
                mcode != FaultCode::None) {
                enter(ControllerState::Fault, drive_code);
                return;
            }
            if (cia402()) {
                // a drive that was enabled in this start-up and left it (stopped by
                // itself) is not walked up again without the operator
                for (int i = 0; i < kJoints; ++i) {
                    if (!fb_seen_[i] || fb_missing_[i] != 0) continue;  // only a status that answers this cycle
                    if (drive_status_[i] == proto::DriveStatus::Enabled)
                        enabled_in_startup_[i] = true;
                    else if (enabled_in_startup_[i]) {
                        enter(ControllerState::Fault, FaultCode::DriveDisabled);
                        return;
                    }
                }
            }
            bool ready = !leader_stale && estimator_.count() > 0 && drives_expected;
            for (int i = 0; i < kJoints; ++i)
                ready = ready && fb_seen_[i] && fb_missing_[i] == 0 && drive_status_[i] == proto::DriveStatus::Enabled;
            if (!ready) return;
            for (int i = 0; i < kJoints; ++i) {
                if (!(q_fb_[i] >= controller_.soft_min()[i] && q_fb_[i] <= controller_.soft_max()[i])) {
                    enter(ControllerState::Fault, FaultCode::JointOutsideLimits);
                    return;
                }
            }
            if (!cia402()) q_cmd_ = q_fb_;  // (cia402: q_cmd_ is the target the enabled drives hold)
            dq_prev_ = VecJ::Zero();
            enter(ControllerState::Tracking);
            return;
        }
        case ControllerState::Tracking:
        case ControllerState::Holding:
            if (drive_code != FaultCode::None) {
                enter(ControllerState::Stopping, drive_code);
                return;
            }
            if (op_stop) {
                enter(ControllerState::Stopping, FaultCode::OperatorStop);
                return;
            }
            if (stop_requested_) {
                enter(ControllerState::Stopping, FaultCode::StopRequested);
                return;
            }
            if (state_ == ControllerState::Tracking && leader_stale) {
                enter(ControllerState::Holding);
                hold_since_ns_ = t_ns;
            } else if (state_ == ControllerState::Holding && leader_missing_ == 0 && !outside) {
                enter(ControllerState::Tracking);
            }
            return;
        case ControllerState::Stopping:
            // a fault while stopping is reported (and latched) but the ramp goes on
            if (drive_code != FaultCode::None && !is_fault(fault_)) raise_fault(drive_code);
            if (op_stop && !is_fault(fault_)) raise_fault(FaultCode::OperatorStop);
            if (at_rest_) {
                if (fault_ == FaultCode::StopRequested)
                    enter(ControllerState::Startup);
                else
                    enter(ControllerState::Fault, fault_);
            }
            return;
        case ControllerState::Fault: {
            // healthy: no fault condition holds (a feedback missing for fewer than
            // drive_timeout_cycles is not one), and every drive has answered
            bool healthy = drive_code == FaultCode::None;
            bool drive_faulted = false;
            for (int i = 0; i < kJoints; ++i) {
                healthy = healthy && fb_seen_[i];
                drive_faulted = drive_faulted || drive_status_[i] == proto::DriveStatus::Fault;
            }
            if (stop_requested_) return;
            // the only condition left is a drive's own fault (it needs the reset)
            const bool drive_only = drive_code == FaultCode::DriveFault && [&] {
                for (int i = 0; i < kJoints; ++i)
                    if (!fb_seen_[i]) return false;
                return true;
            }();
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
            if (ack) {
                if (healthy || drive_only) {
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
            return;
        }
    }
}

void Follower::choose_increment(std::uint64_t t_ns, hal::Clock& clock) {
    VecJ dq = VecJ::Zero();
    std::uint16_t flags = 0;
    enable_ = false;
    const std::uint64_t s0 = clock.now_ns();
    switch (state_) {
        case ControllerState::Startup:
            if (cia402()) {
                // absolute targets: a drive that follows holds the last target it
                // was sent (its actual lags it by the servo lag after motion);
                // only a drive that does not follow takes its actual position
                for (int i = 0; i < kJoints; ++i)
                    if (drive_status_[i] != proto::DriveStatus::Enabled || !fb_seen_[i]) q_cmd_[i] = q_fb_[i];
            } else {
                q_cmd_ = q_fb_;
            }
            dq_prev_ = VecJ::Zero();
            enable_ = !stop_requested_;
            break;
        case ControllerState::Fault: dq_prev_ = VecJ::Zero(); break;
        case ControllerState::Tracking:
        case ControllerState::Holding: {
            enable_ = true;
            const bool predict = state_ == ControllerState::Tracking ||
                                 (config_.estimator.feedforward &&
                                  seconds(t_ns) - seconds(hold_since_ns_) <= config_.watchdog.hold_predict_s);
            StepInput in;
            in.q = q_cmd_;
            in.dq_prev = dq_prev_;
            in.residue = residue_;
            if (predict && estimator_.count() > 0 && !leader_estimate(t_ns, in.target.p, in.target.v))
                ++rejects_.leader_outside_workspace;  // not used: the step below decelerates
            if (predict && leader_estimate(t_ns, in.target.p, in.target.v)) {
                StepOutput out;
                controller_.step(in, out);
                dq = out.dq;
                residue_ = out.residue;
                flags = out.flags;
                record_.p_est = in.target.p;
                record_.v_est = in.target.v;
            } else {
                dq = controller_.stop_increment(q_cmd_, dq_prev_, &flags);
                residue_ = VecJ::Zero();
            }
            break;
        }
        case ControllerState::Stopping:
            enable_ = true;
            dq = controller_.stop_increment(q_cmd_, dq_prev_, &flags);
            break;
    }
    if (state_ != ControllerState::Tracking && state_ != ControllerState::Holding) residue_ = VecJ::Zero();
    const std::uint64_t s1 = clock.now_ns();
    const std::uint64_t step_ns = s1 - s0;
    timing_.step_hist.add(step_ns);
    if (step_ns > timing_.step_ns_hwm) timing_.step_ns_hwm = step_ns;
    record_.step_ns = static_cast<std::uint32_t>(step_ns);
    // integrate exactly what crosses the bus
    for (int i = 0; i < kJoints; ++i) {
        std::int32_t raw = 0;
        if (proto::quantize_increment(dq[i], raw) != proto::EncodeResult::Ok)
            raw = 0;  // unreachable: configure() checked
        dq[i] = proto::increment_from_raw(raw);
    }
    q_cmd_ += dq;
    dq_prev_ = dq;
    dq_ = dq;
    at_rest_ = dq.isZero(0.0);
    record_.flags = flags;
}

void Follower::supervise_view() {
    if (state_ != ControllerState::Tracking) {
        view_count_ = view_tick_ = 0;
        view_stuck_ = false;
        return;
    }
    if (++view_tick_ < view_every_) return;
    view_tick_ = 0;
    Kinematics k;
    forward_kinematics(controller_.model(), q_cmd_, k);
    Target tg;
    tg.p = record_.p_est;
    view_error_deg_ = view_error(k, tg) * (180.0 / kPi);
    view_ring_[view_head_] = view_error_deg_;
    view_head_ = (view_head_ + 1) % kViewRing;
    if (view_count_ < kViewRing) ++view_count_;
    const WatchdogParams& w = config_.watchdog;
    view_stuck_ = false;
    if (view_count_ > view_window_) {
        const double before = view_ring_[(view_head_ + kViewRing - 1 - view_window_) % kViewRing];
        view_stuck_ = view_error_deg_ > w.view_stuck_deg && before - view_error_deg_ < w.view_stuck_progress_deg &&
                      record_.v_est.norm() < w.view_stuck_target_speed_mps;
    }
    if (view_stuck_) ++timing_.view_stuck_samples;
}

void Follower::send(hal::CanBus& bus, const hal::CanFrame& f) {
    if (bus.send(f) != hal::IoResult::Ok) ++rejects_.tx_failed;
}

void Follower::send_cia402(hal::CanBus& bus) {
    // start-up walks the drives up to operation enabled; while moving a drive
    // that left it is never re-enabled behind the follower's back (its target
    // would jump from where it stopped to the commanded position)
    canopen::Demand d = canopen::Demand::Run;
    if (state_ == ControllerState::Fault)
        d = fault_reset_ ? canopen::Demand::FaultReset : canopen::Demand::QuickStop;
    else if (state_ == ControllerState::Startup)
        d = stop_requested_ ? canopen::Demand::QuickStop : canopen::Demand::Enable;
    std::int32_t targets[kJoints];
    for (int i = 0; i < kJoints; ++i) {
        const canopen::DriveScaling& sc = config_.canopen.drives[i].scaling;
        if (!canopen::to_counts(sc, q_cmd_[i], targets[i])) {
            targets[i] = 0;  // unreachable: configure() checked that the limits map into counts
            d = canopen::Demand::QuickStop;
        }
    }
    master_.cycle(record_.t_ns, d, targets, bus);
}

void Follower::send_all(hal::CanBus& bus) {
    if (cia402()) {
        send_cia402(bus);
        send_status(bus);
        return;
    }
    const std::uint8_t ctr = static_cast<std::uint8_t>(cycle_index_ % proto::kCounterModulo);
    hal::CanFrame f;
    proto::Command ca, cb;
    ca.enable = cb.enable = enable_;
    for (int i = 0; i < 3; ++i) {
        ca.dq[i] = dq_[i];
        cb.dq[i] = dq_[i + 3];
    }
    if (proto::encode_command(config_.ids, proto::CommandGroup::A, ca, ctr, f) == proto::EncodeResult::Ok)
        send(bus, f);
    else
        ++rejects_.tx_failed;
    if (proto::encode_command(config_.ids, proto::CommandGroup::B, cb, ctr, f) == proto::EncodeResult::Ok)
        send(bus, f);
    else
        ++rejects_.tx_failed;
    proto::Sync s;
    s.state = state_;
    s.cycle = static_cast<std::uint16_t>(cycle_index_ & 0xFFFFu);
    s.fault_reset = fault_reset_;
    if (proto::encode_sync(config_.ids, s, ctr, f) == proto::EncodeResult::Ok) send(bus, f);
    send_status(bus);
}

void Follower::send_status(hal::CanBus& bus) {
    hal::CanFrame f;
    // CTRL_STATUS and CTRL_DIAG count their own frames (+1 per frame of the id)
    const std::uint64_t n = static_cast<std::uint64_t>(config_.status_period_cycles);
    const std::uint64_t phase = cycle_index_ % n;
    if (phase == 0) {
        proto::CtrlStatus st;
        st.state = state_;
        st.fault_code = static_cast<std::uint8_t>(is_fault(fault_) ? fault_ : FaultCode::None);
        st.last_fault = static_cast<std::uint8_t>(last_fault_);
        st.fault_count = fault_count_;
        st.flags = static_cast<std::uint8_t>(
            (config_.watchdog.auto_recovery ? proto::kStatusAutoRecovery : 0u) |
            (state_ == ControllerState::Fault && !config_.watchdog.auto_recovery ? proto::kStatusAwaitingAck : 0u) |
            (view_stuck_ ? proto::kStatusViewErrorStuck : 0u));
        st.cycle_time_hwm = static_cast<double>(timing_.cycle_ns_hwm) * 1e-9;
        if (proto::encode_ctrl_status(config_.ids, st, status_counter_, f) == proto::EncodeResult::Ok) send(bus, f);
        status_counter_ = static_cast<std::uint8_t>((status_counter_ + 1) % proto::kCounterModulo);
    }
    if (phase == n / 2 && (n >= 2 || phase == 0)) {
        proto::CtrlDiag d;
        d.page = diag_page_;
        const RejectCounters& r = rejects_;
        switch (diag_page_) {
            case 0:
                d.value[0] = r.unknown_id;
                d.value[1] = r.wrong_length;
                d.value[2] = r.crc_mismatch;
                break;
            case 1:
                d.value[0] = r.counter_repeated;
                d.value[1] = r.counter_skipped;
                d.value[2] = r.out_of_range;
                break;
            case 2:
                d.value[0] = r.leader_jump;
                d.value[1] = r.drive_timeouts;
                d.value[2] = r.bus_errors;
                break;
            case 3:
                d.value[0] = r.rx_overflow;
                d.value[1] = r.tx_failed;
                d.value[2] =
                    static_cast<std::uint32_t>(timing_.step_ns_hwm > 0xFFFFFFFFu ? 0xFFFFFFFFu : timing_.step_ns_hwm);
                break;
            case 4:
                d.value[0] = timing_.overruns;
                d.value[1] = timing_.stalls;
                d.value[2] = static_cast<std::uint32_t>((timing_.step_ns_hwm + 999u) / 1000u > 0xFFFFFFFFu
                                                            ? 0xFFFFFFFFu
                                                            : (timing_.step_ns_hwm + 999u) / 1000u);
                break;
            case 5:
                d.value[0] = r.counter_out_of_window;
                d.value[1] = r.feedback_not_current;
                d.value[2] = r.feedback_implausible;
                break;
            default:
                d.value[0] = r.leader_time;
                d.value[1] = r.leader_outside_workspace;
                d.value[2] = r.operator_refused;
                break;
        }
        diag_page_ = static_cast<std::uint8_t>((diag_page_ + 1) % proto::kDiagPages);
        if (proto::encode_ctrl_diag(config_.ids, d, diag_counter_, f) == proto::EncodeResult::Ok) send(bus, f);
        diag_counter_ = static_cast<std::uint8_t>((diag_counter_ + 1) % proto::kCounterModulo);
    }
}

void Follower::cycle(std::uint64_t t_ns, hal::CanBus& bus, hal::Clock& clock) {
    if (!configured_) return;
    const std::uint64_t start = clock.now_ns();
    if (!have_t0_) {
        t0_ns_ = t_ns;
        have_t0_ = true;
    }
    record_.t_ns = t_ns;
    // a gap since the previous cycle longer than the drives' SYNC watchdog: the
    // drives stopped on their own (their reference is the sum of the increments
    // received, so the commanded position still holds; their speed is zero).
    // Nominal times and the actual time since the last SYNC left both count: a
    // late wake-up delays this cycle's SYNC as much as a skipped period does.
    if (cycle_index_ > 0) {
        const std::uint64_t gap_nominal = t_ns - last_cycle_ns_;
        const std::uint64_t gap_actual = start > last_sync_sent_ns_ ? start - last_sync_sent_ns_ : 0;
        const std::uint64_t gap = gap_nominal > gap_actual ? gap_nominal : gap_actual;
        stalled_ =
            static_cast<double>(gap) > config_.watchdog.drive_sync_timeout_cycles * config_.control.cycle_s * 1e9;
    }
    if (stalled_) {
        ++timing_.stalls;
        dq_before_stall_ = dq_prev_;  // the following-error bound keeps its lag allowance for a cycle
        dq_prev_ = VecJ::Zero();
        residue_ = VecJ::Zero();
    } else {
        dq_before_stall_ = VecJ::Zero();
    }
    last_cycle_ns_ = t_ns;
    receive_all(bus);
    supervise(t_ns, bus);
    // once more right before the step: the drives see the gap from SYNC to SYNC,
    // and this cycle's SYNC leaves after the step, so a gap measured at the
    // cycle's start misses the time spent receiving and supervising (80 to
    // 100 us on the board); measured here, only the step's own time is left
    if (!stalled_ && cycle_index_ > 0) {
        const std::uint64_t now = clock.now_ns();
        const double gap = static_cast<double>(now > last_sync_sent_ns_ ? now - last_sync_sent_ns_ : 0);
        if (gap > config_.watchdog.drive_sync_timeout_cycles * config_.control.cycle_s * 1e9) {
            stalled_ = true;
            ++timing_.stalls;
            dq_prev_ = VecJ::Zero();  // (supervise() above already used the increment before)
            residue_ = VecJ::Zero();
        }
    }
    choose_increment(t_ns, clock);
    supervise_view();
    send_all(bus);
    const std::uint64_t end = clock.now_ns();
    last_sync_sent_ns_ = end;  // the SYNC left at most this late
    const std::uint64_t cyc = end - start;
    const std::uint64_t late = start > t_ns ? start - t_ns : 0;
    timing_.cycle_hist.add(cyc);
    timing_.wake_hist.add(late);
    if (cyc > timing_.cycle_ns_hwm) timing_.cycle_ns_hwm = cyc;
    if (late > timing_.wake_late_ns_hwm) timing_.wake_late_ns_hwm = late;
    const double budget_ns = config_.watchdog.deadline_budget_s * 1e9;
    if (static_cast<double>(end > t_ns ? end - t_ns : 0) > budget_ns) {
        ++timing_.overruns;
        ++timing_.consecutive_overruns;
    } else {
        timing_.consecutive_overruns = 0;
    }
    ++timing_.cycles;
    record_.cycle = cycle_index_;
    record_.state = state_;
    record_.fault = fault_;
    record_.q_cmd = q_cmd_;
    record_.dq = dq_;
    record_.q_fb = q_fb_;
    record_.cycle_ns = static_cast<std::uint32_t>(cyc > 0xFFFFFFFFu ? 0xFFFFFFFFu : cyc);
    ++cycle_index_;
}

}  // namespace camtrack
