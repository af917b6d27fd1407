// The 8th-order Dormand-Prince integrator against closed forms.
#include "numerics/dop853.hpp"
#include "numerics/dopri5.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

using namespace fiberstick::numerics;
using Vec1 = Eigen::Matrix<double, 1, 1>;
using Vec2 = Eigen::Matrix<double, 2, 1>;

namespace {
struct Oscillator {  // y'' = -y
    void operator()(const Vec2& y, Vec2& f) const { f << y[1], -y[0]; }
};
struct Blowup {  // y' = y^2, y(0) = 1/2: y = 1 / (2 - s)
    void operator()(const Vec1& y, Vec1& f) const { f[0] = y[0] * y[0]; }
};
}  // namespace

TEST(Dop853, HarmonicOscillatorToTolerance) {
    for (double rtol : {1e-6, 1e-9, 1e-12}) {
        Dop853<2, Oscillator> ode(Oscillator{}, {rtol, rtol * 1e-3, 100000, 0.0});
        ode.init(0.0, Vec2(1.0, 0.0));
        while (ode.s() < 10.0) ASSERT_EQ(ode.step(), StepStatus::ok);
        const double s = ode.s();
        EXPECT_NEAR(ode.y()[0], std::cos(s), 100 * rtol) << rtol;
        EXPECT_NEAR(ode.y()[1], -std::sin(s), 100 * rtol) << rtol;
    }
}

TEST(Dop853, FewerStepsThanDopri5AtTightTolerance) {
    auto steps = [](auto ode) {
        ode.init(0.0, Vec2(1.0, 0.0));
        while (ode.s() < 20.0) EXPECT_EQ(ode.step(), StepStatus::ok);
        return ode.stats().rhs_evals;
    };
    const Dopri5Settings set{1e-10, 1e-13, 100000, 0.0};
    EXPECT_LT(2 * steps(Dop853<2, Oscillator>(Oscillator{}, set)), steps(Dopri5<2, Oscillator>(Oscillator{}, set)));
}

TEST(Dop853, EighthOrderConvergenceWithFixedSteps) {
    // error of a fixed-step run over [0, 1] of a nonlinear equation falls by ~2^8 per halving of h
    auto error_with = [](int n) {
        double s = 0.0;
        Vec1 y(0.5);
        for (int k = 0; k < n; ++k) {  // rtol = atol = 1: every step is accepted
            Dop853<1, Blowup> one(Blowup{}, {1.0, 1.0, 1, 1.0 / n});
            one.init(s, y);
            EXPECT_EQ(one.step(), StepStatus::ok);
            s = one.s(), y = one.y();
        }
        return std::abs(y[0] - 1.0);
    };
    const double e1 = error_with(4), e2 = error_with(8), e3 = error_with(16);
    EXPECT_NEAR(std::log2(e1 / e2), 8.0, 0.6);
    EXPECT_NEAR(std::log2(e2 / e3), 8.0, 0.6);
}

TEST(Dop853, EventLocationIsAccurateToTheMethod) {
    // y = cos s crosses 0 at pi/2; y' = -sin s crosses 0 at pi; at loose and tight tolerances,
    // with the located states from full steps and from the dense output
    for (const EventState es : {EventState::full_step, EventState::dense_output})
    for (double rtol : {1e-6, 1e-12}) {
        Dop853<2, Oscillator> ode(Oscillator{}, {rtol, rtol * 1e-3, 100000, 0.0});
        ode.init(0.0, Vec2(1.0, 0.0));
        ode.set_event_state(es);
        const char* tag = es == EventState::full_step ? "full_step" : "dense_output";
        int found = 0;
        while (found < 3) {
            ASSERT_EQ(ode.step(), StepStatus::ok);
            if (found == 0 && ode.y_prev()[0] > 0 && ode.y()[0] <= 0) {
                const auto at = ode.locate(0, 0.0);
                EXPECT_NEAR(at.s, std::numbers::pi / 2, 10 * rtol) << tag;
                EXPECT_NEAR(at.y[0], 0.0, 1e-15) << tag;  // on the level (Newton with full steps, or set)
                EXPECT_NEAR(at.y[1], -1.0, 10 * rtol) << tag;
                EXPECT_NEAR(at.f[1], -at.y[0], 1e-15) << tag;  // f is the right-hand side at the located state
                ++found;
            }
            if (found == 1 && ode.y_prev()[1] < 0 && ode.y()[1] >= 0) {
                const auto at = ode.locate(1, 0.0);
                EXPECT_NEAR(at.s, std::numbers::pi, 10 * rtol) << tag;
                EXPECT_NEAR(at.y[0], -1.0, 10 * rtol) << tag;
                ++found;
            }
            // a general function: y0 - y1 = sqrt2 sin(s + pi/4) crosses 0 upward at 7 pi / 4 (dense output, then a full step)
            if (found == 2 && ode.y_prev()[0] - ode.y_prev()[1] < 0 && ode.y()[0] - ode.y()[1] >= 0) {
                const auto at = ode.locate_fn([](const Vec2& y, const Vec2&) { return y[0] - y[1]; });
                EXPECT_NEAR(at.s, 1.75 * std::numbers::pi, 10 * rtol) << tag;
                EXPECT_NEAR(at.y[0], std::cos(at.s), 10 * rtol) << tag;
                EXPECT_NEAR(at.y[1], -std::sin(at.s), 10 * rtol) << tag;
                EXPECT_NEAR(at.f[0], at.y[1], 1e-15) << tag;
                ++found;
            }
        }
    }
}

