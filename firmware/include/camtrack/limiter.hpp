// The limiter of the control step: brings a desired joint increment within the
// arm's speed, acceleration and position limits and quantises it to the bus's
// increment resolution.  The safety-critical part of the controller; the
// Controller (controller.hpp) owns one and calls it every step.
//
// Configuration (configure(), called by Controller::configure): per joint i,
//   soft limits    q_lo,i = q_min,i + margin,  q_hi,i = q_max,i - margin
//   true bounds    v_max,i T (speed box), a_max,i T^2 (acceleration box)
//   working bounds dq_max,i = v_max,i T - quantum, ddq_max,i = a_max,i T^2 - quantum
//                  (one quantum tighter, so that quantising toward zero cannot
//                  cross a true bound)
//   free distance  (dq_max,i + ddq_max,i)^2 / (2 ddq_max,i): farther than it from
//                  a soft limit no braking bound can bind
// It refuses (LimiterError) a limit outside its range (BadLimits; q_min, q_max
// in [-7, 7] rad, v_max in (0, 100] rad/s, a_max in (0, 1000] rad/s^2:
// param_ranges.hpp, kLimitRows), T outside control.cycle_s's range (BadCycle),
// a margin outside [0, 0.5] rad or soft limits less than 1e-3 rad apart
// (BadMargin), and a quantum that is neither 0 nor in [1e-9, 0.01] rad or not
// below a quarter of a_max,i T^2 and below v_max,i T (BadQuantum); refusal()
// names the parameter.
//
// limit(q, dq_prev, dq_des), in four stages (limiter.cpp, limiter_pairs.hpp):
//   1. speed: one factor s = 1 / max(1, max_i |dq_des,i| / dq_max,i) for the
//      whole vector (the direction is kept; kFlagSpeedScaled if s < 1);
//   2. acceleration: one factor sa = 1 / max(1, max_i |diff_i| / ddq_max,i) for
//      the change diff = s dq_des - dq_prev (kFlagAccelLimited if sa < 1);
//   3. per joint: l_i = dq_prev,i + sa diff_i clamped into
//        [max(-dq_max,i, dq_prev,i - ddq_max,i, -b_lo,i),
//         min( dq_max,i, dq_prev,i + ddq_max,i,  b_hi,i)]
//      with the braking bound b = max(sqrt(2 ddq_max,i D) - ddq_max,i, 0) toward
//      a soft limit at distance D = q_hi,i - q_i (resp. q_i - q_lo,i), 0 at and
//      beyond the limit, and applied only where D < the free distance
//      (kFlagPositionLimited if any clamp changed a joint);
//   4. quantisation with the residue (StepInput::residue in controller.hpp):
//      xc = clamp(l + residue_in, xlo, xhi), dq = trunc(xc / quantum) quantum,
//      residue_out = xc - dq; [xlo, xhi] is the box of stage 3 widened by the
//      quantum (less 1e-9 of it) on the speed and acceleration bounds, the
//      braking bounds as they are, a quantum further in on the side toward
//      zero where the box excludes zero.  quantum 0: dq = l, residue_out 0.
//
// Under a jerk bound (JointLimits::j_max > 0; the Controller always configures
// one, kDefaultJerkPerAccel a_max by default) the box of stage 3 is instead
// JerkAxis::box of (q, dq_prev, ddq_prev) (jerk_axis.hpp: jerk, acceleration,
// speed and its approach, the position bound under the jerk bound, the smooth
// stop's box), stage 3 first takes per joint the nearer to dq_prev of v0 and
// JerkAxis::shape() of the speed-scaled increment (no overshoot), and the
// quantiser's clamp has no slack on the derived ends (speed approach,
// position); the box is computed on pairs, the position searches only inside
// a dynamic braking zone (limiter_pairs.hpp, jerk_box).  Then |dq_i - dq_prev,i
// - ddq_prev,i| <= j_max,i T^3 holds as well, with the guarantees below for the
// jerk box in place of the braking bound (tests/test_jerk.cpp, test_reachability.cpp).
//
// Preconditions: configure() returned Ok (otherwise limit() returns zero,
// flags kFlagInputInvalid).  Any other input is accepted (invalid input is
// flagged, below).  For the position guarantee (q stays within the soft
// limits, below) the state must come from previous limited steps that started
// inside the soft limits at rest (Controller::step's proviso): dq_prev the
// previous output, q the integral of the outputs.
//
// Guarantees (tests/test_limiter.cpp checks each against bounds it computes
// from the model), for valid input (below):
//   - the output is finite; |dq_i| <= v_max,i T (the working box is a quantum
//     tighter, the quantiser's clamp widens it by less than a quantum);
//   - dq_i is a whole multiple of the quantum (to the rounding of the product
//     by the quantum) and |residue_out,i| < quantum to rounding: trunc runs on
//     xc * (1 / quantum), so where xc is within rounding of a whole number of
//     quanta it can take one quantum less and leave |residue_out,i| = quantum
//     (1 + ~1e-14) (seen in the tests); every bound holds whatever the residue;
//   - the lower end of the box always holds: dq_i >= dq_prev,i - a_max,i T^2
//     and dq_i >= -b_lo,i where the lower braking bound applies;
//   - where the box of stage 3 is not empty, the upper end holds too:
//     dq_i <= dq_prev,i + a_max,i T^2 and dq_i <= b_hi,i.  The braking bounds
//     are clamped at zero, so such a joint at or beyond a soft limit does not
//     move further out (it is not pulled back in either);
//   - the box is empty only where dq_prev,i heads into a soft limit faster than
//     ddq_max,i can brake it.  Then the clamp's max, applied last, makes the
//     lower end win: toward q_hi the acceleration bound dq_prev,i - a_max,i T^2
//     holds and the braking bound does not; toward q_lo the braking bound holds
//     and the acceleration bound does not.  No state the limiter reaches itself
//     is such a state: from inside the soft limits at rest, with dq_prev the
//     previous output and q the integral of the outputs, the braking bound is
//     recursively feasible (docs/controller.md), so every bound above holds and
//     q_i + dq_i stays within [q_lo,i, q_hi,i];
//   - invalid input (a non-finite q or |q_i| >= kMaxAngle, |dq_prev,i| >
//     v_max,i T or non-finite, a non-finite residue_in, a non-finite dq_des or
//     one with |dq_des,i| / dq_max,i >= 1e300): kFlagInputInvalid, and dq is the
//     limited increment of dq_des = 0 without a residue from the state made
//     valid (safe_state()), i.e. stop_increment() of that state, with the
//     guarantees above for it; residue_out = 0, speed_scale 1.
#pragma once

