#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <random>

#include "camtrack/fastmath.hpp"

// fast_sincos is lane 0 of sincos2, so one check of both against libm covers both
TEST_CASE("fastmath::sincos2 matches libm in both lanes over the joint range, and fast_sincos is its lane 0",
          "[fastmath]") {
    const unsigned seed = 20261215u;
    std::printf("sincos2 seed %u\n", seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-8.0, 8.0);
    double worst = 0.0;
    long differ = 0;
    for (int i = 0; i < 200000; ++i) {
        const camtrack::fastmath::d2 x = {u(rng), u(rng)};
        camtrack::fastmath::d2 s, c;
        camtrack::fastmath::sincos2(x, s, c);
        for (int l = 0; l < 2; ++l) {
            worst = std::fmax(worst, std::fabs(s[l] - std::sin(x[l])));
            worst = std::fmax(worst, std::fabs(c[l] - std::cos(x[l])));
            const camtrack::SinCos sc = camtrack::fast_sincos(x[l]);
            if (!(sc.s == s[l]) || !(sc.c == c[l])) ++differ;
        }
    }
    CHECK(worst < 5e-16);
    CHECK(differ == 0);
}

TEST_CASE("fast_sincos is exact at the quadrant points", "[fastmath]") {
    const double pi = 3.14159265358979323846;
    struct Case {
        double x, s, c;
    };
    const Case cases[] = {{0.0, 0.0, 1.0},
                          {pi / 2, 1.0, 0.0},
                          {pi, 0.0, -1.0},
                          {-pi / 2, -1.0, 0.0},
                          {3 * pi / 2, -1.0, 0.0},
                          {pi / 6, 0.5, std::sqrt(3.0) / 2},
                          {-5 * pi / 6, -0.5, -std::sqrt(3.0) / 2}};
    for (const Case& c : cases) {
        const camtrack::SinCos sc = camtrack::fast_sincos(c.x);
        CHECK(sc.s == Approx(c.s).margin(1e-15));
        CHECK(sc.c == Approx(c.c).margin(1e-15));
    }
}
