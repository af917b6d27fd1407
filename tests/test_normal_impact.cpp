// Normal single impacts against closed forms and conservation laws (contact.md section 5).
#include "core/errors.hpp"
#include "impact/contact_laws.hpp"
#include "impact/single_impact.hpp"

#include <boost/math/quadrature/gauss_kronrod.hpp>
#include <boost/math/special_functions/beta.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

using namespace fiberstick;
using namespace fiberstick::impact;

namespace {

Scene polymer_on_glass() {
    Scene s;
    s.source = "test";
    s.particle = {5e-6, 1050.0, {3.0e9, 0.33, 0.05}};
    s.target.kind = TargetKind::flat;
    s.target.material = {70e9, 0.22, 0.05};
    return s;
}

Scene silica_on_fiber() {
    Scene s;
    s.source = "test";
    s.particle = {1e-6, 2200.0, {70e9, 0.17, 0.2}};
    s.target = {TargetKind::fiber, 20e-6, {3.0e9, 0.35, 0.03}};
    return s;
}

ContactSolverSpec tight(double rtol = 1e-10) {
    ContactSolverSpec s;
    s.rtol = rtol;
    s.atol = rtol * 1e-4;
    return s;
}

// Rebounds: residual <= 1e-8 of the initial kinetic energy. Sticks: of the larger of that and the
// pull-off work (a slow stick's ledger terms are set by the adhesion energy, not by its kinetic energy).
void expect_ledger_closed(const ImpactResult& r) {
    const double scale = r.energy.reference;
    EXPECT_LE(std::abs(r.energy.residual), 1e-8 * scale);
}

// Pull-off work of a rupture rule by quadrature of the force law (independent of the code's antiderivative).
double pull_off_work(double x_rupture) {
    auto f = [](double x) { return jkr::force(x) * jkr::overlap_slope(x); };
    return -boost::math::quadrature::gauss_kronrod<double, 61>::integrate(f, x_rupture, jkr::x_first_touch, 10, 1e-15);
}

}  // namespace

TEST(HertzImpact, UndampedClosedForms) {
    Scene s = polymer_on_glass();
    s.contact.normal = NormalModel::hertz;
    const ContactSetup c = make_contact_setup(s);
    for (double v : {1e-4, 0.01, 1.0, 30.0, 300.0}) {
        const ImpactResult r = resolve_normal_impact(c, v, tight(1e-10));
        ASSERT_EQ(r.outcome, Outcome::rebound);
        EXPECT_NEAR(r.restitution, 1.0, 1e-7) << v;
        // delta_max = (15 m v^2 / (16 E sqrt R))^(2/5); t_c = 4/5 B(2/5, 1/2) delta_max / v
        const double dmax = std::pow(15.0 * c.mass * v * v / (16.0 * c.youngs_modulus * std::sqrt(c.radius)), 0.4);
        const double tc = 0.8 * boost::math::beta(0.4, 0.5) * dmax / v;
        EXPECT_NEAR(r.max_overlap / dmax, 1.0, 1e-7) << v;
        EXPECT_NEAR(r.contact_time / tc, 1.0, 1e-7) << v;
        expect_ledger_closed(r);
    }
    EXPECT_NEAR(0.8 * boost::math::beta(0.4, 0.5), 2.943275, 1e-6);
}

TEST(HertzImpact, DashpotReproducesTargetRestitutionAtAllSpeeds) {
    for (double e : {0.05, 0.3, 0.5, 0.7, 0.9, 0.99}) {
        Scene s = polymer_on_glass();
        s.contact.normal = NormalModel::hertz;
        s.contact.damping = DampingSpec{e, std::nullopt};
        const ContactSetup c = make_contact_setup(s);
        for (double v : {1e-3, 0.1, 1.0, 10.0, 300.0}) {
            const ImpactResult r = resolve_normal_impact(c, v, tight(1e-9));
            ASSERT_EQ(r.outcome, Outcome::rebound);
            EXPECT_NEAR(r.restitution, e, 1e-4) << "e " << e << " v " << v;
            expect_ledger_closed(r);
            // everything lost went into the dashpot
            EXPECT_NEAR(r.energy.dashpot / r.energy.initial_kinetic, 1.0 - e * e, 2e-4);
        }
    }
}

