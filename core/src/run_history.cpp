#include "quadtrack/run_history.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <system_error>
#include <thread>

#if defined(__linux__)
#include <sys/mman.h>
#include <unistd.h>
#endif

#include "quadtrack/output.h"
#include "quadtrack/parameters.h"

namespace quadtrack {
namespace {

/// Asks the kernel to back the whole 2 MiB pages inside [p, p + bytes) with transparent huge
/// pages (Linux, where THP is "always" or "madvise"; elsewhere nothing). Advice only: it changes
/// when memory is mapped, never what it holds, and a refusal changes nothing but speed. A store
/// sized for a 1-hour run is ~150 MB written row by row on the window's thread; in 4 KiB pages
/// that is 37 000 page faults, which on a virtual machine with shadow page tables cost ~8 us
/// each (770 ns a row, measured) against ~40 ns a row in huge pages.
void adviseHugePages(const void* p, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20;
  const std::uintptr_t first = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t begin = (first + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t end = (first + bytes) & ~(kHuge - 1);
  if (end > begin) (void)madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
  (void)p;
  (void)bytes;
#endif
}

}  // namespace

namespace detail {

/// Maps the pages of a block writable a little ahead of a writer that fills it from its start,
/// on a thread of its own (Linux >= 5.14, MADV_POPULATE_WRITE: "as if writing to each page"
/// without writing; the contents stay as they are, so the writer racing it changes nothing).
/// It keeps kAhead bytes mapped beyond what the writer has reported (wrote()), so that its cost
/// is spread over the run beside the writer instead of in one burst at the start that would
/// compete with it. Stops when destroyed, after the chunk it is mapping; where the call is
/// refused or unknown it ends and the writer maps its own pages.
class PageWarmer {
 public:
  static constexpr std::size_t kChunk = std::size_t{2} << 20;
  static constexpr std::size_t kAhead = std::size_t{4} << 20;

  PageWarmer(const void* p, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_POPULATE_WRITE)
    const long page = sysconf(_SC_PAGESIZE);
    if (page <= 0) return;
    const auto mask = static_cast<std::uintptr_t>(page) - 1;
    const std::uintptr_t first = reinterpret_cast<std::uintptr_t>(p);
    const std::uintptr_t begin = (first + mask) & ~mask;
    const std::uintptr_t end = (first + bytes) & ~mask;
    if (end <= begin) return;
    try {
      thread_ = std::thread([this, first, begin, end] { run(first, begin, end); });
    } catch (const std::system_error&) {
      // No thread to spare: the writer maps its own pages, as without the warmer.
    }
#else
    (void)p;
    (void)bytes;
#endif
  }
  ~PageWarmer() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_one();
    if (thread_.joinable()) thread_.join();
  }
  PageWarmer(const PageWarmer&) = delete;
  PageWarmer& operator=(const PageWarmer&) = delete;

  /// The writer has filled `bytes` from the block's start.
  void wrote(std::size_t bytes) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      written_ = bytes;
    }
    wake_.notify_one();
  }
  bool running() const {
    return thread_.joinable() && !done_.load(std::memory_order_acquire);
  }

 private:
  void run(std::uintptr_t first, std::uintptr_t begin, std::uintptr_t end) {
#if defined(__linux__) && defined(MADV_POPULATE_WRITE)
    std::uintptr_t mapped = begin;
    std::unique_lock<std::mutex> lock(mutex_);
    while (!stop_ && mapped < end) {
      const std::uintptr_t target = std::min(end, first + written_ + kAhead);
      if (mapped >= target) {
        wake_.wait(lock);
        continue;
      }
      lock.unlock();
      const std::uintptr_t n = std::min<std::uintptr_t>(kChunk, end - mapped);
      const bool ok = madvise(reinterpret_cast<void*>(mapped), n, MADV_POPULATE_WRITE) == 0;
      mapped += n;
      lock.lock();
      if (!ok) break;
    }
#else
    (void)first;
    (void)begin;
    (void)end;
#endif
    done_.store(true, std::memory_order_release);
  }

  std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;
  std::size_t written_ = 0;
  std::atomic<bool> done_{false};
  std::thread thread_;  // last: it starts once the rest exists
};

}  // namespace detail

