#pragma once
// Dormand-Prince 5(4) explicit Runge-Kutta with step control (Hairer, Norsett & Wanner, Solving
// ODEs I, sec. II.4-5 and DOPRI5) and exact event location, for small fixed-size smooth systems.
// Written for the contact episode: a 4-state smooth system where CVODE's fixed cost per step
// (~1 us) dominates. The right-hand side is a functor `void(const Vec&, Vec&)` (autonomous).
//
// Events are level crossings of one component. `locate` finds the crossing inside the last
// step: a Hermite-cubic first guess, then Newton on the step length with full RK steps from the
// start of the step, so the located state carries the method's own accuracy.
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace fiberstick::numerics {

struct Dopri5Settings {
    double rtol = 1e-8;
    double atol = 1e-12;
    std::int64_t max_steps = 200000;
    double initial_step = 0.0;  // 0 = estimated from the right-hand side
};

struct Dopri5Stats {
    std::int64_t steps = 0;          // accepted steps
    std::int64_t rejected = 0;       // rejected step attempts
    std::int64_t rhs_evals = 0;
    std::int64_t event_iterations = 0;  // RK steps spent locating events
};

enum class StepStatus { ok, too_many_steps, step_underflow, not_finite };

template <int N, class Rhs>
class Dopri5 {
public:
    using Vec = Eigen::Matrix<double, N, 1>;

    Dopri5(Rhs rhs, const Dopri5Settings& settings) : rhs_(rhs), set_(settings) {}

    void init(double s0, const Vec& y0) {
        s_ = s0;
        y_ = y0;
        eval(y_, f_);
        stats_ = {};
        last_rejected_ = false;
        h_ = set_.initial_step > 0.0 ? set_.initial_step : initial_step();
        s_prev_ = s_, y_prev_ = y_, f_prev_ = f_, h_prev_ = 0.0;
    }

    // Takes one accepted step (retrying rejected attempts internally).
    StepStatus step() {
        if (stats_.steps >= set_.max_steps) return StepStatus::too_many_steps;
        h_ = std::min(h_, h_max_);
        for (;;) {
            if (!(h_ > 16.0 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::abs(s_))))
                return StepStatus::step_underflow;
            Vec y1, f1, err;
            attempt(y_, f_, h_, y1, f1, &err);
            // max norm of the scaled error estimate (stricter than Hairer's RMS norm)
            double e = 0.0;
            for (int i = 0; i < N; ++i) {
                const double sc = (scaled_atol_ ? set_.atol * atol_scale_[i] : set_.atol) +
                                  set_.rtol * std::max(std::abs(y_[i]), std::abs(y1[i]));
                e = std::max(e, std::abs(err[i]) / sc);
            }
            if (std::isnan(err.sum())) e = err.sum();
            if (!std::isfinite(e)) {
                if (!y1.allFinite() && h_ > 0) {  // overflow in a too-long step: shrink and retry
                    h_ *= 0.1;
                    ++stats_.rejected;
                    continue;
                }
                return StepStatus::not_finite;
            }
            // Elementary controller h_new = h (safe / err)^(1/4): the quarter power is a square
            // root away (pow() cost more than the step); slightly conservative for an
            // order-4 estimate, and clamped to [fac_min, fac_max].
            constexpr double safe = 0.9, fac_min = 0.2, fac_max = 10.0;
            const double shrink = std::sqrt(std::sqrt(std::max(e, 1e-300)));
            if (e <= 1.0) {
                double hnew = h_ * std::clamp(safe / shrink, fac_min, fac_max);
                if (last_rejected_) hnew = std::min(hnew, h_);
                s_prev_ = s_, y_prev_ = y_, f_prev_ = f_, h_prev_ = h_;
                s_ += h_, y_ = y1, f_ = f1;
                h_ = hnew;
                last_rejected_ = false;
                ++stats_.steps;
                return StepStatus::ok;
            }
            h_ *= std::clamp(safe / shrink, fac_min, 1.0);
            last_rejected_ = true;
            ++stats_.rejected;
        }
    }

    // Locates where component `i` crosses `level` within the last accepted step (the caller saw
    // the sign change). Returns the state there; the integrator itself is not moved.
    struct Located {
        double s;
        Vec y;
        Vec f;
    };
    // `theta_hi` < 1 restricts the search to the first part of the step (for a level crossed
    // twice within one step: the caller brackets the first crossing, g(theta_hi) on the far side).
    Located locate(int i, double level, double theta_hi = 1.0) {
        const double g0 = y_prev_[i] - level, g1 = hermite(i, theta_hi) - level;
        // Hermite cubic guess for theta in [0, theta_hi], by safeguarded Newton.
        double lo = 0.0, hi = theta_hi, th = theta_hi * g0 / (g0 - g1);
        for (int k = 0; k < 30; ++k) {
            const double v = hermite(i, th) - level;
            if ((v > 0) == (g0 > 0)) lo = th; else hi = th;
            const double d = hermite_slope(i, th);
            double next = (d != 0.0) ? th - v / d : 0.5 * (lo + hi);
            if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
            if (std::abs(next - th) < 1e-15) { th = next; break; }
            th = next;
        }
        // Newton on the step length with full steps from the start of the step.
        double h = th * h_prev_;
        Located out{s_prev_ + h, y_prev_, f_prev_};
        for (int k = 0; k < 8; ++k) {
            attempt(y_prev_, f_prev_, h, out.y, out.f, nullptr);
            ++stats_.event_iterations;
            const double g = out.y[i] - level;
            const double dg = out.f[i];
            if (dg == 0.0 || !std::isfinite(g)) break;
            const double dh = -g / dg;
            h += dh;
            if (std::abs(dh) <= 4.0 * std::numeric_limits<double>::epsilon() * std::abs(h_prev_)) break;
        }
        attempt(y_prev_, f_prev_, h, out.y, out.f, nullptr);
        ++stats_.event_iterations;
        out.s = s_prev_ + h;
        return out;
    }

    // Locates a sign change of a function g(y, f) of the state (and its derivative) within the
    // last accepted step (the caller saw g change sign between y_prev() and y()). Illinois
    // regula falsi on the step length, each trial a full RK step from the start of the step, to
    // |g| <= g_tol or a relative step-length bracket of 1e-14.
    template <class G>
    Located locate_fn(G&& g, double g_tol = 0.0) {
        double lo = 0.0, hi = h_prev_;
        double glo = g(y_prev_, f_prev_);
        double ghi = g(y_, f_);
        Located out{s_, y_, f_};
        int side = 0;
        double h_last = -1.0;
        if ((glo > 0) == (ghi > 0)) {  // no sign change (a switch left g at rounding level): stay at the start
            out.s = s_prev_, out.y = y_prev_, out.f = f_prev_;
            return out;
        }
        for (int k = 0; k < 60; ++k) {
            double h = (glo * hi - ghi * lo) / (glo - ghi);
            if (!(h > lo && h < hi)) h = 0.5 * (lo + hi);
            attempt(y_prev_, f_prev_, h, out.y, out.f, nullptr);
            ++stats_.event_iterations;
            out.s = s_prev_ + h;
            const double gv = g(out.y, out.f);
            const bool still = std::abs(h - h_last) <= 1e-13 * std::abs(h_prev_);
            h_last = h;
            if (std::abs(gv) <= g_tol || still || hi - lo <= 1e-14 * std::abs(h_prev_)) break;
            if ((gv > 0) == (glo > 0)) {
                lo = h, glo = gv;
                if (side == -1) ghi *= 0.5;
                side = -1;
            } else {
                hi = h, ghi = gv;
                if (side == 1) glo *= 0.5;
                side = 1;
            }
        }
        return out;
    }
    // Restarts from a located (or modified) state, e.g. after a mode switch at an event.
    void restart(double s0, const Vec& y0, double step) {
        s_ = s0;
        y_ = y0;
        eval(y_, f_);
        last_rejected_ = false;
        h_ = step > 0.0 ? step : initial_step();
        s_prev_ = s_, y_prev_ = y_, f_prev_ = f_, h_prev_ = 0.0;
    }
    // Changes the tolerances from the next step on (e.g. looser once an episode's outcome is decided).
    void set_tolerances(double rtol, double atol) { set_.rtol = rtol, set_.atol = atol; }
    // Caps the step length from the next step on (<= 0: no cap), e.g. so that no event can be
    // crossed twice within one step.
    void set_max_step(double h) { h_max_ = h > 0.0 ? h : std::numeric_limits<double>::infinity(); }
    // Per-component scales of the absolute tolerance (atol * scale[i]), for states of unequal size.
    void set_atol_scale(const Vec& scale) { atol_scale_ = scale, scaled_atol_ = true; }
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

private:
    void eval(const Vec& y, Vec& f) {
        rhs_(y, f);
        ++stats_.rhs_evals;
    }

    double initial_step() {
        // Hairer's starting-step heuristic (Solving ODEs I, II.4), first part.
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

    // One Dormand-Prince step from (y, f) of length h; f1 = f(y1) (first-same-as-last).
    void attempt(const Vec& y, const Vec& f, double h, Vec& y1, Vec& f1, Vec* err) {
        static constexpr double a21 = 1.0 / 5.0;
        static constexpr double a31 = 3.0 / 40.0, a32 = 9.0 / 40.0;
        static constexpr double a41 = 44.0 / 45.0, a42 = -56.0 / 15.0, a43 = 32.0 / 9.0;
        static constexpr double a51 = 19372.0 / 6561.0, a52 = -25360.0 / 2187.0,
                                a53 = 64448.0 / 6561.0, a54 = -212.0 / 729.0;
        static constexpr double a61 = 9017.0 / 3168.0, a62 = -355.0 / 33.0, a63 = 46732.0 / 5247.0,
                                a64 = 49.0 / 176.0, a65 = -5103.0 / 18656.0;
        static constexpr double b1 = 35.0 / 384.0, b3 = 500.0 / 1113.0, b4 = 125.0 / 192.0,
                                b5 = -2187.0 / 6784.0, b6 = 11.0 / 84.0;
        // error coefficients b - b_hat
        static constexpr double e1 = 71.0 / 57600.0, e3 = -71.0 / 16695.0, e4 = 71.0 / 1920.0,
                                e5 = -17253.0 / 339200.0, e6 = 22.0 / 525.0, e7 = -1.0 / 40.0;
        Vec k2, k3, k4, k5, k6, t;
        t = y + h * (a21 * f);
        eval(t, k2);
        t = y + h * (a31 * f + a32 * k2);
        eval(t, k3);
        t = y + h * (a41 * f + a42 * k2 + a43 * k3);
        eval(t, k4);
        t = y + h * (a51 * f + a52 * k2 + a53 * k3 + a54 * k4);
        eval(t, k5);
        t = y + h * (a61 * f + a62 * k2 + a63 * k3 + a64 * k4 + a65 * k5);
        eval(t, k6);
        y1 = y + h * (b1 * f + b3 * k3 + b4 * k4 + b5 * k5 + b6 * k6);
        eval(y1, f1);
        if (err) *err = h * (e1 * f + e3 * k3 + e4 * k4 + e5 * k5 + e6 * k6 + e7 * f1);
    }

    double hermite(int i, double th) const {
        const double h = h_prev_, y0 = y_prev_[i], y1 = y_[i], d0 = h * f_prev_[i], d1 = h * f_[i];
        const double t2 = th * th, t3 = t2 * th;
        return (2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + th) * d0 + (-2 * t3 + 3 * t2) * y1 +
               (t3 - t2) * d1;
    }
    double hermite_slope(int i, double th) const {
        const double h = h_prev_, y0 = y_prev_[i], y1 = y_[i], d0 = h * f_prev_[i], d1 = h * f_[i];
        const double t2 = th * th;
        return (6 * t2 - 6 * th) * y0 + (3 * t2 - 4 * th + 1) * d0 + (-6 * t2 + 6 * th) * y1 +
               (3 * t2 - 2 * th) * d1;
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
    bool scaled_atol_ = false;
    double h_max_ = std::numeric_limits<double>::infinity();
};

}  // namespace fiberstick::numerics
