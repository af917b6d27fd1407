// Stability matrix of the single-impact engine: extreme materials, sizes, speeds, adhesion and
// damping, with both contact integrators. Prints a Markdown report (stdout, and --out FILE).
// Exit 0 when every gated check holds (see `gated` below), 1 otherwise, 2 on bad arguments.
// The test version of the same sweep is tests/test_stability.cpp.
#include "core/errors.hpp"
#include "impact/single_impact.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <fstream>
#include <functional>
#include <iostream>
#include <iterator>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

using namespace fiberstick;
using namespace fiberstick::impact;

namespace {

constexpr std::array youngs_moduli{1e6, 1e8, 1e10, 1e12};                     // Pa
constexpr std::array diameters{0.05e-6, 0.5e-6, 5e-6, 50e-6, 100e-6};          // m
constexpr std::array speeds{1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 300.0};   // m/s
constexpr std::array surface_energies{0.0, 1e-3, 0.05, 1.0};                   // J/m^2
constexpr std::array alphas{0.0, 0.3, 1.0, 2.0};
constexpr double poisson = 0.3, density = 2000.0, atol = 1e-12;
constexpr double e_slack = 1e-7, residual_limit = 1e-8;

struct Config {
    ContactMethod method;
    double rtol;
    bool gated;           // failures, non-finite outputs and e out of range set the exit code
    bool residual_gated;  // ... and so does a relative residual above residual_limit
    std::string label() const { return fmt::format("{} rtol {:g}", to_string(method), rtol); }
};
constexpr std::array configs{
    Config{ContactMethod::dopri5, 1e-8, true, false},
    Config{ContactMethod::dopri5, 1e-10, true, true},
    Config{ContactMethod::cvode_bdf, 1e-8, false, false},
};

struct Case {
    double E, d, v, gamma, alpha;
};

struct Record {
    Case c{};
    std::size_t config = 0;
    std::optional<std::string> error;  // set when the impact threw
    Outcome outcome = Outcome::stick;
    double restitution = 0.0, residual = 0.0;  // residual relative to energy.reference
    double normalised_speed = 0.0;             // v / v*, 0 for Hertz
    std::int64_t steps = 0, rhs_evals = 0;
    double time_us = 0.0;
    bool finite = true;

