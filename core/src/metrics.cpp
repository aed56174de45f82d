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
  MetricsAccumulator acc(sim.initialScenario());
  for (const Sample& s : smp)
    acc.add(s);
  return summarize(sim, acc, wall_time_s);
}

Summary summarize(const Simulation& sim, const MetricsAccumulator& metrics, double wall_time_s) {
  Summary out = metrics.summary();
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
  const ControlCounters& cc = sim.counters();
  out.qp_solves = cc.qp_solves;
  out.qp_iterations_max = cc.qp_iterations_max;
  out.qp_solved = cc.qp_solved;
  out.qp_iteration_limit = cc.qp_iteration_limit;
  out.qp_infeasible = cc.qp_infeasible;
  out.qp_softened = cc.qp_softened;
  const LatencyHistogram& qt = sim.qpSolveTimes();
  out.qp_solve_p50_us = qt.quantileNs(0.5) * 1e-3;
  out.qp_solve_p99_us = qt.quantileNs(0.99) * 1e-3;
  out.qp_solve_max_us = qt.maxNs() * 1e-3;
  const LatencyHistogram& smp = sim.sampleTimes();
  out.sample_p50_us = smp.quantileNs(0.5) * 1e-3;
  out.sample_p99_us = smp.quantileNs(0.99) * 1e-3;
  out.sample_max_us = smp.maxNs() * 1e-3;
  if (const NmpcSettings& n = sim.scenario().nmpc;
      sim.scenario().controller == ControllerType::kNmpc && n.learned) {
    out.learned_model = n.learned_model;
    out.learned_model_digest = n.learned->digest;
  }
  out.constraint_active_fraction =
      cc.mpc_steps > 0 ? static_cast<double>(cc.constraint_active_samples) / cc.mpc_steps : 0;
  const IntegratorStats st = sim.integratorStats();
  out.integrator_steps = st.steps;
  out.integrator_rejected = st.rejected;
  out.integrator_evaluations = st.evaluations;
  out.wall_time_s = wall_time_s;
  out.realtime_factor = wall_time_s > 0 ? out.t_end / wall_time_s : 0;
  return out;
}

Summary summarizeSamples(const Scenario& sc, const std::vector<Sample>& smp) {
  MetricsAccumulator acc(sc);
  for (const Sample& s : smp)
    acc.add(s);
  return acc.summary();
}

// ---------------------------------------------------------------------------------------------
// On the fly: every metric is a running sum, maximum or "last time outside" over the samples
// in time order, so the result does not depend on holding them.

MetricsAccumulator::MetricsAccumulator(const Scenario& sc)
    : sse_interval_s_(sc.sse_interval_s),
      duration_s_(sc.duration_s),
      hover_speed_(sc.vehicle.hoverSpeed()),
      setpoint_(sc.reference.type == ReferenceType::kSetpoint),
      // Angle metrics for PID runs only: in MPC runs phi_r, theta_r are internal signals.
      angles_(sc.controller == ControllerType::kPid) {}

void MetricsAccumulator::add(const Sample& s) {
  if (n_ == 0) {
    // The first sample decides which axes have a reference and, for a set point, the step.
    for (int k = 0; k < 6; ++k) {
      const AxisDef& a = kAxes[k];
      Axis& m = axes_[k];
      m.active = !(a.angle && !angles_) && !std::isnan(refOf(s, a));
      if (!m.active || !setpoint_) continue;
      m.target = refOf(s, a);
      m.step_size = m.target - s.s[a.state_index];
      m.step = std::abs(m.step_size) > 1e-9;
      m.band = 0.02 * std::abs(m.step_size);
    }
    for (int i = 0; i < 3; ++i)
      has_pos_[i] = !std::isnan(s.pos_ref[i]);
  }
  ++n_;
  last_t_ = s.t;
  last_s_ = s.s;
  last_pos_ref_ = s.pos_ref;
  effort_ += (s.omega.array() - hover_speed_).square().sum();
  for (int k = 0; k < 6; ++k) {
    Axis& m = axes_[k];
    if (!m.active) continue;
    const AxisDef& a = kAxes[k];
    const double e = s.s[a.state_index] - refOf(s, a);
    m.sum2 += e * e;
    m.max_abs = std::max(m.max_abs, std::abs(e));
    if (s.t >= 0.9 * duration_s_) {
      m.late_sum += e;
      ++m.late_n;
    }
    if (m.step) {
      const double d = s.s[a.state_index] - m.target;
      m.peak = std::max(m.peak, m.step_size > 0 ? d : -d);
      if (std::abs(d) > m.band) m.last_out = s.t;
    }
  }
  if (has_pos_[0] || has_pos_[1] || has_pos_[2]) {
    double e2 = 0;
    for (int i = 0; i < 3; ++i) {
      if (!has_pos_[i]) continue;
      const double e = s.s[2 * i] - s.pos_ref[i];  // x, y, z sit at 0, 2, 4
      e2 += e * e;
    }
    pos_all_ += e2;
    if (s.t >= duration_s_ / 2) {
      pos_late_ += e2;
      ++pos_n_late_;
    }
    if (std::sqrt(e2) >= 0.05) pos_last_bad_ = s.t;
  }
}

