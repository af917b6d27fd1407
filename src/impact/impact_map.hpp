#pragma once
// Universal impact maps (contact.md section 5): in normalised units a normal JKR impact depends
// only on the speed after the first-contact loss p0 = sqrt(v^2 - 2 dE) (in v*), the dashpot
// coefficient alpha and the rupture rule, so one table per rupture rule serves every material,
// size and first-contact option.
//
// Pieces and their exactness:
//   undamped JKR restitution  e = sqrt(p0^2 - p_c^2) / v                 exact (closed form)
//   undamped Hertz            e = 1, delta_max, t_c                        exact (closed form)
//   damped Hertz              e = exp(-pi z / sqrt(1 - z^2)), z = alpha/sqrt5   closed form, certified
//   everything else           tabulated, certified
// Tables are built by the dopri5 episode at a tight tolerance on uniform grids in
//   alpha in [0, alpha_max] (clustered at both ends);  rebound: w = ln(p0/p_c - 1);
//   stick: u = -ln(1 - p0/p_c)
// (the log coordinates follow e ~ sqrt(p0 - p_c) and the logarithmic divergence of the contact
// time at p_c), and interpolated by tensor-product Lagrange polynomials of degree 5. Rebounds tabulate
// R = p_exit^2 / (p0^2 - p_c^2), which is smooth and bounded across the whole range. The error of
// every cell is measured against direct integration at the cell's centre (never a grid point);
// a lookup returns the certificate of its cell.
#include "core/scene.hpp"
#include "impact/normal_episode.hpp"

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace fiberstick::impact {

struct MapGrid {
    int alpha_points = 101;
    double alpha_max = 2.0;
    int rebound_points = 281;  // w = ln(p0/p_c - 1) over [w_min, w_max]
    double w_min = -14.0, w_max = 14.0;
    int stick_points = 361;    // u = -ln(1 - p0/p_c) over [0, u_max]
    double u_max = 18.0;
    double reference_rtol = 1e-12;  // the episodes that fill and certify the tables
    std::string describe() const;
};

// One map answer, in the problem's normalised units.
struct MapAnswer {
    Outcome outcome = Outcome::stick;
    double exit_speed = 0.0;
    double contact_time = 0.0;
    double max_overlap = 0.0;
    double dashpot = 0.0;       // dashpot work (rebound: from the energy balance)
    // Certified errors: absolute on e, relative on contact time and maximum overlap.
    double error_restitution = 0.0;
    double error_contact_time = 0.0;
    double error_max_overlap = 0.0;
    bool exact_restitution = false;  // closed form
};

class JkrImpactMap {
public:
    // Builds (and certifies) the map of one rupture rule. `progress(done, total)` is optional.
    static JkrImpactMap build(RuptureRule rule, const MapGrid& grid = {},
                              const std::function<void(int, int)>& progress = {});

    // p0: normal speed after the first-contact loss, approach_speed: before it (both in v*).
    // nullopt outside the map's range (alpha > alpha_max or p0 above the table).
    std::optional<MapAnswer> lookup(double alpha, double p0, double approach_speed) const;
    double critical_speed(double alpha) const;  // p_c, interpolated
    RuptureRule rule() const { return rule_; }
    const MapGrid& grid() const { return grid_; }
    // Largest certificate over the map: e (absolute), contact time, overlap and p_c (relative).
    struct Certificate { double restitution, contact_time, max_overlap, critical_speed; };
    Certificate certificate() const;
    // Fraction of the rebound cells whose certificates (e, contact time, overlap) are all <= tol.
    double fraction_certified(double tol) const;
    double build_seconds() const { return build_seconds_; }

    // Binary file with a header (magic, format version, key, payload checksum). load() returns
    // nullopt for a missing, stale (other key) or corrupt file.
    void save(const std::filesystem::path& file, std::uint64_t key) const;
    static std::optional<JkrImpactMap> load(const std::filesystem::path& file, std::uint64_t key);

private:
    JkrImpactMap() = default;
    std::vector<double> serialise() const;
    static std::optional<JkrImpactMap> deserialise(const std::vector<double>& data);

    RuptureRule rule_ = RuptureRule::critical_overlap;
    MapGrid grid_;
    std::vector<double> pc_;                        // ln p_c per alpha node
    std::vector<float> pc_err_;                     // relative error of p_c per alpha cell
    std::vector<double> rb_R_, rb_T_, rb_M_;        // rebound table [alpha][w]
    std::vector<double> st_D_, st_T_, st_M_;        // stick table [alpha][u]
    std::vector<float> rb_err_e_, rb_err_T_, rb_err_M_;  // per cell [alpha][w] (n-1)x(m-1)
    std::vector<float> st_err_T_, st_err_M_;
    double build_seconds_ = 0.0;
};

// Hertz (adhesion-free) pieces: closed forms, and the damped contact time and overlap tabulated
// in alpha (in Hertz impact units they depend on nothing else).
class HertzImpactMap {
public:
    static HertzImpactMap build(double alpha_max = 2.0, int points = 201, double reference_rtol = 1e-12);
    std::optional<MapAnswer> lookup(double alpha) const;

private:
    double alpha_max_ = 0.0, e_error_ = 0.0;
    std::vector<double> T_, M_;
    std::vector<float> err_T_, err_M_;
};

// Hertz restitution of the dashpot, closed form (contact.md section 4 inverted).
double hertz_restitution(double alpha);

// Owns the maps of a process: built or loaded on first use, thread-safe, cached on disk in
// `directory` (created if missing) under a name keyed by a hash of the model and build options.
class MapStore {
public:
    explicit MapStore(std::filesystem::path directory, MapGrid grid = {});
    ~MapStore();
    MapStore(const MapStore&) = delete;
    MapStore& operator=(const MapStore&) = delete;

    const JkrImpactMap& jkr(RuptureRule rule);
    const HertzImpactMap& hertz();
    std::filesystem::path file_for(RuptureRule rule) const;
    std::uint64_t key_for(RuptureRule rule) const;
    // What happened on the last jkr() call that did work: "loaded", "built", "rebuilt (reason)".
    std::string last_event() const;
    void set_progress(std::function<void(int, int)> progress);

    // The default directory: $FIBERSTICK_MAP_DIR, else $XDG_CACHE_HOME/fiberstick, else ~/.cache/fiberstick.
    static std::filesystem::path default_directory();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace fiberstick::impact