    bool e_in_range() const { return restitution >= 0.0 && restitution <= 1.0 + e_slack; }
    bool residual_exceeds() const { return !error && !(residual <= residual_limit); }
    bool ok() const { return !error && finite && e_in_range(); }
};

Record run_one(const Case& c, std::size_t config_index) {
    const Config& cfg = configs[config_index];
    Scene s;
    s.particle = {c.d, density, {c.E, poisson, c.gamma}};
    s.target.kind = TargetKind::flat;
    s.target.material = s.particle.material;
    if (c.alpha > 0.0) s.contact.damping = DampingSpec{std::nullopt, c.alpha};
    ContactSolverSpec sol;
    sol.method = cfg.method;
    sol.rtol = cfg.rtol;
    sol.atol = atol;

    Record r;
    r.c = c;
    r.config = config_index;
    try {
        const ContactSetup setup = make_contact_setup(s);
        r.normalised_speed = setup.law == NormalModel::jkr ? c.v / setup.velocity_scale : 0.0;
        const auto t0 = std::chrono::steady_clock::now();
        const ImpactResult res = resolve_normal_impact(setup, c.v, sol);
        r.time_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
        r.outcome = res.outcome;
        r.restitution = res.restitution;
        r.residual = std::abs(res.energy.residual) / res.energy.reference;
        r.steps = res.normalised.stats.steps;
        r.rhs_evals = res.normalised.stats.rhs_evals;
        r.finite = std::isfinite(res.restitution) && std::isfinite(res.contact_time) &&
                   std::isfinite(res.max_overlap) && std::isfinite(res.exit_velocity) && std::isfinite(r.residual);
    } catch (const NumericalError& e) {
        r.error = fmt::format("NumericalError: {}", e.what());
    } catch (const std::exception& e) {
        r.error = fmt::format("std::exception: {}", e.what());
    }
    return r;
}

// ---- statistics and formatting -------------------------------------------------------------

template <class T>
T median(std::vector<T> x) {
    if (x.empty()) return T{};
    const auto mid = x.begin() + static_cast<std::ptrdiff_t>(x.size() / 2);
    std::nth_element(x.begin(), mid, x.end());
    return *mid;
}

std::string cell(std::string_view text) {  // one Markdown table cell
    std::string out;
    for (char ch : text) {
        if (ch == '\n' || ch == '\r') out += ' ';
        else if (ch == '|') out += "\\|";
        else out += ch;
    }
    return out;
}

std::string speed_ratio(const Record& r) {
    return r.c.gamma == 0.0 ? "hertz" : fmt::format("{:.3g}", r.normalised_speed);
}

struct Summary {
    int impacts = 0, failures = 0, nonfinite = 0, e_out = 0, over_limit = 0;
    double max_residual = 0.0, worst_excess = 0.0, min_e = std::numeric_limits<double>::infinity(), max_e = 0.0;
    std::int64_t median_steps = 0, max_steps = 0;
    double median_us = 0.0, max_us = 0.0;
};

Summary summarise(const std::vector<Record>& all, const std::function<bool(const Record&)>& pick) {
    Summary s;
    std::vector<std::int64_t> steps;
    std::vector<double> times;
    for (const Record& r : all) {
        if (!pick(r)) continue;
        ++s.impacts;
        if (r.error) { ++s.failures; continue; }
        s.nonfinite += !r.finite;
        s.e_out += !r.e_in_range();
        if (r.residual_exceeds()) {
            ++s.over_limit;
            s.worst_excess = std::max(s.worst_excess, r.residual / residual_limit);
        }
        s.max_residual = std::max(s.max_residual, r.residual);
        s.min_e = std::min(s.min_e, r.restitution);
        s.max_e = std::max(s.max_e, r.restitution);
        steps.push_back(r.steps);
        times.push_back(r.time_us);
    }
    if (!steps.empty()) {
        s.median_steps = median(steps);
        s.max_steps = *std::max_element(steps.begin(), steps.end());
        s.median_us = median(times);
        s.max_us = *std::max_element(times.begin(), times.end());
    }
    return s;
}

using Out = fmt::memory_buffer;

void write_header(Out& o, std::size_t impacts, double sweep_seconds) {
    fmt::format_to(std::back_inserter(o),
        "# Stability matrix of the single-impact engine\n\n"
        "Generated by `validation/stability_matrix.cpp`; regenerate with\n\n"
        "```sh\ncmake --preset release && cmake --build --preset release -j2 --target stability_matrix\n"
        "build/release/validation/stability_matrix --out validation/stability_matrix.md\n```\n\n"
        "Normal impacts of a sphere on a flat target of the same material (nu = {}, density {} kg/m³, "
        "JKR with rupture at critical overlap, no first-contact loss; gamma = 0 is Hertz), swept over\n\n"
        "- Young's modulus E: {:g} Pa\n- particle diameter d_p: {:g} m\n- approach speed v: {:g} m/s\n"
        "- surface energy gamma (per surface): {:g} J/m²\n- damping alpha: {:g}\n"
        "- contact solver: {} (atol {:g})\n\n"
        "{} impacts in {:.1f} s wall time (single-threaded; times per impact are one run each, so noisy).\n\n"
        "Checks per impact: no exception; finite restitution, contact time, overlap, exit velocity and "
        "residual; 0 ≤ e ≤ 1 + {:g}; relative energy residual |residual| / reference ≤ {:g} (reference: "
        "initial kinetic energy for a rebound, the larger of that and the pull-off work for a stick).\n"
        "**Gated** (they set the exit code): the first three checks for dopri5 at rtol 1e-8 and at rtol 1e-10, "
        "and the residual check for dopri5 at rtol 1e-10. The rest is information.\n\n",
        poisson, density, fmt::join(youngs_moduli, ", "), fmt::join(diameters, ", "), fmt::join(speeds, ", "),
        fmt::join(surface_energies, ", "), fmt::join(alphas, ", "),
        [] {
            std::vector<std::string> l;
            for (const Config& c : configs) l.push_back(c.label());
            return fmt::format("{}", fmt::join(l, "; "));
        }(),
        atol, impacts, sweep_seconds, e_slack, residual_limit);
}

void write_summary(Out& o, const std::vector<Record>& all) {
    fmt::format_to(std::back_inserter(o),
        "## Summary per solver\n\n"
        "| method | rtol | impacts | failures | non-finite | e out of range | max rel. residual | "
        "residual > 1e-8 (worst ×limit) | min e | max e | median steps | max steps | median µs | max µs |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (std::size_t k = 0; k < configs.size(); ++k) {
        const Summary s = summarise(all, [k](const Record& r) { return r.config == k; });
        fmt::format_to(std::back_inserter(o),
            "| {} | {:g} | {} | {} | {} | {} | {:.2e} | {} ({}) | {:.6g} | {:.9g} | {} | {} | {:.0f} | {:.0f} |\n",
            to_string(configs[k].method), configs[k].rtol, s.impacts, s.failures, s.nonfinite, s.e_out,
            s.max_residual, s.over_limit, s.over_limit ? fmt::format("{:.3g}", s.worst_excess) : "-", s.min_e,
            s.max_e, s.median_steps, s.max_steps, s.median_us, s.max_us);
    }
    o.push_back('\n');
}

void write_rows(Out& o, const std::vector<Record>& all, const std::vector<std::size_t>& rows) {
    o.append(std::string_view(
        "| solver | E (Pa) | d_p (m) | v (m/s) | gamma | alpha | v/v* | result | e | rel. residual | steps | "
        "rhs evals | µs |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"));
    for (std::size_t i : rows) {
        const Record& r = all[i];
        std::string result = r.error ? cell(*r.error) : to_string(r.outcome);
        if (!r.error && !r.finite) result += " (non-finite)";
        if (!r.error && !r.e_in_range()) result += " (e out of range)";
        const auto num = [&](auto&& f) { return r.error ? std::string("-") : f(); };
        fmt::format_to(std::back_inserter(o), "| {} | {:g} | {:g} | {:g} | {:g} | {:g} | {} | {} | {} | {} | {} | {} | {} |\n",
            configs[r.config].label(), r.c.E, r.c.d, r.c.v, r.c.gamma, r.c.alpha, speed_ratio(r), result,
            num([&] { return fmt::format("{:.9g}", r.restitution); }), num([&] { return fmt::format("{:.2e}", r.residual); }),
            num([&] { return fmt::to_string(r.steps); }), num([&] { return fmt::to_string(r.rhs_evals); }),
            num([&] { return fmt::format("{:.0f}", r.time_us); }));
    }
    o.push_back('\n');
}

// Indices of the records of one configuration that satisfy `pick`, the `limit` largest by `key` first.
std::vector<std::size_t> select(const std::vector<Record>& all, std::size_t config,
                                const std::function<bool(const Record&)>& pick,
                                const std::function<double(const Record&)>& key, std::size_t limit) {
    std::vector<std::size_t> idx;
    for (std::size_t i = 0; i < all.size(); ++i)
        if (all[i].config == config && pick(all[i])) idx.push_back(i);
    std::stable_sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return key(all[a]) > key(all[b]); });
    if (idx.size() > limit) idx.resize(limit);
    return idx;
}

