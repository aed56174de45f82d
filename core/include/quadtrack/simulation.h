#pragma once
/// \file simulation.h
/// The simulator, split as Drake splits it:
///   - a Scenario is the immutable description a user edits;
///   - a System is that description built for stepping (plant coefficients, controllers with
///     their prediction matrices, sample ratios); it is const during a tick;
///   - a Context is the mutable state of one run: t, the plant state, every controller memory,
///     the held (zero-order-hold) inputs and the counters;
///   - the Simulation owns the three, the plant integrator and the event schedule (timed
///     changes of the scenario and live edits), and logs the run.
///
/// Step order of one controller tick k, t_k = k Ts (Ts = Scenario::controllerPeriod()):
///   1. Changes due at this boundary are applied as one transaction: first a pending live edit,
///      then the scenario's events due at t_k (the first tick at or after their t). Exactly what
///      their update class names is rebuilt (controller, integrator); the plant state and the
///      controller memories are kept, so a change is bumpless.
///   2. If t_k is an MPC sample (k mod (dt/Ts) == 0): the E-SSPC computes U1, phi_r, theta_r,
///      which are then held (zero-order hold) until the next MPC sample.
///   3. Controller sample: the PID loops (set point) or the attitude loops (MPC) compute the
///      commanded U1..U4; open loop keeps its fixed rotor speeds.
///   4. Rotors: inverse mixer (3.6), W_i^2 clamped to the speed limits, U recomputed (3.4).
///      The commanded rotor speeds are held constant over [t_k, t_k+1].
///   5. If t_k is a log instant: record a Sample (the state at t_k and what is held from t_k).
///   6. Integrate the plant from t_k to t_k+1 (adaptive Dormand-Prince or RK4); no step ever
///      crosses a controller sample. An integrator that cannot go on (a non-finite derivative,
///      a step-size underflow) ends the run as diverged at t_k, with the reason.
///   7. Check for divergence on the new state (non-finite; closed loop: flipped or too far).
///
/// Beyond the thesis (docs/model.md §13), each off by default: before step 2 the turbulence
/// advances when t_k is one of its samples (held until the next), and the controllers are
/// given the measurement (the true state delayed and with noise) instead of the true state;
/// in step 6 the plant is the extended one of plant.h (the simulated vehicle `plant`, rotor
/// lag, drag, wind) whenever Scenario::idealPlant() is false. Divergence is judged on the true
/// state.
/// The run ends at t = duration (a final Sample is logged when duration is on the log grid) or
/// at divergence (the log then ends at the last grid instant before it).

#include <chrono>
#include <cmath>
#include <string>
#include <vector>

#include "quadtrack/controllers.h"
#include "quadtrack/dynamics.h"
#include "quadtrack/environment.h"
#include "quadtrack/integrator.h"
#include "quadtrack/latency.h"
#include "quadtrack/parameters.h"
#include "quadtrack/plant.h"
#include "quadtrack/scenario.h"

namespace quadtrack {

/// One logged instant: the CSV row.
struct Sample {
  double t;
  State s;
  Eigen::Vector3d pos_ref;    ///< NaN where no controller tracks it
  Eigen::Vector3d euler_ref;  ///< NaN where no controller tracks it
  Vec4 omega;                 ///< rotor speeds [rad/s] (the actual ones when they lag)
  Commands U;                 ///< applied U1..U4 (recomputed from the clamped speeds)
  // Beyond the thesis; written to the CSV only when the scenario uses them (output.h).
  Eigen::Vector3d wind = Eigen::Vector3d::Zero();  ///< wind velocity at t, world frame [m/s]
  Vec4 omega_cmd = Vec4::Zero();                   ///< commanded rotor speeds [rad/s]
  State meas = State::Zero();                      ///< what the controllers saw at t
};

/// Receives the samples of a streamed run as they are logged, instead of the in-memory log: what
/// keeps a headless run's memory independent of its duration. Called on the simulation's thread,
/// inside advance(); a sample on both grids (log and metric) is passed to both.
class SampleSink {
 public:
  virtual ~SampleSink() = default;
  /// A row on the log_interval grid.
  virtual void logged(const Sample& s) = 0;
  /// A sample on the sse_interval grid.
  virtual void metric(const Sample& s) = 0;
  /// The E-SSPC's predicted horizon at an MPC sample (only with Simulation::keepPredictions).
  virtual void predicted(const MpcPrediction& /*p*/) {}
};

enum class RunStatus { kRunning, kFinished, kDiverged };
const char* toString(RunStatus s);

/// How many rows a run of duration_s logs every interval_s: the grid instants j * interval in
/// [0, duration] (the 1e-9 keeps a duration that is a multiple of the interval but for rounding
/// on the grid). A double, so that even a description validation would refuse gives a number
/// (the size checks of the CLI and of the window's flights ahead call it before validating).
inline double loggedRows(double duration_s, double interval_s) {
  return std::floor(duration_s / interval_s + 1e-9) + 1;
}

/// A description built for stepping. Rebuilt in parts when a change's update class says so.
class System {
 public:
  explicit System(const Scenario& sc);
  /// Replaces the description; rebuilds the controllers and the plant coefficients when
  /// `controllers` (the sample grid and the logging never change here: they need a Reset).
  void update(const Scenario& sc, bool controllers);

