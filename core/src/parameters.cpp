#include "quadtrack/parameters.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <type_traits>

#include "param_json.h"
#include "quadtrack/scenario.h"

namespace quadtrack {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = std::numbers::pi;
using S = Scenario;

// Compile time: the registry is built once, at the first lookup, so its code is kept out of line
// ([[gnu::noinline]] on Decl's members, the entry makers and the sections below) and its strings
// are passed as views. Inlined into one function of ~120 entries it took clang 134 s to compile
// with the fuzzer's instrumentation (CI's fuzz stage) and GCC 37 s at -O3; now 68 s and 32 s.

/// Fluent declaration of one entry; the accessor is a generic lambda returning a reference to
/// the member, so that one lambda serves both the const reader and the writer.
class Decl {
 public:
  [[gnu::noinline]] explicit Decl(ParamSpec p) : p_(std::move(p)) {}
  [[gnu::noinline]] Decl& unit(std::string_view u) {
    p_.unit = u;
    return *this;
  }
  /// Closed range [lo, hi].
  [[gnu::noinline]] Decl& range(double lo, double hi) {
    p_.min = lo;
    p_.max = hi;
    return *this;
  }
  /// Finite and > 0.
  [[gnu::noinline]] Decl& positive() {
    p_.min = 0;
    p_.min_open = true;
    p_.max = kInf;
    p_.max_open = true;
    return *this;
  }
  /// Finite and >= 0.
  [[gnu::noinline]] Decl& nonNegative() {
    p_.min = 0;
    p_.max = kInf;
    p_.max_open = true;
    return *this;
  }
  /// Any finite number.
  [[gnu::noinline]] Decl& finite() {
    p_.min = -kInf;
    p_.max = kInf;
    p_.min_open = p_.max_open = true;
    return *this;
  }
  [[gnu::noinline]] Decl& openBelow() {
    p_.min_open = true;
    return *this;
  }
  [[gnu::noinline]] Decl& openAbove() {
    p_.max_open = true;
    return *this;
  }
  [[gnu::noinline]] Decl& noneAllowed() {
    p_.none_allowed = true;
    return *this;
  }
  [[gnu::noinline]] Decl& autoAllowed() {
    p_.auto_allowed = true;
    return *this;
  }
  [[gnu::noinline]] Decl& slider(double lo, double hi, bool log = false) {
    p_.slider_min = lo;
    p_.slider_max = hi;
    p_.log_scale = log;
    return *this;
  }
  [[gnu::noinline]] Decl& tunable() {
    p_.tunable = true;
    return *this;
  }
  [[gnu::noinline]] Decl& update(UpdateClass u) {
    p_.update = u;
    return *this;
  }
  [[gnu::noinline]] Decl& label(std::string_view l, const std::vector<std::string>& elements = {}) {
    p_.label = l;
    p_.elements = elements;
    return *this;
  }
  [[gnu::noinline]] Decl& help(std::string_view h) {
    p_.help = h;
    return *this;
  }
  [[gnu::noinline]] Decl& required() {
    p_.required = true;
    return *this;
  }
  [[gnu::noinline]] Decl& inputOnly() {
    p_.written = false;
    return *this;
  }
  [[gnu::noinline]] ~Decl() {}
  [[gnu::noinline]] ParamSpec take() { return std::move(p_); }