TEST(JkrImpact, UndampedCriticalVelocity) {
    const ContactSetup c = make_contact_setup(polymer_on_glass());
    const CriticalVelocity vc = critical_velocity(c, tight(1e-8), 1e-10);
    EXPECT_NEAR(vc.normalised, 1.367848, 1e-6 * 1.367848);
    EXPECT_NEAR(vc.normalised, std::sqrt(2 * pull_off_work(jkr::x_fold)), 1e-9);
    EXPECT_NEAR(vc.velocity / vc.undamped_closed_form, 1.0, 1e-9);

    Scene mt = polymer_on_glass();
    mt.contact.rupture = RuptureRule::max_tension;
    const CriticalVelocity vm = critical_velocity(make_contact_setup(mt), tight(1e-8), 1e-10);
    EXPECT_NEAR(vm.normalised, std::sqrt(2 * 0.462014), 1e-6 * vm.normalised);
    // the two rules differ by a factor ~1.42 (contact.md section 3)
    EXPECT_NEAR(vc.normalised / vm.normalised, 1.423, 1e-3);
}

TEST(JkrImpact, CriticalVelocityMaterialForm) {
    // v_c = 1.3678 * 2.3971 (gamma^5 / (rho^3 E^2 R^5))^(1/6) for a sphere on a flat; with w = 2 gamma
    // this is Thornton & Ning's 1.84 (w^5 / (rho^3 E^2 R^5))^(1/6) (contact.md section 5)
    Scene s = polymer_on_glass();
    const ContactSetup c = make_contact_setup(s);
    const double g = c.surface_energy, rho = s.particle.density, E = c.youngs_modulus, R = c.radius;
    const double vc = critical_velocity(c, tight(), 1e-10).velocity;
    EXPECT_NEAR(vc / (1.367848 * 2.3971 * std::pow(std::pow(g, 5) / (rho * rho * rho * E * E * std::pow(R, 5)), 1.0 / 6.0)), 1.0, 1e-4);
    EXPECT_NEAR(vc / (1.84 * std::pow(std::pow(2 * g, 5) / (rho * rho * rho * E * E * std::pow(R, 5)), 1.0 / 6.0)), 1.0, 3e-3);
}

class UndampedRestitution : public ::testing::TestWithParam<RuptureRule> {};

TEST_P(UndampedRestitution, MatchesEnergyClosedForm) {
    // e(v) = sqrt(1 - (v_c/v)^2), exactly, for v/v_c in [1.001, 1000]
    Scene s = polymer_on_glass();
    s.contact.rupture = GetParam();
    const ContactSetup c = make_contact_setup(s);
    const double vc = std::sqrt(2 * pull_off_work(rupture_radius(GetParam()))) * c.velocity_scale;
    for (double ratio : {1.001, 1.003, 1.01, 1.1, 1.5, 2.0, 5.0, 10.0, 100.0, 1000.0}) {
        // near v_c e is small and sensitive to the energy error (de = dE / e): tighter there
        const ImpactResult r = resolve_normal_impact(c, ratio * vc, tight(ratio < 1.01 ? 1e-11 : 1e-10));
        ASSERT_EQ(r.outcome, Outcome::rebound) << ratio;
        const double exact = std::sqrt(1.0 - 1.0 / (ratio * ratio));
        EXPECT_NEAR(r.restitution, exact, 1e-7 * exact) << ratio;
        expect_ledger_closed(r);
    }
    for (double ratio : {0.999, 0.9, 0.5, 0.01}) {
        const ImpactResult r = resolve_normal_impact(c, ratio * vc, tight(1e-10));
        EXPECT_EQ(r.outcome, Outcome::stick) << ratio;
        EXPECT_EQ(r.restitution, 0.0);
        expect_ledger_closed(r);
    }
}
INSTANTIATE_TEST_SUITE_P(BothRuptureRules, UndampedRestitution,
                         ::testing::Values(RuptureRule::critical_overlap, RuptureRule::max_tension));

