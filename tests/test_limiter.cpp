// The limiter on its own (limiter.hpp): adversarial properties with a fixed,
// printed seed.  The bounds are checked against values the test computes from
// the model itself (true bounds v_max T, a_max T^2, the soft limits, the
// braking bound max(sqrt(2 ddq D) - ddq, 0) of limiter.hpp), not against the
// limiter's own box.
// At the end, the limits as the Controller applies them (Controller::limit()
// and step(), from test_controller.cpp): speed scaling, braking at the soft
// limits, whole quanta, and invalid dq_prev or desired increments; those check
// against the Controller's own max_increment(), max_increment_change() and
// soft limits.  (The quantiser's residue: test_residue.cpp.)
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "camtrack/controller.hpp"
#include "camtrack/limiter.hpp"
#include "controller_helpers.hpp"

using namespace camtrack;
using namespace camtrack::test;

namespace {

constexpr std::uint64_t kSeed = 0x13c0ffee13ULL;
constexpr double kT = 0.004;
constexpr double kMargin = 0.02;
constexpr double kQuantum = 2e-6;
const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

std::mt19937_64 seeded(const char* what) {
    std::printf("test_limiter: %s: seed 0x%llx\n", what, static_cast<unsigned long long>(kSeed));
    return std::mt19937_64(kSeed);
}

/// The bounds the test checks, from the model (not from the limiter).
struct Bounds {
    VecJ v, a;       ///< true speed and acceleration bounds v_max T, a_max T^2
    VecJ ddq, free;  ///< working acceleration bound a_max T^2 - quantum, free distance
    VecJ lo, hi;     ///< soft limits
};

Bounds bounds_of(const RobotModel& m) {
    Bounds b;
    for (int i = 0; i < kJoints; ++i) {
        b.v[i] = m.limits.v_max[i] * kT;
        b.a[i] = m.limits.a_max[i] * kT * kT;
        const double dm = b.v[i] - kQuantum;
        b.ddq[i] = b.a[i] - kQuantum;
        b.free[i] = (dm + b.ddq[i]) * (dm + b.ddq[i]) / (2.0 * b.ddq[i]);
        b.lo[i] = m.limits.q_min[i] + kMargin;
        b.hi[i] = m.limits.q_max[i] - kMargin;
    }
    return b;
}

/// Braking bound toward a soft limit at distance d (limiter.hpp): +inf beyond
/// the free distance.
double brake(double d, double ddq, double free) {
    if (!(d < free)) return kInf;
    return std::fmax(std::sqrt(2.0 * ddq * std::fmax(d, 0.0)) - ddq, 0.0);
}

bool whole_quanta(double x) {
    const double k = x / kQuantum;
    return std::fabs(k - std::nearbyint(k)) < 1e-6;
}

/// A desired increment from a mixture meant to hurt: huge, toward the nearer
/// limit, bang-bang, tiny, and now and then NaN, inf or overflowing.
VecJ adversarial_des(std::mt19937_64& rng, const Bounds& b, const VecJ& q, int step) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::uniform_int_distribution<int> kind(0, 99);
    VecJ des;
    const int k = kind(rng);
    for (int i = 0; i < kJoints; ++i) {
        const double toward = (b.hi[i] - q[i] < q[i] - b.lo[i]) ? 1.0 : -1.0;
        if (k < 25)
            des[i] = u(rng) * 1e3 * b.v[i];  // huge, random direction
        else if (k < 55)
            des[i] = toward * (1.0 + 49.0 * std::fabs(u(rng))) * b.v[i];  // into the nearer limit
        else if (k < 80)
            des[i] = ((step & 1) ? 1.0 : -1.0) * b.v[i];  // bang-bang at full speed
        else if (k < 95)
            des[i] = u(rng) * 3.0 * kQuantum;  // below a few quanta
        else
            des[i] = u(rng) * b.v[i];
    }
    std::uniform_int_distribution<int> joint(0, kJoints - 1);
    const int bad = kind(rng);
    if (bad < 2)
        des[joint(rng)] = kNaN;
    else if (bad < 3)
        des[joint(rng)] = (bad & 1) ? kInf : -kInf;
    else if (bad < 4)
        des[joint(rng)] = 1e305;  // ratio to the speed bound overflows
    return des;
}

bool des_valid(const VecJ& des, const Bounds& b) {
    for (int i = 0; i < kJoints; ++i)
        if (!std::isfinite(des[i]) || !(std::fabs(des[i]) / (b.v[i] - kQuantum) < 1e300)) return false;
    return true;
}

}  // namespace

