#include "impact/verlet_contact.hpp"

#include "core/errors.hpp"
#include "impact/contact_laws.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace fiberstick::impact {

namespace {

constexpr double q_fold = 1.0 / jkr::cbrt6;        // sqrt(6^(-2/3)) = 6^(-1/3)
constexpr double inv_cbrt6 = 1.0 / jkr::cbrt6;
constexpr double settle_tol = 1e-8;                // overdamped creep: fraction of the well depth

// Newton on h(q) = 2 q^4 - 4/3 q - d = 0, d = delta_hat / 6^(1/3). h is convex and increasing for
// q > q_fold: from the right the iterates decrease monotonically, from the left the first step
// lands on the right. The integrator starts it from the quadratic extrapolation
// 3 q_n - 3 q_(n-1) + q_(n-2) (off by O(dt^3)), so 1-2 iterations suffice; the Newton divisions
// sit on the step's dependency chain and set its cost.
inline double newton_shape(double d, double q) {
    for (int k = 0; k < 40; ++k) {
        const double q2 = q * q;
        const double h = q * (2.0 * q2 * q - 4.0 / 3.0) - d;
        const double hp = 8.0 * q2 * q - 4.0 / 3.0;
        if (hp <= 1e-12) {
            // At (or left of) the fold, where h' = 0: no root if h >= 0 there (delta <= -1, clamp);
            // else restart right of the root from h(q) ~ h(q_fold) + 12 q_fold^2 (q - q_fold)^2.
            const double hf = q_fold * (2.0 * q_fold * q_fold * q_fold - 4.0 / 3.0) - d;
            if (hf >= 0.0) return q_fold;
            q = q_fold + std::sqrt(-hf / (12.0 * q_fold * q_fold)) * (1.0 + 1e-3) + 1e-12;
            continue;
        }
        const double dq = h / hp;
        q -= dq;
        if (q <= q_fold) q = q_fold;  // overshoot past the fold: restarted above
        // Quadratic convergence, e_next ~ (h''/2h') e^2 with h''/2h' ~ 2-3 away from the fold:
        // after a correction of 3e-8 the error is ~2e-15.
        if (std::abs(dq) <= 3e-8 * q) break;
    }
    return q;
}

struct State {
    double delta, q, q1, q2, v, f, dashpot;  // q1, q2: q one and two steps back
    std::int64_t steps, force_evals;
};

[[noreturn]] void fail(const char* why, const State& s, const NormalProblem& pr, const VerletSettings& set) {
    throw NumericalError(fmt::format(
        "contact integrator (verlet) failed: {} after {} steps of dt = {:.6g}; state delta = {:.10g}, "
        "v = {:.10g}, x = {:.10g}, dashpot = {:.10g}; problem: alpha = {:.6g}, approach speed {:.10g} "
        "(normalised)",
        why, s.steps, set.dt, s.delta, s.v, s.q * s.q, s.dashpot, pr.alpha, pr.approach_speed));
}

template <bool Damped>
NormalEpisode run(const NormalProblem& pr, const VerletSettings& set) {
    const EpisodeGeometry geo = episode_geometry(pr);
    NormalEpisode out;
    const double p0 = start_episode(pr, out);

    const double dt = set.dt, half = 0.5 * set.dt;
    const double delta_rupture = JkrLaw::overlap(geo.q_rupture);
    const double ac = pr.alpha * JkrLaw::c0;  // dashpot: -alpha c0 q v

    // Contact from the start: x jumps to x_first_touch and the force to -8/9 F_C.
    State s{0.0, geo.q_start, geo.q_start, geo.q_start, p0, 0.0, 0.0, 0, 1};
    {
        const double q3 = s.q * s.q * s.q;
        s.f = -4.0 * q3 * (q3 - 1.0);
        if constexpr (Damped) s.f -= ac * s.q * p0;
    }

    // One velocity-Verlet step; true when the pair broke (then v is the drift velocity).
    auto step = [&]() -> bool {
        const double vh = s.v + half * s.f;
        s.delta += dt * vh;
        ++s.steps;
        if (s.delta < delta_rupture) {
            s.v = vh;
            return true;
        }
        const double q_guess = 3.0 * (s.q - s.q1) + s.q2;  // quadratic extrapolation, O(dt^3)
        s.q2 = s.q1;
        s.q1 = s.q;
        s.q = newton_shape(s.delta * inv_cbrt6, q_guess);
        ++s.force_evals;
        const double q3 = s.q * s.q * s.q;
        s.f = -4.0 * q3 * (q3 - 1.0);
        if constexpr (Damped) {
            const double cd = ac * s.q;
            s.f -= cd * vh;
            s.dashpot += cd * vh * vh * dt;
        }
        s.v = vh + half * s.f;
        return false;
    };
    auto guard = [&]() {
        if (s.steps >= set.max_steps) fail("too many steps (max_steps)", s, pr, set);
        if (!std::isfinite(s.v) || !std::isfinite(s.delta)) fail("non-finite state", s, pr, set);
    };

    bool ruptured = false, done = false;
    double max_delta = 0.0;
    // Compression: until the velocity turns (v from > 0 to <= 0).
    for (double v_prev = s.v;; v_prev = s.v) {
        guard();
        if (step()) {  // cannot happen from delta = 0 with delta_rupture < 0; kept for safety
            ruptured = true;
            break;
        }
        max_delta = std::max(max_delta, s.delta);
        if (v_prev > 0.0 && s.v <= 0.0) break;
        if constexpr (Damped) {
            if ((s.steps & 15) == 0 && settled_without_turning(geo, s.q, s.v, settle_tol)) {
                max_delta = std::max(s.delta, JkrLaw::overlap(1.0));  // the limit of the creep
                out.stick_reason = StickReason::settled;
                done = true;
                break;
            }
        }
    }
    out.max_overlap = max_delta;
    // Restitution phase: rupture, or a stick proved by the energy or by an outward turn.
    if (!ruptured && !done) {
        const bool energy_test = !pr.stick_at_outward_turn;
        for (double v_prev = s.v;; v_prev = s.v) {
            guard();
            if (step()) {
                ruptured = true;
                break;
            }
            if (energy_test && 0.5 * s.v * s.v + JkrLaw::energy(s.q) < geo.energy_rupture) {
                out.stick_reason = StickReason::energy_below_rupture;
                break;
            }
            if (v_prev < 0.0 && s.v >= 0.0) {
                out.stick_reason = StickReason::outward_turn;
                break;
            }
        }
    }

    out.outcome = ruptured ? Outcome::rebound : Outcome::stick;
    if (ruptured) out.stick_reason = StickReason::none;
    const double end[4] = {ruptured ? geo.q_rupture : s.q, s.v, static_cast<double>(s.steps) * dt, s.dashpot};
    finish_episode(pr, geo, end, out);
    out.stats.steps = s.steps;
    out.stats.rhs_evals = s.force_evals;
    return out;
}

}  // namespace

