#include "quadtrack/validation.h"

#include <cstdio>

#include <algorithm>
#include <charconv>
#include <cmath>

namespace quadtrack {

std::string Issue::message() const {
  std::string m = field + ": ";
  if (!value.empty()) m += "got " + value + ", ";
  m += allowed;
  return m;
}

static std::string joinMessages(const Issues& issues) {
  std::string s;
  for (const auto& i : issues) {
    if (!s.empty()) s += '\n';
    s += i.message();
  }
  return s;
}

InputError::InputError(Issues issues)
    : std::runtime_error(joinMessages(issues)), issues_(std::move(issues)) {}

std::string formatNumber(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

std::string formatDisplay(double v, int digits) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", std::clamp(digits, 1, 17), v == 0 ? 0.0 : v);
  return buf;
}

std::size_t editDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j)
    prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const bool same = std::tolower(static_cast<unsigned char>(a[i - 1])) ==
                        std::tolower(static_cast<unsigned char>(b[j - 1]));
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (same ? 0 : 1)});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string closestName(std::string_view name, const std::vector<std::string>& candidates) {
  std::string best;
  std::size_t bestD = static_cast<std::size_t>(-1);
  for (const auto& c : candidates) {
    const std::size_t d = editDistance(name, c);
    if (d < bestD) {
      bestD = d;
      best = c;
    }
  }
  // Only suggest when at most about half of the name would have to change.
  if (best.empty() || bestD > std::max<std::size_t>(2, name.size() / 2)) return {};
  return best;
}

std::string Checker::path(std::string_view field) const {
  return prefix_.empty() ? std::string(field) : prefix_ + "." + std::string(field);
}

static std::string withUnit(std::string s, std::string_view unit) {
  if (!unit.empty()) {
    s += ' ';
    s.append(unit);
  }
  return s;
}

void Checker::positive(std::string_view field, double v, std::string_view unit) {
  if (!std::isfinite(v) || v <= 0)
    issues_.push_back(
        {path(field), formatNumber(v), withUnit("must be a finite number > 0", unit)});
}

void Checker::nonNegative(std::string_view field, double v, std::string_view unit) {
  if (!std::isfinite(v) || v < 0)
    issues_.push_back(
        {path(field), formatNumber(v), withUnit("must be a finite number >= 0", unit)});
}

void Checker::inRange(std::string_view field, double v, double lo, double hi,
                      std::string_view unit) {
  if (!std::isfinite(v) || v < lo || v > hi)
    issues_.push_back(
        {path(field), formatNumber(v),
         withUnit("must be within [" + formatNumber(lo) + ", " + formatNumber(hi) + "]", unit)});
}

void Checker::finite(std::string_view field, double v) {
  if (!std::isfinite(v))
    issues_.push_back({path(field), formatNumber(v), "must be a finite number"});
}

void Checker::fail(std::string_view field, std::string value, std::string allowed) {
  issues_.push_back({path(field), std::move(value), std::move(allowed)});
}

void append(Issues& into, Issues more) {
  into.insert(into.end(), std::make_move_iterator(more.begin()),
              std::make_move_iterator(more.end()));
}

}  // namespace quadtrack
