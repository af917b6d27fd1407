// The flow's load on a particle in contact (src/flight/flow_load.*): Stokes drag and the
// rotational Stokes torque against their closed forms, and the expanded load used during
// contacts against the exact one, inside its stated error bound.
#include "core/scene.hpp"
#include "flight/flow_field.hpp"
#include "flight/flow_load.hpp"
#include "flight/trajectory.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

using namespace fiberstick;
using namespace fiberstick::flight;
using Eigen::Vector2d;
using Eigen::Vector3d;

namespace {

constexpr double kFiber = 20e-6, kU = 1.0, kMu = 1.81e-5;

std::unique_ptr<FlowField> field(FlowModel model) {
    FlowSpec f;
    f.model = model;
    f.velocity = kU;
    f.solidity = 0.05;
    f.viscosity = kMu;
    f.gravity.reset();
    return make_flow_field(f, kFiber);
}

ParticleInFlow sphere(double d) {
    ParticleInFlow p;
    p.radius = 0.5 * d;
    p.mass = 1050.0 * std::numbers::pi * d * d * d / 6.0;
    p.relaxation_time = 1050.0 * d * d / (18.0 * kMu);  // no slip correction: the test's closed form
    return p;
}

}  // namespace

TEST(FlowLoad, StokesDragAndRotationalTorqueInUniformFlow) {
    const auto flow = field(FlowModel::uniform);
    const ParticleInFlow p = sphere(3e-6);
    const FlowLoad load(*flow, p, kMu);
    const Vector3d v(0.2, -0.1, 0.05), w(1e3, -2e3, 5e3);
    const impact::Load l = load.at(0.0, Vector3d(-3e-5, 1e-5, 0.0), v, w);
    // 3 pi mu d (u - v) = m (u - v) / tau_p, and pi mu d^3 (omega_f / 2 - Omega) with omega_f = 0
    const double d = 2.0 * p.radius;
    const Vector3d drag = 3.0 * std::numbers::pi * kMu * d * (Vector3d(kU, 0, 0) - v);
    EXPECT_LE((l.force - drag).norm(), 1e-12 * drag.norm());
    const Vector3d torque = -std::numbers::pi * kMu * d * d * d * w;
    EXPECT_LE((l.torque - torque).norm(), 1e-12 * torque.norm());
}

TEST(FlowLoad, ExpandedLoadWithinItsErrorBoundNearTheFiber) {
    const auto flow = field(FlowModel::kuwabara);
    const ParticleInFlow p = sphere(3e-6);
    const FlowLoad exact(*flow, p, kMu);
    const double a = 0.5 * kFiber;
    const Vector3d v(0.01, 0.02, 0.0), w(0.0, 0.0, 3e4);
    for (double radius : {1e-4 * a, 1e-3 * a}) {
        const ExpandedFlowLoad expanded(exact, radius);
        // just outside the contact distance, in front of and beside the fiber
        for (double angle : {0.1, 0.8, 1.6}) {
            const double r = a + p.radius;
            const Vector3d x0(-r * std::cos(angle), r * std::sin(angle), 0.0);
            const impact::Load l0 = expanded.at(0.0, x0, v, w);  // samples here
            const impact::Load e0 = exact.at(0.0, x0, v, w);
            EXPECT_EQ(l0.force, e0.force);
            EXPECT_EQ(l0.torque, e0.torque);
            const long before = expanded.samples();
            double worst_u = 0.0, worst_w = 0.0;
            for (int k = 0; k < 16; ++k) {  // points inside the radius: no new sample
                const double phi = 0.39 * k;
                const Vector3d x = x0 + 0.999 * radius * Vector3d(std::cos(phi), std::sin(phi), 0.0);
                const impact::Load le = expanded.at(0.0, x, v, w), lx = exact.at(0.0, x, v, w);
                // force error / (m / tau_p) is the fluid velocity's error; torque error / (pi mu d^3 / 2) the vorticity's
                worst_u = std::max(worst_u, (le.force - lx.force).norm() * p.relaxation_time / p.mass);
                worst_w = std::max(worst_w, (le.torque - lx.torque).norm() / (0.5 * exact.with_fluid(Eigen::Vector2d::Zero(), 1.0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()).torque.z()));
            }
            EXPECT_EQ(expanded.samples(), before);
            // stated bounds ~ (radius/a)^2 U0 and (radius/a)^2 U0/a, with the field's own constants (< 10)
            EXPECT_LE(worst_u, 10.0 * std::pow(radius / a, 2) * kU) << "angle " << angle;
            EXPECT_LE(worst_w, 10.0 * std::pow(radius / a, 2) * kU / a) << "angle " << angle;
            std::printf("[expansion] radius %.0e a_f, angle %.1f: |du| %.2e U0 (bound (r/a)^2 = %.0e), |d omega| %.2e U0/a_f\n",
                        radius / a, angle, worst_u / kU, std::pow(radius / a, 2), worst_w * a / kU);
            // beyond the radius it samples again, and is exact there
            const Vector3d far = x0 + 1.001 * radius * Vector3d::UnitX();
            const impact::Load lf = expanded.at(0.0, far, v, w);
            EXPECT_EQ(expanded.samples(), before + 1);
            EXPECT_EQ(lf.force, exact.at(0.0, far, v, w).force);
        }
    }
}

