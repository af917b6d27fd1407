#pragma once
// Oblique impacts in 3-D (contact.md section 4, deposition.md section 3): the normal JKR (or
// Hertz) contact with its dashpot, plus sliding, twisting and rolling resistance, each a
// spring-dashpot-slider switched on by its scene table, with both spins and an external load.
//
// Two descriptions, chosen by the state:
//  - the full contact model (normalised like the normal episode, in the shape variable q with
//    dt/ds = d delta/dq, so rupture at the fold is a simple root), for the impact itself; each
//    spring's stick-slip transitions are located events, not per-step truncations;
//  - after a stick, once the normal oscillation has decayed, a reduced quasi-static model: the
//    overlap sits at its equilibrium under the normal load, the springs are rigid (their
//    deformation ~ nm is neglected) and each resistance is either stuck (a kinematic constraint
//    whose reaction must stay within its limit) or slipping at its limit. It integrates rolling
//    and sliding over the surface at the slow time scale of the load and hands back to the full
//    model when the normal load exceeds the pull-off force (detachment).
#include "core/scene.hpp"
#include "impact/contact_setup.hpp"
#include "impact/external_load.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <optional>
#include <span>

namespace fiberstick::impact {

// The target in the frame of the episode (SI).
struct TargetGeometry {
    TargetKind kind = TargetKind::flat;
    Eigen::Vector3d point = Eigen::Vector3d::Zero();  // flat: on the surface; fiber: on the axis; sphere: centre
    Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // flat: outward unit normal; fiber: unit axis
    double radius = 0.0;  // fiber or sphere radius
};
// Outward unit normal of the target under a particle centred at x.
Eigen::Vector3d outward_normal(const TargetGeometry& target, const Eigen::Vector3d& x);
// Distance from x to the target's surface along the normal (the centre's height above it).
double height_above(const TargetGeometry& target, const Eigen::Vector3d& x);

struct ParticleState {
    Eigen::Vector3d position = Eigen::Vector3d::Zero();  // centre, m
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // m/s
    Eigen::Vector3d spin = Eigen::Vector3d::Zero();      // rad/s
};

// stick: came to rest in static equilibrium within a contact radius a0 of where it landed;
// stick_after_roll / stick_after_slide: came to rest after rolling / sliding further (the larger
// of the two displacements names it); detached: the contact broke after the stick was certain
// (the load pulled it off); moving: still rolling or sliding when post_stick_time ran out.
enum class ObliqueOutcome { rebound, stick, stick_after_roll, stick_after_slide, detached, moving };
inline constexpr int kObliqueOutcomeCount = int(ObliqueOutcome::moving) + 1;  // (for tables by outcome)
const char* to_string(ObliqueOutcome);

// Energies, J. Closes as initial_kinetic + external_work = first_contact + dashpot + rupture +
// stored_in_contact + sliding + rolling + twisting + quasi_static + final_kinetic + residual.
struct ObliqueEnergy {
    double initial_kinetic = 0.0;  // translation and spin
    double first_contact = 0.0;
    double dashpot = 0.0;          // normal dashpot
    double rupture = 0.0;          // JKR hysteresis: work to pull the contact apart
    double stored_in_contact = 0.0;  // normal elastic + surface energy left (stick)
    double sliding = 0.0;          // work against the sliding resistance (slip, dashpot, spring)
    double rolling = 0.0;
    double twisting = 0.0;
    double external_work = 0.0;    // done on the particle by the external load
    double quasi_static = 0.0;     // left out by the reduced model: the decayed oscillation's
                                   // energy at the switch and the normal energy it does not track
    double final_kinetic = 0.0;
    double residual = 0.0;         // the integration's energy error
    double reference = 0.0;        // what the residual is measured against (J)
};

struct ObliqueStats {
    std::int64_t full_steps = 0, full_rejected = 0, reduced_steps = 0, rhs_evals = 0;
    std::int64_t slip_events = 0;     // stick-slip transitions located (all springs, both ways)
    std::int64_t slip_reversals = 0;  // reversals of the slip velocity within a slip (booked on the dense output)
    std::int64_t mode_switches = 0;   // full -> reduced and back
    double full_model_time = 0.0;     // s of physical time in the full model
    double reduced_time = 0.0;        // s in the reduced model
};

struct ObliqueResult {
    ObliqueOutcome outcome = ObliqueOutcome::stick;
    ParticleState touch;               // at first contact (after the first-contact loss)
    ParticleState exit;                // rebound/detached: at rupture; else where it ended
    Eigen::Vector3d normal_at_exit = Eigen::Vector3d::UnitZ();
    double contact_time = 0.0;         // s: touch to rupture, rest or the time limit
    double max_overlap = 0.0;          // m
    // over the whole episode (impact and post-stick motion):
    double slip_distance = 0.0;        // m: path length of gross slip at the contact point
    double roll_angle = 0.0;           // rad: integral of |Omega_r| dt
    double twist_angle = 0.0;          // rad: integral of |Omega_t| dt
    // m: with blockers, an upper bound of the centre's distance from `touch` at every state their
    // gaps were checked at (a body farther than this plus the contact distance changed nothing)
    double max_excursion = 0.0;
    bool stick_certain = false;        // the normal energy fell below the rupture point's
    bool blocked = false;              // the post-stick motion ended against one of the blockers
    bool blocked_in_impact = false;    // ... met already during the impact, before the stick was certain
                                       // (a double collision the single-contact episode cannot describe:
                                       // stopped against both)
    ObliqueEnergy energy;
    ObliqueStats stats;
};

// The integrator of the full 3-D contact model chosen by solver.contact.method: "dop853" for
// dop853 and auto, "dopri5" otherwise (cvode_bdf applies to the normal two-state episode only).
const char* full_model_integrator(const ContactSolverSpec& solver);

// Resolves one contact episode from first touch (`touch`: the particle's centre exactly at
// contact, gap zero) with the external load (nullptr = none). `blockers`: other bodies (the
// fiber, neighbouring deposits) that end a post-stick roll or slide when the particle touches
// them (it then rests against both). Throws NumericalError with the state.
ObliqueResult resolve_oblique_impact(const ContactSetup& setup, const TargetGeometry& target,
                                     const ParticleState& touch, const ExternalLoad* load,
                                     const ContactSolverSpec& solver, std::span<const TargetGeometry> blockers = {});

// A particle resting in its adhesive well (zero-load equilibrium, springs relaxed) on which a
// load acts from now on: resolved by the reduced model (to rest, rolling/sliding, detachment).
ObliqueResult resolve_resting_contact(const ContactSetup& setup, const TargetGeometry& target,
                                      const ParticleState& at_rest, const ExternalLoad* load,
                                      const ContactSolverSpec& solver, std::span<const TargetGeometry> blockers = {});

// What a rebound is measured by, against the approach state: the normal restitution
// v_n,out / v_n,in, the tangential one along the approach's tangent carried to the exit's
// tangent plane, and the rebound angle (degrees from the exit normal). Empty unless a rebound.
struct ReboundMeasures {
    double normal_restitution = 0.0;
    std::optional<double> tangential_restitution, rebound_angle;
};
ReboundMeasures rebound_measures(const ObliqueResult& result, const ParticleState& approach,
                                 const TargetGeometry& target);

// The impact frame of a single-impact scene: surface normal +z at the first contact point,
// tangential approach along +x (a fiber's axis along y, a sphere's centre below the contact).
TargetGeometry impact_frame_target(const Scene& scene);
ParticleState impact_frame_touch(const Scene& scene, double velocity, double angle_degrees);

}  // namespace fiberstick::impact
