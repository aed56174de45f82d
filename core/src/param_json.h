#pragma once
// Internal: JSON for registry fields. One reader of a JSON value into a field serves the
// scenario files, --set/--at, events and the specs, so that every input path accepts and
// refuses the same values with the same messages.
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "quadtrack/parameters.h"

namespace quadtrack::detail {

/// Immediate child names of a section path ("" = the top level) in registry order.
std::vector<std::string> childNames(std::string_view prefix);
/// True when `path` is a section (some registry path starts with "path.").
bool isSection(std::string_view path);

/// Text safe to print and to put into JSON: invalid UTF-8 bytes become U+FFFD, and long
/// text is shortened.
std::string printable(const std::string& s, std::size_t max = 80);

/// A choice of "false" and "true": read from and written as a JSON boolean.
bool isSwitch(const ParamSpec& p);

/// A --set value: JSON when it parses as JSON, else the bare word as a JSON string.
nlohmann::json parseValueText(const std::string& text);

/// Reads `v` into the field (or element) `ref` of `s`, with the checks of its kind: type,
/// choice names, integral values in range. Range checks of reals are left to validation.
/// Problems go to `issues` on `field`; the field is then left unchanged.
void readParamValue(const ParamRef& ref, const nlohmann::json& v, const std::string& field,
                    Scenario& s, Issues& issues);

/// Applies assignments to `s` without validating the result. Unknown or malformed keys are
/// reported on `source` (or on prefix + key when `prefix` is given), values on their path (or
/// prefix + key). With `live_only`, fields that need a Reset (and input-only macros) are
/// refused: a timed change or a live edit cannot change the structure of a run.
void applyAssignments(Scenario& s, const std::vector<Assignment>& changes,
                      const std::string& source, const std::string& prefix, bool live_only,
                      Issues& issues);

/// The JSON value of a whole field (arrays as arrays, +inf of "none"-allowed fields as "none").
nlohmann::ordered_json paramToJson(const ParamSpec& p, const Scenario& s);

}  // namespace quadtrack::detail
