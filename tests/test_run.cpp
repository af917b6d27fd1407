// The deposition run against the checks of deposition.md section 5 that need no reference data.
#include "core/scene.hpp"
#include "deposit/run.hpp"
#include "flight/efficiency.hpp"
#include "flight/flow_field.hpp"
#include "flight/trajectory.hpp"

#include <gtest/gtest.h>

#include <atomic>

#include <string>
#include <vector>

using namespace fiberstick;

namespace {

Scene scene(const std::vector<std::string>& overrides) {
    return load_scene_file(std::string(FIBERSTICK_SOURCE_DIR) + "/scenes/default.toml", overrides);
}

void expect_conserved(const deposit::RunResult& r) {
    const auto& c = r.counts;
    EXPECT_EQ(c.injected, c.captured + c.rebounded + c.detached + c.exited + c.lost);
    EXPECT_EQ(c.collided, c.injected - c.exited);
    EXPECT_EQ(c.captured, c.captured_on_fiber + c.captured_on_deposit);
    EXPECT_EQ(std::int64_t(r.particles.size()), c.injected);
    // first-contact captures, recounted from the particles' own records
    std::int64_t first = 0;
    for (const auto& p : r.particles) first += p.fate == deposit::Fate::captured && p.contacts == 1;
    EXPECT_EQ(c.captured_first_contact, first);
    EXPECT_LE(r.h_first_contact.value, r.h.value);
    EXPECT_NEAR(r.eta.value, r.phi.value * r.h.value, 1e-15 * r.eta.value);
    // the impacts' work table: every resolved impact once, under its target and outcome
    deposit::ImpactWorkTable recount{};
    for (const auto& ev : r.impacts)
        if (!ev.capture_on_touch) ++recount[ev.on_deposit ? 1 : 0][std::size_t(ev.outcome)].impacts;
    for (std::size_t t = 0; t < recount.size(); ++t)
        for (std::size_t k = 0; k < recount[t].size(); ++k) {
            const deposit::ImpactWork& w = r.timings.impact_work[t][k];
            EXPECT_EQ(w.impacts, recount[t][k].impacts) << "target " << t << ", outcome " << k;
            if (w.impacts > 0) {
                EXPECT_GT(w.rhs_evals, w.full_steps + w.reduced_steps) << "target " << t << ", outcome " << k;
            }
        }
}

// The committed histories' work, without its CPU times.
void expect_same_work(const deposit::RunResult& a, const deposit::RunResult& b) {
    for (std::size_t t = 0; t < a.timings.impact_work.size(); ++t)
        for (std::size_t k = 0; k < a.timings.impact_work[t].size(); ++k) {
            const deposit::ImpactWork &x = a.timings.impact_work[t][k], &y = b.timings.impact_work[t][k];
            EXPECT_EQ(x.impacts, y.impacts);
            EXPECT_EQ(x.full_steps, y.full_steps);
            EXPECT_EQ(x.full_rejected, y.full_rejected);
            EXPECT_EQ(x.reduced_steps, y.reduced_steps);
            EXPECT_EQ(x.rhs_evals, y.rhs_evals);
            EXPECT_EQ(x.slip_events, y.slip_events);
        }
}

}  // namespace

// No adhesion and capture on touch: every collision captures, so h = 1 and eta = phi; on the
// clean fiber phi is the flight's collision efficiency, which the limiting trajectories give.
TEST(Run, CaptureOnTouchGivesEtaEqualPhi) {
    const Scene s = scene({"injection.count=600", "particle.surface_energy=0", "fiber.surface_energy=0",
                           "deposit.capture=\"touch\"", "deposit.accumulate=false"});
    const deposit::RunResult r = deposit::run_deposition(s);
    expect_conserved(r);
    EXPECT_EQ(r.counts.captured, r.counts.collided);
    EXPECT_EQ(r.counts.captured_first_contact, r.counts.captured);  // capture on touch: always the first contact
    EXPECT_EQ(r.h.value, 1.0);
    EXPECT_EQ(r.eta.value, r.phi.value);
    const auto flow = flight::make_flow_field(*s.flow, s.fiber->diameter);
    const auto particle = flight::particle_in_flow(s, *flow);
    flight::TrajectoryIntegrator fl(*flow, particle, s.solver.flight);
    const double phi_exact = flight::limiting_trajectories(fl, *flow).phi;
    EXPECT_GE(phi_exact, r.phi.low);
    EXPECT_LE(phi_exact, r.phi.high);
}

