#include "quadtrack/run_history.h"

#include <algorithm>
#include <cmath>

#include "quadtrack/output.h"
#include "quadtrack/parameters.h"

namespace quadtrack {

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
  std::vector<Bucket> merged;
  merged.reserve(buckets_.size() / 2 + 1);
  for (std::size_t i = 0; i < buckets_.size(); i += 2) {
    Bucket b = buckets_[i];
    if (i + 1 < buckets_.size()) {
      const Bucket& c = buckets_[i + 1];
      if (c.lo.v < b.lo.v) b.lo = c.lo;
      if (c.hi.v > b.hi.v) b.hi = c.hi;
      b.n += c.n;
    }
    merged.push_back(b);
  }
  buckets_.swap(merged);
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
  if (samples_.capacity() > 2 * want + 16384) std::vector<Sample>().swap(samples_);
  samples_.reserve(want);
}

void SampleStore::append(const Sample& s) {
  if (seen_++ % stride_ != 0) return;
  if (samples_.size() >= cap_) {
    keepEveryOther(samples_);
    stride_ *= 2;
    if ((seen_ - 1) % stride_ != 0) return;
  }
  samples_.push_back(s);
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
