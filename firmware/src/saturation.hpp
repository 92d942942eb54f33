// Internal to firmware/src: saturation in the null space (Flacco, De Luca,
// Khatib, "Control of redundant robots under hard joint constraints:
// saturation in the null space", IEEE T-RO 31(3), 2015), in the form the step
// uses it, after the limiter's stage 3 (limiter.hpp) clamped a joint.
//
// The limiter's stages 1 and 2 scale the law's increment uniformly (speed,
// acceleration: the direction is kept, so is the task's direction); stage 3
// clamps single joints into their box [lo, hi] (above all the braking bounds
// toward the soft limits).  A clamp removes that joint's share of the task:
// the task increment J v falls short of J v0 by d = J (v0 - v), and a joint
// held at its soft limit would stall the view in every cycle.  Here the
// clamped joints stay fixed at their bounds and the free joints take the
// deficit over, as the weighted minimum-norm correction
//   delta_F = M_F J_F^T (J_F M_F J_F^T + mu^2 I)^-1 d
// (the law's weights M and damping rule).  Where delta_F would leave a free
// joint's box, only the largest fraction c in [0, 1) that keeps every free
// joint inside is applied (the task scaling factor of the reference, on the
// deficit), the most critical joint is then fixed at its bound, and the rest
// of the deficit is solved again with the joints left.  Bounded work: at most
// one re-solve per free joint, each a 2x2 solve; no allocation.
//
// Safety is unchanged: every free joint ends inside its box [lo, hi] (each
// correction is scaled to stay inside, and a final clamp removes rounding),
// the clamped joints are not touched, so every guarantee of limiter.hpp holds
// for the result; stage 4 (quantisation) follows as before.
#pragma once

#include <cstdint>

#include "camtrack/types.hpp"

namespace camtrack {
namespace detail {

/// The law's damping rule (controller.hpp): mu^2 = (1 - lmin / s2) mu_max^2
/// below s2 = damping_sigma^2 (lmin: smallest eigenvalue of J M J^T).
struct Damping {
    double s2 = 0.0;   ///< damping_sigma^2
    double dm2 = 0.0;  ///< damping_max^2
};

/// J0, J1: the rows of the task Jacobian (per joint); m: the mobilities (0:
/// locked, never moved here); lo, hi: this cycle's box of the increment;
/// v0: the increment of the limiter's stages 1 and 2; v: in, v0 clamped into
/// the box (stage 3); out, with the deficit redistributed.  A joint whose box
/// is empty (lo >= hi) is not moved.  Returns the number of solves where v
/// changed, 0 where it did not (nothing to redistribute).
int redistribute(const double* J0, const double* J1, const double* m, const double* lo, const double* hi,
                 const double* v0, double* v, const Damping& damping);

}  // namespace detail
}  // namespace camtrack
