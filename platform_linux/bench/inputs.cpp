#include "inputs.hpp"

#include <Eigen/SVD>
#include <cmath>
#include <cstring>
#include <random>

namespace camtrack::bench {

bool model_spec(const std::string& name, RobotSpec& out) {
    if (name != "kr16" && name != "kr16-tilted") return false;
    out = kr16_spec();
    if (name == "kr16-tilted") {
        out.base.R = Mat3(Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()));
        out.camera.R = Mat3(Eigen::AngleAxisd(0.2, Vec3(-1, 1, 0).normalized()));
    }
    return true;
}

namespace {

constexpr double kDeg = kPi / 180.0;

Vec3 random_dir(std::mt19937_64& rng) {
    std::normal_distribution<double> g;
    for (;;) {
        const Vec3 v(g(rng), g(rng), g(rng));
        const double n = v.norm();
        if (n > 1e-6) return v / n;
    }
}

VecJ random_q_soft(const Controller& c, std::mt19937_64& rng, double inset = 0.0) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    VecJ q;
    for (int i = 0; i < kJoints; ++i) {
        const double lo = c.soft_min()[i] + inset, hi = c.soft_max()[i] - inset;
        q[i] = lo + u(rng) * (hi - lo);
    }
    return q;
}

bool in_leader_range(const Vec3& p) { return p.cwiseAbs().maxCoeff() < 7.9; }

/// A previous increment of random size and direction, at most `frac` of the speed limit.
VecJ random_dq(const Controller& c, std::mt19937_64& rng, double frac) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    VecJ dq;
    for (int i = 0; i < kJoints; ++i) dq[i] = frac * u(rng) * c.max_increment()[i];
    // whole quanta, as the firmware integrates them
    const double qn = c.params().increment_quantum;
    if (qn > 0.0)
        for (int i = 0; i < kJoints; ++i) dq[i] = std::trunc(dq[i] / qn) * qn;
    return dq;
}

/// Target at view error phi (rad) from the camera axis, distance `dist`, azimuth `az`.
Vec3 target_at(const Kinematics& k, double phi, double az, double dist) {
    const Vec3 side = std::cos(az) * k.R.col(0) + std::sin(az) * k.R.col(1);
    return k.x + dist * (std::cos(phi) * k.R.col(2) + std::sin(phi) * side);
}

}  // namespace

const char* to_string(InputClass c) {
    switch (c) {
        case InputClass::Random: return "random";
        case InputClass::Projection: return "projection";
        case InputClass::Singular: return "singular";
        case InputClass::Limits: return "limits";
        case InputClass::Saturated: return "saturated";
        case InputClass::Saturating: return "saturating";
    }
    return "unknown";
}

bool parse_class(const std::string& name, InputClass& out) {
    for (int i = 0; i < kClasses; ++i) {
        const auto c = static_cast<InputClass>(i);
        if (name == to_string(c)) {
            out = c;
            return true;
        }
    }
    return false;
}

