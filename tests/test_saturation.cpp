// Saturation in the null space (firmware/src/saturation.hpp): where the
// limiter clamps a joint, the other joints take its share of the view task
// over, and every bound of the limiter (limiter.hpp) still holds.
#include <catch2/catch.hpp>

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

double view_deg(const Controller& c, const VecJ& q, const Target& t) {
    Kinematics k;
    forward_kinematics(c.model(), q, k);
    return view_error(k, t) * 180.0 / kPi;
}

/// One step's bounds (limiter.hpp's guarantees), checked from the model.
void require_bounds(const Controller& c, const StepInput& in, const StepOutput& out) {
    const VecJ dqm = c.max_increment(), ddqm = c.max_increment_change();
    const double quantum = c.params().increment_quantum;
    for (int i = 0; i < kJoints; ++i) {
        INFO("joint " << i << " q " << in.q[i] << " dq_prev " << in.dq_prev[i] << " dq " << out.dq[i]);
        REQUIRE(std::isfinite(out.dq[i]));
        REQUIRE(std::abs(out.dq[i]) <= dqm[i]);
        REQUIRE(std::abs(out.dq[i] - in.dq_prev[i]) <= ddqm[i]);
        REQUIRE(in.q[i] + out.dq[i] <= c.soft_max()[i]);
        REQUIRE(in.q[i] + out.dq[i] >= c.soft_min()[i]);
        const double n = out.dq[i] / quantum;
        REQUIRE(std::abs(n - std::round(n)) < 1e-6);
    }
}

/// The pose of the tests, at rest, the target `along` m along the camera's view
/// axis (negative: behind the camera).
StepInput at_test_pose(const RobotModel& m, double along) {
    StepInput in;
    in.q << 0.3, -1.2, 0.9, 0.4, 0.8, 0.2;
    Kinematics k;
    forward_kinematics(m, in.q, k);
    in.target.p = k.x + along * k.R.col(2);
    return in;
}

}  // namespace

TEST_CASE("a joint held at its soft limit hands its share of the view to the others", "[saturation]") {
    // The pose of the tests, the target 1.5 m exactly behind the camera.  The
    // escape turns the camera about its own y axis; a joint reaches its soft
    // limit on the way and, clamped there in every cycle, held the view at 47
    // deg after 20 s before the redistribution (66.6 deg after 5 s).
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    StepInput in = at_test_pose(m, -1.5);
    REQUIRE(view_deg(c, in.q, in.target) > 179.999);
    StepOutput out;
    int saturated = 0, limited = 0;
    double settle = -1.0;
    for (int n = 0; n < 1250; ++n) {  // 5 s
        c.step(in, out);
        require_bounds(c, in, out);
        saturated += (out.flags & kFlagSaturated) ? 1 : 0;
        limited += (out.flags & kFlagPositionLimited) ? 1 : 0;
        in.q += out.dq;
        in.ddq_prev = out.dq - in.dq_prev;
        in.dq_prev = out.dq;
        in.residue = out.residue;
        const double e = view_deg(c, in.q, in.target);
        if (e < 0.5 && settle < 0.0) settle = (n + 1) * c.params().cycle_s;
        if (e >= 0.5) settle = -1.0;
    }
    std::printf(
        "exactly behind from the test pose: settled below 0.5 deg at %.3f s, %d cycles position-limited, "
        "%d redistributed\n",
        settle, limited, saturated);
    CHECK(saturated > 0);  // the redistribution really acted
    REQUIRE(settle > 0.0);
    CHECK(settle < 5.0);
    CHECK(view_deg(c, in.q, in.target) < 0.05);
}

