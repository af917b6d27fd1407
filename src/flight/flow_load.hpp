#pragma once
// The flow's load on a particle in contact, for the impact engine's external-load interface:
// drag m f(Re_p) (u - v) / tau_p (Stokes with the Cunningham correction, or Schiller-Naumann;
// flow.md section 3), gravity, and the rotational Stokes torque pi mu d^3 (omega_f/2 - Omega)
// (Happel & Brenner 1965). The fluid velocity is the undisturbed field at the particle centre:
// wall corrections of the drag near the surface (Goldman, Cox & Brenner 1967) are neglected.
#include "flight/flow_field.hpp"
#include "flight/trajectory.hpp"
#include "impact/external_load.hpp"

namespace fiberstick::flight {

class FlowLoad final : public impact::ExternalLoad {
public:
    FlowLoad(const FlowField& flow, const ParticleInFlow& particle, double viscosity, double gravity_scale = 1.0);
    impact::Load at(double t, const Eigen::Vector3d& x, const Eigen::Vector3d& v,
                    const Eigen::Vector3d& omega) const override;
    // The load with the fluid's velocity u and vorticity given (x-y plane of the fiber).
    // (Inline: the contact's right-hand side calls it at every evaluation.)
    impact::Load with_fluid(const Eigen::Vector2d& uf, double vorticity, const Eigen::Vector3d& v,
                            const Eigen::Vector3d& omega) const {
        const Eigen::Vector3d rel = Eigen::Vector3d(uf.x(), uf.y(), 0.0) - v;
        const double factor = p_.schiller_naumann ? schiller_naumann_factor(rel) : 1.0;
        impact::Load l;
        l.force = p_.mass * (factor / p_.relaxation_time) * rel + weight_;
        l.torque = rotational_drag_ * (Eigen::Vector3d(0.0, 0.0, 0.5 * vorticity) - omega);
        return l;
    }
    const FlowField& flow() const { return *flow_; }
    // The load in affine form with the fluid's velocity and vorticity expanded about `centre`
    // (u = u0 + grad u (x - centre), omega_f = omega_0 + grad omega_f . (x - centre)), valid within
    // `radius`; nullopt with Schiller-Naumann drag (not linear in the slip).
    std::optional<impact::AffineLoad> affine(const FlowSample& at_centre, const Eigen::Vector2d& vorticity_gradient,
                                             const Eigen::Vector2d& centre, double radius) const;

private:
    double schiller_naumann_factor(const Eigen::Vector3d& rel) const;  // f(Re_p) at the slip rel
    const FlowField* flow_;
    ParticleInFlow p_;
    double rotational_drag_;   // pi mu d^3
    Eigen::Vector3d gravity_;  // m/s^2
    Eigen::Vector3d weight_;   // m g, N
};

// The same load with the fluid velocity and vorticity from first-order Taylor expansions about a
// sample point x0 (u(x0) + grad u(x0) (x - x0); the vorticity's gradient in closed form for the
// analytic fields, by forward differences over the radius for the grid); the field is sampled again where the particle is farther than `radius` from
// x0. During a contact the centre moves by nanometres while the right-hand side is evaluated
// ~10^3 times, so this spares nearly every sample. Error: second order in the radius,
// ~ (radius/a_f)^2 U0 in u and (radius/a_f)^2 U0/a_f in omega_f for the analytic fields (1e-8 of
// the flow's own scales at the default 1e-4 a_f; tests/test_flow_load.cpp), against a drag and
// flow torque that are themselves small parts of the contact's forces and torques.
// Keeps a cache: one instance per thread (per particle in fiberstick run).
class ExpandedFlowLoad final : public impact::ExternalLoad {
public:
    ExpandedFlowLoad(const FlowLoad& exact, double radius);  // radius in m, > 0
    impact::Load at(double t, const Eigen::Vector3d& x, const Eigen::Vector3d& v,
                    const Eigen::Vector3d& omega) const override;
    // A new expansion about x (as at() makes where it leaves the radius), in affine form.
    std::optional<impact::AffineLoad> affine_about(const Eigen::Vector3d& x) const override;
    long samples() const { return samples_; }  // expansions made so far (1 field sample each, 3 where the vorticity gradient is estimated)

private:
    void expand_about(const Eigen::Vector2d& p) const;
    const FlowLoad* exact_;
    double radius2_;
    mutable bool have_ = false;
    mutable Eigen::Vector2d x0_ = Eigen::Vector2d::Zero();
    mutable FlowSample s0_{};
    mutable Eigen::Vector2d grad_vorticity_ = Eigen::Vector2d::Zero();
    mutable long samples_ = 0;
};

// Relaxation time of the spin under the rotational Stokes drag: I / (pi mu d^3) = rho d^2 / (60 mu).
double spin_relaxation_time(const ParticleInFlow& particle, double viscosity);

}  // namespace fiberstick::flight