TEST(JkrImpact, SnapOnFirstContactLossClosedForm) {
    // undamped with snap-on: 1/2 v_out^2 = 1/2 v^2 - 0.846613 - 0.935503 (in F_C delta_C / m)
    Scene s = polymer_on_glass();
    s.contact.first_contact_loss.kind = FirstContactLoss::Kind::snap_on;
    const ContactSetup c = make_contact_setup(s);
    const double loss = pull_off_work(jkr::x_fold) + (-jkr::curve_energy(jkr::x_first_touch));
    for (double vh : {2.0, 3.0, 10.0, 100.0}) {
        const ImpactResult r = resolve_normal_impact(c, vh * c.velocity_scale, tight());
        ASSERT_EQ(r.outcome, Outcome::rebound);
        EXPECT_NEAR(r.restitution, std::sqrt(1.0 - 2.0 * loss / (vh * vh)), 1e-8);
        EXPECT_NEAR(r.energy.first_contact / (c.pull_off_force * c.critical_overlap), 0.846613, 1e-6);
        expect_ledger_closed(r);
    }
    // a numeric loss bigger than the kinetic energy: stuck at touch, all kinetic energy removed
    s.contact.first_contact_loss = {FirstContactLoss::Kind::energy, 50.0};
    const ContactSetup c2 = make_contact_setup(s);
    const ImpactResult r = resolve_normal_impact(c2, 2.0 * c2.velocity_scale, tight());
    EXPECT_EQ(r.outcome, Outcome::stick);
    EXPECT_DOUBLE_EQ(r.energy.first_contact, r.energy.initial_kinetic);
    expect_ledger_closed(r);
}

TEST(JkrImpact, Universality) {
    // two very different materials and sizes at the same v/v* and alpha give the same e
    Scene a = polymer_on_glass();
    Scene b = silica_on_fiber();
    a.contact.damping = DampingSpec{std::nullopt, 0.3};
    b.contact.damping = DampingSpec{std::nullopt, 0.3};
    const ContactSetup ca = make_contact_setup(a), cb = make_contact_setup(b);
    ASSERT_GT(std::abs(std::log(ca.velocity_scale / cb.velocity_scale)), 0.1);
    for (double vh : {1.5, 2.0, 5.0, 50.0}) {
        const ImpactResult ra = resolve_normal_impact(ca, vh * ca.velocity_scale, tight());
        const ImpactResult rb = resolve_normal_impact(cb, vh * cb.velocity_scale, tight());
        ASSERT_EQ(ra.outcome, rb.outcome);
        EXPECT_NEAR(ra.restitution, rb.restitution, 1e-8) << vh;
        EXPECT_NEAR(ra.contact_time / ca.time_scale, rb.contact_time / cb.time_scale, 1e-8);
        expect_ledger_closed(ra);
        expect_ledger_closed(rb);
    }
}

TEST(JkrImpact, DampedCriticalVelocityBracketsOutcome) {
    Scene s = polymer_on_glass();
    s.contact.damping = DampingSpec{0.7, std::nullopt};
    const ContactSetup c = make_contact_setup(s);
    const CriticalVelocity vc = critical_velocity(c, tight(1e-8), 1e-8);
    EXPECT_GT(vc.velocity, vc.undamped_closed_form);  // the dashpot raises v_c
    const ContactSolverSpec sol = tight(1e-10);
    EXPECT_EQ(resolve_normal_impact(c, vc.velocity * (1 + 1e-6), sol).outcome, Outcome::rebound);
    EXPECT_EQ(resolve_normal_impact(c, vc.velocity * (1 - 1e-6), sol).outcome, Outcome::stick);
}

TEST(JkrImpact, DampedRestitutionRisesTowardHertzLimit) {
    Scene s = polymer_on_glass();
    s.contact.damping = DampingSpec{0.7, std::nullopt};
    const ContactSetup c = make_contact_setup(s);
    double prev = 0.0;
    for (double vh : {5.0, 20.0, 100.0, 1000.0, 1e4, 1e5}) {
        const ImpactResult r = resolve_normal_impact(c, vh * c.velocity_scale, tight());
        ASSERT_EQ(r.outcome, Outcome::rebound);
        EXPECT_GT(r.restitution, prev);
        EXPECT_LT(r.restitution, 0.7);  // approaches the adhesion-free value from below
        prev = r.restitution;
        expect_ledger_closed(r);
    }
    EXPECT_NEAR(prev, 0.7, 5e-3);
}