Summary MetricsAccumulator::summary() const {
  Summary out;
  out.sse_interval_s = sse_interval_s_;
  if (n_ == 0) return out;
  out.t_end = last_t_;
  const double n = static_cast<double>(n_);
  out.control_effort = std::sqrt(effort_ / (4.0 * n)) / hover_speed_;
  for (int k = 0; k < 6; ++k) {
    const Axis& m = axes_[k];
    if (!m.active) continue;
    const AxisDef& a = kAxes[k];
    AxisMetrics r;
    r.axis = a.name;
    r.sse = m.sum2;
    r.max_abs_error = m.max_abs;
    r.rmse = std::sqrt(m.sum2 / n);
    if (m.late_n > 0) r.steady_state_error = m.late_sum / static_cast<double>(m.late_n);
    if (m.step) {
      r.overshoot_pct = 100.0 * m.peak / std::abs(m.step_size);
      const bool settled = std::abs(last_s_[a.state_index] - m.target) <= m.band;
      if (settled) r.settling_time_s = m.last_out < 0 ? 0.0 : m.last_out + sse_interval_s_;
    }
    out.axes.push_back(r);
  }
  if (has_pos_[0] || has_pos_[1] || has_pos_[2]) {
    out.rmse_pos = std::sqrt(pos_all_ / n);
    if (pos_n_late_ > 0)
      out.rmse_pos_last_half = std::sqrt(pos_late_ / static_cast<double>(pos_n_late_));
    double e2 = 0;
    for (int i = 0; i < 3; ++i)
      if (has_pos_[i]) {
        const double e = last_s_[2 * i] - last_pos_ref_[i];
        e2 += e * e;
      }
    if (std::sqrt(e2) < 0.05)
      out.time_to_track_s = pos_last_bad_ < 0 ? 0.0 : pos_last_bad_ + sse_interval_s_;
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
                 {"steady_state_error", opt(a.steady_state_error)},
                 {"sse", a.sse},
                 {"sse_interval_s", s.sse_interval_s}};
  }
  j["rmse_pos"] = opt(s.rmse_pos);
  j["rmse_pos_last_half"] = opt(s.rmse_pos_last_half);
  j["time_to_track_s"] = opt(s.time_to_track_s);
  j["control_effort"] = s.control_effort;
  j["mpc_steps"] = s.mpc_steps;
  if (s.mpc_steps > 0)
    j["sample_time_us"] = {
        {"p50", s.sample_p50_us}, {"p99", s.sample_p99_us}, {"max", s.sample_max_us}};
  if (!s.learned_model.empty())
    j["learned_model"] = {{"file", s.learned_model}, {"fnv1a64", s.learned_model_digest}};
  j["rotor_clamp_count"] = s.rotor_clamp_count;
  j["asin_clip_count"] = s.asin_clips;
  j["tilt_limit_count"] = s.tilt_limited;
  if (s.qp_solves > 0)
    j["qp"] = {
        {"solves", s.qp_solves},
        {"iterations_max", s.qp_iterations_max},
        {"status_counts",
         {{"solved", s.qp_solved},
          {"iteration_limit", s.qp_iteration_limit},
          {"softened", s.qp_softened},
          {"infeasible", s.qp_infeasible}}},
        {"constraint_active_fraction", s.constraint_active_fraction},
        {"solve_time_us",
         {{"p50", s.qp_solve_p50_us}, {"p99", s.qp_solve_p99_us}, {"max", s.qp_solve_max_us}}}};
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
