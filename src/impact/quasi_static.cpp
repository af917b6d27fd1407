#include "impact/quasi_static.hpp"

#include "core/errors.hpp"
#include "numerics/dopri5.hpp"

#include <Eigen/Dense>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

namespace fiberstick::impact {

using Eigen::Vector3d;

std::optional<double> jkr_radius_under_load(double f) {
    // F/F_C = 4 w^2 - 4 w with w = x^(3/2): the stable (load-controlled) root w >= 1/2
    if (!(f >= -1.0)) return std::nullopt;
    const double w = 0.5 * (1.0 + std::sqrt(1.0 + f));
    return std::cbrt(w * w);
}

namespace {

constexpr int N = 17;
using Vec = Eigen::Matrix<double, N, 1>;
// centre (relative to the target's point), velocity, spin, time, works (sliding, rolling,
// twisting, external), path lengths (slip, roll, twist); normalised by r_p, m and t_r.
enum : int { P = 0, V = 3, W = 6, T = 9, WS = 10, WR = 11, WT = 12, WX = 13, LS = 14, LR = 15, LT = 16 };

enum class Res { off, stuck, slipping };

struct Modes {
    Res slide = Res::off, roll = Res::off, twist = Res::off;
    Vector3d slide_dir = Vector3d::Zero(), roll_dir = Vector3d::Zero();  // slip directions at the segment start
    double twist_sign = 1.0;
};

struct Setup {
    TargetKind kind = TargetKind::flat;
    Vector3d dir = Vector3d::UnitZ();
    bool adhesive = true;
    double FC = 0.0;            // pull-off force (normalised)
    double inv_FC = 0.0;        // its reciprocal (0 without adhesion)
    double mu = 0.0, twist_factor = 2.0 / 3.0, theta_c = 0.0, R = 0.0;
    double a0 = 0.0;            // contact radius at zero load (normalised)
    double hertz_a = 0.0;       // Hertz: a = hertz_a * F^(1/3) (normalised)
    double I = 0.4;             // moment of inertia (m r_p^2 = 1)
    const ExternalLoad* load = nullptr;
    Vector3d origin = Vector3d::Zero();  // the target's point, m
    double rp = 1.0, tr = 1.0, Fr = 1.0, t0 = 0.0;
    ScaledAffineLoad::Units load_units;  // the state's units for the load's affine form
};

struct State {
    Vector3d n, ndot, vs, Om_r, Fs, Mr, acc, alpha;
    Vector3d slide_dir, roll_dir;  // the slipping resistances' directions (continued through a stop)
    double Om_t, FN, Flim, Mrc, Mt;
    double w;  // contact_w at FN (the twisting limit from it: twist_limit)
    Load ext;
};

// (a/a0)^(3/2) of a JKR contact under normal force FN (load control; at the pull-off point
// when FN < -F_C), or F^(1/3) scaled for Hertz.
double contact_w(const Setup& s, double FN) {
    if (s.adhesive) return 0.5 * (1.0 + std::sqrt(std::max(0.0, 1.0 + FN * s.inv_FC)));
    return std::cbrt(std::max(FN, 0.0));
}
// Contact radius (normalised) from contact_w: a = a0 w^(2/3) (JKR), hertz_a w (Hertz).
double contact_radius(const Setup& s, double w) {
    if (!s.adhesive) return s.hertz_a * w;
    const double c = std::cbrt(w);
    return s.a0 * c * c;
}

// The twisting limit M_tc = c_t a mu |F_N + 2 F_C| at an evaluated state (a cube root: taken where
// asked, not at every evaluation).
double twist_limit(const Setup& s, const State& e) { return s.twist_factor * contact_radius(s, e.w) * e.Flim; }

struct Model {
    const Setup* S;
    Modes m;
    // the right-hand side reads position, velocity, spin and time; the works and path lengths
    // after them are quadratures (the integrator skips their stage values)
    static constexpr int kInputs = WS;