  const Scenario& scenario() const { return sc_; }
  double Ts() const { return Ts_; }
  /// Controller ticks per sample of the predictive controller in use (mpc.dt or nmpc.dt).
  long mpcRatio() const { return n_mpc_; }
  /// Of the simulated vehicle (plantVehicle()).
  const RigidBodyCoefficients& coefficients() const { return coeffs_; }
  const PidSetpointController& pid() const { return pid_; }
  const MpcController& mpc() const { return mpc_; }
  const NmpcController& nmpc() const { return nmpc_; }
  /// The simulated vehicle: the scenario's vehicle with its plant overrides.
  const VehicleParams& plantVehicle() const { return plant_; }
  /// Scenario::idealPlant() of the description in force.
  bool idealPlant() const { return ideal_; }
  const WindField& wind() const { return wind_; }

 private:
  void build();
  void buildPlant();  ///< the simulated vehicle, its coefficients and the wind
  Scenario sc_;
  double Ts_ = 1e-3;
  long n_mpc_ = 1;
  VehicleParams plant_;
  bool ideal_ = true;
  WindField wind_;
  RigidBodyCoefficients coeffs_{VehicleParams{}};
  PidSetpointController pid_;
  MpcController mpc_;
  NmpcController nmpc_;
};

/// The mutable state of one run.
struct Context {
  double t = 0;
  long k = 0;  ///< controller ticks done
  State x = State::Zero();
  PidSetpointMemory pid;
  MpcMemory mpc;
  NmpcMemory nmpc;
  ControlOutput held_out;    ///< what the controllers commanded at the last tick
  RotorCommand held_rotors;  ///< rotor speeds held over the current interval
  ControlCounters counters;
  long rotor_clamps = 0;
  /// Rotor speeds of the plant [rad/s]: states when they lag, else the commanded ones.
  Vec4 omega = Vec4::Zero();
  TurbulenceState turbulence;
  SensorModel sensors;
  RunStatus status = RunStatus::kRunning;
  std::string reason;  ///< why a run diverged
};

/// The plant integrator behind one interface: advances the state from t0 to exactly t1 under
/// the held input, may shrink or reject steps inside, and counts like ode45.
class PlantIntegrator {
 public:
  explicit PlantIntegrator(const IntegratorSettings& s = {});
  /// New settings at a tick boundary: the counters carry on; Dormand-Prince keeps its step
  /// proposal unless it was not the method in use.
  void configure(const IntegratorSettings& s);
  StepStatus integrate(const QuadrotorOde& ode, double t0, double t1, State& x);
  /// The extended plant (rotor lag, drag, wind): its own integrators of the 16 states, with
  /// the same settings; a switch between the two plants starts the other's step control afresh.
  StepStatus integrate(const ExtendedQuadrotorOde& ode, double t0, double t1, PlantState& z);
  /// Counters summed over both methods (a run may switch between them).
  IntegratorStats stats() const;

 private:
  IntegratorMethod method_;
  DormandPrince45<12> dopri_;
  Rk4<12> rk4_;
  DormandPrince45<16> ext_dopri_;
  Rk4<16> ext_rk4_;
  bool last_extended_ = false;
};

/// One change of the description during a run, as it was applied.
struct AppliedChange {
  long tick = 0;       ///< it took effect at the start of this tick
  double t = 0;        ///< = tick * Ts
  std::string source;  ///< "live edit" or "events[i]"
  std::vector<ParamDiff> diffs;
};

class Simulation {
 public:
  /// Throws InputError when the scenario is not valid (in every build type).
  explicit Simulation(const Scenario& scenario);
  /// A streamed run: every sample goes to `sink` (which must outlive the run) and nothing is
  /// kept: log() and metricSamples() stay empty, and of the MPC solve times only the last one.
  Simulation(const Scenario& scenario, SampleSink* sink);

  /// Resumes a run at `ctx` (its tick, time, state and controller memories) with `integrator`
  /// (its counters and step proposal) under the description `scenario`: what a change at
  /// ctx.t does, built by hand. Events before ctx.t are taken as applied; the log starts at
  /// ctx.k. Throws InputError when the scenario is not valid.
  Simulation(const Scenario& scenario, const Context& ctx, const PlantIntegrator& integrator);

  /// Back to t = 0 with the description the run started from.
  void reset();

  /// A live edit: `edited` is the editor's whole description. The fields that differ from the
  /// last description sent (or the start) are applied at the next tick boundary as one
  /// transaction, keeping the state and the controller memories (bumpless live tuning).
  /// Returns the problems: changes that need a Reset (they wait for it; the others go ahead),
  /// or an invalid result (then nothing is scheduled).
  Issues scheduleUpdate(const Scenario& edited);

  /// Runs at most max_ticks controller ticks; stops early when finished or diverged.
  RunStatus advance(long max_ticks);
  /// Runs to the end.
  RunStatus run() { return advance(-1); }

