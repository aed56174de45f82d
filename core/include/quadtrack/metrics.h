#pragma once
/// \file metrics.h
/// Run summary: per-axis error metrics (docs/model.md §11), SSE (5.1) and run counters.

#include <optional>
#include <string>
#include <vector>

#include "quadtrack/simulation.h"

namespace quadtrack {

struct AxisMetrics {
  std::string axis;  ///< "x", "y", "z", "phi", "theta", "psi"
  double rmse = 0;   ///< root mean square of the error
  double max_abs_error = 0;
  double sse = 0;                         ///< (5.1), samples every sse_interval
  std::optional<double> overshoot_pct;    ///< set-point steps only: peak beyond target / step
  std::optional<double> settling_time_s;  ///< set-point steps only: last exit from +-2 % band
  /// Mean signed error (measured - reference) over the last 10 % of the run (t >= 0.9 duration):
  /// the offset a model error leaves (docs/model.md §13.5). Empty when no sample is that late.
  std::optional<double> steady_state_error;
};

/// A change of the description during the run (an event or a live edit), as applied.
struct ChangeRecord {
  double t = 0;  ///< the tick boundary it took effect at [s]
  long tick = 0;
  std::string source;                ///< "event at t = 10 s", "live edit"
  std::vector<std::string> changes;  ///< "vehicle.mass: 1 -> 1.5"
};

struct Summary {
  RunStatus status = RunStatus::kRunning;
  std::string reason;
  double t_end = 0;
  std::vector<AxisMetrics> axes;             ///< axes that have a reference
  std::optional<double> rmse_pos;            ///< Euclidean position error, whole run
  std::optional<double> rmse_pos_last_half;  ///< t >= duration/2
  std::optional<double> time_to_track_s;     ///< error stays < 0.05 m from here on
  double sse_interval_s = 0.01;
  /// RMS deviation of the rotor speeds from hover, relative to hover speed:
  /// sqrt(mean_t(sum_i (W_i - W_H)^2) / 4) / W_H (0 when hovering).
  double control_effort = 0;
  long mpc_steps = 0;
  long rotor_clamp_count = 0;
  long asin_clips = 0;
  long tilt_limited = 0;
  // Constrained E-SSPC (docs/model.md §13.6); all 0 without it.
  long qp_solves = 0, qp_iterations_max = 0;
  long qp_solved = 0, qp_iteration_limit = 0, qp_infeasible = 0, qp_softened = 0;
  /// QP solve wall time [us]: median, 99th percentile and maximum (timing: varies run to run).
  double qp_solve_p50_us = 0, qp_solve_p99_us = 0, qp_solve_max_us = 0;
  /// Wall time of the predictive controller's samples (E-SSPC or NMPC) [us].
  double sample_p50_us = 0, sample_p99_us = 0, sample_max_us = 0;
  /// The NMPC's learned model (nmpc.learned_model) and the FNV-1a digest of the file it read:
  /// a run names the exact model it flew with. Empty without one.
  std::string learned_model, learned_model_digest;
  double constraint_active_fraction = 0;  ///< MPC samples with a binding constraint / all
  long integrator_steps = 0;
  long integrator_rejected = 0;
  long integrator_evaluations = 0;
  std::vector<ChangeRecord> changes_applied;
  double wall_time_s = 0;      ///< the simulation loop alone, no file I/O
  double realtime_factor = 0;  ///< t_end / wall_time_s
};

/// The metrics of a run computed on the fly, one metric sample at a time: memory independent of
/// the duration (what a streamed headless run uses). Feeding it the samples of a stored run gives
/// bit for bit the numbers of summarizeSamples (same sums in the same order).
class MetricsAccumulator {
 public:
  explicit MetricsAccumulator(const Scenario& sc);
  /// One sample on the sse_interval grid, in time order.
  void add(const Sample& s);
  long count() const { return n_; }
  /// The metrics so far (status, counters and timing left default).
  Summary summary() const;

 private:
  struct Axis {
    bool active = false;
    double sum2 = 0, max_abs = 0;
    bool step = false;  // a set-point step: overshoot and settling are measured
    double target = 0, step_size = 0, band = 0, peak = 0, last_out = -1;
    double late_sum = 0;  // signed errors over t >= 0.9 duration
    long late_n = 0;
  };
  double sse_interval_s_, duration_s_, hover_speed_;
  bool setpoint_, angles_;
  long n_ = 0;
  double effort_ = 0;
  Axis axes_[6];
  bool has_pos_[3] = {false, false, false};
  double pos_all_ = 0, pos_late_ = 0, pos_last_bad_ = -1;
  long pos_n_late_ = 0;
  // What the summary reads of the last sample (its time, state and position reference): 128 of
  // its 384 bytes, copied at every add.
  double last_t_ = 0;
  State last_s_ = State::Zero();
  Eigen::Vector3d last_pos_ref_ = Eigen::Vector3d::Zero();
};

/// Metrics of a finished (or diverged) simulation, from its metric samples.
Summary summarize(const Simulation& sim, double wall_time_s);
/// The same, from metrics computed on the fly (a streamed run).
Summary summarize(const Simulation& sim, const MetricsAccumulator& metrics, double wall_time_s);
/// The same, from samples kept elsewhere (taken with Simulation::takeLog()), which must lie
/// on the scenario's sse_interval grid.
Summary summarize(const Simulation& sim, const std::vector<Sample>& samples, double wall_time_s);

/// Metrics of samples alone (axis metrics, position RMSE, time to track, control effort): what
/// a stored or pinned run can be measured by. Status, counters and timing are left default.
Summary summarizeSamples(const Scenario& sc, const std::vector<Sample>& samples);

/// The summary JSON of the headless run (keys as in the README).
std::string summaryToJson(const Summary& s, const std::string& scenario_name);

}  // namespace quadtrack
