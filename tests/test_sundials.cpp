// Tests of the RAII layer around CVODE (src/numerics/sundials.*), each against a closed form.
#include "numerics/sundials.hpp"

#include <gtest/gtest.h>

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace fs = fiberstick::sundials;

namespace {

// y' = -k y
struct Decay : fs::OdeSystem {
    double k = 1.5;
    std::size_t size() const override { return 1; }
    void rhs(double, const double* y, double* ydot) override { ydot[0] = -k * y[0]; }
};

// x'' = -w^2 x as (x, v), with an analytic Jacobian.
struct Oscillator : fs::OdeSystem {
    double w = 2.0;
    std::size_t size() const override { return 2; }
    void rhs(double, const double* y, double* ydot) override {
        ydot[0] = y[1];
        ydot[1] = -w * w * y[0];
    }
    bool has_jacobian() const override { return true; }
    void jacobian(double, const double*, const double*, double* J) override {
        J[0 + 0 * 2] = 0.0;     // d x'/dx
        J[1 + 0 * 2] = -w * w;  // d v'/dx
        J[0 + 1 * 2] = 1.0;     // d x'/dv
        J[1 + 1 * 2] = 0.0;     // d v'/dv
    }
};

// Ball under gravity as (h, v); roots: h (ground) and, optionally, v (apex).
struct Ball : fs::OdeSystem {
    double g = 9.81;
    std::size_t nroots = 1;
    std::size_t size() const override { return 2; }
    void rhs(double, const double* y, double* ydot) override {
        ydot[0] = y[1];
        ydot[1] = -g;
    }
    bool has_jacobian() const override { return true; }
    void jacobian(double, const double*, const double*, double* J) override { J[0 + 1 * 2] = 1.0; }
    std::size_t root_count() const override { return nroots; }
    void roots(double, const double* y, double* gout) override {
        gout[0] = y[0];
        if (nroots > 1) gout[1] = y[1];
    }
};

struct Boom : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// Decay whose callbacks misbehave on demand.
struct Faulty : Decay {
    bool throw_in_rhs = false;
    bool throw_in_roots = false;
    double t_fault = 0.5;
    int recoverable_left = 0;  // number of RecoverableErrors to throw once t > t_fault
    std::size_t root_count() const override { return 1; }
    void rhs(double t, const double* y, double* ydot) override {
        if (throw_in_rhs && t > t_fault) throw Boom("rhs exploded");
        if (recoverable_left > 0 && t > t_fault) {
            --recoverable_left;
            throw fs::RecoverableError("rhs cannot evaluate here");
        }
        Decay::rhs(t, y, ydot);
    }
    void roots(double t, const double* y, double* g) override {
        if (throw_in_roots && t > t_fault) throw Boom("roots exploded");
        g[0] = y[0] - 1e-9;  // never crosses in these tests
    }
};

std::vector<double> copy(std::span<const double> s) { return {s.begin(), s.end()}; }

class ByMethod : public ::testing::TestWithParam<fs::Method> {};

INSTANTIATE_TEST_SUITE_P(Methods, ByMethod, ::testing::Values(fs::Method::bdf, fs::Method::adams),
                         [](const auto& info) { return info.param == fs::Method::bdf ? "bdf" : "adams"; });

}  // namespace

TEST_P(ByMethod, ExponentialDecayMatchesClosedForm) {
    Decay sys;
    fs::Cvode cv(sys, GetParam());
    const double rtol = 1e-8;
    cv.set_tolerances(rtol, 1e-14);
    const std::array y0{2.0};
    cv.reinit(0.0, y0);
    const fs::Result r = cv.advance(1.0);
    EXPECT_EQ(r.status, fs::Status::reached);
    EXPECT_EQ(r.t, 1.0);
    EXPECT_EQ(cv.t(), 1.0);
    const double exact = 2.0 * std::exp(-sys.k);
    EXPECT_NEAR(cv.state()[0], exact, 10 * rtol * exact);

    const fs::Stats st = cv.stats();
    EXPECT_GT(st.steps, 10);
    EXPECT_GE(st.rhs_evals, st.steps);
    EXPECT_EQ(st.root_evals, 0);
    EXPECT_GT(st.nonlinear_iters, 0);
    EXPECT_GT(st.jacobian_evals, 0);  // difference-quotient Jacobian of the dense solver

    cv.reinit(0.0, y0);
    EXPECT_EQ(cv.stats().steps, 0);
    EXPECT_EQ(cv.stats().jacobian_evals, 0);
}

