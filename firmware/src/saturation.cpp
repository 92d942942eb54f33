// Saturation in the null space (saturation.hpp).
#include "saturation.hpp"

#include <cmath>

#include "pairs.hpp"

namespace camtrack {
namespace detail {

namespace {
/// into [lo, hi], the lower end last: where the box is empty (lo > hi, a joint
/// heading into a soft limit faster than it can brake) lo wins, as in the
/// limiter's own clamp (limiter.hpp)
inline double clampd(double x, double lo, double hi) { return maxd(mind(x, hi), lo); }
}  // namespace

int redistribute(const double* J0, const double* J1, const double* m, const double* lo, const double* hi,
                 const double* v0, double* v, const Damping& damping) {
    // the objective f(v) = |J (v - v0)|^2 + lambda sum_i (v_i - v0_i)^2 / m_i over the
    // movable joints, in the box; the clamped joints start fixed at their bounds
    bool movable[kJoints], fixed[kJoints];
    double v_in[kJoints];
    for (int i = 0; i < kJoints; ++i) v_in[i] = v[i];
    double g00 = 0.0, g01 = 0.0, g11 = 0.0, scale = 0.0;
    for (int i = 0; i < kJoints; ++i) {
        // an empty box (lo >= hi) leaves no choice: such a joint stays where the limiter put it
        movable[i] = m[i] > 0.0 && lo[i] < hi[i];
        fixed[i] = !movable[i] || v[i] != v0[i];
        if (!movable[i]) continue;
        g00 += m[i] * J0[i] * J0[i];
        g01 += m[i] * J0[i] * J1[i];
        g11 += m[i] * J1[i] * J1[i];
        scale += std::abs(J0[i] * v0[i]) + std::abs(J1[i] * v0[i]);
    }
    // lambda: the law's damping of J M J^T (its rule, on all movable joints), and at
    // least 1e-9 of its trace, so that every solve below is regular
    const double tr2 = 0.5 * (g00 + g11);
    const double disc = std::sqrt(maxd(tr2 * tr2 - (g00 * g11 - g01 * g01), 0.0));
    const double lmin = maxd(tr2 - disc, 0.0);
    double lambda = 1e-9 * (g00 + g11) + 1e-300;
    if (lmin < damping.s2) lambda += damping.dm2 * (1.0 - lmin / damping.s2);
    const double tol = 1e-12 * scale;
    {
        // a clamp by rounding only (stages 1 and 2 put v0 on a bound of the box):
        // no deficit worth a solve
        double d0 = 0.0, d1 = 0.0;
        for (int i = 0; i < kJoints; ++i) {
            d0 += J0[i] * (v0[i] - v[i]);
            d1 += J1[i] * (v0[i] - v[i]);
        }
        if (!(std::abs(d0) + std::abs(d1) > 1e-9 * scale)) return 0;
    }
    int solves = 0;
    // bounded: each pass fixes a joint or releases one (at most kJoints each)
    for (int pass = 0; pass < 2 * kJoints + 1; ++pass) {
        // the minimiser over the free joints F (the others fixed): v_F* = v0_F + u,
        // u = M_F J_F^T (J_F M_F J_F^T + lambda I)^-1 d_S, d_S = J_S (v0_S - v_S)
        double d0 = 0.0, d1 = 0.0, a00 = lambda, a01 = 0.0, a11 = lambda;
        int n_free = 0;
        for (int i = 0; i < kJoints; ++i) {
            if (fixed[i]) {
                const double e = v0[i] - v[i];
                d0 += J0[i] * e;
                d1 += J1[i] * e;
            } else {
                ++n_free;
                a00 += m[i] * J0[i] * J0[i];
                a01 += m[i] * J0[i] * J1[i];
                a11 += m[i] * J1[i] * J1[i];
            }
        }
        double c = 1.0;
        int critical = -1;
        double p[kJoints] = {};
        if (n_free > 0) {
            // the law's damping rule on the free joints' J_F M_F J_F^T too: where
            // they are near singular for the task, the correction stays small
            // (as the law's own motion does near a singularity)
            const double f2 = 0.5 * (a00 + a11) - lambda;
            const double fdet = (a00 - lambda) * (a11 - lambda) - a01 * a01;
            const double fmin = maxd(f2 - std::sqrt(maxd(f2 * f2 - fdet, 0.0)), 0.0);
            if (fmin < damping.s2) {
                const double mu2 = damping.dm2 * (1.0 - fmin / damping.s2);
                a00 += mu2;
                a11 += mu2;
            }
            const double det = a00 * a11 - a01 * a01;
            if (!(det > 0.0) || !std::isfinite(det)) break;
            const double x0 = (a11 * d0 - a01 * d1) / det, x1 = (a00 * d1 - a01 * d0) / det;
            ++solves;
            for (int i = 0; i < kJoints; ++i) {
                if (fixed[i]) continue;
                p[i] = v0[i] + m[i] * (J0[i] * x0 + J1[i] * x1) - v[i];  // toward v_F*
                if (p[i] == 0.0) continue;
                // the fraction of the way that keeps joint i inside its box (v_i is inside)
                const double r = (p[i] > 0.0 ? hi[i] - v[i] : lo[i] - v[i]) / p[i];
                if (r < c) {
                    c = r > 0.0 ? r : 0.0;
                    critical = i;
                }
            }
            if (!std::isfinite(x0) || !std::isfinite(x1)) break;
            for (int i = 0; i < kJoints; ++i)
                if (!fixed[i]) v[i] = clampd(v[i] + c * p[i], lo[i], hi[i]);
        }
        if (critical >= 0) {
            // blocked: that joint saturates at its bound, the rest is solved again
            v[critical] = clampd(p[critical] > 0.0 ? hi[critical] : lo[critical], lo[critical], hi[critical]);
            fixed[critical] = true;
            continue;
        }
        // at the minimiser of the free set: release the fixed joint whose bound
        // most holds the objective back (its gradient points into its box)
        double e0 = 0.0, e1 = 0.0;  // J (v - v0)
        for (int i = 0; i < kJoints; ++i) {
            e0 += J0[i] * (v[i] - v0[i]);
            e1 += J1[i] * (v[i] - v0[i]);
        }
        int release = -1;
        double best = tol;
        for (int i = 0; i < kJoints; ++i) {
            if (!movable[i] || !fixed[i]) continue;
            const double g = J0[i] * e0 + J1[i] * e1 + lambda * (v[i] - v0[i]) / m[i];
            // at the upper bound a positive gradient asks to go down, at the lower bound a negative one up
            const double gain = v[i] >= hi[i] ? g : (v[i] <= lo[i] ? -g : 0.0);
            if (gain > best) {
                best = gain;
                release = i;
            }
        }
        if (release < 0) break;
        fixed[release] = false;
    }
    bool changed = false;
    for (int i = 0; i < kJoints; ++i) changed = changed || v[i] != v_in[i];
    return changed ? solves : 0;
}

}  // namespace detail
}  // namespace camtrack
