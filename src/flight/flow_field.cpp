// Gas flow past the fiber (flow.md section 2): the analytic cylinder fields and the gridded field.
//
// Analytic fields. All share psi = U0 a_f F(rho) sin(theta) with
//   F(rho) = c_m / rho + c_1 rho + c_3 rho^3 + c_l rho ln(rho),
// the general 2-D Stokes solution with a sin(theta) dependence (uniform and potential flow are
// the special cases c_3 = c_l = 0). With xi = x / a_f, eta = y / a_f, s = rho^2 = xi^2 + eta^2 and
// sin(theta) = eta / rho this is psi = U0 y G(s), G = F / rho, so no trig and no square root
// is needed:
//   G = c_m / s + c_1 + c_3 s + (c_l / 2) ln s,
//   H = G'(rho) / rho = -2 c_m / s^2 + 2 c_3 + c_l / s,
//   K = H'(rho) / rho = 8 c_m / s^3 - 2 c_l / s^2,
//   u_x =  d psi / dy = U0 (G + eta^2 H),      u_y = -d psi / dx = -U0 xi eta H,
//   du_x/dx =  (U0/a_f) xi  (H + eta^2 K),     du_x/dy = (U0/a_f) eta (3 H + eta^2 K),
//   du_y/dx = -(U0/a_f) eta (H + xi^2 K),      du_y/dy = -du_x/dx   (divergence-free exactly),
//   vorticity = du_y/dx - du_x/dy = -(U0/a_f) eta (4 H + s K).
// These are the flow.md forms u_x = U0 [(F/rho) cos^2 + F' sin^2], u_y = U0 (F/rho - F') sin cos
// rewritten in Cartesian variables. Every formula of flow.md section 2 was checked: F(1) = F'(1)
// = 0 (viscous fields), F(b/a_f) = b/a_f (cell models: psi = U0 b sin(theta) = U0 y on r = b),
// zero vorticity on r = b (Kuwabara 1959) and zero shear stress on r = b (Happel 1959); all hold
// as written (the tests check them numerically).
//
// Domains. Cell models: r <= b = a_f / sqrt(solidity), inlet on the upstream half of r = b
// (psi = U0 y there, y_max = b). Open fields: inlet plane x = -L, window |y| <= y_max = L, exit box
// |x|, |y| <= 1.5 L (the window's edge streamline bulges to at most 1.17 L, Lamb at Re = 3), with
// L = 10 a_f for uniform and potential flow and, for Lamb, L = rho_in a_f where the axis speed is
// exactly U0 (F(rho)/rho = 1; flow.md's rho ~ exp(La + 1/2) up to the 1/rho^2 term: 3.95 a_f at
// Re = 3, 12.2 a_f at Re = 1, 1.2e4 a_f at Re = 1e-3). Further out the Lamb inner solution
// overshoots U0 (it grows like ln rho); nearer in, particles would start in a slowed flow.
//
// Gridded field: a CSV x,y,ux,uy on a tensor-product grid (spacing may vary), interpolated by
// bicubic Hermite patches whose nodal slopes d/dx, d/dy and cross derivative d2/dxdy come from
// 3-point (quadratic) finite differences on the grid (centred inside, one-sided at the edges). On
// a uniform grid this is Catmull-Rom / Keys cubic convolution. The interpolant is C1, reproduces
// biquadratic fields exactly, and its error is O(h^3) in the velocity and O(h^2) in the gradient
// (the exact derivative of the interpolant; it is not exactly divergence-free). Kuwabara field on
// a uniform grid, 2 <= rho <= 3.5: h = a_f/8: 2.9e-5 U0 and 2.1e-3 U0/a_f; h = a_f/16: 3.3e-6 U0
// and 5.4e-4 U0/a_f. It is local (4 x 4 nodes), so zeros stored inside the fiber only spoil the
// cells next to the surface: within ~2 h of r = a_f the error is O(h) (the field has a kink at the
// wall that a cubic cannot follow: 1.8e-2 U0 at h = a_f/16 for 1 <= rho <= 1.5). The fiber
// surface itself stays analytic (the trajectory code handles contact at r = a_f + r_p). Domain:
// the grid's bounding box; outside it the boundary cells' cubics are extended (in_domain() says
// where to stop); exits downstream at x = x_max and sideways at |y| = min(-y_min, y_max) = y_max of
// the inlet; the inlet plane is x_min + 1 % of the first cell. Columns may come in any order
// (others are ignored), rows in any order; '#' lines and blank lines are skipped. The field
// reports an estimate of its own interpolation error (interpolation_error() in the bulk,
// interpolation_error_near_fiber() next to the fiber), from the grid with every other node line
// removed (GridField::estimate_interpolation_error).
#include "flight/flow_field.hpp"

#include "core/errors.hpp"
#include "numerics/sin_cos.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <string_view>
#include <utility>
#include <vector>

namespace fiberstick::flight {

namespace {

// Solves f(y) = target for an increasing f on [lo, hi] with f(lo) <= target <= f(hi): Newton,
// safeguarded by bisection. fn(y) returns (f(y), f'(y)).
template <class Fn>
double solve_increasing(const Fn& fn, double target, double lo, double hi, double y, double ftol) {
    if (!(y > lo && y < hi)) y = 0.5 * (lo + hi);
    for (int it = 0; it < 200; ++it) {
        const auto [f, df] = fn(y);
        const double r = f - target;
        if (std::abs(r) <= ftol) return y;
        (r < 0.0 ? lo : hi) = y;
        double next = df > 0.0 ? y - r / df : 0.5 * (lo + hi);
        if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
        if (next == y || hi - lo <= 4.0 * std::numeric_limits<double>::epsilon() * std::abs(y)) return next;
        y = next;
    }
    return y;
}

// ---------------------------------------------------------------------------------------------
// Analytic cylinder fields.

struct Coefficients {  // F(rho) = m / rho + one rho + cube rho^3 + log rho ln(rho)
    double m = 0.0, one = 1.0, cube = 0.0, log = 0.0;
};

struct Domain {
    bool cell = false;
    double cell_radius = 0.0;  // cell models
    // open fields: inlet plane, window limit and the exit box (x <= x_extent downstream, |y| <= y_extent)
    double x_inlet = 0.0, y_max = 0.0, x_extent = 0.0, y_extent = 0.0;
};

// Inside the fiber the formulas are continued analytically (not physical; contact is found at
// r = a_f + r_p before); s is kept >= kMinS there so that r = 0 gives finite numbers.
constexpr double kMinS = 1e-6;

class CylinderField final : public FlowField {
public:
    CylinderField(std::string name, double a, double U, Coefficients c, Domain d)
        : FlowField(a, U), name_(std::move(name)), inv_a_(1.0 / a), c_(c), has_log_(c.log != 0.0), d_(d) {
        // F(1) and F'(1) at the wall (0 for the viscous fields, 0 and 2 for potential flow)
        wall_F_ = c_.m + c_.one + c_.cube, wall_dF_ = -c_.m + c_.one + 3.0 * c_.cube + c_.log;
        if (std::abs(wall_F_) < 1e-12 && std::abs(wall_dF_) < 1e-12) wall_F_ = wall_dF_ = 0.0;  // no-slip: exactly 0 at the wall
    }

