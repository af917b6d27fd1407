// The dedicated Dormand-Prince integrator against closed forms.
#include "numerics/dopri5.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>

using namespace fiberstick::numerics;
using Vec2 = Eigen::Matrix<double, 2, 1>;

namespace {
struct Oscillator {  // y'' = -y
    void operator()(const Vec2& y, Vec2& f) const { f << y[1], -y[0]; }
};
}  // namespace

TEST(Dopri5, HarmonicOscillatorToTolerance) {
    for (bool predictive : {false, true}) {  // with the elementary and with the predictive step control
        for (double rtol : {1e-6, 1e-9, 1e-12}) {
            Dopri5<2, Oscillator> ode(Oscillator{}, {rtol, rtol * 1e-3, 100000, 0.0, predictive});
            ode.init(0.0, Vec2(1.0, 0.0));
            while (ode.s() < 10.0) ASSERT_EQ(ode.step(), StepStatus::ok);
            const double s = ode.s();
            EXPECT_NEAR(ode.y()[0], std::cos(s), 100 * rtol) << rtol << " predictive " << predictive;
            EXPECT_NEAR(ode.y()[1], -std::sin(s), 100 * rtol) << rtol << " predictive " << predictive;
        }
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

namespace {
struct FadingToAStop {  // y = sqrt(1 - s): the rate -1/(2y) grows without bound as y fades to 0
    void operator()(const Vec2& y, Vec2& f) const { f << -0.5 / y[0], 1.0; }
};
struct RunStats {
    std::int64_t steps, rejected, evals;
    double worst;  // largest error against the closed form along the way (its start is 1)
};
template <class Rhs, class Exact>
RunStats run_to(Rhs rhs, Vec2 y0, double rtol, bool predictive, double s_end, Exact exact) {
    Dopri5<2, Rhs> ode(rhs, {rtol, rtol * 1e-3, 100000, 0.0, predictive});
    ode.init(0.0, y0);
    double worst = 0.0;
    while (ode.s() < s_end) {
        EXPECT_EQ(ode.step(), StepStatus::ok);
        worst = std::max(worst, std::abs(ode.y()[0] - exact(ode.s())));
    }
    return {ode.stats().steps, ode.stats().rejected, ode.stats().rhs_evals, worst};
}
}  // namespace

TEST(Dopri5, PredictiveControlMeetsAGrowingErrorWithFewerRejections) {
    // Up to y = 1e-3 of its start: the elementary controller lags one step behind the growing
    // error and has about every third attempt rejected. The predictive one rejects and evaluates
    // less for an error of the same class (the end is ill-conditioned: both lose digits there;
    // at equal error it needs ~12 % fewer evaluations: 714 for 3e-6 against ~815 by the
    // elementary one, interpolated between its rtol 1e-6 and 1e-9 runs).
    for (double rtol : {1e-6, 1e-9}) {
        auto exact = [](double s) { return std::sqrt(std::max(0.0, 1.0 - s)); };
        const double s_end = 1.0 - 1e-6;
        const RunStats plain = run_to(FadingToAStop{}, Vec2(1.0, 0.0), rtol, false, s_end, exact);
        const RunStats pred = run_to(FadingToAStop{}, Vec2(1.0, 0.0), rtol, true, s_end, exact);
        EXPECT_LT(pred.rejected, plain.rejected) << rtol;
        EXPECT_LT(pred.evals, plain.evals) << rtol;
        EXPECT_LT(pred.worst, 3.0 * plain.worst) << rtol;
        EXPECT_LT(plain.worst, 1e3 * std::sqrt(rtol)) << rtol;  // sanity: the closed form is followed
        std::printf("rtol %.0e: elementary %lld steps + %lld rejected (%lld evaluations, error %.2g); predictive %lld + "
                    "%lld (%lld, %.2g)\n",
                    rtol, (long long)plain.steps, (long long)plain.rejected, (long long)plain.evals, plain.worst,
                    (long long)pred.steps, (long long)pred.rejected, (long long)pred.evals, pred.worst);
    }
}