// A huge adhesion parameter: every particle that touches sticks.
TEST(Run, HugeAdhesionGivesHOne) {
    const deposit::RunResult r = deposit::run_deposition(scene(
        {"injection.count=300", "particle.surface_energy=2", "fiber.surface_energy=2", "flow.velocity=0.3"}));
    expect_conserved(r);
    EXPECT_GT(r.adhesion_parameter, 1e3);
    EXPECT_EQ(r.counts.captured, r.counts.collided);
}

// A hit pulls a held deposit off its holder only with the impulse's part along the holder's outward
// normal: pressing it on, or pushing it sideways, never does; pulling does once the energy of that
// part, J_n^2 / 2m, exceeds the binding energy.
TEST(Run, DislodgingCountsTheImpulseAwayFromTheHolder) {
    const double m = 2e-14, E = 1e-16;  // kg, J: J_n = sqrt(2 m E) = 2e-15 N s at the threshold
    const Eigen::Vector3d out(0.0, 1.0, 0.0);
    EXPECT_FALSE(deposit::pulls_off_holder(Eigen::Vector3d(0.0, -1e-12, 0.0), out, m, E));  // pressed on, hard
    EXPECT_FALSE(deposit::pulls_off_holder(Eigen::Vector3d(1e-12, 0.0, 1e-12), out, m, E));  // sideways
    EXPECT_FALSE(deposit::pulls_off_holder(Eigen::Vector3d(5e-13, 1.99e-15, 0.0), out, m, E));
    EXPECT_TRUE(deposit::pulls_off_holder(Eigen::Vector3d(5e-13, 2.01e-15, 0.0), out, m, E));
    EXPECT_TRUE(deposit::pulls_off_holder(Eigen::Vector3d(0.0, 1e-12, 0.0), out, m, E));
}

// The window diagnostic of an accumulating run: recomputed from the deposit's own positions (the
// stream function of the outermost streamline that touches each deposit, over the window's).
TEST(Run, WindowCoverageFollowsTheDeposit) {
    const Scene s = scene({"injection.count=300", "injection.window=3e-6", "particle.surface_energy=2",
                           "fiber.surface_energy=2", "flow.velocity=0.3"});
    const deposit::RunResult r = deposit::run_deposition(s);
    expect_conserved(r);
    const auto flow = flight::make_flow_field(*s.flow, s.fiber->diameter);
    double coverage = 0.0;
    std::int64_t first = -1;
    for (std::size_t k = 0; k < r.particles.size(); ++k) {
        const auto& p = r.particles[k];
        if (p.fate != deposit::Fate::captured) continue;
        const Eigen::Vector2d xy = r.deposit->particles()[std::size_t(p.deposit_id)].position.head<2>();
        const double c = (std::abs(flow->stream_function(xy)) + flow->sample(xy).velocity.norm() * s.particle.diameter) /
                         (flow->velocity() * r.window);
        coverage = std::max(coverage, c);
        if (c > 1.0 && first < 0) first = std::int64_t(k);
    }
    EXPECT_NEAR(r.window_coverage, coverage, 1e-12 * coverage);
    EXPECT_EQ(r.window_exceeded_at, first);
    EXPECT_GT(r.window_coverage, 1.0);  // a 3 um window on a 20 um fiber: the deposit outgrows it
}

