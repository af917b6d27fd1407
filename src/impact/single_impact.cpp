#include "impact/single_impact.hpp"

#include "core/errors.hpp"
#include "impact/contact_laws.hpp"
#include "impact/impact_map.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace fiberstick::impact {

NormalProblem make_normal_problem(const ContactSetup& c, double velocity, ProblemUnits* units) {
    NormalProblem pr;
    pr.law = c.law;
    pr.alpha = c.alpha;
    ProblemUnits u{};
    if (c.law == NormalModel::jkr) {
        u = {c.critical_overlap, c.time_scale, c.velocity_scale, c.pull_off_force * c.critical_overlap};
        pr.rupture_radius = rupture_radius(c.rupture);
        pr.approach_speed = velocity / c.velocity_scale;
        switch (c.first_contact_loss.kind) {
            case FirstContactLoss::Kind::off: break;
            // energy released when the contact snaps on at delta = 0 (contact.md sections 3-4)
            case FirstContactLoss::Kind::snap_on: pr.first_contact_energy = -jkr::curve_energy(jkr::x_first_touch); break;
            case FirstContactLoss::Kind::energy: pr.first_contact_energy = c.first_contact_loss.energy; break;
        }
    } else {
        // Hertz impact units: L = (m v^2 / K)^(2/5), K = 4/3 E* sqrt(R); speed 1
        const double K = 4.0 / 3.0 * c.youngs_modulus * std::sqrt(c.radius) / c.mass;
        const double L = std::pow(velocity * velocity / K, 0.4);
        u = {L, L / velocity, velocity, c.mass * velocity * velocity};
        pr.approach_speed = 1.0;
    }
    if (units) *units = u;
    return pr;
}

const char* to_string(ImpactPath p) { return p == ImpactPath::map ? "map" : "integrate"; }

namespace {

// Where the 3-D full model's located events take their state (solver.contact.event_state).
const char* event_state_text(const ContactSolverSpec& s) {
    return s.event_state == ContactSolverSpec::EventState::dense_output ? "the dense output (event_state dense_output)"
                                                                         : "a full step (event_state full_step)";
}

// Dimensional result from a normalised episode.
ImpactResult to_si(const NormalEpisode& n, const NormalProblem& pr, const ProblemUnits& u, double velocity) {
    ImpactResult r;
    r.units = u;
    r.normalised = n;
    r.outcome = n.outcome;
    r.stick_reason = n.stick_reason;
    r.approach_velocity = velocity;
    r.exit_velocity = n.outcome == Outcome::rebound ? n.exit_speed * u.velocity : 0.0;
    r.restitution = n.outcome == Outcome::rebound ? n.exit_speed / pr.approach_speed : 0.0;
    r.contact_time = n.contact_time * u.time;
    r.max_overlap = n.max_overlap * u.length;
    const double E = u.energy;
    r.energy = {n.energy.initial_kinetic * E, n.energy.first_contact * E, n.energy.dashpot * E,
                n.energy.rupture * E,         n.energy.stored_in_contact * E, n.energy.final_kinetic * E,
                n.energy.residual * E,        n.energy.reference * E};
    return r;
}

// The map's answer as an episode. Its ledger closes by construction: rebound dashpot work comes
// from the energy balance; a stick's remaining mechanical energy is reported as stored.
NormalEpisode from_map(const MapAnswer& a, const NormalProblem& pr) {
    NormalEpisode n;
    const double p0 = start_episode(pr, n);
    const EpisodeGeometry geo = episode_geometry(pr);
    n.outcome = a.outcome;
    n.stick_reason = a.outcome == Outcome::stick ? StickReason::energy_below_rupture : StickReason::none;
    n.exit_speed = a.exit_speed;
    n.contact_time = a.contact_time;
    n.max_overlap = a.max_overlap;
    n.energy.dashpot = a.dashpot;
    if (a.outcome == Outcome::rebound) {
        n.energy.rupture = geo.energy_rupture - geo.energy_start;
        n.energy.final_kinetic = 0.5 * a.exit_speed * a.exit_speed;
        n.energy.dashpot = 0.5 * p0 * p0 - n.energy.rupture - n.energy.final_kinetic;
        n.energy_margin = n.energy.final_kinetic;
    } else {
        n.energy.stored_in_contact = 0.5 * p0 * p0 - a.dashpot;
    }
    const EnergyLedger& e = n.energy;
    n.energy.residual = e.initial_kinetic - e.first_contact - e.dashpot - e.rupture - e.stored_in_contact - e.final_kinetic;
    n.energy.reference = a.outcome == Outcome::rebound ? e.initial_kinetic
                                                       : std::max(e.initial_kinetic, geo.energy_rupture - geo.energy_start);
    return n;
}

ErrorBound integration_estimate(const ImpactResult& r) {
    // e^2 = KE_out / KE_in, so an energy error dE moves e by dE / (2 KE_in e)
    ErrorBound b;
    if (r.outcome == Outcome::rebound && r.restitution > 0.0)
        b.restitution = std::abs(r.energy.residual) / (2.0 * r.energy.initial_kinetic * r.restitution);
    return b;
}

}  // namespace

