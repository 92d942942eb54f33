// One joint's jerk-limited increment (issue #20, item 3): the bounds of the
// next increment of a joint whose speed, acceleration and jerk are bounded and
// which must never pass its soft limits, and the overshoot-free approach to a
// desired increment inside them.  Scalar, allocation-free, no exceptions.
//
// Discrete time, per-cycle units (T the cycle): the joint is at q, its last
// increment was dp and the change before it ap = dp - dp_prev.  The next
// increment v makes the change a = v - dp and the third difference of the
// positions j = a - ap.  Bounds (the true ones less one quantum, so that the
// quantiser's truncation toward zero cannot cross a true bound; limiter.hpp):
//   V = v_max T - quantum,  A = a_max T^2 - quantum,  J = j_max T^3 - quantum.
//
// The box of v (box()) is the intersection of
//   jerk            dp + ap - J <= v <= dp + ap + J
//   acceleration    dp - A <= v <= dp + A
//   speed approach  v + max(a, 0)^2 / (2 J) <= V  and its mirror: an
//                   acceleration is released at J, so a joint accelerating
//                   near V must start releasing early.  max(a,0)^2/(2J) bounds
//                   the rise of v while a ramps down at J (sum of a - iJ,
//                   i >= 1), and the bound holds for the policy a' = a - J
//                   (v' + a'^2/(2J) = v + a^2/(2J) - J/2): recursively feasible.
//                   It implies |v| <= V.
//   position        (q + v) + U(v, a) <= q_hi, mirrored toward q_lo, where U
//                   is the furthest travel of the fallback brake "a' = max(a -
//                   J, -A)" (jerk down to -A, hold) from the state after this
//                   step:  U = sum_{k=1..N} max(v_k, 0) + h(v_N),
//                   v_k = v + sum_{i<=k} max(a - iJ, -A), N = ceil(2A / J)
//                   (after N steps a is -A whatever it was), h(u) =
//                   max(u - A/2, 0)^2 / (2A) bounds the rest of the hold
//                   (sum_{k>=1} max(u - kA, 0)) and h(u) >= max(u - A, 0) +
//                   h(u - A).  So U(v, a) >= max(v_1, 0) + U(v_1, a_1) for the
//                   fallback's step (v_1, a_1): once inside the bound the
//                   fallback stays inside, and the box is never empty from a
//                   state the axis reached itself (tested: tests/test_jerk.cpp).
//                   U is convex and increasing in a for v = dp + a, so the
//                   largest admissible v is found by regula falsi alternating
//                   with bisection, keeping only iterates checked admissible.
//
// Smoothness (approach()): the hard position bound alone would brake at the
// last moment and arrive at the limit with a = -A, which the jerk bound then
// turns into a reversal.  So the desired increment is first approached without
// overshoot: toward a target above dp no v beyond dp - J + sqrt(J^2 + 2J
// (target - dp)) (the speed approach with the target for V), below it the
// mirror; and then kept in the box where the time-optimal smooth stop (jerk-
// limited, a released to 0 as v reaches 0, plus one cycle's travel) still fits
// before the limit (Box::soft_lo, soft_hi).  These are preferences: the box
// (safety) has the last word.
#pragma once

#include <cstdint>

namespace camtrack {

enum class JerkAxisError : std::uint8_t {
    Ok = 0,
    BadLimits,    ///< a bound not finite and > 0, soft limits not 1e-3 rad apart, T not > 0
    BadQuantum,   ///< quantum neither 0 nor >= 1e-9, or not below j_max T^3 / 4
    TooSlowJerk,  ///< N = ceil(2 A / J) over kMaxRamp: j_max too small against a_max / T
};

class JerkAxis {
  public:
    /// The longest acceleration ramp the brake's travel is summed over
    /// (cycles): j_max >= 2 a_max / (kMaxRamp T).
    static constexpr int kMaxRamp = 64;

    struct Box {
        double lo = 0.0, hi = 0.0;
        /// the quantiser's clamp (step()): truncation toward zero of anything in
        /// [xlo, xhi] is inside every true bound
        double xlo = 0.0, xhi = 0.0;
        /// which end of the clamp is a derived bound (speed approach or
        /// position, no slack) rather than a plain one (a quantum of slack)
        bool xlo_derived = false, xhi_derived = false;
        /// the position bound (the fallback brake's) cut the box
        bool position = false;
        /// the box where the smooth stop toward a limit (jerk-limited, a
        /// released to 0 as v reaches 0, plus a cycle's travel) still fits:
        /// inside [lo, hi] (where lo > hi: both lo); a preference (approach())
        double soft_lo = 0.0, soft_hi = 0.0;
    };

    /// Soft limits (rad), true bounds (rad/s, rad/s^2, rad/s^3), cycle T (s),
    /// quantum (rad, 0: none).
    JerkAxisError configure(double q_lo, double q_hi, double v_max, double a_max, double j_max, double cycle_s,
                            double quantum);

    /// The furthest travel beyond the position after this step, of the fallback
    /// brake toward +, from increment v and change a (the state after the step).
    double brake_travel(double v, double a) const;
    /// The travel of the time-optimal smooth stop (a released to 0 as v reaches
    /// 0) from (v, a) toward +, in continuous time; at least brake_travel().
    double smooth_travel(double v, double a) const;

    /// The box of the next increment from the state (q, dp, ap).  For a state
    /// inside the bounds (one the axis reached itself from rest inside the soft
    /// limits) lo <= hi; else lo > hi is possible and the caller takes lo
    /// (decelerate toward the nearer limit, as the limiter's clamp does).
    Box box(double q, double dp, double ap) const;

    /// The desired increment v_d made smooth: approached without overshoot
    /// (shape()), then into the smooth stop's box [soft_lo, soft_hi] of box().
    double approach(double dp, const Box& box, double v_d) const;
    /// approach()'s first part: v_d approached without overshoot from dp.
    double shape(double dp, double v_d) const;

    /// One step: approach(), then into box() (lo wins where the box is empty).
    /// With a quantum: the residue r (in/out) is added and the sum truncated
    /// toward zero within the box, as the limiter's stage 4 does.  A
    /// non-finite v_d or residue is taken as 0 (a stop); q, dp and ap must be
    /// finite (the limiter validates its state first: Limiter::safe_state).
    double step(double q, double dp, double ap, double v_d, double* residue = nullptr, Box* box_out = nullptr) const;

    double V() const { return V_; }
    double A() const { return A_; }
    double J() const { return J_; }
    int ramp() const { return ramp_; }
    /// Farther than this from a soft limit, no position bound binds.
    double zone() const { return zone_; }

  private:
    /// about the largest v in [v_lo, v_hi] with v + U(v, v - dp) <= D (toward
    /// +), never one above it; v_lo where even v_lo is not admissible
    double position_hi(double dp, double v_lo, double v_hi, double D) const;
    /// about the largest v in [v_lo, v_hi] whose smooth stop fits before q_hi
    double smooth_hi(double q, double dp, double v_lo, double v_hi) const;
    template <class G>
    double search(const G& g, double v_lo, double v_hi, double D) const;

    double q_lo_ = 0.0, q_hi_ = 0.0;
    double V_ = 0.0, A_ = 0.0, J_ = 0.0;
    double Vt_ = 0.0, At_ = 0.0, Jt_ = 0.0;  ///< true bounds per cycle
    double quantum_ = 0.0;
    double zone_ = 0.0;
    int ramp_ = 0;
    bool configured_ = false;
};

}  // namespace camtrack