    std::string name() const override { return name_; }

    FlowSample sample(const Eigen::Vector2d& p) const override {
        const double xi = p.x() * inv_a_, eta = p.y() * inv_a_;
        const double xi2 = xi * xi, eta2 = eta * eta;
        const double s = std::max(xi2 + eta2, kMinS);
        const double q = 1.0 / s;
        double G = c_.m * q + c_.one + c_.cube * s;
        if (has_log_) G += 0.5 * c_.log * std::log(s);
        const double H = 2.0 * c_.cube + q * (c_.log - 2.0 * c_.m * q);
        const double K = q * q * (8.0 * c_.m * q - 2.0 * c_.log);
        const double U = velocity(), A = U * inv_a_;
        FlowSample out;
        out.velocity = Eigen::Vector2d(U * (G + eta2 * H), -U * xi * eta * H);
        const double gxx = A * xi * (H + eta2 * K);
        const double gxy = A * eta * (3.0 * H + eta2 * K);
        const double gyx = -A * eta * (H + xi2 * K);
        out.gradient << gxx, gxy, gyx, -gxx;
        out.vorticity = gyx - gxy;
        return out;
    }

    // vorticity = -(U0/a_f) eta (4 H + s K) = -(U0/a_f) eta (8 c_3 + 2 c_l / s), differentiated
    std::optional<Eigen::Vector2d> vorticity_gradient(const Eigen::Vector2d& p) const override {
        const double xi = p.x() * inv_a_, eta = p.y() * inv_a_;
        const double s = std::max(xi * xi + eta * eta, kMinS), q = 1.0 / s;
        const double A = velocity() * inv_a_ * inv_a_;
        return Eigen::Vector2d(A * 4.0 * c_.log * xi * eta * q * q,
                               -A * (8.0 * c_.cube + 2.0 * c_.log * q - 4.0 * c_.log * eta * eta * q * q));
    }

    double stream_function(const Eigen::Vector2d& p) const override {
        return velocity() * p.y() * G(p.squaredNorm() * inv_a_ * inv_a_);
    }

    bool in_domain(const Eigen::Vector2d& p) const override {
        if (d_.cell) return p.squaredNorm() <= d_.cell_radius * d_.cell_radius * (1.0 + 1e-12);
        return std::abs(p.x()) <= d_.x_extent && std::abs(p.y()) <= d_.y_extent;
    }
    bool is_cell() const override { return d_.cell; }
    double cell_radius() const override { return d_.cell ? d_.cell_radius : 0.0; }
    double x_extent() const override { return d_.cell ? d_.cell_radius : d_.x_extent; }
    double y_extent() const override { return d_.cell ? d_.cell_radius : d_.y_extent; }

    Inlet inlet() const override {
        Inlet in;
        in.on_cell_boundary = d_.cell;
        in.x_inlet = d_.cell ? -d_.cell_radius : d_.x_inlet;
        in.cell_radius = d_.cell ? d_.cell_radius : 0.0;
        in.y_max = d_.cell ? d_.cell_radius : d_.y_max;
        return in;
    }

    // (polar() below: forms that keep full relative accuracy as s -> 0)
    PolarFlowSample sample_polar(double gap, double phi) const override { return polar<true>(gap, phi); }
    PolarFlowSample velocity_polar(double gap, double phi) const override { return polar<false>(gap, phi); }

    Eigen::Vector2d inlet_point(double psi) const override {
        const double U = velocity();
        if (d_.cell) {  // psi = U0 b sin(theta) = U0 y on r = b
            const double b = d_.cell_radius;
            const double y = std::clamp(psi / U, -b, b);
            return Eigen::Vector2d(-std::sqrt(std::max(b * b - y * y, 0.0)), y);
        }
        // psi(x_inlet, y) = U0 y G(s) is odd and increasing in y (u_x > 0 on the inlet plane)
        if (psi == 0.0) return Eigen::Vector2d(d_.x_inlet, 0.0);  // exactly on the symmetry line
        const double x = d_.x_inlet, target = std::abs(psi), hi = d_.y_extent;
        const double xi2 = x * x * inv_a_ * inv_a_;
        auto fn = [&](double y) {
            const Eigen::Vector2d p(x, y);
            return std::pair{stream_function(p), sample(p).velocity.x()};
        };
        double y = hi;
        if (target < stream_function(Eigen::Vector2d(x, hi)))
            y = solve_increasing(fn, target, 0.0, hi, target / (U * G(xi2)),
                                 1e-15 * std::max(target, U * fiber_radius()));
        return Eigen::Vector2d(x, std::copysign(y, psi));
    }

    double interception_efficiency(double R) const override { return F(1.0 + R); }

