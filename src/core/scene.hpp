#pragma once
// The scene: everything a run needs, parsed and validated from a TOML file (SI units throughout).
// Value types only; defaults here are the documented defaults of the scene keys.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace fiberstick {

struct Material {
    double youngs_modulus = 0.0;  // E, Pa
    double poisson_ratio = 0.0;   // nu, in [0, 0.5)
    double surface_energy = 0.0;  // gamma per surface, J/m^2 (work of adhesion w = 2 gamma)
};

struct ParticleSpec {
    double diameter = 0.0;  // m
    double density = 0.0;   // kg/m^3
    Material material;
};

enum class TargetKind { flat, fiber, sphere };

struct TargetSpec {
    TargetKind kind = TargetKind::flat;
    double diameter = 0.0;  // m; fiber or sphere, unused for flat
    Material material;      // defaults to the particle's, key by key
};

enum class NormalModel { jkr, hertz };
enum class RuptureRule { critical_overlap, max_tension };
enum class FiberRadiusRule { cross, geometric, flat };

struct FirstContactLoss {
    enum class Kind { off, snap_on, energy } kind = Kind::off;
    double energy = 0.0;  // in units of F_C * delta_C; used when kind == energy
};

struct DampingSpec {
    // exactly one of the two is set by the parser
    std::optional<double> restitution;  // target e of the adhesion-free (Hertz) limit, (0, 1]
    std::optional<double> alpha;        // dashpot coefficient, >= 0
};

// Tangential pieces (contact.md section 4); each is on when its table is present.
struct SlidingSpec {
    double friction = 0.3;  // mu_f; limit |F_s| <= mu_f |F_ne + 2 F_C|
};
enum class TwistingLimit { two_thirds_radius, hertz_pressure };  // (2/3) a  |  (3 pi / 16) a
struct TwistingSpec {
    TwistingLimit limit = TwistingLimit::two_thirds_radius;  // uses the sliding friction
};
struct RollingSpec {
    double critical_angle = 0.01;  // theta_crit, rad
    double damping = 0.0;          // alpha_R: eta_R = alpha_R sqrt(I k_R R) (dimensionless)
};

struct ContactSpec {
    NormalModel normal = NormalModel::jkr;
    RuptureRule rupture = RuptureRule::critical_overlap;
    FirstContactLoss first_contact_loss;
    FiberRadiusRule fiber_radius_rule = FiberRadiusRule::cross;
    std::optional<DampingSpec> damping;  // absent table = no damping
    std::optional<SlidingSpec> sliding;
    std::optional<TwistingSpec> twisting;
    std::optional<RollingSpec> rolling;
    bool tangential() const { return sliding || twisting || rolling; }
};

// How a contact episode is resolved: always integrated; from the universal impact map (an
// error outside its range); or the map where its certified error is within solver.contact.rtol.
enum class ImpactMode { integrate, map, automatic };

// A constant external force and torque on the particle during and after the contact, in the
// impact frame (surface normal +z at the first contact point, tangential approach along +x).
struct ExternalLoadSpec {
    std::array<double, 3> force{};   // N
    std::array<double, 3> torque{};  // N m
};

struct ImpactSpec {
    double velocity = 1.0;  // approach speed, m/s
    double angle = 0.0;     // degrees between the approach velocity and the surface normal, [0, 90)
    std::array<double, 3> spin{};  // particle spin before contact, rad/s (impact frame)
    ImpactMode mode = ImpactMode::integrate;
    std::optional<ExternalLoadSpec> external;
    // True when the episode needs the 3-D engine (else the two-state normal integration).
    bool oblique() const { return angle != 0.0 || spin != std::array<double, 3>{} || external.has_value(); }
};

// ---- flight (flow.md) ----
struct FiberSpec {
    double diameter = 0.0;  // m
    Material material;      // for the particle-fiber contact; defaults to the particle's, key by key
    double length = 0.0;    // m, periodic segment in z; 0 = default (40 particle diameters)
};

enum class FlowModel { uniform, potential, kuwabara, happel, lamb, grid };
enum class DragLaw { stokes, schiller_naumann };
enum class StokesLength { diameter, radius };

struct FlowSpec {
    FlowModel model = FlowModel::kuwabara;
    double velocity = 1.0;          // U0, m/s
    double solidity = 0.05;         // cell models, (0, 0.5)
    double viscosity = 1.81e-5;     // Pa s
    double gas_density = 1.2;       // kg/m^3
    double mean_free_path = 6.65e-8;  // m
    DragLaw drag = DragLaw::stokes;
    std::optional<std::array<double, 3>> gravity = std::array<double, 3>{0.0, -9.81, 0.0};  // m/s^2; nullopt = off
    std::string file;               // grid only: CSV x,y,ux,uy (path relative to the scene file)
    StokesLength stokes_length = StokesLength::diameter;  // which length the printed St uses
};

// The deposition run (fiberstick run): what a contact does and when a particle is given up.
enum class CaptureRule { contact, touch };  // the contact model decides | every touch captures (rigid stick)
struct DepositSpec {
    CaptureRule capture = CaptureRule::contact;
    std::int64_t max_contacts = 100;  // contacts per particle before it is counted as lost
    // false: every particle meets the bare fiber (clean-fiber efficiencies; particles are
    // independent and run in parallel); true: captured particles become obstacles (the deposit)
    bool accumulate = true;
};

