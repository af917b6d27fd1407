#include "flight/trajectory.hpp"

#include "core/errors.hpp"
#include "numerics/dop853.hpp"
#include "numerics/root_bracket.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

namespace fiberstick::flight {

namespace {
// a_f beyond the bodies' reach where the approach integrator hands over to CVODE
constexpr double kApproachMargin = 0.1;
}  // namespace

const char* to_string(FlightEnd e) {
    switch (e) {
        case FlightEnd::fiber_contact: return "fiber_contact";
        case FlightEnd::deposit_contact: return "deposit_contact";
        case FlightEnd::outlet: return "outlet";
        case FlightEnd::time_limit: return "time_limit";
    }
    return "?";
}

ParticleInFlow particle_in_flow(const Scene& s, const FlowField& flow) {
    if (!s.flow || !s.fiber) throw InputError(fmt::format("{}: a flight needs the [fiber] and [flow] tables", s.source));
    const FlowSpec& f = *s.flow;
    ParticleInFlow p;
    const double d = s.particle.diameter, rho = s.particle.density;
    p.radius = 0.5 * d;
    p.mass = rho * std::numbers::pi * d * d * d / 6.0;
    // Cunningham slip correction, Davies (1945) constants (flow.md section 3)
    const double kn = 2.0 * f.mean_free_path / d;
    p.cunningham = 1.0 + kn * (1.257 + 0.400 * std::exp(-1.10 / kn));
    p.relaxation_time = rho * d * d * p.cunningham / (18.0 * f.viscosity);
    const double a = flow.fiber_radius(), U = flow.velocity();
    p.stokes_radius = p.relaxation_time * U / a;
    p.stokes_diameter = 0.5 * p.stokes_radius;
    p.interception = d / (2.0 * a);
    p.reynolds = f.gas_density * U * 2.0 * a / f.viscosity;
    p.particle_reynolds_per_speed = f.gas_density * d * U / f.viscosity;
    p.schiller_naumann = f.drag == DragLaw::schiller_naumann;
    if (f.gravity) p.gravity_hat = Eigen::Vector3d((*f.gravity)[0], (*f.gravity)[1], (*f.gravity)[2]) * a / (U * U);
    return p;
}

FlightState inlet_state(const FlowField& flow, double psi, double z) {
    FlightState s;
    const Eigen::Vector2d x = flow.inlet_point(psi);
    const Eigen::Vector2d u = flow.sample(x).velocity;
    s.position = Eigen::Vector3d(x.x(), x.y(), z);
    s.velocity = Eigen::Vector3d(u.x(), u.y(), 0.0);
    return s;
}

namespace {

// Normalised polar state (s, phi, u_r, w[, Z, VZ]) about the fiber axis: s = rho - 1 is the gap
// to the fiber surface in fiber radii, phi the angle from the upstream symmetry line
// (X = -rho cos phi, Y = rho sin phi), u_r = d rho/dT, w = d phi/dT. The gap keeps its full
// relative precision however close the particle comes (a Cartesian state loses it below
// 1e-16 a_f), and phi = 0 holds the symmetry line exactly.
struct FlightSystem final : sundials::OdeSystem {
    const FlowField* flow = nullptr;
    ParticleInFlow p;
    std::size_t n = 4;
    double a = 1.0, U = 1.0;  // fiber radius, U0
    double inv_U = 1.0;       // 1 / U0 (a product per sample instead of a division)
    double R = 0.0;           // contact at s = R
    bool cell = true;
    double s_exit = 0.0, x_exit = 0.0, y_exit2 = 0.0;
    // Obstacles: every deposited sphere within the query reach of the last query point, as
    // normalised centres and squared contact distances (R + r_i)^2. One root function watches
    // them all (their smallest squared clearance); closest approaches and the query's range are
    // checked at the steps' ends (TrajectoryIntegrator::fly).
    bool obstacles = false;
    Eigen::Vector3d query_point = Eigen::Vector3d::Zero();
    std::vector<Eigen::Vector3d> centre;
    std::vector<double> reach2;
    // g0: contact with the fiber; then the exits; then the obstacles' contact
    std::size_t base_roots() const { return cell ? 2 : 3; }
    std::size_t obstacle_root() const { return base_roots(); }

    std::size_t size() const override { return n; }

