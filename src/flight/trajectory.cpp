#include "flight/trajectory.hpp"

#include "core/errors.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

namespace fiberstick::flight {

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
    double R = 0.0;           // contact at s = R
    bool cell = true;
    double s_exit = 0.0, x_exit = 0.0, y_exit2 = 0.0;
    // obstacle slots (normalised centres and contact distances R + r_i); empty slots never cross
    bool obstacles = false;
    // the last query of the obstacle index: a root when the particle has moved `requery` from it
    Eigen::Vector3d query_point = Eigen::Vector3d::Zero();
    double requery2 = 0.0;
    std::array<bool, TrajectoryIntegrator::kObstacleSlots> active{};
    std::array<Eigen::Vector3d, TrajectoryIntegrator::kObstacleSlots> centre{};
    std::array<double, TrajectoryIntegrator::kObstacleSlots> reach2{};
    std::size_t base_roots() const { return cell ? 3 : 4; }
    // with obstacles: the movement root, then per slot contact and closest approach
    std::size_t move_root() const { return base_roots(); }
    std::size_t slot_root(int i) const { return base_roots() + 1 + 2 * std::size_t(i); }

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
        return Eigen::Vector3d(u.ur / U - y[2], u.uphi / U - (1.0 + y[0]) * y[3], n == 6 ? -y[5] : 0.0);
    }
    void rhs(double, const double* y, double* f) override {
        const double rho = 1.0 + y[0], c = std::cos(y[1]), sn = std::sin(y[1]);
        const PolarFlowSample u = flow->sample_polar(y[0], y[1]);
        const Eigen::Vector3d w = slip(y, u);
        const double k = drag_factor(w) / p.stokes_radius;
        const double Gr = -p.gravity_hat.x() * c + p.gravity_hat.y() * sn;  // G . e_r
        const double Gp = p.gravity_hat.x() * sn + p.gravity_hat.y() * c;   // G . e_phi
        f[0] = y[2];
        f[1] = y[3];
        f[2] = rho * y[3] * y[3] + k * w[0] + Gr;
        f[3] = (k * w[1] + Gp - 2.0 * y[2] * y[3]) / rho;
        if (n == 6) {
            f[4] = y[5];
            f[5] = k * w[2] + p.gravity_hat.z();
        }
    }
    // Analytic Jacobian (chain rule through the flow's polar derivatives; CVODE BDF uses it).
    bool has_jacobian() const override { return true; }
    void jacobian(double, const double* y, const double*, double* J) override {
        const double rho = 1.0 + y[0], c = std::cos(y[1]), sn = std::sin(y[1]);
        const PolarFlowSample u = flow->sample_polar(y[0], y[1]);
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
    // g0: gap to contact (downward); g1: radial velocity (closest approach, upward); g2, g3: exits
    std::size_t root_count() const override {
        return base_roots() + (obstacles ? 1 + 2 * TrajectoryIntegrator::kObstacleSlots : 0);
    }
    Eigen::Vector3d position(const double* y) const {
        const double rho = 1.0 + y[0];
        return Eigen::Vector3d(-rho * std::cos(y[1]), rho * std::sin(y[1]), n == 6 ? y[4] : 0.0);
    }
    Eigen::Vector3d velocity(const double* y) const {
        const double rho = 1.0 + y[0], c = std::cos(y[1]), sn = std::sin(y[1]);
        return Eigen::Vector3d(-y[2] * c + rho * y[3] * sn, y[2] * sn + rho * y[3] * c, n == 6 ? y[5] : 0.0);
    }
    void roots(double, const double* y, double* g) override {
        if (obstacles) {  // movement (downward); per slot: contact (downward) and closest approach (upward)
            const Eigen::Vector3d X = position(y), V = velocity(y);
            g[move_root()] = requery2 - (X - query_point).squaredNorm();
            for (int i = 0; i < TrajectoryIntegrator::kObstacleSlots; ++i) {
                const std::size_t k = slot_root(i);
                if (active[i]) {
                    const Eigen::Vector3d d = X - centre[i];
                    g[k] = d.squaredNorm() - reach2[i];
                    g[k + 1] = d.dot(V);
                } else {
                    g[k] = 1.0;
                    g[k + 1] = -1.0;
                }
            }
        }
        g[0] = y[0] - R;
        g[1] = y[2];
        if (cell) {
            g[2] = y[0] - s_exit;
        } else {
            const double rho = 1.0 + y[0];
            g[2] = -rho * std::cos(y[1]) - x_exit;
            const double Y = rho * std::sin(y[1]);
            g[3] = Y * Y - y_exit2;
        }
    }
};

}  // namespace

