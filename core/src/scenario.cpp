#include "quadtrack/scenario.h"

#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "json_reader.h"
#include "presets.h"

namespace quadtrack {

using nlohmann::json;
using ordered = nlohmann::ordered_json;

using detail::describe;
using detail::Reader;

namespace {

bool isMultiple(double a, double b) {
  const double n = std::round(a / b);
  return n >= 1 && std::abs(a - n * b) <= 1e-9 * std::max(1.0, a);
}

const std::vector<std::pair<std::string, ControllerType>> kControllers = {
    {"open_loop", ControllerType::kOpenLoop},
    {"pid", ControllerType::kPid},
    {"mpc", ControllerType::kMpc}};
const std::vector<std::pair<std::string, ReferenceType>> kRefTypes = {
    {"setpoint", ReferenceType::kSetpoint},
    {"circle", ReferenceType::kCircle},
    {"helix", ReferenceType::kHelix}};
const std::vector<std::pair<std::string, GyroSign>> kGyro = {
    {"eq_2_20", GyroSign::kEquation2_20}, {"as_printed_2_24", GyroSign::kAsPrinted2_24}};
const std::vector<std::pair<std::string, IntegratorMethod>> kMethods = {
    {"dopri45", IntegratorMethod::kDormandPrince45}, {"rk4", IntegratorMethod::kRk4}};
const std::vector<std::pair<std::string, MpcReferenceMode>> kRefModes = {
    {"zero", MpcReferenceMode::kZero}, {"as_printed", MpcReferenceMode::kAsPrinted}};
const std::vector<std::pair<std::string, DerivativeOn>> kDerivOn = {
    {"error", DerivativeOn::kError}, {"measurement", DerivativeOn::kMeasurement}};

template <class E>
std::string nameOf(E e, const std::vector<std::pair<std::string, E>>& options) {
  for (const auto& o : options)
    if (o.second == e) return o.first;
  return "?";
}

ordered num(double v) {
  return std::isinf(v) ? ordered("none") : ordered(v);
}
template <class V>
ordered arr(const V& v) {
  ordered a = ordered::array();
  for (int i = 0; i < v.size(); ++i)
    a.push_back(v[i]);
  return a;
}

ordered pidToJson(const PidGains& g) {
  return {{"P", g.P},
          {"I", g.I},
          {"D", g.D},
          {"N", g.N},
          {"derivative_on", nameOf(g.derivative_on, kDerivOn)},
          {"integrator_limit", num(g.integrator_limit)}};
}

void readPid(Reader& parent, const char* key, PidGains& g) {
  Reader r(parent.object(key), parent.field(key), parent.issues());
  r.number("P", g.P);
  r.number("I", g.I);
  r.number("D", g.D);
  r.number("N", g.N);
  r.choice("derivative_on", g.derivative_on, kDerivOn);
  r.number("integrator_limit", g.integrator_limit, true);
}

void readScenario(const json& j, Scenario& s, Issues& issues) {
  Reader top(&j, "", issues);
  top.string("name", s.name);
  top.string("description", s.description);
  top.choice("controller", s.controller, kControllers, true);
  top.number("duration", s.duration_s, false, true);
  top.number("log_interval", s.log_interval_s);
  top.number("sse_interval", s.sse_interval_s);
  {
    Reader r(top.object("vehicle"), "vehicle", issues);
    VehicleParams& v = s.vehicle;
    r.number("arm_length", v.arm_length_m);
    r.number("mass", v.mass_kg);
    r.number("Ixx", v.Ixx_kgm2);
    r.number("Iyy", v.Iyy_kgm2);
    r.number("Izz", v.Izz_kgm2);
    r.number("Ir", v.Ir_kgm2);
    r.number("thrust_coeff", v.thrust_coeff);
    r.number("drag_coeff", v.drag_coeff);
    r.number("gravity", v.gravity_mps2);
    r.number("omega_min", v.omega_min_radps);
    r.number("omega_max", v.omega_max_radps, true);
    r.choice("gyro_sign", v.gyro_sign, kGyro);
  }
  {
    Reader r(top.object("integrator"), "integrator", issues);
    r.choice("method", s.integrator.method, kMethods);
    r.number("rel_tol", s.integrator.rel_tol);
    r.number("abs_tol", s.integrator.abs_tol);
    r.number("max_step", s.integrator.max_step_s, true);
    r.number("rk4_step", s.integrator.rk4_step_s);
  }
  {
    Reader r(top.object("reference"), "reference", issues);
    r.choice("type", s.reference.type, kRefTypes);
    {
      Reader p(r.object("setpoint"), "reference.setpoint", issues);
      p.vector("position", s.reference.setpoint.position_m);
      p.vector("euler", s.reference.setpoint.euler_rad);
    }
    {
      Reader c(r.object("circle"), "reference.circle", issues);
      CircleRef& k = s.reference.circle;
      c.vector("center", k.center_m);
      c.number("radius", k.radius_m);
      c.number("period", k.period_s);
      c.number("z_mean", k.z_mean_m);
      c.number("z_amplitude", k.z_amplitude_m);
      c.number("yaw", k.yaw_rad);
    }
    {
      Reader c(r.object("helix"), "reference.helix", issues);
      HelixRef& k = s.reference.helix;
      c.vector("center", k.center_m);
      c.number("radius", k.radius_m);
      c.number("period", k.period_s);
      c.number("z_start", k.z_start_m);
      c.number("climb_rate", k.climb_rate_mps);
      c.number("yaw", k.yaw_rad);
    }
  }
  {
    Reader r(top.object("open_loop"), "open_loop", issues);
    r.vector("omega", s.open_loop.omega_radps);
    r.number("period", s.open_loop.period_s);
  }
  {
    Reader r(top.object("pid"), "pid", issues);
    r.number("period", s.pid.period_s);
    std::string row;
    r.string("table_row", row);
    if (!row.empty() && !tableRow(row, s.pid)) {
      std::string allowed = "must be one of";
      for (const auto& n : tableRowNames())
        allowed += " \"" + n + "\"";
      issues.push_back({"pid.table_row", row, allowed + " (Table 5.2, top to bottom)"});
    }
    // Explicit gains override the table row.
    readPid(r, "z", s.pid.z);
    readPid(r, "roll", s.pid.roll);
    readPid(r, "pitch", s.pid.pitch);
    readPid(r, "yaw", s.pid.yaw);
  }
  {
    Reader r(top.object("mpc"), "mpc", issues);
    MpcSettings& m = s.mpc;
    r.number("dt", m.dt_s);
    r.integer("hp", m.hp);
    r.integer("hc", m.hc);
    r.choice("reference_mode", m.reference_mode, kRefModes);
    r.number("tilt_limit", m.tilt_limit_rad, true);
    r.vector("Q_z", m.Q_z);
    r.number("R_z", m.R_z);
    r.vector("G_z", m.G_z);
    r.vector("Q_xy", m.Q_xy);
    r.vector("R_xy", m.R_xy);
    r.vector("G_xy", m.G_xy);
  }
  {
    Reader r(top.object("attitude"), "attitude", issues);
    r.number("period", s.attitude.period_s);
    readPid(r, "roll", s.attitude.roll);
    readPid(r, "pitch", s.attitude.pitch);
    readPid(r, "yaw", s.attitude.yaw);
  }
  {
    Reader r(top.object("initial_state"), "initial_state", issues);
    r.vector("position", s.initial_state.position_m);
    r.vector("velocity", s.initial_state.velocity_mps);
    r.vector("euler", s.initial_state.euler_rad);
    r.vector("euler_rates", s.initial_state.euler_rates_radps);
  }
  {
    Reader r(top.object("divergence"), "divergence", issues);
    r.number("max_tilt", s.divergence.max_tilt_rad);
    r.number("max_distance", s.divergence.max_distance_m, true);
  }
}

ordered toOrderedJson(const Scenario& s) {
  const VehicleParams& v = s.vehicle;
  const MpcSettings& m = s.mpc;
  ordered j;
  j["name"] = s.name;
  j["description"] = s.description;
  j["controller"] = nameOf(s.controller, kControllers);
  j["duration"] = s.duration_s;
  j["log_interval"] = s.log_interval_s;
  j["sse_interval"] = s.sse_interval_s;
  j["vehicle"] = {{"arm_length", v.arm_length_m},
                  {"mass", v.mass_kg},
                  {"Ixx", v.Ixx_kgm2},
                  {"Iyy", v.Iyy_kgm2},
                  {"Izz", v.Izz_kgm2},
                  {"Ir", v.Ir_kgm2},
                  {"thrust_coeff", v.thrust_coeff},
                  {"drag_coeff", v.drag_coeff},
                  {"gravity", v.gravity_mps2},
                  {"omega_min", v.omega_min_radps},
                  {"omega_max", num(v.omega_max_radps)},
                  {"gyro_sign", nameOf(v.gyro_sign, kGyro)}};
  j["integrator"] = {{"method", nameOf(s.integrator.method, kMethods)},
                     {"rel_tol", s.integrator.rel_tol},
                     {"abs_tol", s.integrator.abs_tol},
                     {"max_step", num(s.integrator.max_step_s)},
                     {"rk4_step", s.integrator.rk4_step_s}};
  const ReferenceSettings& r = s.reference;
  j["reference"] = {
      {"type", nameOf(r.type, kRefTypes)},
      {"setpoint",
       {{"position", arr(r.setpoint.position_m)}, {"euler", arr(r.setpoint.euler_rad)}}},
      {"circle",
       {{"center", arr(r.circle.center_m)},
        {"radius", r.circle.radius_m},
        {"period", r.circle.period_s},
        {"z_mean", r.circle.z_mean_m},
        {"z_amplitude", r.circle.z_amplitude_m},
        {"yaw", r.circle.yaw_rad}}},
      {"helix",
       {{"center", arr(r.helix.center_m)},
        {"radius", r.helix.radius_m},
        {"period", r.helix.period_s},
        {"z_start", r.helix.z_start_m},
        {"climb_rate", r.helix.climb_rate_mps},
        {"yaw", r.helix.yaw_rad}}}};
  j["open_loop"] = {{"omega", arr(s.open_loop.omega_radps)}, {"period", s.open_loop.period_s}};
  j["pid"] = {{"period", s.pid.period_s},
              {"z", pidToJson(s.pid.z)},
              {"roll", pidToJson(s.pid.roll)},
              {"pitch", pidToJson(s.pid.pitch)},
              {"yaw", pidToJson(s.pid.yaw)}};
  j["mpc"] = {{"dt", m.dt_s},
              {"hp", m.hp},
              {"hc", m.hc},
              {"reference_mode", nameOf(m.reference_mode, kRefModes)},
              {"tilt_limit", num(m.tilt_limit_rad)},
              {"Q_z", arr(m.Q_z)},
              {"R_z", m.R_z},
              {"G_z", arr(m.G_z)},
              {"Q_xy", arr(m.Q_xy)},
              {"R_xy", arr(m.R_xy)},
              {"G_xy", arr(m.G_xy)}};
  j["attitude"] = {{"period", s.attitude.period_s},
                   {"roll", pidToJson(s.attitude.roll)},
                   {"pitch", pidToJson(s.attitude.pitch)},
                   {"yaw", pidToJson(s.attitude.yaw)}};
  j["initial_state"] = {{"position", arr(s.initial_state.position_m)},
                        {"velocity", arr(s.initial_state.velocity_mps)},
                        {"euler", arr(s.initial_state.euler_rad)},
                        {"euler_rates", arr(s.initial_state.euler_rates_radps)}};
  j["divergence"] = {{"max_tilt", s.divergence.max_tilt_rad},
                     {"max_distance", num(s.divergence.max_distance_m)}};
  return j;
}

}  // namespace

json detail::parseJsonText(const std::string& text, const std::string& source) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    // Turn the byte offset into line and column.
    std::size_t line = 1, col = 1;
    const std::size_t end = std::min<std::size_t>(e.byte > 0 ? e.byte - 1 : 0, text.size());
    for (std::size_t i = 0; i < end; ++i) {
      if (text[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    std::string what = e.what();
    const auto pos = what.find("syntax error");
    if (pos != std::string::npos) what = what.substr(pos);
    throw InputError({{source, "",
                       "malformed JSON at line " + std::to_string(line) + ", column " +
                           std::to_string(col) + ": " + what}});
  } catch (const json::exception& e) {
    // E.g. a number literal that overflows a double (1e999).
    throw InputError({{source, "", std::string("invalid JSON: ") + e.what()}});
  }
}

const char* toString(ControllerType c) {
  switch (c) {
    case ControllerType::kOpenLoop:
      return "open_loop";
    case ControllerType::kPid:
      return "pid";
    case ControllerType::kMpc:
      return "mpc";
  }
  return "?";
}

Issues InitialState::validate(const std::string& prefix) const {
  Checker c(prefix);
  for (int i = 0; i < 3; ++i) {
    const std::string k = "[" + std::to_string(i) + "]";
    c.inRange("position" + k, position_m[i], -1e5, 1e5, "m");
    c.inRange("velocity" + k, velocity_mps[i], -1e3, 1e3, "m/s");
    c.inRange("euler" + k, euler_rad[i], -std::numbers::pi, std::numbers::pi, "rad");
    c.inRange("euler_rates" + k, euler_rates_radps[i], -100, 100, "rad/s");
  }
  return c.take();
}

Issues DivergenceSettings::validate(const std::string& prefix) const {
  Checker c(prefix);
  c.inRange("max_tilt", max_tilt_rad, 0.01, std::numbers::pi, "rad");
  if (std::isnan(max_distance_m) || max_distance_m <= 0)
    c.fail("max_distance", formatNumber(max_distance_m), "must be > 0 m, or \"none\"");
  return c.take();
}

double Scenario::controllerPeriod() const {
  switch (controller) {
    case ControllerType::kOpenLoop:
      return open_loop.period_s;
    case ControllerType::kPid:
      return pid.period_s;
    case ControllerType::kMpc:
      return attitude.period_s;
  }
  return attitude.period_s;
}

Issues Scenario::validate() const {
  Issues out;
  Checker c("");
  if (name.empty()) c.fail("name", "\"\"", "must not be empty");
  c.inRange("duration", duration_s, 1e-3, kMaxDuration, "s");
  out = c.take();
  append(out, vehicle.validate());
  append(out, integrator.validate());
  append(out, initial_state.validate());
  append(out, divergence.validate());
  switch (controller) {
    case ControllerType::kOpenLoop:
      append(out, open_loop.validate());
      break;
    case ControllerType::kPid:
      append(out, pid.validate());
      append(out, reference.validate());
      break;
    case ControllerType::kMpc:
      append(out, attitude.validate());
      append(out, mpc.validate(attitude.period_s));
      append(out, reference.validate());
      break;
  }
  const double Ts = controllerPeriod();
  Checker g("");
  for (const auto& [field, v] : {std::pair<const char*, double>{"log_interval", log_interval_s},
                                 {"sse_interval", sse_interval_s}}) {
    if (!std::isfinite(v) || v <= 0) {
      g.fail(field, formatNumber(v), "must be a finite number > 0 s");
    } else if (std::isfinite(Ts) && Ts > 0 && !isMultiple(v, Ts)) {
      g.fail(field, formatNumber(v),
             "must be an integer multiple of the controller period " + formatNumber(Ts) + " s");
    } else if (std::isfinite(duration_s) && duration_s > 0 && duration_s / v > 5e7) {
      g.fail(field, formatNumber(v),
             "too fine for duration " + formatNumber(duration_s) + " s (at most 5e7 rows)");
    }
  }
  append(out, g.take());
  return out;
}

std::string scenarioToJson(const Scenario& s) {
  return toOrderedJson(s).dump(2) + "\n";
}

Scenario scenarioFromJson(const std::string& text, const std::string& source) {
  const json j = detail::parseJsonText(text, source);
  Scenario s;
  Issues issues;
  readScenario(j, s, issues);
  if (issues.empty()) issues = s.validate();
  if (!issues.empty()) throw InputError(std::move(issues));
  return s;
}

Scenario applyOverride(const Scenario& s, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError({{"--set", assignment, "must have the form KEY=VALUE, e.g. mpc.dt=0.05"}});
  const std::string key = assignment.substr(0, eq), text = assignment.substr(eq + 1);
  json value;
  try {
    value = json::parse(text);
  } catch (const json::exception&) {
    value = text;  // a bare word (mpc.reference_mode=zero), or a literal JSON cannot hold (1e999)
  }
  json j = json::parse(scenarioToJson(s));
  // Walk the dotted path, with optional [i] indices; every part must exist already.
  json* node = &j;
  std::string walked;
  std::size_t pos = 0;
  while (pos <= key.size()) {
    const std::size_t dot = key.find('.', pos);
    std::string part = key.substr(pos, dot == std::string::npos ? std::string::npos : dot - pos);
    int index = -1;
    const auto br = part.find('[');
    if (br != std::string::npos && part.back() == ']') {
      try {
        index = std::stoi(part.substr(br + 1, part.size() - br - 2));
      } catch (...) {
        throw InputError({{key, "", "bad index in --set key"}});
      }
      part = part.substr(0, br);
    }
    const std::string here = walked.empty() ? part : walked + "." + part;
    if (!node->is_object() || !node->contains(part)) {
      std::vector<std::string> names;
      if (node->is_object())
        for (auto it = node->begin(); it != node->end(); ++it)
          names.push_back(it.key());
      if (walked == "pid") names.push_back("table_row");
      if (walked == "pid" && part == "table_row") {
        // A Table 5.2 row replaces the explicit gains.
        for (const char* k : {"z", "roll", "pitch", "yaw"})
          node->erase(k);
        (*node)["table_row"] = value;
        node = nullptr;
        break;
      }
      const std::string near = closestName(part, names);
      throw InputError(
          {{here, "",
            "unknown field in --set" +
                (near.empty() ? std::string()
                              : ", did you mean \"" +
                                    (walked.empty() ? near : walked + "." + near) + "\"?")}});
    }
    node = &(*node)[part];
    if (index >= 0) {
      if (!node->is_array() || index >= static_cast<int>(node->size()))
        throw InputError({{here, std::to_string(index),
                           "index out of range (size " +
                               std::to_string(node->is_array() ? node->size() : 0) + ")"}});
      node = &(*node)[static_cast<std::size_t>(index)];
    }
    walked = here;
    if (dot == std::string::npos) break;
    pos = dot + 1;
  }
  if (node) {
    if (node->is_object())
      throw InputError(
          {{key, text,
            "is a section; set one of its fields, e.g. " + key + "." + node->begin().key()}});
    *node = value;
  }
  return scenarioFromJson(j.dump(), "--set " + key);
}

std::vector<std::string> presetNames() {
  std::vector<std::string> names;
  for (const auto& p : detail::kPresets)
    names.emplace_back(p.name);
  return names;
}

std::string presetJson(const std::string& name) {
  for (const auto& p : detail::kPresets)
    if (name == p.name) return p.json;
  return {};
}

std::optional<Scenario> preset(const std::string& name) {
  const std::string text = presetJson(name);
  if (text.empty()) return std::nullopt;
  return scenarioFromJson(text, "preset " + name);
}

Scenario loadScenario(const std::string& name_or_path) {
  if (auto p = preset(name_or_path)) return *p;
  std::ifstream in(name_or_path, std::ios::binary);
  if (!in) {
    std::string names;
    for (const auto& n : presetNames())
      names += (names.empty() ? "" : ", ") + n;
    const std::string near = closestName(name_or_path, presetNames());
    throw InputError(
        {{"--scenario", name_or_path,
          "is neither a bundled preset nor a readable file" +
              (near.empty() ? "" : " (did you mean \"" + near + "\"?)") + "; presets: " + names}});
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return scenarioFromJson(ss.str(), name_or_path);
}

}  // namespace quadtrack