// The affine form the contact's right-hand side evaluates (AffineLoad) is the expanded load itself,
// rearranged: equal to at() up to rounding for points within its radius, about the point asked.
// Schiller-Naumann drag is not linear in the slip: no affine form; a constant load is one.
TEST(FlowLoad, AffineFormIsTheExpandedLoad) {
    const auto flow = field(FlowModel::kuwabara);
    const ParticleInFlow p = sphere(3e-6);
    const FlowLoad exact(*flow, p, kMu);
    const double a = 0.5 * kFiber, radius = 1e-4 * a, r = a + p.radius;
    const ExpandedFlowLoad expanded(exact, radius);
    for (double angle : {0.1, 0.8, 1.6}) {
        const Vector3d x0(-r * std::cos(angle), r * std::sin(angle), 2e-6);
        const long before = expanded.samples();
        const std::optional<impact::AffineLoad> af = expanded.affine_about(x0);
        ASSERT_TRUE(af.has_value());
        EXPECT_EQ(expanded.samples(), before + 1);  // a new expansion about x0
        EXPECT_EQ(af->centre, Vector2d(x0.x(), x0.y()));
        EXPECT_EQ(af->radius, radius);
        for (int k = 0; k < 8; ++k) {
            const double phi = 0.8 * k;
            const Vector3d x = x0 + 0.9 * radius * Vector3d(std::cos(phi), std::sin(phi), 0.3);
            const Vector3d v(0.01 * k, -0.02, 0.005), w(1e3, -2e4, 3e4 * k);
            const impact::Load l = expanded.at(0.0, x, v, w);  // within the radius: the same expansion
            const Vector2d dx = Vector2d(x.x(), x.y()) - af->centre;
            const Vector3d force = af->force0 + af->force_gradient * dx - af->force_per_velocity * v;
            Vector3d torque = af->torque0 - af->torque_per_spin * w;
            torque.z() += af->torque_z_gradient.dot(dx);
            EXPECT_LE((force - l.force).norm(), 1e-13 * l.force.norm()) << "angle " << angle << ", point " << k;
            EXPECT_LE((torque - l.torque).norm(), 1e-13 * l.torque.norm()) << "angle " << angle << ", point " << k;
        }
        EXPECT_EQ(expanded.samples(), before + 1);
    }
    ParticleInFlow sn = p;
    sn.schiller_naumann = true;
    const FlowLoad nonlinear(*flow, sn, kMu);
    EXPECT_FALSE(ExpandedFlowLoad(nonlinear, radius).affine_about(Vector3d(-r, 0.0, 0.0)).has_value());
    EXPECT_FALSE(exact.affine_about(Vector3d(-r, 0.0, 0.0)).has_value());  // the exact field: only at()
    impact::Load c;
    c.force = Vector3d(1e-9, -2e-9, 3e-9), c.torque = Vector3d(0.0, 4e-15, 0.0);
    const std::optional<impact::AffineLoad> constant = impact::ConstantLoad(c).affine_about(Vector3d::Zero());
    ASSERT_TRUE(constant.has_value());
    EXPECT_EQ(constant->force0, c.force);
    EXPECT_EQ(constant->torque0, c.torque);
    EXPECT_EQ(constant->force_per_velocity, 0.0);
    EXPECT_TRUE(std::isinf(constant->radius));
}