 private:
  ParamSpec p_;
};

template <class Acc>
[[gnu::noinline]] Decl real(std::string_view path, Acc acc) {
  ParamSpec p;
  p.path = path;
  p.kind = ParamKind::kReal;
  using T = std::remove_cvref_t<decltype(acc(std::declval<S&>()))>;
  if constexpr (std::is_same_v<T, double>) {
    p.size = 1;
    p.get_number = [acc](const S& s, int) { return acc(s); };
    p.set_number = [acc](S& s, int, double v) { acc(s) = v; };
  } else {
    p.size = static_cast<int>(T::SizeAtCompileTime);
    p.get_number = [acc](const S& s, int i) { return acc(s)[i]; };
    p.set_number = [acc](S& s, int i, double v) { acc(s)[i] = v; };
  }
  return Decl(std::move(p));
}

template <class Acc>
[[gnu::noinline]] Decl integer(std::string_view path, Acc acc) {
  ParamSpec p;
  p.path = path;
  p.kind = ParamKind::kInteger;
  p.get_number = [acc](const S& s, int) { return static_cast<double>(acc(s)); };
  p.set_number = [acc](S& s, int, double v) { acc(s) = static_cast<int>(std::lround(v)); };
  return Decl(std::move(p));
}

template <class E, class Acc>
[[gnu::noinline]] Decl choice(std::string_view path, Acc acc,
                              std::vector<std::pair<std::string, E>> options) {
  ParamSpec p;
  p.path = path;
  p.kind = ParamKind::kChoice;
  for (const auto& o : options)
    p.choices.push_back(o.first);
  p.get_text = [acc, options](const S& s) {
    for (const auto& o : options)
      if (o.second == acc(s)) return o.first;
    return std::string("?");
  };
  p.set_text = [acc, options](S& s, const std::string& name) {
    for (const auto& o : options)
      if (o.first == name) acc(s) = o.second;
  };
  return Decl(std::move(p));
}

template <class Acc>
[[gnu::noinline]] Decl text(std::string_view path, Acc acc) {
  ParamSpec p;
  p.path = path;
  p.kind = ParamKind::kText;
  p.get_text = [acc](const S& s) { return acc(s); };
  p.set_text = [acc](S& s, const std::string& v) { acc(s) = v; };
  return Decl(std::move(p));
}

/// The six fields of one PID loop (Simulink's parallel form, pid.h).
template <class Acc>
void pidLoop(std::vector<ParamSpec>& out, const std::string& prefix, const std::string& loop,
             Acc acc, bool with_integral) {
  using U = UpdateClass;
  out.push_back(real(
                    prefix + ".P", [acc](auto& s) -> auto& { return acc(s).P; })
                    .finite()
                    .slider(0.01, 100, true)
                    .tunable()
                    .update(U::kRebuildController)
                    .label(loop + (with_integral ? " P" : " Kp"))
                    .help("Proportional gain.")
                    .take());
  out.push_back(real(
                    prefix + ".I", [acc](auto& s) -> auto& { return acc(s).I; })
                    .unit("1/s")
                    .finite()
                    .slider(0, 1)
                    .tunable()
                    .update(U::kRebuildController)
                    .label(loop + " I")
                    .help("Integral gain.")
                    .take());
  out.push_back(real(
                    prefix + ".D", [acc](auto& s) -> auto& { return acc(s).D; })
                    .unit("s")
                    .finite()
                    .slider(0.01, 100, true)
                    .tunable()
                    .update(U::kRebuildController)
                    .label(loop + (with_integral ? " D" : " Kd"))
                    .help("Derivative gain.")
                    .take());
  out.push_back(real(
                    prefix + ".N", [acc](auto& s) -> auto& { return acc(s).N; })
                    .unit("1/s")
                    .positive()
                    .slider(0.1, 1000, true)
                    .tunable()
                    .update(U::kRebuildController)
                    .label(loop + " N")
                    .help("Derivative filter coefficient.")
                    .take());
  out.push_back(
      choice(
          prefix + ".derivative_on", [acc](auto& s) -> auto& { return acc(s).derivative_on; },
          std::vector<std::pair<std::string, DerivativeOn>>{
              {"error", DerivativeOn::kError}, {"measurement", DerivativeOn::kMeasurement}})
          .update(U::kRebuildController)
          .label(loop + " derivative on")
          .help("\"error\" (Simulink's default, a step kicks) or \"measurement\".")
          .take());
  out.push_back(
      real(
          prefix + ".integrator_limit", [acc](auto& s) -> auto& { return acc(s).integrator_limit; })
          .nonNegative()
          .noneAllowed()
          .slider(0.1, 100, true)
          .update(U::kRebuildController)
          .label(loop + " integral clamp")
          .help("Clamp on |I * integral(e)| (anti-windup); \"none\" for no clamp.")
          .take());
}

/// The registry under construction, declared in sections of one function each (code generation
/// grows faster than linearly with a function's size).
struct Builder {
  std::vector<ParamSpec> r;      ///< the entries, in the order they are listed
  std::vector<ParamSpec> plant;  ///< the model-mismatch twins, listed after the sensors
  const std::vector<std::string> xyz = {"x", "y", "z"}, euler = {"φ", "θ", "ψ"},
                                 rotors = {"Ω1", "Ω2", "Ω3", "Ω4"};
};

[[gnu::noinline]] void push(std::vector<ParamSpec>& r, Decl& d) {
  r.push_back(d.take());
}

/// The run: name, controller, duration and the log's spacing.
[[gnu::noinline]] void declareRun(Builder& b) {
  using U = UpdateClass;
  std::vector<ParamSpec>& r = b.r;
  auto add = [&r](Decl& d) { push(r, d); };
  add(text(
          "name", [](auto& s) -> auto& { return s.name; })
          .label("Name"));
  add(text(
          "description", [](auto& s) -> auto& { return s.description; })
          .label("Description"));
  add(choice(
          "controller", [](auto& s) -> auto& { return s.controller; },
          std::vector<std::pair<std::string, ControllerType>>{
              {"open_loop", ControllerType::kOpenLoop},
              {"pid", ControllerType::kPid},
              {"mpc", ControllerType::kMpc},
              {"nmpc", ControllerType::kNmpc}})
          .required()
          .update(U::kNeedsReset)
          .label("Controller")
          .help("E-SSPC + PD attitude (§4.2), nonlinear MPC on the full model (§17 of "
                "docs/model.md), PID set point (§3) or open loop (§5.1)."));
  add(real(
          "duration", [](auto& s) -> auto& { return s.duration_s; })
          .unit("s")
          .range(1e-3, kMaxDuration)
          .required()
          .slider(0.5, 3600, true)
          .update(U::kNeedsReset)
          .label("Duration")
          .help("Simulated time."));
  add(real(
          "log_interval", [](auto& s) -> auto& { return s.log_interval_s; })
          .unit("s")
          .positive()
          .slider(0.001, 1, true)
          .update(U::kNeedsReset)
          .label("Log interval")
          .help("Spacing of the CSV rows; a multiple of the controller period."));
  add(real(
          "sse_interval", [](auto& s) -> auto& { return s.sse_interval_s; })
          .unit("s")
          .positive()
          .slider(0.001, 1, true)
          .update(U::kNeedsReset)
          .label("Metric interval")
          .help("Sampling of the metrics and of SSE (5.1); a multiple of the controller period."));
}

/// The vehicle (Table 5.1), its rotors and their model-mismatch twins.
[[gnu::noinline]] void declareVehicle(Builder& b) {
  using U = UpdateClass;
  std::vector<ParamSpec>& r = b.r;
  auto add = [&r](Decl& d) { push(r, d); };
  const auto& xyz = b.xyz;
  auto& plant = b.plant;
  // Vehicle (Table 5.1): the plant and every controller read it. Each numeric field also
  // gets its model-mismatch twin "plant.<key>" (declared here, listed after the sensors):
  // the simulated vehicle's value, "auto" = the same as vehicle.<key>.
  auto addVehicle = [&](const std::string& key, auto vacc, Decl d) {
    ParamSpec v = d.take();
    ParamSpec pl = v;
    pl.path = "plant." + key;
    pl.auto_allowed = true;
    pl.tunable = false;
    pl.label = "Plant: " + v.label;
    pl.help = "The simulated vehicle's " + v.label + " (the controllers keep vehicle." + key +
              "); \"auto\" = the same.";
    const ParamSpec proto = real(
                                "", [vacc](auto& s) -> auto& { return vacc(s.plant); })
                                .take();
    pl.get_number = proto.get_number;
    pl.set_number = proto.set_number;
    r.push_back(std::move(v));
    plant.push_back(std::move(pl));
  };
  auto vehicle = [&](const char* key, auto vacc, const char* unit, const char* label, double lo,
                     double hi, const char* help) {
    addVehicle(
        key, vacc,
        real(
            std::string("vehicle.") + key, [vacc](auto& s) -> auto& { return vacc(s.vehicle); })
            .unit(unit)
            .positive()
            .slider(lo, hi, true)
            .update(U::kRebuildController)
            .label(label)
            .help(help));
  };
  auto vehicleReal = [&](const char* key, auto vacc) {
    return real(
        std::string("vehicle.") + key, [vacc](auto& s) -> auto& { return vacc(s.vehicle); });
  };
  vehicle(
      "arm_length", [](auto& v) -> auto& { return v.arm_length_m; }, "m", "Arm length l", 0.05, 1,
      "Rotor centre to vehicle centre.");
  vehicle(
      "mass", [](auto& v) -> auto& { return v.mass_kg; }, "kg", "Mass m", 0.1, 10, "Vehicle mass.");
  vehicle(
      "Ixx", [](auto& v) -> auto& { return v.Ixx_kgm2; }, "kg m^2", "Inertia Ixx", 1e-4, 0.1,
      "Body inertia about x_B.");
  vehicle(
      "Iyy", [](auto& v) -> auto& { return v.Iyy_kgm2; }, "kg m^2", "Inertia Iyy", 1e-4, 0.1,
      "Body inertia about y_B.");
  vehicle(
      "Izz", [](auto& v) -> auto& { return v.Izz_kgm2; }, "kg m^2", "Inertia Izz", 1e-4, 0.1,
      "Body inertia about z_B.");
  {
    auto acc = [](auto& v) -> auto& {
      return v.Ir_kgm2;
    };
    addVehicle("Ir", acc,
               vehicleReal("Ir", acc)
                   .unit("kg m^2")
                   .nonNegative()
                   .slider(1e-8, 1e-4, true)
                   .tunable()
                   .update(U::kRebuildController)
                   .label("Rotor inertia Ir")
                   .help("Rotor inertia of the gyroscopic term (2.20)."));
  }
  vehicle(
      "thrust_coeff", [](auto& v) -> auto& { return v.thrust_coeff; }, "N s^2", "Thrust coeff. b",
      1e-6, 1e-3, "f_i = b Ω_i² (the thesis's k ≡ b).");
  vehicle(
      "drag_coeff", [](auto& v) -> auto& { return v.drag_coeff; }, "N m s^2", "Drag coeff. d", 1e-8,
      1e-4, "τ_i = d Ω_i².");
  {
    auto acc = [](auto& v) -> auto& {
      return v.gravity_mps2;
    };
    addVehicle("gravity", acc,
               vehicleReal("gravity", acc)
                   .unit("m/s^2")
                   .positive()
                   .slider(0.1, 20)
                   .update(U::kRebuildController)
                   .label("Gravity g"));
  }
  {
    auto acc = [](auto& v) -> auto& {
      return v.omega_min_radps;
    };
    addVehicle("omega_min", acc,
               vehicleReal("omega_min", acc)
                   .unit("rad/s")
                   .nonNegative()
                   .slider(0, 300)
                   .update(U::kRebuildController)
                   .label("Ω min")
                   .help("Lowest rotor speed; squared speeds below are clamped."));
  }
  {
    auto acc = [](auto& v) -> auto& {
      return v.omega_max_radps;
    };
    addVehicle("omega_max", acc,
               vehicleReal("omega_max", acc)
                   .unit("rad/s")
                   .positive()
                   .noneAllowed()
                   .slider(100, 2000)
                   .update(U::kRebuildController)
                   .label("Ω max")
                   .help("Highest rotor speed; \"none\" as in the thesis."));
  }
  add(choice(
          "vehicle.gyro_sign", [](auto& s) -> auto& { return s.vehicle.gyro_sign; },
          std::vector<std::pair<std::string, GyroSign>>{
              {"eq_2_20", GyroSign::kEquation2_20}, {"as_printed_2_24", GyroSign::kAsPrinted2_24}})
          .update(U::kRebuildController)
          .label("Gyroscopic sign")
          .help("(2.20): ω_Γ = Ω1 − Ω2 + Ω3 − Ω4, or (2.24) as printed."));
  // Beyond the thesis (docs/model.md §13): rotor lag and drag, off (0) by default.
  {
    auto acc = [](auto& v) -> auto& {
      return v.motor_time_constant_s;
    };
    addVehicle("motor_time_constant", acc,
               vehicleReal("motor_time_constant", acc)
                   .unit("s")
                   .range(0, 1)
                   .slider(0, 0.2)
                   .update(U::kRebuildController)
                   .label("Motor time constant τ")
                   .help("First-order rotor lag Ω' = (Ω_c − Ω)/τ; 0 = instantaneous rotors (the "
                         "thesis)."));
  }
  {
    auto acc = [](auto& v) -> auto& {
      return v.rotor_accel_limit_radps2;
    };
    addVehicle("rotor_accel_limit", acc,
               vehicleReal("rotor_accel_limit", acc)
                   .unit("rad/s^2")
                   .positive()
                   .noneAllowed()
                   .slider(100, 1e5, true)
                   .update(U::kRebuildController)
                   .label("Rotor accel. limit")
                   .help("Bound on |Ω'| of the lagged rotors (needs τ > 0); \"none\" for no "
                         "bound."));
  }
  {
    auto acc = [](auto& v) -> auto& {
      return v.drag_Nspm;
    };
    addVehicle("drag", acc,
               vehicleReal("drag", acc)
                   .unit("N s/m")
                   .range(0, 100)
                   .slider(0, 2)
                   .update(U::kRebuildController)
                   .label("Drag D", xyz)
                   .help("Diagonal translational drag along x_B, y_B, z_B: F = −D (v − v_wind)."));
  }
}

/// The integrator (ode45-like by default).
[[gnu::noinline]] void declareIntegrator(Builder& b) {
  using U = UpdateClass;
  std::vector<ParamSpec>& r = b.r;
  auto add = [&r](Decl& d) { push(r, d); };
  // Integrator.
  add(choice(
          "integrator.method", [](auto& s) -> auto& { return s.integrator.method; },
          std::vector<std::pair<std::string, IntegratorMethod>>{
              {"dopri45", IntegratorMethod::kDormandPrince45}, {"rk4", IntegratorMethod::kRk4}})
          .update(U::kRebuildIntegrator)
          .label("Integrator")
          .help("Adaptive Dormand-Prince 5(4) (ode45) or fixed-step RK4."));
  add(real(
          "integrator.rel_tol", [](auto& s) -> auto& { return s.integrator.rel_tol; })
          .range(1e-13, 0.1)
          .slider(1e-12, 1e-2, true)
          .update(U::kRebuildIntegrator)
          .label("Relative tolerance"));
  add(real(
          "integrator.abs_tol", [](auto& s) -> auto& { return s.integrator.abs_tol; })
          .range(1e-16, 1.0)
          .slider(1e-14, 1e-2, true)
          .update(U::kRebuildIntegrator)
          .label("Absolute tolerance"));
  add(real(
          "integrator.max_step", [](auto& s) -> auto& { return s.integrator.max_step_s; })
          .unit("s")
          .positive()
          .noneAllowed()
          .slider(1e-5, 0.1, true)
          .update(U::kRebuildIntegrator)
          .label("Maximum step")
          .help("Upper bound on a Dormand-Prince step; \"none\" for no bound."));
  add(real(
          "integrator.rk4_step", [](auto& s) -> auto& { return s.integrator.rk4_step_s; })
          .unit("s")
          .range(1e-7, 1.0)
          .slider(1e-5, 0.01, true)
          .update(U::kRebuildIntegrator)
          .label("RK4 step")
          .help("Largest RK4 step; each controller interval is split evenly."));
}

/// The references (§5.3 and beyond).
[[gnu::noinline]] void declareReference(Builder& b) {
  std::vector<ParamSpec>& r = b.r;
  auto add = [&r](Decl& d) { push(r, d); };
  const auto& xyz = b.xyz;
  const auto& euler = b.euler;
  // Reference (§5.3): evaluated at every tick.
  add(choice(
          "reference.type", [](auto& s) -> auto& { return s.reference.type; },
          std::vector<std::pair<std::string, ReferenceType>>{
              {"setpoint", ReferenceType::kSetpoint},
              {"circle", ReferenceType::kCircle},
              {"helix", ReferenceType::kHelix},
              {"figure8", ReferenceType::kFigure8},
              {"waypoints", ReferenceType::kWaypoints},
              {"csv", ReferenceType::kCsv}})
          .label("Reference"));
  add(choice(
          "reference.heading", [](auto& s) -> auto& { return s.reference.heading; },
          std::vector<std::pair<std::string, HeadingMode>>{
              {"fixed", HeadingMode::kFixed},
              {"from_reference", HeadingMode::kFromReference},
              {"velocity", HeadingMode::kVelocity}})
          .label("Heading ψ_r")
          .help("Trajectories: \"fixed\" (the type's yaw), \"from_reference\" (the waypoints' "
                "psi) or \"velocity\" (face the direction of travel, unwrapped)."));
  add(real(
          "reference.setpoint.position",
          [](auto& s) -> auto& { return s.reference.setpoint.position_m; })
          .unit("m")
          .finite()
          .slider(-20, 20)
          .label("Target", xyz));
  add(real(
          "reference.setpoint.euler",
          [](auto& s) -> auto& { return s.reference.setpoint.euler_rad; })
          .unit("rad")
          .range(-kPi, kPi)
          .slider(-1.5, 1.5)
          .label("Target", euler)
          .help("PID runs track all three angles; the MPC uses ψ as ψ_r."));
  auto trajectory = [&](const std::string& p, auto get) {
    add(real(
            p + ".center", [get](auto& s) -> auto& { return get(s).center_m; })
            .unit("m")
            .finite()
            .slider(-10, 10)
            .label("Centre", {"x", "y"}));
    add(real(
            p + ".radius", [get](auto& s) -> auto& { return get(s).radius_m; })
            .unit("m")
            .nonNegative()
            .slider(0, 5)
            .label("Radius r"));
    add(real(
            p + ".period", [get](auto& s) -> auto& { return get(s).period_s; })
            .unit("s")
            .range(0.1, 1e6)
            .slider(1, 200, true)
            .label("Period 2π/ω"));
  };
  trajectory(
      "reference.circle", [](auto& s) -> auto& { return s.reference.circle; });
  add(real(
          "reference.circle.z_mean", [](auto& s) -> auto& { return s.reference.circle.z_mean_m; })
          .unit("m")
          .finite()
          .slider(0, 20)
          .label("Mean height z̄"));
  add(real(
          "reference.circle.z_amplitude",
          [](auto& s) -> auto& { return s.reference.circle.z_amplitude_m; })
          .unit("m")
          .finite()
          .slider(-10, 10)
          .label("Height amplitude a"));
  add(real(
          "reference.circle.yaw", [](auto& s) -> auto& { return s.reference.circle.yaw_rad; })
          .unit("rad")
          .range(-kPi, kPi)
          .slider(-3.14, 3.14)
          .label("Yaw ψ_r"));
  trajectory(
      "reference.helix", [](auto& s) -> auto& { return s.reference.helix; });
  add(real(
          "reference.helix.z_start", [](auto& s) -> auto& { return s.reference.helix.z_start_m; })
          .unit("m")
          .finite()
          .slider(0, 20)
          .label("Start height z0"));
  add(real(
          "reference.helix.climb_rate",
          [](auto& s) -> auto& { return s.reference.helix.climb_rate_mps; })
          .unit("m/s")
          .finite()
          .slider(-1, 1)
          .label("Climb rate c"));
  add(real(
          "reference.helix.yaw", [](auto& s) -> auto& { return s.reference.helix.yaw_rad; })
          .unit("rad")
          .range(-kPi, kPi)
          .slider(-3.14, 3.14)
          .label("Yaw ψ_r"));

  // Figure-eight and waypoints (beyond the thesis, docs/model.md §14).
  add(real(
          "reference.figure8.center", [](auto& s) -> auto& { return s.reference.figure8.center_m; })
          .unit("m")
          .finite()
          .slider(-10, 10)
          .label("Centre", {"x", "y"}));
  add(real(
          "reference.figure8.amplitude_x",
          [](auto& s) -> auto& { return s.reference.figure8.amplitude_x_m; })
          .unit("m")
          .finite()
          .slider(-10, 10)
          .label("Amplitude a (x)")
          .help("x = cx + a sin(ω t)."));
  add(real(
          "reference.figure8.amplitude_y",
          [](auto& s) -> auto& { return s.reference.figure8.amplitude_y_m; })
          .unit("m")
          .finite()
          .slider(-10, 10)
          .label("Amplitude b (y)")
          .help("y = cy + b sin(2 ω t)."));
  add(real(
          "reference.figure8.period", [](auto& s) -> auto& { return s.reference.figure8.period_s; })
          .unit("s")
          .range(0.1, 1e6)
          .slider(1, 200, true)
          .label("Period 2π/ω"));
  add(real(
          "reference.figure8.z", [](auto& s) -> auto& { return s.reference.figure8.z_m; })
          .unit("m")
          .finite()
          .slider(0, 20)
          .label("Height z0"));
  add(real(
          "reference.figure8.yaw", [](auto& s) -> auto& { return s.reference.figure8.yaw_rad; })
          .unit("rad")
          .range(-kPi, kPi)
          .slider(-3.14, 3.14)
          .label("Yaw ψ_r"));
  add(choice(
          "reference.waypoints.interpolation",
          [](auto& s) -> auto& { return s.reference.waypoints.interpolation; },
          std::vector<std::pair<std::string, WaypointInterpolation>>{
              {"min_jerk", WaypointInterpolation::kMinJerk},
              {"smooth", WaypointInterpolation::kSmooth}})
          .label("Interpolation")
          .help("\"min_jerk\": a rest-to-rest quintic per leg (stops at every waypoint); "
                "\"smooth\": minimum snap through them (docs/model.md §14.2)."));
  add(real(
          "reference.waypoints.yaw", [](auto& s) -> auto& { return s.reference.waypoints.yaw_rad; })
          .unit("rad")
          .range(-kPi, kPi)
          .slider(-3.14, 3.14)
          .label("Yaw ψ_r")
          .help("The heading for reference.heading = fixed."));

  add(text(
          "reference.csv.file", [](auto& s) -> auto& { return s.reference.csv.file; })
          .label("CSV file")
          .help("Rows t, x, y, z[, psi] (a header line and # comments allowed), splined; a path "
                "relative to the scenario file, or a bundled example (spiral.csv)."));
  add(real(
          "reference.csv.yaw", [](auto& s) -> auto& { return s.reference.csv.yaw_rad; })
          .unit("rad")
          .range(-kPi, kPi)
          .slider(-3.14, 3.14)
          .label("Yaw ψ_r")
          .help("The heading for reference.heading = fixed."));
}

/// Open loop (§5.1) and the PID set-point controller (§3).
[[gnu::noinline]] void declareOpenLoopAndPid(Builder& b) {
  using U = UpdateClass;
  std::vector<ParamSpec>& r = b.r;
  auto add = [&r](Decl& d) { push(r, d); };
  const auto& rotors = b.rotors;
  // Open loop (§5.1).
  add(real(
          "open_loop.omega", [](auto& s) -> auto& { return s.open_loop.omega_radps; })
          .unit("rad/s")
          .nonNegative()
          .slider(150, 300)
          .label("Rotor speed", rotors)
          .help("Commanded rotor speeds, held for the whole run."));
  add(real(
          "open_loop.period", [](auto& s) -> auto& { return s.open_loop.period_s; })
          .unit("s")
          .range(1e-6, 1.0)
          .slider(1e-4, 0.01, true)
          .update(U::kNeedsReset)
          .label("Period")
          .help("Event spacing of the open loop (the speeds never change)."));

  // PID set point (§3, Table 5.2).
  add(real(
          "pid.period", [](auto& s) -> auto& { return s.pid.period_s; })
          .unit("s")
          .range(1e-6, 0.1)
          .slider(0.0002, 0.01, true)
          .update(U::kNeedsReset)
          .label("Period")
          .help("Sample time of the four PID loops."));
  {
    ParamSpec row;
    row.path = "pid.table_row";
    row.kind = ParamKind::kChoice;
    row.choices = tableRowNames();
    row.written = false;
    row.update = U::kRebuildController;
    row.label = "Table 5.2 row";
    row.help =
        "Sets all PID gains to a row of Table 5.2 (row1..row7, best = row7); "
        "explicit gains in the same file override it.";
    row.get_text = [](const S&) { return std::string(); };
    row.set_text = [](S& s, const std::string& name) { tableRow(name, s.pid); };
    r.push_back(std::move(row));
  }
  pidLoop(
      r, "pid.z", "z", [](auto& s) -> auto& { return s.pid.z; }, true);
  pidLoop(
      r, "pid.roll", "roll", [](auto& s) -> auto& { return s.pid.roll; }, true);
  pidLoop(
      r, "pid.pitch", "pitch", [](auto& s) -> auto& { return s.pid.pitch; }, true);
  pidLoop(
      r, "pid.yaw", "yaw", [](auto& s) -> auto& { return s.pid.yaw; }, true);
}

/// The E-SSPC (§4.2), its constraints and the PD attitude loops it feeds.
[[gnu::noinline]] void declareEsspc(Builder& b) {
  using U = UpdateClass;
  std::vector<ParamSpec>& r = b.r;
  auto add = [&r](Decl& d) { push(r, d); };
  // E-SSPC (§4.2.1, §5.3).
  add(real(
          "mpc.dt", [](auto& s) -> auto& { return s.mpc.dt_s; })
          .unit("s")
          .range(1e-4, 10.0)
          .slider(0.005, 0.5, true)
          .tunable()
          .update(U::kRebuildController)
          .label("Sample time Δt")
          .help("A multiple of the attitude period."));
  add(integer(
          "mpc.hp", [](auto& s) -> auto& { return s.mpc.hp; })
          .range(1, 500)
          .slider(1, 60)
          .tunable()
          .update(U::kRebuildController)
          .label("Prediction horizon hp")
          .help("Steps of Δt."));
  add(integer(
          "mpc.hc", [](auto& s) -> auto& { return s.mpc.hc; })
          .range(1, 500)
          .slider(1, 60)
          .tunable()
          .update(U::kRebuildController)
          .label("Control horizon hc")
          .help("hc ≤ hp; later moves are held."));
  add(choice(
          "mpc.reference_mode", [](auto& s) -> auto& { return s.mpc.reference_mode; },
          std::vector<std::pair<std::string, MpcReferenceMode>>{
              {"zero", MpcReferenceMode::kZero}, {"as_printed", MpcReferenceMode::kAsPrinted}})
          .update(U::kRebuildController)
          .label("Reference vectors")
          .help("X^r, U~^r of (4.13)/(4.14): zero (consistent) or as printed."));
  add(choice(
          "mpc.disturbance_model", [](auto& s) -> auto& { return s.mpc.disturbance_model; },
          std::vector<std::pair<std::string, DisturbanceModel>>{
              {"none", DisturbanceModel::kNone}, {"input_step", DisturbanceModel::kInputStep}})
          .update(U::kRebuildController)
          .label("Disturbance model")
          .help("\"input_step\": estimate a constant input disturbance per subsystem and remove "
                "the steady-state offset it causes (docs/model.md §13.5)."));
  add(choice(
          "mpc.learned_feedforward", [](auto& s) -> auto& { return s.mpc.learned_feedforward; },
          std::vector<std::pair<std::string, bool>>{{"false", false}, {"true", true}})
          .update(U::kRebuildController)
          .label("Learned feed-forward")
          .help("true: the residual acceleration of nmpc.learned_model is fed forward as a known "
                "disturbance of each subsystem (docs/model.md §18.3)."));
  add(real(
          "mpc.observer_pole", [](auto& s) -> auto& { return s.mpc.observer_pole; })
          .range(0, 1)
          .openAbove()
          .slider(0, 0.99)
          .update(U::kRebuildController)
          .label("Observer pole")
          .help("Per MPC sample: the disturbance estimate's error shrinks by this factor."));
  // The constrained E-SSPC (docs/model.md §13.6).
  add(choice(
          "mpc.constraints.enabled", [](auto& s) -> auto& { return s.mpc.constraints.enabled; },
          std::vector<std::pair<std::string, bool>>{{"false", false}, {"true", true}})
          .update(U::kRebuildController)
          .label("Constrained (QP)")
          .help("true: the moves are a QP with the bounds below; false: the closed form and the "
                "post-hoc tilt limit."));
  add(real(
          "mpc.constraints.tilt", [](auto& s) -> auto& { return s.mpc.constraints.tilt_rad; })
          .unit("rad")
          .range(0, kPi / 2)
          .openBelow()
          .openAbove()
          .noneAllowed()
          .slider(0.05, 1.5, false)
          .update(U::kRebuildController)
          .label("Tilt bound")
          .help("|φ_r|, |θ_r| bound enforced inside the QP through (u_x, u_y)."));
  add(choice(
          "mpc.constraints.thrust", [](auto& s) -> auto& { return s.mpc.constraints.thrust; },
          std::vector<std::pair<std::string, ThrustBound>>{
              {"rotor_limits", ThrustBound::kRotorLimits}, {"none", ThrustBound::kNone}})
          .update(U::kRebuildController)
          .label("Thrust bound")
          .help("U1 between 4 b Ω_min² and 4 b Ω_max² (vehicle.omega_min, omega_max), or none."));
  add(real(
          "mpc.constraints.move_rate", [](auto& s) -> auto& { return s.mpc.constraints.move_rate; })
          .unit("per sample")
          .positive()
          .noneAllowed()
          .slider(0.01, 10, true)
          .update(U::kRebuildController)
          .label("Move rate", {"U1 [N]", "u_x, u_y"})
          .help("Largest change of U1 [N] and of u_x, u_y per MPC sample; \"none\" for no bound."));
  add(real(
          "mpc.constraints.z_min", [](auto& s) -> auto& { return s.mpc.constraints.z_min_m; })
          .unit("m")
          .finite()
          .noneAllowed()
          .slider(-5, 20)
          .update(U::kRebuildController)
          .label("Height floor z_min")
          .help("Soft floor on the predicted height (a slack with an exact penalty); \"none\"."));
  add(real(
          "mpc.tilt_limit", [](auto& s) -> auto& { return s.mpc.tilt_limit_rad; })
          .unit("rad")
          .range(0, kPi / 2)
          .openBelow()
          .noneAllowed()
          .slider(0.05, 1.5707963, false)
          .tunable()
          .update(U::kRebuildController)
          .label("Tilt limit")
          .help("Limit on φ_r, θ_r; \"none\" is the printed law."));
  auto weight = [&](const char* key, auto acc, bool positive, const char* label,
                    std::vector<std::string> elements, const char* help) {
    Decl d = real(std::string("mpc.") + key, acc);
    if (positive)
      d.positive();
    else
      d.nonNegative();
    add(d.slider(positive ? 0.001 : 0.01, positive ? 100 : 1000, true)
            .tunable()
            .update(U::kRebuildController)
            .label(label, std::move(elements))
            .help(help));
  };
  weight(
      "Q_z", [](auto& s) -> auto& { return s.mpc.Q_z; }, false, "Q_z", {"z", "ż"},
      "Per prediction step, on the (z, ż) error.");
  weight(
      "R_z", [](auto& s) -> auto& { return s.mpc.R_z; }, true, "R_z (U1)", {},
      "Per move, on U1 − U1r; > 0.");
  weight(
      "G_z", [](auto& s) -> auto& { return s.mpc.G_z; }, false, "G_z", {"z", "ż"},
      "Terminal, on the (z, ż) error.");
  weight(
      "Q_xy", [](auto& s) -> auto& { return s.mpc.Q_xy; }, false, "Q_xy", {"x", "ẋ", "y", "ẏ"},
      "Per prediction step, on the (x, ẋ, y, ẏ) error.");
  weight(
      "R_xy", [](auto& s) -> auto& { return s.mpc.R_xy; }, true, "R_xy", {"u_x", "u_y"},
      "Per move, on (u_x, u_y) − reference; > 0.");
  weight(
      "G_xy", [](auto& s) -> auto& { return s.mpc.G_xy; }, false, "G_xy", {"x", "ẋ", "y", "ẏ"},
      "Terminal, on the (x, ẋ, y, ẏ) error.");

  // PD attitude loops (§4.2.2).
  add(real(
          "attitude.period", [](auto& s) -> auto& { return s.attitude.period_s; })
          .unit("s")
          .range(1e-6, 0.1)
          .slider(0.0002, 0.01, true)
          .update(U::kNeedsReset)
          .label("Period")
          .help("Sample time of the attitude loops; must divide mpc.dt."));
  pidLoop(
      r, "attitude.roll", "roll", [](auto& s) -> auto& { return s.attitude.roll; }, false);
  pidLoop(
      r, "attitude.pitch", "pitch", [](auto& s) -> auto& { return s.attitude.pitch; }, false);
  pidLoop(
      r, "attitude.yaw", "yaw", [](auto& s) -> auto& { return s.attitude.yaw; }, false);
}

/// The nonlinear MPC.
[[gnu::noinline]] void declareNmpc(Builder& b) {
  using U = UpdateClass;
  std::vector<ParamSpec>& r = b.r;
  auto add = [&r](Decl& d) { push(r, d); };
  const auto& xyz = b.xyz;
  const auto& euler = b.euler;
  // Nonlinear MPC on the full model (docs/model.md §17).
  add(real(
          "nmpc.dt", [](auto& s) -> auto& { return s.nmpc.dt_s; })
          .unit("s")
          .range(1e-3, 1.0)
          .slider(0.01, 0.2, true)
          .tunable()
          .update(U::kRebuildController)
          .label("Sample time Δt")
          .help("Sample time and shooting interval; a multiple of attitude.period."));
  add(integer(
          "nmpc.horizon", [](auto& s) -> auto& { return s.nmpc.horizon; })
          .range(1, 60)
          .slider(2, 60)
          .tunable()
          .update(U::kRebuildController)
          .label("Horizon N")
          .help("Intervals of Δt predicted by the full model (at most 60: a sample's cost grows "
                "as N^3)."));
  add(integer(
          "nmpc.rk4_steps", [](auto& s) -> auto& { return s.nmpc.rk4_steps; })
          .range(1, 10)
          .slider(1, 8)
          .update(U::kRebuildController)
          .label("RK4 steps per Δt")
          .help("Of the prediction model's discretisation."));
  auto nweight = [&](const char* key, auto acc, const char* label,
                     std::vector<std::string> elements, const char* help, bool positive) {
    Decl d = real(std::string("nmpc.") + key, acc);
    if (positive)
      d.positive();
    else
      d.nonNegative();
    add(d.slider(0.01, 1000, true)
            .tunable()
            .update(U::kRebuildController)
            .label(label, std::move(elements))
            .help(help));
  };
  nweight(
      "Q_position", [](auto& s) -> auto& { return s.nmpc.Q_position; }, "Q position", xyz,
      "Per step, on the position error.", false);
  nweight(
      "Q_velocity", [](auto& s) -> auto& { return s.nmpc.Q_velocity; }, "Q velocity",
      {"ẋ", "ẏ", "ż"}, "Per step, on the velocity error.", false);
  nweight(
      "Q_attitude", [](auto& s) -> auto& { return s.nmpc.Q_attitude; }, "Q attitude", euler,
      "Per step, on φ, θ (reference 0) and ψ − ψ_r.", false);
  nweight(
      "Q_rates", [](auto& s) -> auto& { return s.nmpc.Q_rates; }, "Q rates", {"φ̇", "θ̇", "ψ̇"},
      "Per step, on the Euler rates (reference 0).", false);
  nweight(
      "R_input", [](auto& s) -> auto& { return s.nmpc.R_input; }, "R input", {},
      "Per move and rotor, on Ω²/Ω_H² minus the thrust feed-forward; > 0.", true);
  nweight(
      "terminal_factor", [](auto& s) -> auto& { return s.nmpc.terminal_factor; }, "Terminal factor",
      {}, "The last step's weight is this times Q.", false);
  add(choice(
          "nmpc.disturbance_model", [](auto& s) -> auto& { return s.nmpc.disturbance_model; },
          std::vector<std::pair<std::string, DisturbanceModel>>{
              {"none", DisturbanceModel::kNone}, {"input_step", DisturbanceModel::kInputStep}})
          .update(U::kRebuildController)
          .label("Disturbance model")
          .help("\"input_step\": estimate a constant acceleration the model misses (mass, drag, "
                "wind) and predict with it: no steady offset (docs/model.md §17.3)."));
  add(real(
          "nmpc.observer_pole", [](auto& s) -> auto& { return s.nmpc.observer_pole; })
          .range(0, 1)
          .openAbove()
          .slider(0, 0.99)
          .update(U::kRebuildController)
          .label("Observer pole")
          .help("Per NMPC sample: the disturbance estimate's error shrinks by this factor."));
  add(integer(
          "nmpc.max_iterations", [](auto& s) -> auto& { return s.nmpc.max_iterations; })
          .range(1, 50)
          .slider(1, 20)
          .update(U::kRebuildController)
          .label("SQP iterations")
          .help("1: real-time iteration (one Gauss-Newton step per sample); more: iterate until "
                "the moves change by less than the tolerance."));
  add(real(
          "nmpc.tolerance", [](auto& s) -> auto& { return s.nmpc.tolerance; })
          .range(0, 1)
          .openBelow()
          .slider(1e-12, 1e-2, true)
          .update(U::kRebuildController)
          .label("SQP tolerance")
          .help("Largest change of a normalised move that ends the iterations."));
  add(choice(
          "nmpc.constraints.enabled", [](auto& s) -> auto& { return s.nmpc.constraints.enabled; },
          std::vector<std::pair<std::string, bool>>{{"false", false}, {"true", true}})
          .update(U::kRebuildController)
          .label("State constraints")
          .help("true: the tilt, floor and thrust-rate bounds below act on the predicted "
                "trajectory; the rotor-speed limits always do."));
  add(real(
          "nmpc.constraints.tilt", [](auto& s) -> auto& { return s.nmpc.constraints.tilt_rad; })
          .unit("rad")
          .range(0, kPi / 2)
          .openBelow()
          .openAbove()
          .noneAllowed()
          .slider(0.05, 1.5, false)
          .update(U::kRebuildController)
          .label("Tilt bound")
          .help("|φ|, |θ| of the predicted states."));
  add(real(
          "nmpc.constraints.move_rate",
          [](auto& s) -> auto& { return s.nmpc.constraints.move_rate[0]; })
          .unit("N per sample")
          .positive()
          .noneAllowed()
          .slider(0.01, 10, true)
          .update(U::kRebuildController)
          .label("Thrust rate")
          .help("Largest change of U1 from one move to the next; \"none\" for no bound."));
  add(real(
          "nmpc.constraints.z_min", [](auto& s) -> auto& { return s.nmpc.constraints.z_min_m; })
          .unit("m")
          .finite()
          .noneAllowed()
          .slider(-5, 20)
          .update(U::kRebuildController)
          .label("Height floor z_min")
          .help("Hard floor on the predicted height; \"none\"."));

  add(text(
          "nmpc.learned_model", [](auto& s) -> auto& { return s.nmpc.learned_model; })
          .update(U::kRebuildController)
          .label("Learned model")
          .help("A model file of quadtrack --learn: its residual acceleration is added to the "
                "prediction model (docs/model.md §18); \"\" for none. A path relative to the "
                "scenario file."));
}

/// Where the run starts and when it has diverged.
[[gnu::noinline]] void declareInitialStateAndDivergence(Builder& b) {
  using U = UpdateClass;
  std::vector<ParamSpec>& r = b.r;
  auto add = [&r](Decl& d) { push(r, d); };
  const auto& xyz = b.xyz;
  const auto& euler = b.euler;
  const auto& rotors = b.rotors;
  // Initial state: where the run starts (only t = 0 reads it).
  add(real(
          "initial_state.position", [](auto& s) -> auto& { return s.initial_state.position_m; })
          .unit("m")
          .range(-1e5, 1e5)
          .slider(-20, 20)
          .update(U::kNeedsReset)
          .label("Position", xyz));
  add(real(
          "initial_state.velocity", [](auto& s) -> auto& { return s.initial_state.velocity_mps; })
          .unit("m/s")
          .range(-1e3, 1e3)
          .slider(-5, 5)
          .update(U::kNeedsReset)
          .label("Velocity", xyz));
  add(real(
          "initial_state.euler", [](auto& s) -> auto& { return s.initial_state.euler_rad; })
          .unit("rad")
          .range(-kPi, kPi)
          .slider(-1, 1)
          .update(U::kNeedsReset)
          .label("Angle", euler));
  add(real(
          "initial_state.euler_rates",
          [](auto& s) -> auto& { return s.initial_state.euler_rates_radps; })
          .unit("rad/s")
          .range(-100, 100)
          .slider(-5, 5)
          .update(U::kNeedsReset)
          .label("Angle rate", euler));
  add(real(
          "initial_state.omega", [](auto& s) -> auto& { return s.initial_state.omega_radps; })
          .unit("rad/s")
          .range(0, 1e4)
          .autoAllowed()
          .slider(0, 400)
          .update(U::kNeedsReset)
          .label("Rotor speed", rotors)
          .help("Where lagged rotors (τ > 0) start; \"auto\": hover (closed loop) or the "
                "commanded speeds (open loop)."));

  // Divergence: checked after every tick.
  add(real(
          "divergence.max_tilt", [](auto& s) -> auto& { return s.divergence.max_tilt_rad; })
          .unit("rad")
          .range(0.01, kPi)
          .slider(0.1, 3.14)
          .label("Maximum tilt")
          .help("A closed-loop run with |φ| or |θ| beyond this has diverged."));
  add(real(
          "divergence.max_distance", [](auto& s) -> auto& { return s.divergence.max_distance_m; })
          .unit("m")
          .positive()
          .noneAllowed()
          .slider(1, 1000, true)
          .label("Maximum distance")
          .help("MPC: from the reference; PID: |z − z_ref|; \"none\" for no limit."));
}

/// The environment (wind and gusts).
[[gnu::noinline]] void declareEnvironment(Builder& b) {
  using U = UpdateClass;
  std::vector<ParamSpec>& r = b.r;
  auto add = [&r](Decl& d) { push(r, d); };
  const auto& xyz = b.xyz;
  // Environment (docs/model.md §13.2-13.3): the wind, off by default. environment.gusts is a
  // list (read and written by the scenario file, like events).
  add(real(
          "environment.wind.constant",
          [](auto& s) -> auto& { return s.environment.wind_constant_mps; })
          .unit("m/s")
          .range(-100, 100)
          .slider(-10, 10)
          .label("Wind", xyz)
          .help("World-frame wind velocity."));
  add(choice(
          "environment.turbulence.model",
          [](auto& s) -> auto& { return s.environment.turbulence.model; },
          std::vector<std::pair<std::string, TurbulenceModel>>{
              {"none", TurbulenceModel::kNone}, {"dryden", TurbulenceModel::kDryden}})
          .update(U::kNeedsReset)
          .label("Turbulence")
          .help("Continuous Dryden turbulence (MIL-HDBK-1797), or none."));
  add(real(
          "environment.turbulence.wind_speed_20ft",
          [](auto& s) -> auto& { return s.environment.turbulence.wind_speed_20ft_mps; })
          .unit("m/s")
          .range(0, 50)
          .slider(0, 25)
          .update(U::kRebuildController)
          .label("Wind at 20 ft")
          .help("Sets the intensities: 7.7 light, 15.4 moderate, 23.1 severe (15/30/45 kt)."));
  add(real(
          "environment.turbulence.altitude",
          [](auto& s) -> auto& { return s.environment.turbulence.altitude_m; })
          .unit("m")
          .range(3.048, 304.8)
          .slider(3.048, 304.8, true)
          .update(U::kRebuildController)
          .label("Altitude h")
          .help("Altitude of the low-altitude scale lengths (10 to 1000 ft)."));
  add(real(
          "environment.turbulence.airspeed",
          [](auto& s) -> auto& { return s.environment.turbulence.airspeed_mps; })
          .unit("m/s")
          .range(0.1, 100)
          .slider(0.5, 30, true)
          .update(U::kRebuildController)
          .label("Airspeed V")
          .help(
              "Speed of the air past the vehicle: turns the spatial spectra into temporal ones."));
  add(real(
          "environment.turbulence.sample_time",
          [](auto& s) -> auto& { return s.environment.turbulence.sample_time_s; })
          .unit("s")
          .range(1e-6, 1)
          .slider(0.001, 0.1, true)
          .update(U::kNeedsReset)
          .label("Sample time")
          .help("Generation period (exact discretisation, held in between); a multiple of the "
                "controller period."));
  add(integer(
          "environment.turbulence.seed",
          [](auto& s) -> auto& { return s.environment.turbulence.seed; })
          .range(0, 2147483647)
          .slider(0, 1000)
          .update(U::kNeedsReset)
          .label("Seed"));
}

/// The sensors.
[[gnu::noinline]] void declareSensors(Builder& b) {
  using U = UpdateClass;
  std::vector<ParamSpec>& r = b.r;
  auto add = [&r](Decl& d) { push(r, d); };
  // Sensors (docs/model.md §13.4): what the controllers see.
  auto noise = [&](const char* key, auto acc, const char* unit, const char* label, double hi) {
    add(real(std::string("sensors.noise.") + key, acc)
            .unit(unit)
            .range(0, 100)
            .slider(0, hi)
            .label(label)
            .help("Standard deviation of the Gaussian noise on what the controllers see."));
  };
  noise(
      "position", [](auto& s) -> auto& { return s.sensors.noise_position_m; }, "m",
      "Position noise σ", 0.1);
  noise(
      "velocity", [](auto& s) -> auto& { return s.sensors.noise_velocity_mps; }, "m/s",
      "Velocity noise σ", 0.2);
  noise(
      "angles", [](auto& s) -> auto& { return s.sensors.noise_angles_rad; }, "rad", "Angle noise σ",
      0.02);
  noise(
      "rates", [](auto& s) -> auto& { return s.sensors.noise_rates_radps; }, "rad/s",
      "Rate noise σ", 0.2);
  add(real(
          "sensors.delay", [](auto& s) -> auto& { return s.sensors.delay_s; })
          .unit("s")
          .range(0, 10)
          .slider(0, 0.1)
          .update(U::kNeedsReset)
          .label("Delay")
          .help("A multiple of the controller period; the first measurement is held until then."));
  add(integer(
          "sensors.seed", [](auto& s) -> auto& { return s.sensors.seed; })
          .range(0, 2147483647)
          .slider(0, 1000)
          .update(U::kNeedsReset)
          .label("Seed"));
}

std::vector<ParamSpec> buildRegistry() {
  Builder b;
  declareRun(b);
  declareVehicle(b);
  declareIntegrator(b);
  declareReference(b);
  declareOpenLoopAndPid(b);
  declareEsspc(b);
  declareNmpc(b);
  declareInitialStateAndDivergence(b);
  declareEnvironment(b);
  declareSensors(b);
  // Model mismatch: the simulated vehicle (declared with the vehicle above).
  for (ParamSpec& p : b.plant)
    b.r.push_back(std::move(p));
  return std::move(b.r);
}

/// Bounds print as the user would write them: pi and pi/2 by name.
std::string trimmedNumber(double v) {
  if (v == kPi) return "pi";
  if (v == -kPi) return "-pi";
  if (v == kPi / 2) return "pi/2";
  return formatNumber(v);
}

bool isDigits(std::string_view s) {
  return !s.empty() && s.size() <= 6 &&
         std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

}  // namespace

const char* toString(UpdateClass u) {
  switch (u) {
    case UpdateClass::kNextSample:
      return "next sample";
    case UpdateClass::kRebuildController:
      return "rebuilds the controller";
    case UpdateClass::kRebuildIntegrator:
      return "rebuilds the integrator";
    case UpdateClass::kNeedsReset:
      return "needs Reset";
  }
  return "?";
}

std::string ParamSpec::elementPath(int i) const {
  return size > 1 ? path + "[" + std::to_string(i) + "]" : path;
}

std::string ParamSpec::elementLabel(int i) const {
  if (size <= 1 || i < 0) return label;
  const std::string e =
      i < static_cast<int>(elements.size()) ? elements[i] : "[" + std::to_string(i) + "]";
  return label + " " + e;
}

bool ParamSpec::inRange(double v) const {
  if (none_allowed && v == kInf) return true;
  if (auto_allowed && std::isnan(v)) return true;
  if (!std::isfinite(v)) return false;
  if (min_open ? !(v > min) : !(v >= min)) return false;
  if (max_open ? !(v < max) : !(v <= max)) return false;
  return true;
}

std::string ParamSpec::allowedText() const {
  std::string t;
  if (kind == ParamKind::kInteger) {
    t = "must be an integer in [" + trimmedNumber(min) + ", " + trimmedNumber(max) + "]";
  } else if (std::isinf(min) && std::isinf(max)) {
    t = "must be a finite number";
  } else if (std::isinf(max)) {
    t = std::string("must be a finite number ") + (min_open ? "> " : ">= ") + trimmedNumber(min);
  } else if (std::isinf(min)) {
    t = std::string("must be a finite number ") + (max_open ? "< " : "<= ") + trimmedNumber(max);
  } else {
    t = std::string("must be within ") + (min_open ? "(" : "[") + trimmedNumber(min) + ", " +
        trimmedNumber(max) + (max_open ? ")" : "]");
  }
  if (!unit.empty()) t += " " + unit;
  if (none_allowed) t += ", or \"none\"";
  if (auto_allowed) t += ", or \"auto\"";
  return t;
}

const std::vector<ParamSpec>& parameterRegistry() {
  static const std::vector<ParamSpec> registry = buildRegistry();
  return registry;
}

const ParamSpec* findParam(std::string_view path) {
  for (const ParamSpec& p : parameterRegistry())
    if (p.path == path) return &p;
  return nullptr;
}

std::vector<std::string> detail::childNames(std::string_view prefix) {
  std::vector<std::string> out;
  const std::string pre = prefix.empty() ? std::string() : std::string(prefix) + ".";
  auto addName = [&out](std::string n) {
    if (std::find(out.begin(), out.end(), n) == out.end()) out.push_back(std::move(n));
  };
  for (const ParamSpec& p : parameterRegistry()) {
    if (p.path.compare(0, pre.size(), pre) != 0) continue;
    const std::string rest = p.path.substr(pre.size());
    addName(rest.substr(0, rest.find('.')));
  }
  if (prefix.empty()) addName("events");
  if (prefix == "environment") addName("gusts");
  if (prefix == "reference.waypoints") addName("points");
  return out;
}

bool detail::isSection(std::string_view path) {
  const std::string pre = std::string(path) + ".";
  for (const ParamSpec& p : parameterRegistry())
    if (p.path.compare(0, pre.size(), pre) == 0) return true;
  return false;
}

ParamRef resolveParam(const std::string& key, const std::string& context) {
  // From an option (--set, --at) the issue names the key; elsewhere the context is the field.
  const bool option = context.rfind("--", 0) == 0;
  const std::string field = option ? detail::printable(key) : context;
  const std::string in = option ? " in " + context : std::string();
  std::string base = key;
  int index = -1;
  if (const auto br = key.find('['); br != std::string::npos) {
    const std::string inside =
        key.back() == ']' ? key.substr(br + 1, key.size() - br - 2) : std::string();
    if (key.back() != ']' || !isDigits(inside))
      throw InputError({{field, "",
                         "bad index" + in +
                             ": write one element as PATH[i] with i a non-negative integer, "
                             "e.g. mpc.Q_xy[2]"}});
    index = std::stoi(inside);
    base = key.substr(0, br);
  }
  const ParamSpec* spec = findParam(base);
  if (!spec) {
    if (detail::isSection(base)) {
      const std::vector<std::string> kids = detail::childNames(base);
      throw InputError({{field, "",
                         "is a section" + in + "; set one of its fields, e.g. " + base + "." +
                             (kids.empty() ? std::string("...") : kids.front())}});
    }
    std::vector<std::string> names;
    for (const ParamSpec& p : parameterRegistry())
      names.push_back(p.path);
    const std::string near = closestName(base, names);
    throw InputError({{field, "",
                       "unknown field" + in +
                           (near.empty() ? std::string(" (see docs/parameters.md)")
                                         : ", did you mean \"" + near + "\"?")}});
  }
  if (index >= 0) {
    if (spec->size <= 1)
      throw InputError({{field, "", "is not an array: write " + base + " without an index"}});
    if (index >= spec->size)
      throw InputError({{field, "",
                         "index out of range: " + base + " has " + std::to_string(spec->size) +
                             " elements, [0] to [" + std::to_string(spec->size - 1) + "]"}});
  }
  return {spec, index};
}

double paramNumber(const Scenario& s, const ParamRef& r) {
  return r.spec->get_number(s, r.element());
}

std::string paramText(const Scenario& s, const ParamRef& r) {
  if (!r.spec->numeric()) return r.spec->get_text(s);
  auto one = [&](int i) {
    const double v = r.spec->get_number(s, i);
    if (r.spec->none_allowed && v == kInf) return std::string("none");
    if (r.spec->auto_allowed && std::isnan(v)) return std::string("auto");
    return formatNumber(v);
  };
  if (r.index < 0 && r.spec->size > 1 && r.spec->auto_allowed) {
    bool all_auto = true;
    for (int i = 0; i < r.spec->size; ++i)
      all_auto = all_auto && std::isnan(r.spec->get_number(s, i));
    if (all_auto) return "auto";
  }
  if (r.index < 0 && r.spec->size > 1 && r.spec->none_allowed) {
    bool all_none = true;
    for (int i = 0; i < r.spec->size; ++i)
      all_none = all_none && r.spec->get_number(s, i) == kInf;
    if (all_none) return "none";
  }
  if (r.index >= 0 || r.spec->size <= 1) return one(r.element());
  std::string t = "[";
  for (int i = 0; i < r.spec->size; ++i)
    t += (i ? ", " : "") + one(i);
  return t + "]";
}

Assignment parseAssignment(const std::string& kv, const std::string& option) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError(
        {{option, detail::printable(kv), "must have the form KEY=VALUE, e.g. mpc.dt=0.05"}});
  return {kv.substr(0, eq), kv.substr(eq + 1)};
}

