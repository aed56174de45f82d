#include "param_json.h"

#include <cmath>
#include <cstdlib>
#include <limits>

#include "json_reader.h"
#include "quadtrack/scenario.h"

namespace quadtrack::detail {

std::string printable(const std::string& s, std::size_t max) {
  std::string out = json(s).dump(-1, ' ', false, json::error_handler_t::replace);
  out = out.substr(1, out.size() - 2);  // without the quotes
  if (out.size() > max) out = out.substr(0, max - 3) + "...";
  return out;
}

json parseValueText(const std::string& text) {
  try {
    return json::parse(text);
  } catch (const json::exception&) {
    return json(text);  // a bare word (mpc.reference_mode=zero), or a literal JSON cannot hold
  }
}

bool isSwitch(const ParamSpec& p) {
  return p.kind == ParamKind::kChoice && p.choices.size() == 2 && p.choices[0] == "false" &&
         p.choices[1] == "true";
}

namespace {
bool validUtf8(const std::string& s) {
  try {
    (void)json(s).dump();
    return true;
  } catch (const json::exception&) {
    return false;
  }
}

/// One number of a real or integer field; returns false (with an issue) when unusable.
bool readNumber(const ParamSpec& p, const json& v, const std::string& field, double& out,
                Issues& issues) {
  if (p.none_allowed &&
      (v.is_null() || (v.is_string() && v.get_ref<const std::string&>() == "none"))) {
    out = kInf;
    return true;
  }
  if (p.auto_allowed && v.is_string() && v.get_ref<const std::string&>() == "auto") {
    out = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  if (v.is_string()) {
    // A --set literal JSON cannot hold (1e999) arrives as text: say what is wrong with it.
    const std::string& t = v.get_ref<const std::string&>();
    char* end = nullptr;
    const double x = std::strtod(t.c_str(), &end);
    if (!t.empty() && end == t.c_str() + t.size() && std::isinf(x) &&
        t.find_first_of("iI") == std::string::npos) {
      issues.push_back({field, t, "is out of the range of a double (|x| < 1.8e308)"});
      return false;
    }
  }
  if (!v.is_number()) {
    const char* expected = p.kind == ParamKind::kInteger ? "an integer"
                           : p.none_allowed              ? "a number or \"none\""
                           : p.auto_allowed              ? "a number or \"auto\""
                                                         : "a number";
    issues.push_back({field, describe(v), std::string("wrong type: expected ") + expected});
    return false;
  }
  out = v.get<double>();
  if (p.kind == ParamKind::kInteger && (std::floor(out) != out || !p.inRange(out))) {
    issues.push_back({field, describe(v), p.allowedText()});
    return false;
  }
  return true;
}
}  // namespace

void readParamValue(const ParamRef& ref, const json& v, const std::string& field, Scenario& s,
                    Issues& issues) {
  const ParamSpec& p = *ref.spec;
  switch (p.kind) {
    case ParamKind::kReal:
    case ParamKind::kInteger: {
      if (ref.index >= 0 || p.size <= 1) {
        double x = 0;
        if (readNumber(p, v, field, x, issues)) p.set_number(s, ref.element(), x);
        return;
      }
      if (p.auto_allowed && v.is_string() && v.get_ref<const std::string&>() == "auto") {
        for (int i = 0; i < p.size; ++i)  // "auto" for the whole array
          p.set_number(s, i, std::numeric_limits<double>::quiet_NaN());
        return;
      }
      if (p.none_allowed && v.is_string() && v.get_ref<const std::string&>() == "none") {
        for (int i = 0; i < p.size; ++i)  // "none" for the whole array
          p.set_number(s, i, std::numeric_limits<double>::infinity());
        return;
      }
      if (!v.is_array() || static_cast<int>(v.size()) != p.size) {
        issues.push_back(
            {field, describe(v),
             "wrong type: expected an array of " + std::to_string(p.size) + " numbers"});
        return;
      }
      for (int i = 0; i < p.size; ++i) {
        double x = 0;
        if (readNumber(p, v[static_cast<std::size_t>(i)], field + "[" + std::to_string(i) + "]", x,
                       issues))
          p.set_number(s, i, x);
      }
      return;
    }
    case ParamKind::kChoice: {
      if (v.is_boolean() && isSwitch(p)) {
        p.set_text(s, v.get<bool>() ? "true" : "false");
        return;
      }
      if (v.is_string()) {
        const std::string& name = v.get_ref<const std::string&>();
        for (const auto& c : p.choices)
          if (c == name) {
            p.set_text(s, name);
            return;
          }
      }
      std::string allowed = "must be one of";
      for (const auto& c : p.choices)
        allowed += " \"" + c + "\"";
      if (v.is_string()) {
        const std::string near = closestName(v.get_ref<const std::string&>(), p.choices);
        if (!near.empty()) allowed += " (did you mean \"" + near + "\"?)";
      }
      issues.push_back({field, describe(v), allowed});
      return;
    }
    case ParamKind::kText: {
      if (!v.is_string()) {
        issues.push_back({field, describe(v), "wrong type: expected a string"});
      } else if (!validUtf8(v.get_ref<const std::string&>())) {
        issues.push_back({field, describe(v), "must be valid UTF-8 text"});
      } else {
        p.set_text(s, v.get<std::string>());
      }
      return;
    }
  }
}

nlohmann::ordered_json paramToJson(const ParamSpec& p, const Scenario& s) {
  using oj = nlohmann::ordered_json;
  auto number = [&](int i) -> oj {
    const double v = p.get_number(s, i);
    if (p.kind == ParamKind::kInteger) return oj(static_cast<long>(std::lround(v)));
    if (p.none_allowed && std::isinf(v)) return oj("none");
    if (p.auto_allowed && std::isnan(v)) return oj("auto");
    return oj(v);
  };
  switch (p.kind) {
    case ParamKind::kReal:
    case ParamKind::kInteger: {
      if (p.size <= 1) return number(0);
      if (p.auto_allowed) {
        bool all_auto = true;
        for (int i = 0; i < p.size; ++i)
          all_auto = all_auto && std::isnan(p.get_number(s, i));
        if (all_auto) return oj("auto");
      }
      if (p.none_allowed) {
        bool all_none = true;
        for (int i = 0; i < p.size; ++i)
          all_none = all_none && std::isinf(p.get_number(s, i)) && p.get_number(s, i) > 0;
        if (all_none) return oj("none");
      }
      oj a = oj::array();
      for (int i = 0; i < p.size; ++i)
        a.push_back(number(i));
      return a;
    }
    case ParamKind::kChoice:
      if (isSwitch(p)) return oj(p.get_text(s) == "true");
      return oj(p.get_text(s));
    case ParamKind::kText:
      return oj(p.get_text(s));
  }
  return {};
}

}  // namespace quadtrack::detail
