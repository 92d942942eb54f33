// Redundancy resolution, the randomized invariants of the step, roll
// suppression, the escape from a target opposite the view, and the parameters
// and inputs the step refuses.  The limits through Controller::limit() are in
// test_limiter.cpp, the quantiser's residue in test_residue.cpp.
#include <catch2/catch.hpp>

#include <algorithm>
#include <Eigen/LU>
#include <cmath>
#include <cstdio>
#include <random>

#include "camtrack/controller.hpp"
#include "controller_helpers.hpp"

using namespace camtrack;
using namespace camtrack::test;

namespace {

Vec3 random_dir(std::mt19937_64& rng) {
    std::normal_distribution<double> g;
    return Vec3(g(rng), g(rng), g(rng)).normalized();
}

/// Integrate the law from q for n cycles (commanded position = actual).
VecJ converge(const Controller& c, VecJ q, const Target& t, int n, double* err_deg = nullptr) {
    StepInput in;
    in.q = q;
    in.target = t;
    StepOutput out;
    for (int i = 0; i < n; ++i) {
        c.step(in, out);
        in.q += out.dq;
        in.ddq_prev = out.dq - in.dq_prev;
        in.dq_prev = out.dq;
    }
    if (err_deg) {
        Kinematics k;
        forward_kinematics(c.model(), in.q, k);
        *err_deg = view_error(k, t) * 180.0 / kPi;
    }
    return in.q;
}

}  // namespace

TEST_CASE("J_t (I - J+ J_t) = 0 and the law's nullspace term leaves the task alone", "[controller]") {
    const RobotModel m = kr16();
    ControllerParams p;
    p.damping_sigma = 0.0;  // undamped: exact pseudoinverse
    p.mobility = VecJ::Ones();
    Controller c;
    REQUIRE(c.configure(m, p) == ParamError::Ok);
    std::mt19937_64 rng(21u);
    std::printf("nullspace seed 21\n");
    for (int n = 0; n < 500; ++n) {
        const VecJ q = random_q_soft(c, rng);
        Kinematics k;
        forward_kinematics(m, q, k);
        Target t;
        t.p = k.x + 1.5 * random_dir(rng);
        TaskEval e;
        evaluate_task(TaskKind::StereographicUnscaled, k, t, TaskGeometry{}, e);
        if (!e.defined) continue;
        const Mat2J& Jt = e.Jt;
        // explicit projector (eq. 6 and 7)
        const Eigen::Matrix<double, kJoints, 2> Jp = Jt.transpose() * (Jt * Jt.transpose()).inverse();
        const Eigen::Matrix<double, kJoints, kJoints> N = Eigen::Matrix<double, kJoints, kJoints>::Identity() - Jp * Jt;
        REQUIRE((Jt * N).norm() < 1e-9 * Jt.norm());
        // the controller's resolve: J_t q' = r, and with r = 0 only nullspace motion
        std::uint16_t flags = 0;
        const Vec2 r(0.3, -0.2);
        const VecJ qd = c.resolve(Jt, r, q, flags);
        REQUIRE((Jt * qd - r).norm() < 1e-9);
        const VecJ qn = c.resolve(Jt, Vec2::Zero(), q, flags);
        REQUIRE((Jt * qn).norm() < 1e-9 * (1.0 + qn.norm()));
    }
    // a joint inside its avoidance band gets nullspace motion away from the limit
    VecJ q;
    q << 0.3, -1.2, 0.9, 0.4, c.soft_max()[4] - 0.05, 0.2;
    Kinematics k;
    forward_kinematics(m, q, k);
    Target t;
    t.p = k.x + 1.5 * k.R.col(2);
    TaskEval e;
    evaluate_task(TaskKind::StereographicUnscaled, k, t, TaskGeometry{}, e);
    std::uint16_t flags = 0;
    const VecJ qn = c.resolve(e.Jt, Vec2::Zero(), q, flags);
    CHECK(qn[4] < -1e-3);
}

