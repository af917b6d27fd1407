// Universal impact maps: closed forms, certificates against direct integration at random
// off-grid points, cache files (round trip, corrupt, stale), thread-safe first use, auto mode.
#include "core/errors.hpp"
#include "impact/contact_laws.hpp"
#include "impact/impact_map.hpp"
#include "impact/single_impact.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>
#include <vector>

using namespace fiberstick;
using namespace fiberstick::impact;
namespace fs = std::filesystem;

namespace {

// A small grid keeps the suite fast (~1 s to build); the production grid is finer.
MapGrid small_grid() {
    MapGrid g;
    g.alpha_points = 31;
    g.rebound_points = 113;
    g.stick_points = 91;
    g.reference_rtol = 1e-11;
    return g;
}

ContactSolverSpec reference() {
    ContactSolverSpec s;
    s.rtol = 1e-12;
    s.atol = 1e-16;
    s.max_steps = 10000000;
    return s;
}

NormalProblem jkr_problem(double alpha, double v) {
    NormalProblem p;
    p.law = NormalModel::jkr;
    p.alpha = alpha;
    p.rupture_radius = jkr::x_fold;
    p.approach_speed = v;
    return p;
}

fs::path fresh_dir(const std::string& name) {
    const fs::path d = fs::path(::testing::TempDir()) / ("fiberstick_maps_" + name);
    fs::remove_all(d);
    return d;
}

// ctest runs each test in its own process: the suite's map is built by the first one and loaded
// from the cache by the others (which also exercises the cache).
class ImpactMapTest : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        store_ = new MapStore(fs::path(::testing::TempDir()) / "fiberstick_maps_fixture", small_grid());
        map_ = &store_->jkr(RuptureRule::critical_overlap);
    }
    static void TearDownTestSuite() { delete store_; }
    static MapStore* store_;
    static const JkrImpactMap* map_;
};
MapStore* ImpactMapTest::store_ = nullptr;
const JkrImpactMap* ImpactMapTest::map_ = nullptr;

}  // namespace

TEST_F(ImpactMapTest, RandomOffGridPointsAreWithinTheirCertificates) {
    std::mt19937_64 rng(12345);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    int rebounds = 0, sticks = 0, tight = 0;
    for (int k = 0; k < 400; ++k) {
        const double alpha = 2.0 * U(rng);
        const double pc = map_->critical_speed(alpha);
        const double p0 = pc * std::exp(std::log(1e-3) + U(rng) * std::log(1e7));  // 1e-3 .. 1e4 p_c
        const std::optional<MapAnswer> a = map_->lookup(alpha, p0, p0);
        ASSERT_TRUE(a) << alpha << " " << p0;
        const NormalEpisode e = integrate_normal_episode(jkr_problem(alpha, p0), reference());
        const double e_ref = e.outcome == Outcome::rebound ? e.exit_speed / p0 : 0.0;
        const double e_map = a->outcome == Outcome::rebound ? a->exit_speed / p0 : 0.0;
        EXPECT_LE(std::abs(e_map - e_ref), a->error_restitution) << "alpha " << alpha << " p0/pc " << p0 / pc;
        if (a->outcome == e.outcome) {
            EXPECT_LE(std::abs(a->contact_time / e.contact_time - 1.0), a->error_contact_time) << alpha << " " << p0 / pc;
            EXPECT_LE(std::abs(a->max_overlap / e.max_overlap - 1.0), a->error_max_overlap) << alpha << " " << p0 / pc;
        }
        rebounds += e.outcome == Outcome::rebound;
        sticks += e.outcome == Outcome::stick;
        tight += a->error_restitution <= 1e-6;
    }
    EXPECT_GT(rebounds, 100);
    EXPECT_GT(sticks, 50);
    EXPECT_GT(tight, 200);  // the certificates are useful, not just safe (this is the small test grid)
}

TEST_F(ImpactMapTest, CoarserMapReportsLargerError) {
    MapGrid g = small_grid();
    g.alpha_points = 11, g.rebound_points = 41, g.stick_points = 31;
    const JkrImpactMap coarse = JkrImpactMap::build(RuptureRule::critical_overlap, g);
    // compare away from the threshold, where the certificate is the interpolation error
    auto worst = [](const JkrImpactMap& m) {
        double w = 0.0;
        for (double alpha : {0.33, 0.77, 1.21, 1.65})
            for (double f : {1.1, 2.0, 10.0, 300.0}) w = std::max(w, m.lookup(alpha, f * m.critical_speed(alpha), 1.0)->error_restitution);
        return w;
    };
    EXPECT_GT(worst(coarse), 10.0 * worst(*map_));
    EXPECT_GT(coarse.certificate().critical_speed, map_->certificate().critical_speed);
}

