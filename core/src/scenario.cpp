#include "quadtrack/scenario.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "json_reader.h"
#include "param_json.h"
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

/// A value of the JSON tree, collected while walking it, applied in registry order.
struct Found {
  const json* value;
  std::string field;
};

/// Walks one object of the scenario JSON: known fields are collected, sections are walked,
/// anything else is an unknown field (with the closest valid name).
/// The two lists of a scenario file (not registry fields): the timed changes and the gusts.
struct Lists {
  const json* events = nullptr;
  const json* gusts = nullptr;
  const json* waypoints = nullptr;
};

void walk(const json& node, const std::string& prefix, std::vector<const ParamSpec*>& specs,
          std::vector<Found>& found, Lists& lists, Issues& issues) {
  for (auto it = node.begin(); it != node.end(); ++it) {
    const std::string path = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (prefix.empty() && it.key() == "events") {
      lists.events = &it.value();
    } else if (path == "environment.gusts") {
      lists.gusts = &it.value();
    } else if (path == "reference.waypoints.points") {
      lists.waypoints = &it.value();
    } else if (const ParamSpec* p = findParam(path)) {
      specs.push_back(p);
      found.push_back({&it.value(), path});
    } else if (detail::isSection(path)) {
      if (!it.value().is_object()) {
        issues.push_back({path, describe(it.value()), "wrong type: expected an object {...}"});
      } else {
        walk(it.value(), path, specs, found, lists, issues);
      }
    } else {
      const std::vector<std::string> names = detail::childNames(prefix);
      const std::string near = closestName(it.key(), names);
      std::string list;
      for (const auto& n : names)
        list += (list.empty() ? "" : ", ") + n;
      issues.push_back({path, "",
                        "unknown field" + (near.empty() ? " (valid: " + list + ")"
                                                        : ", did you mean \"" + near + "\"?")});
    }
  }
}

void readEvents(const json& j, Scenario& s, Issues& issues) {
  if (!j.is_array()) {
    issues.push_back({"events", describe(j),
                      "wrong type: expected an array of {\"t\": seconds, \"set\": {...}}"});
    return;
  }
  for (std::size_t i = 0; i < j.size(); ++i) {
    const std::string f = "events[" + std::to_string(i) + "]";
    ScenarioEvent e;
    Reader r(&j[i], f, issues);
    r.number("t", e.t_s, false, true);
    if (const json* set = r.get("set", true)) {
      if (!set->is_object() || set->empty()) {
        issues.push_back(
            {f + ".set", describe(*set), "must be an object of one or more \"path\": value pairs"});
      } else {
        for (auto it = set->begin(); it != set->end(); ++it)
          e.set.push_back({it.key(), it.value().dump()});
      }
    }
    s.events.push_back(std::move(e));
  }
}

void readGusts(const json& j, Scenario& s, Issues& issues) {
  if (!j.is_array()) {
    issues.push_back({"environment.gusts", describe(j),
                      "wrong type: expected an array of {\"start\": s, \"duration\": s, "
                      "\"amplitude\": [vx, vy, vz]}"});
    return;
  }
  for (std::size_t i = 0; i < j.size(); ++i) {
    WindGust g;
    Reader r(&j[i], "environment.gusts[" + std::to_string(i) + "]", issues);
    r.number("start", g.start_s, false, true);
    r.number("duration", g.duration_s, false, true);
    r.vector("amplitude", g.amplitude_mps, true);
    s.environment.gusts.push_back(g);
  }
}

