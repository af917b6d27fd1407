// Scene-file parser: TOML -> Scene, with overrides, unknown-key detection and range checks.
//
// Pipeline: parse the TOML text -> apply "--set key=value" overrides -> reject unknown tables/keys
// (schema below) -> read and validate every value into a Scene.
//
// Message formats (each prefixed by "<where>: ", where = Scene::source, or "--set" for a value that
// came from an override):
//   <key> = <value> is out of range: allowed <interval>
//   <key> = <value> has the wrong type (<toml type>): expected <what>
//   <key> = "<text>" is not an allowed value: allowed "a", "b"[; did you mean "a"?]
//   <key> is missing: <why>, allowed <interval>
//   <key> = <value> is not a known key[; did you mean '<name>'?]. Allowed in [<table>]: <names>
//   [<table>] is not a known table[; did you mean '<name>'?]. Allowed at the top level: <names>
//   flow.gravity = <value> has <n> elements: expected <what>      (and flow.gravity[<i>] = ...)
//   flow.file = "<path>" does not exist (looked for "<resolved path>"): expected <what>
// Syntax errors: "<source>:<line>:<column>: TOML syntax error: <description>".
//
// To add a key: list it in kKeys (or its table in kTables) and read it in build_scene().
#include "core/scene.hpp"

#include <algorithm>
#include <cerrno>
#include <filesystem>
#include <fstream>
#include <limits>
#include <span>
#include <sstream>
#include <string_view>
#include <system_error>
#include <utility>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "core/errors.hpp"

namespace fiberstick {
namespace {

using namespace std::string_view_literals;

// ---------------------------------------------------------------------------------------------
// Schema: every table and every key a scene may contain, by full dotted name. The children of a
// table are derived from these lists; they drive unknown-key detection and suggestions.

constexpr std::string_view kTables[] = {
    "particle", "target", "contact", "contact.damping", "contact.sliding", "contact.twisting",
    "contact.rolling", "impact", "impact.external", "solver", "solver.contact",
    "fiber",    "flow",   "injection", "solver.flight", "deposit",
};

constexpr std::string_view kKeys[] = {
    "particle.diameter",
    "particle.density",
    "particle.youngs_modulus",
    "particle.poisson_ratio",
    "particle.surface_energy",
    "target.kind",
    "target.diameter",
    "target.youngs_modulus",
    "target.poisson_ratio",
    "target.surface_energy",
    "contact.normal",
    "contact.rupture",
    "contact.first_contact_loss",
    "contact.fiber_radius_rule",
    "contact.damping.restitution",
    "contact.damping.alpha",
    "contact.sliding.friction",
    "contact.twisting.limit",
    "contact.rolling.critical_angle",
    "contact.rolling.damping",
    "impact.velocity",
    "impact.angle",
    "impact.spin",
    "impact.mode",
    "impact.external.force",
    "impact.external.torque",
    "solver.contact.post_stick_rtol",
    "solver.contact.quasi_static_tolerance",
    "solver.contact.full_model_time",
    "solver.contact.post_stick_time",
    "solver.contact.flow_expansion_radius",
    "solver.contact.method",
    "solver.contact.event_state",
    "solver.contact.rtol",
    "solver.contact.atol",
    "solver.contact.max_steps",
    "fiber.diameter",
    "fiber.youngs_modulus",
    "fiber.poisson_ratio",
    "fiber.surface_energy",
    "fiber.length",
    "flow.model",
    "flow.velocity",
    "flow.solidity",
    "flow.viscosity",
    "flow.gas_density",
    "flow.mean_free_path",
    "flow.drag",
    "flow.gravity",
    "flow.file",
    "flow.stokes_length",
    "deposit.capture",
    "deposit.max_contacts",
    "deposit.accumulate",
    "injection.count",
    "injection.seed",
    "injection.window",
    "injection.widen",
    "injection.widen_trigger",
    "injection.widen_margin",
    "injection.projected_count",
    "solver.flight.rtol",
    "solver.flight.atol",
    "solver.flight.max_steps",
    "solver.flight.step_change_threshold",
    "solver.flight.approach",
    "solver.flight.near",
};

// Enumerated string values; the same tables give to_string().
template <class E>
struct Choice {
    std::string_view name;  // points at a string literal, so name.data() is NUL-terminated
    E value;
};

constexpr Choice<TargetKind> kTargetKinds[] = {
    {"flat", TargetKind::flat}, {"fiber", TargetKind::fiber}, {"sphere", TargetKind::sphere}};
constexpr Choice<NormalModel> kNormalModels[] = {{"jkr", NormalModel::jkr},
                                                 {"hertz", NormalModel::hertz}};
constexpr Choice<RuptureRule> kRuptureRules[] = {
    {"critical_overlap", RuptureRule::critical_overlap}, {"max_tension", RuptureRule::max_tension}};
constexpr Choice<FiberRadiusRule> kFiberRadiusRules[] = {{"cross", FiberRadiusRule::cross},
                                                         {"geometric", FiberRadiusRule::geometric},
                                                         {"flat", FiberRadiusRule::flat}};
constexpr Choice<ContactMethod> kContactMethods[] = {{"auto", ContactMethod::automatic},
                                                     {"dopri5", ContactMethod::dopri5},
                                                     {"dop853", ContactMethod::dop853},
                                                     {"cvode_bdf", ContactMethod::cvode_bdf}};
constexpr Choice<FlightSolverSpec::Approach> kFlightApproaches[] = {{"dop853", FlightSolverSpec::Approach::dop853},
                                                                  {"cvode", FlightSolverSpec::Approach::cvode}};
constexpr Choice<ContactSolverSpec::EventState> kEventStates[] = {
    {"dense_output", ContactSolverSpec::EventState::dense_output},
    {"full_step", ContactSolverSpec::EventState::full_step}};
constexpr Choice<FlightSolverSpec::Near> kFlightNear[] = {{"cvode", FlightSolverSpec::Near::cvode},
                                                          {"dop853", FlightSolverSpec::Near::dop853}};
constexpr Choice<ImpactMode> kImpactModes[] = {
    {"integrate", ImpactMode::integrate}, {"map", ImpactMode::map}, {"auto", ImpactMode::automatic}};
constexpr Choice<FirstContactLoss::Kind> kLossKinds[] = {
    {"off", FirstContactLoss::Kind::off}, {"snap_on", FirstContactLoss::Kind::snap_on}};
constexpr Choice<TwistingLimit> kTwistingLimits[] = {
    {"two_thirds_radius", TwistingLimit::two_thirds_radius}, {"hertz_pressure", TwistingLimit::hertz_pressure}};
constexpr Choice<CaptureRule> kCaptureRules[] = {{"contact", CaptureRule::contact}, {"touch", CaptureRule::touch}};
constexpr Choice<FlowModel> kFlowModels[] = {
    {"uniform", FlowModel::uniform}, {"potential", FlowModel::potential},
    {"kuwabara", FlowModel::kuwabara}, {"happel", FlowModel::happel},
    {"lamb", FlowModel::lamb},       {"grid", FlowModel::grid}};
constexpr Choice<DragLaw> kDragLaws[] = {{"stokes", DragLaw::stokes},
                                         {"schiller_naumann", DragLaw::schiller_naumann}};
constexpr Choice<StokesLength> kStokesLengths[] = {{"diameter", StokesLength::diameter},
                                                   {"radius", StokesLength::radius}};
constexpr Choice<bool> kWindowAuto[] = {{"auto", true}};  // injection.window: "auto" or a length

template <class E>
const char* name_of(std::span<const Choice<E>> choices, E value) {
    for (const auto& c : choices)
        if (c.value == value) return c.name.data();
    return "?";
}

// An interval of allowed numbers; NaN and (with an infinite bound) infinities are never inside.
struct Range {
    double lo, hi;
    bool lo_closed, hi_closed;

