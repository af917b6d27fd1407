#pragma once
// A normal single impact in SI units: builds the normalised problem from the contact setup,
// integrates the episode and converts the result back.
#include "core/scene.hpp"
#include "impact/contact_setup.hpp"
#include "impact/normal_episode.hpp"

#include <optional>
#include <string>
#include <vector>

namespace fiberstick::impact {

// Units of the normalised problem (contact.md section 5): Chokshi units for JKR, impact units
// (set by the approach speed) for Hertz.
struct ProblemUnits {
    double length, time, velocity, energy;
};

class MapStore;

enum class ImpactPath { integrate, map };
const char* to_string(ImpactPath);

// The error of a result: certified by the map's off-grid checks (map path), or estimated a
// posteriori from the energy residual (integrate path: restitution only).
struct ErrorBound {
    bool certified = false;
    double restitution = 0.0;                 // absolute, on e
    std::optional<double> contact_time;       // relative
    std::optional<double> max_overlap;        // relative
    bool exact_restitution = false;           // a closed form produced e
};

struct ImpactResult {
    Outcome outcome = Outcome::stick;
    StickReason stick_reason = StickReason::none;
    double approach_velocity = 0.0;  // m/s
    double exit_velocity = 0.0;      // m/s, normal separation speed (0 for stick)
    double restitution = 0.0;        // v_out / v_in (0 for stick)
    double contact_time = 0.0;       // s (stick: until the stick was certain)
    double max_overlap = 0.0;        // m
    EnergyLedger energy;             // J
    NormalEpisode normalised;        // the episode in its own units, with solver statistics
    ProblemUnits units{};
    ImpactPath path = ImpactPath::integrate;
    ErrorBound error;
};

NormalProblem make_normal_problem(const ContactSetup& setup, double velocity, ProblemUnits* units = nullptr);

// Integrates the episode.
ImpactResult resolve_normal_impact(const ContactSetup& setup, double velocity, const ContactSolverSpec& solver);
// By mode: integrate; map (InputError outside the map's range); automatic (the map where all of
// its certified errors are within solver.rtol, else integrate). `maps` is needed unless integrate.
ImpactResult resolve_normal_impact(const ContactSetup& setup, double velocity, const ContactSolverSpec& solver,
                                   ImpactMode mode, MapStore* maps);

// Model pieces and choices in use, each with its literature source (printed with every result).
struct ModelReference {
    std::string piece;      // "normal", "rupture", ...
    std::string choice;     // "jkr", "critical_overlap", ...
    std::string reference;  // citation, one line
};
std::vector<ModelReference> describe_models(const ContactSetup& setup, const ContactSolverSpec& solver,
                                            ImpactMode mode = ImpactMode::integrate);

// The critical sticking velocity v_c (m/s): impacts slower than v_c stick. Found by bracketed
// root-finding (TOMS 748) on the episode's energy margin, which is smooth across v_c.
struct CriticalVelocity {
    double velocity = 0.0;       // m/s
    double normalised = 0.0;     // v_c / v*
    double undamped_closed_form = 0.0;  // m/s, exact when alpha = 0 (contact.md section 5)
    double relative_tolerance = 0.0;
    int episodes = 0;            // contact episodes integrated
};
CriticalVelocity critical_velocity(const ContactSetup& setup, const ContactSolverSpec& solver,
                                   double relative_tolerance = 1e-8);

}  // namespace fiberstick::impact
