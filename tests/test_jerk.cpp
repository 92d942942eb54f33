// One joint's jerk-limited increment (firmware: camtrack/jerk_axis.hpp): the
// fallback brake's travel bound and its step-to-step consistency, every true
// bound (speed, acceleration, jerk, soft limits) over seeded random streams
// with the quantiser's residue, stops without reversal, and the approach to a
// soft limit.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <random>

#include "camtrack/jerk_axis.hpp"
#include "camtrack/limiter.hpp"
#include "camtrack/robot.hpp"

using namespace camtrack;

namespace {

constexpr double kT = 0.004;
constexpr double kQuantum = 2e-6;

/// KR16-2's joint i with the default jerk bound (50 a_max per second).
JerkAxis kr16_axis(int i, double quantum = kQuantum, double margin = 0.02) {
    const RobotSpec s = kr16_spec();
    const auto& j = s.joints[static_cast<std::size_t>(i)];
    JerkAxis ax;
    REQUIRE(ax.configure(j.lower + margin, j.upper - margin, j.velocity, j.acceleration, 50.0 * j.acceleration, kT,
                         quantum) == JerkAxisError::Ok);
    return ax;
}

/// The fallback brake a' = max(a - J, -A) simulated until the increment is no
/// longer positive: the furthest travel beyond the current position.
double simulated_travel(const JerkAxis& ax, double v, double a) {
    double sum = 0.0;
    for (int k = 0; k < 100000; ++k) {
        a = std::max(a - ax.J(), -ax.A());
        v += a;
        if (v <= 0.0 && a <= 0.0) return sum;
        sum += std::max(v, 0.0);
    }
    FAIL("the fallback brake did not stop");
    return sum;
}

/// One joint's sent stream, with every true bound checked per step.
struct Stream {
    const JerkAxis& ax;
    double q_lo, q_hi;
    double q, dp = 0.0, ap = 0.0, r = 0.0;
    double vt, at, jt;  ///< true bounds per cycle
    long steps = 0, empty = 0;
    double worst_j = 0.0, worst_a = 0.0, worst_v = 0.0, worst_out = 0.0;
    /// the hard bound's invariant after the step, q + U(v, a) <= q_hi and its
    /// mirror: what makes the next box non-empty
    double worst_invariant = -1.0;
    Stream(const JerkAxis& a, double lo, double hi, double q0, double v_max, double a_max, double j_max)
        : ax(a), q_lo(lo), q_hi(hi), q(q0), vt(v_max * kT), at(a_max * kT * kT), jt(j_max * kT * kT * kT) {}
    double step(double v_d) {
        JerkAxis::Box b;
        const double v = ax.step(q, dp, ap, v_d, &r, &b);
        if (b.lo > b.hi) ++empty;
        const double a = v - dp, j = a - ap;
        // beyond the bound, less the rounding of the differences of sent values
        // (a few ulp of the increment: relative to a small J that is ~1e-11)
        const double ulp = 8.0 * 2.220446049250313e-16 * vt;
        worst_v = std::max(worst_v, (std::abs(v) - vt) / vt);
        worst_a = std::max(worst_a, (std::abs(a) - at - ulp) / at);
        worst_j = std::max(worst_j, (std::abs(j) - jt - ulp) / jt);
        q += v;
        worst_out = std::max(worst_out, std::max(q - q_hi, q_lo - q));
        worst_invariant =
            std::max(worst_invariant, std::max(q + ax.brake_travel(v, a) - q_hi, q_lo - (q - ax.brake_travel(-v, -a))));
        ap = a;
        dp = v;
        ++steps;
        return v;
    }
};

/// A run's worst figures into the totals (both stream tests).
void accumulate(const Stream& st, long& steps, long& empty, double& wj, double& wa, double& wv, double& wout) {
    steps += st.steps;
    empty += st.empty;
    wj = std::max(wj, st.worst_j);
    wa = std::max(wa, st.worst_a);
    wv = std::max(wv, st.worst_v);
    wout = std::max(wout, st.worst_out);
}

}  // namespace

