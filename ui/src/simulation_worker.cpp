#include "simulation_worker.h"

#include <algorithm>
#include <cmath>

namespace quadtrack::ui {

namespace {
// Work per timer slice: at most ~2 ms of simulation so that commands are picked up promptly.
constexpr long kMaxTicksPerChunk = 4000;
constexpr int kPacedIntervalMs = 5;
}  // namespace

SimulationWorker::SimulationWorker(QObject* parent) : QObject(parent) {
  qRegisterMetaType<quadtrack::Scenario>();
  timer_ = new QTimer(this);
  timer_->setTimerType(Qt::PreciseTimer);
  connect(timer_, &QTimer::timeout, this, &SimulationWorker::chunk);
}

SimulationWorker::~SimulationWorker() = default;

void SimulationWorker::take(std::vector<Sample>& out, WorkerStatus& status) {
  std::lock_guard<std::mutex> lock(mutex_);
  out.swap(buffer_);
  buffer_.clear();
  status = status_;
  signal_pending_ = false;
}

void SimulationWorker::take(std::vector<Sample>& out, WorkerStatus& status,
                            std::vector<MpcPrediction>& predictions) {
  std::lock_guard<std::mutex> lock(mutex_);
  out.swap(buffer_);
  buffer_.clear();
  predictions.swap(pred_buffer_);
  pred_buffer_.clear();
  status = status_;
  signal_pending_ = false;
}

void SimulationWorker::takeStaged(StagedRows& out) {
  out.rows.clear();
  std::lock_guard<std::mutex> lock(mutex_);
  out.generation = staged_.generation;
  out.load_generation = staged_.load_generation;
  out.rows.swap(staged_.rows);
  out.scenario = staged_.scenario;
  staged_signal_pending_ = false;
}

void SimulationWorker::beginRun(std::unique_ptr<Simulation> sim, long instant_generation,
                                std::shared_ptr<const Scenario> description) {
  sim_ = std::move(sim);
  run_scenario_ = description ? std::move(description)
                              : std::make_shared<const Scenario>(sim_->initialScenario());
  run_current_ = run_scenario_;
  run_changes_ = 0;
  ++run_id_;
  instant_generation_ = instant_generation;
  rtf_ = 0;
  std::lock_guard<std::mutex> lock(mutex_);
  buffer_.clear();
  pred_buffer_.clear();
  status_ = WorkerStatus{};  // nothing of the previous run (e.g. a rejected edit) carries over
}

void SimulationWorker::load(const quadtrack::Scenario& scenario, long load_generation) {
  load_generation_ = load_generation;
  ahead_.clear();  // guesses about the description this one replaces
  timer_->stop();
  running_ = false;
  auto sim = std::make_unique<Simulation>(scenario);
  sim->keepPredictions(true);
  beginRun(std::move(sim), -1);
  publish(true);
}

void SimulationWorker::runInstant(const quadtrack::Scenario& scenario, long generation,
                                  const std::string& key) {
  if (generation != latest_generation_.load()) {
    ++abandoned_;  // a newer value is already queued behind this one
    return;
  }
  timer_->stop();
  running_ = false;
  running_generation_.store(generation);
  QElapsedTimer clock;
  clock.start();
  // The run flown ahead for this very description, if the guess was right (flight_ahead.h):
  // taken over as far as it got; else a fresh one.
  std::optional<Flight> ahead;
  if (fly_ahead_.load()) ahead = ahead_.claim(key.empty() ? FlightAhead::key(scenario) : key);
  Flight flight = ahead ? std::move(*ahead) : FlightAhead::begin(scenario);
  std::unique_ptr<Simulation> sim = std::move(flight.sim);
  std::vector<Sample>& rows = flight.rows;
  std::vector<MpcPrediction>& predictions = flight.predictions;
  const double duration = sim->scenario().duration_s;
  const double t_begin = sim->time();  // > 0 for a flight taken over in the middle
  // Copies of the rows go to the window while the run is flown (StagedRows); a run too long
  // for the window's full-resolution history is not staged (the history would thin it), nor is
  // one that a flight ahead has already finished (it is handed over at once).
  const bool stage = staging_.load() && sim->log().capacity() <= SampleStore::kDefaultCap &&
                     sim->status() == RunStatus::kRunning;
  auto description = std::make_shared<const Scenario>(sim->initialScenario());
  bool notify_prefix = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    staged_.generation = stage ? generation : -1;
    staged_.load_generation = load_generation_;
    staged_.rows.clear();
    staged_.scenario = stage ? description : nullptr;
    if (stage && !rows.empty()) {
      staged_.rows = rows;  // what the flight ahead logged so far
      notify_prefix = !staged_signal_pending_;
      staged_signal_pending_ = true;
    }
  }
  if (notify_prefix) emit stagedReady();
  auto endStaging = [&] {
    std::lock_guard<std::mutex> lock(mutex_);
    staged_.generation = -1;
    staged_.rows.clear();
    staged_.scenario = nullptr;
  };
  while (sim->status() == RunStatus::kRunning) {
    sim->advance(2000);  // ~1 ms of work between checks for a newer request
    const std::size_t before = rows.size();
    sim->takeLog(rows);
    sim->takePredictions(predictions);
    if (stage && rows.size() > before) {
      bool notify = false;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        staged_.rows.insert(staged_.rows.end(), rows.begin() + static_cast<long>(before),
                            rows.end());
        notify = !staged_signal_pending_;
        staged_signal_pending_ = true;
      }
      if (notify) emit stagedReady();
    }
    if (generation != latest_generation_.load() && sim->status() == RunStatus::kRunning) {
      // Superseded: finish it if little is left (the time so far, scaled by what remains).
      const double done =
          std::clamp((sim->time() - t_begin) / std::max(duration - t_begin, 1e-12), 1e-9, 1.0);
      const double left_ms = clock.nsecsElapsed() * 1e-6 * (1 - done) / done;
      if (!(left_ms <= finish_superseded_ms_.load())) {
        ++abandoned_;
        running_generation_.store(-1);
        endStaging();
        return;
      }
    }
  }
  running_generation_.store(-1);
  endStaging();
  beginRun(std::move(sim), generation, std::move(description));
  {
    // The rows and the run they belong to are published together (publish() below): every
    // row, whatever the window took of them early.
    std::lock_guard<std::mutex> lock(mutex_);
    buffer_.swap(rows);
    pred_buffer_.swap(predictions);
  }
  publish(true);
}