    // u_x = U0 [(F/rho) cos^2 + F' sin^2] >= 0 wherever F >= 0 and F' >= 0. Proven on
    // [rho_min, rho_max] by geometrically spaced samples: on each interval of width delta with
    // |F''| <= M, F' >= M delta / 2 at both ends bounds F' >= 0 in between; F(rho_min) >= 0 and
    // F' >= 0 give F >= 0.
    bool streamwise_velocity_nonnegative(double rho_min) const override {
        if (!(rho_min > 1.0)) return false;
        const double rho_max = d_.cell ? d_.cell_radius * inv_a_ : std::hypot(d_.x_extent, d_.y_extent) * inv_a_;
        if (rho_max <= rho_min) return true;
        if (F(rho_min) < 0.0) return false;
        auto dF = [&](double rho) {
            double d = -c_.m / (rho * rho) + c_.one + 3.0 * c_.cube * rho * rho;
            if (has_log_) d += c_.log * (std::log(rho) + 1.0);
            return d;
        };
        constexpr int kSamples = 1 << 14;
        const double ratio = std::pow(rho_max / rho_min, 1.0 / kSamples);
        double lo = rho_min, d_lo = dF(lo);
        for (int i = 1; i <= kSamples; ++i) {
            const double hi = i == kSamples ? rho_max : lo * ratio, d_hi = dF(hi);
            const double M = 2.0 * std::abs(c_.m) / (lo * lo * lo) + 6.0 * std::abs(c_.cube) * hi + std::abs(c_.log) / lo;
            if (std::min(d_lo, d_hi) < 0.5 * M * (hi - lo)) return false;
            lo = hi, d_lo = d_hi;
        }
        return true;
    }

private:
    // psi = U0 a F(rho) sin(theta), theta = pi - phi: u_r = -U0 F/rho cos(phi), u_phi = U0 F' sin(phi).
    // F(1 + s) and F'(1 + s) are summed as differences from their values at the wall, term by
    // term in s (log1p, expanded powers), so they keep full relative accuracy as s -> 0.
    // Gradient: also the four derivatives of (u_r, u_phi) in (s, phi).
    template <bool Gradient>
    PolarFlowSample polar(double gap, double phi) const {
        const double U = velocity(), s = gap, rho = 1.0 + s;
        const double inv_rho = 1.0 / rho;  // (one division for the three: each sat on the flight's critical path)
        const auto [sn, c] = numerics::sin_cos(phi);
        double F = wall_F_ - c_.m * s * inv_rho + c_.one * s + c_.cube * s * (3.0 + s * (3.0 + s));
        double dF = wall_dF_ + c_.m * s * (2.0 + s) * (inv_rho * inv_rho) + 3.0 * c_.cube * s * (2.0 + s);
        if (has_log_) {
            const double l1p = std::log1p(s);
            F += c_.log * rho * l1p, dF += c_.log * l1p;
        }
        PolarFlowSample p;
        p.cos_phi = c, p.sin_phi = sn;
        p.ur = -U * F * inv_rho * c;
        p.uphi = U * dF * sn;
        if constexpr (Gradient) {
            const double d2F = 2.0 * c_.m / (rho * rho * rho) + 6.0 * c_.cube * rho + (has_log_ ? c_.log / rho : 0.0);
            p.dur_ds = -U * c * (dF / rho - F / (rho * rho));
            p.dur_dphi = U * F / rho * sn;
            p.duphi_ds = U * d2F * sn;
            p.duphi_dphi = U * dF * c;
        }
        return p;
    }
    double G(double s) const {
        s = std::max(s, kMinS);
        double g = c_.m / s + c_.one + c_.cube * s;
        if (has_log_) g += 0.5 * c_.log * std::log(s);
        return g;
    }
    double F(double rho) const {
        double f = c_.m / rho + c_.one * rho + c_.cube * rho * rho * rho;
        if (has_log_) f += c_.log * rho * std::log(rho);
        return f;
    }

    std::string name_;
    double inv_a_;
    Coefficients c_;
    bool has_log_;
    Domain d_;
    double wall_F_ = 0.0, wall_dF_ = 0.0;  // F(1), F'(1)
};

// Open fields: the inlet plane x = -L, the window |y| <= L, the exit box 1.5 L. The streamlines
// from the window's edge bulge outwards around the fiber (at most ~1.2 L for Lamb at Re = 3,
// 1.005 L for potential flow at L = 10 a_f) and stay inside |y| <= 1.5 L.
Domain open_domain(double L) {
    Domain d;
    d.x_inlet = -L;
    d.y_max = L;
    d.x_extent = 1.5 * L;
    d.y_extent = 1.5 * L;
    return d;
}

Domain cell_domain(double b) {
    Domain d;
    d.cell = true;
    d.cell_radius = b;
    return d;
}

// ---------------------------------------------------------------------------------------------
// Gridded field.

struct Node {
    Eigen::Array2d f, fx, fy, fxy;  // (u_x, u_y) and their derivatives at the node
};

struct Hermite {  // cubic Hermite basis on a cell of width h at t in [0, 1]
    double v0, v1, s0, s1;      // values: f0, f1, h f'0, h f'1 weights
    double dv0, dv1, ds0, ds1;  // their d/dx
};

inline Hermite hermite(double t, double h) {
    const double t2 = t * t, t3 = t2 * t;
    Hermite b;
    b.v0 = 2.0 * t3 - 3.0 * t2 + 1.0;
    b.v1 = 1.0 - b.v0;
    b.s0 = h * (t3 - 2.0 * t2 + t);
    b.s1 = h * (t3 - t2);
    b.dv0 = 6.0 * (t2 - t) / h;
    b.dv1 = -b.dv0;
    b.ds0 = 3.0 * t2 - 4.0 * t + 1.0;
    b.ds1 = 3.0 * t2 - 2.0 * t;
    return b;
}

// Integral over [0, u] (in units of h) of a cubic Hermite with end values g0, g1 and slopes m0, m1.
inline double hermite_integral(double u, double h, double g0, double g1, double m0, double m1) {
    const double u2 = u * u, u3 = u2 * u, u4 = u3 * u;
    return h * (g0 * (u - u3 + 0.5 * u4) + g1 * (u3 - 0.5 * u4)) +
           h * h * (m0 * (0.5 * u2 - 2.0 / 3.0 * u3 + 0.25 * u4) + m1 * (0.25 * u4 - u3 / 3.0));
}

// One axis of the grid: sorted node coordinates and a fast cell lookup (O(1) also for a
// stretched axis: a table of buckets no wider than the narrowest cell gives the cell at each
// bucket's start, and at most a short scan finishes).
struct Axis {
    std::vector<double> v, inv_w;   // nodes, 1 / cell widths
    std::vector<std::uint32_t> bucket;  // stretched axes: the cell holding v[0] + k / inv_b
    bool uniform = false;
    double inv_h = 0.0, inv_b = 0.0;