    // Drag factor f(Re_p) and, when asked, its gradient with respect to the slip w (polar components).
    double drag_factor(const Eigen::Vector3d& w, Eigen::Vector3d* dfdw = nullptr) const {
        if (!p.schiller_naumann) {
            if (dfdw) dfdw->setZero();
            return 1.0;
        }
        const double speed = w.norm(), re = p.particle_reynolds_per_speed * speed;
        if (dfdw) {  // d/dw of 0.15 Re^0.687
            dfdw->setZero();
            if (speed > 0) *dfdw = w * (0.15 * 0.687 * std::pow(re, -0.313) * p.particle_reynolds_per_speed / speed);
        }
        return 1.0 + 0.15 * std::pow(re, 0.687);  // Schiller & Naumann (1933)
    }
    // slip (fluid minus particle velocity) in the polar basis (e_r, e_phi, e_z), normalised
    Eigen::Vector3d slip(const double* y, const PolarFlowSample& u) const {
        return Eigen::Vector3d(u.ur * inv_U - y[2], u.uphi * inv_U - (1.0 + y[0]) * y[3], n == 6 ? -y[5] : 0.0);
    }
    void rhs(double, const double* y, double* f) override {
        const PolarFlowSample u = flow->velocity_polar(y[0], y[1]);
        const double rho = 1.0 + y[0], c = u.cos_phi, sn = u.sin_phi;
        const double inv_rho = 1.0 / rho;  // (known early: a division at the chain's end cost its latency)
        const Eigen::Vector3d w = slip(y, u);
        const double k = drag_factor(w) / p.stokes_radius;
        const double Gr = -p.gravity_hat.x() * c + p.gravity_hat.y() * sn;  // G . e_r
        const double Gp = p.gravity_hat.x() * sn + p.gravity_hat.y() * c;   // G . e_phi
        f[0] = y[2];
        f[1] = y[3];
        f[2] = rho * y[3] * y[3] + k * w[0] + Gr;
        f[3] = (k * w[1] + Gp - 2.0 * y[2] * y[3]) * inv_rho;
        if (n == 6) {
            f[4] = y[5];
            f[5] = k * w[2] + p.gravity_hat.z();
        }
    }
    // Analytic Jacobian (chain rule through the flow's polar derivatives; CVODE BDF uses it).
    bool has_jacobian() const override { return true; }
    void jacobian(double, const double* y, const double*, double* J) override {
        const PolarFlowSample u = flow->sample_polar(y[0], y[1]);
        const double rho = 1.0 + y[0], c = u.cos_phi, sn = u.sin_phi;
        const Eigen::Vector3d w = slip(y, u);
        Eigen::Vector3d dfdw;
        const double fd = drag_factor(w, &dfdw);
        // d(f w / St)/dw
        const Eigen::Matrix3d M = (fd * Eigen::Matrix3d::Identity() + w * dfdw.transpose()) / p.stokes_radius;
        // dw/dq for q = (s, phi, u_r, w_ang, z, vz)
        Eigen::Matrix<double, 3, 6> dw = Eigen::Matrix<double, 3, 6>::Zero();
        dw(0, 0) = u.dur_ds / U, dw(0, 1) = u.dur_dphi / U, dw(0, 2) = -1.0;
        dw(1, 0) = u.duphi_ds / U - y[3], dw(1, 1) = u.duphi_dphi / U, dw(1, 3) = -rho;
        dw(2, 5) = -1.0;
        Eigen::Matrix<double, 3, 6> dA = M * dw;  // d(drag acceleration)/dq
        const double Gr = -p.gravity_hat.x() * c + p.gravity_hat.y() * sn, Gp = p.gravity_hat.x() * sn + p.gravity_hat.y() * c;
        dA(0, 1) += Gp;   // d(G.e_r)/dphi = G.e_phi
        dA(1, 1) -= Gr;   // d(G.e_phi)/dphi = -G.e_r
        const double Aphi = fd * w[1] / p.stokes_radius + Gp;
        const std::size_t N = n;
        auto Jat = [&](std::size_t i, std::size_t j) -> double& { return J[i + j * N]; };
        Jat(0, 2) = 1.0;
        Jat(1, 3) = 1.0;
        for (std::size_t j = 0; j < N; ++j) {
            Jat(2, j) = dA(0, j);
            Jat(3, j) = dA(1, j) / rho;
            if (N == 6) Jat(5, j) = dA(2, j);
        }
        Jat(2, 0) += y[3] * y[3];
        Jat(2, 3) += 2.0 * rho * y[3];
        Jat(3, 0) -= (Aphi - 2.0 * y[2] * y[3]) / (rho * rho);
        Jat(3, 2) -= 2.0 * y[3] / rho;
        Jat(3, 3) -= 2.0 * y[2] / rho;
        if (N == 6) Jat(4, 5) = 1.0;
    }
    // Error weights: relative on the gap and on the radial velocity measured against the gap
    // (u_r ~ s / time near the wall), so a gap that shrinks toward zero keeps its relative accuracy
    // and can never cross zero by integration error alone.
    double rtol = 1e-8, atol = 1e-10;
    void error_weights(const double* y, double* w) override {
        // floor: for R > 0 nothing below 1e-3 R matters for the contact; point particles (R = 0)
        // keep relative accuracy all the way (the analytic fields' polar samples allow it)
        const double gap = std::max(std::abs(y[0]), R > 0.0 ? 1e-3 * R : 1e-250);
        w[0] = 1.0 / (rtol * gap);
        w[1] = 1.0 / (rtol * std::abs(y[1]) + atol);
        w[2] = 1.0 / (rtol * (std::abs(y[2]) + std::min(gap, 1.0)));
        w[3] = 1.0 / (rtol * std::abs(y[3]) + atol);
        for (std::size_t i = 4; i < n; ++i) w[i] = 1.0 / (rtol * std::abs(y[i]) + atol);
    }
    std::size_t root_count() const override { return base_roots() + (obstacles ? 1 : 0); }
    Eigen::Vector3d position(const double* y) const {
        const double rho = 1.0 + y[0];
        return Eigen::Vector3d(-rho * std::cos(y[1]), rho * std::sin(y[1]), n == 6 ? y[4] : 0.0);
    }
    // Position and velocity (one sine and cosine).
    struct Cartesian {
        Eigen::Vector3d X, V;
    };
    Cartesian cartesian(const double* y) const {
        const double rho = 1.0 + y[0], c = std::cos(y[1]), sn = std::sin(y[1]);
        return {Eigen::Vector3d(-rho * c, rho * sn, n == 6 ? y[4] : 0.0),
                Eigen::Vector3d(-y[2] * c + rho * y[3] * sn, y[2] * sn + rho * y[3] * c, n == 6 ? y[5] : 0.0)};
    }
    // Smallest |X - c_i|^2 - (R + r_i)^2 over the watched spheres, capped at
    // kObstacleClearanceCap (a_f^2): negative inside a contact distance; continuous as the
    // nearest sphere changes. (The cap keeps spheres that pass far from the particle out of the
    // function's values, so that a history's dependence on the deposit is where it came close.)
    double obstacle_clearance(const Eigen::Vector3d& X, std::size_t* nearest = nullptr) const {
        double g = kObstacleClearanceCap;
        for (std::size_t i = 0; i < centre.size(); ++i) {
            const double gi = (X - centre[i]).squaredNorm() - reach2[i];
            if (gi < g) {
                g = gi;
                if (nearest) *nearest = i;
            }
        }
        return g;
    }
    void roots(double, const double* y, double* g) override {
        g[0] = y[0] - R;
        if (cell) {
            g[1] = y[0] - s_exit;
        } else {
            const double rho = 1.0 + y[0];
            g[1] = -rho * std::cos(y[1]) - x_exit;
            const double Y = rho * std::sin(y[1]);
            g[2] = Y * Y - y_exit2;
        }
        if (obstacles) g[obstacle_root()] = obstacle_clearance(position(y));
    }
};

// The flight's right-hand side for the explicit approach integrator (six components; a 2-D
// flight's last two stay zero).
using ApproachState = Eigen::Matrix<double, 6, 1>;
struct ApproachRhs {
    FlightSystem* sys;
    void operator()(const ApproachState& y, ApproachState& f) const {
        f.setZero();
        sys->rhs(0.0, y.data(), f.data());
    }
};

// CVODE's root tolerance in t: 100 u (|t| + |h|) over the step [ta, tb].
double root_time_tolerance(double ta, double tb) {
    return 100.0 * std::numeric_limits<double>::epsilon() * (std::abs(tb) + (tb - ta));
}

// Regula falsi (numerics::RootBracket) on [ta, tb], where f(t) changes sign from fa to fb, down to a bracket of
// width tol: the bracket's end on fb's side (an exact zero counts on that side).
template <class F>
double far_side_of_sign_change(double ta, double tb, double fa, double fb, double tol, F&& f) {
    numerics::RootBracket b{ta, tb, fa, fb};
    while (b.hi - b.lo > tol) {
        const double tm = b.next();
        const double fm = f(tm);
        if ((fm < 0.0) == (fa < 0.0) && fm != 0.0) b.to_lo(tm, fm);
        else b.to_hi(tm, fm);
    }
    return b.hi;
}

// The integrator within the bodies' reach, where contacts are watched: CVODE with its root
// functions, or DOP853 (solver.flight.near) with the same root functions and directions checked
// at each step's end and located on its dense output by regula falsi (RootBracket), to CVODE's time
// tolerance 100 u (|t| + |h|); as CVODE, it returns the first time on the far side of the root.
// DOP853 starts at full order where CVODE restarts at order 1 with a short step after every
// rebound (about 15 steps before it reaches full order and step).
class NearIntegrator {
public:
    struct Step {
        sundials::Status status = sundials::Status::reached;
        std::array<int, 4> roots{};  // as sundials::Result::roots
        bool root_found() const { return status == sundials::Status::root_found; }
    };