TEST_P(ByMethod, HarmonicOscillatorWithJacobian) {
    Oscillator sys;
    fs::Cvode cv(sys, GetParam());
    EXPECT_EQ(cv.method(), GetParam());
    EXPECT_EQ(cv.size(), 2u);
    const std::array atol{1e-12, 1e-12};
    cv.set_tolerances(1e-10, atol);
    cv.set_max_steps(100000);
    const std::array y0{1.0, 0.0};
    cv.reinit(0.0, y0);
    const double w = sys.w;
    const double e0 = 0.5 * w * w;  // 0.5 v^2 + 0.5 w^2 x^2
    for (int i = 1; i <= 20; ++i) {
        const double t = 0.5 * i;
        ASSERT_EQ(cv.advance(t).status, fs::Status::reached);
        const auto y = cv.state();
        EXPECT_NEAR(y[0], std::cos(w * t), 1e-7) << "t = " << t;
        EXPECT_NEAR(y[1], -w * std::sin(w * t), 2e-7) << "t = " << t;
        const double e = 0.5 * y[1] * y[1] + 0.5 * w * w * y[0] * y[0];
        EXPECT_NEAR(e, e0, 1e-7 * e0) << "t = " << t;
    }
    EXPECT_GT(cv.stats().jacobian_evals, 0);

    const std::array wrong{1e-12};
    EXPECT_THROW(cv.set_tolerances(1e-10, wrong), std::invalid_argument);
}

TEST_P(ByMethod, OneStepModeAdvancesMonotonically) {
    Oscillator sys;
    fs::Cvode cv(sys, GetParam());
    cv.set_tolerances(1e-8, 1e-10);
    const std::array y0{1.0, 0.0};
    cv.reinit(0.0, y0);
    double t_prev = 0.0;
    int steps = 0;
    while (cv.t() < 1.0) {
        const fs::Result r = cv.step(1.0);
        ASSERT_EQ(r.status, fs::Status::reached);
        ASSERT_GT(r.t, t_prev);
        t_prev = r.t;
        ++steps;
        EXPECT_NEAR(cv.state()[0], std::cos(sys.w * r.t), 1e-6);
    }
    EXPECT_EQ(cv.stats().steps, steps);
}

// The interpolant inside the last step (CVodeGetDky) follows the closed form, its first
// derivative is the right-hand side, and its ends are the step's states.
TEST_P(ByMethod, InterpolantInsideTheLastStepFollowsTheClosedForm) {
    Oscillator sys;
    fs::Cvode cv(sys, GetParam());
    cv.set_tolerances(1e-10, 1e-12);
    const std::array y0{1.0, 0.0};
    cv.reinit(0.0, y0);
    std::array<double, 2> y{}, dy{};
    for (int i = 0; i < 40; ++i) {
        const double t0 = cv.t();
        ASSERT_EQ(cv.step(10.0).status, fs::Status::reached);
        const double t1 = cv.t();
        EXPECT_GT(cv.next_step(), 0.0);
        cv.dky(t1, 0, y);
        EXPECT_EQ(y[0], cv.state()[0]);
        for (double f : {0.0, 0.3, 0.7}) {
            const double t = t0 + f * (t1 - t0);
            cv.dky(t, 0, y);
            cv.dky(t, 1, dy);
            EXPECT_NEAR(y[0], std::cos(sys.w * t), 1e-7) << t;
            EXPECT_NEAR(dy[0], y[1], 1e-6) << t;                       // x' = v
            EXPECT_NEAR(dy[1], -sys.w * sys.w * y[0], 1e-6) << t;     // v' = -w^2 x
        }
    }
    std::array<double, 1> wrong{};
    EXPECT_THROW(cv.dky(cv.t(), 0, wrong), std::invalid_argument);
    EXPECT_THROW(cv.dky(cv.t() + 1.0, 0, y), fs::CvodeError);  // outside the last step
}

TEST(Sundials, FallingBallRootAtClosedForm) {
    Ball sys;
    fs::Cvode cv(sys);
    cv.set_tolerances(1e-10, 1e-12);
    const double h = 10.0;
    const std::array y0{h, 0.0};
    cv.reinit(0.0, y0);
    const fs::Result r = cv.advance(10.0);
    ASSERT_TRUE(r.root_found());
    ASSERT_EQ(r.roots.size(), 1u);
    EXPECT_EQ(r.roots[0], -1);
    EXPECT_NEAR(r.t, std::sqrt(2 * h / sys.g), 1e-10);
    EXPECT_NEAR(cv.state()[0], 0.0, 1e-9);
    EXPECT_NEAR(cv.state()[1], -std::sqrt(2 * h * sys.g), 1e-8);
    EXPECT_GT(cv.stats().root_evals, 0);
}