TEST_CASE("the step's invariants hold over 100,000 random states", "[controller][random]") {
    const RobotModel m = kr16();
    // half the episodes with the default gain schedule, half with the paper's
    // constant gain (more aggressive: more limits active)
    Controller cd, cp;
    REQUIRE(cd.configure(m, ControllerParams{}) == ParamError::Ok);
    ControllerParams paper;
    paper.task_decel = 0.0;
    REQUIRE(cp.configure(m, paper) == ParamError::Ok);
    const unsigned seed = 424242u;
    std::printf("random-state seed %u\n", seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> dist(0.3, 5.0), u(0.0, 1.0);
    const VecJ dqm = cd.max_increment(), ddqm = cd.max_increment_change();
    long steps = 0, behind = 0, speed_scaled = 0, pos_limited = 0;
    for (int episode = 0; episode < 20000; ++episode) {
        const Controller& c = (episode % 2) ? cp : cd;
        StepInput in;
        // start anywhere inside the soft limits, a third of the episodes right at a limit
        in.q = random_q_soft(c, rng);
        if (episode % 3 == 0) {
            const int j = episode % kJoints;
            in.q[j] = (episode % 2) ? c.soft_max()[j] : c.soft_min()[j];
        }
        Kinematics k;
        forward_kinematics(m, in.q, k);
        for (int s = 0; s < 5; ++s) {
            // a new, arbitrary leader every step: anywhere 0.3 to 5 m away, also behind
            in.target.p = k.x + dist(rng) * random_dir(rng);
            in.target.v = random_dir(rng) * 2.0 * u(rng);
            StepOutput out;
            c.step(in, out);
            forward_kinematics(m, in.q, k);
            if (view_error(k, in.target) > kPi / 2) ++behind;
            if (out.flags & kFlagSpeedScaled) ++speed_scaled;
            if (out.flags & kFlagPositionLimited) ++pos_limited;
            REQUIRE(out.dq.allFinite());
            REQUIRE(out.qdot.allFinite());
            // the input validation accepts every state the step itself produces
            REQUIRE((out.flags & kFlagInputInvalid) == 0);
            for (int i = 0; i < kJoints; ++i) {
                REQUIRE(std::abs(out.dq[i]) <= dqm[i]);
                REQUIRE(std::abs(out.dq[i] - in.dq_prev[i]) <= ddqm[i]);
                const double qn = in.q[i] + out.dq[i];
                REQUIRE(qn <= c.soft_max()[i]);
                REQUIRE(qn >= c.soft_min()[i]);
            }
            in.q += out.dq;
            in.ddq_prev = out.dq - in.dq_prev;
            in.dq_prev = out.dq;
            ++steps;
        }
    }
    std::printf("steps %ld, target behind %ld, speed-scaled %ld, position-limited %ld\n", steps, behind, speed_scaled,
                pos_limited);
    CHECK(behind > 10000);       // the distribution really covers targets behind the camera
    CHECK(speed_scaled > 1000);  // and the limits really were active
    CHECK(pos_limited > 100);
}

TEST_CASE("roll suppression: A6 stays still while the view converges", "[controller][roll]") {
    const RobotModel m = kr16();
    VecJ q0;
    q0 << 0.2, -1.3, 1.1, 0.5, 0.9, 0.4;
    Kinematics k;
    forward_kinematics(m, q0, k);
    Target t;
    // 60 degrees off, to the side
    const double a = 60.0 * kPi / 180.0;
    t.p = k.x + 1.8 * (std::cos(a) * k.R.col(2) + std::sin(a) * (0.6 * k.R.col(0) + 0.8 * k.R.col(1)));
    Controller weighted;
    REQUIRE(weighted.configure(m, ControllerParams{}) == ParamError::Ok);  // default: A6 mobility 0
    double err = 0;
    const VecJ qw = converge(weighted, q0, t, 1000, &err);
    CHECK(err < 0.05);
    CHECK(qw[5] == q0[5]);
    // the plain pseudoinverse rolls the camera (section V, eq. 24)
    ControllerParams plain;
    plain.mobility = VecJ::Ones();
    Controller unweighted;
    REQUIRE(unweighted.configure(m, plain) == ParamError::Ok);
    const VecJ qu = converge(unweighted, q0, t, 1000, &err);
    CHECK(err < 0.05);
    CHECK(std::abs(qu[5] - q0[5]) > 0.01);
}

TEST_CASE("surface-normal alignment (eq. 25) turns the view onto a direction", "[controller]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    VecJ q0;
    q0 << 0.2, -1.3, 1.1, 0.5, 0.9, 0.4;
    Target t;
    t.direction = true;
    t.p = Vec3(0.3, -0.5, -0.8).normalized();  // e.g. the negative normal of a surface below
    double err = 0;
    converge(c, q0, t, 1500, &err);
    CHECK(err < 0.05);
}

TEST_CASE("geometric inputs the law cannot use only decelerate", "[controller]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    VecJ q;
    q << 0.2, -1.3, 1.1, 0.5, 0.9, 0.4;
    Kinematics k;
    forward_kinematics(m, q, k);
    StepInput in;
    in.q = q;
    in.dq_prev = c.max_increment_change() * 3.0;  // moving
    in.target.p = k.x + Vec3(0.001, 0, 0);        // at the lens
    StepOutput out;
    c.step(in, out);
    CHECK((out.flags & kFlagTaskUndefined) != 0);
    for (int i = 0; i < kJoints; ++i) CHECK(std::abs(out.dq[i]) < std::abs(in.dq_prev[i]));
    in.target.p = Vec3(std::nan(""), 0, 0);
    c.step(in, out);
    CHECK((out.flags & kFlagInputInvalid) != 0);
    CHECK(out.dq.allFinite());
    // very far away: still defined and finite
    in.target.p = k.x + 1e6 * k.R.col(0);
    c.step(in, out);
    CHECK((out.flags & kFlagTaskUndefined) == 0);
    CHECK(out.dq.allFinite());
}

TEST_CASE("bad controller parameters are refused", "[controller]") {
    const RobotModel m = kr16();
    Controller c;
    ControllerParams p;
    p.cycle_s = 0.0;
    CHECK(c.configure(m, p) == ParamError::CycleOutOfRange);
    p = ControllerParams{};
    p.kp = -1;
    CHECK(c.configure(m, p) == ParamError::GainOutOfRange);
    p = ControllerParams{};
    p.mobility = VecJ::Zero();
    p.mobility[0] = 1;
    CHECK(c.configure(m, p) == ParamError::BadMobility);
    p = ControllerParams{};
    p.limit_margin = 10.0;
    CHECK(c.configure(m, p) == ParamError::BadMargin);
    p = ControllerParams{};
    p.increment_quantum = 1e-3;
    CHECK(c.configure(m, p) == ParamError::BadQuantum);
    p = ControllerParams{};
    p.geometry.min_distance = 0;
    CHECK(c.configure(m, p) == ParamError::BadGeometry);
    p = ControllerParams{};
    p.geometry.escape_rho = 0.0;
    CHECK(c.configure(m, p) == ParamError::BadGeometry);
    p.geometry.escape_rho = 0.6;
    CHECK(c.configure(m, p) == ParamError::BadGeometry);
    p.geometry.escape_rho = 0.5;
    CHECK(c.configure(m, p) == ParamError::Ok);
}

// ---------------------------------------------------------------- the escape
namespace {

/// A start pose from which the camera can turn 180 deg in every direction
/// without a joint reaching its avoidance band first (from some poses the
/// KR16's A5 range ends the turn in one direction: a joint-limit minimum of the
/// law, not the projection point; e.g. q = (0.2, -1.3, 1.1, 0.5, 0.9, 0.4)).
VecJ escape_pose() {
    VecJ q;
    q << 0.0, -1.0, 0.3, 0.0, -0.8, 0.0;
    return q;
}

/// A static point 1.5 m from the lens, short_deg short of exactly opposite the
/// view direction, at azimuth az about the view axis (from the camera's x).
Target opposite_target(const Kinematics& k, double short_deg, double az) {
    const double a = kPi - short_deg * kPi / 180.0;
    Target t;
    t.p =
        k.x + 1.5 * (std::cos(a) * k.R.col(2) + std::sin(a) * (std::cos(az) * k.R.col(0) + std::sin(az) * k.R.col(1)));
    return t;
}

struct Run {
    double settle_s = -1.0;  ///< from then on the error stays below 0.5 deg (-1: not within the run)
    double final_deg = 180.0;
    std::uint16_t first_flags = 0;
};

/// The production path closed loop from rest: Controller::step, the commanded
/// q integrated (q += dq), dq_prev and (feed_residue) the residue fed back;
/// every step's invariants checked.
Run run_fast_path(const Controller& c, const VecJ& q0, const Target& t, int steps, bool feed_residue) {
    const VecJ dqm = c.max_increment(), ddqm = c.max_increment_change();
    const double qu = c.params().increment_quantum;
    StepInput in;
    in.q = q0;
    in.target = t;
    StepOutput out;
    Run r;
    for (int n = 0; n < steps; ++n) {
        c.step(in, out);
        if (n == 0) r.first_flags = out.flags;
        REQUIRE(out.dq.allFinite());
        for (int i = 0; i < kJoints; ++i) {
            REQUIRE(std::abs(out.dq[i]) <= dqm[i]);
            REQUIRE(std::abs(out.dq[i] - in.dq_prev[i]) <= ddqm[i]);
            REQUIRE(in.q[i] + out.dq[i] <= c.soft_max()[i]);
            REQUIRE(in.q[i] + out.dq[i] >= c.soft_min()[i]);
            REQUIRE(std::abs(out.residue[i]) < qu);
        }
        in.q += out.dq;
        in.ddq_prev = out.dq - in.dq_prev;
        in.dq_prev = out.dq;
        if (feed_residue) in.residue = out.residue;
        Kinematics k;
        forward_kinematics(c.model(), in.q, k);
        r.final_deg = view_error(k, t) * 180.0 / kPi;
        if (r.final_deg < 0.5) {
            if (r.settle_s < 0.0) r.settle_s = (n + 1) * c.params().cycle_s;
        } else {
            r.settle_s = -1.0;
        }
    }
    return r;
}

}  // namespace

TEST_CASE("fast path: a static target exactly opposite the view is left and reached within 2.5 s",
          "[controller][escape]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);  // default parameters
    const VecJ q0 = escape_pose();
    Kinematics k;
    forward_kinematics(m, q0, k);
    const int steps = static_cast<int>(5.0 / c.params().cycle_s);  // 5 s
    for (int variant = 0; variant < 3; ++variant) {
        // 0: point target, residue fed back; 1: point, no residue (residue_in = 0
        // every cycle); 2: a direction target (eq. 25) exactly opposite
        Target t = opposite_target(k, 0.0, 0.0);
        if (variant == 2) {
            t.direction = true;
            t.p = -k.R.col(2);
        }
        // the premise: (y1, y2) is zero to rounding, the exact projection point
        const Vec3 d = t.direction ? t.p : Vec3((t.p - k.x).normalized());
        const Vec3 y = k.R.transpose() * d;
        REQUIRE(std::hypot(y.x(), y.y()) < kEscapeExactRho);
        REQUIRE(y.z() < 0.0);
        const Run r = run_fast_path(c, q0, t, steps, variant != 1);
        std::printf("escape: exactly opposite (%s): below 0.5 deg from %.3f s, %.4f deg at 5 s\n",
                    variant == 0   ? "point, residue fed back"
                    : variant == 1 ? "point, no residue"
                                   : "direction",
                    r.settle_s, r.final_deg);
        CAPTURE(variant);
        CHECK((r.first_flags & kFlagEscaped) != 0);
        CHECK((r.first_flags & (kFlagTaskUndefined | kFlagInputInvalid)) == 0);
        CHECK(r.settle_s > 0.0);
        // behind the camera the task value is raised to unit length (task.hpp):
        // 1.92 to 1.95 s; 3.69 s when only the escape region was raised
        CHECK(r.settle_s <= 2.5);
        CHECK(r.final_deg < 0.5);
    }
}

TEST_CASE("fast path: static targets within 1 deg of opposite are reached within 2.5 s", "[controller][escape]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    const VecJ q0 = escape_pose();
    Kinematics k;
    forward_kinematics(m, q0, k);
    const int steps = static_cast<int>(5.0 / c.params().cycle_s);
    double worst = 0.0;
    for (double short_deg : {0.05, 0.3, 1.0}) {
        for (int a = 0; a < 8; ++a) {
            const double az = 0.3 + a * kPi / 4.0;
            const Target t = opposite_target(k, short_deg, az);
            const Run r = run_fast_path(c, q0, t, steps, true);
            std::printf("escape: %.2f deg short, azimuth %.2f rad: below 0.5 deg from %.3f s, %.4f deg at 5 s\n",
                        short_deg, az, r.settle_s, r.final_deg);
            CAPTURE(short_deg, az);
            CHECK((r.first_flags & kFlagEscaped) != 0);  // inside the escape region
            CHECK(r.settle_s > 0.0);
            CHECK(r.settle_s <= 2.5);  // 1.89 to 2.01 s (3.49 to 4.13 s before)
            CHECK(r.final_deg < 0.5);
            worst = std::max(worst, r.settle_s);
        }
    }
    std::printf("escape: slowest %.3f s\n", worst);
}

TEST_CASE("step: a joint angle beyond the fast sine's range is invalid input", "[controller][input]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    StepInput in;
    in.q << 0.2, -1.3, 1.1, 0.5, 0.9, 0.4;
    Kinematics k;
    forward_kinematics(m, in.q, k);
    in.target.p = k.x + 2.0 * k.R.col(0);
    StepOutput out;
    c.step(in, out);
    CHECK((out.flags & kFlagInputInvalid) == 0);
    for (const double big : {Controller::kMaxAngle, -2e5, 1e300}) {
        in.q[3] = big;
        c.step(in, out);
        CHECK((out.flags & kFlagInputInvalid) != 0);
        CHECK(out.dq == VecJ::Zero());  // from rest: stays at rest
    }
}

TEST_CASE("a quantum below 1e-9 rad (but not 0) is refused", "[controller][input]") {
    const RobotModel m = kr16();
    Controller c;
    ControllerParams p;
    p.increment_quantum = 5e-10;
    CHECK(c.configure(m, p) == ParamError::BadQuantum);
    p.increment_quantum = 1e-9;
    CHECK(c.configure(m, p) == ParamError::Ok);
    p.increment_quantum = 0.0;
    CHECK(c.configure(m, p) == ParamError::Ok);
}
