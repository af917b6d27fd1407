// `fiberstick run` and `fiberstick sweep` end to end: outputs, conservation, thread independence,
// input errors before any work, Ctrl-C. Small particle counts (the whole file runs in seconds).
#include "shell.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct CliRun {
    int code;
    std::string out;  // stdout and stderr
    double seconds;
};

CliRun run(const std::string& args) {
    const auto t0 = Clock::now();
    const fiberstick::test::ShellRun r = fiberstick::test::run_shell(std::string(FIBERSTICK_BINARY) + " " + args + " 2>&1");
    return {r.code, r.out, std::chrono::duration<double>(Clock::now() - t0).count()};
}

std::string scene(const std::string& name) { return std::string(FIBERSTICK_SOURCE_DIR) + "/scenes/" + name; }

// A fresh folder per test (tests may run in parallel processes).
std::string fresh_dir(const std::string& name) {
    const fs::path d = fs::path(::testing::TempDir()) / ("fiberstick_run_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(d);
    return d.string();
}

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

std::vector<std::string> lines(const fs::path& p) {
    std::ifstream in(p);
    std::vector<std::string> v;
    for (std::string l; std::getline(in, l);) v.push_back(l);
    return v;
}

nlohmann::json summary(const std::string& dir) { return nlohmann::json::parse(slurp(fs::path(dir) / "summary.json")); }

const char* kSmall = " --set injection.count=200 --quiet";

void expect_consistent(const nlohmann::json& s, const std::string& dir) {
    const auto& c = s["counts"];
    const auto n = [&](const char* k) { return c[k].get<std::int64_t>(); };
    EXPECT_EQ(n("injected"), n("captured") + n("rebounded") + n("detached") + n("exited") + n("lost")) << c.dump();
    EXPECT_EQ(n("captured"), n("captured_on_fiber") + n("captured_on_deposit")) << c.dump();
    EXPECT_EQ(n("collided"), n("injected") - n("exited")) << c.dump();
    const double phi = s["phi"]["value"].get<double>(), h = s["h"]["value"].get<double>(), eta = s["eta"]["value"].get<double>();
    EXPECT_NEAR(eta, phi * h, 1e-12 * std::abs(phi * h));
    for (const char* k : {"phi", "h", "eta"}) {
        const double v = s[k]["value"].get<double>(), lo = s[k]["ci95"][0].get<double>(), hi = s[k]["ci95"][1].get<double>();
        EXPECT_LE(lo, v + 1e-15) << k;
        EXPECT_GE(hi, v - 1e-15) << k;
    }
    // deposit.csv: a header and one row per captured particle
    const auto dep = lines(fs::path(dir) / "deposit.csv");
    ASSERT_FALSE(dep.empty());
    EXPECT_EQ(dep[0].rfind("id,x,y,z,radius,parent,dendrite", 0), 0u) << dep[0];
    EXPECT_EQ(std::int64_t(dep.size()) - 1, n("captured"));
    EXPECT_EQ(s["deposit"]["total"].get<std::int64_t>(), n("captured"));
    // impacts.csv: a header and one row per impact
    const auto imp = lines(fs::path(dir) / "impacts.csv");
    ASSERT_FALSE(imp.empty());
    EXPECT_EQ(std::int64_t(imp.size()) - 1, n("impacts"));
    // particles.csv: a header and one row per injected particle, in order, with the summary's fates and
    // the loading a_f sum 1/w_k recomputed from the windows
    const auto par = lines(fs::path(dir) / "particles.csv");
    ASSERT_EQ(std::int64_t(par.size()) - 1, n("injected"));
    EXPECT_EQ(par[0], "particle,injection_y,injection_z,window,fate,contacts,deposit_id,moving_at_time_limit");
    std::map<std::string, std::int64_t> fates;
    double inverse_sum = 0.0;
    for (std::size_t i = 1; i < par.size(); ++i) {
        std::vector<std::string> f;
        std::stringstream ss(par[i]);
        for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
        ASSERT_EQ(f.size(), 8u) << par[i];
        EXPECT_EQ(std::stoll(f[0]), std::int64_t(i - 1));
        const double y = std::stod(f[1]), w = std::stod(f[3]);
        EXPECT_LE(std::abs(y), w) << par[i];
        inverse_sum += 1.0 / w;
        ++fates[f[4]];
        EXPECT_EQ(f[6] != "-1", f[4] == "captured") << par[i];
    }
    for (const char* k : {"captured", "rebounded", "detached", "exited", "lost"}) EXPECT_EQ(fates[k], n(k)) << k;
    const double a_f = s["fiber_radius"].get<double>();
    EXPECT_NEAR(s["projected_count"].get<double>(), a_f * inverse_sum, 1e-9 * a_f * inverse_sum);
}

}  // namespace

