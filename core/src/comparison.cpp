#include "quadtrack/comparison.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>

#include "quadtrack/metrics.h"
#include "quadtrack/simulation.h"
#include "quadtrack/work_pool.h"

namespace quadtrack {

const std::vector<std::string>& comparisonMismatch() {
  static const std::vector<std::string> m = {"plant.mass=1.3", "plant.drag=[0.3,0.3,0.3]",
                                             "environment.wind.constant=[1.5,0,0]"};
  return m;
}

namespace {
struct Case {
  std::string reference, plant, controller;
  Scenario sc;
};

ComparisonRow flyCase(const Case& c) {
  ComparisonRow row;
  row.reference = c.reference;
  row.plant = c.plant;
  row.controller = c.controller;
  Simulation sim(c.sc);
  sim.run();
  const Summary s = summarize(sim, 0);
  row.status = toString(sim.status());
  row.rmse_last_half_m = s.rmse_pos_last_half.value_or(NAN);
  row.control_effort = s.control_effort;
  row.sample_p50_us = s.sample_p50_us;
  row.sample_p99_us = s.sample_p99_us;
  double worst = 0;
  for (const Sample& smp : sim.metricSamples())
    if (smp.t >= c.sc.duration_s / 2) {
      const Eigen::Vector3d e(smp.s[ix::x] - smp.pos_ref.x(), smp.s[ix::y] - smp.pos_ref.y(),
                              smp.s[ix::z] - smp.pos_ref.z());
      worst = std::max(worst, e.norm());
    }
  row.max_error_last_half_m = worst;
  return row;
}
}  // namespace

Comparison nmpcComparison(const ComparisonOptions& o) {
  Comparison out;
  auto progress = [&](const std::string& s) {
    if (o.progress) o.progress(s);
  };
  // One model per plant, learned from the circle flown by the NMPC.
  std::shared_ptr<const LearnedModel> models[2];
  const auto t0 = std::chrono::steady_clock::now();
  for (int p = 0; p < 2; ++p) {
    progress(std::string("learning the model correction, ") + (p ? "mismatch" : "nominal"));
    Scenario sc = *preset("mpc-circle");
    sc.controller = ControllerType::kNmpc;
    if (p) sc = applyOverrides(sc, comparisonMismatch());
    LearnResult r = learnModel(sc, o.learn);
    (p ? out.mismatch_model : out.nominal_model) = r.model.info;
    models[p] = std::make_shared<const LearnedModel>(std::move(r.model));
  }
  out.learn_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::vector<Case> cases;
  const std::pair<const char*, const char*> refs[] = {
      {"circle", "mpc-circle"}, {"helix", "mpc-helix"}, {"figure8", "mpc-figure8"}};
  for (const auto& ref_preset : refs)
    for (int p = 0; p < 2; ++p) {
      // (A plain pair, not a structured binding: the lambda below captures the name, which
      // clang before 16 refuses for a binding.)
      const std::string ref = ref_preset.first;
      Scenario base = *preset(ref_preset.second);
      base.duration_s = o.duration_s;
      if (p) base = applyOverrides(base, comparisonMismatch());
      const char* plant = p ? "mismatch" : "nominal";
      auto add = [&](const char* label, ControllerType c, bool observer, bool learned) {
        Scenario s = base;
        s.controller = c;
        if (observer) {
          s.mpc.disturbance_model = DisturbanceModel::kInputStep;
          s.nmpc.disturbance_model = DisturbanceModel::kInputStep;
        }
        if (learned) {
          s.mpc.learned_feedforward = c == ControllerType::kMpc;
          s.nmpc.learned = models[p];
          s.nmpc.learned_model = s.nmpc.learned_loaded = p ? "mismatch model" : "nominal model";
        }
        cases.push_back({ref, plant, label, std::move(s)});
      };
      add("E-SSPC (thesis)", ControllerType::kMpc, false, false);
      add("E-SSPC + observer", ControllerType::kMpc, true, false);
      add("E-SSPC + learned feed-forward", ControllerType::kMpc, false, true);
      add("NMPC (RTI)", ControllerType::kNmpc, false, false);
      add("NMPC + observer", ControllerType::kNmpc, true, false);
      add("NMPC + learned model", ControllerType::kNmpc, false, true);
      add("NMPC + learned + observer", ControllerType::kNmpc, true, true);
    }
  progress("flying " + std::to_string(cases.size()) + " comparison runs");
  out.rows.resize(cases.size());
  WorkPool::shared().run(static_cast<int>(cases.size()), [&](int i, int) {
    try {
      out.rows[static_cast<std::size_t>(i)] = flyCase(cases[static_cast<std::size_t>(i)]);
    } catch (const std::exception& e) {
      const Case& c = cases[static_cast<std::size_t>(i)];
      ComparisonRow& r = out.rows[static_cast<std::size_t>(i)];
      r.reference = c.reference;
      r.plant = c.plant;
      r.controller = c.controller;
      r.status = std::string("invalid: ") + e.what();
    }
  });
  return out;
}

std::string comparisonMarkdown(const Comparison& c) {
  std::string s =
      "| reference | plant | controller | last-half RMSE [m] | last-half max error [m] | "
      "control effort | sample p50 / p99 [us] |\n|---|---|---|---|---|---|---|\n";
  char buf[256];
  for (const ComparisonRow& r : c.rows) {
    std::snprintf(buf, sizeof buf, "| %s | %s | %s | %.2e | %.2e | %.4f | %.1f / %.1f |\n",
                  r.reference.c_str(), r.plant.c_str(), r.controller.c_str(), r.rmse_last_half_m,
                  r.max_error_last_half_m, r.control_effort, r.sample_p50_us, r.sample_p99_us);
    s += buf;
    if (r.status != "finished") s += "|   | (" + r.status + ") | | | | | |\n";
  }
  return s;
}

}  // namespace quadtrack
