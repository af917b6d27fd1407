// The deposit: ids, parents and dendrites of a hand-built forest with its statistics checked by
// hand, the pattern rule on crafted cases, the spatial index against a brute-force search with
// periodic images, overlaps, the atomic write and the CSV / VTP / SVG outputs.
#include "deposit/deposit.hpp"
#include "deposit/output.hpp"
#include "deposit/statistics.hpp"

#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

using namespace fiberstick;
using namespace fiberstick::deposit;

namespace {

constexpr double rf = 10e-6;  // fiber radius, m
constexpr double r = 1e-6;    // particle radius, m
constexpr double L = 40e-6;   // segment length, m

std::size_t count_of(const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + what.size())) ++n;
    return n;
}

// A forest of three dendrites:
//   A (front, phi = 0): a0 on the fiber, a1 on a0, a2 on a1, a3 on a1 (a branch along z);
//   B (side, phi = 90 deg): b0 on the fiber, b1 on b0;
//   C (rear, phi = 180 deg): c0 alone on the fiber.
struct Forest {
    Deposit d{rf, L, r};
    std::int64_t a0, a1, a2, a3, b0, b1, c0;
    Forest() {
        const double z = 10e-6;
        a0 = d.add({-(rf + r), 0.0, z}, r, -1);
        b0 = d.add({0.0, rf + r, 25e-6}, r, -1);
        a1 = d.add({-(rf + 3 * r), 0.0, z}, r, a0);
        c0 = d.add({rf + r, 0.0, 5e-6}, r, -1);
        a2 = d.add({-(rf + 5 * r), 0.0, z}, r, a1);
        b1 = d.add({0.0, rf + 3 * r, 25e-6}, r, b0);
        a3 = d.add({-(rf + 3 * r), 0.0, z + 2 * r}, r, a1);
    }
};

}  // namespace

TEST(Deposit, IdsParentsDendritesAndContacts) {
    Forest f;
    const Deposit& d = f.d;
    ASSERT_EQ(d.size(), 7u);
    for (std::int64_t i = 0; i < 7; ++i) {
        EXPECT_EQ(d.at(i).id, i);
        EXPECT_EQ(d.at(i).capture_order, i);
    }
    EXPECT_EQ(d.at(f.a0).parent, -1);
    EXPECT_EQ(d.at(f.a1).parent, f.a0);
    EXPECT_EQ(d.at(f.a3).parent, f.a1);
    for (auto id : {f.a0, f.a1, f.a2, f.a3}) EXPECT_EQ(d.at(id).dendrite, f.a0);
    for (auto id : {f.b0, f.b1}) EXPECT_EQ(d.at(id).dendrite, f.b0);
    EXPECT_EQ(d.at(f.c0).dendrite, f.c0);

    using V = std::vector<std::int64_t>;
    EXPECT_EQ(d.at(f.a0).contacts, (V{f.a1}));
    EXPECT_EQ(d.at(f.a1).contacts, (V{f.a0, f.a2, f.a3}));
    EXPECT_EQ(d.at(f.a2).contacts, (V{f.a1}));
    EXPECT_EQ(d.at(f.a3).contacts, (V{f.a1}));  // a0 is 2.83 r away
    EXPECT_EQ(d.at(f.b1).contacts, (V{f.b0}));
    EXPECT_TRUE(d.at(f.c0).contacts.empty());

    EXPECT_THROW(d.at(7), std::out_of_range);
}

TEST(Deposit, ValidatesParentAndRadius) {
    Deposit d(rf, L, r);
    d.add({-(rf + r), 0, 0}, r, -1);
    try {
        d.add({-(rf + 3 * r), 0, 0}, r, 42);
        FAIL() << "no throw";
    } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("42"), std::string::npos) << e.what();
    }
    EXPECT_THROW(d.add({0, 0, 0}, r, -2), std::invalid_argument);
    EXPECT_THROW(d.add({0, 0, 0}, 0.0, -1), std::invalid_argument);
    EXPECT_THROW(d.add({0, 0, 0}, -r, -1), std::invalid_argument);
    EXPECT_THROW(d.add({0, 0, 0}, std::nan(""), -1), std::invalid_argument);
    EXPECT_THROW(d.add({0, 0, 0}, INFINITY, -1), std::invalid_argument);
    EXPECT_THROW(d.add({NAN, 0, 0}, r, -1), std::invalid_argument);
    EXPECT_THROW(Deposit(0.0, L, r), std::invalid_argument);
    EXPECT_THROW(Deposit(rf, L, r, -1e-6), std::invalid_argument);
    EXPECT_THROW(Deposit(rf, L, r, INFINITY), std::invalid_argument);
    EXPECT_EQ(d.size(), 1u);
}

