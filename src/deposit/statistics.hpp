#pragma once
// Deposit statistics (deposition.md section 4): counts, the angular distribution around the
// fiber, the dendrites, and the deposition pattern class.
//
// Pattern rule (ours: the reference study's names and boundaries are not known), applied in order:
//   none                   no deposits;
//   sparse_bounce_limited  sticking probability h < 0.1;
//   dendrite_chains        fraction captured on deposits >= 0.3 and mean chain length >= 2;
//   windward_layer         front fraction (phi < 60 deg) >= 0.5;
//   side_interception      otherwise.
// The thresholds live in PatternThresholds; classify_pattern and pattern_rule read them there.
#include "deposit/deposit.hpp"

#include <cstdint>
#include <vector>

namespace fiberstick::deposit {

struct DendriteStatistics {
    std::int64_t root = -1;
    std::int64_t particles = 0;
    double height = 0.0;           // max over members of |x_perp| + r - r_f, m
    std::int64_t chain_length = 0;  // longest root-to-leaf path, in particles (a lone root: 1)
};

struct DepositStatistics {
    std::int64_t total = 0, on_fiber = 0, on_deposit = 0;
    double deposit_capture_fraction = 0.0;  // on_deposit / total (0 when empty)

    // Position angle phi = atan2(|y|, -x) of every particle (its own, also on deposits).
    static constexpr int kAngleBins = 18;  // 10 degrees each, bin 0 = [0, 10) deg, the last closed
    std::vector<std::int64_t> angle_histogram = std::vector<std::int64_t>(kAngleBins, 0);
    double front_fraction = 0.0;  // phi < 60 deg
    double side_fraction = 0.0;   // 60 <= phi <= 120 deg
    double rear_fraction = 0.0;   // phi > 120 deg

    std::int64_t dendrites = 0;  // roots (particles held by the fiber)
    double particles_per_dendrite_mean = 0.0;
    std::int64_t particles_per_dendrite_max = 0;
    double height_mean = 0.0, height_max = 0.0;  // m
    double chain_length_mean = 0.0;
    std::int64_t chain_length_max = 0;
    std::vector<DendriteStatistics> per_dendrite;  // in the order of their roots' capture
};

DepositStatistics deposit_statistics(const Deposit& deposit);

enum class Pattern { none, windward_layer, side_interception, sparse_bounce_limited, dendrite_chains };
const char* to_string(Pattern);

struct PatternThresholds {
    static constexpr double sparse_h = 0.1;                 // h below: sparse_bounce_limited
    static constexpr double dendrite_capture_fraction = 0.3;  // deposit-capture fraction at least ...
    static constexpr double dendrite_chain_length = 2.0;    // ... and mean chain length at least: dendrite_chains
    static constexpr double windward_front_fraction = 0.5;  // front fraction at least: windward_layer
};

Pattern classify_pattern(const DepositStatistics& statistics, double sticking_probability_h);
const char* pattern_rule();  // the rule above in one line (printed with the outputs)

}  // namespace fiberstick::deposit
