#pragma once
/// \file vehicle.h
/// Vehicle parameters (Table 5.1), the rotor mixer (2.12)/(2.14)/(3.4) and its inverse (3.6).

#include <Eigen/Core>
#include <limits>

#include "quadtrack/validation.h"

namespace quadtrack {

using Vec4 = Eigen::Matrix<double, 4, 1>;

/// Sign convention of the gyroscopic rotor term (docs/model.md §4).
enum class GyroSign {
  /// (2.19)/(2.20)/(3.3): p' contains -(Ir/Ixx) q w_G with w_G = W1 - W2 + W3 - W4 (default,
  /// the physically consistent one).
  kEquation2_20,
  /// (2.24) as printed: W_r = W2 + W4 - W1 - W3 = -w_G, which flips the sign.
  kAsPrinted2_24,
};

/// Physical description of the quadrotor. Defaults are Table 5.1 of the thesis.
struct VehicleParams {
  double arm_length_m = 0.24;     ///< l, rotor centre to vehicle centre [m]
  double mass_kg = 1.0;           ///< m [kg]
  double Ixx_kgm2 = 8e-3;         ///< body inertia about x_B [kg m^2]
  double Iyy_kgm2 = 8e-3;         ///< body inertia about y_B [kg m^2]
  double Izz_kgm2 = 14.2e-3;      ///< body inertia about z_B [kg m^2]
  double Ir_kgm2 = 1.08e-6;       ///< rotor inertia [kg m^2]
  double thrust_coeff = 54.2e-6;  ///< b (the thesis's k == b): f_i = b W_i^2 [N s^2]
  double drag_coeff = 1.1e-6;     ///< d: tau_i = d W_i^2 [N m s^2]
  double gravity_mps2 = 9.81;     ///< g [m/s^2]
  double omega_min_radps = 0.0;   ///< lowest rotor speed; squared speeds below are clamped
  double omega_max_radps = std::numeric_limits<double>::infinity();  ///< inf = no upper limit
  GyroSign gyro_sign = GyroSign::kEquation2_20;
  // Beyond the thesis (docs/model.md §13); each default is the thesis's ideal vehicle.
  /// First-order rotor lag tau [s]: W' = (W_c - W) / tau. 0 = rotors reach W_c at once.
  double motor_time_constant_s = 0.0;
  /// Bound on |W'| [rad/s^2] of the lagged rotors; inf ("none") = no bound. Needs tau > 0.
  double rotor_accel_limit_radps2 = std::numeric_limits<double>::infinity();
  /// Diagonal translational drag D [N s/m] along x_B, y_B, z_B: F_B = -D R_WB^T (v_W - v_wind_W).
  Eigen::Vector3d drag_Nspm = Eigen::Vector3d::Zero();

  /// Hover speed W_H = sqrt(m g / (4 b)); 212.718 rad/s for Table 5.1.
  double hoverSpeed() const;
  /// True when the rotors are states of the plant (tau > 0).
  bool hasMotorDynamics() const { return motor_time_constant_s > 0; }
  /// True when the vehicle has any aerodynamic drag.
  bool hasDrag() const { return drag_Nspm != Eigen::Vector3d::Zero(); }
};

/// The four "basic movements" [U1 thrust N, U2 roll N m, U3 pitch N m, U4 yaw N m].
using Commands = Vec4;

/// Forward mixer (2.12)/(2.14): squared rotor speeds -> U1..U4.
///   U1 = b (W1^2 + W2^2 + W3^2 + W4^2)
///   U2 = l b (W4^2 - W2^2),  U3 = l b (W3^2 - W1^2),  U4 = d (W2^2 + W4^2 - W1^2 - W3^2)
/// Inline: the extended plant evaluates it at every integrator stage.
inline Commands mixSquared(const VehicleParams& p, const Vec4& w2) {
  const double b = p.thrust_coeff, l = p.arm_length_m, d = p.drag_coeff;
  return Commands(b * (w2[0] + w2[1] + w2[2] + w2[3]),   // (2.12) total thrust
                  l * b * (w2[3] - w2[1]),               // (2.14) roll torque, rotors 2/4
                  l * b * (w2[2] - w2[0]),               // (2.14) pitch torque, rotors 1/3
                  d * (w2[1] + w2[3] - w2[0] - w2[2]));  // (2.14) yaw (drag) torque
}

/// Inverse mixer (3.6): U1..U4 -> squared rotor speeds (unclamped; may be negative).
Vec4 inverseMixSquared(const VehicleParams& p, const Commands& U);

/// Result of turning commanded U1..U4 into rotor speeds that the rotors can actually spin.
struct RotorCommand {
  Vec4 omega_radps = Vec4::Zero();      ///< applied rotor speeds (after clamping)
  Commands applied = Commands::Zero();  ///< U1..U4 recomputed from the applied speeds
  bool clamped = false;                 ///< true when at least one rotor hit a speed limit
};

/// (3.6), then each W_i^2 clamped to [W_min^2, W_max^2], then U recomputed with (3.4).
RotorCommand commandRotors(const VehicleParams& p, const Commands& U);

}  // namespace quadtrack
