#include "impact/oblique_impact.hpp"

#include "core/errors.hpp"
#include "impact/contact_laws.hpp"
#include "impact/normal_episode.hpp"
#include "impact/quasi_static.hpp"
#include "impact/single_impact.hpp"
#include "numerics/dop853.hpp"
#include "numerics/dopri5.hpp"

#include <Eigen/Geometry>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <string_view>
#include <vector>

namespace fiberstick::impact {

using Eigen::Vector3d;

const char* to_string(ObliqueOutcome o) {
    switch (o) {
        case ObliqueOutcome::rebound: return "rebound";
        case ObliqueOutcome::stick: return "stick";
        case ObliqueOutcome::stick_after_roll: return "stick_after_roll";
        case ObliqueOutcome::stick_after_slide: return "stick_after_slide";
        case ObliqueOutcome::detached: return "detached";
        case ObliqueOutcome::moving: return "moving";
    }
    return "?";
}

Vector3d outward_normal(const TargetGeometry& t, const Vector3d& x) {
    switch (t.kind) {
        case TargetKind::flat: return t.direction;
        case TargetKind::sphere: return (x - t.point).normalized();
        case TargetKind::fiber: {
            Vector3d d = x - t.point;
            d -= d.dot(t.direction) * t.direction;
            return d.normalized();
        }
    }
    return t.direction;
}

double height_above(const TargetGeometry& t, const Vector3d& x) {
    switch (t.kind) {
        case TargetKind::flat: return (x - t.point).dot(t.direction);
        case TargetKind::sphere: return (x - t.point).norm() - t.radius;
        case TargetKind::fiber: {
            Vector3d d = x - t.point;
            d -= d.dot(t.direction) * t.direction;
            return d.norm() - t.radius;
        }
    }
    return 0.0;
}

ReboundMeasures rebound_measures(const ObliqueResult& r, const ParticleState& approach, const TargetGeometry& target) {
    ReboundMeasures m;
    if (r.outcome != ObliqueOutcome::rebound) return m;
    const Vector3d n_in = outward_normal(target, approach.position);
    const double vn_in = -approach.velocity.dot(n_in);
    const Vector3d vt_in = approach.velocity + vn_in * n_in;
    const Vector3d n_out = r.normal_at_exit;
    const double vn_out = r.exit.velocity.dot(n_out);
    const Vector3d vt_out = r.exit.velocity - vn_out * n_out;
    m.normal_restitution = vn_in > 0 ? vn_out / vn_in : 0.0;
    m.rebound_angle = std::atan2(vt_out.norm(), vn_out) * 180.0 / std::numbers::pi;
    if (vt_in.norm() > 0) {
        Vector3d t = vt_in.normalized();
        t = (t - t.dot(n_out) * n_out).normalized();
        m.tangential_restitution = vt_out.dot(t) / vt_in.norm();
    }
    return m;
}

TargetGeometry impact_frame_target(const Scene& s) {
    TargetGeometry t;
    t.kind = s.target.kind;
    t.radius = 0.5 * s.target.diameter;
    switch (t.kind) {
        case TargetKind::flat: t.point = Vector3d::Zero(), t.direction = Vector3d::UnitZ(); t.radius = 0.0; break;
        case TargetKind::fiber: t.point = Vector3d(0, 0, -t.radius), t.direction = Vector3d::UnitY(); break;
        case TargetKind::sphere: t.point = Vector3d(0, 0, -t.radius); break;
    }
    return t;
}

ParticleState impact_frame_touch(const Scene& s, double velocity, double angle_degrees) {
    ParticleState p;
    const double th = angle_degrees * std::numbers::pi / 180.0;
    p.position = Vector3d(0, 0, 0.5 * s.particle.diameter);
    p.velocity = velocity * Vector3d(std::sin(th), 0.0, -std::cos(th));
    p.spin = Vector3d(s.impact.spin[0], s.impact.spin[1], s.impact.spin[2]);
    return p;
}

namespace {

constexpr int N = 26;
using Vec = Eigen::Matrix<double, N, 1>;
// state layout (normalised): shape variable, velocity, spin, displacement of the centre from
// its position at touch, time, sliding spring (or slip direction), twisting angle, rolling
// displacement (or slip direction), the works of the normal dashpot, sliding, twisting, rolling
// and the external load, and the path lengths of gross slip, rolling and twisting.
enum : int { Q = 0, V = 1, W = 4, X = 7, T = 10, S = 11, PHI = 14, R = 15, ED = 18, ES = 19, ET = 20, ER = 21, EX = 22,
             LS = 23, LR = 24, LT = 25 };

enum class Spring { off, stick, slip };

struct Modes {
    Spring slide = Spring::off, twist = Spring::off, roll = Spring::off;
    double twist_sign = 1.0;  // slip direction of the twist (sign of the trial torque)
    // The slip's length is integrated as slip_path_sign sign(v_s . xi) |v_s|: |v_s| while v_s . xi
    // keeps its sign, and smooth where it turns (an unloading slip can reverse v_s), which |v_s|
    // is not: the step control crept up to that kink. run_full books each reversal after its step
    // (flips this sign and mends the length), as it books the turn. (Two reversals within one step
    // are not seen at its ends: the length between them would count negative. Of the default run's
    // first 8000 slipping steps, sampled at 64 points each, 333 held one reversal and none two.)
    double slip_path_sign = 1.0;
};
double slip_path_sign_at(const Vector3d& vs, const Vector3d& xi) { return vs.dot(xi) >= 0.0 ? 1.0 : -1.0; }

// Parameters of the normalised full model (units of the normal problem: length L, time T,
// velocity L/T, mass m, force m L / T^2).
struct Params {
    NormalModel law = NormalModel::jkr;
    double alpha = 0.0;
    double pull_off = 0.0;   // F_C (1 for JKR, 0 for Hertz)
    double alpha_t = 0.0;    // the tangential dashpot's alpha: alpha with adhesion, 0 without (Hertz)
    double A = 0.0;          // contact radius a = A q^2
    double kappa = 0.0;      // k_T = 8 G a = kappa q^2
    double mu = 0.0;
    double twist_factor = 2.0 / 3.0;  // limit (2/3) a mu |F + 2 F_C|  (or 3 pi / 16)
    double theta_c = 0.0, R = 0.0, alpha_roll = 0.0;
    double rp = 0.0, I = 0.0;
    TargetKind kind = TargetKind::flat;
    Vector3d base = Vector3d::Zero();  // centre at touch minus the target's point, in L (curved)
    Vector3d dir = Vector3d::UnitZ();  // flat normal or fiber axis
    // external load (SI) and conversions
    const ExternalLoad* load = nullptr;
    Vector3d x0 = Vector3d::Zero();
    double L = 1.0, Tu = 1.0, Fu = 1.0;
    // reciprocals for the right-hand side (set with the above by make_frame)
    double inv_I = 1.0, vu = 1.0, inv_Tu = 1.0, inv_Fu = 1.0, inv_FuL = 1.0;
    ScaledAffineLoad::Units load_units;  // the state's units for the load's affine form (origin x0)
};

// The centre's offset from the target's axis (fiber) or centre (sphere), in L: along the normal.
[[gnu::always_inline]] inline Vector3d normal_offset(const Params& p, const Vector3d& Xd) {
    Vector3d c = p.base + Xd;
    if (p.kind == TargetKind::fiber) c -= c.dot(p.dir) * p.dir;
    return c;
}

// Everything the right-hand side computes at a state, for events and mode switches.
struct Eval {
    double q, p, g, F, Flim;
    Vector3d n, ndot, vs, Om_r;
    double Om_t;
    double k_T, eta, k_Q, eta_Q, Mtc, k_R, eta_R, Mrc;
    // trial (stick) values and the slip-to-stick loading rates, in s-time
    Vector3d u_s, u_r;
    double u_t;
    double rate_s = 0.0, rate_t = 0.0, rate_r = 0.0;
    Vector3d Fs, Mr;
    double Mt;
    Vector3d acc, alpha_dot;  // dv/dt, dOmega/dt
    Load ext;
};

template <class Law>
struct FullModel {
    const Params* P;
    Modes m;
    // the right-hand side reads the state up to the rolling spring; the works and path lengths
    // after it are quadratures (the integrators skip their stage values)
    static constexpr int kInputs = ED;