    void init(std::vector<double> nodes) {
        v = std::move(nodes);
        const std::size_t n = v.size();
        inv_w.resize(n - 1);
        double min_w = std::numeric_limits<double>::infinity();
        for (std::size_t i = 0; i + 1 < n; ++i) {
            inv_w[i] = 1.0 / (v[i + 1] - v[i]);
            min_w = std::min(min_w, v[i + 1] - v[i]);
        }
        const double range = v.back() - v.front(), h = range / double(n - 1);
        uniform = true;
        for (std::size_t i = 0; i < n; ++i)
            if (std::abs(v[i] - (v.front() + double(i) * h)) > 1e-9 * h) uniform = false;
        inv_h = 1.0 / h;
        if (uniform) return;
        const std::size_t nb = std::clamp<std::size_t>(std::size_t(std::ceil(range / min_w)) + 1, n, 1u << 20);
        inv_b = double(nb) / range;
        bucket.resize(nb + 1);
        std::size_t i = 0;
        for (std::size_t k = 0; k <= nb; ++k) {
            const double q = v.front() + double(k) / inv_b;
            while (i + 2 < n && q >= v[i + 1]) ++i;
            bucket[k] = static_cast<std::uint32_t>(i);
        }
    }
    // The cell [v[i], v[i+1]] holding q (the first or last cell outside: the boundary cubics
    // are extended) and t = (q - v[i]) / width.
    std::pair<std::size_t, double> locate(double q) const {
        const std::size_t last = v.size() - 2;
        const double k = (q - v.front()) * (uniform ? inv_h : inv_b);
        std::size_t i;
        if (!(k >= 0.0)) {  // below the axis, or NaN
            i = 0;
        } else if (uniform) {
            i = std::min(static_cast<std::size_t>(std::min(k, double(last))), last);
            if (i < last && q >= v[i + 1]) ++i;  // rounding
            if (i > 0 && q < v[i]) --i;
        } else {
            const std::size_t kb = static_cast<std::size_t>(std::min(k, double(bucket.size() - 1)));
            i = bucket[kb];
            const std::size_t end = kb + 1 < bucket.size() ? bucket[kb + 1] : last;
            if (end - i <= 8) {
                while (i < end && q >= v[i + 1]) ++i;
            } else {
                i = std::size_t(std::upper_bound(v.begin() + std::ptrdiff_t(i) + 1, v.begin() + std::ptrdiff_t(end) + 1, q) -
                                v.begin()) - 1;
            }
            if (i > 0 && q < v[i]) --i;  // rounding at a bucket edge
        }
        return {i, (q - v[i]) * inv_w[i]};
    }
    double width(std::size_t i) const { return v[i + 1] - v[i]; }
};

// Weights of the derivative at xe of the quadratic through (x0, x1, x2).
std::array<double, 3> quadratic_slope_weights(double x0, double x1, double x2, double xe) {
    return {(2.0 * xe - x1 - x2) / ((x0 - x1) * (x0 - x2)), (2.0 * xe - x0 - x2) / ((x1 - x0) * (x1 - x2)),
            (2.0 * xe - x0 - x1) / ((x2 - x0) * (x2 - x1))};
}

// The stencil (first node, weights) of the 3-point slope at node i of a sorted axis.
std::pair<std::size_t, std::array<double, 3>> slope_stencil(const std::vector<double>& v, std::size_t i) {
    const std::size_t n = v.size();
    const std::size_t i0 = i == 0 ? 0 : (i == n - 1 ? n - 3 : i - 1);
    return {i0, quadratic_slope_weights(v[i0], v[i0 + 1], v[i0 + 2], v[i])};
}

// The nodal slopes d/dx, d/dy and d2/dxdy of the nodes' values (index i * ny + j): 3-point
// (quadratic) differences along each axis, the cross derivative as d/dy of d/dx.
void compute_slopes(const Axis& ax, const Axis& ay, std::vector<Node>& nodes) {
    const std::size_t nx = ax.v.size(), ny = ay.v.size();
    for (std::size_t j = 0; j < ny; ++j)
        for (std::size_t i = 0; i < nx; ++i) {
            const auto [i0, w] = slope_stencil(ax.v, i);
            Eigen::Array2d d = Eigen::Array2d::Zero();
            for (std::size_t k = 0; k < 3; ++k) d += w[k] * nodes[(i0 + k) * ny + j].f;
            nodes[i * ny + j].fx = d;
        }
    for (std::size_t i = 0; i < nx; ++i)
        for (std::size_t j = 0; j < ny; ++j) {
            const auto [j0, w] = slope_stencil(ay.v, j);
            Eigen::Array2d d = Eigen::Array2d::Zero(), dx = Eigen::Array2d::Zero();
            for (std::size_t k = 0; k < 3; ++k) {
                d += w[k] * nodes[i * ny + j0 + k].f;
                dx += w[k] * nodes[i * ny + j0 + k].fx;
            }
            nodes[i * ny + j].fy = d;
            nodes[i * ny + j].fxy = dx;
        }
}

// The value (no derivatives) of the bicubic Hermite interpolant in cell (i, j) at the local
// coordinates (t, u) in [0, 1]^2.
Eigen::Array2d interpolated_value(const Axis& ax, const Axis& ay, const std::vector<Node>& nodes, std::size_t i,
                                  double t, std::size_t j, double u) {
    const Hermite bx = hermite(t, ax.width(i)), by = hermite(u, ay.width(j));
    const std::size_t ny = ay.v.size();
    const Node& n00 = nodes[i * ny + j];
    const Node& n01 = nodes[i * ny + j + 1];
    const Node& n10 = nodes[(i + 1) * ny + j];
    const Node& n11 = nodes[(i + 1) * ny + j + 1];
    const Eigen::Array2d P0 = by.v0 * n00.f + by.v1 * n01.f + by.s0 * n00.fy + by.s1 * n01.fy;
    const Eigen::Array2d P1 = by.v0 * n10.f + by.v1 * n11.f + by.s0 * n10.fy + by.s1 * n11.fy;
    const Eigen::Array2d Q0 = by.v0 * n00.fx + by.v1 * n01.fx + by.s0 * n00.fxy + by.s1 * n01.fxy;
    const Eigen::Array2d Q1 = by.v0 * n10.fx + by.v1 * n11.fx + by.s0 * n10.fxy + by.s1 * n11.fxy;
    return bx.v0 * P0 + bx.v1 * P1 + bx.s0 * Q0 + bx.s1 * Q1;
}

std::string_view trim(std::string_view s) {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
    return s;
}

std::vector<std::string_view> split_csv(std::string_view line) {
    std::vector<std::string_view> out;
    for (;;) {
        const auto comma = line.find(',');
        out.push_back(trim(line.substr(0, comma)));
        if (comma == std::string_view::npos) return out;
        line.remove_prefix(comma + 1);
    }
}

std::optional<double> parse_number(std::string_view s) {
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || ptr != s.data() + s.size() || s.empty() || !std::isfinite(v)) return std::nullopt;
    return v;
}

struct Row {
    double x, y, ux, uy;
    long line;
};

// Reads and checks the CSV: header with columns x, y, ux, uy (any order; other columns are
// ignored), one row per grid point, '#' comment lines and blank lines skipped.
std::vector<Row> read_grid_csv(const std::string& path) {
    std::ifstream in(path);
    if (!in)
        throw InputError(fmt::format("{}: cannot open the flow grid file (flow.file): {}", path, std::strerror(errno)));
    std::string text;
    long line_no = 0;
    std::array<std::size_t, 4> col{};  // positions of x, y, ux, uy
    constexpr std::array<std::string_view, 4> kNames{"x", "y", "ux", "uy"};
    std::size_t ncols = 0;
    bool have_header = false;
    std::vector<Row> rows;
    while (std::getline(in, text)) {
        ++line_no;
        std::string_view line = trim(text);
        if (line_no == 1 && line.starts_with("\xEF\xBB\xBF")) line = trim(line.substr(3));  // UTF-8 BOM
        if (line.empty() || line.front() == '#') continue;
        const auto fields = split_csv(line);
        if (!have_header) {
            std::array<bool, 4> found{};
            for (std::size_t k = 0; k < fields.size(); ++k) {
                std::string_view name = fields[k];
                if (name.size() >= 2 && name.front() == '"' && name.back() == '"') name = name.substr(1, name.size() - 2);
                for (std::size_t c = 0; c < 4; ++c)
                    if (name == kNames[c]) {
                        if (found[c])
                            throw InputError(fmt::format("{}:{}: flow grid header names column '{}' twice", path,
                                                         line_no, kNames[c]));
                        found[c] = true, col[c] = k;
                    }
            }
            for (std::size_t c = 0; c < 4; ++c)
                if (!found[c])
                    throw InputError(fmt::format(
                        "{}:{}: flow grid header {:?} has no column '{}': expected the columns x,y,ux,uy "
                        "(coordinates in m from the fiber axis, velocities in m/s)",
                        path, line_no, std::string(line), kNames[c]));
            ncols = fields.size();
            have_header = true;
            continue;
        }
        if (fields.size() != ncols)
            throw InputError(fmt::format("{}:{}: flow grid row has {} fields, the header has {}", path, line_no,
                                         fields.size(), ncols));
        std::array<double, 4> v{};
        for (std::size_t c = 0; c < 4; ++c) {
            const auto value = parse_number(fields[col[c]]);
            if (!value)
                throw InputError(fmt::format("{}:{}: flow grid column '{}' = {:?} is not a finite number", path,
                                             line_no, kNames[c], std::string(fields[col[c]])));
            v[c] = *value;
        }
        rows.push_back({v[0], v[1], v[2], v[3], line_no});
    }
    if (in.bad()) throw InputError(fmt::format("{}: cannot read the flow grid file (flow.file)", path));
    if (!have_header) throw InputError(fmt::format("{}: the flow grid file is empty: expected a CSV with columns x,y,ux,uy", path));
    if (rows.empty()) throw InputError(fmt::format("{}: the flow grid file has a header but no data rows", path));
    return rows;
}

class GridField final : public FlowField {
public:
    GridField(const std::string& path, double a, double U) : FlowField(a, U) {
        const std::vector<Row> rows = read_grid_csv(path);
        // the distinct coordinates
        std::vector<double> xs, ys;
        for (const Row& r : rows) xs.push_back(r.x), ys.push_back(r.y);
        auto unique_sorted = [](std::vector<double>& v) {
            std::sort(v.begin(), v.end());
            v.erase(std::unique(v.begin(), v.end()), v.end());
        };
        unique_sorted(xs);
        unique_sorted(ys);
        const std::size_t nx = xs.size(), ny = ys.size();
        if (nx < 4 || ny < 4)
            throw InputError(fmt::format("{}: the flow grid has {} distinct x and {} distinct y values: at least 4 "
                                         "of each are needed (a regular grid, every (x, y) once)",
                                         path, nx, ny));
        // every (x, y) exactly once
        std::vector<long> line_of(nx * ny, 0);
        std::vector<std::size_t> per_x(nx, 0), per_y(ny, 0);
        std::vector<long> first_line_x(nx, 0), first_line_y(ny, 0);
        nodes_.resize(nx * ny);
        for (const Row& r : rows) {
            const std::size_t i = std::size_t(std::lower_bound(xs.begin(), xs.end(), r.x) - xs.begin());
            const std::size_t j = std::size_t(std::lower_bound(ys.begin(), ys.end(), r.y) - ys.begin());
            long& seen = line_of[i * ny + j];
            if (seen)
                throw InputError(fmt::format("{}:{}: flow grid point (x = {}, y = {}) appears twice (first on line {})",
                                             path, r.line, r.x, r.y, seen));
            seen = r.line;
            if (!per_x[i]++) first_line_x[i] = r.line;
            if (!per_y[j]++) first_line_y[j] = r.line;
            nodes_[i * ny + j].f = Eigen::Array2d(r.ux, r.uy);
        }
        if (rows.size() != nx * ny) {
            // name the sparsest coordinate: usually a value printed with a different rounding
            const auto ix = std::size_t(std::min_element(per_x.begin(), per_x.end()) - per_x.begin());
            const auto jy = std::size_t(std::min_element(per_y.begin(), per_y.end()) - per_y.begin());
            const bool by_x = double(per_x[ix]) / double(ny) <= double(per_y[jy]) / double(nx);
            std::size_t mi = 0, mj = 0;
            for (std::size_t k = 0; k < nx * ny; ++k)
                if (!line_of[k]) {
                    mi = k / ny, mj = k % ny;
                    break;
                }
            throw InputError(fmt::format(
                "{}:{}: irregular flow grid: {} = {} (first on this line) occurs in {} of the {} rows it needs; "
                "{} distinct x and {} distinct y values need {} points, the file has {} (no point at x = {}, y = {}). "
                "Expected a regular grid: every (x, y) of the sorted x and y values exactly once",
                path, by_x ? first_line_x[ix] : first_line_y[jy], by_x ? "x" : "y", by_x ? xs[ix] : ys[jy],
                by_x ? per_x[ix] : per_y[jy], by_x ? ny : nx, nx, ny, nx * ny, rows.size(), xs[mi], ys[mj]));
        }
        const double a_f = fiber_radius();
        if (!(xs.front() <= -a_f && xs.back() >= a_f && ys.front() <= -a_f && ys.back() >= a_f))
            throw InputError(fmt::format(
                "{}: the flow grid (x from {} to {}, y from {} to {}) does not enclose the fiber (radius {} m at the "
                "origin): coordinates must be in m relative to the fiber axis, with the fiber inside the grid",
                path, xs.front(), xs.back(), ys.front(), ys.back(), a_f));
        ax_.init(std::move(xs));
        ay_.init(std::move(ys));
        compute_slopes(ax_, ay_, nodes_);
        compute_stream_integrals();

        x_inlet_ = ax_.v[0] + 0.01 * ax_.width(0);
        y_half_ = std::min(-ay_.v.front(), ay_.v.back());
        // seeding needs inflow across the inlet plane (psi increasing in y there)
        for (std::size_t j = 0; j < ny; ++j)
            for (double t : {0.0, 0.5}) {
                if (j + 1 == ny && t > 0.0) continue;
                const double y = j + 1 < ny ? ay_.v[j] + t * ay_.width(j) : ay_.v[j];
                const double ux = sample(Eigen::Vector2d(x_inlet_, y)).velocity.x();
                if (!(ux > 0.0))
                    throw InputError(fmt::format(
                        "{}: the flow grid has u_x = {} m/s <= 0 at its upstream edge (x = {} m, y = {} m): the "
                        "flow must enter the grid across x = x_min (mean flow along +x)",
                        path, ux, x_inlet_, y));
            }
        estimate_interpolation_error();
    }

