// Particle flight: closed forms of drag relaxation and settling, the potential-flow critical
// Stokes number, interception at vanishing St, stream-function conservation, grazing contacts,
// robustness over St, reproducible seeding.
#include "core/scene.hpp"
#include "flight/efficiency.hpp"
#include "flight/impact_coupling.hpp"
#include "flight/flow_field.hpp"
#include "flight/trajectory.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <random>
#include <vector>

#include <cmath>

using namespace fiberstick;
using namespace fiberstick::flight;

namespace {

constexpr double kFiber = 20e-6;  // m
constexpr double kU = 1.0;        // m/s

FlowSpec flow_of(FlowModel model) {
    FlowSpec f;
    f.model = model;
    f.velocity = kU;
    f.solidity = 0.05;
    f.gravity.reset();
    return f;
}

// A particle with a prescribed St_a and R (point particles: R = 0), no gravity.
ParticleInFlow particle(double stokes_radius, double interception, Eigen::Vector3d gravity_hat = Eigen::Vector3d::Zero()) {
    ParticleInFlow p;
    p.stokes_radius = stokes_radius;
    p.stokes_diameter = 0.5 * stokes_radius;
    p.interception = interception;
    p.relaxation_time = stokes_radius * 0.5 * kFiber / kU;
    p.radius = interception * 0.5 * kFiber;
    p.gravity_hat = gravity_hat;
    return p;
}

FlightSolverSpec tight(double rtol = 1e-10) {
    FlightSolverSpec s;
    s.rtol = rtol;
    s.atol = rtol * 1e-2;
    s.max_steps = 10000000;
    return s;
}

}  // namespace

TEST(Flight, DragRelaxationInUniformFlow) {
    const auto flow = make_flow_field(flow_of(FlowModel::uniform), kFiber);
    const ParticleInFlow p = particle(0.7, 0.0);
    TrajectoryIntegrator fl(*flow, p, tight());
    FlightState s = inlet_state(*flow, 0.5 * kU * kFiber);  // off the fiber's path
    s.velocity = Eigen::Vector3d(0.2 * kU, 0.3 * kU, 0.0);
    const Eigen::Vector3d x0 = s.position, v0 = s.velocity, u(kU, 0.0, 0.0);
    std::vector<FlightState> path;
    const FlightResult r = fl.fly(s, &path);
    EXPECT_EQ(r.end, FlightEnd::outlet);
    ASSERT_GT(path.size(), 10u);
    const double tau = p.relaxation_time;
    for (const FlightState& q : path) {
        // v = u + (v0 - u) e^(-t/tau); x = x0 + u t + (v0 - u) tau (1 - e^(-t/tau))
        const double e = std::exp(-q.time / tau);
        const Eigen::Vector3d v = u + (v0 - u) * e, x = x0 + u * q.time + (v0 - u) * tau * (1 - e);
        EXPECT_NEAR((q.velocity - v).norm(), 0.0, 1e-8 * kU) << q.time;
        EXPECT_NEAR((q.position - x).norm(), 0.0, 1e-8 * kFiber) << q.time;
    }
}

TEST(Flight, GravitationalSettlingReachesTauG) {
    const auto flow = make_flow_field(flow_of(FlowModel::uniform), kFiber);
    // a strong body force (a centrifuge's) so that the settling speed tau g = 0.3 U0 stands well
    // above the solver's absolute tolerance
    const double St = 0.4, g = 0.3 * kU / (St * 0.5 * kFiber / kU);
    const ParticleInFlow p = particle(St, 0.0, Eigen::Vector3d(0.0, -g * 0.5 * kFiber / (kU * kU), 0.0));
    TrajectoryIntegrator fl(*flow, p, tight());
    std::vector<FlightState> path;
    fl.fly(inlet_state(*flow, 3.0 * kU * kFiber), &path);
    const double tau = p.relaxation_time;
    for (const FlightState& q : path)  // v_y = -tau g (1 - e^(-t/tau)), from rest in y
        EXPECT_NEAR(q.velocity.y(), -tau * g * (1 - std::exp(-q.time / tau)), 1e-8 * tau * g + 1e-14);
    EXPECT_GT(path.back().time, 3 * tau);  // reached the terminal speed
}

TEST(Flight, PotentialFlowCriticalStokesNumberIsOneEighth) {
    // Point particles on the symmetry line touch the fiber only above St_a = 1/8 (flow.md section 2).
    // Just above 1/8 the particle spirals in with an amplitude ~exp(-pi / (2 St w)), w the slow
    // frequency (~exp(-100) a_f at 1.001/8): the polar gap state and the analytic field's polar
    // samples resolve it.
    const auto flow = make_flow_field(flow_of(FlowModel::potential), kFiber);
    // Below the critical St the particle creeps toward the stagnation point and never reaches
    // the wall (the gap keeps its relative accuracy); above it, it arrives with a finite speed.
    auto hits = [&](double St) {
        TrajectoryIntegrator fl(*flow, particle(St, 0.0), tight());
        const FlightResult r = fl.fly(inlet_state(*flow, 0.0));
        EXPECT_EQ(r.state.position.y(), 0.0);  // the symmetry line is kept exactly
        return r.end == FlightEnd::fiber_contact && r.normal_speed > 0.0;
    };
    EXPECT_TRUE(hits(0.125 * (1 + 1e-3)));
    EXPECT_FALSE(hits(0.125 * (1 - 1e-3)));
    EXPECT_TRUE(hits(0.2));
    EXPECT_FALSE(hits(0.1));
}

