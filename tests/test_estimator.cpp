#include <catch2/catch.hpp>

#include "camtrack/estimator.hpp"

using namespace camtrack;

TEST_CASE("the estimator recovers a constant velocity and extrapolates over the delay", "[estimator]") {
    LeaderEstimator e;
    EstimatorParams p;
    p.window = 6;
    p.lead_s = 0.004;
    e.configure(p);
    Vec3 pos, vel;
    CHECK_FALSE(e.estimate(0.0, pos, vel));
    const Vec3 p0(1.0, -0.5, 0.8), v(0.25, -0.1, 0.05);
    for (int i = 0; i < 10; ++i) {
        const double t = 0.004 * i + (i % 2) * 0.0007;  // irregular sampling
        CHECK(e.push(t, p0 + v * t));
    }
    // "now" is 0.010 s after the last sample was measured
    const double now = e.last_time() + 0.010;
    REQUIRE(e.estimate(now, pos, vel));
    CHECK((vel - v).norm() < 1e-9);
    CHECK((pos - (p0 + v * (now + 0.004))).norm() < 1e-9);
}

TEST_CASE("the estimator with feedforward off is the paper's variant", "[estimator]") {
    LeaderEstimator e;
    EstimatorParams p;
    p.feedforward = false;
    e.configure(p);
    e.push(0.0, Vec3(0, 0, 0));
    e.push(0.004, Vec3(1, 2, 3));
    Vec3 pos, vel;
    REQUIRE(e.estimate(1.0, pos, vel));
    CHECK(pos == Vec3(1, 2, 3));
    CHECK(vel == Vec3::Zero());
}

TEST_CASE("the estimator refuses samples out of order or not finite", "[estimator]") {
    LeaderEstimator e;
    e.configure(EstimatorParams{});
    CHECK(e.push(1.0, Vec3(0, 0, 0)));
    CHECK_FALSE(e.push(1.0, Vec3(1, 0, 0)));
    CHECK_FALSE(e.push(0.5, Vec3(1, 0, 0)));
    CHECK_FALSE(e.push(2.0, Vec3(std::nan(""), 0, 0)));
    CHECK(e.count() == 1);
}