TEST(Sundials, RootDirectionFilterIgnoresRisingCrossing) {
    Ball sys;
    sys.nroots = 2;  // ground h = 0 and apex v = 0
    const double h0 = -1.0, v0 = 10.0;
    const double disc = std::sqrt(v0 * v0 + 2 * sys.g * h0);
    const double t_rise = (v0 - disc) / sys.g, t_apex = v0 / sys.g, t_fall = (v0 + disc) / sys.g;
    const std::array y0{h0, v0};

    fs::Cvode cv(sys);
    cv.set_tolerances(1e-10, 1e-12);
    EXPECT_EQ(cv.root_count(), 2u);

    // Both directions: rising ground crossing, apex, falling ground crossing.
    cv.reinit(0.0, y0);
    fs::Result r = cv.advance(10.0);
    ASSERT_TRUE(r.root_found());
    EXPECT_NEAR(r.t, t_rise, 1e-10);
    EXPECT_EQ(r.roots[0], +1);
    EXPECT_EQ(r.roots[1], 0);
    r = cv.advance(10.0);
    ASSERT_TRUE(r.root_found());
    EXPECT_NEAR(r.t, t_apex, 1e-10);
    EXPECT_EQ(r.roots[0], 0);
    EXPECT_EQ(r.roots[1], -1);

    // Ground: falling only; apex: both.
    const std::array<int, 2> dirs{-1, 0};
    cv.set_root_directions(dirs);
    cv.reinit(0.0, y0);
    r = cv.advance(10.0);
    ASSERT_TRUE(r.root_found());
    EXPECT_NEAR(r.t, t_apex, 1e-10);
    EXPECT_EQ(r.roots[1], -1);
    r = cv.advance(10.0);
    ASSERT_TRUE(r.root_found());
    EXPECT_NEAR(r.t, t_fall, 1e-10);
    EXPECT_EQ(r.roots[0], -1);
    EXPECT_EQ(r.roots[1], 0);

    const std::array<int, 1> bad{-1};
    EXPECT_THROW(cv.set_root_directions(bad), std::invalid_argument);
}

TEST(Sundials, BouncingBallRestartsOnTheSurface) {
    // Elastic bounces: impacts at t* (1 + 2k), t* = sqrt(2h/g). Restart exactly on the root.
    Ball sys;
    fs::Cvode cv(sys);
    cv.set_tolerances(1e-10, 1e-12);
    cv.set_no_inactive_root_warn();
    const std::array<int, 1> falling{-1};
    cv.set_root_directions(falling);
    const double h = 2.0, ts = std::sqrt(2 * h / sys.g);
    std::array y{h, 0.0};
    cv.reinit(0.0, y);
    ::testing::internal::CaptureStderr();
    for (int k = 0; k < 5; ++k) {
        const fs::Result r = cv.advance(100.0);
        ASSERT_TRUE(r.root_found());
        EXPECT_NEAR(r.t, ts * (1 + 2 * k), 1e-9) << "bounce " << k;
        y = {cv.state()[0], -cv.state()[1]};
        cv.reinit(r.t, y);
    }
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
}

TEST(Sundials, StopTimeIsReArmedByReinitAndCanBeCleared) {
    Decay sys;
    fs::Cvode reference(sys);
    const std::array y0{1.0};
    reference.reinit(0.0, y0);
    reference.advance(1.0);
    const double y_ref = reference.state()[0];

    fs::Cvode cv(sys);
    cv.set_stop_time(0.5);
    for (int run = 0; run < 2; ++run) {
        cv.reinit(0.0, y0);
        fs::Result r = cv.advance(1.0);
        EXPECT_EQ(r.status, fs::Status::stop_time_reached);
        EXPECT_EQ(r.t, 0.5);
        r = cv.advance(1.0);  // disarmed once reached
        EXPECT_EQ(r.status, fs::Status::reached);
        EXPECT_EQ(r.t, 1.0);
    }
    cv.reinit(0.0, y0);
    EXPECT_EQ(cv.advance(0.25).status, fs::Status::reached);  // stop time still armed, not reached
    cv.clear_stop_time();
    cv.reinit(0.0, y0);
    const fs::Result r = cv.advance(1.0);
    EXPECT_EQ(r.status, fs::Status::reached);
    EXPECT_EQ(cv.state()[0], y_ref);  // same steps as an integrator that never had a stop time

    // Backward integration after clearing works too.
    cv.reinit(1.0, y0);
    EXPECT_EQ(cv.advance(0.0).status, fs::Status::reached);
    EXPECT_NEAR(cv.state()[0], std::exp(sys.k), 1e-4 * std::exp(sys.k));
}

