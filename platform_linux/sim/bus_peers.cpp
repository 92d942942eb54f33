#include "bus_peers.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace camtrack::sim {

bool FaultPlan::any() const {
    return drop_feedback > 0 || drop_leader > 0 || corrupt_feedback > 0 || corrupt_leader > 0 ||
           duplicate_feedback > 0 || duplicate_leader > 0 || leader_stop_from_s >= 0 || silent_drive >= 0 ||
           fault_drive >= 0 || jump_at_s >= 0 || sto_drive >= 0 || stuck_drive >= 0 || replay_feedback > 0;
}

BusPeers::BusPeers(const PeerOptions& o) : o_(o), plant_(o.drives), rec_(o.model.limits.v_max), rng_(o.faults.seed) {
    // the jerk bound the follower keeps: the model's, else the firmware's default
    // for the protocol's increment quantum
    const double T = o.cycle_s;
    for (int i = 0; i < kJoints; ++i)
        jmax_[i] = default_jerk(o.model.limits.j_max[i], o.model.limits.a_max[i],
                                1.0 / proto::kIncrementScale.counts_per_unit, T) *
                   (T * T * T);
    plant_.reset(o.scenario.q0);
    q_ref_ = o.scenario.q0;
    if (o.profile == BusProfile::Cia402) {
        Cia402Options c;
        c.model = o.model;
        c.q0 = o.scenario.q0;
        c.servo = o.drives;
        c.faults = o.cia402;
        for (int i = 0; i < kJoints; ++i) {
            c.node[i] = o.node[i];
            c.scaling[i] = o.scaling[i];
        }
        cia_ = std::make_unique<Cia402Drives>(c);
    }
}

hal::CanFrame BusPeers::corrupted(const hal::CanFrame& f, unsigned bit) {
    hal::CanFrame c = f;
    const unsigned nbits = 8u * (f.len > 1 ? f.len - 1u : 1u);
    bit %= nbits;
    c.data[1 + bit / 8] = static_cast<std::uint8_t>(c.data[1 + bit / 8] ^ (1u << (bit % 8)));
    return c;
}

void BusPeers::send(hal::CanBus& bus, const hal::CanFrame& f, double now_s, double p_drop, double p_corrupt,
                    double p_dup) {
    if (now_s < o_.faults.shares_from_s || now_s >= o_.faults.shares_to_s) {
        bus.send(f);
        return;
    }
    if (p_drop > 0 && u_(rng_) < p_drop) {
        ++stats_.injected_drop;
        return;
    }
    if (p_corrupt > 0 && u_(rng_) < p_corrupt) {
        ++stats_.injected_corrupt;
        bus.send(corrupted(f, static_cast<unsigned>(rng_() % 64u)));
        return;
    }
    bus.send(f);
    if (p_dup > 0 && u_(rng_) < p_dup) {
        ++stats_.injected_duplicate;
        bus.send(f);
    }
}

void BusPeers::on_frame(const hal::CanFrame& f, double now_s, hal::CanBus& bus) {
    proto::Message m;
    if (cia_) {
        if (cia_->on_frame(f, now_s, bus)) {
            if (f.id == canopen::kIdSync && f.len == 0) on_sync_cia402(now_s);
            return;
        }
        if (proto::decode(o_.ids, f, m) != proto::DecodeResult::Ok) {
            ++stats_.rejected_frames;
            return;
        }
        if (m.kind == proto::Kind::CtrlStatus) reported_state_ = static_cast<int>(m.status.state);
        return;
    }
    if (proto::decode(o_.ids, f, m) != proto::DecodeResult::Ok) {
        ++stats_.rejected_frames;
        return;
    }
    switch (m.kind) {
        case proto::Kind::CommandA:
        case proto::Kind::CommandB: {
            const int g = m.kind == proto::Kind::CommandA ? 0 : 1;
            have_cmd_[g] = true;
            cmd_counter_[g] = m.counter;
            cmd_[g] = m.command;
            return;
        }
        case proto::Kind::Sync: on_sync(m, now_s, bus); return;
        default: return;  // our own frames, status, diag
    }
}