TEST_CASE("jerk axis: the brake's travel bound covers the fallback brake and holds step to step", "[jerk]") {
    const std::uint64_t seed = 20261220;
    std::printf("jerk axis travel bound: seed %llu\n", static_cast<unsigned long long>(seed));
    std::mt19937_64 rng(seed);
    long checked = 0;
    for (int i = 0; i < kJoints; ++i) {
        const JerkAxis ax = kr16_axis(i);
        std::uniform_real_distribution<double> uv(-ax.V(), ax.V()), ua(-ax.A(), ax.A());
        for (int n = 0; n < 20000; ++n) {
            // the whole admissible square, and its corners and edges
            double v = uv(rng), a = ua(rng);
            if (n % 10 == 0) v = ax.V();
            if (n % 7 == 0) a = (n % 14 == 0) ? ax.A() : -ax.A();
            if (n % 13 == 0) v = 0.0;
            const double U = ax.brake_travel(v, a);
            const double sim = simulated_travel(ax, v, a);
            REQUIRE(U >= sim - 1e-15);
            // consistency: the fallback's step (v1, a1) leaves no more than U - max(v1, 0)
            const double a1 = std::max(a - ax.J(), -ax.A());
            const double v1 = v + a1;
            REQUIRE(U >= std::max(v1, 0.0) + ax.brake_travel(v1, a1) - 1e-15);
            ++checked;
        }
    }
    std::printf("jerk axis travel bound: %ld states\n", checked);
}

TEST_CASE("jerk axis: seeded random streams keep speed, acceleration, jerk and the soft limits", "[jerk]") {
    const std::uint64_t seed = 4711;
    std::printf("jerk axis streams: seed %llu\n", static_cast<unsigned long long>(seed));
    std::mt19937_64 rng(seed);
    const RobotSpec s = kr16_spec();
    long steps = 0, empty = 0, position_cut = 0, configs = 0;
    double wj = -1, wa = -1, wv = -1, wout = -1, winv = -1;
    // the KR16-2's joints at 1, 4 and 8 ms with jerk bounds of 20, 50 and 300
    // a_max per second (ramps of 2 to 100 cycles... within kMaxRamp), with and
    // without the quantum
    for (const double T : {0.001, 0.004, 0.008}) {
        for (const double jf : {20.0, 50.0, 300.0}) {
            for (int i = 0; i < kJoints; ++i) {
                const auto& jt = s.joints[static_cast<std::size_t>(i)];
                for (const double quantum : {kQuantum, 0.0}) {
                    const double margin = 0.02;
                    const double lo = jt.lower + margin, hi = jt.upper - margin;
                    JerkAxis ax;
                    if (ax.configure(lo, hi, jt.velocity, jt.acceleration, jf * jt.acceleration, T, quantum) !=
                        JerkAxisError::Ok)
                        continue;  // (a ramp over kMaxRamp or a quantum too coarse for J: refused, tested below)
                    ++configs;
                    for (int run = 0; run < 6; ++run) {
                        std::uniform_real_distribution<double> uq(lo, hi);
                        Stream st(ax, lo, hi, uq(rng), jt.velocity, jt.acceleration, jf * jt.acceleration);
                        st.vt = jt.velocity * T;
                        st.at = jt.acceleration * T * T;
                        st.jt = jf * jt.acceleration * T * T * T;
                        std::uniform_real_distribution<double> ud(-1.5 * ax.V(), 1.5 * ax.V());
                        std::uniform_int_distribution<int> hold(1, 400);
                        // piecewise-constant desired increments (stops, full speed,
                        // random), pushes into a limit, noise every cycle, and
                        // bang-bang: +-1e300 alternating every cycle
                        int left = 0;
                        double v_d = 0.0;
                        for (int k = 0; k < 2000; ++k) {
                            if (left-- <= 0) {
                                left = hold(rng);
                                const int kind = static_cast<int>(rng() % 4);
                                v_d = kind == 0 ? 0.0 : kind == 1 ? (rng() % 2 ? ax.V() : -ax.V()) : ud(rng);
                            }
                            double d = v_d;
                            if (run % 3 == 1) d += ud(rng) * 0.2;
                            if (run % 3 == 2 && (k / 300) % 2 == 1) d = (k % 2) ? 1e300 : -1e300;
                            JerkAxis::Box b = ax.box(st.q, st.dp, st.ap);
                            position_cut += b.position ? 1 : 0;
                            st.step(d);
                        }
                        accumulate(st, steps, empty, wj, wa, wv, wout);
                        winv = std::max(winv, st.worst_invariant);
                    }
                }
            }
        }
    }
    std::printf(
        "jerk axis streams: %ld configurations, %ld steps, %ld with the position bound cutting; beyond the bound "
        "(relative, less a few ulp of v_max T): |v| %.3g, |a| %.3g, |j| %.3g; beyond a soft limit %.3g rad; "
        "invariant %.3g rad; empty boxes %ld\n",
        configs, steps, position_cut, wv, wa, wj, wout, winv, empty);
    CHECK(configs >= 80);        // (1 ms with a 2e-6 quantum: J too small for it, refused)
    CHECK(position_cut > 1000);  // the position bound was exercised
    CHECK(wv <= 0.0);
    CHECK(wa <= 0.0);
    CHECK(wj <= 0.0);
    CHECK(wout <= 0.0);
    CHECK(winv <= 1e-12);
    CHECK(empty == 0);
}

