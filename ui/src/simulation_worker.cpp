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

void SimulationWorker::load(const quadtrack::Scenario& scenario) {
  timer_->stop();
  running_ = false;
  scenario_ = scenario;
  sim_ = std::make_unique<Simulation>(scenario_);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    buffer_.clear();
  }
  rtf_ = 0;
  ++run_id_;
  instant_generation_ = -1;
  publish(true);
}

void SimulationWorker::runInstant(const quadtrack::Scenario& scenario, long generation) {
  if (generation != latest_generation_.load()) {
    ++abandoned_;  // a newer value is already queued behind this one
    return;
  }
  timer_->stop();
  running_ = false;
  auto sim = std::make_unique<Simulation>(scenario);
  std::vector<Sample> rows;
  rows.reserve(sim->log().capacity());
  while (sim->status() == RunStatus::kRunning) {
    sim->advance(2000);  // ~1 ms of work between checks for a newer request
    sim->takeLog(rows);
    if (generation != latest_generation_.load()) {
      ++abandoned_;
      return;
    }
  }
  scenario_ = scenario;
  sim_ = std::move(sim);
  {
    // The rows and the id of the run they belong to change together.
    std::lock_guard<std::mutex> lock(mutex_);
    buffer_.swap(rows);
    instant_generation_ = generation;
    status_.run_id = ++run_id_;
    status_.instant_generation = generation;
  }
  publish(true);
}

void SimulationWorker::reset() {
  if (sim_) load(sim_->scenario());
}

void SimulationWorker::start() {
  if (!sim_ || sim_->status() != RunStatus::kRunning) return;
  if (stop_at_ > 0 && sim_->time() >= stop_at_ - 1e-12) stop_at_ = -1;  // resuming past it
  running_ = true;
  wall_.start();
  rtf_wall_.start();
  t_resume_ = rtf_t0_ = sim_->time();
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
    wall_.restart();
    t_resume_ = sim_->time();
    timer_->start(pacing_ == kAsFastAsPossible ? 0 : kPacedIntervalMs);
  }
}

void SimulationWorker::setStopAt(double t) {
  stop_at_ = t;
}

void SimulationWorker::update(const quadtrack::Scenario& scenario) {
  if (!sim_) return;
  const Issues issues = sim_->scheduleUpdate(scenario);
  std::lock_guard<std::mutex> lock(mutex_);
  status_.rejected = issues.empty() ? std::string() : issues.front().message();
}

void SimulationWorker::chunk() {
  if (!sim_ || !running_) return;
  const double Ts = sim_->scenario().controllerPeriod();
  long ticks = kMaxTicksPerChunk;
  if (pacing_ != kAsFastAsPossible) {
    // Advance to where the paced clock says the simulation should be.
    const double target = t_resume_ + pacing_ * (wall_.nsecsElapsed() * 1e-9);
    ticks = std::clamp(static_cast<long>(std::floor((target - sim_->time()) / Ts)), 0L,
                       kMaxTicksPerChunk);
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
      sim_->takeLog(buffer_);
      status_.status = sim_->status();
      status_.t = sim_->time();
      status_.ticks = sim_->ticks();
      status_.rotor_clamp_count = sim_->rotorClampCount();
      status_.reason = sim_->reason();
      status_.last_update_tick = sim_->lastUpdateTick();
      status_.last_mpc_us = sim_->mpcSolveNs().empty() ? 0 : sim_->mpcSolveNs().back() * 1e-3;
    }
    status_.running = running_;
    status_.run_id = run_id_;
    status_.instant_generation = instant_generation_;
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
