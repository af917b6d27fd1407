#include "impact/impact_map.hpp"

#include "core/errors.hpp"
#include "impact/contact_laws.hpp"
#include "impact/contact_setup.hpp"

#include <boost/math/special_functions/beta.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <mutex>
#include <numbers>
#include <thread>

namespace fiberstick::impact {

namespace {

// Lagrange weights of degree kPoints-1 on a uniform grid: u in node units [0, n-1]; the
// stencil i0 .. i0+kPoints-1 is centred on u's cell where possible.
constexpr int kPoints = 6;
struct Stencil {
    int i0;
    double w[kPoints];
};
Stencil stencil(double u, int n) {
    Stencil c{};
    c.i0 = std::clamp(static_cast<int>(std::floor(u)) - (kPoints / 2 - 1), 0, n - kPoints);
    const double t = u - c.i0;
    for (int k = 0; k < kPoints; ++k) {
        double num = 1.0, den = 1.0;
        for (int l = 0; l < kPoints; ++l)
            if (l != k) num *= t - l, den *= k - l;
        c.w[k] = num / den;
    }
    return c;
}
double interp1(const std::vector<double>& v, const Stencil& a) {
    double s = 0.0;
    for (int k = 0; k < kPoints; ++k) s += a.w[k] * v[a.i0 + k];
    return s;
}
double interp2(const std::vector<double>& tab, int m, const Stencil& a, const Stencil& b) {
    double s = 0.0;
    for (int k = 0; k < kPoints; ++k) {
        const double* row = &tab[static_cast<std::size_t>(a.i0 + k) * m + b.i0];
        double r = 0.0;
        for (int l = 0; l < kPoints; ++l) r += b.w[l] * row[l];
        s += a.w[k] * r;
    }
    return s;
}
int cell_of(double u, int n) { return std::clamp(static_cast<int>(std::floor(u)), 0, n - 2); }

// The alpha axis is uniform in xi with alpha = alpha_max (1 - cos(pi xi)) / 2: nodes cluster at
// both ends, where p_c(alpha) bends most (near 0, and toward the Hertz limit e -> 0 at sqrt5).
double alpha_at(double node, const MapGrid& g) {
    return 0.5 * g.alpha_max * (1.0 - std::cos(std::numbers::pi * node / (g.alpha_points - 1)));
}
double alpha_node(double alpha, const MapGrid& g) {
    return std::acos(std::clamp(1.0 - 2.0 * alpha / g.alpha_max, -1.0, 1.0)) / std::numbers::pi * (g.alpha_points - 1);
}

// Stick axis: u = ln(1 + p0) - ln(1 - p0/p_c), from 0 (p0 = 0) to u_max(p_c) = ln(1 + p_c) + L.
// ln(1 + p0) resolves the absolute scale of p0 (the overlap grows like a Hertz impact's), the
// second term the logarithmic divergence of the contact time at p_c; rows are uniform in u/u_max.
double stick_u(double p0, double pc) { return std::log1p(p0) - std::log1p(-std::min(p0 / pc, 1.0 - 1e-300)); }
double stick_u_max(double pc, const MapGrid& g) { return std::log1p(pc) + g.u_max; }
double stick_p0(double u, double pc) {  // inverse of stick_u by bisection (build time only)
    double lo = 0.0, hi = pc;
    for (int k = 0; k < 200 && hi - lo > 1e-15 * pc; ++k) {
        const double mid = 0.5 * (lo + hi);
        (stick_u(mid, pc) < u ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
}

// A certificate measured at one point per cell could sit where the interpolation error happens
// to cross zero: take the largest of the cell and its neighbours, doubled, plus a floor.
std::vector<float> dilate(const std::vector<double>& measured, int rows, int cols, double floor) {
    std::vector<float> out(measured.size());
    for (int i = 0; i < rows; ++i)
        for (int j = 0; j < cols; ++j) {
            double m = 0.0;
            for (int a = std::max(0, i - 1); a <= std::min(rows - 1, i + 1); ++a)
                for (int b = std::max(0, j - 1); b <= std::min(cols - 1, j + 1); ++b) m = std::max(m, measured[a * cols + b]);
            out[i * cols + j] = static_cast<float>(2.0 * m + floor);
        }
    return out;
}

double pull_off_work(RuptureRule rule) {
    const double q0 = JkrLaw::from_radius(jkr::x_first_touch), qr = JkrLaw::from_radius(rupture_radius(rule));
    return JkrLaw::energy(qr) - JkrLaw::energy(q0);
}

ContactSolverSpec reference_solver(double rtol) {
    ContactSolverSpec s;
    // dopri5, as the maps were built and certified with it: dop853's episodes just above p_c
    // (rebound energies ~1e-13 of the impact's at alpha = 2) can fall on the stick side at the
    // reference tolerance, where the build insists on a rebound
    s.method = ContactMethod::dopri5;
    s.rtol = rtol;
    s.atol = rtol * 1e-4;
    s.max_steps = 10000000;
    return s;
}


std::uint64_t fnv1a(const void* data, std::size_t n, std::uint64_t h = 1469598103934665603ull) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
    return h;
}

constexpr char kMagic[8] = {'F', 'S', 'T', 'K', 'M', 'A', 'P', '1'};
constexpr std::uint64_t kFormatVersion = 1;

}  // namespace

std::string MapGrid::describe() const {
    return fmt::format("alpha {}x[0,{}] rebound {}x[{},{}] stick {}x[0,{}] ref_rtol {}", alpha_points, alpha_max,
                       rebound_points, w_min, w_max, stick_points, u_max, reference_rtol);
}

double hertz_restitution(double alpha) {
    // e = exp(-pi z / sqrt(1 - z^2)), z = alpha / sqrt5: the inverse of contact.md's alpha(e)
    const double z = alpha / std::sqrt(5.0);
    if (z >= 1.0) return 0.0;
    return std::exp(-std::numbers::pi * z / std::sqrt(1.0 - z * z));
}

// ---------------------------------------------------------------------------------------------
JkrImpactMap JkrImpactMap::build(RuptureRule rule, const MapGrid& g, const std::function<void(int, int)>& progress) {
    if (g.alpha_points < kPoints || g.rebound_points < kPoints || g.stick_points < kPoints)
        throw InputError(fmt::format("impact map: every grid axis needs at least {} points", kPoints));
    const auto t0 = std::chrono::steady_clock::now();
    JkrImpactMap m;
    m.rule_ = rule;
    m.grid_ = g;
    const int na = g.alpha_points, nw = g.rebound_points, nu = g.stick_points;
    const double dw = (g.w_max - g.w_min) / (nw - 1);
    const ContactSolverSpec ref = reference_solver(g.reference_rtol);
    const double pc0 = std::sqrt(2.0 * pull_off_work(rule));
    const int total = 2 * (na * (nw + nu)) + 2 * na;
    int done = 0;
    auto tick = [&](int n) {
        done += n;
        if (progress) progress(done, total);
    };
    auto pc_exact = [&](double alpha) {
        return alpha == 0.0 ? pc0 : critical_approach_speed(jkr_problem(rule, alpha, pc0), ref, 1e-11);
    };

    // ln p_c is tabulated: p_c grows steeply with alpha (toward infinity as the Hertz restitution
    // goes to 0 at alpha = sqrt5)
    m.pc_.resize(na);
    for (int i = 0; i < na; ++i) m.pc_[i] = std::log(pc_exact(alpha_at(i, g)));
    tick(na);

    const std::size_t nrb = static_cast<std::size_t>(na) * nw, nst = static_cast<std::size_t>(na) * nu;
    m.rb_R_.resize(nrb), m.rb_T_.resize(nrb), m.rb_M_.resize(nrb);
    m.st_D_.resize(nst), m.st_T_.resize(nst), m.st_M_.resize(nst);
    for (int i = 0; i < na; ++i) {
        const double alpha = alpha_at(i, g), pc = std::exp(m.pc_[i]);
        for (int j = 0; j < nw; ++j) {
            const double p0 = pc * (1.0 + std::exp(g.w_min + j * dw));
            const NormalEpisode e = integrate_normal_episode(jkr_problem(rule, alpha, p0), ref);
            if (e.outcome != Outcome::rebound)
                throw NumericalError(fmt::format("impact map: expected a rebound at alpha {} p0 {:.17g} (p_c {:.17g})", alpha, p0, pc));
            const std::size_t k = static_cast<std::size_t>(i) * nw + j;
            m.rb_R_[k] = e.exit_speed * e.exit_speed / ((p0 - pc) * (p0 + pc));
            m.rb_T_[k] = e.contact_time;
            m.rb_M_[k] = e.max_overlap;
        }
        for (int j = 0; j < nu; ++j) {
            const double p0 = stick_p0(stick_u_max(pc, g) * j / (nu - 1), pc);
            const NormalEpisode e = integrate_normal_episode(jkr_problem(rule, alpha, p0), ref);
            if (e.outcome != Outcome::stick)
                throw NumericalError(fmt::format("impact map: expected a stick at alpha {} p0 {:.17g} (p_c {:.17g})", alpha, p0, pc));
            const std::size_t k = static_cast<std::size_t>(i) * nu + j;
            m.st_D_[k] = e.energy.dashpot;
            m.st_T_[k] = e.contact_time;
            m.st_M_[k] = e.max_overlap;
        }
        tick(nw + nu);
    }

    // Certificates: direct integration at every cell's centre (off the grid in both axes),
    // spread to the neighbouring cells (dilate) so that a centre sitting on a zero of the
    // interpolation error does not certify its cell too optimistically.
    std::vector<double> pc_mid(na - 1), pc_meas(na - 1);
    for (int i = 0; i + 1 < na; ++i) {
        const double alpha = alpha_at(i + 0.5, g);
        pc_mid[i] = pc_exact(alpha);
        pc_meas[i] = std::abs(m.critical_speed(alpha) / pc_mid[i] - 1.0);  // relative
    }
    m.pc_err_ = dilate(pc_meas, na - 1, 1, 1e-12);
    tick(na);
    const std::size_t nrc = static_cast<std::size_t>(na - 1) * (nw - 1), nsc = static_cast<std::size_t>(na - 1) * (nu - 1);
    std::vector<double> rb_e(nrc), rb_T(nrc), rb_M(nrc), st_T(nsc), st_M(nsc);
    // lookups below read the certificate arrays: size them now, fill them after
    m.rb_err_e_.assign(nrc, 0.0f), m.rb_err_T_ = m.rb_err_M_ = m.rb_err_e_;
    m.st_err_T_.assign(nsc, 0.0f), m.st_err_M_ = m.st_err_T_;
    for (int i = 0; i + 1 < na; ++i) {
        const double alpha = alpha_at(i + 0.5, g), pc = pc_mid[i];
        for (int j = 0; j + 1 < nw; ++j) {
            const double p0 = pc * (1.0 + std::exp(g.w_min + (j + 0.5) * dw));
            const NormalEpisode e = integrate_normal_episode(jkr_problem(rule, alpha, p0), ref);
            const std::optional<MapAnswer> a = m.lookup(alpha, p0, p0);
            const std::size_t k = static_cast<std::size_t>(i) * (nw - 1) + j;
            const bool same = a && a->outcome == e.outcome;
            // a wrong outcome (p_c's own error, next to the threshold) errs by the whole exit speed
            rb_e[k] = std::abs((same ? a->exit_speed : 0.0) - e.exit_speed) / p0;
            rb_T[k] = same ? std::abs(a->contact_time / e.contact_time - 1.0) : 1.0;
            rb_M[k] = same ? std::abs(a->max_overlap / e.max_overlap - 1.0) : 1.0;
        }
        for (int j = 0; j + 1 < nu; ++j) {
            const double p0 = stick_p0(stick_u_max(pc, g) * (j + 0.5) / (nu - 1), pc);
            const NormalEpisode e = integrate_normal_episode(jkr_problem(rule, alpha, p0), ref);
            const std::optional<MapAnswer> a = m.lookup(alpha, p0, p0);
            const std::size_t k = static_cast<std::size_t>(i) * (nu - 1) + j;
            const bool same = a && a->outcome == e.outcome;
            st_T[k] = same ? std::abs(a->contact_time / e.contact_time - 1.0) : 1.0;
            st_M[k] = same ? std::abs(a->max_overlap / e.max_overlap - 1.0) : 1.0;
        }
        tick(nw + nu);
    }
    const double ref_floor = 100.0 * g.reference_rtol;
    m.rb_err_e_ = dilate(rb_e, na - 1, nw - 1, ref_floor);
    m.rb_err_T_ = dilate(rb_T, na - 1, nw - 1, ref_floor);
    m.rb_err_M_ = dilate(rb_M, na - 1, nw - 1, ref_floor);
    m.st_err_T_ = dilate(st_T, na - 1, nu - 1, ref_floor);
    m.st_err_M_ = dilate(st_M, na - 1, nu - 1, ref_floor);
    m.build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return m;
}

double JkrImpactMap::critical_speed(double alpha) const {
    return std::exp(interp1(pc_, stencil(alpha_node(alpha, grid_), grid_.alpha_points)));
}

std::optional<MapAnswer> JkrImpactMap::lookup(double alpha, double p0, double v) const {
    const MapGrid& g = grid_;
    if (!(alpha >= 0.0 && alpha <= g.alpha_max) || !(p0 >= 0.0) || !(v > 0.0)) return std::nullopt;
    const int na = g.alpha_points, nw = g.rebound_points, nu = g.stick_points;
    const double ua = alpha_node(alpha, g);
    const Stencil ca = stencil(ua, na);
    const int ia = cell_of(ua, na);
    const double pc = std::exp(interp1(pc_, ca));
    const double scale = p0 / v;  // certificates are per unit p0
    const double u_drop = pull_off_work(rule_);
    MapAnswer a;
    if (p0 > pc) {
        const double w = std::log(p0 / pc - 1.0);
        if (w > g.w_max) return std::nullopt;
        const double dw = (g.w_max - g.w_min) / (nw - 1);
        const double ub = (std::max(w, g.w_min) - g.w_min) / dw;
        const Stencil cb = stencil(ub, nw);
        const std::size_t cell = static_cast<std::size_t>(ia) * (nw - 1) + cell_of(ub, nw);
        a.outcome = Outcome::rebound;
        a.exact_restitution = alpha == 0.0;
        const double R = a.exact_restitution ? 1.0 : interp2(rb_R_, nw, ca, cb);
        a.exit_speed = std::sqrt(std::max(0.0, R * (p0 - pc) * (p0 + pc)));
        a.contact_time = interp2(rb_T_, nw, ca, cb);
        a.max_overlap = interp2(rb_M_, nw, ca, cb);
        a.dashpot = std::max(0.0, 0.5 * p0 * p0 - u_drop - 0.5 * a.exit_speed * a.exit_speed);
        a.error_restitution = a.exact_restitution ? 1e-15 : rb_err_e_[cell] * scale;
        a.error_contact_time = rb_err_T_[cell];
        a.error_max_overlap = rb_err_M_[cell];
    } else {
        const double u_max = stick_u_max(pc, g);
        const double ub = std::min(p0 < pc ? stick_u(p0, pc) : u_max, u_max) / u_max * (nu - 1);
        const Stencil cb = stencil(ub, nu);
        const std::size_t cell = static_cast<std::size_t>(ia) * (nu - 1) + cell_of(ub, nu);
        a.outcome = Outcome::stick;
        a.exact_restitution = true;
        a.dashpot = interp2(st_D_, nu, ca, cb);
        a.contact_time = interp2(st_T_, nu, ca, cb);
        a.max_overlap = interp2(st_M_, nu, ca, cb);
        a.error_contact_time = st_err_T_[cell];
        a.error_max_overlap = st_err_M_[cell];
    }
    // Within the uncertainty of p_c the outcome itself is uncertain: e may be off by the exit
    // speed of a rebound that close to p_c.
    const double band = 2.0 * pc_err_[ia] * pc;
    if (std::abs(p0 - pc) <= band) {
        a.exact_restitution = false;
        a.error_restitution = std::max(a.error_restitution, std::sqrt(2.0 * pc * 2.0 * band * std::max(1.0, rb_R_[ia * nw])) / v);
    }
    return a;
}

double JkrImpactMap::fraction_certified(double tol) const {
    std::size_t ok = 0;
    for (std::size_t k = 0; k < rb_err_e_.size(); ++k)
        ok += rb_err_e_[k] <= tol && rb_err_T_[k] <= tol && rb_err_M_[k] <= tol;
    return rb_err_e_.empty() ? 0.0 : double(ok) / double(rb_err_e_.size());
}

JkrImpactMap::Certificate JkrImpactMap::certificate() const {
    Certificate c{0, 0, 0, 0};
    for (float x : pc_err_) c.critical_speed = std::max(c.critical_speed, double(x));
    for (float x : rb_err_e_) c.restitution = std::max(c.restitution, double(x));
    for (float x : rb_err_T_) c.contact_time = std::max(c.contact_time, double(x));
    for (float x : st_err_T_) c.contact_time = std::max(c.contact_time, double(x));
    for (float x : rb_err_M_) c.max_overlap = std::max(c.max_overlap, double(x));
    for (float x : st_err_M_) c.max_overlap = std::max(c.max_overlap, double(x));
    return c;
}

// ---------------------------------------------------------------------------------------------
// Serialisation: a flat array of doubles (grid, then each table with its length).
std::vector<double> JkrImpactMap::serialise() const {
    std::vector<double> d = {double(rule_ == RuptureRule::max_tension), double(grid_.alpha_points), grid_.alpha_max,
                             double(grid_.rebound_points), grid_.w_min, grid_.w_max, double(grid_.stick_points),
                             grid_.u_max, grid_.reference_rtol, build_seconds_};
    auto put = [&d](const auto& v) {
        d.push_back(double(v.size()));
        d.insert(d.end(), v.begin(), v.end());
    };
    put(pc_), put(pc_err_), put(rb_R_), put(rb_T_), put(rb_M_), put(st_D_), put(st_T_), put(st_M_);
    put(rb_err_e_), put(rb_err_T_), put(rb_err_M_), put(st_err_T_), put(st_err_M_);
    return d;
}

std::optional<JkrImpactMap> JkrImpactMap::deserialise(const std::vector<double>& d) {
    if (d.size() < 10) return std::nullopt;
    JkrImpactMap m;
    m.rule_ = d[0] != 0.0 ? RuptureRule::max_tension : RuptureRule::critical_overlap;
    m.grid_.alpha_points = int(d[1]), m.grid_.alpha_max = d[2], m.grid_.rebound_points = int(d[3]);
    m.grid_.w_min = d[4], m.grid_.w_max = d[5], m.grid_.stick_points = int(d[6]), m.grid_.u_max = d[7];
    m.grid_.reference_rtol = d[8], m.build_seconds_ = d[9];
    std::size_t pos = 10;
    bool ok = true;
    auto get = [&](auto& v, std::size_t expected) {
        if (!ok || pos >= d.size() || d[pos] != double(expected) || pos + 1 + expected > d.size()) {
            ok = false;
            return;
        }
        v.assign(d.begin() + pos + 1, d.begin() + pos + 1 + expected);
        pos += 1 + expected;
    };
    const std::size_t na = m.grid_.alpha_points, nw = m.grid_.rebound_points, nu = m.grid_.stick_points;
    if (na < std::size_t(kPoints) || nw < std::size_t(kPoints) || nu < std::size_t(kPoints)) return std::nullopt;
    get(m.pc_, na), get(m.pc_err_, na - 1);
    get(m.rb_R_, na * nw), get(m.rb_T_, na * nw), get(m.rb_M_, na * nw);
    get(m.st_D_, na * nu), get(m.st_T_, na * nu), get(m.st_M_, na * nu);
    get(m.rb_err_e_, (na - 1) * (nw - 1)), get(m.rb_err_T_, (na - 1) * (nw - 1)), get(m.rb_err_M_, (na - 1) * (nw - 1));
    get(m.st_err_T_, (na - 1) * (nu - 1)), get(m.st_err_M_, (na - 1) * (nu - 1));
    if (!ok || pos != d.size()) return std::nullopt;
    return m;
}

void JkrImpactMap::save(const std::filesystem::path& file, std::uint64_t key) const {
    const std::vector<double> payload = serialise();
    const std::uint64_t n = payload.size();
    const std::uint64_t sum = fnv1a(payload.data(), n * sizeof(double));
    // Write beside the target, then rename: readers never see a half-written file.
    const std::filesystem::path tmp = file.string() + fmt::format(".tmp{}", std::hash<std::thread::id>{}(std::this_thread::get_id()));
    {
        std::ofstream out(tmp, std::ios::binary);
        if (!out) throw NumericalError(fmt::format("impact map: cannot write '{}'", tmp.string()));
        out.write(kMagic, sizeof kMagic);
        out.write(reinterpret_cast<const char*>(&kFormatVersion), 8);
        out.write(reinterpret_cast<const char*>(&key), 8);
        out.write(reinterpret_cast<const char*>(&n), 8);
        out.write(reinterpret_cast<const char*>(&sum), 8);
        out.write(reinterpret_cast<const char*>(payload.data()), std::streamsize(n * sizeof(double)));
        if (!out) throw NumericalError(fmt::format("impact map: writing '{}' failed", tmp.string()));
    }
    std::filesystem::rename(tmp, file);
}

std::optional<JkrImpactMap> JkrImpactMap::load(const std::filesystem::path& file, std::uint64_t key) {
    std::ifstream in(file, std::ios::binary);
    if (!in) return std::nullopt;
    char magic[8];
    std::uint64_t version = 0, k = 0, n = 0, sum = 0;
    in.read(magic, 8);
    in.read(reinterpret_cast<char*>(&version), 8);
    in.read(reinterpret_cast<char*>(&k), 8);
    in.read(reinterpret_cast<char*>(&n), 8);
    in.read(reinterpret_cast<char*>(&sum), 8);
    if (!in || std::memcmp(magic, kMagic, 8) != 0 || version != kFormatVersion || k != key || n > (1ull << 28))
        return std::nullopt;
    std::vector<double> payload(n);
    in.read(reinterpret_cast<char*>(payload.data()), std::streamsize(n * sizeof(double)));
    if (!in || in.peek() != std::char_traits<char>::eof()) return std::nullopt;
    if (fnv1a(payload.data(), n * sizeof(double)) != sum) return std::nullopt;
    return deserialise(payload);
}

// ---------------------------------------------------------------------------------------------
HertzImpactMap HertzImpactMap::build(double alpha_max, int points, double rtol) {
    HertzImpactMap m;
    m.alpha_max_ = alpha_max;
    const double da = alpha_max / (points - 1);
    const ContactSolverSpec ref = reference_solver(rtol);
    auto run = [&](double alpha) {
        NormalProblem p;
        p.law = NormalModel::hertz;
        p.alpha = alpha;
        return integrate_normal_episode(p, ref);
    };
    m.T_.resize(points), m.M_.resize(points);
    for (int i = 0; i < points; ++i) {
        const NormalEpisode e = run(i * da);
        m.T_[i] = e.contact_time, m.M_[i] = e.max_overlap;
        m.e_error_ = std::max(m.e_error_, std::abs(e.exit_speed - hertz_restitution(i * da)));
    }
    m.err_T_.assign(points - 1, 0.0f), m.err_M_.assign(points - 1, 0.0f);  // read by lookup below
    std::vector<double> mT(points - 1), mM(points - 1);
    for (int i = 0; i + 1 < points; ++i) {
        const double alpha = (i + 0.5) * da;
        const NormalEpisode e = run(alpha);
        const MapAnswer a = *m.lookup(alpha);
        mT[i] = std::abs(a.contact_time / e.contact_time - 1.0);
        mM[i] = std::abs(a.max_overlap / e.max_overlap - 1.0);
        m.e_error_ = std::max(m.e_error_, std::abs(e.exit_speed - hertz_restitution(alpha)));
    }
    m.err_T_ = dilate(mT, points - 1, 1, 100 * rtol);
    m.err_M_ = dilate(mM, points - 1, 1, 100 * rtol);
    m.e_error_ = 2.0 * m.e_error_ + 100 * rtol;
    return m;
}

std::optional<MapAnswer> HertzImpactMap::lookup(double alpha) const {
    if (!(alpha >= 0.0 && alpha <= alpha_max_) || T_.size() < std::size_t(kPoints)) return std::nullopt;
    MapAnswer a;
    a.outcome = Outcome::rebound;
    if (alpha == 0.0) {  // closed forms in Hertz impact units (contact.md section 5)
        a.max_overlap = std::pow(1.25, 0.4);
        a.contact_time = 0.8 * boost::math::beta(0.4, 0.5) * a.max_overlap;
        a.exit_speed = 1.0;
        a.exact_restitution = true;
        return a;
    }
    const int n = static_cast<int>(T_.size());
    const double u = alpha / (alpha_max_ / (n - 1));
    const Stencil c = stencil(u, n);
    const int cell = cell_of(u, n);
    a.exit_speed = hertz_restitution(alpha);
    a.contact_time = interp1(T_, c);
    a.max_overlap = interp1(M_, c);
    a.dashpot = 0.5 * (1.0 - a.exit_speed * a.exit_speed);
    a.error_restitution = e_error_;
    a.error_contact_time = err_T_[cell];
    a.error_max_overlap = err_M_[cell];
    return a;
}

// ---------------------------------------------------------------------------------------------
struct MapStore::Impl {
    std::filesystem::path dir;
    MapGrid grid;
    std::mutex mutex;
    std::optional<JkrImpactMap> jkr[2];
    std::optional<HertzImpactMap> hertz;
    std::string last_event;
    std::function<void(int, int)> progress;
};

MapStore::MapStore(std::filesystem::path directory, MapGrid grid) : impl_(std::make_unique<Impl>()) {
    impl_->dir = std::move(directory);
    impl_->grid = grid;
}
MapStore::~MapStore() = default;

std::uint64_t MapStore::key_for(RuptureRule rule) const {
    // everything the tables depend on: format, model, grid, integrator and the build
    // A fingerprint of the laws themselves: any change to their formulas or constants gives
    // another key, so a map built with the old ones is stale and never used.
    const LawPoint j = JkrLaw::at(0.77), h = HertzLaw::at(0.77);
    const std::string laws = fmt::format("{:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}", j.g, j.F,
                                         j.c, h.g, h.F, h.c, JkrLaw::energy(0.77), rupture_radius(rule), jkr::x_first_touch);
    const std::string what = fmt::format("fiberstick jkr map format {}; rule {}; grid {}; laws {}; episode dopri5 q=sqrt(a/a0) "
                                         "located-stick grazing-rupture; compiler {}",
                                         kFormatVersion, to_string(rule), impl_->grid.describe(), laws, __VERSION__);
    return fnv1a(what.data(), what.size());
}

std::filesystem::path MapStore::file_for(RuptureRule rule) const {
    return impl_->dir / fmt::format("jkr_map_{}_{:016x}.bin", to_string(rule), key_for(rule));
}

const JkrImpactMap& MapStore::jkr(RuptureRule rule) {
    std::lock_guard lock(impl_->mutex);
    std::optional<JkrImpactMap>& slot = impl_->jkr[rule == RuptureRule::max_tension];
    if (slot) return *slot;
    const std::filesystem::path file = file_for(rule);
    const bool existed = std::filesystem::exists(file);
    slot = JkrImpactMap::load(file, key_for(rule));
    if (slot) {
        impl_->last_event = "loaded " + file.string();
        return *slot;
    }
    slot = JkrImpactMap::build(rule, impl_->grid, impl_->progress);
    std::error_code ec;
    std::filesystem::create_directories(impl_->dir, ec);
    try {
        slot->save(file, key_for(rule));
        impl_->last_event = (existed ? "rebuilt (the file was corrupt or stale) " : "built ") + file.string();
    } catch (const std::exception& e) {
        impl_->last_event = std::string("built, not saved: ") + e.what();  // the map still serves this process
    }
    return *slot;
}

const HertzImpactMap& MapStore::hertz() {
    std::lock_guard lock(impl_->mutex);
    if (!impl_->hertz) impl_->hertz = HertzImpactMap::build(impl_->grid.alpha_max);
    return *impl_->hertz;
}

std::string MapStore::last_event() const {
    std::lock_guard lock(impl_->mutex);
    return impl_->last_event;
}

void MapStore::set_progress(std::function<void(int, int)> progress) {
    std::lock_guard lock(impl_->mutex);
    impl_->progress = std::move(progress);
}

std::filesystem::path MapStore::default_directory() {
    if (const char* d = std::getenv("FIBERSTICK_MAP_DIR"); d && *d) return d;
    if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::filesystem::path(x) / "fiberstick";
    if (const char* h = std::getenv("HOME"); h && *h) return std::filesystem::path(h) / ".cache" / "fiberstick";
    return std::filesystem::temp_directory_path() / "fiberstick";
}

}  // namespace fiberstick::impact
