#include "quadtrack/work_pool.h"

#include <algorithm>

namespace quadtrack {

namespace {
/// Set while this thread runs a job of a batch: a job that starts a batch of its own runs it
/// alone, in place (waiting for the pool would wait for itself).
thread_local bool t_in_batch = false;
struct InBatch {
  bool was = t_in_batch;
  InBatch() { t_in_batch = true; }
  ~InBatch() { t_in_batch = was; }
};
}  // namespace

WorkPool::WorkPool(int threads) {
  for (int w = 1; w < std::max(1, threads); ++w)
    workers_.emplace_back([this, w] { workerLoop(w); });
}

WorkPool::~WorkPool() {
  {
    const std::lock_guard lock(m_);
    stop_ = true;
  }
  wake_.notify_all();
  for (std::thread& t : workers_)
    t.join();
}

WorkPool& WorkPool::shared() {
  static WorkPool pool(static_cast<int>(std::max(2u, std::thread::hardware_concurrency())));
  return pool;
}

void WorkPool::workerLoop(int worker) {
  long seen = 0;
  std::unique_lock lock(m_);
  for (;;) {
    wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
    if (stop_) return;
    seen = generation_;
    if (worker >= active_limit_) continue;  // not asked to take part in this batch
    ++busy_;
    const InBatch in_batch;
    while (next_ < n_) {
      const int i = next_++;
      lock.unlock();
      (*job_)(i, worker);
      lock.lock();
    }
    if (--busy_ == 0) done_.notify_all();
  }
}

void WorkPool::run(int n, const std::function<void(int, int)>& job, int max_threads) {
  if (n <= 0) return;
  const int limit = std::min({max_threads > 0 ? max_threads : threads(), threads(), n});
  if (limit <= 1 || t_in_batch) {
    for (int i = 0; i < n; ++i)
      job(i, 0);
    return;
  }
  const std::lock_guard batch(batch_mutex_);
  const InBatch in_batch;
  std::unique_lock lock(m_);
  job_ = &job;
  n_ = n;
  next_ = 0;
  active_limit_ = limit;
  ++generation_;
  ++busy_;  // the caller takes part too, as worker 0
  lock.unlock();
  wake_.notify_all();
  lock.lock();
  while (next_ < n_) {
    const int i = next_++;
    lock.unlock();
    job(i, 0);
    lock.lock();
  }
  --busy_;
  done_.wait(lock, [&] { return busy_ == 0 && next_ >= n_; });
  job_ = nullptr;
}

}  // namespace quadtrack