TEST_CASE("saturation in the null space keeps every bound of the limiter", "[saturation][random]") {
    // Closed-loop runs from random poses at and near the soft limits toward
    // random static targets (a third exactly behind), the residue carried:
    // every increment inside the speed, acceleration and position bounds and
    // a whole number of quanta, in the cycles the redistribution acts too.
    const RobotModel m = kr16();
    Controller cd, cp;
    REQUIRE(cd.configure(m, ControllerParams{}) == ParamError::Ok);
    ControllerParams paper;  // the paper's constant gain: faster, more limits active
    paper.task_decel = 0.0;
    REQUIRE(cp.configure(m, paper) == ParamError::Ok);
    const unsigned seed = 20261219u;
    std::printf("saturation bounds seed %u\n", seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0), dist(1.0, 3.0);
    std::normal_distribution<double> g;
    long steps = 0, saturated = 0;
    for (int run = 0; run < 300; ++run) {
        const Controller& c = (run % 2) ? cp : cd;
        StepInput in;
        for (int i = 0; i < kJoints; ++i) {
            // a third of the joints start within 0.05 rad of a soft limit
            const double lo = c.soft_min()[i], hi = c.soft_max()[i];
            const double r = u(rng);
            in.q[i] = r < 1.0 / 6 ? lo + 0.05 * u(rng) : (r < 1.0 / 3 ? hi - 0.05 * u(rng) : lo + u(rng) * (hi - lo));
        }
        Kinematics k;
        forward_kinematics(m, in.q, k);
        const Vec3 dir = run % 3 == 0 ? Vec3(-k.R.col(2)) : Vec3(g(rng), g(rng), g(rng)).normalized();
        in.target.p = k.x + dist(rng) * dir;
        StepOutput out;
        for (int n = 0; n < 500; ++n) {
            c.step(in, out);
            REQUIRE((out.flags & kFlagInputInvalid) == 0);
            require_bounds(c, in, out);
            saturated += (out.flags & kFlagSaturated) ? 1 : 0;
            in.q += out.dq;
            in.ddq_prev = out.dq - in.dq_prev;
            in.dq_prev = out.dq;
            in.residue = out.residue;
            ++steps;
        }
    }
    std::printf("%ld steps, %ld redistributed\n", steps, saturated);
    CHECK(saturated > 1000);  // the redistribution really was exercised
}

TEST_CASE("the redistribution leaves locked joints alone", "[saturation]") {
    // mobility 0 locks a joint (roll suppression locks A6 by default): no
    // redistribution may move it, at a limit or not
    const RobotModel m = kr16();
    ControllerParams p;
    p.mobility << 1, 1, 1, 0, 1, 0;  // A4 locked as well: fewer joints to share with
    Controller c;
    REQUIRE(c.configure(m, p) == ParamError::Ok);
    std::mt19937_64 rng(7u);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    long saturated = 0;
    for (int run = 0; run < 100; ++run) {
        StepInput in;
        for (int i = 0; i < kJoints; ++i) in.q[i] = c.soft_min()[i] + u(rng) * (c.soft_max()[i] - c.soft_min()[i]);
        in.q[1] = c.soft_max()[1] - 0.01 * u(rng);
        Kinematics k;
        forward_kinematics(m, in.q, k);
        in.target.p = k.x - 2.0 * k.R.col(2);
        StepOutput out;
        for (int n = 0; n < 250; ++n) {
            c.step(in, out);
            require_bounds(c, in, out);
            saturated += (out.flags & kFlagSaturated) ? 1 : 0;
            REQUIRE(out.dq[3] == 0.0);
            REQUIRE(out.dq[5] == 0.0);
            in.q += out.dq;
            in.ddq_prev = out.dq - in.dq_prev;
            in.dq_prev = out.dq;
            in.residue = out.residue;
        }
    }
    std::printf("locked joints: %ld redistributed steps\n", saturated);
    CHECK(saturated > 0);
}

