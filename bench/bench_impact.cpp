// Time per normal impact against the error of e, for the contact integrators at several
// tolerances. Undamped JKR: error against the exact e = sqrt(1 - (v_c/v)^2); damped: against a
// reference at rtol 1e-13. Counters: us_per_impact (also in the time column), err_e (max
// absolute error of e over the speed set), steps (mean).
//   build/release/bench/bench_impact [--benchmark_filter=...]
#include "impact/contact_laws.hpp"
#include "impact/single_impact.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <vector>

using namespace fiberstick;
using namespace fiberstick::impact;

namespace {

// speeds v/v_c: just above v_c, moderate, fast
const std::vector<double> kRatios = {1.01, 1.1, 1.5, 3.0, 10.0, 100.0};

void run_bench(benchmark::State& state, ContactMethod method, double alpha) {
    const double rtol = std::pow(10.0, -double(state.range(0)));
    ContactSolverSpec sol;
    sol.method = method;
    sol.rtol = rtol;
    sol.atol = rtol * 1e-4;
    ContactSolverSpec ref_sol;
    ref_sol.method = ContactMethod::dopri5;
    ref_sol.rtol = 1e-13;
    ref_sol.atol = 1e-17;
    const double vc0 = std::sqrt(2.0 * (jkr::curve_energy(jkr::x_fold) - jkr::curve_energy(jkr::x_first_touch)));
    std::vector<NormalProblem> problems;
    std::vector<double> exact;
    double max_err = 0.0, steps = 0.0;
    for (double r : kRatios) {
        // damped: scale the speeds by the undamped v_c (all still above the damped v_c)
        const NormalProblem p = jkr_problem(RuptureRule::critical_overlap, alpha, r * vc0 * (alpha > 0 ? 1.6 : 1.0));
        problems.push_back(p);
        exact.push_back(alpha == 0.0 ? std::sqrt(1.0 - 1.0 / (r * r))
                                     : integrate_normal_episode(p, ref_sol).exit_speed / p.approach_speed);
        const NormalEpisode e = integrate_normal_episode(p, sol);
        max_err = std::max(max_err, std::abs(e.exit_speed / p.approach_speed - exact.back()));
        steps += double(e.stats.steps) / kRatios.size();
    }
    std::size_t i = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(integrate_normal_episode(problems[i], sol));
        i = (i + 1) % problems.size();
    }
    state.counters["err_e"] = max_err;
    state.counters["steps"] = steps;
    state.counters["us_per_impact"] = benchmark::Counter(double(state.iterations()) * 1e-6,
                                                          benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_Dopri5_Undamped(benchmark::State& s) { run_bench(s, ContactMethod::dopri5, 0.0); }
void BM_Dopri5_Damped(benchmark::State& s) { run_bench(s, ContactMethod::dopri5, 0.3); }
void BM_Dop853_Undamped(benchmark::State& s) { run_bench(s, ContactMethod::dop853, 0.0); }
void BM_Dop853_Damped(benchmark::State& s) { run_bench(s, ContactMethod::dop853, 0.3); }
void BM_CvodeBdf_Undamped(benchmark::State& s) { run_bench(s, ContactMethod::cvode_bdf, 0.0); }
void BM_CvodeBdf_Damped(benchmark::State& s) { run_bench(s, ContactMethod::cvode_bdf, 0.3); }

}  // namespace

BENCHMARK(BM_Dopri5_Undamped)->DenseRange(6, 12, 1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Dopri5_Damped)->DenseRange(6, 12, 2)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Dop853_Undamped)->DenseRange(6, 12, 2)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Dop853_Damped)->DenseRange(6, 12, 2)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CvodeBdf_Undamped)->DenseRange(6, 10, 2)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CvodeBdf_Damped)->DenseRange(6, 10, 2)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
