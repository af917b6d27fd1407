#pragma once
// Effective pair properties and the scales of one particle-target contact (contact.md section 1),
// computed once per scene. Pieces the scene does not enable are recorded as absent.
#include "core/scene.hpp"

#include <optional>
#include <string>

namespace fiberstick::impact {

struct ContactSetup {
    // model pieces actually used (JKR with gamma = 0 is Hertz)
    NormalModel law = NormalModel::jkr;
    bool adhesion_free_jkr = false;  // the scene asked for JKR but gamma = 0
    RuptureRule rupture = RuptureRule::critical_overlap;
    FirstContactLoss first_contact_loss;
    bool damped = false;
    double alpha = 0.0;              // dashpot coefficient (contact.md section 4)
    bool alpha_from_restitution = false;
    double target_restitution = 1.0;  // when alpha_from_restitution
    // tangential pieces (contact.md section 4); absent = off
    std::optional<SlidingSpec> sliding;
    std::optional<TwistingSpec> twisting;
    std::optional<RollingSpec> rolling;
    bool frictionless = false;  // the scene's friction is 0: sliding and twisting (whose limits it scales) are off
    bool tangential() const { return sliding || twisting || rolling; }
    double particle_radius = 0.0;   // r_p, the lever arm of the tangential force

    // effective properties, SI
    double radius = 0.0;            // R
    double youngs_modulus = 0.0;    // E*
    double shear_modulus = 0.0;     // G*
    double mass = 0.0;              // m (fixed target: the particle's)
    double surface_energy = 0.0;    // pair gamma = sqrt(gamma_i gamma_j), per surface
    double work_of_adhesion = 0.0;  // w = 2 gamma
    double moment_of_inertia = 0.0; // m d^2 / 10

    // JKR scales (zero when the contact is adhesion-free)
    double pull_off_force = 0.0;            // F_C = 3 pi gamma R
    double contact_radius_zero_load = 0.0;  // a0 = (9 pi gamma R^2 / E*)^(1/3)
    double critical_overlap = 0.0;          // delta_C = a0^2 / (2 6^(1/3) R)
    double velocity_scale = 0.0;            // v* = sqrt(F_C delta_C / m)
    double time_scale = 0.0;                // t* = sqrt(m delta_C / F_C)
};

ContactSetup make_contact_setup(const Scene& scene);

// Dashpot coefficient reproducing restitution e in the adhesion-free (Hertz) limit with
// eta_N = alpha sqrt(m k_N), k_N = 4/3 E a  (contact.md section 4, closed form).
double alpha_from_restitution(double e);

// The normalised rupture point x = a/a0 of a rule.
double rupture_radius(RuptureRule rule);

}  // namespace fiberstick::impact
