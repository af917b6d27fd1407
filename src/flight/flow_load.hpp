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

private:
    const FlowField* flow_;
    ParticleInFlow p_;
    double rotational_drag_;  // pi mu d^3
    Eigen::Vector3d gravity_;  // m/s^2
};

// Relaxation time of the spin under the rotational Stokes drag: I / (pi mu d^3) = rho d^2 / (60 mu).
double spin_relaxation_time(const ParticleInFlow& particle, double viscosity);

}  // namespace fiberstick::flight