TEST(Deposit, WrapsZAndTouchesAcrossThePeriod) {
    Deposit d(rf, L, r);
    const auto a = d.add({-(rf + r), 0, L + 0.5 * r}, r, -1);  // wrapped to 0.5 r
    const auto b = d.add({-(rf + r), 0, -1.5 * r}, r, -1);     // wrapped to L - 1.5 r: touches a through z = 0
    EXPECT_NEAR(d.at(a).position.z(), 0.5 * r, 1e-18);
    EXPECT_NEAR(d.at(b).position.z(), L - 1.5 * r, 1e-18);
    EXPECT_GE(d.at(b).position.z(), 0.0);
    EXPECT_LT(d.at(b).position.z(), L);
    EXPECT_EQ(d.at(a).contacts, std::vector<std::int64_t>{b});
    EXPECT_EQ(d.at(b).contacts, std::vector<std::int64_t>{a});
}

TEST(Deposit, ParentLinksFormAForestRootedOnTheFiber) {
    std::mt19937_64 rng(7);
    Deposit d(rf, L, r);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int k = 0; k < 300; ++k) {
        const auto n = std::int64_t(d.size());
        const std::int64_t parent = (n == 0 || u(rng) < 0.3) ? -1 : std::int64_t(u(rng) * double(n));
        const double th = std::numbers::pi * u(rng);
        d.add({-(rf + r) * std::cos(th), (rf + r) * std::sin(th), L * u(rng)}, r, parent);
    }
    for (const DepositedParticle& p : d.particles()) {
        std::int64_t q = p.id, steps = 0;
        while (d.at(q).parent != -1) {
            ASSERT_LT(d.at(q).parent, q);  // parents come first: no cycles
            q = d.at(q).parent;
            ASSERT_LT(++steps, 1000);
        }
        EXPECT_EQ(p.dendrite, q);
        EXPECT_EQ(d.at(q).dendrite, q);
        if (p.parent != -1) {
            EXPECT_TRUE(std::binary_search(p.contacts.begin(), p.contacts.end(), p.parent));
        }
        for (auto c : p.contacts) {  // contacts are symmetric
            const auto& other = d.at(c).contacts;
            EXPECT_TRUE(std::find(other.begin(), other.end(), p.id) != other.end());
        }
    }
}

TEST(DepositStatistics, HandBuiltForest) {
    Forest f;
    const DepositStatistics s = deposit_statistics(f.d);
    EXPECT_EQ(s.total, 7);
    EXPECT_EQ(s.on_fiber, 3);
    EXPECT_EQ(s.on_deposit, 4);
    EXPECT_DOUBLE_EQ(s.deposit_capture_fraction, 4.0 / 7.0);

    std::vector<std::int64_t> histogram(18, 0);
    histogram[0] = 4;
    histogram[9] = 2;
    histogram[17] = 1;
    EXPECT_EQ(s.angle_histogram, histogram);
    EXPECT_DOUBLE_EQ(s.front_fraction, 4.0 / 7.0);
    EXPECT_DOUBLE_EQ(s.side_fraction, 2.0 / 7.0);
    EXPECT_DOUBLE_EQ(s.rear_fraction, 1.0 / 7.0);

    EXPECT_EQ(s.dendrites, 3);
    EXPECT_DOUBLE_EQ(s.particles_per_dendrite_mean, 7.0 / 3.0);
    EXPECT_EQ(s.particles_per_dendrite_max, 4);
    EXPECT_NEAR(s.height_max, 6 * r, 1e-18);            // A: a2's outer edge at rf + 6 r
    EXPECT_NEAR(s.height_mean, (6 + 4 + 2) * r / 3, 1e-18);
    EXPECT_DOUBLE_EQ(s.chain_length_mean, (3 + 2 + 1) / 3.0);
    EXPECT_EQ(s.chain_length_max, 3);
    ASSERT_EQ(s.per_dendrite.size(), 3u);
    EXPECT_EQ(s.per_dendrite[0].root, f.a0);
    EXPECT_EQ(s.per_dendrite[0].particles, 4);
    EXPECT_EQ(s.per_dendrite[0].chain_length, 3);
    EXPECT_EQ(s.per_dendrite[1].root, f.b0);
    EXPECT_NEAR(s.per_dendrite[1].height, 4 * r, 1e-18);
    EXPECT_EQ(s.per_dendrite[2].root, f.c0);
    EXPECT_EQ(s.per_dendrite[2].chain_length, 1);

    EXPECT_EQ(classify_pattern(s, 1.0), Pattern::dendrite_chains);
    EXPECT_EQ(classify_pattern(s, 0.05), Pattern::sparse_bounce_limited);
}