    bool contains(double v) const {
        return (lo_closed ? v >= lo : v > lo) && (hi_closed ? v <= hi : v < hi);
    }
    std::string text() const {
        return fmt::format("{}{}, {}{}", lo_closed ? '[' : '(', lo, hi, hi_closed ? ']' : ')');
    }
};

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr Range kPositive{0.0, kInf, false, false};
constexpr Range kNonNegative{0.0, kInf, true, false};
constexpr Range kPoisson{0.0, 0.5, true, false};
constexpr Range kRestitution{0.0, 1.0, false, true};
constexpr Range kAlpha{0.0, 10.0, true, true};
constexpr Range kRtol{1e-14, 1e-2, true, true};
constexpr Range kAtol{0.0, 1e-2, false, true};
constexpr Range kMaxSteps{10.0, kInf, true, false};
constexpr Range kFinite{-kInf, kInf, false, false};
constexpr Range kSolidity{0.0, 0.5, false, false};
constexpr Range kCount{1.0, 1e9, true, true};
constexpr Range kWidenFactor{1.0, 10.0, false, true};  // injection.widen_trigger, widen_margin
constexpr Range kFriction{0.0, 10.0, true, true};
constexpr Range kCriticalAngle{0.0, 1.0, false, true};
constexpr Range kAngle{0.0, 90.0, true, false};
constexpr Range kQuasiStaticTolerance{1e-16, 1e-2, true, true};
constexpr Range kFullModelTime{1.0, 1e7, true, true};
constexpr Range kFlowExpansionRadius{0.0, 1e-2, true, true};
constexpr Range kStepChangeThreshold{1.0, 10.0, false, true};

// ---------------------------------------------------------------------------------------------
// Small helpers: names, suggestions, value text.

std::string_view parent_of(std::string_view dotted) {
    const auto dot = dotted.rfind('.');
    return dot == std::string_view::npos ? std::string_view{} : dotted.substr(0, dot);
}

std::string_view leaf_of(std::string_view dotted) {
    const auto dot = dotted.rfind('.');
    return dot == std::string_view::npos ? dotted : dotted.substr(dot + 1);
}

std::string join(std::string_view table, std::string_view name) {
    return table.empty() ? std::string(name) : fmt::format("{}.{}", table, name);
}

bool contains(std::span<const std::string_view> names, std::string_view name) {
    return std::find(names.begin(), names.end(), name) != names.end();
}
bool is_known_table(std::string_view dotted) { return contains(kTables, dotted); }
bool is_known_key(std::string_view dotted) { return contains(kKeys, dotted); }

std::size_t levenshtein(std::string_view a, std::string_view b) {
    std::vector<std::size_t> row(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        std::size_t diag = row[0];
        row[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            const std::size_t up = row[j];
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
            diag = up;
        }
    }
    return row[b.size()];
}

// The closest candidate within a small edit distance (<= 2, or <= a third of the length), if any.
std::optional<std::string_view> closest(std::string_view typed,
                                        const std::vector<std::string_view>& candidates) {
    std::optional<std::string_view> best;
    std::size_t best_d = 0;
    for (const auto c : candidates) {
        const std::size_t d = levenshtein(typed, c);
        const std::size_t limit = std::max<std::size_t>(2, std::max(typed.size(), c.size()) / 3);
        if (d <= limit && (!best || d < best_d)) {
            best = c;
            best_d = d;
        }
    }
    return best;
}

std::string float_text(double v) {
    std::string s = fmt::format("{}", v);
    if (s.find_first_of(".en") == std::string::npos) s += ".0";  // keep 1e5 recognisably a float
    return s;
}

std::string value_text(const toml::node& n) {
    if (const auto* s = n.as_string()) return fmt::format("{:?}", s->get());
    if (const auto* f = n.as_floating_point()) return float_text(f->get());
    if (const auto* i = n.as_integer()) return fmt::format("{}", i->get());
    if (const auto* b = n.as_boolean()) return b->get() ? "true" : "false";
    std::ostringstream os;
    n.visit([&](const auto& x) { os << x; });
    return os.str();
}

std::string type_text(const toml::node& n) {
    std::ostringstream os;
    os << n.type();
    return os.str();
}

// "key = value", or "[key]" for a table.
std::string subject(std::string_view key, const toml::node& n) {
    return n.is_table() ? fmt::format("[{}]", key) : fmt::format("{} = {}", key, value_text(n));
}

template <class E>
std::string quoted_names(std::span<const Choice<E>> choices) {
    std::string out;
    for (const auto& c : choices) out += fmt::format("{}\"{}\"", out.empty() ? "" : ", ", c.name);
    return out;
}

// Unknown table or key `name` inside table `table` ("" = top level). `node` is its value.
[[noreturn]] void throw_unknown(std::string_view where, std::string_view table,
                                std::string_view name, const toml::node& node) {
    std::vector<std::string_view> names;
    std::string allowed;
    for (const auto k : kKeys)
        if (parent_of(k) == table) {
            names.push_back(leaf_of(k));
            allowed += fmt::format("{}{}", allowed.empty() ? "" : ", ", leaf_of(k));
        }
    for (const auto t : kTables)
        if (parent_of(t) == table) {
            names.push_back(leaf_of(t));
            allowed += fmt::format("{}[{}]", allowed.empty() ? "" : ", ", t);
        }
    const std::string full = join(table, name);
    const std::string what = node.is_table()
                                 ? fmt::format("[{}] is not a known table", full)
                                 : fmt::format("{} is not a known key", subject(full, node));
    const auto best = closest(name, names);
    const std::string hint = best ? fmt::format("; did you mean '{}'?", *best) : std::string(".");
    const std::string level =
        table.empty() ? std::string("at the top level") : fmt::format("in [{}]", table);
    throw InputError(fmt::format("{}: {}{} Allowed {}: {}", where, what, hint, level, allowed));
}

// ---------------------------------------------------------------------------------------------
// Overrides: "dotted.key=value", applied to the parsed table before validation.

std::string_view trim(std::string_view s) {
    const auto first = s.find_first_not_of(" \t\r\n");
    if (first == std::string_view::npos) return {};
    return s.substr(first, s.find_last_not_of(" \t\r\n") - first + 1);
}

constexpr std::string_view kOverrideOrigin = "--set";

// The override value as a TOML value (a one-entry document "v = <text>"), else the raw text.
toml::table parse_override_value(std::string_view text) {
    try {
        toml::table doc = toml::parse(fmt::format("v = {}", text), "--set"sv);
        if (doc.size() == 1 && doc.contains("v")) return doc;
    } catch (const toml::parse_error&) {
        // not a TOML value: fall back to the text itself
    }
    toml::table doc;
    doc.insert("v", std::string(text));
    return doc;
}

struct AppliedOverrides {
    std::vector<std::string> keys;            // dotted keys (or tables) set, in order
    std::vector<std::string> created_tables;  // tables absent from the file, created on the way
};

// Applies the overrides in order; returns what they set and created.
AppliedOverrides apply_overrides(toml::table& root, const std::vector<std::string>& overrides,
                                 std::string_view source) {
    AppliedOverrides result;
    std::vector<std::string>& applied = result.keys;
    for (const auto& ov : overrides) {
        const auto eq = ov.find('=');
        if (eq == std::string::npos)
            throw InputError(fmt::format(
                "{}: override '{}' is not of the form key=value (e.g. impact.velocity=0.3)",
                kOverrideOrigin, ov));
        const std::string_view key = trim(std::string_view(ov).substr(0, eq));
        if (key.empty())
            throw InputError(
                fmt::format("{}: override '{}' has an empty key", kOverrideOrigin, ov));

        std::vector<std::string_view> parts;
        for (std::size_t start = 0;;) {
            const auto dot = key.find('.', start);
            parts.push_back(trim(key.substr(start, dot - start)));
            if (parts.back().empty())
                throw InputError(fmt::format("{}: override '{}' has an empty part in key '{}'",
                                             kOverrideOrigin, ov, key));
            if (dot == std::string_view::npos) break;
            start = dot + 1;
        }

        toml::table value_doc = parse_override_value(trim(std::string_view(ov).substr(eq + 1)));
        toml::node& value = *value_doc.get("v");

        toml::table* table = &root;
        std::string path;
        for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
            const std::string full = join(path, parts[i]);
            if (is_known_key(full))
                throw InputError(fmt::format("{}: override '{}': {} is a key, not a table",
                                             kOverrideOrigin, ov, full));
            if (!is_known_table(full)) {
                const toml::table as_table;  // an intermediate part names a table
                throw_unknown(kOverrideOrigin, path, parts[i], as_table);
            }
            toml::node* existing = table->get(parts[i]);
            if (!existing) {
                existing = table->insert(parts[i], toml::table{}).first->second.as_table();
                result.created_tables.push_back(full);
            }
            if (!existing->is_table())
                throw InputError(fmt::format("{}: {} has the wrong type ({}): expected a table",
                                             source, subject(full, *existing),
                                             type_text(*existing)));
            table = existing->as_table();
            path = full;
        }
        const std::string full = join(path, parts.back());
        if (!is_known_key(full) && !is_known_table(full))
            throw_unknown(kOverrideOrigin, path, parts.back(), value);
        // The dashpot takes exactly one of restitution/alpha: an override of one replaces the
        // other from the file (two overrides naming both are still an error, found later).
        if (full == "contact.damping.restitution" || full == "contact.damping.alpha") {
            const bool e = full == "contact.damping.restitution";
            const std::string other = e ? "contact.damping.alpha" : "contact.damping.restitution";
            if (std::find(applied.begin(), applied.end(), other) == applied.end())
                table->erase(e ? "alpha" : "restitution");
        }
        value.visit([&](auto& v) { table->insert_or_assign(parts.back(), std::move(v)); });
        applied.push_back(full);
    }
    return result;
}

// ---------------------------------------------------------------------------------------------
// Reading validated values out of the (overridden) table.

class SceneReader {
public:
    SceneReader(const toml::table& root, std::string_view source, AppliedOverrides overrides)
        : root_(root),
          source_(source),
          overridden_(std::move(overrides.keys)),
          created_(std::move(overrides.created_tables)) {}

