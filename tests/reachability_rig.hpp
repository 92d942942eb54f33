// The rig of tests/test_reachability.cpp: the arms, the closed loop, the stall
// check and the reachability oracle (a box-constrained Levenberg-Marquardt search
// over q that uses forward kinematics and the Jacobian only, never the
// controller).  Internal linkage: one test file includes it.
#pragma once

#include <catch2/catch.hpp>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "camtrack/controller.hpp"
#include "camtrack/kinematics.hpp"
#include "camtrack/task.hpp"
#ifdef CAMTRACK_HAVE_URDF
#include "config/urdf_loader.hpp"
#endif

using namespace camtrack;

namespace {

constexpr double kDeg = kPi / 180.0;
constexpr double kSettleRad = 0.5 * kDeg;  ///< "pointing at the target": view error below 0.5 deg
constexpr double kRunS = 5.0;              ///< length of a seeded run, s
constexpr double kInf = std::numeric_limits<double>::infinity();
/// "sits at a soft limit": within this of it (the limiter stops a joint at the
/// limit to rounding of the quantised increments)
constexpr double kAtLimitRad = 1e-6;
/// The distance tolerance of the band checks: the band brakes the approach at
/// distance_decel within the acceleration limits of the joints, and its
/// correction is cut to this cycle's box; 0.01 m is 5 cycles of the retreat
/// at distance_speed (0.5 m/s: 2 mm per 4 ms cycle) and 3 % of distance_min.
/// A controller without the band stays at 0.15 m in the test below, and in the
/// seeded runs swings the lens to within 5 cm of targets that started 1 to 3 m
/// away.
constexpr double kDistanceTol = 0.01;

/// ControllerParams::distance_min, the distance band's d_min (0.3 m by default).
double distance_min(const ControllerParams& p) { return p.distance_min; }
/// The distance at which the band holds the lens (its approach is braked to end
/// there): distance_min + kDistanceMargin.  The oracle's poses keep it, as the
/// controller's do; the checks that the lens never comes closer use distance_min.
double band_rest(const ControllerParams& p) { return p.distance_min + kDistanceMargin; }

VecJ qv(double a, double b, double c, double d, double e, double f) { return (VecJ() << a, b, c, d, e, f).finished(); }

int cycles_for(const Controller& c, double seconds) {
    return static_cast<int>(std::lround(seconds / c.params().cycle_s));
}

std::string fmt_vec(const VecJ& q) {
    char b[160];
    std::snprintf(b, sizeof b, "(%.6f, %.6f, %.6f, %.6f, %.6f, %.6f)", q[0], q[1], q[2], q[3], q[4], q[5]);
    return b;
}

std::string fmt_vec(const Vec3& p) {
    char b[100];
    std::snprintf(b, sizeof b, "(%.6f, %.6f, %.6f)", p[0], p[1], p[2]);
    return b;
}

/// The joints within `tol` of a soft limit, e.g. "A2 max, A5 min" ("none").
std::string joints_at_limits(const Controller& c, const VecJ& q, double tol) {
    std::string s;
    for (int i = 0; i < kJoints; ++i) {
        const char* side = nullptr;
        if (q[i] <= c.soft_min()[i] + tol) side = "min";
        if (q[i] >= c.soft_max()[i] - tol) side = "max";
        if (!side) continue;
        if (!s.empty()) s += ", ";
        s += "A" + std::to_string(i + 1) + " " + side;
    }
    return s.empty() ? "none" : s;
}

// ------------------------------------------------------------------ the arms

struct Arm {
    std::string name;
    RobotModel model;
    double run_s = kRunS;  ///< length of its seeded runs (the settling budget), s
};

Arm kr16_arm() {
    Arm a{"KR16-2", RobotModel{}, kRunS};
    REQUIRE(build_model(kr16_spec(), a.model) == ModelError::Ok);
    return a;
}

#ifdef CAMTRACK_HAVE_URDF
std::string data(const std::string& name) { return std::string(CAMTRACK_TEST_DATA_DIR) + "/" + name; }

/// ABB IRB2400: base_link -> camera_optical_frame, the file's own camera (off
/// the flange axis and turned: the general path of the step); the tip is the
/// camera frame, so no further mount (as tests/test_urdf.cpp).
Arm abb_arm() {
    RobotSpec s;
    std::string err;
    INFO(err);
    REQUIRE(config::load_urdf(data("abb_irb2400.urdf"), "base_link", "camera_optical_frame", s, err));
    s.camera = Pose{};
    Arm a{"ABB IRB2400", RobotModel{}, kRunS};
    REQUIRE(build_model(s, a.model) == ModelError::Ok);
    return a;
}

/// Kinova j2s6s200: root -> j2s6s200_end_effector with the loader's default
/// camera mount (0.10 m along the tip's z).  Joints 1, 4, 5 and 6 are continuous:
/// the loader gives them the drive protocol's position range [-7, 7] rad (as
/// tests/test_urdf_kinova.cpp's Kinova cases use them).
///
/// Its runs are 10 s, not 5: its joints are 4.3 (joints 1 to 3: 36 deg/s against
/// the KR16's 156) to 6.9 (wrist: 48 against 330 deg/s) times slower than the
/// KR16's and the IRB2400's, so 5 s on it is about 1.2 s on those (where the
/// KR16 settles about a third of its runs).  With 5 s, about 90 of its 2,000
/// runs (a third of those exactly behind) were still converging at the end,
/// away from every limit, on pace to settle by 10 s (measured on the code of
/// issue #20: 95 not settled at 5 s, 3 at 10 s, 2 at 20 s).  Its fractions
/// settled by 1, 2, 3 and 5 s are printed as for the other arms.
Arm kinova_arm() {
    RobotSpec s;
    std::string err;
    INFO(err);
    REQUIRE(config::load_urdf(data("kinova_j2s6s200.urdf"), "root", "j2s6s200_end_effector", s, err));
    Arm a{"Kinova j2s6s200", RobotModel{}, 2.0 * kRunS};
    REQUIRE(build_model(s, a.model) == ModelError::Ok);
    return a;
}
#endif

// ---------------------------------------------------------- the closed loop

/// One closed-loop run from rest, with every sample kept (sample n is after n
/// steps; sample 0 is the start).
struct Trace {
    std::vector<double> err;            ///< view error, rad
    std::vector<double> dist;           ///< lens-to-target distance, m
    std::vector<unsigned char> at_lim;  ///< some joint within kAtLimitRad of a soft limit
    std::vector<std::uint16_t> flags;   ///< flags[n]: the step from sample n to n + 1
    VecJ q_final = VecJ::Zero();
    VecJ q_snap = VecJ::Zero();  ///< q at sample snap_at (simulate's argument), if within the run
    double settle_s = -1.0;      ///< from then on below kSettleRad to the end (-1: not at the end)
    /// the sent stream against the true bounds, every step: joint-steps beyond
    /// v_max T, a_max T^2, j_max T^3 (third difference) or a soft limit, and
    /// the largest ratio of |third difference| to j_max T^3
    long bound_violations = 0;
    double max_jerk_ratio = 0.0;

