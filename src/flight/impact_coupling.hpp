#pragma once
// Flight and impact together: at each contact the flight hands its state to the single-impact
// engine (src/impact); a rebound comes back as a new flight from the exit state, a stick ends it.
//
// Approximations until the oblique-impact engine lands: the impact is resolved along the contact
// normal only (frictionless: the tangential velocity passes unchanged, no spin), and the flow's
// drag during the contact is neglected (its impulse is ~ t_c / tau_p ~ 1e-4 of the momentum).
#include "flight/trajectory.hpp"
#include "impact/single_impact.hpp"

#include <optional>

namespace fiberstick::flight {

// stuck_on_*: the last impact stuck, or the flow held the particle against the surface (a contact
// with no normal speed left; without a tangential model it cannot slide).
enum class Fate { stuck_on_fiber, stuck_on_deposit, left, time_limit, bounce_limit };
const char* to_string(Fate);

struct FlightWithImpacts {
    Fate fate = Fate::left;
    int contacts = 0;                 // impacts resolved
    FlightState final;                // where the particle ended (at rest in contact, or leaving)
    std::optional<impact::ImpactResult> first_impact, last_impact;
    long flight_steps = 0;
};

struct ImpactCoupling {
    const impact::ContactSetup* fiber = nullptr;    // particle-fiber contact
    const impact::ContactSetup* deposit = nullptr;  // particle-deposit contact; nullptr: a hit deposit holds the particle
    ContactSolverSpec solver;
    ImpactMode mode = ImpactMode::integrate;
    impact::MapStore* maps = nullptr;
    int max_contacts = 100;
};

FlightWithImpacts fly_with_impacts(TrajectoryIntegrator& flight, const FlightState& start, const ImpactCoupling& coupling);

}  // namespace fiberstick::flight
