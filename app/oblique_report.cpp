#include "oblique_report.hpp"

#include "report.hpp"

#include <Eigen/Geometry>
#include <fmt/format.h>

#include <cmath>
#include <numbers>

namespace fiberstick::app {

using nlohmann::json;
using Eigen::Vector3d;

ObliqueSummary summarise(const impact::ObliqueResult& r, const impact::ParticleState& approach,
                         const impact::TargetGeometry& target, double angle_degrees) {
    ObliqueSummary s;
    s.angle = angle_degrees;
    s.approach_speed = approach.velocity.norm();
    const impact::ReboundMeasures m = impact::rebound_measures(r, approach, target);
    s.normal_restitution = m.normal_restitution;
    s.tangential_restitution = m.tangential_restitution;
    s.rebound_angle = m.rebound_angle;
    return s;
}

static json vec(const Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

json to_json(const impact::ObliqueResult& r, const ObliqueSummary& s, const impact::ContactSetup& c,
             const ContactSolverSpec& solver) {
    const auto& e = r.energy;
    json j = to_json(c);
    j["outcome"] = impact::to_string(r.outcome);
    j["angle"] = s.angle;
    j["approach_velocity"] = s.approach_speed;
    j["restitution"] = s.normal_restitution;
    j["tangential_restitution"] = s.tangential_restitution ? json(*s.tangential_restitution) : json(nullptr);
    j["rebound_angle"] = s.rebound_angle ? json(*s.rebound_angle) : json(nullptr);
    j["exit_velocity"] = vec(r.exit.velocity);
    j["exit_spin"] = vec(r.exit.spin);
    j["exit_position"] = vec(r.exit.position);
    const bool rests = r.outcome == impact::ObliqueOutcome::stick || r.outcome == impact::ObliqueOutcome::stick_after_roll ||
                       r.outcome == impact::ObliqueOutcome::stick_after_slide;
    j["rest_position"] = rests ? vec(r.exit.position) : json(nullptr);
    j["slip_distance"] = r.slip_distance;
    j["roll_angle"] = r.roll_angle;
    j["twist_angle"] = r.twist_angle;
    j["contact_time"] = r.contact_time;
    j["max_overlap"] = r.max_overlap;
    j["stick_certain"] = r.stick_certain;
    j["frame"] = "impact frame: surface normal +z at the first contact, tangential approach along +x (SI units)";
    j["energy"] = {{"initial_kinetic", e.initial_kinetic}, {"external_work", e.external_work},
                   {"first_contact", e.first_contact},     {"dashpot", e.dashpot},
                   {"rupture", e.rupture},                 {"stored_in_contact", e.stored_in_contact},
                   {"sliding", e.sliding},                 {"rolling", e.rolling},
                   {"twisting", e.twisting},               {"quasi_static", e.quasi_static},
                   {"final_kinetic", e.final_kinetic},     {"residual", e.residual},
                   {"residual_relative", e.reference > 0 ? e.residual / e.reference : 0.0}};
    const auto& st = r.stats;
    j["solver"] = {{"method", fmt::format("{} (full 3-D contact) + dopri5 (quasi-static post-stick)", impact::full_model_integrator(solver))},
                   {"rtol", solver.rtol},
                   {"post_stick_rtol", solver.post_stick_rtol},
                   {"full_steps", st.full_steps},
                   {"full_rejected_steps", st.full_rejected},
                   {"reduced_steps", st.reduced_steps},
                   {"rhs_evals", st.rhs_evals},
                   {"slip_events", st.slip_events},
                   {"slip_reversals", st.slip_reversals},
                   {"model_switches", st.mode_switches},
                   {"full_model_time", st.full_model_time},
                   {"reduced_model_time", st.reduced_time}};
    j["path"] = "integrate";
    j["models"] = models_json(c, solver);
    return j;
}

std::string readable(const impact::ObliqueResult& r, const ObliqueSummary& s, const impact::ContactSetup& c,
                     const ContactSolverSpec& solver) {
    const auto& e = r.energy;
    std::string out;
    auto v3 = [](const Vector3d& v) { return fmt::format("({:.9g}, {:.9g}, {:.9g})", v.x(), v.y(), v.z()); };
    out += fmt::format("outcome          {}\n", impact::to_string(r.outcome));
    out += fmt::format("approach         {:.9g} m/s at {:g} deg to the normal\n", s.approach_speed, s.angle);
    if (r.outcome == impact::ObliqueOutcome::rebound) {
        out += fmt::format("restitution      normal {:.9f}, tangential {}\n", s.normal_restitution,
                           s.tangential_restitution ? fmt::format("{:.9f}", *s.tangential_restitution) : "-");
        out += fmt::format("rebound angle    {:.6f} deg from the normal\n", s.rebound_angle.value_or(0.0));
    }
    out += fmt::format("exit velocity    {} m/s\n", v3(r.exit.velocity));
    out += fmt::format("exit spin        {} rad/s\n", v3(r.exit.spin));
    if (r.outcome != impact::ObliqueOutcome::rebound)
        out += fmt::format("{}    {} m\n", r.outcome == impact::ObliqueOutcome::moving || r.outcome == impact::ObliqueOutcome::detached
                                               ? "end position " : "rest position",
                           v3(r.exit.position));
    out += fmt::format("after the stick  slid {:.6g} m, rolled {:.6g} rad, twisted {:.6g} rad\n", r.slip_distance,
                       r.roll_angle, r.twist_angle);
    out += fmt::format("contact time     {:.9g} s (full model {:.3g} s, quasi-static {:.3g} s)\n", r.contact_time,
                       r.stats.full_model_time, r.stats.reduced_time);
    out += fmt::format("max overlap      {:.9g} m\n", r.max_overlap);
    out += readable_setup(c);
    out += fmt::format(
        "energy (J): initial kinetic {:.6e} + external work {:.6e} = first contact {:.6e} + dashpot {:.6e} + rupture {:.6e} "
        "+ stored in contact {:.6e} + sliding {:.6e} + rolling {:.6e} + twisting {:.6e} + quasi-static {:.6e} + final "
        "kinetic {:.6e} + residual {:.2e} ({:.1e} relative)\n",
        e.initial_kinetic, e.external_work, e.first_contact, e.dashpot, e.rupture, e.stored_in_contact, e.sliding,
        e.rolling, e.twisting, e.quasi_static, e.final_kinetic, e.residual, e.reference > 0 ? e.residual / e.reference : 0.0);
    out += fmt::format("path: integrated (3-D) by {} rtol {:g}: {} full-model steps, {} quasi-static steps, {} "
                       "stick-slip events, {} model switches, {} rhs evaluations\n",
                       impact::full_model_integrator(solver), solver.rtol, r.stats.full_steps, r.stats.reduced_steps, r.stats.slip_events, r.stats.mode_switches,
                       r.stats.rhs_evals);
    out += readable_models(c, solver);
    return out;
}

}  // namespace fiberstick::app
