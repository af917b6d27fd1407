#pragma once
// Deposited particles as obstacles of a flight. The deposit's spatial index implements
// ObstacleIndex; the trajectory asks it for the spheres near the particle as it moves and turns
// the nearest ones into root functions (contact and closest approach), like the fiber's.
#include <Eigen/Core>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

namespace fiberstick::flight {

struct SphereObstacle {
    Eigen::Vector3d center = Eigen::Vector3d::Zero();  // m; for a periodic fiber segment, the image nearest the query point
    double radius = 0.0;     // m
    std::int64_t id = -1;    // the deposit's own identifier
};

class ObstacleIndex {
public:
    virtual ~ObstacleIndex() = default;
    // Appends every obstacle whose surface is within `reach` (m) of `point`.
    virtual void near(const Eigen::Vector3d& point, double reach, std::vector<SphereObstacle>& out) const = 0;
    // The largest x (downstream) of any obstacle's surface, m; -infinity when there is none.
    // +infinity (the default) when not known: the flight then never ends early downstream.
    virtual double downstream_extent() const { return std::numeric_limits<double>::infinity(); }
    // The largest distance of any obstacle's surface from the fiber axis, m; -infinity when there
    // is none, +infinity (the default) when not known (the flight's approach phase then ends at once).
    virtual double radial_extent() const { return std::numeric_limits<double>::infinity(); }
    // Called by the flight for each step it takes among the obstacles: every point where it
    // compared the particle with the watched spheres lies on a path from `from` to `to` no
    // longer than `path` (m; infinity: anywhere). For recorders of what a flight depended on;
    // an index ignores it.
    virtual void step_flown(const Eigen::Vector3d& /*from*/, const Eigen::Vector3d& /*to*/, double /*path*/) const {}
};

// The smallest reach the flight asks an ObstacleIndex for (trajectory.cpp): 0.5 a_f + 4 r_p
// (any unit), so that an index can size its cells for its queries.
inline double obstacle_query_reach(double fiber_radius, double particle_radius) {
    return 0.5 * fiber_radius + 4.0 * particle_radius;
}

// The obstacles' root function is the smallest |X - c_i|^2 - (R + r_i)^2 over the watched
// spheres, capped at this value (in a_f^2): a sphere farther than sqrt(cap + (R + r_i)^2) a_f
// from every point a flight compared it at changed nothing in that flight.
inline constexpr double kObstacleClearanceCap = 0.01;

// A plain list, searched linearly: for tests and small deposits.
class ObstacleList final : public ObstacleIndex {
public:
    std::vector<SphereObstacle> spheres;
    void near(const Eigen::Vector3d& point, double reach, std::vector<SphereObstacle>& out) const override {
        for (const SphereObstacle& s : spheres)
            if ((s.center - point).norm() <= reach + s.radius) out.push_back(s);
    }
    double downstream_extent() const override {
        double x = -std::numeric_limits<double>::infinity();
        for (const SphereObstacle& s : spheres) x = std::max(x, s.center.x() + s.radius);
        return x;
    }
    double radial_extent() const override {
        double r = -std::numeric_limits<double>::infinity();
        for (const SphereObstacle& s : spheres) r = std::max(r, s.center.head<2>().norm() + s.radius);
        return r;
    }
};

}  // namespace fiberstick::flight
