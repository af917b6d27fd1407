// fiberstick command-line tool. Exit codes: 0 ok, 2 bad input (scene, override, option),
// 3 numerical failure (with the solver's diagnosis), 4 unexpected internal error.
#include "core/errors.hpp"
#include "core/scene.hpp"
#include "fiberstick_version.hpp"
#include "impact/impact_map.hpp"
#include "impact/oblique_impact.hpp"
#include "impact/single_impact.hpp"
#include "bench.hpp"
#include "oblique_report.hpp"
#include "flight_commands.hpp"
#include "run_commands.hpp"
#include "report.hpp"

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <iostream>
#include <string>
#include <vector>

using namespace fiberstick;
using nlohmann::json;

namespace {

struct SceneArgs {
    std::string file;
    std::vector<std::string> overrides;
};

void add_scene_args(CLI::App* cmd, SceneArgs& a) {
    cmd->add_option("scene", a.file, "scene file (TOML, SI units)")->required();
    cmd->add_option("--set", a.overrides, "override a scene key, e.g. --set impact.velocity=0.3 (repeatable)")
        ->type_name("KEY=VALUE")
        ->expected(1)
        ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
}

void print_json(const json& j) { std::cout << j.dump(2) << '\n'; }

// The impact maps, when the scene's impact.mode uses them: loaded from the cache directory or
// built there once (progress on stderr).
std::unique_ptr<impact::MapStore> maps_for(const Scene& scene) {
    if (scene.impact.mode == ImpactMode::integrate) return nullptr;
    auto store = std::make_unique<impact::MapStore>(impact::MapStore::default_directory());
    store->set_progress([last = -1](int done, int total) mutable {
        const int pct = 100 * done / std::max(total, 1);
        if (pct / 10 != last / 10) {
            std::cerr << fmt::format("fiberstick: building the impact map (once; cached in {}): {}%\n",
                                     impact::MapStore::default_directory().string(), pct);
            last = pct;
        }
    });
    return store;
}

// The scene's constant external load (impact.external), in the impact frame.
std::optional<impact::ConstantLoad> scene_load(const Scene& scene) {
    if (!scene.impact.external) return std::nullopt;
    impact::Load l;
    for (int i = 0; i < 3; ++i) l.force[i] = scene.impact.external->force[i], l.torque[i] = scene.impact.external->torque[i];
    return impact::ConstantLoad(l);
}

// The approach angles of a command: --angle values, else the scene's impact.angle.
std::vector<double> angles_of(const Scene& scene, const std::vector<double>& cli) {
    for (double a : cli)
        if (!(a >= 0.0 && a < 90.0))
            throw InputError(fmt::format("--angle {} is out of range: allowed [0, 90) degrees", a));
    return cli.empty() ? std::vector<double>{scene.impact.angle} : cli;
}

// True when an impact needs the 3-D engine: an angle, a spin or an external load.
bool needs_oblique(const Scene& scene, double angle) { return angle != 0.0 || scene.impact.oblique(); }

struct ObliqueRun {
    impact::ObliqueResult result;
    app::ObliqueSummary summary;
};
ObliqueRun run_oblique(const Scene& scene, const impact::ContactSetup& setup, double velocity, double angle) {
    const impact::TargetGeometry target = impact::impact_frame_target(scene);
    const impact::ParticleState touch = impact::impact_frame_touch(scene, velocity, angle);
    const auto load = scene_load(scene);
    ObliqueRun o;
    o.result = impact::resolve_oblique_impact(setup, target, touch, load ? &*load : nullptr, scene.solver.contact);
    o.summary = app::summarise(o.result, touch, target, angle);
    return o;
}

int cmd_impact(const SceneArgs& a, bool as_json, const std::vector<double>& cli_angles) {
    const Scene scene = load_scene_file(a.file, a.overrides);
    const impact::ContactSetup setup = impact::make_contact_setup(scene);
    const ContactSolverSpec& sol = scene.solver.contact;
    const std::vector<double> angles = angles_of(scene, cli_angles);
    json all = json::array();
    for (double angle : angles) {
        json j;
        if (needs_oblique(scene, angle)) {
            if (scene.impact.mode == ImpactMode::map)
                throw InputError("impact.mode = \"map\": the impact maps cover normal impacts only; an oblique impact "
                                 "(impact.angle, impact.spin or [impact.external]) is integrated: use \"integrate\" or \"auto\"");
            const ObliqueRun o = run_oblique(scene, setup, scene.impact.velocity, angle);
            if (as_json) j = app::to_json(o.result, o.summary, setup, sol);
            else
                std::cout << fmt::format("fiberstick impact: {} (oblique impact on a {} target)\n", scene.source,
                                         to_string(scene.target.kind))
                          << app::readable(o.result, o.summary, setup, sol);
        } else {
            const auto maps = maps_for(scene);
            const impact::ImpactResult r =
                impact::resolve_normal_impact(setup, scene.impact.velocity, sol, scene.impact.mode, maps.get());
            if (as_json) {
                j = app::to_json(r, setup, sol, scene.impact.mode);
                j["angle"] = 0.0;
            } else {
                std::cout << fmt::format("fiberstick impact: {} (normal impact on a {} target)\n", scene.source,
                                         to_string(scene.target.kind))
                          << app::readable(r, setup, sol, scene.impact.mode);
            }
        }
        if (as_json) {
            j["scene"] = scene.source;
            j["version"] = FIBERSTICK_VERSION;
            all.push_back(j);
        }
    }
    if (as_json) print_json(angles.size() == 1 ? all[0] : all);
    return 0;
}

int cmd_vcrit(const SceneArgs& a, bool as_json, double tol) {
    const Scene scene = load_scene_file(a.file, a.overrides);
    const impact::ContactSetup setup = impact::make_contact_setup(scene);
    const ContactSolverSpec& sol = scene.solver.contact;
    const impact::CriticalVelocity vc = impact::critical_velocity(setup, sol, tol);
    if (as_json) {
        json j = app::to_json(setup);
        j["critical_velocity"] = vc.velocity;
        j["critical_velocity_normalised"] = vc.normalised;
        j["undamped_closed_form"] = vc.undamped_closed_form;
        j["relative_tolerance"] = vc.relative_tolerance;
        j["episodes"] = vc.episodes;
        j["models"] = app::models_json(setup, sol);
        j["scene"] = scene.source;
        j["version"] = FIBERSTICK_VERSION;
        print_json(j);
    } else {
        std::cout << fmt::format("fiberstick vcrit: {}\n", scene.source)
                  << fmt::format("critical sticking velocity  v_c = {:.10g} m/s  (= {:.10g} v*, relative tolerance {:g}, {} episodes)\n",
                                 vc.velocity, vc.normalised, vc.relative_tolerance, vc.episodes)
                  << fmt::format("undamped closed form        v_c = {:.10g} m/s\n", vc.undamped_closed_form)
                  << app::readable_setup(setup) << app::readable_models(setup, sol);
    }
    return 0;
}

int cmd_restitution(const SceneArgs& a, double vmin, double vmax, int points, const std::string& csv_path,
                    const std::vector<double>& cli_angles) {
    if (!(vmin > 0.0) || !(vmax >= vmin) || !std::isfinite(vmax))
        throw InputError(fmt::format("restitution: need 0 < --vmin <= --vmax (finite), got --vmin {} --vmax {}", vmin, vmax));
    if (points < 1 || points > 1000000)
        throw InputError(fmt::format("restitution: --points {} is out of range: allowed [1, 1000000]", points));
    const Scene scene = load_scene_file(a.file, a.overrides);
    const impact::ContactSetup setup = impact::make_contact_setup(scene);
    const ContactSolverSpec& sol = scene.solver.contact;
    const std::vector<double> angles = angles_of(scene, cli_angles);
    const auto maps = maps_for(scene);

    std::ofstream csv;
    if (!csv_path.empty()) {
        csv.open(csv_path);
        if (!csv) throw InputError(fmt::format("restitution: cannot write --csv file '{}'", csv_path));
        csv << "velocity,outcome,restitution,contact_time,max_overlap,initial_kinetic,first_contact,dashpot,"
               "rupture,stored_in_contact,final_kinetic,residual,path,error_restitution,"
               "angle,tangential_restitution,rebound_angle,exit_spin,sliding,rolling,twisting,external_work\n";
    }
    std::cout << fmt::format("fiberstick restitution: {}\n", scene.source) << app::readable_setup(setup);
    if (setup.law == NormalModel::jkr) {
        ContactSolverSpec quick = sol;
        const impact::CriticalVelocity vc = impact::critical_velocity(setup, quick, 1e-8);
        std::cout << fmt::format("critical sticking velocity v_c = {:.8g} m/s (normal impact)\n", vc.velocity);
    }
    std::cout << fmt::format("{:>7} {:>14} {:>17} {:>13} {:>13} {:>10} {:>14} {:>11}\n", "angle", "velocity_m/s", "outcome",
                             "restitution", "tangential_e", "rebound", "contact_time_s", "residual/E");
    for (double angle : angles) {
        for (int i = 0; i < points; ++i) {
            const double v = points == 1 ? vmin : vmin * std::pow(vmax / vmin, double(i) / (points - 1));
            std::string row;
            try {
                if (needs_oblique(scene, angle)) {
                    if (scene.impact.mode == ImpactMode::map)
                        throw InputError("impact.mode = \"map\" covers normal impacts only: oblique impacts are integrated");
                    const ObliqueRun o = run_oblique(scene, setup, v, angle);
                    const auto& r = o.result;
                    const auto& e = r.energy;
                    const auto& sm = o.summary;
                    const double rel = e.reference > 0 ? e.residual / e.reference : 0.0;
                    std::cout << fmt::format("{:>7g} {:>14.6e} {:>17} {:>13.9f} {:>13} {:>10} {:>14.6e} {:>11.1e}\n", angle, v,
                                             impact::to_string(r.outcome), sm.normal_restitution,
                                             sm.tangential_restitution ? fmt::format("{:.9f}", *sm.tangential_restitution) : "-",
                                             sm.rebound_angle ? fmt::format("{:.4f}", *sm.rebound_angle) : "-",
                                             r.contact_time, rel);
                    if (csv)
                        row = fmt::format(
                            "{:.17g},{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},integrate,{:.3g},"
                            "{:.17g},{},{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n",
                            v, impact::to_string(r.outcome), sm.normal_restitution, r.contact_time, r.max_overlap,
                            e.initial_kinetic, e.first_contact, e.dashpot, e.rupture, e.stored_in_contact, e.final_kinetic,
                            e.residual, std::abs(rel), angle,
                            sm.tangential_restitution ? fmt::format("{:.17g}", *sm.tangential_restitution) : "",
                            sm.rebound_angle ? fmt::format("{:.17g}", *sm.rebound_angle) : "", r.exit.spin.y(), e.sliding,
                            e.rolling, e.twisting, e.external_work);
                } else {
                    const impact::ImpactResult r = impact::resolve_normal_impact(setup, v, sol, scene.impact.mode, maps.get());
                    const auto& e = r.energy;
                    std::cout << fmt::format("{:>7g} {:>14.6e} {:>17} {:>13.9f} {:>13} {:>10} {:>14.6e} {:>11.1e}\n", angle, v,
                                             impact::to_string(r.outcome), r.restitution, "-", "-", r.contact_time,
                                             e.residual / e.reference);
                    if (csv)
                        row = fmt::format(
                            "{:.17g},{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{},{:.3g},"
                            "0,,{},0,0,0,0,0\n",
                            v, impact::to_string(r.outcome), r.restitution, r.contact_time, r.max_overlap,
                            e.initial_kinetic, e.first_contact, e.dashpot, e.rupture, e.stored_in_contact,
                            e.final_kinetic, e.residual, impact::to_string(r.path), r.error.restitution,
                            r.outcome == impact::Outcome::rebound ? "0" : "");
                }
            } catch (const NumericalError& e) {
                throw NumericalError(fmt::format("at velocity {:.9g} m/s, angle {} deg (rows before it are written): {}", v,
                                                 angle, e.what()));
            }
            if (csv) {
                csv << row;
                csv.flush();
            }
        }
    }
    if (csv) std::cout << fmt::format("wrote {}\n", csv_path);
    std::cout << app::readable_models(setup, sol, scene.impact.mode);
    return 0;
}

int cmd_map(bool as_json) {
    impact::MapStore store(impact::MapStore::default_directory());
    store.set_progress([last = -1](int done, int total) mutable {
        const int pct = 100 * done / std::max(total, 1);
        if (pct / 10 != last / 10) std::cerr << fmt::format("fiberstick: building an impact map: {}%\n", pct), last = pct;
    });
    json j = json::array();
    std::string text = fmt::format("impact maps in {} (set FIBERSTICK_MAP_DIR to move them)\n",
                                   impact::MapStore::default_directory().string());
    for (RuptureRule rule : {RuptureRule::critical_overlap, RuptureRule::max_tension}) {
        const impact::JkrImpactMap& m = store.jkr(rule);
        const auto c = m.certificate();
        const impact::MapGrid& g = m.grid();
        j.push_back({{"rupture", to_string(rule)},
                     {"file", store.file_for(rule).string()},
                     {"event", store.last_event()},
                     {"build_seconds", m.build_seconds()},
                     {"alpha_range", {0.0, g.alpha_max}},
                     {"grid", g.describe()},
                     {"certified_error_restitution_max", c.restitution},
                     {"certified_error_contact_time_max", c.contact_time},
                     {"certified_error_max_overlap_max", c.max_overlap},
                     {"certified_error_critical_speed_max", c.critical_speed},
                     {"rebound_cells_within_1e-6", m.fraction_certified(1e-6)},
                     {"rebound_cells_within_1e-8", m.fraction_certified(1e-8)}});
        text += fmt::format(  // cells are log-spaced in p0 - p_c: this is a fraction of the map, not of speeds
       
            "  {}: {} ({}; built in {:.1f} s)\n    alpha in [0, {}]; largest certificates over all cells: e {:.2e}, contact time "
            "{:.2e}, max overlap {:.2e}, p_c {:.2e} (relative), next to v_c where auto integrates;\n"
            "    rebound cells certified to 1e-6 in e, contact time and overlap: {:.1f}%, to 1e-8: {:.1f}%\n",
            to_string(rule), store.file_for(rule).string(), store.last_event().substr(0, store.last_event().find(' ')),
            m.build_seconds(), g.alpha_max, c.restitution, c.contact_time, c.max_overlap, c.critical_speed,
            100 * m.fraction_certified(1e-6), 100 * m.fraction_certified(1e-8));
    }
    if (as_json) print_json(j);
    else std::cout << text;
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"fiberstick: adhesive particle impacts on filter fibers (JKR contact, SI units)", "fiberstick"};
    app.set_version_flag("--version", std::string("fiberstick ") + FIBERSTICK_VERSION);
    app.require_subcommand(1);

