#include "scenario.hpp"

#include <cmath>
#include <cstdio>
#include <memory>
#include <random>

namespace camtrack::sim {

GamepadLeader::GamepadLeader(Vec3 centre, unsigned seed, double duration_s, double dt) : dt_(dt) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> hold(0.4, 1.6), defl(-1.0, 1.0);
    const Vec3 vmax(0.22, 0.22, 0.10);
    const Vec3 box(0.8, 0.8, 0.35);  // half-extents around the centre
    const double amax = 0.9;
    Vec3 p = centre, v = Vec3::Zero(), cmd = Vec3::Zero();
    double next_change = 0.5;  // start at rest
    const long n = static_cast<long>(duration_s / dt) + 2;
    path_.reserve(static_cast<std::size_t>(n));
    for (long i = 0; i < n; ++i) {
        const double t = static_cast<double>(i) * dt;
        if (t >= next_change) {
            for (int a = 0; a < 3; ++a) {
                double d = defl(rng);
                if (std::abs(d) < 0.3) d = 0.0;  // dead zone: a thumb at rest
                cmd[a] = d * vmax[a];
            }
            next_change = t + hold(rng);
        }
        // the operator steers back when the leader nears the edge of its box
        for (int a = 0; a < 3; ++a) {
            const double off = p[a] - centre[a];
            if (off > box[a] && cmd[a] > 0) cmd[a] = -std::abs(cmd[a]) - 0.5 * vmax[a];
            if (off < -box[a] && cmd[a] < 0) cmd[a] = std::abs(cmd[a]) + 0.5 * vmax[a];
            if (std::abs(cmd[a]) > vmax[a]) cmd[a] = std::copysign(vmax[a], cmd[a]);
        }
        Vec3 dv = cmd - v;
        const double dvn = dv.norm();
        if (dvn > amax * dt) dv *= amax * dt / dvn;
        peak_accel_ = std::max(peak_accel_, dv.norm() / dt);
        v += dv;
        p += v * dt;
        peak_speed_ = std::max(peak_speed_, v.norm());
        path_.push_back(p);
    }
}

Vec3 GamepadLeader::operator()(double t) const {
    if (t <= 0) return path_.front();
    const double f = t / dt_;
    const std::size_t i = static_cast<std::size_t>(f);
    if (i + 1 >= path_.size()) return path_.back();
    const double w = f - static_cast<double>(i);
    return (1.0 - w) * path_[i] + w * path_[i + 1];
}

namespace {

RobotModel kr16_model() {
    RobotModel m;
    build_model(kr16_spec(), m);
    return m;
}

Kinematics fk(const VecJ& q) {
    static const RobotModel m = kr16_model();
    Kinematics k;
    forward_kinematics(m, q, k);
    return k;
}

/// A point at distance d from the lens, at angle `deg` from the view axis
/// (rotated toward the camera's x axis).
Vec3 off_axis(const VecJ& q, double d, double deg) {
    const Kinematics k = fk(q);
    const double a = deg * kPi / 180.0;
    return k.x + d * (std::cos(a) * k.R.col(2) + std::sin(a) * k.R.col(0));
}

VecJ home() { return (VecJ() << 0.0, -1.75, 1.6, 0.0, 0.45, 0.0).finished(); }

std::vector<Scenario> make() {
    std::vector<Scenario> v;
    {
        Scenario s;
        s.name = "approach";
        s.description = "paper Fig. 4: static leader, follower starts facing 175 deg away";
        s.duration_s = 6.0;
        s.q0 = home();
        const Vec3 p = off_axis(s.q0, 1.8, 175.0);
        s.leader = [p](double) { return p; };
        v.push_back(s);
    }
    {
        Scenario s;
        s.name = "tracking";
        s.description = "paper Fig. 5: leader driven like a gamepad, 1-3 m from the camera, positions 8 ms old";
        s.duration_s = 30.0;
        s.q0 = home();
        const Vec3 centre = off_axis(s.q0, 2.0, 0.0);
        auto g = std::make_shared<GamepadLeader>(centre, 2026u, s.duration_s + 1.0);
        // start with zero error: the camera looks at the leader's first position
        s.leader = [g](double t) { return (*g)(t); };
        v.push_back(s);
    }
    {
        // the tracking scenario's leader for 10 minutes (the board's endurance
        // run); the path at 10 ms steps, linearly interpolated, so that building
        // it costs every program little at start-up
        Scenario s;
        s.name = "endurance";
        s.description = "tracking's gamepad leader for 600 s (board endurance run: drive answers, no timeout)";
        s.duration_s = 600.0;
        s.q0 = home();
        const Vec3 centre = off_axis(s.q0, 2.0, 0.0);
        auto g = std::make_shared<GamepadLeader>(centre, 2027u, s.duration_s + 5.0, 0.01);
        s.leader = [g](double t) { return (*g)(t); };
        v.push_back(s);
    }
    {
        Scenario s;
        s.name = "orthographic-behind";
        s.description = "section III-C: orthographic task from a start 170 deg off settles 180 deg wrong";
        s.duration_s = 6.0;
        s.q0 = home();
        s.task = TaskKind::Orthographic;
        const Vec3 p = off_axis(s.q0, 1.8, 170.0);
        s.leader = [p](double) { return p; };
        v.push_back(s);
    }
    {
        Scenario s;
        s.name = "perspective-plane";
        s.description = "section III-A: perspective task; the target steps from 30 deg in front to 150 deg behind";
        s.duration_s = 5.0;
        s.q0 = home();
        s.task = TaskKind::Perspective;
        const Vec3 a = off_axis(s.q0, 1.8, 30.0), b = off_axis(s.q0, 1.8, 150.0);
        s.leader = [a, b](double t) { return t < 1.0 ? a : b; };
        v.push_back(s);
    }
    {
        Scenario s;
        s.name = "euler-up";
        s.description =
            "section III-B: pan/tilt (Euler) task; the camera looks straight up at the target, which then drifts";
        s.duration_s = 5.0;
        s.q0 = (VecJ() << 0.0, -kPi / 2, 0.0, 0.0, 0.0, 0.0).finished();  // camera looking straight up
        s.task = TaskKind::Euler;
        const Vec3 x = fk(s.q0).x;
        // 2 m straight above the lens, then 0.6 m sideways over 4 s (0.15 m/s)
        s.leader = [x](double t) { return Vec3(x + Vec3(0.0, 0.15 * std::min(t, 4.0), 2.0)); };
        v.push_back(s);
    }
    {
        Scenario s;
        s.name = "inertial-down";
        s.description =
            "section V: stereographic task in inertial coordinates; the camera looks straight down at the target, "
            "which then drifts";
        s.duration_s = 5.0;
        s.q0 = (VecJ() << 0.0, -kPi / 2, kPi / 2, 0.0, kPi / 2, 0.0).finished();  // camera looking straight down
        s.task = TaskKind::InertialStereographic;
        const Vec3 x = fk(s.q0).x;
        s.leader = [x](double t) { return Vec3(x + Vec3(0.0, 0.1 * std::min(t, 4.0), -0.9)); };
        v.push_back(s);
    }
    return v;
}

}  // namespace

