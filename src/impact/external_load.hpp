#pragma once
// The one interface through which the contact engine feels anything besides the contact: a
// force and torque on the particle that may depend on time and on the particle's state (the
// flow's drag and torque, gravity, a constant load of a study). SI units, in the frame of the
// episode.
#include <Eigen/Core>

namespace fiberstick::impact {

struct Load {
    Eigen::Vector3d force = Eigen::Vector3d::Zero();   // N
    Eigen::Vector3d torque = Eigen::Vector3d::Zero();  // N m, about the particle's centre
};

class ExternalLoad {
public:
    virtual ~ExternalLoad() = default;
    // t: time (s) since the start of the episode; x, v, omega: the particle's centre, velocity, spin.
    virtual Load at(double t, const Eigen::Vector3d& x, const Eigen::Vector3d& v,
                    const Eigen::Vector3d& omega) const = 0;
};

class ConstantLoad final : public ExternalLoad {
public:
    explicit ConstantLoad(const Load& load) : load_(load) {}
    Load at(double, const Eigen::Vector3d&, const Eigen::Vector3d&, const Eigen::Vector3d&) const override {
        return load_;
    }

private:
    Load load_;
};

}  // namespace fiberstick::impact