void detail::applyAssignments(Scenario& s, const std::vector<Assignment>& changes,
                              const std::string& source, const std::string& prefix, bool live_only,
                              Issues& issues) {
  for (const Assignment& a : changes) {
    const std::string field = prefix.empty() ? source : prefix + a.key;
    ParamRef ref;
    try {
      ref = resolveParam(a.key, field);
    } catch (const InputError& e) {
      append(issues, e.issues());
      continue;
    }
    if (live_only && (ref.spec->update == UpdateClass::kNeedsReset || !ref.spec->written)) {
      issues.push_back({field, detail::printable(a.value),
                        std::string("cannot change during a run (") +
                            (ref.spec->written ? "it needs a Reset" : "an input-only macro") +
                            "): set it in the scenario itself"});
      continue;
    }
    readParamValue(ref, parseValueText(a.value), prefix.empty() ? ref.path() : field, s, issues);
  }
}

Scenario applyChanges(const Scenario& s, const std::vector<Assignment>& changes,
                      const std::string& source) {
  Scenario out = s;
  Issues issues;
  detail::applyAssignments(out, changes, source, "", false, issues);
  if (issues.empty()) resolveReferenceFiles(out, issues);
  if (issues.empty()) issues = out.validate();
  if (!issues.empty()) throw InputError(std::move(issues));
  return out;
}