    // The constrained rigid-body dynamics: the accelerations and the reactions, in closed form.
    void evaluate(const Vec& y, State& e) const {
        const Setup& s = *S;
        const Vector3d x = y.segment<3>(P), v = y.segment<3>(V), Om = y.segment<3>(W);
        // (projections on n taken on c = rho n and scaled by 1/rho, as in the full model: they do
        // not wait for rho's square root and reciprocal)
        Vector3d c;
        double inv_rho = 1.0;
        if (s.kind == TargetKind::flat) {
            c = s.dir;
            e.n = s.dir, e.ndot.setZero();
        } else {
            c = x;
            Vector3d vt = v;
            if (s.kind == TargetKind::fiber) c -= c.dot(s.dir) * s.dir, vt -= vt.dot(s.dir) * s.dir;
            inv_rho = 1.0 / c.norm();
            e.n = c * inv_rho;
            e.ndot = (vt - (vt.dot(c) * (inv_rho * inv_rho)) * c) * inv_rho;
        }
        const Vector3d& n = e.n;
        const double inv_rho2 = inv_rho * inv_rho;
        e.vs = v - (v.dot(c) * inv_rho2) * c - inv_rho * Om.cross(c);  // r_p = 1
        e.Om_t = Om.dot(c) * inv_rho;
        e.Om_r = Om - e.Om_t * n;
        if (s.load) {
            if (!affine.evaluate(*s.load, s.load_units, x, v, Om, e.ext)) {
                const Load l = s.load->at(s.t0 + y[T] * s.tr, s.origin + s.rp * x, v * (s.rp / s.tr), Om / s.tr);
                e.ext.force = l.force / s.Fr, e.ext.torque = l.torque / (s.Fr * s.rp);
            }
        } else {
            e.ext = Load{};
        }
        // Slip directions: along the relative motion, continued smoothly through its stop
        // (sign against the segment's initial direction) so that a step may cross the stop and
        // the stop is located as an event rather than crept up to.
        auto along = [](const Vector3d& rel, const Vector3d& d) {
            if (rel.squaredNorm() == 0.0) return d;
            return Vector3d((rel.dot(d) >= 0.0 ? 1.0 : -1.0) * rel.normalized());
        };
        const Vector3d& wdir = e.slide_dir = along(e.vs, m.slide_dir);
        const Vector3d& rdir = e.roll_dir = along(e.Om_r, m.roll_dir);

        // Reactions (m = r_p = 1): a = F_e + F_N n + F_s,  I alpha = T_e - n x F_s + M_r + M_t n,
        // with F_s, M_r tangential. The constraints: the centre stays on its surface,
        // a . n = -v . ndot; a stuck slide keeps the contact point's tangential velocity zero,
        // (a - alpha x n)_t = (Omega x ndot)_t; a stuck roll keeps Omega_r's, alpha_t = Omega_t ndot;
        // a stuck twist Omega_t's, alpha . n = -Omega . ndot. The normal constraint decouples (no
        // tangential reaction has a normal part), so F_N, and with it every slip limit, is explicit;
        // the stuck reactions then follow in closed form (no solve, no iteration).
        const double FN = e.FN = -v.dot(e.ndot) - e.ext.force.dot(c) * inv_rho;
        const double w = e.w = contact_w(s, FN);
        e.Flim = s.mu * std::abs(FN + 2.0 * s.FC);
        // Dominik & Tielens rolling limit 4 F_C (a/a0)^(3/2) theta_c R
        e.Mrc = s.adhesive ? 4.0 * s.FC * w * s.theta_c * s.R : 0.0;
        e.Fs.setZero(), e.Mr.setZero(), e.Mt = 0.0;
        // the slipping resistances at their limits; Coulomb, Marshall (2009) eq. 43: F_s = -mu |F_N + 2 F_C| w
        if (m.slide == Res::slipping) e.Fs = -e.Flim * wdir;
        if (m.roll == Res::slipping) e.Mr = -e.Mrc * rdir;
        if (m.twist == Res::slipping) e.Mt = -m.twist_sign * twist_limit(s, e);
        // the known force and torque (the load, F_N and the slipping resistances)
        const Vector3d F = e.ext.force + FN * n + e.Fs;
        const Vector3d M = e.ext.torque - n.cross(e.Fs) + e.Mr + e.Mt * n;
        auto tangential = [&n](const Vector3d& x) { return Vector3d(x - x.dot(n) * n); };
        Vector3d Fs_stuck = Vector3d::Zero(), Mr_stuck = Vector3d::Zero();
        if (m.roll == Res::stuck) {
            const Vector3d alpha_t = e.Om_t * e.ndot;  // (ndot is tangential)
            if (m.slide == Res::stuck) Fs_stuck = tangential(Om.cross(e.ndot) - F) + alpha_t.cross(n);
            Mr_stuck = s.I * alpha_t - tangential(M) + n.cross(Fs_stuck);
        } else if (m.slide == Res::stuck) {
            // alpha_t = (M - n x F_s)_t / I, so F_s (1 + 1/I) = (Omega x ndot - F)_t + (M x n) / I
            Fs_stuck = (tangential(Om.cross(e.ndot) - F) + M.cross(n) / s.I) / (1.0 + 1.0 / s.I);
        }
        const double Mt_stuck = m.twist == Res::stuck ? -s.I * Om.dot(e.ndot) - M.dot(n) : 0.0;
        e.acc = F + Fs_stuck;
        e.alpha = (M - n.cross(Fs_stuck) + Mr_stuck + Mt_stuck * n) / s.I;
        if (m.slide == Res::stuck) e.Fs = Fs_stuck;
        if (m.roll == Res::stuck) e.Mr = Mr_stuck;
        if (m.twist == Res::stuck) e.Mt = Mt_stuck;
    }