void write_hardest(Out& o, const std::vector<Record>& all) {
    constexpr std::size_t top = 15, worst_info = 5, everything = std::numeric_limits<std::size_t>::max();
    const auto steps = [](const Record& r) { return static_cast<double>(r.steps); };
    const auto residual = [](const Record& r) { return r.error ? 0.0 : r.residual; };
    o.append(std::string_view(
        "## Hardest cases\n\n"
        "v/v* is the approach speed in Chokshi units (\"hertz\" for gamma = 0). The normalised problem depends "
        "only on (v/v*, alpha) for JKR and only on alpha for Hertz, so impacts with the same v/v* and alpha "
        "repeat the same numbers whatever E and d_p are.\n\n"));
    for (std::size_t k = 0; k < configs.size(); ++k) {
        fmt::format_to(std::back_inserter(o), "### {}: the {} impacts with the most steps\n\n", configs[k].label(), top);
        write_rows(o, all, select(all, k, [](const Record&) { return true; }, steps, top));
    }

    o.append(std::string_view("## Check violations\n\n"));
    for (std::size_t k = 0; k < configs.size(); ++k) {
        const Config& cfg = configs[k];
        const auto bad = select(all, k, [](const Record& r) { return !r.ok(); }, steps, everything);
        const auto over = select(all, k, [](const Record& r) { return r.residual_exceeds(); }, residual, everything);
        fmt::format_to(std::back_inserter(o), "### {} ({})\n\n", cfg.label(),
                       cfg.residual_gated ? "all checks gated" : cfg.gated ? "residual check is information" : "information only");
        if (bad.empty()) o.append(std::string_view("No failures, no non-finite output, e within [0, 1 + 1e-7].\n\n"));
        else {
            fmt::format_to(std::back_inserter(o), "Failures, non-finite outputs or e out of range: {} (all listed).\n\n", bad.size());
            write_rows(o, all, bad);
        }
        if (over.empty()) o.append(std::string_view("No relative residual above 1e-8.\n\n"));
        else {
            const std::size_t shown = cfg.residual_gated ? over.size() : std::min(worst_info, over.size());
            fmt::format_to(std::back_inserter(o), "Relative residual above 1e-8: {} of {} impacts ({}).\n\n", over.size(),
                           summarise(all, [k](const Record& r) { return r.config == k; }).impacts,
                           shown == over.size() ? "all listed" : fmt::format("the {} worst listed", shown));
            write_rows(o, all, std::vector<std::size_t>(over.begin(), over.begin() + static_cast<std::ptrdiff_t>(shown)));
        }
    }
}