    // Where the value at `key` came from: the file, or "--set" if it (or a table holding it) was
    // overridden.
    std::string_view where(std::string_view key) const {
        for (const auto& o : overridden_)
            if (key == o || (key.size() > o.size() && key.starts_with(o) && key[o.size()] == '.'))
                return kOverrideOrigin;
        return source_;
    }

    // Where table [table] came from: "--set" if it was overridden or exists only because an
    // override created it, else the file. (Used for errors about a table's presence.)
    std::string_view table_origin(std::string_view table) const {
        if (std::find(created_.begin(), created_.end(), table) != created_.end())
            return kOverrideOrigin;
        return where(table);
    }

    [[noreturn]] void fail(std::string_view key, std::string_view message) const {
        throw InputError(fmt::format("{}: {}", where(key), message));
    }
    [[noreturn]] void fail_type(std::string_view key, const toml::node& n,
                                std::string_view expected) const {
        fail(key, fmt::format("{} has the wrong type ({}): expected {}", subject(key, n),
                              type_text(n), expected));
    }

    // Rejects any table or key not in the schema (and a known table that is not a table).
    void check_known(const toml::table& table, const std::string& path = {}) const {
        for (const auto& [k, node] : table) {
            const std::string full = join(path, k.str());
            if (is_known_key(full)) continue;
            if (!is_known_table(full)) throw_unknown(where(full), path, k.str(), node);
            const toml::table* sub = node.as_table();
            if (!sub) fail_type(full, node, "a table");
            check_known(*sub, full);
        }
    }

