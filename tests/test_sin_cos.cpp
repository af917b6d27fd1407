// numerics::sin_cos against libm (numerics/sin_cos.hpp): within 1 ulp of std::sin and std::cos for
// |x| <= 4 (the flight's polar angles), 2 ulp up to 1e5.
#include "numerics/sin_cos.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

using fiberstick::numerics::sin_cos;

namespace {

// |a - b| in units of the spacing of doubles at b (the smallest normal's spacing near 0)
double ulps(double a, double b) {
    const double spacing = std::max(std::nextafter(std::abs(b), INFINITY) - std::abs(b),
                                    std::numeric_limits<double>::denorm_min());
    return std::abs(a - b) / spacing;
}

}  // namespace

TEST(SinCos, WithinOneUlpOfLibmNearZeroTwoFarOut) {
    std::mt19937_64 rng(7);
    double worst_s = 0.0, worst_c = 0.0, bound = 1.0;
    auto check = [&](double x) {
        const auto [s, c] = sin_cos(x);
        const double es = ulps(s, std::sin(x)), ec = ulps(c, std::cos(x));
        worst_s = std::max(worst_s, es), worst_c = std::max(worst_c, ec);
        ASSERT_LE(es, bound) << "sin at x = " << x;
        ASSERT_LE(ec, bound) << "cos at x = " << x;
    };
    std::uniform_real_distribution<double> near(-4.0, 4.0), far(-1e5, 1e5);
    for (int i = 0; i < 400000; ++i) check(near(rng));
    // the quadrant boundaries and the zeros of sin and cos, where the reduced angle is small
    for (int k = -40; k <= 40; ++k) {
        const double b = k * (M_PI / 4);
        for (double d : {0.0, 1e-300, 1e-17, 1e-12, 1e-8, 1e-4})
            check(b + d), check(b - d), check(std::nextafter(b, INFINITY)), check(std::nextafter(b, -INFINITY));
    }
    std::printf("[sin_cos] |x| <= 10 pi: worst error against libm sin %.2f ulp, cos %.2f ulp\n", worst_s, worst_c);
    bound = 2.0;
    for (int i = 0; i < 100000; ++i) check(far(rng));
    std::printf("[sin_cos] |x| <= 1e5: sin %.2f ulp, cos %.2f ulp\n", worst_s, worst_c);
}

TEST(SinCos, ExactAtZeroAndOutsideTheRangeDefersToLibm) {
    EXPECT_EQ(sin_cos(0.0).sin, 0.0);
    EXPECT_EQ(sin_cos(0.0).cos, 1.0);
    EXPECT_EQ(sin_cos(1e6).sin, std::sin(1e6));
    EXPECT_EQ(sin_cos(-3e7).cos, std::cos(-3e7));
    EXPECT_TRUE(std::isnan(sin_cos(NAN).sin));
    EXPECT_TRUE(std::isnan(sin_cos(INFINITY).cos));
}
