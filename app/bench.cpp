// Work-precision of the normal-impact paths, on the real code paths: for a spread of speeds
// (from just above v_c to 100 v_c) and of dashpot coefficients, the median time per impact and
// the largest error of e and of v_c, against the exact closed forms (undamped) or a dopri5
// reference at rtol 1e-13 (damped). Methods: dopri5, dop853 and CVODE BDF at several tolerances, the
// universal map (lookup alone, and the whole impact through it), and the fixed-step Verlet
// contact of the classical DEM codes at several dt.
#include "bench.hpp"

#include "core/errors.hpp"
#include "impact/contact_laws.hpp"
#include "impact/impact_map.hpp"
#include "impact/single_impact.hpp"
#include "impact/verlet_contact.hpp"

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

struct Case {
    NormalProblem problem;
    double exact_e;
};

struct Row {
    std::string method, setting;
    double median_us = 0.0, max_error_e = 0.0, max_error_vc = 0.0;
    int points = 0;
};

// Median over cases of the time per call, each case repeated until min_seconds have passed.
double median_time_us(const std::vector<Case>& cases, double min_seconds, const std::function<double(const Case&)>& f) {
    std::vector<double> t;
    volatile double sink = 0.0;
    for (const Case& c : cases) {
        int n = 0;
        const auto t0 = std::chrono::steady_clock::now();
        double elapsed = 0.0;
        do {
            sink = sink + f(c);
            ++n;
            elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        } while (elapsed < min_seconds || n < 3);
        t.push_back(1e6 * elapsed / n);
    }
    std::sort(t.begin(), t.end());
    return t[t.size() / 2];
}

const std::vector<double> kAlphas = {0.0, 0.3, 1.0};
const std::vector<double> kRatios = {1.001, 1.01, 1.1, 2.0, 10.0, 100.0};

}  // namespace

