// The follower's kinematic model: a serial chain of 6 revolute joints in the
// URDF convention, compiled once (before the real-time loop) into a form that
// the forward kinematics evaluates cheaply.
#pragma once

#include "camtrack/types.hpp"

namespace camtrack {

/// One revolute joint as URDF describes it: the joint frame is the parent frame
/// moved by Trans(xyz) * Rot(rpy) (rpy = fixed-axis roll, pitch, yaw, i.e.
/// Rz(yaw) Ry(pitch) Rx(roll)); the joint then rotates about `axis` (a vector
/// in the joint frame, normalised by build_model).
struct JointSpec {
    Vec3 xyz = Vec3::Zero();
    Vec3 rpy = Vec3::Zero();
    Vec3 axis = Vec3::UnitZ();
    double lower = 0.0;         ///< position limit, rad
    double upper = 0.0;         ///< position limit, rad
    double velocity = 0.0;      ///< speed limit, rad/s (> 0)
    double acceleration = 0.0;  ///< acceleration limit, rad/s^2 (> 0)
    double jerk = 0.0;          ///< jerk limit, rad/s^3 (0: the Controller's default, default_jerk())
};

/// A whole robot description: base offset, 6 joints, fixed frames after the
/// last joint up to the flange (URDF tool0), and the camera mount on the flange.
struct RobotSpec {
    Pose base;  ///< fixed transform world/base -> parent of joint 1
    JointSpec joints[kJoints];
    Pose flange;  ///< fixed transform last joint frame -> flange (tool0)
    Pose camera;  ///< flange -> camera: origin = lens, z = view direction
};

/// Per-joint limits, as vectors.
struct JointLimits {
    VecJ q_min = VecJ::Zero();
    VecJ q_max = VecJ::Zero();
    VecJ v_max = VecJ::Zero();
    VecJ a_max = VecJ::Zero();
    /// jerk bound, rad/s^3 (0: not given; Controller::configure then takes
    /// kDefaultJerkPerAccel a_max, and the Limiter alone has no jerk bound)
    VecJ j_max = VecJ::Zero();
};

/// 1/s: the jerk bound where none is given, j_max = 50 a_max (20 ms from rest
/// to full acceleration; issue #20, docs/controller.md)
constexpr double kDefaultJerkPerAccel = 50.0;
/// The default jerk bound is at least this many increment quanta per cycle^3:
/// a finer one the bus's resolution cannot follow (the jerk box must hold more
/// than four quanta, jerk_axis.hpp).  It binds on slow joints only (the Kinova
/// j2s6s200's at 4 ms: 156 rad/s^3, 124 a_max/s).
constexpr double kMinJerkQuanta = 5.0;
/// The jerk bound a Controller configures for a joint (rad/s^3): j_max where
/// given (not 0), else kDefaultJerkPerAccel a_max, at least kMinJerkQuanta
/// quanta per cycle^3.
inline double default_jerk(double j_max, double a_max, double quantum, double cycle_s) {
    if (j_max != 0.0) return j_max;  // (NaN and negative values too: the range check refuses them)
    const double floor_j = kMinJerkQuanta * quantum / (cycle_s * cycle_s * cycle_s);
    const double j = kDefaultJerkPerAccel * a_max;
    return j > floor_j ? j : floor_j;
}

/// The compiled chain.  Joint i's frame (after its rotation) is
///   F_i = F_{i-1} * Trans(t[i]) * Rfix[i] * Rot(axis e_{axis[i]}, sign[i] * q_i),
/// with every general joint axis folded into Rfix so that each joint turns
/// about a coordinate axis of its own frame; camera = F_6 * tool.
struct RobotModel {  // NOLINT(bugprone-reserved-identifier): clang-tidy 14 names the implicit copy of the arrays __i0
    Vec3 t[kJoints];
    Mat3 Rfix[kJoints];
    bool has_rot[kJoints] = {};       ///< false where Rfix is exactly the identity
    std::uint8_t axis[kJoints] = {};  ///< 0 = x, 1 = y, 2 = z
    double sign[kJoints] = {};        ///< +1 or -1
    Pose tool;                        ///< last joint frame -> camera
    JointLimits limits;
};

/// Why a RobotSpec was refused.
enum class ModelError : std::uint8_t {
    Ok = 0,
    ZeroAxis,       ///< a joint axis has (near) zero length
    BadLimits,      ///< lower >= upper, or a limit is not finite
    BadSpeedLimit,  ///< velocity limit not > 0 or not finite
    BadAccelLimit,  ///< acceleration limit not > 0 or not finite
    BadTransform,   ///< a transform is not finite or its rotation is not orthonormal
};

/// Human-readable name of a ModelError (static string).
const char* to_string(ModelError e);

/// Compile a spec into a model.  On error, `bad_joint` names the 0-based joint
/// (or -1 for a transform that is not a joint) and `out` is left unchanged.
/// Allocates nothing.
ModelError build_model(const RobotSpec& spec, RobotModel& out, int* bad_joint = nullptr);

/// Rotation from URDF roll, pitch, yaw.
Mat3 rot_rpy(double roll, double pitch, double yaw);

/// The built-in default: KUKA KR16-2 as its public URDF (ros-industrial
/// kuka_experimental kr16_2.urdf) gives it, flange = tool0, camera mounted
/// 0.10 m along tool0's z looking along tool0's z.  Acceleration limits are not
/// in the URDF: the default is 2x the speed limit per second (reach full speed
/// in 0.5 s).
RobotSpec kr16_spec();

}  // namespace camtrack