void readWaypoints(const json& j, Scenario& s, Issues& issues) {
  const std::string f = "reference.waypoints.points";
  if (!j.is_array()) {
    issues.push_back({f, describe(j),
                      "wrong type: expected an array of [t, x, y, z] rows "
                      "(optionally [t, x, y, z, psi])"});
    return;
  }
  std::vector<Waypoint> points;
  bool ok = true;
  for (std::size_t i = 0; i < j.size(); ++i) {
    const std::string row = f + "[" + std::to_string(i) + "]";
    const json& r = j[i];
    if (!r.is_array() || (r.size() != 4 && r.size() != 5)) {
      issues.push_back({row, describe(r), "must be a row [t, x, y, z] or [t, x, y, z, psi]"});
      ok = false;
      continue;
    }
    double v[5] = {0, 0, 0, 0, std::numeric_limits<double>::quiet_NaN()};
    for (std::size_t k = 0; k < r.size(); ++k) {
      if (!r[k].is_number()) {
        issues.push_back(
            {row + "[" + std::to_string(k) + "]", describe(r[k]), "wrong type: expected a number"});
        ok = false;
      } else {
        v[k] = r[k].get<double>();
      }
    }
    points.push_back({v[0], Eigen::Vector3d(v[1], v[2], v[3]), v[4]});
  }
  if (!ok) return;
  try {
    s.reference.waypoints.path = std::make_shared<const WaypointPath>(std::move(points));
  } catch (const InputError& e) {
    append(issues, e.issues());
  }
}

void readScenario(const json& j, Scenario& s, Issues& issues) {
  if (!j.is_object()) {
    issues.push_back({"(top level)", describe(j), "wrong type: expected an object {...}"});
    return;
  }
  std::vector<const ParamSpec*> specs;
  std::vector<Found> found;
  Lists lists;
  walk(j, "", specs, found, lists, issues);
  // Applied in registry order, not file order: pid.table_row comes before the explicit gains.
  for (const ParamSpec& p : parameterRegistry()) {
    bool seen = false;
    for (std::size_t i = 0; i < specs.size(); ++i)
      if (specs[i] == &p) {
        detail::readParamValue({&p, -1}, *found[i].value, found[i].field, s, issues);
        seen = true;
      }
    if (p.required && !seen) issues.push_back({p.path, "", "missing required field"});
  }
  if (lists.gusts) readGusts(*lists.gusts, s, issues);
  if (lists.waypoints) readWaypoints(*lists.waypoints, s, issues);
  if (lists.events) readEvents(*lists.events, s, issues);
}

ordered toOrderedJson(const Scenario& s) {
  ordered j = ordered::object();
  for (const ParamSpec& p : parameterRegistry()) {
    if (!p.written) continue;
    ordered* node = &j;
    std::size_t pos = 0;
    for (std::size_t dot; (dot = p.path.find('.', pos)) != std::string::npos; pos = dot + 1)
      node = &(*node)[p.path.substr(pos, dot - pos)];
    (*node)[p.path.substr(pos)] = detail::paramToJson(p, s);
  }
  ordered gusts = ordered::array();
  for (const WindGust& g : s.environment.gusts)
    gusts.push_back(
        {{"start", g.start_s},
         {"duration", g.duration_s},
         {"amplitude", {g.amplitude_mps.x(), g.amplitude_mps.y(), g.amplitude_mps.z()}}});
  j["environment"]["gusts"] = gusts;
  // The waypoints, only when there are some (files without them stay as they were).
  if (s.reference.waypoints.path) {
    ordered rows = ordered::array();
    for (const Waypoint& w : s.reference.waypoints.path->points()) {
      ordered r = {w.t_s, w.pos_m.x(), w.pos_m.y(), w.pos_m.z()};
      if (!std::isnan(w.psi_rad)) r.push_back(w.psi_rad);
      rows.push_back(r);
    }
    j["reference"]["waypoints"]["points"] = rows;
  }
  ordered events = ordered::array();
  for (const ScenarioEvent& e : s.events) {
    ordered set = ordered::object();
    for (const Assignment& a : e.set)
      set[a.key] = ordered::parse(detail::parseValueText(a.value).dump());
    events.push_back({{"t", e.t_s}, {"set", set}});
  }
  j["events"] = events;
  return j;
}

/// The cross-field rules; `with_events` also checks the timed changes.
Issues crossFieldIssues(const Scenario& s);
Issues eventIssues(const Scenario& s);