    NearIntegrator(FlightSystem& sys, sundials::Cvode& cv, bool rk, std::int64_t max_steps)
        : sys_(sys), cv_(cv), rk_(rk), ode_(ApproachRhs{&sys}, numerics::Dopri5Settings{sys.rtol, sys.atol, max_steps, 0.0}) {}

    bool explicit_rk() const { return rk_; }
    // (Re)starts at (t, y); `step` is DOP853's first step (<= 0: estimated).
    void start(double t, std::span<const double> y, double step = 0.0) {
        if (!rk_) return cv_.reinit(t, y);
        ApproachState y0 = ApproachState::Zero();
        std::copy(y.begin(), y.end(), y0.data());
        set_weights(y0);
        ode_.restart(t, y0, step);
        sys_.roots(t, y0.data(), g_prev_.data());
        ++root_evals_;
        t_ = t, y_ = y0;
    }
    // One step towards t_stop (never past it): ends at a root, at t_stop, or after one step.
    Step step(double t_stop) {
        if (!rk_) {
            const sundials::Result res = cv_.step(1e300);
            Step out;
            out.status = res.status;
            if (res.root_found()) std::copy(res.roots.begin(), res.roots.end(), out.roots.begin());
            return out;
        }
        set_weights(y_);
        ode_.set_max_step(t_stop - ode_.s());
        const numerics::StepStatus st = ode_.step();
        if (st != numerics::StepStatus::ok)
            throw NumericalError(fmt::format(
                "flight: the explicit integrator (DOP853, solver.flight.near) failed ({}) at t = {:.6g} s; gap to the "
                "fiber {:.6g} m, angle from the upstream axis {:.6g} rad, radial speed {:.6g} m/s",
                numerics::why_step_failed(st, "solver.flight.max_steps"),
                ode_.s() * sys_.a / sys_.U, ode_.y()[0] * sys_.a, ode_.y()[1], ode_.y()[2] * sys_.U));
        const double ta = ode_.s_prev(), tb = ode_.s();
        std::array<double, 4> g{};
        sys_.roots(tb, ode_.y().data(), g.data());
        ++root_evals_;
        Step out;
        t_ = tb, y_ = ode_.y();
        // The earliest root with a sign change over [ta, t_end]; then the other roots at that
        // time: one that changed sign before it (a body entered and, at tb, left again: the fiber
        // behind a deposit) comes first, so search again up to there.
        double t_root = std::numeric_limits<double>::infinity(), t_end = tb;
        int which = -1;
        std::array<double, 4> g_end = g, g_root{};
        ApproachState y_root;
        const std::size_t nr = sys_.root_count();
        for (int pass = 0; pass < 8; ++pass) {
            int first = -1;
            double t_first = std::numeric_limits<double>::infinity();
            for (std::size_t i = 0; i < nr; ++i) {
                double tr;
                if (direction(i) < 0 && g_prev_[i] <= 0.0 && g_end[i] < 0.0) {
                    // Started at the contact distance moving out (a rebound) and ended inside:
                    // the whole excursion fitted in this first step (CVODE's short first step
                    // sees it; DOP853's need not). The contact is where it comes back.
                    tr = excursion_end(i, ta, t_end, g_end[i]);
                } else if (crossed(i, g_prev_[i], g_end[i])) {
                    tr = locate(i, ta, t_end, g_prev_[i], g_end[i]);
                } else {
                    continue;
                }
                if (tr < t_first) t_first = tr, first = int(i);
            }
            if (first < 0) break;
            t_root = t_first, which = first;
            ode_.dense_state(t_root, y_root);
            sys_.roots(t_root, y_root.data(), g_root.data());
            ++root_evals_;
            bool earlier = false;
            for (std::size_t j = 0; j < nr; ++j)
                earlier = earlier || (int(j) != which && !crossed(j, g_prev_[j], g_end[j]) && crossed(j, g_prev_[j], g_root[j]));
            if (!earlier) break;
            t_end = t_root, g_end = g_root;
        }
        g_prev_ = g;
        if (which >= 0) {
            out.status = sundials::Status::root_found;
            out.roots[std::size_t(which)] = direction(std::size_t(which));
            t_ = t_root, y_ = y_root;
        } else if (tb >= t_stop) {
            out.status = sundials::Status::stop_time_reached;
        }
        return out;
    }
    // DOP853: the end of the last internal step (its root functions were evaluated up to there,
    // also when it returned at a root inside it); CVODE: nullptr (its internal steps are not told).
    const ApproachState* evaluated_end() const { return rk_ ? &ode_.y() : nullptr; }
    double evaluated_end_time() const { return rk_ ? ode_.s() : t(); }
    double t() const { return rk_ ? t_ : cv_.t(); }
    std::span<const double> state() const {
        return rk_ ? std::span<const double>(y_.data(), sys_.n) : cv_.state();
    }
    // The state at t within the last step (CVODE's interpolant or DOP853's dense output).
    void interpolate(double t, double* out) {
        if (!rk_) return cv_.dky(t, 0, std::span<double>(out, sys_.n));
        ApproachState yy;
        ode_.dense_state(t, yy);
        std::copy(yy.data(), yy.data() + sys_.n, out);
    }
    double next_step() const { return rk_ ? ode_.next_step() : cv_.next_step(); }
    // The root functions changed at the step's end (a new obstacle query): their values there
    // start the next step's sign test (CVODE keeps the old ones: both positive, no contact).
    void roots_changed() {
        if (!rk_) return;
        sys_.roots(t_, y_.data(), g_prev_.data());
        ++root_evals_;
    }
    sundials::Stats stats() const {
        if (!rk_) return cv_.stats();
        sundials::Stats st;
        st.steps = long(ode_.stats().steps), st.rhs_evals = long(ode_.stats().rhs_evals), st.root_evals = root_evals_;
        return st;
    }

private:
    // CVODE's directions (Impl::setup_roots): the contacts downward, the exits upward
    int direction(std::size_t i) const {
        return i == 0 || (sys_.obstacles && i == sys_.obstacle_root()) ? -1 : +1;
    }
    bool crossed(std::size_t i, double from, double to) const {
        return direction(i) < 0 ? (from > 0.0 && to <= 0.0) : (from < 0.0 && to >= 0.0);
    }
    // Root function i at t within the last step, on the dense output.
    double root_at(std::size_t i, double t) {
        std::array<double, 4> g{};
        ApproachState yy;
        ode_.dense_state(t, yy);
        sys_.roots(t, yy.data(), g.data());
        ++root_evals_;
        return g[i];
    }
    double locate(std::size_t i, double ta, double tb, double fa, double fb) {
        return far_side_of_sign_change(ta, tb, fa, fb, root_time_tolerance(ta, tb), [&](double t) { return root_at(i, t); });
    }
    // Root i went from <= 0 at ta (the contact distance) to < 0 at tb through an excursion out:
    // golden-section search of the dense output for a point outside (g unimodal over one step),
    // then the crossing back from there. None found: the particle never got out, contact at ta.
    double excursion_end(std::size_t i, double ta, double tb, double fb) {
        auto value = [&](double t) { return root_at(i, t); };
        constexpr double kInv = 0.6180339887498949;  // (sqrt 5 - 1) / 2
        double lo = ta, hi = tb, x1 = hi - kInv * (hi - lo), x2 = lo + kInv * (hi - lo);
        double f1 = value(x1), f2 = value(x2);
        for (int k = 0; k < 80 && f1 <= 0.0 && f2 <= 0.0; ++k) {
            if (f1 > f2) hi = x2, x2 = x1, f2 = f1, x1 = hi - kInv * (hi - lo), f1 = value(x1);
            else lo = x1, x1 = x2, f1 = f2, x2 = lo + kInv * (hi - lo), f2 = value(x2);
        }
        if (f1 <= 0.0 && f2 <= 0.0) return ta;
        const double t_out = f2 > 0.0 ? x2 : x1;  // (the later one: the crossing back follows it)
        return locate(i, t_out, tb, f2 > 0.0 ? f2 : f1, fb);
    }
    // The flight's error weights (FlightSystem::error_weights) at the step's start, as CVODE's:
    // relative on the gap (floor 1e-3 R), the radial speed against the gap (at most a_f).
    void set_weights(const ApproachState& y) {
        const double floor = sys_.R > 0.0 ? 1e-3 * sys_.R : 1e-250;
        const double gap = std::max(std::abs(y[0]), floor);
        ApproachState scale = ApproachState::Ones();
        scale[0] = floor * sys_.rtol / sys_.atol;
        scale[2] = std::min(gap, 1.0) * sys_.rtol / sys_.atol;
        ode_.set_atol_scale(scale);
    }