void BusPeers::on_sync(const proto::Message& m, double now_s, hal::CanBus& bus) {
    ++stats_.syncs;
    const int st = static_cast<int>(m.sync.state);
    if (st >= 0 && st < 5) ++stats_.state_cycles[st];
    const double T = o_.cycle_s;
    // the drives move until now with the previous cycle's increments; a drive
    // that sees no SYNC for 1.5 cycles stops on its own (drive watchdog)
    if (last_sync_s_ >= 0) {
        const double gap = now_s - last_sync_s_;
        plant_.advance(gap);  // the reference stops at the end of the increment
        if (gap > 1.5 * T) {
            // the drives stopped: the next increment is checked against rest
            dq_prev_ = ddq_prev_ = VecJ::Zero();
            have_prev_ = have_a_ = true;
            ++stats_.drive_watchdog_stops;
        }
    }
    last_sync_s_ = now_s;
    const FaultPlan& fp = o_.faults;
    // a drive leaves its fault only on the rising edge of the SYNC's fault-reset bit
    const bool reset_edge = m.sync.fault_reset && !last_fault_reset_;
    last_fault_reset_ = m.sync.fault_reset;
    if (reset_edge) {
        ++stats_.fault_reset_edges;
        for (int i = 0; i < kJoints; ++i) {
            if (status_[i] != proto::DriveStatus::Fault) continue;
            status_[i] = proto::DriveStatus::Disabled;
            fault_code_[i] = 0;
        }
    }
    VecJ dq = VecJ::Zero();
    for (int i = 0; i < kJoints; ++i) {
        const int g = i / 3;
        if (!have_cmd_[g] || cmd_counter_[g] != m.counter) {
            ++stats_.commands_missing;
            continue;
        }
        const proto::Command& c = cmd_[g];
        if (!c.enable) {
            if (status_[i] != proto::DriveStatus::Fault) status_[i] = proto::DriveStatus::Disabled;  // a fault stays
            continue;
        }
        if (status_[i] == proto::DriveStatus::Fault) continue;
        if (i == fp.sto_drive && fp.sto_at_s >= 0 && now_s >= fp.sto_at_s) {
            stats_.injected_sto = 1;  // safe torque off: disabled, holding, whatever is commanded
            status_[i] = proto::DriveStatus::Disabled;
            continue;
        }
        status_[i] = proto::DriveStatus::Enabled;
        if (i == fp.stuck_drive && fp.stuck_at_s >= 0 && now_s >= fp.stuck_at_s) {
            stats_.injected_stuck = 1;  // reports Enabled, does not move
            continue;
        }
        const double d = c.dq[i % 3];
        const double qn = q_ref_[i] + d;
        if (std::abs(d) > o_.model.limits.v_max[i] * T * (1.0 + 1e-9) || qn > o_.model.limits.q_max[i] ||
            qn < o_.model.limits.q_min[i]) {
            status_[i] = proto::DriveStatus::Fault;
            fault_code_[i] = 1;
            ++stats_.commands_refused;
            continue;
        }
        dq[i] = d;
        ++stats_.commands_applied;
    }
    if (fp.fault_drive >= 0 && fp.fault_drive < kJoints && now_s >= fp.fault_at_s && fp.fault_at_s >= 0 &&
        status_[fp.fault_drive] == proto::DriveStatus::Enabled && !fault_injected_) {
        fault_injected_ = true;  // once: after the fault reset, the drive works again
        status_[fp.fault_drive] = proto::DriveStatus::Fault;
        fault_code_[fp.fault_drive] = 2;
    }
    // invariants, from what crossed the bus: the commanded increments (CMD
    // frames of this cycle), whatever the drives then did with them
    {
        const bool both = have_cmd_[0] && have_cmd_[1] && cmd_counter_[0] == m.counter && cmd_counter_[1] == m.counter;
        if (m.sync.state == proto::ControllerState::Startup || m.sync.state == proto::ControllerState::Fault)
            cmd_pos_ = plant_.actual();  // the follower takes its commanded position from the feedback
        if (both && cmd_[0].enable && cmd_[1].enable) {
            const VecJ lo = o_.model.limits.q_min.array() + o_.limit_margin;
            const VecJ hi = o_.model.limits.q_max.array() - o_.limit_margin;
            for (int i = 0; i < kJoints; ++i) {
                const double d = cmd_[i / 3].dq[i % 3];
                const double vmax = o_.model.limits.v_max[i] * T, amax = o_.model.limits.a_max[i] * T * T;
                const double qn = cmd_pos_[i] + d;
                // the position to the feedback's resolution: the follower takes its
                // commanded position from the drives' reported one (1e-6 rad,
                // DRIVE_FB), this check from the plant's own
                const double pos_tol = 1.0 / proto::kPositionScale.counts_per_unit + 1e-9;
                bool bad = !std::isfinite(d) || std::abs(d) > vmax + 1e-12 ||
                           (d != 0 && (qn > hi[i] + pos_tol || qn < lo[i] - pos_tol));
                if (have_prev_) bad = bad || std::abs(d - dq_prev_[i]) > amax + 1e-9;
                // the jerk bound: the third difference of the commanded positions
                if (have_prev_ && have_a_) bad = bad || std::abs(d - dq_prev_[i] - ddq_prev_[i]) > jmax_[i] + 1e-9;
                if (bad) {
                    ++stats_.invariant_violations;
                    if (notes_.size() < 5) {
                        char b[256];
                        std::snprintf(b, sizeof b,
                                      "t=%.3f state=%d joint %d: dq=%.7g (max %.7g) prev=%.7g (max change %.7g) "
                                      "change before %.7g (max jerk %.7g) q=%.10g in [%.10g, %.10g]",
                                      now_s, st, i + 1, d, vmax, have_prev_ ? dq_prev_[i] : 0.0, amax,
                                      have_a_ ? ddq_prev_[i] : 0.0, jmax_[i], qn, lo[i], hi[i]);
                        notes_.push_back(b);
                    }
                }
                cmd_pos_[i] = qn;
                ddq_prev_[i] = d - dq_prev_[i];
                dq_prev_[i] = d;
            }
            have_a_ = have_prev_;
            have_prev_ = true;
        } else if (both) {
            dq_prev_ = ddq_prev_ = VecJ::Zero();  // disabled: zero increments
            have_prev_ = have_a_ = true;
        } else {
            have_prev_ = have_a_ = false;  // no command this cycle: the drives held on their own
        }
    }
    q_ref_ += dq;
    plant_.command(dq, T);
    // feedback (and, if planned, a replay of a frame two SYNCs old after it)
    for (int i = 0; i < kJoints; ++i) {
        fb_hist_ok_[1][i] = fb_hist_ok_[0][i];
        fb_hist_[1][i] = fb_hist_[0][i];
        fb_hist_ok_[0][i] = false;
        if (i == fp.silent_drive && now_s >= fp.silent_from_s && now_s < fp.silent_to_s) {
            ++stats_.injected_silent_cycles;
            continue;
        }
        proto::DriveFeedback fb;
        fb.drive = static_cast<std::uint8_t>(i);
        fb.status = status_[i];
        fb.fault_code = status_[i] == proto::DriveStatus::Fault ? fault_code_[i] : 0;
        fb.position = plant_.actual()[i];
        hal::CanFrame f;
        if (proto::encode_drive_feedback(o_.ids, fb, m.counter, f) == proto::EncodeResult::Ok) {
            send(bus, f, now_s, fp.drop_feedback, fp.corrupt_feedback, fp.duplicate_feedback);
            ++stats_.feedback_sent;
            if (fp.replay_feedback > 0 && fb_hist_ok_[1][i] && now_s >= fp.shares_from_s && now_s < fp.shares_to_s &&
                u_(rng_) < fp.replay_feedback) {
                bus.send(fb_hist_[1][i]);
                ++stats_.injected_replay;
            }
            fb_hist_[0][i] = f;
            fb_hist_ok_[0][i] = true;
        }
    }
    // record the state at this SYNC, after the feedback is on the bus: the
    // recorder's storage is reserved before the run (reserve_samples), and if a
    // run outlasts it, its growth does not delay the drives' answers
    record(now_s, dq, st);
}

