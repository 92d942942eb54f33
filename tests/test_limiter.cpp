// The limiter on its own (limiter.hpp): adversarial properties with a fixed,
// printed seed.  The bounds are checked against values the test computes from
// the model itself (true bounds v_max T, a_max T^2, the soft limits, the
// braking bound max(sqrt(2 ddq D) - ddq, 0) of limiter.hpp), not against the
// limiter's own box.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "camtrack/controller.hpp"
#include "camtrack/limiter.hpp"

using namespace camtrack;

namespace {

constexpr std::uint64_t kSeed = 0x13c0ffee13ULL;
constexpr double kT = 0.004;
constexpr double kMargin = 0.02;
constexpr double kQuantum = 2e-6;
const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

RobotModel kr16() {
    RobotModel m;
    REQUIRE(build_model(kr16_spec(), m) == ModelError::Ok);
    return m;
}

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
    Limiter l;
    REQUIRE(l.configure(m.limits, kT, kMargin, kQuantum) == LimiterError::Ok);
    CHECK(l.soft_min() == c.soft_min());
    CHECK(l.soft_max() == c.soft_max());
    auto rng = seeded("controller vs limiter");
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const Bounds b = bounds_of(m);
    for (int n = 0; n < 2000; ++n) {
        VecJ q, dp, des, r1, r2;
        for (int i = 0; i < kJoints; ++i) {
            q[i] = 0.5 * (b.lo[i] + b.hi[i]) + 0.6 * u(rng) * (b.hi[i] - b.lo[i]);
            dp[i] = u(rng) * b.v[i];
            des[i] = u(rng) * 3.0 * b.v[i];
            r1[i] = r2[i] = u(rng) * kQuantum;
        }
        std::uint16_t f1 = 0, f2 = 0;
        const VecJ a = c.limit(q, dp, des, f1, nullptr, &r1);
        const VecJ d = l.limit(q, dp, des, f2, nullptr, &r2);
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
