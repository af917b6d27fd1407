#pragma once
// The one interface through which the contact engine feels anything besides the contact: a
// force and torque on the particle that may depend on time and on the particle's state (the
// flow's drag and torque, gravity, a constant load of a study). SI units, in the frame of the
// episode.
#include <Eigen/Core>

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
