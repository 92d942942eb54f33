// Internal to firmware/src: the pair helpers (two doubles per operation) the
// step's chain passes and the limiter's kernels share.  Internal linkage (an
// unnamed namespace), as when they were local to controller.cpp: each unit
// that includes this header inlines them.
#pragma once

#include <cstdint>

#include "camtrack/fastmath.hpp"

namespace camtrack {
namespace {
// not std::fmax (may become a libm call on baseline x86-64), not a plain
// ternary (may become a data-dependent jump): fastmath's MAXSD/MINSD
inline double maxd(double a, double b) { return fastmath::maxs(a, b); }
inline double mind(double a, double b) { return fastmath::mins(a, b); }
inline double trunc_to(double v, double inv_q, double q) {
    return static_cast<double>(static_cast<long long>(v * inv_q)) * q;
}

// The step works on pairs of doubles (d2: SSE2 on x86-64, NEON on AArch64, two
// scalars elsewhere; see fastmath.hpp).  Six joint values are three pairs.
using fastmath::abs2;
using fastmath::d2;
using fastmath::i2;
using fastmath::max2;
using fastmath::min2;
using fastmath::splat;

inline d2 load2(const double* p) {
    d2 v;
    __builtin_memcpy(&v, p, sizeof v);
    return v;
}
inline void store2(double* p, d2 v) { __builtin_memcpy(p, &v, sizeof v); }
/// flags | (c ? bit : 0) without a branch (the conditions differ from input to input)
inline std::uint16_t flag_if(std::uint16_t flags, bool c, unsigned bit) {
    return static_cast<std::uint16_t>(flags | (static_cast<unsigned>(c) * bit));
}
constexpr long long kSignBit = static_cast<long long>(0x8000000000000000ULL);
inline i2 splat_i(long long a) { return i2{a, a}; }
inline d2 lo2(d2 a) { return d2{a[0], a[0]}; }  // (a0, a0)
inline d2 hi2(d2 a) { return d2{a[1], a[1]}; }  // (a1, a1)

}  // namespace
}  // namespace camtrack
