// Internal to controller.cpp: the fast path's passes over the chain (the
// scaled stereographic task, Controller::step).  The step runs on pairs of
// doubles (pairs.hpp): lane 0 and lane 1 carry two vectors through the same
// rotations.  Per joint i the joint axis is the coordinate axis s_i e_a of its
// own frame (robot.hpp), so each pass is one rotation about a coordinate axis
// per joint (plus the fixed rotation where the model has one):
//   joint_sincos       (cos, sin) of s_i q_i for every joint
//   point_forward      pass 1, point target: (p, p') into every joint frame
//   direction_forward  pass 1, direction target (no translations)
//   point_columns      pass 2, point target: (a1, a2) back to the base, the
//                      columns of J~ on the way
//   direction_columns  pass 2, direction target: the angular terms only
//   jacobian_rows      the columns as the two rows of J~, by pairs of joints
// Internal linkage and inline (an unnamed namespace, included by
// controller.cpp only), as when they were local to controller.cpp: the step
// inlines all of them, its instruction count is that of one function.
#pragma once

#include "camtrack/robot.hpp"
#include "pairs.hpp"

namespace camtrack {
namespace {

/// Rotation of a vector about coordinate axis `a` by the angle with cosine c
/// and sine s (Rot_a(theta) p); T is double (one vector) or d2 (two vectors,
/// lane by lane).
template <typename T, typename S>
inline void rot_axis(int a, S c, S s, T& x, T& y, T& z) {
    if (a == 0) {
        const T u = y, v = z;
        y = c * u - s * v;
        z = s * u + c * v;
    } else if (a == 1) {
        const T u = z, v = x;
        z = c * u - s * v;
        x = s * u + c * v;
    } else {
        const T u = x, v = y;
        x = c * u - s * v;
        y = s * u + c * v;
    }
}

/// The inverse rotation, Rot_a(theta)^T p = Rot_a(-theta) p.
template <typename T, typename S>
inline void rot_axis_t(int a, S c, S s, T& x, T& y, T& z) {
    if (a == 0) {
        const T u = y, v = z;
        y = c * u + s * v;
        z = c * v - s * u;
    } else if (a == 1) {
        const T u = z, v = x;
        z = c * u + s * v;
        x = c * v - s * u;
    } else {
        const T u = x, v = y;
        x = c * u + s * v;
        y = c * v - s * u;
    }
}

/// p <- M p (trans = false) or M^T p (trans = true) for a general rotation M.
template <typename T>
inline void mul3(const Mat3& M, bool trans, T& x, T& y, T& z) {
    const T px = x, py = y, pz = z;
    if (!trans) {
        x = M(0, 0) * px + M(0, 1) * py + M(0, 2) * pz;
        y = M(1, 0) * px + M(1, 1) * py + M(1, 2) * pz;
        z = M(2, 0) * px + M(2, 1) * py + M(2, 2) * pz;
    } else {
        x = M(0, 0) * px + M(1, 0) * py + M(2, 0) * pz;
        y = M(0, 1) * px + M(1, 1) * py + M(2, 1) * pz;
        z = M(0, 2) * px + M(1, 2) * py + M(2, 2) * pz;
    }
}

/// True if M is a rotation about its y axis with exact zeros where such a
/// rotation has them (the KR16's tool0, rpy (0, pi/2, 0), is one).
inline bool about_y(const Mat3& M) {
    return M(0, 1) == 0.0 && M(1, 0) == 0.0 && M(1, 2) == 0.0 && M(2, 1) == 0.0 && M(1, 1) == 1.0;
}

/// mul3 for a rotation about y (about_y(M)): the same products without the
/// zero terms (x*0 + y*1 terms are exact, so the results are identical).
template <typename T>
inline void mul3_y(const Mat3& M, bool trans, T& x, T& z) {
    const T px = x, pz = z;
    if (!trans) {
        x = M(0, 0) * px + M(0, 2) * pz;
        z = M(2, 0) * px + M(2, 2) * pz;
    } else {
        x = M(0, 0) * px + M(2, 0) * pz;
        z = M(0, 2) * px + M(2, 2) * pz;
    }
}

/// Component `k` of (x, y, z).
template <typename T>
inline T comp(int k, const T& x, const T& y, const T& z) {
    return k == 0 ? x : (k == 1 ? y : z);
}

/// The chain's joint axes as the fast path reads them: at run time from the
/// model, or as compile-time constants for a known axis pattern without fixed
/// rotations (then the per-joint dispatch folds away).
struct ModelAxes {
    const RobotModel& m;
    int axis(int i) const { return m.axis[i]; }
    bool rot(int i) const { return m.has_rot[i]; }
};
template <int A0, int A1, int A2, int A3, int A4, int A5>
struct FixedAxes {
    static constexpr int axis(int i) {
        return i == 0 ? A0 : i == 1 ? A1 : i == 2 ? A2 : i == 3 ? A3 : i == 4 ? A4 : A5;
    }
    static constexpr bool rot(int) { return false; }
};
/// Axis pattern of the KR16 and of most 6R industrial arms (KUKA, ABB, Fanuc,
/// Staeubli): z, y, y, x, y, x, as build_model() folds them.
using AxesZYYXYX = FixedAxes<2, 1, 1, 0, 1, 0>;
constexpr std::uint8_t kAxesZYYXYX[kJoints] = {2, 1, 1, 0, 1, 0};

/// Pass 1 for a point target: lane 0 = the point, lane 1 = its rate, into every
/// joint frame, u_i = Rot_i^T Rfix_i^T (u_{i-1} - t_i) (translations move the
/// point, not its rate); P[i] = lane 0 in frame i.  Ends in the last joint frame.
template <typename Ax>
inline void point_forward(const Ax& ax, const RobotModel& M, const double* tz, const d2* C, const d2* S, d2& X, d2& Y,
                          d2& Z, double (*P)[3]) {
#pragma GCC unroll 6
    for (int i = 0; i < kJoints; ++i) {
        // (t, 0) pairs: one subtraction per component, no lane insert
        X -= load2(tz + 6 * i);
        Y -= load2(tz + 6 * i + 2);
        Z -= load2(tz + 6 * i + 4);
        if (ax.rot(i)) mul3(M.Rfix[i], true, X, Y, Z);
        rot_axis_t(ax.axis(i), C[i], S[i], X, Y, Z);
        P[i][0] = X[0];
        P[i][1] = Y[0];
        P[i][2] = Z[0];
    }
}

/// Pass 2 for a point target: (a1, a2) from the last joint frame back to the
/// base; Jc[i] = (P_u A_v - P_v A_u) in frame i, i.e. column i of J~ / (kd s_i).
template <typename Ax>
inline void point_columns(const Ax& ax, const RobotModel& M, const d2* C, const d2* S, d2 X, d2 Y, d2 Z,
                          const double (*P)[3], d2* Jc) {
#pragma GCC unroll 6
    for (int i = kJoints - 1; i >= 0; --i) {
        const double* Pi = P[i];
        const int a = ax.axis(i);
        if (a == 0)
            Jc[i] = splat(Pi[1]) * Z - splat(Pi[2]) * Y;
        else if (a == 1)
            Jc[i] = splat(Pi[2]) * X - splat(Pi[0]) * Z;
        else
            Jc[i] = splat(Pi[0]) * Y - splat(Pi[1]) * X;
        if (i > 0) {
            rot_axis(a, C[i], S[i], X, Y, Z);
            if (ax.rot(i)) mul3(M.Rfix[i], false, X, Y, Z);
        }
    }
}

/// Pass 1 for a direction target: lane 0 = the direction, lane 1 = its rate,
/// into every joint frame, u_i = Rot_i^T Rfix_i^T u_{i-1} (a direction does not
/// move with the translations); P is not used and set to zero.
inline void direction_forward(const RobotModel& M, const d2* C, const d2* S, d2& X, d2& Y, d2& Z, double (*P)[3]) {
    for (int i = 0; i < kJoints; ++i) {
        if (M.has_rot[i]) mul3(M.Rfix[i], true, X, Y, Z);
        rot_axis_t(M.axis[i], C[i], S[i], X, Y, Z);
        P[i][0] = P[i][1] = P[i][2] = 0.0;  // not used
    }
}

/// Pass 2 for a direction target: only the angular terms, Jc[i] = (a2_a, -a1_a)
/// in frame i (column i of J~ / s_i).
inline void direction_columns(const RobotModel& M, const d2* C, const d2* S, d2 X, d2 Y, d2 Z, d2* Jc) {
    for (int i = kJoints - 1; i >= 0; --i) {
        const d2 Aa = comp(M.axis[i], X, Y, Z);
        Jc[i] = d2{Aa[1], -Aa[0]};
        if (i > 0) {
            rot_axis(M.axis[i], C[i], S[i], X, Y, Z);
            if (M.has_rot[i]) mul3(M.Rfix[i], false, X, Y, Z);
        }
    }
}

/// (cos, sin) of s_i q_i for every joint, each as a pair (c_i, c_i), (s_i, s_i);
/// for s_i = +-1 the sign bit of s_i flips the sine.
inline void joint_sincos(const RobotModel& M, const double* q, d2* C, d2* S) {
    for (int j = 0; j < 3; ++j) {
        d2 s2, c2;
        const i2 flip = reinterpret_cast<i2>(load2(M.sign + 2 * j)) & splat_i(kSignBit);
        fastmath::sincos2(load2(q + 2 * j), s2, c2, flip);
        C[2 * j] = lo2(c2);
        C[2 * j + 1] = hi2(c2);
        S[2 * j] = lo2(s2);
        S[2 * j + 1] = hi2(s2);
    }
}

/// Rows of J~ as pairs of joints from the columns Jc (pass 2): J0[j] =
/// (J~(0,2j), J~(0,2j+1)), J1[j] likewise; js = kd (point) or 1 (direction).
inline void jacobian_rows(const RobotModel& M, const d2* Jc, double js, d2* J0, d2* J1) {
    for (int j = 0; j < 3; ++j) {
        const d2 k = js * load2(M.sign + 2 * j);
        J0[j] = k * d2{Jc[2 * j][0], Jc[2 * j + 1][0]};
        J1[j] = k * d2{Jc[2 * j][1], Jc[2 * j + 1][1]};
    }
}

}  // namespace
}  // namespace camtrack