TEST_CASE("jerk axis: configure refuses what the bounds cannot hold", "[jerk]") {
    JerkAxis ax;
    const double nan = std::nan("");
    CHECK(ax.configure(-1, 1, 2, 4, 200, 0.004, 2e-6) == JerkAxisError::Ok);
    CHECK(ax.configure(-1, 1, nan, 4, 200, 0.004, 2e-6) == JerkAxisError::BadLimits);
    CHECK(ax.configure(-1, 1, 2, 4, 1.0 / 0.0, 0.004, 2e-6) == JerkAxisError::BadLimits);
    CHECK(ax.configure(-1, 1, 2, -4, 200, 0.004, 2e-6) == JerkAxisError::BadLimits);
    CHECK(ax.configure(1, -1, 2, 4, 200, 0.004, 2e-6) == JerkAxisError::BadLimits);
    CHECK(ax.configure(-1, 1, 2, 4, 200, 0.0, 2e-6) == JerkAxisError::BadLimits);
    // a quantum not below a quarter of J, A or V (the reviewer's V <= 0 case)
    CHECK(ax.configure(-1, 1, 2, 4, 200, 0.004, 5e-6) == JerkAxisError::BadQuantum);
    CHECK(ax.configure(-1, 1, 0.1, 200, 2e5, 0.004, 5e-4) == JerkAxisError::BadQuantum);
    CHECK(ax.configure(-1, 1, 2, 4, 200, 0.004, 1e-10) == JerkAxisError::BadQuantum);
    // a ramp of more than kMaxRamp cycles: j_max < 2 a_max / (64 T)
    CHECK(ax.configure(-1, 1, 2, 4, 30, 0.004, 0.0) == JerkAxisError::TooSlowJerk);
    // a range below twice the braking zone is taken (both limits bound at once:
    // the case below)
    CHECK(ax.configure(-0.3, 0.3, 2, 4, 200, 0.004, 2e-6) == JerkAxisError::Ok);
}

TEST_CASE("jerk axis: soft ranges from 3 mrad to 2 rad, both limits binding at once, keep every bound", "[jerk]") {
    // ranges far below the braking distance from full speed (0.72 to 2.8 rad
    // on the KR16-2): a joint narrowed by an integrator's position_limits.
    // Both position bounds are in the box at once; the smooth stop's box keeps
    // the states away from the corners where the two fallbacks disagree.
    const std::uint64_t seed = 5;
    std::printf("jerk axis narrow ranges: seed %llu\n", static_cast<unsigned long long>(seed));
    std::mt19937_64 rng(seed);
    const RobotSpec s = kr16_spec();
    long steps = 0, empty = 0, both = 0;
    double wj = -1, wa = -1, wv = -1, wout = -1;
    for (const double range : {0.003, 0.01, 0.06, 0.2, 0.5, 1.0, 2.0}) {
        for (const double T : {0.004, 0.008}) {
            for (int i = 0; i < kJoints; ++i) {
                const auto& jt = s.joints[static_cast<std::size_t>(i)];
                for (const double quantum : {kQuantum, 0.0}) {
                    JerkAxis ax;
                    const double lo = 0.1, hi = 0.1 + range;
                    REQUIRE(ax.configure(lo, hi, jt.velocity, jt.acceleration, 50.0 * jt.acceleration, T, quantum) ==
                            JerkAxisError::Ok);
                    both += (range < 2.0 * ax.zone()) ? 1 : 0;
                    for (int run = 0; run < 10; ++run) {
                        std::uniform_real_distribution<double> uq(lo, hi), ud(-1.5 * ax.V(), 1.5 * ax.V());
                        Stream st(ax, lo, hi, uq(rng), jt.velocity, jt.acceleration, 50.0 * jt.acceleration);
                        st.vt = jt.velocity * T;
                        st.at = jt.acceleration * T * T;
                        st.jt = 50.0 * jt.acceleration * T * T * T;
                        double v_d = 0.0;
                        int left = 0;
                        for (int k = 0; k < 3000; ++k) {
                            if (left-- <= 0) {
                                left = 1 + static_cast<int>(rng() % 300);
                                const int kind = static_cast<int>(rng() % 4);
                                v_d = kind == 0 ? 0.0 : kind == 1 ? (rng() % 2 ? ax.V() : -ax.V()) : ud(rng);
                            }
                            double d = v_d;
                            if (run % 2 == 1 && (k / 300) % 2 == 1) d = (k % 2) ? 1e300 : -1e300;  // bang-bang
                            st.step(d);
                        }
                        accumulate(st, steps, empty, wj, wa, wv, wout);
                    }
                }
            }
        }
    }
    std::printf(
        "jerk axis narrow ranges: %ld steps (%ld configurations where both limits bind); beyond the bound |v| %.3g, "
        "|a| %.3g, |j| %.3g; beyond a soft limit %.3g rad; empty boxes %ld\n",
        steps, both, wv, wa, wj, wout, empty);
    CHECK(both > 100);
    CHECK(wv <= 0.0);
    CHECK(wa <= 0.0);
    CHECK(wj <= 0.0);
    CHECK(wout <= 0.0);
    CHECK(empty == 0);
}

