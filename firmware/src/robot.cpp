#include "camtrack/robot.hpp"

#include <Eigen/LU>  // determinant
#include <cmath>

namespace camtrack {

const char* to_string(ModelError e) {
    switch (e) {
        case ModelError::Ok: return "ok";
        case ModelError::ZeroAxis: return "joint axis has zero length";
        case ModelError::BadLimits: return "position limits invalid (need finite lower < upper)";
        case ModelError::BadSpeedLimit: return "speed limit must be finite and > 0";
        case ModelError::BadAccelLimit: return "acceleration limit must be finite and > 0";
        case ModelError::BadTransform: return "transform not finite or rotation not orthonormal";
    }
    return "unknown";
}

Mat3 rot_rpy(double roll, double pitch, double yaw) {
    const double cr = std::cos(roll), sr = std::sin(roll);
    const double cp = std::cos(pitch), sp = std::sin(pitch);
    const double cy = std::cos(yaw), sy = std::sin(yaw);
    Mat3 R;
    R << cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, sy * cp, sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr, -sp, cp * sr, cp * cr;
    return R;
}

namespace {

bool finite_pose(const Pose& p) {
    if (!p.R.allFinite() || !p.t.allFinite()) return false;
    return (p.R.transpose() * p.R - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-9 && p.R.determinant() > 0.0;
}

/// A rotation A with A * e_z = a (a unit).
Mat3 rotation_z_to(const Vec3& a) {
    // Rodrigues about e_z x a; for a ~ -e_z turn about x.
    const Vec3 ez = Vec3::UnitZ();
    const Vec3 v = ez.cross(a);
    const double c = ez.dot(a);
    if (c < -1.0 + 1e-12) {
        Mat3 A;
        A << 1, 0, 0, 0, -1, 0, 0, 0, -1;
        return A;
    }
    Mat3 S;
    S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
    return Mat3::Identity() + S + S * S * (1.0 / (1.0 + c));
}

bool is_identity(const Mat3& R) { return (R - Mat3::Identity()).cwiseAbs().maxCoeff() == 0.0; }

}  // namespace

ModelError build_model(const RobotSpec& spec, RobotModel& out, int* bad_joint) {
    auto fail = [&](ModelError e, int j) {
        if (bad_joint) *bad_joint = j;
        return e;
    };
    if (!finite_pose(spec.base)) return fail(ModelError::BadTransform, -1);
    if (!finite_pose(spec.flange)) return fail(ModelError::BadTransform, -1);
    if (!finite_pose(spec.camera)) return fail(ModelError::BadTransform, -1);

    RobotModel m;
    // `pending` is the rotation still to be applied at the start of the next
    // joint's fixed transform (the inverse of a folded axis alignment).
    Mat3 pending = Mat3::Identity();
    for (int i = 0; i < kJoints; ++i) {
        const JointSpec& j = spec.joints[i];
        if (!j.xyz.allFinite() || !j.rpy.allFinite() || !j.axis.allFinite()) return fail(ModelError::BadTransform, i);
        const double n = j.axis.norm();
        if (!(n > 1e-9)) return fail(ModelError::ZeroAxis, i);
        if (!std::isfinite(j.lower) || !std::isfinite(j.upper) || !(j.lower < j.upper))
            return fail(ModelError::BadLimits, i);
        if (!std::isfinite(j.velocity) || !(j.velocity > 0.0)) return fail(ModelError::BadSpeedLimit, i);
        if (!std::isfinite(j.acceleration) || !(j.acceleration > 0.0)) return fail(ModelError::BadAccelLimit, i);

        Vec3 a = j.axis / n;
        Mat3 pre = pending;
        Vec3 t = j.xyz;
        Mat3 Rf = rot_rpy(j.rpy.x(), j.rpy.y(), j.rpy.z());
        if (i == 0) {
            // fold the base offset into joint 1
            t = spec.base.t + spec.base.R * t;
            pre = spec.base.R;
        }
        // translation in the previous joint frame, rotation after it
        m.t[i] = (i == 0) ? t : Vec3(pending * t);
        Mat3 R = pre * Rf;
        // axis: a coordinate axis stays as is; any other direction is aligned
        // with z by a fixed rotation A that is undone at the next joint.
        int k = -1;
        double sgn = 1.0;
        for (int c = 0; c < 3; ++c) {
            if (std::abs(std::abs(a[c]) - 1.0) < 1e-12) {
                k = c;
                sgn = a[c] > 0 ? 1.0 : -1.0;
            }
        }
        if (k >= 0) {
            pending = Mat3::Identity();
        } else {
            const Mat3 A = rotation_z_to(a);
            R = R * A;
            pending = A.transpose();
            k = 2;
            sgn = 1.0;
        }
        m.Rfix[i] = R;
        m.has_rot[i] = !is_identity(R);
        m.axis[i] = static_cast<std::uint8_t>(k);
        m.sign[i] = sgn;
        m.limits.q_min[i] = j.lower;
        m.limits.q_max[i] = j.upper;
        m.limits.v_max[i] = j.velocity;
        m.limits.a_max[i] = j.acceleration;
        m.limits.j_max[i] = j.jerk;
    }
    // last joint frame -> camera
    m.tool.R = pending * spec.flange.R * spec.camera.R;
    m.tool.t = pending * (spec.flange.t + spec.flange.R * spec.camera.t);
    out = m;
    if (bad_joint) *bad_joint = -1;
    return ModelError::Ok;
}

RobotSpec kr16_spec() {
    RobotSpec s;
    struct Row {
        double x, y, z, ax, ay, az, lo, hi, v;
    };
    // ros-industrial kuka_experimental, kuka_kr16_support/urdf/kr16_2.urdf, its
    // limits to every digit it gives (rounded, they were up to 4e-5 rad beyond it)
    const Row rows[kJoints] = {
        {0.0, 0.0, 0.675, 0, 0, -1, -3.22885911619, 3.22885911619, 2.72271363311},    // A1
        {0.26, 0.0, 0.0, 0, 1, 0, -2.70526034059, 0.610865238198, 2.72271363311},     // A2
        {0.68, 0.0, 0.0, 0, 1, 0, -2.26892802759, 2.68780704807, 2.72271363311},      // A3
        {0.67, 0.0, -0.035, -1, 0, 0, -6.10865238198, 6.10865238198, 5.75958653158},  // A4
        {0.0, 0.0, 0.0, 0, 1, 0, -2.26892802759, 2.26892802759, 5.75958653158},       // A5
        {0.0, 0.0, 0.0, -1, 0, 0, -6.10865238198, 6.10865238198, 10.7337748998},      // A6
    };
    for (int i = 0; i < kJoints; ++i) {
        const Row& r = rows[i];
        s.joints[i].xyz = Vec3(r.x, r.y, r.z);
        s.joints[i].rpy = Vec3::Zero();
        s.joints[i].axis = Vec3(r.ax, r.ay, r.az);
        s.joints[i].lower = r.lo;
        s.joints[i].upper = r.hi;
        s.joints[i].velocity = r.v;
        s.joints[i].acceleration = 2.0 * r.v;
    }
    // joint_a6-tool0: xyz (0.158, 0, 0), rpy (0, pi/2, 0)
    s.flange.t = Vec3(0.158, 0.0, 0.0);
    s.flange.R = rot_rpy(0.0, kPi / 2.0, 0.0);
    // camera: 0.10 m along tool0 z, view direction = tool0 z
    s.camera.t = Vec3(0.0, 0.0, 0.10);
    s.camera.R = Mat3::Identity();
    return s;
}

}  // namespace camtrack
