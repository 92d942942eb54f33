// Helpers of the URDF tests (test_urdf.cpp, test_urdf_kinova.cpp): the test
// data directory and its files, a model from a spec, random joint angles.
#pragma once

#include <catch2/catch.hpp>

#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "camtrack/kinematics.hpp"

namespace camtrack::urdf_test {

const std::string kData = CAMTRACK_TEST_DATA_DIR;

inline std::string data(const std::string& name) { return kData + "/" + name; }

inline std::string read_text(const std::string& path) {
    std::ifstream f(path);
    REQUIRE(f.good());
    std::ostringstream s;
    s << f.rdbuf();
    return s.str();
}

inline RobotModel model_of(const RobotSpec& s) {
    RobotModel m;
    REQUIRE(build_model(s, m) == ModelError::Ok);
    return m;
}

inline VecJ random_q(std::mt19937& rng, const RobotModel& m, double beyond = 0.0) {
    VecJ q;
    for (int i = 0; i < kJoints; ++i) {
        std::uniform_real_distribution<double> d(m.limits.q_min[i] - beyond, m.limits.q_max[i] + beyond);
        q[i] = d(rng);
    }
    return q;
}

constexpr double kHalfPi = kPi / 2.0;

}  // namespace camtrack::urdf_test