TEST_CASE("jerk axis: a stop from any speed does not reverse and ends at rest", "[jerk]") {
    const RobotSpec s = kr16_spec();
    for (int i = 0; i < kJoints; ++i) {
        const auto& jt = s.joints[static_cast<std::size_t>(i)];
        // the joint's bounds on a range of +-50 rad, so that every joint reaches
        // full speed before a limit: the stop alone is tested here
        const double lo = -50.0, hi = 50.0;
        JerkAxis ax;
        REQUIRE(ax.configure(lo, hi, jt.velocity, jt.acceleration, 50.0 * jt.acceleration, kT, kQuantum) ==
                JerkAxisError::Ok);
        for (const double frac : {1.0, 0.5, 0.1, 0.01, 0.001}) {
            Stream st(ax, lo, hi, lo + 1.0, jt.velocity, jt.acceleration, 50.0 * jt.acceleration);
            const double v_d = frac * ax.V();
            for (int k = 0; k < 2000 && std::abs(st.dp - v_d) > 2.0 * kQuantum; ++k) st.step(v_d);
            REQUIRE(std::abs(st.dp - v_d) <= 2.0 * kQuantum);
            const double q0 = st.q;
            int k = 0;
            bool reversed = false;
            for (; k < 5000 && (st.dp != 0.0 || st.ap != 0.0); ++k) {
                st.step(0.0);
                reversed |= st.dp < 0.0;
            }
            INFO("joint " << i << " from " << frac << " V: " << k << " cycles, " << st.q - q0 << " rad");
            // against the continuous time-optimal stop from v at a_max, j_max:
            // t = v/a + a/j, d = v^2/(2a) + v a/(2j) (v >= a^2/j)
            const double v0 = v_d / kT, am = jt.acceleration, jm = 50.0 * jt.acceleration;
            if (v0 >= am * am / jm) {
                const double t_opt = v0 / am + am / jm, d_opt = v0 * v0 / (2.0 * am) + v0 * am / (2.0 * jm);
                if (frac == 1.0)
                    std::printf(
                        "jerk axis stop from full speed, joint %d: %.3f s, %.4f rad (time-optimal %.3f s, %.4f rad)\n",
                        i + 1, k * kT, st.q - q0, t_opt, d_opt);
                CHECK(k * kT <= 1.05 * t_opt + 3.0 * kT);
                // (the distance as the time: within 5 % and two cycles' travel at the start)
                CHECK(st.q - q0 <= 1.05 * d_opt + 2.0 * v_d);
            }
            CHECK_FALSE(reversed);
            CHECK(st.dp == 0.0);
            CHECK(st.ap == 0.0);
            CHECK(st.worst_j <= 0.0);
            CHECK(st.worst_a <= 0.0);
        }
    }
}