    // The node at a dotted key, or nullptr if absent. Tables on the way are known to be tables.
    const toml::node* find(std::string_view key) const {
        const toml::table* table = &root_;
        for (;;) {
            const auto dot = key.find('.');
            const toml::node* n = table->get(key.substr(0, dot));
            if (!n || dot == std::string_view::npos) return n;
            table = n->as_table();
            if (!table) return nullptr;
            key.remove_prefix(dot + 1);
        }
    }

    std::optional<double> number(std::string_view key, const Range& range) const {
        const toml::node* n = find(key);
        if (!n) return std::nullopt;
        if (!n->is_number()) fail_type(key, *n, fmt::format("a number in {}", range.text()));
        const auto* i = n->as_integer();  // any integer is accepted, rounded to the nearest double
        const double v = i ? static_cast<double>(i->get()) : n->as_floating_point()->get();
        if (!range.contains(v))
            fail(key,
                 fmt::format("{} is out of range: allowed {}", subject(key, *n), range.text()));
        return v;
    }
    double number(std::string_view key, const Range& range, double fallback) const {
        return number(key, range).value_or(fallback);
    }
    double required_number(std::string_view key, const Range& range,
                           std::string_view why = "it is required") const {
        if (const auto v = number(key, range)) return *v;
        fail(key, fmt::format("{} is missing: {}, allowed {}", key, why, range.text()));
    }

