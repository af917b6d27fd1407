// `fiberstick bench oblique`: work-precision of the 3-D contact engine on the real code path.
// Rebounds over angles, speeds and spins (polystyrene on glass, sliding, rolling and twisting on):
// median time per impact and the largest error of the exit velocity and spin (rebounds) and of the rest
// position (sticks) against a reference at rtol 1e-12, beside the normal impact at the same normal
// speeds; then the cost of resolving stuck particles to rest, and of a particle that rolls for
// post_stick_time under a load.
#include "bench.hpp"

#include "core/scene.hpp"
#include "impact/oblique_impact.hpp"
#include "impact/single_impact.hpp"

#include <Eigen/Geometry>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <iostream>
#include <vector>

namespace fiberstick::app {

namespace {

using namespace impact;
using Eigen::Vector3d;

constexpr const char* kScene = R"(
[particle]
diameter = 5e-6
density = 1050.0
youngs_modulus = 3.0e9
poisson_ratio = 0.33
surface_energy = 0.05
[target]
kind = "flat"
youngs_modulus = 70e9
poisson_ratio = 0.22
surface_energy = 0.05
[contact.damping]
restitution = 0.9
[contact.sliding]
friction = 0.3
[contact.twisting]
[contact.rolling]
critical_angle = 0.01
)";

struct Case {
    double velocity, angle, spin;
};

double seconds_per_call(double min_seconds, const std::function<void()>& f) {
    int n = 0;
    const auto t0 = std::chrono::steady_clock::now();
    double elapsed = 0.0;
    do {
        f();
        ++n;
        elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    } while (elapsed < min_seconds || n < 3);
    return elapsed / n;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

}  // namespace

int bench_oblique(const BenchOptions& opt) {
    const Scene scene = load_scene_string(kScene, "<bench oblique>");
    const ContactSetup setup = make_contact_setup(scene);
    const TargetGeometry target = impact_frame_target(scene);
    auto touch = [&](const Case& c) {
        ParticleState p = impact_frame_touch(scene, c.velocity, c.angle);
        p.spin = Vector3d(0.0, c.spin, 0.0);
        return p;
    };
    std::vector<Case> cases;
    for (double v : {0.5, 1.0, 3.0})
        for (double a : {15.0, 30.0, 45.0, 60.0, 75.0, 85.0})
            for (double w : {0.0, 1e5}) cases.push_back({v, a, w});

    ContactSolverSpec ref = scene.solver.contact;
    ref.rtol = 1e-12, ref.atol = 1e-16, ref.post_stick_rtol = 1e-12;
    std::vector<ObliqueResult> reference;
    for (const Case& c : cases) {
        try {
            reference.push_back(resolve_oblique_impact(setup, target, touch(c), nullptr, ref));
        } catch (const std::exception& e) {
            throw std::runtime_error(fmt::format("reference at v {} m/s, angle {} deg, spin {} rad/s: {}", c.velocity, c.angle, c.spin, e.what()));
        }
    }

    nlohmann::json rows = nlohmann::json::array();
    const auto rebounds = std::count_if(reference.begin(), reference.end(),
                                        [](const ObliqueResult& r) { return r.outcome == ObliqueOutcome::rebound; });
    std::string text = fmt::format(
        "fiberstick bench oblique: {} impacts (v 0.5-3 m/s, angle 15-85 deg, spin 0 and 1e5 rad/s), polystyrene on glass,\n"
        "sliding mu 0.3, rolling theta_c 0.01, twisting on; {} rebound, {} stick (at rest: their exit velocity and spin\n"
        "errors are 0, their evaluations count); errors against rtol 1e-12: the rebounds' |dv|/|v_in| and r_p |dw|/|v_in|,\n"
        "the sticks' rest positions |dx|/r_p; steps and rhs_evals per impact\n"
        "{:<38} {:>8} {:>14} {:>14} {:>14} {:>14} {:>12} {:>12}\n",
        cases.size(), rebounds, cases.size() - rebounds, "method", "rtol", "median_us", "max_err_v", "max_err_spin",
        "max_err_rest", "steps", "rhs_evals");
    using EventState = ContactSolverSpec::EventState;
    struct Config {
        ContactMethod method;
        EventState events;
    };
    for (const Config cfg : {Config{ContactMethod::dopri5, EventState::full_step}, Config{ContactMethod::dop853, EventState::full_step},
                             Config{ContactMethod::dop853, EventState::dense_output}})
    for (double rtol : {1e-6, 1e-7, 1e-8, 1e-9, 1e-10}) {
        ContactSolverSpec sol = scene.solver.contact;
        sol.rtol = rtol;
        sol.method = cfg.method;
        sol.event_state = cfg.events;
        const bool dop853 = cfg.method == ContactMethod::dop853;
        const char* events = cfg.events == EventState::dense_output ? "dense_output" : "full_step";
        const std::string name = dop853 ? fmt::format("oblique {} (events {})", impact::full_model_integrator(sol), events)
                                        : fmt::format("oblique {}", impact::full_model_integrator(sol));
        std::vector<double> t;
        double ev = 0.0, ew = 0.0, ex = 0.0;
        double steps = 0.0, evals = 0.0;
        for (std::size_t i = 0; i < cases.size(); ++i) {
            const ParticleState p = touch(cases[i]);
            ObliqueResult r;
            t.push_back(1e6 * seconds_per_call(opt.min_seconds, [&] { r = resolve_oblique_impact(setup, target, p, nullptr, sol); }));
            if (r.outcome != reference[i].outcome)
                throw std::runtime_error(fmt::format("bench oblique: outcome differs from the reference at case {}", i));
            ev = std::max(ev, (r.exit.velocity - reference[i].exit.velocity).norm() / cases[i].velocity);
            ew = std::max(ew, setup.particle_radius * (r.exit.spin - reference[i].exit.spin).norm() / cases[i].velocity);
            if (reference[i].outcome != ObliqueOutcome::rebound)  // where it came to rest
                ex = std::max(ex, (r.exit.position - reference[i].exit.position).norm() / setup.particle_radius);
            steps += double(r.stats.full_steps) / cases.size();
            evals += double(r.stats.rhs_evals) / cases.size();
        }
        const double med = median(t);
        // (oblique_dop853: the default, events from full steps; oblique_dop853_dense_output: from the dense output)
        const std::string method = fmt::format("oblique_{}{}", impact::full_model_integrator(sol),
                                               dop853 && cfg.events == EventState::dense_output ? "_dense_output" : "");
        rows.push_back({{"method", method}, {"rtol", rtol}, {"median_us", med}, {"max_error_velocity", ev},
                        {"max_error_spin", ew}, {"max_error_rest_position", ex}, {"mean_steps", steps}, {"mean_rhs_evals", evals},
                        {"event_state", dop853 ? nlohmann::json(events) : nlohmann::json(nullptr)}});
        text += fmt::format("{:<38} {:>8.0e} {:>14.2f} {:>14.2e} {:>14.2e} {:>14.2e} {:>12.1f} {:>12.1f}\n", name, rtol, med, ev, ew, ex,
                            steps, evals);
    }
    {
        // beside it: the normal impact at the same normal speeds
        ContactSolverSpec sol = scene.solver.contact;
        std::vector<double> t;
        for (const Case& c : cases) {
            const double vn = c.velocity * std::cos(c.angle * M_PI / 180.0);
            t.push_back(1e6 * seconds_per_call(opt.min_seconds, [&] { (void)resolve_normal_impact(setup, vn, sol); }));
        }
        const double med = median(t);
        rows.push_back({{"method", "normal_dopri5"}, {"rtol", sol.rtol}, {"median_us", med}});
        text += fmt::format("{:<38} {:>8.0e} {:>14.2f} {:>14} {:>14} {:>14} {:>12} {:>12}\n", "normal (same v_n)", sol.rtol, med, "-",
                            "-", "-", "-", "-");
    }

    // stuck particles: from the touch to rest (or to post_stick_time)
    struct StickCase { std::string name; double v, angle; std::optional<Load> load; TargetKind kind; };
    std::vector<StickCase> sticks;
    for (double a : {0.0, 30.0, 60.0, 85.0}) sticks.push_back({fmt::format("stick v 0.05 angle {:g}", a), 0.05, a, std::nullopt, TargetKind::flat});
    {
        Load l;
        l.force = Vector3d(6e-8, 0, 0);  // above the rolling threshold 4 F_C theta_c R / r_p = 4.7e-8 N
        sticks.push_back({"rolls 1 ms on a flat (load 6e-8 N)", 0.05, 30.0, l, TargetKind::flat});
        Load g;
        g.force = Vector3d(2e-8, 0, -2e-8);
        sticks.push_back({"rolls round a 20 um fiber (load)", 0.05, 30.0, g, TargetKind::fiber});
    }
    text += fmt::format("\nstuck particles resolved to rest or to post_stick_time = {} s (rtol {}, post-stick rtol {}):\n"
                        "{:<38} {:>18} {:>12} {:>12} {:>14} {:>10}\n",
                        scene.solver.contact.post_stick_time, scene.solver.contact.rtol, scene.solver.contact.post_stick_rtol,
                        "case", "outcome", "cpu_us", "physical_s", "roll_rad", "steps");
    for (const StickCase& c : sticks) {
        Scene s2 = scene;
        s2.target.kind = c.kind;
        s2.target.diameter = c.kind == TargetKind::fiber ? 20e-6 : 0.0;
        const ContactSetup set2 = make_contact_setup(s2);
        const TargetGeometry tg = impact_frame_target(s2);
        const ParticleState p = impact_frame_touch(s2, c.v, c.angle);
        std::optional<ConstantLoad> load;
        if (c.load) load.emplace(*c.load);
        ObliqueResult r;
        const double us = 1e6 * seconds_per_call(opt.min_seconds, [&] {
            r = resolve_oblique_impact(set2, tg, p, load ? &*load : nullptr, s2.solver.contact);
        });
        rows.push_back({{"method", "stuck_to_rest"}, {"case", c.name}, {"outcome", to_string(r.outcome)}, {"cpu_us", us},
                        {"physical_seconds", r.contact_time}, {"roll_angle", r.roll_angle},
                        {"steps", r.stats.full_steps + r.stats.reduced_steps}});
        text += fmt::format("{:<38} {:>18} {:>12.1f} {:>12.3e} {:>14.4g} {:>10}\n", c.name, to_string(r.outcome), us,
                            r.contact_time, r.roll_angle, r.stats.full_steps + r.stats.reduced_steps);
    }
    text += "targets: <= 100 us per oblique impact at rtol 1e-8; <= 1 ms to resolve a stuck particle even when it rolls for 1 ms\n";
    if (!opt.csv.empty()) {
        std::ofstream f(opt.csv);
        f << "method,rtol_or_case,median_or_cpu_us,max_error_velocity,max_error_spin,max_error_rest_position\n";
        for (const auto& r : rows)
            f << fmt::format("{},{},{},{},{},{}\n", r["method"].get<std::string>(),
                             r.contains("rtol") ? fmt::format("{}", r["rtol"].get<double>()) : r["case"].get<std::string>(),
                             r.contains("median_us") ? r["median_us"].get<double>() : r["cpu_us"].get<double>(),
                             r.contains("max_error_velocity") ? fmt::format("{}", r["max_error_velocity"].get<double>()) : "",
                             r.contains("max_error_spin") ? fmt::format("{}", r["max_error_spin"].get<double>()) : "",
                             r.contains("max_error_rest_position") ? fmt::format("{}", r["max_error_rest_position"].get<double>()) : "");
    }
    if (opt.json) std::cout << rows.dump(2) << '\n';
    else std::cout << text;
    return 0;
}

}  // namespace fiberstick::app
