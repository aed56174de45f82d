#pragma once
/// \file run_history.h
/// What a viewer keeps of a run, Qt-free: a bounded full-resolution store (for CSV export, the
/// crosshair readout and replay), per-signal min/max decimators (for charts), the comparison
/// of runs (differing parameters, side-by-side CSV) and the pacing clock of a run shown in
/// real time. The desktop app uses them; tests use them alone.

#include <chrono>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

namespace quadtrack {

/// Drops every other element in place (keeps indices 0, 2, 4, ...): how the bounded histories
/// halve their density when they reach their cap, still spanning the whole run.
template <class T>
void keepEveryOther(std::vector<T>& v) {
  std::size_t w = 0;
  for (std::size_t r = 0; r < v.size(); r += 2)
    v[w++] = v[r];
  v.resize(w);
}

/// Min/max decimation of one signal into at most `kMaxBuckets` time buckets; the bucket width
/// doubles when they fill, so memory is bounded and appends are O(1) amortised. points()
/// merges further down to a pixel budget and always ends on the last sample exactly.
class MinMaxDecimator {
 public:
  struct Point {
    double t, v;
  };
  void clear();
  void append(double t, double v);
  /// At most `budget` points (>= 4) in time order, peaks preserved, ending on the last sample.
  std::vector<Point> points(std::size_t budget) const;
  std::size_t samples() const { return samples_; }
  bool empty() const { return samples_ == 0; }
  double min() const { return min_; }
  double max() const { return max_; }
  Point last() const { return last_; }

  static constexpr std::size_t kMaxBuckets = 4096;

 private:
  struct Bucket {
    Point lo, hi;  // the smallest and the largest sample of the bucket
    std::size_t n = 0;
  };
  void mergePairs();
  std::vector<Bucket> buckets_;
  std::size_t width_ = 1;  // samples per bucket
  std::size_t samples_ = 0;
  double min_ = 0, max_ = 0;
  Point last_{0, 0};
};

namespace detail {
class PageWarmer;
}

/// Full-resolution samples up to a cap; beyond it every other sample is dropped and the stride
/// doubles, so a 1-hour run at maximum speed stays bounded.
class SampleStore {
 public:
  explicit SampleStore(std::size_t cap = kDefaultCap);
  ~SampleStore();
  SampleStore(SampleStore&& other) noexcept;
  SampleStore& operator=(SampleStore&& other) noexcept;
  void clear();
  /// Clears the store for a run that will log `expected_rows` rows and sizes it once for them
  /// (at most the cap): appending them then never reallocates. Growing by doubling instead
  /// copied the whole history at every power of two, on the window's thread (at 262 144 rows
  /// of a 1-hour run, 100 MB in one repaint), and held the old and the new block at once.
  /// Memory sized by a much longer run before is given back first.
  ///
  /// Fresh memory of at least kWarmBytes is advised into transparent huge pages and mapped
  /// ahead of the rows on a thread of its own (Linux; elsewhere nothing of this happens): the
  /// first touch of a page is otherwise what a row costs on the window's thread, ~8 us a 4 KiB
  /// page on a virtual machine with shadow page tables (docs/architecture.md). The rows' values
  /// are not affected: the thread maps pages, it never writes into them.
  void prepare(std::size_t expected_rows);
  void append(const Sample& s);
  const std::vector<Sample>& samples() const { return samples_; }
  /// 1 while every logged row is kept; 2, 4, ... once the cap forced thinning.
  std::size_t stride() const { return stride_; }
  bool fullResolution() const { return stride_ == 1; }
  std::size_t cap() const { return cap_; }
  /// Samples the store has memory for (it keeps its memory across clear()).
  std::size_t capacity() const { return samples_.capacity(); }
  /// Index of the sample nearest to time t (samples must be non-empty).
  std::size_t nearest(double t) const;

  /// 400 000 rows: 66 minutes at the default 0.01 s log interval, about 150 MB (a Sample is
  /// 384 bytes since it carries the real world's wind, rotor commands and measured state).
  static constexpr std::size_t kDefaultCap = 400000;
  /// prepare() maps a fresh block ahead of its rows from this size on (~22 000 rows, 220 s at
  /// the default log interval); below it a thread costs more than it saves.
  static constexpr std::size_t kWarmBytes = std::size_t{8} << 20;
  /// The warming thread hears of the rows written every this many rows (768 KiB of rows).
  static constexpr std::size_t kRowsPerWarmStep = 2048;
  /// True while the thread that maps the store's pages ahead still runs (tests, benchmarks).
  bool warming() const;

 private:
  void stopWarming();

  std::vector<Sample> samples_;
  std::size_t cap_;
  std::size_t stride_ = 1;
  std::size_t seen_ = 0;
  // Maps samples_' block ahead of the rows; stopped and joined before that block is freed.
  std::unique_ptr<detail::PageWarmer> warmer_;
};

/// "path: before -> after" for every value that differs between two descriptions (name and
/// description left out), in registry order.
std::vector<std::string> differingParameters(const Scenario& baseline, const Scenario& other);

/// Runs side by side in one CSV: each run contributes all the CSV columns, prefixed by its name
/// ("run 1.t", "run 1.x", ...); rows are aligned by index, shorter runs leave cells empty.
struct NamedSamples {
  std::string name;
  const std::vector<Sample>* samples;
};
std::string runsSideBySideCsv(const std::vector<NamedSamples>& runs);

/// Paces a run against the wall clock: how many controller ticks are due now so that the
/// simulation time follows factor x real time from the instant it was (re)started.
class PacingClock {
 public:
  using Clock = std::chrono::steady_clock;
  /// (Re)starts the clock at simulation time t_sim.
  void restart(double t_sim, double factor, Clock::time_point now = Clock::now());
  /// Ticks of length Ts due at `now` for a simulation at t_sim, within [0, max_ticks].
  long ticksDue(double t_sim, double Ts, long max_ticks,
                Clock::time_point now = Clock::now()) const;
  double factor() const { return factor_; }

 private:
  Clock::time_point wall0_{};
  double t0_ = 0;
  double factor_ = 1;
};

}  // namespace quadtrack
