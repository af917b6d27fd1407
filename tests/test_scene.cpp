// Tests of the scene-file parser (src/core/scene.cpp).
#include "core/scene.hpp"

#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/errors.hpp"

namespace fiberstick {
namespace {

std::string data_path(const std::string& name) {
#ifdef FIBERSTICK_TEST_DATA_DIR
    const std::filesystem::path dir = FIBERSTICK_TEST_DATA_DIR;
#else
    const std::filesystem::path dir = std::filesystem::path(__FILE__).parent_path() / "data";
#endif
    return (dir / name).string();
}

// A complete [particle] table; most inline scenes start with it.
const std::string kParticle = R"(
[particle]
diameter = 5e-6
density = 1050.0
youngs_modulus = 3.0e9
poisson_ratio = 0.33
surface_energy = 0.05
)";

Scene parse(const std::string& extra, const std::vector<std::string>& overrides = {}) {
    return load_scene_string(kParticle + extra, "scene.toml", overrides);
}

// The InputError message thrown by `f` (a test failure if it throws nothing).
std::string error_of(const std::function<void()>& f) {
    try {
        f();
    } catch (const InputError& e) {
        return e.what();
    }
    ADD_FAILURE() << "expected an InputError";
    return {};
}

void expect_contains(const std::string& message, std::initializer_list<std::string> parts) {
    for (const auto& p : parts)
        EXPECT_NE(message.find(p), std::string::npos) << "missing \"" << p << "\" in: " << message;
}

void expect_error(const std::string& extra, std::initializer_list<std::string> parts,
                  const std::vector<std::string>& overrides = {}) {
    expect_contains(error_of([&] { parse(extra, overrides); }), parts);
}

void expect_file_error(const std::string& file, std::initializer_list<std::string> parts) {
    const std::string path = data_path(file);
    const std::string message = error_of([&] { load_scene_file(path); });
    expect_contains(message, {path});
    expect_contains(message, parts);
}

// ---------------------------------------------------------------------------------------------
// Good scenes

TEST(Scene, GoodFullFileParsesEveryKey) {
    const std::string path = data_path("good_full.toml");
    const Scene s = load_scene_file(path);
    EXPECT_EQ(s.source, path);
    EXPECT_DOUBLE_EQ(s.particle.diameter, 5e-6);
    EXPECT_DOUBLE_EQ(s.particle.density, 1050.0);
    EXPECT_DOUBLE_EQ(s.particle.material.youngs_modulus, 3.0e9);
    EXPECT_DOUBLE_EQ(s.particle.material.poisson_ratio, 0.33);
    EXPECT_DOUBLE_EQ(s.particle.material.surface_energy, 0.05);
    EXPECT_EQ(s.target.kind, TargetKind::fiber);
    EXPECT_DOUBLE_EQ(s.target.diameter, 20e-6);
    EXPECT_DOUBLE_EQ(s.target.material.youngs_modulus, 7.0e10);
    EXPECT_DOUBLE_EQ(s.target.material.poisson_ratio, 0.22);
    EXPECT_DOUBLE_EQ(s.target.material.surface_energy, 0.03);
    EXPECT_EQ(s.contact.normal, NormalModel::hertz);
    EXPECT_EQ(s.contact.rupture, RuptureRule::max_tension);
    EXPECT_EQ(s.contact.first_contact_loss.kind, FirstContactLoss::Kind::energy);
    EXPECT_DOUBLE_EQ(s.contact.first_contact_loss.energy, 0.5);
    EXPECT_EQ(s.contact.fiber_radius_rule, FiberRadiusRule::geometric);
    ASSERT_TRUE(s.contact.damping.has_value());
    EXPECT_DOUBLE_EQ(s.contact.damping->restitution.value_or(-1.0), 0.7);
    EXPECT_FALSE(s.contact.damping->alpha.has_value());
    EXPECT_DOUBLE_EQ(s.impact.velocity, 0.25);
    EXPECT_EQ(s.impact.mode, ImpactMode::automatic);
    EXPECT_EQ(s.solver.contact.method, ContactMethod::cvode_bdf);
    EXPECT_DOUBLE_EQ(s.solver.contact.rtol, 1e-9);
    EXPECT_DOUBLE_EQ(s.solver.contact.atol, 1e-11);
    EXPECT_EQ(s.solver.contact.max_steps, 50000);
}

TEST(Scene, DefaultsForOptionalTablesAndKeys) {
    const Scene s = load_scene_string(kParticle, "<string>");
    const Scene defaults;
    EXPECT_EQ(s.source, "<string>");
    EXPECT_EQ(s.target.kind, TargetKind::flat);
    EXPECT_DOUBLE_EQ(s.target.diameter, 0.0);
    EXPECT_DOUBLE_EQ(s.target.material.youngs_modulus, 3.0e9);
    EXPECT_DOUBLE_EQ(s.target.material.poisson_ratio, 0.33);
    EXPECT_DOUBLE_EQ(s.target.material.surface_energy, 0.05);
    EXPECT_EQ(s.contact.normal, NormalModel::jkr);
    EXPECT_EQ(s.contact.rupture, RuptureRule::critical_overlap);
    EXPECT_EQ(s.contact.first_contact_loss.kind, FirstContactLoss::Kind::off);
    EXPECT_EQ(s.contact.fiber_radius_rule, FiberRadiusRule::cross);
    EXPECT_FALSE(s.contact.damping.has_value());
    EXPECT_DOUBLE_EQ(s.impact.velocity, 1.0);
    EXPECT_EQ(s.impact.mode, ImpactMode::integrate);
    EXPECT_EQ(s.solver.contact.method, ContactMethod::automatic);
    EXPECT_DOUBLE_EQ(s.solver.contact.rtol, defaults.solver.contact.rtol);
    EXPECT_DOUBLE_EQ(s.solver.contact.atol, defaults.solver.contact.atol);
    EXPECT_EQ(s.solver.contact.max_steps, defaults.solver.contact.max_steps);
    EXPECT_EQ(s.solver.contact.event_state, ContactSolverSpec::EventState::full_step);
}

TEST(Scene, ContactEventStateIsAChoice) {
    const Scene s = load_scene_string(kParticle + "[solver.contact]\nevent_state = \"dense_output\"\n", "<string>");
    EXPECT_EQ(s.solver.contact.event_state, ContactSolverSpec::EventState::dense_output);
}

TEST(Scene, TargetMaterialDefaultsToParticleKeyByKey) {
    const Scene s = parse("[target]\nkind = \"sphere\"\ndiameter = 1e-5\npoisson_ratio = 0.2\n");
    EXPECT_EQ(s.target.kind, TargetKind::sphere);
    EXPECT_DOUBLE_EQ(s.target.diameter, 1e-5);
    EXPECT_DOUBLE_EQ(s.target.material.poisson_ratio, 0.2);
    EXPECT_DOUBLE_EQ(s.target.material.youngs_modulus, 3.0e9);
    EXPECT_DOUBLE_EQ(s.target.material.surface_energy, 0.05);
}

TEST(Scene, FlatTargetAllowsUnusedDiameter) {
    const Scene s = parse("[target]\nkind = \"flat\"\ndiameter = 1e-5\n");
    EXPECT_EQ(s.target.kind, TargetKind::flat);
}

TEST(Scene, IntegersAcceptedWhereFloatsExpected) {
    const Scene s = load_scene_string(R"(
[particle]
diameter = 1
density = 1050
youngs_modulus = 3000000000
poisson_ratio = 0
surface_energy = 0
[contact]
first_contact_loss = 2
[contact.damping]
alpha = 0
[impact]
velocity = 3
)",
                                      "scene.toml");
    EXPECT_DOUBLE_EQ(s.particle.diameter, 1.0);
    EXPECT_DOUBLE_EQ(s.particle.density, 1050.0);
    EXPECT_DOUBLE_EQ(s.particle.material.youngs_modulus, 3e9);
    EXPECT_DOUBLE_EQ(s.particle.material.poisson_ratio, 0.0);
    EXPECT_EQ(s.contact.first_contact_loss.kind, FirstContactLoss::Kind::energy);
    EXPECT_DOUBLE_EQ(s.contact.first_contact_loss.energy, 2.0);
    ASSERT_TRUE(s.contact.damping.has_value());
    EXPECT_DOUBLE_EQ(s.contact.damping->alpha.value_or(-1.0), 0.0);
    EXPECT_FALSE(s.contact.damping->restitution.has_value());
    EXPECT_DOUBLE_EQ(s.impact.velocity, 3.0);
}

