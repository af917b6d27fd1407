// The command-line tool end to end: exit codes, messages and output keys.
#include "shell.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <nlohmann/json.hpp>

#include <array>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

namespace {

struct CliRun {
    int code;
    std::string out;  // stdout and stderr
};

CliRun run(const std::string& args) {
    const fiberstick::test::ShellRun r = fiberstick::test::run_shell(std::string(FIBERSTICK_BINARY) + " " + args + " 2>&1");
    return {r.code, r.out};
}

std::string scene(const std::string& name) { return std::string(FIBERSTICK_SOURCE_DIR) + "/scenes/" + name; }
std::string data(const std::string& name) { return std::string(FIBERSTICK_TEST_DATA_DIR) + "/" + name; }

}  // namespace

TEST(Cli, ImpactJsonHasTheDocumentedKeys) {
    const CliRun r = run("impact " + scene("polystyrene_on_glass.toml") + " --json");
    ASSERT_EQ(r.code, 0) << r.out;
    const auto j = nlohmann::json::parse(r.out);
    for (const char* k : {"outcome", "restitution", "contact_time", "max_overlap", "scales", "energy", "solver", "models"})
        EXPECT_TRUE(j.contains(k)) << k;
    for (const char* k : {"pull_off_force", "contact_radius_zero_load", "critical_overlap", "velocity_scale", "time_scale"})
        EXPECT_TRUE(j["scales"].contains(k)) << k;
    for (const char* k : {"initial_kinetic", "dashpot", "rupture", "first_contact", "final_kinetic", "residual"})
        EXPECT_TRUE(j["energy"].contains(k)) << k;
    for (const char* k : {"steps", "rhs_evals"}) EXPECT_TRUE(j["solver"].contains(k)) << k;
    EXPECT_TRUE(j["outcome"] == "rebound" || j["outcome"] == "stick");
    EXPECT_LE(std::abs(j["energy"]["residual"].get<double>()), 1e-8 * j["energy"]["initial_kinetic"].get<double>());
}

TEST(Cli, OverridesApply) {
    const CliRun slow = run("impact " + scene("polystyrene_on_glass.toml") + " --json --set impact.velocity=1e-4");
    ASSERT_EQ(slow.code, 0) << slow.out;
    EXPECT_EQ(nlohmann::json::parse(slow.out)["outcome"], "stick");
    const CliRun hertz = run("impact " + scene("polystyrene_on_glass.toml") + " --json --set contact.normal=hertz --set impact.velocity=2");
    ASSERT_EQ(hertz.code, 0) << hertz.out;
    EXPECT_NEAR(nlohmann::json::parse(hertz.out)["restitution"].get<double>(), 0.9, 1e-4);  // default scene: e = 0.9 dashpot
}

TEST(Cli, ReadableOutputNamesModelsAndReferences) {
    const CliRun r = run("impact " + scene("polystyrene_on_glass.toml"));
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("models and references"), std::string::npos);
    EXPECT_NE(r.out.find("Johnson, Kendall & Roberts"), std::string::npos);
    EXPECT_NE(r.out.find("restitution"), std::string::npos);
}

TEST(Cli, VcritJson) {
    const CliRun r = run("vcrit " + scene("polystyrene_on_glass.toml") + " --json");
    ASSERT_EQ(r.code, 0) << r.out;
    const auto j = nlohmann::json::parse(r.out);
    const double vc = j["critical_velocity"].get<double>();
    EXPECT_GT(vc, 0.0);
    // just below sticks, just above rebounds
    EXPECT_EQ(nlohmann::json::parse(run("impact " + scene("polystyrene_on_glass.toml") + " --json --set impact.velocity=" + std::to_string(vc * 0.999)).out)["outcome"], "stick");
    EXPECT_EQ(nlohmann::json::parse(run("impact " + scene("polystyrene_on_glass.toml") + " --json --set impact.velocity=" + std::to_string(vc * 1.001)).out)["outcome"], "rebound");
}

TEST(Cli, RestitutionCsv) {
    const std::string csv = ::testing::TempDir() + "fiberstick_restitution.csv";
    const CliRun r = run("restitution " + scene("polystyrene_on_glass.toml") + " --vmin 0.01 --vmax 100 --points 9 --csv " + csv);
    ASSERT_EQ(r.code, 0) << r.out;
    std::ifstream in(csv);
    std::string header, line;
    std::getline(in, header);
    EXPECT_EQ(header.rfind("velocity,outcome,restitution,contact_time,max_overlap", 0), 0u) << header;
    int rows = 0;
    while (std::getline(in, line)) ++rows;
    EXPECT_EQ(rows, 9);
}

TEST(Cli, EveryExampleSceneRuns) {
    for (const char* s : {"polystyrene_on_glass.toml", "silica_on_polymer_fiber.toml", "hertz_check.toml"}) {  // impact scenes
        const CliRun r = run("impact " + scene(s) + " --json");
        EXPECT_EQ(r.code, 0) << s << "\n" << r.out;
    }
}