    bool boolean(std::string_view key, bool fallback) const {
        const toml::node* n = find(key);
        if (!n) return fallback;
        if (!n->is_boolean()) fail_type(key, *n, "true or false");
        return n->as_boolean()->get();
    }

    std::optional<std::int64_t> integer(std::string_view key, const Range& range) const {
        const toml::node* n = find(key);
        if (!n) return std::nullopt;
        if (!n->is_integer()) fail_type(key, *n, fmt::format("an integer in {}", range.text()));
        const std::int64_t v = n->as_integer()->get();
        if (!range.contains(static_cast<double>(v)))
            fail(key,
                 fmt::format("{} is out of range: allowed {}", subject(key, *n), range.text()));
        return v;
    }

    // A string from `choices`; `also` describes further non-string alternatives, if any.
    template <class E, std::size_t N>
    E choice(std::string_view key, const Choice<E> (&choices)[N], E fallback,
             std::string_view also = {}) const {
        const toml::node* n = find(key);
        if (!n) return fallback;
        const std::string allowed =
            fmt::format("{}{}", quoted_names<E>(choices), also.empty() ? "" : " or ") +
            std::string(also);
        const auto* s = n->as_string();
        if (!s) fail_type(key, *n, fmt::format("a string, allowed {}", allowed));
        std::vector<std::string_view> names;
        for (const auto& c : choices) {
            if (c.name == s->get()) return c.value;
            names.push_back(c.name);
        }
        const auto best = closest(s->get(), names);
        fail(key, fmt::format("{} is not an allowed value: allowed {}{}", subject(key, *n), allowed,
                              best ? fmt::format("; did you mean \"{}\"?", *best) : std::string{}));
    }

private:
    const toml::table& root_;
    std::string_view source_;
    std::vector<std::string> overridden_;
    std::vector<std::string> created_;
};

// Elastic and adhesive constants of [table]; each defaults to `fallback`'s, or is required if null.
Material read_material(const SceneReader& r, std::string_view table, const Material* fallback) {
    const auto get = [&](std::string_view name, const Range& range, double Material::*field) {
        const std::string key = join(table, name);
        return fallback ? r.number(key, range, fallback->*field) : r.required_number(key, range);
    };
    Material m;
    m.youngs_modulus = get("youngs_modulus", kPositive, &Material::youngs_modulus);
    m.poisson_ratio = get("poisson_ratio", kPoisson, &Material::poisson_ratio);
    m.surface_energy = get("surface_energy", kNonNegative, &Material::surface_energy);
    return m;
}

FirstContactLoss read_first_contact_loss(const SceneReader& r) {
    constexpr std::string_view key = "contact.first_contact_loss";
    FirstContactLoss loss;
    const toml::node* n = r.find(key);
    if (!n) return loss;
    const std::string number_text = fmt::format("a number in {}", kNonNegative.text());
    if (n->is_string()) {
        loss.kind = r.choice(key, kLossKinds, loss.kind, number_text);
    } else if (n->is_number()) {
        loss.kind = FirstContactLoss::Kind::energy;
        loss.energy = *r.number(key, kNonNegative);
    } else {
        r.fail_type(
            key, *n,
            fmt::format("{} or {}", quoted_names<FirstContactLoss::Kind>(kLossKinds), number_text));
    }
    return loss;
}

std::optional<DampingSpec> read_damping(const SceneReader& r, std::string_view source) {
    if (!r.find("contact.damping")) return std::nullopt;
    const toml::node* e = r.find("contact.damping.restitution");
    const toml::node* a = r.find("contact.damping.alpha");
    const std::string ranges =
        fmt::format("restitution in {} or alpha in {}", kRestitution.text(), kAlpha.text());
    const auto origin = [&](std::string_view key) {
        return r.where(key) == kOverrideOrigin ? " (from --set)"sv : ""sv;
    };
    if (e && a) {
        const auto e_from = origin("contact.damping.restitution");
        const auto a_from = origin("contact.damping.alpha");
        const bool mixed = e_from.empty() != a_from.empty();
        throw InputError(fmt::format(
            "{}: [contact.damping] has both restitution = {}{} and alpha = {}{}: exactly one of "
            "them is "
            "allowed ({}){}",
            source, value_text(*e), e_from, value_text(*a), a_from, ranges,
            mixed ? "; edit the file" : ""));
    }
    if (!e && !a)
        r.fail("contact.damping",
               fmt::format(
                   "[contact.damping] has neither restitution nor alpha: exactly one of them is "
                   "required ({}); remove the table for no damping",
                   ranges));
    DampingSpec d;
    d.restitution = r.number("contact.damping.restitution", kRestitution);
    d.alpha = r.number("contact.damping.alpha", kAlpha);
    return d;
}

std::array<double, 3> read_vector_node(const SceneReader& r, std::string_view key, const toml::node* n,
                                        std::string_view expected);

// flow.gravity: an array of 3 finite numbers (m/s^2), or false for none.
std::optional<std::array<double, 3>> read_gravity(const SceneReader& r,
                                                  std::optional<std::array<double, 3>> fallback) {
    constexpr std::string_view key = "flow.gravity";
    const toml::node* n = r.find(key);
    if (!n) return fallback;
    constexpr std::string_view expected =
        "an array of 3 numbers (m/s^2), e.g. [0.0, -9.81, 0.0], or false for no gravity";
    if (const auto* b = n->as_boolean()) {
        if (!b->get()) return std::nullopt;
        r.fail(key, fmt::format("{} is not allowed: use {}", subject(key, *n), expected));
    }
    return read_vector_node(r, key, n, expected);
}

// An array of 3 finite numbers.
std::array<double, 3> read_vector_node(const SceneReader& r, std::string_view key, const toml::node* n,
                                        std::string_view expected) {
    const toml::array* a = n->as_array();
    if (!a) r.fail_type(key, *n, expected);
    if (a->size() != 3)
        r.fail(key, fmt::format("{} has {} element{}: expected {}", subject(key, *n), a->size(),
                                a->size() == 1 ? "" : "s", expected));
    std::array<double, 3> g{};
    for (std::size_t i = 0; i < g.size(); ++i) {
        const toml::node& e = *a->get(i);
        const std::string element = fmt::format("{}[{}]", key, i);
        if (!e.is_number())
            r.fail(key, fmt::format("{} has the wrong type ({}): expected a number in {}",
                                    subject(element, e), type_text(e), kFinite.text()));
        const auto* integer = e.as_integer();
        g[i] = integer ? static_cast<double>(integer->get()) : e.as_floating_point()->get();
        if (!kFinite.contains(g[i]))
            r.fail(key, fmt::format("{} is out of range: allowed {}", subject(element, e),
                                    kFinite.text()));
    }
    return g;
}

// flow.file: a path to an existing file. A relative path from the scene is resolved against
// `base_dir` (the scene file's directory; empty = the current directory); one from --set is
// relative to the current directory, like any other command-line path.
std::string read_flow_file(const SceneReader& r, FlowModel model,
                           const std::filesystem::path& base_dir) {
    constexpr std::string_view key = "flow.file";
    constexpr std::string_view what = "a path to a CSV file x,y,ux,uy";
    const toml::node* n = r.find(key);
    if (!n) {
        if (model == FlowModel::grid)
            r.fail(key, fmt::format("{} is missing: it is required for flow.model = \"grid\", {}",
                                    key, what));
        return {};
    }
    const auto* text = n->as_string();
    if (!text) r.fail_type(key, *n, fmt::format("a string, {}", what));
    std::filesystem::path path(text->get());
    if (path.empty()) r.fail(key, fmt::format("{} is empty: expected {}", subject(key, *n), what));
    if (path.is_relative() && r.where(key) != kOverrideOrigin) path = base_dir / path;
    std::error_code ec;
    const auto status = std::filesystem::status(path, ec);
    if (!std::filesystem::exists(status))
        r.fail(key, fmt::format("{} does not exist (looked for {:?}): expected {}",
                                subject(key, *n), path.string(), what));
    if (std::filesystem::is_directory(status))
        r.fail(key, fmt::format("{} is a directory (looked for {:?}): expected {}",
                                subject(key, *n), path.string(), what));
    return path.string();
}

FlowSpec read_flow(const SceneReader& r, const std::filesystem::path& base_dir) {
    FlowSpec f;
    f.model = r.choice("flow.model", kFlowModels, f.model);
    f.velocity = r.number("flow.velocity", kPositive, f.velocity);
    f.solidity = r.number("flow.solidity", kSolidity, f.solidity);  // unused by open fields
    f.viscosity = r.number("flow.viscosity", kPositive, f.viscosity);
    f.gas_density = r.number("flow.gas_density", kPositive, f.gas_density);
    f.mean_free_path = r.number("flow.mean_free_path", kNonNegative, f.mean_free_path);
    f.drag = r.choice("flow.drag", kDragLaws, f.drag);
    f.gravity = read_gravity(r, f.gravity);
    f.file = read_flow_file(r, f.model, base_dir);
    f.stokes_length = r.choice("flow.stokes_length", kStokesLengths, f.stokes_length);
    return f;
}

// injection.window: "auto" (nullopt) or a half-width > 0.
std::optional<double> read_window(const SceneReader& r, std::optional<double> fallback) {
    constexpr std::string_view key = "injection.window";
    const toml::node* n = r.find(key);
    if (!n) return fallback;
    const std::string number_text = fmt::format("a number in {}", kPositive.text());
    if (n->is_string()) {
        r.choice(key, kWindowAuto, true, number_text);  // throws unless "auto"
        return std::nullopt;
    }
    if (n->is_number()) return r.number(key, kPositive);
    r.fail_type(key, *n, fmt::format("{} or {}", quoted_names<bool>(kWindowAuto), number_text));
}

Scene build_scene(const SceneReader& r, std::string source,
                  const std::filesystem::path& base_dir) {
    Scene s;
    s.source = std::move(source);

    if (!r.find("particle"))
        r.fail("particle",
               "table [particle] is missing: it is required, with keys diameter, density, "
               "youngs_modulus, poisson_ratio, surface_energy");
    s.particle.diameter = r.required_number("particle.diameter", kPositive);
    s.particle.density = r.required_number("particle.density", kPositive);
    s.particle.material = read_material(r, "particle", nullptr);

    if (r.find("fiber")) {
        // A flight scene: the fiber is the contact target.
        if (r.find("target")) {
            const bool overridden = r.table_origin("fiber") == kOverrideOrigin ||
                                    r.table_origin("target") == kOverrideOrigin;
            throw InputError(fmt::format(
                "{}: [fiber] and [target] both define the target: use [fiber] for flight scenes, "
                "[target] for single impacts",
                overridden ? kOverrideOrigin : std::string_view(s.source)));
        }
        FiberSpec fiber;
        fiber.diameter = r.required_number("fiber.diameter", kPositive,
                                           "it is required when [fiber] is present");
        fiber.material = read_material(r, "fiber", &s.particle.material);
        fiber.length = r.number("fiber.length", kPositive, fiber.length);  // 0 = default
        s.target.kind = TargetKind::fiber;
        s.target.diameter = fiber.diameter;
        s.target.material = fiber.material;
        s.fiber = fiber;
    } else {
        s.target.kind = r.choice("target.kind", kTargetKinds, s.target.kind);
        if (s.target.kind == TargetKind::flat) {
            s.target.diameter = r.number("target.diameter", kPositive, s.target.diameter);  // unused
        } else {
            s.target.diameter = r.required_number(
                "target.diameter", kPositive,
                fmt::format("it is required for target.kind = \"{}\"", to_string(s.target.kind)));
        }
        s.target.material = read_material(r, "target", &s.particle.material);
    }

    if (r.find("flow")) {
        if (!s.fiber)
            throw InputError(
                fmt::format("{}: [flow] needs a [fiber] table (the fiber's diameter sets the flow)",
                            r.table_origin("flow")));
        s.flow = read_flow(r, base_dir);
    }

    auto& inj = s.injection;
    inj.count = r.integer("injection.count", kCount).value_or(inj.count);
    inj.seed = static_cast<std::uint64_t>(
        r.integer("injection.seed", kNonNegative).value_or(static_cast<std::int64_t>(inj.seed)));
    inj.window = read_window(r, inj.window);
    inj.widen = r.boolean("injection.widen", inj.widen);
    inj.widen_trigger = r.number("injection.widen_trigger", kWidenFactor, inj.widen_trigger);
    inj.widen_margin = r.number("injection.widen_margin", kWidenFactor, inj.widen_margin);
    if (inj.widen_margin < inj.widen_trigger)
        r.fail("injection.widen_margin",
               fmt::format("injection.widen_margin = {:g} is below injection.widen_trigger = {:g}: a widened window must "
                           "hold the collision that widened it with room to spare (allowed: widen_margin >= widen_trigger)",
                           inj.widen_margin, inj.widen_trigger));
    if (const auto pc = r.number("injection.projected_count", kCount)) inj.projected_count = *pc;
    s.deposit.capture = r.choice("deposit.capture", kCaptureRules, s.deposit.capture);
    s.deposit.max_contacts = r.integer("deposit.max_contacts", kCount).value_or(s.deposit.max_contacts);
    s.deposit.accumulate = r.boolean("deposit.accumulate", s.deposit.accumulate);

    s.contact.normal = r.choice("contact.normal", kNormalModels, s.contact.normal);
    s.contact.rupture = r.choice("contact.rupture", kRuptureRules, s.contact.rupture);
    s.contact.first_contact_loss = read_first_contact_loss(r);
    s.contact.fiber_radius_rule =
        r.choice("contact.fiber_radius_rule", kFiberRadiusRules, s.contact.fiber_radius_rule);
    s.contact.damping = read_damping(r, s.source);

    if (r.find("contact.sliding")) {
        SlidingSpec sl;
        sl.friction = r.number("contact.sliding.friction", kFriction, sl.friction);
        s.contact.sliding = sl;
    }
    if (r.find("contact.twisting")) {
        if (!s.contact.sliding)
            throw InputError(fmt::format(
                "{}: [contact.twisting] needs a [contact.sliding] table: the twisting limit uses the "
                "sliding friction coefficient (contact.sliding.friction)",
                r.table_origin("contact.twisting")));
        TwistingSpec tw;
        tw.limit = r.choice("contact.twisting.limit", kTwistingLimits, tw.limit);
        s.contact.twisting = tw;
    }
    if (r.find("contact.rolling")) {
        RollingSpec ro;
        ro.critical_angle = r.number("contact.rolling.critical_angle", kCriticalAngle, ro.critical_angle);
        ro.damping = r.number("contact.rolling.damping", kAlpha, ro.damping);
        s.contact.rolling = ro;
    }

    s.impact.velocity = r.number("impact.velocity", kPositive, s.impact.velocity);
    s.impact.angle = r.number("impact.angle", kAngle, s.impact.angle);
    if (const toml::node* n = r.find("impact.spin"))
        s.impact.spin = read_vector_node(r, "impact.spin", n, "an array of 3 numbers (rad/s), e.g. [0.0, 0.0, 0.0]");
    s.impact.mode = r.choice("impact.mode", kImpactModes, s.impact.mode);
    if (r.find("impact.external")) {
        ExternalLoadSpec ex;
        if (const toml::node* n = r.find("impact.external.force"))
            ex.force = read_vector_node(r, "impact.external.force", n, "an array of 3 numbers (N), e.g. [0.0, 0.0, 0.0]");
        if (const toml::node* n = r.find("impact.external.torque"))
            ex.torque = read_vector_node(r, "impact.external.torque", n, "an array of 3 numbers (N m), e.g. [0.0, 0.0, 0.0]");
        s.impact.external = ex;
    }

    auto& sc = s.solver.contact;
    sc.method = r.choice("solver.contact.method", kContactMethods, sc.method);
    sc.event_state = r.choice("solver.contact.event_state", kEventStates, sc.event_state);
    sc.rtol = r.number("solver.contact.rtol", kRtol, sc.rtol);
    sc.atol = r.number("solver.contact.atol", kAtol, sc.atol);
    sc.max_steps = r.integer("solver.contact.max_steps", kMaxSteps).value_or(sc.max_steps);
    sc.post_stick_rtol = r.number("solver.contact.post_stick_rtol", kRtol, sc.post_stick_rtol);
    sc.quasi_static_tolerance =
        r.number("solver.contact.quasi_static_tolerance", kQuasiStaticTolerance, sc.quasi_static_tolerance);
    sc.full_model_time = r.number("solver.contact.full_model_time", kFullModelTime, sc.full_model_time);
    sc.post_stick_time = r.number("solver.contact.post_stick_time", kPositive, sc.post_stick_time);
    sc.flow_expansion_radius =
        r.number("solver.contact.flow_expansion_radius", kFlowExpansionRadius, sc.flow_expansion_radius);

    auto& sf = s.solver.flight;
    sf.rtol = r.number("solver.flight.rtol", kRtol, sf.rtol);
    sf.atol = r.number("solver.flight.atol", kAtol, sf.atol);
    sf.max_steps = r.integer("solver.flight.max_steps", kMaxSteps).value_or(sf.max_steps);
    sf.step_change_threshold =
        r.number("solver.flight.step_change_threshold", kStepChangeThreshold, sf.step_change_threshold);
    sf.approach = r.choice("solver.flight.approach", kFlightApproaches, sf.approach);
    sf.near = r.choice("solver.flight.near", kFlightNear, sf.near);
    return s;
}

// Relative paths inside the scene (flow.file) are resolved against `base_dir`.
Scene load_scene(const std::string& toml_text, const std::string& source_name,
                 const std::vector<std::string>& overrides, const std::filesystem::path& base_dir) {
    toml::table root;
    try {
        root = toml::parse(toml_text, std::string_view(source_name));
    } catch (const toml::parse_error& e) {
        throw InputError(fmt::format("{}:{}:{}: TOML syntax error: {}", source_name,
                                     e.source().begin.line, e.source().begin.column,
                                     e.description()));
    }
    SceneReader reader(root, source_name, apply_overrides(root, overrides, source_name));
    reader.check_known(root);
    return build_scene(reader, source_name, base_dir);
}

}  // namespace