TEST_CASE("an empty box keeps the limiter's rule: the lower end wins, whatever the redistribution does",
          "[saturation][limits]") {
    // A joint heading out of its soft limit at full speed (valid input, never
    // reached by the controller itself): its box is empty.  Without a jerk bound
    // the limiter's clamp gave the lower end, dq >= dq_prev - a_max T^2; under
    // the jerk bound it is the hardest brake the jerk allows, toward either
    // limit.  With quantum 0 no later clamp would hide a redistribution that
    // moved it (the reviewer's case).
    const RobotModel m = kr16();
    ControllerParams p;
    p.increment_quantum = 0.0;
    Controller c;
    REQUIRE(c.configure(m, p) == ParamError::Ok);
    const VecJ dqm = c.max_increment(), ddqm = c.max_increment_change(), jm = c.max_increment_jerk();
    int cases = 0;
    for (int a = 0; a < 5; ++a) {
        for (int b = 0; b < 5; ++b) {
            if (a == b) continue;
            for (int side = 0; side < 4; ++side) {
                StepInput in;
                in.q << 0.3, -1.2, 0.9, 0.4, 0.8, 0.2;
                const bool up_a = side & 1, up_b = side & 2;
                in.q[a] = up_a ? c.soft_max()[a] : c.soft_min()[a];
                in.q[b] = up_b ? c.soft_max()[b] : c.soft_min()[b];
                in.dq_prev[a] = up_a ? dqm[a] : -dqm[a];
                in.dq_prev[b] = up_b ? dqm[b] : -dqm[b];
                Kinematics k;
                forward_kinematics(m, in.q, k);
                in.target.p = k.x - 2.0 * k.R.col(2);
                StepOutput out;
                c.step(in, out);
                for (int i : {a, b}) {
                    INFO("joints " << a << ", " << b << ", side " << side << ", joint " << i << ": dq_prev "
                                   << in.dq_prev[i] << ", dq " << out.dq[i]);
                    // under the jerk bound the position bound cannot be met: the box is
                    // its hardest brake, dq_prev -+ J toward q_hi / q_lo, one value
                    // (JerkAxis::box), and the redistribution does not move it
                    if (in.dq_prev[i] > 0.0)
                        CHECK(out.dq[i] == in.dq_prev[i] - c.limiter().axis(i).J());
                    else
                        CHECK(out.dq[i] == in.dq_prev[i] + c.limiter().axis(i).J());
                    CHECK(std::abs(out.dq[i] - in.dq_prev[i]) <= std::min(ddqm[i], jm[i]));
                }
                ++cases;
            }
        }
    }
    CHECK(cases == 80);
}

TEST_CASE("the stop paths only decelerate: no redistribution, no distance correction", "[saturation][distance]") {
    // a target velocity that overflows the law: the task is undefined and the
    // step from rest must stay at rest, although the target is inside the band
    const RobotModel m = kr16();
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    StepInput in = at_test_pose(m, 0.2);
    Kinematics k;
    forward_kinematics(m, in.q, k);
    in.target.v = -1.7e308 * k.R.col(2);
    StepOutput out;
    c.step(in, out);
    CHECK((out.flags & (kFlagTaskUndefined | kFlagInputInvalid)) != 0);
    CHECK((out.flags & (kFlagSaturated | kFlagDistance)) == 0);
    CHECK(out.dq.cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("the distance band backs the lens away from a static target, within every bound", "[saturation][distance]") {
    const RobotModel m = kr16();
    Controller c;
    const ControllerParams p;
    REQUIRE(c.configure(m, p) == ParamError::Ok);
    StepInput in = at_test_pose(m, 0.15);  // inside distance_min, straight ahead
    Kinematics k;
    StepOutput out;
    int corrected = 0;
    double d = 0.0;
    for (int n = 0; n < 500; ++n) {
        c.step(in, out);
        require_bounds(c, in, out);
        corrected += (out.flags & kFlagDistance) ? 1 : 0;
        in.q += out.dq;
        in.ddq_prev = out.dq - in.dq_prev;
        in.dq_prev = out.dq;
        in.residue = out.residue;
        forward_kinematics(m, in.q, k);
        d = (in.target.p - k.x).norm();
    }
    std::printf("distance band: %d corrected cycles, %.4f m after 2 s\n", corrected, d);
    CHECK(corrected > 0);
    CHECK(d >= p.distance_min);
    CHECK(view_deg(c, in.q, in.target) < 0.5);
    // and off: the lens stays where it is
    ControllerParams off = p;
    off.distance_min = 0.0;
    Controller c0;
    REQUIRE(c0.configure(m, off) == ParamError::Ok);
    const StepInput i0 = at_test_pose(m, 0.15);
    c0.step(i0, out);
    CHECK((out.flags & kFlagDistance) == 0);
    CHECK(out.dq.cwiseAbs().maxCoeff() == 0.0);  // pointing already, nothing to do
}