TEST(Cli, BadInputExitsTwoWithAMessage) {
    struct Case { std::string args, must_contain; };
    const Case cases[] = {
        {"impact " + data("bad_unknown_key.toml"), "did you mean"},
        {"impact " + data("bad_poisson_range.toml"), "particle.poisson_ratio"},
        {"impact " + data("bad_damping_both.toml"), "exactly one"},
        {"impact " + data("bad_syntax.toml"), "bad_syntax.toml"},
        {"impact " + scene("polystyrene_on_glass.toml") + " --set particle.diameter=-1", "particle.diameter"},
        {"impact " + scene("polystyrene_on_glass.toml") + " --set contact.damping.restitution=1.5", "(0, 1]"},
        {"impact " + scene("polystyrene_on_glass.toml") + " --set particle.surface_energy=-0.1", "particle.surface_energy"},
        {"impact " + scene("polystyrene_on_glass.toml") + " --set impact.velcity=1", "did you mean"},
        {"impact /nonexistent/scene.toml", "/nonexistent/scene.toml"},
        {"restitution " + scene("polystyrene_on_glass.toml") + " --vmin 0 --vmax 1 --points 3", "--vmin"},
        {"vcrit " + scene("hertz_check.toml"), "no critical sticking velocity"},
        {"impact", "scene"},
        {"frobnicate", ""},
    };
    for (const Case& c : cases) {
        const CliRun r = run(c.args);
        EXPECT_EQ(r.code, 2) << c.args << "\n" << r.out;
        EXPECT_NE(r.out.find(c.must_contain), std::string::npos) << c.args << "\n" << r.out;
        EXPECT_EQ(r.out.find("nan"), std::string::npos) << r.out;
    }
}

TEST(Cli, NumericalFailureExitsThreeWithDiagnosis) {
    const CliRun r = run("impact " + scene("polystyrene_on_glass.toml") + " --set solver.contact.max_steps=10");
    EXPECT_EQ(r.code, 3) << r.out;
    EXPECT_NE(r.out.find("max_steps"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("state"), std::string::npos) << r.out;
}

TEST(Cli, HelpAndVersion) {
    EXPECT_EQ(run("--version").code, 0);
    EXPECT_NE(run("--version").out.find("fiberstick"), std::string::npos);
    for (const char* c : {"impact", "vcrit", "restitution"}) {
        const CliRun r = run(std::string(c) + " --help");
        EXPECT_EQ(r.code, 0) << c;
        EXPECT_NE(r.out.find("--set"), std::string::npos) << c;
    }
}

TEST(Cli, EfficiencyJsonHasTheDocumentedKeys) {
    const CliRun r = run("efficiency " + scene("kuwabara_fiber.toml") + " --json --set injection.count=200 --threads 2");
    ASSERT_EQ(r.code, 0) << r.out;
    const auto j = nlohmann::json::parse(r.out);
    for (const char* k : {"phi", "phi_ci", "stokes_diameter", "stokes_radius", "interception", "reynolds", "method"})
        EXPECT_TRUE(j.contains(k)) << k;
    EXPECT_NEAR(j["stokes_radius"].get<double>(), 2.0 * j["stokes_diameter"].get<double>(), 1e-12);
    EXPECT_NEAR(j["interception"].get<double>(), 0.25, 1e-12);
    const double phi = j["phi"].get<double>();
    EXPECT_GT(phi, 0.0);
    EXPECT_LE(j["phi_ci"][0].get<double>(), phi + 0.05);
    // the thread count never changes a result
    const CliRun one = run("efficiency " + scene("kuwabara_fiber.toml") + " --json --set injection.count=200 --threads 1");
    EXPECT_EQ(nlohmann::json::parse(one.out)["hits"], j["hits"]);
}

TEST(Cli, TrajectoryCsv) {
    const std::string csv = ::testing::TempDir() + "fiberstick_trajectory.csv";
    const CliRun r = run("trajectory " + scene("kuwabara_fiber.toml") + " --y0 5e-6 --csv " + csv);
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("fiber_contact"), std::string::npos) << r.out;
    std::ifstream in(csv);
    std::string header;
    std::getline(in, header);
    EXPECT_EQ(header, "t,x,y,z,vx,vy,vz");
}

TEST(Cli, FlightInputErrorsExitTwo) {
    EXPECT_EQ(run("efficiency " + scene("polystyrene_on_glass.toml")).code, 2);  // no [fiber]/[flow]
    const CliRun lamb = run("efficiency " + scene("kuwabara_fiber.toml") + " --set flow.model=lamb --set flow.velocity=5");
    EXPECT_EQ(lamb.code, 2) << lamb.out;
    EXPECT_NE(lamb.out.find("lamb"), std::string::npos) << lamb.out;
    const CliRun sol = run("efficiency " + scene("kuwabara_fiber.toml") + " --set flow.solidity=0.7");
    EXPECT_EQ(sol.code, 2) << sol.out;
    EXPECT_NE(sol.out.find("flow.solidity"), std::string::npos) << sol.out;
    EXPECT_EQ(run("trajectory " + scene("kuwabara_fiber.toml") + " --y0 1").code, 2);
    const CliRun wide = run("efficiency " + scene("kuwabara_fiber.toml") + " --set injection.window=1e-3");
    EXPECT_EQ(wide.code, 2) << wide.out;
    EXPECT_NE(wide.out.find("injection.window"), std::string::npos) << wide.out;
}