TEST_CASE("limiter: configure refuses what it cannot keep, unconfigured it sends nothing", "[limiter]") {
    const RobotModel m = kr16();
    Limiter l;
    std::uint16_t f = 0;
    const VecJ dq = l.limit(VecJ::Zero(), VecJ::Zero(), VecJ::Constant(0.01), f);
    CHECK(dq.isZero(0.0));
    CHECK((f & kFlagInputInvalid) != 0);
    CHECK(l.configure(m.limits, kT, -1e-3, kQuantum) == LimiterError::BadMargin);
    CHECK(l.configure(m.limits, kT, 10.0, kQuantum) == LimiterError::BadMargin);
    CHECK(l.configure(m.limits, kT, kMargin, 5e-10) == LimiterError::BadQuantum);
    CHECK(l.configure(m.limits, kT, kMargin, m.limits.a_max.minCoeff() * kT * kT / 4.0) == LimiterError::BadQuantum);
    CHECK_FALSE(l.configured());
    REQUIRE(l.configure(m.limits, kT, kMargin, kQuantum) == LimiterError::Ok);
    CHECK(l.configured());
    l.unconfigure();
    f = 0;
    CHECK(l.limit(VecJ::Zero(), VecJ::Zero(), VecJ::Constant(0.01), f).isZero(0.0));
    CHECK((f & kFlagInputInvalid) != 0);
}

TEST_CASE("limiter: the Controller's limiter is the same limiter", "[limiter]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    // the Controller's limits are the model's with the default jerk bound
    CHECK(c.model().limits.j_max == (kDefaultJerkPerAccel * m.limits.a_max).eval());
    Limiter l;
    REQUIRE(l.configure(c.model().limits, kT, kMargin, kQuantum) == LimiterError::Ok);
    CHECK(l.jerk_limited());
    CHECK(l.soft_min() == c.soft_min());
    CHECK(l.soft_max() == c.soft_max());
    auto rng = seeded("controller vs limiter");
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const Bounds b = bounds_of(m);
    for (int n = 0; n < 2000; ++n) {
        VecJ q, dp, ap, des, r1, r2;
        for (int i = 0; i < kJoints; ++i) {
            q[i] = 0.5 * (b.lo[i] + b.hi[i]) + 0.6 * u(rng) * (b.hi[i] - b.lo[i]);
            dp[i] = u(rng) * b.v[i];
            ap[i] = u(rng) * b.a[i];
            des[i] = u(rng) * 3.0 * b.v[i];
            r1[i] = r2[i] = u(rng) * kQuantum;
        }
        std::uint16_t f1 = 0, f2 = 0;
        const VecJ a = c.limit(q, dp, des, f1, nullptr, &r1, nullptr, &ap);
        const VecJ d = l.limit(q, dp, des, f2, nullptr, &r2, nullptr, &ap);
        REQUIRE(a == d);
        REQUIRE(r1 == r2);
        REQUIRE(f1 == f2);
    }
}

TEST_CASE("limiter: 150 trajectories of 400 steps under adversarial desired increments keep every bound",
          "[limiter][random]") {
    const RobotModel m = kr16();
    Limiter l;
    REQUIRE(l.configure(m.limits, kT, kMargin, kQuantum) == LimiterError::Ok);
    const Bounds b = bounds_of(m);
    auto rng = seeded("trajectories");
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    long invalid = 0, braked = 0, accel = 0, rounded = 0;
    for (int traj = 0; traj < 150; ++traj) {
        VecJ q, dp = VecJ::Zero(), res = VecJ::Zero();
        for (int i = 0; i < kJoints; ++i) q[i] = b.lo[i] + u01(rng) * (b.hi[i] - b.lo[i]);
        for (int step = 0; step < 400; ++step) {
            const VecJ des = adversarial_des(rng, b, q, step);
            std::uint16_t f = 0;
            VecJ r = res;
            const VecJ dq = l.limit(q, dp, des, f, nullptr, &r);
            INFO("trajectory " << traj << " step " << step);
            REQUIRE(dq.allFinite());
            REQUIRE(r.allFinite());
            for (int i = 0; i < kJoints; ++i) {
                INFO("joint " << i << " q " << q[i] << " dq_prev " << dp[i] << " dq " << dq[i]);
                REQUIRE(std::fabs(dq[i]) <= b.v[i]);
                REQUIRE(std::fabs(dq[i] - dp[i]) <= b.a[i]);
                REQUIRE(q[i] + dq[i] >= b.lo[i]);
                REQUIRE(q[i] + dq[i] <= b.hi[i]);
                REQUIRE(whole_quanta(dq[i]));
                // |residue| < quantum to the rounding of xc * (1 / quantum): where
                // xc is within rounding of a whole number of quanta, trunc can
                // take one quantum less and leave |residue| = quantum (1 + ~1e-14)
                REQUIRE(std::fabs(r[i]) < kQuantum * (1.0 + 1e-9));
                rounded += !(std::fabs(r[i]) < kQuantum);
            }
            if (!des_valid(des, b)) {
                // what the code does (limiter.hpp): flagged, the stop from this
                // state without a residue, residue out 0
                ++invalid;
                REQUIRE((f & kFlagInputInvalid) != 0);
                REQUIRE(r.isZero(0.0));
                REQUIRE(dq == l.stop_increment(q, dp));
            } else {
                REQUIRE((f & kFlagInputInvalid) == 0);
            }
            braked += (f & kFlagPositionLimited) != 0;
            accel += (f & kFlagAccelLimited) != 0;
            q += dq;
            dp = dq;
            res = r;
        }
    }
    std::printf(
        "test_limiter: trajectories: %ld invalid, %ld position-limited, %ld accel-limited steps, "
        "%ld residues of one quantum to rounding\n",
        invalid, braked, accel, rounded);
    // the mixture reached every case it is meant to
    CHECK(invalid > 100);
    CHECK(braked > 1000);
    CHECK(accel > 1000);
}

