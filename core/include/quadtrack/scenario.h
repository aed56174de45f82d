#pragma once
/// \file scenario.h
/// A scenario is the immutable description of one run: vehicle, integrator, controller, reference,
/// initial state, duration and logging. It loads from and saves to JSON (format in the README).

#include <Eigen/Core>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "quadtrack/controllers.h"
#include "quadtrack/integrator.h"
#include "quadtrack/parameters.h"
#include "quadtrack/reference.h"
#include "quadtrack/vehicle.h"

namespace quadtrack {

enum class ControllerType { kOpenLoop, kPid, kMpc };
const char* toString(ControllerType c);

struct InitialState {
  Eigen::Vector3d position_m{0, 0, 0};
  Eigen::Vector3d velocity_mps{0, 0, 0};
  Eigen::Vector3d euler_rad{0, 0, 0};  ///< (phi, theta, psi)
  Eigen::Vector3d euler_rates_radps{0, 0, 0};
};

/// When a closed-loop run counts as diverged (docs/model.md §11). Open-loop runs tumble on
/// purpose (§5.1), so for them only a non-finite state counts.
struct DivergenceSettings {
  double max_tilt_rad = std::numbers::pi / 2;  ///< |phi| or |theta| beyond this
  double max_distance_m = 50.0;  ///< MPC: distance from the reference; PID: |z - z_ref|
};

/// A timed change: at the first controller tick at or after t_s, the assignments are applied
/// as one transaction, on the same path as a live edit (a payload picked up at 10 s, a gain
/// schedule, an integrator switch). Fields that need a Reset cannot be changed by an event.
struct ScenarioEvent {
  double t_s = 0;
  std::vector<Assignment> set;
  bool operator==(const ScenarioEvent& o) const;
};

struct Scenario {
  std::string name = "untitled";
  std::string description;
  ControllerType controller = ControllerType::kMpc;
  VehicleParams vehicle;
  IntegratorSettings integrator;
  ReferenceSettings reference;
  OpenLoopSettings open_loop;
  PidSetpointSettings pid;
  MpcSettings mpc;
  AttitudeSettings attitude;
  InitialState initial_state;
  DivergenceSettings divergence;
  double duration_s = 40.0;           ///< simulated time [s], (0, 1e6]
  double log_interval_s = 0.01;       ///< CSV row spacing [s]; a multiple of the controller period
  double sse_interval_s = 0.01;       ///< sampling of the metrics, SSE (5.1) included [s]
  std::vector<ScenarioEvent> events;  ///< timed changes, in the order they were given

  /// Every problem of every field (whatever controller is active), of the cross-field rules
  /// and of the events; empty when the scenario can run.
  /// Without `with_events` the timed changes are not checked (a description in force mid-run).
  Issues validate(bool with_events = true) const;
  /// The events ordered by time (stable: events at one instant keep their order).
  std::vector<ScenarioEvent> eventsByTime() const;
  /// The controller's base sample time: pid.period, attitude.period or open_loop.period.
  double controllerPeriod() const;
};

/// Largest accepted duration [s] (about 11.6 days of simulated flight).
inline constexpr double kMaxDuration = 1e6;

/// JSON text of a scenario (every field, stable key order, 2-space indent).
std::string scenarioToJson(const Scenario& s);
/// Parses and validates JSON text; throws InputError naming each bad field (with line/column for
/// malformed JSON). `source` names the file in messages.
Scenario scenarioFromJson(const std::string& text, const std::string& source = "scenario");
/// Applies one --set KEY=VALUE as a transaction (applyChanges() with one change): KEY is a JSON
/// path ("mpc.dt", "vehicle.mass", "mpc.Q_z[0]"), VALUE is JSON (numbers, "none", arrays) or a
/// bare word taken as a string. Throws InputError.
Scenario applyOverride(const Scenario& s, const std::string& assignment);
/// Applies every --set at once, then validates (so "mpc.hp=10" and "mpc.hc=5" work in either
/// order). Throws InputError with every problem.
Scenario applyOverrides(const Scenario& s, const std::vector<std::string>& assignments);

/// The bundled presets (resources/scenarios/*.json, compiled in).
std::vector<std::string> presetNames();
std::optional<Scenario> preset(const std::string& name);
/// The raw JSON text of a bundled preset, or empty.
std::string presetJson(const std::string& name);

/// Loads NAME (a bundled preset) or a path to a .json file; throws InputError.
Scenario loadScenario(const std::string& name_or_path);

}  // namespace quadtrack
