#pragma once
// The classical DEM baseline for the work-precision comparison: one normal JKR contact episode
// integrated with fixed-step velocity Verlet in the overlap, the way LAMMPS (fix nve/sphere +
// pair granular jkr), LIGGGHTS and PFC do it. No root-finding on rupture, no step adaptation:
// its error in e is first order in dt, because the contact force jumps to zero at rupture
// somewhere inside a step (contact.md section 6).
//
// Normalised Chokshi units (contact.md section 5): overlap delta/delta_C, time t*, speed v*.
// One step (LAMMPS's order):
//     v_half = v + dt/2 f;  delta += dt v_half;
//     [rupture if delta < delta_rupture]
//     x = x(delta) on the stable branch;  f = -F(x) - alpha c(x) v_half;  v = v_half + dt/2 f
// i.e. the dashpot sees the half-step velocity, as LAMMPS's pair style does (it runs between the
// two half kicks). That lag of dt/2 makes the damped scheme first order even away from rupture
// (undamped, it is second order there). The episode starts exactly at first touch (delta = 0, x = x_first_touch,
// v = approach speed after the first-contact loss), so there is no onset error here: a DEM code
// marching the flight also detects the touch one step late, which this baseline does not model
// (it is favoured by that). At the step where delta drops below the rupture overlap the pair
// breaks, as in LAMMPS: the force of that step is zero and the exit speed is -v_half.
//
// Inversion delta -> x: Newton on the quartic 2 q^4 - 4/3 q = delta/6^(1/3) in q = sqrt(x),
// started from the quadratic extrapolation of the last three steps' q (1-2 iterations, no
// sqrt/cbrt; the force and dashpot factor are then polynomials in q). This is cheaper than
// jkr::contact_radius and than LAMMPS's closed form (1 cbrt + 3 sqrt per pair and step), so the
// baseline's measured cost is, if anything, a little optimistic.
//
// Stick: after maximum compression, as soon as the mechanical energy 1/2 v^2 + U(delta) is below
// the rupture point's (the accurate integrator's criterion; skipped when
// problem.stick_at_outward_turn), else at the first outward turning point (v from < 0 to >= 0)
// before rupture; an overdamped creep to zero load without a turning point stops when it is
// within 1e-8 of rest (StickReason::settled).
//
// stats.method is left at its default: ContactMethod has no value for this baseline (it is a
// scene key) and the caller knows which integrator it called. stats.steps = Verlet steps,
// stats.rhs_evals = force evaluations (steps + 1 for the initial force).
#include "impact/normal_episode.hpp"

#include <cstdint>

namespace fiberstick::impact {

struct VerletSettings {
    double dt;                             // fixed step, in normalised time units t*
    std::int64_t max_steps = 100000000;    // NumericalError beyond this
};

// JKR only (problem.law == NormalModel::jkr, else InputError); dt must be finite and > 0.
// The ledger: dashpot work accumulated per step as alpha c(x_{n+1}) v_half^2 dt; rupture =
// pull-off work curve_energy(x_r) - curve_energy(x_first_touch) (rebound); stored_in_contact =
// U(x_end) - U(x_first_touch) (stick); residual and reference as in the accurate integrator.
NormalEpisode integrate_normal_episode_verlet(const NormalProblem& problem, const VerletSettings& settings);

namespace detail {
// q = sqrt(a/a0) on the stable branch for the normalised overlap delta_hat >= -1, by Newton from
// q_guess (>= 6^(-1/3)); clamps to the fold. Exposed for tests.
double shape_from_overlap(double delta_hat, double q_guess);
}  // namespace detail

}  // namespace fiberstick::impact
