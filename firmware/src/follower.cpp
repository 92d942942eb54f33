// Follower: the cycle (follower.hpp) - its timing, the increment, send.  Its
// other parts: follower_setup.cpp (configure), follower_receive.cpp (every
// frame received, the cycle's conditions), follower_supervise.cpp (the
// reactions and one handler per state), follower_report.cpp (CTRL_STATUS,
// CTRL_DIAG, view supervision).
#include "camtrack/follower.hpp"

#include <algorithm>
#include <cmath>

namespace camtrack {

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

void Follower::choose_increment(std::uint64_t t_ns, hal::Clock& clock) {
    VecJ dq = VecJ::Zero();
    std::uint16_t flags = 0;
    enable_ = false;
    const std::uint64_t s0 = clock.now_ns();
    switch (state_) {
        case ControllerState::Startup:
            if (traits_.absolute_targets) {
                // absolute targets: a drive that follows holds the last target it
                // was sent (its actual lags it by the servo lag after motion);
                // a drive that does not follow, or whose first report already
                // says it follows (enabled before this bring-up, holding a target
                // the follower never sent), takes its actual position
                for (int i = 0; i < kJoints; ++i) {
                    if (drive_status_[i] != DriveState::Enabled || !fb_seen_[i] || !target_known_[i]) {
                        q_cmd_[i] = q_fb_[i];
                        target_known_[i] = fb_seen_[i];
                    }
                }
            } else {
                q_cmd_ = q_fb_;
            }
            dq_prev_ = ddq_prev_ = VecJ::Zero();
            enable_ = !stop_requested_;
            break;
        case ControllerState::Fault: dq_prev_ = ddq_prev_ = VecJ::Zero(); break;
        case ControllerState::Tracking:
        case ControllerState::Holding: {
            enable_ = true;
            const bool predict = state_ == ControllerState::Tracking ||
                                 (config_.estimator.feedforward &&
                                  seconds(t_ns) - seconds(hold_since_ns_) <= config_.watchdog.hold_predict_s);
            StepInput in;
            in.q = q_cmd_;
            in.dq_prev = dq_prev_;
            in.ddq_prev = ddq_prev_;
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
                dq = controller_.stop_increment(q_cmd_, dq_prev_, ddq_prev_, &flags, &residue_);
            }
            break;
        }
        case ControllerState::Stopping:
            enable_ = true;
            // (with the residue: a stop released slower than J would pass zero)
            dq = controller_.stop_increment(q_cmd_, dq_prev_, ddq_prev_, &flags, &residue_);
            break;
    }
    if (state_ == ControllerState::Startup || state_ == ControllerState::Fault) residue_ = VecJ::Zero();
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
    ddq_prev_ = dq - dq_prev_;
    dq_prev_ = dq;
    dq_ = dq;
    // at rest: no increment and no change of it (a last change the jerk bound
    // still has to release is not rest)
    at_rest_ = dq.isZero(0.0) && ddq_prev_.isZero(0.0);
    record_.flags = flags;
}
void Follower::send_all(hal::CanBus& bus) {
    DriveOrder o;
    o.cycle = cycle_index_;
    o.t_ns = record_.t_ns;
    o.state = state_;
    o.enable = enable_;
    o.fault_reset = fault_reset_;
    o.stop_requested = stop_requested_;
    o.q_cmd = &q_cmd_;
    o.dq = &dq_;
    const std::uint64_t n = static_cast<std::uint64_t>(config_.status_period_cycles);
    const std::uint64_t phase = cycle_index_ % n;
    o.status_frames = phase == 0 || phase == n / 2;  // (send_status: CTRL_STATUS, CTRL_DIAG)
    rejects_.tx_failed += drives_->send(o, bus);
    send_status(bus);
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
        dq_prev_ = ddq_prev_ = VecJ::Zero();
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
            dq_prev_ = ddq_prev_ = VecJ::Zero();  // (supervise() above already used the increment before)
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
    const std::uint64_t sent = end > t_ns ? end - t_ns : 0;
    timing_.send_hist.add(sent);
    if (sent > timing_.send_late_ns_hwm) timing_.send_late_ns_hwm = sent;
    const double budget_ns = config_.watchdog.deadline_budget_s * 1e9;
    if (static_cast<double>(sent) > budget_ns) {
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