TEST_CASE("limiter: 60,000 single states near or outside the soft limits, dq_prev at the bounds", "[limiter][random]") {
    const RobotModel m = kr16();
    Limiter l;
    REQUIRE(l.configure(m.limits, kT, kMargin, kQuantum) == LimiterError::Ok);
    const Bounds b = bounds_of(m);
    auto rng = seeded("single states");
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::uniform_int_distribution<int> pick(0, 9);
    long conflicts = 0, outside = 0;
    for (int n = 0; n < 60000; ++n) {
        VecJ q, dp, des, res;
        for (int i = 0; i < kJoints; ++i) {
            const double edge = u(rng) < 0.0 ? b.lo[i] : b.hi[i];
            switch (pick(rng)) {
                case 0: q[i] = edge; break;                                       // at a limit
                case 1: q[i] = edge + u(rng) * 0.5; break;                        // well inside or outside
                case 2: q[i] = 0.5 * (b.lo[i] + b.hi[i]) + u(rng) * 50.0; break;  // anywhere
                default: q[i] = edge + u(rng) * 3.0 * b.free[i]; break;           // around the free distance
            }
            switch (pick(rng)) {
                case 0: dp[i] = b.v[i]; break;
                case 1: dp[i] = -b.v[i]; break;
                case 2: dp[i] = b.v[i] * (1.0 - 1e-12) * (u(rng) < 0.0 ? -1.0 : 1.0); break;
                case 3: dp[i] = 0.0; break;
                default: dp[i] = u(rng) * b.v[i]; break;
            }
            switch (pick(rng)) {
                case 0: des[i] = u(rng) * 1e6 * b.v[i]; break;
                case 1: des[i] = 0.0; break;
                case 2: des[i] = dp[i]; break;
                default: des[i] = u(rng) * 2.0 * b.v[i]; break;
            }
            res[i] = pick(rng) < 3 ? 0.0 : u(rng) * kQuantum * (1.0 - 1e-12);
        }
        std::uint16_t f = 0;
        VecJ r = res;
        const VecJ dq = l.limit(q, dp, des, f, nullptr, &r);
        REQUIRE((f & kFlagInputInvalid) == 0);
        REQUIRE(dq.allFinite());
        for (int i = 0; i < kJoints; ++i) {
            const double up = brake(b.hi[i] - q[i], b.ddq[i], b.free[i]);
            const double down = brake(q[i] - b.lo[i], b.ddq[i], b.free[i]);
            INFO("n " << n << " joint " << i << " q " << q[i] << " dq_prev " << dp[i] << " des " << des[i]
                      << " residue " << res[i] << " dq " << dq[i] << " up " << up << " down " << down);
            REQUIRE(std::fabs(dq[i]) <= b.v[i]);
            REQUIRE(whole_quanta(dq[i]));
            REQUIRE(std::fabs(r[i]) < kQuantum * (1.0 + 1e-9));  // (to rounding, as above)
            outside += (q[i] < b.lo[i] || q[i] > b.hi[i]);
            // the lower end of the box always holds: the acceleration bound
            // below dq_prev and the braking bound toward the lower limit
            REQUIRE(dq[i] >= dp[i] - b.a[i]);
            REQUIRE(dq[i] >= -down);
            // where the box is not empty (lower ends <= upper ends, with the
            // working acceleration bound), the upper end holds too: the
            // acceleration bound above dq_prev and the braking bound toward the
            // upper limit (0 at and beyond it: never further out)
            if (std::fmax(dp[i] - b.ddq[i], -down) <= std::fmin(dp[i] + b.ddq[i], up)) {
                REQUIRE(dq[i] <= dp[i] + b.a[i]);
                REQUIRE(dq[i] <= up);
            } else {
                // empty box (dq_prev heading into a limit faster than it can
                // brake; no state the limiter reaches from rest): the lower end
                // wins (the clamp's max comes last)
                ++conflicts;
            }
        }
    }
    std::printf("test_limiter: single states: %ld joints outside the soft limits, %ld empty boxes\n", outside,
                conflicts);
    CHECK(outside > 10000);
    CHECK(conflicts > 100);
}