    SceneArgs impact_args, vcrit_args, rest_args;
    bool impact_json = false, vcrit_json = false;
    double vcrit_tol = 1e-8, vmin = 0.0, vmax = 0.0;
    int points = 0;
    std::string csv_path;

    std::vector<double> impact_angles, rest_angles;
    CLI::App* impact_cmd = app.add_subcommand(
        "impact", "one impact of the scene's particle on its target (normal, or oblique in 3-D with --angle)");
    add_scene_args(impact_cmd, impact_args);
    impact_cmd->add_flag("--json", impact_json, "print the result as JSON (an array for several angles)");
    impact_cmd->add_option("--angle", impact_angles, "approach angle(s) to the surface normal, degrees in [0, 90); "
                                                     "comma-separated for a sweep (default: impact.angle)")
        ->delimiter(',');

    CLI::App* vcrit_cmd = app.add_subcommand("vcrit", "critical sticking velocity (m/s) of the scene's contact");
    add_scene_args(vcrit_cmd, vcrit_args);
    vcrit_cmd->add_flag("--json", vcrit_json, "print the result as JSON");
    vcrit_cmd->add_option("--rtol", vcrit_tol, "relative tolerance on v_c")->capture_default_str();

    CLI::App* rest_cmd = app.add_subcommand("restitution", "restitution e(v) on a log grid of approach speeds");
    add_scene_args(rest_cmd, rest_args);
    rest_cmd->add_option("--vmin", vmin, "smallest approach speed, m/s")->required();
    rest_cmd->add_option("--vmax", vmax, "largest approach speed, m/s")->required();
    rest_cmd->add_option("--points", points, "number of speeds (log spaced)")->required();
    rest_cmd->add_option("--csv", csv_path, "also write the curve to this CSV file");
    rest_cmd->add_option("--angle", rest_angles, "approach angle(s) to the surface normal, degrees in [0, 90); "
                                                 "comma-separated: one curve per angle (default: impact.angle)")
        ->delimiter(',');