#include <cstdint>

#include "camtrack/jerk_axis.hpp"
#include "camtrack/param_range.hpp"
#include "camtrack/robot.hpp"
#include "camtrack/types.hpp"

namespace camtrack {

/// Status bits of a step (Controller::step, StepOutput::flags); the limiter sets
/// kFlagSpeedScaled, kFlagAccelLimited, kFlagPositionLimited, kFlagInputInvalid.
enum StepFlags : std::uint16_t {
    kFlagTaskUndefined = 1u << 0,    ///< the task has no value here: the step only decelerates
    kFlagEscaped = 1u << 1,          ///< escape region (|y1, y2| < escape_rho behind the camera, task.hpp)
    kFlagDamped = 1u << 2,           ///< damped least squares active
    kFlagSpeedScaled = 1u << 3,      ///< speed limit scaled the increment
    kFlagAccelLimited = 1u << 4,     ///< acceleration limit scaled the change
    kFlagPositionLimited = 1u << 5,  ///< a braking / soft-limit bound clamped a joint
    /// input not valid (Controller::step, Limiter::limit): the step only
    /// decelerates, from the state made valid
    kFlagInputInvalid = 1u << 6,
    /// the limiter clamped a joint and the other joints took its share of the task
    /// over (saturation in the null space, Controller::step; saturation.hpp)
    kFlagSaturated = 1u << 7,
    /// the distance band corrected the increment (Controller::step, ControllerParams::distance_min)
    kFlagDistance = 1u << 8,
};

namespace detail {
struct LimitBounds;  ///< the limiter's bounds as the pair kernels read them (limiter_pairs.hpp)
}

enum class LimiterError : std::uint8_t {
    Ok = 0,
    BadMargin,   ///< margin outside its range (param_ranges.hpp) or leaves less than 1e-3 rad between the soft limits
    BadQuantum,  ///< quantum outside its range, or not below a_max T^2 / 4 and v_max T
    BadLimits,   ///< a joint limit (q_min, q_max, v_max, a_max) outside its range (param_ranges.hpp)
    BadCycle,    ///< cycle_s outside control.cycle_s's range
    /// j_max too small against a_max / T (an acceleration ramp over
    /// JerkAxis::kMaxRamp cycles), or j_max T^3 not above four quanta
    /// (jerk_axis.hpp)
    BadJerk,
};

class Limiter {
  public:
    /// |q_i| at and beyond which limit() takes q as invalid (the fast sine and
    /// cosine of the step hold below it).
    static constexpr double kMaxAngle = 1e4;

    /// Take the limits, the cycle period T (s), the soft-limit margin (rad) and
    /// the increment quantum (rad, 0: none).  Checks every value against its
    /// range (param_ranges.hpp: the limits, then T, margin and quantum), then
    /// joint by joint the room between the soft limits and the quantum against
    /// a_max T^2; the first error found is returned (members of the joints
    /// before it are already written, as configured() stays false) and
    /// refusal() names the parameter.
    LimiterError configure(const JointLimits& limits, double cycle_s, double margin, double quantum);
    /// What the last configure() refused (range nullptr if it returned Ok).
    const params::Refusal& refusal() const { return refusal_; }
    /// Mark unconfigured (limit() then returns zero, flagged invalid).
    void unconfigure() { configured_ = false; }
    bool configured() const { return configured_; }

