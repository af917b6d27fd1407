#pragma once
// What the embedded explicit Runge-Kutta pairs (dopri5.hpp, dop853.hpp) share: settings,
// statistics, the state of the last accepted step, the starting-step heuristic, the error scale
// and the accessors their callers use.
#include "numerics/root_bracket.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <type_traits>

namespace fiberstick::numerics {

struct Dopri5Settings {
    double rtol = 1e-8;
    double atol = 1e-12;
    std::int64_t max_steps = 200000;
    double initial_step = 0.0;  // 0 = estimated from the right-hand side
    // Dopri5 only: Gustafsson's predictive step control (Hairer & Wanner, Solving ODEs II,
    // IV.8, eq. 8.21): after two accepted steps the next is also limited by the error's trend,
    // so an error growing from step to step (a motion fading to a stop) is met before a step
    // is rejected rather than after.
    bool predictive = false;
};

struct Dopri5Stats {
    std::int64_t steps = 0;          // accepted steps
    std::int64_t rejected = 0;       // rejected step attempts
    std::int64_t rhs_evals = 0;
    std::int64_t event_iterations = 0;  // RK steps spent locating events
};

enum class StepStatus { ok, too_many_steps, step_underflow, not_finite };

// Where an event's root search on g may stop: |g| at most 1/100 of rtol times the larger of its
// values at the step's ends (which bound its change over the step). A switch located there is off
// by that little of its function's scale, as a step's local error is by rtol of the state's; the
// search on to a bracket of 1e-14 cost iterations for nothing (each a full step in dopri5; default
// run -2.7 % instructions, bench oblique's errors unchanged). Taken only past the change
// (RootBracket::past): taken before it, the new mode saw its switch function unchanged and
// switched back (test ParameterSweepDefaultTolerances: spin 1e7 rad/s chattered past 1e5 switches).
inline double event_root_tolerance(double rtol, double g_start, double g_end) {
    return 1e-2 * rtol * std::max(std::abs(g_start), std::abs(g_end));
}

// Why a step failed, for error messages; max_steps_key names the scene key of the step limit.
inline std::string why_step_failed(StepStatus st, std::string_view max_steps_key) {
    if (st == StepStatus::too_many_steps) return "too many steps (" + std::string(max_steps_key) + ")";
    return st == StepStatus::step_underflow ? "step size underflow" : "non-finite state";
}

// How many leading components of the state the right-hand side reads (Rhs::kInputs, else all):
// the rest are quadratures (energies, path lengths) integrated alongside, whose stage values
// nobody reads, so the stages leave them out.
template <class Rhs, int N>
constexpr int rhs_inputs() {
    if constexpr (requires { Rhs::kInputs; }) {
        static_assert(Rhs::kInputs > 0 && Rhs::kInputs <= N);
        return Rhs::kInputs;
    } else {
        return N;
    }
}

// An event function of the state g(y), or of the state and its derivative g(y, f): the event
// searches on a dense output skip the derivative for the first kind.
template <class G, class V>
double event_value(G& g, const V& y, const V& f) {
    if constexpr (std::is_invocable_v<G&, const V&>) return g(y);
    else return g(y, f);
}

// An event function of the state g(y) that reads only the components the right-hand side reads
// (rhs_inputs; e.g. one that evaluates the model there): the root searches on a dense output then
// interpolate only those.
template <class G>
struct OnRhsInputs {
    G g;
    template <class V>
    double operator()(const V& y) const { return g(y); }
};
template <class G>
OnRhsInputs(G) -> OnRhsInputs<G>;
template <class G>
inline constexpr bool reads_rhs_inputs_only = false;
template <class G>
inline constexpr bool reads_rhs_inputs_only<OnRhsInputs<G>> = true;

template <int N, class Rhs>
class RkCore {
public:
    using Vec = Eigen::Matrix<double, N, 1>;
    struct Located {
        double s;
        Vec y;
        Vec f;
    };

    RkCore(Rhs rhs, const Dopri5Settings& settings) : rhs_(rhs), set_(settings) { update_atol(); }