double CirclePath::duration_s() const { return ramp_s + laps * 2.0 * kPi * radius_m / speed_mps; }

Scenario circle_scenario(const CirclePath& c) {
    Scenario s;
    s.name = "circle";
    char d[200];
    std::snprintf(d, sizeof d,
                  "leader at %.3g m/s on a horizontal circle of radius %.3g m through the point 2 m along the view "
                  "axis, %.3g s ramp, %.3g laps",
                  c.speed_mps, c.radius_m, c.ramp_s, c.laps);
    s.description = d;
    s.q0 = home();
    s.duration_s = c.duration_s();
    const Kinematics k = fk(s.q0);
    const Vec3 start = k.x + 2.0 * k.R.col(2);  // where the camera looks, as in tracking
    Vec3 ahead = k.R.col(2);
    ahead.z() = 0.0;
    ahead.normalize();                                         // the view axis, horizontal
    const Vec3 left = Vec3::UnitZ().cross(ahead);              // the camera's left, horizontal
    const Vec3 centre = start + c.radius_m * left;             // the circle's centre
    const Vec3 e0 = -c.radius_m * left;                        // centre to start
    const Vec3 e1 = Vec3::UnitZ().cross(e0);                   // centre to a quarter lap on (= radius ahead)
    const double w = c.speed_mps / c.radius_m, tr = c.ramp_s;  // rad/s at constant speed
    s.leader = [centre, e0, e1, w, tr](double t) {
        double a = 0.0;  // angle travelled
        if (t >= tr)
            a = w * (0.5 * tr + (t - tr));
        else if (t > 0.0) {
            const double u = t / tr, u3 = u * u * u;  // integral of the speed's 3u^2 - 2u^3
            a = w * tr * (u3 - 0.5 * u3 * u);
        }
        return Vec3(centre + std::cos(a) * e0 + std::sin(a) * e1);
    };
    return s;
}

const std::vector<Scenario>& scenarios() {
    static const std::vector<Scenario> all = make();
    return all;
}

const Scenario* find_scenario(const std::string& name) {
    for (const Scenario& s : scenarios())
        if (s.name == name) return &s;
    return nullptr;
}

Scenario rebased(const Scenario& s, const RobotModel& model, const VecJ& q0) {
    const Kinematics from = fk(s.q0);  // the camera the scenario was scripted for
    Kinematics to;
    forward_kinematics(model, q0, to);
    const Mat3 R = to.R * from.R.transpose();
    const Vec3 x_from = from.x, x_to = to.x;
    Scenario r = s;
    r.q0 = q0;
    r.leader = [leader = s.leader, R, x_from, x_to](double t) -> Vec3 { return x_to + R * (leader(t) - x_from); };
    return r;
}

int joint_outside_range(const RobotModel& model, const VecJ& q) {
    for (int i = 0; i < kJoints; ++i)
        if (!(q[i] >= model.limits.q_min[i] && q[i] <= model.limits.q_max[i])) return i;
    return -1;
}

bool scenario_for(const Scenario& s, const RobotModel& model, const VecJ* start, Scenario& out, std::string& err) {
    const VecJ q0 = start ? *start : s.q0;
    const int bad = joint_outside_range(model, q0);
    if (bad >= 0) {
        char buf[320];
        std::snprintf(buf, sizeof buf,
                      "scenario '%s' starts joint %d at %.6g rad, outside the configured robot's range "
                      "[%.10g, %.10g] rad (%s)",
                      s.name.c_str(), bad + 1, q0[bad], model.limits.q_min[bad], model.limits.q_max[bad],
                      start ? "--start" : "the scenarios start from KR16-2 poses: give --start Q1,...,Q6");
        err = buf;
        return false;
    }
    out = start ? rebased(s, model, *start) : s;
    return true;
}

}  // namespace camtrack::sim
