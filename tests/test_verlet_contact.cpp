// The fixed-step velocity-Verlet DEM baseline (impact/verlet_contact.hpp) against the closed
// forms of contact.md section 5 and against the accurate integrator.
//
// Its error in e is first order in dt but not monotone in dt: the pair breaks at the first step
// past the rupture overlap, and the exit speed misses (1/2 - theta) dt times the acceleration at
// rupture, theta in [0, 1) the phase of the true rupture inside the step. At one speed the error
// therefore oscillates in sign and size as dt is halved; its envelope (the maximum over a band
// of speeds, which samples theta) is what halves with dt. The order tests fit that envelope.
#include "core/errors.hpp"
#include "impact/contact_laws.hpp"
#include "impact/normal_episode.hpp"
#include "impact/verlet_contact.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

using namespace fiberstick;
using namespace fiberstick::impact;

namespace {

double pull_off_work(double x_rupture) { return jkr::curve_energy(x_rupture) - jkr::curve_energy(jkr::x_first_touch); }
double undamped_vc(double x_rupture) { return std::sqrt(2.0 * pull_off_work(x_rupture)); }

NormalProblem problem(double x_rupture, double speed, double alpha = 0.0) {
    NormalProblem p;
    p.law = NormalModel::jkr;
    p.rupture_radius = x_rupture;
    p.approach_speed = speed;
    p.alpha = alpha;
    return p;
}

ContactSolverSpec tight(double rtol = 1e-10) {
    ContactSolverSpec s;
    s.rtol = rtol;
    s.atol = rtol * 1e-4;
    return s;
}

// Max |e - e_exact| over `n` speeds in [0.95, 1.05] * ratio * v_c, undamped.
double envelope_error(double x_rupture, double ratio, double dt, int n = 41) {
    const double vc = undamped_vc(x_rupture);
    double worst = 0.0;
    for (int i = 0; i < n; ++i) {
        const double v = ratio * vc * (0.95 + 0.1 * i / (n - 1));
        const NormalEpisode r = integrate_normal_episode_verlet(problem(x_rupture, v), {dt});
        EXPECT_EQ(r.outcome, Outcome::rebound);
        const double e_exact = std::sqrt(1.0 - (vc / v) * (vc / v));
        worst = std::max(worst, std::abs(r.exit_speed / v - e_exact));
    }
    return worst;
}

// Least-squares slope of log(err) against log(dt).
double fitted_order(const std::vector<double>& dt, const std::vector<double>& err) {
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    const double n = static_cast<double>(dt.size());
    for (std::size_t i = 0; i < dt.size(); ++i) {
        const double x = std::log(dt[i]), y = std::log(err[i]);
        sx += x, sy += y, sxx += x * x, sxy += x * y;
    }
    return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

void check_first_order(double x_rupture, const char* name) {
    const std::vector<double> dts{1.0 / 100, 1.0 / 200, 1.0 / 400, 1.0 / 800};
    std::vector<double> errs;
    for (double dt : dts) errs.push_back(envelope_error(x_rupture, 3.0, dt));
    const double order = fitted_order(dts, errs);
    std::printf("[ verlet ] %s, v = 3 v_c (+-5%%): max |e error| at dt = t*/100..t*/800: %.3e %.3e %.3e %.3e; "
                "fitted order %.3f\n",
                name, errs[0], errs[1], errs[2], errs[3], order);
    EXPECT_GE(order, 0.7) << name;
    EXPECT_LE(order, 1.5) << name;
    for (std::size_t i = 0; i < dts.size(); ++i) EXPECT_LE(errs[i], 0.25 * dts[i]) << name << " dt " << dts[i];
}

}  // namespace

TEST(VerletShape, NewtonInversionMatchesClosedForm) {
    // From guesses on either side of the root, including the fold and first touch.
    for (double d : {-1.0, -0.999999, -0.99, -0.480750, -0.2, 0.0, 0.3, 1.0, 3.0, 10.0, 40.0}) {
        const double x = jkr::contact_radius(d);
        for (double guess : {0.55, 0.7, 0.9, 1.2, 2.5}) {
            const double q = detail::shape_from_overlap(d, guess);
            EXPECT_NEAR(jkr::overlap(q * q), d, 1e-13 * std::max(1.0, std::abs(d))) << d << " " << guess;
            // Forward error: ill-conditioned only next to the fold (x - x_fold ~ sqrt(d + 1)).
            EXPECT_NEAR(q * q, x, d > -0.99 ? 1e-13 : 1e-7) << d << " " << guess;
        }
    }
    EXPECT_DOUBLE_EQ(detail::shape_from_overlap(-1.5, 0.8), 1.0 / jkr::cbrt6);
}

TEST(VerletUndamped, CriticalOverlapRestitutionIsFirstOrder) { check_first_order(jkr::x_fold, "critical_overlap"); }
TEST(VerletUndamped, MaxTensionRestitutionIsFirstOrder) { check_first_order(jkr::x_max_tension, "max_tension"); }

TEST(VerletUndamped, ConvergesToClosedForm) {
    for (double xr : {jkr::x_fold, jkr::x_max_tension}) {
        const double vc = undamped_vc(xr);
        for (double ratio : {1.2, 3.0, 10.0}) {
            const double v = ratio * vc, e = std::sqrt(1.0 - 1.0 / (ratio * ratio));
            const NormalEpisode r = integrate_normal_episode_verlet(problem(xr, v), {1e-4});
            ASSERT_EQ(r.outcome, Outcome::rebound);
            EXPECT_EQ(r.stick_reason, StickReason::none);
            // phase error of the rupture step: |1/2 - theta| dt |a_rupture| / v with |a_rupture| <= 1
            EXPECT_NEAR(r.exit_speed / v, e, 0.6e-4 / v + 1e-6) << xr << " " << ratio;
            EXPECT_LE(std::abs(r.energy.residual), 2e-4 * r.energy.reference);
            EXPECT_NEAR(r.energy.rupture, pull_off_work(xr), 1e-14);
            EXPECT_NEAR(r.contact_time, r.stats.steps * 1e-4, 1e-12);
            EXPECT_EQ(r.stats.rhs_evals, r.stats.steps);  // initial force + all but the rupture step
            // undamped: velocity Verlet is second order away from rupture
            const NormalEpisode ref = integrate_normal_episode(problem(xr, v), tight(1e-10));
            EXPECT_NEAR(r.max_overlap, ref.max_overlap, 1e-6 * ref.max_overlap) << xr << " " << ratio;
        }
    }
}

TEST(VerletUndamped, BelowCriticalSticksWithClosedLedger) {
    const double dt = 1e-3;
    for (double xr : {jkr::x_fold, jkr::x_max_tension}) {
        const double vc = undamped_vc(xr);
        double worst = 0.0;
        for (double ratio : {0.0, 0.3, 0.9, 0.99}) {
            for (bool to_turn : {false, true}) {
                NormalProblem p = problem(xr, ratio * vc);
                p.stick_at_outward_turn = to_turn;
                const NormalEpisode r = integrate_normal_episode_verlet(p, {dt});
                ASSERT_EQ(r.outcome, Outcome::stick) << xr << " " << ratio;
                EXPECT_EQ(r.stick_reason, to_turn ? StickReason::outward_turn : StickReason::energy_below_rupture);
                EXPECT_NEAR(r.energy.reference, std::max(r.energy.initial_kinetic, pull_off_work(xr)), 1e-14);
                const double rel = std::abs(r.energy.residual) / r.energy.reference;
                worst = std::max(worst, rel);
                EXPECT_LE(rel, 1e-2) << xr << " " << ratio;
                if (to_turn) {
                    EXPECT_LT(r.energy_margin, 0.0);
                }
            }
        }
        std::printf("[ verlet ] stick below v_c (x_r = %.4f), dt = t*/1000: max |residual| / reference = %.2e\n", xr,
                    worst);
    }
}

TEST(VerletUndamped, FirstContactLossShiftsCriticalVelocity) {
    NormalProblem p = problem(jkr::x_fold, 0.0);
    p.first_contact_energy = -jkr::curve_energy(jkr::x_first_touch);  // snap_on
    const double vc = std::sqrt(2.0 * (pull_off_work(jkr::x_fold) + p.first_contact_energy));
    p.approach_speed = 3.0 * vc;
    const NormalEpisode r = integrate_normal_episode_verlet(p, {1e-4});
    ASSERT_EQ(r.outcome, Outcome::rebound);
    EXPECT_NEAR(r.exit_speed / p.approach_speed, std::sqrt(1.0 - 1.0 / 9.0), 1e-4);
    EXPECT_NEAR(r.energy.first_contact, p.first_contact_energy, 1e-14);
    p.approach_speed = 0.9 * vc;
    EXPECT_EQ(integrate_normal_episode_verlet(p, {1e-4}).outcome, Outcome::stick);
}

TEST(VerletDamped, AgreesWithAccurateIntegrator) {
    double worst_ratio = 0.0;
    for (double xr : {jkr::x_fold, jkr::x_max_tension}) {
        for (double alpha : {0.1, 0.5}) {
            for (double v : {2.5, 5.0, 20.0}) {
                const NormalProblem p = problem(xr, v, alpha);
                const NormalEpisode ref = integrate_normal_episode(p, tight(1e-10));
                for (double dt : {1e-2, 1e-3}) {
                    const NormalEpisode r = integrate_normal_episode_verlet(p, {dt});
                    ASSERT_EQ(r.outcome, ref.outcome) << xr << " " << alpha << " " << v;
                    const double de = std::abs(r.exit_speed - ref.exit_speed) / v;
                    worst_ratio = std::max(worst_ratio, de / dt);
                    EXPECT_LE(de, 10.0 * dt) << xr << " " << alpha << " " << v << " " << dt;
                    EXPECT_NEAR(r.contact_time, ref.contact_time, 2.0 * dt);
                    // first order too: the dashpot sees v_half, O(dt) behind v (LAMMPS's scheme)
                    EXPECT_NEAR(r.max_overlap, ref.max_overlap, 0.5 * dt * ref.max_overlap);  // seen: <= 0.17 dt
                    EXPECT_NEAR(r.energy.dashpot, ref.energy.dashpot, 10.0 * dt * ref.energy.initial_kinetic);
                    EXPECT_LE(std::abs(r.energy.residual), 10.0 * dt * r.energy.reference);
                }
            }
        }
    }
    std::printf("[ verlet ] damped vs accurate (rtol 1e-10): max |e_verlet - e_ref| / dt = %.3f\n", worst_ratio);
}

TEST(VerletDamped, SticksLikeAccurateIntegrator) {
    for (double alpha : {0.3, 3.0}) {   // 3.0 is overdamped near zero load: may settle without turning
        for (double v : {0.5, 1.2}) {
            const NormalProblem p = problem(jkr::x_fold, v, alpha);
            const NormalEpisode ref = integrate_normal_episode(p, tight(1e-10));
            const NormalEpisode r = integrate_normal_episode_verlet(p, {1e-3});
            ASSERT_EQ(ref.outcome, Outcome::stick);
            ASSERT_EQ(r.outcome, Outcome::stick) << alpha << " " << v;
            EXPECT_EQ(r.stick_reason, ref.stick_reason) << alpha << " " << v;  // settled for alpha = 3
            EXPECT_NEAR(r.max_overlap, ref.max_overlap, 1e-2 * ref.max_overlap);
            EXPECT_LE(std::abs(r.energy.residual), 1e-2 * r.energy.reference) << alpha << " " << v;
        }
    }
}

TEST(VerletInput, RejectsHertzAndBadSteps) {
    NormalProblem p = problem(jkr::x_fold, 2.0);
    p.law = NormalModel::hertz;
    EXPECT_THROW(integrate_normal_episode_verlet(p, {1e-3}), InputError);
    p.law = NormalModel::jkr;
    EXPECT_THROW(integrate_normal_episode_verlet(p, {0.0}), InputError);
    EXPECT_THROW(integrate_normal_episode_verlet(p, {-1e-3}), InputError);
    EXPECT_THROW(integrate_normal_episode_verlet(p, {std::nan("")}), InputError);
    p.rupture_radius = 0.0;
    EXPECT_THROW(integrate_normal_episode_verlet(p, {1e-3}), InputError);
    p.rupture_radius = jkr::x_fold;
    EXPECT_THROW(integrate_normal_episode_verlet(p, {1e-4, 100}), NumericalError);  // needs ~3000 steps
}
