#pragma once
// Gas flow past the fiber (flow.md section 2). Fiber axis z through the origin, mean flow U0
// along +x, SI units. Every field gives the velocity, its gradient and the vorticity at a point,
// its stream function (for seeding, limiting trajectories and tracer checks) and its domain.
#include "core/scene.hpp"

#include <Eigen/Core>

#include <memory>
#include <optional>
#include <string>

namespace fiberstick::flight {

struct FlowSample {
    Eigen::Vector2d velocity;  // (u_x, u_y), m/s
    Eigen::Matrix2d gradient;  // gradient(i, j) = d u_i / d x_j, 1/s
    double vorticity;          // d u_y/dx - d u_x/dy, 1/s
};

// The flow in the polar frame of the trajectory: gap s = r/a_f - 1 to the fiber surface and the
// angle phi from the upstream symmetry line (x = -r cos phi, y = r sin phi); radial and angular
// velocity components (m/s) and their derivatives with respect to s and phi.
struct PolarFlowSample {
    double ur = 0.0, uphi = 0.0;
    double dur_ds = 0.0, dur_dphi = 0.0, duphi_ds = 0.0, duphi_dphi = 0.0;
    double cos_phi = 1.0, sin_phi = 0.0;  // of the sample's angle (the flight's right-hand side needs them too)
};

// Where particles enter: a line upstream of the fiber across which the flux is seeded.
//   cell models: the upstream half of the cell boundary r = b (there psi = U0 b sin(theta));
//   open fields (uniform, potential, lamb, grid): the plane x = x_inlet.
struct Inlet {
    bool on_cell_boundary = false;
    double x_inlet = 0.0;      // open fields
    double cell_radius = 0.0;  // cell models
    double y_max = 0.0;        // the seeding window may not exceed |y| <= y_max
};

class FlowField {
public:
    virtual ~FlowField() = default;
    virtual std::string name() const = 0;
    virtual FlowSample sample(const Eigen::Vector2d& x) const = 0;
    // The same in the polar frame. The default projects sample(); analytic fields override it with
    // forms that keep full relative accuracy as s -> 0 (a Cartesian point cannot resolve gaps
    // below ~1e-16 a_f).
    virtual PolarFlowSample sample_polar(double gap, double phi) const;
    // Only ur, uphi and the angle's cosine and sine of sample_polar (the flight's right-hand side
    // needs no gradient); the default is sample_polar itself.
    virtual PolarFlowSample velocity_polar(double gap, double phi) const { return sample_polar(gap, phi); }
    // The vorticity's gradient (1/(m s)) where the field has it in closed form; nullopt: estimate
    // it from sample()s.
    virtual std::optional<Eigen::Vector2d> vorticity_gradient(const Eigen::Vector2d&) const { return std::nullopt; }
    virtual double stream_function(const Eigen::Vector2d& x) const = 0;  // m^2/s; psi = U0 y far upstream
    // Inside the flow domain (cell: r <= b; open fields: within the box the field is valid in).
    // The fiber itself (r < a_f) counts as inside: contact is the trajectory's business.
    virtual bool in_domain(const Eigen::Vector2d& x) const = 0;
    // Where the domain is left downstream or sideways (for the exit root functions): a circle of
    // this radius for cell models, else the box |x| <= x_extent, |y| <= y_extent.
    virtual bool is_cell() const = 0;
    virtual double cell_radius() const { return 0.0; }
    virtual double x_extent() const { return 0.0; }
    virtual double y_extent() const { return 0.0; }
    virtual Inlet inlet() const = 0;
    // The point on the inlet line with stream function psi (flux-weighted seeding is uniform in psi).
    virtual Eigen::Vector2d inlet_point(double psi) const = 0;
    // Pure interception efficiency F(1 + R) of the field (flow.md section 4), R = d_p / d_f.
    virtual double interception_efficiency(double R) const = 0;
    // True when u_x >= 0 is proven everywhere in the domain at r >= rho_min a_f (rho_min > 1): a
    // particle there moving downstream (V_x > 0) then never turns back against the flow, as drag
    // relaxes V_x towards u_x >= 0 (the flight's early exit behind every body). False when it is
    // not known (the grid field: a CFD wake may recirculate).
    virtual bool streamwise_velocity_nonnegative(double /*rho_min*/) const { return false; }
    // An estimate of the largest velocity error |u_field - u_true| of the field's interpolation,
    // m/s (u_true: the flow the field's data were sampled from); 0 for the analytic fields, which
    // are evaluated exactly. Only the grid field interpolates. Its estimate is computed once, at
    // construction, Richardson-style: the interpolant of the grid with every other node line
    // removed is compared with the full interpolant at the centres of the fine cells, and the
    // difference is scaled by the interpolant's order of accuracy (flow_field.cpp has the details).
    // Two numbers, as the error has two regimes:
    //   interpolation_error(): the bulk, where the coarse interpolant's stencil holds no node
    //     inside the fiber (roughly r > a_f + 4 h, h the grid spacing): the O(h^3) error of the
    //     smooth flow, (coarse - fine) / 2^3. Kuwabara (solidity 0.05) sampled on uniform grids
    //     over the cell with zeros inside the fiber: 1.0-1.4 times the true largest error in
    //     r >= a_f + 4 h (h = a_f/8: 1.3e-4 against 1.1e-4 U0; a_f/16: 4.1e-5 against 3.0e-5 U0;
    //     a_f/32: 7.9e-6 against 5.7e-6 U0). It falls by 3-5x (not 8x) on halving h because its
    //     region reaches closer to the fiber, where the flow's third derivatives are larger; at a
    //     fixed distance the error falls 8x. Between 2 h and 4 h from the surface the interpolant
    //     is still third order but the estimate cannot see it: the true error there is up to ~3x
    //     interpolation_error() (a_f/32) and is covered by the near-fiber number.
    //   interpolation_error_near_fiber(): the rest of the flow, within ~4 h of the surface, where
    //     the values stored inside the fiber (zeros, for a CFD export) meet the flow at a kink and
    //     the error is O(h), largest in the cells cut by the surface: (coarse - fine) / (2^1 - 1).
    //     Kuwabara as above: 0.9-1.1 times the true largest error in a_f <= r < a_f + 4 h
    //     (a_f/16: 2.4e-2 against 2.2e-2 U0; a_f/32: 1.4e-2 against 1.2e-2 U0).
    // How reliable: estimates, not bounds. They assume the sampled flow is smooth on the scale of
    // 2 h (a feature the grid resolves but every other node line does not, e.g. a thin boundary
    // layer, makes them too large; one the grid does not resolve is invisible to them) and, for
    // the 2^3, a local refinement ratio of 2 (uniform or smoothly stretched grids). They are
    // maxima over one point per cell (its centre). They say nothing about errors of
    // the data themselves (the CFD solution's discretisation). NaN when the grid has fewer than 7
    // nodes along an axis (too few to remove every other one), or has no cell in the region.
    // Effect on the collision efficiency: |d phi| <~ (5 e_bulk + 2 e_near) / U0 for a cell-sized
    // grid (the e_near term only for particles that come within ~4 h of the surface, R a_f <~ 4 h),
    // pessimistic by orders of magnitude as the errors alternate in sign from cell to cell
    // (tests/test_flow_field.cpp, GridFlow.PhiMatchesTheAnalyticKuwabaraField).
    virtual double interpolation_error() const { return 0.0; }
    virtual double interpolation_error_near_fiber() const { return 0.0; }
    double fiber_radius() const { return fiber_radius_; }
    double velocity() const { return velocity_; }

protected:
    FlowField(double fiber_radius, double velocity) : fiber_radius_(fiber_radius), velocity_(velocity) {}

private:
    double fiber_radius_, velocity_;
};

// Builds the scene's field. Throws InputError (naming the key) for conditions outside a model's
// validity: Lamb above Re ~ 3, a cell model with solidity outside (0, 0.5), a grid file that is
// missing, malformed, irregular or does not cover the seeding window, ...
std::unique_ptr<FlowField> make_flow_field(const FlowSpec& flow, double fiber_diameter);

}  // namespace fiberstick::flight
