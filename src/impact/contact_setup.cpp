#include "impact/contact_setup.hpp"

#include "impact/contact_laws.hpp"

#include <cmath>
#include <numbers>

namespace fiberstick::impact {

double alpha_from_restitution(double e) {
    if (e >= 1.0) return 0.0;
    const double l = std::log(e);
    return std::sqrt(5.0) * std::abs(l) / std::sqrt(l * l + std::numbers::pi * std::numbers::pi);
}

double rupture_radius(RuptureRule rule) {
    return rule == RuptureRule::critical_overlap ? jkr::x_fold : jkr::x_max_tension;
}

namespace {

double effective_radius(const Scene& s) {
    const double rp = 0.5 * s.particle.diameter;
    const double rt = 0.5 * s.target.diameter;
    switch (s.target.kind) {
        case TargetKind::flat: return rp;
        case TargetKind::sphere: return rp * rt / (rp + rt);
        case TargetKind::fiber: {
            const double cross = rp * rt / (rp + rt);  // curvature across the fiber
            switch (s.contact.fiber_radius_rule) {
                case FiberRadiusRule::cross: return cross;
                case FiberRadiusRule::geometric: return std::sqrt(rp * cross);
                case FiberRadiusRule::flat: return rp;
            }
        }
    }
    return rp;
}

double shear_modulus(const Material& m) { return m.youngs_modulus / (2.0 * (1.0 + m.poisson_ratio)); }

}  // namespace

ContactSetup make_contact_setup(const Scene& scene) {
    const Material& p = scene.particle.material;
    const Material& t = scene.target.material;
    ContactSetup c;
    c.radius = effective_radius(scene);
    c.youngs_modulus = 1.0 / ((1.0 - p.poisson_ratio * p.poisson_ratio) / p.youngs_modulus +
                              (1.0 - t.poisson_ratio * t.poisson_ratio) / t.youngs_modulus);
    c.shear_modulus = 1.0 / ((2.0 - p.poisson_ratio) / shear_modulus(p) +
                             (2.0 - t.poisson_ratio) / shear_modulus(t));
    const double d = scene.particle.diameter;
    c.mass = scene.particle.density * std::numbers::pi * d * d * d / 6.0;
    c.moment_of_inertia = c.mass * d * d / 10.0;
    c.surface_energy = std::sqrt(p.surface_energy * t.surface_energy);
    c.work_of_adhesion = 2.0 * c.surface_energy;

    c.law = scene.contact.normal;
    if (c.law == NormalModel::jkr && c.surface_energy == 0.0) {
        c.law = NormalModel::hertz;
        c.adhesion_free_jkr = true;
    }
    c.rupture = scene.contact.rupture;
    c.first_contact_loss = scene.contact.first_contact_loss;
    c.sliding = scene.contact.sliding;
    c.twisting = scene.contact.twisting;
    // mu_f = 0 is a frictionless contact: no tangential force, and no twisting moment (its limit
    // scales with mu_f). Left out, not integrated with zero limits (a slip direction is undefined
    // there: the slider's equations divide by its limit).
    if (c.sliding && c.sliding->friction == 0.0) {
        c.sliding.reset(), c.twisting.reset();
        c.frictionless = true;
    }
    c.rolling = scene.contact.rolling;
    c.particle_radius = 0.5 * d;
    if (scene.contact.damping) {
        const DampingSpec& dmp = *scene.contact.damping;
        if (dmp.alpha) {
            c.alpha = *dmp.alpha;
        } else if (dmp.restitution) {
            c.alpha = alpha_from_restitution(*dmp.restitution);
            c.alpha_from_restitution = true;
            c.target_restitution = *dmp.restitution;
        }
        c.damped = c.alpha > 0.0;
    }

    if (c.surface_energy > 0.0) {
        // Chokshi et al. (1993) scales, contact.md section 2
        const double R = c.radius, E = c.youngs_modulus, g = c.surface_energy;
        c.pull_off_force = 3.0 * std::numbers::pi * g * R;
        c.contact_radius_zero_load = std::cbrt(9.0 * std::numbers::pi * g * R * R / E);
        c.critical_overlap = c.contact_radius_zero_load * c.contact_radius_zero_load / (2.0 * jkr::cbrt6 * R);
        c.velocity_scale = std::sqrt(c.pull_off_force * c.critical_overlap / c.mass);
        c.time_scale = std::sqrt(c.mass * c.critical_overlap / c.pull_off_force);
    }
    return c;
}

}  // namespace fiberstick::impact