    FlightSystem& sys_;
    sundials::Cvode& cv_;
    bool rk_;
    numerics::Dop853<6, ApproachRhs> ode_;
    std::array<double, 4> g_prev_{};
    double t_ = 0.0;
    ApproachState y_ = ApproachState::Zero();
    long root_evals_ = 0;
};

}  // namespace

struct TrajectoryIntegrator::Impl {
    FlightSystem sys;
    FlightSolverSpec sol;
    std::unique_ptr<sundials::Cvode> cv;
    sundials::Method method;
    const ObstacleIndex* index = nullptr;
    std::vector<SphereObstacle> watched;  // parallel to sys.centre
    std::vector<double> approach_rate;    // (X - c_i) . V of each watched sphere at the last step's end
    std::array<double, 6> y_work{};       // interpolated states (closest approaches)
    // x / a_f beyond which a particle moving downstream stays so (u_x >= 0 proven, no upstream
    // gravity); infinity: never
    double downstream_from = std::numeric_limits<double>::infinity();
    double behind_all_bodies(double& cached) const;
    bool approach_rk = true;  // fly the approach to the bodies' reach by DOP853
    bool near_rk = false;     // and within it too (solver.flight.near)
    // DOP853 from (t, y) until the gap falls to hand_over (true: t and y moved there, and
    // next_step holds the step it would take next) or the flight ends first (false: r holds its
    // end), out of the domain, behind every body or at t_stop.
    bool fly_approach(double& t, std::array<double, 6>& y, double& next_step, double hand_over, double t_stop,
                      FlightResult& r, const auto& to_state, const auto& left_behind);
    void clear_watched() {
        watched.clear(), approach_rate.clear();
        sys.centre.clear(), sys.reach2.clear();
    }
    void setup_roots() {
        std::array<int, 4> dirs{-1, +1, +1, 0};  // contact downward, exits upward
        dirs[sys.obstacle_root()] = -1;          // (the obstacles' contact, when watched)
        cv->set_root_directions(std::span<const int>(dirs.data(), sys.root_count()));
    }
};

void TrajectoryIntegrator::set_obstacles(const ObstacleIndex* index) {
    Impl& m = *impl_;
    m.index = index;
    FlightSystem& s = m.sys;
    const std::size_t n = (index || s.p.gravity_hat.z() != 0.0) ? 6 : 4;
    m.clear_watched();
    // same shape (state size, root functions): keep the integrator, whose creation costs far
    // more than a flight (set per particle by the deposition run)
    if (s.obstacles == (index != nullptr) && s.n == n) return;
    s.obstacles = index != nullptr;
    s.n = n;
    m.cv = std::make_unique<sundials::Cvode>(
        s, m.method, m.method == sundials::Method::bdf ? sundials::Iteration::newton : sundials::Iteration::fixed_point);
    m.cv->use_system_error_weights();
    m.cv->set_max_steps(-1);
    m.setup_roots();
    m.cv->set_no_inactive_root_warn();
    m.cv->set_fixed_step_bounds(0.0, m.sol.step_change_threshold);
}

TrajectoryIntegrator::TrajectoryIntegrator(const FlowField& flow, const ParticleInFlow& particle,
                                           const FlightSolverSpec& solver)
    : impl_(std::make_unique<Impl>()) {
    FlightSystem& s = impl_->sys;
    s.flow = &flow;
    s.p = particle;
    s.a = flow.fiber_radius();
    s.U = flow.velocity();
    s.inv_U = 1.0 / s.U;
    s.n = particle.gravity_hat.z() != 0.0 ? 6 : 4;
    s.R = particle.interception;
    s.cell = flow.is_cell();
    if (s.cell) {
        s.s_exit = flow.cell_radius() / s.a - 1.0;
    } else {
        s.x_exit = flow.x_extent() / s.a;
        s.y_exit2 = std::pow(flow.y_extent() / s.a, 2);
    }
    impl_->sol = solver;
    // Stiff when the particle relaxes much faster than the flow changes (St_a small).
    impl_->method = particle.stokes_radius < 0.05 ? sundials::Method::bdf : sundials::Method::adams;
    impl_->cv = std::make_unique<sundials::Cvode>(
        s, impl_->method, impl_->method == sundials::Method::bdf ? sundials::Iteration::newton : sundials::Iteration::fixed_point);
    s.rtol = solver.rtol, s.atol = solver.atol;
    impl_->cv->use_system_error_weights();
    impl_->cv->set_max_steps(-1);
    impl_->setup_roots();
    impl_->cv->set_no_inactive_root_warn();
    impl_->cv->set_fixed_step_bounds(0.0, solver.step_change_threshold);
    max_time = 1e4 * s.a / s.U;
    const double rho_min = 1.0 + std::max(s.R, 0.01);
    if (particle.gravity_hat.x() >= 0.0 && flow.streamwise_velocity_nonnegative(rho_min))
        impl_->downstream_from = rho_min;
    // (not for stiff flights, St_a < 0.05: an explicit method would crawl at its stability limit)
    impl_->approach_rk = solver.approach == FlightSolverSpec::Approach::dop853 && impl_->method == sundials::Method::adams;
    impl_->near_rk = solver.near == FlightSolverSpec::Near::dop853 && impl_->method == sundials::Method::adams;
}

TrajectoryIntegrator::~TrajectoryIntegrator() = default;

sundials::Method TrajectoryIntegrator::method() const { return impl_->method; }

const char* TrajectoryIntegrator::approach_method() const {
    return impl_->approach_rk ? "dop853" : "cvode";
}

const char* TrajectoryIntegrator::near_method() const { return impl_->near_rk ? "dop853" : "cvode"; }

// x / a_f beyond which no body can be touched (the fiber's and the deposit's downstream extent
// plus R); asked of the index once per flight, when first needed.
double TrajectoryIntegrator::Impl::behind_all_bodies(double& cached) const {
    if (std::isnan(cached)) cached = std::max(1.0, index ? index->downstream_extent() / sys.a : 1.0) + sys.R;
    return cached;
}

bool TrajectoryIntegrator::Impl::fly_approach(double& t, std::array<double, 6>& y, double& next_step, double hand_over,
                                              double t_stop, FlightResult& r, const auto& to_state,
                                              const auto& left_behind) {
    FlightSystem& s = sys;
    numerics::Dopri5Settings set{s.rtol, s.atol, sol.max_steps, 0.0};
    numerics::Dop853<6, ApproachRhs> rk(ApproachRhs{&s}, set);
    ApproachState scale = ApproachState::Ones();
    scale[0] = 0.0, scale[2] = s.rtol / s.atol;  // the flight's error weights, for a gap > R
    rk.set_atol_scale(scale);
    rk.init(t, Eigen::Map<const ApproachState>(y.data()));
    // out of the domain: the cell's circle, or an open field's box (as CVODE's exit roots)
    auto outside = [&](const ApproachState& yy) {
        if (s.cell) return yy[0] - s.s_exit;
        const double rho = 1.0 + yy[0], X = -rho * std::cos(yy[1]), Y = rho * std::sin(yy[1]);
        return std::max(X - s.x_exit, Y * Y - s.y_exit2);
    };
    auto end_at = [&](FlightEnd end, double te, const ApproachState& ye) {
        r.end = end;
        r.state = to_state(te, std::span<const double>(ye.data(), s.n));
        return false;
    };
    for (;;) {
        // Moving in, a step may reach at most 1.2 times the straight-line time to the hand-over:
        // uncapped, the last step overshot deep into the fiber's near field, where its stages met
        // the strongest gradients, and was rejected first in 86 % of the default run's approaches
        // (1.1 / 1.2 / 1.3 / 1.5 times: 7770 / 7585 / 7646 / 7801 step attempts against 8705).
        const double inward = -rk.y()[2];
        rk.set_max_step(inward > 0.0 ? 1.2 * (rk.y()[0] - hand_over) / inward : 0.0);
        const numerics::StepStatus st = rk.step();
        if (st != numerics::StepStatus::ok)
            throw NumericalError(fmt::format(
                "flight: the approach integrator (DOP853) failed ({}) at t = {:.6g} s; gap to the fiber {:.6g} m, "
                "angle from the upstream axis {:.6g} rad, radial speed {:.6g} m/s",
                numerics::why_step_failed(st, "solver.flight.max_steps"),
                rk.s() * s.a / s.U, rk.y()[0] * s.a, rk.y()[1], rk.y()[2] * s.U));
        ++r.approach_steps;
        const ApproachState& yb = rk.y();
        const double g_out = outside(yb), g_in = outside(rk.y_prev());
        if (g_out > 0.0 || (g_out == 0.0 && g_in < 0.0)) {
            if (g_in >= 0.0) return end_at(FlightEnd::outlet, rk.s_prev(), rk.y_prev());  // from the edge (the inlet) out
            const auto at = s.cell ? rk.locate(0, s.s_exit)
                                   : rk.locate_fn([&](const ApproachState& yy) { return outside(yy); });
            return end_at(FlightEnd::outlet, at.s, at.y);
        }
        if (yb[0] <= hand_over) {  // at the reach: CVODE from here
            const auto at = rk.locate(0, hand_over);
            next_step = rk.next_step();
            t = at.s;
            std::copy(at.y.data(), at.y.data() + 6, y.begin());
            return true;
        }
        if (downstream_from < 1.0 + yb[0]) {
            const FlightSystem::Cartesian q = s.cartesian(yb.data());
            if (left_behind(q.X, q.V)) {
                r.left_downstream = true;
                return end_at(FlightEnd::outlet, rk.s(), yb);
            }
        }
        if (rk.s() >= t_stop) return end_at(FlightEnd::time_limit, rk.s(), yb);
    }
}

FlightResult TrajectoryIntegrator::fly(const FlightState& start, std::vector<FlightState>* path) {
    FlightSystem& s = impl_->sys;
    sundials::Cvode& cv = *impl_->cv;
    const double a = s.a, U = s.U, T = a / U;
    auto to_state = [&](double t, std::span<const double> y) {
        const double rho = 1.0 + y[0], c = std::cos(y[1]), sn = std::sin(y[1]);
        const Eigen::Vector2d er(-c, sn), ep(sn, c);
        const Eigen::Vector2d x = rho * a * Eigen::Vector2d(-c, sn), v = U * (y[2] * er + rho * y[3] * ep);
        FlightState st;
        st.position = Eigen::Vector3d(x.x(), x.y(), s.n == 6 ? y[4] * a : start.position.z());
        st.velocity = Eigen::Vector3d(v.x(), v.y(), s.n == 6 ? y[5] * U : 0.0);
        st.time = t * T;
        return st;
    };
    const Eigen::Vector2d X0 = start.position.head<2>() / a, V0 = start.velocity.head<2>() / U;
    const double rho0 = X0.norm(), phi0 = std::atan2(X0.y(), -X0.x());
    const Eigen::Vector2d er0(-std::cos(phi0), std::sin(phi0)), ep0(std::sin(phi0), std::cos(phi0));
    std::array<double, 6> y0{rho0 - 1.0, phi0, V0.dot(er0), V0.dot(ep0) / rho0, start.position.z() / a,
                             start.velocity.z() / U};
    double t_prev = start.time / T;
    const double t_stop = t_prev + max_time / T;
    Impl& m = *impl_;
    FlightResult r;
    r.method = impl_->method;
    // Behind every body and moving downstream: drag relaxes V_x towards u_x >= 0 (and gravity
    // does not pull upstream), so V_x stays positive and x only grows; nothing is left to hit.
    double behind_all = std::numeric_limits<double>::quiet_NaN();
    auto left_behind = [&](const Eigen::Vector3d& X, const Eigen::Vector3d& V) {
        return !path && V.x() > 0.0 && X.x() > m.downstream_from && X.x() > m.behind_all_bodies(behind_all);
    };
    // Approach: beyond the reach of every body (the fiber's and the deposit's radial extent plus
    // R, and a margin for CVODE's start-up at order 1) nothing can be touched and no root needs
    // watching; DOP853 flies that part in a few long steps, then CVODE takes over. Its error
    // scale is the flight's (relative on the gap, the radial velocity against 1 there). Leaving
    // the domain first (a cell's circle, an open field's box) ends the flight there.
    // The near integrator's first step: the approach's next one where it handed over (the same
    // flight, smooth across the hand-over; its own error control checks it), else estimated.
    // (-20 % of the near steps of the default run: they ramped up from the estimate again.)
    double near_first_step = 0.0;
    if (!path && m.approach_rk && y0[0] > s.R + kApproachMargin) {
        const double extent = std::max(1.0, m.index ? m.index->radial_extent() / a : 1.0);
        const double hand_over = extent + s.R + kApproachMargin - 1.0;  // in the gap s
        if (y0[0] > hand_over && !m.fly_approach(t_prev, y0, near_first_step, hand_over, t_stop, r, to_state, left_behind))
            return r;
    }
    std::array<double, 6> y_prev = y0;
    NearIntegrator near(s, cv, !path && m.near_rk, m.sol.max_steps);
    if (!near.explicit_rk()) cv.set_max_step(0.0), cv.set_stop_time(t_stop);
    // the contact's outward normal and approach speed, at the normalised state y
    auto fiber_contact_at = [&](const double* y) {
        r.normal = Eigen::Vector3d(-std::cos(y[1]), std::sin(y[1]), 0.0);
        r.normal_speed = -y[2] * U;
    };
    auto deposit_contact_at = [&](const double* y, std::size_t i) {
        const FlightSystem::Cartesian q = s.cartesian(y);
        r.normal = (q.X - s.centre[i]).normalized();
        r.normal_speed = -U * q.V.dot(r.normal);
        r.obstacle = impl_->watched[i];
    };
    long steps = 0;
    int root_restarts = 0;
    // Obstacles: the index is asked for every sphere within `reach` of a query point Q. A sphere
    // it does not return has its surface farther than reach from Q, so the particle cannot touch
    // it while it stays within `safe_range` = reach - R of Q. All returned spheres are watched by
    // one root function (their smallest clearance). At each step's end the index is asked again
    // where the next step (its length from the step size CVODE will try next) could carry the
    // particle beyond 0.8 safe_range, with a reach that holds that step (at least 0.5 a_f + 4 R).
    // A step whose path may still have left the safe range (bounded by the triangle inequality
    // with its path length) is flown again from its start after a new query. The set changes
    // only at steps' ends, where the root function is positive before and after (no contact),
    // so CVODE's sign bookkeeping holds.
    const double base_reach = obstacle_query_reach(1.0, s.R);  // a_f
    double safe_range = base_reach - s.R;
    auto refresh = [&](const double* y, double next_path) {
        const auto [X, V] = s.cartesian(y);
        const double reach = std::max(base_reach, s.R + next_path / 0.8);
        safe_range = reach - s.R;
        m.clear_watched();
        m.index->near(X * a, reach * a, m.watched);
        // a fixed order whatever the index's (ties of the nearest sphere go to the lower id)
        std::sort(m.watched.begin(), m.watched.end(),
                  [](const SphereObstacle& p, const SphereObstacle& q) { return p.id < q.id; });
        for (const SphereObstacle& f : m.watched) {
            const Eigen::Vector3d c = f.center / a;
            const double d = s.R + f.radius / a;
            s.centre.push_back(c);
            s.reach2.push_back(d * d);
            m.approach_rate.push_back((X - c).dot(V));
        }
        s.query_point = X;
    };
    if (m.index) refresh(y0.data(), 0.0);
    near.start(t_prev, std::span<const double>(y0.data(), s.n), near_first_step);
    // Starting in contact and moving in (a rebound that leaves the particle touching another
    // body, e.g. in the crevice between two deposits): that contact comes at once. Its root
    // function starts at or below zero, so integrating on would let the particle into the body.
    {
        const auto [X, V] = s.cartesian(y0.data());
        std::size_t first = 0;
        double deepest = 0.0;
        bool inside = false;
        for (std::size_t i = 0; m.index && i < s.centre.size(); ++i) {
            const Eigen::Vector3d d = X - s.centre[i];
            const double g = d.squaredNorm() - s.reach2[i];
            if (g <= 0.0 && d.dot(V) < 0.0 && (!inside || g < deepest)) first = i, deepest = g, inside = true;
        }
        const bool on_fiber = y0[0] <= s.R && y0[2] < 0.0;
        if (inside || on_fiber) {
            r.state = start;
            r.grazing = false;
            r.end = on_fiber ? FlightEnd::fiber_contact : FlightEnd::deposit_contact;
            if (on_fiber) fiber_contact_at(y0.data());
            else deposit_contact_at(y0.data(), first);
            return r;
        }
    }
    // Upper bound of the path length of a step of length h with end velocities Va and Vb: its
    // largest end speed plus the change of velocity, with a tenth to spare.
    auto path_bound = [](const Eigen::Vector3d& Va, const Eigen::Vector3d& Vb, double h) {
        return 1.1 * h * (std::max(Va.norm(), Vb.norm()) + (Vb - Va).norm());
    };
    FlightSystem::Cartesian ca = s.cartesian(y_prev.data());  // at the step's start
    // The sign change of f inside [t_a, t_b] (f(t_a) = fa and f(t_b) = fb of opposite signs, or
    // fb = 0), located on CVODE's interpolant by regula falsi (RootBracket), as CVODE locates its roots:
    // to its time tolerance 100 u (|t| + |h|) for a contact, to 1e-7 of the interval for a closest
    // approach (its distance is stationary there). Returns the first time found on fb's side of
    // the change; the state there is left in y_work.
    auto sign_change = [&](double ta, double tb, double fa, double fb, auto f, bool contact) {
        const double tol = contact ? root_time_tolerance(ta, tb) : 1e-7 * (tb - ta);
        const double t = far_side_of_sign_change(ta, tb, fa, fb, tol, [&](double tm) {
            near.interpolate(tm, m.y_work.data());
            return f(m.y_work.data());
        });
        near.interpolate(t, m.y_work.data());
        return t;
    };
    for (;;) {
        if (steps >= impl_->sol.max_steps)
            throw NumericalError(fmt::format(
                "flight: more than solver.flight.max_steps = {} steps at t = {:.6g} s; gap to the fiber {:.6g} m, "
                "angle from the upstream axis {:.6g} rad, radial speed {:.6g} m/s",
                impl_->sol.max_steps, near.t() * T, near.state()[0] * a, near.state()[1], near.state()[2] * U));
        NearIntegrator::Step res;
        try {
            res = near.step(t_stop);
        } catch (const sundials::CvodeError& e) {
            // CVODE refuses to go on when a root function stays exactly zero just after a root it
            // returned ("root found at and very near t", CV_ILL_INPUT): e.g. an obstacle's
            // contact met at a tangent. A re-initialisation at the same state restarts the root
            // bookkeeping (roots zero at the start are inactive); twice at most.
            if (e.flag_name() != "CV_ILL_INPUT" || ++root_restarts > 2) throw;  // (CVODE only)
            const auto yy = cv.state();
            std::vector<double> here(yy.begin(), yy.end());
            cv.reinit(cv.t(), std::span<const double>(here.data(), here.size()));
            continue;
        }
        ++steps;
        const auto y = near.state();
        const double t = near.t(), h = t - t_prev;
        if (path) path->push_back(to_state(t, y));
        auto end_at = [&](FlightEnd end, double te, const double* ye) -> FlightResult& {
            r.end = end;
            r.state = to_state(te, std::span<const double>(ye, s.n));
            const sundials::Stats st = near.stats();
            r.steps = steps, r.rhs_evals = st.rhs_evals, r.root_evals = st.root_evals;
            if (end == FlightEnd::fiber_contact) fiber_contact_at(ye);
            return r;
        };
        auto finish = [&](FlightEnd end) -> FlightResult& { return end_at(end, t, y.data()); };
        if (res.status == sundials::Status::stop_time_reached) return finish(FlightEnd::time_limit);
        // a point particle creeping into the stagnation point: it would reach the wall only as
        // t -> infinity (below the critical Stokes number); the gap is down to ~1e-200 a_f
        if (s.R == 0.0 && y[0] > 0.0 && y[0] < 1e-200) return finish(FlightEnd::time_limit);

        const FlightSystem::Cartesian cb = s.cartesian(y.data());  // at the step's end
        const Eigen::Vector3d &Xa = ca.X, &Xb = cb.X, &Vb = cb.V;
        if (s.obstacles) {
            const double L = path_bound(ca.V, Vb, h);
            // for recorders: where this step compared the particle with the watched spheres (up to
            // the internal step's end, beyond the state returned when a root was found inside it)
            if (const ApproachState* ye = near.evaluated_end(); !ye) {
                m.index->step_flown(Xa * a, Xb * a, std::numeric_limits<double>::infinity());
            } else if (near.evaluated_end_time() == t) {
                m.index->step_flown(Xa * a, Xb * a, L * a);
            } else {
                const FlightSystem::Cartesian ce = s.cartesian(ye->data());
                m.index->step_flown(Xa * a, ce.X * a, path_bound(ca.V, ce.V, near.evaluated_end_time() - t_prev) * a);
            }
            // the range of the query: a step whose path may have left it is flown again
            if (0.5 * ((Xa - s.query_point).norm() + (Xb - s.query_point).norm() + L) > safe_range) {
                // the step may have passed a sphere nobody watched: fly it again from a new query
                refresh(y_prev.data(), L);
                near.start(t_prev, std::span<const double>(y_prev.data(), s.n), h);
                continue;
            }
        }
        // Closest approaches inside the step (before any contact it ended on). One below the
        // contact distance means the step crossed a surface twice, unseen by the root function at
        // its ends: the first crossing, between the step's start and the closest approach, is
        // then the contact, located on the same interpolant.
        {
            double t_hit = std::numeric_limits<double>::infinity();
            bool hit_fiber = false;
            std::size_t hit_sphere = 0;
            std::array<double, 6> y_hit{};
            const double L = s.obstacles || (y_prev[2] < 0.0 && y[2] >= 0.0) ? path_bound(ca.V, Vb, h) : 0.0;
            // the fiber: the radial speed turns outward; the path stays out of reach when the
            // mean of its end gaps less half its length exceeds the contact gap
            if (y_prev[2] < 0.0 && y[2] >= 0.0 && 0.5 * (y_prev[0] + y[0] - L) <= s.R) {
                const double tc = sign_change(t_prev, t, y_prev[2], y[2], [](const double* yy) { return yy[2]; }, false);
                if (m.y_work[0] < s.R) {
                    auto gap = [&](const double* yy) { return yy[0] - s.R; };
                    t_hit = sign_change(t_prev, tc, gap(y_prev.data()), gap(m.y_work.data()), gap, true);
                    hit_fiber = true, y_hit = m.y_work;
                }
            }
            if (s.obstacles) {
                for (std::size_t i = 0; i < s.centre.size(); ++i) {
                    const Eigen::Vector3d c = s.centre[i];
                    const double rate_b = (Xb - c).dot(Vb);
                    if (m.approach_rate[i] < 0.0 && rate_b >= 0.0 &&
                        0.5 * ((Xa - c).norm() + (Xb - c).norm() - L) <= std::sqrt(s.reach2[i])) {
                        const double tc = sign_change(t_prev, t, m.approach_rate[i], rate_b, [&](const double* yy) {
                            const FlightSystem::Cartesian q = s.cartesian(yy);
                            return (q.X - c).dot(q.V);
                        }, false);
                        auto gap = [&](const double* yy) { return (s.position(yy) - c).squaredNorm() - s.reach2[i]; };
                        if (gap(m.y_work.data()) < 0.0) {
                            const double tx = sign_change(t_prev, tc, gap(y_prev.data()), gap(m.y_work.data()), gap, true);
                            if (tx < t_hit) t_hit = tx, hit_fiber = false, hit_sphere = i, y_hit = m.y_work;
                        }
                    }
                    m.approach_rate[i] = rate_b;
                }
            }
            if (t_hit < std::numeric_limits<double>::infinity()) {
                r.grazing = true;
                if (hit_fiber) return end_at(FlightEnd::fiber_contact, t_hit, y_hit.data());
                FlightResult& out = end_at(FlightEnd::deposit_contact, t_hit, y_hit.data());
                deposit_contact_at(y_hit.data(), hit_sphere);
                return out;
            }
        }
        if (res.root_found()) {
            if (res.roots[0] < 0) return finish(FlightEnd::fiber_contact);
            if (s.obstacles && res.roots[s.obstacle_root()] < 0) {
                std::size_t i = 0;
                s.obstacle_clearance(Xb, &i);
                FlightResult& out = finish(FlightEnd::deposit_contact);
                deposit_contact_at(y.data(), i);
                return out;
            }
            if (s.cell ? res.roots[1] > 0 : (res.roots[1] > 0 || res.roots[2] > 0)) return finish(FlightEnd::outlet);
        }
        if (left_behind(Xb, Vb)) {
            r.left_downstream = true;
            return finish(FlightEnd::outlet);
        }
        if (s.obstacles) {
            // the next step: a new query if it could leave 0.8 of the safe range
            const double next_path = 1.1 * Vb.norm() * near.next_step();
            if ((Xb - s.query_point).norm() + next_path > 0.8 * safe_range) {
                refresh(y.data(), next_path);
                near.roots_changed();
            }
        }
        t_prev = t;
        std::copy(y.begin(), y.end(), y_prev.begin());
        ca = cb;
    }
}

}  // namespace fiberstick::flight