    std::string name() const override { return "grid"; }

    FlowSample sample(const Eigen::Vector2d& p) const override {
        const auto [i, t] = ax_.locate(p.x());
        const auto [j, u] = ay_.locate(p.y());
        const Hermite bx = hermite(t, ax_.width(i)), by = hermite(u, ay_.width(j));
        const std::size_t ny = ay_.v.size();
        const Node& n00 = nodes_[i * ny + j];
        const Node& n01 = nodes_[i * ny + j + 1];
        const Node& n10 = nodes_[(i + 1) * ny + j];
        const Node& n11 = nodes_[(i + 1) * ny + j + 1];
        // along y on the two x-lines: the value (P) and d/dx (Q), and their y-derivatives
        const Eigen::Array2d P0 = by.v0 * n00.f + by.v1 * n01.f + by.s0 * n00.fy + by.s1 * n01.fy;
        const Eigen::Array2d P1 = by.v0 * n10.f + by.v1 * n11.f + by.s0 * n10.fy + by.s1 * n11.fy;
        const Eigen::Array2d Q0 = by.v0 * n00.fx + by.v1 * n01.fx + by.s0 * n00.fxy + by.s1 * n01.fxy;
        const Eigen::Array2d Q1 = by.v0 * n10.fx + by.v1 * n11.fx + by.s0 * n10.fxy + by.s1 * n11.fxy;
        const Eigen::Array2d dP0 = by.dv0 * n00.f + by.dv1 * n01.f + by.ds0 * n00.fy + by.ds1 * n01.fy;
        const Eigen::Array2d dP1 = by.dv0 * n10.f + by.dv1 * n11.f + by.ds0 * n10.fy + by.ds1 * n11.fy;
        const Eigen::Array2d dQ0 = by.dv0 * n00.fx + by.dv1 * n01.fx + by.ds0 * n00.fxy + by.ds1 * n01.fxy;
        const Eigen::Array2d dQ1 = by.dv0 * n10.fx + by.dv1 * n11.fx + by.ds0 * n10.fxy + by.ds1 * n11.fxy;
        const Eigen::Array2d val = bx.v0 * P0 + bx.v1 * P1 + bx.s0 * Q0 + bx.s1 * Q1;
        const Eigen::Array2d ddx = bx.dv0 * P0 + bx.dv1 * P1 + bx.ds0 * Q0 + bx.ds1 * Q1;
        const Eigen::Array2d ddy = bx.v0 * dP0 + bx.v1 * dP1 + bx.s0 * dQ0 + bx.s1 * dQ1;
        FlowSample out;
        out.velocity = val.matrix();
        out.gradient.col(0) = ddx.matrix();
        out.gradient.col(1) = ddy.matrix();
        out.vorticity = ddx.y() - ddy.x();
        return out;
    }