Issues validateScenario(const Scenario& s, bool with_events) {
  Issues out = rangeIssues(s);
  append(out, crossFieldIssues(s));
  if (with_events) append(out, eventIssues(s));
  return out;
}

Issues crossFieldIssues(const Scenario& s) {
  Checker c("");
  if (s.name.empty()) c.fail("name", "\"\"", "must not be empty");
  const VehicleParams& v = s.vehicle;
  if (std::isfinite(v.omega_min_radps) && v.omega_max_radps > 0 &&
      v.omega_max_radps <= v.omega_min_radps)
    c.fail(
        "vehicle.omega_max", formatNumber(v.omega_max_radps),
        "must be greater than vehicle.omega_min = " + formatNumber(v.omega_min_radps) + " rad/s");
  // The simulated vehicle (vehicle with the plant overrides) obeys the same rules.
  const VehicleParams pv = s.plantVehicle();
  if (s.hasPlantMismatch() && std::isfinite(pv.omega_min_radps) && pv.omega_max_radps > 0 &&
      pv.omega_max_radps <= pv.omega_min_radps)
    c.fail("plant.omega_max", formatNumber(pv.omega_max_radps),
           "must be greater than the simulated vehicle's omega_min = " +
               formatNumber(pv.omega_min_radps) + " rad/s");
  auto accelNeedsLag = [&](const char* field, const VehicleParams& veh) {
    if (std::isfinite(veh.rotor_accel_limit_radps2) && !(veh.motor_time_constant_s > 0))
      c.fail(field, formatNumber(veh.rotor_accel_limit_radps2),
             "needs a motor time constant > 0 (it bounds the lagged rotors' acceleration): "
             "set it to \"none\" or set the time constant");
  };
  accelNeedsLag("vehicle.rotor_accel_limit", v);
  if (!std::isnan(s.plant.rotor_accel_limit_radps2) || !std::isnan(s.plant.motor_time_constant_s))
    accelNeedsLag("plant.rotor_accel_limit", pv);
  for (std::size_t i = 0; i < s.environment.gusts.size(); ++i) {
    const WindGust& g = s.environment.gusts[i];
    const std::string f = "environment.gusts[" + std::to_string(i) + "]";
    if (!std::isfinite(g.start_s) || g.start_s < 0)
      c.fail(f + ".start", formatNumber(g.start_s), "must be a finite number >= 0 s");
    if (!std::isfinite(g.duration_s) || g.duration_s <= 0 || g.duration_s > 1e4)
      c.fail(f + ".duration", formatNumber(g.duration_s), "must be within (0, 10000] s");
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(g.amplitude_mps[k]) || std::abs(g.amplitude_mps[k]) > 100)
        c.fail(f + ".amplitude[" + std::to_string(k) + "]", formatNumber(g.amplitude_mps[k]),
               "must be within [-100, 100] m/s");
  }
  const ReferenceSettings& ref = s.reference;
  if (s.controller != ControllerType::kOpenLoop && ref.type == ReferenceType::kCsv && !ref.csv.path)
    c.fail("reference.csv.file", ref.csv.file.empty() ? "\"\"" : ref.csv.file,
           "needs a CSV file of t, x, y, z[, psi] rows for reference.type = csv");
  if (s.controller != ControllerType::kOpenLoop && ref.type == ReferenceType::kWaypoints &&
      !ref.waypoints.path)
    c.fail("reference.waypoints.points", "none",
           "needs at least 2 rows [t, x, y, z] for reference.type = waypoints");
  if (s.controller != ControllerType::kOpenLoop && ref.type != ReferenceType::kSetpoint &&
      ref.heading == HeadingMode::kFromReference &&
      !(ref.type == ReferenceType::kWaypoints && ref.waypoints.path &&
        ref.waypoints.path->hasHeading()) &&
      !(ref.type == ReferenceType::kCsv && ref.csv.path && ref.csv.path->hasHeading()))
    c.fail(
        "reference.heading", "from_reference",
        std::string("needs a reference with its own heading (waypoints or a CSV file with psi); ") +
            toString(ref.type) + " has none: use \"fixed\" or \"velocity\"");
  const MpcSettings& m = s.mpc;
  if (m.hc >= 1 && m.hp >= 1 && m.hc > m.hp)
    c.fail("mpc.hc", std::to_string(m.hc), "must be <= mpc.hp = " + std::to_string(m.hp));
  const double Ta = s.attitude.period_s;
  if (std::isfinite(m.dt_s) && m.dt_s > 0 && std::isfinite(Ta) && Ta > 0 && !isMultiple(m.dt_s, Ta))
    c.fail("mpc.dt", formatNumber(m.dt_s),
           "must be an integer multiple of attitude.period = " + formatNumber(Ta) + " s");
  const double nd = s.nmpc.dt_s;
  if (std::isfinite(nd) && nd > 0 && std::isfinite(Ta) && Ta > 0 && !isMultiple(nd, Ta))
    c.fail("nmpc.dt", formatNumber(nd),
           "must be an integer multiple of attitude.period = " + formatNumber(Ta) + " s");
  if (s.mpc.learned_feedforward && s.nmpc.learned_model.empty())
    c.fail("mpc.learned_feedforward", "true",
           "needs nmpc.learned_model: the model file whose residual is fed forward");
  if (!s.nmpc.learned_model.empty()) {
    if (!s.nmpc.learned || s.nmpc.learned_loaded != s.nmpc.learned_model)
      c.fail("nmpc.learned_model", s.nmpc.learned_model,
             "is not read: needs a model file of quadtrack --learn");
    else
      for (Issue& i :
           s.nmpc.learned->compatibility(s.vehicle, "nmpc.learned_model", s.nmpc.learned_model))
        c.fail(i.field, i.value, i.allowed);
  }
  const double Ts = s.controllerPeriod();
  if (std::isfinite(Ts) && Ts > 0) {
    const double Tt = s.environment.turbulence.sample_time_s;
    if (s.environment.turbulence.model != TurbulenceModel::kNone && std::isfinite(Tt) && Tt > 0 &&
        !isMultiple(Tt, Ts))
      c.fail("environment.turbulence.sample_time", formatNumber(Tt),
             "must be an integer multiple of the controller period " + formatNumber(Ts) + " s");
    const double d = s.sensors.delay_s;
    if (std::isfinite(d) && d > 0 && !isMultiple(d, Ts))
      c.fail(
          "sensors.delay", formatNumber(d),
          "must be 0 or an integer multiple of the controller period " + formatNumber(Ts) + " s");
  }
  for (const auto& [field, iv] : {std::pair<const char*, double>{"log_interval", s.log_interval_s},
                                  {"sse_interval", s.sse_interval_s}}) {
    if (!std::isfinite(iv) || iv <= 0) continue;  // a range issue already
    if (std::isfinite(Ts) && Ts > 0 && !isMultiple(iv, Ts)) {
      c.fail(field, formatNumber(iv),
             "must be an integer multiple of the controller period " + formatNumber(Ts) + " s");
    } else if (std::isfinite(s.duration_s) && s.duration_s > 0 && s.duration_s / iv > 5e7) {
      c.fail(field, formatNumber(iv),
             "too fine for duration " + formatNumber(s.duration_s) + " s (at most 5e7 rows)");
    }
  }
  return c.take();
}

