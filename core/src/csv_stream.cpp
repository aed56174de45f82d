#include "quadtrack/csv_stream.h"

#include "quadtrack/shortest_double.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <new>
#include <system_error>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <cpuid.h>
#include <immintrin.h>
#define QUADTRACK_CACHE_EVICT 1
#endif

namespace quadtrack {
namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

#ifdef QUADTRACK_CACHE_EVICT
/// CPUID.(EAX=7, ECX=0):EBX bit 23.
bool hasClflushopt() {
  unsigned a = 0, b = 0, c = 0, d = 0;
  return __get_cpuid_count(7, 0, &a, &b, &c, &d) != 0 && (b & (1u << 23)) != 0;
}
[[gnu::target("clflushopt")]] void flushLinesOpt(const char* p, const char* end) {
  for (; p < end; p += 64)
    _mm_clflushopt(const_cast<char*>(p));
  _mm_sfence();
}
void flushLines(const char* p, const char* end) {
  for (; p < end; p += 64)
    _mm_clflush(p);
}
#endif

/// Sends the cache lines of [data, data + bytes) back to memory from every cache, so that the
/// thread that fills them again next finds them in no other core's cache. Values the producer
/// wrote and a helper read are in both cores' caches; when the producer reuses the buffer, each
/// store must first take its line back from the helper's, and the stores wait in order (the
/// time shows in the integrator). Measured on the 2-core VM, the 0.001 s circle as a process
/// (interleaved medians of 50): 27.3 ms with the flush, 29.1 ms without. A no-op where x86's
/// cache-line flush is not available.
void evictFromCaches(const void* data, std::size_t bytes) {
#ifdef QUADTRACK_CACHE_EVICT
  static const bool opt = hasClflushopt();
  const auto* p =
      reinterpret_cast<const char*>(reinterpret_cast<std::uintptr_t>(data) & ~std::uintptr_t{63});
  const char* end = static_cast<const char*>(data) + bytes;
  if (opt)
    flushLinesOpt(p, end);
  else
    flushLines(p, end);
#else
  (void)data;
  (void)bytes;
#endif
}
}  // namespace

int CsvStreamWriter::helpersForThisMachine() {
  return static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 2u, 4u)) - 1;
}

long CsvStreamWriter::ticksPerBatch(const Scenario& sc) {
  const double ticks_per_second = 1.0 / sc.controllerPeriod();
  return std::max(
      1L, std::lround(std::min(ticks_per_second, 128 * sc.log_interval_s * ticks_per_second)));
}

std::size_t CsvStreamWriter::rowsPerBatch(const Scenario& sc) {
  const double span_s = static_cast<double>(ticksPerBatch(sc)) * sc.controllerPeriod();
  return static_cast<std::size_t>(loggedRows(span_s, sc.log_interval_s)) + 1;
}

CsvStreamWriter::CsvStreamWriter(Write write, const CsvColumns& columns, int helpers)
    : CsvStreamWriter(
          [write = std::move(write)](std::span<const std::string_view> chunks) -> std::string {
            for (const std::string_view c : chunks)
              if (std::string why = write(std::string(c)); !why.empty()) return why;
            return {};
          },
          columns, helpers) {}

CsvStreamWriter::CsvStreamWriter(WriteMany write, const CsvColumns& columns, int helpers)
    : write_(std::move(write)),
      columns_(columns),
      cells_per_row_(columns.count()),
      header_(csvHeader(columns_) + "\n"),
      own_rows_(columns_),
      spare_texts_(static_cast<std::size_t>(std::max(0, helpers)) + 1) {
  // As many helpers as the system gives (none: the producer formats and writes every batch).
  for (int i = 1; i <= helpers; ++i) {
    try {
      threads_.emplace_back([this, i] { loop(i); });
    } catch (const std::system_error&) {
      break;
    }
  }
}

CsvStreamWriter::~CsvStreamWriter() {
  finish();
}

std::string CsvStreamWriter::push(std::vector<Sample>& rows) {
  std::vector<double> cells;
  cells.reserve(rows.size() * static_cast<std::size_t>(cells_per_row_));
  for (const Sample& smp : rows)
    appendCsvCells(cells, smp, columns_);
  rows.clear();
  return push(cells);
}

std::string CsvStreamWriter::push(std::vector<double>& cells) {
  std::unique_lock lock(m_);
  writeTurns(lock, 0);  // what this thread formatted before, if its turn has come
  while (error_.empty() && queue_.size() >= kMaxQueued) {
    if (ready_.size() < kMaxReady)
      formatOldest(lock, own_rows_, 0);  // the helpers are behind: lend them this core
    else if (!writeTurns(lock, 0))
      room_.wait(lock);  // the file is behind
  }
  if (!error_.empty()) return error_;
  queue_.push_back({next_in_++, {}});
  ++stats_.batches;
  const std::size_t capacity = cells.capacity();
  queue_.back().cells.swap(cells);
  if (!spare_cells_.empty()) {
    cells.swap(spare_cells_.back());
    spare_cells_.pop_back();
  }
  cells.reserve(capacity);  // no regrowth (and no fresh pages) while the batch fills
  work_.notify_one();
  return {};
}