    // psi(x, y) = integral of the interpolated u_x from 0 to y along x = const (psi = 0 on the
    // symmetry line). The interpolant is a cubic in y on each cell, integrated exactly (cumulative
    // node integrals + the partial cell; O(1) per call), so d psi/dy = u_x exactly, while
    // -d psi/dx = u_y only to the divergence of the interpolant (O(h^2)). Against the true stream
    // function the error is the integral of the u_x error: O(h^3) |y| on lines x = const that
    // stay > 2 h from the fiber (6e-7 U0 a_f at h = a_f/16 for Kuwabara), O(h^2) on lines that
    // cross the fiber (|x| < a_f + 2 h: the poor cells next to the wall, and whatever the file
    // holds inside the fiber, zeros expected, are integrated through).
    double stream_function(const Eigen::Vector2d& p) const override {
        const auto [i, t] = ax_.locate(p.x());
        const auto [j, u] = ay_.locate(p.y());
        const Hermite bx = hermite(t, ax_.width(i));
        return bx.v0 * line_integral(i, j, u, false) + bx.v1 * line_integral(i + 1, j, u, false) +
               bx.s0 * line_integral(i, j, u, true) + bx.s1 * line_integral(i + 1, j, u, true);
    }

    bool in_domain(const Eigen::Vector2d& p) const override {
        return p.x() >= ax_.v.front() && p.x() <= ax_.v.back() && p.y() >= ay_.v.front() && p.y() <= ay_.v.back();
    }
    bool is_cell() const override { return false; }
    // exits: downstream x = x_max (the trajectory code tests x > x_extent), sideways |y| = y_extent
    double x_extent() const override { return ax_.v.back(); }
    double y_extent() const override { return y_half_; }

    Inlet inlet() const override {
        Inlet in;
        in.x_inlet = x_inlet_;
        in.y_max = y_half_;
        return in;
    }

    Eigen::Vector2d inlet_point(double psi) const override {
        const double lo = -y_half_, hi = y_half_;
        const Eigen::Vector2d plo(x_inlet_, lo), phi(x_inlet_, hi);
        if (psi <= stream_function(plo)) return plo;  // beyond the grid: clamped to its edge
        if (psi >= stream_function(phi)) return phi;
        auto fn = [&](double y) {
            const Eigen::Vector2d p(x_inlet_, y);
            return std::pair{stream_function(p), sample(p).velocity.x()};
        };
        const double u_axis = sample(Eigen::Vector2d(x_inlet_, 0.0)).velocity.x();
        const double y = solve_increasing(fn, psi, lo, hi, psi / u_axis,
                                          1e-14 * std::max(std::abs(psi), velocity() * fiber_radius()));
        return Eigen::Vector2d(x_inlet_, y);
    }

    // eta_R = (max psi - min psi on the circle r = (1 + R) a_f) / (2 U0 a_f): the flux of the
    // streamlines that come within (1 + R) a_f of the axis (F(1 + R) for a symmetric analytic
    // field). psi is integrated along the circle itself from the front point (-(1 + R) a_f, 0),
    // where psi = 0, as the flux d psi = r (u_x cos(phi) - u_y sin(phi)) d phi across it (upper
    // half; mirrored below): the circle stays out of the cells next to the fiber surface where
    // the interpolant is poor (for R a_f > 2 h), unlike stream_function()'s lines x = const.
    double interception_efficiency(double R) const override {
        const double r = (1.0 + R) * fiber_radius();
        return (circle_psi_extremum(r, 1.0) - circle_psi_extremum(r, -1.0)) / (2.0 * velocity() * fiber_radius());
    }