void BusPeers::on_sync_cia402(double now_s) {
    // the drives answered already (Cia402Drives::on_frame); the invariants, from
    // the target positions that crossed the bus, for every drive that followed
    // them: steps within v_max T, changes of step within a_max T^2, targets
    // within the soft limits; with a tolerance of the counts' rounding
    ++stats_.syncs;
    const int st = reported_state_;
    if (st >= 0 && st < 5) ++stats_.state_cycles[st];
    const double T = o_.cycle_s;
    // a SYNC gap beyond the drives' watchdog: they stopped, the next step is from rest
    if (last_sync_s_ >= 0 && now_s - last_sync_s_ > 1.5 * T)
        for (int i = 0; i < kJoints; ++i) prev_d_[i] = prev_a_[i] = 0.0;
    last_sync_s_ = now_s;
    VecJ dq = VecJ::Zero();
    const VecJ lo = o_.model.limits.q_min.array() + o_.limit_margin;
    const VecJ hi = o_.model.limits.q_max.array() - o_.limit_margin;
    for (int i = 0; i < kJoints; ++i) {
        // a drive that followed at the last SYNC: this SYNC's target is checked,
        // whether the drive took it or refused it
        const double t = cia_->target_rad(i);
        const double tol = 2.5 / canopen::counts_per_rad(o_.scaling[i]);
        if (!have_t_[i]) {
            if (cia_->following(i)) {
                // enabled from standstill: its first target against where it stands,
                // the next step against rest
                const double vmax = o_.model.limits.v_max[i] * T;
                if (!(std::abs(t - cia_->actual()[i]) <= vmax + tol)) {
                    ++stats_.invariant_violations;
                    if (notes_.size() < 5) {
                        char b[200];
                        std::snprintf(b, sizeof b,
                                      "t=%.3f joint %d: enabled with target %.7g, %.7g from its actual (max %.7g)",
                                      now_s, i + 1, t, t - cia_->actual()[i], vmax);
                        notes_.push_back(b);
                    }
                }
                have_t_[i] = true;
                prev_t_[i] = t;
                prev_d_[i] = prev_a_[i] = 0.0;
            }
            continue;
        }
        if (cia_->nmt(i) != canopen::NmtState::Operational) {
            // not operational: it takes no RPDO, so its latched target is not what
            // crossed the bus this cycle (nothing to check)
            have_t_[i] = false;
            continue;
        }
        if (!cia_->following(i)) have_t_[i] = false;  // (checked once more, below)
        const double d = t - prev_t_[i];
        const double vmax = o_.model.limits.v_max[i] * T, amax = o_.model.limits.a_max[i] * T * T;
        // (the third difference of targets rounded to counts: up to 4 counts off)
        const bool bad = !std::isfinite(d) || std::abs(d) > vmax + tol || std::abs(d - prev_d_[i]) > amax + tol ||
                         std::abs(d - prev_d_[i] - prev_a_[i]) > jmax_[i] + 1.6 * tol ||
                         (d != 0 && (t > hi[i] + tol || t < lo[i] - tol));
        if (bad) {
            ++stats_.invariant_violations;
            if (notes_.size() < 5) {
                char b[256];
                std::snprintf(b, sizeof b,
                              "t=%.3f joint %d: target step %.7g (max %.7g) prev %.7g (max change %.7g) "
                              "target %.7g in [%.7g, %.7g]",
                              now_s, i + 1, d, vmax, prev_d_[i], amax, t, lo[i], hi[i]);
                notes_.push_back(b);
            }
        }
        dq[i] = d;
        prev_a_[i] = d - prev_d_[i];
        prev_d_[i] = d;
        prev_t_[i] = t;
    }
    record(now_s, dq, st);
}

