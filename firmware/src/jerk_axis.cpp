// One joint's jerk-limited increment: see jerk_axis.hpp for the bounds and why
// they are recursively feasible.
#include "camtrack/jerk_axis.hpp"

#include <cmath>

namespace camtrack {

namespace {
// the smooth stop's margin, in cycles of travel at the current increment: its
// discrete steps then stay clear of the hard bound
constexpr double kSmoothMargin = 1.0;
inline double mx(double a, double b) { return a > b ? a : b; }
inline double mn(double a, double b) { return a < b ? a : b; }
}  // namespace

JerkAxisError JerkAxis::configure(double q_lo, double q_hi, double v_max, double a_max, double j_max, double cycle_s,
                                  double quantum) {
    configured_ = false;
    const double T = cycle_s;
    // (each comparison is false for NaN; the upper ends keep the products finite)
    const auto ok = [](double x) { return x > 0.0 && x < 1e12; };
    if (!ok(v_max) || !ok(a_max) || !ok(j_max) || !(T > 0.0 && T < 1.0) || !(q_hi - q_lo > 1e-3) ||
        !(std::abs(q_lo) < 1e4) || !(std::abs(q_hi) < 1e4))
        return JerkAxisError::BadLimits;
    Vt_ = v_max * T;
    At_ = a_max * T * T;
    Jt_ = j_max * T * T * T;
    if (!(quantum == 0.0 || quantum >= 1e-9) || !(quantum * 4.0 < Jt_) || !(quantum * 4.0 < At_) ||
        !(quantum * 4.0 < Vt_))
        return JerkAxisError::BadQuantum;
    V_ = Vt_ - quantum;
    A_ = At_ - quantum;
    J_ = Jt_ - quantum;
    const double n = std::ceil(2.0 * A_ / J_);
    if (!(n <= kMaxRamp)) return JerkAxisError::TooSlowJerk;
    ramp_ = n < 1.0 ? 1 : static_cast<int>(n);
    q_lo_ = q_lo;
    q_hi_ = q_hi;
    quantum_ = quantum;
    // farther than the travel from the largest state (V, A), neither the hard
    // bound nor the smooth stop's can bind (both travels increase with v and a)
    zone_ = V_ + smooth_travel(V_, A_);
    configured_ = true;
    return JerkAxisError::Ok;
}

double JerkAxis::brake_travel(double v, double a) const {
    // the fallback brake a' = max(a - J, -A) for ramp_ cycles (after which a is
    // -A, as a <= A), summing the positive increments; then the hold's bound h
    double sum = 0.0, vk = v, ak = a;
    for (int k = 0; k < ramp_; ++k) {
        ak = mx(ak - J_, -A_);
        vk += ak;
        sum += mx(vk, 0.0);
    }
    const double u = mx(vk - 0.5 * A_, 0.0);
    return sum + u * u / (2.0 * A_);
}

template <class G>
double JerkAxis::search(const G& g, double v_lo, double v_hi, double D) const {
    // g increasing, g(v) >= v (the travel is >= 0): the largest v in [v_lo,
    // v_hi] with g(v) <= D.  Only iterates checked to be admissible replace
    // v_lo, so whatever the rounding the result is admissible (or v_lo).
    double g_hi = g(v_hi);
    if (g_hi <= D) return v_hi;
    double g_lo = g(v_lo);
    if (!(g_lo <= D)) return v_lo;  // none admissible: the caller's lo wins
    // where no travel is left beyond v = D (at rest at the limit, or moving
    // away), g(D) = D: the root itself (g(v) >= v excludes anything above it)
    if (D > v_lo && D < v_hi && g(D) <= D) return D;
    // regula falsi kept a hundredth of the bracket away from its ends,
    // alternating with bisection: the bracket at least halves every two
    // iterations, to a tolerance relative to J and to the distance
    const double tol = 1e-3 * mn(J_, mx(D, 1e-12));
    double f_lo = g_lo - D, f_hi = g_hi - D;
    for (int it = 0; it < 12 && v_hi - v_lo > tol; ++it) {
        const double w = v_hi - v_lo;
        double v = 0.5 * (v_lo + v_hi);
        if ((it & 1) == 0 && f_hi - f_lo > 0.0) v = v_lo - f_lo * w / (f_hi - f_lo);
        v = mx(v_lo + 0.01 * w, mn(v, v_hi - 0.01 * w));
        const double f = g(v) - D;
        if (f <= 0.0) {
            v_lo = v;
            f_lo = f;
        } else {
            v_hi = v;
            f_hi = f;
        }
    }
    return v_lo;
}

double JerkAxis::position_hi(double dp, double v_lo, double v_hi, double D) const {
    // g(v) = v + U(v, v - dp): convex and increasing
    const auto g = [&](double v) { return v + brake_travel(v, v - dp); };
    return search(g, v_lo, v_hi, D);
}

JerkAxis::Box JerkAxis::box(double q, double dp, double ap) const {
    Box b;
    if (!configured_) return b;
    // plain bounds: jerk, acceleration, speed (each a quantum inside the true
    // one); the quantiser may use the quantum (less a rounding margin) beyond them
    const double w = quantum_ * (1.0 - 1e-9);
    const double lo_p = mx(mx(dp + ap - J_, dp - A_), -V_);
    const double hi_p = mn(mn(dp + ap + J_, dp + A_), V_);
    // derived bounds, which have no slack: the speed approach (implies |v| <=
    // V): x = v - dp <= -J + sqrt(J^2 + 2J (V - dp)), and the position bounds
    const double lo_d = dp + J_ - std::sqrt(J_ * J_ + 2.0 * J_ * mx(V_ + dp, 0.0));
    const double hi_d = dp - J_ + std::sqrt(J_ * J_ + 2.0 * J_ * mx(V_ - dp, 0.0));
    double lo = mx(lo_p, lo_d), hi = mn(hi_p, hi_d);
    double xlo = mx(lo_p - w, lo_d), xhi = mn(hi_p + w, hi_d);
    b.xlo_derived = lo_d >= lo_p - w;
    b.xhi_derived = hi_d <= hi_p + w;
    // position, toward each soft limit inside the zone, over the quantiser's
    // whole range (a rounding margin inside the limit)
    const double d_hi = q_hi_ - q - 1e-12, d_lo = q - q_lo_ - 1e-12;
    if (d_hi < zone_ && lo <= xhi) {
        const double v = position_hi(dp, lo, xhi, d_hi);
        if (v < xhi) {
            xhi = v;
            b.xhi_derived = true;
            hi = mn(hi, v);
            b.position = true;
        }
    }
    if (d_lo < zone_ && xlo <= hi) {
        const double v = -position_hi(-dp, -hi, -xlo, d_lo);  // the mirror: -v toward -q_lo
        if (v > xlo) {
            xlo = v;
            b.xlo_derived = true;
            lo = mx(lo, v);
            b.position = true;
        }
    }
    b.lo = lo;
    b.hi = hi;
    // the smooth stop's box inside it (a preference, not a bound: approach())
    b.soft_lo = lo;
    b.soft_hi = hi;
    if (lo > hi) {
        b.soft_hi = lo;  // (lo wins)
    } else {
        if (q_hi_ - q < zone_) b.soft_hi = smooth_hi(q, dp, lo, hi);
        if (q - q_lo_ < zone_) {
            // the mirror (-q, -dp toward -q_lo)
            JerkAxis m = *this;
            m.q_hi_ = -q_lo_;
            m.q_lo_ = -q_hi_;
            b.soft_lo = -m.smooth_hi(-q, -dp, -hi, -lo);
        }
    }
    // the quantiser's clamp, a quantum further in on the side toward zero
    // where it excludes zero: truncation toward zero of anything in it stays
    // inside every true bound and every derived one
    b.xlo = xlo > 0.0 ? xlo + quantum_ : xlo;
    b.xhi = xhi < 0.0 ? xhi - quantum_ : xhi;
    return b;
}

double JerkAxis::smooth_travel(double v, double a) const {
    // the time-optimal smooth stop in continuous time (per-cycle units): jerk
    // -J from a to the peak deceleration -a_p, hold -a_p if a_p = A, jerk +J
    // back to 0 as v reaches 0.  The discrete steps travel about v/2 less than
    // this integral (a margin that vanishes with v).  Where no smooth stop is
    // left (decelerating so hard that releasing it passes v = 0), the hard
    // fallback's travel.
    if (v <= 0.0 && a <= 0.0) return 0.0;
    if (v < 0.0 || (a < 0.0 && a * a > 2.0 * J_ * v)) return brake_travel(v, a);
    double ap = std::sqrt(J_ * v + 0.5 * a * a);
    double t2 = 0.0;
    if (ap > A_) {
        ap = A_;
        const double t1 = (a + A_) / J_;
        const double v1 = v + a * t1 - 0.5 * J_ * t1 * t1;
        t2 = mx((v1 - A_ * A_ / (2.0 * J_)) / A_, 0.0);
    }
    const double t1 = (a + ap) / J_;
    const double d1 = v * t1 + 0.5 * a * t1 * t1 - J_ * t1 * t1 * t1 / 6.0;
    const double v1 = v + a * t1 - 0.5 * J_ * t1 * t1;
    const double d2 = v1 * t2 - 0.5 * ap * t2 * t2;
    const double v2 = v1 - ap * t2;
    const double t3 = ap / J_;
    const double d3 = v2 * t3 - 0.5 * ap * t3 * t3 + J_ * t3 * t3 * t3 / 6.0;
    return mx(d1 + d2 + d3, brake_travel(v, a));
}

double JerkAxis::smooth_hi(double q, double dp, double v_lo, double v_hi) const {
    // the largest v in [v_lo, v_hi] from which the smooth stop fits before the
    // soft limit (toward +), or v_lo where none does
    const double D = q_hi_ - q - 1e-12;
    const auto g = [&](double v) { return v + smooth_travel(v, v - dp) + kSmoothMargin * mx(v, 0.0); };
    return search(g, v_lo, v_hi, D);
}

double JerkAxis::shape(double dp, double v_d) const {
    // no overshoot of v_d: a change s toward it is released at J in the cycles
    // after, rising by sum_k max(s - kJ, 0) <= s^2 / (2J) more, so s + s^2 /
    // (2J) <= x = |v_d - dp| suffices (the speed approach with v_d for V), and
    // so does any s <= min(x, J) (nothing to release beyond a cycle): s = the
    // larger of the two, v_d itself where x <= J
    return v_d >= dp ? mn(v_d, dp + mx(J_, std::sqrt(J_ * J_ + 2.0 * J_ * (v_d - dp)) - J_))
                     : mx(v_d, dp - mx(J_, std::sqrt(J_ * J_ + 2.0 * J_ * (dp - v_d)) - J_));
}

double JerkAxis::approach(double dp, const Box& b, double v_d) const {
    // shaped, then into the smooth stop's box (which the box's lo wins over)
    return mx(mn(shape(dp, v_d), b.soft_hi), b.soft_lo);
}

double JerkAxis::step(double q, double dp, double ap, double v_d, double* residue, Box* box_out) const {
    const Box b = box(q, dp, ap);
    if (box_out) *box_out = b;
    // a non-finite desired increment or residue: a stop (zero), not a motion
    double v = approach(dp, b, std::isfinite(v_d) ? v_d : 0.0);
    v = mx(mn(v, b.hi), b.lo);  // lo wins where the box is empty
    if (quantum_ > 0.0) {
        const double r = (residue && std::isfinite(*residue)) ? *residue : 0.0;
        double x = mx(mn(v + r, b.xhi), b.xlo);
        // where the clamp crosses (a box narrower than the quantum's step
        // toward zero), the end that is a derived bound wins: a plain bound
        // has a quantum of slack, a derived one none
        if (b.xlo > b.xhi) x = (b.xhi_derived || !b.xlo_derived) ? b.xhi : b.xlo;
        const double t = std::trunc(x / quantum_) * quantum_;
        if (residue) *residue = x - t;
        return t;
    }
    if (residue) *residue = 0.0;
    return v;
}

}  // namespace camtrack