    double interpolation_error() const override { return error_bulk_; }
    double interpolation_error_near_fiber() const override { return error_near_; }

private:
    // The Richardson-style estimate of the interpolation error (see the header): the interpolant
    // of the grid with every other node line removed (nodes 0, 2, 4, ... of each axis; an even
    // node count leaves the last cell out) against the full-resolution interpolant at the centres
    // of the fine cells. There the fine interpolant's leading O(h^3) error term vanishes (along
    // each axis it is h^3 u''' t (1 - t) (1 - 2 t) / 6, from the slopes' h^2 u''' / 6, zero at
    // t = 1/2), while the coarse one's is within 3 % of its largest (t = 1/4 or 3/4 of a coarse
    // cell: 0.09375 against the maximum sqrt(3)/18 = 0.0962), so the difference is the coarse
    // error near its worst and the fine error is that / 2^3 (third order). Next to the fiber the
    // error is O(h) (the kink between the stored interior and the flow) and the difference is
    // taken as the fine error itself ((coarse - fine) / (2^1 - 1)). (The simpler comparison of the
    // coarse interpolant with the stored values at the removed nodes samples only t = 0 or 1/2 of
    // the coarse cells, where the h^3 term vanishes: it underestimated the Kuwabara error 4-7x.)
    // "Next to the fiber": the coarse interpolant's stencil, coarse nodes I-1 .. I+2 of each axis
    // (all fine nodes within 2 coarse = 4 fine cells of the cell), holds a node inside r < a_f.
    // Points inside the fiber are skipped. O(nodes), one evaluation of each interpolant per cell.
    void estimate_interpolation_error() {
        constexpr double nan = std::numeric_limits<double>::quiet_NaN();
        error_bulk_ = error_near_ = nan;
        const std::size_t nx = ax_.v.size(), ny = ay_.v.size();
        const std::size_t cnx = (nx + 1) / 2, cny = (ny + 1) / 2;  // coarse nodes: the even ones
        if (cnx < 4 || cny < 4) return;                            // too few to decimate
        Axis cx, cy;
        std::vector<double> xs(cnx), ys(cny);
        for (std::size_t I = 0; I < cnx; ++I) xs[I] = ax_.v[2 * I];
        for (std::size_t J = 0; J < cny; ++J) ys[J] = ay_.v[2 * J];
        cx.init(std::move(xs));
        cy.init(std::move(ys));
        std::vector<Node> coarse(cnx * cny);
        for (std::size_t I = 0; I < cnx; ++I)
            for (std::size_t J = 0; J < cny; ++J) coarse[I * cny + J].f = nodes_[2 * I * ny + 2 * J].f;
        compute_slopes(cx, cy, coarse);
        const double a2 = fiber_radius() * fiber_radius();
        auto inside = [&](std::size_t i, std::size_t j) { return ax_.v[i] * ax_.v[i] + ay_.v[j] * ay_.v[j] < a2; };
        double bulk = -1.0, near = -1.0;
        for (std::size_t I = 0; I + 1 < cnx; ++I)
            for (std::size_t J = 0; J + 1 < cny; ++J) {
                // the coarse stencil: coarse nodes I-1 .. I+2 (clamped), i.e. fine 2 (I-1) .. 2 (I+2)
                const std::size_t i_lo = 2 * (I > 0 ? I - 1 : 0), i_hi = 2 * std::min(I + 2, cnx - 1);
                const std::size_t j_lo = 2 * (J > 0 ? J - 1 : 0), j_hi = 2 * std::min(J + 2, cny - 1);
                bool is_near = false;
                for (std::size_t i = i_lo; i <= i_hi && !is_near; ++i)
                    for (std::size_t j = j_lo; j <= j_hi && !is_near; ++j) is_near = inside(i, j);
                for (std::size_t i = 2 * I; i < 2 * I + 2; ++i)
                    for (std::size_t j = 2 * J; j < 2 * J + 2; ++j) {
                        const double x = ax_.v[i] + 0.5 * ax_.width(i), y = ay_.v[j] + 0.5 * ay_.width(j);
                        if (x * x + y * y < a2) continue;  // inside the fiber: not flow
                        const Eigen::Array2d fine = interpolated_value(ax_, ay_, nodes_, i, 0.5, j, 0.5);
                        const Eigen::Array2d crs = interpolated_value(cx, cy, coarse, I, (x - cx.v[I]) * cx.inv_w[I],
                                                                      J, (y - cy.v[J]) * cy.inv_w[J]);
                        double& m = is_near ? near : bulk;
                        m = std::max(m, (fine - crs).matrix().norm());
                    }
            }
        if (bulk >= 0.0) error_bulk_ = bulk / 8.0;  // third order: the coarse error / 2^3
        if (near >= 0.0) error_near_ = near;        // first order: (coarse - fine) / (2^1 - 1)
    }

    // max (side = +1, upper half) or min (side = -1, lower half) of psi on the circle of radius
    // r, P(phi) = r (-cos(phi), side sin(phi)), phi in [0, pi] from the front point.
    double circle_psi_extremum(double r, double side) const {
        constexpr double pi = 3.14159265358979323846;
        auto dpsi = [&](double phi) {  // d psi / d phi
            const double c = std::cos(phi), s = std::sin(phi);
            const Eigen::Vector2d u = sample(Eigen::Vector2d(-r * c, side * r * s)).velocity;
            return r * (side * u.x() * c - u.y() * s);
        };
        auto gauss = [&](double a, double b) {  // 4-point Gauss-Legendre
            constexpr double x1 = 0.33998104358485626, x2 = 0.86113631159405258;
            constexpr double w1 = 0.65214515486254614, w2 = 0.34785484513745386;
            const double m = 0.5 * (a + b), h = 0.5 * (b - a);
            return h * (w1 * (dpsi(m - h * x1) + dpsi(m + h * x1)) + w2 * (dpsi(m - h * x2) + dpsi(m + h * x2)));
        };
        constexpr int n = 512;
        double psi = stream_function(Eigen::Vector2d(-r, 0.0));  // 0 on the symmetry line
        double best = side * psi, prev = dpsi(0.0);
        for (int k = 0; k < n; ++k) {
            const double a = pi * k / n, b = pi * (k + 1) / n, next = dpsi(b);
            if (side * prev > 0.0 && side * next <= 0.0) {  // psi peaks inside: d psi/d phi = 0
                double lo = a, hi = b;
                for (int it = 0; it < 60; ++it) {
                    const double mid = 0.5 * (lo + hi);
                    (side * dpsi(mid) > 0.0 ? lo : hi) = mid;
                }
                best = std::max(best, side * (psi + gauss(a, 0.5 * (lo + hi))));
            }
            psi += gauss(a, b);
            best = std::max(best, side * psi);
            prev = next;
        }
        return side * best;
    }

