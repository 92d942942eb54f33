// The camera task: Psi, J_t, P against finite differences; the scaled form of
// section VII; Proposition 1 (section VI).
#include <catch2/catch.hpp>

#include <Eigen/SVD>
#include <cmath>
#include <cstdio>
#include <random>

#include "camtrack/controller.hpp"

using namespace camtrack;

namespace {

RobotModel kr16() {
    RobotModel m;
    REQUIRE(build_model(kr16_spec(), m) == ModelError::Ok);
    return m;
}

VecJ random_q(const RobotModel& m, std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(0.05, 0.95);
    VecJ q;
    for (int i = 0; i < kJoints; ++i) q[i] = m.limits.q_min[i] + u(rng) * (m.limits.q_max[i] - m.limits.q_min[i]);
    return q;
}

Vec3 random_dir(std::mt19937_64& rng) {
    std::normal_distribution<double> g;
    return Vec3(g(rng), g(rng), g(rng)).normalized();
}

TaskEval eval(TaskKind kind, const RobotModel& m, const VecJ& q, const Target& t) {
    Kinematics k;
    forward_kinematics(m, q, k);
    TaskEval e;
    evaluate_task(kind, k, t, TaskGeometry{}, e);
    return e;
}

double sigma_ratio(const Mat2J& Jt) {
    Eigen::JacobiSVD<Mat2J> svd(Jt);
    return svd.singularValues()(1) / svd.singularValues()(0);
}

}  // namespace