TEST_F(ImpactMapTest, UndampedRestitutionIsTheExactClosedForm) {
    const double pc0 = std::sqrt(2.0 * (jkr::curve_energy(jkr::x_fold) - jkr::curve_energy(jkr::x_first_touch)));
    EXPECT_NEAR(map_->critical_speed(0.0), pc0, 1e-12 * pc0);
    for (double f : {1.001, 1.5, 10.0, 1000.0}) {
        const auto a = map_->lookup(0.0, f * pc0, 2.0 * f * pc0);  // with a first-contact loss: v = 2 p0
        ASSERT_EQ(a->outcome, Outcome::rebound);
        EXPECT_TRUE(a->exact_restitution);
        EXPECT_NEAR(a->exit_speed, std::sqrt((f * pc0) * (f * pc0) - pc0 * pc0), 1e-13 * f * pc0);
    }
}

TEST(HertzMap, ClosedFormsAndCertificates) {
    const HertzImpactMap m = HertzImpactMap::build(2.0, 101, 1e-11);
    const auto undamped = m.lookup(0.0);
    EXPECT_TRUE(undamped->exact_restitution);
    EXPECT_EQ(undamped->exit_speed, 1.0);
    ContactSolverSpec ref = reference();
    for (double alpha : {0.013, 0.3, 0.77, 1.5, 1.99}) {
        NormalProblem p;
        p.law = NormalModel::hertz;
        p.alpha = alpha;
        const NormalEpisode e = integrate_normal_episode(p, ref);
        const auto a = m.lookup(alpha);
        EXPECT_LE(std::abs(a->exit_speed - e.exit_speed), a->error_restitution) << alpha;
        EXPECT_LE(a->error_restitution, 1e-8);  // the closed form holds to the reference's accuracy
        EXPECT_LE(std::abs(a->contact_time / e.contact_time - 1.0), a->error_contact_time) << alpha;
        EXPECT_LE(std::abs(a->max_overlap / e.max_overlap - 1.0), a->error_max_overlap) << alpha;
    }
    EXPECT_FALSE(m.lookup(2.5));
}

TEST_F(ImpactMapTest, OutsideTheRangeThereIsNoAnswer) {
    EXPECT_FALSE(map_->lookup(2.01, 10.0, 10.0));
    EXPECT_FALSE(map_->lookup(0.5, 1e9 * map_->critical_speed(0.5), 1e9));
    EXPECT_FALSE(map_->lookup(-0.1, 10.0, 10.0));
}

TEST_F(ImpactMapTest, FileRoundTripCorruptAndStale) {
    const fs::path dir = fresh_dir("file");
    fs::create_directories(dir);
    const fs::path f = dir / "m.bin";
    map_->save(f, 42);
    const auto back = JkrImpactMap::load(f, 42);
    ASSERT_TRUE(back);
    for (double alpha : {0.0, 0.4, 1.7})
        for (double x : {0.5, 1.01, 3.0, 100.0}) {
            const double p0 = x * map_->critical_speed(alpha);
            EXPECT_EQ(back->lookup(alpha, p0, p0)->exit_speed, map_->lookup(alpha, p0, p0)->exit_speed);
        }
    EXPECT_FALSE(JkrImpactMap::load(f, 43));  // stale: another key
    {  // corrupt one byte of the payload
        std::fstream io(f, std::ios::in | std::ios::out | std::ios::binary);
        io.seekp(200);
        char c = 0;
        io.read(&c, 1);
        io.seekp(200);
        c = static_cast<char>(c ^ 0x5a);
        io.write(&c, 1);
    }
    EXPECT_FALSE(JkrImpactMap::load(f, 42));
    fs::resize_file(f, 100);  // truncated
    EXPECT_FALSE(JkrImpactMap::load(f, 42));
    EXPECT_FALSE(JkrImpactMap::load(dir / "missing.bin", 42));
}