TEST(DepositStatistics, PatternClasses) {
    EXPECT_EQ(classify_pattern(deposit_statistics(Deposit(rf, L, r)), 1.0), Pattern::none);
    EXPECT_EQ(classify_pattern(deposit_statistics(Deposit(rf, L, r)), 0.0), Pattern::none);

    auto ring = [](std::vector<double> angles_deg) {
        Deposit d(rf, L, r);
        double z = 0.0;
        for (double a : angles_deg) {
            const double t = a * std::numbers::pi / 180.0;
            d.add({-(rf + r) * std::cos(t), (rf + r) * std::sin(t), z}, r, -1);
            z += 3 * r;
        }
        return d;
    };
    const auto windward = deposit_statistics(ring({0, 10, 20, 30, 100, 150}));
    EXPECT_DOUBLE_EQ(windward.front_fraction, 4.0 / 6.0);
    EXPECT_EQ(classify_pattern(windward, 0.8), Pattern::windward_layer);
    EXPECT_EQ(classify_pattern(windward, 0.099), Pattern::sparse_bounce_limited);
    EXPECT_EQ(classify_pattern(windward, 0.1), Pattern::windward_layer);

    const auto sides = deposit_statistics(ring({70, 80, 90, 100, 30, 170}));
    EXPECT_DOUBLE_EQ(sides.side_fraction, 4.0 / 6.0);
    EXPECT_EQ(classify_pattern(sides, 0.8), Pattern::side_interception);

    // Chains on the front: deposit fraction 2/3 but chains of 3 -> dendrites; a short chain
    // population (mean chain length < 2) falls back to the angular rule.
    Deposit chains(rf, L, r);
    const auto root = chains.add({-(rf + r), 0, 0}, r, -1);
    const auto mid = chains.add({-(rf + 3 * r), 0, 0}, r, root);
    chains.add({-(rf + 5 * r), 0, 0}, r, mid);
    EXPECT_EQ(classify_pattern(deposit_statistics(chains), 0.5), Pattern::dendrite_chains);

    Deposit short_chains(rf, L, r);
    short_chains.add({-(rf + r), 0, 0}, r, -1);
    short_chains.add({-(rf + r), 0, 10 * r}, r, -1);
    short_chains.add({-(rf + r), 0, 20 * r}, r, -1);
    short_chains.add({-(rf + 3 * r), 0, 0}, r, 0);  // fraction 1/4 < 0.3
    const auto sc = deposit_statistics(short_chains);
    EXPECT_DOUBLE_EQ(sc.deposit_capture_fraction, 0.25);
    EXPECT_EQ(classify_pattern(sc, 0.5), Pattern::windward_layer);

    EXPECT_STREQ(to_string(Pattern::none), "none");
    EXPECT_STREQ(to_string(Pattern::windward_layer), "windward_layer");
    EXPECT_STREQ(to_string(Pattern::side_interception), "side_interception");
    EXPECT_STREQ(to_string(Pattern::sparse_bounce_limited), "sparse_bounce_limited");
    EXPECT_STREQ(to_string(Pattern::dendrite_chains), "dendrite_chains");
    const std::string rule = pattern_rule();
    EXPECT_NE(rule.find("h < 0.1"), std::string::npos) << rule;
    EXPECT_NE(rule.find("0.3"), std::string::npos) << rule;
}

