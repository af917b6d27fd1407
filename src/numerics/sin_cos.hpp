#pragma once
// Sine and cosine of one angle together, inline, for the flight's polar flow samples (every
// right-hand side needs both of its polar angle; libm's sincos cost ~120 instructions a call there,
// 4 % of the clean-fiber default run). Within 1 ulp of std::sin / std::cos for |x| <= 4 and 2 ulp for
// |x| <= 1e5 (test_sin_cos); libm's beyond.
//
// Cody & Waite (1980) reduction x = k pi/2 + r, |r| <= pi/4, with pi/2 split in three parts (the
// first two with 33 significant bits, so k times them is exact for |k| < 2^20), then the Taylor
// polynomials of sin and cos on |r| <= pi/4 through r^17 and r^18 (truncation < 1e-19), the cosine's
// leading 1 - r^2/2 summed with its rounding error carried (as fdlibm's __kernel_cos).
#include <cmath>

namespace fiberstick::numerics {

struct SinCos {
    double sin, cos;
};

inline SinCos sin_cos(double x) {
    constexpr double two_over_pi = 0.63661977236758134308;
    constexpr double p1 = 1.57079632673412561417e+00;  // pi/2: first 33 bits
    constexpr double p2 = 6.07710050630396597660e-11;  // next 33 bits
    constexpr double p3 = 2.02226624879595063154e-21;  // the rest
    if (!(std::abs(x) <= 1e5)) return {std::sin(x), std::cos(x)};  // (also NaN, inf)
    const double k = std::nearbyint(x * two_over_pi);
    const double r = ((x - k * p1) - k * p2) - k * p3;
    const double z = r * r;
    // sin r = r + r^3 S(z), cos r = 1 - z/2 + z^2 C(z) (Taylor coefficients)
    const double S =
        -1.0 / 6 + z * (1.0 / 120 + z * (-1.0 / 5040 + z * (1.0 / 362880 + z * (-1.0 / 39916800 +
        z * (1.0 / 6227020800 + z * (-1.0 / 1307674368000 + z * (1.0 / 355687428096000)))))));
    const double C =
        1.0 / 24 + z * (-1.0 / 720 + z * (1.0 / 40320 + z * (-1.0 / 3628800 + z * (1.0 / 479001600 +
        z * (-1.0 / 87178291200 + z * (1.0 / 20922789888000 + z * (-1.0 / 6402373705728000)))))));
    const double s = r + r * z * S;
    const double hz = 0.5 * z, w = 1.0 - hz;
    const double c = w + (((1.0 - w) - hz) + z * z * C);
    switch (static_cast<long>(k) & 3) {
        case 0: return {s, c};
        case 1: return {c, -s};
        case 2: return {-s, -c};
        default: return {-c, s};
    }
}

}  // namespace fiberstick::numerics