void MinMaxDecimator::clear() {
  buckets_.clear();
  width_ = 1;
  samples_ = 0;
  min_ = max_ = 0;
}

void MinMaxDecimator::append(double t, double v) {
  if (std::isnan(v)) return;
  const Point p{t, v};
  if (samples_ == 0) {
    min_ = max_ = v;
  } else {
    min_ = std::min(min_, v);
    max_ = std::max(max_, v);
  }
  ++samples_;
  last_ = p;
  if (buckets_.empty() || buckets_.back().n >= width_) {
    // Sized once for its most buckets (160 KB), not grown by doubling into fresh blocks.
    if (buckets_.capacity() == 0) buckets_.reserve(kMaxBuckets);
    if (buckets_.size() >= kMaxBuckets) mergePairs();
    if (buckets_.empty() || buckets_.back().n >= width_) {
      buckets_.push_back({p, p, 1});
      return;
    }
  }
  Bucket& b = buckets_.back();
  if (v < b.lo.v) b.lo = p;
  if (v > b.hi.v) b.hi = p;
  ++b.n;
}

void MinMaxDecimator::mergePairs() {
  // In place (pair i/2 is written after both of its buckets were read), so the buckets keep
  // their memory: a new vector per merge, regrown to kMaxBuckets after it, was two fresh
  // blocks per signal at every doubling of the width.
  const std::size_t n = buckets_.size();
  for (std::size_t i = 0; i < n; i += 2) {
    Bucket b = buckets_[i];
    if (i + 1 < n) {
      const Bucket& c = buckets_[i + 1];
      if (c.lo.v < b.lo.v) b.lo = c.lo;
      if (c.hi.v > b.hi.v) b.hi = c.hi;
      b.n += c.n;
    }
    buckets_[i / 2] = b;
  }
  buckets_.resize((n + 1) / 2);
  width_ *= 2;
}

std::vector<MinMaxDecimator::Point> MinMaxDecimator::points(std::size_t budget) const {
  std::vector<Point> out;
  if (samples_ == 0) return out;
  budget = std::max<std::size_t>(budget, 4);
  // Each output bucket gives two points; one slot is kept for the exact last sample.
  const std::size_t groups = (budget - 1) / 2;
  const std::size_t per = (buckets_.size() + groups - 1) / groups;
  out.reserve(2 * groups + 1);
  for (std::size_t i = 0; i < buckets_.size(); i += per) {
    Point lo = buckets_[i].lo, hi = buckets_[i].hi;
    for (std::size_t j = i + 1; j < std::min(buckets_.size(), i + per); ++j) {
      if (buckets_[j].lo.v < lo.v) lo = buckets_[j].lo;
      if (buckets_[j].hi.v > hi.v) hi = buckets_[j].hi;
    }
    if (lo.t <= hi.t) {
      out.push_back(lo);
      if (hi.t != lo.t) out.push_back(hi);
    } else {
      out.push_back(hi);
      out.push_back(lo);
    }
  }
  if (out.back().t != last_.t) out.push_back(last_);
  return out;
}

SampleStore::SampleStore(std::size_t cap) : cap_(cap) {}
SampleStore::~SampleStore() {
  stopWarming();
}
SampleStore::SampleStore(SampleStore&& other) noexcept
    : samples_(std::move(other.samples_)),
      cap_(other.cap_),
      stride_(other.stride_),
      seen_(other.seen_),
      warmer_(std::move(other.warmer_)) {}
SampleStore& SampleStore::operator=(SampleStore&& other) noexcept {
  if (this == &other) return *this;
  stopWarming();  // before the block it maps goes
  samples_ = std::move(other.samples_);
  cap_ = other.cap_;
  stride_ = other.stride_;
  seen_ = other.seen_;
  warmer_ = std::move(other.warmer_);
  return *this;
}
void SampleStore::stopWarming() {
  warmer_.reset();
}
bool SampleStore::warming() const {
  return warmer_ && warmer_->running();
}

void SampleStore::clear() {
  samples_.clear();
  stride_ = 1;
  seen_ = 0;
}