// The auto window widens as collisions approach its edge. Each particle stands for the time
// 1 / w_k of the upstream flux, so phi = collided / (a_f sum_k 1 / w_k): recomputed here from the
// reported changes. The rule held after every history: a collision from |y| > w / widen_trigger
// widened the window for the next particle.
TEST(Run, WidenedWindowCountsEachParticleByItsWindow) {
    const Scene s = scene({"injection.count=400"});
    const deposit::RunResult r = deposit::run_deposition(s);
    expect_conserved(r);
    ASSERT_FALSE(r.window_changes.empty());  // the default scene's deposit outgrows the bare fiber's window
    EXPECT_EQ(r.window_final, r.window_changes.back().window);
    double w = r.window_initial, inverse_sum = 0.0;
    std::size_t next = 0;
    for (std::size_t k = 0; k < r.particles.size(); ++k) {
        if (next < r.window_changes.size() && r.window_changes[next].from_particle == std::int64_t(k)) {
            EXPECT_GT(r.window_changes[next].window, w);
            w = r.window_changes[next++].window;
        }
        const auto& p = r.particles[k];
        EXPECT_LE(std::abs(p.injection_y), w) << k;
        inverse_sum += 1.0 / w;
        if (p.contacts > 0 && std::abs(p.injection_y) * s.injection.widen_trigger > w) {
            ASSERT_LT(next, r.window_changes.size()) << "particle " << k << " collided near the edge, the window stayed";
            EXPECT_EQ(r.window_changes[next].from_particle, std::int64_t(k + 1));
            EXPECT_GE(r.window_changes[next].window, s.injection.widen_margin * std::abs(p.injection_y));
        }
    }
    EXPECT_EQ(next, r.window_changes.size());
    const double a_f = 0.5 * s.fiber->diameter;
    EXPECT_NEAR(r.window, double(r.particles.size()) / inverse_sum, 1e-12 * r.window);
    EXPECT_NEAR(r.phi.value, double(r.counts.collided) / (a_f * inverse_sum), 1e-12 * r.phi.value);
    EXPECT_GT(r.collision_reach, 0.0);
    EXPECT_LT(r.collision_reach, 1.0);
    // injection.widen = false keeps the bare fiber's auto window
    const deposit::RunResult fixed = deposit::run_deposition(scene({"injection.count=100", "injection.widen=false"}));
    EXPECT_TRUE(fixed.window_changes.empty());
    EXPECT_EQ(fixed.window, r.window_initial);
    EXPECT_EQ(fixed.window_final, r.window_initial);
}

// injection.projected_count: the run stops at the first particle whose loading a_f sum 1/w_k
// reaches it (injection.count the cap), the same with threads; without it the loading is reported.
TEST(Run, LoadingStopsTheRunWhereItIsReached) {
    const Scene s = scene({"injection.count=2000", "injection.projected_count=300"});
    const deposit::RunResult r = deposit::run_deposition(s);
    expect_conserved(r);
    EXPECT_TRUE(r.loading_reached);
    EXPECT_FALSE(r.interrupted);
    EXPECT_TRUE(r.failure.empty());
    EXPECT_GE(r.projected_count, 300.0);
    const double a_f = 0.5 * s.fiber->diameter;
    // one particle fewer stays below: the loading of the first N - 1 particles
    const double last = a_f / r.window_final;  // (the last particle's share: the window it was seeded in)
    EXPECT_LT(r.projected_count - last, 300.0);
    EXPECT_LT(r.counts.injected, 2000);
    EXPECT_NEAR(r.projected_count, double(r.counts.injected) * a_f / r.window, 1e-9 * r.projected_count);
    deposit::RunControl two;
    two.threads = 2;
    const deposit::RunResult b = deposit::run_deposition(s, two);
    EXPECT_EQ(b.counts.injected, r.counts.injected);
    EXPECT_EQ(b.counts.captured, r.counts.captured);
    EXPECT_EQ(b.projected_count, r.projected_count);
    EXPECT_TRUE(b.loading_reached);
    // the cap comes first
    const deposit::RunResult capped = deposit::run_deposition(scene({"injection.count=100", "injection.projected_count=300"}));
    EXPECT_FALSE(capped.loading_reached);
    EXPECT_EQ(capped.counts.injected, 100);
    EXPECT_LT(capped.projected_count, 300.0);
}

