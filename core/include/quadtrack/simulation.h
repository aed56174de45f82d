#pragma once
/// \file simulation.h
/// The simulation loop. A Scenario is the immutable description; a Simulation holds the mutable
/// state (time, plant state, integrator proposal, controller memory, logs), like Drake's
/// System/Context split.
///
/// Step order of one controller tick k, t_k = k Ts (Ts = Scenario::controllerPeriod()):
///   1. Apply a pending description change (live tuning takes effect at this boundary).
///   2. If t_k is an MPC sample (k mod (dt/Ts) == 0): the E-SSPC computes U1, phi_r, theta_r,
///      which are then held (zero-order hold) until the next MPC sample.
///   3. Controller sample: the PID loops (set point) or the attitude loops (MPC) compute the
///      commanded U1..U4; open loop keeps its fixed rotor speeds.
///   4. Rotors: inverse mixer (3.6), W_i^2 clamped to the speed limits, U recomputed (3.4).
///      The rotor speeds are held constant over [t_k, t_k+1].
///   5. If t_k is a log instant: record a Sample (the state at t_k and what is held from t_k).
///   6. Integrate the plant from t_k to t_k+1 (adaptive Dormand-Prince or RK4); no step ever
///      crosses a controller sample.
///   7. Check for divergence on the new state (non-finite; closed loop: flipped or too far).
/// The run ends at t = duration (a final Sample is logged when duration is on the log grid) or
/// at divergence (the log then ends at the last grid instant before it).

#include <chrono>
#include <string>
#include <vector>

#include "quadtrack/controllers.h"
#include "quadtrack/dynamics.h"
#include "quadtrack/integrator.h"
#include "quadtrack/scenario.h"

namespace quadtrack {

/// One logged instant: the CSV row.
struct Sample {
  double t;
  State s;
  Eigen::Vector3d pos_ref;    ///< NaN where no controller tracks it
  Eigen::Vector3d euler_ref;  ///< NaN where no controller tracks it
  Vec4 omega;                 ///< applied rotor speeds [rad/s]
  Commands U;                 ///< applied U1..U4 (recomputed from the clamped speeds)
};

enum class RunStatus { kRunning, kFinished, kDiverged };
const char* toString(RunStatus s);

class Simulation {
 public:
  /// Precondition: scenario.validate() is empty (asserted).
  explicit Simulation(const Scenario& scenario);

  /// Back to t = 0 with the current description.
  void reset();

  /// Schedules a new description for the next tick boundary, keeping the state and the
  /// controller memory (bumpless live tuning). Only parameter values may change: the controller
  /// type and the sample periods must stay; otherwise the issues say why and nothing changes.
  Issues scheduleUpdate(const Scenario& scenario);

  /// Runs at most max_ticks controller ticks; stops early when finished or diverged.
  RunStatus advance(long max_ticks);
  /// Runs to the end.
  RunStatus run() { return advance(-1); }

  RunStatus status() const { return status_; }
  const std::string& reason() const { return reason_; }
  double time() const { return t_; }
  long ticks() const { return k_; }
  const State& state() const { return x_; }
  const Scenario& scenario() const { return sc_; }

  /// Full-resolution log at log_interval (what has not been taken with takeLog()).
  const std::vector<Sample>& log() const { return log_; }
  /// Moves the samples logged since the last call to the end of `out` (for a consumer that
  /// keeps its own history, e.g. the desktop worker). Keeps the log's capacity.
  void takeLog(std::vector<Sample>& out);
  /// Rows logged so far, taken or not.
  long rowsLogged() const { return rows_logged_; }
  /// Samples at sse_interval (the same vector as log() when the intervals are equal).
  const std::vector<Sample>& metricSamples() const { return same_grid_ ? log_ : metric_log_; }

  const ControlCounters& counters() const { return counters_; }
  long rotorClampCount() const { return rotor_clamps_; }
  IntegratorStats integratorStats() const;
  /// Wall time of each MPC sample [ns], in order.
  const std::vector<double>& mpcSolveNs() const { return mpc_ns_; }
  const MpcController& mpcController() const { return mpc_; }
  /// Description in force when the tick at index `tick` ran: the update log, for live tuning.
  long lastUpdateTick() const { return last_update_tick_; }

 private:
  void configure();
  void tick();
  void record(std::vector<Sample>& into, long& counter) const;
  void checkDivergence();
  /// The reference at t_, evaluated once per instant (divergence check and next tick share it).
  const ReferenceSample& referenceNow();

  Scenario sc_;
  Scenario pending_;
  bool has_pending_ = false;
  long last_update_tick_ = -1;

  double Ts_ = 1e-3;
  long n_mpc_ = 1, n_log_ = 1, n_metric_ = 1;
  long rows_expected_ = 0, metric_rows_expected_ = 0;
  long rows_logged_ = 0, metric_rows_logged_ = 0;
  bool same_grid_ = true;

  RigidBodyCoefficients coeffs_{VehicleParams{}};
  EulerTrig trig_;
  PidSetpointController pid_;
  MpcController mpc_;
  DormandPrince45<12> dopri_;
  Rk4<12> rk4_;

  // Mutable state.
  double t_ = 0;
  long k_ = 0;
  State x_;
  RunStatus status_ = RunStatus::kRunning;
  std::string reason_;
  PidSetpointMemory pid_mem_;
  MpcMemory mpc_mem_;
  ControlOutput held_out_;
  RotorCommand held_rotors_;
  ControlCounters counters_;
  long rotor_clamps_ = 0;
  std::vector<Sample> log_, metric_log_;
  std::vector<double> mpc_ns_;
  ReferenceSample ref_now_;
  double ref_now_t_ = -1;
};

}  // namespace quadtrack
