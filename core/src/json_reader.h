#pragma once
// Internal: reads a JSON object field by field, recording every problem with its path, and
// reports unknown keys with the closest valid name. Shared by the scenario and the tuning specs.
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "quadtrack/validation.h"

namespace quadtrack::detail {

using nlohmann::json;
inline constexpr double kInf = std::numeric_limits<double>::infinity();

inline std::string describe(const json& v) {
  // Replace invalid UTF-8 instead of throwing: the text is only shown to the user.
  std::string d = v.dump(-1, ' ', false, json::error_handler_t::replace);
  if (d.size() > 60) d = d.substr(0, 57) + "...";
  const char* kind = v.is_string()    ? "string "
                     : v.is_boolean() ? "boolean "
                     : v.is_array()   ? "array "
                     : v.is_object()  ? "object "
                     : v.is_null()    ? ""
                                      : "";
  return kind + d;
}

/// Reads one JSON object field by field, recording every problem, and complains at the end
/// about keys nobody asked for (with the closest valid name).
class Reader {
 public:
  Reader(const json* j, std::string path, Issues& issues)
      : j_(j), path_(std::move(path)), issues_(issues) {
    if (j_ && !j_->is_object()) {
      issues_.push_back({path_.empty() ? "(top level)" : path_, describe(*j_),
                         "wrong type: expected an object {...}"});
      j_ = nullptr;
    }
  }
  ~Reader() {
    if (!j_) return;
    for (auto it = j_->begin(); it != j_->end(); ++it) {
      bool known = false;
      for (const auto& k : known_)
        known = known || k == it.key();
      if (known) continue;
      const std::string near = closestName(it.key(), known_);
      issues_.push_back({field(it.key()), "",
                         "unknown field" + (near.empty() ? std::string(" (valid: ") + list() + ")"
                                                         : ", did you mean \"" + near + "\"?")});
    }
  }
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  std::string field(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }

  /// Returns the value or nullptr when absent (reporting it when required).
  const json* get(const char* key, bool required = false) {
    known_.emplace_back(key);
    if (!j_ || !j_->contains(key)) {
      if (required && j_) issues_.push_back({field(key), "", "missing required field"});
      return nullptr;
    }
    return &(*j_)[key];
  }

  /// A number; with nullable, null or "none" means "no limit" (inf).
  void number(const char* key, double& out, bool nullable = false, bool required = false) {
    const json* v = get(key, required);
    if (!v) return;
    readNumber(*v, field(key), out, nullable);
  }

  void integer(const char* key, int& out) {
    const json* v = get(key);
    if (!v) return;
    if (v->is_number_integer() ||
        (v->is_number_float() && std::floor(v->get<double>()) == v->get<double>())) {
      const double d = v->get<double>();
      if (std::abs(d) < 1e9) {
        out = static_cast<int>(d);
        return;
      }
      issues_.push_back({field(key), describe(*v), "is too large: at most 999999999 in magnitude"});
      return;
    }
    issues_.push_back({field(key), describe(*v), "wrong type: expected an integer"});
  }

  void boolean(const char* key, bool& out) {
    const json* v = get(key);
    if (!v) return;
    if (v->is_boolean()) {
      out = v->get<bool>();
    } else {
      issues_.push_back({field(key), describe(*v), "wrong type: expected true or false"});
    }
  }

  void string(const char* key, std::string& out, bool required = false) {
    const json* v = get(key, required);
    if (!v) return;
    if (!v->is_string()) {
      issues_.push_back({field(key), describe(*v), "wrong type: expected a string"});
      return;
    }
    out = v->get<std::string>();
  }

  /// A fixed-length array of numbers.
  template <class V>
  void vector(const char* key, V& out, bool required = false) {
    const json* v = get(key, required);
    if (!v) return;
    const int n = static_cast<int>(out.size());
    if (!v->is_array() || static_cast<int>(v->size()) != n) {
      issues_.push_back({field(key), describe(*v),
                         "wrong type: expected an array of " + std::to_string(n) + " numbers"});
      return;
    }
    for (int i = 0; i < n; ++i)
      readNumber((*v)[i], field(key) + "[" + std::to_string(i) + "]", out[i], false);
  }

  /// One of a fixed set of names.
  template <class E>
  void choice(const char* key, E& out, const std::vector<std::pair<std::string, E>>& options,
              bool required = false) {
    const json* v = get(key, required);
    if (!v) return;
    std::vector<std::string> names;
    for (const auto& o : options)
      names.push_back(o.first);
    if (v->is_string()) {
      for (const auto& o : options)
        if (o.first == v->get<std::string>()) {
          out = o.second;
          return;
        }
    }
    std::string allowed = "must be one of";
    for (const auto& n : names)
      allowed += " \"" + n + "\"";
    if (v->is_string()) {
      const std::string near = closestName(v->get<std::string>(), names);
      if (!near.empty()) allowed += " (did you mean \"" + near + "\"?)";
    }
    issues_.push_back({field(key), describe(*v), allowed});
  }

  const json* object(const char* key) { return get(key); }
  Issues& issues() { return issues_; }

 private:
  void readNumber(const json& v, const std::string& f, double& out, bool nullable) {
    if (v.is_number()) {
      out = v.get<double>();
      return;
    }
    if (nullable && (v.is_null() || (v.is_string() && v.get<std::string>() == "none"))) {
      out = kInf;
      return;
    }
    issues_.push_back(
        {f, describe(v),
         nullable ? "wrong type: expected a number or \"none\"" : "wrong type: expected a number"});
  }
  std::string list() const {
    std::string s;
    for (const auto& k : known_)
      s += (s.empty() ? "" : ", ") + k;
    return s;
  }

  const json* j_;
  std::string path_;
  Issues& issues_;
  std::vector<std::string> known_;
};

/// Parses JSON text, turning a syntax error into an InputError with line and column.
json parseJsonText(const std::string& text, const std::string& source);

}  // namespace quadtrack::detail
