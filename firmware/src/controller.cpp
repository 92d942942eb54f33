#include "camtrack/controller.hpp"

#include <cmath>

#include "camtrack/fastmath.hpp"

namespace camtrack {

namespace detail {
/// Bounds of the limiter (the Controller's members), read as pairs (joints 2j, 2j+1).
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
};
}  // namespace detail

namespace {
// not std::fmax (may become a libm call on baseline x86-64), not a plain
// ternary (may become a data-dependent jump): fastmath's MAXSD/MINSD
inline double maxd(double a, double b) { return fastmath::maxs(a, b); }
inline double mind(double a, double b) { return fastmath::mins(a, b); }
inline double trunc_to(double v, double inv_q, double q) {
    return static_cast<double>(static_cast<long long>(v * inv_q)) * q;
}

// ---------------------------------------------------------------- fast path
// The step works on pairs of doubles (d2: SSE2 on x86-64, NEON on AArch64, two
// scalars elsewhere; see fastmath.hpp).  Six joint values are three pairs.
using fastmath::abs2;
using fastmath::d2;
using fastmath::i2;
using fastmath::max2;
using fastmath::min2;
using fastmath::splat;

inline d2 load2(const double* p) {
    d2 v;
    __builtin_memcpy(&v, p, sizeof v);
    return v;
}
inline void store2(double* p, d2 v) { __builtin_memcpy(p, &v, sizeof v); }
/// flags | (c ? bit : 0) without a branch (the conditions differ from input to input)
inline std::uint16_t flag_if(std::uint16_t flags, bool c, unsigned bit) {
    return static_cast<std::uint16_t>(flags | (static_cast<unsigned>(c) * bit));
}
constexpr long long kSignBit = static_cast<long long>(0x8000000000000000ULL);
inline i2 splat_i(long long a) { return i2{a, a}; }
inline d2 lo2(d2 a) { return d2{a[0], a[0]}; }  // (a0, a0)
inline d2 hi2(d2 a) { return d2{a[1], a[1]}; }  // (a1, a1)

/// Rotation of a vector about coordinate axis `a` by the angle with cosine c
/// and sine s (Rot_a(theta) p); T is double (one vector) or d2 (two vectors,
/// lane by lane).
template <typename T, typename S>
inline void rot_axis(int a, S c, S s, T& x, T& y, T& z) {
    if (a == 0) {
        const T u = y, v = z;
        y = c * u - s * v;
        z = s * u + c * v;
    } else if (a == 1) {
        const T u = z, v = x;
        z = c * u - s * v;
        x = s * u + c * v;
    } else {
        const T u = x, v = y;
        x = c * u - s * v;
        y = s * u + c * v;
    }
}

/// The inverse rotation, Rot_a(theta)^T p = Rot_a(-theta) p.
template <typename T, typename S>
inline void rot_axis_t(int a, S c, S s, T& x, T& y, T& z) {
    if (a == 0) {
        const T u = y, v = z;
        y = c * u + s * v;
        z = c * v - s * u;
    } else if (a == 1) {
        const T u = z, v = x;
        z = c * u + s * v;
        x = c * v - s * u;
    } else {
        const T u = x, v = y;
        x = c * u + s * v;
        y = c * v - s * u;
    }
}

/// p <- M p (trans = false) or M^T p (trans = true) for a general rotation M.
template <typename T>
inline void mul3(const Mat3& M, bool trans, T& x, T& y, T& z) {
    const T px = x, py = y, pz = z;
    if (!trans) {
        x = M(0, 0) * px + M(0, 1) * py + M(0, 2) * pz;
        y = M(1, 0) * px + M(1, 1) * py + M(1, 2) * pz;
        z = M(2, 0) * px + M(2, 1) * py + M(2, 2) * pz;
    } else {
        x = M(0, 0) * px + M(1, 0) * py + M(2, 0) * pz;
        y = M(0, 1) * px + M(1, 1) * py + M(2, 1) * pz;
        z = M(0, 2) * px + M(1, 2) * py + M(2, 2) * pz;
    }
}

/// True if M is a rotation about its y axis with exact zeros where such a
/// rotation has them (the KR16's tool0, rpy (0, pi/2, 0), is one).
inline bool about_y(const Mat3& M) {
    return M(0, 1) == 0.0 && M(1, 0) == 0.0 && M(1, 2) == 0.0 && M(2, 1) == 0.0 && M(1, 1) == 1.0;
}

/// mul3 for a rotation about y (about_y(M)): the same products without the
/// zero terms (x*0 + y*1 terms are exact, so the results are identical).
template <typename T>
inline void mul3_y(const Mat3& M, bool trans, T& x, T& z) {
    const T px = x, pz = z;
    if (!trans) {
        x = M(0, 0) * px + M(0, 2) * pz;
        z = M(2, 0) * px + M(2, 2) * pz;
    } else {
        x = M(0, 0) * px + M(2, 0) * pz;
        z = M(0, 2) * px + M(2, 2) * pz;
    }
}

/// Component `k` of (x, y, z).
template <typename T>
inline T comp(int k, const T& x, const T& y, const T& z) {
    return k == 0 ? x : (k == 1 ? y : z);
}

/// The chain's joint axes as the fast path reads them: at run time from the
/// model, or as compile-time constants for a known axis pattern without fixed
/// rotations (then the per-joint dispatch folds away).
struct ModelAxes {
    const RobotModel& m;
    int axis(int i) const { return m.axis[i]; }
    bool rot(int i) const { return m.has_rot[i]; }
};
template <int A0, int A1, int A2, int A3, int A4, int A5>
struct FixedAxes {
    static constexpr int axis(int i) {
        return i == 0 ? A0 : i == 1 ? A1 : i == 2 ? A2 : i == 3 ? A3 : i == 4 ? A4 : A5;
    }
    static constexpr bool rot(int) { return false; }
};
/// Axis pattern of the KR16 and of most 6R industrial arms (KUKA, ABB, Fanuc,
/// Staeubli): z, y, y, x, y, x, as build_model() folds them.
using AxesZYYXYX = FixedAxes<2, 1, 1, 0, 1, 0>;
constexpr std::uint8_t kAxesZYYXYX[kJoints] = {2, 1, 1, 0, 1, 0};

/// Pass 1 for a point target: lane 0 = the point, lane 1 = its rate, into every
/// joint frame, u_i = Rot_i^T Rfix_i^T (u_{i-1} - t_i) (translations move the
/// point, not its rate); P[i] = lane 0 in frame i.  Ends in the last joint frame.
template <typename Ax>
inline void point_forward(const Ax& ax, const RobotModel& M, const double* tz, const d2* C, const d2* S, d2& X,
                          d2& Y, d2& Z, double (*P)[3]) {
#pragma GCC unroll 6
    for (int i = 0; i < kJoints; ++i) {
        // (t, 0) pairs: one subtraction per component, no lane insert
        X -= load2(tz + 6 * i);
        Y -= load2(tz + 6 * i + 2);
        Z -= load2(tz + 6 * i + 4);
        if (ax.rot(i)) mul3(M.Rfix[i], true, X, Y, Z);
        rot_axis_t(ax.axis(i), C[i], S[i], X, Y, Z);
        P[i][0] = X[0];
        P[i][1] = Y[0];
        P[i][2] = Z[0];
    }
}

/// Pass 2 for a point target: (a1, a2) from the last joint frame back to the
/// base; Jc[i] = (P_u A_v - P_v A_u) in frame i, i.e. column i of J~ / (kd s_i).
template <typename Ax>
inline void point_columns(const Ax& ax, const RobotModel& M, const d2* C, const d2* S, d2 X, d2 Y, d2 Z,
                          const double (*P)[3], d2* Jc) {
#pragma GCC unroll 6
    for (int i = kJoints - 1; i >= 0; --i) {
        const double* Pi = P[i];
        const int a = ax.axis(i);
        if (a == 0) Jc[i] = splat(Pi[1]) * Z - splat(Pi[2]) * Y;
        else if (a == 1) Jc[i] = splat(Pi[2]) * X - splat(Pi[0]) * Z;
        else Jc[i] = splat(Pi[0]) * Y - splat(Pi[1]) * X;
        if (i > 0) {
            rot_axis(a, C[i], S[i], X, Y, Z);
            if (ax.rot(i)) mul3(M.Rfix[i], false, X, Y, Z);
        }
    }
}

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
};