TEST_CASE("jerk axis: driven into a soft limit, a joint comes to rest at it without bouncing", "[jerk]") {
    const RobotSpec s = kr16_spec();
    long runs = 0;
    for (const double T : {0.001, 0.004, 0.008}) {
        for (const double jf : {20.0, 50.0, 300.0}) {
            for (int i = 0; i < kJoints; ++i) {
                const auto& jt = s.joints[static_cast<std::size_t>(i)];
                const double lo = jt.lower + 0.02, hi = jt.upper - 0.02;
                JerkAxis ax;
                if (ax.configure(lo, hi, jt.velocity, jt.acceleration, jf * jt.acceleration, T, kQuantum) !=
                    JerkAxisError::Ok)
                    continue;
                for (const double sign : {1.0, -1.0}) {
                    for (const double frac : {1.0, 0.3, 0.05}) {
                        // toward the upper limit (sign 1) or the lower one (-1)
                        Stream st(ax, lo, hi, sign > 0 ? lo + 0.3 * (hi - lo) : hi - 0.3 * (hi - lo), jt.velocity,
                                  jt.acceleration, jf * jt.acceleration);
                        st.vt = jt.velocity * T;
                        st.at = jt.acceleration * T * T;
                        st.jt = jf * jt.acceleration * T * T * T;
                        const double limit = sign > 0 ? hi : lo;
                        double furthest = -1e9;
                        bool arrived = false;
                        long reversals = 0;
                        double prev = 0.0;
                        for (int k = 0; k < 20000; ++k) {
                            st.step(sign * frac * ax.V());
                            if (sign * st.dp < 0.0 && sign * prev >= 0.0) ++reversals;
                            prev = st.dp;
                            furthest = std::max(furthest, sign * (st.q - limit));
                            if (!arrived && st.dp == 0.0 && st.ap == 0.0 && k > 10) arrived = true;
                        }
                        INFO("T " << T << " jerk " << jf << " a_max/s, joint " << i + 1 << " toward "
                                  << (sign > 0 ? "q_hi" : "q_lo") << " at " << frac << " V: rest "
                                  << std::abs(limit - st.q) << " rad from the limit, " << reversals << " reversals");
                        CHECK(arrived);
                        CHECK(furthest <= 0.0);
                        CHECK(reversals == 0);
                        CHECK(std::abs(limit - st.q) < 2.0 * kQuantum);  // at the limit, not held off it
                        CHECK(st.worst_j <= 0.0);
                        ++runs;
                    }
                }
            }
        }
    }
    CHECK(runs >= 190);
}

TEST_CASE("jerk axis: the limiter's pair kernels give JerkAxis's increment, inside and outside the braking zone",
          "[jerk][limiter]") {
    // Limiter::limit under the jerk bound computes the box on pairs and skips
    // the position and smooth-stop searches outside a dynamic braking zone
    // (limiter_pairs.hpp, jerk_box): wherever it skips them they must not have
    // cut the box.  Desired increments inside the speed and acceleration boxes
    // (stages 1 and 2 do nothing), quantum 0: the limited increment is then
    // JerkAxis::step's, joint by joint, bit for bit.
    const RobotSpec s = kr16_spec();
    RobotModel m;
    REQUIRE(build_model(s, m) == ModelError::Ok);
    for (int i = 0; i < kJoints; ++i) m.limits.j_max[i] = 50.0 * m.limits.a_max[i];
    Limiter l;
    REQUIRE(l.configure(m.limits, kT, 0.02, 0.0) == LimiterError::Ok);
    REQUIRE(l.jerk_limited());
    const std::uint64_t seed = 99;
    std::printf("jerk axis vs limiter: seed %llu\n", static_cast<unsigned long long>(seed));
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0), u01(0.0, 1.0);
    long in_zone = 0, cut = 0, checked = 0;
    for (int n = 0; n < 200000; ++n) {
        VecJ q, dp, ap, des;
        for (int i = 0; i < kJoints; ++i) {
            const JerkAxis& ax = l.axis(i);
            // near either limit (within 1.5 zones, often much closer) or anywhere
            const double lo = l.soft_min()[i], hi = l.soft_max()[i];
            const double d = ax.zone() * 1.5 * std::pow(u01(rng), 3.0);
            q[i] = n % 3 == 0 ? lo + (hi - lo) * u01(rng) : (u(rng) < 0.0 ? lo + d : hi - d);
            dp[i] = 0.98 * u(rng) * ax.V();
            ap[i] = u(rng) * ax.A();
            des[i] = dp[i] + 0.99 * u(rng) * ax.A();  // (inside the speed and acceleration boxes: A < V / 100)
        }
        std::uint16_t f = 0;
        VecJ limited;
        l.limit(q, dp, des, f, nullptr, nullptr, &limited, &ap);
        REQUIRE((f & kFlagInputInvalid) == 0);
        for (int i = 0; i < kJoints; ++i) {
            const JerkAxis& ax = l.axis(i);
            JerkAxis::Box b;
            const double v = ax.step(q[i], dp[i], ap[i], des[i], nullptr, &b);
            in_zone += (l.soft_max()[i] - q[i] < ax.zone() || q[i] - l.soft_min()[i] < ax.zone()) ? 1 : 0;
            cut += (b.position || b.soft_hi < b.hi || b.soft_lo > b.lo) ? 1 : 0;
            INFO("n " << n << " joint " << i << " q " << q[i] << " dp " << dp[i] << " ap " << ap[i] << " des "
                      << des[i]);
            REQUIRE(limited[i] == v);
            ++checked;
        }
    }
    std::printf(
        "jerk axis vs limiter: %ld joint-steps, %ld within the static zone, %ld where a position or "
        "smooth-stop bound cut the box\n",
        checked, in_zone, cut);
    CHECK(cut > 10000);
}

