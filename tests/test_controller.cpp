// Redundancy resolution, limits and the randomized invariants of the step.
#include <catch2/catch.hpp>

#include <algorithm>
#include <Eigen/LU>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "camtrack/controller.hpp"

using namespace camtrack;

namespace {

RobotModel kr16() {
    RobotModel m;
    REQUIRE(build_model(kr16_spec(), m) == ModelError::Ok);
    return m;
}

Vec3 random_dir(std::mt19937_64& rng) {
    std::normal_distribution<double> g;
    return Vec3(g(rng), g(rng), g(rng)).normalized();
}

VecJ random_q_soft(const Controller& c, std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    VecJ q;
    for (int i = 0; i < kJoints; ++i) q[i] = c.soft_min()[i] + u(rng) * (c.soft_max()[i] - c.soft_min()[i]);
    return q;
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

TEST_CASE("speed scaling keeps the direction of the joint velocity", "[controller][limits]") {
    const RobotModel m = kr16();
    ControllerParams p;
    p.increment_quantum = 0.0;
    Controller c;
    REQUIRE(c.configure(m, p) == ParamError::Ok);
    VecJ dq_des;
    dq_des << 0.1, -0.05, 0.02, 0.0, 0.03, 0.0;  // far beyond v_max T on A1
    std::uint16_t flags = 0;
    double s = 0;
    // from a previous increment already equal to the scaled target, no accel limit applies
    const VecJ scaled = dq_des * (c.max_increment()[0] * 0.999 / 0.1);
    VecJ dq = c.limit(VecJ::Zero(), scaled, dq_des, flags, &s);
    CHECK((flags & kFlagSpeedScaled) != 0);
    CHECK(s < 1.0);
    CHECK(std::abs(dq.normalized().dot(dq_des.normalized()) - 1.0) < 1e-12);
    CHECK(std::abs(dq[0]) <= c.max_increment()[0]);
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

TEST_CASE("a joint driven at its limit stops inside it, within the acceleration bound", "[controller][limits]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    VecJ q = VecJ::Zero();
    q[1] = c.soft_min()[1] + 0.1;  // 3.2 rad of run: room to reach full speed (braking takes 0.68 rad)
    VecJ dq_prev = VecJ::Zero();
    VecJ des = VecJ::Zero();
    des[1] = c.max_increment()[1];  // full speed toward the A2 upper limit
    double peak = 0;
    for (int n = 0; n < 5000; ++n) {
        std::uint16_t f = 0;
        const VecJ dq = c.limit(q, dq_prev, des, f);
        REQUIRE(std::abs(dq[1] - dq_prev[1]) <= c.max_increment_change()[1]);
        q += dq;
        dq_prev = dq;
        peak = std::max(peak, dq[1]);
        REQUIRE(q[1] <= c.soft_max()[1]);
    }
    CHECK(peak > 0.9 * c.max_increment()[1]);  // it did reach speed
    CHECK(q[1] > c.soft_max()[1] - 1e-3);      // and came to rest at the soft limit
    CHECK(std::abs(dq_prev[1]) < 1e-9);
}

TEST_CASE("a joint whose range is shorter than two braking distances stops inside both limits",
          "[controller][limits]") {
    // A5 with a 0.9 rad range and its full KR16 speed: braking from full speed
    // takes more than half the range, so both soft limits can bind at once and
    // the limiter must bound the joint toward the farther one too (its
    // one-limit shortcut is only taken when every range allows it)
    RobotSpec spec = kr16_spec();
    spec.joints[4].lower = -0.45;
    spec.joints[4].upper = 0.45;
    RobotModel m;
    REQUIRE(build_model(spec, m) == ModelError::Ok);
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    const double v = m.limits.v_max[4], a = m.limits.a_max[4];
    const double range = c.soft_max()[4] - c.soft_min()[4];
    REQUIRE(range < 2.0 * v * v / (2.0 * a));  // the premise: shorter than two braking distances
    for (int dir = -1; dir <= 1; dir += 2) {
        VecJ q = VecJ::Zero();
        q[4] = dir > 0 ? c.soft_min()[4] : c.soft_max()[4];  // from one limit at rest, toward the other
        VecJ dq_prev = VecJ::Zero();
        VecJ des = VecJ::Zero();
        des[4] = dir * c.max_increment()[4];
        double peak = 0.0;
        for (int n = 0; n < 2000; ++n) {
            std::uint16_t f = 0;
            const VecJ dq = c.limit(q, dq_prev, des, f);
            REQUIRE(std::abs(dq[4]) <= c.max_increment()[4]);
            REQUIRE(std::abs(dq[4] - dq_prev[4]) <= c.max_increment_change()[4]);
            q += dq;
            dq_prev = dq;
            peak = std::max(peak, std::abs(dq[4]));
            REQUIRE(q[4] <= c.soft_max()[4]);
            REQUIRE(q[4] >= c.soft_min()[4]);
        }
        CHECK(peak < 0.9 * c.max_increment()[4]);  // it could not reach full speed in this range
        CHECK(std::abs(q[4] - (dir > 0 ? c.soft_max()[4] : c.soft_min()[4])) < 1e-3);  // and rests at the far limit
        CHECK(std::abs(dq_prev[4]) < 1e-9);
    }
}

TEST_CASE("increments are whole multiples of the quantum and inside every bound", "[controller][limits]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    const double qu = c.params().increment_quantum;
    const unsigned seed = 777u;
    std::printf("quantum seed %u\n", seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    // from rest anywhere inside the soft limits, random desired increments up to
    // 3x the speed limit: states the limiter's own earlier steps reach
    for (int episode = 0; episode < 400; ++episode) {
        VecJ q = random_q_soft(c, rng);
        VecJ dq_prev = VecJ::Zero();
        for (int n = 0; n < 50; ++n) {
            VecJ des;
            for (int i = 0; i < kJoints; ++i) des[i] = 3.0 * u(rng) * c.max_increment()[i];
            std::uint16_t f = 0;
            const VecJ dq = c.limit(q, dq_prev, des, f);
            for (int i = 0; i < kJoints; ++i) {
                const double k = dq[i] / qu;
                REQUIRE(std::abs(k - std::round(k)) < 1e-6);
                REQUIRE(std::abs(dq[i]) <= c.max_increment()[i]);
                REQUIRE(std::abs(dq[i] - dq_prev[i]) <= c.max_increment_change()[i]);
                REQUIRE(q[i] + dq[i] <= c.soft_max()[i]);
                REQUIRE(q[i] + dq[i] >= c.soft_min()[i]);
            }
            q += dq;
            dq_prev = dq;
        }
    }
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

TEST_CASE("fast path: a static target exactly opposite the view is left and reached within 5 s",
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
        CHECK(r.settle_s <= 5.0);
        CHECK(r.final_deg < 0.5);
    }
}

TEST_CASE("fast path: static targets within 1 deg of opposite are reached within 5 s", "[controller][escape]") {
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
            CHECK(r.settle_s <= 5.0);
            CHECK(r.final_deg < 0.5);
            worst = std::max(worst, r.settle_s);
        }
    }
    std::printf("escape: slowest %.3f s\n", worst);
}

// ---------------------------------------------------------------- the residue
TEST_CASE("the quantiser's residue: the sent increments sum to the limited ones within one quantum",
          "[controller][limits][residue]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    const double qu = c.params().increment_quantum;
    const VecJ dqm = c.max_increment(), ddqm = c.max_increment_change();
    const VecJ mid = (c.soft_min() + c.soft_max()) * 0.5;
    const unsigned seed = 31337u;
    std::printf("residue seed %u\n", seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0), u01(0.0, 1.0);
    VecJ q = mid, dq_prev = VecJ::Zero(), residue = VecJ::Zero();
    VecJ sum_sent = VecJ::Zero(), sum_limited = VecJ::Zero(), worst = VecJ::Zero(), excursion = VecJ::Zero();
    long rounded_outward = 0, speed_scaled = 0, accel_limited = 0, slow = 0, box_clamped = 0;
    VecJ des = VecJ::Zero();
    int hold = 0;
    for (int n = 0; n < 20000; ++n) {
        // desired increments of every size, 1e-7 to 3 times the speed limit
        // (log-uniform), each held for 1 to 60 cycles (so that the joints speed
        // up, brake and reverse at the acceleration limit), toward mid-range
        // where a joint is more than 0.1 rad off it, so that the braking bounds
        // stay out of it
        if (hold-- <= 0) {
            hold = static_cast<int>(1 + 59 * u01(rng));
            for (int i = 0; i < kJoints; ++i) {
                des[i] = std::pow(10.0, -7.0 + 7.5 * u01(rng)) * dqm[i] * u(rng);
                if (std::abs(q[i] - mid[i]) > 0.1) des[i] = -std::copysign(std::abs(des[i]), q[i] - mid[i]);
            }
        }
        std::uint16_t f = 0;
        const VecJ r_in = residue;
        VecJ limited;
        const VecJ dq = c.limit(q, dq_prev, des, f, nullptr, &residue, &limited);
        if (f & kFlagSpeedScaled) ++speed_scaled;
        if (f & kFlagAccelLimited) ++accel_limited;
        if (f & kFlagPositionLimited) ++box_clamped;  // (the per-joint clamp; rounding at the box's edges)
        for (int i = 0; i < kJoints; ++i) {
            const double k = dq[i] / qu;
            REQUIRE(std::abs(k - std::round(k)) < 1e-6);  // whole quanta
            REQUIRE(std::abs(dq[i]) <= dqm[i]);
            REQUIRE(std::abs(dq[i] - dq_prev[i]) <= ddqm[i]);
            REQUIRE(q[i] + dq[i] <= c.soft_max()[i]);
            REQUIRE(q[i] + dq[i] >= c.soft_min()[i]);
            REQUIRE(std::abs(residue[i]) < qu);
            REQUIRE(std::abs(limited[i] + r_in[i] - dq[i] - residue[i]) < 1e-12 * qu + 1e-18);
            // not toward zero: the residue pushed beyond a bound, rounded inward the other way
            if (dq[i] != std::trunc((limited[i] + r_in[i]) / qu) * qu) ++rounded_outward;
            if (limited[i] != 0.0 && std::abs(limited[i]) < qu) ++slow;
            sum_sent[i] += dq[i];
            sum_limited[i] += limited[i];
            worst[i] = std::max(worst[i], std::abs(sum_sent[i] - sum_limited[i]));
            excursion[i] = std::max(excursion[i], std::abs(q[i] - mid[i]));
            REQUIRE(std::abs(sum_sent[i] - sum_limited[i]) <= qu * (1.0 + 1e-6));
        }
        q += dq;
        dq_prev = dq;
    }
    std::printf(
        "residue: 20000 steps, |sum sent - sum limited| max %.3g quanta, %ld speed-scaled, %ld accel-limited, "
        "%ld box-clamped, %ld joint-steps slower than 1 quantum, %ld rounded away from trunc, max |q - mid| %.3f rad\n",
        worst.maxCoeff() / qu, speed_scaled, accel_limited, box_clamped, slow, rounded_outward, excursion.maxCoeff());
    CHECK(speed_scaled > 1000);  // the limits were active
    CHECK(accel_limited > 1000);
    CHECK(slow > 1000);
    // fed back from zero, the residue has the sign of the motion that left it,
    // and truncation toward zero never leaves the box: the sent increment is
    // trunc(limited + residue_in) throughout
    CHECK(rounded_outward == 0);
}

TEST_CASE("the quantiser's residue keeps every bound at the soft limits", "[controller][limits][residue]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    const double qu = c.params().increment_quantum;
    const VecJ dqm = c.max_increment(), ddqm = c.max_increment_change();
    const unsigned seed = 4711u;
    std::printf("residue at the limits seed %u\n", seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0), u01(0.0, 1.0);
    long limited_steps = 0, rounded_inward = 0;
    for (int episode = 0; episode < 200; ++episode) {
        // from rest anywhere, driven toward a random side at up to 3x the speed
        // limit, so that the braking bounds bind and the joints stop at their limits
        // every fifth cycle an arbitrary residue_in in (-quantum, quantum) (not
        // one a previous step left: the input is not trusted)
        VecJ q = random_q_soft(c, rng), dq_prev = VecJ::Zero(), residue = VecJ::Zero(), dir;
        for (int i = 0; i < kJoints; ++i) dir[i] = u(rng) < 0.0 ? -1.0 : 1.0;
        for (int n = 0; n < 400; ++n) {
            VecJ des;
            for (int i = 0; i < kJoints; ++i) des[i] = dir[i] * 3.0 * dqm[i] * u01(rng) + 0.5 * qu * u(rng);
            if (n % 5 == 4)
                for (int i = 0; i < kJoints; ++i) residue[i] = 0.999 * qu * u(rng);
            const VecJ r_in = residue;
            std::uint16_t f = 0;
            VecJ limited;
            const VecJ dq = c.limit(q, dq_prev, des, f, nullptr, &residue, &limited);
            if (f & kFlagPositionLimited) ++limited_steps;
            for (int i = 0; i < kJoints; ++i) {
                if (dq[i] != std::trunc((limited[i] + r_in[i]) / qu) * qu) ++rounded_inward;
                const double k = dq[i] / qu;
                REQUIRE(std::abs(k - std::round(k)) < 1e-6);
                REQUIRE(std::abs(dq[i]) <= dqm[i]);
                REQUIRE(std::abs(dq[i] - dq_prev[i]) <= ddqm[i]);
                REQUIRE(q[i] + dq[i] <= c.soft_max()[i]);
                REQUIRE(q[i] + dq[i] >= c.soft_min()[i]);
                REQUIRE(std::abs(residue[i]) < qu);
            }
            q += dq;
            dq_prev = dq;
        }
    }
    std::printf(
        "residue at the limits: %ld position-limited steps, %ld increments rounded away from trunc into the box\n",
        limited_steps, rounded_inward);
    CHECK(limited_steps > 10000);
    CHECK(rounded_inward > 0);  // the arbitrary residues did reach across the box's edges
}

TEST_CASE("a motion slower than one quantum per cycle still moves", "[controller][limits][residue]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    const double qu = c.params().increment_quantum;
    VecJ q = (c.soft_min() + c.soft_max()) * 0.5, dq_prev = VecJ::Zero(), residue = VecJ::Zero();
    const VecJ q0 = q;
    VecJ des;
    des << 0.3, -0.3, 0.07, -0.07, 0.999, -0.5;
    des *= qu;  // every joint below one quantum per cycle
    for (int n = 0; n < 1000; ++n) {
        std::uint16_t f = 0;
        const VecJ dq = c.limit(q, dq_prev, des, f, nullptr, &residue);
        for (int i = 0; i < kJoints; ++i) REQUIRE(std::abs(dq[i]) <= qu);
        q += dq;
        dq_prev = dq;
    }
    for (int i = 0; i < kJoints; ++i) {
        CAPTURE(i);
        CHECK(std::abs((q[i] - q0[i]) - 1000.0 * des[i]) <= qu * (1.0 + 1e-9));
    }
    // without the residue (plain truncation toward zero) none of it moves
    q = q0;
    dq_prev = VecJ::Zero();
    for (int n = 0; n < 1000; ++n) {
        std::uint16_t f = 0;
        const VecJ dq = c.limit(q, dq_prev, des, f);
        q += dq;
        dq_prev = dq;
    }
    CHECK(q == q0);
}

TEST_CASE("step: the residue is carried, and any residue input is safe", "[controller][residue]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    const double qu = c.params().increment_quantum;
    VecJ q;
    q << 0.2, -1.3, 1.1, 0.5, 0.9, 0.4;
    Kinematics k;
    forward_kinematics(m, q, k);
    StepInput in;
    in.q = q;
    in.target.p = k.x + 1.5 * k.R.col(2);  // on the view axis: the law asks for (almost) nothing
    in.residue = VecJ::Constant(0.75 * qu);
    StepOutput out;
    c.step(in, out);
    for (int i = 0; i < kJoints; ++i) {
        CHECK(std::abs(out.residue[i]) < qu);
        // limited + residue_in = dq + residue_out, with |limited| tiny here
        CHECK(std::abs(out.dq[i] + out.residue[i] - 0.75 * qu) < 0.01 * qu);
    }
    // a non-finite residue is invalid input: the step decelerates (here from rest:
    // it stays at rest), the residue is dropped
    in.residue[3] = std::nan("");
    in.residue[4] = std::numeric_limits<double>::infinity();
    c.step(in, out);
    CHECK((out.flags & kFlagInputInvalid) != 0);
    CHECK(out.dq == VecJ::Zero());
    CHECK(out.residue == VecJ::Zero());
    // the stop paths return no residue
    in.target.p = Vec3(std::nan(""), 0, 0);
    c.step(in, out);
    CHECK((out.flags & kFlagInputInvalid) != 0);
    CHECK(out.residue == VecJ::Zero());
    in.target.p = k.x + 1.5 * k.R.col(2);
    // a residue beyond one quantum (not from a previous step) is clamped: every bound holds
    in.residue = VecJ::Constant(1.0);
    c.step(in, out);
    for (int i = 0; i < kJoints; ++i) {
        CHECK(std::abs(out.dq[i]) <= c.max_increment_change()[i]);
        CHECK(std::abs(out.residue[i]) < qu);
    }
}

TEST_CASE(
    "step and limit validate dq_prev: outside the speed box, huge or non-finite is flagged and stays in the bounds",
    "[controller][limits][input]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    const VecJ dqm = c.max_increment(), ddqm = c.max_increment_change();
    VecJ q;
    q << 0.2, -1.3, 1.1, 0.5, 0.9, 0.4;
    Kinematics k;
    forward_kinematics(m, q, k);
    const double inf = std::numeric_limits<double>::infinity();
    // each value in joint 2 (the others at rest), as step()'s and limit()'s dq_prev
    const double bad[] = {1e20, -1e20, 1.5 * dqm[2], -1.01 * dqm[2], std::nan(""), inf, -inf, 1e308};
    for (const double b : bad) {
        CAPTURE(b);
        VecJ dp = VecJ::Zero();
        dp[2] = b;
        // the value a drive can have had: clamped into the box, NaN as 0
        const double clamped = std::isnan(b) ? 0.0 : std::max(-dqm[2], std::min(dqm[2], b));
        StepInput in;
        in.q = q;
        in.dq_prev = dp;
        in.target.p = k.x + 2.0 * k.R.col(0);  // 90 deg off: the law asks for full speed
        StepOutput out;
        c.step(in, out);
        CHECK((out.flags & kFlagInputInvalid) != 0);
        REQUIRE(out.dq.allFinite());
        CHECK(out.residue == VecJ::Zero());
        for (int i = 0; i < kJoints; ++i) CHECK(std::abs(out.dq[i]) <= dqm[i]);
        CHECK(std::abs(out.dq[2] - clamped) <= ddqm[2]);
        // it decelerates: joint 2 no faster than it was, the others stay at rest
        CHECK(std::abs(out.dq[2]) <= std::abs(clamped));
        for (int i = 0; i < kJoints; ++i)
            if (i != 2) CHECK(out.dq[i] == 0.0);
        // limit() alone, with a desired increment at full speed
        std::uint16_t flags = 0;
        VecJ res = VecJ::Constant(1e-7), lim;
        const VecJ dq = c.limit(q, dp, dqm, flags, nullptr, &res, &lim);
        CHECK((flags & kFlagInputInvalid) != 0);
        REQUIRE(dq.allFinite());
        CHECK(res == VecJ::Zero());
        for (int i = 0; i < kJoints; ++i) CHECK(std::abs(dq[i]) <= dqm[i]);
        CHECK(std::abs(dq[2]) <= std::abs(clamped));
    }
    // at the edge of the box (what a step at full speed sends): valid
    VecJ dp = VecJ::Zero();
    dp[2] = dqm[2];
    std::uint16_t flags = 0;
    c.limit(q, dp, dp, flags);
    CHECK((flags & kFlagInputInvalid) == 0);
}

TEST_CASE("limit: a non-finite desired increment decelerates, it does not accelerate", "[controller][limits][input]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    const VecJ ddqm = c.max_increment_change();
    VecJ q;
    q << 0.2, -1.3, 1.1, 0.5, 0.9, 0.4;
    const VecJ dp = 2.0 * ddqm;  // moving, slowly, in +
    const double inf = std::numeric_limits<double>::infinity();
    for (const double bad : {std::nan(""), inf, -inf}) {
        for (int j = 0; j < kJoints; ++j) {
            CAPTURE(bad, j);
            VecJ des = dp;
            des[j] = bad;
            std::uint16_t flags = 0;
            VecJ res = VecJ::Zero();
            const VecJ dq = c.limit(q, dp, des, flags, nullptr, &res);
            CHECK((flags & kFlagInputInvalid) != 0);
            REQUIRE(dq.allFinite());
            // every joint slows down (by at most a_max T^2), none speeds up
            for (int i = 0; i < kJoints; ++i) {
                CHECK(dq[i] < dp[i]);
                CHECK(dq[i] >= 0.0);
                CHECK(dp[i] - dq[i] <= ddqm[i]);
            }
        }
    }
    // a finite desired increment is not flagged
    std::uint16_t flags = 0;
    c.limit(q, dp, dp, flags);
    CHECK((flags & kFlagInputInvalid) == 0);
}

TEST_CASE("limit and step: a desired increment so large that its speed ratio overflows decelerates",
          "[controller][limits][input]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    const VecJ ddqm = c.max_increment_change();
    VecJ q;
    q << 0.2, -1.3, 1.1, 0.5, 0.9, 0.4;
    const VecJ dp = 2.0 * ddqm;
    for (const double huge : {1e307, -1e307, 1.7e308}) {
        CAPTURE(huge);
        std::uint16_t flags = 0;
        const VecJ dq = c.limit(q, dp, VecJ::Constant(huge), flags);
        CHECK((flags & kFlagInputInvalid) != 0);
        REQUIRE(dq.allFinite());
        for (int i = 0; i < kJoints; ++i) {
            CHECK(dq[i] < dp[i]);  // slower, never faster
            CHECK(dq[i] >= 0.0);
        }
    }
    // a non-finite residue given to limit(): invalid, decelerates, residue out 0
    std::uint16_t flags = 0;
    VecJ res = VecJ::Constant(std::nan(""));
    const VecJ dq = c.limit(q, dp, dp, flags, nullptr, &res);
    CHECK((flags & kFlagInputInvalid) != 0);
    CHECK(res == VecJ::Zero());
    for (int i = 0; i < kJoints; ++i) CHECK(dq[i] < dp[i]);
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