TEST_CASE("J_t and P equal finite differences of Psi in q and p, for every task kind", "[task]") {
    const RobotModel m = kr16();
    const unsigned seed = 3u;
    std::printf("task finite-difference seed %u\n", seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> dist(0.5, 3.0);
    const TaskKind kinds[] = {TaskKind::StereographicUnscaled, TaskKind::Perspective, TaskKind::Euler,
                              TaskKind::Orthographic, TaskKind::InertialStereographic};
    int checked = 0;
    for (int n = 0; n < 300; ++n) {
        const VecJ q = random_q(m, rng);
        Kinematics k;
        forward_kinematics(m, q, k);
        Target t;
        t.p = k.x + dist(rng) * random_dir(rng);
        t.v = random_dir(rng) * 0.7;
        for (TaskKind kind : kinds) {
            const TaskEval e = eval(kind, m, q, t);
            if (!e.defined || std::abs(e.psi[0]) > 20 || std::abs(e.psi[1]) > 20) continue;
            // Euler: skip states near the +-pi wrap of the angle difference
            if (kind == TaskKind::Euler && std::abs(e.psi[0]) > 3.0) continue;
            const double h = 1e-6;
            for (int i = 0; i < kJoints; ++i) {
                VecJ qp = q, qm = q;
                qp[i] += h;
                qm[i] -= h;
                const TaskEval ep = eval(kind, m, qp, t), em = eval(kind, m, qm, t);
                REQUIRE(ep.defined);
                REQUIRE(em.defined);
                const Vec2 fd = (ep.psi - em.psi) / (2 * h);
                CAPTURE(to_string(kind), i);
                REQUIRE((e.Jt.col(i) - fd).norm() < 1e-6 * (1.0 + fd.norm()));
            }
            // P = dPsi/dp * p'
            Target tp = t, tm = t;
            tp.p += 1e-6 * t.v;
            tm.p -= 1e-6 * t.v;
            const Vec2 fdp = (eval(kind, m, q, tp).psi - eval(kind, m, q, tm).psi) / 2e-6;
            CAPTURE(to_string(kind));
            REQUIRE((e.P - fdp).norm() < 1e-6 * (1.0 + fdp.norm()));
            ++checked;
        }
    }
    CHECK(checked > 1000);
}

TEST_CASE("|Psi| = 2 tan(phi/2) for the view error phi", "[task]") {
    const RobotModel m = kr16();
    std::mt19937_64 rng(5u);
    std::printf("psi-norm seed 5\n");
    for (int n = 0; n < 2000; ++n) {
        const VecJ q = random_q(m, rng);
        Kinematics k;
        forward_kinematics(m, q, k);
        Target t;
        t.p = k.x + 1.7 * random_dir(rng);
        const double phi = view_error(k, t);
        if (phi > 3.0) continue;
        const TaskEval e = eval(TaskKind::StereographicUnscaled, m, q, t);
        REQUIRE(e.defined);
        REQUIRE(e.psi.norm() == Approx(2.0 * std::tan(phi / 2.0)).epsilon(1e-10));
        // and through acos as the paper writes the error
        REQUIRE(phi == Approx(std::acos(k.R.col(2).dot((t.p - k.x).normalized()))).margin(1e-7));
    }
}

TEST_CASE("the scaled form equals the unscaled one and stays finite at y3 = -1", "[task][scaled]") {
    const RobotModel m = kr16();
    std::mt19937_64 rng(9u);
    std::printf("scaled-form seed 9\n");
    for (int n = 0; n < 2000; ++n) {
        const VecJ q = random_q(m, rng);
        Kinematics k;
        forward_kinematics(m, q, k);
        Target t;
        t.p = k.x + 2.0 * random_dir(rng);
        t.v = random_dir(rng) * 0.5;
        const TaskEval s = eval(TaskKind::Stereographic, m, q, t);
        const TaskEval u = eval(TaskKind::StereographicUnscaled, m, q, t);
        REQUIRE(s.defined);
        if (!u.defined) continue;
        const double c = 2.0 / (s.y.z() + 1.0);  // Psi = c Psi~, J_t = c J~, P = c P~
        REQUIRE((c * s.psi - u.psi).norm() <= 1e-9 * u.psi.norm() + 1e-15);
        REQUIRE((c * s.Jt - u.Jt).norm() <= 1e-9 * u.Jt.norm());
        REQUIRE((c * s.P - u.P).norm() <= 1e-9 * u.P.norm() + 1e-15);
    }
    // Approach the projection point: y3 -> -1 and y3 = -1 exactly.
    VecJ q;
    q << 0.3, -1.2, 0.9, 0.4, 0.8, 0.2;
    Kinematics k;
    forward_kinematics(m, q, k);
    const Vec3 back = -k.R.col(2);
    for (int e = 1; e <= 17; ++e) {
        const double ang = (e == 17) ? 0.0 : std::pow(10.0, -e);
        Target t;
        // rotate "behind" by ang about the camera's x axis
        t.p = k.x + 1.5 * (std::cos(ang) * back + std::sin(ang) * k.R.col(1));
        const TaskEval s = eval(TaskKind::Stereographic, m, q, t);
        CAPTURE(e);
        REQUIRE(s.defined);
        REQUIRE(s.Jt.allFinite());
        REQUIRE(s.psi.allFinite());
        REQUIRE(s.Jt.norm() < 10.0);
        const double er = TaskGeometry{}.escape_rho;
        if (std::abs(std::sin(ang) - kEscapeExactRho) < 0.5 * kEscapeExactRho) {
            // at the threshold itself either rule may apply (rounding)
        } else if (std::sin(ang) < kEscapeExactRho) {
            // the projection point (to rounding): the escape direction
            REQUIRE(s.psi.x() == er);
            REQUIRE(s.psi.y() == 0.0);
        } else {
            REQUIRE(s.psi.norm() <= 1.01 * std::sin(ang));
        }
        // behind the camera the law's task value escape_gain psi has unit length
        REQUIRE(std::abs(s.escape_gain * s.psi.norm() - 1.0) < 1e-9);
        REQUIRE(s.escaped == (std::sin(ang) < TaskGeometry{}.escape_rho));
    }
}

TEST_CASE("Proposition 1: the stretched elbow has one singular view point", "[task][prop1]") {
    const RobotModel m = kr16();
    VecJ q;
    q << 0.3, -1.2, -std::atan2(0.035, 0.67), 0.4, 0.8, 0.0;
    Kinematics k;
    forward_kinematics(m, q, k);
    const Mat6 J = jacobian(k);
    Eigen::JacobiSVD<Mat6> svd(J, Eigen::ComputeFullU);
    const auto sv = svd.singularValues();
    REQUIRE(sv(5) < 1e-12 * sv(0));  // rank 5
    REQUIRE(sv(4) > 1e-3 * sv(0));
    const Eigen::Matrix<double, 6, 1> nu = svd.matrixU().col(5);
    REQUIRE((nu.transpose() * J).norm() < 1e-10);
    const Vec3 nu1 = nu.head<3>(), nu2 = nu.tail<3>();
    REQUIRE(std::abs(nu1.normalized().dot(nu2.normalized())) < 1e-9);  // the proposition's condition
    const Vec3 ps = k.x + nu1.cross(nu2) / nu1.squaredNorm();          // eq. 26
    Target t;
    t.p = ps;
    const TaskEval e = eval(TaskKind::StereographicUnscaled, m, q, t);
    REQUIRE(e.defined);
    CHECK(sigma_ratio(e.Jt) < 1e-9);  // rank J_t = 1 at p_s
    const TaskEval es = eval(TaskKind::Stereographic, m, q, t);
    CHECK(sigma_ratio(es.Jt) < 1e-9);
    // rank 2 nearby
    std::mt19937_64 rng(13u);
    std::printf("prop1 neighbourhood seed 13\n");
    for (int n = 0; n < 100; ++n) {
        Target tn;
        tn.p = ps + 0.05 * random_dir(rng);
        CHECK(sigma_ratio(eval(TaskKind::StereographicUnscaled, m, q, tn).Jt) > 1e-4);
    }
    // the controller's output there is finite and within limits, from rest and moving
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    StepInput in;
    in.q = q;
    in.target = t;
    in.target.v = Vec3(0.2, -0.1, 0.05);
    StepOutput out;
    c.step(in, out);
    REQUIRE(out.dq.allFinite());
    CHECK((out.flags & kFlagDamped) != 0);
    const VecJ dqmax = c.max_increment();
    for (int n = 0; n < 50; ++n) {
        c.step(in, out);
        REQUIRE(out.dq.allFinite());
        REQUIRE(out.qdot.allFinite());
        for (int i = 0; i < kJoints; ++i) {
            REQUIRE(std::abs(out.dq[i]) <= dqmax[i]);
            REQUIRE(std::abs(out.dq[i] - in.dq_prev[i]) <= c.max_increment_change()[i]);
        }
        in.ddq_prev = out.dq - in.dq_prev;
        in.dq_prev = out.dq;
    }
}

TEST_CASE("Proposition 1 contrapositive: at the wrist singularity J_t keeps rank 2", "[task][prop1]") {
    const RobotModel m = kr16();
    VecJ q;
    q << -0.4, -1.0, 0.7, 0.5, 0.0, 0.3;  // q5 = 0: A4 and A6 aligned
    Kinematics k;
    forward_kinematics(m, q, k);
    const Mat6 J = jacobian(k);
    Eigen::JacobiSVD<Mat6> svd(J, Eigen::ComputeFullU);
    REQUIRE(svd.singularValues()(5) < 1e-12 * svd.singularValues()(0));
    const Eigen::Matrix<double, 6, 1> nu = svd.matrixU().col(5);
    const Vec3 nu1 = nu.head<3>(), nu2 = nu.tail<3>();
    REQUIRE(std::abs(nu1.normalized().dot(nu2.normalized())) > 0.1);  // not orthogonal
    std::mt19937_64 rng(17u);
    std::printf("wrist-singularity seed 17\n");
    std::uniform_real_distribution<double> dist(0.3, 5.0);
    double worst = 1.0;
    for (int n = 0; n < 20000; ++n) {
        Target t;
        t.p = k.x + dist(rng) * random_dir(rng);
        const TaskEval e = eval(TaskKind::Stereographic, m, q, t);
        REQUIRE(e.defined);
        worst = std::min(worst, sigma_ratio(e.Jt));
    }
    // the formula's point, although the condition fails
    Target t;
    t.p = k.x + nu1.cross(nu2) / nu1.squaredNorm();
    worst = std::min(worst, sigma_ratio(eval(TaskKind::Stereographic, m, q, t).Jt));
    CHECK(worst > 1e-3);
}
