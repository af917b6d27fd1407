#pragma once
// Gas flow past the fiber (flow.md section 2). Fiber axis z through the origin, mean flow U0
// along +x, SI units. Every field gives the velocity, its gradient and the vorticity at a point,
// its stream function (for seeding, limiting trajectories and tracer checks) and its domain.
#include "core/scene.hpp"

#include <Eigen/Core>

#include <memory>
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
