#include "core/errors.hpp"
#include "impact/contact_laws.hpp"
#include "impact/single_impact.hpp"

#include <boost/math/tools/roots.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace fiberstick::impact {

double critical_approach_speed(NormalProblem pr, const ContactSolverSpec& solver, double tol, int* episodes) {
    pr.stick_at_outward_turn = true;  // smooth margin across v_c
    ContactSolverSpec sol = solver;
    sol.rtol = std::min(solver.rtol, 0.01 * tol);  // the margin must be resolved well below tol
    sol.atol = std::min(solver.atol, 1e-4 * sol.rtol);
    const EpisodeGeometry geo = episode_geometry(pr);
    // Undamped: 1/2 v_c^2 = pull-off work + first-contact loss, exactly (contact.md section 5).
    const double v0 = std::sqrt(2.0 * (geo.energy_rupture - geo.energy_start + pr.first_contact_energy));
    int count = 0;
    auto margin = [&](double v) {
        pr.approach_speed = v;
        ++count;
        return integrate_normal_episode(pr, sol).energy_margin;
    };
    // The dashpot only removes energy, so v_c >= the undamped value: bracket upward from it.
    double lo = v0 * (1.0 - 1e-9), hi = v0 * 1.5;
    double f_lo = margin(lo), f_hi = margin(hi);
    for (int k = 0; f_hi <= 0.0; ++k) {
        if (k > 60) throw NumericalError(fmt::format("vcrit: no rebound found up to v = {:.6g} v*", hi));
        lo = hi, f_lo = f_hi;
        hi *= 2.0;
        f_hi = margin(hi);
    }
    double vc = v0;  // undamped: the closed form is the root itself (up to rounding)
    if (f_lo <= 0.0) {
        std::uintmax_t iters = 200;
        auto stop = [tol](double a, double b) { return std::abs(b - a) <= 0.25 * tol * std::min(a, b); };
        auto r = boost::math::tools::toms748_solve(margin, lo, hi, f_lo, f_hi, stop, iters);
        vc = 0.5 * (r.first + r.second);
    }
    if (episodes) *episodes = count;
    return vc;
}

CriticalVelocity critical_velocity(const ContactSetup& c, const ContactSolverSpec& solver, double tol) {
    if (c.law != NormalModel::jkr)
        throw InputError(
            "vcrit: the contact is adhesion-free (Hertz, or JKR with surface_energy = 0): every impact "
            "rebounds, so there is no critical sticking velocity; set particle.surface_energy > 0 and contact.normal = \"jkr\"");
    if (!(tol >= 1e-13 && tol <= 1e-2))
        throw InputError(fmt::format("vcrit: relative tolerance {} is out of range: allowed [1e-13, 1e-2]", tol));
    const NormalProblem pr = make_normal_problem(c, c.velocity_scale);
    CriticalVelocity out;
    out.relative_tolerance = tol;
    const EpisodeGeometry geo = episode_geometry(pr);
    out.undamped_closed_form =
        std::sqrt(2.0 * (geo.energy_rupture - geo.energy_start + pr.first_contact_energy)) * c.velocity_scale;
    out.normalised = critical_approach_speed(pr, solver, tol, &out.episodes);
    out.velocity = out.normalised * c.velocity_scale;
    return out;
}

}  // namespace fiberstick::impact
