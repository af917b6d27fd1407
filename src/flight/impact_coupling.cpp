#include "flight/impact_coupling.hpp"

namespace fiberstick::flight {

const char* to_string(Fate f) {
    switch (f) {
        case Fate::stuck_on_fiber: return "stuck_on_fiber";
        case Fate::stuck_on_deposit: return "stuck_on_deposit";
        case Fate::left: return "left";
        case Fate::time_limit: return "time_limit";
        case Fate::bounce_limit: return "bounce_limit";
    }
    return "?";
}

FlightWithImpacts fly_with_impacts(TrajectoryIntegrator& flight, const FlightState& start, const ImpactCoupling& c) {
    FlightWithImpacts out;
    FlightState s = start;
    for (;;) {
        const FlightResult r = flight.fly(s);
        out.flight_steps += r.steps;
        out.final = r.state;
        if (r.end == FlightEnd::outlet) return out.fate = Fate::left, out;
        if (r.end == FlightEnd::time_limit) return out.fate = Fate::time_limit, out;
        const bool on_fiber = r.end == FlightEnd::fiber_contact;
        const impact::ContactSetup* setup = on_fiber ? c.fiber : c.deposit;
        if (!setup) return out.fate = on_fiber ? Fate::stuck_on_fiber : Fate::stuck_on_deposit, out;
        if (out.contacts >= c.max_contacts) return out.fate = Fate::bounce_limit, out;
        ++out.contacts;
        // the normal impact: approach speed along the contact normal
        const double vn = std::max(r.normal_speed, 0.0);
        if (vn <= 0.0) return out.fate = on_fiber ? Fate::stuck_on_fiber : Fate::stuck_on_deposit, out;
        const impact::ImpactResult imp = impact::resolve_normal_impact(*setup, vn, c.solver, c.mode, c.maps);
        if (!out.first_impact) out.first_impact = imp;
        out.last_impact = imp;
        if (imp.outcome == impact::Outcome::stick)
            return out.fate = on_fiber ? Fate::stuck_on_fiber : Fate::stuck_on_deposit, out;
        // rebound: tangential velocity unchanged (frictionless), normal reversed with e
        s = r.state;
        const Eigen::Vector3d vt = s.velocity + vn * r.normal;
        s.velocity = vt + imp.exit_velocity * r.normal;
    }
}

}  // namespace fiberstick::flight
