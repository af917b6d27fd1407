#include "deposit/deposit.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

namespace fiberstick::deposit {

namespace {

double wrap(double z, double length) {
    double w = z - length * std::floor(z / length);
    if (w >= length || w < 0.0) w = 0.0;  // rounding of z just below a multiple of L
    return w;
}

bool finite(const Eigen::Vector3d& x) { return x.allFinite(); }

}  // namespace

double position_angle(const Eigen::Vector3d& x) { return std::atan2(std::abs(x.y()), -x.x()); }

Deposit Deposit::copy_without_contacts() const {
    Deposit d(*this, Bare{});
    d.particles_.reserve(particles_.size());
    for (const DepositedParticle& p : particles_) {
        DepositedParticle& q = d.particles_.emplace_back();
        q.id = p.id, q.position = p.position, q.radius = p.radius, q.parent = p.parent;
        q.dendrite = p.dendrite, q.capture_order = p.capture_order;
    }
    return d;
}

std::size_t Deposit::ColumnHash::operator()(const ColumnKey& k) const noexcept {
    // Multiply-xorshift mixing of the two indices (SplitMix64 finaliser; Steele, Lea & Flood 2014).
    std::uint64_t h = std::uint64_t(k.x) * 0x9E3779B97F4A7C15ULL;
    h ^= std::uint64_t(k.y) + 0x7F4A7C159E3779B9ULL + (h << 6) + (h >> 2);
    h ^= h >> 30;
    h *= 0xBF58476D1CE4E5B9ULL;
    h ^= h >> 27;
    h *= 0x94D049BB133111EBULL;
    h ^= h >> 31;
    return std::size_t(h);
}

// Cells of 2 (typical_reach + r_max): the default run's flight queries (reach 0.5 a_f + 4 r_p)
// took 3.7 us per particle with cells of 2 r_max (up to ~70 columns looked up per query), 1.7 us
// with these (measured cells of 4, 8, 12, 16 and 32 r_max: 2.7, 2.0, 1.8, 1.7, 1.8 us).
Deposit::Deposit(double fiber_radius, double segment_length, double max_particle_radius, double typical_reach)
    : fiber_radius_(fiber_radius),
      length_(segment_length),
      cell_(2.0 * (typical_reach + max_particle_radius)) {
    auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
    if (!positive(fiber_radius))
        throw std::invalid_argument(fmt::format("deposit: fiber radius {} m must be > 0 and finite", fiber_radius));
    if (!positive(segment_length))
        throw std::invalid_argument(fmt::format("deposit: segment length {} m must be > 0 and finite", segment_length));
    if (!positive(max_particle_radius))
        throw std::invalid_argument(
            fmt::format("deposit: max particle radius {} m must be > 0 and finite", max_particle_radius));
    if (!(std::isfinite(typical_reach) && typical_reach >= 0.0))
        throw std::invalid_argument(
            fmt::format("deposit: typical query reach {} m must be >= 0 and finite", typical_reach));
}

Deposit::ColumnKey Deposit::column_of(const Eigen::Vector3d& x) const {
    return {std::int64_t(std::floor(x.x() / cell_)), std::int64_t(std::floor(x.y() / cell_))};
}

const DepositedParticle& Deposit::at(std::int64_t id) const {
    if (id < 0 || id >= std::int64_t(particles_.size()))
        throw std::out_of_range(fmt::format("deposit: no particle with id {} (size {})", id, particles_.size()));
    return particles_[std::size_t(id)];
}

std::int64_t Deposit::add(const Eigen::Vector3d& position, double radius, std::int64_t parent) {
    const auto n = std::int64_t(particles_.size());
    if (parent != -1 && (parent < 0 || parent >= n))
        throw std::invalid_argument(fmt::format(
            "deposit: parent {} is neither -1 (the fiber) nor an existing deposit id (there are {})", parent, n));
    if (!(std::isfinite(radius) && radius > 0.0))
        throw std::invalid_argument(fmt::format("deposit: radius {} m must be > 0 and finite", radius));
    if (!finite(position))
        throw std::invalid_argument(fmt::format("deposit: position ({}, {}, {}) m is not finite", position.x(),
                                                position.y(), position.z()));

    DepositedParticle p;
    p.id = n;
    p.position = position;
    p.position.z() = wrap(position.z(), length_);
    p.radius = radius;
    p.parent = parent;
    p.dendrite = parent == -1 ? n : particles_[std::size_t(parent)].dendrite;
    p.capture_order = n;

    // Touching: |x_i - x_j| <= (r_i + r_j)(1 + tol), nearest periodic image.
    std::vector<flight::SphereObstacle> found;
    near(p.position, radius + kContactTolerance * (radius + largest_radius_), found);
    for (const flight::SphereObstacle& s : found)
        if ((s.center - p.position).norm() <= (radius + s.radius) * (1.0 + kContactTolerance)) p.contacts.push_back(s.id);
    if (parent != -1 && std::find(p.contacts.begin(), p.contacts.end(), parent) == p.contacts.end())
        p.contacts.push_back(parent);
    std::sort(p.contacts.begin(), p.contacts.end());
    for (std::int64_t j : p.contacts) particles_[std::size_t(j)].contacts.push_back(n);  // n is the largest id

    Column& column = columns_[column_of(p.position)];
    const auto at = std::upper_bound(column.begin(), column.end(), p.position.z(),
                                     [](double z, const flight::SphereObstacle& o) { return z < o.center.z(); });
    column.insert(at, {p.position, radius, n});
    largest_radius_ = std::max(largest_radius_, radius);
    downstream_extent_ = std::max(downstream_extent_, position.x() + radius);
    radial_extent_ = std::max(radial_extent_, position.head<2>().norm() + radius);
    particles_.push_back(std::move(p));
    return n;
}

void Deposit::near(const Eigen::Vector3d& point, double reach, std::vector<flight::SphereObstacle>& out) const {
    if (particles_.empty() || !finite(point) || !(reach >= 0.0)) return;
    auto consider = [&](const flight::SphereObstacle& s) {
        Eigen::Vector3d c = s.center;
        // the image nearest the point (centres are stored wrapped into [0, L): one period away at
        // most for a point within a period of the segment; round() beyond)
        const double dz = point.z() - c.z();
        if (std::abs(dz) >= 0.5 * length_)
            c.z() += std::abs(dz) < 1.5 * length_ ? std::copysign(length_, dz) : length_ * std::round(dz / length_);
        const double within = reach + s.radius;
        if ((c - point).squaredNorm() <= within * within) out.push_back({c, s.radius, s.id});
    };
    // Centres within reach + r_max (padded against rounding at cell faces and in the wrap).
    const double r = reach + largest_radius_ + 1e-9 * cell_;
    // The z window in the wrapped coordinate: up to two intervals, or the whole period.
    const double qz = wrap(point.z(), length_);
    const bool whole = !(2.0 * r < length_);
    std::array<std::pair<double, double>, 2> window{{{qz - r, qz + r}, {1.0, 0.0}}};
    if (!whole && window[0].first < 0.0) window = {{{0.0, window[0].second}, {window[0].first + length_, length_}}};
    else if (!whole && window[0].second >= length_)
        window = {{{window[0].first, length_}, {0.0, window[0].second - length_}}};
    auto scan = [&](const Column& column) {
        if (whole) {
            for (const flight::SphereObstacle& s : column) consider(s);
            return;
        }
        for (const auto& [lo, hi] : window) {
            auto it = std::lower_bound(column.begin(), column.end(), lo,
                                       [](const flight::SphereObstacle& o, double z) { return o.center.z() < z; });
            for (; it != column.end() && it->center.z() <= hi; ++it) consider(*it);
        }
    };

    const double x0 = std::floor((point.x() - r) / cell_), x1 = std::floor((point.x() + r) / cell_);
    const double y0 = std::floor((point.y() - r) / cell_), y1 = std::floor((point.y() + r) / cell_);
    const double count = (x1 - x0 + 1.0) * (y1 - y0 + 1.0);
    const double far = 1e15;  // column indices beyond this would overflow the loop counters
    if (!(count <= double(columns_.size())) || std::abs(x0) > far || std::abs(y0) > far) {
        // Fewer occupied columns than columns in range (or a point far away): visit the occupied ones.
        for (const auto& [key, column] : columns_)
            if (double(key.x) >= x0 && double(key.x) <= x1 && double(key.y) >= y0 && double(key.y) <= y1) scan(column);
        return;
    }
    for (auto ix = std::int64_t(x0); ix <= std::int64_t(x1); ++ix)
        for (auto iy = std::int64_t(y0); iy <= std::int64_t(y1); ++iy) {
            const auto it = columns_.find(ColumnKey{ix, iy});
            if (it != columns_.end()) scan(it->second);
        }
}

Overlap Deposit::worst_overlap() const {
    Overlap w{-std::numeric_limits<double>::infinity(), -1, -1};
    auto offer = [&w](double overlap, std::int64_t a, std::int64_t b) {
        if (overlap > w.overlap || (overlap == w.overlap && std::pair(a, b) < std::pair(w.a, w.b))) w = {overlap, a, b};
    };
    std::vector<flight::SphereObstacle> found;
    for (const DepositedParticle& p : particles_) {
        offer(fiber_radius_ + p.radius - std::hypot(p.position.x(), p.position.y()), p.id, -1);
        if (2.0 * p.radius > length_) offer(2.0 * p.radius - length_, p.id, p.id);  // its own image
        found.clear();
        near(p.position, p.radius + largest_radius_, found);  // pairs with a gap below r_max
        for (const flight::SphereObstacle& s : found)
            if (s.id > p.id) offer(p.radius + s.radius - (s.center - p.position).norm(), p.id, s.id);
    }
    return w;
}

}  // namespace fiberstick::deposit
