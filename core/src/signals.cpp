#include "quadtrack/signals.h"

#include <cmath>

#include "quadtrack/dynamics.h"

namespace quadtrack {

namespace {
double posErr(const Sample& s, int i) {
  return s.s[2 * i] - s.pos_ref[i];
}
double angErr(const Sample& s, int i) {
  return s.s[ix::phi + 2 * i] - s.euler_ref[i];
}
}  // namespace

const std::vector<SignalInfo>& signalCatalog() {
  using K = SignalKind;
  // clang-format off
  static const std::vector<SignalInfo> kCatalog = {
      {"x", "x", "Position", "position", "m", K::kLength, nullptr, 0,
       [](const Sample& s) { return s.s[ix::x]; }},
      {"y", "y", "Position", "position", "m", K::kLength, nullptr, 1,
       [](const Sample& s) { return s.s[ix::y]; }},
      {"z", "z", "Position", "position", "m", K::kLength, nullptr, 2,
       [](const Sample& s) { return s.s[ix::z]; }},
      {"vx", "vx", "Velocity", "velocity", "m/s", K::kSpeed, nullptr, 0,
       [](const Sample& s) { return s.s[ix::vx]; }},
      {"vy", "vy", "Velocity", "velocity", "m/s", K::kSpeed, nullptr, 1,
       [](const Sample& s) { return s.s[ix::vy]; }},
      {"vz", "vz", "Velocity", "velocity", "m/s", K::kSpeed, nullptr, 2,
       [](const Sample& s) { return s.s[ix::vz]; }},
      {"speed", "|v|", "Velocity", "velocity", "m/s", K::kSpeed, nullptr, -1,
       [](const Sample& s) {
         return std::sqrt(s.s[ix::vx] * s.s[ix::vx] + s.s[ix::vy] * s.s[ix::vy] +
                          s.s[ix::vz] * s.s[ix::vz]);
       }},
      {"phi", "φ", "Attitude", "angle", "rad", K::kAngle, nullptr, 0,
       [](const Sample& s) { return s.s[ix::phi]; }},
      {"theta", "θ", "Attitude", "angle", "rad", K::kAngle, nullptr, 1,
       [](const Sample& s) { return s.s[ix::theta]; }},
      {"psi", "ψ", "Attitude", "angle", "rad", K::kAngle, nullptr, 2,
       [](const Sample& s) { return s.s[ix::psi]; }},
      {"phi_dot", "dφ/dt", "Euler rates", "angular rate", "rad/s", K::kAngularRate, nullptr, 0,
       [](const Sample& s) { return s.s[ix::dphi]; }},
      {"theta_dot", "dθ/dt", "Euler rates", "angular rate", "rad/s", K::kAngularRate, nullptr, 1,
       [](const Sample& s) { return s.s[ix::dtheta]; }},
      {"psi_dot", "dψ/dt", "Euler rates", "angular rate", "rad/s", K::kAngularRate, nullptr, 2,
       [](const Sample& s) { return s.s[ix::dpsi]; }},
      {"x_ref", "x ref", "References", "position", "m", K::kLength, "x", 0,
       [](const Sample& s) { return s.pos_ref[0]; }},
      {"y_ref", "y ref", "References", "position", "m", K::kLength, "y", 1,
       [](const Sample& s) { return s.pos_ref[1]; }},
      {"z_ref", "z ref", "References", "position", "m", K::kLength, "z", 2,
       [](const Sample& s) { return s.pos_ref[2]; }},
      {"phi_ref", "φ ref", "References", "angle", "rad", K::kAngle, "phi", 0,
       [](const Sample& s) { return s.euler_ref[0]; }},
      {"theta_ref", "θ ref", "References", "angle", "rad", K::kAngle, "theta", 1,
       [](const Sample& s) { return s.euler_ref[1]; }},
      {"psi_ref", "ψ ref", "References", "angle", "rad", K::kAngle, "psi", 2,
       [](const Sample& s) { return s.euler_ref[2]; }},
      {"omega1", "Ω1", "Rotor speeds", "rotor speed", "rad/s", K::kRotorSpeed, nullptr, 0,
       [](const Sample& s) { return s.omega[0]; }},
      {"omega2", "Ω2", "Rotor speeds", "rotor speed", "rad/s", K::kRotorSpeed, nullptr, 3,
       [](const Sample& s) { return s.omega[1]; }},
      {"omega3", "Ω3", "Rotor speeds", "rotor speed", "rad/s", K::kRotorSpeed, nullptr, 2,
       [](const Sample& s) { return s.omega[2]; }},
      {"omega4", "Ω4", "Rotor speeds", "rotor speed", "rad/s", K::kRotorSpeed, nullptr, 4,
       [](const Sample& s) { return s.omega[3]; }},
      {"U1", "U1", "Inputs U1..U4", "thrust", "N", K::kForce, nullptr, 0,
       [](const Sample& s) { return s.U[0]; }},
      {"U2", "U2", "Inputs U1..U4", "torque", "N·m", K::kTorque, nullptr, 3,
       [](const Sample& s) { return s.U[1]; }},
      {"U3", "U3", "Inputs U1..U4", "torque", "N·m", K::kTorque, nullptr, 2,
       [](const Sample& s) { return s.U[2]; }},
      {"U4", "U4", "Inputs U1..U4", "torque", "N·m", K::kTorque, nullptr, 4,
       [](const Sample& s) { return s.U[3]; }},
      // Errors: measured minus reference (NaN where the reference is not tracked).
      {"e_x", "e_x", "Errors", "error", "m", K::kLength, nullptr, 0,
       [](const Sample& s) { return posErr(s, 0); }},
      {"e_y", "e_y", "Errors", "error", "m", K::kLength, nullptr, 1,
       [](const Sample& s) { return posErr(s, 1); }},
      {"e_z", "e_z", "Errors", "error", "m", K::kLength, nullptr, 2,
       [](const Sample& s) { return posErr(s, 2); }},
      {"e_norm", "|e|", "Errors", "error", "m", K::kLength, nullptr, -1,
       [](const Sample& s) {
         // The norm over the tracked components (a PID run tracks z only).
         double e2 = 0;
         bool any = false;
         for (int i = 0; i < 3; ++i)
           if (!std::isnan(s.pos_ref[i])) {
             e2 += posErr(s, i) * posErr(s, i);
             any = true;
           }
         return any ? std::sqrt(e2) : std::nan("");
       }},
      {"e_phi", "e_φ", "Errors", "angle error", "rad", K::kAngle, nullptr, 0,
       [](const Sample& s) { return angErr(s, 0); }},
      {"e_theta", "e_θ", "Errors", "angle error", "rad", K::kAngle, nullptr, 1,
       [](const Sample& s) { return angErr(s, 1); }},
      {"e_psi", "e_ψ", "Errors", "angle error", "rad", K::kAngle, nullptr, 2,
       [](const Sample& s) { return angErr(s, 2); }},
      // Beyond the thesis (docs/model.md §13): the CSV has these columns only when a run uses
      // them; for an ideal run they read 0 wind, the applied speeds and the true state.
      {"wind_x", "wind x", "Wind", "wind", "m/s", K::kSpeed, nullptr, 0,
       [](const Sample& s) { return s.wind[0]; }},
      {"wind_y", "wind y", "Wind", "wind", "m/s", K::kSpeed, nullptr, 1,
       [](const Sample& s) { return s.wind[1]; }},
      {"wind_z", "wind z", "Wind", "wind", "m/s", K::kSpeed, nullptr, 2,
       [](const Sample& s) { return s.wind[2]; }},
      {"omega_cmd1", "Ω1 cmd", "Rotor commands", "rotor speed", "rad/s", K::kRotorSpeed, "omega1", 0,
       [](const Sample& s) { return s.omega_cmd[0]; }},
      {"omega_cmd2", "Ω2 cmd", "Rotor commands", "rotor speed", "rad/s", K::kRotorSpeed, "omega2", 3,
       [](const Sample& s) { return s.omega_cmd[1]; }},
      {"omega_cmd3", "Ω3 cmd", "Rotor commands", "rotor speed", "rad/s", K::kRotorSpeed, "omega3", 2,
       [](const Sample& s) { return s.omega_cmd[2]; }},
      {"omega_cmd4", "Ω4 cmd", "Rotor commands", "rotor speed", "rad/s", K::kRotorSpeed, "omega4", 4,
       [](const Sample& s) { return s.omega_cmd[3]; }},
      {"x_meas", "x meas", "Measured", "position", "m", K::kLength, nullptr, 0,
       [](const Sample& s) { return s.meas[ix::x]; }},
      {"y_meas", "y meas", "Measured", "position", "m", K::kLength, nullptr, 1,
       [](const Sample& s) { return s.meas[ix::y]; }},
      {"z_meas", "z meas", "Measured", "position", "m", K::kLength, nullptr, 2,
       [](const Sample& s) { return s.meas[ix::z]; }},
      {"vx_meas", "vx meas", "Measured", "velocity", "m/s", K::kSpeed, nullptr, 0,
       [](const Sample& s) { return s.meas[ix::vx]; }},
      {"vy_meas", "vy meas", "Measured", "velocity", "m/s", K::kSpeed, nullptr, 1,
       [](const Sample& s) { return s.meas[ix::vy]; }},
      {"vz_meas", "vz meas", "Measured", "velocity", "m/s", K::kSpeed, nullptr, 2,
       [](const Sample& s) { return s.meas[ix::vz]; }},
      {"phi_meas", "φ meas", "Measured", "angle", "rad", K::kAngle, nullptr, 0,
       [](const Sample& s) { return s.meas[ix::phi]; }},
      {"theta_meas", "θ meas", "Measured", "angle", "rad", K::kAngle, nullptr, 1,
       [](const Sample& s) { return s.meas[ix::theta]; }},
      {"psi_meas", "ψ meas", "Measured", "angle", "rad", K::kAngle, nullptr, 2,
       [](const Sample& s) { return s.meas[ix::psi]; }},
      {"phi_dot_meas", "dφ/dt meas", "Measured", "angular rate", "rad/s", K::kAngularRate, nullptr, 0,
       [](const Sample& s) { return s.meas[ix::dphi]; }},
      {"theta_dot_meas", "dθ/dt meas", "Measured", "angular rate", "rad/s", K::kAngularRate, nullptr, 1,
       [](const Sample& s) { return s.meas[ix::dtheta]; }},
      {"psi_dot_meas", "dψ/dt meas", "Measured", "angular rate", "rad/s", K::kAngularRate, nullptr, 2,
       [](const Sample& s) { return s.meas[ix::dpsi]; }},
  };
  // clang-format on
  return kCatalog;
}

const SignalInfo* findSignal(std::string_view key) {
  for (const SignalInfo& s : signalCatalog())
    if (key == s.key) return &s;
  return nullptr;
}

}  // namespace quadtrack
