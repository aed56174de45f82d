#include "flight_ahead.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>

#if defined(__linux__)
#include <pthread.h>
#include <sched.h>
#endif

namespace quadtrack::ui {

namespace {
// Ticks between looks at the stop flag: ~0.25-0.5 ms of the circle's work, the longest a
// claim or a dropped guess waits.
constexpr long kTicksPerChunk = 500;
// The longest a claim waits for the chunk on a SCHED_IDLE thread (several chunks' work). Past
// it the thread is starved: it gets next to nothing of a core that other processes keep busy,
// and its chunk could take a second of wall time. The worker then flies the run itself, as with
// no flight (the chunk, when it ends, finds the flight dropped). A thread at normal priority
// shares the cores fairly, so a claim waits for it as long as a loaded machine may need.
constexpr auto kClaimWaitIdle = std::chrono::milliseconds(2);
constexpr auto kClaimWaitNormal = std::chrono::seconds(10);
std::chrono::steady_clock::duration claimWait(FlightAhead::Priority p) {
  return p == FlightAhead::Priority::kIdle ? kClaimWaitIdle : kClaimWaitNormal;
}
}  // namespace

FlightAhead::FlightAhead(std::size_t max_rows, Priority priority)
    : max_rows_(max_rows), priority_(priority), claim_wait_(claimWait(priority)) {}

FlightAhead::~FlightAhead() {
  {
    const std::lock_guard lock(m_);
    quit_ = true;
    for (const auto& j : jobs_)
      j->stop.store(true);
  }
  work_.notify_all();
  if (thread_.joinable()) thread_.join();
}

Flight FlightAhead::begin(const Scenario& s) {
  Flight f;
  f.sim = std::make_unique<Simulation>(s);
  f.sim->keepPredictions(true);
  f.rows.reserve(f.sim->log().capacity());
  return f;
}

void FlightAhead::setPriority(Priority p) {
  const std::lock_guard lock(m_);
  priority_ = p;
  claim_wait_ = claimWait(p);
}

void FlightAhead::plan(const std::string& keep_key, const std::optional<Scenario>& next) {
  // The guess's key is built outside the lock (a few hundred microseconds of JSON).
  std::string next_key = next ? key(*next) : std::string();
  {
    const std::lock_guard lock(m_);
    std::vector<std::shared_ptr<Job>> kept;
    std::shared_ptr<Job> keep, guess;
    for (auto& j : jobs_) {
      if (!keep_key.empty() && j->key == keep_key && !keep) {
        keep = j;
      } else if (next && j->key == next_key && !guess) {
        guess = j;
      } else {
        j->stop.store(true);  // the thread drops it at its next chunk
      }
    }
    if (next && next_key != keep_key && !guess) {
      guess = std::make_shared<Job>();
      guess->key = std::move(next_key);
      guess->scenario = *next;
    }
    if (keep) kept.push_back(std::move(keep));
    if (guess) kept.push_back(std::move(guess));
    jobs_ = std::move(kept);
    if (!jobs_.empty() && !thread_.joinable())
      thread_ = std::thread([this, p = priority_] { loop(p); });
  }
  work_.notify_one();
}

std::optional<Flight> FlightAhead::claim(const std::string& key) {
  std::unique_lock lock(m_);
  const auto it = std::find_if(jobs_.begin(), jobs_.end(),
                               [&](const std::shared_ptr<Job>& j) { return j->key == key; });
  if (it == jobs_.end()) return std::nullopt;
  const std::shared_ptr<Job> job = *it;
  jobs_.erase(it);
  job->stop.store(true);
  // A thread that has not ended a chunk for longer than the wait is starved already: no wait.
  const bool starved =
      job->busy && std::chrono::steady_clock::now().time_since_epoch() -
                           std::chrono::steady_clock::duration(last_progress_.load()) >
                       claim_wait_;
  if (starved || !yielded_.wait_for(lock, claim_wait_, [&] { return !job->busy; })) {
    ++claims_given_up_;  // starved: the thread drops it at the end of its chunk
    return std::nullopt;
  }
  if (!job->flight.sim) return std::nullopt;  // never started, or refused
  const bool finished = job->flight.sim->status() != RunStatus::kRunning;
  ++(finished ? taken_finished_ : taken_partial_);
  const Simulation& sim = *job->flight.sim;
  last_taken_fraction_.store(finished ? 1.0 : sim.time() / sim.scenario().duration_s);
  return std::move(job->flight);
}

std::size_t FlightAhead::flightsKept() const {
  const std::lock_guard lock(m_);
  return jobs_.size();
}

bool FlightAhead::ended(const std::string& key) const {
  const std::lock_guard lock(m_);
  for (const auto& j : jobs_)
    if (j->key == key) return j->done;
  return false;
}

void FlightAhead::loop(Priority priority) {
#if defined(__linux__)
  pthread_setname_np(pthread_self(), "flight-ahead");  // as top -H and perf show it
  if (priority == Priority::kIdle) {
    // Only what nothing else wants of the cores (sched(7)); failure leaves it at normal
    // priority.
    sched_param param{};
    param.sched_priority = 0;
    runs_idle_.store(pthread_setschedparam(pthread_self(), SCHED_IDLE, &param) == 0);
  }
#else
  (void)priority;
#endif
  std::unique_lock lock(m_);
  for (;;) {
    std::shared_ptr<Job> job;
    work_.wait(lock, [&] {
      if (quit_) return true;
      for (const auto& j : jobs_)
        if (!j->done && !j->stop.load()) {
          job = j;
          return true;
        }
      return false;
    });
    if (quit_) return;
    job->busy = true;
    last_progress_.store(std::chrono::steady_clock::now().time_since_epoch().count());
    lock.unlock();
    if (chunk_hook_) chunk_hook_();
    fly(*job);
    lock.lock();
    job->busy = false;
    yielded_.notify_all();
  }
}

void FlightAhead::fly(Job& job) {
  Flight& f = job.flight;
  if (job.stop.load()) return;  // given up or dropped while the thread was away
  bool ended = false;
  if (!f.sim) {
    try {
      // Sized before anything is built: a run too long to hold is not flown ahead.
      const Scenario& sc = job.scenario;
      if (!(loggedRows(sc.duration_s, sc.log_interval_s) <= static_cast<double>(max_rows_))) {
        ended = true;
      } else {
        f = begin(job.scenario);
        ++started_;
      }
    } catch (const std::exception&) {
      ended = true;  // a description the worker would refuse too: it is not flown
    }
  }
  try {
    while (!ended && !job.stop.load()) {
      f.sim->advance(kTicksPerChunk);
      f.sim->takeLog(f.rows);
      f.sim->takePredictions(f.predictions);
      ended = f.sim->status() != RunStatus::kRunning;
      last_progress_.store(std::chrono::steady_clock::now().time_since_epoch().count());
    }
  } catch (const std::exception&) {
    // Out of memory, say: no flight, and the worker flies the run itself when it is asked for
    // (where the same failure is reported as it always was).
    f = Flight{};
    ended = true;
  }
  if (ended) {
    const std::lock_guard lock(m_);
    job.done = true;
  }
}

}  // namespace quadtrack::ui