    /// Bring dq_des within every limit and quantise it (see the top of this
    /// file).  residue (optional, in/out): the quantiser's residue (nullptr: zero
    /// in, discarded).  limited (optional, out): the increment of stage 3,
    /// before quantisation.  speed_scale (optional, out): s of stage 1.
    /// ddq_prev (optional): the previous change of increment, dq_prev less the
    /// increment before it (the jerk bound's state; nullptr: zero).
    VecJ limit(const VecJ& q, const VecJ& dq_prev, const VecJ& dq_des, std::uint16_t& flags,
               double* speed_scale = nullptr, VecJ* residue = nullptr, VecJ* limited = nullptr,
               const VecJ* ddq_prev = nullptr) const;

    /// limit() with dq_des = 0 and no residue: decelerate toward rest within the
    /// limits.  flags (optional): or-ed with limit()'s flags.
    VecJ stop_increment(const VecJ& q, const VecJ& dq_prev, std::uint16_t* flags = nullptr) const;
    /// The same from a state with a previous change of increment (the jerk
    /// bound's), with the quantiser's residue (in/out; nullptr: none).  Under the
    /// jerk bound a stream of stops must carry it: truncation toward zero
    /// without it lifts a releasing deceleration by up to a quantum a cycle, and
    /// the stop, released slower than J, passes zero.
    VecJ stop_increment(const VecJ& q, const VecJ& dq_prev, const VecJ& ddq_prev, std::uint16_t* flags,
                        VecJ* residue = nullptr) const;

    /// Whether a jerk bound is configured (JointLimits::j_max > 0).
    bool jerk_limited() const { return jerk_on_; }
    /// a_max T^2: the true acceleration box, the valid range of ddq_prev.
    const VecJ& accel_box() const { return ddq_true_; }
    /// The joint's jerk-limited axis (jerk_limited() only).
    const JerkAxis& axis(int i) const { return axes_[i]; }

    /// Input validation of the state: true if |q_i| < kMaxAngle (finite) and
    /// |dq_prev_i| <= v_max,i T; q_safe, dq_prev_safe: the state made valid
    /// (invalid q_i: middle of the soft range; dq_prev_i clamped into the box,
    /// NaN: 0).
    bool safe_state(const VecJ& q, const VecJ& dq_prev, VecJ& q_safe, VecJ& dq_prev_safe) const;
    /// The same for the previous change of increment: true if |ddq_prev_i| <=
    /// a_max,i T^2 (1 + 1e-9); ddq_prev_safe: a valid value as it is, another
    /// clamped into a_max T^2, NaN: 0.
    bool safe_change(const VecJ& ddq_prev, VecJ& ddq_prev_safe) const;

    /// Soft limits (hard limits less the margin).
    const VecJ& soft_min() const { return q_lo_; }
    const VecJ& soft_max() const { return q_hi_; }
    /// v_max T: the true speed box, the valid range of dq_prev.
    const VecJ& speed_box() const { return dq_true_; }

    /// The bounds as the pair kernels read them; defined inline in the internal
    /// header limiter_pairs.hpp (the step inlines the kernels).
    inline detail::LimitBounds bounds() const;

  private:
    VecJ q_lo_ = VecJ::Zero(), q_hi_ = VecJ::Zero();
    VecJ dq_true_ = VecJ::Zero();  ///< v_max T
    VecJ dq_max_ = VecJ::Zero(), ddq_max_ = VecJ::Zero(), free_dist_ = VecJ::Zero();
    VecJ inv_dq_max_ = VecJ::Zero(), inv_ddq_max_ = VecJ::Zero();  ///< reciprocals (the limiter multiplies)
    VecJ ddq_true_ = VecJ::Zero();                                 ///< a_max T^2
    /// the jerk bound (jerk_on_): the axes, J = j_max T^3 - quantum, 1 / (2 J),
    /// 1 / (2 ddq_max) and the ramp's length (LimitBounds)
    JerkAxis axes_[kJoints];
    VecJ jerk_ = VecJ::Zero(), inv2j_ = VecJ::Zero(), inv2a_ = VecJ::Zero(), ramp_ = VecJ::Zero();
    bool jerk_on_ = false;
    double quantum_ = 0.0;
    double inv_quantum_ = 0.0;
    double quantum_w_ = 0.0;  ///< quantum (1 - 1e-9) (LimitBounds::widen)
    bool trunc_i32_ = false;  ///< increments below 2^31 quanta (LimitBounds::trunc_i32)
    bool one_side_ = true;    ///< every range > 2 free distances (LimitBounds::one_side)
    bool configured_ = false;
    params::Refusal refusal_{};
};

}  // namespace camtrack