TEST(Flight, InterceptionAtVanishingStokesNumber) {
    // phi -> F(1 + R) as St -> 0 (flow.md section 4)
    for (FlowModel m : {FlowModel::kuwabara, FlowModel::happel}) {
        const auto flow = make_flow_field(flow_of(m), kFiber);
        for (double R : {0.05, 0.2}) {
            TrajectoryIntegrator fl(*flow, particle(1e-7, R), tight(1e-11));
            EXPECT_EQ(fl.method(), sundials::Method::bdf);
            const LimitingTrajectories lim = limiting_trajectories(fl, *flow, 1e-9);
            ASSERT_TRUE(lim.any_hit);
            EXPECT_NEAR(lim.phi, flow->interception_efficiency(R), 1e-4 * flow->interception_efficiency(R)) << R;
            EXPECT_NEAR(lim.psi_upper, -lim.psi_lower, 1e-8 * kU * kFiber);  // symmetric without gravity
        }
    }
}

TEST(Flight, TracerStaysOnItsStreamline) {
    const auto flow = make_flow_field(flow_of(FlowModel::kuwabara), kFiber);
    TrajectoryIntegrator fl(*flow, particle(1e-9, 0.0), tight(1e-12));
    for (double psi : {0.05, 0.3, 1.5}) {
        std::vector<FlightState> path;
        const double psi0 = psi * kU * 0.5 * kFiber;
        const FlightResult r = fl.fly(inlet_state(*flow, psi0), &path);
        EXPECT_EQ(r.end, FlightEnd::outlet) << psi;
        double drift = 0.0;
        for (const FlightState& q : path)
            drift = std::max(drift, std::abs(flow->stream_function(q.position.head<2>()) - psi0));
        EXPECT_LE(drift, 1e-8 * kU * 0.5 * kFiber) << psi;
    }
}

TEST(Flight, GrazingContactInsideOneStepIsFound) {
    // Uniform flow: straight lines. A line passing 1e-6 a_f inside the contact distance crosses
    // the contact circle twice within one (long) step; the closest-approach root catches it.
    const auto flow = make_flow_field(flow_of(FlowModel::uniform), kFiber);
    const double R = 0.1, a = 0.5 * kFiber;
    TrajectoryIntegrator fl(*flow, particle(1.0, R), tight(1e-8));
    const FlightResult in = fl.fly(inlet_state(*flow, kU * (1 + R) * a * (1 - 1e-6)));
    EXPECT_EQ(in.end, FlightEnd::fiber_contact);
    EXPECT_NEAR(in.state.position.head<2>().norm(), (1 + R) * a, 1e-9 * a);  // the first crossing, not the closest approach
    const FlightResult out = fl.fly(inlet_state(*flow, kU * (1 + R) * a * (1 + 1e-6)));
    EXPECT_EQ(out.end, FlightEnd::outlet);
}

TEST(Flight, WideRangeOfStokesNumbersAndSeedsRunWithoutFailure) {
    const auto flow = make_flow_field(flow_of(FlowModel::kuwabara), kFiber);
    const double b = flow->inlet().y_max;
    for (double St : {1e-4, 1e-2, 0.1, 1.0, 10.0, 1e3})
        for (double R : {0.0, 0.1}) {
            TrajectoryIntegrator fl(*flow, particle(St, R), FlightSolverSpec{});
            for (double y : {0.0, 1e-12 * b, -0.3 * b, 0.9 * b, 0.999999 * b}) {
                FlightResult r;
                ASSERT_NO_THROW(r = fl.fly(inlet_state(*flow, kU * y))) << St << " " << y;
                EXPECT_TRUE(r.state.position.allFinite());
            }
        }
}

TEST(Flight, MonteCarloIsReproducibleAcrossThreadCounts) {
    const auto flow = make_flow_field(flow_of(FlowModel::kuwabara), kFiber);
    const ParticleInFlow p = particle(1.0, 0.1);
    const double w = 3.0 * 0.5 * kFiber;
    const MonteCarloEfficiency one = monte_carlo_efficiency(*flow, p, FlightSolverSpec{}, 400, 7, w, 1);
    const MonteCarloEfficiency two = monte_carlo_efficiency(*flow, p, FlightSolverSpec{}, 400, 7, w, 2);
    EXPECT_EQ(one.hits, two.hits);
    EXPECT_EQ(one.phi, two.phi);
    // and agrees with the limiting trajectories within its interval
    TrajectoryIntegrator fl(*flow, p, FlightSolverSpec{});
    const LimitingTrajectories lim = limiting_trajectories(fl, *flow);
    EXPECT_GE(lim.phi, one.ci_low);
    EXPECT_LE(lim.phi, one.ci_high);
    // the counter-based draws are uniform on [0, 1)
    double mean = 0.0;
    for (int k = 0; k < 100000; ++k) mean += counter_uniform(3, k) / 100000.0;
    EXPECT_NEAR(mean, 0.5, 3e-3);
}

TEST(Flight, PolarSamplesAgreeWithTheCartesianField) {
    for (FlowModel m : {FlowModel::uniform, FlowModel::potential, FlowModel::kuwabara, FlowModel::happel, FlowModel::lamb}) {
        FlowSpec f = flow_of(m);
        if (m == FlowModel::lamb) f.velocity = 0.5;  // Re < 3
        const auto flow = make_flow_field(f, kFiber);
        const double U = flow->velocity();
        for (double s : {1e-6, 1e-3, 0.2, 1.5})
            for (double phi : {0.0, 0.3, 1.6, 3.0, -2.2}) {
                const PolarFlowSample a = flow->sample_polar(s, phi), b = flow->FlowField::sample_polar(s, phi);
                EXPECT_NEAR(a.ur, b.ur, 1e-10 * U) << to_string(m) << " " << s << " " << phi;
                EXPECT_NEAR(a.uphi, b.uphi, 1e-10 * U);
                EXPECT_NEAR(a.dur_ds, b.dur_ds, 1e-8 * U);
                EXPECT_NEAR(a.dur_dphi, b.dur_dphi, 1e-8 * U);
                EXPECT_NEAR(a.duphi_ds, b.duphi_ds, 1e-8 * U);
                EXPECT_NEAR(a.duphi_dphi, b.duphi_dphi, 1e-8 * U);
            }
        // near the wall the polar form keeps relative accuracy: u_r ~ s^2 (viscous) or ~ s (potential)
        const double ur = flow->sample_polar(1e-12, 0.0).ur;
        if (m == FlowModel::potential) {
            EXPECT_NEAR(ur / (-2e-12 * U), 1.0, 1e-6);
        }
        if (m == FlowModel::kuwabara) {
            EXPECT_LT(ur, 0.0);
        }
    }
}

