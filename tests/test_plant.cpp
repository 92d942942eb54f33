// The simulated drives (platform_linux/sim/plant.*): an interpolating drive's
// position reference is the sum of the increments it received, whatever the
// real spacing of the commands; the actual position follows with the servo lag.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "sim/plant.hpp"

using namespace camtrack;

TEST_CASE("DrivePlant: the reference is the sum of the increments under jittered command spacing", "[plant]") {
    const unsigned seed = 20261215;
    INFO("seed " << seed);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> inc(-1e-3, 1e-3), gap(0.25, 1.75);
    const double T = 0.008;
    sim::DrivePlant p({0.006, 0.0005});
    VecJ q0;
    q0 << 0.1, -1.2, 1.0, 0.0, 0.5, -0.3;
    p.reset(q0);
    VecJ sum = q0;
    for (int k = 0; k < 2000; ++k) {
        VecJ dq;
        for (int i = 0; i < kJoints; ++i) dq[i] = inc(rng);
        p.command(dq, T);
        sum += dq;
        p.advance(gap(rng) * T);  // early and late next commands
    }
    p.advance(1.0);  // no further command: the reference holds at the sum
    CHECK((p.reference() - sum).cwiseAbs().maxCoeff() < 1e-12);
    CHECK((p.actual() - sum).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("DrivePlant: an increment is spread over its cycle and the servo lags it", "[plant]") {
    const double T = 0.004, tau = 0.006;
    sim::DrivePlant p({tau, 0.0005});
    p.reset(VecJ::Zero());
    VecJ dq = VecJ::Constant(1e-3);
    p.command(dq, T);
    p.advance(T / 2);
    CHECK(p.reference()[0] == Approx(0.5e-3).epsilon(1e-9));
    p.advance(T);  // late next command: the reference stops at the increment's end
    CHECK(p.reference()[0] == Approx(1e-3).epsilon(1e-12));
    CHECK(p.actual()[0] < p.reference()[0]);
    CHECK(p.actual()[0] > 0.0);
}
