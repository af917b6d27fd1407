// The normal episode with CVODE BDF: the same smooth system as the dopri5 path (contact-radius
// variable, time change dt/ds = d delta/dq), analytic Jacobian, root functions for the turning
// points (p = 0) and rupture (q = q_rupture). Kept as the general-purpose reference and for the
// work-precision comparison (bench/bench_impact).
#include "core/errors.hpp"
#include "impact/contact_laws.hpp"
#include "impact/normal_episode.hpp"
#include "numerics/sundials.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace fiberstick::impact {

namespace {

template <class Law>
struct EpisodeSystem final : sundials::OdeSystem {
    double alpha = 0.0, q_rupture = 0.0, d_stick = 0.0;
    std::size_t size() const override { return 4; }
    void rhs(double, const double* y, double* f) override {
        const LawPoint L = Law::at(y[0]);
        const double gc = alpha * L.g * L.c;
        f[0] = y[1];
        f[1] = -L.g * L.F - gc * y[1];
        f[2] = L.g;
        f[3] = gc * y[1] * y[1];
    }
    bool has_jacobian() const override { return true; }
    void jacobian(double, const double* y, const double*, double* J) override {
        const LawPoint L = Law::at(y[0]);
        const LawSlopes d = Law::slopes(y[0]);
        const double p = y[1];
        const double gc = alpha * L.g * L.c, dgc = alpha * (d.dg * L.c + L.g * d.dc);
        J[1 + 0 * 4] = -(d.dg * L.F + L.g * d.dF) - dgc * p;
        J[2 + 0 * 4] = d.dg;
        J[3 + 0 * 4] = dgc * p * p;
        J[0 + 1 * 4] = 1.0;
        J[1 + 1 * 4] = -gc;
        J[3 + 1 * 4] = 2.0 * gc * p;
    }
    std::size_t root_count() const override { return 3; }
    void roots(double, const double* y, double* g) override {
        g[0] = y[1];              // turning points
        g[1] = y[0] - q_rupture;  // rupture (downward)
        g[2] = y[3] - d_stick;    // the dashpot work after which a stick is certain (upward)
    }
};

template <class Law>
NormalEpisode run(const NormalProblem& pr, const ContactSolverSpec& sol) {
    const EpisodeGeometry geo = episode_geometry(pr);
    NormalEpisode out;
    const double p0 = start_episode(pr, out);

    EpisodeSystem<Law> sys;
    sys.alpha = pr.alpha;
    sys.q_rupture = geo.q_rupture;
    // the stick-energy root only where it ends the episode (elsewhere it could sit on zero)
    sys.d_stick = pr.law == NormalModel::jkr && !pr.stick_at_outward_turn ? stick_dashpot_work(geo, p0)
                                                                           : std::numeric_limits<double>::max();
    sundials::Cvode cv(sys, sundials::Method::bdf);
    // Absolute tolerances in each component's own scale: q ~ 1, p ~ p0, t ~ 1, D ~ p0^2 / 2 (the
    // quadratures start at 0, where a bare atol would demand an impossible absolute accuracy).
    const double ps = std::max(1.0, p0);
    const std::array<double, 4> atol{sol.atol, sol.atol * ps, sol.atol, sol.atol * ps * ps};
    cv.set_tolerances(sol.rtol, atol);
    cv.set_init_step(1e-3 / ps);
    cv.set_max_steps(-1);  // counted here instead, against solver.contact.max_steps
    const std::array<int, 3> dirs{0, -1, +1};
    cv.set_root_directions(dirs);
    cv.set_no_inactive_root_warn();
    const std::array<double, 4> y0{geo.q_start, p0, 0.0, 0.0};
    cv.reinit(0.0, y0);

    const bool adhesive = pr.law == NormalModel::jkr;
    const bool energy_test = adhesive && !pr.stick_at_outward_turn;
    bool compressed = false;
    std::array<double, 4> end{};
    for (;;) {
        if (cv.stats().steps >= sol.max_steps)
            throw NumericalError(fmt::format(
                "contact integrator (cvode_bdf) failed: too many steps (solver.contact.max_steps = {}) at s = {:.6g}; "
                "state q = {:.10g}, p = {:.10g}, t = {:.10g}",
                sol.max_steps, cv.t(), cv.state()[0], cv.state()[1], cv.state()[2]));
        const sundials::Result r = cv.step(1e30);
        const auto y = cv.state();
        if (r.root_found()) {
            if (r.roots[0] < 0 && !compressed) {
                out.max_overlap = Law::overlap(y[0]);
                compressed = true;
                if (energy_test && y[3] >= sys.d_stick) {  // already below the rupture energy at the turn
                    std::copy(y.begin(), y.end(), end.begin());
                    out.stick_reason = StickReason::energy_below_rupture;
                    break;
                }
            } else if (r.roots[2] > 0 && compressed && energy_test) {
                std::copy(y.begin(), y.end(), end.begin());
                out.stick_reason = StickReason::energy_below_rupture;
                break;
            } else if (r.roots[1] < 0 && compressed) {
                std::copy(y.begin(), y.end(), end.begin());
                out.outcome = Outcome::rebound;
                break;
            } else if (r.roots[0] > 0 && compressed && y[0] <= geo.q_rupture) {
                // both crossings of q_rupture fell inside one step: CVODE's root finding only
                // sees sign changes at step ends (the dopri5 path locates this case)
                throw NumericalError(fmt::format(
                    "contact integrator (cvode_bdf): a grazing rupture inside one step at s = {:.10g} "
                    "(q = {:.10g} < q_rupture = {:.10g} at the outward turn); use solver.contact.method = \"dopri5\"",
                    cv.t(), y[0], geo.q_rupture));
            } else if (r.roots[0] > 0 && compressed && adhesive && pr.stick_at_outward_turn) {
                std::copy(y.begin(), y.end(), end.begin());
                out.stick_reason = StickReason::outward_turn;
                break;
            }
            continue;
        }
        if (adhesive && settled_without_turning(geo, y[0], y[1], sol.rtol)) {
            if (!compressed) out.max_overlap = std::max(Law::overlap(y[0]), Law::overlap(1.0));
            std::copy(y.begin(), y.end(), end.begin());
            out.stick_reason = StickReason::settled;
            break;
        }
    }
    finish_episode(pr, geo, end.data(), out);
    const sundials::Stats st = cv.stats();
    out.stats.method = ContactMethod::cvode_bdf;
    out.stats.steps = st.steps;
    out.stats.rhs_evals = st.rhs_evals;
    out.stats.rejected_steps = st.error_test_fails;
    out.stats.jacobian_evals = st.jacobian_evals;
    out.stats.root_evals = st.root_evals;
    out.stats.nonlinear_iterations = st.nonlinear_iters;
    return out;
}

}  // namespace

NormalEpisode integrate_normal_episode_cvode(const NormalProblem& pr, const ContactSolverSpec& sol) {
    return pr.law == NormalModel::jkr ? run<JkrLaw>(pr, sol) : run<HertzLaw>(pr, sol);
}

}  // namespace fiberstick::impact
