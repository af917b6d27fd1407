#pragma once
// Dormand-Prince 5(4) explicit Runge-Kutta with step control (Hairer, Norsett & Wanner, Solving
// ODEs I, sec. II.4-5 and DOPRI5) and exact event location, for small fixed-size smooth systems.
// Written for the contact episode: a 4-state smooth system where CVODE's fixed cost per step
// (~1 us) dominates. The right-hand side is a functor `void(const Vec&, Vec&)` (autonomous).
//
// Events are level crossings of one component. `locate` finds the crossing inside the last
// step: a Hermite-cubic first guess, then Newton on the step length with full RK steps from the
// start of the step, so the located state carries the method's own accuracy.
#include "numerics/rk_core.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace fiberstick::numerics {

template <int N, class Rhs>
class Dopri5 : public RkCore<N, Rhs> {
    using Base = RkCore<N, Rhs>;
    using Base::rhs_, Base::set_, Base::s_, Base::h_, Base::last_rejected_, Base::y_, Base::f_, Base::s_prev_,
        Base::h_prev_, Base::y_prev_, Base::f_prev_, Base::stats_, Base::h_max_, Base::eval, Base::initial_step;

public:
    using Vec = typename Base::Vec;
    using Located = typename Base::Located;

    Dopri5(Rhs rhs, const Dopri5Settings& settings) : Base(rhs, settings) {}

    void init(double s0, const Vec& y0) {
        h_acc_ = 0.0;
        this->start_at(s0, y0, set_.initial_step);
        stats_ = {};
    }

    // Takes one accepted step (retrying rejected attempts internally).
    StepStatus step() {
        if (stats_.steps >= set_.max_steps) return StepStatus::too_many_steps;
        h_ = std::min(h_, h_max_);
        for (;;) {
            if (this->step_too_small()) return StepStatus::step_underflow;
            Vec y1, f1, err;
            attempt(y_, f_, h_, y1, f1, &err);
            // max norm of the scaled error estimate (stricter than Hairer's RMS norm)
            double e = err.cwiseAbs().cwiseProduct(this->inverse_error_scales(y1)).maxCoeff();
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
                double grow = std::clamp(safe / shrink, fac_min, fac_max);
                if (set_.predictive) {
                    // Gustafsson: h_new = h (h / h_acc) (err_acc / err^2)^(1/4), the smaller wins
                    if (h_acc_ > 0.0) {
                        const double trend = std::sqrt(std::sqrt(e * e / err_acc_));
                        grow = std::min(grow, std::clamp((h_ / h_acc_) * safe / trend, fac_min, fac_max));
                    }
                    h_acc_ = h_, err_acc_ = std::max(1e-2, e);
                }
                this->accept(y1, f1, h_ * grow);
                return StepStatus::ok;
            }
            this->reject(std::clamp(safe / shrink, fac_min, 1.0));
        }
    }

    // Locates where component `i` crosses `level` within the last accepted step (the caller saw
    // the sign change). Returns the state there; the integrator itself is not moved.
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

    // Locates a sign change of a function g(y, f) of the state and its derivative (or g(y), see
    // event_value) within the last accepted step (the caller saw g change sign between y_prev()
    // and y()). Regula falsi (RootBracket) on the step length, each trial a full RK step from the start
    // of the step, to |g| <= g_tol (at least event_root_tolerance) or a relative step-length
    // bracket of 1e-14.
    template <class G>
    Located locate_fn(G&& g, double g_tol = 0.0) {
        return locate_fn(g, event_value(g, y_prev_, f_prev_), event_value(g, y_, f_), g_tol);
    }
    // The same with g's values at the step's ends given (the caller's evaluations there). Here g
    // is called only right after the trial step's last stage, the right-hand side at (y, f), so
    // a right-hand side that keeps its last evaluation (the contact models' `last`) may read it.
    template <class G>
    Located locate_fn(G&& g, double g_start, double g_end, double g_tol = 0.0) {
        RootBracket b{0.0, h_prev_, g_start, g_end};
        Located out{s_, y_, f_};
        double h_last = -1.0;
        if ((b.glo > 0) == (b.ghi > 0)) {  // no sign change (a switch left g at rounding level): stay at the start
            out.s = s_prev_, out.y = y_prev_, out.f = f_prev_;
            return out;
        }
        g_tol = std::max(g_tol, event_root_tolerance(set_.rtol, b.glo, b.ghi));
        for (int k = 0; k < 60; ++k) {
            const double h = b.next();
            attempt(y_prev_, f_prev_, h, out.y, out.f, nullptr);
            ++stats_.event_iterations;
            out.s = s_prev_ + h;
            const double gv = event_value(g, out.y, out.f);
            const bool still = std::abs(h - h_last) <= 1e-13 * std::abs(h_prev_);
            h_last = h;
            if ((std::abs(gv) <= g_tol && b.past(gv)) || still || b.hi - b.lo <= 1e-14 * std::abs(h_prev_)) break;
            b.update(h, gv);
        }
        return out;
    }
    // Restarts from a located (or modified) state, e.g. after a mode switch at an event.
    void restart(double s0, const Vec& y0, double step) {
        h_acc_ = 0.0;  // the error's trend does not carry over a switch of the right-hand side
        this->start_at(s0, y0, step);
    }

private:
    double h_acc_ = 0.0, err_acc_ = 1.0;  // the last accepted step and its error (predictive control)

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
        Vec k2, k3, k4, k5, k6, t = this->stage_vector();  // (stage states: the components the rhs reads)
        auto at = [&](const auto& slope) { this->stage_state(t, y, h, slope); };
        at(a21 * f);
        eval(t, k2);
        at(a31 * f + a32 * k2);
        eval(t, k3);
        at(a41 * f + a42 * k2 + a43 * k3);
        eval(t, k4);
        at(a51 * f + a52 * k2 + a53 * k3 + a54 * k4);
        eval(t, k5);
        at(a61 * f + a62 * k2 + a63 * k3 + a64 * k4 + a65 * k5);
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

};

}  // namespace fiberstick::numerics