TEST(Scene, HugeIntegersAreConvertedToDouble) {
    const Scene s = parse("", {"particle.density=9007199254740993"});
    EXPECT_DOUBLE_EQ(s.particle.density, 9007199254740992.0);
    expect_error("", {"--set: particle.density = -9223372036854775808 is out of range"},
                 {"particle.density=-9223372036854775808"});
}

TEST(Scene, FirstContactLossNamedValues) {
    EXPECT_EQ(parse("[contact]\nfirst_contact_loss = \"off\"\n").contact.first_contact_loss.kind,
              FirstContactLoss::Kind::off);
    EXPECT_EQ(
        parse("[contact]\nfirst_contact_loss = \"snap_on\"\n").contact.first_contact_loss.kind,
        FirstContactLoss::Kind::snap_on);
    EXPECT_DOUBLE_EQ(
        parse("[contact]\nfirst_contact_loss = 0.0\n").contact.first_contact_loss.energy, 0.0);
}

TEST(Scene, ToStringUsesSceneSpellings) {
    EXPECT_STREQ(to_string(TargetKind::flat), "flat");
    EXPECT_STREQ(to_string(TargetKind::fiber), "fiber");
    EXPECT_STREQ(to_string(TargetKind::sphere), "sphere");
    EXPECT_STREQ(to_string(NormalModel::jkr), "jkr");
    EXPECT_STREQ(to_string(NormalModel::hertz), "hertz");
    EXPECT_STREQ(to_string(RuptureRule::critical_overlap), "critical_overlap");
    EXPECT_STREQ(to_string(RuptureRule::max_tension), "max_tension");
    EXPECT_STREQ(to_string(FiberRadiusRule::cross), "cross");
    EXPECT_STREQ(to_string(FiberRadiusRule::geometric), "geometric");
    EXPECT_STREQ(to_string(FiberRadiusRule::flat), "flat");
    EXPECT_STREQ(to_string(ContactMethod::automatic), "auto");
    EXPECT_STREQ(to_string(ContactMethod::dopri5), "dopri5");
    EXPECT_STREQ(to_string(ContactMethod::dop853), "dop853");
    EXPECT_STREQ(to_string(ContactMethod::cvode_bdf), "cvode_bdf");
}

// ---------------------------------------------------------------------------------------------
// Bad files (tests/data/bad_*.toml)

TEST(SceneFile, UnknownKeySuggestsKnownKey) {
    expect_file_error("bad_unknown_key.toml",
                      {"particle.diamter = 5e-06 is not a known key", "did you mean 'diameter'?",
                       "Allowed in [particle]: diameter, density"});
}

TEST(SceneFile, UnknownTableSuggestsKnownTable) {
    expect_file_error("bad_unknown_table.toml",
                      {"[contact.dampng] is not a known table", "did you mean 'damping'?"});
}

TEST(SceneFile, OutOfRangeNamesKeyValueAndRange) {
    expect_file_error("bad_poisson_range.toml",
                      {": particle.poisson_ratio = 0.7 is out of range: allowed [0, 0.5)"});
}

TEST(SceneFile, WrongTypeNamesKeyValueAndRange) {
    expect_file_error("bad_wrong_type.toml",
                      {"particle.density = \"heavy\" has the wrong type (string)",
                       "expected a number in (0, inf)"});
}

TEST(SceneFile, BadEnumListsAllowedValuesAndSuggests) {
    expect_file_error("bad_enum.toml", {"contact.normal = \"jrk\" is not an allowed value",
                                        "allowed \"jkr\", \"hertz\"", "did you mean \"jkr\"?"});
}

TEST(SceneFile, SyntaxErrorNamesLineAndColumn) {
    expect_file_error("bad_syntax.toml", {"bad_syntax.toml:3:", "TOML syntax error"});
}

TEST(SceneFile, DampingWithBothKeys) {
    expect_file_error("bad_damping_both.toml",
                      {"[contact.damping] has both restitution = 0.7", "alpha = 0.25",
                       "exactly one of them is allowed", "(0, 1]", "[0, 10]"});
}

TEST(SceneFile, FiberTargetNeedsDiameter) {
    expect_file_error(
        "bad_fiber_no_diameter.toml",
        {"target.diameter is missing", "target.kind = \"fiber\"", "allowed (0, inf)"});
}

TEST(SceneFile, NanIsOutOfRange) {
    expect_file_error("bad_nan.toml",
                      {"particle.youngs_modulus = nan is out of range: allowed (0, inf)"});
}

TEST(SceneFile, MissingFileNamesPath) {
    const std::string path = data_path("no_such_scene.toml");
    expect_contains(error_of([&] { load_scene_file(path); }), {path, "cannot open"});
}

TEST(SceneFile, DirectoryIsNotAScene) {
    const std::string path = data_path("");
    expect_contains(error_of([&] { load_scene_file(path); }), {path, "directory"});
}

// ---------------------------------------------------------------------------------------------
// Bad inline scenes

TEST(SceneErrors, MissingParticleTable) {
    expect_contains(error_of([] { load_scene_string("[impact]\nvelocity = 1.0\n", "scene.toml"); }),
                    {"scene.toml: table [particle] is missing"});
}

TEST(SceneErrors, MissingRequiredKey) {
    expect_contains(
        error_of([] {
            load_scene_string(
                "[particle]\ndiameter = 5e-6\ndensity = 1000.0\n"
                "youngs_modulus = 1e9\npoisson_ratio = 0.3\n",
                "scene.toml");
        }),
        {"scene.toml: particle.surface_energy is missing: it is required, allowed [0, inf)"});
}

TEST(SceneErrors, InfinityIsOutOfRange) {
    expect_error("[impact]\nvelocity = inf\n",
                 {"scene.toml: impact.velocity = inf is out of range: allowed (0, inf)"});
    expect_error("[impact]\nvelocity = -inf\n", {"impact.velocity = -inf is out of range"});
}