    double final_err() const { return err.back(); }
    bool settled() const { return settle_s >= 0.0; }
};

void simulate(const Controller& c, const VecJ& q0, const Target& t, int cycles, Trace& tr, int snap_at = -1) {
    const std::size_t n_samples = static_cast<std::size_t>(cycles) + 1;
    tr.err.assign(n_samples, 0.0);
    tr.dist.assign(n_samples, 0.0);
    tr.at_lim.assign(n_samples, 0);
    tr.flags.assign(static_cast<std::size_t>(cycles), 0);
    const VecJ& lo = c.soft_min();
    const VecJ& hi = c.soft_max();
    const VecJ vm = c.max_increment(), am = c.max_increment_change(), jm = c.max_increment_jerk();
    tr.bound_violations = 0;
    tr.max_jerk_ratio = 0.0;
    StepInput in;
    in.q = q0;
    in.target = t;
    StepOutput out;
    Kinematics k;
    std::size_t last_above = n_samples;  // none
    for (std::size_t n = 0;; ++n) {
        forward_kinematics(c.model(), in.q, k);
        tr.err[n] = view_error(k, t);
        tr.dist[n] = (t.p - k.x).norm();
        bool lim = false;
        for (int i = 0; i < kJoints; ++i) lim = lim || in.q[i] <= lo[i] + kAtLimitRad || in.q[i] >= hi[i] - kAtLimitRad;
        tr.at_lim[n] = lim ? 1 : 0;
        if (tr.err[n] >= kSettleRad) last_above = n;
        if (snap_at >= 0 && n == static_cast<std::size_t>(snap_at)) tr.q_snap = in.q;
        if (n + 1 == n_samples) break;
        c.step(in, out);
        tr.flags[n] = out.flags;
        for (int i = 0; i < kJoints; ++i) {
            const double d = out.dq[i], a = d - in.dq_prev[i], j = a - in.ddq_prev[i];
            // (the differences of sent values: a few ulp of the increment)
            const double ulp = 1e-15;
            tr.max_jerk_ratio = std::max(tr.max_jerk_ratio, std::abs(j) / jm[i]);
            if (!(std::abs(d) <= vm[i]) || !(std::abs(a) <= am[i] + ulp) || !(std::abs(j) <= jm[i] + ulp) ||
                !(in.q[i] + d <= hi[i]) || !(in.q[i] + d >= lo[i]))
                ++tr.bound_violations;
        }
        in.q += out.dq;
        in.ddq_prev = out.dq - in.dq_prev;
        in.dq_prev = out.dq;
        in.residue = out.residue;
    }
    tr.q_final = in.q;
    if (last_above == n_samples)
        tr.settle_s = 0.0;
    else if (last_above + 1 < n_samples)
        tr.settle_s = static_cast<double>(last_above + 1) * c.params().cycle_s;
    else
        tr.settle_s = -1.0;
}

// ------------------------------------------------------------- stall check

/// The stall check (issue #20: the law came to rest with a joint at its soft
/// limit and the view 23 deg off).  Wherever a joint sits at its soft limit
/// (within kAtLimitRad, or the step flagged kFlagPositionLimited in every one of
/// the kStallWindow cycles before: braking into it) while the view error is
/// above 0.5 deg, the error must fall by at least kStallDrop of its value within
/// the next kStallWindow cycles.
///   - kStallWindow = 125 cycles = 0.5 s: v_max / a_max, the time in which any
///     joint of these arms (a_max = 2 v_max by default) goes from full speed to
///     rest or from rest to full speed.  That bounds the braking of a joint into
///     its limit and the hand-over of its share of the motion to the others,
///     both acceleration-limited, so a law that accounts for the limit is
///     turning the view toward the target again within it; a stalled law does
///     not for seconds (the runs: 23 deg for 30 s).  (50 cycles, 0.2 s,
///     also flagged hand-overs of a few tenths of a second that do recover.)
///   - kStallDrop = 1e-3 relative: at the smallest error checked (0.5 deg,
///     8.7e-3 rad) that is 8.7e-6 rad, above the noise of the quantised
///     increments (a joint dithering by one 2e-6 rad quantum turns the view by
///     about that much, not more), and at 23 deg it is 0.023 deg: a stalled law
///     (constant error) cannot meet it, a converging one (the error falling
///     at K = 20 1/s, or at the view speed of the square-root gain) meets it
///     within a few cycles.
constexpr std::size_t kStallWindow = 125;
constexpr double kStallDrop = 1e-3;

struct StallReport {
    long events = 0;                        ///< samples at which the check failed
    std::size_t first = 0;                  ///< first such sample
    double first_err = 0.0, first_min = 0;  ///< its error and the lowest in the window after it
    long checked = 0;                       ///< samples the check applied to (at a limit, above 0.5 deg)
    std::size_t longest = 0;                ///< longest run of consecutive such samples (cycles)
};

StallReport stall_check(const Trace& tr) {
    StallReport r;
    const std::size_t n_samples = tr.err.size();
    std::size_t flagged_run = 0;  // consecutive steps up to sample n with kFlagPositionLimited
    std::size_t streak = 0;
    for (std::size_t n = 0; n + kStallWindow < n_samples; ++n) {
        if (n > 0) flagged_run = (tr.flags[n - 1] & kFlagPositionLimited) ? flagged_run + 1 : 0;
        const bool at_limit = tr.at_lim[n] != 0 || flagged_run >= kStallWindow;
        if (!at_limit || tr.err[n] <= kSettleRad) {
            streak = 0;
            continue;
        }
        ++r.checked;
        const double goal = tr.err[n] * (1.0 - kStallDrop);
        double lowest = kInf;
        bool ok = false;
        for (std::size_t m = n + 1; m <= n + kStallWindow; ++m) {
            lowest = std::min(lowest, tr.err[m]);
            if (tr.err[m] <= goal) {
                ok = true;
                break;
            }
        }
        streak = ok ? 0 : streak + 1;
        r.longest = std::max(r.longest, streak);
        if (!ok) {
            if (r.events == 0) {
                r.first = n;
                r.first_err = tr.err[n];
                r.first_min = lowest;
            }
            ++r.events;
        }
    }
    return r;
}

// ----------------------------------------------------------------- oracle

/// The reachability oracle: is there a pose q inside the soft limits, with the
/// joints the controller cannot move (mobility 0: A6 by default) where they
/// started, that points the camera at the point target within 0.5 deg with the
/// lens at least distance_min from it?  Independent of the controller: it uses
/// only the model's forward kinematics and geometric Jacobian (tested against
/// independent references in test_kinematics.cpp and test_urdf.cpp), and every
/// pose it reports is checked with forward_kinematics and view_error, so a
/// "reachable" verdict is a certificate; only "unreachable" depends on the
/// search being strong enough, which the global-convergence tests validate on
/// runs that converged.
///
/// The search: Levenberg-Marquardt (damped Gauss-Newton) on the residual
///   r(q) = [e3 - u; w max(0, d_aim - d)],  u = (p - x)/d,  d = |p - x|,
/// (|e3 - u| = 2 sin(phi/2), phi the view error), each trial step clamped onto
/// the box, with the joints that sit at a bound and whose descent direction
/// points out of the box frozen (a projected Gauss-Newton), from several starts.
class Oracle {
  public:
    Oracle(const RobotModel& m, const VecJ& lo, const VecJ& hi, const VecJ& mobility, double d_min)
        : m_(m), lo_(lo), hi_(hi), mobility_(mobility), d_min_(d_min) {}

