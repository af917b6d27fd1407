#include "impact/normal_episode.hpp"

#include "core/errors.hpp"
#include "impact/contact_laws.hpp"
#include "numerics/dop853.hpp"
#include "numerics/dopri5.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <optional>

namespace fiberstick::impact {

const char* to_string(Outcome o) { return o == Outcome::rebound ? "rebound" : "stick"; }

double law_energy(NormalModel law, double q) {
    return law == NormalModel::jkr ? JkrLaw::energy(q) : HertzLaw::energy(q);
}

NormalProblem jkr_problem(RuptureRule rule, double alpha, double approach_speed) {
    NormalProblem p;
    p.law = NormalModel::jkr;
    p.alpha = alpha;
    p.rupture_radius = rule == RuptureRule::critical_overlap ? jkr::x_fold : jkr::x_max_tension;
    p.approach_speed = approach_speed;
    return p;
}

EpisodeGeometry episode_geometry(const NormalProblem& pr) {
    if (pr.law == NormalModel::hertz) return {0.0, 0.0, 0.0, 0.0, 0.0};
    const double q0 = JkrLaw::from_radius(jkr::x_first_touch), qr = JkrLaw::from_radius(pr.rupture_radius);
    return {q0, qr, JkrLaw::energy(q0), JkrLaw::energy(qr), JkrLaw::energy(1.0)};
}

double start_episode(const NormalProblem& pr, NormalEpisode& out) {
    out.energy.initial_kinetic = 0.5 * pr.approach_speed * pr.approach_speed;
    const double kinetic_after_touch = out.energy.initial_kinetic - pr.first_contact_energy;
    // first-contact loss (contact.md section 4): v_n <- sqrt(v_n^2 - 2 dE/m), stuck at 0 if negative
    const double p0 = kinetic_after_touch > 0.0 ? std::sqrt(2.0 * kinetic_after_touch) : 0.0;
    out.energy.first_contact = out.energy.initial_kinetic - 0.5 * p0 * p0;
    return p0;
}

void finish_episode(const NormalProblem& pr, const EpisodeGeometry& geo, const double* end, NormalEpisode& out) {
    out.contact_time = end[2];
    out.energy.dashpot = end[3];
    out.energy.final_kinetic = 0.5 * end[1] * end[1];
    if (out.outcome == Outcome::rebound) {
        out.exit_speed = -end[1];
        out.energy.rupture = geo.energy_rupture - geo.energy_start;
        out.energy_margin = 0.5 * end[1] * end[1];
    } else {
        out.energy.stored_in_contact = law_energy(pr.law, end[0]) - geo.energy_start;
        out.energy_margin = 0.5 * end[1] * end[1] + law_energy(pr.law, end[0]) - geo.energy_rupture;
    }
    const EnergyLedger& e = out.energy;
    out.energy.residual = e.initial_kinetic - e.first_contact - e.dashpot - e.rupture -
                          e.stored_in_contact - e.final_kinetic;
    out.energy.reference = out.outcome == Outcome::rebound
                               ? e.initial_kinetic
                               : std::max(e.initial_kinetic, geo.energy_rupture - geo.energy_start);
}

double stick_dashpot_work(const EpisodeGeometry& geo, double p0) {
    return 0.5 * p0 * p0 + geo.energy_start - geo.energy_rupture;
}

bool settled_without_turning(const EpisodeGeometry& geo, double q, double p, double rtol) {
    // Mechanical energy above the zero-load minimum (x = 1) within rtol of the well depth (the
    // velocity may have rounded to either sign by then).
    const double well = geo.energy_rupture - geo.energy_zero_load;
    return 0.5 * p * p + JkrLaw::energy(q) - geo.energy_zero_load <= rtol * well;
}

namespace {

using Vec4 = Eigen::Matrix<double, 4, 1>;

// State (q, p, t, D): shape variable, normal velocity d delta/dt, time, dashpot work.
// Without a dashpot the damping terms are compiled out (and D stays 0).
template <class Law, bool Damped>
struct EpisodeRhs {
    double alpha;
    void operator()(const Vec4& y, Vec4& f) const {
        const LawPoint L = Law::at(y[0]);
        const double p = y[1];
        f[0] = p;
        f[2] = L.g;
        if constexpr (Damped) {
            const double gc = alpha * L.g * L.c;
            f[1] = -L.g * L.F - gc * p;
            f[3] = gc * p * p;
        } else {
            f[1] = -L.g * L.F;
            f[3] = 0.0;
        }
    }
};

[[noreturn]] void fail(numerics::StepStatus st, double s, const Vec4& y, const NormalProblem& pr) {
    const std::string why = numerics::why_step_failed(st, "solver.contact.max_steps");
    throw NumericalError(fmt::format(
        "contact integrator (explicit Runge-Kutta) failed: {} at s = {:.6g}; state q = {:.10g}, p = {:.10g}, "
        "t = {:.10g}, dashpot = {:.10g}; problem: law {}, alpha = {:.6g}, approach speed {:.10g} "
        "(normalised)",
        why, s, y[0], y[1], y[2], y[3], to_string(pr.law), pr.alpha, pr.approach_speed));
}

template <class Law, bool Damped, template <int, class> class Integrator>
NormalEpisode run(const NormalProblem& pr, const ContactSolverSpec& sol) {
    const EpisodeGeometry geo = episode_geometry(pr);
    NormalEpisode out;
    const double p0 = start_episode(pr, out);

    // First step: a small fraction of the shape variable's O(1) range at speed p0. (Hairer's
    // heuristic is misled by the quadratures t and D, which start at 0 with large slopes.)
    const double h0 = 1e-3 / std::max(1.0, p0);
    numerics::Dopri5Settings set{sol.rtol, sol.atol, sol.max_steps, h0};
    Integrator<4, EpisodeRhs<Law, Damped>> ode(EpisodeRhs<Law, Damped>{pr.alpha}, set);
    ode.init(0.0, Vec4(geo.q_start, p0, 0.0, 0.0));
    const bool adhesive = pr.law == NormalModel::jkr;

    // The mechanical energy is 1/2 p0^2 + U(q0) - D: it falls below the rupture point's when the
    // dashpot work D passes d_stick, an event located like the others.
    const double d_stick = stick_dashpot_work(geo, p0);
    const bool energy_test = adhesive && !pr.stick_at_outward_turn;
    bool compressed = false;
    Vec4 end;
    for (;;) {
        const numerics::StepStatus st = ode.step();
        if (st != numerics::StepStatus::ok) fail(st, ode.s(), ode.y(), pr);
        const Vec4& y0 = ode.y_prev();
        const Vec4& y1 = ode.y();
        if (!compressed && y0[1] > 0.0 && y1[1] <= 0.0) {
            const auto turn = ode.locate(1, 0.0);
            out.max_overlap = Law::overlap(turn.y[0]);
            compressed = true;
            if (energy_test && turn.y[3] >= d_stick) {  // already below the rupture energy at the turn
                end = turn.y;
                out.stick_reason = StickReason::energy_below_rupture;
                break;
            }
        }
        // Overdamped: crept to rest at zero load (before any turn, or after the first one
        // without turning back outward).
        if (adhesive && settled_without_turning(geo, y1[0], y1[1], sol.rtol)) {
            if (!compressed) out.max_overlap = std::max(Law::overlap(y1[0]), Law::overlap(1.0));  // the creep's limit
            end = y1;
            out.stick_reason = StickReason::settled;
            break;
        }
        if (!compressed) continue;
        if (y0[0] > geo.q_rupture && y1[0] <= geo.q_rupture) {
            end = ode.locate(0, geo.q_rupture).y;
            out.outcome = Outcome::rebound;
            break;
        }
        // An outward turn inside the step: q was smallest there. Below q_rupture means the
        // contact broke before turning (a grazing rupture, both step ends above q_rupture).
        const bool turned = y0[1] < 0.0 && y1[1] >= 0.0;
        std::optional<typename decltype(ode)::Located> turn;
        if (turned) {
            turn = ode.locate(1, 0.0);
            if (turn->y[0] <= geo.q_rupture) {
                end = ode.locate(0, geo.q_rupture, (turn->s - ode.s_prev()) / ode.last_step()).y;
                out.outcome = Outcome::rebound;
                break;
            }
        }
        if (!adhesive) continue;
        if (pr.stick_at_outward_turn) {
            if (turned) {
                end = turn->y;
                out.stick_reason = StickReason::outward_turn;
                break;
            }
        } else if (y0[3] < d_stick && y1[3] >= d_stick) {
            end = ode.locate(3, d_stick).y;
            out.stick_reason = StickReason::energy_below_rupture;
            break;
        }
    }
    finish_episode(pr, geo, end.data(), out);
    const numerics::Dopri5Stats& s = ode.stats();
    out.stats.method = sol.method == ContactMethod::dop853 ? ContactMethod::dop853 : ContactMethod::dopri5;
    out.stats.steps = s.steps;
    out.stats.rejected_steps = s.rejected;
    out.stats.rhs_evals = s.rhs_evals;
    out.stats.event_iterations = s.event_iterations;
    return out;
}

template <template <int, class> class Integrator>
NormalEpisode run_with(const NormalProblem& pr, const ContactSolverSpec& sol) {
    const bool damped = pr.alpha > 0.0;
    if (pr.law == NormalModel::jkr)
        return damped ? run<JkrLaw, true, Integrator>(pr, sol) : run<JkrLaw, false, Integrator>(pr, sol);
    return damped ? run<HertzLaw, true, Integrator>(pr, sol) : run<HertzLaw, false, Integrator>(pr, sol);
}

}  // namespace

NormalEpisode integrate_normal_episode(const NormalProblem& pr, const ContactSolverSpec& sol) {
    if (sol.method == ContactMethod::cvode_bdf) return integrate_normal_episode_cvode(pr, sol);
    if (sol.method == ContactMethod::dop853) return run_with<numerics::Dop853>(pr, sol);
    return run_with<numerics::Dopri5>(pr, sol);
}

}  // namespace fiberstick::impact
