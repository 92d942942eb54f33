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

/// The scenario carried over to another robot, or another start: the follower
/// starts at rest at `q0` on `model`, and the whole leader path moves rigidly with
/// the camera, so that the camera sees it at the start where the scripted
/// scenario's camera (the KR16-2's, at the scenario's own q0) saw it: same
/// distance, same angle from the view axis, same path relative to the camera.
/// The scenarios are scripted for the KR16-2; this is how they run on any arm.
Scenario rebased(const Scenario& s, const RobotModel& model, const VecJ& q0);

/// The first joint (0-based) of q outside the model's position range, or -1.
int joint_outside_range(const RobotModel& model, const VecJ& q);

/// The scenario as camtrack-simulate and camtrack-bus-sim run it on `model`:
/// rebased() onto *start when a start is given, else as scripted.  false, with
/// `err` saying which joint, when the start lies outside the model's range.
bool scenario_for(const Scenario& s, const RobotModel& model, const VecJ* start, Scenario& out, std::string& err);

/// The leader of the speed sweep (camtrack-simulate --scenario speed-sweep,
/// speed_sweep.hpp): a horizontal circle through the point 2 m along the view
/// axis of the KR16-2's camera at the tracking scenario's start (the tracking
/// leader's centre), its centre radius_m to the camera's left, so that the
/// camera starts looking at the leader.  The leader starts there at rest, moving
/// away from the camera, reaches speed_mps smoothly over ramp_s (speed
/// speed_mps (3u^2 - 2u^3), u = t / ramp_s: peak tangential acceleration
/// 1.5 speed_mps / ramp_s) and then goes round `laps` times at constant speed
/// (centripetal acceleration speed_mps^2 / radius_m).  With the defaults the
/// leader stays 1.5 to 2.5 m from the lens.
struct CirclePath {
    double speed_mps = 1.0;  ///< constant speed after the ramp, > 0
    double radius_m = 0.5;   ///< > 0
    double ramp_s = 1.0;     ///< from rest to speed_mps, >= 0
    double laps = 1.0;       ///< at constant speed, after the ramp, > 0
    /// when the constant speed is reached (the ramp's end)
    double steady_from_s() const { return ramp_s; }
    /// the run's length: the ramp and the laps at constant speed
    double duration_s() const;
};

/// The scenario "circle": the follower starts at rest at the tracking
/// scenario's pose looking at the leader, which moves on the CirclePath.
Scenario circle_scenario(const CirclePath& c);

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