// (cells of 2 r_max, and of 2 (typical reach + r_max) as the run sizes them for its flights' queries)
class DepositIndexCells : public ::testing::TestWithParam<double> {};
INSTANTIATE_TEST_SUITE_P(Cells, DepositIndexCells, ::testing::Values(0.0, flight::obstacle_query_reach(rf, 1.5e-6)));

TEST_P(DepositIndexCells, NearMatchesBruteForceWithPeriodicImages) {
    std::mt19937_64 rng(2024);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double rmax = 1.5e-6;
    Deposit d(rf, L, rmax, GetParam());
    std::vector<std::tuple<Eigen::Vector3d, double>> spheres;
    for (int k = 0; k < 2000; ++k) {
        const Eigen::Vector3d x(-30e-6 + 60e-6 * u(rng), -30e-6 + 60e-6 * u(rng), L * u(rng));
        const double radius = 0.2e-6 + (rmax - 0.2e-6) * u(rng);
        d.add(x, radius, -1);
        spheres.emplace_back(x, radius);
    }
    d.add({0.0, 0.0, 0.5 * L}, 3.0 * rmax, -1);  // larger than the cell size promised: still found
    spheres.emplace_back(Eigen::Vector3d(0.0, 0.0, 0.5 * L), 3.0 * rmax);

    using Found = std::map<std::int64_t, Eigen::Vector3d>;
    auto brute = [&](const Eigen::Vector3d& q, double reach) {
        Found out;
        for (std::size_t i = 0; i < spheres.size(); ++i) {
            const auto& [x, radius] = spheres[i];
            Eigen::Vector3d best = x;
            for (int k = -3; k <= 3; ++k) {  // the image nearest the query point
                Eigen::Vector3d c = x;
                c.z() += k * L;
                if (std::abs(c.z() - q.z()) < std::abs(best.z() - q.z())) best = c;
            }
            if ((best - q).norm() <= reach + radius) out.emplace(std::int64_t(i), best);
        }
        return out;
    };
    int queries = 0, nonempty = 0, across = 0;
    for (int k = 0; k < 600; ++k) {
        Eigen::Vector3d q(-35e-6 + 70e-6 * u(rng), -35e-6 + 70e-6 * u(rng), -0.2 * L + 1.4 * L * u(rng));
        if (k % 3 == 0) q.z() = (k % 2 ? -1.0 : 1.0) * 3e-6 * u(rng) + (k % 4 ? 0.0 : L);  // around z = 0 / L
        // some reaches beyond half the period, a few beyond the whole deposit (every column visited)
        const double reach = k % 50 == 0 ? 0.6 * L : k % 97 == 0 ? 120e-6 : 8e-6 * u(rng);
        std::vector<flight::SphereObstacle> got;
        d.near(q, reach, got);
        Found expected = brute(q, reach);
        ASSERT_EQ(got.size(), expected.size()) << "query " << k;
        for (const auto& s : got) {
            auto it = expected.find(s.id);
            ASSERT_NE(it, expected.end()) << "query " << k << " id " << s.id;
            EXPECT_DOUBLE_EQ(s.center.x(), it->second.x());
            EXPECT_DOUBLE_EQ(s.center.y(), it->second.y());
            EXPECT_NEAR(s.center.z(), it->second.z(), 1e-18);
            EXPECT_EQ(s.radius, std::get<1>(spheres[std::size_t(s.id)]));
            if (s.center.z() < 0.0 || s.center.z() >= L) ++across;
        }
        ++queries;
        nonempty += !got.empty();
    }
    std::vector<flight::SphereObstacle> none;
    d.near({1e300, 0.0, 0.0}, 1e-6, none);  // far away
    d.near({NAN, 0.0, 0.0}, 1e-6, none);
    d.near({0.0, 0.0, 0.0}, -1.0, none);
    EXPECT_TRUE(none.empty());
    d.near({0.0, 0.0, 0.0}, INFINITY, none);
    EXPECT_EQ(none.size(), spheres.size());
    EXPECT_EQ(queries, 600);
    EXPECT_GT(nonempty, 300);
    EXPECT_GT(across, 50);  // images across z = 0 / L were exercised
}