    struct Result {
        bool found = false;
        VecJ q = VecJ::Zero();
        double err = kPi;
        double dist = 0.0;
        int starts = 0;  ///< starts tried
    };

    /// starts: tried first, in order; then n_random uniform starts in the box
    /// (from rng).  The locked joints are taken from `locked_from`.
    Result search(const Vec3& p, const VecJ& locked_from, const std::vector<VecJ>& starts, int n_random,
                  std::mt19937_64& rng) const {
        Result best;
        std::uniform_real_distribution<double> u01(0.0, 1.0);
        const int total = static_cast<int>(starts.size()) + n_random;
        for (int s = 0; s < total; ++s) {
            VecJ q0;
            if (s < static_cast<int>(starts.size())) {
                q0 = starts[static_cast<std::size_t>(s)];
            } else {
                for (int i = 0; i < kJoints; ++i) q0[i] = lo_[i] + u01(rng) * (hi_[i] - lo_[i]);
            }
            for (int i = 0; i < kJoints; ++i)
                if (mobility_[i] == 0.0) q0[i] = locked_from[i];
            const Result r = descend(p, q0);
            ++best.starts;
            if (r.found || r.err < best.err) {
                const int n = best.starts;
                best = r;
                best.starts = n;
            }
            if (best.found) break;
        }
        return best;
    }