TEST(SceneErrors, RangesOfEveryBoundedKey) {
    expect_error("[impact]\nvelocity = 0\n",
                 {"impact.velocity = 0 is out of range: allowed (0, inf)"});
    expect_error("[target]\nkind = \"sphere\"\ndiameter = -1e-6\n",
                 {"target.diameter = -1e-06 is out of range: allowed (0, inf)"});
    expect_error("[target]\nsurface_energy = -0.1\n",
                 {"target.surface_energy = -0.1 is out of range: allowed [0, inf)"});
    expect_error("[target]\npoisson_ratio = 0.5\n",
                 {"target.poisson_ratio = 0.5 is out of range: allowed [0, 0.5)"});
    expect_error("[contact]\nfirst_contact_loss = -1\n",
                 {"contact.first_contact_loss = -1 is out of range: allowed [0, inf)"});
    expect_error("[contact.damping]\nrestitution = 0\n",
                 {"contact.damping.restitution = 0 is out of range: allowed (0, 1]"});
    expect_error("[contact.damping]\nrestitution = 1.5\n",
                 {"contact.damping.restitution = 1.5 is out of range: allowed (0, 1]"});
    expect_error("[contact.damping]\nalpha = 10.5\n",
                 {"contact.damping.alpha = 10.5 is out of range: allowed [0, 10]"});
    expect_error("[solver.contact]\nrtol = 1e-15\n",
                 {"solver.contact.rtol = 1e-15 is out of range: allowed [1e-14, 0.01]"});
    expect_error("[solver.contact]\natol = 0.0\n",
                 {"solver.contact.atol = 0.0 is out of range: allowed (0, 0.01]"});
    expect_error("[solver.contact]\nmax_steps = 9\n",
                 {"solver.contact.max_steps = 9 is out of range: allowed [10, inf)"});
    expect_error("[solver.contact]\nflow_expansion_radius = 0.02\n",
                 {"solver.contact.flow_expansion_radius = 0.02 is out of range: allowed [0, 0.01]"});
    expect_error("[solver.contact]\nflow_expansion_radius = -1e-4\n",
                 {"solver.contact.flow_expansion_radius = -0.0001 is out of range: allowed [0, 0.01]"});
}

TEST(SceneErrors, BoundaryValuesAccepted) {
    const Scene s = parse(
        "[contact.damping]\nalpha = 10\n[solver.contact]\nrtol = 1e-14\natol = 1e-2\nmax_steps = "
        "10\n");
    EXPECT_DOUBLE_EQ(s.contact.damping->alpha.value_or(-1.0), 10.0);
    EXPECT_DOUBLE_EQ(s.solver.contact.rtol, 1e-14);
    EXPECT_DOUBLE_EQ(s.solver.contact.atol, 1e-2);
    EXPECT_EQ(s.solver.contact.max_steps, 10);
    EXPECT_EQ(parse("[solver.contact]\nflow_expansion_radius = 0\n").solver.contact.flow_expansion_radius, 0.0);
    EXPECT_EQ(parse("[solver.contact]\nflow_expansion_radius = 1e-2\n").solver.contact.flow_expansion_radius, 1e-2);
    EXPECT_EQ(parse("").solver.contact.flow_expansion_radius, 1e-4);  // the documented default
    EXPECT_DOUBLE_EQ(
        parse("[contact.damping]\nrestitution = 1\n").contact.damping->restitution.value_or(0),
        1.0);
}

TEST(SceneErrors, WrongTypes) {
    expect_error(
        "[impact]\nvelocity = true\n",
        {"impact.velocity = true has the wrong type (boolean): expected a number in (0, inf)"});
    expect_error("[impact]\nvelocity = [1.0, 2.0]\n",
                 {"impact.velocity = ", "has the wrong type (array)"});
    expect_error("[impact]\nvelocity = \"1.0\"\n",
                 {"impact.velocity = \"1.0\" has the wrong type"});
    expect_error(
        "[solver.contact]\nmax_steps = 1e5\n",
        {"solver.contact.max_steps = 100000.0 has the wrong type (floating-point): expected an "
         "integer in [10, inf)"});
    expect_error(
        "[contact]\nnormal = 1\n",
        {"contact.normal = 1 has the wrong type (integer): expected a string, allowed \"jkr\", "
         "\"hertz\""});
    expect_error("[contact]\nfirst_contact_loss = false\n",
                 {"contact.first_contact_loss = false has the wrong type (boolean)",
                  "\"off\", \"snap_on\" or a number in [0, inf)"});
    expect_contains(error_of([] { load_scene_string("impact = 3\n" + kParticle, "scene.toml"); }),
                    {"scene.toml: impact = 3 has the wrong type (integer): expected a table"});
    expect_error("[impact.velocity]\nx = 1\n", {"[impact.velocity] has the wrong type (table)"});
}

TEST(SceneErrors, BadEnumsEverywhere) {
    expect_error(
        "[target]\nkind = \"fibre\"\ndiameter = 1e-5\n",
        {"target.kind = \"fibre\"", "\"flat\", \"fiber\", \"sphere\"", "did you mean \"fiber\"?"});
    expect_error("[contact]\nrupture = \"max_tensile\"\n",
                 {"contact.rupture = \"max_tensile\"", "did you mean \"max_tension\"?"});
    expect_error("[contact]\nfiber_radius_rule = \"crossed\"\n", {"did you mean \"cross\"?"});
    expect_error("[solver.contact]\nmethod = \"cvode\"\n",
                 {"solver.contact.method = \"cvode\"", "\"auto\", \"dopri5\", \"dop853\", \"cvode_bdf\""});
    expect_error("[solver.contact]\nevent_state = \"dense\"\n",
                 {"solver.contact.event_state = \"dense\"", "\"dense_output\", \"full_step\""});
    expect_error(
        "[contact]\nfirst_contact_loss = \"snapon\"\n",
        {"contact.first_contact_loss = \"snapon\" is not an allowed value",
         "allowed \"off\", \"snap_on\" or a number in [0, inf)", "did you mean \"snap_on\"?"});
}

TEST(SceneErrors, FarOffNamesGetNoSuggestion) {
    const std::string m = error_of([] { parse("[impact]\nspeed_of_light = 3e8\n"); });
    expect_contains(m, {"impact.speed_of_light = 300000000.0 is not a known key",
                        ". Allowed in [impact]: velocity"});
    EXPECT_EQ(m.find("did you mean"), std::string::npos) << m;
    const std::string e = error_of([] { parse("[contact]\nnormal = \"dmt\"\n"); });
    EXPECT_EQ(e.find("did you mean"), std::string::npos) << e;
}

TEST(SceneErrors, SuggestionWithinAThirdOfTheLength) {
    expect_error("[contact]\nfiber_radius = \"cross\"\n", {"did you mean 'fiber_radius_rule'?"});
}

TEST(SceneErrors, UnknownTopLevelNames) {
    expect_error("[particel]\n", {"[particel] is not a known table", "did you mean 'particle'?",
                                  "? Allowed at the top level: [particle], [target], [contact]"});
    expect_contains(
        error_of([] { load_scene_string("velocity = 1.0\n" + kParticle, "scene.toml"); }),
        {"scene.toml: velocity = 1.0 is not a known key. Allowed at the top level"});
    expect_error("[solver.contakt]\n",
                 {"[solver.contakt] is not a known table", "did you mean 'contact'?"});
}

TEST(SceneErrors, DampingNeedsExactlyOneKey) {
    expect_error("[contact.damping]\n",
                 {"scene.toml: [contact.damping] has neither restitution nor alpha",
                  "exactly one of them is required"});
}

TEST(SceneErrors, SphereTargetNeedsDiameter) {
    expect_error("[target]\nkind = \"sphere\"\n", {"target.diameter is missing", "\"sphere\""});
}

