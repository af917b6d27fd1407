#pragma once
// The scene: everything a run needs, parsed and validated from a TOML file (SI units throughout).
// Value types only; defaults here are the documented defaults of the scene keys.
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

struct ContactSpec {
    NormalModel normal = NormalModel::jkr;
    RuptureRule rupture = RuptureRule::critical_overlap;
    FirstContactLoss first_contact_loss;
    FiberRadiusRule fiber_radius_rule = FiberRadiusRule::cross;
    std::optional<DampingSpec> damping;  // absent table = no damping
};

// How a contact episode is resolved: always integrated; from the universal impact map (an
// error outside its range); or the map where its certified error is within solver.contact.rtol.
enum class ImpactMode { integrate, map, automatic };

struct ImpactSpec {
    double velocity = 1.0;  // approach speed, m/s
    ImpactMode mode = ImpactMode::integrate;
};

enum class ContactMethod { dopri5, cvode_bdf };

// Tolerances act on the normalised contact variables (contact.md section 5), which are O(1).
struct ContactSolverSpec {
    ContactMethod method = ContactMethod::dopri5;
    double rtol = 1e-8;
    double atol = 1e-12;
    std::int64_t max_steps = 200000;  // per contact episode
};

struct SolverSpec {
    ContactSolverSpec contact;
};

struct Scene {
    std::string source;  // file name (or "<string>") for messages
    ParticleSpec particle;
    TargetSpec target;
    ContactSpec contact;
    ImpactSpec impact;
    SolverSpec solver;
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
const char* to_string(ImpactMode);  // "integrate", "map", "auto"

}  // namespace fiberstick