  RunStatus status() const { return ctx_.status; }
  const std::string& reason() const { return ctx_.reason; }
  double time() const { return ctx_.t; }
  long ticks() const { return ctx_.k; }
  const State& state() const { return ctx_.x; }
  const Context& context() const { return ctx_; }
  const PlantIntegrator& integrator() const { return integrator_; }
  /// The description in force now (after the changes applied so far).
  const Scenario& scenario() const { return sys_.scenario(); }
  /// The description the run started from.
  const Scenario& initialScenario() const { return initial_; }
  /// Every change applied so far, in order.
  const std::vector<AppliedChange>& appliedChanges() const { return applied_; }
  /// Why the last live edit or event could not be applied at its tick (empty when it was).
  const std::string& lastRejection() const { return rejection_; }

  /// Full-resolution log at log_interval (what has not been taken with takeLog()).
  const std::vector<Sample>& log() const { return log_; }
  /// Moves the samples logged since the last call to the end of `out` (for a consumer that
  /// keeps its own history, e.g. the desktop worker). Keeps the log's capacity.
  void takeLog(std::vector<Sample>& out);
  /// Rows logged so far, taken or not.
  long rowsLogged() const { return rows_logged_; }
  /// Samples at sse_interval (the same vector as log() when the intervals are equal).
  const std::vector<Sample>& metricSamples() const { return same_grid_ ? log_ : metric_log_; }

  const ControlCounters& counters() const { return ctx_.counters; }
  long rotorClampCount() const { return ctx_.rotor_clamps; }
  IntegratorStats integratorStats() const { return integrator_.stats(); }
  /// Wall time of each MPC sample [ns], in order (empty for a streamed run).
  const std::vector<double>& mpcSolveNs() const { return mpc_ns_; }
  /// Wall times of the constrained E-SSPC's QP solves so far (both subsystems; empty without
  /// constraints), in constant memory: kept for streamed runs too.
  const LatencyHistogram& qpSolveTimes() const { return qp_times_; }
  /// Wall time of every sample of the predictive controller (E-SSPC or NMPC), streamed runs
  /// included.
  const LatencyHistogram& sampleTimes() const { return sample_times_; }
  /// Wall time of the last MPC sample [ns] (0 before the first).
  double lastMpcSolveNs() const { return last_mpc_ns_; }
  const MpcController& mpcController() const { return sys_.mpc(); }
  /// Keeps the E-SSPC's predicted horizon of every MPC sample from now on (off by default: it
  /// costs the prediction's matrix products and, kept in memory, a copy per sample). A streamed
  /// run passes each to the sink instead.
  void keepPredictions(bool on) { keep_predictions_ = on; }
  /// The predictions kept (what has not been taken with takePredictions()).
  const std::vector<MpcPrediction>& predictions() const { return predictions_; }
  /// Moves the predictions kept since the last call to the end of `out`.
  void takePredictions(std::vector<MpcPrediction>& out);
  /// Tick at which the last change took effect (-1: none yet).
  long lastUpdateTick() const { return applied_.empty() ? -1 : applied_.back().tick; }

 private:
  void tick();
  /// After a sample of the predictive controller (E-SSPC or NMPC) that started at t0: records
  /// its wall time and hands its predicted horizon on; returns the time [ns].
  double predictiveSampleDone(std::chrono::steady_clock::time_point t0);
  void applyDueChanges();
  void record(std::vector<Sample>& into, long& counter, bool metric) const;
  void checkDivergence();
  void diverge(std::string why);
  /// The reference at t, evaluated once per instant (divergence check and next tick share it).
  const ReferenceSample& referenceNow();

  Scenario initial_;
  System sys_;
  Context ctx_;
  PlantIntegrator integrator_;

  // Event schedule: the scenario's events in time order with the tick each applies at.
  std::vector<ScenarioEvent> events_;
  std::vector<long> event_ticks_;
  std::size_t next_event_ = 0;
  // A pending live edit: the fields to copy from `pending_from_` at the next tick;
  // `last_sent_` is the editor's description the last edit was computed against.
  Scenario last_sent_;
  Scenario pending_from_;
  std::vector<ParamRef> pending_;
  std::vector<AppliedChange> applied_;
  std::string rejection_;

  long n_log_ = 1, n_metric_ = 1, n_turb_ = 1;
  long rows_expected_ = 0, metric_rows_expected_ = 0;
  long rows_logged_ = 0, metric_rows_logged_ = 0;
  bool same_grid_ = true;

  std::vector<Sample> log_, metric_log_;
  std::vector<double> mpc_ns_;
  double last_mpc_ns_ = 0;
  LatencyHistogram qp_times_;
  LatencyHistogram sample_times_;
  SampleSink* sink_ = nullptr;
  bool keep_predictions_ = false;
  MpcPrediction prediction_;
  std::vector<MpcPrediction> predictions_;
  EulerTrig trig_;  // a cache of sin/cos (bit-identical either way, dynamics.h)
  ReferenceSample ref_now_;
  double ref_now_t_ = -1;
};

}  // namespace quadtrack
