#pragma once
/// \file validation.h
/// User-input problems: every one names the field, the offending value and what is allowed.

#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace quadtrack {

/// One problem with user input, e.g. {"vehicle.mass", "-1", "must be > 0 kg"}.
struct Issue {
  std::string field;    ///< JSON path of the field, e.g. "mpc.hc".
  std::string value;    ///< The offending value as the user wrote it (may be empty).
  std::string allowed;  ///< What is allowed, as a sentence fragment.

  std::string message() const;
};

using Issues = std::vector<Issue>;

/// Thrown at the input boundary (scenario parsing, --set, CLI) when input is invalid.
/// Simulation outcomes (finished, diverged) are never exceptions.
class InputError : public std::runtime_error {
 public:
  explicit InputError(Issues issues);
  const Issues& issues() const { return issues_; }

 private:
  Issues issues_;
};

/// Formats a double the way the user would want to read it back (shortest round-trip form).
std::string formatNumber(double v);
/// A number for people (editors, undo texts, messages about results): at most `digits`
/// significant digits and no trailing noise, "0.6" for 0.6000000000000001, "226.781" for
/// 226.78125006, "1.5708" for pi/2. Files and the values a user gave keep formatNumber.
std::string formatDisplay(double v, int digits = 6);

/// Levenshtein distance, used to suggest the closest valid field name.
std::size_t editDistance(std::string_view a, std::string_view b);

/// The candidate closest to `name`, or empty when nothing is reasonably close.
std::string closestName(std::string_view name, const std::vector<std::string>& candidates);

/// Collects range checks for a settings struct's validate().
class Checker {
 public:
  explicit Checker(std::string prefix) : prefix_(std::move(prefix)) {}
  /// Finite and > 0.
  void positive(std::string_view field, double v, std::string_view unit = "");
  /// Finite and >= 0.
  void nonNegative(std::string_view field, double v, std::string_view unit = "");
  /// Finite and within [lo, hi].
  void inRange(std::string_view field, double v, double lo, double hi, std::string_view unit = "");
  /// Finite (any value).
  void finite(std::string_view field, double v);
  /// Adds a free-form issue.
  void fail(std::string_view field, std::string value, std::string allowed);
  Issues take() { return std::move(issues_); }
  const Issues& issues() const { return issues_; }

 private:
  std::string path(std::string_view field) const;
  std::string prefix_;
  Issues issues_;
};

/// Appends `more` to `into`.
void append(Issues& into, Issues more);

}  // namespace quadtrack
