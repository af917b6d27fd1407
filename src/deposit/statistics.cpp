#include "deposit/statistics.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <unordered_map>

namespace fiberstick::deposit {

DepositStatistics deposit_statistics(const Deposit& deposit) {
    DepositStatistics s;
    const auto& ps = deposit.particles();
    const double rf = deposit.fiber_radius();
    s.total = std::int64_t(ps.size());
    if (ps.empty()) return s;

    std::int64_t front = 0, sides = 0, rear = 0;
    std::vector<std::int64_t> depth(ps.size(), 0);  // particles from the root, root = 1
    std::unordered_map<std::int64_t, std::size_t> dendrite_index;
    for (const DepositedParticle& p : ps) {
        const double phi = position_angle(p.position);
        const int bin = std::clamp(int(std::floor(phi / std::numbers::pi * DepositStatistics::kAngleBins)), 0,
                                   DepositStatistics::kAngleBins - 1);
        ++s.angle_histogram[std::size_t(bin)];
        const double deg = phi * 180.0 / std::numbers::pi;
        if (deg < 60.0) ++front;
        else if (deg <= 120.0) ++sides;
        else ++rear;

        // Parents are always captured before their children, so one pass in id order suffices.
        const auto i = std::size_t(p.id);
        if (p.parent == -1) {
            ++s.on_fiber;
            depth[i] = 1;
            dendrite_index.emplace(p.id, s.per_dendrite.size());
            s.per_dendrite.push_back({p.id, 0, -std::numeric_limits<double>::infinity(), 0});
        } else {
            ++s.on_deposit;
            depth[i] = depth[std::size_t(p.parent)] + 1;
        }
        DendriteStatistics& d = s.per_dendrite[dendrite_index.at(p.dendrite)];
        ++d.particles;
        d.height = std::max(d.height, std::hypot(p.position.x(), p.position.y()) + p.radius - rf);
        d.chain_length = std::max(d.chain_length, depth[i]);
    }
    const auto n = double(s.total);
    s.deposit_capture_fraction = double(s.on_deposit) / n;
    s.front_fraction = double(front) / n;
    s.side_fraction = double(sides) / n;
    s.rear_fraction = double(rear) / n;

    s.dendrites = std::int64_t(s.per_dendrite.size());
    double particles = 0.0, height = 0.0, chain = 0.0;
    for (const DendriteStatistics& d : s.per_dendrite) {
        particles += double(d.particles);
        height += d.height;
        chain += double(d.chain_length);
        s.particles_per_dendrite_max = std::max(s.particles_per_dendrite_max, d.particles);
        s.height_max = std::max(s.height_max, d.height);
        s.chain_length_max = std::max(s.chain_length_max, d.chain_length);
    }
    const auto m = double(s.dendrites);
    s.particles_per_dendrite_mean = particles / m;
    s.height_mean = height / m;
    s.chain_length_mean = chain / m;
    return s;
}

const char* to_string(Pattern p) {
    switch (p) {
        case Pattern::none: return "none";
        case Pattern::windward_layer: return "windward_layer";
        case Pattern::side_interception: return "side_interception";
        case Pattern::sparse_bounce_limited: return "sparse_bounce_limited";
        case Pattern::dendrite_chains: return "dendrite_chains";
    }
    return "unknown";
}

Pattern classify_pattern(const DepositStatistics& s, double h) {
    using T = PatternThresholds;
    if (s.total == 0) return Pattern::none;
    if (h < T::sparse_h) return Pattern::sparse_bounce_limited;
    if (s.deposit_capture_fraction >= T::dendrite_capture_fraction && s.chain_length_mean >= T::dendrite_chain_length)
        return Pattern::dendrite_chains;
    if (s.front_fraction >= T::windward_front_fraction) return Pattern::windward_layer;
    return Pattern::side_interception;
}

const char* pattern_rule() {
    using T = PatternThresholds;
    static const std::string rule = fmt::format(
        "none if no deposits; else sparse_bounce_limited if h < {}; else dendrite_chains if the fraction captured "
        "on deposits >= {} and the mean chain length >= {}; else windward_layer if the front fraction (phi < 60 deg) "
        ">= {}; else side_interception",
        T::sparse_h, T::dendrite_capture_fraction, T::dendrite_chain_length, T::windward_front_fraction);
    return rule.c_str();
}

}  // namespace fiberstick::deposit
