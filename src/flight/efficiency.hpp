#pragma once
// Collision efficiency phi (flow.md section 4): the fraction of the upstream flux through the
// fiber's projected width U0 d_f whose particles touch the fiber (interception by the particle
// radius included). Two estimates:
//   limiting-trajectory bisection: phi = (psi_upper - psi_lower) / (U0 d_f), deterministic, to a
//     tolerance on psi;
//   Monte Carlo: flux-weighted seeds (uniform in psi) over a window, with a 95% Wilson interval.
#include "core/scene.hpp"
#include "flight/flow_field.hpp"
#include "flight/trajectory.hpp"

#include <cstdint>
#include <functional>
#include <optional>

namespace fiberstick::flight {

// Counter-based uniform random numbers: the k-th draw of a seed depends only on (seed, k), so
// particle k starts in the same place however particles are spread over threads.
// (SplitMix64 finaliser of seed and counter; Steele, Lea & Flood 2014.)
double counter_uniform(std::uint64_t seed, std::uint64_t k);

// The 95% Wilson score interval (Wilson 1927) of the fraction k/n: value k/n, low, high in [0, 1].
struct FractionInterval {
    double value = 0.0, low = 0.0, high = 0.0;
};
FractionInterval wilson_interval(std::int64_t k, std::int64_t n);

struct LimitingTrajectories {
    bool any_hit = false;
    double psi_upper = 0.0, psi_lower = 0.0;  // m^2/s
    double phi = 0.0;
    int trajectories = 0;
};
// `psi_tolerance` in units of U0 a_f.
LimitingTrajectories limiting_trajectories(TrajectoryIntegrator& flight, const FlowField& flow,
                                           double psi_tolerance = 1e-8);

// The automatic seeding half-width (m of upstream y): 20% wider than the capture width of the
// limiting trajectories plus 0.05 a_f, or 2 (1 + R) a_f when nothing hits. Not clipped to the inlet.
double auto_seeding_window(const LimitingTrajectories& lim, const FlowField& flow, double interception);

struct MonteCarloEfficiency {
    double phi = 0.0, ci_low = 0.0, ci_high = 0.0;
    std::int64_t injected = 0, hits = 0;
    double window = 0.0;  // half-width in psi / U0 (i.e. in m of upstream y)
};
// Seeds `count` particles uniformly in psi over |psi| <= U0 * window on `threads` threads.
MonteCarloEfficiency monte_carlo_efficiency(const FlowField& flow, const ParticleInFlow& particle,
                                            const FlightSolverSpec& solver, std::int64_t count, std::uint64_t seed,
                                            double window, int threads,
                                            const std::function<void(std::int64_t, std::int64_t)>& progress = {});

}  // namespace fiberstick::flight