TEST_CASE("limiter: a NaN, infinite or overflowing desired increment gives the stop, flagged", "[limiter][input]") {
    const RobotModel m = kr16();
    Limiter l;
    REQUIRE(l.configure(m.limits, kT, kMargin, kQuantum) == LimiterError::Ok);
    const Bounds b = bounds_of(m);
    auto rng = seeded("non-finite desired increments");
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::uniform_int_distribution<int> joint(0, kJoints - 1);
    const double bad_values[] = {kNaN, kInf, -kInf, 1e305, -1e305};
    for (int n = 0; n < 20000; ++n) {
        VecJ q, dp, des, res;
        for (int i = 0; i < kJoints; ++i) {
            q[i] = 0.5 * (b.lo[i] + b.hi[i]) + 0.99 * u(rng) * (0.5 * (b.hi[i] - b.lo[i]) - b.free[i]);
            dp[i] = u(rng) * b.v[i];
            des[i] = u(rng) * 2.0 * b.v[i];
            res[i] = u(rng) * kQuantum;
        }
        des[joint(rng)] = bad_values[n % 5];
        std::uint16_t f = 0;
        double s = 0.5;
        VecJ r = res, lim;
        const VecJ dq = l.limit(q, dp, des, f, &s, &r, &lim);
        REQUIRE((f & kFlagInputInvalid) != 0);
        REQUIRE(r.isZero(0.0));
        REQUIRE(s == 1.0);
        REQUIRE(dq.allFinite());
        REQUIRE(lim.allFinite());
        // the same as a zero desired increment without a residue: the stop
        REQUIRE(dq == l.stop_increment(q, dp));
        std::uint16_t f0 = 0;
        REQUIRE(dq == l.limit(q, dp, VecJ::Zero(), f0));
        for (int i = 0; i < kJoints; ++i) {
            // it decelerates (q beyond the free distance of both limits: no
            // braking bound, the uniform deceleration toward rest)
            REQUIRE(std::fabs(dq[i] - dp[i]) <= b.a[i]);
            REQUIRE(std::fabs(dq[i]) <= std::fabs(dp[i]) + kQuantum);
            REQUIRE(whole_quanta(dq[i]));
        }
    }
}

TEST_CASE("limiter: an invalid state is made valid, the stop from it keeps the bounds", "[limiter][input]") {
    const RobotModel m = kr16();
    Limiter l;
    REQUIRE(l.configure(m.limits, kT, kMargin, kQuantum) == LimiterError::Ok);
    const Bounds b = bounds_of(m);
    auto rng = seeded("invalid states");
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::uniform_int_distribution<int> joint(0, kJoints - 1);
    const double bad_dp[] = {kNaN, kInf, -kInf, 1e20, -1e20};
    const double bad_q[] = {kNaN, kInf, -kInf, Limiter::kMaxAngle, -2e5};
    for (int n = 0; n < 20000; ++n) {
        VecJ q, dp, des;
        for (int i = 0; i < kJoints; ++i) {
            q[i] = 0.5 * (b.lo[i] + b.hi[i]) + 0.99 * u(rng) * (0.5 * (b.hi[i] - b.lo[i]) - b.free[i]);
            dp[i] = u(rng) * b.v[i];
            des[i] = u(rng) * 2.0 * b.v[i];
        }
        const int i0 = joint(rng);
        if (n & 1)
            dp[i0] = bad_dp[(n / 2) % 5];
        else
            q[i0] = bad_q[(n / 2) % 5];
        VecJ qs, dps;
        REQUIRE_FALSE(l.safe_state(q, dp, qs, dps));
        std::uint16_t f = 0;
        VecJ r = VecJ::Constant(0.5 * kQuantum);
        const VecJ dq = l.limit(q, dp, des, f, nullptr, &r);
        REQUIRE((f & kFlagInputInvalid) != 0);
        REQUIRE(r.isZero(0.0));
        REQUIRE(dq.allFinite());
        for (int i = 0; i < kJoints; ++i) {
            REQUIRE(std::fabs(dq[i]) <= b.v[i]);
            REQUIRE(std::fabs(dq[i] - dps[i]) <= b.a[i]);
            REQUIRE(std::fabs(dps[i]) <= b.v[i]);
            REQUIRE(whole_quanta(dq[i]));
        }
        if (n & 1) {
            // a NaN dq_prev becomes 0, a too large one the bound with its sign
            const double want = std::isnan(dp[i0]) ? 0.0 : (dp[i0] > 0.0 ? b.v[i0] : -b.v[i0]);
            REQUIRE(dps[i0] == want);
        } else {
            REQUIRE(qs[i0] == 0.5 * (b.lo[i0] + b.hi[i0]));
        }
    }
}