std::vector<StepInput> make_inputs(const Controller& ctl, InputClass cls, int n, std::uint64_t seed) {
    std::mt19937_64 rng(seed * 1000003u + static_cast<std::uint64_t>(cls) * 7919u + 17u);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const RobotModel& m = ctl.model();
    std::vector<StepInput> out;
    out.reserve(static_cast<std::size_t>(n));
    while (static_cast<int>(out.size()) < n) {
        StepInput in;
        Kinematics k;
        switch (cls) {
            case InputClass::Random: {
                in.q = random_q_soft(ctl, rng);
                forward_kinematics(m, in.q, k);
                in.target.p = k.x + (0.3 + 4.7 * u(rng)) * random_dir(rng);
                in.target.v = random_dir(rng) * 2.0 * u(rng);
                in.dq_prev = random_dq(ctl, rng, 0.3);
                break;
            }
            case InputClass::Projection: {
                in.q = random_q_soft(ctl, rng);
                forward_kinematics(m, in.q, k);
                const double off = std::pow(10.0, -3.0 * u(rng)) * kDeg;  // 1e-3 .. 1 deg short of 180
                in.target.p = target_at(k, kPi - off, 2.0 * kPi * u(rng), 0.5 + 2.5 * u(rng));
                in.target.v = random_dir(rng) * 0.5 * u(rng);
                in.dq_prev = random_dq(ctl, rng, 0.2);
                break;
            }
            case InputClass::Singular: {
                // Proposition 1: stretched elbow; p_s = x + nu1 x nu2 / |nu1|^2 (eq. 26)
                in.q = random_q_soft(ctl, rng, 0.4);
                in.q[2] = -std::atan2(0.035, 0.67);
                forward_kinematics(m, in.q, k);
                const Mat6 J = jacobian(k);
                Eigen::JacobiSVD<Mat6> svd(J, Eigen::ComputeFullU);
                const Eigen::Matrix<double, 6, 1> nu = svd.matrixU().col(5);
                const Vec3 nu1 = nu.head<3>(), nu2 = nu.tail<3>();
                if (!(nu1.squaredNorm() > 1e-12)) continue;
                const Vec3 ps = k.x + nu1.cross(nu2) / nu1.squaredNorm();
                // a quarter exactly at p_s, the rest within 1e-6 .. 1e-3 m of it
                const double r = (out.size() % 4 == 0) ? 0.0 : std::pow(10.0, -6.0 + 3.0 * u(rng));
                in.target.p = ps + r * random_dir(rng);
                if ((in.target.p - k.x).norm() < 0.1) continue;
                in.target.v = random_dir(rng) * 0.3 * u(rng);
                in.dq_prev = random_dq(ctl, rng, 0.1);
                break;
            }
            case InputClass::Limits: {
                const double band = ctl.params().limit_band;
                for (int i = 0; i < kJoints; ++i) {
                    const bool upper = u(rng) < 0.5;
                    const double depth = (u(rng) < 1.0 / 3.0) ? 0.0 : band * u(rng);
                    in.q[i] = upper ? ctl.soft_max()[i] - depth : ctl.soft_min()[i] + depth;
                }
                forward_kinematics(m, in.q, k);
                in.target.p = k.x + (0.3 + 4.7 * u(rng)) * random_dir(rng);
                in.target.v = random_dir(rng) * 2.0 * u(rng);
                in.dq_prev = VecJ::Zero();  // at rest: the only state that is feasible at a limit
                break;
            }
            case InputClass::Saturated: {
                in.q = random_q_soft(ctl, rng, 0.5);
                forward_kinematics(m, in.q, k);
                in.target.p = target_at(k, (90.0 + 80.0 * u(rng)) * kDeg, 2.0 * kPi * u(rng), 3.0 + 2.0 * u(rng));
                in.target.v = random_dir(rng) * 2.0;
                // already moving along the saturated direction (so the acceleration
                // limit does not hide the speed limit): dq_prev = the speed-scaled law
                StepOutput o;
                ctl.step(in, o);
                VecJ dq = o.qdot * ctl.params().cycle_s;
                double s = 1.0;
                for (int i = 0; i < kJoints; ++i)
                    if (std::abs(dq[i]) * s > ctl.max_increment()[i]) s = ctl.max_increment()[i] / std::abs(dq[i]);
                if (!(s < 0.9)) continue;  // not saturated enough: draw again
                dq *= s * 0.999;
                const double qn = ctl.params().increment_quantum;
                for (int i = 0; i < kJoints; ++i) dq[i] = std::trunc(dq[i] / qn) * qn;
                in.dq_prev = dq;
                break;
            }
            case InputClass::Saturating: break;  // below: it needs the step's flags
        }
        if (cls == InputClass::Saturating) {
            // two to four joints at a soft limit, at rest; kept only where the law
            // asks a clamped joint to go on, so that the re-solves run
            in.q = random_q_soft(ctl, rng, 0.5);
            const int n_at = 2 + static_cast<int>(u(rng) * 3.0);
            for (int j = 0; j < n_at; ++j) {
                const int i = static_cast<int>(u(rng) * 5.0);  // A1 to A5 (A6 is locked by default)
                in.q[i] = u(rng) < 0.5 ? ctl.soft_max()[i] : ctl.soft_min()[i];
            }
            forward_kinematics(m, in.q, k);
            in.target.p = k.x + (1.5 + 3.5 * u(rng)) * random_dir(rng);
            in.target.v = random_dir(rng) * 0.5 * u(rng);
            in.dq_prev = VecJ::Zero();
            StepOutput o;
            if (!in_leader_range(in.target.p)) continue;
            ctl.step(in, o);
            if ((o.flags & kFlagSaturated) == 0) continue;
        }
        if (!in_leader_range(in.target.p)) continue;
        out.push_back(in);
    }
    return out;
}

}  // namespace camtrack::bench