ImpactResult resolve_normal_impact(const ContactSetup& c, double velocity, const ContactSolverSpec& solver) {
    ProblemUnits u{};
    const NormalProblem pr = make_normal_problem(c, velocity, &u);
    ImpactResult r = to_si(integrate_normal_episode(pr, solver), pr, u, velocity);
    r.error = integration_estimate(r);
    return r;
}

ImpactResult resolve_normal_impact(const ContactSetup& c, double velocity, const ContactSolverSpec& solver,
                                   ImpactMode mode, MapStore* maps) {
    if (mode == ImpactMode::integrate) return resolve_normal_impact(c, velocity, solver);
    if (!maps) throw InputError("impact.mode = \"map\" or \"auto\" needs the impact maps (internal: no map store)");
    ProblemUnits u{};
    const NormalProblem pr = make_normal_problem(c, velocity, &u);
    std::optional<MapAnswer> a;
    if (pr.law == NormalModel::jkr) {
        NormalEpisode tmp;
        const double p0 = start_episode(pr, tmp);
        a = maps->jkr(c.rupture).lookup(pr.alpha, p0, pr.approach_speed);
    } else {
        a = maps->hertz().lookup(pr.alpha);
    }
    const bool within = a && a->error_restitution <= solver.rtol && a->error_contact_time <= solver.rtol &&
                        a->error_max_overlap <= solver.rtol;
    if (mode == ImpactMode::map && !a)
        throw InputError(fmt::format(
            "impact.mode = \"map\": this impact is outside the impact map (alpha = {:.6g}, allowed [0, 2]; "
            "approach speed {:.6g} v*, allowed up to about 1e6 v_c); use impact.mode = \"auto\" or \"integrate\"",
            pr.alpha, pr.approach_speed));
    if (mode == ImpactMode::automatic && !within) return resolve_normal_impact(c, velocity, solver);
    ImpactResult r = to_si(from_map(*a, pr), pr, u, velocity);
    r.path = ImpactPath::map;
    r.error.certified = true;
    r.error.restitution = a->error_restitution;
    r.error.contact_time = a->error_contact_time;
    r.error.max_overlap = a->error_max_overlap;
    r.error.exact_restitution = a->exact_restitution;
    return r;
}

