#pragma once
// The deposit (deposition.md section 4): the particles at rest on the fiber and on each other, as
// a forest whose roots sit on the fiber (the dendrites), and its spatial index for the flight.
//
// Geometry (the flight's): fiber axis = z axis, gas along +x, a periodic fiber segment z in
// [0, L) with images at z +- L. Deposits at rest are held fixed when later particles hit them.
// A uniform hash of xy columns (cells of twice the typical query's reach plus r_max: a flight's
// query visits about four), each column sorted in z and searched by bisection, makes near() O(1)
// on average; const queries are safe from several threads (nothing is cached on a query).
#include "flight/obstacles.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <limits>
#include <unordered_map>
#include <vector>

namespace fiberstick::deposit {

struct DepositedParticle {
    std::int64_t id = -1;
    Eigen::Vector3d position = Eigen::Vector3d::Zero();  // m, z wrapped into [0, L)
    double radius = 0.0;                                 // m
    std::int64_t parent = -1;         // what holds it: -1 = the fiber, else a deposit's id
    std::int64_t dendrite = -1;       // id of the root particle of its chain
    std::int64_t capture_order = -1;  // 0-based order of capture
    std::vector<std::int64_t> contacts;  // deposits it touches (parent included), ascending; not the fiber
};

// The largest overlap r_i + r_j - |x_i - x_j| (periodic images included) or r_f + r_i - |x_perp,i|
// (with the fiber, `b` = -1). Negative when nothing touches: then it is the smallest clearance
// among the fiber and the pairs with a gap below the largest radius. Empty: -infinity, a = b = -1.
struct Overlap {
    double overlap = 0.0;  // m
    std::int64_t a = -1, b = -1;
};

class Deposit final : public flight::ObstacleIndex {
public:
    // Relative tolerance on r_i + r_j within which two spheres count as touching.
    static constexpr double kContactTolerance = 1e-6;

    // max_particle_radius and typical_reach (the reach most queries ask for, m; 0: small) set the
    // cell size only (2 (typical_reach + r_max), at least 2 r_max); larger particles and reaches are
    // still found.
    Deposit(double fiber_radius, double segment_length, double max_particle_radius, double typical_reach = 0.0);

    // Adds a particle at rest held by `parent` (-1: the fiber); returns its id (0, 1, 2, ...).
    // Throws std::invalid_argument for an unknown parent, a radius not > 0 and finite, or a
    // non-finite position.
    std::int64_t add(const Eigen::Vector3d& position, double radius, std::int64_t parent);

    void near(const Eigen::Vector3d& point, double reach, std::vector<flight::SphereObstacle>& out) const override;
    double downstream_extent() const override { return downstream_extent_; }
    double radial_extent() const override { return radial_extent_; }

    const std::vector<DepositedParticle>& particles() const { return particles_; }
    std::size_t size() const { return particles_.size(); }
    const DepositedParticle& at(std::int64_t id) const;  // throws std::out_of_range
    double fiber_radius() const { return fiber_radius_; }
    double segment_length() const { return length_; }

    Overlap worst_overlap() const;

    // A copy for histories flown ahead of their turn (the run's snapshots): the index, the
    // extents and every particle's record but its contact list, left empty (a history reads
    // positions and parents only). Several times cheaper than a full copy.
    Deposit copy_without_contacts() const;

private:
    struct ColumnKey {
        std::int64_t x, y;
        bool operator==(const ColumnKey&) const = default;
    };
    struct ColumnHash {
        std::size_t operator()(const ColumnKey& k) const noexcept;
    };
    // A column of the xy grid holds its spheres sorted by the wrapped z, copied inline so a
    // query touches no other memory.
    using Column = std::vector<flight::SphereObstacle>;
    ColumnKey column_of(const Eigen::Vector3d& x) const;
    struct Bare {};
    // everything but the particles' records (copy_without_contacts)
    Deposit(const Deposit& o, Bare)
        : fiber_radius_(o.fiber_radius_), length_(o.length_), cell_(o.cell_), largest_radius_(o.largest_radius_),
          downstream_extent_(o.downstream_extent_), radial_extent_(o.radial_extent_), columns_(o.columns_) {}

    double fiber_radius_, length_, cell_;
    double largest_radius_ = 0.0;
    double downstream_extent_ = -std::numeric_limits<double>::infinity();  // largest x of a surface, m
    double radial_extent_ = -std::numeric_limits<double>::infinity();      // largest r of a surface, m
    std::vector<DepositedParticle> particles_;
    std::unordered_map<ColumnKey, Column, ColumnHash> columns_;
};

// The position angle from the upstream stagnation line, phi = atan2(|y|, -x) in [0, pi].
double position_angle(const Eigen::Vector3d& x);

}  // namespace fiberstick::deposit
