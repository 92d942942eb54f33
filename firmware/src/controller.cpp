#include "camtrack/controller.hpp"

#include <cmath>

namespace camtrack {

namespace {
// plain ternaries: std::fmax/std::trunc may become libm calls on baseline x86-64
inline double maxd(double a, double b) { return a > b ? a : b; }
inline double mind(double a, double b) { return a < b ? a : b; }
inline double trunc_to(double v, double q) {
    return static_cast<double>(static_cast<long long>(v / q)) * q;
}
}  // namespace

const char* to_string(ParamError e) {
    switch (e) {
        case ParamError::Ok: return "ok";
        case ParamError::CycleOutOfRange: return "cycle period must be within [0.0005, 0.1] s";
        case ParamError::GainOutOfRange: return "gain kp must be > 0 and <= 0.5 / cycle period";
        case ParamError::BadMobility: return "mobility must be within [0, 1] with at least 2 joints free";
        case ParamError::BadDamping: return "damping parameters must be >= 0";
        case ParamError::BadNullspace: return "nullspace gain must be >= 0 and limit band > 0";
        case ParamError::BadMargin: return "limit margin must be >= 0 and leave room between the soft limits";
        case ParamError::BadQuantum: return "increment quantum must be >= 0 and below a quarter of a_max T^2";
        case ParamError::BadGeometry: return "min distance must be > 0 and escape rho in (0, 1e-3]";
        case ParamError::BadTaskDecel: return "task deceleration must be >= 0";
    }
    return "unknown";
}

ParamError Controller::configure(const RobotModel& model, const ControllerParams& p) {
    configured_ = false;
    if (!(p.cycle_s >= 0.0005 && p.cycle_s <= 0.1)) return ParamError::CycleOutOfRange;
    if (!(p.kp > 0.0 && p.kp <= 0.5 / p.cycle_s)) return ParamError::GainOutOfRange;
    int free = 0;
    for (int i = 0; i < kJoints; ++i) {
        if (!(p.mobility[i] >= 0.0 && p.mobility[i] <= 1.0)) return ParamError::BadMobility;
        if (p.mobility[i] > 0.0) ++free;
    }
    if (free < 2) return ParamError::BadMobility;
    if (!(p.task_decel >= 0.0)) return ParamError::BadTaskDecel;
    if (!(p.damping_sigma >= 0.0) || !(p.damping_max >= 0.0)) return ParamError::BadDamping;
    if (!(p.nullspace_gain >= 0.0) || !(p.limit_band > 0.0)) return ParamError::BadNullspace;
    if (!(p.geometry.min_distance > 0.0) || !(p.geometry.escape_rho > 0.0 && p.geometry.escape_rho <= 1e-3))
        return ParamError::BadGeometry;
    const double T = p.cycle_s;
    for (int i = 0; i < kJoints; ++i) {
        const double lo = model.limits.q_min[i] + p.limit_margin;
        const double hi = model.limits.q_max[i] - p.limit_margin;
        if (!(p.limit_margin >= 0.0) || !(hi - lo > 1e-3)) return ParamError::BadMargin;
        const double dqm = model.limits.v_max[i] * T;
        const double ddq = model.limits.a_max[i] * T * T;
        if (!(p.increment_quantum >= 0.0) || !(p.increment_quantum * 4.0 < ddq)) return ParamError::BadQuantum;
        q_lo_[i] = lo;
        q_hi_[i] = hi;
        // the limiter works with bounds one quantum tighter, so that quantising
        // toward zero can never push a result across a true bound
        dq_max_[i] = dqm - p.increment_quantum;
        ddq_max_[i] = ddq - p.increment_quantum;
        free_dist_[i] = (dq_max_[i] + ddq_max_[i]) * (dq_max_[i] + ddq_max_[i]) / (2.0 * ddq_max_[i]);
        band_inv_[i] = 1.0 / p.limit_band;
    }
    model_ = model;
    params_ = p;
    configured_ = true;
    return ParamError::Ok;
}

VecJ Controller::nullspace_gradient(const VecJ& q) const {
    // F = -grad U with U = sum_i 1/2 (penetration_i / band)^2 inside the band
    // next to each soft limit (zero elsewhere), scaled to nullspace_gain at the limit.
    VecJ F;
    for (int i = 0; i < kJoints; ++i) {
        const double pen_hi = q[i] - (q_hi_[i] - params_.limit_band);
        const double pen_lo = (q_lo_[i] + params_.limit_band) - q[i];
        double f = 0.0;
        if (pen_hi > 0.0) f -= pen_hi * band_inv_[i];
        if (pen_lo > 0.0) f += pen_lo * band_inv_[i];
        F[i] = params_.nullspace_gain * f;
    }
    return F;
}

VecJ Controller::resolve(const Mat2J& Jt, const Vec2& r, const VecJ& q, std::uint16_t& flags) const {
    const VecJ& m = params_.mobility;
    const VecJ F = params_.nullspace_gain > 0.0 ? nullspace_gradient(q) : VecJ::Zero();
    const VecJ MF = m.cwiseProduct(F);
    const Eigen::Matrix<double, kJoints, 2> MJt = m.asDiagonal() * Jt.transpose();
    Mat2 G = Jt * MJt;
    // smallest eigenvalue of the symmetric 2x2 G = sigma_min^2 of J~ M^1/2
    const double tr2 = 0.5 * (G(0, 0) + G(1, 1));
    const double det = G(0, 0) * G(1, 1) - G(0, 1) * G(1, 0);
    const double disc = std::sqrt(maxd(tr2 * tr2 - det, 0.0));
    const double lmin = maxd(tr2 - disc, 0.0);
    const double s2 = params_.damping_sigma * params_.damping_sigma;
    if (lmin < s2) {
        const double mu2 = (1.0 - lmin / s2) * params_.damping_max * params_.damping_max;
        G(0, 0) += mu2;
        G(1, 1) += mu2;
        if (mu2 > 0.0) flags |= kFlagDamped;
    }
    const Vec2 b = r - Jt * MF;
    const double gdet = G(0, 0) * G(1, 1) - G(0, 1) * G(1, 0);
    Vec2 x = Vec2::Zero();
    if (gdet > 0.0 && std::isfinite(gdet)) {
        const double id = 1.0 / gdet;
        x = Vec2((G(1, 1) * b[0] - G(0, 1) * b[1]) * id, (G(0, 0) * b[1] - G(1, 0) * b[0]) * id);
    }
    return MF + MJt * x;
}

VecJ Controller::limit(const VecJ& q, const VecJ& dq_prev, const VecJ& dq_des, std::uint16_t& flags,
                       double* speed_scale) const {
    // 1. speed: one factor for the whole vector, so the direction is kept
    double s = 1.0;
    for (int i = 0; i < kJoints; ++i) {
        const double a = std::abs(dq_des[i]);
        if (a * s > dq_max_[i]) s = dq_max_[i] / a;
    }
    if (s < 1.0) flags |= kFlagSpeedScaled;
    if (speed_scale) *speed_scale = s;
    const VecJ target = s * dq_des;
    // 2. acceleration: one factor for the change of increment
    const VecJ diff = target - dq_prev;
    double sa = 1.0;
    for (int i = 0; i < kJoints; ++i) {
        const double a = std::abs(diff[i]);
        if (a * sa > ddq_max_[i]) sa = ddq_max_[i] / a;
    }
    if (sa < 1.0) flags |= kFlagAccelLimited;
    VecJ dq = dq_prev + sa * diff;
    // 3. per joint: the intersection of the speed box, the acceleration box
    //    around dq_prev and the braking bounds that keep the joint able to stop
    //    inside its soft limits at a_max (recursively feasible; docs/controller.md).
    const double quantum = params_.increment_quantum;
    for (int i = 0; i < kJoints; ++i) {
        const double dd = ddq_max_[i];
        double hi = mind(dq_max_[i], dq_prev[i] + dd);
        double lo = maxd(-dq_max_[i], dq_prev[i] - dd);
        const double d_hi = q_hi_[i] - q[i];
        const double d_lo = q[i] - q_lo_[i];
        if (d_hi < free_dist_[i]) {
            const double b = std::sqrt(2.0 * dd * maxd(d_hi, 0.0)) - dd;
            hi = mind(hi, maxd(b, 0.0));
        }
        if (d_lo < free_dist_[i]) {
            const double b = std::sqrt(2.0 * dd * maxd(d_lo, 0.0)) - dd;
            lo = maxd(lo, -maxd(b, 0.0));
        }
        double v = dq[i];
        if (!(v <= hi)) {
            v = hi;
            flags |= kFlagPositionLimited;
        }
        if (!(v >= lo)) {
            v = lo;
            flags |= kFlagPositionLimited;
        }
        // quantise toward zero: |v| only shrinks, so no bound is crossed
        if (quantum > 0.0) v = trunc_to(v, quantum);
        dq[i] = v;
    }
    return dq;
}

VecJ Controller::stop_increment(const VecJ& q, const VecJ& dq_prev, std::uint16_t* flags) const {
    std::uint16_t f = 0;
    const VecJ dq = limit(q, dq_prev, VecJ::Zero(), f);
    if (flags) *flags |= f;
    return dq;
}

void Controller::step(const StepInput& in, StepOutput& out) const {
    out.flags = 0;
    out.psi = Vec2::Zero();
    out.qdot = VecJ::Zero();
    out.speed_scale = 1.0;
    if (!configured_ || !in.q.allFinite() || !in.dq_prev.allFinite() || !in.target.p.allFinite() ||
        !in.target.v.allFinite()) {
        out.flags |= kFlagInputInvalid;
        const VecJ q = in.q.allFinite() ? in.q : VecJ((q_lo_ + q_hi_) * 0.5);
        const VecJ dp = in.dq_prev.allFinite() ? in.dq_prev : VecJ::Zero();
        out.dq = stop_increment(q, dp, &out.flags);
        return;
    }
    Kinematics k;
    forward_kinematics(model_, in.q, k);

    Mat2J Jt;
    Vec2 r;
    if (params_.task == TaskKind::Stereographic) {
        // fast path of the scaled stereographic task (see task.hpp / task.cpp)
        Vec3 d, w;
        double kd;
        bool ok;
        if (in.target.direction) {
            const double n = in.target.p.norm();
            ok = n > 0.5;
            d = in.target.p * (1.0 / n);
            kd = 0.0;
            w = in.target.v;
        } else {
            const Vec3 z = in.target.p - k.x;
            const double n = z.norm();
            ok = n >= params_.geometry.min_distance;
            kd = 1.0 / n;
            d = z * kd;
            w = kd * in.target.v;
        }
        if (!ok) {
            out.flags |= kFlagTaskUndefined;
            out.dq = stop_increment(in.q, in.dq_prev, &out.flags);
            return;
        }
        Vec3 y = k.R.transpose() * d;
        double rho2 = y.x() * y.x() + y.y() * y.y();
        const double er = params_.geometry.escape_rho;
        if (y.z() < 0.0 && rho2 < er * er) {
            y = Vec3(er, 0.0, -std::sqrt(1.0 - er * er));
            rho2 = er * er;
            out.flags |= kFlagEscaped;
        }
        const double a = (y.z() >= 0.0) ? 1.0 / (1.0 + y.z()) : (1.0 - y.z()) / rho2;
        const Vec3 v1(-1.0 + y.x() * y.x() * a, y.x() * y.y() * a, y.x());
        const Vec3 v2(y.x() * y.y() * a, -1.0 + y.y() * y.y() * a, y.y());
        const Vec3 a1 = k.R * v1;
        const Vec3 a2 = k.R * v2;
        for (int i = 0; i < kJoints; ++i) {
            const Vec3 jv = k.z[i].cross(k.x - k.o[i]);
            Jt(0, i) = kd * a1.dot(jv) + a2.dot(k.z[i]);
            Jt(1, i) = kd * a2.dot(jv) - a1.dot(k.z[i]);
        }
        out.psi = Vec2(y.x(), y.y());
        double kp = params_.kp;
        if (params_.task_decel > 0.0) {
            // chord c = |y - e_z|; K = min(Kp, sqrt(2 decel / c))
            const double c2 = rho2 + (1.0 - y.z()) * (1.0 - y.z());
            const double lim2 = 2.0 * params_.task_decel / std::sqrt(c2);  // K^2 bound (c2 > 0 here or kp*kp wins)
            if (kp * kp > lim2) kp = std::sqrt(lim2);
        }
        r = Vec2(-kp * y.x() + a1.dot(w), -kp * y.y() + a2.dot(w));
    } else {
        TaskEval e;
        evaluate_task(params_.task, k, in.target, params_.geometry, e);
        if (!e.defined || !e.Jt.allFinite() || !e.psi.allFinite() || !e.P.allFinite()) {
            out.flags |= kFlagTaskUndefined;
            out.dq = stop_increment(in.q, in.dq_prev, &out.flags);
            return;
        }
        if (e.escaped) out.flags |= kFlagEscaped;
        Jt = e.Jt;
        out.psi = e.psi;
        r = -params_.kp * e.psi - e.P;
    }
    out.qdot = resolve(Jt, r, in.q, out.flags);
    if (!out.qdot.allFinite()) {
        out.qdot = VecJ::Zero();
        out.flags |= kFlagTaskUndefined;
    }
    out.dq = limit(in.q, in.dq_prev, out.qdot * params_.cycle_s, out.flags, &out.speed_scale);
}

}  // namespace camtrack