struct InjectionSpec {
    std::int64_t count = 1000;
    std::uint64_t seed = 1;
    std::optional<double> window;   // half-width of the seeding window, m; nullopt = "auto"
    // "auto" windows of accumulating runs widen as collisions approach their edge (a given
    // window stays as given)
    bool widen = true;
    // The widening rule: once a particle collides from |y| > w / widen_trigger, the next ones are
    // seeded in w = widen_margin |y| + 0.05 a_f (widen_margin >= widen_trigger > 1).
    double widen_trigger = 1.15, widen_margin = 1.4;
    // The loading to stop at: the particles the upstream flux carries through the fiber's projected
    // width 2 a_f (a_f sum_k 1 / w_k over the injected particles k; N a_f / w for a fixed window).
    // `count` stays the cap. nullopt: stop at `count`.
    std::optional<double> projected_count;
};

// automatic: dopri5 for the normal two-state episode, dop853 for the full 3-D contact model
// (each the faster at equal error at the default tolerance: fiberstick bench impact, bench oblique).
enum class ContactMethod { automatic, dopri5, dop853, cvode_bdf };

// Tolerances act on the normalised contact variables (contact.md section 5), which are O(1).
struct ContactSolverSpec {
    ContactMethod method = ContactMethod::automatic;
    double rtol = 1e-8;
    double atol = 1e-12;
    std::int64_t max_steps = 200000;  // per contact episode
    // After a stick (3-D engine): the full contact model runs, at relative tolerance
    // post_stick_rtol, until the normal oscillation's energy is below quasi_static_tolerance
    // (in F_C delta_C; the well is ~1.5 deep) or for at most full_model_time (in t*), then the
    // reduced quasi-static description takes over, for at most post_stick_time (s).
    double post_stick_rtol = 1e-6;
    double quasi_static_tolerance = 1e-3;
    double full_model_time = 50.0;
    double post_stick_time = 1e-3;
    // The flow's load during a contact (fiberstick run): the fluid velocity from a first-order
    // expansion of the field about a sample point, sampled again once the particle is farther
    // than this from it (fiber radii; 0: the field is sampled at every evaluation).
    double flow_expansion_radius = 1e-4;
    // The state at a located event of the 3-D full model (a stick-slip switch, the turn, the
    // rupture) under dop853: from a full step of the located length from the step's start (8th
    // order), or from its 7th-order dense output (11 evaluations fewer per event, errors ~5x
    // larger at the same rtol: the same work-precision curve, `fiberstick bench oblique`).
    enum class EventState { full_step, dense_output } event_state = EventState::full_step;
};

// Flight tolerances act on positions scaled by the fiber radius and velocities by U0.
struct FlightSolverSpec {
    double rtol = 1e-8;
    double atol = 1e-10;
    std::int64_t max_steps = 1000000;  // per trajectory
    // CVODE keeps its step size and order while the estimated gain of a change is below this
    // factor (CVodeSetEtaFixedStepBounds; CVODE's own default 1.5). Smooth flights gain from
    // changing sooner: CVODE otherwise stalls at order 4-5 with a step it could double.
    double step_change_threshold = 1.05;
    // The approach, beyond the reach of every body: flown by DOP853 (no root to
    // watch there, and no multistep start-up at order 1 from the inlet), or by CVODE throughout.
    enum class Approach { dop853, cvode } approach = Approach::dop853;
    // Within the bodies' reach, where contacts are watched: CVODE and its root-finding, or
    // DOP853 with the same root functions checked at its steps' ends and located on its dense
    // output (no restart at order 1 after each rebound). Stiff flights (BDF) always use CVODE.
    enum class Near { cvode, dop853 } near = Near::dop853;
};

struct SolverSpec {
    ContactSolverSpec contact;
    FlightSolverSpec flight;
};

struct Scene {
    std::string source;  // file name (or "<string>") for messages
    ParticleSpec particle;
    TargetSpec target;
    ContactSpec contact;
    ImpactSpec impact;
    SolverSpec solver;
    // flight scenes: present when the file has a [fiber] table (the fiber is then the target)
    std::optional<FiberSpec> fiber;
    std::optional<FlowSpec> flow;  // present when the file has a [flow] table
    InjectionSpec injection;
    DepositSpec deposit;
};

// Parses and validates a scene. `overrides` are "key=value" strings (dotted keys, TOML values),
// applied before validation. Throws InputError naming the file, the key, the value and the
// allowed range.
Scene load_scene_file(const std::string& path, const std::vector<std::string>& overrides = {});
Scene load_scene_string(const std::string& toml_text, const std::string& source_name,
                        const std::vector<std::string>& overrides = {});

// Names for output ("jkr", "critical_overlap", ...), the same spelling as in scene files.
const char* to_string(TargetKind);
const char* to_string(NormalModel);
const char* to_string(RuptureRule);
const char* to_string(FiberRadiusRule);
const char* to_string(ContactMethod);
const char* to_string(FlightSolverSpec::Approach);
const char* to_string(FlightSolverSpec::Near);
const char* to_string(FlowModel);
const char* to_string(DragLaw);
const char* to_string(StokesLength);
const char* to_string(ImpactMode);
const char* to_string(TwistingLimit);
const char* to_string(CaptureRule);  // "integrate", "map", "auto"

}  // namespace fiberstick