TEST(Sundials, TooMuchWorkThrowsCvodeErrorWithContext) {
    Oscillator sys;
    fs::Cvode cv(sys);
    cv.set_tolerances(1e-10, 1e-12);
    cv.set_max_steps(5);
    const std::array y0{1.0, 0.0};
    cv.reinit(0.0, y0);
    ::testing::internal::CaptureStderr();
    try {
        cv.advance(1000.0);
        FAIL() << "no exception";
    } catch (const fs::CvodeError& e) {
        const std::string msg = e.what();
        EXPECT_EQ(e.flag_name(), "CV_TOO_MUCH_WORK");
        EXPECT_EQ(e.function(), "CVode");
        EXPECT_LT(e.flag(), 0);
        EXPECT_GT(e.t(), 0.0);
        EXPECT_LT(e.t(), 1000.0);
        EXPECT_EQ(e.t(), cv.t());
        ASSERT_EQ(e.state().size(), 2u);
        EXPECT_EQ(e.state(), copy(cv.state()));
        EXPECT_NE(msg.find("CV_TOO_MUCH_WORK"), std::string::npos) << msg;
        EXPECT_NE(msg.find(fmt::format("t = {}", e.t())), std::string::npos) << msg;
        EXPECT_NE(msg.find(fmt::format("[{}, {}]", e.state()[0], e.state()[1])), std::string::npos) << msg;
        EXPECT_NE(msg.find("mxstep"), std::string::npos) << msg;  // CVODE's own message, captured
        EXPECT_NE(msg.find("largest weighted local errors"), std::string::npos) << msg;
        const fiberstick::NumericalError& base = e;  // catchable as the project's numerical error
        EXPECT_EQ(std::string(base.what()), msg);
    }
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");  // nothing printed by CVODE

    // Still usable after reinit.
    cv.set_max_steps(0);  // default 500
    cv.reinit(0.0, y0);
    EXPECT_EQ(cv.advance(1.0).status, fs::Status::reached);
    EXPECT_NEAR(cv.state()[0], std::cos(2.0), 1e-7);
}

TEST(Sundials, SettingErrorsThrowCvodeError) {
    Decay sys;
    fs::Cvode cv(sys);
    try {
        cv.set_tolerances(-1.0, 1e-9);
        FAIL() << "no exception";
    } catch (const fs::CvodeError& e) {
        EXPECT_EQ(e.function(), "CVodeSStolerances");
        EXPECT_EQ(e.flag_name(), "CV_ILL_INPUT");
        EXPECT_NE(std::string(e.what()).find("CVodeSStolerances"), std::string::npos);
    }
    const std::array y0{1.0, 2.0};
    EXPECT_THROW(cv.reinit(0.0, y0), std::invalid_argument);
}

TEST_P(ByMethod, ExceptionFromCallbackIsRethrownAndIntegratorReusable) {
    for (const bool in_roots : {false, true}) {
        SCOPED_TRACE(in_roots ? "roots" : "rhs");
        Faulty sys;
        sys.throw_in_rhs = !in_roots;
        sys.throw_in_roots = in_roots;
        fs::Cvode cv(sys, GetParam());
        cv.set_tolerances(1e-8, 1e-12);
        const std::array y0{1.0};
        cv.reinit(0.0, y0);
        try {
            cv.advance(2.0);
            FAIL() << "no exception";
        } catch (const Boom& e) {
            EXPECT_STREQ(e.what(), in_roots ? "roots exploded" : "rhs exploded");
        }
        EXPECT_GE(cv.t(), 0.0);
        EXPECT_LE(cv.t(), 2.0);

        sys.throw_in_rhs = sys.throw_in_roots = false;
        cv.reinit(0.0, y0);
        EXPECT_EQ(cv.advance(2.0).status, fs::Status::reached);
        EXPECT_NEAR(cv.state()[0], std::exp(-2.0 * sys.k), 1e-7);
    }
}

