// The KR16-2 model and random joint angles inside a controller's soft limits,
// for the tests of the controller, its limits and the quantiser's residue
// (test_controller.cpp, test_limiter.cpp, test_residue.cpp).
#pragma once

#include <catch2/catch.hpp>

#include <random>

#include "camtrack/controller.hpp"

namespace camtrack::test {

inline RobotModel kr16() {
    RobotModel m;
    REQUIRE(build_model(kr16_spec(), m) == ModelError::Ok);
    return m;
}

inline VecJ random_q_soft(const Controller& c, std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    VecJ q;
    for (int i = 0; i < kJoints; ++i) q[i] = c.soft_min()[i] + u(rng) * (c.soft_max()[i] - c.soft_min()[i]);
    return q;
}

}  // namespace camtrack::test
