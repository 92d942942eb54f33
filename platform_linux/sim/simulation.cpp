#include "simulation.hpp"

#include <cmath>

namespace camtrack::sim {

SimOptions::SimOptions() { build_model(kr16_spec(), model); }

bool run(const Scenario& s, const SimOptions& o, SimResult& out, std::string& error) {
    ControllerParams p = o.params;
    if (!o.task_override) p.task = s.task;
    Controller c;
    const ParamError pe = c.configure(o.model, p);
    if (pe != ParamError::Ok) {
        error = std::string("controller parameters refused: ") + to_string(pe);
        return false;
    }
    LeaderEstimator est;
    est.configure(o.estimator);
    DrivePlant drives(o.drives);
    drives.reset(s.q0);
    out = SimResult{Summary{}, Recorder(o.model.limits.v_max)};

    const double T = p.cycle_s;
    const long cycles = static_cast<long>(std::llround(s.duration_s / T));
    StepInput in;
    in.q = s.q0;
    long next_sample = 0;  // index of the next leader sample to deliver
    Vec3 prev_p = s.leader(0.0), prev_v = Vec3::Zero();
    const VecJ dqm = c.max_increment(), ddqm = c.max_increment_change(), dddqm = c.max_increment_jerk();
    for (long k = 0; k <= cycles; ++k) {
        const double t = static_cast<double>(k) * T;
        // deliver every leader sample measured at j*Tl that has arrived by now
        while (static_cast<double>(next_sample) * s.leader_period_s + s.delay_s <= t + 1e-12) {
            const double ts = static_cast<double>(next_sample) * s.leader_period_s;
            est.push(ts, s.leader(ts));
            ++next_sample;
        }
        const Vec3 p_true = s.leader(t);
        {
            const Vec3 v = (p_true - prev_p) / T;
            if (k > 0) {
                out.leader_peak_speed = std::max(out.leader_peak_speed, v.norm());
                if (k > 1) out.leader_peak_accel = std::max(out.leader_peak_accel, (v - prev_v).norm() / T);
            }
            prev_v = v;
            prev_p = p_true;
        }
        Kinematics ka;
        forward_kinematics(o.model, drives.actual(), ka);
        const double dist = (p_true - ka.x).norm();
        out.min_distance = std::min(out.min_distance, dist);
        out.max_distance = std::max(out.max_distance, dist);
        Target tgt;
        tgt.p = p_true;
        Sample smp;
        smp.t = t;
        smp.angle_error_deg = view_error(ka, tgt) * 180.0 / kPi;
        smp.q = drives.actual();
        smp.p = p_true;

        StepOutput so;
        if (est.estimate(t, in.target.p, in.target.v)) {
            c.step(in, so);
        } else {
            so.dq = c.stop_increment(in.q, in.dq_prev, in.ddq_prev, &so.flags);
        }
        if (so.flags & kFlagTaskUndefined) ++out.undefined_cycles;
        if (so.flags & kFlagEscaped) ++out.escaped_cycles;
        if (so.flags & kFlagDamped) ++out.damped_cycles;
        if (so.flags & kFlagSpeedScaled) ++out.speed_scaled_cycles;
        for (int i = 0; i < kJoints; ++i) {
            const double qn = in.q[i] + so.dq[i];
            if (!(std::abs(so.dq[i]) <= dqm[i]) || !(std::abs(so.dq[i] - in.dq_prev[i]) <= ddqm[i]) ||
                !(std::abs(so.dq[i] - in.dq_prev[i] - in.ddq_prev[i]) <= dddqm[i]) || !(qn <= c.soft_max()[i]) ||
                !(qn >= c.soft_min()[i]))
                out.invariants_ok = false;
        }
        smp.qdot = so.dq / T;
        smp.flags = so.flags;
        out.recorder.add(smp);

        in.q += so.dq;
        in.ddq_prev = so.dq - in.dq_prev;
        in.dq_prev = so.dq;
        drives.command(so.dq, T);
        drives.advance(T);
    }
    out.summary = out.recorder.summarize();
    return true;
}

}  // namespace camtrack::sim
