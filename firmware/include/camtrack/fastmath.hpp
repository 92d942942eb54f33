// Deterministic, branch-light sin/cos for the control step.
//
// Why not std::sin: libm's sin/cos take input-dependent paths and cost about
// 50-100 instructions each; the step needs six pairs within a budget of
// ~1,500 instructions whose count must not depend on the input.  This is the
// classic scheme (Cody-Waite reduction by pi/2, then the fdlibm minimax
// polynomials on [-pi/4, pi/4]); tests/test_fastmath.cpp checks it against
// std::sin/std::cos over the whole joint range (|error| < 4e-16).
#pragma once

#if defined(__SSE2__)
#include <emmintrin.h>
#elif defined(__ARM_NEON) && defined(__aarch64__)
#include <arm_neon.h>
#endif

namespace camtrack {

struct SinCos {
    double s;
    double c;
};

namespace fastmath {

/// Two doubles processed lane by lane (GCC/Clang vector extension): SSE2 on
/// x86-64, NEON on AArch64, two scalar operations on targets without SIMD.
/// Comparisons give i2 masks (-1 = true, 0 = false) for the ?: select.
typedef double d2 __attribute__((vector_size(16)));
typedef long long i2 __attribute__((vector_size(16)));
typedef int i2x32 __attribute__((vector_size(8)));

inline d2 splat(double a) { return d2{a, a}; }

/// Lane-wise square root (one instruction where the target has it).
inline d2 sqrt2(d2 x) {
#if defined(__SSE2__)
    return reinterpret_cast<d2>(_mm_sqrt_pd(reinterpret_cast<__m128d>(x)));
#elif defined(__ARM_NEON) && defined(__aarch64__)
    return reinterpret_cast<d2>(vsqrtq_f64(reinterpret_cast<float64x2_t>(x)));
#else
    return d2{__builtin_sqrt(x[0]), __builtin_sqrt(x[1])};
#endif
}

/// Lane-wise a < b ? a : b and a > b ? a : b (so a NaN in a gives b), the
/// scalar ternaries' semantics; one instruction on SSE2 (MINPD/MAXPD are
/// defined exactly so).
inline d2 min2(d2 a, d2 b) {
#if defined(__SSE2__)
    return reinterpret_cast<d2>(_mm_min_pd(reinterpret_cast<__m128d>(a), reinterpret_cast<__m128d>(b)));
#else
    return a < b ? a : b;
#endif
}
inline d2 max2(d2 a, d2 b) {
#if defined(__SSE2__)
    return reinterpret_cast<d2>(_mm_max_pd(reinterpret_cast<__m128d>(a), reinterpret_cast<__m128d>(b)));
#else
    return a > b ? a : b;
#endif
}

/// Scalar a > b ? a : b and a < b ? a : b as one instruction (MAXSD/MINSD on
/// SSE2, the same semantics), never a branch: compilers sometimes turn the
/// ternary into a jump, which mispredicts where the order of a and b varies.
inline double maxs(double a, double b) {
#if defined(__SSE2__) && defined(__GNUC__)
    __asm__("maxsd %1, %0" : "+x"(a) : "x"(b));  // a = a > b ? a : b
    return a;
#else
    return a > b ? a : b;
#endif
}
inline double mins(double a, double b) {
#if defined(__SSE2__) && defined(__GNUC__)
    __asm__("minsd %1, %0" : "+x"(a) : "x"(b));  // a = a < b ? a : b
    return a;
#else
    return a < b ? a : b;
#endif
}

/// Lane-wise |a| (clears the sign bits).
inline d2 abs2(d2 a) {
    constexpr long long kMag = 0x7fffffffffffffffLL;
    return reinterpret_cast<d2>(reinterpret_cast<i2>(a) & i2{kMag, kMag});
}

/// Lane-wise truncation toward zero for |x| < 2^31 (through int32, exact).
inline d2 trunc2_i32(d2 x) { return __builtin_convertvector(__builtin_convertvector(x, i2x32), d2); }

/// sin and cos of two angles |x| < 1e5 (joint angles) at once, accuracy about
/// 1 ulp: Cody-Waite reduction by pi/2, the fdlibm minimax kernels on
/// [-pi/4, pi/4], and the quadrant n = round(2x/pi), read from the low bits
/// of the rounding constant's sum, selects and signs the kernels with masks:
/// no branch on x, no libm call.  The polynomials are evaluated in Estrin's
/// form (powers z^2, z^4 alongside the pairs of coefficients), which halves
/// their dependency chain against Horner's.  `flip` (sign bits) is xor-ed into
/// the sines: sincos2(x, s, c, sign bits of -1) gives sin(-x), cos(-x) without
/// a multiplication before the reduction (sin is odd bit for bit here).
inline void sincos2(d2 x, d2& s, d2& c, i2 flip = i2{0, 0}) {
    constexpr double kTwoOverPi = 6.36619772367581382433e-01;
    constexpr double kPio2Hi = 1.57079632673412561417e+00;
    constexpr double kPio2Lo = 6.07710050650619224932e-11;
    constexpr double kRound = 6755399441055744.0;
    constexpr long long kSign = static_cast<long long>(0x8000000000000000ULL);
    const d2 big = x * kTwoOverPi + kRound;
    const i2 n = reinterpret_cast<i2>(big);  // low bits: n mod 2^51, two's complement
    const d2 nf = big - kRound;
    const d2 r = (x - nf * kPio2Hi) - nf * kPio2Lo;
    const d2 z = r * r;
    const d2 z2 = z * z;
    const d2 z4 = z2 * z2;
    const d2 ps = ((-1.66666666666666324348e-01 + z * 8.33333333332248946124e-03) +
                   z2 * (-1.98412698298579493134e-04 + z * 2.75573137070700676789e-06)) +
                  z4 * (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10);
    const d2 pc = ((4.16666666666666019037e-02 + z * -1.38888888888741095749e-03) +
                   z2 * (2.48015872894767294178e-05 + z * -2.75573143513906633035e-07)) +
                  z4 * (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11);
    const i2 sr = reinterpret_cast<i2>(r + (r * z) * ps);
    const i2 cr = reinterpret_cast<i2>((1.0 - 0.5 * z) + z2 * pc);
    // n odd: swap the kernels (xor swap under the mask: sr ^ t = cr, cr ^ t = sr)
    const i2 t = (sr ^ cr) & -(n & 1);
    const i2 si = (sr ^ t) ^ (((n << 62) & kSign) ^ flip);  // n & 2: sin negative
    const i2 ci = (cr ^ t) ^ (((n + 1) << 62) & kSign);     // (n + 1) & 2: cos negative
    s = reinterpret_cast<d2>(si);
    c = reinterpret_cast<d2>(ci);
}

}  // namespace fastmath

/// sin and cos of one angle (|x| < 1e5): lane 0 of fastmath::sincos2, so
/// the scalar and the two-lane code give the same values by construction.
inline SinCos fast_sincos(double x) {
    fastmath::d2 s, c;
    fastmath::sincos2(fastmath::d2{x, x}, s, c);
    return {s[0], c[0]};
}

}  // namespace camtrack
