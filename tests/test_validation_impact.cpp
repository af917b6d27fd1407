// Quick subset of the impact validation (validation/run_all, validation/impact/): the key numbers
// of validation/REPORT.md part 1, through the command-line tool, with stated tolerances.
//  - v_c from `fiberstick vcrit` against the closed forms of contact.md section 5, computed here
//    from the material parameters alone (undamped, both rupture rules, a flat and a fiber target,
//    and the snap-on first-contact loss): 1e-8 relative against the exact cycle energies, 1e-6
//    against contact.md's 6-digit constants, 2e-4 against Thornton & Ning's 1.84 with Gamma = 2 gamma.
//  - e(v) undamped from `fiberstick restitution --csv` against sqrt(1 - (v_c/v)^2): 1e-7.
//  - e from fiberstick against LAMMPS: a small LAMMPS run (validation/impact/lammps_quick.py, the
//    input of validation/peers/lammps/run, dt = 1e-11 and 1e-12 s, ~2 s) when `lmp` is installed,
//    else GTEST_SKIP; and against the stored validation/peers/lammps/results.md (no LAMMPS needed).
#include "shell.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

namespace {

struct CliRun {
    int code;
    std::string out;
};

CliRun shell(const std::string& cmd) {
    const fiberstick::test::ShellRun r = fiberstick::test::run_shell(cmd);
    return {r.code, r.out};
}

CliRun run_fiberstick(const std::string& args) { return shell(std::string(FIBERSTICK_BINARY) + " " + args + " 2>&1"); }

std::string source(const std::string& rel) { return std::string(FIBERSTICK_SOURCE_DIR) + "/" + rel; }

// A pair with every material key given explicitly (so edits of the scene files cannot change the test).
struct Pair {
    std::string name, scene;
    double d, rho, E, nu, gamma;         // particle
    std::string kind;                    // "flat" | "fiber" | "sphere"
    double target_d, Et, nut, gammat;    // target (target_d: fiber or sphere diameter)
    bool snap_on = false;

