#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <random>

#include "camtrack/fastmath.hpp"

TEST_CASE("fast_sincos matches libm over the joint range", "[fastmath]") {
    const unsigned seed = 20261213u;
    std::printf("fast_sincos seed %u\n", seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-8.0, 8.0);
    double worst = 0.0;
    for (int i = 0; i < 200000; ++i) {
        const double x = u(rng);
        const camtrack::SinCos sc = camtrack::fast_sincos(x);
        worst = std::fmax(worst, std::fabs(sc.s - std::sin(x)));
        worst = std::fmax(worst, std::fabs(sc.c - std::cos(x)));
    }
    CHECK(worst < 5e-16);
}

TEST_CASE("fast_sincos is exact at the quadrant points", "[fastmath]") {
    const double pi = 3.14159265358979323846;
    struct Case { double x, s, c; };
    const Case cases[] = {{0.0, 0.0, 1.0}, {pi / 2, 1.0, 0.0}, {pi, 0.0, -1.0}, {-pi / 2, -1.0, 0.0},
                          {3 * pi / 2, -1.0, 0.0}, {pi / 6, 0.5, std::sqrt(3.0) / 2}, {-5 * pi / 6, -0.5, -std::sqrt(3.0) / 2}};
    for (const Case& c : cases) {
        const camtrack::SinCos sc = camtrack::fast_sincos(c.x);
        CHECK(sc.s == Approx(c.s).margin(1e-15));
        CHECK(sc.c == Approx(c.c).margin(1e-15));
    }
}