TEST(RunCli, WritesAllOutputsWithConsistentCounts) {
    const std::string dir = fresh_dir("outputs") + "/nested/run";  // parents are created
    const CliRun r = run("run " + scene("default.toml") + kSmall + " --out " + dir);
    ASSERT_EQ(r.code, 0) << r.out;
    for (const char* f : {"summary.json", "impacts.csv", "particles.csv", "deposit.csv", "deposit.vtp", "deposit_axial.svg",
                          "deposit_upstream.svg", "angular_distribution.svg"})
        EXPECT_TRUE(fs::is_regular_file(fs::path(dir) / f)) << f;
    for (const auto& e : fs::directory_iterator(dir))  // no temporaries or probe left behind
        EXPECT_NE(e.path().filename().string().front(), '.') << e.path();
    const auto s = summary(dir);
    for (const char* k : {"counts", "phi", "h", "eta", "stokes_diameter", "stokes_radius", "interception", "reynolds",
                          "adhesion_parameter", "adhesion_parameter_definition", "deposit", "pattern", "pattern_rule", "models",
                          "approximations", "scene", "overrides", "seed", "threads", "version", "timings", "interrupted",
                          "flight_method", "window", "window_initial", "window_final", "window_changes", "window_widens",
                          "collision_reach", "projected_count", "loading_reached"})
        EXPECT_TRUE(s.contains(k)) << k;
    for (const char* k : {"injected", "collided", "captured", "captured_on_fiber", "captured_on_deposit", "rebounded",
                          "detached", "exited", "lost", "impacts", "dislodging_hits", "moving_at_time_limit"})
        EXPECT_TRUE(s["counts"].contains(k)) << k;
    for (const char* k : {"angle_histogram", "front_fraction", "side_fraction", "rear_fraction", "dendrites",
                          "particles_per_dendrite_mean", "particles_per_dendrite_max", "height_mean", "height_max",
                          "chain_length_mean", "chain_length_max", "on_fiber", "on_deposit"})
        EXPECT_TRUE(s["deposit"].contains(k)) << k;
    for (const char* k : {"flight", "impact", "deposit", "total", "recomputed", "particles_per_second"})
        EXPECT_TRUE(s["timings"].contains(k)) << k;
    EXPECT_EQ(s["counts"]["injected"].get<int>(), 200);
    EXPECT_EQ(s["interrupted"], false);
    EXPECT_EQ(s["scene"], scene("default.toml"));
    EXPECT_EQ(s["overrides"], nlohmann::json::array({"injection.count=200"}));
    EXPECT_NEAR(s["stokes_radius"].get<double>(), 2.0 * s["stokes_diameter"].get<double>(), 1e-12);
    EXPECT_GT(s["counts"]["captured"].get<int>(), 0);
    expect_consistent(s, dir);
    const auto imp = lines(fs::path(dir) / "impacts.csv");
    EXPECT_EQ(imp[0],
              "particle,contact,target,target_id,position_angle,x,y,z,normal_speed,tangential_speed,outcome,restitution,"
              "tangential_restitution,initial_kinetic,external_work,dashpot,rupture,stored_in_contact,sliding,rolling,"
              "twisting,quasi_static,final_kinetic,residual,dislodging,double_contact");
    // the readable summary names the numbers and the files
    for (const char* k : {"phi", "eta", "Ad =", "pattern", "particles/s", "summary.json", "impacts.csv"})
        EXPECT_NE(r.out.find(k), std::string::npos) << k << "\n" << r.out;
}

