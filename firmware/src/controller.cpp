// The controller: configuration and the orchestration of one step (the task,
// the redundancy resolution, the limiter).  The fast path's chain passes are in
// chain_pass.hpp, the limiter in limiter.hpp / limiter.cpp, its pair kernels
// (inlined into the step) in limiter_pairs.hpp.
#include "camtrack/controller.hpp"

#include <cmath>

#include "camtrack/param_ranges.hpp"
#include "chain_pass.hpp"
#include "limiter_pairs.hpp"
#include "saturation.hpp"

namespace camtrack {

const char* to_string(ParamError e) {
    switch (e) {
        case ParamError::Ok: return "ok";
        case ParamError::CycleOutOfRange: return "cycle period must be within [0.0005, 0.1] s";
        case ParamError::GainOutOfRange: return "gain kp must be > 0 and <= 0.5 / cycle period";
        case ParamError::BadMobility: return "mobility must be within [0, 1] with at least 2 joints free";
        case ParamError::BadDamping: return "damping parameters must be in [0, 1]";
        case ParamError::BadNullspace: return "nullspace gain must be in [0, 10] rad/s and limit band in (0, pi] rad";
        case ParamError::BadMargin:
            return "limit margin must be in [0, 0.5] rad and leave room between the soft limits";
        case ParamError::BadQuantum:
            return "increment quantum must be 0 or in [1e-9, 0.01] rad, below a quarter of a_max T^2 and below v_max T";
        case ParamError::BadGeometry:
            return "min distance must be in (0, 10] m, escape rho in (0, 0.5] and singular eps in (0, 0.1]";
        case ParamError::BadTaskDecel: return "task deceleration must be in [0, 1000] rad/s^2";
        case ParamError::BadDistance:
            return "distance band: distance_min in [0, 10] m (0: off), distance_decel in [0.1, 100] m/s^2, "
                   "distance_speed in [0.01, 10] m/s";
        case ParamError::BadLimits:
            return "joint limits: q_min, q_max in [-7, 7] rad, v_max in (0, 100] rad/s, a_max in (0, 1000] rad/s^2, "
                   "j_max 0 or in (0, 1e6] rad/s^3";
        case ParamError::BadJerk:
            return "jerk limit: j_max at least a_max / (32 cycle_s), and j_max cycle_s^3 above four increment "
                   "quanta";
    }
    return "unknown";
}

ParamError Controller::configure(const RobotModel& model, const ControllerParams& p) {
    configured_ = false;
    limiter_.unconfigure();
    refusal_ = {};
    // every value within its documented range (param_ranges.hpp), then the rules linking them
    if (const auto* row = params::first_refused(params::kControllerRows, p, &refusal_)) return row->error;
    if (!(p.kp <= 0.5 / p.cycle_s)) {
        refusal_ = {params::find("ControllerParams::kp"), -1, p.kp, true};
        return ParamError::GainOutOfRange;
    }
    int free = 0;
    for (int i = 0; i < kJoints; ++i)
        if (p.mobility[i] > 0.0) ++free;
    if (free < 2) {
        refusal_ = {params::find("ControllerParams::mobility"), -1, static_cast<double>(free), true};
        return ParamError::BadMobility;
    }
    // the jerk bound where the model gives none (robot.hpp)
    JointLimits lim = model.limits;
    for (int i = 0; i < kJoints; ++i)
        lim.j_max[i] = default_jerk(lim.j_max[i], lim.a_max[i], p.increment_quantum, p.cycle_s);
    const LimiterError le = limiter_.configure(lim, p.cycle_s, p.limit_margin, p.increment_quantum);
    if (le != LimiterError::Ok) refusal_ = limiter_.refusal();
    switch (le) {
        case LimiterError::Ok: break;
        case LimiterError::BadMargin: return ParamError::BadMargin;
        case LimiterError::BadQuantum: return ParamError::BadQuantum;
        case LimiterError::BadLimits: return ParamError::BadLimits;
        case LimiterError::BadJerk: return ParamError::BadJerk;
        case LimiterError::BadCycle: return ParamError::CycleOutOfRange;  // checked above: not reached
    }
    bool any_rot = false;
    for (int i = 0; i < kJoints; ++i) any_rot |= model.has_rot[i];
    zyyxyx_ = !any_rot && __builtin_memcmp(model.axis, kAxesZYYXYX, sizeof kAxesZYYXYX) == 0;
    tool_about_y_ = about_y(model.tool.R);
    for (int i = 0; i <= kJoints; ++i) {
        const Vec3& t = i < kJoints ? model.t[i] : model.tool.t;
        for (int k = 0; k < 3; ++k) {
            trans_pairs_[i][2 * k] = t[k];
            trans_pairs_[i][2 * k + 1] = 0.0;
        }
    }
    const VecJ& q_lo = limiter_.soft_min();
    const VecJ& q_hi = limiter_.soft_max();
    for (int i = 0; i < kJoints; ++i) {
        band_inv_[i] = 1.0 / p.limit_band;
        band_lo_[i] = q_lo[i] + p.limit_band;
        band_hi_[i] = q_hi[i] - p.limit_band;
        null_k_[i] = p.mobility[i] * p.nullspace_gain * band_inv_[i];
    }
    distance_watch_ = p.distance_min > 0.0 ? p.distance_min + kDistanceMargin +
                                                 kDistanceWatchSpeed * kDistanceWatchSpeed / (2.0 * p.distance_decel)
                                           : 0.0;
    model_ = model;
    model_.limits.j_max = lim.j_max;
    params_ = p;
    configured_ = true;
    return ParamError::Ok;
}

VecJ Controller::nullspace_gradient(const VecJ& q) const {
    // F = -grad U with U = sum_i 1/2 (penetration_i / band)^2 inside the band
    // next to each soft limit (zero elsewhere), scaled to nullspace_gain at the limit.
    VecJ F;
    for (int i = 0; i < kJoints; ++i) {
        const double pen_hi = q[i] - (limiter_.soft_max()[i] - params_.limit_band);
        const double pen_lo = (limiter_.soft_min()[i] + params_.limit_band) - q[i];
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
                       double* speed_scale, VecJ* residue, VecJ* limited, const VecJ* ddq_prev) const {
    return limiter_.limit(q, dq_prev, dq_des, flags, speed_scale, residue, limited, ddq_prev);
}

VecJ Controller::stop_increment(const VecJ& q, const VecJ& dq_prev, std::uint16_t* flags) const {
    return limiter_.stop_increment(q, dq_prev, flags);
}

VecJ Controller::stop_increment(const VecJ& q, const VecJ& dq_prev, const VecJ& ddq_prev, std::uint16_t* flags,
                                VecJ* residue) const {
    return limiter_.stop_increment(q, dq_prev, ddq_prev, flags, residue);
}

void Controller::invalid_input(const StepInput& in, StepOutput& out) const {
    out.flags |= kFlagInputInvalid;
    out.dq = configured_
                 ? limiter_.limit(in.q, in.dq_prev, VecJ::Zero(), out.flags, nullptr, nullptr, nullptr, &in.ddq_prev)
                 : VecJ::Zero();
    out.residue = VecJ::Zero();
}

namespace {
/// The step's pairs as the cold solves read them: the rows of the task
/// Jacobian and the box of the increment, joint by joint.
struct Unpacked {
    double j0[kJoints], j1[kJoints], lo[kJoints], hi[kJoints];
    Unpacked(const JointBox& B, const d2* J0, const d2* J1) {
        for (int j = 0; j < 3; ++j) {
            store2(j0 + 2 * j, J0[j]);
            store2(j1 + 2 * j, J1[j]);
            store2(lo + 2 * j, B.lo[j]);
            store2(hi + 2 * j, B.hi[j]);
        }
    }
};

/// Saturation in the null space (saturation.hpp) on the step's pairs, where the
/// limiter's stage 3 clamped a joint (kept out of line: the usual step does not
/// carry it).
__attribute__((noinline, cold)) void saturate_pairs(const ControllerParams& p, const JointBox& B, const d2* J0,
                                                    const d2* J1, const d2* v0, d2* v, std::uint16_t& flags) {
    const Unpacked u(B, J0, J1);
    double a[kJoints], b[kJoints];
    for (int j = 0; j < 3; ++j) {
        store2(a + 2 * j, v0[j]);
        store2(b + 2 * j, v[j]);
    }
    const detail::Damping dmp{p.damping_sigma * p.damping_sigma, p.damping_max * p.damping_max};
    if (detail::redistribute(u.j0, u.j1, p.mobility.data(), u.lo, u.hi, a, b, dmp) > 0) flags |= kFlagSaturated;
    for (int j = 0; j < 3; ++j) v[j] = load2(b + 2 * j);
}

/// g_i = d|p - x| / dq_i = -y . (z_i x (p - o_i)) = -s_i (P_i x y_i)_a: the
/// backward pass of the view task's columns (chain_pass.hpp) with lane 0 = y,
/// the unit vector to the target in the camera frame (y_cam), instead of a1.
template <typename Ax>
__attribute__((noinline, cold)) void distance_gradient(const Ax& ax, const RobotModel& M, bool tool_y, const d2* C,
                                                       const d2* S, const double (*P)[3], const double* y_cam,
                                                       double* g) {
    d2 X = {y_cam[0], 0.0}, Y = {y_cam[1], 0.0}, Z = {y_cam[2], 0.0};
    if (tool_y)
        mul3_y(M.tool.R, false, X, Z);
    else
        mul3(M.tool.R, false, X, Y, Z);
    d2 Jc[kJoints];
    point_columns(ax, M, C, S, X, Y, Z, P, Jc);
    d2 G0[3], G1[3];
    jacobian_rows(M, Jc, -1.0, G0, G1);
    for (int j = 0; j < 3; ++j) store2(g + 2 * j, G0[j]);
}

/// The distance band (ControllerParams::distance_min): the lens keeps
/// distance_min from a point target.  With d = |p - x| and its rate
///   d' = g . q' + y . p',  g_i = -y . (z_i x (x - o_i)),  y = (p - x) / d,
/// the step requires d' >= v_d(d), a braking profile toward d_b = distance_min
/// + kDistanceMargin at distance_decel:
///   v_d = -sqrt(2 distance_decel (d - d_b))                       beyond d_b
///         (the approach is braked so that it ends at d_b),
///   v_d = +min(distance_speed, sqrt(2 distance_decel (d_b - d)))  inside it
///         (the lens backs away).
/// Where the limited increment v gives less, it is corrected within this
/// cycle's box: first along the weighted null space of the view task, w = M g
/// - M J^T (J M J^T + lambda I)^-1 J M g (the view's rate unchanged), then, if
/// the box leaves that short, along M g itself (the distance before the view).
/// Every correction is scaled to keep each joint inside its box, so every
/// guarantee of the limiter holds.  Kept out of line: it runs only closer
/// than the watch distance d_b + kDistanceWatchSpeed^2 / (2 distance_decel),
/// from where an approach at up to kDistanceWatchSpeed is braked in time.
/// g comes from a third backward pass over the chain with y in place of (a1,
/// a2) (distance_gradient); ypv = y . p'.
__attribute__((noinline, cold)) void keep_distance(const ControllerParams& p, const JointBox& B, double d,
                                                   const double* g, double ypv, const d2* J0, const d2* J1, d2* v,
                                                   std::uint16_t& flags) {
    const Unpacked u(B, J0, J1);
    const double *j0 = u.j0, *j1 = u.j1, *lo = u.lo, *hi = u.hi;
    double x[kJoints];
    for (int j = 0; j < 3; ++j) store2(x + 2 * j, v[j]);
    const double T = p.cycle_s;
    const double* m = p.mobility.data();
    double dd = ypv * T;  // the change of d this cycle
    for (int i = 0; i < kJoints; ++i) dd += g[i] * x[i];
    const double d_b = p.distance_min + kDistanceMargin;
    const double prof = std::sqrt(2.0 * p.distance_decel * std::abs(d - d_b));
    const double v_d = d > d_b ? -prof : mind(p.distance_speed, prof);
    double need = v_d * T - dd;  // the missing change of d
    if (!(need > 0.0) || !std::isfinite(need)) return;
    // free: movable joints with a nonempty box; a joint that reaches its bound is
    // fixed there and the rest solved again (as in saturation.hpp), first in the
    // weighted null space of the view task over the free joints, then along M g
    bool free[kJoints];
    for (int i = 0; i < kJoints; ++i) free[i] = m[i] > 0.0 && lo[i] < hi[i];
    bool moved = false;
    // phase 1 (the distance before the view) only closer than distance_min itself;
    // in the margin above it the view keeps its priority
    const int phases = d < p.distance_min ? 2 : 1;
    for (int phase = 0; phase < phases; ++phase) {
        for (int pass = 0; pass < kJoints && need > 0.0; ++pass) {
            double a00 = 0.0, a01 = 0.0, a11 = 0.0, b0 = 0.0, b1 = 0.0;
            for (int i = 0; i < kJoints; ++i) {
                if (!free[i]) continue;
                a00 += m[i] * j0[i] * j0[i];
                a01 += m[i] * j0[i] * j1[i];
                a11 += m[i] * j1[i] * j1[i];
                b0 += j0[i] * m[i] * g[i];
                b1 += j1[i] * m[i] * g[i];
            }
            double s0 = 0.0, s1 = 0.0;
            if (phase == 0) {
                const double lambda = 1e-9 * (a00 + a11) + 1e-300;
                const double det = (a00 + lambda) * (a11 + lambda) - a01 * a01;
                if (!(det > 0.0)) break;
                s0 = ((a11 + lambda) * b0 - a01 * b1) / det;
                s1 = ((a00 + lambda) * b1 - a01 * b0) / det;
            }
            double w[kJoints], gw = 0.0;
            for (int i = 0; i < kJoints; ++i) {
                w[i] = free[i] ? m[i] * (g[i] - (j0[i] * s0 + j1[i] * s1)) : 0.0;
                gw += g[i] * w[i];
            }
            // g . w = g^T N M g >= 0; where it is (near) zero these joints cannot move the lens
            if (!(gw > 1e-12) || !std::isfinite(gw)) break;
            double a = need / gw;
            int critical = -1;
            for (int i = 0; i < kJoints; ++i) {
                if (w[i] == 0.0) continue;
                const double room = maxd((w[i] > 0.0 ? hi[i] - x[i] : lo[i] - x[i]) / w[i], 0.0);
                if (room < a) {
                    a = room;
                    critical = i;
                }
            }
            for (int i = 0; i < kJoints; ++i)
                if (free[i]) x[i] = maxd(mind(x[i] + a * w[i], hi[i]), lo[i]);
            moved = moved || a > 0.0;
            need -= a * gw;
            if (critical < 0) break;
            free[critical] = false;  // at its bound: solve again without it
        }
        if (!(need > 0.0)) break;
        // the null space left the distance short: the joints still free, along M g
        for (int i = 0; i < kJoints; ++i) free[i] = m[i] > 0.0 && lo[i] < hi[i];
    }
    if (!moved) return;
    for (int j = 0; j < 3; ++j) v[j] = load2(x + 2 * j);
    flags |= kFlagDistance;
}

// ---- the stages of step(), in order; each comment says what the stage takes
// and gives.  The fast path's stages are [[gnu::always_inline]]: compiled as
// one function, as before they were split, the step keeps its values in
// registers from stage to stage (callgrind: the same instructions per step
// within 1 %, docs/performance.md).  Values the cold solves read again (the
// chain's frames) are kept apart from those that stay in registers (the camera
// frame, the task): an array whose address a call takes makes its whole struct
// live in memory.

/// Stage 0, the input check.  Takes the input and the limiter's true speed box
/// (v_max T); gives true if every value is finite, |dq_prev_i| <= v_max,i T and
/// |q_i| < kMaxAngle.
[[gnu::always_inline]] inline bool input_valid(const StepInput& in, const VecJ& speed_box, const VecJ& accel_box) {
    // every input finite: x * 0 is NaN exactly for x = +-inf and NaN, so one
    // sum tests all 24 values without a branch per value (a NaN residue would be
    // clamped to a bound, a jump of a_max T^2: invalid too)
    // (summed first: a sum overflowing to inf, |values| ~ 1e308, counts as invalid too)
    d2 fin = load2(in.target.p.data()) + load2(in.target.v.data()) + d2{in.target.p.z(), in.target.v.z()};
    for (int j = 0; j < 3; ++j)
        fin += (load2(in.q.data() + 2 * j) + load2(in.dq_prev.data() + 2 * j)) + load2(in.residue.data() + 2 * j) +
               load2(in.ddq_prev.data() + 2 * j);
    fin *= 0.0;
    // and dq_prev inside the true speed box |dq_prev| <= v_max T (every increment
    // the limiter sends is; NaN fails the comparison): a larger one did not come
    // from a previous step, and the acceleration box around it would be empty;
    // and |q| < kMaxAngle, where the fast sine and cosine are valid
    i2 over = {0, 0};
    const d2 qmax = splat(Controller::kMaxAngle);
    for (int j = 0; j < 3; ++j) {
        over |= ~(abs2(load2(in.dq_prev.data() + 2 * j)) <= load2(speed_box.data() + 2 * j));
        over |= ~(abs2(load2(in.q.data() + 2 * j)) < qmax);
        // ddq_prev inside the true acceleration box (Limiter::safe_change)
        over |= ~(abs2(load2(in.ddq_prev.data() + 2 * j)) <= load2(accel_box.data() + 2 * j) * (1.0 + 1e-9));
    }
    return fin[0] + fin[1] == 0.0 && (over[0] | over[1]) == 0;
}

/// A stop path (an undefined task).  Takes the limiter and the input; gives
/// out.dq, the increment that decelerates toward rest, a zero residue, and
/// kFlagTaskUndefined with the limiter's flags.
[[gnu::always_inline]] inline void stop_undefined(const Limiter& lim, const StepInput& in, StepOutput& out) {
    out.flags |= kFlagTaskUndefined;
    // (with the residue: Limiter::stop_increment)
    out.residue = in.residue;
    out.dq = lim.stop_increment(in.q, in.dq_prev, in.ddq_prev, &out.flags, &out.residue);
}

/// The limiter's stages with saturation in the null space (saturation.hpp)
/// where stage 3 clamped a joint: the generic path's.  Takes the law's increment
/// des and the rows J0, J1 of the task Jacobian (per joint); gives out.dq,
/// out.residue, out.speed_scale and the limiter's flags.
void limit_saturating(const ControllerParams& p, const Limiter& lim, const StepInput& in, const double* des,
                      const double* J0, const double* J1, StepOutput& out) {
    const LimitBounds L = lim.bounds();
    JointBox B;
    joint_box(L, in.q.data(), in.dq_prev.data(), in.ddq_prev.data(), B);
    d2 v[3], v0[3];
    const bool clamped = limit_box(L, B, des, v, v0, out.flags, out.speed_scale);
    if ((out.flags & (kFlagTaskUndefined | kFlagInputInvalid)) != 0) {
        // a stop path (limiter.hpp): decelerate, with the residue as the fast
        // path's (Limiter::stop_increment)
        quantise_pairs(L, B, v, in.residue.data(), out.dq.data(), out.residue.data());
        return;
    }
    if (clamped) {
        d2 r0[3], r1[3];
        for (int j = 0; j < 3; ++j) {
            r0[j] = load2(J0 + 2 * j);
            r1[j] = load2(J1 + 2 * j);
        }
        saturate_pairs(p, B, r0, r1, v0, v, out.flags);
    }
    quantise_pairs(L, B, v, in.residue.data(), out.dq.data(), out.residue.data());
}

// ---- the fast path of the scaled stereographic task (task.hpp, eqs. 28-30, 41)
// Columns of J~ in each joint's own frame F_i, where the joint axis is the
// coordinate axis s_i e_a (robot.hpp).  For a point target p, with the
// tangent basis a1, a2 of eq. 41 (a1, a2 orthogonal to d, d x a1 = a2,
// d x a2 = -a1) the angular terms of
//   J~(0,i) = kd a1.(z_i x (x - o_i)) + a2.z_i,  J~(1,i) = kd a2.(z_i x (x - o_i)) - a1.z_i
// cancel against x - o_i = (p - o_i) - d / kd, which leaves
//   J~(k,i) = kd a_k.(z_i x (p - o_i)) = kd s_i (P_u A_v - P_v A_u)[k]
// with P = p in F_i, A = (a1, a2) in F_i and (a, u, v) cyclic.  Two passes
// over the chain, each one rotation about a coordinate axis per joint (plus
// the fixed rotation where the model has one): (p, p') forward into every
// joint frame and the camera frame (y = R^T (p - x) / |p - x|; stage 1), then
// (a1, a2) backward from the camera, with the columns on the way (stage 3).
// A direction target keeps only the angular terms.  No 6x6 Jacobian, no 3x3
// products of the chain, no libm call.

/// The model's constants the fast path reads (references into the Controller).
struct FastModel {
    const RobotModel& M;
    const double* tz;  ///< Controller::trans_pairs_: t_i as pairs (t, 0)
    bool zyyxyx;       ///< the KR16's axis pattern without fixed rotations: the dispatch per joint folds away
    bool tool_y;       ///< the tool rotation is about y only
};

/// Stage 1's results: the chain's joints and the target in their frames (the
/// distance band's gradient reads them again, out of line), and the target in
/// the camera frame (apart: it stays in registers).
struct ForwardPass {
    d2 C[kJoints], S[kJoints];  ///< (c_i, c_i), (s_i, s_i)
    double P[kJoints][3];       ///< the target point (or direction) in joint frame F_i
};
struct CameraTarget {
    d2 X, Y, Z;  ///< lane 0 R^T (p - x) (point) or R^T d (direction), lane 1 R^T p'
};

/// Stage 1, forward kinematics of the target (pass 1).  Takes the model, q and
/// the target; gives the joints' sines and cosines, the target in every joint
/// frame (ForwardPass) and, with its rate, in the camera frame (CameraTarget).  False for a
/// direction target too short to be normalised (a stop path).
[[gnu::always_inline]] inline bool forward_pass(const FastModel& fm, const StepInput& in, bool point, ForwardPass& f,
                                                CameraTarget& cam) {
    const RobotModel& M = fm.M;
    joint_sincos(M, in.q.data(), f.C, f.S);
    // lane 0 = the target point (or direction), lane 1 = its rate, into each
    // joint frame: u_i = Rot_i^T Rfix_i^T (u_{i-1} - t_i); P[i] = lane 0
    d2 X = {in.target.p.x(), in.target.v.x()}, Y = {in.target.p.y(), in.target.v.y()},
       Z = {in.target.p.z(), in.target.v.z()};
    if (!point) {
        // a direction: unit length, and it does not move with the translations
        const double n = std::sqrt(X[0] * X[0] + Y[0] * Y[0] + Z[0] * Z[0]);
        if (!(n > 0.5)) return false;
        const d2 k = {1.0 / n, 1.0};
        X *= k;
        Y *= k;
        Z *= k;
    }
    // (zyyxyx: a configuration constant, the same branch every step)
    if (point) {
        const double* tz = fm.tz;
        if (fm.zyyxyx)
            point_forward(AxesZYYXYX{}, M, tz, f.C, f.S, X, Y, Z, f.P);
        else
            point_forward(ModelAxes{M}, M, tz, f.C, f.S, X, Y, Z, f.P);
        X -= load2(tz + 6 * kJoints);
        Y -= load2(tz + 6 * kJoints + 2);
        Z -= load2(tz + 6 * kJoints + 4);
    } else {
        direction_forward(M, f.C, f.S, X, Y, Z, f.P);
    }
    if (fm.tool_y)
        mul3_y(M.tool.R, true, X, Z);
    else
        mul3(M.tool.R, true, X, Y, Z);
    cam.X = X;
    cam.Y = Y;
    cam.Z = Z;
    return true;
}

/// Stage 2's result: the task in the camera frame.
struct TaskView {
    double zx, zy, zz;                    ///< lane 0 of the camera frame (CameraTarget)
    double n, kd;                         ///< |p - x| and 1 / n (point); 1 and 0 (direction)
    double wx, wy, wz;                    ///< kd R^T p' (point), R^T d' (direction)
    double v1x, v1y, v1z, v2x, v2y, v2z;  ///< the tangent basis a1, a2 (eq. 41); (v1z, v2z) = psi
    double r0, r1;                        ///< the law's right-hand side -kp psi + a . w
};

/// Stage 2, the task value, the gain bound and the escape region.  Takes the
/// camera frame of stage 1 and the parameters; gives the distance, the tangent
/// basis and r (TaskView), out.psi, and kFlagEscaped in the escape region.
/// False closer than min_distance to a point target (a stop path).
[[gnu::always_inline]] inline bool task_view(const ControllerParams& p, const CameraTarget& f, bool point, TaskView& t,
                                             StepOutput& out) {
    // camera frame: lane 0 = z = R^T (p - x) (point) or y = R^T d (direction),
    // lane 1 = R^T p'.  y = z / n; the tangent basis needs y_k^2 a etc. with
    // a = 1 / (1 + y3) in front, (1 - y3) / rho^2 behind (no cancellation at
    // y3 = -1), i.e. z_j z_k h with h = a / n^2 = 1 / (n (n + z3)) in front,
    // (n - z3) / (n (z1^2 + z2^2)) behind: both divisions (kd and h) wait for
    // the square root only, not for each other.
    const double zx = f.X[0], zy = f.Y[0], zz = f.Z[0];
    const double zr2 = zx * zx + zy * zy;
    double n = 1.0, kd = 0.0, ky = 1.0;
    if (point) {
        n = std::sqrt(zr2 + zz * zz);  // |p - x|
        if (!(n >= p.geometry.min_distance)) return false;
        kd = 1.0 / n;
        ky = kd;
    }
    // (a pair select, so that no branch depends on the side of the target)
    const i2 front = splat(zz) >= 0.0;
    const d2 nd = front ? d2{1.0, n * (n + zz)} : d2{n - zz, n * zr2};
    double h = nd[0] / nd[1];
    double y0 = zx * ky, y1 = zy * ky, y2 = zz * ky;
    double rho2 = y0 * y0 + y1 * y1;
    double hx = zx, hy = zy;  // y_k^2 a = hk^2 h
    // behind the camera (task.hpp, TaskGeometry::escape_rho) the law's task
    // value is raised to unit length in the direction of (y0, y1), i.e. the
    // gain is divided by rho: the camera turns toward the target at the view
    // speed K instead of K rho (K sin(eps) near the projection point); at the
    // projection point itself (no direction) y is the escape direction.
    // kFlagEscaped: within escape_rho of the projection point
    // the gain first, from the true y (the escape multiplies it)
    double kp = p.kp;
    if (p.task_decel > 0.0) {
        // chord c = |y - e_z|; K = min(Kp, sqrt(2 decel / c))
        const double c2 = rho2 + (1.0 - y2) * (1.0 - y2);
        const double lim2 = 2.0 * p.task_decel / std::sqrt(c2);  // K^2 bound (c2 > 0 here or kp*kp wins)
        if (kp * kp > lim2) kp = std::sqrt(lim2);
    }
    const double er = p.geometry.escape_rho;
    // nested so that the first test, almost never true, is the only branch the
    // usual step sees (the side of the target, zz < 0, varies from step to step)
    if (zz < 0.0) {
        if (rho2 < er * er) out.flags |= kFlagEscaped;
        if (rho2 < kEscapeExactRho * kEscapeExactRho) {
            y0 = er;
            y1 = 0.0;
            y2 = -std::sqrt(1.0 - er * er);
            rho2 = er * er;
            hx = y0;
            hy = y1;
            h = (1.0 - y2) / rho2;
        }
        kp /= std::sqrt(rho2);
    }
    const double wk = point ? kd : 1.0;
    const double wx = wk * f.X[1], wy = wk * f.Y[1], wz = wk * f.Z[1];  // R^T w
    // tangent basis (eq. 41) in the camera frame
    const double v1x = -1.0 + hx * hx * h, v1y = hx * hy * h, v1z = y0;
    const double v2x = hx * hy * h, v2y = -1.0 + hy * hy * h, v2z = y1;
    out.psi = Vec2(y0, y1);
    t.zx = zx;
    t.zy = zy;
    t.zz = zz;
    t.n = n;
    t.kd = kd;
    t.wx = wx;
    t.wy = wy;
    t.wz = wz;
    t.v1x = v1x;
    t.v1y = v1y;
    t.v1z = v1z;
    t.v2x = v2x;
    t.v2y = v2y;
    t.v2z = v2z;
    t.r0 = -kp * y0 + (v1x * wx + v1y * wy + v1z * wz);
    t.r1 = -kp * y1 + (v2x * wx + v2y * wy + v2z * wz);
    return true;
}

/// Stage 3, the task Jacobian (pass 2).  Takes the tangent basis of stage 2 and
/// the joints of stage 1; gives the rows of J~ as pairs of joints: J0[j] =
/// (J~(0,2j), J~(0,2j+1)), J1[j] likewise.
[[gnu::always_inline]] inline void task_rows(const FastModel& fm, const ForwardPass& f, const TaskView& t, bool point,
                                             d2* J0, d2* J1) {
    const RobotModel& M = fm.M;
    // lane 0 = a1, lane 1 = a2, from the camera back to the base; column i of
    // J~ / (kd s_i) as the pair (row 0, row 1)
    d2 X = d2{t.v1x, t.v2x}, Y = d2{t.v1y, t.v2y}, Z = d2{t.v1z, t.v2z};
    if (fm.tool_y)
        mul3_y(M.tool.R, false, X, Z);
    else
        mul3(M.tool.R, false, X, Y, Z);
    d2 Jc[kJoints];
    if (point) {
        if (fm.zyyxyx)
            point_columns(AxesZYYXYX{}, M, f.C, f.S, X, Y, Z, f.P, Jc);
        else
            point_columns(ModelAxes{M}, M, f.C, f.S, X, Y, Z, f.P, Jc);
    } else {
        direction_columns(M, f.C, f.S, X, Y, Z, Jc);  // direction: only the angular terms
    }
    jacobian_rows(M, Jc, point ? t.kd : 1.0, J0, J1);
}

/// Stage 4's result: the weighted rows and the law's normal equations.
struct NormalEq {
    d2 MF[3];              ///< M F, the joint-limit term (nullspace_gradient()), as pairs
    d2 W0[3], W1[3];       ///< the columns of M J~^T: m . J0, m . J1
    double G00, G01, G11;  ///< G = J~ M J~^T (symmetric)
    d2 bj0, bj1;           ///< J~ M F, rows 0 and 1, as pairs of partial sums (b = r - J~ M F)
};

/// Stage 4, the null-space term and the normal equations (as resolve(), on the
/// rows).  Takes q, the rows of stage 3, r of stage 2, the mobility and the
/// avoidance bands; gives M F, M J~^T, G and J~ M F (NormalEq).
[[gnu::always_inline]] inline void normal_equations(const double* q, const double* m, const double* band_lo,
                                                    const double* band_hi, const double* null_k, const d2* J0,
                                                    const d2* J1, NormalEq& e) {
    d2 g00 = splat(0.0), g01 = splat(0.0), g11 = splat(0.0), bj0 = splat(0.0), bj1 = splat(0.0);
    for (int j = 0; j < 3; ++j) {
        const d2 qv = load2(q + 2 * j);
        // M F as nullspace_gradient(): the penetrations (pen > 0 ? pen : 0) into the
        // bands, times m_i gain / band (null_k_)
        const d2 pen_hi = qv - load2(band_hi + 2 * j);
        const d2 pen_lo = load2(band_lo + 2 * j) - qv;
        e.MF[j] = load2(null_k + 2 * j) * (max2(pen_lo, splat(0.0)) - max2(pen_hi, splat(0.0)));
        const d2 mj = load2(m + 2 * j);
        e.W0[j] = mj * J0[j];
        e.W1[j] = mj * J1[j];
        g00 += J0[j] * e.W0[j];
        g01 += J0[j] * e.W1[j];
        g11 += J1[j] * e.W1[j];
        bj0 += J0[j] * e.MF[j];
        bj1 += J1[j] * e.MF[j];
    }
    e.G00 = g00[0] + g00[1];
    e.G01 = g01[0] + g01[1];
    e.G11 = g11[0] + g11[1];
    e.bj0 = bj0;
    e.bj1 = bj1;
}

/// Stage 5, the damping and the damped pseudoinverse.  Takes G and J~ M F of
/// stage 4, r of stage 2 and the damping parameters; gives x = (G + mu^2 I)^-1 b,
/// b = r - J~ M F (zero where G +
/// mu^2 I is singular or not finite) and kFlagDamped where mu > 0.
[[gnu::always_inline]] inline void damped_solve(const ControllerParams& p, const NormalEq& e, double r0, double r1,
                                                double& x0, double& x1, std::uint16_t& flags) {
    const double G00 = e.G00, G01 = e.G01, G11 = e.G11, G10 = G01;
    // smallest eigenvalue of the symmetric 2x2 G = sigma_min^2 of J~ M^1/2
    const double tr2 = 0.5 * (G00 + G11);
    const double det = G00 * G11 - G01 * G10;
    const double disc = std::sqrt(maxd(tr2 * tr2 - det, 0.0));
    const double lmin = maxd(tr2 - disc, 0.0);
    // mu^2 = (1 - lmin / s2) mu_max^2 = mu_max^2 - lmin (mu_max^2 / s2): the
    // division depends on the parameters only, off the critical path
    const double s2 = p.damping_sigma * p.damping_sigma;
    const double dm2 = p.damping_max * p.damping_max;
    const double kmu = dm2 / s2;
    // x = (G + mu^2 I)^-1 b = (adj(G) b + mu^2 b) / (det G + mu^2 (tr G + mu^2)):
    // adj(G) b and det G are ready while the square root above still runs
    const double b0 = r0 - (e.bj0[0] + e.bj0[1]), b1 = r1 - (e.bj1[0] + e.bj1[1]);
    const d2 adjb = d2{G11 * b0 - G01 * b1, G00 * b1 - G10 * b0};
    double mu2 = 0.0;
    if (lmin < s2) {
        mu2 = dm2 - lmin * kmu;
        flags = flag_if(flags, mu2 > 0.0, kFlagDamped);
    }
    const double gdet = det + mu2 * ((G00 + G11) + mu2);
    x0 = 0.0;
    x1 = 0.0;
    if (gdet > 0.0 && gdet - gdet == 0.0) {
        const d2 xx = (adjb + mu2 * d2{b0, b1}) / gdet;  // both in one division
        x0 = xx[0];
        x1 = xx[1];
    }
}

/// Stage 6, the law's joint rates.  Takes M F and M J~^T of stage 4, x of stage
/// 5 and the cycle T; gives out.qdot = M F + M J~^T x and the desired increment
/// des = q' T (both zero, with kFlagTaskUndefined, where they overflow).
[[gnu::always_inline]] inline void joint_rates(const NormalEq& e, double x0, double x1, double T, double* des,
                                               StepOutput& out) {
    // (computing the increment straight from x with T folded into the rows was
    // measured slower: more live registers)
    d2 qd[3], dd[3];
    d2 qfin = splat(0.0);
    for (int j = 0; j < 3; ++j) {
        qd[j] = e.MF[j] + (e.W0[j] * x0 + e.W1[j] * x1);
        dd[j] = qd[j] * T;
        qfin += qd[j] * 0.0;
    }
    if (!(qfin[0] + qfin[1] == 0.0)) {
        out.flags |= kFlagTaskUndefined;
        for (int j = 0; j < 3; ++j) qd[j] = dd[j] = splat(0.0);
    }
    for (int j = 0; j < 3; ++j) {
        store2(out.qdot.data() + 2 * j, qd[j]);
        store2(des + 2 * j, dd[j]);
    }
}

/// The distance band's evaluation (ControllerParams::distance_min; the solves
/// out of line, cold).  Takes the forward pass and the view of stages 1 and 2,
/// the joint box and the rows; corrects the limited increment v where the lens
/// approaches the target faster than the band allows (keep_distance), with
/// kFlagDistance.
[[gnu::always_inline]] inline void distance_band(const ControllerParams& p, const FastModel& fm, const ForwardPass& f,
                                                 const TaskView& t, const JointBox& B, const d2* J0, const d2* J1,
                                                 d2* v, std::uint16_t& flags) {
    const double n = t.n;
    const double y_cam[3] = {t.zx / n, t.zy / n, t.zz / n};
    double g[kJoints];
    if (fm.zyyxyx)
        distance_gradient(AxesZYYXYX{}, fm.M, fm.tool_y, f.C, f.S, f.P, y_cam, g);
    else
        distance_gradient(ModelAxes{fm.M}, fm.M, fm.tool_y, f.C, f.S, f.P, y_cam, g);
    // y . p' = (z / n) . (w / kd) = z . w, w = kd R^T p'
    keep_distance(p, B, n, g, t.zx * t.wx + t.zy * t.wy + t.zz * t.wz, J0, J1, v, flags);
}

/// Stage 7, the limits.  Takes the law's increment des, the limiter's bounds
/// and joint box, the rows of stage 3, and (near: closer than the distance
/// band's watch distance) stages 1 and 2; gives out.dq, out.residue,
/// out.speed_scale and the limiter's flags: the limiter's box (limit_box),
/// saturation in the null space where it clamped a joint (saturate_pairs), the
/// distance band (keep_distance), the quantiser with the residue.  The stop
/// paths (an undefined task, an overflowing law) only decelerate.
[[gnu::always_inline]] inline void limits(const ControllerParams& p, const FastModel& fm, const LimitBounds& L,
                                          const JointBox& B, const StepInput& in, const double* des, const d2* J0,
                                          const d2* J1, bool near, const ForwardPass& f, const TaskView& t,
                                          StepOutput& out) {
    d2 v[3], v0[3];
    const bool clamped = limit_box(L, B, des, v, v0, out.flags, out.speed_scale);
    const bool stop = (out.flags & (kFlagTaskUndefined | kFlagInputInvalid)) != 0;
    if (__builtin_expect(clamped && !stop, 0)) saturate_pairs(p, B, J0, J1, v0, v, out.flags);
    if (__builtin_expect(near && !stop, 0)) distance_band(p, fm, f, t, B, J0, J1, v, out.flags);
    quantise_pairs(L, B, v, in.residue.data(), out.dq.data(), out.residue.data());
}
}  // namespace

void Controller::step_generic(const StepInput& in, StepOutput& out) const {
    // any task kind (task.cpp), full 6x6 Jacobian
    Kinematics k;
    forward_kinematics(model_, in.q, k);
    TaskEval e;
    evaluate_task(params_.task, k, in.target, params_.geometry, e);
    if (!e.defined || !e.Jt.allFinite() || !e.psi.allFinite() || !e.P.allFinite()) {
        stop_undefined(limiter_, in, out);
        return;
    }
    if (e.escaped) out.flags |= kFlagEscaped;
    out.psi = e.psi;
    out.qdot = resolve(e.Jt, -params_.kp * e.escape_gain * e.psi - e.P, in.q, out.flags);
    if (!out.qdot.allFinite()) {
        out.qdot = VecJ::Zero();
        out.flags |= kFlagTaskUndefined;
    }
    const VecJ des = out.qdot * params_.cycle_s;
    double J0[kJoints], J1[kJoints];
    for (int i = 0; i < kJoints; ++i) {
        J0[i] = e.Jt(0, i);
        J1[i] = e.Jt(1, i);
    }
    limit_saturating(params_, limiter_, in, des.data(), J0, J1, out);
}

void Controller::step(const StepInput& in, StepOutput& out) const {
    out.flags = 0;
    out.psi = Vec2::Zero();
    out.qdot = VecJ::Zero();
    out.speed_scale = 1.0;
    if (__builtin_expect(!configured_ || !input_valid(in, limiter_.speed_box(), limiter_.accel_box()), 0)) {
        invalid_input(in, out);
        return;
    }
    if (params_.task != TaskKind::Stereographic) {
        step_generic(in, out);
        return;
    }
    // the fast path (stages 1 to 7 above); the limiter's joint box first (from
    // q and dq_prev alone; see joint_box())
    const LimitBounds L = limiter_.bounds();
    JointBox B;
    joint_box(L, in.q.data(), in.dq_prev.data(), in.ddq_prev.data(), B);
    const FastModel fm{model_, &trans_pairs_[0][0], zyyxyx_, tool_about_y_};
    const bool point = !in.target.direction;
    ForwardPass f;
    CameraTarget cam;
    TaskView t;
    if (!forward_pass(fm, in, point, f, cam) || !task_view(params_, cam, point, t, out)) {
        stop_undefined(limiter_, in, out);
        return;
    }
    d2 J0[3], J1[3];
    task_rows(fm, f, t, point, J0, J1);
    NormalEq e;
    normal_equations(in.q.data(), params_.mobility.data(), band_lo_.data(), band_hi_.data(), null_k_.data(), J0, J1, e);
    double x0 = 0.0, x1 = 0.0;
    damped_solve(params_, e, t.r0, t.r1, x0, x1, out.flags);
    double des[kJoints];
    joint_rates(e, x0, x1, params_.cycle_s, des, out);
    limits(params_, fm, L, B, in, des, J0, J1, point && t.n < distance_watch_, f, t, out);
}

}  // namespace camtrack
