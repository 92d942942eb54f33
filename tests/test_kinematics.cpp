// Forward kinematics and the geometric Jacobian.
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>

#include "camtrack/kinematics.hpp"

using namespace camtrack;

namespace {

VecJ qv(double a, double b, double c, double d, double e, double f) { return (VecJ() << a, b, c, d, e, f).finished(); }

RobotModel kr16() {
    RobotModel m;
    REQUIRE(build_model(kr16_spec(), m) == ModelError::Ok);
    return m;
}

// Reference: the plain URDF product of 4x4 transforms, written independently of
// the folded model (Eigen AngleAxis for every rotation).
Eigen::Matrix4d reference_fk(const RobotSpec& s, const VecJ& q) {
    auto tf = [](const Mat3& R, const Vec3& t) {
        Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
        T.block<3, 3>(0, 0) = R;
        T.block<3, 1>(0, 3) = t;
        return T;
    };
    auto rpy = [](const Vec3& r) {
        return Mat3(Eigen::AngleAxisd(r.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(r.y(), Vec3::UnitY()) *
                    Eigen::AngleAxisd(r.x(), Vec3::UnitX()));
    };
    Eigen::Matrix4d T = tf(s.base.R, s.base.t);
    for (int i = 0; i < kJoints; ++i) {
        const JointSpec& j = s.joints[i];
        T = T * tf(rpy(j.rpy), j.xyz) * tf(Mat3(Eigen::AngleAxisd(q[i], j.axis.normalized())), Vec3::Zero());
    }
    return T * tf(s.flange.R, s.flange.t) * tf(s.camera.R, s.camera.t);
}

}  // namespace

TEST_CASE("KR16 FK matches hand-derived poses", "[kinematics]") {
    const RobotModel m = kr16();
    const double h = kPi / 2;
    struct Case {
        VecJ q;
        Vec3 x;   // lens position, derived by hand from the URDF numbers
        Vec3 e3;  // view direction
    };
    // zero pose: arm stretched along +x; tool0 at (0.26+0.68+0.67+0.158, 0, 0.675-0.035),
    // tool0 z = Ry(pi/2) e_z = +x, lens 0.10 further along it.
    const Case cases[] = {
        {qv(0, 0, 0, 0, 0, 0), Vec3(1.868, 0, 0.64), Vec3(1, 0, 0)},
        // A1 about -z by +90 deg turns the arm to -y
        {qv(h, 0, 0, 0, 0, 0), Vec3(0, -1.868, 0.64), Vec3(0, -1, 0)},
        // A2 about +y by -90 deg raises the arm: the rest (1.608, 0, -0.035) becomes (0.035, 0, 1.608)
        {qv(0, -h, 0, 0, 0, 0), Vec3(0.295, 0, 2.283), Vec3(0, 0, 1)},
        // A5 +90 deg about y: the 0.258 m tool part points down from the wrist centre (1.61, 0, 0.64)
        {qv(0, 0, 0, 0, h, 0), Vec3(1.61, 0, 0.382), Vec3(0, 0, -1)},
        // A4 +90 deg about -x, then A5 +90: the tool points along -y
        {qv(0, 0, 0, h, h, 0), Vec3(1.61, -0.258, 0.64), Vec3(0, -1, 0)},
        // A6 is a pure roll about the view axis: position and view unchanged
        {qv(0, 0, 0, 0, 0, 1.0), Vec3(1.868, 0, 0.64), Vec3(1, 0, 0)},
    };
    for (const Case& c : cases) {
        Kinematics k;
        forward_kinematics(m, c.q, k);
        CAPTURE(c.q.transpose().eval()(0), c.q(1), c.q(3), c.q(4), c.q(5));
        CHECK((k.x - c.x).norm() < 1e-12);
        CHECK((k.R.col(2) - c.e3).norm() < 1e-12);
        CHECK((k.R.transpose() * k.R - Mat3::Identity()).norm() < 1e-12);
    }
    // full orientation at the zero pose: camera frame = Ry(pi/2)
    Kinematics k;
    forward_kinematics(m, VecJ::Zero(), k);
    Mat3 Rexp;
    Rexp << 0, 0, 1, 0, 1, 0, -1, 0, 0;
    CHECK((k.R - Rexp).norm() < 1e-12);
}

TEST_CASE("FK of folded models equals the plain URDF product", "[kinematics]") {
    const unsigned seed = 7u;
    std::printf("random chain seed %u\n", seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int trial = 0; trial < 50; ++trial) {
        RobotSpec s = kr16_spec();
        s.base.R = Mat3(Eigen::AngleAxisd(u(rng) * 3, Vec3(u(rng), u(rng), u(rng)).normalized()));
        s.base.t = Vec3(u(rng), u(rng), u(rng));
        for (int i = 0; i < kJoints; ++i) {
            s.joints[i].xyz = Vec3(u(rng), u(rng), u(rng)) * 0.5;
            s.joints[i].rpy = (trial % 3 == 0) ? Vec3(Vec3::Zero()) : Vec3(Vec3(u(rng), u(rng), u(rng)) * 3.0);
            // a mix of coordinate axes (both signs) and general directions
            const int kind = static_cast<int>((u(rng) + 1.0) * 4.0);
            if (kind < 6) {
                s.joints[i].axis = Vec3::Zero();
                s.joints[i].axis[kind % 3] = kind < 3 ? 1.0 : -1.0;
            } else {
                s.joints[i].axis = Vec3(u(rng), u(rng), u(rng)) * 2.0;  // not normalised on purpose
            }
        }
        s.flange.R = Mat3(Eigen::AngleAxisd(u(rng) * 3, Vec3(u(rng), u(rng), u(rng)).normalized()));
        s.flange.t = Vec3(u(rng), u(rng), u(rng)) * 0.3;
        s.camera.R = Mat3(Eigen::AngleAxisd(u(rng) * 3, Vec3(u(rng), u(rng), u(rng)).normalized()));
        s.camera.t = Vec3(u(rng), u(rng), u(rng)) * 0.2;
        RobotModel m;
        REQUIRE(build_model(s, m) == ModelError::Ok);
        for (int n = 0; n < 20; ++n) {
            VecJ q;
            for (int i = 0; i < kJoints; ++i) q[i] = u(rng) * 3.0;
            const Eigen::Matrix4d T = camera_transform(m, q);
            const Eigen::Matrix4d Tr = reference_fk(s, q);
            REQUIRE((T - Tr).cwiseAbs().maxCoeff() < 1e-12);
        }
    }
}

TEST_CASE("Jacobian equals finite differences of FK", "[kinematics]") {
    const RobotModel m = kr16();
    const unsigned seed = 11u;
    std::printf("jacobian seed %u\n", seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int n = 0; n < 200; ++n) {
        VecJ q;
        for (int i = 0; i < kJoints; ++i) q[i] = m.limits.q_min[i] + u(rng) * (m.limits.q_max[i] - m.limits.q_min[i]);
        Kinematics k;
        forward_kinematics(m, q, k);
        const Mat6 J = jacobian(k);
        const double hh = 1e-6;
        for (int i = 0; i < kJoints; ++i) {
            Kinematics kp, km;
            VecJ qp = q, qm = q;
            qp[i] += hh;
            qm[i] -= hh;
            forward_kinematics(m, qp, kp);
            forward_kinematics(m, qm, km);
            const Vec3 v = (kp.x - km.x) / (2 * hh);
            // angular velocity from dR R^T (skew-symmetric)
            const Mat3 W = (kp.R - km.R) / (2 * hh) * k.R.transpose();
            const Vec3 w(W(2, 1), W(0, 2), W(1, 0));
            REQUIRE((J.block<3, 1>(0, i) - v).norm() < 1e-7);
            REQUIRE((J.block<3, 1>(3, i) - w).norm() < 1e-7);
        }
    }
}

TEST_CASE("bad robot specs are refused with the joint named", "[kinematics]") {
    RobotModel m;
    int bad = -2;
    RobotSpec s = kr16_spec();
    s.joints[2].axis = Vec3::Zero();
    CHECK(build_model(s, m, &bad) == ModelError::ZeroAxis);
    CHECK(bad == 2);
    s = kr16_spec();
    s.joints[4].lower = 1.0;
    s.joints[4].upper = -1.0;
    CHECK(build_model(s, m, &bad) == ModelError::BadLimits);
    CHECK(bad == 4);
    s = kr16_spec();
    s.joints[0].velocity = 0.0;
    CHECK(build_model(s, m, &bad) == ModelError::BadSpeedLimit);
    s = kr16_spec();
    s.joints[5].acceleration = std::nan("");
    CHECK(build_model(s, m, &bad) == ModelError::BadAccelLimit);
    s = kr16_spec();
    s.camera.R(0, 0) = 2.0;
    CHECK(build_model(s, m, &bad) == ModelError::BadTransform);
    CHECK(bad == -1);
}