TEST(Flight, DepositedParticlesAreHitAndGrazed) {
  for (const auto near : {FlightSolverSpec::Near::dop853, FlightSolverSpec::Near::cvode}) {
    SCOPED_TRACE(to_string(near));  // (solver.flight.near: both locate the contacts)
    // Uniform flow (straight lines): a deposited sphere upstream of the fiber, off its axis.
    const auto flow = make_flow_field(flow_of(FlowModel::uniform), kFiber);
    const double a = 0.5 * kFiber, R = 0.1, rp = R * a, ro = 0.15 * a;
    ObstacleList deposit;
    deposit.spheres.push_back({Eigen::Vector3d(-4.0 * a, 3.0 * a, 0.2 * a), ro, 17});
    deposit.spheres.push_back({Eigen::Vector3d(-2.0 * a, -5.0 * a, 0.0), ro, 18});
    FlightSolverSpec sol = tight(1e-9);
    sol.near = near;
    TrajectoryIntegrator fl(*flow, particle(1.0, R), sol);
    fl.set_obstacles(&deposit);
    auto start = [&](double y, double z) {
        FlightState s = inlet_state(*flow, kU * y);
        s.position.z() = z;
        return s;
    };
    // head-on: the particle stops at the sphere, touching it (|x - c| = r_p + r_o)
    const FlightResult hit = fl.fly(start(3.0 * a, 0.2 * a));
    ASSERT_EQ(hit.end, FlightEnd::deposit_contact);
    EXPECT_EQ(hit.obstacle.id, 17);
    EXPECT_NEAR((hit.state.position - deposit.spheres[0].center).norm(), rp + ro, 1e-7 * a);
    EXPECT_NEAR(hit.normal.x(), -1.0, 1e-9);
    EXPECT_NEAR(hit.normal_speed, kU, 1e-6 * kU);
    // just inside the contact distance in z (a graze), and just outside
    const double d = rp + ro;
    const FlightResult graze = fl.fly(start(3.0 * a, 0.2 * a + d * (1 - 1e-6)));
    EXPECT_EQ(graze.end, FlightEnd::deposit_contact);
    EXPECT_NEAR((graze.state.position - deposit.spheres[0].center).norm(), d, 1e-9 * a);  // at the surface
    EXPECT_EQ(fl.fly(start(3.0 * a, 0.2 * a + d * (1 + 1e-6))).end, FlightEnd::outlet);
    // the fiber is still there behind, and the other sphere is hit too
    EXPECT_EQ(fl.fly(start(0.0, 0.0)).end, FlightEnd::fiber_contact);
    EXPECT_EQ(fl.fly(start(-5.0 * a, 0.0)).obstacle.id, 18);
    // without obstacles the same flight passes
    fl.set_obstacles(nullptr);
    EXPECT_EQ(fl.fly(start(3.0 * a, 0.2 * a)).end, FlightEnd::outlet);
  }
}

// A crowded deposit (many more spheres within reach than the flight watches at once): in uniform
// flow the particle flies on a straight line, so its first contact is the first ray-sphere
// intersection, found here by brute force over all spheres.
TEST(Flight, CrowdedDepositsGiveTheFirstContactOnTheLine) {
  for (const auto near : {FlightSolverSpec::Near::dop853, FlightSolverSpec::Near::cvode}) {
    SCOPED_TRACE(to_string(near));
    const auto flow = make_flow_field(flow_of(FlowModel::uniform), kFiber);
    const double a = 0.5 * kFiber, R = 0.1, rp = R * a, ro = 0.15 * a;
    ObstacleList deposit;
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> ux(-7.0, -3.0), uyz(-1.6, 1.6);
    while (deposit.spheres.size() < 220) {  // non-overlapping spheres in a box upstream of the fiber
        const Eigen::Vector3d c(ux(rng) * a, uyz(rng) * a, uyz(rng) * a);
        bool free = true;
        for (const auto& o : deposit.spheres) free = free && (o.center - c).norm() > 2.0 * ro;
        if (free) deposit.spheres.push_back({c, ro, std::int64_t(deposit.spheres.size())});
    }
    FlightSolverSpec sol = tight(1e-9);
    sol.near = near;
    TrajectoryIntegrator fl(*flow, particle(1.0, R), sol);
    fl.set_obstacles(&deposit);
    int hits = 0, crowded = 0;
    for (int k = 0; k < 40; ++k) {
        const double y = (-1.8 + 3.6 * (k + 0.5) / 40.0) * a, z = (0.37 * k - std::floor(0.37 * k) - 0.5) * 3.4 * a;
        FlightState s = inlet_state(*flow, kU * y);
        s.position.z() = z;
        // brute force: the smallest x where the line (y, z) reaches r_p + r_o of a sphere centre
        double first_x = std::numeric_limits<double>::infinity();
        std::int64_t first_id = -1;
        int near = 0;
        for (const auto& o : deposit.spheres) {
            const double b2 = std::pow(y - o.center.y(), 2) + std::pow(z - o.center.z(), 2);
            near += b2 < std::pow(0.9 * a + ro, 2);
            if (b2 < std::pow(rp + ro, 2)) {
                const double x = o.center.x() - std::sqrt(std::pow(rp + ro, 2) - b2);
                if (x < first_x) first_x = x, first_id = o.id;
            }
        }
        crowded += near > 2;
        const FlightResult r = fl.fly(s);
        if (first_id < 0) {
            EXPECT_NE(r.end, FlightEnd::deposit_contact) << "line " << k << " hits sphere " << r.obstacle.id;
            continue;
        }
        ++hits;
        ASSERT_EQ(r.end, FlightEnd::deposit_contact) << "line " << k;
        EXPECT_EQ(r.obstacle.id, first_id) << "line " << k;
        EXPECT_NEAR(r.state.position.x(), first_x, 1e-6 * a) << "line " << k;
    }
    EXPECT_GT(hits, 20);
    EXPECT_GT(crowded, 10);  // the lines pass several spheres at once
  }
}