void SampleStore::prepare(std::size_t expected_rows) {
  clear();
  const std::size_t want = std::min(expected_rows, cap_);
  // Kept when it is within twice what this run needs (the usual case: the same run again),
  // given back when a much longer run sized it (a 1-hour history is ~140 MB).
  if (samples_.capacity() > 2 * want + 16384 || samples_.capacity() < want) {
    stopWarming();  // it maps the block about to be freed
    std::vector<Sample>().swap(samples_);
  }
  if (samples_.capacity() < want) {
    samples_.reserve(want);
    const std::size_t bytes = samples_.capacity() * sizeof(Sample);
    if (bytes >= kWarmBytes) {
      // Before a row touches it: a page already mapped stays 4 KiB.
      adviseHugePages(samples_.data(), bytes);
      warmer_ = std::make_unique<detail::PageWarmer>(samples_.data(), bytes);
    }
  }
}

void SampleStore::append(const Sample& s) {
  if (seen_++ % stride_ != 0) return;
  if (samples_.size() >= cap_) {
    keepEveryOther(samples_);
    stride_ *= 2;
    if ((seen_ - 1) % stride_ != 0) return;
  }
  if (samples_.size() == samples_.capacity()) stopWarming();  // the block is about to move
  samples_.push_back(s);
  if (warmer_ && samples_.size() % kRowsPerWarmStep == 0)
    warmer_->wrote(samples_.size() * sizeof(Sample));
}

std::size_t SampleStore::nearest(double t) const {
  const auto it = std::lower_bound(samples_.begin(), samples_.end(), t,
                                   [](const Sample& s, double v) { return s.t < v; });
  if (it == samples_.end()) return samples_.size() - 1;
  const std::size_t i = static_cast<std::size_t>(it - samples_.begin());
  if (i > 0 && std::abs(samples_[i - 1].t - t) < std::abs(it->t - t)) return i - 1;
  return i;
}

std::vector<std::string> differingParameters(const Scenario& baseline, const Scenario& other) {
  std::vector<std::string> out;
  for (const ParamDiff& d : differences(baseline, other))
    out.push_back(d.text());
  if (!(baseline.events == other.events))
    out.push_back("events: " + std::to_string(baseline.events.size()) + " -> " +
                  std::to_string(other.events.size()) + " timed changes");
  return out;
}

std::string runsSideBySideCsv(const std::vector<NamedSamples>& runs) {
  std::vector<std::vector<std::string>> lines(runs.size());
  std::size_t rows = 0;
  for (std::size_t r = 0; r < runs.size(); ++r) {
    const std::string csv = samplesToCsv(*runs[r].samples);
    std::size_t pos = 0;
    while (pos < csv.size()) {
      const std::size_t nl = csv.find('\n', pos);
      lines[r].push_back(csv.substr(pos, nl - pos));
      pos = nl + 1;
    }
    rows = std::max(rows, lines[r].size());
  }
  const std::string header = csvHeader();
  const std::string empty_row(std::count(header.begin(), header.end(), ','), ',');  // blank cells
  std::string out;
  for (std::size_t i = 0; i < rows; ++i) {
    for (std::size_t r = 0; r < runs.size(); ++r) {
      if (r) out += ',';
      if (i == 0) {
        // Header: every column prefixed by the run's name.
        const std::string& name = runs[r].name;
        std::string h = csvHeader(), pref;
        std::size_t p = 0;
        while (true) {
          const std::size_t c = h.find(',', p);
          pref += (p ? "," : "") + name + "." + h.substr(p, c == std::string::npos ? c : c - p);
          if (c == std::string::npos) break;
          p = c + 1;
        }
        out += pref;
      } else {
        out += i < lines[r].size() ? lines[r][i] : empty_row;
      }
    }
    out += '\n';
  }
  return out;
}

void PacingClock::restart(double t_sim, double factor, Clock::time_point now) {
  wall0_ = now;
  t0_ = t_sim;
  factor_ = factor;
}

long PacingClock::ticksDue(double t_sim, double Ts, long max_ticks, Clock::time_point now) const {
  const double wall = std::chrono::duration<double>(now - wall0_).count();
  const double target = t0_ + factor_ * wall;
  return std::clamp(static_cast<long>(std::floor((target - t_sim) / Ts)), 0L, max_ticks);
}

}  // namespace quadtrack