TEST(SceneErrors, SyntaxErrorInString) {
    expect_contains(error_of([] { load_scene_string("a = [1,\n", "s.toml"); }),
                    {"s.toml:", "TOML syntax error"});
}

// ---------------------------------------------------------------------------------------------
// Overrides

TEST(SceneOverrides, ReplaceExistingValue) {
    const Scene s = parse("[impact]\nvelocity = 2.0\n", {"impact.velocity=0.3"});
    EXPECT_DOUBLE_EQ(s.impact.velocity, 0.3);
    EXPECT_DOUBLE_EQ(parse("", {"impact.velocity=1e-3"}).impact.velocity, 1e-3);
    EXPECT_DOUBLE_EQ(parse("", {"particle.density=2000"}).particle.density, 2000.0);
}

TEST(SceneOverrides, CreatesMissingTables) {
    const Scene s = parse("", {"contact.damping.alpha=0.3", "solver.contact.max_steps=1000"});
    ASSERT_TRUE(s.contact.damping.has_value());
    EXPECT_DOUBLE_EQ(s.contact.damping->alpha.value_or(-1.0), 0.3);
    EXPECT_EQ(s.solver.contact.max_steps, 1000);
    const Scene t = parse("", {"contact.damping={ restitution = 0.9 }"});
    EXPECT_DOUBLE_EQ(t.contact.damping->restitution.value_or(-1.0), 0.9);
}

TEST(SceneOverrides, StringsQuotedOrBare) {
    EXPECT_EQ(parse("", {"contact.normal=hertz"}).contact.normal, NormalModel::hertz);
    EXPECT_EQ(parse("", {"contact.normal=\"hertz\""}).contact.normal, NormalModel::hertz);
    EXPECT_EQ(parse("", {" contact.normal = hertz "}).contact.normal, NormalModel::hertz);
    EXPECT_EQ(parse("", {"contact.first_contact_loss=snap_on"}).contact.first_contact_loss.kind,
              FirstContactLoss::Kind::snap_on);
    // Text that is not one TOML value stays a string (and so fails where a number is expected).
    expect_error("", {"--set: impact.velocity = \"fast\" has the wrong type (string)"},
                 {"impact.velocity=fast"});
    expect_error("", {"impact.velocity = \"1\\nx = 2\" has the wrong type"},
                 {"impact.velocity=1\nx = 2"});
}

TEST(SceneOverrides, LaterOverrideWins) {
    EXPECT_DOUBLE_EQ(parse("", {"impact.velocity=0.3", "impact.velocity=0.4"}).impact.velocity,
                     0.4);
}

TEST(SceneOverrides, AppliedBeforeValidation) {
    // The file value is out of range but replaced; the override value is validated.
    EXPECT_DOUBLE_EQ(parse("[impact]\nvelocity = -1.0\n", {"impact.velocity=2"}).impact.velocity,
                     2.0);
    expect_error("", {"--set: impact.velocity = -0.5 is out of range: allowed (0, inf)"},
                 {"impact.velocity=-0.5"});
    expect_error("", {"--set: contact.normal = \"jrk\"", "did you mean \"jkr\"?"},
                 {"contact.normal=jrk"});
}

TEST(SceneOverrides, Malformed) {
    expect_error("", {"--set: override 'impact.velocity' is not of the form key=value"},
                 {"impact.velocity"});
    expect_error("", {"--set: override '=0.3' has an empty key"}, {"=0.3"});
    expect_error("", {"--set: override 'impact..velocity=1' has an empty part"},
                 {"impact..velocity=1"});
    expect_error(
        "", {"--set: override 'particle.diameter.x=1': particle.diameter is a key, not a table"},
        {"particle.diameter.x=1"});
}

TEST(SceneOverrides, UnknownKeySuggests) {
    expect_error("", {"--set: impact.velocty = 0.3 is not a known key", "did you mean 'velocity'?"},
                 {"impact.velocty=0.3"});
    expect_error("", {"--set: [contact.dampng] is not a known table", "did you mean 'damping'?"},
                 {"contact.dampng.alpha=0.3"});
    expect_error("", {"--set: [impakt] is not a known table", "did you mean 'impact'?"},
                 {"impakt.velocity=0.3"});
    expect_error("",
                 {"--set: contact.damping.alpa = 0.3 is not a known key", "did you mean 'alpha'?"},
                 {"contact.damping={ alpa = 0.3 }"});
}

TEST(SceneOverrides, OverrideIntoNonTableInFile) {
    expect_contains(error_of([] {
                        load_scene_string("impact = 3\n" + kParticle, "scene.toml",
                                          {"impact.velocity=0.3"});
                    }),
                    {"scene.toml: impact = 3 has the wrong type (integer): expected a table"});
}

TEST(SceneOverrides, DampingOverrideReplacesTheOtherKey) {
    // the file's alpha gives way to an overriding restitution, and vice versa
    const Scene a = load_scene_string(kParticle + "[contact.damping]\nalpha = 0.25\n", "scene.toml",
                                      {"contact.damping.restitution=0.9"});
    ASSERT_TRUE(a.contact.damping);
    EXPECT_EQ(a.contact.damping->restitution, 0.9);
    EXPECT_FALSE(a.contact.damping->alpha);
    const Scene b = load_scene_string(kParticle + "[contact.damping]\nrestitution = 0.5\n", "scene.toml",
                                      {"contact.damping.alpha=0"});
    EXPECT_EQ(b.contact.damping->alpha, 0.0);
    EXPECT_FALSE(b.contact.damping->restitution);
}

TEST(SceneOverrides, DampingBothFromOverrides) {
    expect_error("", {"[contact.damping] has both restitution = 0.9 (from --set) and alpha = 0.25 (from --set)",
                      "exactly one of them is allowed"},
                 {"contact.damping.restitution=0.9", "contact.damping.alpha=0.25"});
}

TEST(SceneOverrides, WithFile) {
    const Scene s =
        load_scene_file(data_path("good_full.toml"), {"contact.normal=jkr", "target.kind=sphere"});
    EXPECT_EQ(s.contact.normal, NormalModel::jkr);
    EXPECT_EQ(s.target.kind, TargetKind::sphere);
    EXPECT_DOUBLE_EQ(s.target.diameter, 20e-6);
}

// ---------------------------------------------------------------------------------------------
// Flight scenes: [fiber], [flow], [injection], [solver.flight]

const std::string kFiber = "[fiber]\ndiameter = 20e-6\n";

// A fresh directory under the system temp directory, removed (with its contents) at the end.
class TempDir {
public:
    TempDir() {
        std::random_device rd;
        path_ = std::filesystem::temp_directory_path() /
                ("fiberstick_test_scene_" + std::to_string(rd()) + "_" + std::to_string(rd()));
        std::filesystem::create_directories(path_);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path_, ec);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    const std::filesystem::path& path() const { return path_; }
    // Writes `text` to the file `name` inside the directory; returns its path.
    std::filesystem::path write(const std::string& name, const std::string& text) const {
        const std::filesystem::path p = path_ / name;
        std::filesystem::create_directories(p.parent_path());
        std::ofstream(p) << text;
        return p;
    }

private:
    std::filesystem::path path_;
};

