// The camera-tracking law (paper eq. 8) with its limits: one allocation-free,
// exception-free step per control cycle.
//
//   q' = M (F + J~^T (J~ M J~^T + mu^2 I)^-1 (-Kp Psi~ - P~ - J~ M F))
//
// M = diag(mobility) is the inverse weight matrix of the weighted
// pseudoinverse (section V: mobility 0 locks a joint, which is how the roll
// of A6 about the view axis is suppressed by default); F is the gradient-
// projection term of a joint-limit objective; mu is nonzero only where the
// smallest singular value of J~ M^1/2 falls below a threshold (section VI).
// The desired increment q' T is then limited: uniform speed scaling (the
// direction is kept), uniform scaling of the change of increment (acceleration),
// a per-joint box under the jerk bound (j_max) that keeps every joint inside
// its soft limits with the speed, acceleration and jerk it has (limiter.hpp,
// jerk_axis.hpp), and quantisation to the bus's increment resolution with the
// residue carried from cycle to cycle (StepInput::residue).
// See docs/controller.md.
#pragma once

#include "camtrack/limiter.hpp"
#include "camtrack/task.hpp"

namespace camtrack {

struct ControllerParams {
    double cycle_s = 0.004;  ///< control period T, s (KUKA RSI fast cycle)
    double kp = 20.0;        ///< task gain K_p, 1/s
    /// Braking-distance bound on the gain of the default task ("square-root
    /// controller"): K = min(K_p, sqrt(2 task_decel / c)) with c = |y - e_z| =
    /// 2 sin(phi/2), so that the camera's approach speed sqrt(2 task_decel phi)
    /// can be braked at task_decel (rad/s^2) without overshoot, while small
    /// errors (c < 2 task_decel / K_p^2, 0.86 deg by default) see the plain K_p.
    /// K stays positive, so Psi' = -K Psi keeps the law's stability.  0: off,
    /// the paper's constant gain.
    double task_decel = 3.0;
    TaskKind task = TaskKind::Stereographic;
    /// Inverse weights of the weighted pseudoinverse, in [0, 1]; 0 locks a joint.
    /// Default: A6 (roll about the view axis on a spherical wrist) locked.
    VecJ mobility = (VecJ() << 1, 1, 1, 1, 1, 0).finished();
    double damping_sigma = 0.05;      ///< damping starts below this smallest singular value of J~ M^1/2
    double damping_max = 0.05;        ///< damping factor mu reached at singular value 0
    double nullspace_gain = 0.5;      ///< joint-limit avoidance speed at a soft limit, rad/s
    double limit_band = 0.35;         ///< rad inside the soft limits where avoidance acts
    double limit_margin = 0.02;       ///< rad: soft limit = hard limit -/+ margin
    double increment_quantum = 2e-6;  ///< rad: increments are whole multiples (0 = not quantised)
    /// Distance band (docs/controller.md): the lens keeps at least distance_min
    /// from a point target.  Its approach along the view line is braked at
    /// distance_decel so that it ends at distance_min + kDistanceMargin, and
    /// closer than that the lens backs away at up to distance_speed,
    /// in the null space of the view task where the limits allow, else before
    /// the view.  distance_min 0: off.  0.3 m: a camera watching a tool
    /// stays out of the tool's reach and within a usual close-focus range.
    double distance_min = 0.3;    ///< m
    double distance_decel = 2.0;  ///< m/s^2
    double distance_speed = 0.5;  ///< m/s, the fastest retreat
    TaskGeometry geometry;
};

enum class ParamError : std::uint8_t {
    Ok = 0,
    CycleOutOfRange,  ///< cycle_s not in [0.0005, 0.1]
    GainOutOfRange,   ///< kp not in (0, 0.5 / cycle_s]
    BadMobility,      ///< a mobility outside [0, 1] or fewer than 2 joints free
    BadDamping,       ///< damping_sigma or damping_max not in [0, 1]
    BadNullspace,     ///< nullspace_gain not in [0, 10] or limit_band not in (0, pi]
    BadMargin,        ///< margin not in [0, 0.5] or leaves no room between the soft limits
    BadQuantum,       ///< quantum neither 0 nor in [1e-9, 0.01], or not small against a_max T^2 and v_max T
    BadGeometry,      ///< min_distance not in (0, 10], escape_rho not in (0, 0.5], singular_eps not in (0, 0.1]
    BadTaskDecel,     ///< task_decel not in [0, 1000]
    BadDistance,  ///< distance_min not in [0, 10], distance_decel not in [0.1, 100], distance_speed not in [0.01, 10]
    BadLimits,    ///< a joint limit of the model outside its range (Limiter::configure, LimiterError::BadLimits)
    BadJerk,      ///< j_max too small against a_max / T or the quantum (LimiterError::BadJerk)
};
const char* to_string(ParamError e);

// StepFlags (the status bits of a step): limiter.hpp.

/// The quantiser's residue (increment_quantum > 0).  The limiter's increment l
/// (speed, acceleration and braking bounds applied, not yet quantised) is not a
/// whole number of quanta; the step sends
///   dq = trunc(xc / quantum) quantum,   xc = l + residue_in clamped into the
///        bounds of the sent increment (|dq_i| <= v_max,i T, |dq_i - dq_prev,i|
///        <= a_max,i T^2, the braking bound toward the soft limits, and
///        q + dq within the soft limits; tightened by a quantum on the side
///        toward zero where the acceleration box excludes zero),
///   residue_out = xc - dq,   |residue_out,i| < quantum (to rounding, limiter.hpp),
/// a whole multiple of the quantum inside every bound whatever finite residue_in
/// is (step() and limit() refuse a non-finite one as invalid input).  Fed back (StepInput::residue = the previous
/// StepOutput::residue, zero at the start), the residue has the sign of the
/// motion that left it and the clamp does not act (xc = l + residue_in) except
/// where a braking bound binds, so the sum of the sent increments stays within
/// one quantum of the sum of the limited ones and motions slower than one
/// quantum per cycle still move; where a braking bound binds, what the clamp
/// removes (motion toward a soft limit the limiter already stops) is dropped.
/// A zero residue_in (the default) gives dq = trunc(l): the quantisation toward
/// zero without a residue.  The stop path of an undefined task
/// (kFlagTaskUndefined) carries the residue as well (a stream of stops under
/// the jerk bound needs it: Limiter::stop_increment); invalid input
/// (kFlagInputInvalid) returns residue_out = 0.
struct StepInput {
    VecJ q = VecJ::Zero();        ///< commanded joint position (the integral of all increments)
    VecJ dq_prev = VecJ::Zero();  ///< the previous cycle's increment
    Target target;                ///< with velocity (feedforward) or zero velocity (paper's variant)
    VecJ residue = VecJ::Zero();  ///< previous StepOutput::residue (limited, not yet sent), |residue_i| < quantum
    /// the previous cycle's change of increment, dq_prev less the increment
    /// before it (the jerk bound's state; zero from rest), |ddq_prev_i| <= a_max,i T^2
    VecJ ddq_prev = VecJ::Zero();
};

struct StepOutput {
    VecJ dq = VecJ::Zero();  ///< increment to command this cycle, rad
    VecJ residue =
        VecJ::Zero();  ///< xc - dq (see above; = limited + residue_in - dq unclamped): the next StepInput::residue
    VecJ qdot = VecJ::Zero();  ///< the law's joint velocity before limits, rad/s
    Vec2 psi = Vec2::Zero();   ///< task value as used (scaled form for the default task; before the escape gain)
    double speed_scale = 1.0;  ///< factor the speed limit applied (1 = none)
    std::uint16_t flags = 0;
};

class Controller {
  public:
    /// |q_i| at and beyond which step() and limit() take q as invalid (the fast
    /// sine and cosine hold below it; every arm's joints are far inside).
    static constexpr double kMaxAngle = Limiter::kMaxAngle;