std::string CsvStreamWriter::finish() {
  std::unique_lock lock(m_);
  if (done_) return error_;
  done_ = true;
  work_.notify_all();
  while (error_.empty() && !queue_.empty())
    formatOldest(lock, own_rows_, 0);
  // This thread's batches in their turn, between the helpers' (they write theirs and leave).
  while (error_.empty() && next_out_ != next_in_)
    if (!writeTurns(lock, 0)) room_.wait(lock);
  lock.unlock();
  for (std::thread& t : threads_)
    if (t.joinable()) t.join();
  if (error_.empty() && next_in_ == 0) {  // no rows at all: the header alone
    const std::string_view header = header_;
    std::string why = write_(std::span<const std::string_view>(&header, 1));
    if (!why.empty()) error_ = std::move(why);
  }
  return error_;
}

void CsvStreamWriter::loop(int owner) {
  CsvRowWriter rows(columns_);  // its cells' texts carry over from batch to batch
  std::unique_lock lock(m_);
  for (;;) {
    if (writeTurns(lock, owner)) continue;
    if (!error_.empty()) return;
    if (!queue_.empty() && ready_.size() < kMaxReady) {
      formatOldest(lock, rows, owner);
      continue;
    }
    // Nothing to format: rather than idle until the producer's next push, write its batch whose
    // turn has come (its text crosses to this core, which costs less than waiting).
    if (writeTurns(lock, owner, true)) continue;
    const bool own_waiting = std::any_of(ready_.begin(), ready_.end(),
                                         [&](const auto& r) { return r.second.owner == owner; });
    if (done_ && queue_.empty() && !own_waiting) return;  // drained, nothing of its own left
    const auto t0 = Clock::now();
    work_.wait(lock);  // a batch, a turn, room among the ready ones, or the end
    stats_.helper_wait_ms += msSince(t0);
  }
}

void CsvStreamWriter::formatOldest(std::unique_lock<std::mutex>& lock, CsvRowWriter& rows,
                                   int owner) {
  // Called and returns with the lock held; the queue is not empty.
  Batch batch = std::move(queue_.front());
  queue_.pop_front();
  std::string text;
  std::vector<std::string>& spares = spare_texts_[static_cast<std::size_t>(owner)];
  if (!spares.empty()) {
    text = std::move(spares.back());
    spares.pop_back();
  }
  lock.unlock();
  const auto t0 = Clock::now();
  const std::size_t n = batch.cells.size(), step = static_cast<std::size_t>(cells_per_row_);
  try {
    // At most a cell's longest form and its separator each: never regrown.
    text.clear();
    text.reserve(header_.size() + n * (kShortestDoubleMaxChars + 1));
  } catch (const std::bad_alloc&) {
    // Out of memory: the writers stop with a reason (a helper's exception would end the
    // process, and a batch lost without one would leave finish() waiting for its turn).
    lock.lock();
    if (error_.empty()) error_ = "out of memory while formatting the rows";
    work_.notify_all();
    room_.notify_all();
    return;
  }
  if (batch.seq == 0) text = header_;  // the file's first bytes
  for (std::size_t i = 0; i + step <= n; i += step)
    rows.appendCells(text, batch.cells.data() + i);
  if (owner != 0) evictFromCaches(batch.cells.data(), n * sizeof(double));
  batch.cells.clear();
  const double ms = msSince(t0);
  lock.lock();
  (owner == 0 ? stats_.caller_format_ms : stats_.helper_format_ms) += ms;
  stats_.batches_by_caller += owner == 0 ? 1 : 0;
  spare_cells_.push_back(std::move(batch.cells));
  ready_.emplace(batch.seq, Ready{std::move(text), owner});
  writeTurns(lock, owner);
}

bool CsvStreamWriter::writeTurns(std::unique_lock<std::mutex>& lock, int owner, bool any) {
  // The next batch is written by the thread that takes it from ready_, with the ready ones
  // right after it (whoever formatted them), and the turn moves on after the write: one write
  // at a time, in order, outside the lock. The buffers go back to the threads that formatted
  // them.
  bool wrote = false;
  while (error_.empty() && !ready_.empty() && ready_.begin()->first == next_out_ &&
         (any || ready_.begin()->second.owner == owner)) {
    std::array<Ready, kMaxReady> taken;
    std::array<std::string_view, kMaxReady> chunks;
    std::size_t n = 0;
    for (auto it = ready_.begin();
         n < kMaxReady && it != ready_.end() && it->first == next_out_ + static_cast<long>(n);
         it = ready_.erase(it), ++n)
      taken[n] = std::move(it->second);
    for (std::size_t i = 0; i < n; ++i)
      chunks[i] = taken[i].text;
    lock.unlock();
    const auto t0 = Clock::now();
    std::string why = write_(std::span<const std::string_view>(chunks.data(), n));
    const double ms = msSince(t0);
    lock.lock();
    stats_.write_ms += ms;
    ++stats_.writes;
    if (owner == 0) stats_.caller_write_ms += ms;
    if (!why.empty()) error_ = std::move(why);
    next_out_ += static_cast<long>(n);
    for (std::size_t i = 0; i < n; ++i)
      spare_texts_[static_cast<std::size_t>(taken[i].owner)].push_back(std::move(taken[i].text));
    wrote = true;
  }
  if (wrote) {
    // The next turn may be another thread's, and there is room among the ready ones.
    work_.notify_all();
    room_.notify_all();
  }
  return wrote;
}

}  // namespace quadtrack
