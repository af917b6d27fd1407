#pragma once
// One particle's flight through the flow past the fiber (flow.md section 3), integrated by
// CVODE with root functions for contact with the fiber (and deposited spheres) and the exits of
// the domain. A closest approach inside a step is checked at the step's end on CVODE's
// interpolant, so a gap that dips below zero inside one step is not missed.
//
// Normalised variables: positions in fiber radii a_f, velocities in U0, time in a_f/U0, so
//   dX/dT = V,   dV/dT = f(Re_p) (U(X) - V) / St_a + G,   St_a = tau_p U0 / a_f,  G = g a_f / U0^2.
// Adams with fixed-point iteration for ordinary flight; BDF with the analytic Jacobian when the
// particle relaxes fast against the flow (small St_a: stiff), chosen automatically.
#include "core/scene.hpp"
#include "flight/flow_field.hpp"
#include "flight/obstacles.hpp"
#include "numerics/sundials.hpp"

#include <Eigen/Core>

#include <memory>
#include <vector>

namespace fiberstick::flight {

// The particle in the flow, derived once per scene (flow.md sections 1 and 3).
struct ParticleInFlow {
    double radius = 0.0;            // m
    double mass = 0.0;              // kg
    double cunningham = 1.0;        // C_c = 1 + Kn (1.257 + 0.4 exp(-1.1/Kn)), Kn = 2 lambda / d_p (Davies)
    double relaxation_time = 0.0;   // tau_p = rho_p d_p^2 C_c / (18 mu), s
    double stokes_radius = 0.0;     // St_a = tau_p U0 / a_f
    double stokes_diameter = 0.0;   // Stk = tau_p U0 / d_f
    double interception = 0.0;      // R = d_p / d_f
    double reynolds = 0.0;          // fiber Re = rho_g U0 d_f / mu
    double particle_reynolds_per_speed = 0.0;  // Re_p = this * |U - V| (normalised speeds)
    bool schiller_naumann = false;
    Eigen::Vector3d gravity_hat = Eigen::Vector3d::Zero();  // g a_f / U0^2
};
ParticleInFlow particle_in_flow(const Scene& scene, const FlowField& flow);

enum class FlightEnd { fiber_contact, deposit_contact, outlet, time_limit };
const char* to_string(FlightEnd);

struct FlightState {
    Eigen::Vector3d position = Eigen::Vector3d::Zero();  // m (fiber axis = z axis)
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // m/s
    double time = 0.0;         // s
};

struct FlightResult {
    FlightEnd end = FlightEnd::outlet;
    FlightState state;                     // at the end (the contact point's state for contacts)
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // outward normal of the fiber or deposit at contact
    double normal_speed = 0.0;             // approach speed along -normal at contact, m/s
    SphereObstacle obstacle;               // deposit_contact: the deposited particle that was hit
    bool grazing = false;                  // contact found through a closest approach below zero gap
    // outlet: ended early, behind every body and moving downstream, whence it cannot come back
    // (the flow's u_x >= 0 there); `state` is where it was then, not on the domain's edge
    bool left_downstream = false;
    sundials::Method method = sundials::Method::adams;
    long steps = 0, rhs_evals = 0, root_evals = 0;  // within the bodies' reach (CVODE's, or DOP853's: near_method)
    long approach_steps = 0;  // DOP853's, beyond the bodies' reach (solver.flight.approach)
};

// The start of a particle: on the inlet line at stream function psi, moving with the fluid.
FlightState inlet_state(const FlowField& flow, double psi, double z = 0.0);

// Reused across particles (one per thread): CVODE is created once, re-initialised per flight.
class TrajectoryIntegrator {
public:
    TrajectoryIntegrator(const FlowField& flow, const ParticleInFlow& particle, const FlightSolverSpec& solver);
    ~TrajectoryIntegrator();
    TrajectoryIntegrator(const TrajectoryIntegrator&) = delete;
    TrajectoryIntegrator& operator=(const TrajectoryIntegrator&) = delete;

    // Flies from `start` to contact with the fiber or out of the domain. Every internal step's
    // state is appended to `path` when given. Without a path, a flight behind every body and
    // moving downstream ends there as an outlet (left_downstream) where the flow field proves
    // u_x >= 0 (FlowField::streamwise_velocity_nonnegative) and gravity has no upstream part. time_limit: the flight lasted longer than
    // max_time (e.g. a point particle stalled at the stagnation point).
    FlightResult fly(const FlightState& start, std::vector<FlightState>* path = nullptr);
    sundials::Method method() const;
    // "dop853" when the approach beyond the bodies' reach is flown by DOP853 (solver.flight.approach;
    // not for stiff flights, which CVODE's BDF flies), else "cvode".
    const char* approach_method() const;
    // "dop853" when the flight within the bodies' reach is flown by DOP853 with its contact roots
    // located on the dense output (solver.flight.near; not for stiff flights or recorded paths),
    // else "cvode" (CVODE's root-finding).
    const char* near_method() const;
    double max_time = 0.0;  // s; default 1e4 a_f / U0
    // Deposited particles to watch for (not owned; nullptr = none). With obstacles the flight is
    // integrated in 3-D; every sphere the index returns near the particle is watched by one root
    // function, and the index is queried again at a step's end before the particle could reach
    // a sphere it does not watch. Cheap when the shape (2-D/3-D) does not change: call it per particle.
    void set_obstacles(const ObstacleIndex* index);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace fiberstick::flight