// What the widening is for. A run seeded across a window wide enough for every collision (the
// outermost came from about 0.6 of it) shows where collisions come from as the deposit grows;
// replaying the widening rule on its collisions, in order, shows how many a widening window would
// have missed: those from beyond the window in use. The bare fiber's window alone misses several
// per cent (more as the deposit grows), the widening one almost none.
TEST(Run, WideningWindowMissesAlmostNoCollisions) {
    const double W = 2e-5;  // m
    const deposit::RunResult wide = deposit::run_deposition(scene({"injection.count=1800", "injection.window=2e-5"}));
    expect_conserved(wide);
    EXPECT_LT(wide.collision_reach, 0.8);
    const Scene s = scene({"injection.count=1"});
    const double w0 = deposit::run_deposition(s).window_initial, room = 0.05 * 0.5 * s.fiber->diameter;
    std::int64_t collisions = 0, missed_fixed = 0, missed_widening = 0;
    double w = w0;
    for (const auto& p : wide.particles) {
        if (p.contacts == 0) continue;
        ++collisions;
        const double y = std::abs(p.injection_y);
        missed_fixed += y > w0;
        if (y > w) ++missed_widening;
        else w = deposit::widened_window(w, y, s.injection.widen_trigger, s.injection.widen_margin, room, W);
    }
    EXPECT_GT(collisions, 500);
    EXPECT_GT(double(missed_fixed), 0.02 * double(collisions));
    EXPECT_LT(double(missed_widening), 0.005 * double(collisions));
    RecordProperty("collisions", int(collisions));
    RecordProperty("missed_by_the_bare_fiber_window", int(missed_fixed));
    RecordProperty("missed_by_the_widening_window", int(missed_widening));
}

// No adhesion and an elastic contact (no dashpot, no friction): everything bounces off.
TEST(Run, ElasticWithoutAdhesionGivesHZero) {
    Scene s = scene({"injection.count=300", "particle.surface_energy=0", "fiber.surface_energy=0",
                     "deposit.accumulate=false"});
    s.contact.damping.reset();
    s.contact.sliding.reset(), s.contact.twisting.reset(), s.contact.rolling.reset();
    const deposit::RunResult r = deposit::run_deposition(s);
    expect_conserved(r);
    EXPECT_GT(r.counts.collided, 100);
    EXPECT_EQ(r.counts.captured, 0);
    EXPECT_EQ(r.h.value, 0.0);
}

// Clean-fiber runs are independent particles: identical for any thread count.
TEST(Run, CleanFiberRunIsThreadInvariant) {
    const Scene s = scene({"injection.count=400", "deposit.accumulate=false"});
    deposit::RunControl one, four;
    four.threads = 4;
    const deposit::RunResult a = deposit::run_deposition(s, one), b = deposit::run_deposition(s, four);
    expect_conserved(a);
    ASSERT_EQ(a.impacts.size(), b.impacts.size());
    for (std::size_t i = 0; i < a.impacts.size(); ++i) {
        EXPECT_EQ(a.impacts[i].particle, b.impacts[i].particle);
        EXPECT_EQ(a.impacts[i].energy.final_kinetic, b.impacts[i].energy.final_kinetic);
        EXPECT_EQ(a.impacts[i].position.x(), b.impacts[i].position.x());
    }
    EXPECT_EQ(a.counts.captured, b.counts.captured);
    EXPECT_EQ(a.deposit->size(), std::size_t(a.counts.captured));
    EXPECT_EQ(a.timings.recomputed, 0);
    expect_same_work(a, b);
}

