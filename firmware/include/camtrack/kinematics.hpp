// Forward kinematics T(q) (paper eq. 1) and the geometric Jacobian (eq. 2).
#pragma once

#include "camtrack/robot.hpp"

namespace camtrack {

/// Everything the task needs from one FK pass.
struct Kinematics {
    Mat3 R;           ///< camera orientation, columns e1 e2 e3 (e3 = view direction)
    Vec3 x;           ///< lens position
    Vec3 z[kJoints];  ///< joint axes in the base frame
    Vec3 o[kJoints];  ///< a point on each joint axis (joint frame origin)
};

/// Forward kinematics of the camera frame.  Allocation-free, no libm calls.
void forward_kinematics(const RobotModel& m, const VecJ& q, Kinematics& k);

/// The 6x6 geometric Jacobian, rows [v; w], of the lens point.
Mat6 jacobian(const Kinematics& k);

/// Convenience: T(q) as a 4x4 homogeneous matrix.
Eigen::Matrix<double, 4, 4> camera_transform(const RobotModel& m, const VecJ& q);

}  // namespace camtrack
