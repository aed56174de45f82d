#pragma once
// The worker that owns the core Simulation on its own QThread. The UI thread never runs the
// simulation: it sends commands through queued slot calls, and the worker hands samples back
// through a mutex-protected buffer plus one queued signal per batch (PlotJuggler's pattern).

#include <QElapsedTimer>
#include <QObject>
#include <QString>
#include <QTimer>
#include <atomic>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "flight_ahead.h"
#include "quadtrack/run_history.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

namespace quadtrack::ui {

/// What the status bar shows and whose samples these are; copied out under the lock with the
/// samples, so a batch and its run always travel together. Everything that describes a run
/// (plots, metrics, pins, exports, "differs") reads the run's own description from here, never
/// the editor's.
struct WorkerStatus {
  RunStatus status = RunStatus::kRunning;
  bool running = false;        ///< advancing (not paused)
  double t = 0;                ///< simulation time [s]
  double realtime_factor = 0;  ///< measured over the last ~0.5 s
  double last_mpc_us = 0;      ///< wall time of the last MPC sample
  long ticks = 0;
  long rotor_clamp_count = 0;    ///< controller samples with a clamped rotor so far
  long last_update_tick = -1;    ///< tick at which the last live change took effect
  std::string reason;            ///< for diverged runs
  std::string rejected;          ///< last live change that could not be applied, and why
  long run_id = 0;               ///< increments with every new run (load, reset, instant run)
  long instant_generation = -1;  ///< the what-if request this run answers (-1: a normal run)
  /// The window's load() this run follows (its load_generation argument): runs of a replaced
  /// description carry an older one, whichever the window has seen.
  long load_generation = 0;
  /// The description the run started from, and the one in force now (after live edits and
  /// events); both immutable, shared with every batch of the run.
  std::shared_ptr<const Scenario> scenario;
  std::shared_ptr<const Scenario> current;
  long changes_applied = 0;  ///< live edits and events applied so far
};

/// The rows of a what-if run while it is being flown (SimulationWorker::takeStaged()): the
/// window's thread is idle then, so it decimates and stores them before the run is handed
/// over, and only the rest is left for the hand-over. The hand-over's batch still carries
/// every row of the run: the staged rows are a prefix of it that the window may skip.
struct StagedRows {
  long generation = -1;      ///< the what-if request the rows belong to (-1: none being flown)
  long load_generation = 0;  ///< as WorkerStatus::load_generation
  std::vector<Sample> rows;
  /// The description of the run they belong to (its WorkerStatus::scenario at the hand-over).
  std::shared_ptr<const Scenario> scenario;
};

class SimulationWorker : public QObject {
  Q_OBJECT
 public:
  explicit SimulationWorker(QObject* parent = nullptr);
  ~SimulationWorker() override;

  /// Called from the UI thread: moves the samples produced since the last call into `out`
  /// and copies the status. Cheap: swaps a vector under the lock.
  void take(std::vector<Sample>& out, WorkerStatus& status);
  /// The same, with the E-SSPC's predicted horizons of the MPC samples since the last call
  /// (every run of the window keeps them: the Analysis dock and the prediction lines read them).
  void take(std::vector<Sample>& out, WorkerStatus& status,
            std::vector<MpcPrediction>& predictions);

  /// Called from the UI thread: copies of the rows of the what-if run being flown that were
  /// produced since the last call, in order (their generation -1 and no rows when no what-if
  /// run is being flown). Cheap: swaps a vector under the lock.
  void takeStaged(StagedRows& out);
  /// Turns the early copies off or on (for tests and the bench; on by default). Thread-safe.
  void setStaging(bool on) { staging_.store(on); }

  /// Pacing value for "as fast as possible".
  static constexpr double kAsFastAsPossible = 0;

 public slots:
  /// Replaces the run with a new scenario at t = 0 (paused). `load_generation` (the caller's
  /// count of its loads) is echoed in every status from then on, reset and what-if runs
  /// included, so that the caller can tell the rows of a replaced description from the new.
  void load(const quadtrack::Scenario& scenario, long load_generation = 0);
  void start();
  void pause();
  /// Advances one log interval and pauses.
  void step();
  void reset();
  /// Real-time multiple (1, 2, 5, ...); kAsFastAsPossible for no pacing.
  void setPacing(double factor);
  /// Pauses when the simulation time reaches t (<= 0: no such stop).
  void setStopAt(double t);
  /// A parameter change: applied at the next controller sample when compatible.
  void update(const quadtrack::Scenario& scenario);
  /// Instant what-if: simulates `scenario` from t = 0 to its end in one go and publishes the
  /// whole run. A request that is already stale when the worker gets to it is skipped. A run
  /// superseded while it is being flown (the slider moved on) is finished and published when
  /// it will be done within finishSupersededWithin() (estimated from its progress so far), else
  /// abandoned: during a continuous drag the plots then follow the slider at the rate of the
  /// re-simulation (measured on the 40 s circle with a value every 16 ms: 0 runs drawn during
  /// a 2 s drag when every superseded run was abandoned), and a long run does not hold up the
  /// newest value. A run flown ahead for this description (flyAhead()) is taken over instead of
  /// flown from t = 0. `key` is FlightAhead::key(scenario) when the caller has it (else it is
  /// computed here).
  void runInstant(const quadtrack::Scenario& scenario, long generation,
                  const std::string& key = {});