    std::string sets() const {
        std::ostringstream s;
        s.precision(17);
        s << " --set particle.diameter=" << d << " --set particle.density=" << rho << " --set particle.youngs_modulus=" << E
          << " --set particle.poisson_ratio=" << nu << " --set particle.surface_energy=" << gamma << " --set target.kind=" << kind
          << " --set target.youngs_modulus=" << Et << " --set target.poisson_ratio=" << nut << " --set target.surface_energy=" << gammat
          << " --set contact.first_contact_loss=" << (snap_on ? "snap_on" : "off");
        if (kind != "flat") s << " --set target.diameter=" << target_d << " --set contact.fiber_radius_rule=cross";
        return s.str();
    }
    // contact.md sections 1-2: effective properties and the velocity scale v* = sqrt(F_C delta_C / m)
    double radius() const {
        const double r = d / 2, rt = target_d / 2;
        return kind == "flat" ? r : r * rt / (r + rt);
    }
    double modulus() const { return 1.0 / ((1 - nu * nu) / E + (1 - nut * nut) / Et); }
    double pair_gamma() const { return std::sqrt(gamma * gammat); }
    double mass() const { return M_PI / 6 * d * d * d * rho; }
    double vstar() const {
        const double R = radius(), Es = modulus(), g = pair_gamma();
        const double FC = 3 * M_PI * g * R;
        const double a0 = std::cbrt(9 * M_PI * g * R * R / Es);
        const double dC = a0 * a0 / (2 * std::cbrt(6.0) * R);
        return std::sqrt(FC * dC / mass());
    }
};

const Pair kPsGlass{"polystyrene on glass", "scenes/polystyrene_on_glass.toml", 5e-6, 1050, 3e9, 0.33, 0.05, "flat", 0, 70e9, 0.22, 0.05};
const Pair kSilicaFiber{"silica on PP fiber", "scenes/silica_on_polymer_fiber.toml", 1e-6, 2200, 70e9, 0.17, 0.1, "fiber", 20e-6, 1.5e9, 0.42, 0.03};

// Pull-off work from first touch to rupture in F_C delta_C, in closed form: with y = sqrt(a/a0),
// F/F_C = 4y^6 - 4y^3 and d(delta/delta_C)/dy = 6^(1/3)(8y^3 - 4/3) integrate to 2 6^(1/3) P(y).
double cycle_work(bool critical_overlap) {
    auto P = [](double y) { return 1.6 * std::pow(y, 10) - 8.0 / 3.0 * std::pow(y, 7) + 2.0 / 3.0 * std::pow(y, 4); };
    const double y0 = std::cbrt(2.0 / 3.0), yr = critical_overlap ? 1.0 / std::cbrt(6.0) : 1.0 / std::cbrt(2.0);
    return -2 * std::cbrt(6.0) * (P(y0) - P(yr));
}
// Energy released at snap-on (delta = 0, a = (2/3)^(2/3) a0): pi a^2 w - E* a^5 / (5 R^2), in F_C delta_C.
double snap_on_energy() {
    const double x = std::pow(2.0 / 3.0, 2.0 / 3.0);
    return (2 * x * x - 1.8 * std::pow(x, 5)) * 2 * std::cbrt(6.0) / 3;
}

nlohmann::json vcrit(const Pair& p, const std::string& rule) {
    const CliRun r = run_fiberstick("vcrit " + source(p.scene) + " --json --rtol 1e-10 --set contact.damping.alpha=0 --set contact.rupture=" + rule + p.sets());
    EXPECT_EQ(r.code, 0) << r.out;
    return nlohmann::json::parse(r.out);
}

std::vector<std::map<std::string, std::string>> read_csv(const std::string& path) {
    std::ifstream f(path);
    std::string line;
    std::vector<std::string> head;
    std::vector<std::map<std::string, std::string>> rows;
    auto split = [](const std::string& s) {
        std::vector<std::string> out;
        std::string cell;
        std::istringstream is(s);
        while (std::getline(is, cell, ',')) out.push_back(cell);
        return out;
    };
    if (std::getline(f, line)) head = split(line);
    while (std::getline(f, line)) {
        const auto cells = split(line);
        std::map<std::string, std::string> row;
        for (size_t i = 0; i < head.size() && i < cells.size(); ++i) row[head[i]] = cells[i];
        rows.push_back(row);
    }
    return rows;
}

std::string temp_path(const std::string& name) {
    const auto dir = std::filesystem::temp_directory_path() / ("fs-valimpact-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    return (dir / name).string();
}

double fiberstick_e(double v, double alpha) {
    std::ostringstream a;
    a.precision(17);
    a << "impact " << source("validation/peers/lammps/scene.toml") << " --json --set impact.velocity=" << v
      << " --set solver.contact.rtol=1e-10";
    if (alpha > 0) a << " --set contact.damping.alpha=" << alpha;
    const CliRun r = run_fiberstick(a.str());
    EXPECT_EQ(r.code, 0) << r.out;
    return nlohmann::json::parse(r.out)["restitution"].get<double>();
}

struct LammpsRun {
    bool ran = false;
    std::string message;
    std::vector<std::pair<double, std::vector<double>>> e;  // v, e per onset phase
};

LammpsRun lammps(double dt, double alpha, const std::string& velocities) {
    std::ostringstream c;
    c << "/usr/bin/python3 " << source("validation/impact/lammps_quick.py") << " --dt " << dt << " --alpha " << alpha
      << " --velocities " << velocities << " 2>&1";
    const CliRun r = shell(c.str());
    LammpsRun out;
    if (r.code == 3) {
        out.message = "LAMMPS (lmp) is not installed: the live LAMMPS comparison is skipped";
        return out;
    }
    EXPECT_EQ(r.code, 0) << r.out;
    if (r.code != 0) return out;
    const auto j = nlohmann::json::parse(r.out);
    out.ran = true;
    for (const auto& x : j["results"]) out.e.emplace_back(x["v"].get<double>(), x["e"].get<std::vector<double>>());
    return out;
}

}  // namespace

TEST(ValidationImpact, CriticalVelocityMatchesClosedForms) {
    const double w_co = cycle_work(true), w_mt = cycle_work(false);
    EXPECT_NEAR(w_co, 0.935503, 5e-7);  // contact.md section 3
    EXPECT_NEAR(w_mt, 0.462014, 5e-7);
    for (const Pair& p : {kPsGlass, kSilicaFiber}) {
        for (const std::string rule : {"critical_overlap", "max_tension"}) {
            const bool co = rule == "critical_overlap";
            const auto j = vcrit(p, rule);
            const auto& pr = j["properties"];
            EXPECT_NEAR(pr["effective_radius"].get<double>() / p.radius(), 1.0, 1e-12) << p.name;
            EXPECT_NEAR(pr["effective_youngs_modulus"].get<double>() / p.modulus(), 1.0, 1e-12) << p.name;
            EXPECT_NEAR(pr["surface_energy"].get<double>() / p.pair_gamma(), 1.0, 1e-12) << p.name;
            EXPECT_NEAR(pr["mass"].get<double>() / p.mass(), 1.0, 1e-12) << p.name;
            const double vc = j["critical_velocity"].get<double>();
            const double exact = std::sqrt(2 * (co ? w_co : w_mt)) * p.vstar();
            const double six_digit = (co ? 1.367848 : std::sqrt(2 * 0.462014)) * p.vstar();
            EXPECT_NEAR(vc / exact, 1.0, 1e-8) << p.name << " " << rule;
            EXPECT_NEAR(vc / six_digit, 1.0, 1e-6) << p.name << " " << rule;
            if (co && p.kind == "flat") {
                // Thornton & Ning (1998) with Gamma = w = 2 gamma; 1.84 is a 3-digit rounding of 1.84018
                const double q = std::pow(std::pow(2 * p.pair_gamma(), 5) / (std::pow(p.rho, 3) * std::pow(p.modulus(), 2) * std::pow(p.radius(), 5)), 1.0 / 6.0);
                EXPECT_NEAR(vc / (1.84 * q), 1.0, 2e-4) << p.name;
                const double qg = std::pow(std::pow(p.pair_gamma(), 5) / (std::pow(p.rho, 3) * std::pow(p.modulus(), 2) * std::pow(p.radius(), 5)), 1.0 / 6.0);
                EXPECT_NEAR(vc / (1.3678 * 2.3971 * qg), 1.0, 1e-4) << p.name;
            }
        }
    }
    // snap-on first-contact loss: v_c^2 = 2 (W + 0.8466139) v*^2
    Pair snap = kSilicaFiber;
    snap.snap_on = true;
    for (const std::string rule : {"critical_overlap", "max_tension"}) {
        const double vc = vcrit(snap, rule)["critical_velocity"].get<double>();
        const double exact = std::sqrt(2 * (cycle_work(rule == "critical_overlap") + snap_on_energy())) * snap.vstar();
        EXPECT_NEAR(vc / exact, 1.0, 1e-8) << rule;
    }
}

TEST(ValidationImpact, UndampedRestitutionMatchesClosedForm) {
    for (const Pair& p : {kPsGlass, kSilicaFiber}) {
        for (const std::string rule : {"critical_overlap", "max_tension"}) {
            const double vc = std::sqrt(2 * cycle_work(rule == "critical_overlap")) * p.vstar();
            const std::string csv = temp_path("e_" + rule + ".csv");
            std::ostringstream a;
            a.precision(17);
            a << "restitution " << source(p.scene) << " --vmin " << 0.2 * vc << " --vmax " << 1000 * vc << " --points 60 --csv " << csv
              << " --set contact.damping.alpha=0 --set solver.contact.rtol=1e-10 --set contact.rupture=" << rule << p.sets();
            const CliRun r = run_fiberstick(a.str());
            ASSERT_EQ(r.code, 0) << r.out;
            const auto rows = read_csv(csv);
            ASSERT_EQ(rows.size(), 60u);
            int rebounds = 0;
            for (const auto& row : rows) {
                const double v = std::stod(row.at("velocity")), e = std::stod(row.at("restitution"));
                if (v < vc * (1 - 1e-9)) {
                    EXPECT_EQ(row.at("outcome"), "stick") << p.name << " " << rule << " v/v_c " << v / vc;
                    continue;
                }
                ++rebounds;
                EXPECT_EQ(row.at("outcome"), "rebound") << v / vc;
                EXPECT_NEAR(e, std::sqrt(1 - (vc / v) * (vc / v)), 1e-7) << p.name << " " << rule << " v/v_c " << v / vc;
            }
            EXPECT_GT(rebounds, 40);
            std::filesystem::remove(csv);
        }
    }
}

TEST(ValidationImpact, RestitutionAgreesWithStoredLammpsResults) {
    // validation/peers/lammps/results.md, undamped section: at LAMMPS's smallest dt, |e_L - e_f| must be within
    // 3x LAMMPS's own largest onset-phase error (the table's "max err_L"), with e_f recomputed now.
    std::ifstream f(source("validation/peers/lammps/results.md"));
    ASSERT_TRUE(f) << "validation/peers/lammps/results.md missing";
    std::string line;
    bool in_undamped = false;
    std::vector<std::string> head;
    double v = 0;
    std::map<double, std::pair<double, std::pair<double, double>>> best;  // v -> (dt, (e_L, max err_L))
    auto cells_of = [](const std::string& s) {
        std::vector<std::string> c;
        std::string cell;
        std::istringstream is(s.substr(1));
        while (std::getline(is, cell, '|')) {
            const auto b = cell.find_first_not_of(' '), e = cell.find_last_not_of(' ');
            c.push_back(b == std::string::npos ? "" : cell.substr(b, e - b + 1));
        }
        return c;
    };
    while (std::getline(f, line)) {
        if (line.rfind("## ", 0) == 0) {
            in_undamped = line.find("α = 0:") != std::string::npos;
            head.clear();
            continue;
        }
        if (!in_undamped || line.rfind("|", 0) != 0) {
            if (!head.empty() && line.rfind("|", 0) != 0) head.clear();
            continue;
        }
        const auto c = cells_of(line);
        if (c.size() > 1 && c[0] == "v (m/s)" && c[1] == "LAMMPS dt (s)") {
            head = c;
            continue;
        }
        if (head.empty() || c.empty() || c[0].rfind("---", 0) == 0) continue;
        std::map<std::string, std::string> row;
        for (size_t i = 0; i < head.size() && i < c.size(); ++i) row[head[i]] = c[i];
        if (!row["v (m/s)"].empty()) v = std::stod(row["v (m/s)"]);
        const double dt = std::stod(row["LAMMPS dt (s)"]);
        if (!best.count(v) || dt < best[v].first) best[v] = {dt, {std::stod(row["e_L"]), std::stod(row["max err_L"])}};
    }
    ASSERT_GE(best.size(), 3u) << "no undamped table parsed from results.md";
    for (const auto& [vv, b] : best) {
        const double ef = fiberstick_e(vv, 0.0);
        EXPECT_NEAR(b.second.first, ef, 3 * b.second.second + 1e-9) << "v " << vv << " dt " << b.first;
    }
}

TEST(ValidationImpact, RestitutionAgreesWithLiveLammps) {
    // LAMMPS pair granular jkr (frozen sphere of 1000 d_p, max-tension rupture), velocity Verlet at fixed dt,
    // 4 onset phases per speed. Its error is first order in dt (RMS 5e-4, 6e-5, 5e-6 at 1e-10, 1e-11, 1e-12 s
    // and 1 m/s in results.md); the tolerances are set from that.
    const std::string vels = "0.5,1,2";
    const LammpsRun coarse = lammps(1e-11, 0.0, vels);
    if (!coarse.ran && !coarse.message.empty()) GTEST_SKIP() << coarse.message;
    const LammpsRun fine = lammps(1e-12, 0.0, vels);
    ASSERT_TRUE(coarse.ran && fine.ran);
    auto rms = [&](const LammpsRun& L, double alpha, double tol_mean) {
        double s = 0;
        int n = 0;
        for (const auto& [v, es] : L.e) {
            const double ef = fiberstick_e(v, alpha);
            const double mean = std::accumulate(es.begin(), es.end(), 0.0) / es.size();
            EXPECT_NEAR(mean, ef, tol_mean) << "v " << v << " alpha " << alpha;
            for (double e : es) s += (e - ef) * (e - ef), ++n;
        }
        return std::sqrt(s / n);
    };
    const double r11 = rms(coarse, 0.0, 5e-4), r12 = rms(fine, 0.0, 3e-5);
    EXPECT_LT(r12, 3e-5);
    // first order in dt: x10 smaller step, ~x10 smaller error (a phase scatter: allow 3x-30x)
    EXPECT_GT(r11 / r12, 3.0) << r11 << " " << r12;
    EXPECT_LT(r11 / r12, 30.0) << r11 << " " << r12;
    // damped: LAMMPS damping tsuji with the same alpha (the peers script inverts Tsuji's polynomial)
    const LammpsRun damped = lammps(1e-12, 0.1, vels);
    ASSERT_TRUE(damped.ran);
    EXPECT_LT(rms(damped, 0.1, 3e-5), 3e-5);
}