    SceneArgs eff_args, traj_args;
    app::EfficiencyOptions eff_opt;
    CLI::App* eff_cmd = app.add_subcommand("efficiency", "collision efficiency phi of the scene's particle on its fiber");
    add_scene_args(eff_cmd, eff_args);
    eff_cmd->add_flag("--json", eff_opt.json, "print the result as JSON");
    eff_cmd->add_option("--method", eff_opt.method, "bisection | monte_carlo | both")->capture_default_str();
    eff_cmd->add_option("--threads", eff_opt.threads, "threads for Monte Carlo (0: all cores; results do not depend on it)")
        ->capture_default_str();
    eff_cmd->add_option("--tolerance", eff_opt.tolerance, "limiting-trajectory tolerance on psi, in U0 a_f")->capture_default_str();
    double y0 = 0.0;
    std::string traj_csv;
    CLI::App* traj_cmd = app.add_subcommand("trajectory", "one particle trajectory from the inlet");
    add_scene_args(traj_cmd, traj_args);
    traj_cmd->add_option("--y0", y0, "inlet height, m (the cell-boundary y for cell models)")->required();
    traj_cmd->add_option("--csv", traj_csv, "write t,x,y,z,vx,vy,vz to this CSV file");

    CLI::App* map_cmd = app.add_subcommand("map", "build (once) and describe the universal impact maps and their certificates");
    bool map_json = false;
    map_cmd->add_flag("--json", map_json, "print as JSON");