Issues eventIssues(const Scenario& s) {
  Issues out;
  // Each event is applied on top of the description that the events before it left.
  std::vector<std::size_t> order(s.events.size());
  for (std::size_t i = 0; i < order.size(); ++i)
    order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return s.events[a].t_s < s.events[b].t_s; });
  Scenario cur = s;
  for (std::size_t i : order) {
    const ScenarioEvent& e = s.events[i];
    const std::string f = "events[" + std::to_string(i) + "]";
    if (!std::isfinite(e.t_s) || e.t_s < 0 || e.t_s > s.duration_s) {
      out.push_back({f + ".t", formatNumber(e.t_s),
                     "must be within [0, duration = " + formatNumber(s.duration_s) + "] s"});
      continue;
    }
    if (e.set.empty()) {
      out.push_back({f + ".set", "{}", "must change at least one field"});
      continue;
    }
    Issues here;
    Scenario next = cur;
    detail::applyAssignments(next, e.set, "", f + ".set.", true, here);
    if (here.empty()) {
      for (Issue& is : validateScenario(next, false)) {
        is.field = f + ": after it, " + is.field;
        here.push_back(std::move(is));
      }
    }
    if (here.empty()) cur = std::move(next);
    append(out, std::move(here));
  }
  return out;
}

}  // namespace