// ------------------------------------------- through the Controller: limit()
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
    // under the jerk bound each joint approaches its share without overshoot
    // (JerkAxis::shape), which bends the direction by the square of the step:
    // here 1e-9; the limiter without a jerk bound keeps it exactly
    CHECK(std::abs(dq.normalized().dot(dq_des.normalized()) - 1.0) < 1e-8);
    CHECK(std::abs(dq[0]) <= c.max_increment()[0]);
    Limiter l;
    REQUIRE(l.configure(m.limits, p.cycle_s, p.limit_margin, 0.0) == LimiterError::Ok);
    REQUIRE_FALSE(l.jerk_limited());
    flags = 0;
    dq = l.limit(VecJ::Zero(), scaled, dq_des, flags, &s);
    CHECK((flags & kFlagSpeedScaled) != 0);
    CHECK(std::abs(dq.normalized().dot(dq_des.normalized()) - 1.0) < 1e-12);
}

TEST_CASE("a joint driven at its limit stops inside it, within the acceleration bound", "[controller][limits]") {
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    VecJ q = VecJ::Zero();
    q[1] = c.soft_min()[1] + 0.1;  // 3.2 rad of run: room to reach full speed (braking takes 0.68 rad)
    VecJ dq_prev = VecJ::Zero(), ddq = VecJ::Zero();
    VecJ des = VecJ::Zero();
    des[1] = c.max_increment()[1];  // full speed toward the A2 upper limit
    double peak = 0;
    for (int n = 0; n < 5000; ++n) {
        std::uint16_t f = 0;
        const VecJ dq = c.limit(q, dq_prev, des, f, nullptr, nullptr, nullptr, &ddq);
        REQUIRE(std::abs(dq[1] - dq_prev[1]) <= c.max_increment_change()[1]);
        q += dq;
        ddq = dq - dq_prev;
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
        VecJ dq_prev = VecJ::Zero(), ddq = VecJ::Zero();
        VecJ des = VecJ::Zero();
        des[4] = dir * c.max_increment()[4];
        double peak = 0.0;
        for (int n = 0; n < 2000; ++n) {
            std::uint16_t f = 0;
            const VecJ dq = c.limit(q, dq_prev, des, f, nullptr, nullptr, nullptr, &ddq);
            REQUIRE(std::abs(dq[4]) <= c.max_increment()[4]);
            REQUIRE(std::abs(dq[4] - dq_prev[4]) <= c.max_increment_change()[4]);
            q += dq;
            ddq = dq - dq_prev;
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
        VecJ dq_prev = VecJ::Zero(), ddq = VecJ::Zero();
        for (int n = 0; n < 50; ++n) {
            VecJ des;
            for (int i = 0; i < kJoints; ++i) des[i] = 3.0 * u(rng) * c.max_increment()[i];
            std::uint16_t f = 0;
            const VecJ dq = c.limit(q, dq_prev, des, f, nullptr, nullptr, nullptr, &ddq);
            for (int i = 0; i < kJoints; ++i) {
                const double k = dq[i] / qu;
                REQUIRE(std::abs(k - std::round(k)) < 1e-6);
                REQUIRE(std::abs(dq[i]) <= c.max_increment()[i]);
                REQUIRE(std::abs(dq[i] - dq_prev[i]) <= c.max_increment_change()[i]);
                REQUIRE(q[i] + dq[i] <= c.soft_max()[i]);
                REQUIRE(q[i] + dq[i] >= c.soft_min()[i]);
            }
            q += dq;
            ddq = dq - dq_prev;
            dq_prev = dq;
        }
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