// Changes the current directory for the lifetime of the object.
class ChangeDirectory {
public:
    explicit ChangeDirectory(const std::filesystem::path& to)
        : old_(std::filesystem::current_path()) {
        std::filesystem::current_path(to);
    }
    ~ChangeDirectory() {
        std::error_code ec;
        std::filesystem::current_path(old_, ec);
    }
    ChangeDirectory(const ChangeDirectory&) = delete;
    ChangeDirectory& operator=(const ChangeDirectory&) = delete;

private:
    std::filesystem::path old_;
};

const std::string kField = "x,y,ux,uy\n0,0,1,0\n";

TEST(SceneFlight, GoodFlightFileParsesEveryKey) {
    const std::string path = data_path("good_flight.toml");
    const Scene s = load_scene_file(path);
    EXPECT_EQ(s.source, path);
    ASSERT_TRUE(s.fiber.has_value());
    EXPECT_DOUBLE_EQ(s.fiber->diameter, 20e-6);
    EXPECT_DOUBLE_EQ(s.fiber->material.youngs_modulus, 7.0e10);
    EXPECT_DOUBLE_EQ(s.fiber->material.poisson_ratio, 0.22);
    EXPECT_DOUBLE_EQ(s.fiber->material.surface_energy, 0.03);
    EXPECT_DOUBLE_EQ(s.fiber->length, 2e-4);
    EXPECT_EQ(s.target.kind, TargetKind::fiber);
    EXPECT_DOUBLE_EQ(s.target.diameter, 20e-6);
    EXPECT_DOUBLE_EQ(s.target.material.youngs_modulus, 7.0e10);
    EXPECT_DOUBLE_EQ(s.target.material.poisson_ratio, 0.22);
    EXPECT_DOUBLE_EQ(s.target.material.surface_energy, 0.03);
    ASSERT_TRUE(s.flow.has_value());
    EXPECT_EQ(s.flow->model, FlowModel::happel);
    EXPECT_DOUBLE_EQ(s.flow->velocity, 0.5);
    EXPECT_DOUBLE_EQ(s.flow->solidity, 0.1);
    EXPECT_DOUBLE_EQ(s.flow->viscosity, 1.8e-5);
    EXPECT_DOUBLE_EQ(s.flow->gas_density, 1.18);
    EXPECT_DOUBLE_EQ(s.flow->mean_free_path, 6.8e-8);
    EXPECT_EQ(s.flow->drag, DragLaw::schiller_naumann);
    ASSERT_TRUE(s.flow->gravity.has_value());
    EXPECT_EQ(*s.flow->gravity, (std::array<double, 3>{0.0, 0.0, -9.81}));
    EXPECT_EQ(s.flow->file, "");
    EXPECT_EQ(s.flow->stokes_length, StokesLength::radius);
    EXPECT_EQ(s.injection.count, 250);
    EXPECT_EQ(s.injection.seed, 42u);
    ASSERT_TRUE(s.injection.window.has_value());
    EXPECT_DOUBLE_EQ(*s.injection.window, 3e-5);
    EXPECT_DOUBLE_EQ(s.solver.flight.rtol, 1e-7);
    EXPECT_DOUBLE_EQ(s.solver.flight.atol, 1e-9);
    EXPECT_EQ(s.solver.flight.max_steps, 20000);
    EXPECT_EQ(s.solver.flight.approach, FlightSolverSpec::Approach::cvode);
    EXPECT_EQ(s.solver.flight.near, FlightSolverSpec::Near::cvode);
    // the contact tables still apply
    EXPECT_EQ(s.contact.normal, NormalModel::hertz);
    EXPECT_DOUBLE_EQ(s.solver.contact.rtol, 1e-9);
}

TEST(SceneFlight, NoFlightTablesLeavesDefaults) {
    const Scene s = load_scene_string(kParticle, "<string>");
    const Scene defaults;
    EXPECT_FALSE(s.fiber.has_value());
    EXPECT_FALSE(s.flow.has_value());
    EXPECT_EQ(s.injection.count, defaults.injection.count);
    EXPECT_EQ(s.injection.seed, defaults.injection.seed);
    EXPECT_FALSE(s.injection.window.has_value());
    EXPECT_DOUBLE_EQ(s.solver.flight.rtol, defaults.solver.flight.rtol);
    EXPECT_DOUBLE_EQ(s.solver.flight.atol, defaults.solver.flight.atol);
    EXPECT_EQ(s.solver.flight.max_steps, defaults.solver.flight.max_steps);
}