namespace {
/// A first pass over JSON text that knows where it is: the path of every value (for messages),
/// keys given twice in one object (nlohmann keeps the last one silently), numbers a double cannot
/// hold, and the line and column of a syntax error.
class JsonScout : public nlohmann::json_sax<json> {
 public:
  Issues issues;
  bool syntax_error = false;
  std::string syntax_what;

  bool null() override { return value(); }
  bool boolean(bool) override { return value(); }
  bool number_integer(number_integer_t) override { return value(); }
  bool number_unsigned(number_unsigned_t) override { return value(); }
  bool number_float(number_float_t, const string_t&) override { return value(); }
  bool string(string_t&) override { return value(); }
  bool binary(binary_t&) override { return value(); }
  bool start_object(std::size_t) override {
    value();
    frames_.push_back({false, -1, {}, {}});
    return true;
  }
  bool key(string_t& k) override {
    Frame& f = frames_.back();
    f.key = k;
    if (std::find(f.keys.begin(), f.keys.end(), k) != f.keys.end())
      issues.push_back({path(), "", "is given twice in the same object (only one can count)"});
    f.keys.push_back(k);
    return true;
  }
  bool end_object() override {
    frames_.pop_back();
    return true;
  }
  bool start_array(std::size_t) override {
    value();
    frames_.push_back({true, -1, {}, {}});
    return true;
  }
  bool end_array() override {
    frames_.pop_back();
    return true;
  }
  bool parse_error(std::size_t, const std::string& token,
                   const nlohmann::detail::exception& ex) override {
    if (ex.id == 406) {
      // A number literal beyond the range of a double (1e400): the value at this place.
      value();
      issues.push_back({path(), token, "is out of the range of a double (|x| < 1.8e308)"});
    } else {
      syntax_error = true;
      syntax_what = ex.what();
    }
    return false;
  }

 private:
  struct Frame {
    bool array;
    int index;
    std::string key;
    std::vector<std::string> keys;
  };
  bool value() {
    if (!frames_.empty() && frames_.back().array) ++frames_.back().index;
    return true;
  }
  std::string path() const {
    std::string p;
    for (const Frame& f : frames_) {
      if (f.array)
        p += "[" + std::to_string(std::max(0, f.index)) + "]";
      else
        p += (p.empty() ? "" : ".") + f.key;
    }
    return p.empty() ? std::string("(top level)") : p;
  }
  std::vector<Frame> frames_;
};
}  // namespace