    CLI::App* bench_cmd = app.add_subcommand("bench", "benchmarks that print work-precision figures");
    bench_cmd->require_subcommand(1);
    app::BenchOptions bench_opt;
    CLI::App* bench_impact_cmd = bench_cmd->add_subcommand(
        "impact", "work-precision table of the normal-impact paths (integrators, map, fixed-step Verlet)");
    bench_impact_cmd->add_flag("--json", bench_opt.json, "print the table as JSON");
    bench_impact_cmd->add_option("--csv", bench_opt.csv, "also write the table to this CSV file");
    bench_impact_cmd->add_option("--min-time", bench_opt.min_seconds, "seconds of timing per method and impact")
        ->capture_default_str()
        ->check(CLI::Range(1e-4, 10.0));
    CLI::App* bench_oblique_cmd = bench_cmd->add_subcommand(
        "oblique", "time per oblique 3-D impact against its error (rtol 1e-6..1e-10), and stuck particles to rest");
    bench_oblique_cmd->add_flag("--json", bench_opt.json, "print the table as JSON");
    bench_oblique_cmd->add_option("--csv", bench_opt.csv, "also write the table to this CSV file");
    bench_oblique_cmd->add_option("--min-time", bench_opt.min_seconds, "seconds of timing per case")->capture_default_str();
    CLI::App* bench_flight_cmd = bench_cmd->add_subcommand(
        "flight", "time per trajectory and phi error against run time (Kuwabara cell)");
    bench_flight_cmd->add_flag("--json", bench_opt.json, "print the table as JSON");
    bench_flight_cmd->add_option("--csv", bench_opt.csv, "also write the table to this CSV file");
    CLI::App* bench_run_cmd = bench_cmd->add_subcommand(
        "run", "particles per second of the default scene (accumulating and clean fiber) and the CPU split, at three contact tolerances");
    int bench_repeat = 3;
    bench_run_cmd->add_flag("--json", bench_opt.json, "print the table as JSON");
    bench_run_cmd->add_option("--csv", bench_opt.csv, "also write the table to this CSV file");
    bench_run_cmd->add_option("--repeat", bench_repeat, "runs per row (the median is shown)")->capture_default_str()->check(CLI::Range(1, 100));

