// The configuration's cross-key checks (internal to camtrack_config).
#pragma once

#include "config/app_config.hpp"
#include "config/yaml_schema.hpp"

namespace camtrack::config::detail {

/// The checks on `cfg` (as the section readers filled it) that involve more
/// than one key or a quantity derived from the drive protocol
/// (proto::kIncrementScale, proto::kPositionScale, the CAN ids' CRC-8), then
/// build_model, Controller::configure and Follower::configure, their errors
/// reported under the key they come from.  A key that already has an error
/// (c.is_bad) is not checked again.  `accel_given`: robot.acceleration was
/// given (acceleration problems are reported under it, else under the robot).
void check_cross_keys(schema::Ctx& c, const AppConfig& cfg, bool accel_given);

}  // namespace camtrack::config::detail