inline void joint_box(const LimitBounds& L, const double* q, const double* dq_prev, JointBox& B) {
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

/// The limiter of Controller::limit on pairs, given the joint box of q and
/// dq_prev; see there for the stages.  Branch-free except for configuration
/// constants and the rare speed-scaled case, so its cost hardly depends on
/// which limits are active.  The divide and square-root unit is the step's
/// scarcest resource (each operation blocks it for several cycles): the scale
/// factors are found with products by the bounds' reciprocals and one division
/// for both, and each joint takes one square root, for its nearer soft limit.
/// res_in / res_out: the quantiser's residue (controller.hpp, StepInput);
/// limited (may be nullptr): the increment before quantisation.
inline void limit_pairs(const LimitBounds& L, const JointBox& B, const double* dq_des, const double* res_in,
                        double* dq_out, double* res_out, double* limited, std::uint16_t& flags,
                        double& speed_scale) {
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
    d2 v[3];
    for (int j = 0; j < 3; ++j) {
        // v > hi (or NaN): hi; then v < lo: lo (min2/max2 are exactly these selects)
        const d2 v0 = B.dp[j] + sa * diff[j];
        v[j] = max2(min2(v0, B.hi[j]), B.lo[j]);
        clamped |= (v[j] != v0);
    }
    flags = flag_if(flags, (clamped[0] | clamped[1]) != 0, kFlagPositionLimited);
    if (limited)
        for (int j = 0; j < 3; ++j) store2(limited + 2 * j, v[j]);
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
        case ParamError::BadQuantum: return "increment quantum must be 0 or >= 1e-9 rad, and below a quarter of a_max T^2";
        case ParamError::BadGeometry: return "min distance must be > 0 and escape rho in (0, 0.5]";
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
    if (!(p.geometry.min_distance > 0.0) || !(p.geometry.escape_rho > 0.0 && p.geometry.escape_rho <= 0.5))
        return ParamError::BadGeometry;
    const double T = p.cycle_s;
    bool one_side = true;
    for (int i = 0; i < kJoints; ++i) {
        const double lo = model.limits.q_min[i] + p.limit_margin;
        const double hi = model.limits.q_max[i] - p.limit_margin;
        if (!(p.limit_margin >= 0.0) || !(hi - lo > 1e-3)) return ParamError::BadMargin;
        const double dqm = model.limits.v_max[i] * T;
        const double ddq = model.limits.a_max[i] * T * T;
        // (a quantum below 1e-9 rad: the rounding margin of the quantiser, 1e-9 of
        // a quantum, no longer covers the rounding of the bounds, ~1e-18 rad)
        if (!(p.increment_quantum == 0.0 || p.increment_quantum >= 1e-9) || !(p.increment_quantum * 4.0 < ddq))
            return ParamError::BadQuantum;
        q_lo_[i] = lo;
        q_hi_[i] = hi;
        // the limiter works with bounds one quantum tighter, so that quantising
        // toward zero can never push a result across a true bound
        dq_true_[i] = dqm;
        dq_max_[i] = dqm - p.increment_quantum;
        ddq_max_[i] = ddq - p.increment_quantum;
        free_dist_[i] = (dq_max_[i] + ddq_max_[i]) * (dq_max_[i] + ddq_max_[i]) / (2.0 * ddq_max_[i]);
        inv_dq_max_[i] = 1.0 / dq_max_[i];
        inv_ddq_max_[i] = 1.0 / ddq_max_[i];
        band_inv_[i] = 1.0 / p.limit_band;
        // a joint can be inside the free distance of at most one soft limit when its
        // range exceeds twice the free distance (with room for the rounding of the
        // two distances, which are computed separately)
        one_side &= (hi - lo) > 2.0 * free_dist_[i] * (1.0 + 1e-12) + 1e-12;
    }
    one_side_ = one_side;
    inv_quantum_ = p.increment_quantum > 0.0 ? 1.0 / p.increment_quantum : 0.0;
    // (the bounds are ~1e-2 rad: 1e-9 of a quantum is far above their rounding)
    quantum_w_ = p.increment_quantum * (1.0 - 1e-9);
    bool small = p.increment_quantum > 0.0;
    for (int i = 0; i < kJoints; ++i) small &= (dq_max_[i] + 2.0 * p.increment_quantum) * inv_quantum_ < 2147483000.0;
    trunc_i32_ = small;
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
    for (int i = 0; i < kJoints; ++i) {
        band_lo_[i] = q_lo_[i] + p.limit_band;
        band_hi_[i] = q_hi_[i] - p.limit_band;
        null_k_[i] = p.mobility[i] * p.nullspace_gain * band_inv_[i];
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

detail::LimitBounds Controller::limit_bounds() const {
    return {dq_max_.data(), ddq_max_.data(), inv_dq_max_.data(), inv_ddq_max_.data(), free_dist_.data(),
            q_lo_.data(),   q_hi_.data(),    params_.increment_quantum, inv_quantum_,  quantum_w_,
            trunc_i32_,     one_side_};
}

bool Controller::safe_state(const VecJ& q, const VecJ& dq_prev, VecJ& q_safe, VecJ& dq_prev_safe) const {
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
        dq_prev_safe[i] = d_ok ? dq_prev[i] : (dq_prev[i] > 0.0 ? dq_true_[i] : (dq_prev[i] < 0.0 ? -dq_true_[i] : 0.0));
        ok = ok && q_ok && d_ok;
    }
    return ok;
}

VecJ Controller::limit(const VecJ& q, const VecJ& dq_prev, const VecJ& dq_des, std::uint16_t& flags,
                       double* speed_scale, VecJ* residue, VecJ* limited) const {
    // 1. speed: one factor for the whole vector, so the direction is kept
    // 2. acceleration: one factor for the change of increment
    // 3. per joint: the intersection of the speed box, the acceleration box
    //    around dq_prev and the braking bounds that keep the joint able to stop
    //    inside its soft limits at a_max (recursively feasible; docs/controller.md),
    //    then quantisation with the residue.  limit_pairs() above does all four.
    // Inputs first (controller.hpp): an invalid state or a non-finite desired
    // increment is flagged, and the limiter decelerates from the state made safe.
    VecJ dq, r_out, qs, dps;
    const bool state_ok = safe_state(q, dq_prev, qs, dps);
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
            const LimitBounds L = limit_bounds();
            JointBox B;
            joint_box(L, qs.data(), dps.data(), B);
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
    const LimitBounds L = limit_bounds();
    JointBox B;
    joint_box(L, q.data(), dq_prev.data(), B);
    limit_pairs(L, B, dq_des.data(), r_in.data(), dq.data(), r_out.data(), limited ? limited->data() : nullptr, flags,
                s);
    if (residue) *residue = r_out;
    if (speed_scale) *speed_scale = s;
    return dq;
}

VecJ Controller::stop_increment(const VecJ& q, const VecJ& dq_prev, std::uint16_t* flags) const {
    std::uint16_t f = 0;
    VecJ dq = limit(q, dq_prev, VecJ::Zero(), f);
    if (flags) *flags |= f;
    return dq;
}

void Controller::invalid_input(const StepInput& in, StepOutput& out) const {
    out.flags |= kFlagInputInvalid;
    out.dq = configured_ ? limit(in.q, in.dq_prev, VecJ::Zero(), out.flags) : VecJ::Zero();
    out.residue = VecJ::Zero();
}

void Controller::step(const StepInput& in, StepOutput& out) const {
    out.flags = 0;
    out.psi = Vec2::Zero();
    out.qdot = VecJ::Zero();
    out.speed_scale = 1.0;
    // every input finite: x * 0 is NaN exactly for x = +-inf and NaN, so one
    // sum tests all 24 values without a branch per value (a NaN residue would be
    // clamped to a bound, a jump of a_max T^2: invalid too)
    // (summed first: a sum overflowing to inf, |values| ~ 1e308, counts as invalid too)
    d2 fin = load2(in.target.p.data()) + load2(in.target.v.data()) + d2{in.target.p.z(), in.target.v.z()};
    for (int j = 0; j < 3; ++j)
        fin += (load2(in.q.data() + 2 * j) + load2(in.dq_prev.data() + 2 * j)) + load2(in.residue.data() + 2 * j);
    fin *= 0.0;
    // and dq_prev inside the true speed box |dq_prev| <= v_max T (every increment
    // the limiter sends is; NaN fails the comparison): a larger one did not come
    // from a previous step, and the acceleration box around it would be empty;
    // and |q| < kMaxAngle, where the fast sine and cosine are valid
    i2 over = {0, 0};
    const d2 qmax = splat(kMaxAngle);
    for (int j = 0; j < 3; ++j) {
        over |= ~(abs2(load2(in.dq_prev.data() + 2 * j)) <= load2(dq_true_.data() + 2 * j));
        over |= ~(abs2(load2(in.q.data() + 2 * j)) < qmax);
    }
    if (__builtin_expect(!configured_ || !(fin[0] + fin[1] == 0.0) || (over[0] | over[1]) != 0, 0)) {
        invalid_input(in, out);
        return;
    }
    if (params_.task != TaskKind::Stereographic) {
        // generic path: any task kind (task.cpp), full 6x6 Jacobian
        Kinematics k;
        forward_kinematics(model_, in.q, k);
        TaskEval e;
        evaluate_task(params_.task, k, in.target, params_.geometry, e);
        if (!e.defined || !e.Jt.allFinite() || !e.psi.allFinite() || !e.P.allFinite()) {
            out.flags |= kFlagTaskUndefined;
            out.dq = stop_increment(in.q, in.dq_prev, &out.flags);
            out.residue = VecJ::Zero();
            return;
        }
        if (e.escaped) out.flags |= kFlagEscaped;
        out.psi = e.psi;
        out.qdot = resolve(e.Jt, -params_.kp * e.escape_gain * e.psi - e.P, in.q, out.flags);
        if (!out.qdot.allFinite()) {
            out.qdot = VecJ::Zero();
            out.flags |= kFlagTaskUndefined;
        }
        out.residue = in.residue;
        out.dq = limit(in.q, in.dq_prev, out.qdot * params_.cycle_s, out.flags, &out.speed_scale, &out.residue);
        return;
    }

    // ---- fast path of the scaled stereographic task (task.hpp, eqs. 28-30, 41)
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
    // joint frame and the camera frame (y = R^T (p - x) / |p - x|), then (a1,
    // a2) backward from the camera, with the columns on the way.  A direction
    // target keeps only the angular terms.  No 6x6 Jacobian, no 3x3 products
    // of the chain, no libm call.
    // the limiter's joint box first (from q and dq_prev alone; see joint_box())
    const LimitBounds L = limit_bounds();
    JointBox B;
    joint_box(L, in.q.data(), in.dq_prev.data(), B);
    const RobotModel& M = model_;
    const bool point = !in.target.direction;
    d2 C[kJoints], S[kJoints];  // (c_i, c_i), (s_i, s_i)
    for (int j = 0; j < 3; ++j) {
        // sin(s_i q_i), cos(s_i q_i) for s_i = +-1: the sign bit of s_i flips the sine
        d2 s2, c2;
        const i2 flip = reinterpret_cast<i2>(load2(M.sign + 2 * j)) & splat_i(kSignBit);
        fastmath::sincos2(load2(in.q.data() + 2 * j), s2, c2, flip);
        C[2 * j] = lo2(c2);
        C[2 * j + 1] = hi2(c2);
        S[2 * j] = lo2(s2);
        S[2 * j + 1] = hi2(s2);
    }
    // pass 1: lane 0 = the target point (or direction), lane 1 = its rate, into
    // each joint frame: u_i = Rot_i^T Rfix_i^T (u_{i-1} - t_i); P[i] = lane 0
    d2 X = {in.target.p.x(), in.target.v.x()}, Y = {in.target.p.y(), in.target.v.y()},
       Z = {in.target.p.z(), in.target.v.z()};
    if (!point) {
        // a direction: unit length, and it does not move with the translations
        const double n = std::sqrt(X[0] * X[0] + Y[0] * Y[0] + Z[0] * Z[0]);
        if (!(n > 0.5)) {
            out.flags |= kFlagTaskUndefined;
            out.dq = stop_increment(in.q, in.dq_prev, &out.flags);
            out.residue = VecJ::Zero();
            return;
        }
        const d2 k = {1.0 / n, 1.0};
        X *= k;
        Y *= k;
        Z *= k;
    }
    double P[kJoints][3];
    // the KR16's axis pattern without fixed rotations: the dispatch per joint
    // folds away (a configuration constant: the same branch every step)
    const bool zyyxyx = zyyxyx_;
    if (point) {
        const double* tz = &trans_pairs_[0][0];
        if (zyyxyx) point_forward(AxesZYYXYX{}, M, tz, C, S, X, Y, Z, P);
        else point_forward(ModelAxes{M}, M, tz, C, S, X, Y, Z, P);
        X -= load2(tz + 6 * kJoints);
        Y -= load2(tz + 6 * kJoints + 2);
        Z -= load2(tz + 6 * kJoints + 4);
    } else {
        for (int i = 0; i < kJoints; ++i) {
            if (M.has_rot[i]) mul3(M.Rfix[i], true, X, Y, Z);
            rot_axis_t(M.axis[i], C[i], S[i], X, Y, Z);
            P[i][0] = P[i][1] = P[i][2] = 0.0;  // not used
        }
    }
    const bool tool_y = tool_about_y_;
    if (tool_y) mul3_y(M.tool.R, true, X, Z);
    else mul3(M.tool.R, true, X, Y, Z);
    // camera frame: lane 0 = z = R^T (p - x) (point) or y = R^T d (direction),
    // lane 1 = R^T p'.  y = z / n; the tangent basis needs y_k^2 a etc. with
    // a = 1 / (1 + y3) in front, (1 - y3) / rho^2 behind (no cancellation at
    // y3 = -1), i.e. z_j z_k h with h = a / n^2 = 1 / (n (n + z3)) in front,
    // (n - z3) / (n (z1^2 + z2^2)) behind: both divisions (kd and h) wait for
    // the square root only, not for each other.
    const double zx = X[0], zy = Y[0], zz = Z[0];
    const double zr2 = zx * zx + zy * zy;
    double n = 1.0, kd = 0.0, ky = 1.0;
    if (point) {
        n = std::sqrt(zr2 + zz * zz);  // |p - x|
        if (!(n >= params_.geometry.min_distance)) {
            out.flags |= kFlagTaskUndefined;
            out.dq = stop_increment(in.q, in.dq_prev, &out.flags);
            out.residue = VecJ::Zero();
            return;
        }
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
    // escape region (task.hpp, TaskGeometry::escape_rho): behind the camera
    // within escape_rho of the projection point the law's task value is
    // raised to length escape_rho in the direction of (y0, y1), i.e. the gain
    // is multiplied by escape_rho / rho; at the projection point itself (no
    // direction) y is the escape direction
    // the gain first, from the true y (the escape multiplies it)
    double kp = params_.kp;
    if (params_.task_decel > 0.0) {
        // chord c = |y - e_z|; K = min(Kp, sqrt(2 decel / c))
        const double c2 = rho2 + (1.0 - y2) * (1.0 - y2);
        const double lim2 = 2.0 * params_.task_decel / std::sqrt(c2);  // K^2 bound (c2 > 0 here or kp*kp wins)
        if (kp * kp > lim2) kp = std::sqrt(lim2);
    }
    const double er = params_.geometry.escape_rho;
    // nested so that the first test, almost never true, is the only branch the
    // usual step sees (the side of the target, zz < 0, varies from step to step)
    if (rho2 < er * er && zz < 0.0) {
        if (rho2 < kEscapeExactRho * kEscapeExactRho) {
            y0 = er;
            y1 = 0.0;
            y2 = -std::sqrt(1.0 - er * er);
            rho2 = er * er;
            hx = y0;
            hy = y1;
            h = (1.0 - y2) / rho2;
        } else {
            kp *= er / std::sqrt(rho2);
        }
        out.flags |= kFlagEscaped;
    }
    const double wk = point ? kd : 1.0;
    const double wx = wk * X[1], wy = wk * Y[1], wz = wk * Z[1];  // R^T w
    // tangent basis (eq. 41) in the camera frame
    const double v1x = -1.0 + hx * hx * h, v1y = hx * hy * h, v1z = y0;
    const double v2x = hx * hy * h, v2y = -1.0 + hy * hy * h, v2z = y1;
    out.psi = Vec2(y0, y1);
    const double r0 = -kp * y0 + (v1x * wx + v1y * wy + v1z * wz);
    const double r1 = -kp * y1 + (v2x * wx + v2y * wy + v2z * wz);
    // pass 2: lane 0 = a1, lane 1 = a2, from the camera back to the base;
    // column i of J~ / (kd s_i) as the pair (row 0, row 1)
    X = d2{v1x, v2x};
    Y = d2{v1y, v2y};
    Z = d2{v1z, v2z};
    if (tool_y) mul3_y(M.tool.R, false, X, Z);
    else mul3(M.tool.R, false, X, Y, Z);
    d2 Jc[kJoints];
    if (point) {
        if (zyyxyx) point_columns(AxesZYYXYX{}, M, C, S, X, Y, Z, P, Jc);
        else point_columns(ModelAxes{M}, M, C, S, X, Y, Z, P, Jc);
    } else {
        // direction: only the angular terms, s_i (a2_a, -a1_a)
        for (int i = kJoints - 1; i >= 0; --i) {
            const d2 Aa = comp(M.axis[i], X, Y, Z);
            Jc[i] = d2{Aa[1], -Aa[0]};
            if (i > 0) {
                rot_axis(M.axis[i], C[i], S[i], X, Y, Z);
                if (M.has_rot[i]) mul3(M.Rfix[i], false, X, Y, Z);
            }
        }
    }
    // rows of J~ as pairs of joints: J0[j] = (J~(0,2j), J~(0,2j+1)), J1[j] likewise
    d2 J0[3], J1[3];
    const double js = point ? kd : 1.0;
    for (int j = 0; j < 3; ++j) {
        const d2 k = js * load2(M.sign + 2 * j);
        J0[j] = k * d2{Jc[2 * j][0], Jc[2 * j + 1][0]};
        J1[j] = k * d2{Jc[2 * j][1], Jc[2 * j + 1][1]};
    }

    // ---- redundancy resolution (as resolve(), on the rows)
    const double* m = params_.mobility.data();
    d2 MF[3], W0[3], W1[3];
    d2 g00 = splat(0.0), g01 = splat(0.0), g11 = splat(0.0), bj0 = splat(0.0), bj1 = splat(0.0);
    for (int j = 0; j < 3; ++j) {
        const d2 qv = load2(in.q.data() + 2 * j);
        // M F as nullspace_gradient(): the penetrations (pen > 0 ? pen : 0) into the
        // bands, times m_i gain / band (null_k_)
        const d2 pen_hi = qv - load2(band_hi_.data() + 2 * j);
        const d2 pen_lo = load2(band_lo_.data() + 2 * j) - qv;
        MF[j] = load2(null_k_.data() + 2 * j) * (max2(pen_lo, splat(0.0)) - max2(pen_hi, splat(0.0)));
        const d2 mj = load2(m + 2 * j);
        W0[j] = mj * J0[j];
        W1[j] = mj * J1[j];
        g00 += J0[j] * W0[j];
        g01 += J0[j] * W1[j];
        g11 += J1[j] * W1[j];
        bj0 += J0[j] * MF[j];
        bj1 += J1[j] * MF[j];
    }
    const double G00 = g00[0] + g00[1], G01 = g01[0] + g01[1], G11 = g11[0] + g11[1];
    const double G10 = G01;
    // smallest eigenvalue of the symmetric 2x2 G = sigma_min^2 of J~ M^1/2
    const double tr2 = 0.5 * (G00 + G11);
    const double det = G00 * G11 - G01 * G10;
    const double disc = std::sqrt(maxd(tr2 * tr2 - det, 0.0));
    const double lmin = maxd(tr2 - disc, 0.0);
    // mu^2 = (1 - lmin / s2) mu_max^2 = mu_max^2 - lmin (mu_max^2 / s2): the
    // division depends on the parameters only, off the critical path
    const double s2 = params_.damping_sigma * params_.damping_sigma;
    const double dm2 = params_.damping_max * params_.damping_max;
    const double kmu = dm2 / s2;
    // x = (G + mu^2 I)^-1 b = (adj(G) b + mu^2 b) / (det G + mu^2 (tr G + mu^2)):
    // adj(G) b and det G are ready while the square root above still runs
    const double b0 = r0 - (bj0[0] + bj0[1]), b1 = r1 - (bj1[0] + bj1[1]);
    const d2 adjb = d2{G11 * b0 - G01 * b1, G00 * b1 - G10 * b0};
    double mu2 = 0.0;
    if (lmin < s2) {
        mu2 = dm2 - lmin * kmu;
        out.flags = flag_if(out.flags, mu2 > 0.0, kFlagDamped);
    }
    const double gdet = det + mu2 * ((G00 + G11) + mu2);
    double x0 = 0.0, x1 = 0.0;
    if (gdet > 0.0 && gdet - gdet == 0.0) {
        const d2 xx = (adjb + mu2 * d2{b0, b1}) / gdet;  // both in one division
        x0 = xx[0];
        x1 = xx[1];
    }
    // q' and the desired increment q' T (computing the increment straight from x
    // with T folded into the rows was measured slower: more live registers)
    const double T = params_.cycle_s;
    d2 qd[3], dd[3];
    d2 qfin = splat(0.0);
    for (int j = 0; j < 3; ++j) {
        qd[j] = MF[j] + (W0[j] * x0 + W1[j] * x1);
        dd[j] = qd[j] * T;
        qfin += qd[j] * 0.0;
    }
    if (!(qfin[0] + qfin[1] == 0.0)) {
        out.flags |= kFlagTaskUndefined;
        for (int j = 0; j < 3; ++j) qd[j] = dd[j] = splat(0.0);
    }
    double des[kJoints];
    for (int j = 0; j < 3; ++j) {
        store2(out.qdot.data() + 2 * j, qd[j]);
        store2(des + 2 * j, dd[j]);
    }
    limit_pairs(L, B, des, in.residue.data(), out.dq.data(), out.residue.data(), nullptr, out.flags, out.speed_scale);
}

}  // namespace camtrack
