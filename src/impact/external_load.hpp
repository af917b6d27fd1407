#pragma once
// The one interface through which the contact engine feels anything besides the contact: a
// force and torque on the particle that may depend on time and on the particle's state (the
// flow's drag and torque, gravity, a constant load of a study). SI units, in the frame of the
// episode.
#include <Eigen/Core>
#include <cmath>

#include <limits>
#include <optional>

namespace fiberstick::impact {

struct Load {
    Eigen::Vector3d force = Eigen::Vector3d::Zero();   // N
    Eigen::Vector3d torque = Eigen::Vector3d::Zero();  // N m, about the particle's centre
};

// A steady load affine in the particle's state within `radius` of a centre (as the flow's load is
// with its fluid velocity and vorticity expanded to first order across the fiber, in x-y):
//   F = force0 + force_gradient (x - centre)_xy - force_per_velocity v,
//   T = torque0 + e_z torque_z_gradient . (x - centre)_xy - torque_per_spin omega.
// The contact's right-hand side evaluates it in its own units, without a call per evaluation.
struct AffineLoad {
    Eigen::Vector3d force0 = Eigen::Vector3d::Zero(), torque0 = Eigen::Vector3d::Zero();
    Eigen::Matrix<double, 3, 2> force_gradient = Eigen::Matrix<double, 3, 2>::Zero();
    Eigen::Vector2d torque_z_gradient = Eigen::Vector2d::Zero();
    double force_per_velocity = 0.0, torque_per_spin = 0.0;
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    double radius = std::numeric_limits<double>::infinity();
};

class ExternalLoad {
public:
    virtual ~ExternalLoad() = default;
    // t: time (s) since the start of the episode; x, v, omega: the particle's centre, velocity, spin.
    virtual Load at(double t, const Eigen::Vector3d& x, const Eigen::Vector3d& v,
                    const Eigen::Vector3d& omega) const = 0;
    // The same load in affine form about x, valid within its radius, where it has one (the same
    // values as at(), up to rounding); nullopt: only at().
    virtual std::optional<AffineLoad> affine_about(const Eigen::Vector3d&) const { return std::nullopt; }
};

// An ExternalLoad's affine form in a contact model's own units (x_SI = origin + length x,
// v_SI = velocity v, omega_SI = spin omega, F_SI = force F, T_SI = torque T), kept about the
// position it was last refreshed at; refreshed there when the position leaves its radius. The
// models' right-hand sides evaluate a steady load this way without a call per evaluation.
class ScaledAffineLoad {
public:
    struct Units {
        Eigen::Vector3d origin = Eigen::Vector3d::Zero();
        double length = 1.0, velocity = 1.0, spin = 1.0, force = 1.0, torque = 1.0;
    };
    // The load at (x, v, omega) in the model's units into `out`; false (out untouched) for a load
    // without an affine form, which the caller then evaluates by at().
    bool evaluate(const ExternalLoad& load, const Units& u, const Eigen::Vector3d& x, const Eigen::Vector3d& v,
                  const Eigen::Vector3d& omega, Load& out) {
        if (!have_ || (x.head<2>() - centre_).squaredNorm() > radius2_) {
            // A new expansion about a point 0.9 radius ahead along the motion in x-y, not about x:
            // x lies inside its radius, and the particle crosses nearly two radii before the next
            // (same error bound; the default run refreshed every 1e-4 a_f, ~47 times an impact).
            Eigen::Vector3d centre = x;
            const double speed = v.head<2>().norm();
            if (have_ && speed > 0.0) centre.head<2>() += v.head<2>() * (0.9 * std::sqrt(radius2_) / speed);
            if (!usable_ || !refresh(load, u, centre)) return false;
        }
        const Eigen::Vector2d dx = x.head<2>() - centre_;
        out.force = force0_ + force_gradient_ * dx - force_per_velocity_ * v;
        out.torque = torque0_ - torque_per_spin_ * omega;
        out.torque.z() += torque_z_gradient_.dot(dx);
        return true;
    }

private:
    // a new affine form about x (false: the load has none)
    [[gnu::noinline]] bool refresh(const ExternalLoad& load, const Units& u, const Eigen::Vector3d& x) {
        const std::optional<AffineLoad> a = load.affine_about(u.origin + u.length * x);
        if (!a) return usable_ = false;
        const double per_length = 1.0 / u.length, per_force = 1.0 / u.force, per_torque = 1.0 / u.torque;
        force0_ = a->force0 * per_force;
        force_gradient_ = a->force_gradient * (u.length * per_force);
        force_per_velocity_ = a->force_per_velocity * u.velocity * per_force;
        torque0_ = a->torque0 * per_torque;
        torque_z_gradient_ = a->torque_z_gradient * (u.length * per_torque);
        torque_per_spin_ = a->torque_per_spin * u.spin * per_torque;
        centre_ = (a->centre - u.origin.head<2>()) * per_length;
        radius2_ = a->radius * per_length * a->radius * per_length;
        have_ = true;
        return true;
    }
    bool usable_ = true, have_ = false;
    Eigen::Vector3d force0_ = Eigen::Vector3d::Zero(), torque0_ = Eigen::Vector3d::Zero();
    Eigen::Matrix<double, 3, 2> force_gradient_ = Eigen::Matrix<double, 3, 2>::Zero();
    Eigen::Vector2d torque_z_gradient_ = Eigen::Vector2d::Zero(), centre_ = Eigen::Vector2d::Zero();
    double force_per_velocity_ = 0.0, torque_per_spin_ = 0.0, radius2_ = 0.0;
};

class ConstantLoad final : public ExternalLoad {
public:
    explicit ConstantLoad(const Load& load) : load_(load) {}
    Load at(double, const Eigen::Vector3d&, const Eigen::Vector3d&, const Eigen::Vector3d&) const override {
        return load_;
    }
    std::optional<AffineLoad> affine_about(const Eigen::Vector3d&) const override {
        AffineLoad a;
        a.force0 = load_.force, a.torque0 = load_.torque;
        return a;
    }

private:
    Load load_;
};

}  // namespace fiberstick::impact