TEST(DepositIndex, ConcurrentConstQueriesAndPeriodicShift) {
    std::mt19937_64 rng(99);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    Deposit d(rf, L, r);
    for (int k = 0; k < 1500; ++k) d.add({-20e-6 + 40e-6 * u(rng), -20e-6 + 40e-6 * u(rng), L * u(rng)}, r * (0.5 + 0.5 * u(rng)), -1);
    std::vector<Eigen::Vector3d> points;
    for (int k = 0; k < 400; ++k) points.emplace_back(-20e-6 + 40e-6 * u(rng), -20e-6 + 40e-6 * u(rng), L * u(rng));
    auto ids = [&](const Eigen::Vector3d& q) {
        std::vector<flight::SphereObstacle> out;
        d.near(q, 3e-6, out);
        std::vector<std::int64_t> v;
        for (const auto& s : out) v.push_back(s.id);
        std::sort(v.begin(), v.end());
        return v;
    };
    std::vector<std::vector<std::int64_t>> serial;
    for (const auto& q : points) serial.push_back(ids(q));
    for (std::size_t k = 0; k < points.size(); ++k)  // the same point one period up finds the same spheres
        EXPECT_EQ(ids(points[k] + Eigen::Vector3d(0, 0, L)), serial[k]);
    std::vector<std::vector<std::vector<std::int64_t>>> parallel(4);
    std::vector<std::thread> threads;
    for (std::size_t t = 0; t < parallel.size(); ++t)
        threads.emplace_back([&, t] {
            for (const auto& q : points) parallel[t].push_back(ids(q));
        });
    for (auto& t : threads) t.join();
    for (const auto& p : parallel) EXPECT_EQ(p, serial);
}

