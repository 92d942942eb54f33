// Fixed-size linear-algebra types used throughout the firmware.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross products
#include <cstdint>

namespace camtrack {

/// The follower is a 6-joint serial arm.
constexpr int kJoints = 6;

using Vec2 = Eigen::Matrix<double, 2, 1>;
using Vec3 = Eigen::Matrix<double, 3, 1>;
using Mat2 = Eigen::Matrix<double, 2, 2>;
using Mat3 = Eigen::Matrix<double, 3, 3>;
using VecJ = Eigen::Matrix<double, kJoints, 1>;
using Mat6 = Eigen::Matrix<double, 6, kJoints>;   ///< geometric Jacobian, rows [v; w]
using Mat2J = Eigen::Matrix<double, 2, kJoints>;  ///< task Jacobian

/// A rigid transform: x_parent = R * x_child + t.
struct Pose {
    Mat3 R = Mat3::Identity();
    Vec3 t = Vec3::Zero();
};

constexpr double kPi = 3.14159265358979323846;

}  // namespace camtrack