    void evaluate(const Vec& y, Eval& e, Vec* f) const { evaluate_up_to<true>(y, e, f); }
    // The contact's kinematics (n, p, v_s, the spins) and the springs' trial forces and limits
    // alone: no load, accelerations or slip rates (those fields of e are left as they were). The
    // stick-side switch functions need no more (their root searches; default run -1.1 % instructions).
    void evaluate_trials(const Vec& y, Eval& e) const { evaluate_up_to<false>(y, e, nullptr); }

    template <bool Full>
    [[gnu::always_inline]] inline void evaluate_up_to(const Vec& __restrict y, Eval& __restrict e, Vec* __restrict f) const {
        const Params& p = *P;
        e.q = y[Q];
        const LawPoint lp = Law::at(e.q);
        e.g = lp.g, e.F = lp.F;
        const Vector3d v = y.template segment<3>(V), Om = y.template segment<3>(W);
        const Vector3d Xd = y.template segment<3>(X);
        // normal and its rate (the tangent plane turns as the centre moves over a curved target).
        // The projections on n below are taken on the unnormalised c = rho n and scaled by 1/rho
        // (1/rho^2): computed while rho's square root and reciprocal are still on their way, they
        // no longer wait for them (the right-hand side's longest chain: default run's impacts -4 % time).
        Vector3d c;
        double inv_rho = 1.0, c2 = 1.0;  // (c2 = rho^2)
        if (p.kind == TargetKind::flat) {
            c = p.dir;
            e.n = p.dir, e.ndot.setZero();
        } else {
            c = normal_offset(p, Xd);
            Vector3d vt = v;
            if (p.kind == TargetKind::fiber) vt -= vt.dot(p.dir) * p.dir;
            c2 = c.squaredNorm();
            inv_rho = 1.0 / std::sqrt(c2);
            e.n = c * inv_rho;
            e.ndot = (vt - (vt.dot(c) * (inv_rho * inv_rho)) * c) * inv_rho;
        }
        const double inv_rho2 = inv_rho * inv_rho;
        const Vector3d& n = e.n;
        e.p = -v.dot(c) * inv_rho;
        const double p_n = e.p;
        const double q = e.q, q2 = q * q;
        const double a = p.A * q2;
        // eta_T = eta_N (contact.md section 4) with adhesion. Without it (Hertz) the tangential
        // dashpot is off (choice): eta_T ~ sqrt(a) against k_T ~ a and a limit mu F ~ a^3 makes the
        // slider's reset rule degenerate near touch (the reset spring then reverses the force).
        const double alpha_t = p.alpha_t;
        e.eta = alpha_t * lp.c;
        e.k_T = p.kappa * q2;
        // Marshall (2009) eq. 43: |F_s| <= mu |F_ne + 2 F_C|
        const double fl = lp.F + 2.0 * p.pull_off;
        e.Flim = p.mu * std::abs(fl);
        // slip velocity at the contact point, contact.md section 4
        e.vs = v + p_n * n - (p.rp * inv_rho) * Om.cross(c);  // (v . n = -p_n)
        e.Om_t = Om.dot(c) * inv_rho;
        e.Om_r = Om - e.Om_t * n;

        // forces and torques from the current modes
        const double fn = lp.F + p.alpha * lp.c * p_n;  // normal: elastic-adhesive + dashpot
        e.Fs.setZero(), e.Mr.setZero(), e.Mt = 0.0;
        // in slip mode the spring slots hold the slip direction; only its direction is used, so
        // a drift of its length (not held by the integrator) is harmless
        // Both are used by their tangential parts only (the transport terms keep them tangent to
        // first order; a drifted normal part would do work the sliding and rolling terms miss).
        const Vector3d xi_t = y.template segment<3>(S) - (y.template segment<3>(S).dot(c) * inv_rho2) * c;
        // A slot's tangential part w_t normalised (slip modes), its length from |w|^2 - (w.c)^2 / rho^2:
        // that does not wait for 1/rho either.
        auto unit_tangential = [&](const Vector3d& w, const Vector3d& w_t) {
            const double wc = w.dot(c), t2 = w.squaredNorm() - wc * wc / c2;
            return t2 > 0.0 ? Vector3d(w_t * (1.0 / std::sqrt(t2))) : w_t;
        };
        const Vector3d xi = m.slide == Spring::slip ? unit_tangential(y.template segment<3>(S), xi_t) : xi_t;
        // Springs in incremental form (choice): the slots hold the elastic force (moment) itself,
        // integrated as d f = k_T dxi (Mindlin & Deresiewicz 1953; as in DEM codes' history), so
        // the stiffness's growth with a does not load a stretched spring, and the slider's
        // reset f = F_lim u - eta v_s keeps the trial force at the limit without the reset
        // spring turning the force round while the dashpot dominates (fast impacts).
        if (m.slide == Spring::stick) {
            e.u_s = xi + e.eta * e.vs;
            e.Fs = -e.u_s;
        } else if (m.slide == Spring::slip) {
            e.u_s = e.Flim * xi;  // xi holds the unit slip direction
            e.Fs = -e.u_s;
        }
        e.k_Q = 0.5 * e.k_T * a * a, e.eta_Q = 0.5 * e.eta * a * a;
        e.Mtc = p.twist_factor * a * e.Flim;
        if (m.twist == Spring::stick) {
            e.u_t = y[PHI] + e.eta_Q * e.Om_t;
            e.Mt = -e.u_t;
        } else if (m.twist == Spring::slip) {
            e.u_t = m.twist_sign * e.Mtc;
            e.Mt = -e.u_t;
        }
        // Dominik & Tielens (1995) rolling: k_R = 4 F_C (a/a0)^(3/2), limit at theta_c R
        e.k_R = 4.0 * p.pull_off * q2 * q;
        e.eta_R = p.alpha_roll > 0.0 ? p.alpha_roll * std::sqrt(p.I * e.k_R * p.R) : 0.0;
        e.Mrc = e.k_R * p.theta_c * p.R;
        const Vector3d xr_t = y.template segment<3>(R) - (y.template segment<3>(R).dot(c) * inv_rho2) * c;
        const Vector3d xr = m.roll == Spring::slip ? unit_tangential(y.template segment<3>(R), xr_t) : xr_t;
        if (m.roll == Spring::stick) {
            e.u_r = xr + e.eta_R * e.Om_r;
            e.Mr = -e.u_r;
        } else if (m.roll == Spring::slip) {
            e.u_r = e.Mrc * xr;
            e.Mr = -e.u_r;
        }
        if constexpr (!Full) return;
        if (p.load) {
            if (!affine.evaluate(*p.load, p.load_units, Xd, v, Om, e.ext)) {
                const Load l = p.load->at(y[T] * p.Tu, p.x0 + p.L * Xd, v * p.vu, Om * p.inv_Tu);
                e.ext.force = l.force * p.inv_Fu;
                e.ext.torque = l.torque * p.inv_FuL;
            }
        } else {
            e.ext = Load{};
        }
        e.acc = fn * n + e.Fs + e.ext.force;
        const Vector3d torque = -p.rp * n.cross(e.Fs) + e.Mt * n + e.Mr + e.ext.torque;
        e.alpha_dot = torque * p.inv_I;

        // loading rates of slipping springs (d|trial|/ds - d limit/ds; < 0: the spring re-sticks)
        if (m.slide == Spring::slip || m.twist == Spring::slip || m.roll == Spring::slip) {
            const LawSlopes ls = Law::slopes(e.q);
            const double deta = alpha_t * ls.dc * p_n;  // d eta / ds
            const double dFlim = p.mu * (fl >= 0 ? 1.0 : -1.0) * ls.dF * p_n;
            const Vector3d vs_dot = e.acc - (e.acc.dot(n) + v.dot(e.ndot)) * n + p_n * e.ndot -
                                    p.rp * (e.alpha_dot.cross(n) + Om.cross(e.ndot));
            if (m.slide == Spring::slip) {
                const Vector3d du = e.g * (e.k_T * e.vs + e.eta * vs_dot) + deta * e.vs;
                e.rate_s = xi.dot(du) - dFlim;
                if (f) {
                    // Fix (test_oblique_impact, curved targets): du holds the normal part
                    // eta dvs/ds . n = -g eta vs . ndot of the turning tangent plane, while the
                    // plane's turn is applied by the last term: turning by that part too pushed xi
                    // out of the tangent plane (F_s gained a normal component doing unbooked
                    // work). Only the in-plane part of du turns the slip direction.
                    const Vector3d perp = du - xi.dot(du) * xi - n.dot(du) * n;
                    f->template segment<3>(S) = perp / std::max(e.Flim, 1e-8 * p.mu) - e.g * xi.dot(e.ndot) * n;
                }
            }
            const double Omt_dot = e.alpha_dot.dot(n) + Om.dot(e.ndot);
            if (m.twist == Spring::slip) {
                const double deta_Q = 0.5 * p.A * p.A * (deta * q2 * q2 + 4.0 * e.eta * q2 * q * p_n);
                const double du = e.g * (e.k_Q * e.Om_t + e.eta_Q * Omt_dot) + deta_Q * e.Om_t;
                const double dMtc = p.twist_factor * (2.0 * p.A * q * p_n * e.Flim + a * dFlim);
                e.rate_t = m.twist_sign * du - dMtc;
            }
            if (m.roll == Spring::slip) {
                const double dk_R = 12.0 * p.pull_off * q2 * p_n;
                const double deta_R = e.k_R > 0 ? 0.75 * e.eta_R * 2.0 * p_n / q : 0.0;
                const Vector3d Omr_dot = e.alpha_dot - Omt_dot * n - e.Om_t * e.ndot;
                const Vector3d du = e.g * (e.k_R * p.R * e.Om_r + e.eta_R * Omr_dot) + deta_R * e.Om_r;
                e.rate_r = xr.dot(du) - dk_R * p.theta_c * p.R;
                if (f) {
                    const Vector3d perp = du - xr.dot(du) * xr - n.dot(du) * n;  // in-plane only, as for sliding
                    f->template segment<3>(R) = perp / std::max(e.Mrc, 1e-300) - e.g * xr.dot(e.ndot) * n;
                }
            }
        }
        if (!f) return;
        Vec& d = *f;
        const double g = e.g;
        d[Q] = p_n;
        d.template segment<3>(V) = g * e.acc;
        d.template segment<3>(W) = g * e.alpha_dot;
        d.template segment<3>(X) = g * v;
        d[T] = g;
        if (m.slide == Spring::stick) d.template segment<3>(S) = g * (e.k_T * e.vs - xi.dot(e.ndot) * n);
        else if (m.slide == Spring::off) d.template segment<3>(S).setZero();
        d[PHI] = m.twist == Spring::stick ? g * e.k_Q * e.Om_t : 0.0;
        if (m.roll == Spring::stick) d.template segment<3>(R) = g * (e.k_R * p.R * e.Om_r - xr.dot(e.ndot) * n);
        else if (m.roll == Spring::off) d.template segment<3>(R).setZero();
        d[ED] = g * p.alpha * lp.c * p_n * p_n;
        d[ES] = -g * e.Fs.dot(e.vs);
        d[ET] = -g * e.Mt * e.Om_t;
        d[ER] = -g * e.Mr.dot(e.Om_r);
        d[EX] = g * (e.ext.force.dot(v) + e.ext.torque.dot(Om));
        d[LS] = m.slide == Spring::slip ? g * m.slip_path_sign * slip_path_sign_at(e.vs, xi) * e.vs.norm() : 0.0;
        d[LR] = g * e.Om_r.norm();
        d[LT] = g * std::abs(e.Om_t);
    }
    // The normal speed p = -v . n alone (the turn's function: no full evaluation).
    double normal_speed(const Vec& y) const {
        const Vector3d v = y.template segment<3>(V);
        if (P->kind == TargetKind::flat) return -v.dot(P->dir);
        const Vector3d c = normal_offset(*P, y.template segment<3>(X));
        return -v.dot(c) / c.norm();
    }
    // the external load's affine form in these units (Params::load_units)
    mutable ScaledAffineLoad affine{};
    // The last right-hand side's evaluation: after an accepted dopri5 step that is the state at
    // the step's end (first-same-as-last), so the event checks need no evaluation of their own.
    mutable Eval last{};
    void operator()(const Vec& y, Vec& f) const { evaluate(y, last, &f); }
};

[[noreturn]] void fail(std::string_view why, const Vec& y, const Params& p) {
    throw NumericalError(fmt::format(
        "oblique contact integrator (explicit Runge-Kutta) failed: {}; state (normalised) q = {:.10g}, v = ({:.6g}, "
        "{:.6g}, {:.6g}), spin = ({:.6g}, {:.6g}, {:.6g}), t = {:.10g}; law {}, alpha = {:.6g}, friction {:.6g}",
        why, y[Q], y[V], y[V + 1], y[V + 2], y[W], y[W + 1], y[W + 2], y[T], to_string(p.law), p.alpha, p.mu));
}

// Stick-or-slip of each spring at a state whose springs are in `m` (used at touch and after a switch).
template <class Law>
void choose_initial_modes(FullModel<Law>& model, Vec& y) {
    Eval e;
    model.evaluate(y, e, nullptr);
    if (model.m.slide == Spring::stick && e.u_s.norm() > e.Flim) {
        model.m.slide = Spring::slip;
        const Vector3d dir = e.u_s.norm() > 0 ? Vector3d(e.u_s.normalized()) : Vector3d(e.vs.normalized());
        y.template segment<3>(S) = dir;
        model.m.slip_path_sign = slip_path_sign_at(e.vs, dir);
    }
    if (model.m.twist == Spring::stick && std::abs(e.u_t) > e.Mtc) {
        model.m.twist = Spring::slip;
        model.m.twist_sign = e.u_t >= 0 ? 1.0 : -1.0;
    }
    if (model.m.roll == Spring::stick && e.u_r.norm() > e.Mrc) {
        model.m.roll = Spring::slip;
        y.template segment<3>(R) = e.u_r.normalized();
    }
    // Fix (fast near-normal impacts, e.g. 2 m/s at 4.5 deg on the default scene's fiber: the
    // friction did -100 % of the impact energy of work, and the particle left spinning at 1.9e6
    // rad/s): a slip holds only while its trial force grows at least as fast as its limit (the
    // continuous limit of a time-stepped slider, which resets its spring to f = F_lim u - eta v_s
    // and sticks in the next step when the trial falls below the limit). A slip entered here --
    // at touch, where the dashpot alone can exceed the limit while the limit rises fast -- with its
    // loading rate already negative was never re-stuck (the re-stick is a downward crossing of the
    // rate) and kept its direction while the slip velocity turned round: the friction drove the
    // slip. Such a spring is reset to its limit and sticks at once, as the slider does.
    for (int pass = 0; pass < 3; ++pass) {
        const Modes& m = model.m;
        if (m.slide != Spring::slip && m.twist != Spring::slip && m.roll != Spring::slip) break;
        model.evaluate(y, e, nullptr);
        bool changed = false;
        if (m.slide == Spring::slip && e.rate_s < 0.0) {
            model.m.slide = Spring::stick, y.template segment<3>(S) = e.u_s - e.eta * e.vs, changed = true;
        }
        if (m.twist == Spring::slip && e.rate_t < 0.0) {
            model.m.twist = Spring::stick, y[PHI] = e.u_t - e.eta_Q * e.Om_t, changed = true;
        }
        if (m.roll == Spring::slip && e.rate_r < 0.0) {
            model.m.roll = Spring::stick, y.template segment<3>(R) = e.u_r - e.eta_R * e.Om_r, changed = true;
        }
        if (!changed) break;
    }
}

// Kinetic energy (translation and spin) of a particle state, J.
double kinetic_si(const ContactSetup& c, const ParticleState& s) {
    return 0.5 * c.mass * s.velocity.squaredNorm() + 0.5 * c.moment_of_inertia * s.spin.squaredNorm();
}

double kinetic(const Vec& y, const Params& p) {
    return 0.5 * y.template segment<3>(V).squaredNorm() + 0.5 * p.I * y.template segment<3>(W).squaredNorm();
}

// Equilibrium shape variable under a normal load f (normalised, + pushes away from the surface):
// F(q) = -f on the stable branch. nullopt: no equilibrium (pulled off).
template <class Law>
std::optional<double> equilibrium_q(double f) {
    if constexpr (std::is_same_v<Law, JkrLaw>) {
        const auto x = jkr_radius_under_load(-f);
        if (!x) return std::nullopt;
        return std::sqrt(*x);
    } else {
        if (-f <= 0.0) return std::nullopt;  // Hertz: a tensile load pulls it off
        return std::pow(-f, 1.0 / 6.0);      // q^6 = F
    }
}

struct FullRun {
    enum class End { rupture, quasi_static } end = End::rupture;
    Vec y;
    bool stick_certain = false;
    bool blocked_in_impact = false;  // a blocker met before the stick was certain
    double max_q = 0.0;
    double max_excursion = 0.0;  // (L) with blockers: the largest |X| at the states their gaps were checked at
    numerics::Dopri5Stats stats;
    std::int64_t slip_events = 0, slip_reversals = 0;
    Modes modes;
};

// A value that may be missing, without std::optional's construction cost for a large trivial T:
// GCC 12 zero-fills std::optional<Located>'s 424-byte payload at every construction (four per
// step of the full model: 1.3 % of the default run's time).
template <class T>
struct MaybeLocated {
    T value;
    bool has = false;
    explicit operator bool() const { return has; }
    T& operator*() { return value; }
    T* operator->() { return &value; }
    const T* operator->() const { return &value; }
    MaybeLocated& operator=(const T& v) {
        value = v, has = true;
        return *this;
    }
};

template <class Law, template <int, class> class Integrator>
FullRun run_full(const Params& P, Modes modes, Vec y0, const ContactSolverSpec& sol, double q_rupture,
                 double d_stick, bool watch_turn, std::span<const TargetGeometry> blockers) {
    // Hertz: the friction limits vanish with the normal force at touch and at separation, where
    // the stick-slip description degenerates (a limit ~q^6 against spring and dashpot forces
    // ~q^2); the tangential springs engage once F_ne exceeds 1e-6 of the impact force scale
    // and disengage below it (the friction impulse left out is < 1e-10 mu m v).
    const bool hertz = P.pull_off == 0.0;
    const double q_engage = hertz ? std::pow(1e-6, 1.0 / 6.0) : 0.0;
    const Modes wanted = modes;
    bool engaged = !hertz || y0[Q] > q_engage;
    if (!engaged) modes.slide = modes.twist = modes.roll = Spring::off;
    FullModel<Law> model{&P, modes};
    choose_initial_modes(model, y0);
    const double speed = std::max({1e-3, y0.template segment<3>(V).norm(), P.rp * y0.template segment<3>(W).norm()});
    // first step: a small fraction of the O(1) normalised scales, shorter for fast impacts
    numerics::Dopri5Settings set{sol.rtol, sol.atol, sol.max_steps, 1e-3 / std::max(1.0, speed)};
    using Ode = Integrator<N, FullModel<Law>>;
    // Absolute tolerance per component: max(atol, rtol/100) on each component's natural scale
    // (positions and velocities cross zero; a bare atol of 1e-12 there costs steps for nothing).
    // The springs' slots get max(atol, rtol) on theirs: a stuck spring's force oscillates
    // through zero, where a tolerance relative to its value asks for errors far below what its
    // amplitude makes matter (at rtol/100 the zero crossings of the sliding spring set 70 % of
    // the default run's rejected steps; bench oblique: -15 % evaluations at equal error).
    set.atol = std::max(sol.atol, 1e-2 * sol.rtol);
    const double spring_abs = std::max(sol.atol, sol.rtol) / set.atol;
    Vec scale = Vec::Ones();
    scale.segment<3>(V).setConstant(speed);
    scale.segment<3>(W).setConstant(speed / P.rp);
    scale.segment<3>(X).setConstant(speed);
    scale.segment<3>(S).setConstant(spring_abs);                                   // force ~ F_C
    scale[PHI] = spring_abs * std::max(1.0, P.A);                                   // moment ~ a F
    scale.segment<3>(R).setConstant(spring_abs * std::max(1.0, 4.0 * P.pull_off * P.theta_c * P.R));  // ~ M_r,crit
    scale.segment<5>(ED).setConstant(std::max(1.0, 0.5 * speed * speed));
    scale[LS] = speed;
    scale[LR] = scale[LT] = speed / P.rp;
    FullRun out;
    const double rtol_after = std::max(sol.rtol, sol.post_stick_rtol);
    const double atol_after = std::max(sol.atol, 1e-2 * rtol_after);
    if (P.pull_off > 0.0 && d_stick <= 0.0) {
        // below the rupture energy from the touch on: the stick is certain already
        out.stick_certain = true;
        set.rtol = rtol_after, set.atol = atol_after;
    }
    Ode ode(model, set);
    ode.set_atol_scale(scale);
    ode.init(0.0, y0);
    if constexpr (requires { ode.set_event_state(numerics::EventState::full_step); })
        ode.set_event_state(sol.event_state == ContactSolverSpec::EventState::dense_output ? numerics::EventState::dense_output
                                                                                          : numerics::EventState::full_step);
    out.max_q = y0[Q];
    bool turned = !watch_turn;
    double t_turn = 0.0;
    const bool adhesive = P.pull_off > 0.0;
    // (init and restart evaluate the right-hand side at their state: its Eval is `last`)
    // e0, e1: the evaluations at the step's start and end, in two slots that swap roles after a
    // step (copying a 61-field Eval from one to the other cost 1 % of the run)
    Eval evals[2];
    evals[0] = ode.rhs().last;
    int start_slot = 0;
    // The quasi-static description may take over after the turn once the normal oscillation's
    // energy (nullopt: no equilibrium to decay to) is below quasi_static_tolerance, or the contact
    // holds, or full_model_time is spent.
    auto oscillation_energy = [&](const Vec& y, const Eval& e) -> std::optional<double> {
        // the normal load includes the centripetal pull of a curved path (v . dn/dt)
        const double fn_load = e.ext.force.dot(e.n) + y.template segment<3>(V).dot(e.ndot);
        if (!adhesive && fn_load >= 0.0) return std::nullopt;
        const auto qe = equilibrium_q<Law>(fn_load);
        if (!qe) return std::nullopt;
        return 0.5 * e.p * e.p + Law::energy(y[Q]) - Law::energy(*qe) + fn_load * (Law::overlap(y[Q]) - Law::overlap(*qe));
    };
    // Held: after a certain stick, every spring stuck with its trial force below a quarter of the
    // smallest limit the contact can reach (F_ne >= -F_C, a >= a_rupture), so the remaining
    // oscillation cannot make anything slip; its energy is booked.
    auto held = [&](const Eval& e) {
        if (!out.stick_certain || !adhesive) return false;
        const double qr2 = q_rupture * q_rupture, a_min = P.A * qr2;
        const double flim_min = P.mu * P.pull_off;
        const Modes& md = ode.rhs().m;
        if (md.slide == Spring::slip || md.twist == Spring::slip || md.roll == Spring::slip) return false;
        if (md.slide == Spring::stick && e.u_s.norm() > 0.25 * flim_min) return false;
        if (md.twist == Spring::stick && std::abs(e.u_t) > 0.25 * P.twist_factor * a_min * flim_min) return false;
        return !(md.roll == Spring::stick && e.u_r.norm() > 0.25 * 4.0 * P.pull_off * qr2 * q_rupture * P.theta_c * P.R);
    };
    auto over_time = [&](const Vec& y) { return y[T] - t_turn - sol.full_model_time; };
    auto hands_over = [&](const Vec& y, const Eval& e) {
        const auto osc = oscillation_energy(y, e);
        return osc && (held(e) || *osc < sol.quasi_static_tolerance || over_time(y) > 0.0);
    };
    // where a sign change of g(y, f) within the last step fell (from g_start to g_end), on the dense
    // output where there is one
    auto locate_dense = [&](auto g, double g_start, double g_end) {
        if constexpr (requires { ode.locate_fn_dense(g, g_start, g_end); }) return ode.locate_fn_dense(g, g_start, g_end);
        else return ode.locate_fn(g, g_start, g_end);
    };
    std::vector<double> gaps_at_end(blockers.size());  // the blockers' gaps at the last step's end
    bool gaps_at_end_valid = false;
    for (;;) {
        const bool certain_at_start = out.stick_certain;
        const numerics::StepStatus st = ode.step();
        if (st != numerics::StepStatus::ok)
            fail(numerics::why_step_failed(st, "solver.contact.max_steps"), ode.y(), P);
        FullModel<Law>& mdl = ode.rhs();
        const Vec& ya = ode.y_prev();
        const Vec& yb = ode.y();
        Eval& e0 = evals[start_slot];
        Eval& e1 = evals[1 - start_slot];
        e1 = mdl.last;  // evaluated at yb by the step
        out.max_q = std::max(out.max_q, yb[Q]);

        // Candidate events in this step; the earliest wins.
        enum class Ev { none, rupture, slide_slip, slide_stick, twist_slip, twist_stick, roll_slip, roll_stick, engage,
                        disengage, block };
        Ev ev = Ev::none;
        double s_ev = ode.s();
        Vec y_ev = yb;
        auto consider = [&](Ev kind, const auto& loc) {
            if (loc.s <= s_ev || ev == Ev::none) {
                if (ev == Ev::none || loc.s < s_ev) ev = kind, s_ev = loc.s, y_ev = loc.y;
            }
        };
        // (the model reads only the right-hand side's inputs: the dense output's trials interpolate those)
        auto fn = [&](auto pick) {
            return numerics::OnRhsInputs{[&, pick](const Vec& yy) {
                Eval ee;
                mdl.evaluate(yy, ee, nullptr);
                return pick(ee);
            }};
        };
        // (for g of the kinematics and trial forces alone: FullModel::evaluate_trials)
        auto fn_trials = [&](auto pick) {
            return numerics::OnRhsInputs{[&, pick](const Vec& yy) {
                Eval ee;
                mdl.evaluate_trials(yy, ee);
                return pick(ee);
            }};
        };
        if (yb[Q] <= q_rupture && e1.p < 0.0) {
            if (ya[Q] > q_rupture) consider(Ev::rupture, ode.locate(0, q_rupture));
            else consider(Ev::rupture, typename Ode::Located{ode.s_prev(), ya, ya});  // restarted on the rupture point
        }
        // Where an event that switches no model fell: on the dense output where there is one.
        auto locate_booked = [&](auto pick) { return locate_dense(fn_trials(pick), pick(e0), pick(e1)); };
        // A switch's event: its state from a full step (locate_fn), g's end values from e0 and e1.
        auto locate_switch = [&](auto pick) { return ode.locate_fn(fn(pick), pick(e0), pick(e1)); };
        auto locate_trial_switch = [&](auto pick) { return ode.locate_fn(fn_trials(pick), pick(e0), pick(e1)); };
        // The turn (p from + to -) is booked where it falls, without a restart, which would cost
        // a full step; so is a reversal of v_s . xi within a slip (see Modes::slip_path_sign).
        MaybeLocated<typename Ode::Located> turn, reversal;
        if (!turned && e0.p > 0.0 && e1.p <= 0.0)
            turn = locate_dense([&](const Vec& yy) { return mdl.normal_speed(yy); }, e0.p, e1.p);
        if (mdl.m.slide == Spring::slip) {
            auto along = [&](const Eval& ee) { return mdl.m.slip_path_sign * ee.vs.dot(ee.u_s); };  // (u_s = F_lim xi)
            if (along(e0) > 0.0 && along(e1) < 0.0) reversal = locate_booked(along);
        }
        const Modes& m = mdl.m;
        if (m.slide == Spring::stick) {
            auto g = [](const Eval& ee) { return ee.Flim - ee.u_s.norm(); };
            // Fix (test_oblique_impact, Hertz): at a Hertz touch the limit and the trial force
            // are both exactly 0 (g = 0), so a trial outgrowing the limit from the first instant
            // was never seen as a crossing and the spring stayed stuck beyond its limit for the
            // whole contact (it even returned more energy than it took). Both exactly 0 with
            // g(e1) < 0 now switches at the step's start (locate_fn returns the start). (Not
            // merely g(e0) == 0: a re-stick leaves g = 0 too, and must not flip back at once.)
            const bool from_zero = e0.Flim == 0.0 && e0.u_s.norm() == 0.0;
            if (g(e0) > 0 && g(e1) <= 0) consider(Ev::slide_slip, locate_trial_switch(g));
            else if (from_zero && g(e1) < 0) consider(Ev::slide_slip, locate_trial_switch(g));
        } else if (m.slide == Spring::slip && e1.rate_s <= 0) {
            // (only a downward crossing re-sticks: a slip entered with its loading rate already
            // below the limit's, as when the dashpot dominates a fast slip, goes on slipping, which
            // is what a time-stepped slider does step after step)
            if (e0.rate_s > 0) consider(Ev::slide_stick, locate_switch([](const Eval& ee) { return ee.rate_s; }));

        }
        if (m.twist == Spring::stick) {
            auto g = [](const Eval& ee) { return ee.Mtc - std::abs(ee.u_t); };
            const bool from_zero = e0.Mtc == 0.0 && e0.u_t == 0.0;  // as for sliding (Hertz touch)
            if (g(e0) > 0 && g(e1) <= 0) consider(Ev::twist_slip, locate_trial_switch(g));
            else if (from_zero && g(e1) < 0) consider(Ev::twist_slip, locate_trial_switch(g));
        } else if (m.twist == Spring::slip && e1.rate_t <= 0) {
            if (e0.rate_t > 0) consider(Ev::twist_stick, locate_switch([](const Eval& ee) { return ee.rate_t; }));

        }
        if (m.roll == Spring::stick) {
            auto g = [](const Eval& ee) { return ee.Mrc - ee.u_r.norm(); };
            if (g(e0) > 0 && g(e1) <= 0) consider(Ev::roll_slip, locate_trial_switch(g));
        } else if (m.roll == Spring::slip && e1.rate_r <= 0) {
            if (e0.rate_r > 0) consider(Ev::roll_stick, locate_switch([](const Eval& ee) { return ee.rate_r; }));

        }
        if (hertz && !engaged && ya[Q] < q_engage && yb[Q] >= q_engage) consider(Ev::engage, ode.locate(Q, q_engage));
        if (hertz && engaged && ya[Q] > q_engage && yb[Q] <= q_engage) consider(Ev::disengage, ode.locate(Q, q_engage));
        // Rolling or sliding into a neighbouring body (the crevice between two deposits): the
        // quasi-static model takes over there and stops the particle against both. Also during
        // the impact itself, before the stick is certain: the single-contact episode cannot
        // describe the double collision, and letting it run on overlapped the neighbour (by up to
        // 0.02 r_p: the centre moves ~v_t t_c ~ 30 nm during an impact); such ends are counted.
        // (The gaps at a step's start are the last step's end ones, unless a restart came between.)
        if (!blockers.empty()) {
            if (!gaps_at_end_valid) out.max_excursion = std::max(out.max_excursion, ya.template segment<3>(X).norm());
            out.max_excursion = std::max(out.max_excursion, yb.template segment<3>(X).norm());
            for (std::size_t i = 0; i < blockers.size(); ++i) {
                const TargetGeometry& b = blockers[i];
                auto gap = [&](const Vec& yy) {
                    return height_above(b, P.x0 + P.L * yy.template segment<3>(X)) / (P.rp * P.L) - 1.0;
                };
                const double g0 = gaps_at_end_valid ? gaps_at_end[i] : gap(ya), g1 = gap(yb);
                gaps_at_end[i] = g1;
                if (g0 > 0.0 && g1 <= 0.0) consider(Ev::block, ode.locate_fn([&](const Vec& yy) { return gap(yy); }));
                else if (g0 <= 0.0 && g1 < g0) consider(Ev::block, typename Ode::Located{ode.s_prev(), ya, ya});
            }
            gaps_at_end_valid = true;
        }

        // The turn and the certain stick (the dashpot's work, which only grows, past d_stick)
        // count where the step or the restart ends, if they fell before; the looser tolerances
        // after the stick hold from the next step on.
        if (turn && turn->s <= s_ev) {
            turned = true, t_turn = turn->y[T];
            out.max_q = std::max(out.max_q, turn->y[Q]);  // the deepest compression
        }
        // after a reversal the slip's length was integrated with the wrong sign: that part mirrored
        const bool reversed = reversal && reversal->s <= s_ev;
        auto mend_length = [&](Vec& yy) {
            if (reversed) yy[LS] = 2.0 * reversal->y[LS] - yy[LS];
        };
        if (reversed) {
            ++out.slip_reversals;
            mdl.m.slip_path_sign = -mdl.m.slip_path_sign;
            mend_length(y_ev);
            if (turn && turn->s >= reversal->s) mend_length(turn->y);  // (its copy predates the booking)
            if (ev == Ev::none) ode.set_quadrature(LS, y_ev[LS], -ode.f()[LS]);
        }
        // A state located on the dense output after that booking: mended if it lies past the reversal
        // (the step's end itself, y(), already is).
        auto mend_located = [&](typename Ode::Located& l) {
            if (reversed && reversal->s <= l.s && l.s < ode.s()) mend_length(l.y);
        };
        if (adhesive && !out.stick_certain && y_ev[ED] >= d_stick) {
            out.stick_certain = true;
            ode.set_tolerances(rtol_after, atol_after);
        }
        if (ev == Ev::none) {
            // The quasi-static model takes over where hands_over first holds, not at the step end after
            // it (which made the outcome follow the step sizes: bench oblique, v 0.05 m/s at 60 deg,
            // rolled 7.9e-4 or 4.5e-3 rad by the springs' tolerances; slower decays' roll lengths
            // 1-2 % apart between tolerances): judged at the first instant it may, the later of the
            // turn and the certain stick, where that fell in this step (held's trial forces can grow
            // through their bound soon after), and at the step's end, where the oscillation's energy or
            // the time spent, if they crossed their bounds within the step, are located on the dense
            // output (held at the step's end counts there).
            MaybeLocated<typename Ode::Located> first;
            if (turn && certain_at_start) {
                first = *turn;
            } else if (turned && out.stick_certain && !certain_at_start) {
                first = locate_dense([&](const Vec& yy) { return yy[ED] - d_stick; }, ya[ED] - d_stick,
                                     yb[ED] - d_stick);
                mend_located(*first);
                if (turn && turn->s > first->s) first = *turn;
            }
            MaybeLocated<typename Ode::Located> at;
            if (first) {
                Eval ef;
                mdl.evaluate(first->y, ef, nullptr);
                if (hands_over(first->y, ef)) at = first;
            }
            if (!at && turned && hands_over(yb, e1)) {
                at = typename Ode::Located{ode.s(), yb, ode.f()};
                if (!held(e1)) {
                    auto osc_margin = [&](const Vec& yy, const Eval& ee) {
                        const auto osc = oscillation_energy(yy, ee);
                        return osc ? *osc - sol.quasi_static_tolerance : 1.0;
                    };
                    auto g_osc = [&](const Vec& yy) {
                        Eval ee;
                        mdl.evaluate(yy, ee, nullptr);
                        return osc_margin(yy, ee);
                    };
                    auto g_time = [&](const Vec& yy) { return -over_time(yy); };
                    const double from = first ? first->s : ode.s_prev();
                    auto earliest = [&](auto g, double g_start, double g_end) {
                        if (!(g_start > 0.0 && g_end <= 0.0)) return;
                        const auto loc = locate_dense(g, g_start, g_end);
                        if (loc.s >= from && loc.s < at->s) at = loc;
                    };
                    earliest(g_osc, osc_margin(ya, e0), osc_margin(yb, e1));
                    earliest(g_time, -over_time(ya), -over_time(yb));
                    mend_located(*at);
                }
            }
            if (at) {
                out.end = FullRun::End::quasi_static;
                out.y = at->y;
                out.stick_certain = true;
                break;
            }
            start_slot = 1 - start_slot;  // e1 is the next step's e0
            continue;
        }
        // A spring's loading rate (in s-time, a factor d delta/dq) vanishes at the fold, so its
        // switch can coincide with the rupture there: the rupture wins.
        // (Only while unloading, as for the rupture test above: a Hertz contact starts at q = 0,
        // below its q_rupture, and a switch at touch must not end it -- test_oblique_impact.)
        if (ev != Ev::rupture && y_ev[Q] <= q_rupture + 1e-9 && e1.p < 0.0) {
            if (yb[Q] <= q_rupture) {
                ev = Ev::rupture, y_ev = ya[Q] > q_rupture ? ode.locate(0, q_rupture).y : Vec(ya);
                mend_length(y_ev);
            }
        }
        if (ev == Ev::rupture) {
            out.end = FullRun::End::rupture;
            out.y = y_ev;
            break;
        }
        if (ev == Ev::block) {
            out.blocked_in_impact = !out.stick_certain;
            out.end = FullRun::End::quasi_static;
            out.y = y_ev;
            break;
        }
        // A switch: restart from the located state with the new mode.
        Vec y = y_ev;
        Eval e;
        mdl.evaluate(y, e, nullptr);
        switch (ev) {
            case Ev::engage:
                engaged = true;
                mdl.m = wanted;
                y.template segment<3>(S).setZero(), y[PHI] = 0.0, y.template segment<3>(R).setZero();
                choose_initial_modes(mdl, y);
                break;
            case Ev::disengage:
                engaged = false;
                mdl.m.slide = mdl.m.twist = mdl.m.roll = Spring::off;
                break;
            case Ev::slide_slip:
                // at a Hertz touch the trial force is 0 at the switch: its direction from the step's end
                mdl.m.slide = Spring::slip;
                y.template segment<3>(S) = e.u_s.norm() > 0 ? e.u_s.normalized() : e1.u_s.normalized();
                mdl.m.slip_path_sign = slip_path_sign_at(e.vs, y.template segment<3>(S));
                break;
            case Ev::slide_stick:
                // reset so the force sits exactly at the limit (contact.md section 4)
                mdl.m.slide = Spring::stick;
                y.template segment<3>(S) = e.u_s - e.eta * e.vs; break;
            case Ev::twist_slip:
                mdl.m.twist = Spring::slip;
                mdl.m.twist_sign = (e.u_t != 0 ? e.u_t : e1.u_t) >= 0 ? 1.0 : -1.0; break;  // (Hertz touch: as above)
            case Ev::twist_stick: mdl.m.twist = Spring::stick, y[PHI] = e.u_t - e.eta_Q * e.Om_t; break;
            case Ev::roll_slip: mdl.m.roll = Spring::slip, y.template segment<3>(R) = e.u_r.normalized(); break;
            case Ev::roll_stick:
                mdl.m.roll = Spring::stick;
                y.template segment<3>(R) = e.u_r - e.eta_R * e.Om_r; break;
            default: break;
        }
        if (ev != Ev::engage && ev != Ev::disengage) ++out.slip_events;
        if (out.slip_events > 100000) fail("more than 100000 stick-slip switches (chattering)", y, P);
        out.max_q = std::max(out.max_q, y[Q]);
        ode.restart(s_ev, y, ode.next_step());
        gaps_at_end_valid = false;
        e0 = ode.rhs().last;
    }
    out.stats = ode.stats();
    out.modes = ode.rhs().m;
    if (!blockers.empty()) out.max_excursion = std::max(out.max_excursion, out.y.template segment<3>(X).norm());
    return out;
}

bool full_model_uses_dop853(const ContactSolverSpec& sol) {
    return sol.method == ContactMethod::dop853 || sol.method == ContactMethod::automatic;
}

struct Frame {
    Params P;
    ProblemUnits u{};
    NormalProblem pr;
    double q_start = 0.0, q_rupture = 0.0;
};

Frame make_frame(const ContactSetup& c, const TargetGeometry& target, const ParticleState& touch,
                 const ExternalLoad* load) {
    Frame fr;
    const Vector3d n = outward_normal(target, touch.position);
    const double vn = std::max(0.0, -touch.velocity.dot(n));
    const double vref = c.law == NormalModel::jkr ? vn : std::max(touch.velocity.norm(), 1e-6);
    fr.pr = make_normal_problem(c, vref, &fr.u);
    if (c.law == NormalModel::hertz) fr.pr.approach_speed = vn / vref;
    Params& P = fr.P;
    P.law = c.law;
    P.alpha = c.alpha;
    const ProblemUnits& u = fr.u;
    P.L = u.length, P.Tu = u.time, P.Fu = u.energy / u.length;
    P.pull_off = c.law == NormalModel::jkr ? 1.0 : 0.0;
    P.alpha_t = P.pull_off > 0.0 ? P.alpha : 0.0;
    P.A = c.law == NormalModel::jkr ? c.contact_radius_zero_load / u.length : std::sqrt(c.radius / u.length);
    P.kappa = 8.0 * c.shear_modulus * P.A * u.length * u.length / P.Fu;
    P.mu = c.sliding ? c.sliding->friction : 0.0;
    if (c.twisting && c.twisting->limit == TwistingLimit::hertz_pressure) P.twist_factor = 3.0 * std::numbers::pi / 16.0;
    if (c.rolling) P.theta_c = c.rolling->critical_angle, P.alpha_roll = c.rolling->damping;
    P.R = c.radius / u.length;
    P.rp = c.particle_radius / u.length;
    P.I = c.moment_of_inertia / (c.mass * u.length * u.length);
    P.inv_I = 1.0 / P.I;
    P.vu = P.L / P.Tu, P.inv_Tu = 1.0 / P.Tu, P.inv_Fu = 1.0 / P.Fu, P.inv_FuL = 1.0 / (P.Fu * P.L);
    P.kind = target.kind;
    P.dir = target.kind == TargetKind::flat ? target.direction : target.direction.normalized();
    P.base = (touch.position - target.point) / u.length;
    P.load = load;
    P.x0 = touch.position;
    P.load_units = {P.x0, P.L, P.vu, P.inv_Tu, P.Fu, P.Fu * P.L};
    const EpisodeGeometry geo = episode_geometry(fr.pr);
    fr.q_start = geo.q_start, fr.q_rupture = geo.q_rupture;
    // Hertz: separation at delta = 0 is q = 0, where dt/ds = 4 q^3 vanishes; a tangential
    // departure (zero normal speed, e.g. off a curved target) would never reach it in s. The
    // contact is over at delta = 1e-12 L (force 1e-18 of the impact scale).
    if (c.law == NormalModel::hertz) fr.q_rupture = 1e-3;
    return fr;
}

Modes initial_modes(const ContactSetup& c) {
    Modes m;
    if (c.sliding) m.slide = Spring::stick;
    if (c.twisting) m.twist = Spring::stick;
    if (c.rolling && c.law == NormalModel::jkr) m.roll = Spring::stick;
    return m;
}

void classify_rest(ObliqueResult& r, const ContactSetup& c) {
    const double scale = c.law == NormalModel::jkr ? c.contact_radius_zero_load : 1e-3 * c.particle_radius;
    const double roll = r.roll_angle * c.particle_radius;
    const double moved = std::max(roll, r.slip_distance);
    if (moved <= scale) r.outcome = ObliqueOutcome::stick;
    else r.outcome = roll >= r.slip_distance ? ObliqueOutcome::stick_after_roll : ObliqueOutcome::stick_after_slide;
}

template <class Law>
ObliqueResult resolve(const ContactSetup& c, const TargetGeometry& target, const ParticleState& touch,
                      const ExternalLoad* load, const ContactSolverSpec& sol, std::span<const TargetGeometry> blockers) {
    const Frame fr = make_frame(c, target, touch, load);
    const Params& P = fr.P;
    const ProblemUnits& u = fr.u;
    ObliqueResult r;
    const Vector3d n0 = outward_normal(target, touch.position);
    // first-contact loss on the normal relative velocity (contact.md section 4)
    NormalEpisode tmp;
    const double p0 = start_episode(fr.pr, tmp);
    const double vn_in = fr.pr.approach_speed;
    Vec y = Vec::Zero();
    y[Q] = fr.q_start;
    const Vector3d v_hat = touch.velocity / (u.length / u.time);
    y.segment<3>(V) = v_hat + (vn_in - p0) * n0;  // the normal component reduced to p0
    y.segment<3>(W) = touch.spin * u.time;
    r.touch = touch;
    r.touch.velocity = y.segment<3>(V) * (u.length / u.time);
    const double E_u = u.energy;
    r.energy.initial_kinetic = kinetic_si(c, touch);
    r.energy.first_contact = tmp.energy.first_contact * E_u;
    const EpisodeGeometry geo = episode_geometry(fr.pr);
    const double d_stick = stick_dashpot_work(geo, p0);

    // Phases: the full model from the touch; after a stick the reduced model; back to the full
    // model when the reduced one loses its normal equilibrium (detachment), and so on.
    const double vu = u.length / u.time;
    double d_stick_phase = d_stick;
    bool watch_turn = true;
    const bool dop853 = full_model_uses_dop853(sol);
    for (int phase = 0;; ++phase) {
        if (phase > 200) fail("more than 100 switches between the full and the reduced model", y, P);
        const FullRun full =
            dop853
                ? run_full<Law, numerics::Dop853>(P, initial_modes(c), y, sol, fr.q_rupture, d_stick_phase, watch_turn, blockers)
                : run_full<Law, numerics::Dopri5>(P, initial_modes(c), y, sol, fr.q_rupture, d_stick_phase, watch_turn, blockers);
        r.stats.full_steps += full.stats.steps, r.stats.full_rejected += full.stats.rejected;
        r.stats.rhs_evals += full.stats.rhs_evals;
        r.stats.slip_events += full.slip_events;
        r.stats.slip_reversals += full.slip_reversals;
        r.blocked_in_impact = r.blocked_in_impact || full.blocked_in_impact;
        r.stick_certain = r.stick_certain || full.stick_certain;
        r.max_excursion = std::max(r.max_excursion, full.max_excursion * u.length);
        const Vec& ye = full.y;
        r.max_overlap = std::max(r.max_overlap, Law::overlap(full.max_q) * u.length);
        r.energy.dashpot += (ye[ED] - y[ED]) * E_u;
        r.energy.sliding += (ye[ES] - y[ES]) * E_u;
        r.energy.twisting += (ye[ET] - y[ET]) * E_u;
        r.energy.rolling += (ye[ER] - y[ER]) * E_u;
        r.energy.external_work += (ye[EX] - y[EX]) * E_u;
        r.slip_distance += (ye[LS] - y[LS]) * u.length;
        r.roll_angle += ye[LR] - y[LR];
        r.twist_angle += ye[LT] - y[LT];
        r.stats.full_model_time += (ye[T] - y[T]) * u.time;
        r.contact_time = ye[T] * u.time;
        r.exit.position = touch.position + u.length * ye.segment<3>(X);
        r.exit.velocity = ye.segment<3>(V) * vu;
        r.exit.spin = ye.segment<3>(W) / u.time;
        r.normal_at_exit = outward_normal(target, r.exit.position);
        if (full.end == FullRun::End::rupture) {
            r.outcome = r.stick_certain ? ObliqueOutcome::detached : ObliqueOutcome::rebound;
            r.energy.rupture = (geo.energy_rupture - geo.energy_start) * E_u;
            r.energy.final_kinetic = kinetic(ye, P) * E_u;
            break;
        }
        // to the reduced model: the overlap at equilibrium, the velocity tangential
        ++r.stats.mode_switches;
        const Vector3d n = r.normal_at_exit;
        ParticleState st = r.exit;
        st.velocity -= st.velocity.dot(n) * n;
        const double ke_full = kinetic(ye, P) * E_u;
        const double ke_red = kinetic_si(c, st);
        const QuasiStaticEnd qs = run_quasi_static(c, target, st, r.contact_time, load, sol,
                                                   std::max(0.0, sol.post_stick_time - r.stats.reduced_time), blockers);
        r.blocked = qs.kind == QuasiStaticEnd::Kind::blocked;
        if (!blockers.empty())
            r.max_excursion = std::max(r.max_excursion, (st.position - touch.position).norm() + qs.max_excursion);
        r.stats.reduced_steps += qs.steps;
        r.stats.rhs_evals += qs.rhs_evals;
        r.stats.slip_events += qs.events;
        r.stats.reduced_time += qs.time;
        r.contact_time += qs.time;
        r.slip_distance += qs.slip_distance, r.roll_angle += qs.roll_angle, r.twist_angle += qs.twist_angle;
        r.energy.sliding += qs.sliding, r.energy.rolling += qs.rolling, r.energy.twisting += qs.twisting;
        r.energy.external_work += qs.external_work;
        r.exit = qs.state;
        r.normal_at_exit = outward_normal(target, r.exit.position);
        const auto qe = equilibrium_q<Law>(-qs.normal_force / P.Fu);
        // Hertz: a lost equilibrium (F_N < 0) is the separation itself (delta = 0)
        const bool hertz_off = P.pull_off == 0.0 && qs.kind == QuasiStaticEnd::Kind::detached;
        const double q_end = hertz_off ? 0.0 : qe ? *qe : ye[Q];
        // left out by the reduced model: the oscillation removed at the switch (kinetic and
        // normal energy above the equilibrium) and the change of the equilibrium's energy
        r.energy.quasi_static += ke_full - ke_red + (Law::energy(ye[Q]) - Law::energy(q_end)) * E_u + qs.projection_loss;
        r.energy.final_kinetic = kinetic_si(c, r.exit);
        if (qs.kind != QuasiStaticEnd::Kind::detached) {
            r.energy.stored_in_contact = (Law::energy(q_end) - geo.energy_start) * E_u;
            if (qs.kind == QuasiStaticEnd::Kind::time_limit) r.outcome = ObliqueOutcome::moving;
            else classify_rest(r, c);
            break;
        }
        if (hertz_off) {
            r.outcome = ObliqueOutcome::detached;
            break;
        }
        // back to the full model from the loss of equilibrium (springs restart relaxed)
        ++r.stats.mode_switches;
        Vec y2 = Vec::Zero();
        y2[Q] = q_end;
        y2.segment<3>(V) = qs.state.velocity / vu;
        y2.segment<3>(W) = qs.state.spin * u.time;
        y2.segment<3>(X) = (qs.state.position - touch.position) / u.length;
        y2[T] = r.contact_time / u.time;
        y = y2;
        d_stick_phase = 0.0, watch_turn = false;
    }
    ObliqueEnergy& e = r.energy;
    e.residual = e.initial_kinetic + e.external_work - e.first_contact - e.dashpot - e.rupture -
                 e.stored_in_contact - e.sliding - e.rolling - e.twisting - e.quasi_static - e.final_kinetic;
    e.reference = std::max({e.initial_kinetic, std::abs(e.external_work),
                            c.law == NormalModel::jkr ? (geo.energy_rupture - geo.energy_start) * E_u : 0.0});
    return r;
}

}  // namespace

const char* full_model_integrator(const ContactSolverSpec& solver) {
    return full_model_uses_dop853(solver) ? "dop853" : "dopri5";
}

ObliqueResult resolve_oblique_impact(const ContactSetup& c, const TargetGeometry& target, const ParticleState& touch,
                                     const ExternalLoad* load, const ContactSolverSpec& sol,
                                     std::span<const TargetGeometry> blockers) {
    if (c.law == NormalModel::jkr) return resolve<JkrLaw>(c, target, touch, load, sol, blockers);
    return resolve<HertzLaw>(c, target, touch, load, sol, blockers);
}

ObliqueResult resolve_resting_contact(const ContactSetup& c, const TargetGeometry& target, const ParticleState& at_rest,
                                      const ExternalLoad* load, const ContactSolverSpec& sol,
                                      std::span<const TargetGeometry> blockers) {
    ObliqueResult r;
    r.touch = at_rest;
    r.stick_certain = true;
    ++r.stats.mode_switches;
    const QuasiStaticEnd qs = run_quasi_static(c, target, at_rest, 0.0, load, sol, sol.post_stick_time, blockers);
    r.blocked = qs.kind == QuasiStaticEnd::Kind::blocked;
    r.stats.reduced_steps = qs.steps, r.stats.rhs_evals = qs.rhs_evals, r.stats.slip_events = qs.events;
    r.stats.reduced_time = qs.time;
    r.contact_time = qs.time;
    r.exit = qs.state;
    r.normal_at_exit = outward_normal(target, r.exit.position);
    r.slip_distance = qs.slip_distance, r.roll_angle = qs.roll_angle, r.twist_angle = qs.twist_angle;
    r.energy.initial_kinetic = kinetic_si(c, at_rest);
    r.energy.sliding = qs.sliding, r.energy.rolling = qs.rolling, r.energy.twisting = qs.twisting;
    r.energy.external_work = qs.external_work;
    r.energy.quasi_static = qs.projection_loss;
    r.energy.final_kinetic = kinetic_si(c, r.exit);
    if (qs.kind == QuasiStaticEnd::Kind::detached) r.outcome = ObliqueOutcome::detached;
    else if (qs.kind == QuasiStaticEnd::Kind::time_limit) r.outcome = ObliqueOutcome::moving;
    else classify_rest(r, c);
    ObliqueEnergy& e = r.energy;
    e.residual = e.initial_kinetic + e.external_work - e.sliding - e.rolling - e.twisting - e.quasi_static - e.final_kinetic;
    e.reference = std::max(e.initial_kinetic, std::abs(e.external_work));
    return r;
}

}  // namespace fiberstick::impact
