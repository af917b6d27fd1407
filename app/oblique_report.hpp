#pragma once
// Output of oblique (3-D) impacts: derived quantities, JSON and a readable summary.
#include "impact/oblique_impact.hpp"

#include <nlohmann/json.hpp>

#include <optional>
#include <string>

namespace fiberstick::app {

// Quantities users compare with experiments, derived from a result and its approach state.
struct ObliqueSummary {
    double angle = 0.0;                 // degrees, approach velocity to the surface normal
    double approach_speed = 0.0;        // m/s
    double normal_restitution = 0.0;    // v_n,out / v_n,in (rebound; 0 otherwise)
    std::optional<double> tangential_restitution;  // v_t,out / v_t,in along the approach's tangent (rebound)
    std::optional<double> rebound_angle;           // degrees from the exit normal (rebound)
};
ObliqueSummary summarise(const impact::ObliqueResult& r, const impact::ParticleState& approach,
                         const impact::TargetGeometry& target, double angle_degrees);

nlohmann::json to_json(const impact::ObliqueResult& r, const ObliqueSummary& s, const impact::ContactSetup& setup,
                       const ContactSolverSpec& solver);
std::string readable(const impact::ObliqueResult& r, const ObliqueSummary& s, const impact::ContactSetup& setup,
                     const ContactSolverSpec& solver);

}  // namespace fiberstick::app
