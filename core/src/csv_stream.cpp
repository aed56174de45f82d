#include "quadtrack/csv_stream.h"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace quadtrack {
namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
}  // namespace

int CsvStreamWriter::helpersForThisMachine() {
  return static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 2u, 4u)) - 1;
}

long CsvStreamWriter::ticksPerBatch(const Scenario& sc) {
  const double ticks_per_second = 1.0 / sc.controllerPeriod();
  return std::max(
      1L, std::lround(std::min(ticks_per_second, 256 * sc.log_interval_s * ticks_per_second)));
}

CsvStreamWriter::CsvStreamWriter(Write write, const CsvColumns& columns, int helpers)
    : write_(std::move(write)),
      columns_(columns),
      header_(csvHeader(columns_) + "\n"),
      own_rows_(columns_) {
  for (int i = 0; i < std::max(1, helpers); ++i)
    threads_.emplace_back([this] { loop(); });
}

CsvStreamWriter::~CsvStreamWriter() {
  finish();
}

std::string CsvStreamWriter::push(std::vector<Sample>& rows) {
  std::unique_lock lock(m_);
  while (error_.empty() && queue_.size() >= kMaxQueued) {
    if (ready_.size() < kMaxReady)
      formatOldest(lock, own_rows_, true);  // the helpers are behind: lend them this core
    else
      room_.wait(lock);  // the file is behind
  }
  if (!error_.empty()) return error_;
  queue_.push_back({next_in_++, {}});
  ++stats_.batches;
  const std::size_t capacity = rows.capacity();
  queue_.back().rows.swap(rows);
  if (!spare_rows_.empty()) {
    rows.swap(spare_rows_.back());
    spare_rows_.pop_back();
  }
  rows.reserve(capacity);  // no regrowth (and no fresh pages) while the batch fills
  work_.notify_one();
  return {};
}

std::string CsvStreamWriter::finish() {
  std::unique_lock lock(m_);
  if (done_) return error_;
  done_ = true;
  work_.notify_all();
  while (error_.empty() && !queue_.empty())
    formatOldest(lock, own_rows_, true);
  // What this thread formatted in push() may wait for its turn with no helper left to write it.
  if (!writing_ && error_.empty()) writeReady(lock);
  room_.wait(lock, [&] { return !error_.empty() || next_out_ == next_in_; });
  lock.unlock();
  for (std::thread& t : threads_)
    if (t.joinable()) t.join();
  if (error_.empty() && next_in_ == 0) {  // no rows at all: the header alone
    std::string why = write_(header_);
    if (!why.empty()) error_ = std::move(why);
  }
  return error_;
}

void CsvStreamWriter::loop() {
  CsvRowWriter rows(columns_);  // its cells' texts carry over from batch to batch
  std::unique_lock lock(m_);
  for (;;) {
    const auto t0 = Clock::now();
    work_.wait(lock, [&] { return !queue_.empty() || done_ || !error_.empty(); });
    stats_.helper_wait_ms += msSince(t0);
    if (!error_.empty() || queue_.empty()) return;  // failed, or done and drained
    formatOldest(lock, rows, false);
  }
}

void CsvStreamWriter::formatOldest(std::unique_lock<std::mutex>& lock, CsvRowWriter& rows,
                                   bool caller) {
  // Called and returns with the lock held; the queue is not empty.
  Batch batch = std::move(queue_.front());
  queue_.pop_front();
  std::string text;
  if (!spare_texts_.empty()) {
    text = std::move(spare_texts_.back());
    spare_texts_.pop_back();
  }
  lock.unlock();
  const auto t0 = Clock::now();
  text.clear();
  text.reserve(1u << 18);
  if (batch.seq == 0) text = header_;  // the file's first bytes
  for (const Sample& smp : batch.rows)
    rows.append(text, smp);
  batch.rows.clear();
  const double ms = msSince(t0);
  lock.lock();
  (caller ? stats_.caller_format_ms : stats_.helper_format_ms) += ms;
  stats_.batches_by_caller += caller ? 1 : 0;
  spare_rows_.push_back(std::move(batch.rows));
  ready_.emplace(batch.seq, std::move(text));
  // The thread at the file writes this one too when its turn comes; the producer leaves the
  // file to the helpers until finish().
  if (writing_ || (caller && !done_)) return;
  writeReady(lock);
}

void CsvStreamWriter::writeReady(std::unique_lock<std::mutex>& lock) {
  // Every batch whose turn has come, in order; only this thread touches the file, so it writes
  // outside the lock.
  writing_ = true;
  while (error_.empty() && !ready_.empty() && ready_.begin()->first == next_out_) {
    std::string chunk = std::move(ready_.begin()->second);
    ready_.erase(ready_.begin());
    lock.unlock();
    const auto t0 = Clock::now();
    std::string why = write_(chunk);
    const double ms = msSince(t0);
    lock.lock();
    stats_.write_ms += ms;
    if (!why.empty()) {
      error_ = std::move(why);
      work_.notify_all();
    }
    ++next_out_;
    spare_texts_.push_back(std::move(chunk));
  }
  writing_ = false;
  room_.notify_all();
}

}  // namespace quadtrack
