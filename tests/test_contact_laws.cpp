// JKR normal law against contact.md sections 2-3 (closed forms, key points, test vectors).
#include "impact/contact_laws.hpp"
#include "impact/contact_setup.hpp"

#include <boost/math/quadrature/gauss_kronrod.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

using namespace fiberstick;

TEST(JkrLaw, KeyPoints) {
    // separation under displacement control: x = 6^(-2/3), delta = -1, F = -5/9
    EXPECT_NEAR(jkr::overlap(jkr::x_fold), -1.0, 1e-15);
    EXPECT_NEAR(jkr::force(jkr::x_fold), -5.0 / 9.0, 1e-15);
    EXPECT_NEAR(jkr::overlap_slope(jkr::x_fold), 0.0, 1e-14);
    // maximum tension: x = 2^(-2/3), delta = -0.480750, F = -1 (and dF/dx = 0 there)
    EXPECT_NEAR(jkr::overlap(jkr::x_max_tension), -0.480750, 1e-6);
    EXPECT_NEAR(jkr::force(jkr::x_max_tension), -1.0, 1e-15);
    // first touch: delta = 0 at x = (2/3)^(2/3), F = -8/9
    EXPECT_NEAR(jkr::x_first_touch, std::pow(2.0 / 3.0, 2.0 / 3.0), 1e-15);
    EXPECT_NEAR(jkr::overlap(jkr::x_first_touch), 0.0, 1e-15);
    EXPECT_NEAR(jkr::force(jkr::x_first_touch), -8.0 / 9.0, 1e-15);
    // zero load: x = 1, delta = 2/3 6^(1/3)
    EXPECT_NEAR(jkr::overlap(1.0), 2.0 / 3.0 * std::cbrt(6.0), 1e-15);
    EXPECT_EQ(jkr::force(1.0), 0.0);
}

TEST(JkrLaw, DimensionalFormsAgree) {
    // F = 4Ea^3/(3R) - 4 sqrt(pi gamma E a^3), delta = a^2/R - 2 sqrt(pi gamma a / E)
    const double R = 1e-6, E = 1e9, g = 0.05;
    const double a0 = std::cbrt(9 * std::numbers::pi * g * R * R / E);
    const double FC = 3 * std::numbers::pi * g * R;
    const double dC = a0 * a0 / (2 * jkr::cbrt6 * R);
    for (double x : {0.31, 0.5, 0.8, 1.0, 2.0, 10.0}) {
        const double a = x * a0;
        const double F = 4 * E * a * a * a / (3 * R) - 4 * std::sqrt(std::numbers::pi * g * E * a * a * a);
        const double d = a * a / R - 2 * std::sqrt(std::numbers::pi * g * a / E);
        EXPECT_NEAR(jkr::force(x) * FC, F, 1e-12 * std::abs(F) + 1e-20) << x;
        EXPECT_NEAR(jkr::overlap(x) * dC, d, 1e-12 * std::abs(d) + 1e-22) << x;
    }
}

TEST(JkrLaw, TestVectors) {
    // contact.md section 2: R = 1 um, E* = 1 GPa, gamma = 0.05 J/m^2
    const double R = 1e-6, E = 1e9, g = 0.05;
    const double a0 = std::cbrt(9 * std::numbers::pi * g * R * R / E);
    const double FC = 3 * std::numbers::pi * g * R;
    const double dC = a0 * a0 / (2 * jkr::cbrt6 * R);
    EXPECT_NEAR(a0, 1.122331e-7, 1e-13);
    EXPECT_NEAR(FC, 4.712389e-7, 1e-13);
    EXPECT_NEAR(dC, 3.465994e-9, 1e-15);
    EXPECT_NEAR(jkr::contact_radius(1.0) * a0, 1.082224e-7, 1e-13);
    EXPECT_NEAR(jkr::force(jkr::contact_radius(1.0)) * FC, -9.481084e-8, 1e-14);
    EXPECT_NEAR(jkr::contact_radius(10.0) * a0, 2.151431e-7, 1e-13);
    EXPECT_NEAR(jkr::force(jkr::contact_radius(10.0)) * FC, 8.274873e-6, 1e-12);
}

