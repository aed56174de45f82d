#pragma once
/// \file latency.h
/// Percentiles of a stream of durations in constant memory: a histogram with logarithmic bins
/// 1 % wide from 10 ns to 1 s (1 853 bins), so a run of any length can report the p50/p99 of
/// its QP solve times without keeping every one (a streamed headless run keeps no log). A
/// percentile is the geometric centre of its bin: within 0.5 % of the exact order statistic,
/// far below the scatter of the timings themselves. Records no allocation.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

namespace quadtrack {

class LatencyHistogram {
 public:
  static constexpr double kMinNs = 10, kMaxNs = 1e9, kRatio = 1.01;
  static constexpr int kBins = 1853;  // ceil(ln(1e8) / ln(1.01)) + 1

  void clear() {
    bins_.fill(0);
    count_ = 0;
    max_ns_ = 0;
  }
  void add(double ns) {
    if (!(ns >= 0)) return;  // NaN or negative: not a duration
    ++bins_[static_cast<std::size_t>(bin(ns))];
    ++count_;
    if (ns > max_ns_) max_ns_ = ns;
  }
  /// Adds another histogram's durations (e.g. of several runs).
  void merge(const LatencyHistogram& o) {
    for (std::size_t b = 0; b < bins_.size(); ++b)
      bins_[b] += o.bins_[b];
    count_ += o.count_;
    max_ns_ = std::max(max_ns_, o.max_ns_);
  }
  std::int64_t count() const { return count_; }
  double maxNs() const { return max_ns_; }
  /// The q-quantile (0 <= q <= 1) [ns]; 0 when nothing was recorded.
  double quantileNs(double q) const {
    if (count_ == 0) return 0;
    // The smallest bin whose cumulative count reaches ceil(q n) (the nearest-rank percentile).
    const auto rank =
        static_cast<std::int64_t>(std::max(1.0, std::ceil(q * static_cast<double>(count_))));
    std::int64_t seen = 0;
    for (int b = 0; b < kBins; ++b) {
      seen += bins_[static_cast<std::size_t>(b)];
      if (seen >= rank) {
        const double v = b == 0 ? kMinNs : kMinNs * std::pow(kRatio, b - 0.5);
        return std::min(v, max_ns_);
      }
    }
    return max_ns_;
  }

 private:
  static int bin(double ns) {
    if (ns <= kMinNs) return 0;
    const int b = 1 + static_cast<int>(std::log(ns / kMinNs) / std::log(kRatio));
    return b < kBins ? b : kBins - 1;
  }
  std::array<std::int64_t, kBins> bins_{};
  std::int64_t count_ = 0;
  double max_ns_ = 0;
};

}  // namespace quadtrack