// Small particles: the bare fiber's capture width is a tiny part of the auto window (its room of
// 0.05 a_f for the deposit's growth dominates), and the summary says so with the expected contacts.
TEST(RunCli, AutoWindowReportsTheBareCaptureWidth) {
    const std::string dir = fresh_dir("capture_width");
    const CliRun small = run("run " + scene("default.toml") + " --set injection.count=40 --set particle.diameter=0.3e-6 --out " + dir);
    ASSERT_EQ(small.code, 0) << small.out;
    const auto s = summary(dir);
    const double b = s["bare_capture_halfwidth"].get<double>(), w = s["window_initial"].get<double>();
    const double a_f = s["fiber_radius"].get<double>();
    EXPECT_GT(b, 0.0);
    EXPECT_NEAR(w, 1.2 * b + 0.05 * a_f, 1e-12 * w);  // auto_seeding_window
    EXPECT_LT(b, 0.05 * w);
    EXPECT_NE(small.out.find("NOTE: the bare fiber catches only"), std::string::npos) << small.out;
    EXPECT_NE(small.out.find("NOTE: Brownian diffusion is not modelled"), std::string::npos) << small.out;  // flow.md
    EXPECT_FALSE(s["brownian"]["modelled"].get<bool>());
    // the default particle: no such note; a given window: no capture width
    const CliRun big = run("run " + scene("default.toml") + " --set injection.count=20 --out " + dir);
    ASSERT_EQ(big.code, 0) << big.out;
    EXPECT_EQ(big.out.find("NOTE: the bare fiber catches only"), std::string::npos) << big.out;
    EXPECT_EQ(big.out.find("Brownian"), std::string::npos) << big.out;
    const auto sb = summary(dir);
    EXPECT_GT(sb["bare_capture_halfwidth"].get<double>(), 0.05 * sb["window"].get<double>());
    const CliRun given = run("run " + scene("default.toml") + " --set injection.count=20 --set injection.window=5e-6 --out " + dir);
    ASSERT_EQ(given.code, 0) << given.out;
    EXPECT_TRUE(summary(dir)["bare_capture_halfwidth"].is_null());
}