// A deposit resting on the fiber's front: a straight line (uniform flow) through it meets it
// before the fiber behind it, even where one step ends inside the fiber and beyond the sphere
// (the sphere's root function positive again at the step's end).
TEST(Flight, ADepositOnTheFiberIsMetBeforeTheFiberBehindIt) {
  for (const auto near : {FlightSolverSpec::Near::dop853, FlightSolverSpec::Near::cvode}) {
    SCOPED_TRACE(to_string(near));
    const auto flow = make_flow_field(flow_of(FlowModel::uniform), kFiber);
    const double a = 0.5 * kFiber, R = 0.03, rp = R * a, ro = 0.03 * a;  // (small: one step spans both)
    ObstacleList deposit;
    const Eigen::Vector3d c(-(a + ro) * std::cos(0.2), (a + ro) * std::sin(0.2), 0.0);  // touching the fiber
    deposit.spheres.push_back({c, ro, 3});
    // (one far off the lines, behind the fiber: the deposit's reach, so the steps within it are long)
    deposit.spheres.push_back({Eigen::Vector3d(2.0 * a, -4.0 * a, 0.0), ro, 4});
    FlightSolverSpec sol = tight(1e-8);
    sol.near = near;
    TrajectoryIntegrator fl(*flow, particle(1.0, R), sol);
    fl.set_obstacles(&deposit);
    int hits = 0;
    for (int k = 0; k < 21; ++k) {
        const double y = c.y() + (rp + ro) * (-1.0 + k / 10.0) * 0.99;
        const double b2 = std::pow(y - c.y(), 2);
        const double x_sphere = c.x() - std::sqrt(std::pow(rp + ro, 2) - b2);
        const double x_fiber = std::abs(y) < a + rp ? -std::sqrt(std::pow(a + rp, 2) - y * y) : 1e300;
        const FlightResult r = fl.fly(inlet_state(*flow, kU * y));
        if (x_sphere < x_fiber) {
            ++hits;
            ASSERT_EQ(r.end, FlightEnd::deposit_contact) << "y " << y / a << " a_f";
            EXPECT_NEAR((r.state.position - c).norm(), rp + ro, 1e-9 * a) << "y " << y / a << " a_f";
            EXPECT_NEAR(r.state.position.x(), x_sphere, 1e-6 * a) << "y " << y / a << " a_f";  // (grazes: sensitive)
        } else {
            ASSERT_EQ(r.end, FlightEnd::fiber_contact) << "y " << y / a << " a_f";
            EXPECT_NEAR(r.state.position.x(), x_fiber, 1e-6 * a) << "y " << y / a << " a_f";
        }
    }
    EXPECT_GE(hits, 15);
  }
}

// What a flight reports of its steps (ObstacleIndex::step_flown) bounds what it depended on: a
// sphere that the index returns to the flight, but that stays farther than
// sqrt(kObstacleClearanceCap a_f^2 + (r_p + r)^2) from every reported step, leaves the flight
// bit-identical (the deposition run's validity check of speculative histories relies on it).
TEST(Flight, SpheresFarFromEveryReportedStepChangeNothing) {
  for (const auto near : {FlightSolverSpec::Near::dop853, FlightSolverSpec::Near::cvode}) {
    SCOPED_TRACE(to_string(near));
    struct Recorder final : ObstacleIndex {
        ObstacleList list;
        struct Step {
            Eigen::Vector3d from, to;
            double path;
        };
        mutable std::vector<Step> steps;
        mutable std::vector<std::pair<Eigen::Vector3d, double>> queries;
        mutable int returned_far = 0;  // how often the far sphere (id 99) was returned
        void near(const Eigen::Vector3d& point, double reach, std::vector<SphereObstacle>& out) const override {
            queries.emplace_back(point, reach);
            const std::size_t n0 = out.size();
            list.near(point, reach, out);
            for (std::size_t i = n0; i < out.size(); ++i) returned_far += out[i].id == 99;
        }
        double downstream_extent() const override { return list.downstream_extent(); }
        double radial_extent() const override { return list.radial_extent(); }
        void step_flown(const Eigen::Vector3d& from, const Eigen::Vector3d& to, double path) const override {
            steps.push_back({from, to, path});
        }
    };
    const auto flow = make_flow_field(flow_of(FlowModel::kuwabara), kFiber);
    const double a = 0.5 * kFiber, R = 0.1, rp = R * a, ro = 0.15 * a;
    FlightSolverSpec sol = tight(1e-8);
    sol.near = near;
    TrajectoryIntegrator fl(*flow, particle(1.0, R), sol);
    const FlightState start = inlet_state(*flow, kU * 0.02 * a);
    // a sphere just off the bare path, 1.5 a_f upstream of the fiber's axis
    Recorder bare;
    fl.set_obstacles(&bare);
    ASSERT_EQ(fl.fly(start).end, FlightEnd::fiber_contact);
    Eigen::Vector3d upstream = bare.steps.front().from;
    for (const auto& st : bare.steps)
        if (std::abs(st.from.x() + 1.5 * a) < std::abs(upstream.x() + 1.5 * a)) upstream = st.from;
    const SphereObstacle hit{upstream + Eigen::Vector3d(0.0, 0.1 * a, 0.0), ro, 7};
    // (and one out of every query's reach that sets the deposit's radial extent, for both flights:
    // the approach is handed over there, and a history records that extent on its own)
    const SphereObstacle outer{Eigen::Vector3d(0.0, -3.0 * a, 0.0), ro, 8};
    Recorder one;
    one.list.spheres = {hit, outer};
    fl.set_obstacles(&one);
    const FlightResult r1 = fl.fly(start);
    ASSERT_EQ(r1.end, FlightEnd::deposit_contact);
    ASSERT_GT(one.steps.size(), 2u);
    if (near == FlightSolverSpec::Near::cvode) {
        // CVODE's internal steps are not told: every reported step may have looked anywhere
        for (const auto& st : one.steps) EXPECT_EQ(st.path, std::numeric_limits<double>::infinity());
        continue;
    }
    for (const auto& st : one.steps) EXPECT_LE((st.to - st.from).norm(), st.path);
    // the contact lies on the last step's path
    const auto& last = one.steps.back();
    EXPECT_LE((r1.state.position - last.from).norm() + (r1.state.position - last.to).norm(), last.path * (1 + 1e-12));
    // a sphere beside the path, 0.7 a_f off it in z, upstream of the contact
    const Eigen::Vector3d on_path = one.steps[one.steps.size() / 2].from;
    const SphereObstacle far{on_path + Eigen::Vector3d(0.0, 0.0, 0.7 * a), ro, 99};
    const double rho = std::sqrt(kObstacleClearanceCap * a * a + std::pow(rp + ro, 2));
    for (const auto& st : one.steps)
        ASSERT_GT(0.5 * ((st.from - far.center).norm() + (st.to - far.center).norm() - st.path), rho);
    Recorder two;
    two.list.spheres = {hit, outer, far};
    ASSERT_EQ(two.radial_extent(), one.radial_extent());
    ASSERT_EQ(two.downstream_extent(), one.downstream_extent());
    fl.set_obstacles(&two);
    const FlightResult r2 = fl.fly(start);
    ASSERT_GT(two.returned_far, 0);  // (watched, so the test is not empty)
    EXPECT_EQ(r2.end, r1.end);
    EXPECT_EQ(r2.obstacle.id, r1.obstacle.id);
    EXPECT_EQ(r2.state.time, r1.state.time);
    EXPECT_EQ(r2.state.position, r1.state.position);
    EXPECT_EQ(r2.state.velocity, r1.state.velocity);
    EXPECT_EQ(r2.steps, r1.steps);
    // and one the path passes close to (0.3 a_f off, beyond contact at 0.25 a_f) is seen by a step
    const SphereObstacle close{on_path + Eigen::Vector3d(0.0, 0.0, 0.3 * a), ro, 98};
    bool seen = false;
    for (const auto& st : one.steps)
        seen = seen || 0.5 * ((st.from - close.center).norm() + (st.to - close.center).norm() - st.path) <= rho;
    EXPECT_TRUE(seen);
  }
}

