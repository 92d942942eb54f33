// Internal to firmware/src: the limiter's kernels on pairs of joints (the
// joint box and the four stages of limiter.hpp), shared by limiter.cpp
// (Limiter::limit) and controller.cpp (Controller::step, which inlines them
// into its fast path: the joint box first, the stages last).  Internal linkage
// (an unnamed namespace), as when they were local to controller.cpp.
#pragma once

#include "camtrack/limiter.hpp"
#include "pairs.hpp"

namespace camtrack {

namespace detail {
/// Bounds of the limiter (the Limiter's members), read as pairs (joints 2j, 2j+1).
struct LimitBounds {
    const double* dq_max;
    const double* ddq_max;
    const double* inv_dq_max;   ///< 1 / dq_max
    const double* inv_ddq_max;  ///< 1 / ddq_max
    const double* free_dist;
    const double* q_lo;
    const double* q_hi;
    double quantum;
    double inv_quantum;  ///< 1 / quantum (0 if quantum = 0)
    /// quantum less a rounding margin: how far a sent increment may lie outside
    /// the limiter's speed and acceleration box (whose bounds are one quantum
    /// tighter than the true ones), so that it stays strictly inside the true
    /// bounds whatever their rounding
    double widen;
    /// every |increment| the quantiser sees (the speed box plus two quanta) is
    /// below 2^31 quanta: it truncates through int32
    bool trunc_i32;
    /// every joint's soft range exceeds twice its free distance, so at most the
    /// nearer soft limit's braking bound can be below the speed box
    bool one_side;
    /// the jerk bound (jerk_axis.hpp), nullptr: none.  Then the box of stage 3
    /// is the axes' (jerk, acceleration, speed approach, position under the
    /// jerk bound) instead of the acceleration-limited one, and the increment
    /// is approached without overshoot (jerk_box, limit_box).
    const JerkAxis* axes;
    const double* jerk;   ///< J = j_max T^3 - quantum
    const double* inv2j;  ///< 1 / (2 J)
    const double* inv2a;  ///< 1 / (2 ddq_max)
    const double* ramp;   ///< the fallback brake's ramp, cycles (JerkAxis::ramp)
};
}  // namespace detail

inline detail::LimitBounds Limiter::bounds() const {
    return {dq_max_.data(),
            ddq_max_.data(),
            inv_dq_max_.data(),
            inv_ddq_max_.data(),
            free_dist_.data(),
            q_lo_.data(),
            q_hi_.data(),
            quantum_,
            inv_quantum_,
            quantum_w_,
            trunc_i32_,
            one_side_,
            jerk_on_ ? axes_ : nullptr,
            jerk_.data(),
            inv2j_.data(),
            inv2a_.data(),
            ramp_.data()};
}

namespace {
using detail::LimitBounds;

/// The per-joint box of the limiter's stage 3, from q and dq_prev alone: the
/// speed box, the acceleration box around dq_prev and the braking bounds.
/// The step computes it first, so that its square roots run while the divide
/// and square-root unit is otherwise idle (during the sine/cosine and the
/// first chain pass) instead of at the end, after the task's divisions.
struct JointBox {
    d2 dp[3];  ///< dq_prev
    d2 lo[3];
    d2 hi[3];
    /// the quantiser's clamp (limit_pairs, stage 4): truncation toward zero of
    /// any value in [xlo, xhi] is inside every true bound
    d2 xlo[3];
    d2 xhi[3];
    // the jerk bound's state (L.axes only)
    d2 ap[3];  ///< ddq_prev
    /// bit i: joint i is inside its braking zone (JerkAxis::box and cap ran for it)
    unsigned near = 0;
};

/// The joint box under the jerk bound (L.axes): per joint the box of
/// JerkAxis::box(q, dp, ap), with the quantiser's clamp resolved where it
/// crosses (JerkAxis::step: the derived end wins).  Outside a dynamic braking
/// zone (below) the position bounds cannot bind and are not searched; inside
/// it the axis computes the box itself.  The zone: from v <= vc (the top of
/// the clamp toward that limit, at least 0) and a change a <= ac, every later
/// increment of the fallback brake and of the smooth stop is below vpk = vc +
/// ac^2 / (2 J) (an acceleration released at J), so both travels are below
/// ramp vpk + vpk^2 / (2 ddq_max) (jerk_axis.hpp) and the position and
/// smooth-stop tests pass wherever the distance exceeds 2 vc plus that (the
/// step's own travel and the smooth stop's margin of one cycle).
/// tests/test_jerk_limiter.cpp checks the boxes against JerkAxis::box.
inline void jerk_box(const LimitBounds& L, const double* q, const double* dq_prev, const double* ddq_prev,
                     JointBox& B) {
    const d2 w = splat(L.widen);
    const d2 qu = splat(L.quantum);
    const d2 zero = splat(0.0);
    B.near = 0;
    for (int j = 0; j < 3; ++j) {
        const d2 dp = load2(dq_prev + 2 * j);
        const d2 ap = load2(ddq_prev + 2 * j);
        const d2 A = load2(L.ddq_max + 2 * j);
        const d2 V = load2(L.dq_max + 2 * j);
        const d2 J = load2(L.jerk + 2 * j);
        const d2 qv = load2(q + 2 * j);
        // plain bounds (jerk, acceleration, speed), widened by a quantum for the
        // quantiser; the speed approach, derived, without slack (JerkAxis::box)
        const d2 lo_p = max2(max2(dp + ap - J, dp - A), -V);
        const d2 hi_p = min2(min2(dp + ap + J, dp + A), V);
        const d2 lo_d = dp + J - fastmath::sqrt2(J * J + 2.0 * J * max2(V + dp, zero));
        const d2 hi_d = dp - J + fastmath::sqrt2(J * J + 2.0 * J * max2(V - dp, zero));
        const d2 lo = max2(lo_p, lo_d), hi = min2(hi_p, hi_d);
        d2 xlo = max2(lo_p - w, lo_d), xhi = min2(hi_p + w, hi_d);
        const i2 xlo_der = lo_d >= lo_p - w, xhi_der = hi_d <= hi_p + w;
        // the dynamic braking zone toward each limit
        const d2 d_hi = load2(L.q_hi + 2 * j) - qv - 1e-12;
        const d2 d_lo = qv - load2(L.q_lo + 2 * j) - 1e-12;
        const d2 n = load2(L.ramp + 2 * j), i2j = load2(L.inv2j + 2 * j), i2a = load2(L.inv2a + 2 * j);
        const d2 vch = max2(xhi, zero), ach = max2(xhi - dp, zero);
        const d2 pkh = vch + ach * ach * i2j;
        const d2 vcl = max2(-xlo, zero), acl = max2(dp - xlo, zero);
        const d2 pkl = vcl + acl * acl * i2j;
        const i2 in_zone =
            (d_hi < 2.0 * vch + n * pkh + pkh * pkh * i2a) | (d_lo < 2.0 * vcl + n * pkl + pkl * pkl * i2a);
        // the quantiser's clamp a quantum further in on the side toward zero
        // where it excludes zero; where it crosses, the derived end wins
        xlo = xlo + reinterpret_cast<d2>((xlo > 0.0) & reinterpret_cast<i2>(qu));
        xhi = xhi - reinterpret_cast<d2>((xhi < 0.0) & reinterpret_cast<i2>(qu));
        const i2 cross = xlo > xhi;
        const i2 take_hi = xhi_der | ~xlo_der;
        const d2 e =
            reinterpret_cast<d2>((take_hi & reinterpret_cast<i2>(xhi)) | (~take_hi & reinterpret_cast<i2>(xlo)));
        B.dp[j] = dp;
        B.ap[j] = ap;
        B.lo[j] = lo;
        B.hi[j] = hi;
        B.xlo[j] = reinterpret_cast<d2>((cross & reinterpret_cast<i2>(e)) | (~cross & reinterpret_cast<i2>(xlo)));
        B.xhi[j] = reinterpret_cast<d2>((cross & reinterpret_cast<i2>(e)) | (~cross & reinterpret_cast<i2>(xhi)));
        if (__builtin_expect((in_zone[0] | in_zone[1]) != 0, 0)) {
            for (int k = 0; k < 2; ++k) {
                if (in_zone[k] == 0) continue;
                const int i = 2 * j + k;
                const JerkAxis::Box b = L.axes[i].box(q[i], dp[k], ap[k]);
                double bxlo = b.xlo, bxhi = b.xhi;
                if (bxlo > bxhi) bxlo = bxhi = (b.xhi_derived || !b.xlo_derived) ? b.xhi : b.xlo;
                B.lo[j][k] = b.soft_lo;  // (the smooth stop's box, inside the box)
                B.hi[j][k] = b.soft_hi;
                B.xlo[j][k] = bxlo;
                B.xhi[j][k] = bxhi;
                B.near |= 1u << i;
            }
        }
    }
}

inline void joint_box(const LimitBounds& L, const double* q, const double* dq_prev, const double* ddq_prev,
                      JointBox& B) {
    if (L.axes) {
        jerk_box(L, q, dq_prev, ddq_prev, B);
        return;
    }
    const d2 lift = splat(1e300);
    const d2 w = splat(L.widen);
    const d2 qu = splat(L.quantum);
    for (int j = 0; j < 3; ++j) {
        const d2 dp = load2(dq_prev + 2 * j);
        const d2 dd = load2(L.ddq_max + 2 * j);
        const d2 dm = load2(L.dq_max + 2 * j);
        const d2 fd = load2(L.free_dist + 2 * j);
        const d2 qv = load2(q + 2 * j);
        d2 hi = min2(dm, dp + dd);
        d2 lo = max2(-dm, dp - dd);
        // the bounds of the sent increment (his, los): the speed and acceleration
        // bounds widened by L.widen, back to just inside the true ones; the
        // braking bounds as they are
        d2 his = hi + w;
        d2 los = lo - w;
        const d2 d_hi = load2(L.q_hi + 2 * j) - qv;
        const d2 d_lo = qv - load2(L.q_lo + 2 * j);
        // braking bound max(sqrt(2 dd D) - dd, 0) toward a limit at distance D,
        // only inside the free distance: beyond it the bound is lifted by adding
        // 1e300 (exact: max2(b, 0) + 0 = max2(b, 0), and min2(hi, 1e300) = hi)
        if (L.one_side) {
            // the farther limit is beyond the free distance (configure() checked
            // that the range allows no other case), so its bound is lifted anyway
            const i2 hi_near = d_hi < d_lo;
            const d2 dn = min2(d_hi, d_lo);
            const d2 b = fastmath::sqrt2(2.0 * dd * max2(dn, splat(0.0))) - dd;
            const d2 far = reinterpret_cast<d2>(~(dn < fd) & reinterpret_cast<i2>(lift));
            // the bound where that limit is the nearer one, lifted on the other side
            // (bound + 1e300 is 1e300 to rounding, as above)
            const d2 bound = max2(b, splat(0.0)) + far;
            const d2 bh = bound + reinterpret_cast<d2>(~hi_near & reinterpret_cast<i2>(lift));
            const d2 bl = -(bound + reinterpret_cast<d2>(hi_near & reinterpret_cast<i2>(lift)));
            hi = min2(hi, bh);
            lo = max2(lo, bl);
            his = min2(his, bh);
            los = max2(los, bl);
        } else {
            const d2 b_hi = fastmath::sqrt2(2.0 * dd * max2(d_hi, splat(0.0))) - dd;
            const d2 b_lo = fastmath::sqrt2(2.0 * dd * max2(d_lo, splat(0.0))) - dd;
            const d2 far_hi = reinterpret_cast<d2>(~(d_hi < fd) & reinterpret_cast<i2>(lift));
            const d2 far_lo = reinterpret_cast<d2>(~(d_lo < fd) & reinterpret_cast<i2>(lift));
            const d2 bh = max2(b_hi, splat(0.0)) + far_hi;
            const d2 bl = -(max2(b_lo, splat(0.0)) + far_lo);
            hi = min2(hi, bh);
            lo = max2(lo, bl);
            his = min2(his, bh);
            los = max2(los, bl);
        }
        B.dp[j] = dp;
        B.lo[j] = lo;
        B.hi[j] = hi;
        // truncation toward zero moves a value by less than a quantum toward
        // zero: across los only where los > 0, across his only where his < 0
        // (the acceleration box excludes zero), so there the clamp is a quantum
        // further in (his - quantum >= los there to rounding, as the box is
        // nonempty; where rounding crosses them, the clamp's max, last, gives
        // xlo = los < 0, whose truncation is below his as well)
        B.xhi[j] = his - reinterpret_cast<d2>((his < 0.0) & reinterpret_cast<i2>(qu));
        B.xlo[j] = los + reinterpret_cast<d2>((los > 0.0) & reinterpret_cast<i2>(qu));
    }
}

/// The limiter's stages on pairs, given the joint box of q and dq_prev; see
/// Limiter::limit for the stages.  Branch-free except for configuration
/// constants and the rare speed-scaled case, so its cost hardly depends on
/// which limits are active.  The divide and square-root unit is the step's
/// scarcest resource (each operation blocks it for several cycles): the scale
/// factors are found with products by the bounds' reciprocals and one division
/// for both, and each joint takes one square root, for its nearer soft limit.
/// res_in / res_out (quantise_pairs): the quantiser's residue (controller.hpp,
/// StepInput; limiter.hpp).
/// limit_box: stages 1 to 3, the limited increment v (before quantisation) and
/// v0, the increment of stages 1 and 2 before the clamp of stage 3; returns
/// whether stage 3 clamped a joint (kFlagPositionLimited).
inline bool limit_box(const LimitBounds& L, const JointBox& B, const double* dq_des, d2* v, d2* v0,
                      std::uint16_t& flags, double& speed_scale) {
    d2 des[3];
    for (int j = 0; j < 3; ++j) des[j] = load2(dq_des + 2 * j);
    // 1. speed: s = 1 / max(1, m_s), m_s = max_i |des_i| / dq_max_i: one factor
    //    for the whole vector
    // 2. acceleration: one factor sa for the change of increment diff = s des - dq_prev,
    //    sa = 1 / max(1, max_i |diff_i| / ddq_max_i)
    // (max2(ratio, m) keeps m where a ratio is NaN)
    d2 ms = splat(1.0);
    for (int j = 0; j < 3; ++j) ms = max2(abs2(des[j]) * load2(L.inv_dq_max + 2 * j), ms);
    double m_s = maxd(ms[0], ms[1]);
    if (__builtin_expect(!(m_s < 1e300), 0)) {
        // a desired increment whose ratio to the speed bound overflows (the fast
        // path's law near an undamped singularity): not a motion, decelerate
        flags |= kFlagInputInvalid;
        for (int j = 0; j < 3; ++j) des[j] = splat(0.0);
        m_s = 1.0;
    }
    double s = 1.0, sa = 1.0;
    d2 diff[3];
    bool accel = false;
    if (m_s > 1.0) {
        // speed-scaled (the saturated case): with diff' = des - m_s dq_prev = m_s diff,
        // sa diff = min(1/m_s, 1/m_a') diff' for m_a' = max_i |diff'_i| / ddq_max_i,
        // so both divisions are one, and it need not wait for s
        d2 ma = splat(0.0);
        for (int j = 0; j < 3; ++j) {
            diff[j] = des[j] - m_s * B.dp[j];
            ma = max2(abs2(diff[j]) * load2(L.inv_ddq_max + 2 * j), ma);
        }
        const d2 r = splat(1.0) / d2{m_s, maxd(ma[0], ma[1])};
        s = r[0];
        sa = mind(r[0], r[1]);
        accel = r[1] < r[0];
    } else {
        // the usual case: s = 1, one division for sa
        d2 ma = splat(1.0);
        for (int j = 0; j < 3; ++j) {
            diff[j] = des[j] - B.dp[j];
            ma = max2(abs2(diff[j]) * load2(L.inv_ddq_max + 2 * j), ma);
        }
        sa = 1.0 / maxd(ma[0], ma[1]);
        accel = sa < 1.0;
    }
    flags = flag_if(flags, m_s > 1.0, kFlagSpeedScaled);
    speed_scale = s;
    flags = flag_if(flags, accel, kFlagAccelLimited);
    // 3. per joint: into the box (speed, acceleration around dq_prev, braking)
    i2 clamped = {0, 0};
    for (int j = 0; j < 3; ++j) v0[j] = B.dp[j] + sa * diff[j];
    if (L.axes) {
        // under the jerk bound, the increment approached without overshoot: per
        // joint the nearer to dq_prev of v0 (stages 1 and 2, which keep the
        // direction) and JerkAxis::shape() of the speed-scaled increment; inside
        // the braking zone the box below is the smooth stop's (jerk_box)
        const d2 sv = splat(s);
        for (int j = 0; j < 3; ++j) {
            const d2 vs = m_s > 1.0 ? sv * des[j] : des[j];
            const d2 dp = B.dp[j];
            const d2 J = load2(L.jerk + 2 * j);
            const d2 x = vs - dp;
            const i2 up = vs >= dp;
            const d2 sq = fastmath::sqrt2(J * J + 2.0 * J * abs2(x));
            const d2 st = max2(J, sq - J);
            const d2 sh_up = min2(min2(vs, dp + st), v0[j]);
            const d2 sh_dn = max2(max2(vs, dp - st), v0[j]);
            v0[j] = reinterpret_cast<d2>((up & reinterpret_cast<i2>(sh_up)) | (~up & reinterpret_cast<i2>(sh_dn)));
        }
    }
    for (int j = 0; j < 3; ++j) {
        // v > hi (or NaN): hi; then v < lo: lo (min2/max2 are exactly these selects)
        v[j] = max2(min2(v0[j], B.hi[j]), B.lo[j]);
        clamped |= (v[j] != v0[j]);
    }
    const bool any = (clamped[0] | clamped[1]) != 0;
    flags = flag_if(flags, any, kFlagPositionLimited);
    return any;
}

/// Stage 4 of the limiter: quantise the limited increment v with the residue.
inline void quantise_pairs(const LimitBounds& L, const JointBox& B, const d2* v, const double* res_in, double* dq_out,
                           double* res_out) {
    // 4. quantise with the residue r (controller.hpp): xc = clamp(v + r, xlo,
    //    xhi), the sent increment t = trunc(xc / quantum) quantum, toward zero
    //    (with the reciprocal: where the quotient is within rounding of a whole
    //    number the product may round up to it, ~1e-16 |xc|, far inside the
    //    margin of the speed and acceleration bounds; toward a braking bound
    //    the same as the truncation of v without a residue), the new residue
    //    xc - t, |xc - t| < quantum.  [xlo, xhi] (joint_box) is the limiter's
    //    box widened back to the true speed and acceleration bounds, the braking
    //    bounds as they are, a quantum tighter on the side toward zero where the
    //    box excludes zero: truncating anything in it stays inside every bound,
    //    whatever r is (a NaN r gives xhi, +-inf a bound).  With r from previous
    //    steps the clamp acts only where a braking bound binds.  With r = 0,
    //    t = trunc(v): the quantisation toward zero without a residue.
    if (L.trunc_i32) {
        // |clamp(x)| < 2^31 quanta (configure()): two at a time through int32 (exact)
        const d2 qv = splat(L.quantum);
        for (int j = 0; j < 3; ++j) {
            const d2 xc = max2(min2(v[j] + load2(res_in + 2 * j), B.xhi[j]), B.xlo[j]);
            const d2 t = fastmath::trunc2_i32(xc * L.inv_quantum) * qv;
            store2(dq_out + 2 * j, t);
            store2(res_out + 2 * j, xc - t);
        }
    } else {
        // no quantum (then no residue), or one so small that increments reach 2^31 quanta
        for (int j = 0; j < 3; ++j) {
            for (int k = 0; k < 2; ++k) {
                const int i = 2 * j + k;
                double t = v[j][k], r = 0.0;
                if (L.quantum > 0.0) {
                    const double xc = maxd(mind(v[j][k] + res_in[i], B.xhi[j][k]), B.xlo[j][k]);
                    t = trunc_to(xc, L.inv_quantum, L.quantum);
                    r = xc - t;
                }
                dq_out[i] = t;
                res_out[i] = r;
            }
        }
    }
}

/// The limiter of Limiter::limit on pairs, given the joint box of q and
/// dq_prev: the four stages (limit_box, quantise_pairs).  limited (may be
/// nullptr): the increment before quantisation.
inline void limit_pairs(const LimitBounds& L, const JointBox& B, const double* dq_des, const double* res_in,
                        double* dq_out, double* res_out, double* limited, std::uint16_t& flags, double& speed_scale) {
    d2 v[3], v0[3];
    limit_box(L, B, dq_des, v, v0, flags, speed_scale);
    if (limited)
        for (int j = 0; j < 3; ++j) store2(limited + 2 * j, v[j]);
    quantise_pairs(L, B, v, res_in, dq_out, res_out);
}

}  // namespace
}  // namespace camtrack