// The run's snapshot for histories flown ahead: the same answers to every query, the same
// records but for the contact lists, and independent of the original as it grows.
TEST(DepositIndex, CopyWithoutContactsAnswersAsTheOriginal) {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    Deposit d(rf, L, r);
    d.add({-(rf + r), 0.0, 0.5 * L}, r, -1);
    for (int k = 0; k < 400; ++k) {
        // chains: each on a random earlier particle, touching it
        const auto& p = d.at(std::int64_t(u(rng) * double(d.size())));
        Eigen::Vector3d dir(-1.0 - u(rng), u(rng) - 0.5, u(rng) - 0.5);
        d.add(p.position + 2.0 * r * dir.normalized(), r, p.id);
    }
    const Deposit c = d.copy_without_contacts();
    ASSERT_EQ(c.size(), d.size());
    EXPECT_EQ(c.radial_extent(), d.radial_extent());
    EXPECT_EQ(c.downstream_extent(), d.downstream_extent());
    EXPECT_EQ(c.fiber_radius(), d.fiber_radius());
    EXPECT_EQ(c.segment_length(), d.segment_length());
    std::size_t with_contacts = 0;
    for (std::size_t i = 0; i < d.size(); ++i) {
        const auto &a = d.particles()[i], &b = c.particles()[i];
        EXPECT_EQ(a.id, b.id);
        EXPECT_EQ(a.position, b.position);
        EXPECT_EQ(a.radius, b.radius);
        EXPECT_EQ(a.parent, b.parent);
        EXPECT_EQ(a.dendrite, b.dendrite);
        EXPECT_EQ(a.capture_order, b.capture_order);
        EXPECT_TRUE(b.contacts.empty());
        with_contacts += !a.contacts.empty();
    }
    EXPECT_GE(with_contacts, d.size() - 1);  // (every particle but the root touches its parent)
    auto found = [](const Deposit& dep, const Eigen::Vector3d& q, double reach) {
        std::vector<flight::SphereObstacle> out;
        dep.near(q, reach, out);
        std::vector<std::tuple<std::int64_t, double, double, double>> v;
        for (const auto& s : out) v.emplace_back(s.id, s.center.x(), s.center.y(), s.center.z());
        return v;
    };
    int nonempty = 0;
    for (int k = 0; k < 300; ++k) {
        const Eigen::Vector3d off(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
        const Eigen::Vector3d q = d.at(std::int64_t(u(rng) * double(d.size()))).position + 10e-6 * off;
        const double reach = 6e-6 * u(rng);
        EXPECT_EQ(found(c, q, reach), found(d, q, reach)) << "query " << k;
        nonempty += !found(d, q, reach).empty();
    }
    EXPECT_GT(nonempty, 150);
    // the original grows on (at the fiber's rear, where no chain grew); the copy stays as it was
    const Eigen::Vector3d rear(rf + r, 0.0, 0.5 * L);
    ASSERT_TRUE(found(d, rear, 0.0).empty());
    d.add(rear, r, -1);
    EXPECT_EQ(found(d, rear, 0.0).size(), 1u);
    EXPECT_TRUE(found(c, rear, 0.0).empty());
    EXPECT_EQ(c.size(), d.size() - 1);
}

TEST(DepositOverlap, TouchingVersusOverlapping) {
    Deposit d(rf, L, r);
    EXPECT_EQ(d.worst_overlap().a, -1);
    const auto a = d.add({-(rf + r), 0, 5e-6}, r, -1);
    const auto b = d.add({-(rf + 3 * r), 0, 5e-6}, r, a);
    Overlap w = d.worst_overlap();
    EXPECT_LT(std::abs(w.overlap), 1e-18);  // touching only
    EXPECT_EQ(d.at(a).contacts, std::vector<std::int64_t>{b});

    const auto c = d.add({-(rf + 3 * r), 0, 5e-6 + 2 * r - 1e-8}, r, b);  // overlaps b by 10 nm
    w = d.worst_overlap();
    EXPECT_NEAR(w.overlap, 1e-8, 1e-15);
    EXPECT_EQ(w.a, b);
    EXPECT_EQ(w.b, c);

    const auto e = d.add({0, rf + r - 5e-8, 20e-6}, r, -1);  // pressed 50 nm into the fiber
    w = d.worst_overlap();
    EXPECT_NEAR(w.overlap, 5e-8, 1e-15);
    EXPECT_EQ(w.a, e);
    EXPECT_EQ(w.b, -1);

    Deposit p(rf, L, r);  // across the period
    const auto p0 = p.add({rf + r, 0, 0.2 * r}, r, -1);
    const auto p1 = p.add({rf + r, 0, L - 1.7 * r}, r, -1);
    w = p.worst_overlap();
    EXPECT_NEAR(w.overlap, 0.1 * r, 1e-15);
    EXPECT_EQ(w.a, p0);
    EXPECT_EQ(w.b, p1);
}

TEST(DepositOutput, AtomicWrite) {
    const auto dir = std::filesystem::path(testing::TempDir()) / ("fiberstick_deposit_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    const auto file = dir / "deposit.csv";
    write_file_atomically(file, "first\n");
    write_file_atomically(file, "second line\nand a third\n");
    std::ifstream in(file);
    std::stringstream ss;
    ss << in.rdbuf();
    EXPECT_EQ(ss.str(), "second line\nand a third\n");
    int entries = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
        ++entries;
        EXPECT_EQ(e.path().filename(), "deposit.csv");
    }
    EXPECT_EQ(entries, 1);  // no temporary left

    const std::filesystem::path missing = dir / "no_such_dir" / "out.csv";
    try {
        write_file_atomically(missing, "x");
        FAIL() << "no throw";
    } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find(missing.string()), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("No such file"), std::string::npos) << e.what();
    }
    if (::geteuid() != 0) {  // root writes anywhere
        const auto locked = dir / "locked";
        std::filesystem::create_directory(locked);
        ::chmod(locked.c_str(), 0555);
        EXPECT_THROW(write_file_atomically(locked / "out.csv", "x"), std::runtime_error);
        ::chmod(locked.c_str(), 0755);
        EXPECT_TRUE(std::filesystem::is_empty(locked));
    }
    std::filesystem::remove_all(dir);
}