// A flight that starts touching (or just inside) a body and moves into it -- a rebound into the
// crevice between two deposits -- meets that body at once; moving out, it flies on.
TEST(Flight, StartingInContactAndMovingInIsAContactAtOnce) {
    const auto flow = make_flow_field(flow_of(FlowModel::uniform), kFiber);
    const double a = 0.5 * kFiber, R = 0.1, rp = R * a, ro = 0.15 * a;
    ObstacleList deposit;
    const Eigen::Vector3d c(-3.0 * a, 2.0 * a, 0.0);
    deposit.spheres.push_back({c, ro, 5});
    TrajectoryIntegrator fl(*flow, particle(1.0, R), tight(1e-9));
    fl.set_obstacles(&deposit);
    for (const double inside : {0.0, 1e-3}) {
        FlightState s;
        s.position = c + Eigen::Vector3d(-(rp + ro) * (1.0 - inside), 0.0, 0.0);  // upstream of the sphere
        s.time = 1e-6;
        s.velocity = Eigen::Vector3d(0.3 * kU, 0.0, 0.0);  // towards it
        const FlightResult in = fl.fly(s);
        ASSERT_EQ(in.end, FlightEnd::deposit_contact) << "overlap fraction " << inside;
        EXPECT_EQ(in.obstacle.id, 5);
        EXPECT_EQ(in.state.position, s.position);
        EXPECT_EQ(in.state.time, s.time);
        EXPECT_NEAR(in.normal_speed, 0.3 * kU, 1e-12);
        s.velocity = Eigen::Vector3d(-0.3 * kU, 0.0, 0.0);  // away from it: the flow turns it round, it comes back
        const FlightResult out = fl.fly(s);
        EXPECT_GT(out.state.time, s.time);
    }
    // touching the fiber and moving in
    FlightState f;
    f.position = Eigen::Vector3d(-(a + rp) * (1.0 - 1e-9), 0.0, 0.0);  // (exactly touching is up to rounding)
    f.velocity = Eigen::Vector3d(0.2 * kU, 0.0, 0.0);
    const FlightResult on = fl.fly(f);
    EXPECT_EQ(on.end, FlightEnd::fiber_contact);
    EXPECT_EQ(on.state.time, 0.0);
    EXPECT_NEAR(on.normal_speed, 0.2 * kU, 1e-12);
}