TEST(JkrImpact, StickIsDetectedEarlyAndExactly) {
    Scene s = polymer_on_glass();
    s.contact.damping = DampingSpec{std::nullopt, 0.5};
    const ContactSetup c = make_contact_setup(s);
    const CriticalVelocity vc = critical_velocity(c, tight(), 1e-8);
    const ImpactResult r = resolve_normal_impact(c, 0.8 * vc.velocity, tight());
    EXPECT_EQ(r.outcome, Outcome::stick);
    EXPECT_EQ(r.stick_reason, StickReason::energy_below_rupture);
    // the episode ends exactly where the mechanical energy reaches the rupture point's (located event)
    EXPECT_NEAR(r.normalised.energy_margin, 0.0, 1e-9);
    EXPECT_GT(r.max_overlap, 0.0);
    expect_ledger_closed(r);
}

TEST(ContactSetup, FiberRadiusRules) {
    Scene s = silica_on_fiber();
    const double rp = 0.5e-6, rf = 10e-6, cross = rp * rf / (rp + rf);
    s.contact.fiber_radius_rule = FiberRadiusRule::cross;
    EXPECT_DOUBLE_EQ(make_contact_setup(s).radius, cross);
    s.contact.fiber_radius_rule = FiberRadiusRule::geometric;
    EXPECT_DOUBLE_EQ(make_contact_setup(s).radius, std::sqrt(rp * cross));
    s.contact.fiber_radius_rule = FiberRadiusRule::flat;
    EXPECT_DOUBLE_EQ(make_contact_setup(s).radius, rp);
    // pair surface energy is the geometric mean, work of adhesion twice that
    const ContactSetup c = make_contact_setup(s);
    EXPECT_DOUBLE_EQ(c.surface_energy, std::sqrt(0.2 * 0.03));
    EXPECT_DOUBLE_EQ(c.work_of_adhesion, 2 * c.surface_energy);
}

TEST(ContactSetup, AdhesionFreeJkrIsHertz) {
    Scene s = polymer_on_glass();
    s.particle.material.surface_energy = 0.0;
    const ContactSetup c = make_contact_setup(s);
    EXPECT_EQ(c.law, NormalModel::hertz);
    EXPECT_TRUE(c.adhesion_free_jkr);
    EXPECT_THROW(critical_velocity(c, tight()), InputError);
}

TEST(JkrImpact, CvodeAndDopri5Agree) {
    // two independent integrators on the same system: same outcome, e within CVODE's accuracy
    for (double alpha : {0.0, 0.3}) {
        NormalProblem p;
        p.law = NormalModel::jkr;
        p.alpha = alpha;
        p.rupture_radius = jkr::x_fold;
        ContactSolverSpec bdf = tight(1e-11);
        bdf.method = ContactMethod::cvode_bdf;
        for (double vh : {0.5, 1.0, 2.0, 5.0, 50.0}) {
            p.approach_speed = vh;
            const NormalEpisode a = integrate_normal_episode(p, tight(1e-11));
            const NormalEpisode b = integrate_normal_episode(p, bdf);
            ASSERT_EQ(a.outcome, b.outcome) << vh;
            EXPECT_EQ(b.stats.method, ContactMethod::cvode_bdf);
            EXPECT_NEAR(a.exit_speed / vh, b.exit_speed / vh, 1e-6) << vh;
            EXPECT_NEAR(a.max_overlap, b.max_overlap, 1e-6 * a.max_overlap) << vh;
            EXPECT_LE(std::abs(b.energy.residual), 1e-6 * b.energy.reference);
        }
    }
}

TEST(JkrImpact, GrazingRuptureInsideOneStepIsNotMissed) {
    // Just above v_c the particle dips below the rupture point and would turn back within one
    // step: both step ends lie on the contact side. The outcome must still switch exactly at v_c.
    for (RuptureRule rule : {RuptureRule::max_tension, RuptureRule::critical_overlap})
        for (double alpha : {0.0489, 0.7}) {
            NormalProblem p;
            p.law = NormalModel::jkr;
            p.alpha = alpha;
            p.rupture_radius = rupture_radius(rule);
            const ContactSolverSpec sol = tight(1e-11);
            const double vc = critical_approach_speed(p, sol, 1e-11);
            for (double f = -1e-5; f <= 1e-5; f += 1e-7) {
                p.approach_speed = vc * (1.0 + f);
                const NormalEpisode e = integrate_normal_episode(p, sol);
                if (std::abs(f) < 1e-9) continue;
                EXPECT_EQ(e.outcome, f < 0 ? Outcome::stick : Outcome::rebound) << to_string(rule) << " " << alpha << " " << f;
            }
        }
}