json detail::parseJsonText(const std::string& text, const std::string& source) {
  JsonScout scout;
  bool ok = false;
  try {
    ok = json::sax_parse(text, &scout);
  } catch (const json::exception& e) {
    scout.syntax_error = true;
    scout.syntax_what = e.what();
  }
  if (scout.syntax_error || !ok) {
    if (scout.issues.empty() || scout.syntax_error) {
      // Locate the error: json::parse reports the byte offset; turn it into line and column.
      std::size_t line = 1, col = 1, end = text.size();
      std::string what = scout.syntax_what;
      try {
        [[maybe_unused]] const json probe = json::parse(text);  // throws: the byte offset
      } catch (const json::parse_error& e) {
        end = std::min<std::size_t>(e.byte > 0 ? e.byte - 1 : 0, text.size());
        what = e.what();
      } catch (const json::exception& e) {
        what = e.what();
      }
      for (std::size_t i = 0; i < end; ++i) {
        if (text[i] == '\n') {
          ++line;
          col = 1;
        } else {
          ++col;
        }
      }
      const auto pos = what.find("syntax error");
      if (pos != std::string::npos) what = what.substr(pos);
      Issues out = {{source, "",
                     "malformed JSON at line " + std::to_string(line) + ", column " +
                         std::to_string(col) + ": " + what}};
      throw InputError(std::move(out));
    }
  }
  if (!scout.issues.empty()) {
    for (Issue& i : scout.issues)
      if (source != "scenario" && source.rfind("--", 0) != 0) i.allowed += " (in " + source + ")";
    throw InputError(std::move(scout.issues));
  }
  return json::parse(text);
}

const char* toString(ControllerType c) {
  switch (c) {
    case ControllerType::kOpenLoop:
      return "open_loop";
    case ControllerType::kPid:
      return "pid";
    case ControllerType::kMpc:
      return "mpc";
    case ControllerType::kNmpc:
      return "nmpc";
  }
  return "?";
}

bool ScenarioEvent::operator==(const ScenarioEvent& o) const {
  if (t_s != o.t_s || set.size() != o.set.size()) return false;
  for (std::size_t i = 0; i < set.size(); ++i)
    if (set[i].key != o.set[i].key || set[i].value != o.set[i].value) return false;
  return true;
}

double Scenario::controllerPeriod() const {
  switch (controller) {
    case ControllerType::kOpenLoop:
      return open_loop.period_s;
    case ControllerType::kPid:
      return pid.period_s;
    case ControllerType::kMpc:
    case ControllerType::kNmpc:
      return attitude.period_s;
  }
  return attitude.period_s;
}

VehicleParams Scenario::unsetVehicleParams() {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  VehicleParams v;
  v.arm_length_m = v.mass_kg = v.Ixx_kgm2 = v.Iyy_kgm2 = v.Izz_kgm2 = v.Ir_kgm2 = kNaN;
  v.thrust_coeff = v.drag_coeff = v.gravity_mps2 = v.omega_min_radps = v.omega_max_radps = kNaN;
  v.motor_time_constant_s = v.rotor_accel_limit_radps2 = kNaN;
  v.drag_Nspm.setConstant(kNaN);
  return v;
}

VehicleParams Scenario::plantVehicle() const {
  // Every "plant.<key>" field that holds a number replaces "vehicle.<key>" (the registry
  // declares the two together, so a new vehicle field needs nothing here).
  Scenario merged = *this;
  for (const ParamSpec& p : parameterRegistry()) {
    if (p.path.rfind("plant.", 0) != 0) continue;
    const ParamSpec* v = findParam("vehicle." + p.path.substr(6));
    for (int i = 0; v && i < p.size; ++i) {
      const double x = p.get_number(*this, i);
      if (!std::isnan(x)) v->set_number(merged, i, x);
    }
  }
  return merged.vehicle;
}

bool Scenario::hasPlantMismatch() const {
  // A number the plant block sets that differs from the vehicle's (an override equal to the
  // vehicle's value is no mismatch: the run is the ideal one, bit for bit).
  for (const ParamSpec& p : parameterRegistry()) {
    if (p.path.rfind("plant.", 0) != 0) continue;
    const ParamSpec* v = findParam("vehicle." + p.path.substr(6));
    for (int i = 0; v && i < p.size; ++i) {
      const double x = p.get_number(*this, i);
      if (!std::isnan(x) && x != v->get_number(*this, i)) return true;
    }
  }
  return false;
}

bool Scenario::idealPlant() const {
  if (hasPlantMismatch()) return false;
  return !vehicle.hasMotorDynamics() && !vehicle.hasDrag() && !environment.windActive();
}

