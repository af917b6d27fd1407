#pragma once
// The deposition run (deposition.md): particles arrive one at a time (dilute aerosol), each
// flight -> contact with the fiber or a deposit -> 3-D impact episode with the flow's load ->
// rebound and fly on, or stick -> post-stick motion -> at rest as a deposit (or detached and
// flying on, or leaving). Deposits at rest are held fixed when later particles hit them; a hit
// whose impulse would give the hit deposit more kinetic energy than its adhesive binding energy
// (1.542585 F_C delta_C, zero load to rupture) is counted as `dislodging`, not applied; only the
// impulse's part that pulls the deposit away from its holder counts (pulls_off_holder).
//
// Determinism: particle k's seed depends on (seed, k) only, and the run has the semantics of
// the sequential one for any number of threads: histories are flown ahead of their turn, each
// against the deposit as committed when it starts, and committed in order; one that a deposit
// committed since could have changed (a query returned it and a flight step came within the
// obstacles' root function's reach of it, or it moved an extent the history read) is flown
// again first. So outputs are bit-identical for any thread count. With deposit.accumulate =
// false every particle meets the bare fiber (clean-fiber efficiencies): particles are independent.
#include "core/scene.hpp"
#include "deposit/deposit.hpp"
#include "flight/trajectory.hpp"
#include "impact/oblique_impact.hpp"