// A run stopped part-way (Ctrl-C sets RunControl::stop) with threads keeps exactly the particles
// committed in order: the first ones of the sequential run, with their deposit.
TEST(Run, StoppedParallelRunIsAPrefixOfTheSequentialOne) {
    const Scene s = scene({"injection.count=300"});
    const deposit::RunResult a = deposit::run_deposition(s);
    std::atomic<bool> stop{false};
    deposit::RunControl control;
    control.threads = 2;
    control.stop = &stop;
    control.progress = [&](std::int64_t done, std::int64_t) {
        if (done >= 120) stop = true;
    };
    const deposit::RunResult b = deposit::run_deposition(s, control);
    EXPECT_TRUE(b.interrupted);
    expect_conserved(b);
    const std::int64_t n = b.counts.injected;
    EXPECT_GE(n, 120);
    EXPECT_LT(n, 300);
    ASSERT_LE(b.deposit->size(), a.deposit->size());
    for (std::size_t i = 0; i < b.deposit->size(); ++i) EXPECT_EQ(a.deposit->at(std::int64_t(i)).position, b.deposit->at(std::int64_t(i)).position);
    std::int64_t captured = 0;
    for (std::int64_t k = 0; k < n; ++k) {
        EXPECT_EQ(int(a.particles[std::size_t(k)].fate), int(b.particles[std::size_t(k)].fate)) << k;
        captured += a.particles[std::size_t(k)].fate == deposit::Fate::captured;
    }
    EXPECT_EQ(b.counts.captured, captured);
    EXPECT_EQ(std::int64_t(b.deposit->size()), captured);
}

// With accumulation a deposit forms: parents are earlier deposits or the fiber, and the runs
// with 2 and 3 threads (histories flown ahead, some of them stale when their turn comes) equal
// the sequential one.
TEST(Run, AccumulatingRunMatchesSequentialWithThreads) {
    const Scene s = scene({"injection.count=250"});
    const deposit::RunResult a = deposit::run_deposition(s);
    expect_conserved(a);
    EXPECT_GT(a.counts.captured_on_deposit, 0);
    EXPECT_EQ(a.timings.recomputed, 0);
    std::int64_t stale = 0;
    for (int threads : {2, 3}) {
        SCOPED_TRACE(threads);
        deposit::RunControl control;
        control.threads = threads;
        const deposit::RunResult b = deposit::run_deposition(s, control);
        ASSERT_EQ(a.deposit->size(), b.deposit->size());
        for (std::size_t i = 0; i < a.deposit->size(); ++i) {
            const auto& p = a.deposit->at(std::int64_t(i));
            EXPECT_EQ(p.position, b.deposit->at(std::int64_t(i)).position);
            EXPECT_EQ(p.contacts, b.deposit->at(std::int64_t(i)).contacts);
            EXPECT_LT(p.parent, p.id);
        }
        ASSERT_EQ(a.impacts.size(), b.impacts.size());
        for (std::size_t i = 0; i < a.impacts.size(); ++i)
            EXPECT_EQ(a.impacts[i].energy.final_kinetic, b.impacts[i].energy.final_kinetic);
        expect_same_work(a, b);  // (stale histories are replaced, not added)
        stale += b.timings.recomputed;
        ASSERT_EQ(a.window_changes.size(), b.window_changes.size());  // (histories seeded before a widening are stale)
        for (std::size_t i = 0; i < a.window_changes.size(); ++i) {
            EXPECT_EQ(a.window_changes[i].from_particle, b.window_changes[i].from_particle);
            EXPECT_EQ(a.window_changes[i].window, b.window_changes[i].window);
        }
        EXPECT_EQ(a.phi.value, b.phi.value);
    }
    EXPECT_FALSE(a.window_changes.empty());
    EXPECT_GT(stale, 0);  // (the validity check was exercised)
}
