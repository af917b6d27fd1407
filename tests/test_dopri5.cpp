// The dedicated Dormand-Prince integrator against closed forms.
#include "numerics/dopri5.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

using namespace fiberstick::numerics;
using Vec2 = Eigen::Matrix<double, 2, 1>;

namespace {
struct Oscillator {  // y'' = -y
    void operator()(const Vec2& y, Vec2& f) const { f << y[1], -y[0]; }
};
}  // namespace

TEST(Dopri5, HarmonicOscillatorToTolerance) {
    for (double rtol : {1e-6, 1e-9, 1e-12}) {
        Dopri5<2, Oscillator> ode(Oscillator{}, {rtol, rtol * 1e-3, 100000, 0.0});
        ode.init(0.0, Vec2(1.0, 0.0));
        while (ode.s() < 10.0) ASSERT_EQ(ode.step(), StepStatus::ok);
        const double s = ode.s();
        EXPECT_NEAR(ode.y()[0], std::cos(s), 100 * rtol) << rtol;
        EXPECT_NEAR(ode.y()[1], -std::sin(s), 100 * rtol) << rtol;
    }
}

TEST(Dopri5, EventLocationIsAccurateToTheMethod) {
    // y = cos s crosses 0 at pi/2; y' = -sin s crosses 0 at pi
    Dopri5<2, Oscillator> ode(Oscillator{}, {1e-12, 1e-15, 100000, 0.0});
    ode.init(0.0, Vec2(1.0, 0.0));
    int found = 0;
    while (found < 2) {
        ASSERT_EQ(ode.step(), StepStatus::ok);
        if (found == 0 && ode.y_prev()[0] > 0 && ode.y()[0] <= 0) {
            const auto at = ode.locate(0, 0.0);
            EXPECT_NEAR(at.s, std::numbers::pi / 2, 1e-11);
            EXPECT_NEAR(at.y[1], -1.0, 1e-11);
            ++found;
        }
        if (found == 1 && ode.y_prev()[1] < 0 && ode.y()[1] >= 0) {
            const auto at = ode.locate(1, 0.0);
            EXPECT_NEAR(at.s, std::numbers::pi, 1e-11);
            ++found;
        }
    }
}

TEST(Dopri5, FifthOrderConvergenceWithFixedSteps) {
    // error of one fixed-step run over [0, 1] falls by ~2^5 per halving of h
    auto error_with = [](int n) {
        // rtol = atol = 1: every step is accepted; a fresh integrator per step keeps h = 1/n fixed
        double s = 0.0;
        Vec2 y(1.0, 0.0);
        for (int k = 0; k < n; ++k) {
            Dopri5<2, Oscillator> one(Oscillator{}, {1.0, 1.0, 1, 1.0 / n});
            one.init(s, y);
            EXPECT_EQ(one.step(), StepStatus::ok);
            s = one.s(), y = one.y();
        }
        return std::abs(y[0] - std::cos(1.0));
    };
    const double e1 = error_with(10), e2 = error_with(20), e3 = error_with(40);
    EXPECT_NEAR(std::log2(e1 / e2), 5.0, 0.3);
    EXPECT_NEAR(std::log2(e2 / e3), 5.0, 0.3);
}

TEST(Dopri5, ReportsTooManySteps) {
    Dopri5<2, Oscillator> ode(Oscillator{}, {1e-12, 1e-15, 3, 0.0});
    ode.init(0.0, Vec2(1.0, 0.0));
    StepStatus st = StepStatus::ok;
    for (int k = 0; k < 5 && st == StepStatus::ok; ++k) st = ode.step();
    EXPECT_EQ(st, StepStatus::too_many_steps);
}