Scene load_scene_string(const std::string& toml_text, const std::string& source_name,
                        const std::vector<std::string>& overrides) {
    return load_scene(toml_text, source_name, overrides, {});  // relative to the current directory
}

Scene load_scene_file(const std::string& path, const std::vector<std::string>& overrides) {
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec))
        throw InputError(fmt::format("{}: cannot read scene file: it is a directory", path));
    std::ifstream in(path, std::ios::binary);
    if (!in)
        throw InputError(fmt::format("{}: cannot open scene file: {}", path,
                                     std::generic_category().message(errno)));
    std::ostringstream text;
    text << in.rdbuf();
    if (in.bad()) throw InputError(fmt::format("{}: cannot read scene file", path));
    return load_scene(text.str(), path, overrides, std::filesystem::path(path).parent_path());
}

const char* to_string(TargetKind v) { return name_of<TargetKind>(kTargetKinds, v); }
const char* to_string(NormalModel v) { return name_of<NormalModel>(kNormalModels, v); }
const char* to_string(RuptureRule v) { return name_of<RuptureRule>(kRuptureRules, v); }
const char* to_string(FiberRadiusRule v) { return name_of<FiberRadiusRule>(kFiberRadiusRules, v); }
const char* to_string(ContactMethod v) { return name_of<ContactMethod>(kContactMethods, v); }
const char* to_string(ImpactMode v) { return name_of<ImpactMode>(kImpactModes, v); }
const char* to_string(FlightSolverSpec::Approach v) { return name_of<FlightSolverSpec::Approach>(kFlightApproaches, v); }
const char* to_string(FlightSolverSpec::Near v) { return name_of<FlightSolverSpec::Near>(kFlightNear, v); }
const char* to_string(TwistingLimit v) { return name_of<TwistingLimit>(kTwistingLimits, v); }
const char* to_string(CaptureRule v) { return name_of<CaptureRule>(kCaptureRules, v); }
const char* to_string(FlowModel v) { return name_of<FlowModel>(kFlowModels, v); }
const char* to_string(DragLaw v) { return name_of<DragLaw>(kDragLaws, v); }
const char* to_string(StokesLength v) { return name_of<StokesLength>(kStokesLengths, v); }

}  // namespace fiberstick
