#include "flight/flow_load.hpp"

#include <cmath>
#include <numbers>

namespace fiberstick::flight {

FlowLoad::FlowLoad(const FlowField& flow, const ParticleInFlow& particle, double viscosity, double)
    : flow_(&flow), p_(particle) {
    const double d = 2.0 * particle.radius;
    rotational_drag_ = std::numbers::pi * viscosity * d * d * d;
    const double U = flow.velocity(), a = flow.fiber_radius();
    gravity_ = particle.gravity_hat * (U * U / a);
    weight_ = p_.mass * gravity_;
}

impact::Load FlowLoad::at(double, const Eigen::Vector3d& x, const Eigen::Vector3d& v, const Eigen::Vector3d& omega) const {
    const FlowSample f = flow_->sample(Eigen::Vector2d(x.x(), x.y()));
    return with_fluid(f.velocity, f.vorticity, v, omega);
}

double FlowLoad::schiller_naumann_factor(const Eigen::Vector3d& rel) const {
    // Schiller & Naumann (1933): f = 1 + 0.15 Re_p^0.687
    const double re = p_.particle_reynolds_per_speed * rel.norm() / flow_->velocity();
    return 1.0 + 0.15 * std::pow(re, 0.687);
}

ExpandedFlowLoad::ExpandedFlowLoad(const FlowLoad& exact, double radius) : exact_(&exact), radius2_(radius * radius) {}

void ExpandedFlowLoad::expand_about(const Eigen::Vector2d& p) const {
    const FlowField& f = exact_->flow();
    s0_ = f.sample(p);
    // the vorticity's gradient in closed form where the field has it, else by forward differences
    // over the radius: their error, |grad grad omega_f| radius / 2, times the distance keeps the
    // vorticity second order as well
    if (const auto g = f.vorticity_gradient(p)) {
        grad_vorticity_ = *g;
    } else {
        const double h = std::sqrt(radius2_);
        grad_vorticity_ = Eigen::Vector2d(f.sample(p + Eigen::Vector2d(h, 0.0)).vorticity - s0_.vorticity,
                                          f.sample(p + Eigen::Vector2d(0.0, h)).vorticity - s0_.vorticity) / h;
    }
    x0_ = p, have_ = true;
    ++samples_;
}

impact::Load ExpandedFlowLoad::at(double, const Eigen::Vector3d& x, const Eigen::Vector3d& v,
                                  const Eigen::Vector3d& omega) const {
    const Eigen::Vector2d p(x.x(), x.y());
    if (!have_ || (p - x0_).squaredNorm() > radius2_) expand_about(p);
    const Eigen::Vector2d dx = p - x0_;
    return exact_->with_fluid(s0_.velocity + s0_.gradient * dx, s0_.vorticity + grad_vorticity_.dot(dx), v, omega);
}

std::optional<impact::AffineLoad> ExpandedFlowLoad::affine_about(const Eigen::Vector3d& x) const {
    expand_about(Eigen::Vector2d(x.x(), x.y()));
    return exact_->affine(s0_, grad_vorticity_, x0_, std::sqrt(radius2_));
}

std::optional<impact::AffineLoad> FlowLoad::affine(const FlowSample& s0, const Eigen::Vector2d& vorticity_gradient,
                                                   const Eigen::Vector2d& centre, double radius) const {
    if (p_.schiller_naumann) return std::nullopt;
    // with_fluid's terms, each linear in (x - centre, v, omega)
    const double k = p_.mass / p_.relaxation_time;
    impact::AffineLoad a;
    a.force0 = k * Eigen::Vector3d(s0.velocity.x(), s0.velocity.y(), 0.0) + weight_;
    a.force_gradient.topRows<2>() = k * s0.gradient;
    a.force_per_velocity = k;
    a.torque0 = Eigen::Vector3d(0.0, 0.0, rotational_drag_ * 0.5 * s0.vorticity);
    a.torque_z_gradient = rotational_drag_ * 0.5 * vorticity_gradient;
    a.torque_per_spin = rotational_drag_;
    a.centre = centre, a.radius = radius;
    return a;
}

double spin_relaxation_time(const ParticleInFlow& p, double viscosity) {
    const double d = 2.0 * p.radius;
    const double inertia = p.mass * d * d / 10.0;
    return inertia / (std::numbers::pi * viscosity * d * d * d);
}

}  // namespace fiberstick::flight
