// Load the follower's kinematic chain from a URDF file (urdfdom) into the
// firmware's fixed-size RobotSpec, before the real-time loop starts.
//
// The chain is the path from `base_link` down to `tip_link`.  It must hold
// exactly 6 movable joints, all `revolute` with finite position limits and a
// velocity limit > 0.  Fixed joints are folded: those before the first
// revolute joint into RobotSpec.base, those between two revolute joints into
// the next one's origin, those after the last one into RobotSpec.flange.
// Everything off the chain (other branches, meshes, inertials, materials,
// transmissions, gazebo tags) is ignored.
//
// Refused, with a message naming the file, the joint and the reason:
//   - a prismatic, planar, floating or unknown-type joint on the chain;
//   - a continuous joint on the chain: camtrack needs finite position limits
//     (no default range is invented; declare the joint revolute with limits);
//   - a mimic joint on the chain (it is not independently driven);
//   - a revolute joint without <limit>, with lower >= upper, non-finite
//     limits, or velocity <= 0, or a zero axis;
//   - not exactly 6 movable joints between base and tip;
//   - a base or tip link the file does not have, tip not below base;
//   - XML or URDF the parser rejects (its own messages are passed on).
//
// Not in URDF, so set here to defaults the configuration may override:
//   camera mount (RobotSpec.camera) = default_camera_mount(): 0.10 m along the
//   tip link's z axis, view direction = tip z;
//   acceleration limit = 2 x velocity limit per second (full speed in 0.5 s).
#pragma once

#include <array>
#include <string>

#include "camtrack/robot.hpp"

namespace camtrack::config {

/// Names of the 6 revolute joints on the chain, base to tip.
using JointNames = std::array<std::string, kJoints>;

/// Flange (tip link) -> camera: 0.10 m along the tip's z, view = tip z.
Pose default_camera_mount();

/// Acceleration limit used when the configuration gives none: this many times
/// the velocity limit, per second.
constexpr double kDefaultAccelPerVelocity = 2.0;

/// Load `path` and extract the chain base_link -> tip_link.  On success returns
/// true and overwrites `out` (and `names` if given); on failure returns false,
/// leaves them unchanged and sets `error` to one or more lines ('\n'-separated),
/// each starting with "<path>: ".
bool load_urdf(const std::string& path, const std::string& base_link, const std::string& tip_link,
               RobotSpec& out, std::string& error, JointNames* names = nullptr);

/// The same from URDF text; `source_name` stands for the file in messages.
bool load_urdf_string(const std::string& xml, const std::string& source_name, const std::string& base_link,
                      const std::string& tip_link, RobotSpec& out, std::string& error,
                      JointNames* names = nullptr);

/// URDF roll, pitch, yaw of a rotation matrix: R == rot_rpy(r, p, y) to
/// rounding (~1e-16), also at and near pitch = +-pi/2.
Vec3 rpy_from_matrix(const Mat3& R);

}  // namespace camtrack::config
