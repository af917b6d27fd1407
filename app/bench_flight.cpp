// Work-precision of the flight: Kuwabara cell (solidity 0.05), 20 um fiber at 1 m/s, a 5 um
// polymer sphere (St_a ~ 1.6, R = 0.25) and a 1 um one (St_a ~ 0.08, R = 0.05): the median time
// per trajectory from the cell boundary to contact or exit, over seeds spread across the window,
// and the error of phi (limiting-trajectory bisection) against a reference at rtol 1e-12.
#include "bench.hpp"

#include "core/errors.hpp"
#include "flight/efficiency.hpp"
#include "flight/flow_field.hpp"
#include "flight/trajectory.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <utility>
#include <vector>

namespace fiberstick::app {

int bench_flight(const BenchOptions& opt) {
    using namespace flight;
    Scene s;
    s.source = "bench";
    s.fiber = FiberSpec{20e-6, {}, 0.0};
    s.flow = FlowSpec{};
    s.flow->model = FlowModel::kuwabara;
    struct Row {
        double dp, rtol, median_us, phi, phi_error;
        double steps;           // mean steps per flight within the bodies' reach (solver.flight.near)
        double approach_steps;  // mean DOP853 steps per flight (solver.flight.approach)
        std::string method;
    };
    std::vector<Row> rows;
    for (double dp : {5e-6, 1e-6}) {
        s.particle = {dp, 1050.0, {3e9, 0.33, 0.05}};
        const auto flow = make_flow_field(*s.flow, s.fiber->diameter);
        const ParticleInFlow p = particle_in_flow(s, *flow);
        FlightSolverSpec ref;
        ref.rtol = 1e-12, ref.atol = 1e-14;
        ref.approach = FlightSolverSpec::Approach::cvode;  // the reference: CVODE from the inlet
        ref.near = FlightSolverSpec::Near::cvode;
        TrajectoryIntegrator ref_fl(*flow, p, ref);
        const double phi_ref = limiting_trajectories(ref_fl, *flow, 1e-10).phi;
        // DOP853 throughout; DOP853 to the bodies' reach and CVODE within it; CVODE throughout
        using Approach = FlightSolverSpec::Approach;
        using Near = FlightSolverSpec::Near;
        const std::array<std::pair<Approach, Near>, 3> configs = {
            {{Approach::dop853, Near::dop853}, {Approach::dop853, Near::cvode}, {Approach::cvode, Near::cvode}}};
        for (const auto& [approach, near] : configs)
        for (double rtol : {1e-4, 1e-6, 1e-8, 1e-10}) {
            FlightSolverSpec sol;
            sol.rtol = rtol, sol.atol = rtol * 1e-2;
            sol.approach = approach, sol.near = near;
            TrajectoryIntegrator fl(*flow, p, sol);
            const double phi = limiting_trajectories(fl, *flow, std::max(1e-10, 0.01 * rtol)).phi;
            // seeds across the cell's upstream boundary: hits and misses
            // Per seed the fastest of kTimings timings (each of min_seconds / kTimings): the machine
            // is shared, and another job's load only ever adds time, so the fastest timing is the
            // flight's own cost; the table gives the median of that over the seeds.
            constexpr int kTimings = 5;
            std::vector<double> times;
            long steps = 0, approach_steps = 0;
            const double b = flow->inlet().y_max;
            constexpr int kSeeds = 41;
            for (int k = 0; k < kSeeds; ++k) {
                const FlightState start = inlet_state(*flow, flow->velocity() * b * (k / 20.0 - 1.0) * 0.98);
                const FlightResult once = fl.fly(start);  // deterministic: the same on every repetition
                steps += once.steps, approach_steps += once.approach_steps;
                double best = std::numeric_limits<double>::infinity();
                for (int rep = 0; rep < kTimings; ++rep) {
                    int n = 0;
                    const auto t0 = std::chrono::steady_clock::now();
                    double el = 0.0;
                    do {
                        fl.fly(start);
                        ++n;
                        el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                    } while (el < opt.min_seconds / kTimings || n < 3);
                    best = std::min(best, 1e6 * el / n);
                }
                times.push_back(best);
            }
            std::sort(times.begin(), times.end());
            const std::string cvode = fl.method() == sundials::Method::bdf ? "cvode_bdf" : "cvode_adams";
            const std::string method = std::string(fl.near_method()) == "dop853"       ? std::string("dop853")
                                       : std::string(fl.approach_method()) == "dop853" ? "dop853+" + cvode
                                                                                       : cvode;
            rows.push_back({dp, rtol, times[times.size() / 2], phi, std::abs(phi - phi_ref), double(steps) / kSeeds,
                            double(approach_steps) / kSeeds, method});
            std::cerr << fmt::format("  d_p {:g} {} rtol {:g}: {:.3g} us\n", dp, method, rtol, times[times.size() / 2]);
        }
    }
    if (!opt.csv.empty()) {
        std::ofstream out(opt.csv);
        if (!out) throw InputError(fmt::format("bench flight: cannot write --csv file '{}'", opt.csv));
        out << "method,setting,median_time_us,max_error_e,max_error_vc,points\n";  // plot_work_precision.py columns
        for (const Row& r : rows)
            out << fmt::format("{} d_p={:g},rtol={:g},{:.6g},{:.6g},0,41\n", r.method, r.dp, r.rtol, r.median_us, r.phi_error);
    }
    if (opt.json) {
        nlohmann::json j = nlohmann::json::array();
        for (const Row& r : rows)
            j.push_back({{"particle_diameter", r.dp}, {"rtol", r.rtol}, {"median_time_us", r.median_us}, {"phi", r.phi},
                         {"phi_error", r.phi_error}, {"integrator", r.method},
                         {"steps_per_flight", r.steps}, {"approach_steps_per_flight", r.approach_steps}});
        std::cout << j.dump(2) << '\n';
        return 0;
    }
    std::cout << "fiberstick bench flight: Kuwabara cell (solidity 0.05), 20 um fiber, U0 = 1 m/s, rho_p = 1050;\n"
                 "per seed (41 across the cell) the fastest of 5 timings, the median over the seeds (the machine is shared:\n"
                 "load from other jobs only adds time); steps per flight: mean over the seeds, within the bodies' reach\n"
                 "(solver.flight.near: CVODE or DOP853) and on the approach beyond it (DOP853, solver.flight.approach);\n"
                 "integrator: dop853 = DOP853 throughout, dop853+cvode_adams = DOP853 to the reach and CVODE within it;\n"
                 "phi error against CVODE from the inlet at rtol 1e-12.\n\n";
    std::cout << fmt::format("{:>8} {:>8} {:>18} {:>18} {:>12} {:>15} {:>14} {:>12}\n", "d_p", "rtol", "integrator",
                             "median µs/flight", "near steps", "approach steps", "phi", "phi error");
    for (const Row& r : rows)
        std::cout << fmt::format("{:>8.3g} {:>8.0e} {:>18} {:>18.4g} {:>12.1f} {:>15.1f} {:>14.9f} {:>12.2e}\n", r.dp, r.rtol,
                                 r.method, r.median_us, r.steps, r.approach_steps, r.phi, r.phi_error);
    return 0;
}

}  // namespace fiberstick::app