std::vector<ModelReference> describe_models(const ContactSetup& c, const ContactSolverSpec& solver, ImpactMode mode) {
    std::vector<ModelReference> m;
    if (c.law == NormalModel::jkr) {
        m.push_back({"normal", "jkr",
                     "Johnson, Kendall & Roberts 1971, Proc. R. Soc. A 324:301; normalisation Chokshi, "
                     "Tielens & Hollenbach 1993, ApJ 407:806"});
        m.push_back({"contact_life", "hysteretic: forms at delta = 0, survives into tension",
                     "Thornton & Ning 1998, Powder Technol. 99:154; Marshall 2009, J. Comput. Phys. 228:1541"});
        if (c.rupture == RuptureRule::critical_overlap)
            m.push_back({"rupture", "critical_overlap (delta = -delta_C, displacement controlled)",
                         "Thornton & Ning 1998; Marshall 2009"});
        else
            m.push_back({"rupture", "max_tension (F = -F_C, delta = -0.480750 delta_C)",
                         "Johnson et al. 1971 (load-controlled pull-off); as in LAMMPS GRANULAR jkr"});
        switch (c.first_contact_loss.kind) {
            case FirstContactLoss::Kind::off: m.push_back({"first_contact_loss", "off", "-"}); break;
            case FirstContactLoss::Kind::snap_on:
                m.push_back({"first_contact_loss", "snap_on (0.846613 F_C delta_C at contact formation)",
                             "Marshall 2009; Li & Marshall 2007, J. Aerosol Sci. 38:1031"});
                break;
            case FirstContactLoss::Kind::energy:
                m.push_back({"first_contact_loss", fmt::format("{} F_C delta_C at contact formation", c.first_contact_loss.energy),
                             "Marshall 2009; Li & Marshall 2007"});
                break;
        }
    } else {
        m.push_back({"normal", c.adhesion_free_jkr ? "hertz (jkr with gamma = 0)" : "hertz",
                     "Hertz 1882; Johnson 1985, Contact Mechanics, ch. 4 and 11"});
        if (c.first_contact_loss.kind != FirstContactLoss::Kind::off)
            m.push_back({"first_contact_loss", "not applied: F_C delta_C = 0 without adhesion", "-"});
    }
    if (c.damped || c.alpha_from_restitution) {
        const std::string how = c.alpha_from_restitution
                                    ? fmt::format("alpha = {:.9g} from restitution {} (alpha = sqrt5 |ln e| / sqrt(ln^2 e + pi^2))",
                                                  c.alpha, c.target_restitution)
                                    : fmt::format("alpha = {}", c.alpha);
        m.push_back({"damping", "linear dashpot eta_N = alpha sqrt(m k_N), k_N = 4/3 E a, " + how,
                     "Marshall 2009 (dashpot on the JKR contact); Tsuji, Tanaka & Ishida 1992, Powder Technol. 71:239"});
    } else {
        m.push_back({"damping", "none", "-"});
    }
    m.push_back({"effective_properties", "1/E* = sum (1-nu^2)/E, gamma = sqrt(gamma_i gamma_j) per surface, w = 2 gamma",
                 "Johnson 1985; Marshall 2009"});
    if (c.sliding)
        m.push_back({"sliding",
                     fmt::format("spring-dashpot-slider k_T = 8 G* a, eta_T = eta_N, |F_s| <= mu_f |F_ne + 2 F_C|, mu_f = {}; "
                                 "stick-slip switches located as events",
                                 c.sliding->friction),
                     "Cundall & Strack 1979, Geotechnique 29:47; Marshall 2009 eq. 43"});
    if (c.frictionless)
        m.push_back({"sliding", "frictionless (mu_f = 0): no tangential force; twisting, whose limit scales with mu_f, off too", "-"});
    if (c.twisting)
        m.push_back({"twisting",
                     fmt::format("k_Q = k_T a^2/2, eta_Q = eta_T a^2/2, limit {} mu_f |F_ne + 2 F_C|",
                                 c.twisting->limit == TwistingLimit::two_thirds_radius ? "(2/3) a" : "(3 pi/16) a"),
                     "Marshall 2009; Dominik & Tielens 1996, Phil. Mag. A 73:1279"});
    if (c.rolling)
        m.push_back({"rolling",
                     fmt::format("k_R = 4 F_C (a/a0)^(3/2) on xi_r = R theta_r, limit theta_crit R, theta_crit = {} rad, "
                                 "damping alpha_R = {}{}",
                                 c.rolling->critical_angle, c.rolling->damping,
                                 c.law == NormalModel::jkr ? "" : " (no adhesion: k_R = 0, rolling is free)"),
                     "Dominik & Tielens 1995, Phil. Mag. A 72:783; Marshall 2009"});
    if (c.tangential())
        m.push_back({"post_stick",
                     fmt::format("full model until the normal oscillation is below {} F_C delta_C (at most {} t*, rtol {}), "
                                 "then quasi-static rolling/sliding at the equilibrium overlap for at most {} s",
                                 solver.quasi_static_tolerance, solver.full_model_time, solver.post_stick_rtol,
                                 solver.post_stick_time),
                     "fiberstick (src/impact/oblique_impact.hpp); resistances as above"});
    if (mode != ImpactMode::integrate)
        m.push_back({"impact_path",
                     mode == ImpactMode::map ? "map: the universal impact map, certified per cell"
                                             : fmt::format("auto: the impact map where its certified errors are <= rtol {}, else the integrator", solver.rtol),
                     "fiberstick impact maps (src/impact/impact_map.hpp), built by the integrator below"});
    if (solver.method == ContactMethod::automatic)
        m.push_back({"contact_integrator",
                     fmt::format("auto: dopri5 for the normal two-state episode, dop853 for the 3-D contact model, in the "
                                 "contact-radius variable, rtol {}; event states from {}", solver.rtol, event_state_text(solver)),
                     "Dormand & Prince 1980, J. Comput. Appl. Math. 6:19; Prince & Dormand 1981, J. Comput. Appl. Math. 7:67; "
                     "Hairer, Norsett & Wanner 1993, Solving ODEs I"});
    else if (solver.method == ContactMethod::dopri5)
        m.push_back({"contact_integrator", fmt::format("dopri5 in the contact-radius variable, rtol {}", solver.rtol),
                     "Dormand & Prince 1980, J. Comput. Appl. Math. 6:19; Hairer, Norsett & Wanner 1993, Solving ODEs I"});
    else if (solver.method == ContactMethod::dop853)
        m.push_back({"contact_integrator", fmt::format("dop853 in the contact-radius variable, rtol {}; event states from {}",
                                                       solver.rtol, event_state_text(solver)),
                     "Prince & Dormand 1981, J. Comput. Appl. Math. 7:67; Hairer, Norsett & Wanner 1993, Solving ODEs I (DOP853)"});
    else
        m.push_back({"contact_integrator", fmt::format("CVODE BDF in the contact-radius variable, rtol {}", solver.rtol),
                     "Hindmarsh et al. 2005, ACM TOMS 31:363 (SUNDIALS)"});
    return m;
}

}  // namespace fiberstick::impact