    /// Check and take a model and parameters; returns the first error found.
    /// Every value is checked against its documented range (param_ranges.hpp:
    /// kControllerRows, then the model's limits, kLimitRows), then the rules
    /// linking them; refusal() names the parameter refused.
    /// Call before the real-time loop; the controller is unusable until Ok.
    ParamError configure(const RobotModel& model, const ControllerParams& params);
    /// What the last configure() refused (range nullptr if it returned Ok).
    const params::Refusal& refusal() const { return refusal_; }

    /// One control step.  const: all state lives in StepInput.  No heap, no
    /// libm calls on the default task, never NaN/Inf in the output, and
    ///   |dq_i| <= v_max,i T,  |dq_i - dq_prev,i| <= a_max,i T^2,
    ///   |dq_i - dq_prev,i - ddq_prev,i| <= j_max,i T^3,
    ///   q_i + dq_i within [q_min,i + margin, q_max,i - margin]
    /// provided StepInput came from previous steps starting inside the soft
    /// limits at rest.
    ///
    /// Inputs are validated (as Ruckig validates its input parameters): a
    /// non-finite q, dq_prev, target or residue, |q_i| >= kMaxAngle, a dq_prev
    /// outside the speed box |dq_prev_i| <= v_max,i T (no previous step sends
    /// one; 1e20 included), or an unconfigured controller, sets
    /// kFlagInputInvalid, and the step only decelerates, from the state made
    /// valid (Limiter::safe_state, limiter.hpp): the output is finite, |dq_i| <= v_max,i T,
    /// |dq_i - clamp(dq_prev,i)| <= a_max,i T^2, residue 0.  So does a law
    /// whose desired increment overflows its ratio to the speed bound.
    void step(const StepInput& in, StepOutput& out) const;