    /// The check of a pose (the oracle's certificate, also used for the pose).
    bool points_at(const VecJ& q, const Vec3& p, double* err = nullptr, double* dist = nullptr) const {
        Kinematics k;
        forward_kinematics(m_, q, k);
        Target t;
        t.p = p;
        const double e = view_error(k, t), d = (p - k.x).norm();
        if (err) *err = e;
        if (dist) *dist = d;
        for (int i = 0; i < kJoints; ++i)
            if (!(q[i] >= lo_[i] && q[i] <= hi_[i])) return false;
        return e < kSettleRad && d >= d_min_;
    }

  private:
    static constexpr int kIterations = 120;
    static constexpr double kDistWeight = 5.0;  ///< 1 cm too close weighs as 0.05 rad (2.9 deg) of view error
    static constexpr double kDistAim = 0.005;   ///< aim this far beyond d_min
    static constexpr double kEdge = 1e-12;      ///< "at a bound" (rad)

    using Res = Eigen::Matrix<double, 4, 1>;
    using Jac = Eigen::Matrix<double, 4, kJoints>;

    double residual(const VecJ& q, const Vec3& p, Res& r, Jac* J, Kinematics& k) const {
        forward_kinematics(m_, q, k);
        const Vec3 e3 = k.R.col(2);
        const Vec3 dv = p - k.x;
        const double d = dv.norm();
        const Vec3 u = dv / d;
        const double short_by = std::max(0.0, d_min_ + kDistAim - d);
        r.head<3>() = e3 - u;
        r[3] = kDistWeight * short_by;
        if (J) {
            const Mat6 G = jacobian(k);
            const Mat3 P = (Mat3::Identity() - u * u.transpose()) / d;
            for (int j = 0; j < kJoints; ++j) {
                const Vec3 v = G.block<3, 1>(0, j), w = G.block<3, 1>(3, j);
                // de3 = w x e3; du = -(I - u u^T) v / d; dd = -u . v
                J->block<3, 1>(0, j) = w.cross(e3) + P * v;
                (*J)(3, j) = short_by > 0.0 ? kDistWeight * u.dot(v) : 0.0;
            }
        }
        return r.squaredNorm();
    }

