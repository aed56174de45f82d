#include "quadtrack/metrics.h"

#include <cmath>
#include <nlohmann/json.hpp>

namespace quadtrack {

namespace {
struct AxisDef {
  const char* name;
  int state_index;
  bool angle;
  int ref_index;
};
const AxisDef kAxes[] = {{"x", ix::x, false, 0},        {"y", ix::y, false, 1},
                         {"z", ix::z, false, 2},        {"phi", ix::phi, true, 0},
                         {"theta", ix::theta, true, 1}, {"psi", ix::psi, true, 2}};

double refOf(const Sample& s, const AxisDef& a) {
  return a.angle ? s.euler_ref[a.ref_index] : s.pos_ref[a.ref_index];
}
}  // namespace

Summary summarize(const Simulation& sim, double wall_time_s) {
  return summarize(sim, sim.metricSamples(), wall_time_s);
}

Summary summarize(const Simulation& sim, const std::vector<Sample>& smp, double wall_time_s) {
  Summary out = summarizeSamples(sim.initialScenario(), smp);
  for (const AppliedChange& c : sim.appliedChanges()) {
    ChangeRecord r{c.t, c.tick, c.source, {}};
    for (const ParamDiff& d : c.diffs)
      r.changes.push_back(d.text());
    out.changes_applied.push_back(std::move(r));
  }
  out.status = sim.status();
  out.reason = sim.reason();
  if (out.status == RunStatus::kFinished) out.reason = "reached the end of the scenario";
  out.t_end = sim.time();
  out.mpc_steps = sim.counters().mpc_steps;
  out.rotor_clamp_count = sim.rotorClampCount();
  out.asin_clips = sim.counters().asin_clips;
  out.tilt_limited = sim.counters().tilt_limited;
  const IntegratorStats st = sim.integratorStats();
  out.integrator_steps = st.steps;
  out.integrator_rejected = st.rejected;
  out.integrator_evaluations = st.evaluations;
  out.wall_time_s = wall_time_s;
  out.realtime_factor = wall_time_s > 0 ? out.t_end / wall_time_s : 0;
  return out;
}

Summary summarizeSamples(const Scenario& sc, const std::vector<Sample>& smp) {
  Summary out;
  out.sse_interval_s = sc.sse_interval_s;
  if (!smp.empty()) out.t_end = smp.back().t;
  if (smp.empty()) return out;

  const double WH = sc.vehicle.hoverSpeed();
  double effort = 0;
  for (const Sample& s : smp)
    effort += (s.omega.array() - WH).square().sum();
  out.control_effort = std::sqrt(effort / (4.0 * static_cast<double>(smp.size()))) / WH;

  const bool setpoint = sc.reference.type == ReferenceType::kSetpoint;
  // Angle metrics for PID runs only: in MPC runs phi_r, theta_r are internal signals.
  const bool angles = sc.controller == ControllerType::kPid;
  for (const AxisDef& a : kAxes) {
    if (a.angle && !angles) continue;
    if (std::isnan(refOf(smp.front(), a))) continue;
    AxisMetrics m;
    m.axis = a.name;
    double sum2 = 0;
    for (const Sample& s : smp) {
      const double e = s.s[a.state_index] - refOf(s, a);
      sum2 += e * e;
      m.max_abs_error = std::max(m.max_abs_error, std::abs(e));
    }
    m.sse = sum2;
    m.rmse = std::sqrt(sum2 / static_cast<double>(smp.size()));
    if (setpoint) {
      const double target = refOf(smp.front(), a);
      const double step = target - smp.front().s[a.state_index];
      if (std::abs(step) > 1e-9) {
        double peak = 0;
        double last_out = -1;  // time of the last sample outside the band
        const double band = 0.02 * std::abs(step);
        for (const Sample& s : smp) {
          const double e = s.s[a.state_index] - target;
          peak = std::max(peak, step > 0 ? e : -e);
          if (std::abs(e) > band) last_out = s.t;
        }
        m.overshoot_pct = 100.0 * peak / std::abs(step);
        const bool settled = std::abs(smp.back().s[a.state_index] - target) <= band;
        if (settled) m.settling_time_s = last_out < 0 ? 0.0 : last_out + sc.sse_interval_s;
      }
    }
    out.axes.push_back(m);
  }

  // Euclidean position error over the axes that have a reference.
  bool has[3];
  for (int i = 0; i < 3; ++i)
    has[i] = !std::isnan(smp.front().pos_ref[i]);
  if (has[0] || has[1] || has[2]) {
    double all = 0, late = 0;
    long n_late = 0;
    double last_bad = -1;
    for (const Sample& s : smp) {
      double e2 = 0;
      for (int i = 0; i < 3; ++i) {
        if (!has[i]) continue;
        const double e = s.s[2 * i] - s.pos_ref[i];  // x, y, z sit at 0, 2, 4
        e2 += e * e;
      }
      all += e2;
      if (s.t >= sc.duration_s / 2) {
        late += e2;
        ++n_late;
      }
      if (std::sqrt(e2) >= 0.05) last_bad = s.t;
    }
    out.rmse_pos = std::sqrt(all / static_cast<double>(smp.size()));
    if (n_late > 0) out.rmse_pos_last_half = std::sqrt(late / static_cast<double>(n_late));
    const bool tracking = std::sqrt([&] {
                            double e2 = 0;
                            for (int i = 0; i < 3; ++i)
                              if (has[i]) {
                                const double e = smp.back().s[2 * i] - smp.back().pos_ref[i];
                                e2 += e * e;
                              }
                            return e2;
                          }()) < 0.05;
    if (tracking) out.time_to_track_s = last_bad < 0 ? 0.0 : last_bad + sc.sse_interval_s;
  }
  return out;
}

std::string summaryToJson(const Summary& s, const std::string& scenario_name) {
  using J = nlohmann::ordered_json;
  auto opt = [](const std::optional<double>& v) { return v ? J(*v) : J(nullptr); };
  J j;
  j["scenario"] = scenario_name;
  j["status"] = toString(s.status);
  j["reason"] = s.reason;
  j["t_end"] = s.t_end;
  for (const AxisMetrics& a : s.axes) {
    j[a.axis] = {{"rmse", a.rmse},
                 {"max_abs_error", a.max_abs_error},
                 {"overshoot_pct", opt(a.overshoot_pct)},
                 {"settling_time_s", opt(a.settling_time_s)},
                 {"sse", a.sse},
                 {"sse_interval_s", s.sse_interval_s}};
  }
  j["rmse_pos"] = opt(s.rmse_pos);
  j["rmse_pos_last_half"] = opt(s.rmse_pos_last_half);
  j["time_to_track_s"] = opt(s.time_to_track_s);
  j["control_effort"] = s.control_effort;
  j["mpc_steps"] = s.mpc_steps;
  j["rotor_clamp_count"] = s.rotor_clamp_count;
  j["asin_clip_count"] = s.asin_clips;
  j["tilt_limit_count"] = s.tilt_limited;
  j["integrator"] = {{"steps", s.integrator_steps},
                     {"rejected", s.integrator_rejected},
                     {"evaluations", s.integrator_evaluations}};
  J changes = J::array();
  for (const ChangeRecord& c : s.changes_applied)
    changes.push_back({{"t", c.t}, {"tick", c.tick}, {"source", c.source}, {"changes", c.changes}});
  j["changes_applied"] = changes;
  j["wall_time_s"] = s.wall_time_s;
  j["realtime_factor"] = s.realtime_factor;
  return j.dump(2) + "\n";
}

}  // namespace quadtrack