Issues Scenario::validate(bool with_events) const {
  return validateScenario(*this, with_events);
}

std::vector<ScenarioEvent> Scenario::eventsByTime() const {
  std::vector<ScenarioEvent> out = events;
  std::stable_sort(out.begin(), out.end(),
                   [](const ScenarioEvent& a, const ScenarioEvent& b) { return a.t_s < b.t_s; });
  return out;
}

std::string scenarioToJson(const Scenario& s) {
  return toOrderedJson(s).dump(2) + "\n";
}

namespace {
/// Reads a file named in a scenario (a path relative to base_dir), sized before it is read: an
/// empty "file" (e.g. under /proc, whose reads can block) and anything beyond `max_bytes` are
/// refused without reading. Returns false with the problem in `why` (empty: no such file).
bool readScenarioFile(const std::string& name, const std::string& base_dir,
                      std::uintmax_t max_bytes, std::string& text, std::string& why,
                      std::string& looked_for) {
  namespace fs = std::filesystem;
  fs::path p(name);
  if (p.is_relative() && !base_dir.empty()) p = fs::path(base_dir) / p;
  looked_for = p.string();
  std::error_code ec;
  why.clear();
  if (!fs::is_regular_file(p, ec)) return false;
  const auto size = fs::file_size(p, ec);
  if (ec || size == 0 || size > max_bytes) {
    why = ec          ? "cannot be read: " + ec.message()
          : size == 0 ? std::string("is empty")
                      : "is larger than " + std::to_string(max_bytes >> 20) + " MB";
    return false;
  }
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  if (!in && !in.eof()) {
    why = "cannot be read";
    return false;
  }
  text = ss.str();
  return true;
}

/// Reads nmpc.learned_model when it is not read yet or the name changed.
void resolveLearnedModel(Scenario& s, Issues& issues) {
  NmpcSettings& n = s.nmpc;
  if (n.learned_model.empty()) {
    n.learned.reset();
    n.learned_loaded.clear();
    return;
  }
  if (n.learned && n.learned_loaded == n.learned_model) return;
  n.learned.reset();
  n.learned_loaded.clear();
  std::string text, why, looked_for;
  if (!readScenarioFile(n.learned_model, s.base_dir, 16u << 20, text, why, looked_for)) {
    issues.push_back({"nmpc.learned_model", n.learned_model,
                      why.empty() ? "is not a readable file (looked for " + looked_for +
                                        "); write one with quadtrack --learn"
                                  : why + " (a model file of quadtrack --learn, at most 16 MB)"});
    return;
  }
  try {
    n.learned = std::make_shared<const LearnedModel>(
        LearnedModel::fromJson(text, n.learned_model, "nmpc.learned_model"));
    n.learned_loaded = n.learned_model;
  } catch (const InputError& e) {
    append(issues, e.issues());
  }
}
}  // namespace

void resolveReferenceFiles(Scenario& s, Issues& issues) {
  resolveLearnedModel(s, issues);
  CsvRef& c = s.reference.csv;
  if (c.file.empty()) {
    c.path.reset();
    c.loaded.clear();
    return;
  }
  if (c.path && c.loaded == c.file) return;
  namespace fs = std::filesystem;
  fs::path p(c.file);
  if (p.is_relative() && !s.base_dir.empty()) p = fs::path(s.base_dir) / p;
  std::error_code ec;
  std::string text;
  if (fs::is_regular_file(p, ec)) {
    // Sized before it is read: an empty "file" (e.g. under /proc, whose reads can block) and
    // anything beyond 64 MB (about 2 million rows) are refused without reading.
    const auto size = fs::file_size(p, ec);
    if (ec || size == 0 || size > (64u << 20)) {
      issues.push_back({"reference.csv.file", c.file,
                        ec          ? "cannot be read: " + ec.message()
                        : size == 0 ? std::string("is empty: needs rows t, x, y, z[, psi]")
                                    : "is larger than 64 MB"});
      return;
    }
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    if (!in && !in.eof()) {
      issues.push_back({"reference.csv.file", c.file, "cannot be read"});
      return;
    }
    text = ss.str();
  } else {
    text = bundledReferenceCsv(c.file);
    if (text.empty()) {
      std::string names;
      for (const std::string& n : bundledReferenceNames())
        names += (names.empty() ? "" : ", ") + n;
      issues.push_back({"reference.csv.file", c.file,
                        "is not a readable file (looked for " + p.string() +
                            ") nor a bundled example (" + names + ")"});
      return;
    }
  }
  try {
    c.path = SplinePath::fromCsv(text, c.file);
    c.loaded = c.file;
  } catch (const InputError& e) {
    append(issues, e.issues());
  }
}