    Result descend(const Vec3& p, VecJ q) const {
        for (int i = 0; i < kJoints; ++i) q[i] = std::min(hi_[i], std::max(lo_[i], q[i]));
        Result res;
        Res r;
        Jac J;
        Kinematics k;
        double cost = residual(q, p, r, &J, k);
        double lambda = 1e-3;
        for (int it = 0; it < kIterations; ++it) {
            double e = 0.0, d = 0.0;
            if (points_at(q, p, &e, &d)) {
                res.found = true;
                res.q = q;
                res.err = e;
                res.dist = d;
                return res;
            }
            const VecJ g = J.transpose() * r;
            Jac Jf = J;
            for (int i = 0; i < kJoints; ++i) {
                const bool out_lo = q[i] <= lo_[i] + kEdge && g[i] > 0.0;
                const bool out_hi = q[i] >= hi_[i] - kEdge && g[i] < 0.0;
                if (mobility_[i] == 0.0 || out_lo || out_hi) Jf.col(i).setZero();
            }
            bool improved = false;
            for (int tries = 0; tries < 12 && !improved; ++tries) {
                Eigen::Matrix<double, kJoints, kJoints> H = Jf.transpose() * Jf;
                const VecJ rhs = -(Jf.transpose() * r);
                for (int i = 0; i < kJoints; ++i) H(i, i) += lambda * (1.0 + H(i, i)) + 1e-12;
                const VecJ step = H.ldlt().solve(rhs);
                VecJ qt = q + step;
                for (int i = 0; i < kJoints; ++i) qt[i] = std::min(hi_[i], std::max(lo_[i], qt[i]));
                Res rt;
                Jac Jt;
                Kinematics kt;
                const double ct = residual(qt, p, rt, &Jt, kt);
                if (ct < cost) {
                    q = qt;
                    r = rt;
                    J = Jt;
                    cost = ct;
                    lambda = std::max(1e-9, lambda * 0.3);
                    improved = true;
                } else {
                    lambda *= 8.0;
                }
            }
            if (!improved) break;  // a (box-constrained) local minimum
        }
        res.q = q;
        points_at(q, p, &res.err, &res.dist);
        return res;
    }

    RobotModel m_;
    VecJ lo_, hi_, mobility_;
    double d_min_;
};

}  // namespace