TEST_CASE("jerk axis: a stream of stops from full speed carries the residue and never passes zero", "[jerk][limiter]") {
    // Limiter::stop_increment with the quantiser's residue, as the follower calls
    // it while stopping: from full speed on every joint at once, for jerk bounds
    // from 25 to 50 a_max per second.  Without the residue the truncation toward
    // zero lifts the releasing deceleration by up to a quantum a cycle, the stop
    // is released slower than J and passes zero (the review's case: A1 at 40
    // a_max per second); that is shown too.
    const RobotSpec s = kr16_spec();
    for (const double factor : {25.0, 30.0, 40.0, 50.0}) {
        RobotModel m;
        REQUIRE(build_model(s, m) == ModelError::Ok);
        for (int i = 0; i < kJoints; ++i) m.limits.j_max[i] = factor * m.limits.a_max[i];
        Limiter l;
        REQUIRE(l.configure(m.limits, kT, 0.02, kQuantum) == LimiterError::Ok);
        VecJ jm, am;
        for (int i = 0; i < kJoints; ++i) {
            jm[i] = m.limits.j_max[i] * kT * kT * kT;
            am[i] = m.limits.a_max[i] * kT * kT;
        }
        long reversed_without = 0;
        for (const bool with_residue : {true, false}) {
            VecJ q = 0.5 * (l.soft_min() + l.soft_max()), dp, ap = VecJ::Zero(), r = VecJ::Zero();
            for (int i = 0; i < kJoints; ++i) dp[i] = std::floor(0.999 * l.axis(i).V() / kQuantum) * kQuantum;
            double worst = 0.0;
            long reversed = 0;
            int k = 0;
            for (; k < 2000 && !(dp.isZero(0.0) && ap.isZero(0.0)); ++k) {
                std::uint16_t f = 0;
                const VecJ dq = l.stop_increment(q, dp, ap, &f, with_residue ? &r : nullptr);
                for (int i = 0; i < kJoints; ++i) {
                    worst = std::max(worst, std::abs(dq[i] - dp[i] - ap[i]) / jm[i]);
                    reversed += dq[i] < 0.0 ? 1 : 0;
                    REQUIRE(std::abs(dq[i] - dp[i]) <= am[i]);
                }
                q += dq;
                ap = dq - dp;
                dp = dq;
            }
            if (with_residue) {
                INFO("j_max " << factor << " a_max/s: " << k << " cycles, worst |third difference| " << worst);
                CHECK(k < 2000);  // at rest, with no change left
                CHECK(reversed == 0);
                CHECK(worst <= 1.0);
            } else {
                reversed_without += reversed + (k == 2000 ? 1 : 0);
            }
        }
        std::printf("stop stream from full speed, j_max %.0f a_max/s: reversed joint-steps without the residue %ld\n",
                    factor, reversed_without);
        if (factor == 40.0) CHECK(reversed_without > 0);  // (why the residue is carried)
    }
}
