#include "camtrack/kinematics.hpp"

#include "camtrack/fastmath.hpp"

namespace camtrack {

void forward_kinematics(const RobotModel& m, const VecJ& q, Kinematics& k) {
    Mat3 R = Mat3::Identity();
    Vec3 x = Vec3::Zero();
    for (int i = 0; i < kJoints; ++i) {
        x.noalias() += R * m.t[i];
        if (m.has_rot[i]) R = R * m.Rfix[i];
        const SinCos sc = fast_sincos(m.sign[i] * q[i]);
        const int a = m.axis[i];
        const int u = (a + 1) % 3;
        const int v = (a + 2) % 3;
        const Vec3 cu = R.col(u);
        const Vec3 cv = R.col(v);
        R.col(u) = sc.c * cu + sc.s * cv;
        R.col(v) = sc.c * cv - sc.s * cu;
        k.z[i] = m.sign[i] * R.col(a);
        k.o[i] = x;
    }
    k.x = x + R * m.tool.t;
    k.R = R * m.tool.R;
}

Mat6 jacobian(const Kinematics& k) {
    Mat6 J;
    for (int i = 0; i < kJoints; ++i) {
        J.block<3, 1>(0, i) = k.z[i].cross(k.x - k.o[i]);
        J.block<3, 1>(3, i) = k.z[i];
    }
    return J;
}

Eigen::Matrix<double, 4, 4> camera_transform(const RobotModel& m, const VecJ& q) {
    Kinematics k;
    forward_kinematics(m, q, k);
    Eigen::Matrix<double, 4, 4> T = Eigen::Matrix<double, 4, 4>::Identity();
    T.block<3, 3>(0, 0) = k.R;
    T.block<3, 1>(0, 3) = k.x;
    return T;
}

}  // namespace camtrack