void SimulationWorker::reset() {
  if (sim_) load(sim_->initialScenario());
}

void SimulationWorker::start() {
  if (!sim_ || sim_->status() != RunStatus::kRunning) return;
  if (stop_at_ > 0 && sim_->time() >= stop_at_ - 1e-12) stop_at_ = -1;  // resuming past it
  running_ = true;
  pacing_clock_.restart(sim_->time(), pacing_);
  rtf_wall_.start();
  rtf_t0_ = sim_->time();
  timer_->start(pacing_ == kAsFastAsPossible ? 0 : kPacedIntervalMs);
  publish(true);
}

void SimulationWorker::pause() {
  timer_->stop();
  running_ = false;
  publish(true);
}

void SimulationWorker::step() {
  if (!sim_ || sim_->status() != RunStatus::kRunning) return;
  const double Ts = sim_->scenario().controllerPeriod();
  const long per_row = std::max(1L, std::lround(sim_->scenario().log_interval_s / Ts));
  sim_->advance(per_row);
  running_ = false;
  timer_->stop();
  publish(true);
}

void SimulationWorker::setPacing(double factor) {
  pacing_ = factor;
  if (running_ && sim_) {
    pacing_clock_.restart(sim_->time(), pacing_);
    timer_->start(pacing_ == kAsFastAsPossible ? 0 : kPacedIntervalMs);
  }
}

void SimulationWorker::setStopAt(double t) {
  stop_at_ = t;
}

void SimulationWorker::update(const quadtrack::Scenario& scenario) {
  if (!sim_) return;
  const Issues issues = sim_->scheduleUpdate(scenario);
  bool notify = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    status_.rejected = issues.empty() ? std::string() : issues.front().message();
    // Tell the window at once (a paused run would not publish until it resumes).
    notify = !issues.empty() && !signal_pending_;
    signal_pending_ = signal_pending_ || notify;
  }
  if (notify) emit samplesReady();
}

void SimulationWorker::chunk() {
  if (!sim_ || !running_) return;
  const double Ts = sim_->scenario().controllerPeriod();
  long ticks = kMaxTicksPerChunk;
  if (pacing_ != kAsFastAsPossible) {
    // Advance to where the paced clock says the simulation should be.
    ticks = pacing_clock_.ticksDue(sim_->time(), Ts, kMaxTicksPerChunk);
  }
  if (stop_at_ > 0 && sim_->time() < stop_at_)
    ticks = std::min(ticks, std::max(1L, std::lround((stop_at_ - sim_->time()) / Ts)));
  if (ticks > 0) sim_->advance(ticks);

  bool state_changed = false;
  if (sim_->status() != RunStatus::kRunning ||
      (stop_at_ > 0 && sim_->time() >= stop_at_ - 1e-12 && sim_->time() - Ts < stop_at_)) {
    timer_->stop();
    running_ = false;
    state_changed = true;
  }
  const double dt_wall = rtf_wall_.nsecsElapsed() * 1e-9;
  if (dt_wall > 0.5 || state_changed) {
    if (dt_wall > 0) rtf_ = (sim_->time() - rtf_t0_) / dt_wall;
    rtf_wall_.restart();
    rtf_t0_ = sim_->time();
  }
  publish(state_changed);
}

void SimulationWorker::publish(bool state_changed) {
  bool notify = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (sim_) {
      if (sim_->appliedChanges().size() != run_changes_) {
        // A live edit or an event changed the run's description: a new immutable snapshot.
        run_changes_ = sim_->appliedChanges().size();
        run_current_ = std::make_shared<const Scenario>(sim_->scenario());
      }
      sim_->takeLog(buffer_);
      sim_->takePredictions(pred_buffer_);
      status_.status = sim_->status();
      status_.t = sim_->time();
      status_.ticks = sim_->ticks();
      status_.rotor_clamp_count = sim_->rotorClampCount();
      status_.reason = sim_->reason();
      status_.last_update_tick = sim_->lastUpdateTick();
      status_.last_mpc_us = sim_->lastMpcSolveNs() * 1e-3;
      if (!sim_->lastRejection().empty()) status_.rejected = sim_->lastRejection();
    }
    status_.scenario = run_scenario_;
    status_.current = run_current_;
    status_.changes_applied = static_cast<long>(run_changes_);
    status_.running = running_;
    status_.run_id = run_id_;
    status_.instant_generation = instant_generation_;
    status_.load_generation = load_generation_;
    status_.realtime_factor = rtf_;
    if (!signal_pending_ && (!buffer_.empty() || state_changed)) {
      signal_pending_ = true;
      notify = true;
    }
  }
  if (notify) emit samplesReady();
  if (state_changed) emit stateChanged();
}

}  // namespace quadtrack::ui