// Behind every body and moving downstream, a flight ends early (left_downstream) where the flow
// proves u_x >= 0: the same fate as flying on to the cell's edge, where x only grows from there.
TEST(Flight, LeavesEarlyOnlyBehindEveryBody) {
    const auto kuw = make_flow_field(flow_of(FlowModel::kuwabara), kFiber);
    const double a = 0.5 * kFiber, R = 0.1;
    TrajectoryIntegrator fl(*kuw, particle(1.0, R), tight(1e-9));
    const FlightState start = inlet_state(*kuw, 2.0 * kU * a);  // misses the fiber
    const FlightResult early = fl.fly(start);
    ASSERT_EQ(early.end, FlightEnd::outlet);
    EXPECT_TRUE(early.left_downstream);
    EXPECT_GT(early.state.position.x(), (1.0 + R) * a);
    EXPECT_GT(early.state.velocity.x(), 0.0);
    EXPECT_LT(early.state.position.head<2>().norm(), kuw->cell_radius() * (1.0 - 1e-3));  // before the edge
    // flown on to the edge (a recorded path never ends early): x grows from the early exit on
    std::vector<FlightState> path;
    const FlightResult full = fl.fly(start, &path);
    ASSERT_EQ(full.end, FlightEnd::outlet);
    EXPECT_FALSE(full.left_downstream);
    EXPECT_NEAR(full.state.position.head<2>().norm(), kuw->cell_radius(), 1e-6 * a);
    std::size_t k = 0;
    while (k < path.size() && path[k].time < early.state.time) ++k;
    ASSERT_LT(k + 10, path.size());
    for (; k + 1 < path.size(); ++k) EXPECT_GE(path[k + 1].position.x(), path[k].position.x());

    // a deposit behind the fiber, on a straight line past it (uniform flow): hit, not left early
    const auto uni = make_flow_field(flow_of(FlowModel::uniform), kFiber);
    TrajectoryIntegrator line(*uni, particle(1.0, R), tight(1e-9));
    FlightState s = inlet_state(*uni, 3.0 * kU * a);
    ObstacleList rear;
    rear.spheres.push_back({Eigen::Vector3d(6.0 * a, 3.0 * a, 0.0), 0.15 * a, 9});
    line.set_obstacles(&rear);
    const FlightResult hit = line.fly(s);
    ASSERT_EQ(hit.end, FlightEnd::deposit_contact);
    EXPECT_EQ(hit.obstacle.id, 9);
    rear.spheres[0].center.y() = 4.0 * a;  // off the line: it leaves once past that sphere
    const FlightResult past = line.fly(s);
    EXPECT_TRUE(past.left_downstream);
    EXPECT_GT(past.state.position.x(), 6.15 * a + R * a);
    // an index that cannot tell its extent: flown to the edge
    struct Unknown final : ObstacleIndex {
        void near(const Eigen::Vector3d&, double, std::vector<SphereObstacle>&) const override {}
    } unknown;
    line.set_obstacles(&unknown);
    EXPECT_FALSE(line.fly(s).left_downstream);
    // gravity with an upstream part can turn a particle round: flown to the edge
    line.set_obstacles(nullptr);
    TrajectoryIntegrator upstream_g(*uni, particle(1.0, R, Eigen::Vector3d(-1e-3, 0.0, 0.0)), tight(1e-9));
    const FlightResult g = upstream_g.fly(s);
    EXPECT_EQ(g.end, FlightEnd::outlet);
    EXPECT_FALSE(g.left_downstream);
    EXPECT_TRUE(line.fly(s).left_downstream);
}

// The approach beyond the bodies' reach is flown by DOP853, then CVODE takes over
// (solver.flight.approach): the same ends and contact points as CVODE from the inlet, within the
// tolerances, with CVODE's start-up from the inlet saved.
TEST(Flight, ApproachByDop853AgreesWithCvodeFromTheInlet) {
  for (const FlowModel model : {FlowModel::kuwabara, FlowModel::potential}) {
    SCOPED_TRACE(to_string(model));
    const auto kuw = make_flow_field(flow_of(model), kFiber);
    const double a = 0.5 * kFiber, R = 0.1;
    FlightSolverSpec rk = tight(1e-10), cv = tight(1e-10);
    rk.near = cv.near = FlightSolverSpec::Near::cvode;  // (DOP853 within reach: NearByDop853...)
    cv.approach = FlightSolverSpec::Approach::cvode;
    TrajectoryIntegrator with(*kuw, particle(1.0, R), rk), without(*kuw, particle(1.0, R), cv);
    EXPECT_STREQ(with.approach_method(), "dop853");
    EXPECT_STREQ(without.approach_method(), "cvode");
    int hits = 0, misses = 0;
    for (const double y : {0.0, 0.05, -0.1, 0.15, -0.2, 0.6, 2.0, 4.3}) {
        const FlightState start = inlet_state(*kuw, y * kU * a);
        const FlightResult p = with.fly(start), q = without.fly(start);
        ASSERT_EQ(p.end, q.end) << "y0 " << y;
        EXPECT_GT(p.approach_steps, 0) << "y0 " << y;
        EXPECT_EQ(q.approach_steps, 0);
        EXPECT_LT(p.steps, q.steps) << "y0 " << y;
        if (p.end == FlightEnd::fiber_contact) {
            ++hits;
            EXPECT_NEAR((p.state.position - q.state.position).norm(), 0.0, 1e-8 * a) << "y0 " << y;
            EXPECT_NEAR(p.state.time, q.state.time, 1e-8 * q.state.time) << "y0 " << y;
            EXPECT_NEAR(p.normal_speed, q.normal_speed, 1e-8 * kU) << "y0 " << y;
        } else {
            ++misses;
            // (also from the approach, when never within reach; near the cell's edge it leaves sideways)
            if (std::abs(y) < 3.0) {
                EXPECT_TRUE(p.left_downstream) << "y0 " << y;
            }
        }
    }
    EXPECT_GE(hits, 3);
    EXPECT_GE(misses, 2);
    if (!kuw->is_cell()) continue;
    // near the cell's edge the particle never comes within reach: it leaves in the approach
    const FlightResult edge = with.fly(inlet_state(*kuw, 0.99 * kU * kuw->cell_radius()));
    EXPECT_EQ(edge.end, FlightEnd::outlet);
    EXPECT_EQ(edge.steps, 0);
    EXPECT_NEAR(edge.state.position.head<2>().norm(), kuw->cell_radius(), 1e-9 * a);
    EXPECT_EQ(without.fly(inlet_state(*kuw, 0.99 * kU * kuw->cell_radius())).end, FlightEnd::outlet);
  }
}