template <std::size_t N>
void write_axis(Out& o, const std::vector<Record>& all, std::string_view name, const std::array<double, N>& values,
                double Case::*member) {
    fmt::format_to(std::back_inserter(o), "### By {}\n\n| {} |", name, name);
    for (const Config& c : configs) fmt::format_to(std::back_inserter(o), " {0}: max steps | {0}: max rel. residual |", c.label());
    o.append(std::string_view("\n|---|"));
    for (std::size_t k = 0; k < configs.size(); ++k) o.append(std::string_view("---|---|"));
    o.push_back('\n');
    for (double value : values) {
        fmt::format_to(std::back_inserter(o), "| {:g} |", value);
        for (std::size_t k = 0; k < configs.size(); ++k) {
            const Summary s = summarise(all, [&](const Record& r) { return r.config == k && r.c.*member == value; });
            fmt::format_to(std::back_inserter(o), " {} | {:.2e} |", s.max_steps, s.max_residual);
        }
        o.push_back('\n');
    }
    o.push_back('\n');
}

int usage(const char* argv0, int code) {
    (code ? std::cerr : std::cout) << "usage: " << argv0 << " [--out FILE]\n"
                                   << "Sweeps the stability matrix of the single-impact engine and prints a "
                                      "Markdown report (also to FILE with --out).\n";
    return code;
}

}  // namespace

int main(int argc, char** argv) {
    std::optional<std::string> out_file;
    for (int i = 1; i < argc; ++i) {
        const std::string_view a = argv[i];
        if (a == "--out" && i + 1 < argc) out_file = argv[++i];
        else if (a == "-h" || a == "--help") return usage(argv[0], 0);
        else return usage(argv[0], 2);
    }

    std::vector<Record> all;
    const auto t0 = std::chrono::steady_clock::now();
    for (std::size_t k = 0; k < configs.size(); ++k)
        for (double E : youngs_moduli)
            for (double d : diameters)
                for (double v : speeds)
                    for (double gamma : surface_energies)
                        for (double alpha : alphas) all.push_back(run_one({E, d, v, gamma, alpha}, k));
    const double sweep_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    bool pass = true;
    for (const Record& r : all) {
        const Config& cfg = configs[r.config];
        if (cfg.gated && !r.ok()) pass = false;
        if (cfg.residual_gated && r.residual_exceeds()) pass = false;
    }

    Out o;
    write_header(o, all.size(), sweep_seconds);
    write_summary(o, all);
    write_hardest(o, all);
    o.append(std::string_view("## Per-axis breakdown\n\nMaximum steps and maximum relative residual over all other axes.\n\n"));
    write_axis(o, all, "alpha", alphas, &Case::alpha);
    write_axis(o, all, "gamma", surface_energies, &Case::gamma);
    fmt::format_to(std::back_inserter(o), "## Verdict\n\n**{}**: {}\n",
                   pass ? "PASS" : "FAIL",
                   pass ? "every gated check holds." : "at least one gated check failed (see the hardest cases).");

    const std::string report = fmt::to_string(o);
    std::fwrite(report.data(), 1, report.size(), stdout);
    if (out_file) {
        std::ofstream f(*out_file);
        f << report;
        if (!f) {
            std::cerr << "stability_matrix: cannot write " << *out_file << "\n";
            return 2;
        }
    }
    return pass ? 0 : 1;
}