int bench_impact(const BenchOptions& opt) {
    const RuptureRule rule = RuptureRule::critical_overlap;
    ContactSolverSpec ref;
    ref.method = ContactMethod::dopri5;
    ref.rtol = 1e-13;
    ref.atol = 1e-17;
    ref.max_steps = 100000000;
    std::cerr << "fiberstick bench impact: preparing references\n";
    // critical speeds: exact undamped, tight root-finding damped
    std::vector<double> vc_ref;
    std::vector<Case> cases;
    for (double alpha : kAlphas) {
        NormalProblem p = jkr_problem(rule, alpha, 1.0);
        const double vc = alpha == 0.0 ? std::sqrt(2.0 * (jkr::curve_energy(jkr::x_fold) - jkr::curve_energy(jkr::x_first_touch)))
                                       : critical_approach_speed(p, ref, 1e-11);
        vc_ref.push_back(vc);
        for (double r : kRatios) {
            p.approach_speed = r * vc;
            const double exact = alpha == 0.0 ? std::sqrt(1.0 - 1.0 / (r * r))
                                              : integrate_normal_episode(p, ref).exit_speed / p.approach_speed;
            cases.push_back({p, exact});
        }
    }
    auto vc_error = [&](const std::function<double(const NormalProblem&)>& vc_of) {
        double worst = 0.0;
        for (std::size_t i = 0; i < kAlphas.size(); ++i) {
            NormalProblem p = cases[i * kRatios.size()].problem;
            worst = std::max(worst, std::abs(vc_of(p) / vc_ref[i] - 1.0));
        }
        return worst;
    };
    auto e_error = [&](const std::function<double(const Case&)>& e_of) {
        double worst = 0.0;
        for (const Case& c : cases) worst = std::max(worst, std::abs(e_of(c) - c.exact_e));
        return worst;
    };

    std::vector<Row> rows;
    auto integrator_rows = [&](ContactMethod method, const char* name, std::initializer_list<double> rtols) {
        for (double rtol : rtols) {
            std::cerr << fmt::format("  {} rtol {:g}\n", name, rtol);
            ContactSolverSpec s;
            s.method = method;
            s.rtol = rtol;
            s.atol = rtol * 1e-4;
            s.max_steps = 100000000;
            auto e_of = [&](const Case& c) {
                const NormalEpisode e = integrate_normal_episode(c.problem, s);
                return e.outcome == Outcome::rebound ? e.exit_speed / c.problem.approach_speed : 0.0;
            };
            Row r{name, fmt::format("rtol={:g}", rtol)};
            r.max_error_e = e_error(e_of);
            r.max_error_vc = vc_error([&](const NormalProblem& p) { return critical_approach_speed(p, s, 100.0 * rtol); });
            r.median_us = median_time_us(cases, opt.min_seconds, e_of);
            r.points = int(cases.size());
            rows.push_back(r);
        }
    };
    integrator_rows(ContactMethod::dopri5, "dopri5", {1e-6, 1e-8, 1e-9, 1e-10, 1e-12});
    integrator_rows(ContactMethod::dop853, "dop853", {1e-6, 1e-8, 1e-9, 1e-10, 1e-12});
    integrator_rows(ContactMethod::cvode_bdf, "cvode_bdf", {1e-6, 1e-8, 1e-10});

    {
        std::cerr << "  map (loads or builds the universal map, once)\n";
        MapStore store(MapStore::default_directory());
        const JkrImpactMap& map = store.jkr(rule);
        auto e_of = [&](const Case& c) {
            const auto a = map.lookup(c.problem.alpha, c.problem.approach_speed, c.problem.approach_speed);
            return a && a->outcome == Outcome::rebound ? a->exit_speed / c.problem.approach_speed : 0.0;
        };
        Row r{"map", "lookup"};
        r.max_error_e = e_error(e_of);
        r.max_error_vc = vc_error([&](const NormalProblem& p) { return map.critical_speed(p.alpha); });
        r.median_us = median_time_us(cases, opt.min_seconds, e_of);
        r.points = int(cases.size());
        rows.push_back(r);
        // the whole impact through the map: scene units in, SI result with its ledger out
        Scene scene;
        scene.particle = {5e-6, 1050.0, {3e9, 0.33, 0.05}};
        scene.target.material = scene.particle.material;
        Row full = r;
        full.setting = "whole impact";
        std::vector<std::pair<ContactSetup, double>> setups;
        for (const Case& c : cases) {
            scene.contact.damping = DampingSpec{std::nullopt, c.problem.alpha};
            const ContactSetup cs = make_contact_setup(scene);
            setups.emplace_back(cs, c.problem.approach_speed * cs.velocity_scale);
        }
        ContactSolverSpec loose;
        loose.rtol = 1e-2;
        full.median_us = median_time_us(cases, opt.min_seconds, [&](const Case& c) {
            const auto& [cs, v] = setups[std::size_t(&c - cases.data())];
            return resolve_normal_impact(cs, v, loose, ImpactMode::map, &store).restitution;
        });
        rows.push_back(full);
    }

    for (double dt : {1e-1, 1e-2, 1e-3, 1e-4}) {
        std::cerr << fmt::format("  verlet dt {:g} t*\n", dt);
        const VerletSettings vs{dt};
        auto e_of = [&](const Case& c) {
            const NormalEpisode e = integrate_normal_episode_verlet(c.problem, vs);
            return e.outcome == Outcome::rebound ? e.exit_speed / c.problem.approach_speed : 0.0;
        };
        Row r{"verlet", fmt::format("dt={:g}", dt)};
        r.max_error_e = e_error(e_of);
        // v_c of the fixed-step scheme, by bisection on its outcome
        r.max_error_vc = vc_error([&](const NormalProblem& p0) {
            NormalProblem p = p0;
            double lo = 0.5 * p.approach_speed, hi = 4.0 * p.approach_speed;
            for (int i = 0; i < 45; ++i) {
                p.approach_speed = 0.5 * (lo + hi);
                (integrate_normal_episode_verlet(p, vs).outcome == Outcome::stick ? lo : hi) = p.approach_speed;
            }
            return 0.5 * (lo + hi);
        });
        r.median_us = median_time_us(cases, opt.min_seconds, e_of);
        r.points = int(cases.size());
        rows.push_back(r);
    }

    // output
    const std::string header = "method,setting,median_time_us,max_error_e,max_error_vc,points";
    if (!opt.csv.empty()) {
        std::ofstream out(opt.csv);
        if (!out) throw InputError(fmt::format("bench impact: cannot write --csv file '{}'", opt.csv));
        out << header << '\n';
        for (const Row& r : rows)
            out << fmt::format("{},{},{:.6g},{:.6g},{:.6g},{}\n", r.method, r.setting, r.median_us, r.max_error_e, r.max_error_vc, r.points);
    }
    if (opt.json) {
        nlohmann::json j = nlohmann::json::array();
        for (const Row& r : rows)
            j.push_back({{"method", r.method}, {"setting", r.setting}, {"median_time_us", r.median_us},
                         {"max_error_e", r.max_error_e}, {"max_error_vc", r.max_error_vc}, {"points", r.points}});
        std::cout << j.dump(2) << '\n';
        return 0;
    }
    std::cout << fmt::format(
        "fiberstick bench impact: normal JKR impacts (critical_overlap), alpha in {{0, 0.3, 1}}, v/v_c in "
        "{{1.001, 1.01, 1.1, 2, 10, 100}} ({} impacts).\nErrors: undamped against the exact e = sqrt(1 - (v_c/v)^2) "
        "and v_c; damped against dopri5 at rtol 1e-13. Time: median over the impacts of the time per impact.\n\n",
        cases.size());
    std::cout << fmt::format("{:<10} {:<14} {:>16} {:>12} {:>12}\n", "method", "setting", "median µs/impact", "max err e", "max err v_c");
    for (const Row& r : rows)
        std::cout << fmt::format("{:<10} {:<14} {:>16.4g} {:>12.2e} {:>12.2e}\n", r.method, r.setting, r.median_us,
                                 r.max_error_e, r.max_error_vc);
    if (!opt.csv.empty()) std::cout << fmt::format("\nwrote {} (plot: validation/plot_work_precision.py {})\n", opt.csv, opt.csv);
    return 0;
}

}  // namespace fiberstick::app
