#pragma once
// Flying the next what-if run ahead of its request. While a slider is stepped (dragged by a
// steady step, moved with the arrow keys or the mouse wheel), the next value the same gesture
// gives is known before the user gives it. The window names that value with each request, and a
// thread of its own flies the run of that description while the worker flies the requested
// one. When the guess is right, the worker takes the flight over (finished, or as far as it
// got) instead of starting from t = 0, and the redraw waits for the window's part alone.
//
// The thread runs under SCHED_IDLE (Linux): it takes only what the worker, the window and
// every other process leave of the cores, so a wrong guess costs them nothing but the core's
// caches. A flight is the very Simulation the worker would build (same description, same
// construction), so a taken-over run is bit for bit the run the worker would have flown; the
// only things that differ are the wall-clock timings it records (the MPC's solve times), which
// were measured on this thread.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

namespace quadtrack::ui {

/// A run flown ahead: its Simulation (finished or partial) and what it has logged so far.
struct Flight {
  std::unique_ptr<Simulation> sim;
  std::vector<Sample> rows;
  std::vector<MpcPrediction> predictions;
};

class FlightAhead {
 public:
  /// The thread's scheduling: kIdle (SCHED_IDLE, the default: only what nothing else wants of
  /// the cores) or kNormal (shares the cores like any thread; for tests that must see flights
  /// progress while other processes keep every core busy).
  enum class Priority { kIdle, kNormal };
  /// The most rows a flight may log (longer runs are not flown ahead: their flight would hold
  /// their whole log, and their what-if is not instant anyway). The thread starts with the
  /// first flight, at the priority set then (an unprivileged thread cannot leave SCHED_IDLE).
  explicit FlightAhead(std::size_t max_rows, Priority priority = Priority::kIdle);
  ~FlightAhead();
  FlightAhead(const FlightAhead&) = delete;
  FlightAhead& operator=(const FlightAhead&) = delete;

  /// A run of `s` at t = 0 as the window flies it (the E-SSPC's horizons kept, the rows'
  /// room reserved): the one construction of both the worker's runs and the flights, so that a
  /// flight taken over is the run the worker would have built. Throws what Simulation throws.
  static Flight begin(const Scenario& s);

  /// The identity of a description: its scenario JSON (every field a run reads) and the folder
  /// its relative file names resolve against (not part of the JSON).
  static std::string key(const Scenario& s) { return s.base_dir + '\n' + scenarioToJson(s); }

  /// Called with every what-if request (any thread): keeps the flight of `keep_key` (the
  /// request just made: the worker is about to take it), flies `next` after it, and drops
  /// every other flight (a wrong guess stops at its next chunk, ~0.5 ms). No `next`: nothing
  /// new is flown.
  void plan(const std::string& keep_key, const std::optional<Scenario>& next);
  /// The flight of the description with this key, taken out (finished or partial), or none.
  /// A flight on the thread is handed over at its next chunk boundary (~0.5 ms of work); a
  /// SCHED_IDLE thread that does not get there within 2 ms (starved: other processes keep
  /// every core busy) keeps it, and it is dropped: none is returned, and the caller flies the
  /// run itself. One that has ended no chunk for 2 ms already is not waited for at all. (At
  /// kNormal the wait is up to 10 s: such a thread shares the cores fairly.)
  std::optional<Flight> claim(const std::string& key);
  /// True when the flight of `key` is there and has ended (finished, diverged, or not flown
  /// because it was refused): what claim() would hand over without waiting for more.
  bool ended(const std::string& key) const;
  /// The flights kept now (the request's and the guess's, finished or not).
  std::size_t flightsKept() const;
  /// Drops every flight and flies none until the next plan() (any thread).
  void clear() { plan(std::string(), std::nullopt); }

  /// For tests: the longest a claim waits for the chunk on the thread (set by the priority).
  void setClaimWaitForTest(std::chrono::steady_clock::duration d) {
    const std::lock_guard lock(m_);
    claim_wait_ = d;
  }
  /// Sets the priority of a thread not started yet (no effect once it runs; with it the
  /// longest a claim waits).
  void setPriority(Priority p);
  /// True once the thread runs under SCHED_IDLE.
  bool runsIdle() const { return runs_idle_.load(); }

  /// Flights started, and flights taken over (finished / partial), since construction.
  long flightsStarted() const { return started_.load(); }
  long flightsTakenFinished() const { return taken_finished_.load(); }
  long flightsTakenPartial() const { return taken_partial_.load(); }
  /// How far the last flight taken over had got: its simulated time over its duration.
  double lastTakenFraction() const { return last_taken_fraction_.load(); }
  /// Claims that found their flight on a starved thread and did not wait for it.
  long claimsGivenUp() const { return claims_given_up_.load(); }

  /// For tests: called on the thread before it takes a flight up (outside the lock), e.g. to
  /// hold it there as a starved thread would be held. Set before the first plan().
  void setChunkHookForTest(std::function<void()> hook) { chunk_hook_ = std::move(hook); }

 private:
  struct Job {
    std::string key;
    Scenario scenario;
    Flight flight;
    bool busy = false;              ///< on the thread now (guarded by m_)
    bool done = false;              ///< finished, diverged, or refused (guarded by m_)
    std::atomic<bool> stop{false};  ///< leave the thread at the next chunk
  };
  void loop(Priority priority);
  /// Flies `job` until it ends or is told to stop; runs on the thread, outside the lock.
  void fly(Job& job);

  const std::size_t max_rows_;
  Priority priority_;                               // guarded by m_ until the thread starts
  std::chrono::steady_clock::duration claim_wait_;  // guarded by m_
  mutable std::mutex m_;
  std::condition_variable work_, yielded_;
  std::vector<std::shared_ptr<Job>> jobs_;  // the kept flight first, then the guess
  bool quit_ = false;
  std::atomic<long> started_{0}, taken_finished_{0}, taken_partial_{0}, claims_given_up_{0};
  std::function<void()> chunk_hook_;
  // When the thread last took a flight up or ended a chunk (steady_clock ticks).
  std::atomic<std::chrono::steady_clock::rep> last_progress_{0};
  std::atomic<double> last_taken_fraction_{0};
  std::atomic<bool> runs_idle_{false};
  std::thread thread_;  // started by the first plan() that has a flight for it
};

}  // namespace quadtrack::ui