struct TrajectoryIntegrator::Impl {
    FlightSystem sys;
    FlightSolverSpec sol;
    std::unique_ptr<sundials::Cvode> cv;
    sundials::Method method;
    const ObstacleIndex* index = nullptr;
    std::vector<SphereObstacle> found, entering;
    std::array<SphereObstacle, kObstacleSlots> slots{};  // id < 0: empty
    void clear_slots() {
        slots.fill(SphereObstacle{});
        sys.active.fill(false);
    }
    std::array<int, 5 + 2 * kObstacleSlots> dirs{};
    void setup_roots() {
        dirs.fill(0);
        dirs[0] = -1, dirs[1] = +1, dirs[2] = +1, dirs[3] = +1;
        dirs[sys.move_root()] = -1;
        for (int i = 0; i < kObstacleSlots; ++i) dirs[sys.slot_root(i)] = -1, dirs[sys.slot_root(i) + 1] = +1;
        cv->set_root_directions(std::span<const int>(dirs.data(), sys.root_count()));
    }
};

void TrajectoryIntegrator::set_obstacles(const ObstacleIndex* index) {
    Impl& m = *impl_;
    m.index = index;
    FlightSystem& s = m.sys;
    const std::size_t n = (index || s.p.gravity_hat.z() != 0.0) ? 6 : 4;
    m.clear_slots();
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
}

TrajectoryIntegrator::~TrajectoryIntegrator() = default;