TEST(SceneFlight, DefaultsOfFlightKeys) {
    const Scene s = parse(kFiber + "[flow]\n[injection]\n[solver.flight]\n");
    const FlowSpec d;
    ASSERT_TRUE(s.fiber.has_value());
    EXPECT_DOUBLE_EQ(s.fiber->length, 0.0);  // 0 = "40 particle diameters", decided later
    ASSERT_TRUE(s.flow.has_value());
    EXPECT_EQ(s.flow->model, FlowModel::kuwabara);
    EXPECT_DOUBLE_EQ(s.flow->velocity, d.velocity);
    EXPECT_DOUBLE_EQ(s.flow->solidity, d.solidity);
    EXPECT_DOUBLE_EQ(s.flow->viscosity, d.viscosity);
    EXPECT_DOUBLE_EQ(s.flow->gas_density, d.gas_density);
    EXPECT_DOUBLE_EQ(s.flow->mean_free_path, d.mean_free_path);
    EXPECT_EQ(s.flow->drag, DragLaw::stokes);
    ASSERT_TRUE(s.flow->gravity.has_value());
    EXPECT_EQ(*s.flow->gravity, (std::array<double, 3>{0.0, -9.81, 0.0}));
    EXPECT_EQ(s.flow->file, "");
    EXPECT_EQ(s.flow->stokes_length, StokesLength::diameter);
    EXPECT_EQ(s.injection.count, 1000);
    EXPECT_EQ(s.injection.seed, 1u);
    EXPECT_FALSE(s.injection.window.has_value());
    EXPECT_DOUBLE_EQ(s.solver.flight.rtol, 1e-8);
    EXPECT_DOUBLE_EQ(s.solver.flight.atol, 1e-10);
    EXPECT_EQ(s.solver.flight.max_steps, 1000000);
    EXPECT_EQ(s.solver.flight.approach, FlightSolverSpec::Approach::dop853);
    EXPECT_STREQ(to_string(s.solver.flight.approach), "dop853");
    EXPECT_THROW(parse(kFiber + "[flow]\n[solver.flight]\napproach = \"rk4\"\n"), InputError);
    EXPECT_EQ(s.solver.flight.near, FlightSolverSpec::Near::dop853);
    EXPECT_STREQ(to_string(s.solver.flight.near), "dop853");
    EXPECT_STREQ(to_string(FlightSolverSpec::Near::cvode), "cvode");
    try {
        parse(kFiber + "[flow]\n[solver.flight]\nnear = \"rk45\"\n");
        ADD_FAILURE() << "no error for near = rk45";
    } catch (const InputError& e) {
        // the message names the key and the allowed values
        EXPECT_NE(std::string(e.what()).find("solver.flight.near"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("dop853"), std::string::npos) << e.what();
    }
}

TEST(SceneFlight, FiberWithoutFlowIsAllowed) {
    const Scene s = parse(kFiber);
    EXPECT_TRUE(s.fiber.has_value());
    EXPECT_FALSE(s.flow.has_value());
}

TEST(SceneFlight, FiberSetsTheTarget) {
    const Scene s = parse("[fiber]\ndiameter = 3e-5\nyoungs_modulus = 7e10\npoisson_ratio = 0.2\n"
                          "surface_energy = 0.01\n");
    EXPECT_EQ(s.target.kind, TargetKind::fiber);
    EXPECT_DOUBLE_EQ(s.target.diameter, 3e-5);
    EXPECT_DOUBLE_EQ(s.target.material.youngs_modulus, 7e10);
    EXPECT_DOUBLE_EQ(s.target.material.poisson_ratio, 0.2);
    EXPECT_DOUBLE_EQ(s.target.material.surface_energy, 0.01);
}

TEST(SceneFlight, FiberMaterialDefaultsToParticleKeyByKey) {
    const Scene s = parse("[fiber]\ndiameter = 3e-5\npoisson_ratio = 0.2\n");
    ASSERT_TRUE(s.fiber.has_value());
    EXPECT_DOUBLE_EQ(s.fiber->material.poisson_ratio, 0.2);
    EXPECT_DOUBLE_EQ(s.fiber->material.youngs_modulus, 3.0e9);
    EXPECT_DOUBLE_EQ(s.fiber->material.surface_energy, 0.05);
    EXPECT_DOUBLE_EQ(s.target.material.poisson_ratio, 0.2);
    EXPECT_DOUBLE_EQ(s.target.material.youngs_modulus, 3.0e9);
    EXPECT_DOUBLE_EQ(s.target.material.surface_energy, 0.05);
}

TEST(SceneFlight, FiberNeedsDiameter) {
    expect_error("[fiber]\nlength = 1e-4\n",
                 {"scene.toml: fiber.diameter is missing: it is required when [fiber] is present, "
                  "allowed (0, inf)"});
}

TEST(SceneFlight, FlowWithoutFiber) {
    expect_error("[flow]\nvelocity = 1.0\n",
                 {"scene.toml: [flow] needs a [fiber] table (the fiber's diameter sets the flow)"});
    expect_file_error("bad_flight_flow_without_fiber.toml", {"[flow] needs a [fiber] table"});
    expect_error("", {"--set: [flow] needs a [fiber] table"}, {"flow.velocity=0.5"});
}

TEST(SceneFlight, FiberAndTargetBothDefineTheTarget) {
    const std::string message =
        "[fiber] and [target] both define the target: use [fiber] for flight scenes, [target] for "
        "single impacts";
    expect_error(kFiber + "[target]\nkind = \"fiber\"\ndiameter = 2e-5\n",
                 {"scene.toml: " + message});
    expect_error(kFiber + "[target]\n", {"scene.toml: " + message});  // even an empty [target]
    expect_file_error("bad_flight_fiber_and_target.toml", {message});
    expect_error(kFiber, {"--set: " + message}, {"target.kind=sphere"});
}

TEST(SceneFlight, Gravity) {
    const Scene off = parse(kFiber + "[flow]\ngravity = false\n");
    EXPECT_FALSE(off.flow->gravity.has_value());
    const Scene on = parse(kFiber + "[flow]\ngravity = [1, 2.5, -9.81]\n");
    ASSERT_TRUE(on.flow->gravity.has_value());
    EXPECT_EQ(*on.flow->gravity, (std::array<double, 3>{1.0, 2.5, -9.81}));
    expect_error(kFiber + "[flow]\ngravity = true\n",
                 {"scene.toml: flow.gravity = true is not allowed: use an array of 3 numbers "
                  "(m/s^2)",
                  "or false for no gravity"});
    expect_error(kFiber + "[flow]\ngravity = [0.0, -9.81]\n",
                 {"scene.toml: flow.gravity = ", "has 2 elements: expected an array of 3 numbers"});
    expect_error(kFiber + "[flow]\ngravity = [-9.81]\n", {"has 1 element: expected"});
    expect_error(kFiber + "[flow]\ngravity = [0.0, 0.0, 0.0, 1.0]\n", {"has 4 elements"});
    expect_error(kFiber + "[flow]\ngravity = []\n", {"has 0 elements"});
    expect_error(kFiber + "[flow]\ngravity = -9.81\n",
                 {"flow.gravity = -9.81 has the wrong type (floating-point): expected an array of "
                  "3 numbers"});
    expect_error(kFiber + "[flow]\ngravity = \"down\"\n",
                 {"flow.gravity = \"down\" has the wrong type (string)"});
    expect_error(kFiber + "[flow]\ngravity = [0.0, \"g\", 0.0]\n",
                 {"flow.gravity[1] = \"g\" has the wrong type (string): expected a number in "
                  "(-inf, inf)"});
    expect_error(kFiber + "[flow]\ngravity = [0.0, -inf, 0.0]\n",
                 {"flow.gravity[1] = -inf is out of range: allowed (-inf, inf)"});
    expect_error(kFiber + "[flow]\ngravity = [nan, 0.0, 0.0]\n",
                 {"flow.gravity[0] = nan is out of range"});
}

TEST(SceneFlight, Window) {
    EXPECT_FALSE(parse("[injection]\nwindow = \"auto\"\n").injection.window.has_value());
    EXPECT_DOUBLE_EQ(parse("[injection]\nwindow = 2e-5\n").injection.window.value_or(-1), 2e-5);
    EXPECT_DOUBLE_EQ(parse("[injection]\nwindow = 1\n").injection.window.value_or(-1), 1.0);
    expect_error("[injection]\nwindow = \"wide\"\n",
                 {"scene.toml: injection.window = \"wide\" is not an allowed value: allowed "
                  "\"auto\" or a number in (0, inf)"});
    expect_error("[injection]\nwindow = \"atuo\"\n", {"did you mean \"auto\"?"});
    expect_error("[injection]\nwindow = 0\n",
                 {"injection.window = 0 is out of range: allowed (0, inf)"});
    expect_error("[injection]\nwindow = inf\n", {"injection.window = inf is out of range"});
    expect_error("[injection]\nwindow = true\n",
                 {"injection.window = true has the wrong type (boolean): expected \"auto\" or a "
                  "number in (0, inf)"});
}

TEST(SceneFlight, GridRequiresFile) {
    expect_error(kFiber + "[flow]\nmodel = \"grid\"\n",
                 {"scene.toml: flow.file is missing: it is required for flow.model = \"grid\""});
    expect_file_error("bad_flight_grid_no_file.toml", {"flow.file is missing"});
    // other models do not need one
    EXPECT_EQ(parse(kFiber + "[flow]\nmodel = \"lamb\"\n").flow->file, "");
}

TEST(SceneFlight, GridFileMustExist) {
    const std::string path = data_path("bad_flight_grid_missing_file.toml");
    const std::string expected =
        (std::filesystem::path(path).parent_path() / "no_such_field.csv").string();
    expect_file_error("bad_flight_grid_missing_file.toml",
                      {"flow.file = \"no_such_field.csv\" does not exist (looked for \"" +
                       expected + "\")"});
    const TempDir dir;
    expect_error(kFiber + "[flow]\nmodel = \"grid\"\nfile = \"" + dir.path().string() + "\"\n",
                 {"is a directory"});
    expect_error(kFiber + "[flow]\nmodel = \"grid\"\nfile = \"\"\n",
                 {"flow.file = \"\" is empty"});
    expect_error(kFiber + "[flow]\nmodel = \"grid\"\nfile = 3\n",
                 {"flow.file = 3 has the wrong type (integer): expected a string"});
}

TEST(SceneFlight, GridFileRelativeToSceneDirectory) {
    const TempDir dir;
    const auto field = dir.write("fields/field.csv", kField);
    const auto scene = dir.write("scenes/grid.toml",
                                 kParticle + kFiber + "[flow]\nmodel = \"grid\"\nfile = \"../fields/field.csv\"\n");
    const Scene s = load_scene_file(scene.string());
    ASSERT_TRUE(s.flow.has_value());
    EXPECT_EQ(s.flow->model, FlowModel::grid);
    EXPECT_EQ(s.flow->file, (scene.parent_path() / "../fields/field.csv").string());
    EXPECT_TRUE(std::filesystem::equivalent(s.flow->file, field));
    // relative to the scene, not to the current directory
    const ChangeDirectory cd(dir.path() / "fields");
    const auto beside = dir.write("scenes/beside.toml",
                                  kParticle + kFiber + "[flow]\nmodel = \"grid\"\nfile = \"field.csv\"\n");
    expect_contains(error_of([&] { load_scene_file(beside.string()); }),
                    {"flow.file = \"field.csv\" does not exist",
                     (beside.parent_path() / "field.csv").string()});
}

TEST(SceneFlight, GridFileAbsoluteOrFromStringRelativeToCurrentDirectory) {
    const TempDir dir;
    const auto field = dir.write("field.csv", kField);
    EXPECT_EQ(parse(kFiber + "[flow]\nmodel = \"grid\"\nfile = \"" + field.string() + "\"\n")
                  .flow->file,
              field.string());
    const ChangeDirectory cd(dir.path());
    EXPECT_EQ(parse(kFiber + "[flow]\nmodel = \"grid\"\nfile = \"field.csv\"\n").flow->file,
              "field.csv");
    // a file given with another model is still checked (and kept)
    EXPECT_EQ(parse(kFiber + "[flow]\nmodel = \"uniform\"\nfile = \"field.csv\"\n").flow->file,
              "field.csv");
    expect_error(kFiber + "[flow]\nmodel = \"uniform\"\nfile = \"other.csv\"\n",
                 {"flow.file = \"other.csv\" does not exist"});
}

TEST(SceneFlight, RangesOfEveryNewNumericKey) {
    const std::string flow = kFiber + "[flow]\n";
    expect_error(flow + "solidity = 0\n",
                 {"scene.toml: flow.solidity = 0 is out of range: allowed (0, 0.5)"});
    expect_error(flow + "solidity = 0.5\n",
                 {"flow.solidity = 0.5 is out of range: allowed (0, 0.5)"});
    expect_error(flow + "velocity = 0.0\n",
                 {"flow.velocity = 0.0 is out of range: allowed (0, inf)"});
    expect_error(flow + "velocity = nan\n", {"flow.velocity = nan is out of range"});
    expect_error(flow + "velocity = inf\n", {"flow.velocity = inf is out of range"});
    expect_error(flow + "viscosity = -1e-5\n",
                 {"flow.viscosity = -1e-05 is out of range: allowed (0, inf)"});
    expect_error(flow + "gas_density = 0\n",
                 {"flow.gas_density = 0 is out of range: allowed (0, inf)"});
    expect_error(flow + "mean_free_path = -1e-9\n",
                 {"flow.mean_free_path = -1e-09 is out of range: allowed [0, inf)"});
    expect_error("[fiber]\ndiameter = 0\n",
                 {"fiber.diameter = 0 is out of range: allowed (0, inf)"});
    expect_error(kFiber + "length = 0\n", {"fiber.length = 0 is out of range: allowed (0, inf)"});
    expect_error(kFiber + "poisson_ratio = 0.5\n",
                 {"fiber.poisson_ratio = 0.5 is out of range: allowed [0, 0.5)"});
    expect_error(kFiber + "youngs_modulus = 0\n",
                 {"fiber.youngs_modulus = 0 is out of range: allowed (0, inf)"});
    expect_error(kFiber + "surface_energy = -0.1\n",
                 {"fiber.surface_energy = -0.1 is out of range: allowed [0, inf)"});
    expect_error("[injection]\ncount = 0\n",
                 {"injection.count = 0 is out of range: allowed [1, 1000000000]"});
    expect_error("[injection]\ncount = 1000000001\n",
                 {"injection.count = 1000000001 is out of range: allowed [1, 1000000000]"});
    expect_error("[injection]\nseed = -1\n",
                 {"injection.seed = -1 is out of range: allowed [0, inf)"});
    expect_error("[solver.flight]\nrtol = 1e-15\n",
                 {"solver.flight.rtol = 1e-15 is out of range: allowed [1e-14, 0.01]"});
    expect_error("[solver.flight]\nrtol = 0.1\n",
                 {"solver.flight.rtol = 0.1 is out of range: allowed [1e-14, 0.01]"});
    expect_error("[solver.flight]\natol = 0.0\n",
                 {"solver.flight.atol = 0.0 is out of range: allowed (0, 0.01]"});
    expect_error("[solver.flight]\nmax_steps = 9\n",
                 {"solver.flight.max_steps = 9 is out of range: allowed [10, inf)"});
}

TEST(SceneFlight, BoundaryValuesAccepted) {
    const Scene s = parse(kFiber +
                          "[flow]\nmean_free_path = 0\nsolidity = 0.4999\n"
                          "[injection]\ncount = 1000000000\nseed = 0\n"
                          "[solver.flight]\nrtol = 1e-14\natol = 1e-2\nmax_steps = 10\n");
    EXPECT_DOUBLE_EQ(s.flow->mean_free_path, 0.0);
    EXPECT_DOUBLE_EQ(s.flow->solidity, 0.4999);
    EXPECT_EQ(s.injection.count, 1000000000);
    EXPECT_EQ(s.injection.seed, 0u);
    EXPECT_DOUBLE_EQ(s.solver.flight.rtol, 1e-14);
    EXPECT_DOUBLE_EQ(s.solver.flight.atol, 1e-2);
    EXPECT_EQ(s.solver.flight.max_steps, 10);
    EXPECT_EQ(parse("[injection]\ncount = 1\nseed = 9223372036854775807\n").injection.seed,
              9223372036854775807u);
}

TEST(SceneFlight, WrongTypes) {
    expect_error("[injection]\ncount = 1e3\n",
                 {"injection.count = 1000.0 has the wrong type (floating-point): expected an "
                  "integer in [1, 1000000000]"});
    expect_error("[injection]\nseed = \"one\"\n",
                 {"injection.seed = \"one\" has the wrong type (string)"});
    expect_error(kFiber + "[flow]\nmodel = 2\n",
                 {"flow.model = 2 has the wrong type (integer): expected a string, allowed "
                  "\"uniform\", \"potential\", \"kuwabara\", \"happel\", \"lamb\", \"grid\""});
    expect_error(kFiber + "[flow]\nvelocity = \"fast\"\n",
                 {"flow.velocity = \"fast\" has the wrong type (string): expected a number in "
                  "(0, inf)"});
    expect_contains(error_of([] { load_scene_string("fiber = 3\n" + kParticle, "scene.toml"); }),
                    {"scene.toml: fiber = 3 has the wrong type (integer): expected a table"});
}

TEST(SceneFlight, EnumsOfEveryNewKey) {
    for (const auto& [name, model] :
         std::vector<std::pair<std::string, FlowModel>>{{"uniform", FlowModel::uniform},
                                                        {"potential", FlowModel::potential},
                                                        {"kuwabara", FlowModel::kuwabara},
                                                        {"happel", FlowModel::happel},
                                                        {"lamb", FlowModel::lamb}})
        EXPECT_EQ(parse(kFiber + "[flow]\nmodel = \"" + name + "\"\n").flow->model, model) << name;
    EXPECT_EQ(parse(kFiber + "[flow]\ndrag = \"stokes\"\n").flow->drag, DragLaw::stokes);
    EXPECT_EQ(parse(kFiber + "[flow]\nstokes_length = \"diameter\"\n").flow->stokes_length,
              StokesLength::diameter);
    expect_error(kFiber + "[flow]\ndrag = \"schiller\"\n",
                 {"flow.drag = \"schiller\" is not an allowed value: allowed \"stokes\", "
                  "\"schiller_naumann\""});
    expect_error(kFiber + "[flow]\ndrag = \"stoke\"\n", {"did you mean \"stokes\"?"});
    expect_error(kFiber + "[flow]\nstokes_length = \"radious\"\n",
                 {"flow.stokes_length = \"radious\"", "allowed \"diameter\", \"radius\"",
                  "did you mean \"radius\"?"});
}

TEST(SceneFlight, DidYouMean) {
    expect_error(kFiber + "[flow]\nsolidty = 0.05\n",
                 {"scene.toml: flow.solidty = 0.05 is not a known key; did you mean 'solidity'?",
                  "Allowed in [flow]: model, velocity, solidity, viscosity, gas_density, "
                  "mean_free_path, drag, gravity, file, stokes_length"});
    expect_error(kFiber + "[flow]\nmodel = \"kuwabra\"\n",
                 {"scene.toml: flow.model = \"kuwabra\" is not an allowed value: allowed "
                  "\"uniform\", \"potential\", \"kuwabara\", \"happel\", \"lamb\", \"grid\"; "
                  "did you mean \"kuwabara\"?"});
    expect_file_error("bad_flight_unknown_key.toml", {"did you mean 'solidity'?"});
    expect_file_error("bad_flight_enum.toml", {"did you mean \"kuwabara\"?"});
    expect_error("[flwo]\n", {"[flwo] is not a known table", "did you mean 'flow'?",
                              "[fiber], [flow], [injection]"});
    expect_error("[fibre]\n", {"[fibre] is not a known table", "did you mean 'fiber'?"});
    expect_error("[injection]\ncont = 10\n", {"did you mean 'count'?"});
    expect_error("[solver.flihgt]\n", {"did you mean 'flight'?"});
    expect_error("[solver.flight]\nmax_step = 10\n", {"did you mean 'max_steps'?"});
    expect_error(kFiber + "lenght = 1e-4\n", {"did you mean 'length'?"});
}

TEST(SceneFlight, Overrides) {
    const std::string base = kFiber + "[flow]\nvelocity = 2.0\n";
    const Scene s = parse(base, {"flow.velocity=0.5", "flow.gravity=false",
                                 "injection.window=1e-5", "flow.model=potential",
                                 "injection.count=10", "solver.flight.max_steps=100"});
    EXPECT_DOUBLE_EQ(s.flow->velocity, 0.5);
    EXPECT_FALSE(s.flow->gravity.has_value());
    EXPECT_DOUBLE_EQ(s.injection.window.value_or(-1), 1e-5);
    EXPECT_EQ(s.flow->model, FlowModel::potential);
    EXPECT_EQ(s.injection.count, 10);
    EXPECT_EQ(s.solver.flight.max_steps, 100);
    const Scene t = parse(base, {"flow.gravity=[0, 0, -9.81]", "injection.window=auto",
                                 "flow.drag=schiller_naumann", "flow.stokes_length=radius",
                                 "fiber.length=1e-4", "solver.flight.rtol=1e-6"});
    EXPECT_EQ(*t.flow->gravity, (std::array<double, 3>{0.0, 0.0, -9.81}));
    EXPECT_FALSE(t.injection.window.has_value());
    EXPECT_EQ(t.flow->drag, DragLaw::schiller_naumann);
    EXPECT_EQ(t.flow->stokes_length, StokesLength::radius);
    EXPECT_DOUBLE_EQ(t.fiber->length, 1e-4);
    EXPECT_DOUBLE_EQ(t.solver.flight.rtol, 1e-6);
    // --set can create the flight tables
    const Scene u = parse("", {"fiber.diameter=1e-5", "flow.solidity=0.2"});
    ASSERT_TRUE(u.fiber && u.flow);
    EXPECT_EQ(u.target.kind, TargetKind::fiber);
    EXPECT_DOUBLE_EQ(u.target.diameter, 1e-5);
    EXPECT_DOUBLE_EQ(u.flow->solidity, 0.2);
    // errors name --set
    expect_error(base, {"--set: flow.velocity = -0.5 is out of range: allowed (0, inf)"},
                 {"flow.velocity=-0.5"});
    expect_error(base, {"--set: flow.gravity = true is not allowed"}, {"flow.gravity=true"});
    expect_error(base, {"--set: flow.gravity[2] = \"x\" has the wrong type"},
                 {"flow.gravity=[0, 0, \"x\"]"});
    expect_error(base, {"--set: injection.window = \"wide\" is not an allowed value"},
                 {"injection.window=wide"});
    expect_error(base, {"--set: flow.model = \"kuwabra\"", "did you mean \"kuwabara\"?"},
                 {"flow.model=kuwabra"});
    expect_error(base, {"--set: flow.solidty = 0.1 is not a known key", "did you mean 'solidity'?"},
                 {"flow.solidty=0.1"});
    // a key left missing by an override is the file's (as for target.diameter)
    expect_error(base, {"scene.toml: flow.file is missing"}, {"flow.model=grid"});
}

TEST(SceneFlight, FileOverrideIsRelativeToCurrentDirectory) {
    const TempDir dir;
    dir.write("here/field.csv", kField);
    const auto scene = dir.write("scenes/grid.toml",
                                 kParticle + kFiber + "[flow]\nmodel = \"grid\"\nfile = \"nowhere.csv\"\n");
    const ChangeDirectory cd(dir.path() / "here");
    const Scene s = load_scene_file(scene.string(), {"flow.file=field.csv"});
    EXPECT_EQ(s.flow->file, "field.csv");
    expect_contains(error_of([&] { load_scene_file(scene.string(), {"flow.file=other.csv"}); }),
                    {"--set: flow.file = \"other.csv\" does not exist (looked for \"other.csv\")"});
    expect_contains(error_of([&] { load_scene_file(scene.string()); }),
                    {scene.string() + ": flow.file = \"nowhere.csv\" does not exist"});
}

TEST(SceneFlight, ToStringUsesSceneSpellings) {
    EXPECT_STREQ(to_string(FlowModel::uniform), "uniform");
    EXPECT_STREQ(to_string(FlowModel::potential), "potential");
    EXPECT_STREQ(to_string(FlowModel::kuwabara), "kuwabara");
    EXPECT_STREQ(to_string(FlowModel::happel), "happel");
    EXPECT_STREQ(to_string(FlowModel::lamb), "lamb");
    EXPECT_STREQ(to_string(FlowModel::grid), "grid");
    EXPECT_STREQ(to_string(DragLaw::stokes), "stokes");
    EXPECT_STREQ(to_string(DragLaw::schiller_naumann), "schiller_naumann");
    EXPECT_STREQ(to_string(StokesLength::diameter), "diameter");
    EXPECT_STREQ(to_string(StokesLength::radius), "radius");
}

}  // namespace
}  // namespace fiberstick