TEST(DepositOutput, CsvParsesBack) {
    Forest f;
    const std::string csv = deposit_csv(f.d);
    std::istringstream in(csv);
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "id,x,y,z,radius,parent,dendrite,capture_order,position_angle,contacts");
    std::size_t rows = 0;
    while (std::getline(in, line)) {
        std::vector<std::string> fields;
        std::stringstream ls(line);
        std::string field;
        while (std::getline(ls, field, ',')) fields.push_back(field);
        if (line.back() == ',') fields.emplace_back();
        ASSERT_EQ(fields.size(), 10u) << line;
        const DepositedParticle& p = f.d.at(std::stoll(fields[0]));
        EXPECT_EQ(std::stod(fields[1]), p.position.x());  // the shortest form reads back exactly
        EXPECT_EQ(std::stod(fields[2]), p.position.y());
        EXPECT_EQ(std::stod(fields[3]), p.position.z());
        EXPECT_EQ(std::stod(fields[4]), p.radius);
        if (p.radius == 1e-6) {
            EXPECT_EQ(fields[4], "1e-06");  // (not 9.9999999999999995e-07)
        }
        EXPECT_EQ(std::stoll(fields[5]), p.parent);
        EXPECT_EQ(std::stoll(fields[6]), p.dendrite);
        EXPECT_EQ(std::stoll(fields[7]), p.capture_order);
        EXPECT_EQ(std::stod(fields[8]), position_angle(p.position));
        std::vector<std::int64_t> contacts;
        std::stringstream cs(fields[9]);
        while (std::getline(cs, field, ';')) contacts.push_back(std::stoll(field));
        EXPECT_EQ(contacts, p.contacts);
        ++rows;
    }
    EXPECT_EQ(rows, f.d.size());
}

TEST(DepositOutput, VtpIsWellFormed) {
    Forest f;
    const std::string vtp = deposit_vtp(f.d, rf, L);
    EXPECT_EQ(vtp.rfind("<?xml", 0), 0u);
    EXPECT_NE(vtp.find("<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">"), std::string::npos);
    EXPECT_NE(vtp.find("NumberOfPoints=\"7\""), std::string::npos);
    EXPECT_NE(vtp.find("NumberOfVerts=\"7\""), std::string::npos);
    EXPECT_NE(vtp.find("NumberOfLines=\"4\""), std::string::npos);
    EXPECT_NE(vtp.find("type=\"Float64\" Name=\"radius\""), std::string::npos);
    for (const char* name : {"id", "parent", "dendrite", "capture_order"})
        EXPECT_NE(vtp.find(std::string("type=\"Int64\" Name=\"") + name + "\""), std::string::npos) << name;
    EXPECT_EQ(count_of(vtp, "<DataArray"), count_of(vtp, "</DataArray>"));
    EXPECT_NE(vtp.find("</VTKFile>"), std::string::npos);
    // the lines: parent-child pairs, in child order
    EXPECT_NE(vtp.find(" 0 2 2 4 1 5 2 6\n"), std::string::npos);

    const std::string empty = deposit_vtp(Deposit(rf, L, r), rf, L);
    EXPECT_NE(empty.find("NumberOfPoints=\"0\""), std::string::npos);
}

TEST(DepositOutput, SvgPictures) {
    Forest f;
    const std::string axial = svg_axial_view(f.d, rf);
    EXPECT_EQ(axial.rfind("<svg", 0), 0u);
    EXPECT_EQ(count_of(axial, "<circle"), f.d.size() + 1);  // the particles and the fiber
    EXPECT_NE(axial.find("µm"), std::string::npos);         // scale bar
    EXPECT_NE(axial.find("</svg>"), std::string::npos);

    const std::string upstream = svg_upstream_view(f.d, rf, L);
    EXPECT_EQ(upstream.rfind("<svg", 0), 0u);
    EXPECT_EQ(count_of(upstream, "<circle"), f.d.size());  // the fiber is a band
    EXPECT_NE(upstream.find("</svg>"), std::string::npos);

    const std::string chart = svg_angular_distribution(deposit_statistics(f.d));
    EXPECT_EQ(chart.rfind("<svg", 0), 0u);
    EXPECT_NE(chart.find("position angle"), std::string::npos);
    EXPECT_NE(chart.find("</svg>"), std::string::npos);

    EXPECT_EQ(svg_axial_view(f.d, rf), axial);  // deterministic
    const Deposit none(rf, L, r);
    EXPECT_EQ(count_of(svg_axial_view(none, rf), "<circle"), 1u);
    EXPECT_EQ(svg_angular_distribution(deposit_statistics(none)).rfind("<svg", 0), 0u);
}
