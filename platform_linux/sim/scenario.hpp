// Scripted scenarios shared by camtrack-simulate (no bus) and camtrack-bus-sim
// (over CAN): where the follower starts, how the leader moves, which task.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "camtrack/controller.hpp"

namespace camtrack::sim {

struct Scenario {
    std::string name;
    std::string description;
    double duration_s = 10.0;
    VecJ q0 = VecJ::Zero();              ///< follower's initial joint position (at rest)
    std::function<Vec3(double)> leader;  ///< true leader position at time t (base frame)
    TaskKind task = TaskKind::Stereographic;
    double delay_s = 0.008;          ///< age of each leader position when the follower gets it
    double leader_period_s = 0.004;  ///< leader sampling / publishing period
};

/// All scenarios, in a fixed order.
const std::vector<Scenario>& scenarios();

/// The scenario of that name, or nullptr.
const Scenario* find_scenario(const std::string& name);

/// The leader of the `tracking` scenario: a person driving the leader with a
/// gamepad.  The stick is held at a deflection for a random 0.4-1.6 s, then
/// moved; stick deflection maps to a commanded velocity (0.22 m/s per axis
/// horizontally, 0.1 m/s vertically) that the leader reaches with at most
/// 0.9 m/s^2.  Deterministic for a given seed; stays inside a box around centre.
class GamepadLeader {
  public:
    GamepadLeader(Vec3 centre, unsigned seed, double duration_s, double dt = 0.001);
    Vec3 operator()(double t) const;
    double peak_speed() const { return peak_speed_; }
    double peak_accel() const { return peak_accel_; }

  private:
    double dt_;
    std::vector<Vec3> path_;
    double peak_speed_ = 0, peak_accel_ = 0;
};

}  // namespace camtrack::sim