    // Changes the tolerances from the next step on (e.g. looser once an episode's outcome is decided).
    void set_tolerances(double rtol, double atol) {
        set_.rtol = rtol, set_.atol = atol;
        update_atol();
    }
    // Sets a quadrature (a component the right-hand side does not read) and its rate at the
    // present state, e.g. where the caller changed the sign of its integrand after the step.
    void set_quadrature(int i, double value, double rate) {
        y_[i] = value, f_[i] = rate;
    }
    // Caps the step length from the next step on (<= 0: no cap), e.g. so that no event can be
    // crossed twice within one step.
    void set_max_step(double h) { h_max_ = h > 0.0 ? h : std::numeric_limits<double>::infinity(); }
    // Per-component scales of the absolute tolerance (atol * scale[i]), for states of unequal size.
    void set_atol_scale(const Vec& scale) {
        atol_scale_ = scale;
        update_atol();
    }
    // The right-hand side with its current mode (for event functions and diagnostics).
    Rhs& rhs() { return rhs_; }
    double s() const { return s_; }
    double s_prev() const { return s_prev_; }
    double last_step() const { return h_prev_; }
    const Vec& y() const { return y_; }
    const Vec& f() const { return f_; }
    const Vec& y_prev() const { return y_prev_; }
    double next_step() const { return h_; }
    const Dopri5Stats& stats() const { return stats_; }

protected:
    void eval(const Vec& y, Vec& f) {
        rhs_(y, f);
        ++stats_.rhs_evals;
    }

    // Hairer's starting-step heuristic (Solving ODEs I, II.4), first part.
    double initial_step() const {
        double d0 = 0.0, d1 = 0.0;
        for (int i = 0; i < N; ++i) {
            const double sc = set_.atol + set_.rtol * std::abs(y_[i]);
            d0 += (y_[i] / sc) * (y_[i] / sc);
            d1 += (f_[i] / sc) * (f_[i] / sc);
        }
        d0 = std::sqrt(d0 / N), d1 = std::sqrt(d1 / N);
        double h = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
        return std::min(h, 1e3);
    }

    // Stage states: t = y + h slope on the components the right-hand side reads (rhs_inputs);
    // the quadratures after them stay zero (stage_vector), as nobody reads them.
    static constexpr int kStageInputs = rhs_inputs<Rhs, N>();
    static Vec stage_vector() {
        Vec t;
        t.template tail<N - kStageInputs>().setZero();
        return t;
    }
    template <class Slope>
    static void stage_state(Vec& t, const Vec& y, double h, const Slope& slope) {
        t.template head<kStageInputs>() = y.template head<kStageInputs>() + h * slope.template head<kStageInputs>();
    }

    // The reciprocal error scales for a step from y_ to y1: 1 / (atol_i + rtol max(|y_i|, |y1_i|)),
    // as whole-vector operations (the per-component loop cost ~1300 instructions a dop853 step
    // of the 26-state contact model).
    Vec inverse_error_scales(const Vec& y1) const {
        return (atol_ + set_.rtol * y_.cwiseAbs().cwiseMax(y1.cwiseAbs())).cwiseInverse();
    }

    // A (re)start at (s0, y0) with a first step `step` (<= 0: estimated).
    void start_at(double s0, const Vec& y0, double step) {
        s_ = s0;
        y_ = y0;
        eval(y_, f_);
        last_rejected_ = false;
        h_ = step > 0.0 ? step : initial_step();
        s_prev_ = s_, y_prev_ = y_, f_prev_ = f_, h_prev_ = 0.0;
    }

    // Step bookkeeping: an accepted step to (y1, f1), the next one proposed as h_new (not longer
    // than this one right after a rejection); a rejected one retried `factor` times as long.
    void accept(const Vec& y1, const Vec& f1, double h_new) {
        if (last_rejected_) h_new = std::min(h_new, h_);
        s_prev_ = s_, y_prev_ = y_, f_prev_ = f_, h_prev_ = h_;
        s_ += h_, y_ = y1, f_ = f1;
        h_ = h_new;
        last_rejected_ = false;
        ++stats_.steps;
    }
    void reject(double factor) {
        h_ *= factor;
        last_rejected_ = true;
        ++stats_.rejected;
    }

    // No step may be taken (shorter than rounding allows).
    bool step_too_small() const {
        return !(h_ > 16.0 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::abs(s_)));
    }

    Rhs rhs_;
    Dopri5Settings set_;
    double s_ = 0.0, h_ = 0.0;
    bool last_rejected_ = false;
    Vec y_, f_;
    double s_prev_ = 0.0, h_prev_ = 0.0;
    Vec y_prev_, f_prev_;
    Dopri5Stats stats_;
    Vec atol_scale_ = Vec::Ones();
    Vec atol_;  // atol times atol_scale_, per component
    void update_atol() { atol_ = set_.atol * atol_scale_; }
    double h_max_ = std::numeric_limits<double>::infinity();
};

}  // namespace fiberstick::numerics