Scenario withNumbers(const Scenario& s, const std::vector<std::pair<ParamRef, double>>& values) {
  Scenario out = s;
  Issues issues;
  for (const auto& [ref, v0] : values) {
    const ParamSpec& p = *ref.spec;
    if (!p.numeric()) {
      issues.push_back({ref.path(), "", "is not a numeric field"});
      continue;
    }
    const double v = p.kind == ParamKind::kInteger ? std::round(v0) : v0;
    if (p.kind == ParamKind::kInteger && !p.inRange(v)) {
      issues.push_back({ref.path(), formatNumber(v), p.allowedText()});
      continue;
    }
    if (ref.index < 0) {
      for (int i = 0; i < p.size; ++i)
        p.set_number(out, i, v);
    } else {
      p.set_number(out, ref.index, v);
    }
  }
  if (issues.empty()) issues = out.validate();
  if (!issues.empty()) throw InputError(std::move(issues));
  return out;
}

std::vector<ParamDiff> differences(const Scenario& a, const Scenario& b, bool with_metadata) {
  std::vector<ParamDiff> out;
  for (const ParamSpec& p : parameterRegistry()) {
    if (!p.written) continue;
    if (!with_metadata && (p.path == "name" || p.path == "description")) continue;
    if (p.numeric()) {
      for (int i = 0; i < p.size; ++i) {
        const double va = p.get_number(a, i), vb = p.get_number(b, i);
        if (va == vb || (std::isnan(va) && std::isnan(vb))) continue;
        const ParamRef ref{&p, p.size > 1 ? i : -1};
        out.push_back({ref, paramText(a, ref), paramText(b, ref)});
      }
    } else if (p.get_text(a) != p.get_text(b)) {
      const ParamRef ref{&p, -1};
      out.push_back({ref, p.get_text(a), p.get_text(b)});
    }
  }
  return out;
}

