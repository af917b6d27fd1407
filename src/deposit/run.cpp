#include "deposit/run.hpp"

#include "core/errors.hpp"
#include "flight/efficiency.hpp"
#include "flight/flow_field.hpp"
#include "flight/flow_load.hpp"
#include "impact/contact_setup.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <numbers>
#include <optional>
#include <thread>

namespace fiberstick::deposit {

using Eigen::Vector3d;

const char* to_string(Fate f) {
    switch (f) {
        case Fate::captured: return "captured";
        case Fate::rebounded: return "rebounded";
        case Fate::detached: return "detached";
        case Fate::exited: return "exited";
        case Fate::lost: return "lost";
    }
    return "?";
}

const char* adhesion_parameter_definition() {
    return "Ad = w / (2 rho_p U0^2 r_p) = gamma / (rho_p U0^2 r_p), gamma the pair surface energy per surface "
           "(w = 2 gamma), U0 the approach velocity of the flow, r_p the particle radius (Liu, Li & Chen, "
           "arXiv:1511.02315)";
}

double widened_window(double current, double reach, double trigger, double margin, double room, double limit) {
    if (reach * trigger <= current) return current;
    return std::max(current, std::min(margin * reach + room, limit));
}

bool pulls_off_holder(const Vector3d& impulse, const Vector3d& out_of_holder, double mass, double binding_energy) {
    const double pull = std::max(0.0, impulse.dot(out_of_holder));
    return pull * pull / (2.0 * mass) > binding_energy;
}

namespace {

using Clock = std::chrono::steady_clock;
double seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

Interval wilson(std::int64_t k, std::int64_t n, double scale) {
    const flight::FractionInterval f = flight::wilson_interval(k, n);
    return {f.value * scale, f.low * scale, f.high * scale};
}

// The deposit as the flight sees it, recording every query (point and reach) and the flight's
// steps among the deposits, so that a speculative history can be checked exactly against
// deposits added after its snapshot.
class RecordingIndex final : public flight::ObstacleIndex {
public:
    explicit RecordingIndex(const Deposit& d) : dep_(&d) {}
    void near(const Vector3d& point, double reach, std::vector<flight::SphereObstacle>& out) const override {
        query(point, reach, out, Query::Kind::flight);
    }
    // A query whose every returned sphere counts as seen (the impact's blockers).
    void near_seen(const Vector3d& point, double reach, std::vector<flight::SphereObstacle>& out) const {
        query(point, reach, out, Query::Kind::near);
    }
    // (at least the fiber's own extent: the flight's early exit needs no more, and a deposit
    // added within it cannot make a history stale)
    double downstream_extent() const override {
        const double x = std::max(dep_->downstream_extent(), dep_->fiber_radius());
        queries.push_back({Vector3d(x, 0.0, 0.0), 0.0, Query::Kind::downstream});
        return x;
    }
    // Rounded up to a tenth of a_f above the fiber: the flight hands its approach over there, so
    // the deposit's growth changes it (and makes histories stale) only every 0.1 a_f.
    double radial_extent() const override {
        const double af = dep_->fiber_radius();
        const double r = af * (1.0 + 0.1 * std::ceil(std::max(0.0, dep_->radial_extent() / af - 1.0) / 0.1));
        queries.push_back({Vector3d(r, 0.0, 0.0), 0.0, Query::Kind::radial});
        return r;
    }
    void step_flown(const Vector3d& from, const Vector3d& to, double path) const override {
        steps.push_back({from, to, path});
    }
    double seconds() const { return seconds_; }
    struct Query {
        Vector3d point;
        double reach;
        // near (near_seen) and flight (the flight's near()): the spheres within reach of point;
        // downstream_extent() and radial_extent(): point.x() is what they returned
        enum class Kind { near, flight, downstream, radial } kind = Kind::near;
    };
    struct Step {
        Vector3d from, to;
        double path;
    };
    mutable std::vector<Query> queries;
    mutable std::vector<Step> steps;

private:
    void query(const Vector3d& point, double reach, std::vector<flight::SphereObstacle>& out, Query::Kind kind) const {
        const auto t0 = Clock::now();
        queries.push_back({point, reach, kind});
        dep_->near(point, reach, out);
        seconds_ += std::chrono::duration<double>(Clock::now() - t0).count();
    }
    const Deposit* dep_;
    mutable double seconds_ = 0.0;
};

// Everything a particle's history produced, to be committed in order.
struct Outcome {
    ParticleEnd end;
    std::vector<ImpactEvent> impacts;
    bool deposits = false;
    Vector3d rest = Vector3d::Zero();
    std::int64_t parent = -1;
    std::vector<RecordingIndex::Query> queries;  // the index queries, for the validity check
    std::vector<RecordingIndex::Step> steps;     // the flight's steps among the deposits, for the same
    std::int64_t corrected_contacts = 0;
    double max_correction = 0.0;
    bool inlet_blocked = false;  // the start position lies inside the deposit
    double flight_s = 0.0, impact_s = 0.0;
    std::int64_t flight_steps = 0, flights = 0, approach_steps = 0;
    double query_s = 0.0;  // inside flight_s: the deposit index's queries
    ImpactWorkTable work{};
    std::exception_ptr error;
};

struct Shared {
    const Scene* scene;
    const flight::FlowField* flow;
    flight::ParticleInFlow particle;
    impact::ContactSetup fiber_setup, deposit_setup;
    impact::TargetGeometry fiber;
    double length = 0.0, spin_tau = 0.0;
    // adhesive binding energy 1.542585 F_C delta_C (zero load to rupture) of a deposit on a
    // deposit and on the fiber, J
    double binding_energy = 0.0, fiber_binding_energy = 0.0;
};

// The seeding window of a run. The auto window of an accumulating run (injection.widen) widens as
// the captures approach its edge: when a particle collides from |y| > w / trigger, or a new
// deposit's streamline reach passes that, the window becomes margin times that |y| plus
// the auto window's room of 0.05 a_f (at most the inlet's half-width). Particles are seeded
// uniformly in |y| <= w_k, so particle k stands for a time 1 / w_k of the uniform upstream flux:
// phi = collided / (a_f sum_k 1 / w_k), the window's harmonic mean in place of the fixed window.
struct SeedingWindow {
    double current = 0.0;
    double limit = 0.0;  // the inlet's half-width
    double room = 0.0;   // 0.05 a_f
    double trigger = 1.15, margin = 1.4;  // injection.widen_trigger, widen_margin
    bool widens = false;
    double inverse_sum = 0.0;  // sum of 1 / w_k over the committed particles (RunCounts::injected)
    double fiber_radius = 0.0;
    // the loading: the particles the upstream flux carried through the fiber's projected width
    double loading() const { return fiber_radius * inverse_sum; }
    // Widens for a collision or deposit reaching |y| = reach; true if the window changed.
    bool widen_for(double reach) {
        if (!widens) return false;
        const double w = widened_window(current, reach, trigger, margin, room, limit);
        if (w == current) return false;
        current = w;
        return true;
    }
};

// One particle's whole history against the deposit `dep` (read only), seeded in |y| <= window.
void simulate(const Shared& sh, std::int64_t k, double window, flight::TrajectoryIntegrator& flight, const Deposit& dep,
              Outcome& out) {
    const Scene& scene = *sh.scene;
    const double U = sh.flow->velocity();
    const std::uint64_t seed = scene.injection.seed;
    // the same psi draw as `fiberstick efficiency`'s Monte Carlo (scaled to the window in use);
    // z from an independent stream
    out.end.window = window;
    out.end.injection_y = window * (2.0 * flight::counter_uniform(seed, std::uint64_t(k)) - 1.0);
    const double psi = U * out.end.injection_y;
    const double z = sh.length * flight::counter_uniform(seed ^ 0x9e3779b97f4a7c15ULL, std::uint64_t(k));
    out.end.injection_z = z;
    flight::FlightState state = flight::inlet_state(*sh.flow, psi, z);
    {
        // the deposit has grown out to the inlet: this particle would start inside it
        std::vector<flight::SphereObstacle> at_inlet;
        dep.near(state.position, sh.particle.radius, at_inlet);  // (recorded below with the flight's queries)
        out.queries.push_back({state.position, sh.particle.radius});
        for (const auto& o : at_inlet)
            if ((state.position - o.center).norm() < o.radius + sh.particle.radius) {
                out.inlet_blocked = true;
                return;
            }
    }
    Vector3d spin = Vector3d::Zero();
    double spin_time = 0.0;
    bool was_detached = false;
    RecordingIndex index(dep);
    // clean-fiber runs never have obstacles: the flight stays 2-D (and cheaper)
    flight.set_obstacles(scene.deposit.accumulate ? &index : nullptr);
    struct Keep {  // hand the queries to the outcome however the history ends
        RecordingIndex& i;
        Outcome& o;
        ~Keep() {
            o.queries.insert(o.queries.end(), i.queries.begin(), i.queries.end());
            o.steps.insert(o.steps.end(), i.steps.begin(), i.steps.end());
            o.query_s = i.seconds();
        }
    } keep{index, out};
    const flight::FlowLoad exact_load(*sh.flow, sh.particle, scene.flow->viscosity);
    const double expansion = scene.solver.contact.flow_expansion_radius * sh.flow->fiber_radius();
    std::optional<flight::ExpandedFlowLoad> expanded;
    if (expansion > 0.0) expanded.emplace(exact_load, expansion);
    const impact::ExternalLoad& load = expanded ? static_cast<const impact::ExternalLoad&>(*expanded) : exact_load;
    for (;;) {
        const auto t0 = Clock::now();
        const flight::FlightResult fr = flight.fly(state);
        const auto t1 = Clock::now();
        out.flight_s += seconds(t0, t1);
        out.flight_steps += fr.steps, ++out.flights, out.approach_steps += fr.approach_steps;
        if (fr.end == flight::FlightEnd::outlet) {
            out.end.fate = out.end.contacts == 0 ? Fate::exited : was_detached ? Fate::detached : Fate::rebounded;
            return;
        }
        if (fr.end == flight::FlightEnd::time_limit) {
            out.end.fate = Fate::lost;
            return;
        }
        if (out.end.contacts >= scene.deposit.max_contacts) {
            out.end.fate = Fate::lost;
            return;
        }
        ++out.end.contacts;
        const bool on_deposit = fr.end == flight::FlightEnd::deposit_contact;
        impact::TargetGeometry target = sh.fiber;
        if (on_deposit) {
            target.kind = TargetKind::sphere;
            target.point = fr.obstacle.center;
            target.radius = fr.obstacle.radius;
        }
        const impact::ContactSetup& setup = on_deposit ? sh.deposit_setup : sh.fiber_setup;
        ImpactEvent ev;
        ev.particle = k;
        ev.contact = out.end.contacts;
        ev.on_deposit = on_deposit;
        ev.target_id = on_deposit ? fr.obstacle.id : -1;
        ev.position = fr.state.position;
        ev.position_angle = position_angle(fr.state.position);
        const Vector3d n = impact::outward_normal(target, fr.state.position);
        ev.normal_speed = std::max(0.0, -fr.state.velocity.dot(n));
        ev.tangential_speed = (fr.state.velocity - fr.state.velocity.dot(n) * n).norm();
        ev.tangential_restitution = std::numeric_limits<double>::quiet_NaN();
        // the spin relaxes under the rotational Stokes drag between contacts
        spin *= std::exp(-(fr.state.time - spin_time) / sh.spin_tau);
        if (scene.deposit.capture == CaptureRule::touch) {
            ev.capture_on_touch = true;
            ev.outcome = impact::ObliqueOutcome::stick;
            out.impacts.push_back(ev);
            out.end.fate = Fate::captured;
            out.deposits = true, out.rest = fr.state.position, out.parent = ev.target_id;
            return;
        }
        impact::ParticleState touch{fr.state.position, fr.state.velocity, spin};
        // a contact found past the touching distance (a grazing step): put the centre back on it
        const double overlap = sh.particle.radius - impact::height_above(target, touch.position);
        if (overlap > 1e-6 * sh.particle.radius) {
            touch.position += overlap * n;
            ++out.corrected_contacts;
            out.max_correction = std::max(out.max_correction, overlap);
            ev.position = touch.position;
        }
        // the bodies a post-stick roll or slide would run into: the fiber and the deposits around
        std::vector<impact::TargetGeometry> blockers;
        std::size_t blocker_query = 0;
        {
            std::vector<flight::SphereObstacle> near;
            const double reach = on_deposit ? 2.0 * (fr.obstacle.radius + sh.particle.radius) : sh.fiber.radius + 2.0 * sh.particle.radius;
            blocker_query = index.queries.size();
            index.near_seen(touch.position, reach, near);  // recorded: blockers count for the validity check
            // a fixed order whatever the index's layout (its cells), as the flight's watched spheres
            std::sort(near.begin(), near.end(),
                      [](const flight::SphereObstacle& p, const flight::SphereObstacle& q) { return p.id < q.id; });
            for (const auto& o : near) {
                if (on_deposit && o.id == fr.obstacle.id) continue;
                impact::TargetGeometry b;
                b.kind = TargetKind::sphere, b.point = o.center, b.radius = o.radius;
                blockers.push_back(b);
            }
            if (on_deposit) blockers.push_back(sh.fiber);
        }
        const impact::ObliqueResult r =
            impact::resolve_oblique_impact(setup, target, touch, &load, scene.solver.contact, blockers);
        // A blocker changed the impact only where the centre came within r_p + r of it (its gap is
        // read at the steps' ends): for the validity check, the query reached only that far. (Not
        // without blockers: their presence alone shortens the post-stick model's steps.)
        if (!blockers.empty()) {
            double& counted = index.queries[blocker_query].reach;
            counted = std::min(counted, r.max_excursion + sh.particle.radius);
        }
        const double impact_seconds = seconds(t1, Clock::now());
        out.impact_s += impact_seconds;
        {
            ImpactWork& w = out.work[on_deposit ? 1 : 0][std::size_t(r.outcome)];
            ++w.impacts;
            w.full_steps += r.stats.full_steps, w.full_rejected += r.stats.full_rejected;
            w.reduced_steps += r.stats.reduced_steps, w.rhs_evals += r.stats.rhs_evals;
            w.slip_events += r.stats.slip_events, w.seconds += impact_seconds;
        }
        ev.outcome = r.outcome;
        ev.energy = r.energy;
        ev.double_contact = r.blocked_in_impact;
        const impact::ReboundMeasures rm = impact::rebound_measures(r, touch, target);
        ev.restitution = rm.normal_restitution;
        if (rm.tangential_restitution) ev.tangential_restitution = *rm.tangential_restitution;
        if (on_deposit) {
            // The impulse the held deposit would have taken. Only its part along the holder's
            // outward normal at the deposit pulls the deposit off its holder (the rest presses it
            // on, or rolls it round, its holder): that part's kinetic energy against the bond's.
            const Vector3d J = -sh.particle.mass * (r.exit.velocity - fr.state.velocity);
            const DepositedParticle& hit = dep.particles()[std::size_t(fr.obstacle.id)];
            const Vector3d c = fr.obstacle.center;
            Vector3d out_of_holder;
            if (hit.parent < 0) {
                out_of_holder = Vector3d(c.x(), c.y(), 0.0).normalized();
            } else {
                Vector3d holder = dep.particles()[std::size_t(hit.parent)].position;
                holder.z() += sh.length * std::round((c.z() - holder.z()) / sh.length);  // the image next to c
                out_of_holder = (c - holder).normalized();
            }
            ev.dislodging = pulls_off_holder(J, out_of_holder, sh.particle.mass,
                                             hit.parent < 0 ? sh.fiber_binding_energy : sh.binding_energy);
        }
        out.impacts.push_back(ev);
        if (r.outcome == impact::ObliqueOutcome::rebound || r.outcome == impact::ObliqueOutcome::detached) {
            was_detached = was_detached || r.outcome == impact::ObliqueOutcome::detached;
            // the contact broke at a gap of ~delta_C; the flight starts 1e-4 r_p further out so
            // that its contact roots do not start at zero (CVODE refuses a root at t0)
            state.position = r.exit.position + 1e-4 * sh.particle.radius * r.normal_at_exit;
            state.velocity = r.exit.velocity;
            state.time = fr.state.time + r.contact_time;
            spin = r.exit.spin;
            spin_time = state.time;
            continue;
        }
        out.end.fate = Fate::captured;
        out.end.moving_at_time_limit = r.outcome == impact::ObliqueOutcome::moving;
        out.deposits = true, out.rest = r.exit.position, out.parent = ev.target_id;
        return;
    }
}

// Whether a deposit added at `c` (radius rc) would have changed a history: it reaches further
// downstream or out from the axis than a downstream_extent() or radial_extent() query returned,
// or a query would have returned it (the index returns spheres whose surface is within the reach;
// periodic in z) -- for the flight's queries, only if one of its steps came within
// sqrt(kObstacleClearanceCap a_f^2 + (r_p + rc)^2) of it (farther, the capped root function and
// the closest-approach checks never see it).
bool seen_by(const Outcome& o, const Vector3d& c, double rc, const Shared& sh) {
    const double length = sh.length;
    auto wrapped_dz = [length](double dz) {
        dz = std::fmod(dz, length);
        if (dz > 0.5 * length) dz -= length;
        if (dz < -0.5 * length) dz += length;
        return dz;
    };
    bool returned_to_flight = false;
    for (const auto& q : o.queries) {
        if (q.kind == RecordingIndex::Query::Kind::downstream) {
            if (c.x() + rc > q.point.x()) return true;
            continue;
        }
        if (q.kind == RecordingIndex::Query::Kind::radial) {
            if (c.head<2>().norm() + rc > q.point.x()) return true;
            continue;
        }
        const double dz = wrapped_dz(q.point.z() - c.z());
        const double dx = q.point.x() - c.x(), dy = q.point.y() - c.y();
        const double lim = (q.reach + rc) * (1.0 + 1e-9);
        if (dx * dx + dy * dy + dz * dz <= lim * lim) {
            if (q.kind == RecordingIndex::Query::Kind::near) return true;
            returned_to_flight = true;
        }
    }
    if (!returned_to_flight) return false;
    const double af = sh.fiber.radius, d = sh.particle.radius + rc;
    const double rho = std::sqrt(flight::kObstacleClearanceCap * af * af + d * d) * (1.0 + 1e-9);
    for (const auto& st : o.steps) {
        // the image of c nearest the step's start, and its neighbours (for a long step)
        Vector3d ci = c;
        ci.z() = st.from.z() - wrapped_dz(st.from.z() - c.z());
        for (int image = -1; image <= 1; ++image) {
            const Vector3d cc = ci + Vector3d(0.0, 0.0, image * length);
            // every point of the step is farther from cc than this (its path from `from` to `to` is not longer than `path`)
            if (0.5 * ((st.from - cc).norm() + (st.to - cc).norm() - st.path) <= rho) return true;
        }
    }
    return false;
}

double seeding_window(const Scene& scene, const flight::FlowField& flow, flight::TrajectoryIntegrator& flight,
                      const flight::ParticleInFlow& particle, double& bare_capture_halfwidth) {
    const double y_max = flow.inlet().y_max;
    if (scene.injection.window) {
        if (*scene.injection.window > y_max)
            throw InputError(fmt::format("{}: injection.window = {:g} m is wider than the flow's inlet: allowed (0, {:.6g}] m",
                                         scene.source, *scene.injection.window, y_max));
        return *scene.injection.window;
    }
    // auto: from the bare fiber's capture width, as `fiberstick efficiency`
    const flight::LimitingTrajectories lim = flight::limiting_trajectories(flight, flow);
    if (lim.any_hit) bare_capture_halfwidth = std::max(std::abs(lim.psi_upper), std::abs(lim.psi_lower)) / flow.velocity();
    return std::min(flight::auto_seeding_window(lim, flow, particle.interception), y_max * (1.0 - 1e-9));
}

}  // namespace

// Several threads: histories are flown ahead of their turn, each against the deposit as committed
// when it starts (its snapshot: a copy, published after each commit that adds deposits), and
// committed in order by whichever thread finishes the one whose turn it is. A history is stale
// when a deposit committed after its snapshot lies where it looked (seen_by): it is then flown
// again first, against the deposit it will be committed on, so it holds then. At most `window`
// particles beyond the first uncommitted one are flown ahead. Every committed history is the
// sequential one, so the results do not depend on the threads. (Batches committed up to their
// first stale history made every thread wait for a round's slowest history: two threads took
// 3000 particles of the default scene in 1.17 s, now 0.68 s; one thread 1.07 s.)
template <class Commit, class Expected>
void fly_ahead(const Shared& sh, Deposit& dep, const SeedingWindow& seeding,
               std::vector<std::unique_ptr<flight::TrajectoryIntegrator>>& flights, std::int64_t total,
               const RunControl& control, RunResult& res, Commit& commit, const Expected& expected_total) {
    struct Slot {
        Outcome o;
        std::size_t snapshot = 0;  // the deposit's size it was flown against
        enum class State { waiting, flying, flown } state = State::waiting;
    };
    const int threads = int(flights.size());
    const std::int64_t window = sh.scene->deposit.accumulate ? 8 * threads : 256 * threads;
    std::mutex mu;
    std::condition_variable changed;
    std::shared_ptr<const Deposit> published = std::make_shared<const Deposit>(dep.copy_without_contacts());
    std::deque<Slot> slots;  // particles front, front + 1, ... (not committed yet)
    std::int64_t front = 0, next_new = 0;
    bool finished = total == 0;
    std::exception_ptr failure;  // thrown while committing: rethrown by the caller's thread
    // Commits the flown histories whose turn it is (under the lock).
    auto commit_ready = [&] {
        const auto tc = Clock::now();
        const std::size_t before = dep.size();
        while (!finished && !slots.empty() && slots.front().state == Slot::State::flown) {
            Slot& s = slots.front();
            bool stale = s.o.end.window != seeding.current;  // seeded in a window since widened
            for (std::size_t id = s.snapshot; id < dep.size() && !stale; ++id) {
                const DepositedParticle& d = dep.at(std::int64_t(id));
                stale = seen_by(s.o, d.position, d.radius, sh);
            }
            if (stale) {
                ++res.timings.recomputed;
                s = Slot{};  // waiting: flown again next
                break;
            }
            const bool go_on = commit(s.o, front);
            slots.pop_front();
            ++front;
            if (!go_on || front == total) finished = true;
        }
        if (dep.size() != before) published = std::make_shared<const Deposit>(dep.copy_without_contacts());
        res.timings.deposit += seconds(tc, Clock::now());
        if (control.progress) control.progress(front, expected_total());
    };
    auto work = [&](int t) {
        std::unique_lock lock(mu);
        for (;;) {
            if (!finished && control.stop && control.stop->load()) {
                res.interrupted = true;
                finished = true;
                changed.notify_all();
            }
            if (finished) return;
            std::int64_t k = -1;
            if (!slots.empty() && slots.front().state == Slot::State::waiting) {
                k = front;  // a stale history: the others wait for it
            } else if (next_new < total && next_new < front + window) {
                k = next_new++;
                slots.emplace_back();
            }
            if (k < 0) {
                changed.wait(lock);
                continue;
            }
            slots[std::size_t(k - front)].state = Slot::State::flying;
            const std::shared_ptr<const Deposit> snapshot = published;
            const double window = seeding.current;
            lock.unlock();
            Outcome o;
            try {
                simulate(sh, k, window, *flights[std::size_t(t)], *snapshot, o);
            } catch (...) {
                o.error = std::current_exception();
            }
            lock.lock();
            Slot& s = slots[std::size_t(k - front)];  // (not committed: it was flying)
            s.o = std::move(o);
            s.snapshot = snapshot->size();
            s.state = Slot::State::flown;
            try {
                commit_ready();
            } catch (...) {
                failure = std::current_exception();
                finished = true;
            }
            changed.notify_all();
        }
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
    work(0);
    for (auto& th : pool) th.join();
    if (failure) std::rethrow_exception(failure);
}

RunResult run_deposition(const Scene& scene, const RunControl& control) {
    if (!scene.fiber || !scene.flow)
        throw InputError(fmt::format("{}: `fiberstick run` needs the [fiber] and [flow] tables", scene.source));
    const auto t_start = Clock::now();
    const std::unique_ptr<flight::FlowField> flow = flight::make_flow_field(*scene.flow, scene.fiber->diameter);
    Shared sh;
    sh.scene = &scene;
    sh.flow = flow.get();
    sh.particle = flight::particle_in_flow(scene, *flow);
    sh.fiber_setup = impact::make_contact_setup(scene);
    {
        Scene s2 = scene;  // particle on a deposited particle of its own kind
        s2.target.kind = TargetKind::sphere;
        s2.target.diameter = scene.particle.diameter;
        s2.target.material = scene.particle.material;
        s2.contact.fiber_radius_rule = FiberRadiusRule::cross;
        sh.deposit_setup = impact::make_contact_setup(s2);
        const impact::ContactSetup& d = sh.deposit_setup;
        sh.binding_energy = 1.542585 * d.pull_off_force * d.critical_overlap;
        sh.fiber_binding_energy = 1.542585 * sh.fiber_setup.pull_off_force * sh.fiber_setup.critical_overlap;
    }
    sh.fiber.kind = TargetKind::fiber;
    sh.fiber.point = Vector3d::Zero();
    sh.fiber.direction = Vector3d::UnitZ();
    sh.fiber.radius = 0.5 * scene.fiber->diameter;
    sh.length = scene.fiber->length > 0 ? scene.fiber->length : 40.0 * scene.particle.diameter;
    sh.spin_tau = flight::spin_relaxation_time(sh.particle, scene.flow->viscosity);

    const int threads = std::max(1, control.threads);
    std::vector<std::unique_ptr<flight::TrajectoryIntegrator>> flights;
    for (int t = 0; t < threads; ++t)
        flights.push_back(std::make_unique<flight::TrajectoryIntegrator>(*flow, sh.particle, scene.solver.flight));
    double bare_capture_halfwidth = -1.0;
    SeedingWindow seeding;
    seeding.current = seeding_window(scene, *flow, *flights[0], sh.particle, bare_capture_halfwidth);
    seeding.limit = flow->inlet().y_max * (1.0 - 1e-9);
    seeding.fiber_radius = sh.fiber.radius;
    seeding.room = 0.05 * sh.fiber.radius;
    seeding.trigger = scene.injection.widen_trigger, seeding.margin = scene.injection.widen_margin;
    seeding.widens = !scene.injection.window && scene.injection.widen && scene.deposit.accumulate;

    RunResult res;
    res.particle = sh.particle;
    res.window_initial = seeding.current;
    res.window_widens = seeding.widens;
    res.window_room = seeding.room;
    res.bare_capture_halfwidth = bare_capture_halfwidth;
    res.flight_method = flights[0]->method() == sundials::Method::bdf ? "cvode_bdf" : "cvode_adams";
    res.flight_approach = flights[0]->approach_method();
    res.flight_near = flights[0]->near_method();
    res.adhesion_parameter = sh.fiber_setup.surface_energy /
                             (scene.particle.density * scene.flow->velocity * scene.flow->velocity * sh.particle.radius);
    res.deposit = std::make_unique<Deposit>(sh.fiber.radius, sh.length, sh.particle.radius,
                                            flight::obstacle_query_reach(sh.fiber.radius, sh.particle.radius));
    Deposit& dep = *res.deposit;
    // without accumulation the flights see an empty deposit and the captures go to `clean`
    Deposit clean(sh.fiber.radius, sh.length, sh.particle.radius);

    const std::int64_t total = scene.injection.count;
    const bool accumulate = scene.deposit.accumulate;
    RunCounts& c = res.counts;
    // Particle k's history joins the results, in order; false: the run stops here (a failure).
    auto commit = [&](Outcome& o, std::int64_t k) -> bool {
        if (o.inlet_blocked) {
            res.failure = fmt::format(
                "the deposit has grown out to the flow's inlet: particle {} would start inside deposit "
                "particles (the deposit's height reaches the cell boundary); the run stops here with the "
                "particles before it (use fewer particles, a longer fiber.length or a lower flow.solidity)", k);
            res.inlet_reached = true;
            res.interrupted = true;
            return false;
        }
        if (o.error) {
            // stop here: the result covers the particles before this one, the failure is reported
            try {
                std::rethrow_exception(o.error);
            } catch (const NumericalError& e) {
                res.failure = fmt::format("particle {} (seed {}): {}", k, scene.injection.seed, e.what());
            }
            res.interrupted = true;
            return false;
        }
        res.timings.flight += o.flight_s;
        res.timings.impact += o.impact_s;
        res.timings.deposit_queries += o.query_s;
        res.timings.flight_steps += o.flight_steps, res.timings.flights += o.flights;
        res.timings.flight_approach_steps += o.approach_steps;
        for (std::size_t target = 0; target < o.work.size(); ++target)
            for (std::size_t i = 0; i < o.work[target].size(); ++i) {
                res.timings.impact_work[target][i] += o.work[target][i];
                res.timings.full_model_steps += o.work[target][i].full_steps;
                res.timings.reduced_model_steps += o.work[target][i].reduced_steps;
            }
        ++c.injected;
        seeding.inverse_sum += 1.0 / o.end.window;
        // how far out in upstream y this history says the window must reach: its own start if it
        // collided, and its deposit's streamline reach
        double reach = 0.0, deposit_reach = 0.0;
        if (o.end.contacts > 0) {
            ++c.collided;
            reach = std::abs(o.end.injection_y);
            res.collision_reach = std::max(res.collision_reach, reach / o.end.window);
        }
        c.impacts += std::int64_t(o.impacts.size());
        for (auto& ev : o.impacts) c.dislodging_hits += ev.dislodging, c.double_contacts += ev.double_contact;
        c.corrected_contacts += o.corrected_contacts;
        c.max_contact_correction = std::max(c.max_contact_correction, o.max_correction);
        switch (o.end.fate) {
            case Fate::captured:
                ++c.captured;
                c.captured_first_contact += o.end.contacts == 1;
                break;
            case Fate::rebounded: ++c.rebounded; break;
            case Fate::detached: ++c.detached; break;
            case Fate::exited: ++c.exited; break;
            case Fate::lost: ++c.lost; break;
        }
        if (o.deposits && !accumulate) {  // clean fiber: recorded where it rests, never an obstacle
            o.end.deposit_id = clean.add(o.rest, sh.particle.radius, o.parent);
            if (o.parent < 0) ++c.captured_on_fiber;
            else ++c.captured_on_deposit;
            c.moving_at_time_limit += o.end.moving_at_time_limit;
        } else if (o.deposits) {
            o.end.deposit_id = dep.add(o.rest, sh.particle.radius, o.parent);
            // the outermost streamline a particle following the streamlines can touch this deposit
            // from: beyond the window, particles that would meet the deposit are never injected
            const Eigen::Vector2d xy = o.rest.head<2>();
            const double psi = std::abs(sh.flow->stream_function(xy)) +
                               sh.flow->sample(xy).velocity.norm() * 2.0 * sh.particle.radius;
            deposit_reach = psi / sh.flow->velocity();
            if (o.parent < 0) ++c.captured_on_fiber;
            else ++c.captured_on_deposit;
            c.moving_at_time_limit += o.end.moving_at_time_limit;
        }
        if (seeding.widen_for(std::max(reach, deposit_reach))) res.window_changes.push_back({k + 1, seeding.current});
        if (o.deposits && accumulate) {  // against the window the next particles are seeded in
            const double coverage = deposit_reach / seeding.current;
            res.window_coverage = std::max(res.window_coverage, coverage);
            if (coverage > 1.0 && res.window_exceeded_at < 0) res.window_exceeded_at = k;
        }
        for (auto& ev : o.impacts) res.impacts.push_back(std::move(ev));
        res.particles.push_back(o.end);
        if (scene.injection.projected_count && seeding.loading() >= *scene.injection.projected_count) {
            res.loading_reached = true;  // the loading asked for: a normal end
            return false;
        }
        return true;
    };
    // the particles the run will take, for the progress: the cap, or with a loading to reach, the
    // committed ones scaled by the loading still to come (at most the cap)
    auto expected_total = [&]() -> std::int64_t {
        const auto& target = scene.injection.projected_count;
        const double loading = seeding.loading();
        if (!target || loading <= 0.0) return total;
        const double n = std::ceil(double(c.injected) * *target / loading);
        return std::clamp(std::int64_t(n), c.injected, total);
    };
    if (threads == 1) {
        for (std::int64_t k = 0; k < total; ++k) {
            if (control.stop && control.stop->load()) {
                res.interrupted = true;
                break;
            }
            Outcome o;
            try {
                simulate(sh, k, seeding.current, *flights[0], dep, o);
            } catch (...) {
                o.error = std::current_exception();
            }
            const auto tc = Clock::now();
            const bool go_on = commit(o, k);
            res.timings.deposit += seconds(tc, Clock::now());
            if (!go_on) break;
            if (control.progress) control.progress(k + 1, expected_total());
        }
    } else {
        fly_ahead(sh, dep, seeding, flights, total, control, res, commit, expected_total);
    }
    // phi: collided fraction of the seeded flux, scaled to the fiber's projected width; a widened
    // window enters by its harmonic mean over the particles (SeedingWindow)
    res.window_final = seeding.current;
    res.projected_count = seeding.loading();
    res.window = res.window_changes.empty() || c.injected == 0 ? res.window_initial
                                                              : double(c.injected) / seeding.inverse_sum;
    const double scale = res.window / sh.fiber.radius;  // (2 w) / (2 a_f)
    res.phi = wilson(c.collided, c.injected, scale);
    res.h = wilson(c.captured, c.collided, 1.0);
    res.h_first_contact = wilson(c.captured_first_contact, c.collided, 1.0);
    res.eta = wilson(c.captured, c.injected, scale);
    res.eta.value = res.phi.value * res.h.value;  // eta = phi h (deposition.md section 5)
    if (!accumulate) *res.deposit = std::move(clean);
    res.timings.total = seconds(t_start, Clock::now());
    return res;
}

}  // namespace fiberstick::deposit