TEST(Dop853, ReportsTooManySteps) {
    Dop853<2, Oscillator> ode(Oscillator{}, {1e-12, 1e-15, 3, 0.0});
    ode.init(0.0, Vec2(1.0, 0.0));
    StepStatus st = StepStatus::ok;
    for (int k = 0; k < 5 && st == StepStatus::ok; ++k) st = ode.step();
    EXPECT_EQ(st, StepStatus::too_many_steps);
}

// A right-hand side that reads only its leading components (kInputs) gets stage states without
// the quadratures after them (zero there; only the steps' end states carry them), and the results
// are bit-identical to integrating the same system as a whole: the quadrature's values are
// combined from the stages' slopes either way.
namespace {
using Vec3 = Eigen::Matrix<double, 3, 1>;
struct OscillatorEnergy {  // y'' = -y and E' = y'^2 (a quadrature that reads nothing of itself)
    long* with_quadrature;
    void operator()(const Vec3& y, Vec3& f) const {
        f << y[1], -y[0], y[1] * y[1];
        if (y[2] != 0.0) ++*with_quadrature;
    }
};
struct OscillatorEnergyInputs : OscillatorEnergy {
    static constexpr int kInputs = 2;
};
template <template <int, class> class Integrator>
void quadratures_skipped_and_identical(int stages) {
    long whole_seen = 0, split_seen = 0;
    const Dopri5Settings set{1e-9, 1e-12, 100000, 0.0};
    Integrator<3, OscillatorEnergy> whole(OscillatorEnergy{&whole_seen}, set);
    Integrator<3, OscillatorEnergyInputs> split(OscillatorEnergyInputs{{&split_seen}}, set);
    whole.init(0.0, Vec3(1.0, 0.0, 0.0));
    split.init(0.0, Vec3(1.0, 0.0, 0.0));
    while (whole.s() < 10.0) {
        ASSERT_EQ(whole.step(), StepStatus::ok);
        ASSERT_EQ(split.step(), StepStatus::ok);
        ASSERT_EQ(whole.s(), split.s());
        for (int i = 0; i < 3; ++i) ASSERT_EQ(whole.y()[i], split.y()[i]) << i;
    }
    const auto& st = split.stats();
    ASSERT_EQ(st.rhs_evals, whole.stats().rhs_evals);
    // every attempt's intermediate stages saw the quadrature in the whole system, none in the split one
    const long attempts = st.steps + st.rejected;
    EXPECT_GE(whole_seen, attempts * (stages - 1));
    EXPECT_LE(split_seen, attempts + 1);
    // E(s) = s/2 - sin(2 s)/4
    const double s = split.s();
    EXPECT_NEAR(split.y()[2], 0.5 * s - 0.25 * std::sin(2.0 * s), 1e-7);
}
}  // namespace

TEST(Dop853, StagesSkipTheQuadraturesTheRightHandSideDoesNotRead) { quadratures_skipped_and_identical<Dop853>(12); }

// An event function marked as reading only the right-hand side's inputs (OnRhsInputs) is searched
// on those components of the dense output alone: the same root, bit for bit, as unmarked, and the
// located state still carries the quadrature.
TEST(Dop853, EventOnTheRightHandSidesInputsFindsTheSameRoot) {
    long seen = 0;
    const Dopri5Settings set{1e-9, 1e-12, 100000, 0.0};
    Dop853<3, OscillatorEnergyInputs> ode(OscillatorEnergyInputs{{&seen}}, set);
    ode.init(0.0, Vec3(1.0, 0.0, 0.0));
    int found = 0;
    while (ode.s() < 7.0) {
        ASSERT_EQ(ode.step(), StepStatus::ok);
        if ((ode.y_prev()[0] > 0.0) == (ode.y()[0] > 0.0)) continue;
        auto g = [](const Vec3& y) { return y[0]; };  // cos s: roots at pi/2, 3 pi/2
        const auto plain = ode.locate_fn_dense(g);
        const auto marked = ode.locate_fn_dense(OnRhsInputs{g});
        EXPECT_EQ(plain.s, marked.s);
        for (int i = 0; i < 3; ++i) EXPECT_EQ(plain.y[i], marked.y[i]) << i;
        const double root = (2 * found + 1) * std::numbers::pi / 2;
        EXPECT_NEAR(marked.s, root, 1e-8);
        EXPECT_NEAR(marked.y[2], 0.5 * root - 0.25 * std::sin(2.0 * root), 1e-7);  // the quadrature, E(s)
        ++found;
    }
    EXPECT_EQ(found, 2);
}
TEST(Dopri5, StagesSkipTheQuadraturesTheRightHandSideDoesNotRead) { quadratures_skipped_and_identical<Dopri5>(6); }
