#pragma once
// One normal contact episode in normalised variables (contact.md section 5): from first touch
// (delta = 0) to rupture (rebound) or to the moment a stick is certain.
#include "core/scene.hpp"

#include <cstdint>

namespace fiberstick::impact {

enum class Outcome { rebound, stick };
const char* to_string(Outcome);

// Why a stick was declared certain.
enum class StickReason {
    none,
    energy_below_rupture,  // mechanical energy below the rupture point's; the dashpot only removes energy
    outward_turn,          // the particle turned back before reaching rupture (same criterion, found later)
    settled,               // overdamped: crept to rest at the zero-load equilibrium
};

struct NormalProblem {
    NormalModel law = NormalModel::jkr;  // jkr: Chokshi units; hertz: impact units (speed 1)
    double alpha = 0.0;
    double rupture_radius = 0.0;         // x = a/a0 at rupture (jkr only)
    double first_contact_energy = 0.0;   // removed from the kinetic energy at touch, normalised
    double approach_speed = 1.0;         // v / v* (jkr) or 1 (hertz)
    // false: stop as soon as the energy criterion proves a stick (the fast default);
    // true: go on to the outward turning point (gives a smooth energy margin, for v_c search).
    bool stick_at_outward_turn = false;
};

// Energies in the problem's energy unit (m v*^2 = F_C delta_C for jkr, m v^2 for hertz).
struct EnergyLedger {
    double initial_kinetic = 0.0;
    double first_contact = 0.0;
    double dashpot = 0.0;
    double rupture = 0.0;            // JKR hysteresis: work to pull the contact apart (rebound)
    double stored_in_contact = 0.0;  // elastic + surface energy still in the contact (stick)
    double final_kinetic = 0.0;
    double residual = 0.0;           // initial - all of the above: the integration's energy error
    // What the residual is measured against: the initial kinetic energy for a rebound; for a
    // stick the larger of that and the pull-off work, since a slow stick's terms are set by the
    // adhesion energy (~F_C delta_C), not by its kinetic energy.
    double reference = 0.0;
};

struct EpisodeStats {
    ContactMethod method = ContactMethod::dopri5;
    std::int64_t steps = 0;
    std::int64_t rejected_steps = 0;
    std::int64_t rhs_evals = 0;
    std::int64_t event_iterations = 0;  // dopri5: RK steps spent locating events
    std::int64_t jacobian_evals = 0;    // cvode
    std::int64_t root_evals = 0;        // cvode
    std::int64_t nonlinear_iterations = 0;  // cvode
};

struct NormalEpisode {
    Outcome outcome = Outcome::stick;
    StickReason stick_reason = StickReason::none;
    double exit_speed = 0.0;    // normal separation speed (rebound), normalised
    double contact_time = 0.0;  // rebound: touch to rupture; stick: touch to certainty of the stick
    double max_overlap = 0.0;   // normalised
    // Energy above the rupture point's at the end: 1/2 p^2 (> 0) at rupture, or the (negative)
    // shortfall at the outward turning point. Smooth across v_c when stick_at_outward_turn.
    double energy_margin = 0.0;
    EnergyLedger energy;
    EpisodeStats stats;
};

// A JKR problem in Chokshi units: dashpot alpha, rupture rule, approach speed v/v*, no first-contact loss.
NormalProblem jkr_problem(RuptureRule rule, double alpha, double approach_speed);

// Integrates one episode with the scene's contact solver. Throws NumericalError with the state.
NormalEpisode integrate_normal_episode(const NormalProblem& problem, const ContactSolverSpec& solver);

// The same with CVODE BDF (analytic Jacobian, root-finding); used by the above for method cvode_bdf.
NormalEpisode integrate_normal_episode_cvode(const NormalProblem& problem, const ContactSolverSpec& solver);

// The critical approach speed (normalised) of a JKR problem: the root of the episode's energy
// margin, by TOMS 748 to relative tolerance `rtol` (the episodes run at 1% of it).
double critical_approach_speed(NormalProblem problem, const ContactSolverSpec& solver, double rtol,
                               int* episodes = nullptr);

// Start and end of the shape variable, rupture energy and the potential of a problem's law.
struct EpisodeGeometry {
    double q_start, q_rupture, energy_start, energy_rupture;
    double energy_zero_load;  // the bottom of the JKR well (x = 1); 0 for Hertz
};
EpisodeGeometry episode_geometry(const NormalProblem& problem);
double law_energy(NormalModel law, double q);

// Shared by both integrators: the approach speed after the first-contact loss (and the ledger's
// first entries), and the closing of the ledger from the final state (q, p, t, dashpot work).
double start_episode(const NormalProblem& problem, NormalEpisode& out);
void finish_episode(const NormalProblem& problem, const EpisodeGeometry& geo, const double* final_state,
                    NormalEpisode& out);
// The dashpot work after which the particle can no longer reach rupture (a stick is certain).
double stick_dashpot_work(const EpisodeGeometry& geo, double p0);
// True when an overdamped JKR stick has crept to within `rtol` of rest at zero load.
bool settled_without_turning(const EpisodeGeometry& geo, double q, double p, double rtol);

}  // namespace fiberstick::impact