#include <Eigen/Core>

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace fiberstick::deposit {

// Every injected particle ends in exactly one of these.
enum class Fate {
    captured,   // at rest on the fiber or a deposit (or still rolling at post_stick_time: see moving_at_time_limit)
    rebounded,  // touched, bounced, and left the domain
    detached,   // stuck, was pulled off by the flow, and left the domain
    exited,     // never touched anything
    lost,       // gave up: deposit.max_contacts contacts or the flight's time limit
};
const char* to_string(Fate);

struct ImpactEvent {
    std::int64_t particle = 0;
    int contact = 0;                 // 1-based contact number of this particle
    bool on_deposit = false;
    std::int64_t target_id = -1;     // -1: the fiber; else the deposit's id
    double position_angle = 0.0;     // rad from the upstream stagnation line, of the touch point's centre
    Eigen::Vector3d position = Eigen::Vector3d::Zero();  // centre at touch, m
    double normal_speed = 0.0, tangential_speed = 0.0;   // m/s at touch
    impact::ObliqueOutcome outcome = impact::ObliqueOutcome::rebound;
    double restitution = 0.0;                 // normal (rebound)
    double tangential_restitution = 0.0;      // NaN when undefined
    impact::ObliqueEnergy energy;
    bool dislodging = false;
    bool double_contact = false;              // stopped against a second body met during the impact
    bool capture_on_touch = false;            // deposit.capture = "touch": not resolved
};

struct ParticleEnd {
    Fate fate = Fate::exited;
    int contacts = 0;
    std::int64_t deposit_id = -1;   // captured: its id in the deposit
    bool moving_at_time_limit = false;
    double injection_y = 0.0;       // its upstream y at injection (psi / U0), m
    double injection_z = 0.0;       // and z along the fiber, m
    double window = 0.0;            // the seeding half-width it was injected in, m
};

struct RunCounts {
    std::int64_t injected = 0, collided = 0, captured = 0, captured_on_fiber = 0, captured_on_deposit = 0;
    // captured at their first contact (no rebound before): the sticking of first impacts alone
    std::int64_t captured_first_contact = 0;
    std::int64_t rebounded = 0, detached = 0, exited = 0, lost = 0;
    std::int64_t impacts = 0, dislodging_hits = 0, moving_at_time_limit = 0;
    // impacts that met a second body (a neighbouring deposit or the fiber) before their stick was
    // certain: stopped against both (ObliqueResult::blocked_in_impact)
    std::int64_t double_contacts = 0;
    // contacts the flight found past the touching distance, moved back onto it (count, largest move, m)
    std::int64_t corrected_contacts = 0;
    double max_contact_correction = 0.0;
};

struct Interval {
    double value = 0.0, low = 0.0, high = 0.0;  // 95% Wilson interval (Wilson 1927)
};

// The impact engine's work on one kind of impact (by target and outcome), summed over the run:
// where the impacts' time goes (`fiberstick bench run`, summary.json "timings").
struct ImpactWork {
    std::int64_t impacts = 0;
    std::int64_t full_steps = 0, full_rejected = 0;  // accepted and rejected steps of the full 3-D model
    std::int64_t reduced_steps = 0;                  // of the quasi-static post-stick model
    std::int64_t rhs_evals = 0;                      // right-hand sides of both
    std::int64_t slip_events = 0;                    // stick-slip switches located
    double seconds = 0.0;                            // CPU
    ImpactWork& operator+=(const ImpactWork& o) {
        impacts += o.impacts, full_steps += o.full_steps, full_rejected += o.full_rejected;
        reduced_steps += o.reduced_steps, rhs_evals += o.rhs_evals, slip_events += o.slip_events;
        seconds += o.seconds;
        return *this;
    }
};
// [0: on the fiber, 1: on a deposit][impact::ObliqueOutcome]
using ImpactWorkTable = std::array<std::array<ImpactWork, impact::kObliqueOutcomeCount>, 2>;

struct RunTimings {
    // seconds of CPU of the committed histories, summed over threads (flight includes
    // deposit_queries; deposit = committing), and wall time of the run (total)
    double flight = 0.0, impact = 0.0, deposit = 0.0, total = 0.0;
    double deposit_queries = 0.0;
    std::int64_t recomputed = 0;   // speculative histories flown again (stale when their turn came)
    std::int64_t full_model_steps = 0, reduced_model_steps = 0;  // of the impact engine, over all impacts (impact_work's sums)
    std::int64_t flights = 0, flight_steps = 0;  // flight segments (inlet or rebound to contact or exit), steps within reach
    std::int64_t flight_approach_steps = 0;      // DOP853 steps of the approaches beyond the bodies' reach
    ImpactWorkTable impact_work{};               // the impacts' work by target and outcome
};

// The auto window after a history that needs it to reach |y| = reach (m): `current` while
// reach * trigger <= current, else margin * reach + room (room 0.05 a_f), at most `limit` (the
// inlet's half-width) (scene injection.widen_trigger, widen_margin).
double widened_window(double current, double reach, double trigger, double margin, double room, double limit);

struct RunResult {
    RunCounts counts;
    Interval phi, h, eta;                 // collision efficiency, sticking probability, eta = phi h
    Interval h_first_contact;             // captured at the first contact / collided (h counts later contacts too)
    // Seeding half-width (upstream y), m: the harmonic mean of the particles' windows, so that
    // phi = collided / injected x window / a_f (each particle stands for a time 1 / window).
    double window = 0.0;
    // The auto window widens (scene injection.widen) as captures approach its edge: it starts at
    // window_initial, ends at window_final, and widens from particle `from_particle` on.
    double window_initial = 0.0, window_final = 0.0;
    bool window_widens = false;  // an auto window of an accumulating run with injection.widen
    double window_room = 0.0;    // the room the widening adds to margin |y|: 0.05 a_f, m
    struct WindowChange {
        std::int64_t from_particle;
        double window;  // m
    };
    std::vector<WindowChange> window_changes;
    // The largest |y| at injection of a particle that collided, over its own window (1: the edge).
    double collision_reach = 0.0;
    // The loading: the particles the upstream flux carried through the fiber's projected width
    // (a_f sum_k 1 / w_k), and whether the run stopped on reaching injection.projected_count.
    double projected_count = 0.0;
    bool loading_reached = false;
    // Auto window only: the bare fiber's capture half-width max |psi| / U0 from its limiting
    // trajectories (m of upstream y); the window adds 20 % and 0.05 a_f (room for the deposit's
    // growth), which dominate for small particles. -1: the window was given, or nothing hits.
    double bare_capture_halfwidth = -1.0;
    // Accumulating runs: the largest stream function |psi| + |u| 2 r_p from which a particle
    // following the streamlines can touch a deposit, over U0 times the window then in use (> 1: the
    // deposit has outgrown the window), and the first particle whose deposit took it above 1 (-1:
    // never). Inertial particles cross streamlines towards the fiber, so this is a lower bound of
    // the window the deposit needs; collision_reach measures it.
    double window_coverage = 0.0;
    std::int64_t window_exceeded_at = -1;
    double adhesion_parameter = 0.0;      // Ad = gamma / (rho_p U0^2 r_p)
    flight::ParticleInFlow particle;
    std::unique_ptr<Deposit> deposit;
    std::vector<ImpactEvent> impacts;
    std::vector<ParticleEnd> particles;
    RunTimings timings;
    bool interrupted = false;             // stopped early: counts cover the particles finished
    std::string failure;                  // non-empty: a numerical failure stopped the run (particle, state)
    bool inlet_reached = false;           // the run stopped because the deposit grew out to the inlet
    std::string flight_method;            // "cvode_adams" | "cvode_bdf"
    std::string flight_approach;          // "dop853" | "cvode" (solver.flight.approach; cvode for stiff flights)
    std::string flight_near;              // "dop853" | "cvode" within the bodies' reach (solver.flight.near; likewise)
};

// Whether an impulse (N s) on a held deposit of this mass would pull it off its holder: the part
// along the holder's outward normal at the deposit (unit vector; the rest presses the deposit on,
// or rolls it round, its holder) carries more kinetic energy than the bond's binding energy (J).
bool pulls_off_holder(const Eigen::Vector3d& impulse, const Eigen::Vector3d& out_of_holder, double mass,
                      double binding_energy);

// The adhesion parameter's definition, printed with every run (deposition.md section 2).
const char* adhesion_parameter_definition();

struct RunControl {
    int threads = 1;
    // called from the committing thread with (particles done, total)
    std::function<void(std::int64_t, std::int64_t)> progress;
    const std::atomic<bool>* stop = nullptr;  // set (e.g. by SIGINT) to stop after the histories in flight
};

// Throws InputError for scenes without [fiber]/[flow], NumericalError with the particle and state.
RunResult run_deposition(const Scene& scene, const RunControl& control = {});

}  // namespace fiberstick::deposit
