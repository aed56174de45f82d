#pragma once
/// \file scenario.h
/// A scenario is the immutable description of one run: vehicle, integrator, controller, reference,
/// initial state, duration and logging. It loads from and saves to JSON (format in the README).

#include <Eigen/Core>
#include <limits>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "quadtrack/controllers.h"
#include "quadtrack/integrator.h"
#include "quadtrack/nmpc.h"
#include "quadtrack/parameters.h"
#include "quadtrack/reference.h"
#include "quadtrack/vehicle.h"

namespace quadtrack {

enum class ControllerType { kOpenLoop, kPid, kMpc, kNmpc };
const char* toString(ControllerType c);

struct InitialState {
  Eigen::Vector3d position_m{0, 0, 0};
  Eigen::Vector3d velocity_mps{0, 0, 0};
  Eigen::Vector3d euler_rad{0, 0, 0};  ///< (phi, theta, psi)
  Eigen::Vector3d euler_rates_radps{0, 0, 0};
  /// Rotor speeds at t = 0 when the rotors are states (vehicle.motor_time_constant > 0) [rad/s].
  /// NaN ("auto"): the hover speed of the simulated vehicle for closed-loop runs, the
  /// commanded speeds for open loop.
  Vec4 omega_radps = Vec4::Constant(std::numeric_limits<double>::quiet_NaN());
};

/// A discrete "1 - cos" gust (MIL-HDBK-1797): v(t) = A/2 (1 - cos(2 pi (t - start)/duration))
/// for start <= t <= start + duration, 0 elsewhere; added to the wind.
struct WindGust {
  double start_s = 0;
  double duration_s = 1;
  Eigen::Vector3d amplitude_mps = Eigen::Vector3d::Zero();  ///< peak wind of the gust [m/s]
  bool operator==(const WindGust& o) const = default;
};

enum class TurbulenceModel { kNone, kDryden };

/// Continuous Dryden turbulence, MIL-HDBK-1797 low-altitude forms (docs/model.md §13.3): the
/// scale lengths and intensities follow from the altitude h and the wind speed at 20 ft; the
/// spatial spectra become temporal ones with the airspeed V (Taylor's frozen turbulence). The
/// filters are discretised exactly at sample_time and their output is held between samples.
struct TurbulenceSettings {
  TurbulenceModel model = TurbulenceModel::kNone;
  double wind_speed_20ft_mps = 7.7;  ///< W20; 7.7 m/s (15 kt) light, 15.4 moderate, 23.1 severe
  double altitude_m = 10.0;          ///< h of the scale lengths, [3.048, 304.8] m (10..1000 ft)
  double airspeed_mps = 5.0;         ///< V, the speed of the air past the vehicle [m/s]
  double sample_time_s = 0.01;       ///< generation period; a multiple of the controller period
  int seed = 1;
};

/// The air the vehicle flies in: wind = constant + gusts + turbulence (world frame).
struct EnvironmentSettings {
  Eigen::Vector3d wind_constant_mps = Eigen::Vector3d::Zero();
  std::vector<WindGust> gusts;
  TurbulenceSettings turbulence;
  /// True when any wind model is on (the wind columns are then written).
  bool windActive() const {
    return wind_constant_mps != Eigen::Vector3d::Zero() || !gusts.empty() ||
           turbulence.model != TurbulenceModel::kNone;
  }
};

/// What the controllers see: the true state, delayed and with seeded Gaussian noise.
struct SensorSettings {
  double noise_position_m = 0;    ///< standard deviation on x, y, z [m]
  double noise_velocity_mps = 0;  ///< on x', y', z' [m/s]
  double noise_angles_rad = 0;    ///< on phi, theta, psi [rad]
  double noise_rates_radps = 0;   ///< on phi', theta', psi' [rad/s]
  double delay_s = 0;             ///< measurement delay; a multiple of the controller period
  int seed = 1;
  bool hasNoise() const {
    return noise_position_m > 0 || noise_velocity_mps > 0 || noise_angles_rad > 0 ||
           noise_rates_radps > 0;
  }
  /// True when the controllers see something other than the true state.
  bool active() const { return hasNoise() || delay_s > 0; }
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
  /// The folder of the file this scenario was read from ("" for presets and text): relative
  /// paths in it (reference.csv.file) resolve against it. Not written, not compared.
  std::string base_dir;
  ControllerType controller = ControllerType::kMpc;
  VehicleParams vehicle;
  IntegratorSettings integrator;
  ReferenceSettings reference;
  OpenLoopSettings open_loop;
  PidSetpointSettings pid;
  MpcSettings mpc;
  AttitudeSettings attitude;
  NmpcSettings nmpc;  ///< controller "nmpc" (docs/model.md §17)
  InitialState initial_state;
  DivergenceSettings divergence;
  EnvironmentSettings environment;
  SensorSettings sensors;
  /// Model mismatch: the simulated vehicle's parameters where they differ from `vehicle` (which
  /// the controllers keep). A NaN number ("auto") takes the value of `vehicle`.
  VehicleParams plant = unsetVehicleParams();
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
  /// The controller's base sample time: pid.period, attitude.period (mpc, and nmpc, whose
  /// held move is applied on that grid) or open_loop.period.
  double controllerPeriod() const;
  /// The simulated vehicle: `vehicle` with the numbers `plant` sets.
  VehicleParams plantVehicle() const;
  /// True when `plant` sets a number that differs from `vehicle`.
  bool hasPlantMismatch() const;
  /// True when the plant is the thesis's ideal one: no motor dynamics, drag, wind or mismatch
  /// (the 12-state model of (2.24) alone).
  bool idealPlant() const;

  /// A VehicleParams whose every number is NaN ("auto"): the default of `plant`.
  static VehicleParams unsetVehicleParams();
};

/// Largest accepted duration [s] (about 11.6 days of simulated flight).
inline constexpr double kMaxDuration = 1e6;

/// JSON text of a scenario (every field, stable key order, 2-space indent).
std::string scenarioToJson(const Scenario& s);
/// Parses and validates JSON text; throws InputError naming each bad field (with line/column for
/// malformed JSON). `source` names the file in messages.
Scenario scenarioFromJson(const std::string& text, const std::string& source = "scenario",
                          const std::string& base_dir = "");
/// Reads the files a scenario refers to (reference.csv.file, nmpc.learned_model) when they are
/// not read yet or the name changed: a path relative to s.base_dir, else (a CSV) a bundled
/// example by its bare name.
/// Problems (unreadable file, bad rows with their line and column) are appended to `issues`.
void resolveReferenceFiles(Scenario& s, Issues& issues);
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