// An open field's box is left in the approach too (uniform flow, gravity across it: the particle
// settles out through the side at 2 U0 long before it passes the fiber), where CVODE's exit root
// puts it.
TEST(Flight, ApproachLeavesAnOpenFieldsBoxWhereCvodeDoes) {
    const auto uni = make_flow_field(flow_of(FlowModel::uniform), kFiber);
    const double a = 0.5 * kFiber;
    FlightSolverSpec cv = tight(1e-10);
    cv.approach = FlightSolverSpec::Approach::cvode, cv.near = FlightSolverSpec::Near::cvode;
    const ParticleInFlow p = particle(1.0, 0.1, Eigen::Vector3d(0.0, 2.0, 0.0));  // g a_f / U0^2 = 2 across the flow
    TrajectoryIntegrator with(*uni, p, tight(1e-10)), without(*uni, p, cv);
    const FlightState start = inlet_state(*uni, 5.0 * kU * a);
    const FlightResult q = without.fly(start), r = with.fly(start);
    ASSERT_EQ(q.end, FlightEnd::outlet);
    ASSERT_EQ(r.end, FlightEnd::outlet);
    EXPECT_EQ(r.steps, 0);  // never within reach of the fiber
    EXPECT_GT(r.approach_steps, 0);
    EXPECT_NEAR(r.state.position.y(), uni->y_extent(), 1e-9 * a);  // out through the side
    EXPECT_NEAR((r.state.position - q.state.position).norm(), 0.0, 1e-7 * a);
    EXPECT_NEAR(r.state.time, q.state.time, 1e-8 * q.state.time);
    EXPECT_FALSE(r.left_downstream);
}

// A deposit that reaches out towards the inlet ends the approach before its reach: the particle
// that flies into it hits it, as with CVODE from the inlet; an index that cannot tell its
// extent gets no approach.
TEST(Flight, ApproachEndsBeforeTheReachOfTheDeposit) {
    const auto kuw = make_flow_field(flow_of(FlowModel::kuwabara), kFiber);
    const double a = 0.5 * kFiber, R = 0.1;
    const FlightState start = inlet_state(*kuw, 0.5 * kU * a);
    FlightSolverSpec cv = tight(1e-10);
    cv.approach = FlightSolverSpec::Approach::cvode, cv.near = FlightSolverSpec::Near::cvode;
    TrajectoryIntegrator with(*kuw, particle(1.0, R), tight(1e-10)), without(*kuw, particle(1.0, R), cv);
    std::vector<FlightState> path;
    without.fly(start, &path);
    std::size_t k = 0;  // a point of the path 3 a_f from the axis: a sphere there is flown into
    while (k < path.size() && path[k].position.head<2>().norm() > 3.0 * a) ++k;
    ASSERT_LT(k, path.size());
    ObstacleList deposit;
    deposit.spheres.push_back({path[k].position + Eigen::Vector3d(0.0, 0.05 * a, 0.0), 0.15 * a, 4});
    with.set_obstacles(&deposit);
    without.set_obstacles(&deposit);
    const FlightResult p = with.fly(start), q = without.fly(start);
    ASSERT_EQ(p.end, FlightEnd::deposit_contact);
    ASSERT_EQ(q.end, FlightEnd::deposit_contact);
    EXPECT_EQ(p.obstacle.id, 4);
    EXPECT_GT(p.approach_steps, 0);
    EXPECT_NEAR((p.state.position - q.state.position).norm(), 0.0, 1e-8 * a);
    struct Unknown final : ObstacleIndex {
        void near(const Eigen::Vector3d&, double, std::vector<SphereObstacle>&) const override {}
    } unknown;
    with.set_obstacles(&unknown);
    EXPECT_EQ(with.fly(start).approach_steps, 0);
}

