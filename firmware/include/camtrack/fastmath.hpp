// Deterministic, branch-light sin/cos for the control step.
//
// Why not std::sin: libm's sin/cos take input-dependent paths and cost about
// 50-100 instructions each; the step needs six pairs within a budget of
// ~1,500 instructions whose count must not depend on the input.  This is the
// classic scheme (Cody-Waite reduction by pi/2, then the fdlibm minimax
// polynomials on [-pi/4, pi/4]); tests/test_fastmath.cpp checks it against
// std::sin/std::cos over the whole joint range (|error| < 4e-16).
#pragma once

namespace camtrack {

struct SinCos {
    double s;
    double c;
};

/// sin and cos of x for |x| < 1e5 (joint angles); accuracy about 1 ulp.
/// No branches on x other than the quadrant select; never calls libm.
inline SinCos fast_sincos(double x) {
    constexpr double kTwoOverPi = 6.36619772367581382433e-01;
    constexpr double kPio2Hi = 1.57079632673412561417e+00;   // first 33 bits of pi/2
    constexpr double kPio2Lo = 6.07710050650619224932e-11;   // pi/2 - kPio2Hi
    constexpr double kRound = 6755399441055744.0;            // 1.5 * 2^52: round to nearest
    const double nf = (x * kTwoOverPi + kRound) - kRound;
    const int n = static_cast<int>(nf);
    const double r = (x - nf * kPio2Hi) - nf * kPio2Lo;
    const double z = r * r;
    // fdlibm __kernel_sin / __kernel_cos minimax coefficients
    const double ps = -1.66666666666666324348e-01 +
                      z * (8.33333333332248946124e-03 +
                           z * (-1.98412698298579493134e-04 +
                                z * (2.75573137070700676789e-06 +
                                     z * (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10))));
    const double pc = 4.16666666666666019037e-02 +
                      z * (-1.38888888888741095749e-03 +
                           z * (2.48015872894767294178e-05 +
                                z * (-2.75573143513906633035e-07 +
                                     z * (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11))));
    const double sr = r + r * z * ps;
    const double cr = 1.0 - 0.5 * z + z * z * pc;
    const unsigned q = static_cast<unsigned>(n) & 3u;
    const double s = (q & 1u) ? cr : sr;
    const double c = (q & 1u) ? sr : cr;
    const double sign_s = (q & 2u) ? -1.0 : 1.0;
    const double sign_c = ((q + 1u) & 2u) ? -1.0 : 1.0;
    return {sign_s * s, sign_c * c};
}

}  // namespace camtrack
