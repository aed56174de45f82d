#pragma once
/// \file parameters.h
/// The parameter registry: every scenario field is declared once, with its JSON path, the
/// member it reads and writes, its unit, its valid range, its kind (real, integer, choice,
/// text), the slider range and scale an editor offers, whether the tuner may vary it, and its
/// update class (what a live change of it rebuilds). Everything else is derived from it: JSON
/// read and write, range validation, --set/--at, the desktop editors, the tuning and sweep
/// candidates, "differs from baseline" and the generated table in docs/parameters.md.
///
/// Adding a field is one entry in parameters.cpp plus the code that uses the value.

#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "quadtrack/validation.h"

namespace quadtrack {

struct Scenario;

enum class ParamKind {
  kReal,     ///< a double; with none_allowed, "none" stands for +inf (no limit)
  kInteger,  ///< an int (horizons); JSON numbers with an integral value
  kChoice,   ///< one of a fixed set of names
  kText,     ///< free text (name, description)
};

/// What a change of the field during a run rebuilds. It takes effect at the next controller
/// tick (the next tick boundary), bumplessly: the plant state and every controller memory are
/// kept.
enum class UpdateClass {
  kNextSample,  ///< read at every tick (reference, open-loop speeds, limits): nothing to rebuild
  kRebuildController,  ///< controllers and plant coefficients are rebuilt (gains, weights, vehicle)
  kRebuildIntegrator,  ///< the integrator is rebuilt; its counters carry on
  kNeedsReset,         ///< the structure of the run (controller, periods, duration, logging,
                       ///< initial state): refused during a run, applies at Reset
};
const char* toString(UpdateClass u);

struct ParamSpec {
  std::string path;  ///< JSON path; an array's path has no index ("mpc.Q_z")
  ParamKind kind = ParamKind::kReal;
  int size = 1;  ///< elements of a fixed-length array of numbers; 1 = a scalar
  std::string unit;
  // Valid range of every element (numbers). Open ends exclude the bound; +-inf = unbounded.
  double min = -1e300, max = 1e300;
  bool min_open = false, max_open = false;
  bool none_allowed = false;  ///< "none" (no limit) is valid, stored as +inf
  bool auto_allowed = false;  ///< "auto" (a value derived elsewhere) is valid, stored as NaN
  // What an editor offers.
  double slider_min = 0, slider_max = 1;
  bool log_scale = false;
  bool tunable = false;  ///< offered by the tuner and the sweep dialog
  UpdateClass update = UpdateClass::kNextSample;
  std::string label;                  ///< short label, e.g. "Mass m"
  std::vector<std::string> elements;  ///< element names of an array, e.g. {"x", "y", "z"}
  std::string help;                   ///< one sentence
  std::vector<std::string> choices;   ///< kChoice: the allowed names
  bool required = false;              ///< must appear in a scenario file
  bool written = true;                ///< false: an input-only macro (pid.table_row sets the gains)

  // Access, derived from one accessor of the member (see parameters.cpp).
  std::function<double(const Scenario&, int)> get_number;       ///< kReal, kInteger
  std::function<void(Scenario&, int, double)> set_number;       ///< kReal, kInteger
  std::function<std::string(const Scenario&)> get_text;         ///< kChoice, kText
  std::function<void(Scenario&, const std::string&)> set_text;  ///< kChoice, kText (checked)

  bool numeric() const { return kind == ParamKind::kReal || kind == ParamKind::kInteger; }
  /// "mpc.Q_z[1]" for element 1 of an array, the path for a scalar.
  std::string elementPath(int i) const;
  /// "Q_z ż": the label with the element name.
  std::string elementLabel(int i) const;
  /// The allowed range as a sentence fragment, e.g. "must be a finite number > 0 kg".
  std::string allowedText() const;
  /// True when v lies in the valid range (for "none"-allowed fields +inf is valid too).
  bool inRange(double v) const;
};

/// Every scenario field, in the order of the scenario JSON.
const std::vector<ParamSpec>& parameterRegistry();

/// A field or one element of it, resolved from a path such as "mpc.Q_xy[2]".
struct ParamRef {
  const ParamSpec* spec = nullptr;
  int index = -1;  ///< element of an array; -1 = the whole field (or a scalar)
  std::string path() const { return index < 0 ? spec->path : spec->elementPath(index); }
  /// The element index to read a number from (0 for scalars).
  int element() const { return index < 0 ? 0 : index; }
};

/// Resolves a path. Throws InputError on `field` (e.g. "--set") for an unknown name (with the
/// closest valid one), a section, or a bad index ("[1abc]", "[-3]", out of range).
ParamRef resolveParam(const std::string& path, const std::string& field = "--set");
/// The spec of an exact path (no index), or nullptr.
const ParamSpec* findParam(std::string_view path);

/// A number of a numeric field (element index().
double paramNumber(const Scenario& s, const ParamRef& r);
/// The value as the user would read it back: a number in shortest form, "none", a choice name.
std::string paramText(const Scenario& s, const ParamRef& r);

/// One change of a transaction: a field path (with an optional [i]) and the new value as JSON
/// text ("1.5", "\"none\"", "[35, 5]") or a bare word ("none", "as_printed").
struct Assignment {
  std::string key;
  std::string value;
};
/// Splits "KEY=VALUE"; throws InputError on `option` when there is no '=' or no key.
Assignment parseAssignment(const std::string& key_eq_value, const std::string& option = "--set");

/// A transaction: applies every change to a copy of `s`, then validates the result once. All
/// or nothing: throws InputError with every problem (each naming the field, the value and what
/// is allowed) and leaves `s` untouched.
Scenario applyChanges(const Scenario& s, const std::vector<Assignment>& changes,
                      const std::string& source = "--set");
/// A transaction of numeric values by reference (tuning candidates, sweep points). Integer
/// fields are rounded. Throws InputError like applyChanges().
Scenario withNumbers(const Scenario& s, const std::vector<std::pair<ParamRef, double>>& values);

/// One value that differs between two descriptions.
struct ParamDiff {
  ParamRef ref;  ///< an element of an array, or a scalar
  std::string before, after;
  std::string text() const { return ref.path() + ": " + before + " -> " + after; }
};
/// Every field value that differs, in registry order. Name and description are left out unless
/// `with_metadata`; events are compared as a whole under the path "events".
std::vector<ParamDiff> differences(const Scenario& a, const Scenario& b,
                                   bool with_metadata = false);
/// The strongest update class among the differences (kNextSample when there are none).
UpdateClass strongestUpdate(const std::vector<ParamDiff>& diffs);
/// Copies the value of one field element (or a whole scalar/choice/text) from `from` to `to`.
void copyParam(Scenario& to, const Scenario& from, const ParamRef& r);

/// What a tuner may vary for the active controller, one entry per element, in registry order:
/// the PID gains for "pid"; the MPC sample time, horizons, tilt limit, weights and the attitude
/// loops' P and D for "mpc". With `with_plant`, the vehicle parameters too, the simulated
/// vehicle's overrides (plant.*) and the constant wind (sweeps: robustness).
std::vector<ParamRef> tunableParams(const Scenario& s, bool with_plant = false);

/// Range problems of every field of `s`, whatever controller is active.
Issues rangeIssues(const Scenario& s);

/// The registry as a Markdown table (docs/parameters.md is this text).
std::string parameterTableMarkdown();

}  // namespace quadtrack