TEST(JkrLaw, InversionRoundTrip) {
    // delta -> x -> delta from -1 to 1e6, 1e-12 relative (absolute near delta = 0)
    int n = 0;
    for (double d = -1.0; d <= 1e6; d = d < 1.0 ? d + 1e-3 : d * 1.01, ++n) {
        const double x = jkr::contact_radius(d);
        ASSERT_GE(x, jkr::x_fold);
        EXPECT_NEAR(jkr::overlap(x), d, 1e-12 * std::max(1.0, std::abs(d))) << d;
    }
    EXPECT_GT(n, 3000);
    // x -> delta -> x on the stable branch away from the fold, where x is well conditioned
    for (double x = 0.35; x < 500.0; x *= 1.05)
        EXPECT_NEAR(jkr::contact_radius(jkr::overlap(x)), x, 1e-11 * x) << x;
    // below the fold (rounding) clamps
    EXPECT_EQ(jkr::contact_radius(-1.0 - 1e-12), jkr::x_fold);
}

namespace {
double work_along_curve(double x_from, double x_to) {
    // independent of curve_energy: Gauss-Kronrod quadrature of F d delta = F(x) delta'(x) dx
    auto f = [](double x) { return jkr::force(x) * jkr::overlap_slope(x); };
    return boost::math::quadrature::gauss_kronrod<double, 61>::integrate(f, x_from, x_to, 10, 1e-15);
}
}  // namespace

TEST(JkrLaw, CycleEnergies) {
    // contact.md section 3, in F_C delta_C
    const double x0 = jkr::x_first_touch;
    EXPECT_NEAR(jkr::curve_energy(jkr::x_fold) - jkr::curve_energy(x0), 0.935503, 1e-6);
    EXPECT_NEAR(jkr::curve_energy(jkr::x_max_tension) - jkr::curve_energy(x0), 0.462014, 1e-6);
    EXPECT_NEAR(jkr::curve_energy(jkr::x_fold) - jkr::curve_energy(1.0), 1.542585, 1e-6);
    EXPECT_NEAR(-jkr::curve_energy(x0), 0.846613, 1e-6);  // snap-on at delta = 0 from x = 0
    // the closed-form antiderivative agrees with quadrature of the force law to 1e-13
    for (double x : {jkr::x_fold, jkr::x_max_tension, x0, 1.0, 3.0, 20.0})
        EXPECT_NEAR(jkr::curve_energy(x) - jkr::curve_energy(x0), work_along_curve(x0, x), 1e-12 * (1 + std::abs(jkr::curve_energy(x))));
    // F_C delta_C = 2.5933 gamma a0^2 (contact.md section 3)
    EXPECT_NEAR(3 * std::numbers::pi / (2 * jkr::cbrt6), 2.5933, 1e-4);
}

TEST(ContactSetup, AlphaFromRestitution) {
    EXPECT_EQ(impact::alpha_from_restitution(1.0), 0.0);
    EXPECT_GT(impact::alpha_from_restitution(0.5), impact::alpha_from_restitution(0.9));
    // e -> 0: alpha -> sqrt(5)
    EXPECT_NEAR(impact::alpha_from_restitution(1e-300), std::sqrt(5.0), 2e-3);
}

TEST(JkrLaw, DashpotFactorMatchesTheDimensionalStiffness) {
    // eta_N delta' in units of F_C with eta_N = alpha sqrt(m k_N), k_N = 4/3 E a (contact.md section 4):
    // per unit alpha and normalised speed that is sqrt(k_N delta_C / F_C); check it from SI values.
    const double R = 1.7e-6, E = 2.3e9, g = 0.04;
    const double a0 = std::cbrt(9 * std::numbers::pi * g * R * R / E);
    const double FC = 3 * std::numbers::pi * g * R;
    const double dC = a0 * a0 / (2 * std::cbrt(6.0) * R);
    for (double x : {0.31, 0.6, 1.0, 2.5, 40.0}) {
        const double kN = 4.0 / 3.0 * E * x * a0;
        const double q = std::sqrt(x);
        EXPECT_NEAR(impact::JkrLaw::at(q).c, std::sqrt(kN * dC / FC), 1e-14 * std::sqrt(kN * dC / FC)) << x;
        // and the other pieces of the law in the q variable against the x forms
        EXPECT_NEAR(impact::JkrLaw::at(q).F, jkr::force(x), 1e-13 * (1 + std::abs(jkr::force(x))));
        EXPECT_NEAR(impact::JkrLaw::overlap(q), jkr::overlap(x), 1e-13 * (1 + std::abs(jkr::overlap(x))));
        EXPECT_NEAR(impact::JkrLaw::at(q).g, jkr::overlap_slope(x) * 2 * q, 1e-12 * (1 + std::abs(jkr::overlap_slope(x))));
    }
}
