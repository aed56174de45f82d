#pragma once
/// \file work_pool.h
/// One persistent pool of worker threads for the studies (PSO tuning, sweeps; later Monte
/// Carlo): the threads are created once per process, not once per swarm iteration, and each
/// batch of independent jobs is spread over them and the calling thread. Results must not
/// depend on which thread ran which job (every study writes job i's result to slot i).

#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace quadtrack {

class WorkPool {
 public:
  /// A pool of `threads` participants: the caller and threads - 1 workers (at least 1).
  explicit WorkPool(int threads);
  ~WorkPool();
  WorkPool(const WorkPool&) = delete;
  WorkPool& operator=(const WorkPool&) = delete;

  int threads() const { return static_cast<int>(workers_.size()) + 1; }

  /// Runs job(i, worker) for every i in [0, n), on at most `max_threads` participants (<= 0:
  /// all), and returns when every job has finished. `worker` is the participant's index in
  /// [0, threads()): per-thread state may be kept by it. Jobs are handed out one at a time in
  /// index order (a slow job does not hold back the others). One batch at a time: concurrent
  /// callers wait their turn; a job that runs a batch itself runs it alone, in place. A job
  /// must not throw (catch inside).
  void run(int n, const std::function<void(int index, int worker)>& job, int max_threads = 0);

  /// The process's pool, sized to the machine (std::thread::hardware_concurrency, at least
  /// 2 so that a 2-thread request is honoured on a 1-core machine too); created on first use.
  static WorkPool& shared();

 private:
  void workerLoop(int worker);

  std::vector<std::thread> workers_;
  std::mutex batch_mutex_;  // one batch at a time
  std::mutex m_;
  std::condition_variable wake_, done_;
  const std::function<void(int, int)>* job_ = nullptr;
  int n_ = 0, next_ = 0, active_limit_ = 0, busy_ = 0;
  long generation_ = 0;
  bool stop_ = false;
};

}  // namespace quadtrack
