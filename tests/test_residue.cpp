// The quantiser's residue (Controller::limit() and step()): the increments sent,
// in whole quanta, sum to the limited ones within one quantum; every bound
// holds at the soft limits and whatever residue comes in; a motion slower than
// one quantum per cycle still moves.  (Moved from test_controller.cpp.)
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "camtrack/controller.hpp"
#include "controller_helpers.hpp"

using namespace camtrack;
using namespace camtrack::test;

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
    VecJ q = mid, dq_prev = VecJ::Zero(), ddq = VecJ::Zero(), residue = VecJ::Zero();
    VecJ sum_sent = VecJ::Zero(), sum_limited = VecJ::Zero(), worst = VecJ::Zero(), excursion = VecJ::Zero();
    VecJ sum_dropped = VecJ::Zero();
    long rounded_outward = 0, speed_scaled = 0, accel_limited = 0, slow = 0, box_clamped = 0, drops = 0;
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
        const VecJ dq = c.limit(q, dq_prev, des, f, nullptr, &residue, &limited, &ddq);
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
            // what the quantiser's clamp removed: nothing, except at an end without
            // slack (the jerk bound's speed approach, JerkAxis::Box::xhi_derived:
            // a residue beyond the speed the joint may still reach) or an end a
            // quantum further in because the box excludes zero (the jerk bound
            // keeps a reversal going through zero: a residue of the other sign)
            const double dropped = limited[i] + r_in[i] - dq[i] - residue[i];
            if (std::abs(dropped) >= 1e-12 * qu + 1e-18) {
                const JerkAxis::Box b = c.limiter().axis(i).box(q[i], dq_prev[i], ddq[i]);
                INFO("joint " << i << " step " << n << ": dropped " << dropped << ", clamp [" << b.xlo << ", " << b.xhi
                              << "]");
                REQUIRE((dropped > 0.0 ? (b.xhi_derived || b.xhi < 0.0) : (b.xlo_derived || b.xlo > 0.0)));
                REQUIRE(std::abs(dropped) < qu);
                REQUIRE_FALSE(b.position);  // (no position bound here: mid-range)
                ++drops;
                sum_dropped[i] += dropped;
            }
            // not toward zero: the residue pushed beyond a bound, rounded inward the other way
            if (dq[i] != std::trunc((limited[i] + r_in[i] - dropped) / qu) * qu) ++rounded_outward;
            if (limited[i] != 0.0 && std::abs(limited[i]) < qu) ++slow;
            sum_sent[i] += dq[i];
            sum_limited[i] += limited[i];
            const double off = std::abs(sum_sent[i] - (sum_limited[i] - sum_dropped[i]));
            worst[i] = std::max(worst[i], off);
            excursion[i] = std::max(excursion[i], std::abs(q[i] - mid[i]));
            REQUIRE(off <= qu * (1.0 + 1e-6));
        }
        q += dq;
        ddq = dq - dq_prev;
        dq_prev = dq;
    }
    std::printf(
        "residue: 20000 steps, |sum sent - sum limited| max %.3g quanta, %ld speed-scaled, %ld accel-limited, "
        "%ld box-clamped, %ld joint-steps slower than 1 quantum, %ld rounded away from trunc, max |q - mid| %.3f rad, "
        "%ld residues dropped (speed approach, reversal)\n",
        worst.maxCoeff() / qu, speed_scaled, accel_limited, box_clamped, slow, rounded_outward, excursion.maxCoeff(),
        drops);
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
        VecJ q = random_q_soft(c, rng), dq_prev = VecJ::Zero(), ddq = VecJ::Zero(), residue = VecJ::Zero(), dir;
        for (int i = 0; i < kJoints; ++i) dir[i] = u(rng) < 0.0 ? -1.0 : 1.0;
        for (int n = 0; n < 400; ++n) {
            VecJ des;
            for (int i = 0; i < kJoints; ++i) des[i] = dir[i] * 3.0 * dqm[i] * u01(rng) + 0.5 * qu * u(rng);
            if (n % 5 == 4)
                for (int i = 0; i < kJoints; ++i) residue[i] = 0.999 * qu * u(rng);
            const VecJ r_in = residue;
            std::uint16_t f = 0;
            VecJ limited;
            const VecJ dq = c.limit(q, dq_prev, des, f, nullptr, &residue, &limited, &ddq);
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
            ddq = dq - dq_prev;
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
    VecJ q = (c.soft_min() + c.soft_max()) * 0.5, dq_prev = VecJ::Zero(), ddq = VecJ::Zero(), residue = VecJ::Zero();
    const VecJ q0 = q;
    VecJ des;
    des << 0.3, -0.3, 0.07, -0.07, 0.999, -0.5;
    des *= qu;  // every joint below one quantum per cycle
    for (int n = 0; n < 1000; ++n) {
        std::uint16_t f = 0;
        const VecJ dq = c.limit(q, dq_prev, des, f, nullptr, &residue, nullptr, &ddq);
        for (int i = 0; i < kJoints; ++i) REQUIRE(std::abs(dq[i]) <= qu);
        q += dq;
        ddq = dq - dq_prev;
        dq_prev = dq;
    }
    for (int i = 0; i < kJoints; ++i) {
        CAPTURE(i);
        CHECK(std::abs((q[i] - q0[i]) - 1000.0 * des[i]) <= qu * (1.0 + 1e-9));
    }
    // without the residue (plain truncation toward zero) none of it moves
    q = q0;
    dq_prev = ddq = VecJ::Zero();
    for (int n = 0; n < 1000; ++n) {
        std::uint16_t f = 0;
        const VecJ dq = c.limit(q, dq_prev, des, f, nullptr, nullptr, nullptr, &ddq);
        q += dq;
        ddq = dq - dq_prev;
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