namespace {
/// An event's changes are one transaction applied in the order written ("mpc.Q_z": [1, 2] then
/// "mpc.Q_z[0]": 3 is not the other way round), but a parsed JSON object sorts its keys: the
/// order is taken from a second, order-keeping parse of the text (only when an event has more
/// than one change), so that a file reads as it was written and a written scenario reads back
/// to the same text.
void keepEventOrder(const std::string& text, const json& j, Scenario& s) {
  bool needed = false;
  for (const ScenarioEvent& e : s.events)
    needed = needed || e.set.size() > 1;
  if (!needed || !j.is_object() || !j.contains("events")) return;
  const nlohmann::ordered_json o = nlohmann::ordered_json::parse(text, nullptr, false);
  if (o.is_discarded() || !o.contains("events") || !o["events"].is_array() ||
      o["events"].size() != s.events.size())
    return;
  for (std::size_t i = 0; i < s.events.size(); ++i) {
    const nlohmann::ordered_json& ev = o["events"][i];
    if (!ev.is_object() || !ev.contains("set") || !ev["set"].is_object()) continue;
    const nlohmann::ordered_json& set = ev["set"];
    std::vector<Assignment>& changes = s.events[i].set;
    if (set.size() != changes.size()) continue;  // a key given twice: the scout reported it
    std::vector<Assignment> ordered_changes;
    for (auto it = set.begin(); it != set.end(); ++it) {
      const auto found = std::find_if(changes.begin(), changes.end(),
                                      [&](const Assignment& a) { return a.key == it.key(); });
      if (found == changes.end()) return;
      ordered_changes.push_back(*found);
    }
    changes = std::move(ordered_changes);
  }
}
}  // namespace

Scenario scenarioFromJson(const std::string& text, const std::string& source,
                          const std::string& base_dir) {
  const json j = detail::parseJsonText(text, source);
  Scenario s;
  s.base_dir = base_dir;
  Issues issues;
  readScenario(j, s, issues);
  keepEventOrder(text, j, s);
  if (issues.empty()) resolveReferenceFiles(s, issues);
  if (issues.empty()) issues = s.validate();
  if (!issues.empty()) throw InputError(std::move(issues));
  return s;
}

Scenario applyOverride(const Scenario& s, const std::string& assignment) {
  return applyOverrides(s, {assignment});
}

Scenario applyOverrides(const Scenario& s, const std::vector<std::string>& assignments) {
  std::vector<Assignment> changes;
  Issues issues;
  for (const std::string& a : assignments) {
    try {
      changes.push_back(parseAssignment(a, "--set"));
    } catch (const InputError& e) {
      append(issues, e.issues());
    }
  }
  if (!issues.empty()) throw InputError(std::move(issues));
  return applyChanges(s, changes, "--set");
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
  std::error_code ec;
  if (std::filesystem::is_directory(name_or_path, ec))
    throw InputError({{"--scenario", name_or_path,
                       "is a directory: give a preset name or a scenario .json file"}});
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
  const std::string dir = std::filesystem::path(name_or_path).parent_path().string();
  return scenarioFromJson(ss.str(), name_or_path, dir.empty() ? "." : dir);
}

}  // namespace quadtrack