    // fiberstick run / sweep (app/run_commands.cpp)
    app::RunOptions run_opt;
    CLI::App* run_cmd = app.add_subcommand(
        "run", "the deposition run: particles fly past the fiber, bounce or stick, and build the deposit (outputs in --out)");
    run_cmd->add_option("scene", run_opt.scene, "scene file (TOML, SI units); default: the built-in scenes/default.toml");
    run_cmd->add_option("--out", run_opt.out, "output folder, created with its parents")->capture_default_str();
    run_cmd->add_option("--set", run_opt.overrides, "override a scene key, e.g. --set flow.velocity=2 (repeatable)")
        ->type_name("KEY=VALUE")
        ->expected(1)
        ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
    run_cmd->add_option("--threads", run_opt.threads, "threads (0: all cores; results do not depend on it)")->capture_default_str();
    run_cmd->add_flag("--quiet", run_opt.quiet, "no progress on stderr");
    app::SweepOptions sweep_opt;
    CLI::App* sweep_cmd = app.add_subcommand(
        "sweep", "deposition runs over a grid of numeric scene keys, one row each in DIR/sweep.csv");
    sweep_cmd->add_option("scene", sweep_opt.scene, "scene file (TOML, SI units)")->required();
    sweep_cmd->add_option("--vary", sweep_opt.vary, "a varied key: N values from START to STOP, linear or log spaced "
                                                    "(repeatable: the Cartesian product, the first --vary slowest)")
        ->type_name("KEY=START:STOP:N[:log]")
        ->expected(1)
        ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)
        ->required();
    sweep_cmd->add_option("--out", sweep_opt.out, "output folder, created with its parents")->capture_default_str();
    sweep_cmd->add_option("--set", sweep_opt.overrides, "override a scene key for every point (repeatable)")
        ->type_name("KEY=VALUE")
        ->expected(1)
        ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
    sweep_cmd->add_option("--threads", sweep_opt.threads, "points run in parallel, one thread each (0: all cores; "
                                                          "results do not depend on it)")
        ->capture_default_str();
    sweep_cmd->add_flag("--quiet", sweep_opt.quiet, "no progress on stderr");

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int code = app.exit(e);
        return code == 0 ? 0 : 2;
    }
    try {
        if (*impact_cmd) return cmd_impact(impact_args, impact_json, impact_angles);
        if (*vcrit_cmd) return cmd_vcrit(vcrit_args, vcrit_json, vcrit_tol);
        if (*rest_cmd) return cmd_restitution(rest_args, vmin, vmax, points, csv_path, rest_angles);
        if (*bench_impact_cmd) return app::bench_impact(bench_opt);
        if (*bench_oblique_cmd) return app::bench_oblique(bench_opt);
        if (*map_cmd) return cmd_map(map_json);
        if (*bench_flight_cmd) return app::bench_flight(bench_opt);
        if (*bench_run_cmd) return app::bench_run(bench_opt, bench_repeat);
        if (*eff_cmd) return app::efficiency(eff_args.file, eff_args.overrides, eff_opt);
        if (*traj_cmd) return app::trajectory(traj_args.file, traj_args.overrides, y0, traj_csv);
        if (*run_cmd) return app::run(run_opt);
        if (*sweep_cmd) return app::sweep(sweep_opt);
    } catch (const InputError& e) {
        std::cerr << "fiberstick: error: " << e.what() << '\n';
        return 2;
    } catch (const NumericalError& e) {
        std::cerr << "fiberstick: numerical failure: " << e.what() << '\n';
        return 3;
    } catch (const std::exception& e) {
        std::cerr << "fiberstick: internal error: " << e.what() << '\n';
        return 4;
    }
    return 0;
}
