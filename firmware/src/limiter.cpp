// The limiter (limiter.hpp): configuration, input validation and the limiter
// on its own (Limiter::limit, Limiter::stop_increment).  The kernels it runs
// are in limiter_pairs.hpp, which Controller::step inlines as well.
#include "camtrack/limiter.hpp"

#include <cmath>

#include "camtrack/param_ranges.hpp"
#include "limiter_pairs.hpp"

namespace camtrack {

LimiterError Limiter::configure(const JointLimits& limits, double cycle_s, double margin, double quantum) {
    configured_ = false;
    refusal_ = {};
    if (params::first_refused(params::kLimitRows, limits, &refusal_)) return LimiterError::BadLimits;
    if (!params::check(params::kCycle, cycle_s, &refusal_)) return LimiterError::BadCycle;
    if (!params::check(params::kLimitMargin, margin, &refusal_)) return LimiterError::BadMargin;
    // (a quantum below 1e-9 rad: the rounding margin of the quantiser, 1e-9 of
    // a quantum, no longer covers the rounding of the bounds, ~1e-18 rad)
    if (!params::check(params::kIncrementQuantum, quantum, &refusal_)) return LimiterError::BadQuantum;
    // the joint range itself first: inverted limits are the limits' fault, not the margin's
    for (int i = 0; i < kJoints; ++i)
        if (!(limits.q_min[i] < limits.q_max[i])) {
            refusal_ = {params::find("JointLimits::q_max"), i, limits.q_max[i], true};
            return LimiterError::BadLimits;
        }
    const double T = cycle_s;
    bool one_side = true;
    for (int i = 0; i < kJoints; ++i) {
        const double lo = limits.q_min[i] + margin;
        const double hi = limits.q_max[i] - margin;
        if (!(hi - lo > 1e-3)) {
            refusal_ = {&params::kLimitMargin, i, margin, true};
            return LimiterError::BadMargin;
        }
        const double dqm = limits.v_max[i] * T;
        const double ddq = limits.a_max[i] * T * T;
        if (!(quantum * 4.0 < ddq) || !(quantum < dqm)) {  // (the working bounds, a quantum tighter, stay > 0)
            refusal_ = {&params::kIncrementQuantum, i, quantum, true};
            return LimiterError::BadQuantum;
        }
        q_lo_[i] = lo;
        q_hi_[i] = hi;
        // the limiter works with bounds one quantum tighter, so that quantising
        // toward zero can never push a result across a true bound
        dq_true_[i] = dqm;
        dq_max_[i] = dqm - quantum;
        ddq_max_[i] = ddq - quantum;
        free_dist_[i] = (dq_max_[i] + ddq_max_[i]) * (dq_max_[i] + ddq_max_[i]) / (2.0 * ddq_max_[i]);
        inv_dq_max_[i] = 1.0 / dq_max_[i];
        inv_ddq_max_[i] = 1.0 / ddq_max_[i];
        // a joint can be inside the free distance of at most one soft limit when its
        // range exceeds twice the free distance (with room for the rounding of the
        // two distances, which are computed separately)
        one_side &= (hi - lo) > 2.0 * free_dist_[i] * (1.0 + 1e-12) + 1e-12;
    }
    one_side_ = one_side;
    // the jerk bound: all joints or none (0: not given)
    jerk_on_ = false;
    bool any_j = false, all_j = true;
    for (int i = 0; i < kJoints; ++i) {
        any_j |= limits.j_max[i] > 0.0;
        all_j &= limits.j_max[i] > 0.0;
    }
    if (any_j && !all_j) {
        for (int i = 0; i < kJoints; ++i)
            if (!(limits.j_max[i] > 0.0)) refusal_ = {&params::kJerk, i, limits.j_max[i], true};
        return LimiterError::BadJerk;
    }
    for (int i = 0; i < kJoints; ++i) {
        ddq_true_[i] = limits.a_max[i] * T * T;
        if (!any_j) continue;
        if (axes_[i].configure(q_lo_[i], q_hi_[i], limits.v_max[i], limits.a_max[i], limits.j_max[i], T, quantum) !=
            JerkAxisError::Ok) {
            refusal_ = {&params::kJerk, i, limits.j_max[i], true};
            return LimiterError::BadJerk;
        }
        jerk_[i] = axes_[i].J();
        inv2j_[i] = 0.5 / axes_[i].J();
        inv2a_[i] = 0.5 / axes_[i].A();
        ramp_[i] = axes_[i].ramp();
    }
    jerk_on_ = any_j;
    quantum_ = quantum;
    inv_quantum_ = quantum > 0.0 ? 1.0 / quantum : 0.0;
    // (the bounds are ~1e-2 rad: 1e-9 of a quantum is far above their rounding)
    quantum_w_ = quantum * (1.0 - 1e-9);
    bool small = quantum > 0.0;
    for (int i = 0; i < kJoints; ++i) small &= (dq_max_[i] + 2.0 * quantum) * inv_quantum_ < 2147483000.0;
    trunc_i32_ = small;
    configured_ = true;
    return LimiterError::Ok;
}

bool Limiter::safe_state(const VecJ& q, const VecJ& dq_prev, VecJ& q_safe, VecJ& dq_prev_safe) const {
    bool ok = true;
    for (int i = 0; i < kJoints; ++i) {
        // q: finite and |q| < kMaxAngle (where the fast sine and cosine hold;
        // the limiter's arithmetic stays finite for any finite q, the braking
        // bounds being clamped at zero beyond a limit); else the middle of the
        // soft range, where no braking bound binds
        const bool q_ok = std::abs(q[i]) < kMaxAngle;  // (NaN fails)
        q_safe[i] = q_ok ? q[i] : 0.5 * (q_lo_[i] + q_hi_[i]);
        // dq_prev: inside the true speed box |dq_prev| <= v_max T, which every
        // increment the limiter sends satisfies (NaN fails the comparison); else
        // clamped into it, NaN to 0, so that the stop that follows is computed
        // from a value a drive can have and is itself within v_max T
        const bool d_ok = std::abs(dq_prev[i]) <= dq_true_[i];
        dq_prev_safe[i] =
            d_ok ? dq_prev[i] : (dq_prev[i] > 0.0 ? dq_true_[i] : (dq_prev[i] < 0.0 ? -dq_true_[i] : 0.0));
        ok = ok && q_ok && d_ok;
    }
    return ok;
}

VecJ Limiter::limit(const VecJ& q, const VecJ& dq_prev, const VecJ& dq_des, std::uint16_t& flags, double* speed_scale,
                    VecJ* residue, VecJ* limited, const VecJ* ddq_prev) const {
    // 1. speed: one factor for the whole vector, so the direction is kept
    // 2. acceleration: one factor for the change of increment
    // 3. per joint: the intersection of the speed box, the acceleration box
    //    around dq_prev and the braking bounds that keep the joint able to stop
    //    inside its soft limits at a_max (recursively feasible; docs/controller.md),
    //    then quantisation with the residue.  limit_pairs() does all four.
    // Inputs first (limiter.hpp): an invalid state or a non-finite desired
    // increment is flagged, and the limiter decelerates from the state made safe.
    VecJ dq, r_out, qs, dps, aps = VecJ::Zero();
    bool state_ok = safe_state(q, dq_prev, qs, dps);
    if (ddq_prev) state_ok &= safe_change(*ddq_prev, aps);
    // the desired increment finite, and not so large that its ratio to the speed
    // bound overflows (1e307 would make the speed factor infinite and the
    // limited increment NaN, clamped to the top of the box); the residue finite
    const bool des_ok = dq_des.allFinite() && (dq_des.cwiseAbs().cwiseProduct(inv_dq_max_).array() < 1e300).all() &&
                        (residue == nullptr || residue->allFinite());
    if (!configured_ || !state_ok || !des_ok) {
        flags |= kFlagInputInvalid;
        VecJ lim;
        if (configured_) {
            const VecJ zero = VecJ::Zero();
            double s = 1.0;
            std::uint16_t f = 0;
            const LimitBounds L = bounds();
            JointBox B;
            joint_box(L, qs.data(), dps.data(), aps.data(), B);
            limit_pairs(L, B, zero.data(), zero.data(), dq.data(), r_out.data(), lim.data(), f, s);
            flags |= f;
        } else {
            dq = lim = VecJ::Zero();
        }
        if (residue) *residue = VecJ::Zero();
        if (limited) *limited = lim;
        if (speed_scale) *speed_scale = 1.0;
        return dq;
    }
    const VecJ r_in = residue ? *residue : VecJ::Zero();
    double s = 1.0;
    const LimitBounds L = bounds();
    JointBox B;
    joint_box(L, q.data(), dq_prev.data(), aps.data(), B);
    limit_pairs(L, B, dq_des.data(), r_in.data(), dq.data(), r_out.data(), limited ? limited->data() : nullptr, flags,
                s);
    if (residue) *residue = r_out;
    if (speed_scale) *speed_scale = s;
    return dq;
}

VecJ Limiter::stop_increment(const VecJ& q, const VecJ& dq_prev, std::uint16_t* flags) const {
    std::uint16_t f = 0;
    VecJ dq = limit(q, dq_prev, VecJ::Zero(), f);
    if (flags) *flags |= f;
    return dq;
}

VecJ Limiter::stop_increment(const VecJ& q, const VecJ& dq_prev, const VecJ& ddq_prev, std::uint16_t* flags,
                             VecJ* residue) const {
    std::uint16_t f = 0;
    VecJ dq = limit(q, dq_prev, VecJ::Zero(), f, nullptr, residue, nullptr, &ddq_prev);
    if (flags) *flags |= f;
    return dq;
}

bool Limiter::safe_change(const VecJ& ddq_prev, VecJ& ddq_prev_safe) const {
    // inside the true acceleration box |ddq_prev| <= a_max T^2 (every change the
    // limiter sends is, to the rounding of the difference, hence the 1e-9 of
    // it); else clamped into it, NaN to 0
    bool ok = true;
    for (int i = 0; i < kJoints; ++i) {
        const double a = ddq_prev[i], b = ddq_true_[i];
        const bool a_ok = std::abs(a) <= b * (1.0 + 1e-9);
        // (a valid value as it is, as Controller::step takes it; else clamped)
        ddq_prev_safe[i] = a_ok ? a : (a > b ? b : (a < -b ? -b : 0.0));
        ok = ok && a_ok;
    }
    return ok;
}

}  // namespace camtrack
