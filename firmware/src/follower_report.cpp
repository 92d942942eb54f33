// Follower: what it reports - CTRL_STATUS and CTRL_DIAG every status period,
// and the view-error supervision behind CTRL_STATUS's ViewErrorStuck.
#include "camtrack/follower.hpp"

namespace camtrack {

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
}  // namespace camtrack