    // The last right-hand side's evaluation: after an accepted dopri5 step that is the state at
    // the step's end (first-same-as-last), so the event checks need no evaluation of their own.
    mutable State last{};
    mutable ScaledAffineLoad affine{};  // the external load's affine form (Setup::load_units)
    void operator()(const Vec& y, Vec& f) const {
        State& e = last;
        evaluate(y, e);
        const Vector3d v = y.segment<3>(V), Om = y.segment<3>(W);
        f.segment<3>(P) = v;
        f.segment<3>(V) = e.acc;
        f.segment<3>(W) = e.alpha;
        f[T] = 1.0;
        f[WS] = -e.Fs.dot(e.vs);
        f[WR] = -e.Mr.dot(e.Om_r);
        f[WT] = -e.Mt * e.Om_t;
        f[WX] = e.ext.force.dot(v) + e.ext.torque.dot(Om);
        // Path lengths: along a slipping resistance's direction, which continues smoothly through
        // its stop (the stop is an event), so a step across the stop sees no kink of |v| (the
        // twist's |Omega_t| there had the step control creep up to every twisting stop).
        f[LS] = m.slide == Res::slipping ? e.vs.dot(e.slide_dir) : e.vs.norm();
        f[LR] = m.roll == Res::slipping ? e.Om_r.dot(e.roll_dir) : e.Om_r.norm();
        f[LT] = m.twist == Res::slipping ? m.twist_sign * e.Om_t : std::abs(e.Om_t);
    }
};

double kinetic(const Vec& y, const Setup& s) {
    return 0.5 * y.segment<3>(V).squaredNorm() + 0.5 * s.I * y.segment<3>(W).squaredNorm();
}

// A relative motion counts as stopped below this speed (normalised, r_p / t_r): where it would
// come to rest within kStopDistance (r_p for a slip, rad for a roll) at its present deceleration
// along itself, and always below kStopSpeedFloor. A fading 2-D slip or roll whose velocity misses
// zero turns its resistance round ever faster as it fades (the direction v/|v|): stopping it at
// that speed, a sub-picometre motion for micrometre particles, spares the step control a creep
// into that near-singularity (default run: right-hand sides per post-stick run 435 -> 286).
// Stopped motion is projected to zero and its kinetic energy booked (projection loss).
constexpr double kStopDistance = 1e-6, kStopSpeedFloor = 1e-6;
double stop_speed(double rate) {  // rate: d speed / dt (< 0: decelerating)
    return std::max(kStopSpeedFloor, std::sqrt(2.0 * kStopDistance * std::max(0.0, -rate)));
}
// d|v_s|/dt and d|Omega_r|/dt, without the turning of the normal (second order near a stop)
double slip_rate(const State& e) {
    const double v = e.vs.norm();
    return v > 0.0 ? e.vs.dot(e.acc - e.acc.dot(e.n) * e.n - e.alpha.cross(e.n)) / v : 0.0;
}
double roll_rate(const State& e) {
    const double w = e.Om_r.norm();
    return w > 0.0 ? e.Om_r.dot(e.alpha) / w : 0.0;
}
double slip_stop_speed(const State& e) { return stop_speed(slip_rate(e)); }
double roll_stop_speed(const State& e) { return stop_speed(roll_rate(e)); }

// Mode choice at a (re)start: a resistance whose relative motion has stopped is stuck unless
// its reaction would exceed its limit (then it slips against the reaction); moving ones slip.
// Stuck relative velocities are set exactly to zero (a tiny impulse, booked as projection loss).
void choose_modes(Model& model, Vec& y, const ContactSetup& c, double& projection_loss) {
    const Setup& s = *model.S;
    State e;
    Modes& m = model.m;
    model.evaluate(y, e);
    const bool has_slide = c.sliding.has_value(), has_roll = c.rolling && s.adhesive, has_twist = c.twisting.has_value();
    // stopped: below twice the slow-slip event's threshold (that event lands on it)
    m.slide = !has_slide ? Res::off : e.vs.norm() <= 2.0 * slip_stop_speed(e) ? Res::stuck : Res::slipping;
    m.roll = !has_roll ? Res::off : e.Om_r.norm() <= 2.0 * roll_stop_speed(e) ? Res::stuck : Res::slipping;
    m.twist = !has_twist ? Res::off : std::abs(e.Om_t) <= 2.0 * kStopSpeedFloor ? Res::stuck : Res::slipping;
    if (m.slide == Res::slipping) m.slide_dir = e.vs.normalized();
    if (m.roll == Res::slipping) m.roll_dir = e.Om_r.normalized();
    if (m.twist == Res::slipping) m.twist_sign = e.Om_t > 0 ? 1.0 : -1.0;
    // relative motions that have stopped are set to zero below, also when their resistance
    // then slips (it starts from rest, so a fading slip is not re-entered at the stop speed)
    const bool stop_s = m.slide == Res::stuck, stop_r = m.roll == Res::stuck, stop_t = m.twist == Res::stuck;
    for (int iter = 0; iter < 8; ++iter) {
        model.evaluate(y, e);
        double worst = 1.0 + 1e-6;  // a reaction within 1e-6 of its limit is held (no stick-slip chatter at the threshold)
        int which = -1;
        auto check = [&](Res r, double value, double limit, int id) {
            if (r != Res::stuck) return;
            const double ratio = value / std::max(limit, 1e-300);
            if (ratio > worst) worst = ratio, which = id;
        };
        check(m.slide, e.Fs.norm(), e.Flim, 0);
        check(m.roll, e.Mr.norm(), e.Mrc, 1);
        check(m.twist, std::abs(e.Mt), twist_limit(*model.S, e), 2);
        if (which < 0) break;
        if (which == 0) m.slide = Res::slipping, m.slide_dir = -e.Fs.normalized();
        if (which == 1) m.roll = Res::slipping, m.roll_dir = -e.Mr.normalized();
        if (which == 2) m.twist = Res::slipping, m.twist_sign = e.Mt > 0 ? -1.0 : 1.0;
    }
    // project onto the stuck constraints
    const double ke0 = kinetic(y, s);
    model.evaluate(y, e);
    const Vector3d n = e.n;
    Vector3d v = y.segment<3>(V), Om = y.segment<3>(W);
    v -= v.dot(n) * n;
    if (stop_t) Om -= Om.dot(n) * n;
    if (stop_r) Om = Om.dot(n) * n;
    if (stop_s) {
        const Vector3d vs = v - Om.cross(n);
        if (stop_r) {
            v -= vs;  // no rolling and no slip: no tangential motion
        } else {
            const Vector3d J = -vs / (1.0 + 1.0 / s.I);  // impulse at the contact point
            v += J, Om += -n.cross(J) / s.I;
        }
    }
    y.segment<3>(V) = v, y.segment<3>(W) = Om;
    projection_loss += ke0 - kinetic(y, s);
}

}  // namespace

QuasiStaticEnd run_quasi_static(const ContactSetup& c, const TargetGeometry& target, const ParticleState& start,
                                double t0, const ExternalLoad* load, const ContactSolverSpec& sol, double max_time,
                                std::span<const TargetGeometry> blockers) {
    Setup s;
    s.kind = target.kind;
    s.dir = target.direction.normalized();
    s.adhesive = c.law == NormalModel::jkr;
    s.rp = c.particle_radius;
    const double m = c.mass;
    double Fr = c.pull_off_force;
    if (!s.adhesive) {
        Load l0 = load ? load->at(t0, start.position, start.velocity, start.spin) : Load{};
        Fr = std::max(l0.force.norm() + l0.torque.norm() / s.rp, 1e-300);
    }
    s.Fr = Fr;
    s.tr = std::sqrt(m * s.rp / Fr);
    s.t0 = t0;
    s.FC = c.pull_off_force / Fr;
    s.inv_FC = s.FC > 0.0 ? 1.0 / s.FC : 0.0;
    s.mu = c.sliding ? c.sliding->friction : 0.0;
    if (c.twisting && c.twisting->limit == TwistingLimit::hertz_pressure) s.twist_factor = 3.0 * std::numbers::pi / 16.0;
    if (c.rolling) s.theta_c = c.rolling->critical_angle;
    s.R = c.radius / s.rp;
    s.a0 = c.contact_radius_zero_load / s.rp;
    // Hertz: a^3 = 3 F R / (4 E*)
    s.hertz_a = std::cbrt(3.0 * Fr * c.radius / (4.0 * c.youngs_modulus)) / s.rp;
    s.I = c.moment_of_inertia / (m * s.rp * s.rp);
    s.load = load;
    s.origin = target.point;
    s.load_units = {s.origin, s.rp, s.rp / s.tr, 1.0 / s.tr, s.Fr, s.Fr * s.rp};

    const double vu = s.rp / s.tr;
    Vec y = Vec::Zero();
    y.segment<3>(P) = (start.position - target.point) / s.rp;
    y.segment<3>(V) = start.velocity / vu;
    y.segment<3>(W) = start.spin * s.tr;
    const double t_end = max_time / s.tr;
    const double v_eps = kStopSpeedFloor;  // at rest: every relative motion below this (r_p / t_r)

    QuasiStaticEnd out;
    Model model{&s, {}};
    choose_modes(model, y, c, out.projection_loss);
    // an approximation at the nanometre scale: integrated at the post-stick tolerance
    const double rtol = std::max(sol.rtol, sol.post_stick_rtol);
    // Predictive step control: a slip or roll fading to its stop grows its error from step to
    // step, and the elementary controller's proposals were rejected every second step (35 % of
    // the attempts on the default run).
    numerics::Dopri5Settings set{rtol, std::max(sol.atol, 1e-2 * rtol), sol.max_steps, 1e-3, true};
    numerics::Dopri5<N, Model> ode(model, set);
    // with bodies to run into, a step moves the particle at most 0.05 r_p, so no blocker is
    // crossed within one step unseen (the speed is re-read at every restart)
    // A decelerating slip or roll: a step ends where the motion, decelerating as now, has fallen
    // to half its stop speed, so the stop is found by its event in the next step rather than
    // stepped across (the resistance's direction turns round near a stop that misses zero,
    // and steps across it were rejected again and again).
    auto cap_step = [&](const Vec& yy, const State* e) {
        double cap = std::numeric_limits<double>::infinity();
        if (!blockers.empty()) {
            const double speed = std::max(yy.segment<3>(V).norm(), yy.segment<3>(W).norm());
            if (speed > 0.0) cap = 0.05 / speed;
        }
        auto until_stop = [&](double speed, double rate, double stop) {
            if (rate < 0.0 && speed > stop) cap = std::min(cap, (speed - 0.5 * stop) / -rate);
        };
        if (e && ode.rhs().m.slide == Res::slipping) until_stop(e->vs.norm(), slip_rate(*e), slip_stop_speed(*e));
        if (e && ode.rhs().m.roll == Res::slipping) until_stop(e->Om_r.norm(), roll_rate(*e), roll_stop_speed(*e));
        ode.set_max_step(std::isfinite(cap) ? cap : 0.0);
    };
    cap_step(y, nullptr);
    ode.init(0.0, y);

    auto at_rest = [&](const Vec& yy, const State& e) {  // (e: the model evaluated at yy)
        const double v = yy.segment<3>(V).norm(), w = e.Om_r.norm();
        const double wt = c.twisting ? std::abs(e.Om_t) : 0.0;
        return v <= v_eps && w <= v_eps && wt <= v_eps && e.acc.norm() <= 1e-9 * (1.0 + s.FC) &&
               (e.alpha - e.alpha.dot(e.n) * e.n).norm() <= 1e-9 * (1.0 + s.FC);
    };
    auto finish = [&](QuasiStaticEnd::Kind kind, const Vec& yy, const State& e) {
        out.kind = kind;
        out.state.position = target.point + s.rp * yy.segment<3>(P);
        if (!blockers.empty()) out.max_excursion = std::max(out.max_excursion, (out.state.position - start.position).norm());
        out.state.velocity = yy.segment<3>(V) * vu;
        out.state.spin = yy.segment<3>(W) / s.tr;
        out.time = yy[T] * s.tr;
        out.normal_force = e.FN * Fr;
        const double Eu = m * vu * vu;
        out.sliding = yy[WS] * Eu, out.rolling = yy[WR] * Eu, out.twisting = yy[WT] * Eu;
        out.external_work = yy[WX] * Eu;
        out.projection_loss *= Eu;
        out.slip_distance = yy[LS] * s.rp, out.roll_angle = yy[LR], out.twist_angle = yy[LT];
        const numerics::Dopri5Stats& st = ode.stats();
        out.steps = st.steps, out.rhs_evals = st.rhs_evals;
        return out;
    };
    State e0, e1;
    ode.rhs().evaluate(ode.y(), e0);
    auto normal_margin = [&](const State& e) { return s.adhesive ? e.FN + s.FC : e.FN; };
    if (normal_margin(e0) < 0.0) return finish(QuasiStaticEnd::Kind::detached, ode.y(), e0);
    if (at_rest(ode.y(), e0)) return finish(QuasiStaticEnd::Kind::rest, ode.y(), e0);
    std::vector<double> gaps_at_end(blockers.size());  // the blockers' gaps at the last step's end
    bool gaps_at_end_valid = false;
    for (;;) {
        const numerics::StepStatus st = ode.step();
        if (st != numerics::StepStatus::ok)
            throw NumericalError(fmt::format(
                "quasi-static post-stick integrator (dopri5) failed: {} at t = {:.6g} s; centre ({:.6g}, {:.6g}, "
                "{:.6g}) m, velocity ({:.6g}, {:.6g}, {:.6g}) m/s",
                numerics::why_step_failed(st, "solver.contact.max_steps"),
                ode.y()[T] * s.tr, target.point.x() + s.rp * ode.y()[P], target.point.y() + s.rp * ode.y()[P + 1],
                target.point.z() + s.rp * ode.y()[P + 2], ode.y()[V] * vu, ode.y()[V + 1] * vu, ode.y()[V + 2] * vu));
        Model& mdl = ode.rhs();
        e1 = mdl.last;  // evaluated at ode.y() by the step
        // events of this step; the earliest wins
        enum class Ev { none, limit, stop, detach, time, block } ev = Ev::none;
        double s_ev = ode.s();
        Vec y_ev = ode.y();
        auto consider = [&](Ev kind, const auto& loc) {
            if (ev == Ev::none || loc.s < s_ev) ev = kind, s_ev = loc.s, y_ev = loc.y;
        };
        // (each trial state's evaluation is the trial step's last stage, kept in mdl.last: see
        // Dopri5::locate_fn; evaluated again, it cost 1 of the 7 evaluations of every iteration)
        auto located = [&](auto g) { return ode.locate_fn([&, g](const Vec&) { return g(mdl.last); }, g(e0), g(e1)); };
        const Modes& m = mdl.m;
        auto g_norm = normal_margin;
        if (g_norm(e0) >= 0 && g_norm(e1) < 0) consider(Ev::detach, located(g_norm));
        if (m.slide == Res::stuck) {
            auto g = [](const State& ee) { return ee.Flim - ee.Fs.norm(); };
            if (g(e0) >= 0 && g(e1) < 0) consider(Ev::limit, located(g));
        } else if (m.slide == Res::slipping) {
            const Vector3d d = m.slide_dir;
            auto g = [d](const State& ee) { return ee.vs.dot(d); };
            if (g(e0) > 0 && g(e1) <= 0) consider(Ev::stop, located(g));
            // a slip whose direction turns as it fades may never cross zero along d: it counts
            // as stopped once below the stop speed (the modes are then chosen afresh)
            auto slow = [](const State& ee) { return ee.vs.norm() - slip_stop_speed(ee); };
            if (slow(e0) > 0 && slow(e1) <= 0) consider(Ev::stop, located(slow));
        }
        if (m.roll == Res::stuck) {
            auto g = [](const State& ee) { return ee.Mrc - ee.Mr.norm(); };
            if (g(e0) >= 0 && g(e1) < 0) consider(Ev::limit, located(g));
        } else if (m.roll == Res::slipping) {
            const Vector3d d = m.roll_dir;
            auto g = [d](const State& ee) { return ee.Om_r.dot(d); };
            if (g(e0) > 0 && g(e1) <= 0) consider(Ev::stop, located(g));
            auto slow = [](const State& ee) { return ee.Om_r.norm() - roll_stop_speed(ee); };
            if (slow(e0) > 0 && slow(e1) <= 0) consider(Ev::stop, located(slow));
        }
        if (m.twist == Res::stuck) {
            auto g = [&s](const State& ee) { return twist_limit(s, ee) - std::abs(ee.Mt); };
            if (g(e0) >= 0 && g(e1) < 0) consider(Ev::limit, located(g));
        } else if (m.twist == Res::slipping) {
            const double sg = m.twist_sign;
            auto g = [sg](const State& ee) { return sg * ee.Om_t; };
            if (g(e0) > 0 && g(e1) <= 0) consider(Ev::stop, located(g));
        }
        if (ode.y()[T] >= t_end) consider(Ev::time, ode.locate(T, t_end));
        // touching another body: the particle comes to rest against both
        // (the gaps at the step's start: the last step's end ones, unless a restart came between)
        if (!blockers.empty()) {
            auto excursion = [&](const Vec& yy) { return (target.point + s.rp * yy.segment<3>(P) - start.position).norm(); };
            if (!gaps_at_end_valid) out.max_excursion = std::max(out.max_excursion, excursion(ode.y_prev()));
            out.max_excursion = std::max(out.max_excursion, excursion(ode.y()));
        }
        for (std::size_t i = 0; i < blockers.size(); ++i) {
            const TargetGeometry& b = blockers[i];
            auto gap = [&](const Vec& yy) { return height_above(b, target.point + s.rp * yy.segment<3>(P)) / s.rp - 1.0; };
            const double g0 = gaps_at_end_valid ? gaps_at_end[i] : gap(ode.y_prev()), g1 = gap(ode.y());
            gaps_at_end[i] = g1;
            if (g0 > 0.0 && g1 <= 0.0)
                consider(Ev::block, ode.locate_fn([&](const Vec& yy, const Vec&) { return gap(yy); }));
            else if (g0 <= 0.0 && g1 < g0)  // touching it already (landed against two bodies): moving in stops at once
                consider(Ev::block, numerics::Dopri5<N, Model>::Located{ode.s_prev(), ode.y_prev(), ode.y_prev()});
        }
        gaps_at_end_valid = true;
        if (ev == Ev::none) {
            e0 = e1;
            cap_step(ode.y(), &e1);
            continue;
        }
        State e;
        mdl.evaluate(y_ev, e);
        if (ev == Ev::detach) return finish(QuasiStaticEnd::Kind::detached, y_ev, e);
        if (ev == Ev::time) return finish(QuasiStaticEnd::Kind::time_limit, y_ev, e);
        if (ev == Ev::block) {
            Vec y_stop = y_ev;  // stopped by the second contact: its kinetic energy is left out
            out.projection_loss += kinetic(y_stop, s);
            y_stop.segment<3>(V).setZero(), y_stop.segment<3>(W).setZero();
            return finish(QuasiStaticEnd::Kind::blocked, y_stop, e);
        }
        ++out.events;
        if (out.events > 100000)
            throw NumericalError("quasi-static post-stick model: more than 100000 stick-slip events (chattering)");
        Vec y2 = y_ev;
        // a stuck limit reached: let choose_modes see the excess by nudging past the limit is
        // not needed; slipping resistances whose motion stopped are re-examined
        if (ev == Ev::limit) {
            // slip against the reaction that reached its limit
            if (m.slide == Res::stuck && e.Fs.norm() >= e.Flim * (1 - 1e-9))
                mdl.m.slide = Res::slipping, mdl.m.slide_dir = -e.Fs.normalized();
            else if (m.roll == Res::stuck && e.Mr.norm() >= e.Mrc * (1 - 1e-9))
                mdl.m.roll = Res::slipping, mdl.m.roll_dir = -e.Mr.normalized();
            else if (m.twist == Res::stuck)
                mdl.m.twist = Res::slipping, mdl.m.twist_sign = e.Mt > 0 ? -1.0 : 1.0;
        } else {
            choose_modes(mdl, y2, c, out.projection_loss);
        }
        ode.restart(s_ev, y2, ode.next_step());
        gaps_at_end_valid = false;
        e0 = mdl.last;  // (the restart evaluated the model at y2)
        cap_step(ode.y(), &e0);
        if (at_rest(ode.y(), e0)) return finish(QuasiStaticEnd::Kind::rest, ode.y(), e0);
    }
}

}  // namespace fiberstick::impact