namespace detail {
double shape_from_overlap(double delta_hat, double q_guess) {
    if (delta_hat <= -1.0) return q_fold;
    return newton_shape(delta_hat * inv_cbrt6, std::max(q_guess, q_fold));
}
}  // namespace detail

NormalEpisode integrate_normal_episode_verlet(const NormalProblem& pr, const VerletSettings& set) {
    if (pr.law != NormalModel::jkr)
        throw InputError(fmt::format("verlet contact baseline: JKR law only (got {})", to_string(pr.law)));
    if (!(set.dt > 0.0) || !std::isfinite(set.dt))
        throw InputError(fmt::format("verlet contact baseline: time step dt = {} must be finite and > 0", set.dt));
    if (set.max_steps <= 0)
        throw InputError(fmt::format("verlet contact baseline: max_steps = {} must be > 0", set.max_steps));
    if (!(pr.rupture_radius >= jkr::x_fold * (1.0 - 1e-12) && pr.rupture_radius < jkr::x_first_touch))
        throw InputError(fmt::format(
            "verlet contact baseline: rupture radius x = {} must lie in [6^(-2/3), x_first_touch) on the stable branch",
            pr.rupture_radius));
    if (!(pr.alpha >= 0.0) || !(pr.approach_speed >= 0.0))
        throw InputError(fmt::format("verlet contact baseline: alpha = {} and approach speed = {} must be >= 0",
                                     pr.alpha, pr.approach_speed));
    return pr.alpha > 0.0 ? run<true>(pr, set) : run<false>(pr, set);
}

}  // namespace fiberstick::impact