// Within the bodies' reach DOP853 (solver.flight.near) checks CVODE's root functions at its
// steps' ends and locates them on its dense output: the same ends, contact points, times and
// speeds as CVODE's root-finding, for trajectories grazing the limiting ones, for flights that
// start at the contact distance moving out (rebounds: the flow brings them back or carries them
// off), and the same phi. Stiff flights keep CVODE's BDF.
TEST(Flight, NearByDop853AgreesWithCvodesRootFinding) {
  for (const FlowModel model : {FlowModel::kuwabara, FlowModel::potential}) {
    SCOPED_TRACE(to_string(model));
    const auto flow = make_flow_field(flow_of(model), kFiber);
    const double a = 0.5 * kFiber, R = 0.1;
    FlightSolverSpec rk = tight(1e-10), cv = tight(1e-10);
    rk.near = FlightSolverSpec::Near::dop853, cv.near = FlightSolverSpec::Near::cvode;
    TrajectoryIntegrator with(*flow, particle(1.0, R), rk), without(*flow, particle(1.0, R), cv);
    FlightSolverSpec ref_spec = tight(1e-13);
    ref_spec.near = FlightSolverSpec::Near::cvode, ref_spec.approach = FlightSolverSpec::Approach::cvode;
    TrajectoryIntegrator reference(*flow, particle(1.0, R), ref_spec);
    EXPECT_STREQ(with.near_method(), "dop853");
    EXPECT_STREQ(without.near_method(), "cvode");
    const LimitingTrajectories lim = limiting_trajectories(without, *flow, 1e-11);
    ASSERT_TRUE(lim.any_hit);
    std::vector<FlightState> starts;
    for (const double y : {0.0, 0.3, -0.5, 2.0}) starts.push_back(inlet_state(*flow, y * kU * a));
    for (const double psi : {lim.psi_upper, lim.psi_lower})
        for (const double f : {1.0 - 1e-6, 1.0 + 1e-6}) starts.push_back(inlet_state(*flow, psi * f));
    for (const double theta : {0.0, 0.5, 1.2, 2.5})  // at the contact distance, moving out
        for (const double out : {1e-6, 0.02, 0.3}) {  // (1e-6: out and back within the first step)
            const Eigen::Vector2d n(-std::cos(theta), std::sin(theta)), t(n.y(), -n.x());
            FlightState s;
            s.position.head<2>() = (1.0 + R) * a * n;
            s.velocity.head<2>() = out * kU * n + 0.1 * kU * t;
            s.time = 1e-5;
            starts.push_back(s);
        }
    int hits = 0, misses = 0;
    long steps_rk = 0, steps_cv = 0;
    for (std::size_t k = 0; k < starts.size(); ++k) {
        const FlightResult p = with.fly(starts[k]), q = without.fly(starts[k]);
        ASSERT_EQ(p.end, q.end) << "start " << k;
        steps_rk += p.steps, steps_cv += q.steps;
        if (p.end != FlightEnd::fiber_contact) {
            ++misses;
            EXPECT_EQ(p.left_downstream, q.left_downstream) << "start " << k;  // (where, depends on the steps)
            continue;
        }
        ++hits;
        // the contact against a reference (CVODE from the inlet at rtol 1e-13): DOP853's error is
        // no larger than CVODE's (near the limiting trajectories both grow with the sensitivity)
        const FlightResult ref = reference.fly(starts[k]);
        ASSERT_EQ(ref.end, FlightEnd::fiber_contact) << "start " << k;
        const double err_rk = (p.state.position - ref.state.position).norm();
        const double err_cv = (q.state.position - ref.state.position).norm();
        EXPECT_LT(err_rk, 3.0 * err_cv + 1e-11 * a) << "start " << k;
        EXPECT_LT(err_rk, 1e-7 * a) << "start " << k;
        EXPECT_LT(std::abs(p.state.time - ref.state.time), 3.0 * std::abs(q.state.time - ref.state.time) + 1e-11 * ref.state.time)
            << "start " << k;
        EXPECT_NEAR(p.state.position.head<2>().norm(), (1.0 + R) * a, 1e-12 * a) << "start " << k;  // on the contact circle
        EXPECT_NEAR(p.normal_speed, ref.normal_speed, 1e-7 * kU) << "start " << k;
        EXPECT_EQ(p.grazing, q.grazing) << "start " << k;
    }
    EXPECT_GE(hits, 4);
    EXPECT_GE(misses, 4);
    EXPECT_LT(steps_rk, steps_cv);  // no restart at order 1
    const LimitingTrajectories lim_rk = limiting_trajectories(with, *flow, 1e-11);
    EXPECT_NEAR(lim_rk.phi, lim.phi, 1e-9);
  }
  // stiff (St_a < 0.05): CVODE's BDF within reach too
  const auto flow = make_flow_field(flow_of(FlowModel::kuwabara), kFiber);
  FlightSolverSpec rk = tight(1e-8);
  rk.near = FlightSolverSpec::Near::dop853;
  EXPECT_STREQ(TrajectoryIntegrator(*flow, particle(0.01, 0.1), rk).near_method(), "cvode");
}

TEST(Flight, ContactsAreHandedToTheImpactEngine) {
    Scene sc;
    sc.source = "test";
    sc.particle = {5e-6, 1050.0, {3e9, 0.33, 0.05}};
    sc.fiber = FiberSpec{kFiber, {1.5e9, 0.42, 0.03}, 0.0};
    sc.target = {TargetKind::fiber, kFiber, sc.fiber->material};
    sc.flow = flow_of(FlowModel::kuwabara);
    const auto flow = make_flow_field(*sc.flow, kFiber);
    const ParticleInFlow p = particle_in_flow(sc, *flow);
    TrajectoryIntegrator fl(*flow, p, FlightSolverSpec{});
    const FlightState start = inlet_state(*flow, 0.0);
    const FlightResult plain = fl.fly(start);
    ASSERT_EQ(plain.end, FlightEnd::fiber_contact);

    // adhesion-free with a dashpot: rebounds with e = 0.5 along the normal (ever shorter
    // excursions from the contact distance: DOP853's first step within reach holds the whole of
    // the late ones, which must not let the particle into the fiber)
    Scene hertz = sc;
    hertz.particle.material.surface_energy = 0.0;
    hertz.target.material.surface_energy = 0.0;
    hertz.contact.damping = DampingSpec{0.5, std::nullopt};
    const impact::ContactSetup hs = impact::make_contact_setup(hertz);
    ImpactCoupling c{&hs, nullptr, ContactSolverSpec{}, ImpactMode::integrate, nullptr, 20};
    const FlightWithImpacts h = fly_with_impacts(fl, start, c);
    ASSERT_TRUE(h.first_impact);
    EXPECT_NEAR(h.first_impact->approach_velocity, plain.normal_speed, 1e-12);
    EXPECT_NEAR(h.first_impact->restitution, 0.5, 1e-4);
    EXPECT_GE(h.contacts, 2);  // carried back onto the fiber by the flow, bouncing ever lower
    if (h.fate == Fate::stuck_on_fiber) {  // without adhesion only by coming to rest against it
        EXPECT_LT(h.last_impact->approach_velocity, 0.01 * h.first_impact->approach_velocity);
    }

    // strongly adhesive and slow: the first impact sticks
    Scene sticky = sc;
    sticky.particle.material.surface_energy = 1.0;
    sticky.target.material.surface_energy = 1.0;
    sticky.flow->velocity = 0.2;
    const auto slow_flow = make_flow_field(*sticky.flow, kFiber);
    TrajectoryIntegrator slow(*slow_flow, particle_in_flow(sticky, *slow_flow), FlightSolverSpec{});
    const impact::ContactSetup ss = impact::make_contact_setup(sticky);
    ImpactCoupling cs{&ss, nullptr, ContactSolverSpec{}, ImpactMode::integrate, nullptr, 20};
    const FlightWithImpacts st = fly_with_impacts(slow, inlet_state(*slow_flow, 0.0), cs);
    EXPECT_EQ(st.fate, Fate::stuck_on_fiber);
    EXPECT_EQ(st.contacts, 1);
    EXPECT_EQ(st.first_impact->outcome, impact::Outcome::stick);
}
