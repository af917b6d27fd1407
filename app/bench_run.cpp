// `fiberstick bench run`: the deposition run's speed on the built-in default scene, one thread
// (and, last, one accumulating run's wall time with every core):
// particles per second per core and the CPU split between flight (with the deposit index
// queries), impacts and deposit commits, for the accumulating run and for the clean fiber, at
// three contact tolerances and with CVODE's root-finding within the bodies' reach
// (solver.flight.near=cvode), with the run's statistics beside them (error against run time: the
// change of eta and h against their 95 % intervals). The median of --repeat runs per row.
#include "bench.hpp"

#include "core/errors.hpp"
#include "core/scene.hpp"
#include "deposit/run.hpp"
#include "run_commands.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

namespace fiberstick::app {

namespace {

struct Row {
    std::string deposit;  // "accumulating" | "clean fiber"
    std::string near;     // the flight's integrator within the bodies' reach (solver.flight.near)
    double contact_rtol = 0, flight_rtol = 0;
    double particles_per_second = 0;
    double best_particles_per_second = 0;  // the fastest of the repeats (other jobs' load only adds time)
    // Particles that met the fiber or the deposit, per second (the widening seeding window adds
    // misses, which raise particles/s and not this), and the run's window over the bare fiber's.
    double collided_per_second = 0, window_ratio = 1;
    double flight_us = 0, queries_us = 0, impact_us = 0, deposit_us = 0;  // CPU per particle
    double flights_per_particle = 0, steps_per_flight = 0, impacts_per_particle = 0, steps_per_impact = 0;
    double approach_steps_per_flight = 0;  // DOP853's beyond the bodies' reach (steps_per_flight: within it)
    deposit::Interval eta, h;
    std::int64_t injected = 0;
    deposit::ImpactWorkTable work{};  // the impacts' work by target and outcome
    int threads = 1;                  // particles_per_second: per wall second with this many threads
};

Row measure(const std::string& label, const std::vector<std::string>& overrides, int repeat, int threads = 1) {
    const Scene scene = load_scene_string(default_scene_text(), "built-in default scene", overrides);
    std::vector<Row> runs;
    deposit::RunControl control;
    control.threads = threads;
    for (int i = 0; i < repeat; ++i) {
        const deposit::RunResult r = deposit::run_deposition(scene, control);
        if (!r.failure.empty() && !r.inlet_reached) throw NumericalError("bench run: " + r.failure);
        const auto& t = r.timings;
        const double n = double(r.counts.injected);
        Row row;
        row.deposit = label;
        row.near = r.flight_near;
        row.contact_rtol = scene.solver.contact.rtol, row.flight_rtol = scene.solver.flight.rtol;
        row.particles_per_second = n / t.total;
        row.collided_per_second = double(r.counts.collided) / t.total;
        row.window_ratio = r.window / r.window_initial;
        row.flight_us = 1e6 * (t.flight - t.deposit_queries) / n, row.queries_us = 1e6 * t.deposit_queries / n;
        row.impact_us = 1e6 * t.impact / n, row.deposit_us = 1e6 * t.deposit / n;
        row.flights_per_particle = double(t.flights) / n;
        row.steps_per_flight = double(t.flight_steps) / double(std::max<std::int64_t>(1, t.flights));
        row.approach_steps_per_flight = double(t.flight_approach_steps) / double(std::max<std::int64_t>(1, t.flights));
        row.impacts_per_particle = double(r.counts.impacts) / n;
        row.steps_per_impact =
            double(t.full_model_steps + t.reduced_model_steps) / double(std::max<std::int64_t>(1, r.counts.impacts));
        row.eta = r.eta, row.h = r.h, row.injected = r.counts.injected;
        row.work = t.impact_work;
        row.threads = threads;
        runs.push_back(row);
    }
    std::sort(runs.begin(), runs.end(), [](const Row& a, const Row& b) { return a.particles_per_second < b.particles_per_second; });
    Row median = runs[runs.size() / 2];
    median.best_particles_per_second = runs.back().particles_per_second;
    return median;
}

}  // namespace

int bench_run(const BenchOptions& opt, int repeat) {
    std::vector<Row> rows;
    for (const bool accumulate : {true, false}) {
        const std::string label = accumulate ? "accumulating" : "clean fiber";
        // three contact tolerances, then CVODE's root-finding within the bodies' reach at the default one
        for (const double rtol : {1e-6, 1e-8, 1e-10, 0.0}) {
            std::vector<std::string> set;
            if (rtol > 0.0) set.push_back(fmt::format("solver.contact.rtol={:g}", rtol));
            else set.push_back("solver.flight.near=cvode");
            if (!accumulate) set.push_back("deposit.accumulate=false");
            rows.push_back(measure(label, set, repeat));
            std::cerr << fmt::format("  {} contact rtol {:g}, flight near {}: {:.0f} particles/s (fastest run {:.0f})\n", label,
                                     rows.back().contact_rtol, rows.back().near, rows.back().particles_per_second,
                                     rows.back().best_particles_per_second);
        }
    }
    // and one run's wall time with every core (histories flown ahead, committed in order)
    if (const int cores = int(std::thread::hardware_concurrency()); cores > 1) {
        rows.push_back(measure("accumulating", {}, repeat, cores));
        std::cerr << fmt::format("  accumulating, {} threads: {:.0f} particles per wall second (fastest run {:.0f})\n", cores,
                                 rows.back().particles_per_second, rows.back().best_particles_per_second);
    }
    if (!opt.csv.empty()) {
        std::ofstream out(opt.csv);
        if (!out) throw InputError(fmt::format("bench run: cannot write --csv file '{}'", opt.csv));
        out << "deposit,contact_rtol,flight_rtol,particles_per_second,flight_us,queries_us,impact_us,deposit_us,"
               "flights_per_particle,steps_per_flight,impacts_per_particle,steps_per_impact,eta,eta_low,eta_high,h,h_low,h_high,"
               "approach_steps_per_flight,best_particles_per_second,flight_near,threads,collided_per_second,window_ratio\n";
        for (const Row& r : rows)
            out << fmt::format("{},{:g},{:g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.6g},{:.6g},{},{},{:.6g},{:.6g}\n",
                               r.deposit, r.contact_rtol, r.flight_rtol, r.particles_per_second, r.flight_us, r.queries_us,
                               r.impact_us, r.deposit_us, r.flights_per_particle, r.steps_per_flight, r.impacts_per_particle,
                               r.steps_per_impact, r.eta.value, r.eta.low, r.eta.high, r.h.value, r.h.low, r.h.high,
                               r.approach_steps_per_flight, r.best_particles_per_second, r.near, r.threads,
                               r.collided_per_second, r.window_ratio);
    }
    if (opt.json) {
        nlohmann::json j = nlohmann::json::array();
        for (const Row& r : rows)
            j.push_back({{"deposit", r.deposit},
                         {"contact_rtol", r.contact_rtol},
                         {"flight_rtol", r.flight_rtol},
                         {"flight_near", r.near},
                         {"threads", r.threads},
                         {"particles_per_second", r.particles_per_second},
                         {"best_particles_per_second", r.best_particles_per_second},
                         {"collided_per_second", r.collided_per_second},
                         {"window_ratio", r.window_ratio},
                         {"cpu_us_per_particle",
                          {{"flight", r.flight_us}, {"deposit_queries", r.queries_us}, {"impacts", r.impact_us}, {"deposit", r.deposit_us}}},
                         {"flights_per_particle", r.flights_per_particle},
                         {"steps_per_flight", r.steps_per_flight},
                         {"approach_steps_per_flight", r.approach_steps_per_flight},
                         {"impacts_per_particle", r.impacts_per_particle},
                         {"steps_per_impact", r.steps_per_impact},
                         {"eta", {{"value", r.eta.value}, {"ci95", {r.eta.low, r.eta.high}}}},
                         {"h", {{"value", r.h.value}, {"ci95", {r.h.low, r.h.high}}}},
                         {"impact_work", impact_work_json(r.work)}});
        std::cout << j.dump(2) << '\n';
        return 0;
    }
    std::cout << fmt::format(
        "fiberstick bench run: the built-in default scene ({} particles), one thread, median of {} runs per row (best: the\n"
        "fastest of them; the machine is shared and other jobs' load only adds time); CPU microseconds per injected\n"
        "particle (flight without / with the deposit index queries, impacts, deposit commits); near: the flight's\n"
        "integrator within the bodies' reach (solver.flight.near), steps/fl its steps per flight, approach/fl DOP853's\n"
        "beyond that reach; collided/s: the particles that met the fiber or the deposit, per second (the auto\n"
        "window widens with the deposit, by the factor `window` (harmonic mean over the bare fiber's), and its extra\n"
        "misses raise particles/s, not collided/s).\n\n",
        rows.front().injected, repeat);
    std::cout << fmt::format("{:>13} {:>8} {:>8} {:>7} {:>12} {:>8} {:>11} {:>7} {:>8} {:>8} {:>8} {:>8} {:>9} {:>10} {:>10} {:>9} {:>10}  {:<30} {}\n", "deposit",
                             "contact", "flight", "near", "particles/s", "best", "collided/s", "window", "flight", "queries", "impacts", "deposit", "flights/p",
                             "steps/fl", "approach/fl", "impacts/p", "steps/imp", "eta [95%]", "h");
    for (const Row& r : rows)
        if (r.threads == 1)
        std::cout << fmt::format("{:>13} {:>8.0e} {:>8.0e} {:>7} {:>12.0f} {:>8.0f} {:>11.0f} {:>7.3f} {:>8.1f} {:>8.1f} {:>8.1f} {:>8.1f} {:>9.2f} {:>10.1f} {:>10.1f} {:>9.2f} {:>10.1f}  {:<30} {:.4f}\n",
                                 r.deposit, r.contact_rtol, r.flight_rtol, r.near, r.particles_per_second, r.best_particles_per_second,
                                 r.collided_per_second, r.window_ratio, r.flight_us, r.queries_us,
                                 r.impact_us, r.deposit_us, r.flights_per_particle, r.steps_per_flight,
                                 r.approach_steps_per_flight, r.impacts_per_particle,
                                 r.steps_per_impact, fmt::format("{:.4f} [{:.4f}, {:.4f}]", r.eta.value, r.eta.low, r.eta.high),
                                 r.h.value);
    for (const Row& r : rows)
        if (r.threads > 1)
            std::cout << fmt::format("\none run with every core ({} threads, accumulating, contact rtol {:g}): {:.0f} particles per "
                                     "wall second (fastest {:.0f}; {:.0f} collided); its outputs are the one-thread run's\n",
                                     r.threads, r.contact_rtol, r.particles_per_second, r.best_particles_per_second,
                                     r.collided_per_second);
    // where the impacts' work goes, at the scene's own settings
    for (const Row& r : rows) {
        if (r.contact_rtol != 1e-8 || r.near != "dop853" || r.threads != 1) continue;
        std::int64_t evals = 0;
        for (const auto& by_target : r.work)
            for (const deposit::ImpactWork& w : by_target) evals += w.rhs_evals;
        std::cout << fmt::format("\nwhere the impacts' work goes ({}, contact rtol {:g}; per impact, of the median run):\n",
                                 r.deposit, r.contact_rtol);
        std::cout << fmt::format("{:>8} {:<18} {:>8} {:>10} {:>12} {:>10} {:>11} {:>10} {:>10} {:>12}\n", "target", "outcome", "impacts",
                                 "cpu us", "rhs evals", "of evals", "full steps", "rejected", "qs steps", "slip events");
        for (std::size_t target = 0; target < r.work.size(); ++target)
            for (std::size_t k = 0; k < r.work[target].size(); ++k) {
                const deposit::ImpactWork& w = r.work[target][k];
                if (w.impacts == 0) continue;
                const double n = double(w.impacts);
                std::cout << fmt::format("{:>8} {:<18} {:>8} {:>10.1f} {:>12.0f} {:>9.1f}% {:>11.1f} {:>10.1f} {:>10.1f} {:>12.1f}\n",
                                         target == 0 ? "fiber" : "deposit", impact::to_string(impact::ObliqueOutcome(k)),
                                         w.impacts, 1e6 * w.seconds / n, double(w.rhs_evals) / n, 100.0 * double(w.rhs_evals) / double(std::max<std::int64_t>(1, evals)),
                                         double(w.full_steps) / n, double(w.full_rejected) / n, double(w.reduced_steps) / n,
                                         double(w.slip_events) / n);
            }
    }
    std::cout << "\ntarget (issue 6): 10,000 particles/s per core on the default scene (with the bare fiber's window, as the\n"
                 "target was set: particles/s / window on the accumulating rows).\n";
    return 0;
}

}  // namespace fiberstick::app
