#pragma once
// The reduced description of a stuck particle (see oblique_impact.hpp): the overlap at its
// equilibrium under the normal load, rigid tangential springs, each resistance stuck (a
// constraint with a reaction inside its limit) or slipping at its limit (Coulomb, against the
// relative motion). Internal to the oblique engine.
#include "impact/contact_setup.hpp"
#include "impact/external_load.hpp"
#include "impact/oblique_impact.hpp"

namespace fiberstick::impact {

// Contact radius x = a/a0 of a JKR contact carrying normal force f = F_ne/F_C under load
// control (the stable branch x >= 2^(-2/3)); nullopt below -1 (no equilibrium: pull-off).
std::optional<double> jkr_radius_under_load(double f);

struct QuasiStaticEnd {
    enum class Kind { rest, detached, time_limit, blocked } kind = Kind::rest;
    ParticleState state;      // at rest, at the loss of equilibrium, or at the time limit
    double time = 0.0;        // s, from the start of the reduced phase
    double normal_force = 0.0;  // F_ne at the end, N (equilibrium)
    double slip_distance = 0.0, roll_angle = 0.0, twist_angle = 0.0;
    double sliding = 0.0, rolling = 0.0, twisting = 0.0, external_work = 0.0;  // J
    double projection_loss = 0.0;  // J: kinetic energy removed by imposing the constraints
    double max_excursion = 0.0;    // m: with blockers, the centre's largest distance from start where their gaps were checked
    std::int64_t steps = 0, rhs_evals = 0, events = 0;
};

// Runs from `start` (centre at the equilibrium height, velocity tangential) for at most
// `max_time` seconds. t0: the episode time at the start (for the load).
QuasiStaticEnd run_quasi_static(const ContactSetup& setup, const TargetGeometry& target,
                                const ParticleState& start, double t0, const ExternalLoad* load,
                                const ContactSolverSpec& solver, double max_time,
                                std::span<const TargetGeometry> blockers = {});

}  // namespace fiberstick::impact
