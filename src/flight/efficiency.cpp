#include "flight/efficiency.hpp"

#include "core/errors.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <thread>
#include <vector>

namespace fiberstick::flight {

double counter_uniform(std::uint64_t seed, std::uint64_t k) {
    std::uint64_t z = seed * 0x9e3779b97f4a7c15ull + (k + 1) * 0xbf58476d1ce4e5b9ull;
    for (int round = 0; round < 2; ++round) {
        z ^= z >> 30;
        z *= 0xbf58476d1ce4e5b9ull;
        z ^= z >> 27;
        z *= 0x94d049bb133111ebull;
        z ^= z >> 31;
    }
    return double(z >> 11) * 0x1.0p-53;  // [0, 1)
}

LimitingTrajectories limiting_trajectories(TrajectoryIntegrator& flight, const FlowField& flow, double tol) {
    LimitingTrajectories out;
    const double U = flow.velocity(), a = flow.fiber_radius();
    const double psi_max = U * flow.inlet().y_max * (1.0 - 1e-9);
    auto hits = [&](double psi) {
        ++out.trajectories;
        return flight.fly(inlet_state(flow, psi)).end == FlightEnd::fiber_contact;
    };
    // a seed that hits: the symmetry line first, then a scan (gravity can shift the window)
    std::optional<double> hit;
    if (hits(0.0)) hit = 0.0;
    for (int k = 1; !hit && k <= 64; ++k)
        for (double sign : {1.0, -1.0}) {
            const double psi = sign * psi_max * k / 65.0;
            if (!hit && hits(psi)) hit = psi;
        }
    if (!hit) return out;  // nothing reaches the fiber: phi = 0
    out.any_hit = true;
    auto edge = [&](double inside, double outside) {
        if (hits(outside))
            throw InputError(fmt::format(
                "efficiency: particles at the edge of the seeding domain (psi = {:.6g} U0 a_f) still hit the fiber: "
                "the domain is too small for this particle (flow.solidity or the field's extent)", outside / (U * a)));
        while (std::abs(outside - inside) > tol * U * a) {
            const double mid = 0.5 * (inside + outside);
            (hits(mid) ? inside : outside) = mid;
        }
        return 0.5 * (inside + outside);
    };
    out.psi_upper = edge(*hit, psi_max);
    out.psi_lower = edge(*hit, -psi_max);
    out.phi = (out.psi_upper - out.psi_lower) / (U * 2.0 * a);
    return out;
}

MonteCarloEfficiency monte_carlo_efficiency(const FlowField& flow, const ParticleInFlow& particle,
                                            const FlightSolverSpec& solver, std::int64_t count, std::uint64_t seed,
                                            double window, int threads,
                                            const std::function<void(std::int64_t, std::int64_t)>& progress) {
    if (count < 1) throw InputError("efficiency: injection.count must be >= 1");
    const double U = flow.velocity(), a = flow.fiber_radius();
    const double w = std::min(window, flow.inlet().y_max * (1.0 - 1e-9));
    threads = std::max(1, threads);
    std::vector<std::int64_t> hits(threads, 0);
    std::vector<std::exception_ptr> errors(threads);
    std::atomic<std::int64_t> done{0};
    std::mutex progress_mutex;
    auto work = [&](int t) {
        try {
            TrajectoryIntegrator flight(flow, particle, solver);
            for (std::int64_t k = t; k < count; k += threads) {  // static interleaving; draws depend on k only
                const double psi = U * w * (2.0 * counter_uniform(seed, std::uint64_t(k)) - 1.0);
                hits[t] += flight.fly(inlet_state(flow, psi)).end == FlightEnd::fiber_contact;
                const std::int64_t d = ++done;
                if (progress && (d % 1000 == 0 || d == count)) {
                    std::lock_guard lock(progress_mutex);
                    progress(d, count);
                }
            }
        } catch (...) {
            errors[t] = std::current_exception();
        }
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
    work(0);
    for (auto& th : pool) th.join();
    for (auto& e : errors)
        if (e) std::rethrow_exception(e);
    MonteCarloEfficiency out;
    out.injected = count;
    for (auto h : hits) out.hits += h;
    out.window = w;
    const double scale = 2.0 * w / (2.0 * a);  // seeded flux / (U0 d_f)
    const FractionInterval f = wilson_interval(out.hits, count);
    out.phi = f.value * scale;
    out.ci_low = f.low * scale;
    out.ci_high = f.high * scale;
    (void)U;
    return out;
}

FractionInterval wilson_interval(std::int64_t k, std::int64_t n) {
    FractionInterval out;
    if (n <= 0) return out;
    const double nn = double(n), p = double(k) / nn, z = 1.959963984540054;
    // Wilson score interval (Wilson 1927)
    const double centre = (p + z * z / (2 * nn)) / (1 + z * z / nn);
    const double half = z * std::sqrt(p * (1 - p) / nn + z * z / (4 * nn * nn)) / (1 + z * z / nn);
    out.value = p;
    out.low = std::max(0.0, centre - half);
    out.high = std::min(1.0, centre + half);
    return out;
}

double auto_seeding_window(const LimitingTrajectories& lim, const FlowField& flow, double interception) {
    const double U = flow.velocity(), a = flow.fiber_radius();
    if (!lim.any_hit) return 2.0 * (1.0 + interception) * a;
    return 1.2 * std::max(std::abs(lim.psi_upper), std::abs(lim.psi_lower)) / U + 0.05 * a;
}

}  // namespace fiberstick::flight