// The widening auto window is reported (each change, the harmonic mean the statistics use); a given
// window stays, and a NOTE says when collisions come from its outer part.
TEST(RunCli, WindowWideningIsReported) {
    const std::string dir = fresh_dir("widening");
    const CliRun r = run("run " + scene("default.toml") + " --set injection.count=300 --out " + dir);
    ASSERT_EQ(r.code, 0) << r.out;
    const auto s = summary(dir);
    EXPECT_TRUE(s["window_widens"].get<bool>());
    ASSERT_GE(s["window_changes"].size(), 1u);
    const double w0 = s["window_initial"].get<double>(), w1 = s["window_final"].get<double>(), w = s["window"].get<double>();
    EXPECT_GT(w1, w0);
    EXPECT_GT(w, w0);
    EXPECT_LT(w, w1);
    EXPECT_EQ(s["window_changes"].back()["window"].get<double>(), w1);
    EXPECT_NE(r.out.find("widened"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("NOTE: particles collided from as far out"), std::string::npos) << r.out;
    // a given window as narrow as the bare fiber's capture width: collisions at its edge
    const CliRun given = run("run " + scene("default.toml") + " --set injection.count=300 --set injection.window=5e-6 --out " + dir);
    ASSERT_EQ(given.code, 0) << given.out;
    const auto sg = summary(dir);
    EXPECT_FALSE(sg["window_widens"].get<bool>());
    EXPECT_TRUE(sg["window_changes"].empty());
    EXPECT_EQ(sg["window"].get<double>(), 5e-6);
    EXPECT_GT(sg["collision_reach"].get<double>(), 0.9);
    EXPECT_NE(given.out.find("NOTE: particles collided from as far out"), std::string::npos) << given.out;
    const CliRun loaded = run("run " + scene("default.toml") + " --set injection.count=300 --set injection.projected_count=100 --out " + dir);
    ASSERT_EQ(loaded.code, 0) << loaded.out;
    EXPECT_TRUE(summary(dir)["loading_reached"].get<bool>());
    EXPECT_NE(loaded.out.find("the run stopped there: injection.projected_count = 100"), std::string::npos) << loaded.out;
    EXPECT_EQ(loaded.out.find("interrupted"), std::string::npos) << loaded.out;
    const CliRun bad_loading = run("run " + scene("default.toml") + " --set injection.projected_count=0 --out " + dir);
    EXPECT_NE(bad_loading.code, 0);
    EXPECT_NE(bad_loading.out.find("injection.projected_count"), std::string::npos) << bad_loading.out;
    const CliRun bad_margin = run("run " + scene("default.toml") + " --set injection.widen_margin=1.1 --out " + dir);
    EXPECT_NE(bad_margin.code, 0);
    EXPECT_NE(bad_margin.out.find("injection.widen_margin = 1.1 is below injection.widen_trigger = 1.15"), std::string::npos)
        << bad_margin.out;
    // the rule's factors are the scene's, and summary.json says which
    const CliRun tight = run("run " + scene("default.toml") + " --set injection.count=300 --set injection.widen_trigger=1.05 "
                             "--set injection.widen_margin=1.1 --out " + dir);
    ASSERT_EQ(tight.code, 0) << tight.out;
    const auto st = summary(dir);
    EXPECT_EQ(st["window_rule"]["trigger"].get<double>(), 1.05);
    EXPECT_EQ(st["window_rule"]["margin"].get<double>(), 1.1);
    EXPECT_GT(st["window_changes"].size(), s["window_changes"].size());  // smaller steps, more of them
    const CliRun bad = run("run " + scene("default.toml") + " --set injection.widen=3 --out " + dir);
    EXPECT_NE(bad.code, 0);
    EXPECT_NE(bad.out.find("injection.widen"), std::string::npos) << bad.out;
}

TEST(RunCli, OutputsDoNotDependOnTheThreadCount) {
    std::vector<std::string> dirs;
    for (int t : {1, 2, 4}) {
        dirs.push_back(fresh_dir("threads" + std::to_string(t)));
        const CliRun r = run("run " + scene("default.toml") + kSmall + " --threads " + std::to_string(t) + " --out " + dirs.back());
        ASSERT_EQ(r.code, 0) << r.out;
    }
    auto deterministic = [](nlohmann::json j) {
        j.erase("timings");
        j.erase("threads");
        return j;
    };
    const auto s1 = summary(dirs[0]);
    for (std::size_t i = 1; i < dirs.size(); ++i) {
        for (const char* f : {"impacts.csv", "deposit.csv", "deposit.vtp", "deposit_axial.svg", "deposit_upstream.svg",
                              "angular_distribution.svg"})
            EXPECT_EQ(slurp(fs::path(dirs[0]) / f), slurp(fs::path(dirs[i]) / f)) << f << " differs for " << dirs[i];
        EXPECT_EQ(deterministic(s1), deterministic(summary(dirs[i]))) << dirs[i];
    }
}

// More threads than cores: said once, before the work (they only fly more histories ahead to be stale).
TEST(RunCli, MoreThreadsThanCoresAreNoted) {
    const unsigned cores = std::thread::hardware_concurrency();
    if (cores == 0) GTEST_SKIP() << "the core count is not known here";
    const std::string dir = fresh_dir("oversubscribed");
    const CliRun over = run("run " + scene("default.toml") + kSmall + " --threads " + std::to_string(cores + 1) + " --out " + dir);
    ASSERT_EQ(over.code, 0) << over.out;
    EXPECT_NE(over.out.find(fmt::format("NOTE: {} threads on {} cores", cores + 1, cores)), std::string::npos) << over.out;
    const CliRun fits = run("run " + scene("default.toml") + kSmall + " --threads " + std::to_string(cores) + " --out " + dir);
    ASSERT_EQ(fits.code, 0) << fits.out;
    EXPECT_EQ(fits.out.find("threads on"), std::string::npos) << fits.out;
}

TEST(RunCli, BuiltInDefaultSceneIsScenesDefaultToml) {
    const std::string from_file = fresh_dir("from_file"), built_in = fresh_dir("built_in");
    const CliRun a = run("run " + scene("default.toml") + kSmall + " --out " + from_file);
    const CliRun b = run(std::string("run") + kSmall + " --out " + built_in);
    ASSERT_EQ(a.code, 0) << a.out;
    ASSERT_EQ(b.code, 0) << b.out;
    EXPECT_NE(b.out.find("built-in default"), std::string::npos) << b.out;
    EXPECT_EQ(summary(built_in)["scene"], "built-in default");
    for (const char* f : {"impacts.csv", "deposit.csv"})
        EXPECT_EQ(slurp(fs::path(from_file) / f), slurp(fs::path(built_in) / f)) << f;
}

TEST(RunCli, BadInputExitsTwoBeforeAnyWork) {
    const std::string dir = fresh_dir("bad_key");
    const CliRun key = run("run " + scene("default.toml") + " --set flow.velocty=1 --out " + dir);
    EXPECT_EQ(key.code, 2) << key.out;
    EXPECT_NE(key.out.find("flow.velocty"), std::string::npos) << key.out;
    EXPECT_NE(key.out.find("did you mean"), std::string::npos) << key.out;
    EXPECT_FALSE(fs::exists(dir)) << "the output folder was created for a bad scene";
    EXPECT_LT(key.seconds, 5.0);

    const std::string file = fresh_dir("regular_file");
    { std::ofstream(file) << "not a folder\n"; }
    for (const std::string& out : {std::string("/proc/fiberstick"), file + "/sub", file}) {
        const CliRun r = run("run " + scene("default.toml") + " --out " + out);  // 5000 particles if it ran
        EXPECT_EQ(r.code, 2) << out << "\n" << r.out;
        EXPECT_NE(r.out.find("'" + out + "'"), std::string::npos) << r.out;
        EXPECT_LT(r.seconds, 5.0) << out;
        EXPECT_EQ(r.out.find("particles:"), std::string::npos) << "work was done:\n" << r.out;
    }
    const CliRun threads = run("run " + scene("default.toml") + " --threads -3 --out " + dir);
    EXPECT_EQ(threads.code, 2) << threads.out;
    EXPECT_NE(threads.out.find("--threads"), std::string::npos) << threads.out;
    const CliRun no_flow = run("run " + scene("polystyrene_on_glass.toml") + " --out " + dir);
    EXPECT_EQ(no_flow.code, 2) << no_flow.out;
    EXPECT_NE(no_flow.out.find("[flow]"), std::string::npos) << no_flow.out;
}

TEST(RunCli, InterruptWritesTheFinishedParticlesAndExits130) {
    const std::string dir = fresh_dir("interrupt");
    const std::string log = dir + ".log";
    const std::string bin = FIBERSTICK_BINARY, sc = scene("default.toml");
    std::vector<std::string> args = {bin, "run", sc, "--set", "injection.count=10000000", "--out", dir, "--threads", "1"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
        signal(SIGINT, SIG_DFL);
        const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        dup2(fd, 1);
        dup2(fd, 2);
        execv(argv[0], argv.data());
        _exit(127);
    }
    // wait for the start line (printed just before the handler is installed), then a little more
    const auto t0 = Clock::now();
    while (slurp(log).find("particles, seed") == std::string::npos && Clock::now() - t0 < std::chrono::seconds(20))
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    kill(pid, SIGINT);
    int status = 0;
    pid_t done = 0;
    while ((done = waitpid(pid, &status, WNOHANG)) == 0 && Clock::now() - t0 < std::chrono::seconds(40))
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (done == 0) {
        kill(pid, SIGKILL);
        waitpid(pid, &status, 0);
        FAIL() << "the run did not stop after SIGINT:\n" << slurp(log);
    }
    ASSERT_TRUE(WIFEXITED(status)) << slurp(log);
    EXPECT_EQ(WEXITSTATUS(status), 130) << slurp(log);
    const auto s = summary(dir);
    EXPECT_EQ(s["interrupted"], true);
    const auto injected = s["counts"]["injected"].get<std::int64_t>();
    EXPECT_GT(injected, 0);
    EXPECT_LT(injected, 10000000);
    expect_consistent(s, dir);
}

TEST(SweepCli, RowsInPointOrderForAnyThreadCount) {
    const std::string d1 = fresh_dir("sweep1"), d3 = fresh_dir("sweep3");
    const std::string args = "sweep " + scene("default.toml") + " --vary flow.velocity=0.5:2:3:log --set injection.count=100 --quiet";
    const CliRun a = run(args + " --threads 1 --out " + d1);
    const CliRun b = run(args + " --threads 3 --out " + d3);
    ASSERT_EQ(a.code, 0) << a.out;
    ASSERT_EQ(b.code, 0) << b.out;
    const auto rows = lines(fs::path(d1) / "sweep.csv");
    ASSERT_EQ(rows.size(), 4u);
    EXPECT_EQ(rows[0],
              "flow.velocity,injected,collided,captured,eta,eta_low,eta_high,phi,phi_low,phi_high,h,h_low,h_high,"
              "stokes_diameter,stokes_radius,adhesion_parameter,interception,reynolds,pattern,h_first_contact,"
              "h_first_contact_low,h_first_contact_high,projected_count,window");
    EXPECT_EQ(rows[1].rfind("0.5,100,", 0), 0u) << rows[1];
    EXPECT_EQ(rows[2].rfind("1,100,", 0), 0u) << rows[2];
    EXPECT_EQ(rows[3].rfind("2,100,", 0), 0u) << rows[3];
    EXPECT_EQ(slurp(fs::path(d1) / "sweep.csv"), slurp(fs::path(d3) / "sweep.csv"));
    // fewer points than threads: the spare threads fly each point's histories ahead, same rows
    const std::string e1 = fresh_dir("sweep_one1"), e2 = fresh_dir("sweep_one2");
    const std::string one = "sweep " + scene("default.toml") + " --vary flow.velocity=1:1:1 --set injection.count=200 --quiet";
    const CliRun c = run(one + " --threads 1 --out " + e1), d = run(one + " --threads 2 --out " + e2);
    ASSERT_EQ(c.code, 0) << c.out;
    ASSERT_EQ(d.code, 0) << d.out;
    EXPECT_NE(d.out.find("2 threads (2 per point)"), std::string::npos) << d.out;
    EXPECT_EQ(slurp(fs::path(e1) / "sweep.csv"), slurp(fs::path(e2) / "sweep.csv"));
}

TEST(SweepCli, BadAxesExitTwoBeforeAnyRun) {
    const std::string dir = fresh_dir("sweep_bad");
    struct Case {
        std::string vary, must_contain;
    };
    const Case cases[] = {
        {"flow.velocty=0.5:2:3", "did you mean"},
        {"flow.velocity=0:2:3:log", "START > 0"},
        {"flow.velocity=1:2:0", "N '0'"},
        {"flow.velocity=1:2", "KEY=START:STOP:N"},
        {"flow.velocity=1:2:3:cubic", "log, lin"},
        {"flow.model=1:2:2", "flow.model"},
        {"flow.velocity=-1:2:3", "flow.velocity"},  // -1 m/s: the parser's range error
    };
    for (const Case& c : cases) {
        const CliRun r = run("sweep " + scene("default.toml") + " --vary " + c.vary + " --out " + dir);
        EXPECT_EQ(r.code, 2) << c.vary << "\n" << r.out;
        EXPECT_NE(r.out.find(c.must_contain), std::string::npos) << c.vary << "\n" << r.out;
        EXPECT_LT(r.seconds, 5.0) << c.vary;
    }
    EXPECT_FALSE(fs::exists(fs::path(dir) / "sweep.csv"));
}

// deposition.md section 5: deposits never overlap the fiber or each other beyond the contact overlap
// that holds them, and a particle touches a deposit at centre distance r_p + r_d (the flight re-queries
// its index before it can reach a sphere it does not watch; a post-stick roll stops at the bodies it
// runs into, in the contact episode as in the quasi-static model). 3000 particles: a dense deposit
// whose crevices between deposits catch particles (before the fixes: overlaps up to 0.7 r_p).
TEST(RunCli, DepositsDoNotOverlap) {
    const std::string dir = fresh_dir("overlap");
    const CliRun r = run("run " + scene("default.toml") + " --set injection.count=3000 --threads 2 --quiet --out " + dir);
    ASSERT_EQ(r.code, 0) << r.out;
    const auto s = summary(dir);
    const double L = s["segment_length"].get<double>(), rf = s["fiber_radius"].get<double>();
    struct P {
        double x, y, z, r;
    };
    std::vector<P> ps;
    const auto dep = lines(fs::path(dir) / "deposit.csv");
    for (std::size_t i = 1; i < dep.size(); ++i) {
        P p{};
        int id = 0;
        ASSERT_EQ(std::sscanf(dep[i].c_str(), "%d,%lf,%lf,%lf,%lf", &id, &p.x, &p.y, &p.z, &p.r), 5) << dep[i];
        ps.push_back(p);
    }
    auto distance = [&](double x, double y, double z, const P& q) {
        double dz = z - q.z;
        dz -= L * std::round(dz / L);
        return std::sqrt((x - q.x) * (x - q.x) + (y - q.y) * (y - q.y) + dz * dz);
    };
    double worst = 0.0;  // in particle radii
    for (std::size_t i = 0; i < ps.size(); ++i) {
        worst = std::max(worst, (rf + ps[i].r - std::hypot(ps[i].x, ps[i].y)) / ps[i].r);
        for (std::size_t j = 0; j < i; ++j)
            worst = std::max(worst, (ps[i].r + ps[j].r - distance(ps[i].x, ps[i].y, ps[i].z, ps[j])) / ps[i].r);
    }
    // (nm-scale overlaps remain where a particle stopped against a neighbour: the switch to the
    // quasi-static model sets the overlap with its holder to the equilibrium one, moving the centre
    // by the normal oscillation's amplitude; 0.01 r_p is 15 nm here)
    EXPECT_LT(worst, 0.01) << "largest overlap, in particle radii";
    const auto imp = lines(fs::path(dir) / "impacts.csv");
    int bad = 0, hits = 0;
    for (std::size_t i = 1; i < imp.size(); ++i) {
        long particle = 0, target_id = 0;
        int contact = 0;
        char target[16] = {};
        double angle = 0, x = 0, y = 0, z = 0;
        if (std::sscanf(imp[i].c_str(), "%ld,%d,%15[a-z],%ld,%lf,%lf,%lf,%lf", &particle, &contact, target, &target_id, &angle,
                        &x, &y, &z) != 8 || std::string(target) != "deposit")
            continue;
        ++hits;
        const P& q = ps.at(std::size_t(target_id));
        const double d = distance(x, y, z, q) / (2 * q.r);  // equal spheres
        if (std::abs(d - 1.0) > 1e-3) ++bad;
    }
    EXPECT_EQ(bad, 0) << "of " << hits << " deposit contacts, found away from the touching distance";
}
