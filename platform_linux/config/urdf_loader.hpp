// Load the follower's kinematic chain from a URDF file (urdfdom) into the
// firmware's fixed-size RobotSpec, before the real-time loop starts.
//
// The chain is the path from `base_link` down to `tip_link`.  It must hold
// exactly 6 movable joints, each `revolute` with finite position limits or
// `continuous`, and each with a velocity limit > 0.  Fixed joints are folded: those before the first
// revolute joint into RobotSpec.base, those between two revolute joints into
// the next one's origin, those after the last one into RobotSpec.flange.
// Everything off the chain (other branches, meshes, inertials, materials,
// transmissions, gazebo tags) is ignored.
//
// A continuous joint gets a finite position range all the same (the limiter
// needs one): the lower and upper of its <limit> if the file gives both
// (urdfdom 3.0 keeps them for continuous joints; an attribute left out reads
// as 0 there, so the loader looks at the XML itself to tell "absent" from 0),
// else the drive protocol's position range [kProtocolPositionMin,
// kProtocolPositionMax] (DRIVE_FB's, proto::kPositionScale).  `ranges` says
// which joints are continuous and where each range came from; range_note()
// words it for the user.  The configuration may override it
// (robot.position_limits, app_config.hpp).
//
// Refused, with a message naming the file, the joint and the reason:
//   - a prismatic, planar, floating or unknown-type joint on the chain;
//   - a mimic joint on the chain (it is not independently driven);
//   - a revolute joint without <limit>, with lower >= upper, non-finite
//     limits, or velocity <= 0, or a zero axis;
//   - a continuous joint without <limit velocity=...>, with velocity <= 0, a
//     zero axis, only one of lower and upper, or lower >= upper;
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
#include <cstdint>
#include <string>

#include "camtrack/protocol.hpp"
#include "camtrack/robot.hpp"

namespace camtrack::config {

/// The drive protocol's position range, rad: what DRIVE_FB can carry
/// (proto::kPositionScale).  The default range of a continuous joint, and the
/// bound of every joint's position limits.
constexpr double kProtocolPositionMin =
    static_cast<double>(proto::kPositionScale.raw_min) / proto::kPositionScale.counts_per_unit;
constexpr double kProtocolPositionMax =
    static_cast<double>(proto::kPositionScale.raw_max) / proto::kPositionScale.counts_per_unit;

/// Where a joint's position range comes from.
enum class RangeSource : std::uint8_t {
    Model = 0,  ///< the robot description's own limits: the URDF's <limit lower upper>, or the built-in model
    Protocol,   ///< a continuous joint without lower/upper: [kProtocolPositionMin, kProtocolPositionMax]
    Config,     ///< the configuration's robot.position_limits
};

struct JointRange {
    bool continuous = false;  ///< a URDF continuous joint
    RangeSource source = RangeSource::Model;
};
using JointRanges = std::array<JointRange, kJoints>;

/// One line for the user: which range joint `name` got and from where, e.g.
/// "joint 1 'j1' (continuous): position range [-7, 7] rad, the drive protocol's
/// position range (its URDF <limit> gives no lower/upper)".
std::string range_note(int index, const std::string& name, const JointSpec& joint, const JointRange& range);

/// Names of the 6 revolute joints on the chain, base to tip.
using JointNames = std::array<std::string, kJoints>;

/// Flange (tip link) -> camera: 0.10 m along the tip's z, view = tip z.
Pose default_camera_mount();

/// Acceleration limit used when the configuration gives none: this many times
/// the velocity limit, per second.
constexpr double kDefaultAccelPerVelocity = 2.0;

/// Load `path` and extract the chain base_link -> tip_link.  On success returns
/// true and overwrites `out` (and `names`, `ranges` if given); on failure returns
/// false, leaves them unchanged and sets `error` to one or more lines
/// ('\n'-separated), each starting with "<path>: ".
bool load_urdf(const std::string& path, const std::string& base_link, const std::string& tip_link, RobotSpec& out,
               std::string& error, JointNames* names = nullptr, JointRanges* ranges = nullptr);

/// The same from URDF text; `source_name` stands for the file in messages.
bool load_urdf_string(const std::string& xml, const std::string& source_name, const std::string& base_link,
                      const std::string& tip_link, RobotSpec& out, std::string& error, JointNames* names = nullptr,
                      JointRanges* ranges = nullptr);

/// URDF roll, pitch, yaw of a rotation matrix: R == rot_rpy(r, p, y) to
/// rounding (~1e-16), also at and near pitch = +-pi/2.
Vec3 rpy_from_matrix(const Mat3& R);

}  // namespace camtrack::config