TEST(MapStore, CorruptCacheIsRebuiltNeverUsed) {
    const fs::path dir = fresh_dir("store");
    MapGrid g = small_grid();
    g.alpha_points = 11, g.rebound_points = 41, g.stick_points = 31;
    double e_first = 0.0;
    {
        MapStore store(dir, g);
        e_first = store.jkr(RuptureRule::max_tension).lookup(0.3, 5.0, 5.0)->exit_speed;
        EXPECT_NE(store.last_event().find("built"), std::string::npos);
        EXPECT_TRUE(fs::exists(store.file_for(RuptureRule::max_tension)));
    }
    {
        MapStore store(dir, g);
        store.jkr(RuptureRule::max_tension);
        EXPECT_NE(store.last_event().find("loaded"), std::string::npos) << store.last_event();
        // garble the file
        std::ofstream(store.file_for(RuptureRule::max_tension), std::ios::binary | std::ios::trunc) << "not a map";
    }
    MapStore store(dir, g);
    const double e_again = store.jkr(RuptureRule::max_tension).lookup(0.3, 5.0, 5.0)->exit_speed;
    EXPECT_NE(store.last_event().find("rebuilt"), std::string::npos) << store.last_event();
    EXPECT_EQ(e_again, e_first);  // the rebuild is deterministic
    // another grid is another key, hence another file
    MapGrid g2 = g;
    g2.stick_points = 33;
    EXPECT_NE(MapStore(dir, g2).file_for(RuptureRule::max_tension), store.file_for(RuptureRule::max_tension));
}

TEST(MapStore, ConcurrentFirstUseIsSafe) {
    const fs::path dir = fresh_dir("threads");
    MapGrid g = small_grid();
    g.alpha_points = 11, g.rebound_points = 41, g.stick_points = 31;
    MapStore store(dir, g);
    std::vector<const JkrImpactMap*> got(4, nullptr);
    std::vector<double> e(4, 0.0);
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t)
        threads.emplace_back([&, t] {
            got[t] = &store.jkr(RuptureRule::critical_overlap);
            e[t] = got[t]->lookup(0.5, 20.0, 20.0)->exit_speed;
        });
    for (auto& th : threads) th.join();
    for (int t = 1; t < 4; ++t) {
        EXPECT_EQ(got[t], got[0]);
        EXPECT_EQ(e[t], e[0]);
    }
    EXPECT_TRUE(JkrImpactMap::load(store.file_for(RuptureRule::critical_overlap), store.key_for(RuptureRule::critical_overlap)));
}

TEST(AutoMode, NeverReturnsABoundAboveTheTolerance) {
    const fs::path dir = fresh_dir("auto");
    MapStore store(dir, small_grid());
    Scene s;
    s.particle = {5e-6, 1050.0, {3e9, 0.33, 0.05}};
    s.target.material = {70e9, 0.22, 0.05};
    int from_map = 0, integrated = 0;
    for (double alpha : {0.0, 0.1, 0.6, 1.4, 2.5})
        for (double rtol : {1e-4, 1e-6, 1e-8}) {
            s.contact.damping = DampingSpec{std::nullopt, alpha};
            const ContactSetup c = make_contact_setup(s);
            ContactSolverSpec sol;
            sol.rtol = rtol;
            for (double v = 0.01; v < 300.0; v *= 1.7) {
                const ImpactResult r = resolve_normal_impact(c, v, sol, ImpactMode::automatic, &store);
                if (r.path == ImpactPath::map) {
                    ++from_map;
                    EXPECT_TRUE(r.error.certified);
                    EXPECT_LE(r.error.restitution, rtol);
                    EXPECT_LE(*r.error.contact_time, rtol);
                    EXPECT_LE(*r.error.max_overlap, rtol);
                    // and the bound is honest: compare with a tight integration
                    ContactSolverSpec ref = reference();
                    const ImpactResult x = resolve_normal_impact(c, v, ref);
                    EXPECT_LE(std::abs(r.restitution - x.restitution), rtol) << alpha << " " << v;
                    EXPECT_LE(std::abs(r.energy.residual), 1e-12 * r.energy.reference);
                } else {
                    ++integrated;
                }
            }
        }
    EXPECT_GT(from_map, 50);
    EXPECT_GT(integrated, 20);  // alpha 2.5 is outside the map, and rtol 1e-8 is beyond it in places
}

TEST(MapMode, OutsideTheMapIsAnInputError) {
    const fs::path dir = fresh_dir("mapmode");
    MapStore store(dir, small_grid());
    Scene s;
    s.particle = {5e-6, 1050.0, {3e9, 0.33, 0.05}};
    s.target.material = s.particle.material;
    s.contact.damping = DampingSpec{std::nullopt, 3.0};
    const ContactSetup c = make_contact_setup(s);
    EXPECT_THROW(resolve_normal_impact(c, 1.0, ContactSolverSpec{}, ImpactMode::map, &store), InputError);
}
