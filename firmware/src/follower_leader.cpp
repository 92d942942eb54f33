// Follower: the leader's and the operator's frames (LEADER_A/B, OPERATOR_CMD)
// and the leader estimate the step uses.
#include "camtrack/follower.hpp"

namespace camtrack {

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
}  // namespace camtrack