    /// Decelerate uniformly to rest within the limits (controlled stop; Limiter::
    /// stop_increment); same guarantees as step().  Returns the increment for this cycle.
    VecJ stop_increment(const VecJ& q, const VecJ& dq_prev, std::uint16_t* flags = nullptr) const;
    /// The same from a state with a previous change of increment
    /// (StepInput::ddq_prev), with the quantiser's residue (in/out, nullptr:
    /// none; Limiter::stop_increment: a stream of stops carries it).
    VecJ stop_increment(const VecJ& q, const VecJ& dq_prev, const VecJ& ddq_prev, std::uint16_t* flags,
                        VecJ* residue = nullptr) const;

    /// The limiter alone (Limiter::limit, limiter.hpp): bring a desired increment within every limit and
    /// quantise it.  residue (optional, in/out): the quantiser's residue as in
    /// StepInput/StepOutput (nullptr: zero in, discarded).  limited (optional,
    /// out): the limited increment before quantisation.  Validates its inputs
    /// like step(): an invalid q or dq_prev, a non-finite residue, or a
    /// non-finite or overflowing dq_des (|dq_des_i| / (v_max,i T) >= 1e300; such
    /// a desired increment decelerates, it never accelerates), sets
    /// kFlagInputInvalid and decelerates toward rest from the state made valid,
    /// residue out 0.
    VecJ limit(const VecJ& q, const VecJ& dq_prev, const VecJ& dq_des, std::uint16_t& flags,
               double* speed_scale = nullptr, VecJ* residue = nullptr, VecJ* limited = nullptr,
               const VecJ* ddq_prev = nullptr) const;

    /// Redundancy resolution alone (generic path): q' for task Jacobian Jt and
    /// task-space velocity r.
    VecJ resolve(const Mat2J& Jt, const Vec2& r, const VecJ& q, std::uint16_t& flags) const;

    const RobotModel& model() const { return model_; }
    const ControllerParams& params() const { return params_; }
    /// Soft limits (hard limits less the margin).
    const VecJ& soft_min() const { return limiter_.soft_min(); }
    const VecJ& soft_max() const { return limiter_.soft_max(); }
    const Limiter& limiter() const { return limiter_; }
    /// Per-cycle bounds the limiter enforces (before quantisation margin).
    VecJ max_increment() const { return model_.limits.v_max * params_.cycle_s; }
    VecJ max_increment_change() const { return model_.limits.a_max * params_.cycle_s * params_.cycle_s; }
    /// j_max T^3: the bound of the third difference of the sent positions
    VecJ max_increment_jerk() const {
        return model_.limits.j_max * (params_.cycle_s * params_.cycle_s * params_.cycle_s);
    }

  private:
    VecJ nullspace_gradient(const VecJ& q) const;
    /// step() for a task other than the scaled stereographic one (task.cpp, the full 6x6 Jacobian)
    void step_generic(const StepInput& in, StepOutput& out) const;
    /// step()'s path for invalid input (kept out of line: the step's cost does not carry it)
    __attribute__((noinline, cold)) void invalid_input(const StepInput& in, StepOutput& out) const;

    RobotModel model_{};
    ControllerParams params_{};
    Limiter limiter_{};  ///< soft limits, speed, acceleration and braking bounds, quantiser
    VecJ band_inv_ = VecJ::Zero();
    VecJ band_lo_ = VecJ::Zero(), band_hi_ = VecJ::Zero();  ///< inner edges of the avoidance bands
    VecJ null_k_ = VecJ::Zero();                            ///< mobility * nullspace_gain / limit_band
    /// the joint translations t_i and the tool's as (t_x, 0, t_y, 0, t_z, 0): the
    /// step moves (point, rate) pairs by (t, 0) in one operation per component
    double trans_pairs_[kJoints + 1][6] = {};
    bool zyyxyx_ = false;          ///< the KR16's axis pattern, no fixed rotations (the step's folded path)
    bool tool_about_y_ = false;    ///< tool rotation about its y axis only
    double distance_watch_ = 0.0;  ///< closer than this the distance band is evaluated (0: off)
    bool configured_ = false;
    params::Refusal refusal_{};
};

/// m: the distance band brakes the approach to distance_min + this.
constexpr double kDistanceMargin = 0.05;
/// m/s: the fastest approach of the lens along its view line that the distance
/// band brakes at distance_decel (it is evaluated from d_b + this^2 / (2 decel)).
constexpr double kDistanceWatchSpeed = 2.0;

}  // namespace camtrack