 public:
  /// Called from the UI thread before posting runInstant(): marks older requests stale.
  void requestGeneration(long generation) { latest_generation_.store(generation); }
  long instantRunsAbandoned() const { return abandoned_.load(); }
  /// The generation of the what-if run being flown, -1 when none (for tests).
  long instantRunning() const { return running_generation_.load(); }
  /// A superseded what-if run is finished when at most this much of it is left [ms]; 0
  /// abandons every superseded run, infinity finishes every one. Thread-safe.
  void setFinishSupersededWithin(double ms) { finish_superseded_ms_.store(ms); }
  double finishSupersededWithin() const { return finish_superseded_ms_.load(); }
  static constexpr double kFinishSupersededMs = 60;

  /// Called from the UI thread with every what-if request, after posting it: keeps the flight
  /// of the request (key `request_key`) for runInstant() to take and flies `next`, the value
  /// the gesture in progress is expected to give next, ahead on a thread of its own
  /// (flight_ahead.h). No `next`: the flights of other guesses are dropped. Thread-safe.
  void flyAhead(const std::string& request_key, const std::optional<Scenario>& next) {
    if (fly_ahead_.load()) ahead_.plan(request_key, next);
  }
  /// Flying ahead on (the default) or off (every flight dropped). Thread-safe.
  void setFlyAhead(bool on) {
    fly_ahead_.store(on);
    if (!on) ahead_.clear();
  }
  bool flyAheadOn() const { return fly_ahead_.load(); }
  /// The longest run flown ahead [rows]: 1 000 s of the circle's 0.01 s rows, ~37 MB a flight
  /// (a longer what-if is not instant, and its flights would double the history's memory).
  static constexpr std::size_t kFlyAheadMaxRows = 100001;
  /// The flights' scheduling (FlightAhead::Priority), before the first flight.
  void setFlyAheadPriority(FlightAhead::Priority p) { ahead_.setPriority(p); }
  const FlightAhead& ahead() const { return ahead_; }

 signals:
  /// Emitted once per batch when the buffer goes from empty to non-empty.
  void samplesReady();
  /// Rows of the what-if run being flown are waiting in takeStaged() (once until taken).
  void stagedReady();
  /// Finished, diverged, paused or started.
  void stateChanged();

 private:
  void chunk();
  void publish(bool state_changed);
  /// A new run: its id and its description, published with its first batch.
  void beginRun(std::unique_ptr<Simulation> sim, long instant_generation,
                std::shared_ptr<const Scenario> description = nullptr);

  std::unique_ptr<Simulation> sim_;
  std::shared_ptr<const Scenario> run_scenario_, run_current_;
  std::size_t run_changes_ = 0;
  QTimer* timer_ = nullptr;
  double pacing_ = 1.0;
  double stop_at_ = -1;
  bool running_ = false;
  PacingClock pacing_clock_;
  // Real-time factor over a sliding window.
  QElapsedTimer rtf_wall_;
  double rtf_t0_ = 0;
  double rtf_ = 0;

  std::atomic<long> latest_generation_{-1};
  std::atomic<long> abandoned_{0};
  std::atomic<long> running_generation_{-1};
  std::atomic<double> finish_superseded_ms_{kFinishSupersededMs};
  long run_id_ = 0;
  long instant_generation_ = -1;
  long load_generation_ = 0;

  std::mutex mutex_;
  std::vector<Sample> buffer_;
  std::vector<MpcPrediction> pred_buffer_;
  WorkerStatus status_;
  bool signal_pending_ = false;
  // The what-if run being flown: copies of its rows for takeStaged().
  std::atomic<bool> staging_{true};
  StagedRows staged_;
  bool staged_signal_pending_ = false;
  // Flights of the next what-if value, on their own thread.
  std::atomic<bool> fly_ahead_{true};
  FlightAhead ahead_{kFlyAheadMaxRows};
};

}  // namespace quadtrack::ui

Q_DECLARE_METATYPE(quadtrack::Scenario)