sundials::Method TrajectoryIntegrator::method() const { return impl_->method; }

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
    std::array<double, 6> y_prev = y0;
    double t_prev = start.time / T;
    cv.set_max_step(0.0);
    cv.set_stop_time(t_prev + max_time / T);
    cv.reinit(t_prev, std::span<const double>(y0.data(), s.n));
    FlightResult r;
    r.method = impl_->method;
    // the contact's outward normal and approach speed, at the normalised state y
    auto fiber_contact_at = [&](const double* y) {
        r.normal = Eigen::Vector3d(-std::cos(y[1]), std::sin(y[1]), 0.0);
        r.normal_speed = -y[2] * U;
    };
    auto deposit_contact_at = [&](const double* y, int slot) {
        r.normal = (s.position(y) - s.centre[slot]).normalized();
        r.normal_speed = -U * s.velocity(y).dot(r.normal);
        r.obstacle = impl_->slots[slot];
    };
    // A closest approach inside the contact distance means a step crossed a surface twice: the
    // step is flown again from its start with steps 16 times shorter, up to kRefinements times,
    // before the closest approach itself is taken as the contact.
    constexpr int kRefinements = 3;
    int refinements = 0;
    auto refine = [&]() {
        if (refinements >= kRefinements) return false;
        const double h = cv.t() - t_prev;
        cv.reinit(t_prev, std::span<const double>(y_prev.data(), s.n));
        cv.set_max_step(h / 16.0);
        ++refinements;
        r.grazing = true;
        return true;
    };
    long steps = 0;
    int root_restarts = 0;
    // Obstacles: the index is asked for the spheres within `reach` of the particle, and asked again
    // where the particle has moved 0.9 (reach - R) from there (a root function, located exactly),
    // so no sphere it could touch (clearance above reach: a move of reach - R) is ever missing
    // from the slots; no step is capped. When more spheres are in reach than there are slots, the
    // next query comes where the particle has covered 0.9 of its clearance to the nearest sphere
    // left out.
    // The slots change only at a root return or before the first step, where CVODE evaluates
    // every root function afresh at the next call (its glo), so no restart is needed. Spheres keep
    // their slots while watched (their roots' history stays valid as well).
    const double reach = 0.5 + 4.0 * s.R;  // a_f
    const double safe = 0.9;               // fraction of the clearance covered before the next query
    auto refresh = [&](std::span<const double> y) {
        Impl& m = *impl_;
        const Eigen::Vector3d X = s.position(y.data());
        m.found.clear();
        m.index->near(X * a, reach * a, m.found);
        auto clearance = [&](const SphereObstacle& p) { return (p.center - X * a).norm() - p.radius; };
        std::sort(m.found.begin(), m.found.end(), [&](const SphereObstacle& p, const SphereObstacle& q) {
            const double cp = clearance(p), cq = clearance(q);
            return cp < cq || (cp == cq && p.id < q.id);
        });
        // a sphere not returned has clearance above reach: the particle must move reach - R to touch it
        double next = safe * (reach - s.R);
        if (m.found.size() > std::size_t(kObstacleSlots)) {
            const double gap = clearance(m.found[kObstacleSlots]) / a - s.R;  // particle surface to the first left out
            next = std::clamp(safe * gap, 1e-4 * reach, next);
            m.found.resize(kObstacleSlots);
        }
        s.query_point = X;
        s.requery2 = next * next;
        auto same = [](const SphereObstacle& p, const SphereObstacle& q) { return p.id == q.id && p.center == q.center; };
        std::array<bool, kObstacleSlots> stays{};
        m.entering.clear();
        for (const SphereObstacle& f : m.found) {
            int j = 0;
            while (j < kObstacleSlots && !(s.active[j] && same(m.slots[j], f))) ++j;
            if (j < kObstacleSlots) stays[j] = true;
            else m.entering.push_back(f);
        }
        for (int i = 0; i < kObstacleSlots; ++i)
            if (!stays[i]) m.slots[i] = SphereObstacle{}, s.active[i] = false;
        int j = 0;
        for (const SphereObstacle& f : m.entering) {
            while (s.active[j]) ++j;  // found.size() <= kObstacleSlots: a free slot exists
            m.slots[j] = f;
            s.active[j] = true;
            s.centre[j] = f.center / a;
            const double d = s.R + f.radius / a;
            s.reach2[j] = d * d;
        }
    };
    if (impl_->index) {
        impl_->clear_slots();
        refresh(std::span<const double>(y0.data(), s.n));
    }
    // Starting in contact and moving in (a rebound that leaves the particle touching another
    // body, e.g. in the crevice between two deposits): that contact comes at once. Its root
    // function starts at or below zero, so integrating on would let the particle into the body.
    {
        const Eigen::Vector3d X = s.position(y0.data()), V = s.velocity(y0.data());
        int first = -1;
        double deepest = 0.0;
        for (int i = 0; impl_->index && i < kObstacleSlots; ++i) {
            if (!s.active[i]) continue;
            const Eigen::Vector3d d = X - s.centre[i];
            const double g = d.squaredNorm() - s.reach2[i];
            if (g <= 0.0 && d.dot(V) < 0.0 && (first < 0 || g < deepest)) first = i, deepest = g;
        }
        const bool on_fiber = y0[0] <= s.R && y0[2] < 0.0;
        if (first >= 0 || on_fiber) {
            r.state = start;
            r.grazing = false;
            r.end = on_fiber ? FlightEnd::fiber_contact : FlightEnd::deposit_contact;
            if (on_fiber) fiber_contact_at(y0.data());
            else deposit_contact_at(y0.data(), first);
            return r;
        }
    }
    for (;;) {
        if (steps >= impl_->sol.max_steps)
            throw NumericalError(fmt::format(
                "flight: more than solver.flight.max_steps = {} steps at t = {:.6g} s; gap to the fiber {:.6g} m, "
                "angle from the upstream axis {:.6g} rad, radial speed {:.6g} m/s",
                impl_->sol.max_steps, cv.t() * T, cv.state()[0] * a, cv.state()[1], cv.state()[2] * U));
        sundials::Result res;
        try {
            res = cv.step(1e300);
        } catch (const sundials::CvodeError& e) {
            // CVODE refuses to go on when a root function stays exactly zero just after a root it
            // returned ("root found at and very near t", CV_ILL_INPUT): e.g. an obstacle's
            // closest approach met at a tangent. A re-initialisation at the same state restarts
            // the root bookkeeping (roots zero at the start are inactive); twice at most.
            if (e.flag_name() != "CV_ILL_INPUT" || ++root_restarts > 2) throw;
            const auto yy = cv.state();
            std::vector<double> here(yy.begin(), yy.end());
            cv.reinit(cv.t(), std::span<const double>(here.data(), here.size()));
            continue;
        }
        ++steps;
        const auto y = cv.state();
        if (path) path->push_back(to_state(cv.t(), y));
        auto finish = [&](FlightEnd end) -> FlightResult& {
            r.end = end;
            r.state = to_state(cv.t(), y);
            const sundials::Stats st = cv.stats();
            r.steps = steps, r.rhs_evals = st.rhs_evals, r.root_evals = st.root_evals;
            if (end == FlightEnd::fiber_contact) fiber_contact_at(y.data());
            return r;
        };
        if (res.status == sundials::Status::stop_time_reached) return finish(FlightEnd::time_limit);
        // a point particle creeping into the stagnation point: it would reach the wall only as
        // t -> infinity (below the critical Stokes number); the gap is down to ~1e-200 a_f
        if (s.R == 0.0 && y[0] > 0.0 && y[0] < 1e-200) return finish(FlightEnd::time_limit);
        if (res.root_found() && s.obstacles) {
            bool refly = false;
            for (int i = 0; i < kObstacleSlots && !refly; ++i) {
                if (!s.active[i]) continue;
                const std::size_t k = s.slot_root(i);
                const bool touched = res.roots[k] < 0;
                const bool grazed = res.roots[k + 1] > 0 &&
                                    (s.position(y.data()) - s.centre[i]).squaredNorm() < s.reach2[i];
                if (grazed && !touched && refine()) {
                    refly = true;
                    break;
                }
                if (touched || grazed) {
                    FlightResult& out = finish(FlightEnd::deposit_contact);
                    deposit_contact_at(y.data(), i);
                    out.grazing = !touched;
                    return out;
                }
            }
            if (refly) continue;
        }
        if (res.root_found()) {
            if (res.roots[0] < 0) return finish(FlightEnd::fiber_contact);
            if (res.roots[1] > 0) {  // closest approach: below contact distance means a missed crossing
                if (y[0] < s.R) {
                    if (refine()) continue;
                    r.grazing = true;  // could not resolve the crossing: take the closest approach
                    return finish(FlightEnd::fiber_contact);
                }
            }
            if (s.cell ? res.roots[2] > 0 : (res.roots[2] > 0 || res.roots[3] > 0)) return finish(FlightEnd::outlet);
        }
        t_prev = cv.t();
        std::copy(y.begin(), y.end(), y_prev.begin());
        if (res.root_found() && s.obstacles && res.roots[s.move_root()] < 0) refresh(y);
    }
}

}  // namespace fiberstick::flight