UpdateClass strongestUpdate(const std::vector<ParamDiff>& diffs) {
  UpdateClass u = UpdateClass::kNextSample;
  for (const ParamDiff& d : diffs)
    u = std::max(u, d.ref.spec->update);
  return u;
}

void copyParam(Scenario& to, const Scenario& from, const ParamRef& r) {
  const ParamSpec& p = *r.spec;
  if (!p.numeric()) {
    p.set_text(to, p.get_text(from));
  } else if (r.index >= 0) {
    p.set_number(to, r.index, p.get_number(from, r.index));
  } else {
    for (int i = 0; i < p.size; ++i)
      p.set_number(to, i, p.get_number(from, i));
  }
}

std::vector<ParamRef> tunableParams(const Scenario& s, bool with_plant) {
  auto under = [](const std::string& path, const char* prefix) {
    return path.rfind(prefix, 0) == 0;
  };
  std::vector<ParamRef> out;
  for (const ParamSpec& p : parameterRegistry()) {
    if (!p.numeric()) continue;
    const bool controller =
        p.tunable && ((s.controller == ControllerType::kPid && under(p.path, "pid.")) ||
                      (s.controller == ControllerType::kMpc &&
                       (under(p.path, "mpc.") || under(p.path, "attitude."))) ||
                      (s.controller == ControllerType::kNmpc && under(p.path, "nmpc.")));
    // Robustness: the vehicle, the simulated vehicle alone (plant.*: mismatch, the controllers
    // keep `vehicle`), and the constant wind.
    const bool plant = with_plant && ((under(p.path, "vehicle.") && p.path != "vehicle.gravity") ||
                                      (under(p.path, "plant.") && p.path != "plant.gravity") ||
                                      p.path == "environment.wind.constant");
    if (!controller && !plant) continue;
    for (int i = 0; i < p.size; ++i)
      out.push_back({&p, p.size > 1 ? i : -1});
  }
  return out;
}