void BusPeers::record(double now_s, const VecJ& dq, int st) {
    const double T = o_.cycle_s;
    const VecJ& q = cia_ ? cia_->actual() : plant_.actual();
    Sample s;
    s.t = now_s;
    {
        Kinematics k;
        forward_kinematics(o_.model, q, k);
        Target t;
        t.p = o_.scenario.leader(now_s);
        s.angle_error_deg = view_error(k, t) * 180.0 / kPi;
        s.p = t.p;
    }
    s.q = q;
    s.qdot = dq / T;
    s.state = st;
    rec_.add(s);
}

double BusPeers::leader_due() const {
    if (!o_.publish_leader) return 1e300;  // nothing to publish
    return static_cast<double>(next_sample_) * o_.leader_period_s + o_.leader_delay_s;
}

double BusPeers::next_due() const {
    const double drives = cia_ ? cia_->next_due() : 1e300;  // (cia402: the drives' timers)
    return std::min(drives, leader_due());
}

void BusPeers::poll(double now_s, hal::CanBus& bus) {
    const FaultPlan& fp = o_.faults;
    if (cia_) cia_->poll(now_s, bus);
    while (leader_due() <= now_s + 1e-9) {
        const double ts = static_cast<double>(next_sample_) * o_.leader_period_s;
        const std::uint8_t ctr = static_cast<std::uint8_t>(next_sample_ % proto::kCounterModulo);
        ++next_sample_;
        if (fp.leader_stop_from_s >= 0 && ts >= fp.leader_stop_from_s && ts < fp.leader_stop_to_s) {
            ++stats_.injected_leader_stop_samples;
            continue;
        }
        Vec3 p = o_.scenario.leader(ts);
        if (fp.jump_at_s >= 0 && ts >= fp.jump_at_s && ts < fp.jump_at_s + o_.leader_period_s) {
            p.x() += 1.0;
            ++stats_.injected_jump;
        }
        proto::LeaderA a;
        a.valid = true;
        a.x = p.x();
        a.y = p.y();
        proto::LeaderB b;
        b.z = p.z();
        b.age = now_s - ts;
        if (b.age > 0.5) b.age = 0.5;
        if (b.age < 0) b.age = 0;
        hal::CanFrame fa, fb;
        if (proto::encode_leader_a(o_.ids, a, ctr, fa) != proto::EncodeResult::Ok ||
            proto::encode_leader_b(o_.ids, b, ctr, fb) != proto::EncodeResult::Ok)
            continue;
        // a dropped or corrupted half loses the whole sample
        send(bus, fa, now_s, fp.drop_leader, fp.corrupt_leader, fp.duplicate_leader);
        send(bus, fb, now_s, fp.drop_leader, fp.corrupt_leader, fp.duplicate_leader);
        ++stats_.leader_samples_sent;
    }
}

}  // namespace camtrack::sim
