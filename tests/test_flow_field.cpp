// Tests of the flow fields past the fiber (src/flight/flow_field.cpp, flow.md section 2). Each
// check is against a closed form (the flow.md formulas, transcribed here independently of the
// implementation's Cartesian form), a boundary condition of the model, or a conservation law.
#include "flight/efficiency.hpp"
#include "flight/flow_field.hpp"
#include "flight/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include "core/errors.hpp"

namespace fiberstick::flight {
namespace {

using Eigen::Vector2d;

::testing::AssertionResult Contains(const std::string& text, const std::string& part) {
    if (text.find(part) != std::string::npos) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << "\"" << text << "\" does not contain \"" << part << "\"";
}

constexpr double kDf = 10e-6;  // fiber diameter, m
constexpr double kA = 0.5 * kDf;
constexpr double kU = 0.2;  // m/s
constexpr double kPi = std::numbers::pi;

FlowSpec spec(FlowModel model, double solidity = 0.05) {
    FlowSpec f;
    f.model = model;
    f.velocity = kU;
    f.solidity = solidity;
    return f;
}

// Lamb at a given fiber Reynolds number Re = rho_g U0 d_f / mu (U0 = kU; the viscosity is set).
FlowSpec lamb_spec(double re) {
    FlowSpec f = spec(FlowModel::lamb);
    f.viscosity = f.gas_density * kU * kDf / re;
    return f;
}

// ---- flow.md section 2, transcribed: F and F' of each field ----
struct Profile {
    std::function<double(double)> F, dF;
};

Profile kuwabara_profile(double al) {
    const double ku = -0.5 * std::log(al) - 0.75 + al - al * al / 4.0;
    return {[=](double r) {
                return ((1 - al / 2) / r - (1 - al) * r - (al / 2) * r * r * r + 2 * r * std::log(r)) / (2 * ku);
            },
            [=](double r) {
                return (-(1 - al / 2) / (r * r) - (1 - al) - (3 * al / 2) * r * r + 2 * std::log(r) + 2) / (2 * ku);
            }};
}
Profile happel_profile(double al) {
    const double a2 = al * al, ha = -0.5 * std::log(al) - 0.5 * (1 - a2) / (1 + a2);
    return {[=](double r) {
                return (1 / ((1 + a2) * r) - ((1 - a2) / (1 + a2)) * r - (a2 / (1 + a2)) * r * r * r +
                        2 * r * std::log(r)) /
                       (2 * ha);
            },
            [=](double r) {
                return (-1 / ((1 + a2) * r * r) - (1 - a2) / (1 + a2) - 3 * a2 * r * r / (1 + a2) + 2 * std::log(r) +
                        2) /
                       (2 * ha);
            }};
}
Profile lamb_profile(double re) {
    const double la = 2.002 - std::log(re);
    return {[=](double r) { return (2 * r * std::log(r) - r + 1 / r) / (2 * la); },
            [=](double r) { return (2 * std::log(r) + 2 - 1 - 1 / (r * r)) / (2 * la); }};
}
Profile potential_profile() {
    return {[](double r) { return r - 1 / r; }, [](double r) { return 1 + 1 / (r * r); }};
}
Profile uniform_profile() {
    return {[](double r) { return r; }, [](double) { return 1.0; }};
}

// u_x = U0 [(F/rho) cos^2 + F' sin^2], u_y = U0 (F/rho - F') sin cos (polar form, with trig)
Vector2d polar_velocity(const Profile& p, const Vector2d& x) {
    const double r = x.norm() / kA, th = std::atan2(x.y(), x.x());
    const double c = std::cos(th), s = std::sin(th), F = p.F(r), dF = p.dF(r);
    return {kU * (F / r * c * c + dF * s * s), kU * (F / r - dF) * s * c};
}

struct Case {
    std::string label;
    FlowSpec flow;
    Profile profile;
    double rho_max;  // sample points in 1 <= rho <= rho_max
};

std::vector<Case> analytic_cases() {
    std::vector<Case> c;
    c.push_back({"uniform", spec(FlowModel::uniform), uniform_profile(), 10.0});
    c.push_back({"potential", spec(FlowModel::potential), potential_profile(), 10.0});
    for (double al : {0.01, 0.05, 0.2, 0.45}) {
        c.push_back({fmt::format("kuwabara a={}", al), spec(FlowModel::kuwabara, al), kuwabara_profile(al),
                     1.0 / std::sqrt(al)});
        c.push_back({fmt::format("happel a={}", al), spec(FlowModel::happel, al), happel_profile(al),
                     1.0 / std::sqrt(al)});
    }
    for (double re : {1e-3, 0.1, 1.0, 2.9})
        c.push_back({fmt::format("lamb Re={}", re), lamb_spec(re), lamb_profile(re), 4.0});
    return c;
}

// Random points in the annulus a_f <= r <= rho_max a_f (reproducible).
std::vector<Vector2d> annulus_points(double rho_min, double rho_max, int n, unsigned seed = 7) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> ur(rho_min, rho_max), ut(-kPi, kPi);
    std::vector<Vector2d> p;
    for (int k = 0; k < n; ++k) {
        const double r = ur(rng) * kA, t = ut(rng);
        p.emplace_back(r * std::cos(t), r * std::sin(t));
    }
    return p;
}

TEST(FlowField, NamesAndKinds) {
    EXPECT_EQ(make_flow_field(spec(FlowModel::kuwabara), kDf)->name(), "kuwabara");
    EXPECT_EQ(make_flow_field(spec(FlowModel::happel), kDf)->name(), "happel");
    EXPECT_EQ(make_flow_field(spec(FlowModel::potential), kDf)->name(), "potential");
    EXPECT_EQ(make_flow_field(spec(FlowModel::uniform), kDf)->name(), "uniform");
    EXPECT_EQ(make_flow_field(lamb_spec(0.5), kDf)->name(), "lamb");
    const auto k = make_flow_field(spec(FlowModel::kuwabara, 0.05), kDf);
    EXPECT_TRUE(k->is_cell());
    EXPECT_NEAR(k->cell_radius(), kA / std::sqrt(0.05), 1e-18);
    EXPECT_DOUBLE_EQ(k->fiber_radius(), kA);
    EXPECT_DOUBLE_EQ(k->velocity(), kU);
    EXPECT_FALSE(make_flow_field(spec(FlowModel::potential), kDf)->is_cell());
}

// The Cartesian implementation equals the flow.md polar form everywhere in the domain.
TEST(FlowField, VelocityMatchesPolarFormOfFlowMd) {
    for (const Case& c : analytic_cases()) {
        const auto f = make_flow_field(c.flow, kDf);
        for (const Vector2d& x : annulus_points(1.0, c.rho_max, 500)) {
            const Vector2d u = f->sample(x).velocity, ref = polar_velocity(c.profile, x);
            EXPECT_LT((u - ref).norm(), 1e-12 * kU * std::max(1.0, ref.norm() / kU)) << c.label;
        }
    }
}

TEST(FlowField, NoSlipOnTheFiberForViscousFields) {
    for (const Case& c : analytic_cases()) {
        if (c.label == "uniform" || c.label == "potential") continue;
        const auto f = make_flow_field(c.flow, kDf);
        double worst = 0.0;
        for (int k = 0; k < 360; ++k) {
            const double t = 2 * kPi * (k + 0.5) / 360;
            worst = std::max(worst, f->sample(Vector2d(kA * std::cos(t), kA * std::sin(t))).velocity.norm());
        }
        EXPECT_LT(worst, 1e-13 * kU) << c.label;
        EXPECT_NEAR(c.profile.F(1.0), 0.0, 1e-14) << c.label;
        EXPECT_NEAR(c.profile.dF(1.0), 0.0, 1e-14) << c.label;
    }
}

TEST(FlowField, PotentialFlowSlipsWithoutPenetratingAndIsUniformFarAway) {
    const auto f = make_flow_field(spec(FlowModel::potential), kDf);
    for (int k = 0; k < 360; ++k) {
        const double t = 2 * kPi * (k + 0.5) / 360;
        const Vector2d n(std::cos(t), std::sin(t));
        const FlowSample s = f->sample(kA * n);
        EXPECT_NEAR(s.velocity.dot(n), 0.0, 1e-14 * kU);                              // u_r = 0
        EXPECT_NEAR(s.velocity.norm(), 2 * kU * std::abs(std::sin(t)), 1e-14 * kU);  // |u| = 2 U0 |sin|
        EXPECT_NEAR(s.vorticity, 0.0, 1e-12 * kU / kA);                              // irrotational
        // far away: u - U0 x_hat = -U0 (a/r)^2 (cos 2t, sin 2t)
        const double r = 1e3 * kA;
        const Vector2d u = f->sample(r * n).velocity;
        EXPECT_NEAR(u.x(), kU * (1 - 1e-6 * std::cos(2 * t)), 1e-15);
        EXPECT_NEAR(u.y(), -kU * 1e-6 * std::sin(2 * t), 1e-15);
    }
    const Vector2d stag = f->sample(Vector2d(-kA, 0.0)).velocity;  // front stagnation point
    EXPECT_LT(stag.norm(), 1e-15);
}

TEST(FlowField, UniformIsUniform) {
    const auto f = make_flow_field(spec(FlowModel::uniform), kDf);
    for (const Vector2d& x : annulus_points(0.5, 10.0, 100)) {
        const FlowSample s = f->sample(x);
        EXPECT_EQ(s.velocity, Vector2d(kU, 0.0));
        EXPECT_EQ(s.gradient, Eigen::Matrix2d::Zero());
        EXPECT_NEAR(f->stream_function(x), kU * x.y(), 1e-15 * kU * kA);
    }
    EXPECT_DOUBLE_EQ(f->interception_efficiency(0.3), 1.3);
}

// Divergence-free: the trace of the analytic gradient vanishes (exactly by construction, checked
// to 1e-12 relative), and the gradient is the derivative of the velocity (central differences).
TEST(FlowField, GradientIsTheDerivativeAndTraceFree) {
    for (const Case& c : analytic_cases()) {
        const auto f = make_flow_field(c.flow, kDf);
        const double h = 1e-5 * kA;
        double worst_fd = 0.0, worst_fd_div = 0.0;
        for (const Vector2d& x : annulus_points(1.0, c.rho_max, 300)) {
            const FlowSample s = f->sample(x);
            const double scale = std::max(s.gradient.norm(), kU / kA * 1e-3);
            EXPECT_LE(std::abs(s.gradient.trace()), 1e-12 * scale) << c.label;
            Eigen::Matrix2d fd;
            for (int j = 0; j < 2; ++j) {
                const Vector2d e = Vector2d::Unit(j) * h;
                fd.col(j) = (f->sample(x + e).velocity - f->sample(x - e).velocity) / (2 * h);
            }
            worst_fd = std::max(worst_fd, (fd - s.gradient).norm() / (kU / kA));
            worst_fd_div = std::max(worst_fd_div, std::abs(fd.trace()) / (kU / kA));
            EXPECT_NEAR(s.vorticity, s.gradient(1, 0) - s.gradient(0, 1), 1e-14 * scale) << c.label;
        }
        EXPECT_LT(worst_fd, 1e-8) << c.label;
        EXPECT_LT(worst_fd_div, 1e-8) << c.label;
    }
}

// The analytic fields' closed-form vorticity gradient (used by the contact's expanded flow load)
// against central differences of the sampled vorticity (the grid field has no closed form: the
// expanded load estimates it from samples there).
TEST(FlowField, VorticityGradientIsTheDerivative) {
    for (const Case& c : analytic_cases()) {
        const auto f = make_flow_field(c.flow, kDf);
        const double h = 1e-5 * kA;
        double worst = 0.0;
        for (const Vector2d& x : annulus_points(1.0, c.rho_max, 300)) {
            const std::optional<Vector2d> g = f->vorticity_gradient(x);
            ASSERT_TRUE(g.has_value()) << c.label;
            Vector2d fd;
            for (int j = 0; j < 2; ++j) {
                const Vector2d e = Vector2d::Unit(j) * h;
                fd[j] = (f->sample(x + e).vorticity - f->sample(x - e).vorticity) / (2 * h);
            }
            worst = std::max(worst, (fd - *g).norm() / (kU / (kA * kA)));
        }
        EXPECT_LT(worst, 1e-7) << c.label;
        std::printf("[vorticity gradient] %-16s worst |closed form - central differences| %.1e U0/a_f^2\n", c.label.c_str(), worst);
    }
}

// u = (d psi/dy, -d psi/dx) by central differences of the stream function.
TEST(FlowField, VelocityIsTheCurlOfTheStreamFunction) {
    for (const Case& c : analytic_cases()) {
        const auto f = make_flow_field(c.flow, kDf);
        const double h = 1e-5 * kA;
        for (const Vector2d& x : annulus_points(1.0, c.rho_max, 300)) {
            const double dpdx = (f->stream_function(x + Vector2d(h, 0)) - f->stream_function(x - Vector2d(h, 0))) / (2 * h);
            const double dpdy = (f->stream_function(x + Vector2d(0, h)) - f->stream_function(x - Vector2d(0, h))) / (2 * h);
            const Vector2d u = f->sample(x).velocity;
            EXPECT_NEAR(u.x(), dpdy, 1e-9 * kU * c.rho_max) << c.label;
            EXPECT_NEAR(u.y(), -dpdx, 1e-9 * kU * c.rho_max) << c.label;
        }
        EXPECT_NEAR(f->stream_function(Vector2d(-2 * kA, 0.0)), 0.0, 1e-20) << c.label;  // the symmetry line
    }
}

// Cell boundary r = b: psi = U0 b sin(theta) = U0 y (both cell models), zero vorticity
// (Kuwabara's condition) and zero shear stress (Happel's condition).
TEST(FlowField, CellBoundaryConditions) {
    double worst_psi = 0.0;
    for (double al : {0.01, 0.05, 0.2, 0.3, 0.45}) {
        for (FlowModel m : {FlowModel::kuwabara, FlowModel::happel}) {
            const auto f = make_flow_field(spec(m, al), kDf);
            const double b = f->cell_radius();
            ASSERT_NEAR(b, kA / std::sqrt(al), 1e-15 * b);
            for (int k = 0; k < 360; ++k) {
                const double t = 2 * kPi * (k + 0.5) / 360;
                const Vector2d n(std::cos(t), std::sin(t)), tang(-n.y(), n.x());
                const Vector2d x = b * n;
                const double err = std::abs(f->stream_function(x) - kU * x.y()) / (kU * b);
                worst_psi = std::max(worst_psi, err);
                EXPECT_LT(err, 1e-13) << to_string(m) << " alpha " << al;
                const FlowSample s = f->sample(x);
                if (m == FlowModel::kuwabara) {
                    EXPECT_NEAR(s.vorticity, 0.0, 1e-12 * kU / kA) << "alpha " << al;
                } else {
                    const Eigen::Matrix2d strain = s.gradient + s.gradient.transpose();
                    EXPECT_NEAR(tang.dot(strain * n), 0.0, 1e-12 * kU / kA) << "alpha " << al;
                }
                EXPECT_TRUE(f->in_domain(x));
                EXPECT_FALSE(f->in_domain(x * (1 + 1e-9)));
            }
        }
    }
    std::cout << "cell boundary: max |psi - U0 y| / (U0 b) = " << worst_psi << "\n";
}

// The flight's early exit downstream rests on u_x >= 0 (drag relaxes V_x towards it). Every
// analytic field proves it from r = 1.01 a_f outwards; checked here against the sampled field on
// the whole domain, and refused where it cannot hold (at the wall, u_x = 0 for viscous fields
// and the proof's margin vanishes) or is not known (a grid).
TEST(FlowField, StreamwiseVelocityIsNonNegativeWhereProven) {
    for (const Case& c : analytic_cases()) {
        const auto f = make_flow_field(c.flow, kDf);
        ASSERT_TRUE(f->streamwise_velocity_nonnegative(1.01)) << c.label;
        EXPECT_TRUE(f->streamwise_velocity_nonnegative(1.5)) << c.label;
        EXPECT_FALSE(f->streamwise_velocity_nonnegative(1.0)) << c.label;
        const double rho_max = f->is_cell() ? f->cell_radius() / kA : std::hypot(f->x_extent(), f->y_extent()) / kA;
        double lowest = std::numeric_limits<double>::infinity();
        for (const Vector2d& x : annulus_points(1.01, rho_max, 4000))
            if (f->in_domain(x)) lowest = std::min(lowest, f->sample(x).velocity.x());
        EXPECT_GE(lowest, 0.0) << c.label;
    }
}

TEST(FlowField, MirrorAndForeAftSymmetry) {
    for (const Case& c : analytic_cases()) {
        const auto f = make_flow_field(c.flow, kDf);
        for (const Vector2d& x : annulus_points(1.0, c.rho_max, 200)) {
            const Vector2d u = f->sample(x).velocity;
            const Vector2d um = f->sample(Vector2d(x.x(), -x.y())).velocity;
            EXPECT_EQ(um.y(), -u.y()) << c.label;
            EXPECT_EQ(um.x(), u.x()) << c.label;
            EXPECT_EQ(f->stream_function(Vector2d(x.x(), -x.y())), -f->stream_function(x)) << c.label;
            // Stokes, potential and Oseen-inner fields are fore-aft symmetric
            const Vector2d uf = f->sample(Vector2d(-x.x(), x.y())).velocity;
            EXPECT_EQ(uf.x(), u.x()) << c.label;
            EXPECT_EQ(uf.y(), -u.y()) << c.label;
        }
    }
}

TEST(FlowField, InterceptionEfficiencyIsFOfOnePlusR) {
    for (const Case& c : analytic_cases())
        for (double R : {0.0, 1e-3, 0.05, 0.2, 0.5}) {
            const auto f = make_flow_field(c.flow, kDf);
            EXPECT_NEAR(f->interception_efficiency(R), c.profile.F(1 + R), 1e-14 * std::max(1.0, c.profile.F(1 + R)))
                << c.label << " R " << R;
        }
    // closed forms: potential (1+R) - 1/(1+R); Kuwabara small R: (1 - alpha) R^2 / Ku (F''(1) = 2 (1 - alpha) / Ku)
    EXPECT_NEAR(make_flow_field(spec(FlowModel::potential), kDf)->interception_efficiency(0.25), 1.25 - 0.8, 1e-15);
    const double al = 0.05, ku = -0.5 * std::log(al) - 0.75 + al - al * al / 4;
    const auto k = make_flow_field(spec(FlowModel::kuwabara, al), kDf);
    for (double R : {1e-2, 1e-3, 1e-4})
        EXPECT_NEAR(k->interception_efficiency(R) / ((1 - al) * R * R / ku), 1.0, 3 * R);
}

// ---- inlets and domains ----

// y at x = 0 on the streamline psi (bisection; psi(0, y) is increasing above the fiber).
double streamline_height_at_top(const FlowField& f, double psi, double y_hi) {
    double lo = f.fiber_radius(), hi = y_hi;
    for (int it = 0; it < 200; ++it) {
        const double mid = 0.5 * (lo + hi);
        (f.stream_function(Vector2d(0, mid)) < psi ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
}

TEST(FlowField, InletPointsCarryTheirStreamFunction) {
    for (const Case& c : analytic_cases()) {
        const auto f = make_flow_field(c.flow, kDf);
        const Inlet in = f->inlet();
        EXPECT_EQ(in.on_cell_boundary, f->is_cell()) << c.label;
        ASSERT_GT(in.y_max, kA) << c.label;
        const double psi_edge = kU * in.y_max;  // how the seeding code spans the window
        for (int k = -20; k <= 20; ++k) {
            const double psi = psi_edge * k / 20.0;
            const Vector2d p = f->inlet_point(psi);
            EXPECT_NEAR(f->stream_function(p), psi, 1e-13 * psi_edge) << c.label << " k " << k;
            EXPECT_TRUE(f->in_domain(p)) << c.label;
            if (in.on_cell_boundary) {
                EXPECT_NEAR(p.norm(), f->cell_radius(), 1e-14 * f->cell_radius()) << c.label;
                EXPECT_LE(p.x(), 0.0);
            } else {
                EXPECT_EQ(p.x(), in.x_inlet) << c.label;
                EXPECT_LE(std::abs(p.y()), f->y_extent());
            }
        }
        if (!in.on_cell_boundary) {
            // the window's edge streamline stays inside the box around the fiber, and downstream
            EXPECT_LT(streamline_height_at_top(*f, psi_edge, f->y_extent()), 0.99 * f->y_extent()) << c.label;
            EXPECT_GE(f->x_extent(), -in.x_inlet) << c.label;
            EXPECT_TRUE(f->in_domain(Vector2d(in.x_inlet, in.y_max)));
        }
    }
}

TEST(FlowField, OpenFieldInletPlanes) {
    EXPECT_DOUBLE_EQ(make_flow_field(spec(FlowModel::potential), kDf)->inlet().x_inlet, -10 * kA);
    EXPECT_DOUBLE_EQ(make_flow_field(spec(FlowModel::uniform), kDf)->inlet().x_inlet, -10 * kA);
    // Lamb: the inlet where the axis speed is U0, near rho = exp(La + 1/2)
    for (double re : {1e-4, 0.01, 0.1, 1.0, 2.99}) {
        const auto f = make_flow_field(lamb_spec(re), kDf);
        const double x_in = f->inlet().x_inlet, la = 2.002 - std::log(re);
        EXPECT_NEAR(f->sample(Vector2d(x_in, 0.0)).velocity.x(), kU, 1e-13 * kU) << re;
        // on the axis u_x / U0 = F / rho = (2 ln rho - 1 + 1/rho^2) / (2 La) = 1; exp(La + 1/2)
        // neglects the 1/rho^2 (relative shift 1/(2 rho^2): 3 % at Re = 3)
        const double rho = -x_in / kA, rho_approx = std::exp(la + 0.5);
        EXPECT_NEAR((2 * std::log(rho) - 1 + 1 / (rho * rho)) / (2 * la), 1.0, 1e-13) << re;
        EXPECT_NEAR(rho / rho_approx, 1.0, 1.0 / (rho_approx * rho_approx)) << re;
        EXPECT_LT(f->sample(Vector2d(0.7 * x_in, 0.0)).velocity.x(), kU) << re;
    }
}

// ---- validity ----

template <class Fn>
std::string input_error_of(Fn fn) {
    try {
        fn();
    } catch (const InputError& e) {
        return e.what();
    }
    ADD_FAILURE() << "no InputError";
    return {};
}

TEST(FlowField, RefusesConditionsOutsideTheModels) {
    for (FlowModel m : {FlowModel::kuwabara, FlowModel::happel}) {
        const std::string e = input_error_of([&] { make_flow_field(spec(m, 0.7), kDf); });
        EXPECT_TRUE(Contains(e, "flow.solidity = 0.7 is outside the cell model's validity (0, 0.5)"));
        for (double bad : {0.0, -0.1, 0.5, std::nan("")})
            EXPECT_TRUE(Contains(input_error_of([&] { make_flow_field(spec(m, bad), kDf); }), "flow.solidity"));
    }
    const std::string lamb = input_error_of([] { make_flow_field(lamb_spec(5.0), kDf); });
    EXPECT_TRUE(Contains(lamb, "flow.model = \"lamb\" is an Oseen solution for fiber Reynolds numbers up to about 1 "
                                "(refused above 3)"));
    EXPECT_TRUE(Contains(lamb, "Re = rho_g U0 d_f / mu = 5 "));
    EXPECT_NO_THROW(make_flow_field(lamb_spec(2.9), kDf));
    FlowSpec no_gas = lamb_spec(1.0);
    no_gas.gas_density = 0.0;
    EXPECT_TRUE(Contains(input_error_of([&] { make_flow_field(no_gas, kDf); }), "flow.gas_density = 0"));
    FlowSpec slow = spec(FlowModel::potential);
    slow.velocity = 0.0;
    EXPECT_TRUE(Contains(input_error_of([&] { make_flow_field(slow, kDf); }), "flow.velocity = 0 is out of range"));
    EXPECT_TRUE(Contains(input_error_of([] { make_flow_field(spec(FlowModel::kuwabara), -1e-6); }), "fiber.diameter = -1e-06 is out of range"));
    EXPECT_TRUE(Contains(input_error_of([] { make_flow_field(spec(FlowModel::grid), kDf); }), "flow.file"));
}

// ---- the gridded field ----

class GridFlow : public ::testing::Test {
protected:
    std::filesystem::path dir;
    void SetUp() override {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        dir = std::filesystem::temp_directory_path() /
              fmt::format("fiberstick_flow_{}_{}", static_cast<long>(::getpid()), info->name());
        std::filesystem::create_directories(dir);
    }
    void TearDown() override {
        std::error_code ec;
        std::filesystem::remove_all(dir, ec);
    }
    std::string write(const std::string& name, const std::string& text) {
        const std::string p = (dir / name).string();
        std::ofstream(p) << text;
        return p;
    }
    using Fn = std::function<Vector2d(const Vector2d&)>;
    // A grid file: header x,y,ux,uy (or `header`, whose columns are permuted accordingly).
    std::string write_grid(const std::string& name, const std::vector<double>& xs, const std::vector<double>& ys,
                           const Fn& u, bool zero_inside_fiber = false, bool shuffled = false) {
        std::vector<std::string> rows;
        for (double x : xs)
            for (double y : ys) {
                Vector2d v = u(Vector2d(x, y));
                if (zero_inside_fiber && x * x + y * y < kA * kA) v.setZero();
                rows.push_back(shuffled ? fmt::format("{:.17g},{:.17g}, {:.17g} ,{:.17g}", v.y(), x, v.x(), y)
                                        : fmt::format("{:.17g},{:.17g},{:.17g},{:.17g}", x, y, v.x(), v.y()));
            }
        if (shuffled) std::shuffle(rows.begin(), rows.end(), std::mt19937_64(3));
        std::string text = shuffled ? "# a shuffled grid\nuy,x, ux ,y\n" : "x,y,ux,uy\n";
        for (const auto& r : rows) text += r + "\n";
        return write(name, text);
    }
    std::unique_ptr<FlowField> grid_field(const std::string& path) {
        FlowSpec f = spec(FlowModel::grid);
        f.file = path;
        return make_flow_field(f, kDf);
    }
};

std::vector<double> uniform_nodes(double lo, double hi, int n) {
    std::vector<double> v(n);
    for (int i = 0; i < n; ++i) v[i] = lo + (hi - lo) * i / (n - 1);
    return v;
}

// A biquadratic field (degree <= 2 in x and in y) is reproduced exactly, on a stretched grid too.
TEST_F(GridFlow, ReproducesBiquadraticFieldsExactly) {
    auto u = [](const Vector2d& p) {
        const double X = p.x() / kA, Y = p.y() / kA;
        return Vector2d(2 + 0.1 * X + 0.05 * Y * Y + 0.02 * X * X * Y - 0.01 * X * X * Y * Y,
                        0.4 * X * Y - 0.1 * Y * Y + 0.2 * X * X);
    };
    auto grad = [](const Vector2d& p) {
        const double X = p.x() / kA, Y = p.y() / kA;
        Eigen::Matrix2d g;
        g << 0.1 + 0.04 * X * Y - 0.02 * X * Y * Y, 0.1 * Y + 0.02 * X * X - 0.02 * X * X * Y, 0.4 * Y + 0.4 * X,
            0.4 * X - 0.2 * Y;
        return Eigen::Matrix2d(g / kA);
    };
    std::vector<double> xs, ys;
    for (int i = 0; i <= 12; ++i) xs.push_back(kA * (-3.0 + 6.0 * std::pow(i / 12.0, 1.3)));
    for (int j = 0; j <= 9; ++j) ys.push_back(kA * (-2.5 + 5.0 * std::pow(j / 9.0, 0.8)));
    const auto f = grid_field(write_grid("quad.csv", xs, ys, u));
    for (const Vector2d& x : annulus_points(0.0, 2.4, 400)) {
        const FlowSample s = f->sample(x);
        EXPECT_LT((s.velocity - u(x)).norm(), 1e-12);
        EXPECT_LT((s.gradient - grad(x)).norm(), 1e-10 / kA);
        EXPECT_NEAR(s.vorticity, grad(x)(1, 0) - grad(x)(0, 1), 1e-10 / kA);
        // psi = integral of u_x dy from 0 (exact for the interpolant, a polynomial here)
        const double X = x.x() / kA, Y = x.y() / kA;
        const double psi = kA * ((2 + 0.1 * X) * Y + 0.05 * Y * Y * Y / 3 + 0.01 * X * X * Y * Y -
                                 0.01 * X * X * Y * Y * Y / 3);
        EXPECT_NEAR(f->stream_function(x), psi, 1e-17);
    }
    EXPECT_FALSE(f->in_domain(Vector2d(3.01 * kA, 0)));
    EXPECT_TRUE(f->in_domain(Vector2d(2.99 * kA, -2.49 * kA)));
    EXPECT_DOUBLE_EQ(f->x_extent(), xs.back());
    EXPECT_DOUBLE_EQ(f->y_extent(), 2.5 * kA);
    EXPECT_DOUBLE_EQ(f->inlet().y_max, 2.5 * kA);
    EXPECT_GT(f->inlet().x_inlet, xs.front());
    EXPECT_LT(f->inlet().x_inlet, xs[1]);
    EXPECT_FALSE(f->inlet().on_cell_boundary);
}

// Grids sampled from the analytic Kuwabara field (zeros inside the fiber, as a CFD export
// would have): error against the analytic field and its order under refinement.
TEST_F(GridFlow, ConvergesToTheAnalyticFieldAtThirdOrder) {
    const auto kuw = make_flow_field(spec(FlowModel::kuwabara, 0.05), kDf);
    auto u = [&](const Vector2d& p) { return Vector2d(kuw->sample(p).velocity); };
    const auto pts = annulus_points(2.0, 3.5, 2000);
    const auto near = annulus_points(1.0, 1.5, 2000, 11);
    std::vector<double> ev, eg, ep, en;
    for (int n : {33, 65, 129, 257}) {
        const auto nodes = uniform_nodes(-4 * kA, 4 * kA, n);
        const auto f = grid_field(write_grid(fmt::format("kuw{}.csv", n), nodes, nodes, u, true));
        double v = 0, g = 0, p = 0, nv = 0;
        for (const Vector2d& x : pts) {
            const FlowSample s = f->sample(x), r = kuw->sample(x);
            v = std::max(v, (s.velocity - r.velocity).norm() / kU);
            g = std::max(g, (s.gradient - r.gradient).norm() / (kU / kA));
            if (std::abs(x.x()) >= 2 * kA)  // psi along x = const lines that stay away from the fiber
                p = std::max(p, std::abs(f->stream_function(x) - kuw->stream_function(x)) / (kU * kA));
        }
        for (const Vector2d& x : near) nv = std::max(nv, (f->sample(x).velocity - kuw->sample(x).velocity).norm() / kU);
        ev.push_back(v), eg.push_back(g), ep.push_back(p), en.push_back(nv);
        std::cout << fmt::format("grid h = a_f/{}: max error (2 <= rho <= 3.5) velocity {:.3e} U0, gradient {:.3e} "
                                 "U0/a_f, psi {:.3e} U0 a_f; near the fiber (1 <= rho <= 1.5) velocity {:.3e} U0\n",
                                 (n - 1) / 8, v, g, p, nv);
    }
    for (std::size_t k = 0; k + 1 < ev.size(); ++k) {
        std::cout << fmt::format("  halving h: velocity error / {:.2f}, gradient / {:.2f}, psi / {:.2f}\n",
                                 ev[k] / ev[k + 1], eg[k] / eg[k + 1], ep[k] / ep[k + 1]);
        EXPECT_GT(ev[k] / ev[k + 1], 6.5);  // O(h^3)
        EXPECT_GT(eg[k] / eg[k + 1], 3.3);  // O(h^2)
        EXPECT_GT(ep[k] / ep[k + 1], 6.5);  // O(h^3)
    }
    EXPECT_LT(ev[1], 1e-3);  // h = a_f / 8
    EXPECT_LT(eg[1], 1e-2);
    EXPECT_LT(en[2], 0.05);  // next to the surface the kink at the wall limits the accuracy (O(h))
}

TEST_F(GridFlow, InterpolantGradientStreamFunctionAndInlet) {
    const auto kuw = make_flow_field(spec(FlowModel::kuwabara, 0.05), kDf);
    auto u = [&](const Vector2d& p) { return Vector2d(kuw->sample(p).velocity); };
    const auto nodes = uniform_nodes(-4 * kA, 4 * kA, 129);
    const auto f = grid_field(write_grid("kuw.csv", nodes, nodes, u, true));
    EXPECT_FALSE(f->streamwise_velocity_nonnegative(1.5));  // not known for data: no early exits
    // the gradient is the derivative of the interpolant (also across cell faces: C1)
    const double h = 1e-6 * kA;
    for (const Vector2d& x : annulus_points(1.0, 3.9, 500)) {
        const FlowSample s = f->sample(x);
        Eigen::Matrix2d fd;
        for (int j = 0; j < 2; ++j) {
            const Vector2d e = Vector2d::Unit(j) * h;
            fd.col(j) = (f->sample(x + e).velocity - f->sample(x - e).velocity) / (2 * h);
        }
        EXPECT_LT((fd - s.gradient).norm(), 1e-6 * kU / kA);
        const double dpdy = (f->stream_function(x + Vector2d(0, h)) - f->stream_function(x - Vector2d(0, h))) / (2 * h);
        EXPECT_NEAR(dpdy, s.velocity.x(), 1e-7 * kU);  // d psi/dy = u_x (exact for the interpolant)
        EXPECT_NEAR(f->sample(Vector2d(x.x(), -x.y())).velocity.y(), -s.velocity.y(), 1e-12 * kU);
    }
    // C1 across a cell face: value and gradient continuous
    const Vector2d face(nodes[70], 0.3 * kA), dx(1e-9 * kA, 0);
    EXPECT_LT((f->sample(face + dx).gradient - f->sample(face - dx).gradient).norm(), 1e-6 * kU / kA);
    // inlet plane at the upstream edge + 1% of a cell; psi(inlet_point(psi)) = psi
    const Inlet in = f->inlet();
    EXPECT_NEAR(in.x_inlet, -4 * kA + 0.01 * kA / 16, 1e-12 * kA);
    EXPECT_DOUBLE_EQ(in.y_max, 4 * kA);
    const double psi_top = f->stream_function(Vector2d(in.x_inlet, in.y_max));
    for (int k = -10; k <= 10; ++k) {
        const double psi = psi_top * k / 10.5;
        const Vector2d p = f->inlet_point(psi);
        EXPECT_EQ(p.x(), in.x_inlet);
        EXPECT_NEAR(f->stream_function(p), psi, 1e-13 * kU * kA);
        EXPECT_NEAR(f->stream_function(p), kuw->stream_function(p), 1e-6 * kU * kA);
    }
    // interception: psi on the circle r = (1 + R) a_f against F(1 + R); the circle is > 2 h from
    // the surface, so the O(h^3) accuracy of the smooth part holds
    for (double R : {0.2, 0.5, 1.0}) {
        const double ref = kuw->interception_efficiency(R), got = f->interception_efficiency(R);
        std::cout << fmt::format("grid h = a_f/16: interception R = {}: {:.8f} vs F(1+R) = {:.8f} (rel. {:.1e})\n", R,
                                 got, ref, got / ref - 1);
        EXPECT_NEAR(got / ref, 1.0, 1e-4) << R;
    }
}

// A stretched grid (spacing from a_f/24 to a_f/8): interpolates the nodes, is as accurate as
// its coarsest cells, and locates cells correctly everywhere (a wrong cell would show up as a
// large error: the Kuwabara field is not a polynomial).
TEST_F(GridFlow, StretchedGridsInterpolateTheNodes) {
    const auto kuw = make_flow_field(spec(FlowModel::kuwabara, 0.05), kDf);
    auto u = [&](const Vector2d& p) { return Vector2d(kuw->sample(p).velocity); };
    std::vector<double> xs, ys;
    for (int i = 0; i <= 96; ++i) {
        const double t = i / 96.0;
        xs.push_back(kA * (-4 + 8 * (t + 0.08 * std::sin(2 * kPi * t))));
        ys.push_back(kA * (-4 + 8 * (t - 0.06 * std::sin(2 * kPi * t))));
    }
    const auto f = grid_field(write_grid("stretched.csv", xs, ys, u, true));
    for (std::size_t i = 0; i < xs.size(); i += 5)
        for (std::size_t j = 0; j < ys.size(); j += 3) {
            const Vector2d x(xs[i], ys[j]);
            const Vector2d ref = x.squaredNorm() < kA * kA ? Vector2d::Zero() : u(x);
            EXPECT_LT((f->sample(x).velocity - ref).norm(), 1e-15 * kU) << i << " " << j;
        }
    double worst = 0.0;
    for (const Vector2d& x : annulus_points(2.0, 3.5, 3000))
        worst = std::max(worst, (f->sample(x).velocity - kuw->sample(x).velocity).norm() / kU);
    std::cout << fmt::format("stretched grid (h from a_f/24 to a_f/8): max velocity error {:.2e} U0\n", worst);
    EXPECT_LT(worst, 3e-5);
}

// ---- the grid's interpolation error estimate, and phi from a grid ----

// Kuwabara (solidity 0.05: cell radius b = 4.47 a_f) sampled on a uniform grid over the cell,
// [-4.5, 4.5]^2 a_f, zeros inside the fiber (as a CFD export would have).
constexpr double kBox = 4.5 * kA;

TEST_F(GridFlow, InterpolationErrorEstimateTracksTheTrueError) {
    const auto kuw = make_flow_field(spec(FlowModel::kuwabara, 0.05), kDf);
    EXPECT_EQ(kuw->interpolation_error(), 0.0);  // analytic fields: exact
    EXPECT_EQ(kuw->interpolation_error_near_fiber(), 0.0);
    auto u = [&](const Vector2d& p) { return Vector2d(kuw->sample(p).velocity); };
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> ud(-kBox, kBox);
    std::vector<Vector2d> pts;
    for (int k = 0; k < 200000; ++k) pts.emplace_back(ud(rng), ud(rng));
    // The true largest error, from 2e5 random points: in the estimate's bulk region, taken as
    // r >= a_f + 4 h (2 cells of the every-other-node grid), and next to the fiber, a_f <= r <
    // a_f + 4 h. Observed (U0):
    //   h        bulk: estimate  true     ratio    near: estimate  true     ratio
    //   a_f/8          1.31e-4   1.07e-4  1.23           4.01e-2   4.66e-2  0.86
    //   a_f/16         4.11e-5   3.02e-5  1.36           2.38e-2   2.16e-2  1.10
    //   a_f/32         7.92e-6   5.72e-6  1.38           1.37e-2   1.20e-2  1.14
    // On halving h the bulk error falls 3.5x and 5.3x, the estimate 3.2x and 5.2x: less than
    // the 8x of a third-order interpolant because the region r >= a_f + 4 h reaches closer to the
    // fiber, where the flow's third derivatives are larger; at a fixed distance, r >= 1.5 a_f, the
    // true error falls 8.7x and 8.0x (ConvergesToTheAnalyticFieldAtThirdOrder: 2 <= rho <= 3.5).
    // The near-fiber error is first order: it falls 2.2x and 1.8x, its estimate 1.7x and 1.7x.
    // (Between 2 h and 4 h from the surface the true error is up to 2.2e-5 U0 at a_f/32, 2.7x
    // the bulk estimate: the region the estimate leaves to the near-fiber number.)
    std::vector<double> est, truth;
    for (int n : {73, 145, 289}) {
        const double h = 2 * kBox / (n - 1);
        const auto nodes = uniform_nodes(-kBox, kBox, n);
        const auto f = grid_field(write_grid(fmt::format("kuw{}.csv", n), nodes, nodes, u, true));
        double bulk = 0, near = 0, fixed = 0;
        for (const Vector2d& x : pts) {
            const double r = x.norm();
            if (r < kA) continue;
            const double e = (f->sample(x).velocity - kuw->sample(x).velocity).norm();
            (r >= kA + 4 * h ? bulk : near) = std::max(r >= kA + 4 * h ? bulk : near, e);
            if (r >= 1.5 * kA) fixed = std::max(fixed, e);
        }
        const double eb = f->interpolation_error(), en = f->interpolation_error_near_fiber();
        std::cout << fmt::format("grid h = a_f/{}: estimated interpolation error {:.3e} U0 (true {:.3e}, ratio {:.2f}), "
                                 "near the fiber {:.3e} U0 (true {:.3e}, ratio {:.2f}); true error for r >= 1.5 a_f "
                                 "{:.3e} U0\n",
                                 (n - 1) / 9, eb / kU, bulk / kU, eb / bulk, en / kU, near / kU, en / near, fixed / kU);
        EXPECT_GT(eb / bulk, 1.0 / 3.0) << n;
        EXPECT_LT(eb / bulk, 3.0) << n;
        EXPECT_GT(en / near, 1.0 / 3.0) << n;
        EXPECT_LT(en / near, 3.0) << n;
        est.push_back(eb), truth.push_back(bulk);
    }
    for (std::size_t k = 0; k + 1 < est.size(); ++k) {
        const double fall = est[k] / est[k + 1], true_fall = truth[k] / truth[k + 1];
        EXPECT_GT(fall, 3.0) << k;
        EXPECT_NEAR(fall / true_fall, 1.0, 0.25) << k;  // falls as the true error does
    }
    // too few nodes to remove every other one (7 needed along each axis): unknown
    const auto nodes = uniform_nodes(-2 * kA, 2 * kA, 6);
    const auto small = grid_field(write_grid("small.csv", nodes, nodes, u, true));
    EXPECT_TRUE(std::isnan(small->interpolation_error()));
    EXPECT_TRUE(std::isnan(small->interpolation_error_near_fiber()));
}

// The analytic field `flow` with an optional perturbation of its velocity, seen through the
// geometry of the grid field `grid`: its box, exits and inlet plane, the particles labelled by the
// analytic stream function along that plane. The reference for the grid's own phi (same
// geometry: only the interpolation differs).
class AnalyticInGridBox final : public FlowField {
public:
    using Perturbation = std::function<Vector2d(const Vector2d&)>;
    AnalyticInGridBox(const FlowField& flow, const FlowField& grid, Perturbation du = {})
        : FlowField(flow.fiber_radius(), flow.velocity()), f_(flow), g_(grid), du_(std::move(du)) {}
    std::string name() const override { return "analytic_in_grid_box"; }
    FlowSample sample(const Vector2d& x) const override {
        FlowSample s = f_.sample(x);
        if (du_) {
            const double d = 1e-7 * kA;
            s.velocity += du_(x);
            for (int j = 0; j < 2; ++j)
                s.gradient.col(j) += (du_(x + Vector2d::Unit(j) * d) - du_(x - Vector2d::Unit(j) * d)) / (2 * d);
            s.vorticity = s.gradient(1, 0) - s.gradient(0, 1);
        }
        return s;
    }
    PolarFlowSample sample_polar(double gap, double phi) const override {
        return du_ ? FlowField::sample_polar(gap, phi) : f_.sample_polar(gap, phi);
    }
    double stream_function(const Vector2d& x) const override { return f_.stream_function(x); }
    bool in_domain(const Vector2d& x) const override { return g_.in_domain(x); }
    bool is_cell() const override { return false; }
    double x_extent() const override { return g_.x_extent(); }
    double y_extent() const override { return g_.y_extent(); }
    Inlet inlet() const override { return g_.inlet(); }
    Vector2d inlet_point(double psi) const override {  // bisection: psi increases along the plane
        const double x = g_.inlet().x_inlet;
        double lo = -g_.inlet().y_max, hi = g_.inlet().y_max;
        while (hi - lo > 1e-15 * kA) {
            const double mid = 0.5 * (lo + hi);
            (f_.stream_function(Vector2d(x, mid)) < psi ? lo : hi) = mid;
        }
        return {x, 0.5 * (lo + hi)};
    }
    double interception_efficiency(double R) const override { return f_.interception_efficiency(R); }

private:
    const FlowField& f_;
    const FlowField& g_;
    Perturbation du_;
};

// The grid's velocity in the geometry of the analytic cell model `cell` (inlet on the cell
// boundary r = b with psi = U0 y there, exit at r = b): phi against the cell model's own phi
// isolates the interpolation.
class GridInCell final : public FlowField {
public:
    GridInCell(const FlowField& grid, const FlowField& cell)
        : FlowField(cell.fiber_radius(), cell.velocity()), g_(grid), c_(cell) {}
    std::string name() const override { return "grid_in_cell"; }
    FlowSample sample(const Vector2d& x) const override { return g_.sample(x); }
    PolarFlowSample sample_polar(double gap, double phi) const override { return g_.sample_polar(gap, phi); }
    double stream_function(const Vector2d& x) const override { return c_.stream_function(x); }
    bool in_domain(const Vector2d& x) const override { return c_.in_domain(x); }
    bool is_cell() const override { return true; }
    double cell_radius() const override { return c_.cell_radius(); }
    double x_extent() const override { return c_.x_extent(); }
    double y_extent() const override { return c_.y_extent(); }
    Inlet inlet() const override { return c_.inlet(); }
    Vector2d inlet_point(double psi) const override { return c_.inlet_point(psi); }
    double interception_efficiency(double R) const override { return c_.interception_efficiency(R); }

private:
    const FlowField& g_;
    const FlowField& c_;
};

// A particle with St_a = tau_p U0 / a_f and R = d_p / d_f, no gravity.
ParticleInFlow particle_of(double stokes_radius, double interception) {
    ParticleInFlow p;
    p.stokes_radius = stokes_radius;
    p.stokes_diameter = 0.5 * stokes_radius;
    p.interception = interception;
    p.relaxation_time = stokes_radius * kA / kU;
    p.radius = interception * kA;
    return p;
}

double phi_of(const FlowField& flow, const ParticleInFlow& p) {
    FlightSolverSpec solver;
    solver.rtol = 1e-10;
    solver.atol = 1e-12;
    solver.max_steps = 10000000;
    TrajectoryIntegrator flight(flow, p, solver);
    return limiting_trajectories(flight, flow, 1e-9).phi;
}

// phi from a grid sampled from the Kuwabara field equals the Kuwabara phi to within a bound
// derived from the grid's reported interpolation error.
//
// Propagation: a velocity error e moves a particle across the streamlines by at most ~e T, T the
// flight time from the inlet to the fiber, so each limiting psi moves by <~ e L and
// phi = (psi_upper - psi_lower) / (2 U0 a_f) by <~ e L / (U0 a_f), L ~ 4.5 a_f the flight from the
// inlet to the fiber; errors confined to the band within ~4 h of the surface act only along the
// last stretch of the flight (<~ 1 a_f). So
//   |d phi| <= (C_b e_bulk + C_n e_near) / U0,   C_b = 5, C_n = 2,
// the e_near term only for particles that can enter the band ((1 + R) a_f < a_f + 4 sqrt(2) h).
// The sensitivity check: perturbing the analytic field's velocity coherently by eps U0 (eps =
// 1e-3) in the bulk (r >= a_f + 4 h) or in the band alone, with five shapes (uniform along x, along
// y, radially inward, tangential around the fiber, converging to the symmetry line
// -tanh(y / 0.05 a_f) e_y), gave |d phi / eps| <= 3.9 in the bulk (converging; tangential 3.3)
// and <= 0.97 in the band (radially inward; St_a = 0.05 at h = a_f/16; 0.17 for St_a = 2; 0.04 and
// 0 at a_f/32, where the band is thinner), hence C_b = 5 and C_n = 2 (x2 margin: the shapes are
// not exhaustive). Two of those are re-measured below.
//
// Observed (h = a_f/16, then a_f/32):
//   St_a = 2, R = 0.1 (Kuwabara cell phi = 0.36842721): grid velocity in the cell geometry -
//     cell phi = +5.9e-7, +8.6e-9 (likewise the grid as is against the analytic field in the
//     grid's box: +5.6e-7, +1.4e-8); bound 4.8e-2, 2.7e-2 (bulk term alone 2.1e-4, 4.0e-5).
//   St_a = 0.05, R = 0.2 (cell phi = 0.04109982): -9.4e-7, -6.5e-8 (box: -9.4e-7, -6.3e-8);
//     bound 4.8e-2, 4.0e-5 (the particle stays out of the band at a_f/32).
// Between the two spacings the phi error falls 70x and 15x (the bulk velocity error 5x).
// The reported error is a pessimistic measure for phi by 2-4 orders of magnitude: the
// interpolation errors alternate in sign from cell to cell and largely cancel along a flight, and
// the near-fiber maximum sits in the cells cut by the surface, which a particle centre at
// (1 + R) a_f does not reach.
//
// The grid as it is used (`fiberstick efficiency` with flow.model = "grid") seeds on its upstream
// edge, the plane x = -4.5 a_f, outside the cell, through the analytic continuation of the
// Kuwabara flow (faster there than U0: u_x = 1.0089 U0 at (-4.5, 0.37) a_f against 1.0039 U0 on
// the cell boundary). For St_a = 2 (relaxation length 2 a_f) particles keep that momentum: phi is
// 0.37170, 3.3e-3 (0.9 %) above the cell's; for St_a = 0.05, 6.5e-6. That is the inlet geometry,
// not the interpolation: a cell model cannot be exported on a box without it.
TEST_F(GridFlow, PhiMatchesTheAnalyticKuwabaraField) {
    const auto kuw = make_flow_field(spec(FlowModel::kuwabara, 0.05), kDf);
    auto u = [&](const Vector2d& p) { return Vector2d(kuw->sample(p).velocity); };
    constexpr double Cb = 5.0, Cn = 2.0;
    struct Grid {
        double h;
        std::unique_ptr<FlowField> field;
    };
    std::vector<Grid> grids;
    for (int n : {145, 289}) {  // h = a_f/16, a_f/32
        const auto nodes = uniform_nodes(-kBox, kBox, n);
        grids.push_back({2 * kBox / (n - 1), grid_field(write_grid(fmt::format("kuw{}.csv", n), nodes, nodes, u, true))});
    }
    for (const auto& [St, R] : {std::pair{2.0, 0.1}, std::pair{0.05, 0.2}}) {
        const ParticleInFlow p = particle_of(St, R);
        const double cell = phi_of(*kuw, p);
        for (const Grid& g : grids) {
            const double eb = g.field->interpolation_error() / kU, en = g.field->interpolation_error_near_fiber() / kU;
            const bool enters_band = R * kA < 4 * std::sqrt(2.0) * g.h;
            const double bound = Cb * eb + (enters_band ? Cn * en : 0.0), bulk_term = Cb * eb;
            const double grid = phi_of(*g.field, p);
            const AnalyticInGridBox box(*kuw, *g.field);
            const double ref_box = phi_of(box, p);
            const double in_cell = phi_of(GridInCell(*g.field, *kuw), p);
            std::cout << fmt::format(
                "St_a = {}, R = {}, h = a_f/{:.0f}: phi cell {:.9f}, grid in the cell {:.9f} ({:+.1e}); grid {:.9f}, "
                "analytic in the grid's box {:.9f} ({:+.1e}); bound {:.1e} (bulk term {:.1e}); box - cell {:+.2e}\n",
                St, R, kA / g.h, cell, in_cell, in_cell - cell, grid, ref_box, grid - ref_box, bound, bulk_term,
                ref_box - cell);
            EXPECT_LE(std::abs(in_cell - cell), bound) << St << " " << g.h / kA;
            EXPECT_LE(std::abs(grid - ref_box), bound) << St << " " << g.h / kA;
            // observed: well inside the bulk term alone (see above)
            EXPECT_LE(std::abs(in_cell - cell), bulk_term) << St << " " << g.h / kA;
            EXPECT_LE(std::abs(grid - ref_box), bulk_term) << St << " " << g.h / kA;
            EXPECT_LT(std::abs(ref_box - cell), 0.02 * cell);  // the inlet geometry (see above)
        }
        // the sensitivity behind C_b and C_n: the worst shapes of the scan above, at h = a_f/16
        const Grid& g = grids[0];
        const double eps = 1e-3, ref = phi_of(AnalyticInGridBox(*kuw, *g.field), p);
        const AnalyticInGridBox converging_bulk(*kuw, *g.field, [&](const Vector2d& x) {
            return x.norm() >= kA + 4 * g.h ? Vector2d(0, -eps * kU * std::tanh(x.y() / (0.05 * kA))) : Vector2d(0, 0);
        });
        const AnalyticInGridBox inward_band(*kuw, *g.field, [&](const Vector2d& x) {
            return x.norm() < kA + 4 * g.h ? Vector2d(-eps * kU * x / x.norm()) : Vector2d(0, 0);
        });
        const double sb = std::abs(phi_of(converging_bulk, p) - ref) / eps, sn = std::abs(phi_of(inward_band, p) - ref) / eps;
        std::cout << fmt::format("St_a = {}, R = {}: |d phi / eps| = {:.2f} (bulk, converging), {:.2f} (band, inward)\n",
                                 St, R, sb, sn);
        EXPECT_LE(sb, Cb);
        EXPECT_LE(sn, Cn);
        EXPECT_GT(sb, 0.5 * Cb);  // and C_b is not much larger than needed
    }
}

TEST_F(GridFlow, ColumnAndRowOrderDoNotMatter) {
    const auto kuw = make_flow_field(spec(FlowModel::kuwabara, 0.05), kDf);
    auto u = [&](const Vector2d& p) { return Vector2d(kuw->sample(p).velocity); };
    const auto nodes = uniform_nodes(-3 * kA, 3 * kA, 25);
    const auto a = grid_field(write_grid("a.csv", nodes, nodes, u, true));
    const auto b = grid_field(write_grid("b.csv", nodes, nodes, u, true, true));
    for (const Vector2d& x : annulus_points(1.0, 2.9, 100)) {
        EXPECT_EQ(a->sample(x).velocity, b->sample(x).velocity);
        EXPECT_EQ(a->sample(x).gradient, b->sample(x).gradient);
        EXPECT_EQ(a->stream_function(x), b->stream_function(x));
    }
}

TEST_F(GridFlow, MalformedFilesNameTheFileAndLine) {
    auto err = [&](const std::string& name, const std::string& text) {
        const std::string p = write(name, text);
        const std::string e = input_error_of([&] { grid_field(p); });
        EXPECT_TRUE(Contains(e, p)) << e;
        return e;
    };
    // a valid 5 x 5 grid around the fiber as text, to break
    std::vector<std::string> rows;
    const auto nodes = uniform_nodes(-2 * kA, 2 * kA, 5);
    for (double x : nodes)
        for (double y : nodes) rows.push_back(fmt::format("{:.17g},{:.17g},0.2,0", x, y));
    auto join = [](const std::vector<std::string>& r) {
        std::string t = "x,y,ux,uy\n";
        for (const auto& s : r) t += s + "\n";
        return t;
    };
    EXPECT_NO_THROW(grid_field(write("good.csv", join(rows))));

    EXPECT_TRUE(Contains(err("nocol.csv", "x,y,ux\n1,2,3\n"), ":1: flow grid header \"x,y,ux\" has no column 'uy'"));
    auto missing = rows;
    missing.erase(missing.begin() + 7);
    EXPECT_TRUE(Contains(err("missing.csv", join(missing)), "irregular flow grid"));
    auto moved = rows;
    moved[12] = fmt::format("{:.17g},{:.17g},0.2,0", 1e-9, 0.0);  // an x off the grid lines, line 14
    const std::string e_moved = err("moved.csv", join(moved));
    EXPECT_TRUE(Contains(e_moved, ":14: irregular flow grid: x = 1e-09"));
    auto twice = rows;
    twice[3] = twice[2];
    EXPECT_TRUE(Contains(err("twice.csv", join(twice)), ":5: flow grid point"));
    EXPECT_TRUE(Contains(err("twice2.csv", join(twice)), "appears twice (first on line 4)"));
    auto nan = rows;
    nan[5] = fmt::format("{:.17g},{:.17g},abc,0", nodes[1], nodes[0]);
    EXPECT_TRUE(Contains(err("nan.csv", join(nan)), ":7: flow grid column 'ux' = \"abc\" is not a finite number"));
    auto fields = rows;
    fields[0] += ",1";
    EXPECT_TRUE(Contains(err("fields.csv", join(fields)), ":2: flow grid row has 5 fields, the header has 4"));
    EXPECT_TRUE(Contains(err("empty.csv", ""), "is empty"));
    EXPECT_TRUE(Contains(err("header.csv", "x,y,ux,uy\n"), "no data rows"));
    EXPECT_TRUE(Contains(err("small.csv", "x,y,ux,uy\n-1,-1,1,0\n-1,1,1,0\n1,-1,1,0\n1,1,1,0\n"), "at least 4"));
    // the fiber must be inside (coordinates in m from its axis)
    std::vector<std::string> off;
    for (double x : uniform_nodes(2 * kA, 6 * kA, 5))
        for (double y : nodes) off.push_back(fmt::format("{:.17g},{:.17g},0.2,0", x, y));
    EXPECT_TRUE(Contains(err("off.csv", join(off)), "does not enclose the fiber"));
    // inflow across the upstream edge
    auto reverse = rows;
    reverse[0] = fmt::format("{:.17g},{:.17g},-0.2,0", nodes[0], nodes[0]);
    EXPECT_TRUE(Contains(err("reverse.csv", join(reverse)), "<= 0 at its upstream edge"));
    // no such file
    const std::string none = (dir / "none.csv").string();
    EXPECT_TRUE(Contains(input_error_of([&] { grid_field(none); }), none));
}

}  // namespace
}  // namespace fiberstick::flight