Issues rangeIssues(const Scenario& s) {
  Issues out;
  for (const ParamSpec& p : parameterRegistry()) {
    if (!p.numeric()) continue;
    for (int i = 0; i < p.size; ++i) {
      const double v = p.get_number(s, i);
      if (!p.inRange(v)) out.push_back({p.elementPath(i), formatNumber(v), p.allowedText()});
    }
  }
  return out;
}

std::string parameterTableMarkdown() {
  const Scenario defaults;
  std::string t =
      "| path | kind | unit | valid | default | live change | tunable | meaning |\n"
      "|---|---|---|---|---|---|---|---|\n";
  for (const ParamSpec& p : parameterRegistry()) {
    std::string kind, valid, def;
    switch (p.kind) {
      case ParamKind::kReal:
        kind = p.size > 1 ? "real[" + std::to_string(p.size) + "]" : "real";
        valid = p.allowedText();
        break;
      case ParamKind::kInteger:
        kind = "integer";
        valid = p.allowedText();
        break;
      case ParamKind::kChoice: {
        kind = "choice";
        for (const auto& c : p.choices)
          valid += (valid.empty() ? "" : ", ") + ("`" + c + "`");
        break;
      }
      case ParamKind::kText:
        kind = "text";
        valid = p.path == "name" ? "not empty" : "any";
        break;
    }
    if (valid.rfind("must be ", 0) == 0) valid = valid.substr(8);
    if (!p.written) {
      def = "(input only)";
    } else if (p.kind == ParamKind::kText) {
      def = p.path == "name" ? "`" + defaults.name + "`" : "\"\"";
    } else {
      def = "`" + paramText(defaults, {&p, -1}) + "`";
    }
    std::string meaning = p.label;
    if (p.size > 1 && !p.elements.empty()) {
      meaning += " (";
      for (std::size_t i = 0; i < p.elements.size(); ++i)
        meaning += (i ? ", " : "") + p.elements[i];
      meaning += ")";
    }
    if (!p.help.empty()) meaning += ". " + p.help;
    if (p.required) meaning += " **Required.**";
    std::replace(valid.begin(), valid.end(), '|', '/');
    // A '|' in a cell ("|Ω'|", "|φ_r|") would end it: escaped, as GitHub's tables read it.
    std::string cell;
    for (const char ch : meaning) {
      if (ch == '|') cell += '\\';
      cell += ch;
    }
    t += "| `" + p.path + "` | " + kind + " | " + (p.unit.empty() ? "" : p.unit) + " | " + valid +
         " | " + def + " | " + toString(p.update) + " | " + (p.tunable ? "yes" : "") + " | " +
         cell + " |\n";
  }
  return t;
}

}  // namespace quadtrack