    // Along each x-line i: the cumulative integrals from y = 0 to the nodes of the 1-D Hermite
    // in y of u_x (values f, slopes fy) and of du_x/dx (values fx, slopes fxy).
    void compute_stream_integrals() {
        const std::size_t nx = ax_.v.size(), ny = ay_.v.size();
        cum_.assign(2 * nx * ny, 0.0);
        const auto [j0, u0] = ay_.locate(0.0);
        for (std::size_t i = 0; i < nx; ++i)
            for (int q = 0; q < 2; ++q) {
                double* c = &cum_[(2 * i + q) * ny];
                for (std::size_t j = 0; j + 1 < ny; ++j) c[j + 1] = c[j] + cell_integral(i, j, 1.0, q == 1);
                const double at0 = c[j0] + cell_integral(i, j0, u0, q == 1);
                for (std::size_t j = 0; j < ny; ++j) c[j] -= at0;
            }
    }
    double cell_integral(std::size_t i, std::size_t j, double u, bool dx) const {
        const std::size_t ny = ay_.v.size();
        const Node& a = nodes_[i * ny + j];
        const Node& b = nodes_[i * ny + j + 1];
        return dx ? hermite_integral(u, ay_.width(j), a.fx.x(), b.fx.x(), a.fxy.x(), b.fxy.x())
                  : hermite_integral(u, ay_.width(j), a.f.x(), b.f.x(), a.fy.x(), b.fy.x());
    }
    double line_integral(std::size_t i, std::size_t j, double u, bool dx) const {
        return cum_[(2 * i + (dx ? 1 : 0)) * ay_.v.size() + j] + cell_integral(i, j, u, dx);
    }

    Axis ax_, ay_;
    std::vector<Node> nodes_;  // index i * ny + j
    std::vector<double> cum_;  // (2 i + q) * ny + j
    double x_inlet_ = 0.0, y_half_ = 0.0;
    double error_bulk_ = 0.0, error_near_ = 0.0;  // estimate_interpolation_error(), m/s
};

// ---------------------------------------------------------------------------------------------
// Validity checks.

void require_positive(std::string_view key, double v) {
    if (!(v > 0.0) || !std::isfinite(v))
        throw InputError(fmt::format("{} = {} is out of range: allowed (0, inf)", key, v));
}

}  // namespace

std::unique_ptr<FlowField> make_flow_field(const FlowSpec& flow, double fiber_diameter) {
    require_positive("fiber.diameter", fiber_diameter);
    require_positive("flow.velocity", flow.velocity);
    const double a = 0.5 * fiber_diameter, U = flow.velocity;
    const char* model = to_string(flow.model);

    switch (flow.model) {
    case FlowModel::uniform:
        return std::make_unique<CylinderField>(model, a, U, Coefficients{0.0, 1.0, 0.0, 0.0}, open_domain(10.0 * a));
    case FlowModel::potential:
        return std::make_unique<CylinderField>(model, a, U, Coefficients{-1.0, 1.0, 0.0, 0.0}, open_domain(10.0 * a));
    case FlowModel::kuwabara:
    case FlowModel::happel: {
        const double al = flow.solidity;
        if (!(al > 0.0 && al < 0.5))
            throw InputError(fmt::format(
                "flow.solidity = {} is outside the cell model's validity (0, 0.5) (flow.model = \"{}\"; the solidity "
                "is the fiber volume fraction)",
                al, model));
        Coefficients c;
        if (flow.model == FlowModel::kuwabara) {  // Kuwabara (1959): zero vorticity on r = b
            const double ku = -0.5 * std::log(al) - 0.75 + al - 0.25 * al * al;
            const double k = 1.0 / (2.0 * ku);
            c = {(1.0 - 0.5 * al) * k, -(1.0 - al) * k, -0.5 * al * k, 2.0 * k};
        } else {  // Happel (1959): zero shear stress on r = b
            const double a2 = al * al;
            const double ha = -0.5 * std::log(al) - 0.5 * (1.0 - a2) / (1.0 + a2);
            const double k = 1.0 / (2.0 * ha);
            c = {k / (1.0 + a2), -(1.0 - a2) / (1.0 + a2) * k, -a2 / (1.0 + a2) * k, 2.0 * k};
        }
        return std::make_unique<CylinderField>(model, a, U, c, cell_domain(a / std::sqrt(al)));
    }
    case FlowModel::lamb: {
        require_positive("flow.gas_density", flow.gas_density);
        require_positive("flow.viscosity", flow.viscosity);
        const double re = flow.gas_density * U * fiber_diameter / flow.viscosity;
        const double la = 2.002 - std::log(re);
        if (!(re < 3.0) || !(la > 0.0))
            throw InputError(fmt::format(
                "flow.model = \"lamb\" is an Oseen solution for fiber Reynolds numbers up to about 1 (refused above 3); "
                "here Re = rho_g U0 d_f / mu = {:.4g} (flow.gas_density = {}, flow.velocity = {}, fiber.diameter = {}, "
                "flow.viscosity = {}): use flow.model = \"grid\" with a Navier-Stokes field",
                re, flow.gas_density, U, fiber_diameter, flow.viscosity));
        const double k = 1.0 / (2.0 * la);
        const Coefficients c{k, -k, 0.0, 2.0 * k};
        // The inlet where the axis speed is U0: G(s) = 1 on y = 0, near s = exp(2 La + 1)
        // (flow.md: rho ~ exp(La + 1/2)); Newton in v = ln s.
        double v = 2.0 * la + 1.0;
        for (int it = 0; it < 50; ++it) {
            const double g = c.m * std::exp(-v) + c.one + 0.5 * c.log * v - 1.0;
            const double dg = -c.m * std::exp(-v) + 0.5 * c.log;
            const double dv = g / dg;
            v -= dv;
            if (std::abs(dv) < 1e-15 * std::max(1.0, std::abs(v))) break;
        }
        return std::make_unique<CylinderField>(model, a, U, c, open_domain(std::exp(0.5 * v) * a));
    }
    case FlowModel::grid:
        if (flow.file.empty())
            throw InputError("flow.file is missing: it is required for flow.model = \"grid\" (a CSV x,y,ux,uy)");
        return std::make_unique<GridField>(flow.file, a, U);
    }
    throw InputError(fmt::format("flow.model = {} is not a known flow model", static_cast<int>(flow.model)));
}


PolarFlowSample FlowField::sample_polar(double gap, double phi) const {
    const double a = fiber_radius(), rho = 1.0 + gap, c = std::cos(phi), sn = std::sin(phi);
    const Eigen::Vector2d er(-c, sn), ep(sn, c);
    const FlowSample f = sample(Eigen::Vector2d(-rho * c * a, rho * sn * a));
    // d/ds moves along e_r by a_f; d/dphi along e_phi by rho a_f; e_r' = e_phi, e_phi' = -e_r
    const Eigen::Vector2d du_ds = f.gradient * er * a, du_dphi = f.gradient * ep * (rho * a);
    PolarFlowSample p;
    p.cos_phi = c, p.sin_phi = sn;
    p.ur = f.velocity.dot(er);
    p.uphi = f.velocity.dot(ep);
    p.dur_ds = du_ds.dot(er);
    p.duphi_ds = du_ds.dot(ep);
    p.dur_dphi = du_dphi.dot(er) + f.velocity.dot(ep);
    p.duphi_dphi = du_dphi.dot(ep) - f.velocity.dot(er);
    return p;
}

}  // namespace fiberstick::flight