TEST(Sundials, RecoverableErrorMakesCvodeRetry) {
    Faulty sys;
    sys.recoverable_left = 3;
    fs::Cvode cv(sys);
    cv.set_tolerances(1e-8, 1e-12);
    const std::array y0{1.0};
    cv.reinit(0.0, y0);
    EXPECT_EQ(cv.advance(1.0).status, fs::Status::reached);
    EXPECT_EQ(sys.recoverable_left, 0);
    EXPECT_NEAR(cv.state()[0], std::exp(-sys.k), 1e-7);

    // Persistent: CVODE creeps towards t_fault with ever smaller steps and gives up; the
    // CvodeError quotes the callback.
    sys.recoverable_left = 1000000;
    cv.reinit(0.0, y0);
    try {
        cv.advance(1.0);
        FAIL() << "no exception";
    } catch (const fs::CvodeError& e) {
        EXPECT_NE(std::string(e.what()).find("last recoverable callback failure: rhs cannot evaluate here"),
                  std::string::npos)
            << e.what();
        EXPECT_EQ(e.flag_name(), "CV_TOO_MUCH_WORK");
        EXPECT_LE(e.t(), 0.5);
        EXPECT_GT(e.t(), 0.4);
    }

    // Failing at the very first evaluation.
    sys.t_fault = -1.0;
    cv.reinit(0.0, y0);
    try {
        cv.advance(1.0);
        FAIL() << "no exception";
    } catch (const fs::CvodeError& e) {
        EXPECT_EQ(e.flag_name(), "CV_FIRST_RHSFUNC_ERR");
        EXPECT_NE(std::string(e.what()).find("rhs cannot evaluate here"), std::string::npos) << e.what();
        EXPECT_EQ(e.t(), 0.0);
    }
}

TEST_P(ByMethod, ReinitReuseIsBitIdentical) {
    Oscillator sys;
    auto run = [](fs::Cvode& cv, std::span<const double> y0) {
        cv.reinit(0.0, y0);
        std::vector<double> out;
        for (int i = 1; i <= 10; ++i) {
            cv.advance(0.7 * i);
            out.insert(out.end(), cv.state().begin(), cv.state().end());
        }
        return std::pair{out, cv.stats().steps};
    };
    const std::array a{1.0, 0.0}, b{-0.3, 5.0};
    fs::Cvode cv(sys, GetParam());
    cv.set_tolerances(1e-9, 1e-12);
    const auto first = run(cv, a);
    const auto second = run(cv, a);
    run(cv, b);  // a different run in between
    const auto third = run(cv, a);
    EXPECT_EQ(first, second);  // exact comparison of doubles: bit-identical
    EXPECT_EQ(first, third);

    fs::Cvode fresh(sys, GetParam());
    fresh.set_tolerances(1e-9, 1e-12);
    EXPECT_EQ(first, run(fresh, a));

    // reinit from the integrator's own state (aliasing) is allowed
    cv.reinit(0.0, cv.state());
    EXPECT_EQ(cv.advance(0.1).status, fs::Status::reached);
}

TEST(Sundials, MovedIntegratorKeepsWorkingAndCanSwitchSystems) {
    Ball ball;
    Oscillator osc;
    fs::Cvode a(ball);
    a.set_tolerances(1e-10, 1e-12);
    fs::Cvode cv = std::move(a);  // callbacks are bound to the heap state, not to the object
    const std::array y0{10.0, 0.0};
    cv.reinit(0.0, y0);
    ASSERT_TRUE(cv.advance(10.0).root_found());
    EXPECT_NEAR(cv.t(), std::sqrt(20.0 / ball.g), 1e-10);

    // Next phase: another system of the same size without roots.
    const std::array y1{1.0, 0.0};
    cv.reinit(osc, 0.0, y1);
    EXPECT_EQ(cv.root_count(), 0u);
    EXPECT_EQ(&cv.system(), &osc);
    EXPECT_EQ(cv.advance(1.0).status, fs::Status::reached);
    EXPECT_NEAR(cv.state()[0], std::cos(osc.w), 1e-8);

    Decay wrong_size;
    EXPECT_THROW(cv.reinit(wrong_size, 0.0, std::array{1.0}), std::invalid_argument);
}

TEST(Sundials, RaiiHandles) {
    fs::Context ctx;
    ASSERT_TRUE(ctx);
    fs::Vector v(3, ctx);
    ASSERT_EQ(v.size(), 3u);
    EXPECT_EQ(v.data()[2], 0.0);
    v.data()[1] = 4.0;
    fs::Vector w = std::move(v);
    EXPECT_FALSE(v);  // NOLINT(bugprone-use-after-move)
    EXPECT_EQ(v.size(), 0u);
    EXPECT_EQ(w.span()[1], 4.0);
    fs::DenseMatrix A(3, 3, ctx);
    fs::DenseLinearSolver ls(w, A, ctx);
    fs::CvodeMemory mem(fs::Method::adams, ctx);
    EXPECT_TRUE(A && ls && mem);
}
