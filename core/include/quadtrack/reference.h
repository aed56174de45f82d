#pragma once
/// \file reference.h
/// Reference trajectories of §5.2/§5.3 with analytic position, velocity and acceleration.

#include <Eigen/Core>
#include <string>

#include "quadtrack/validation.h"

namespace quadtrack {

enum class ReferenceType { kSetpoint, kCircle, kHelix };

/// Constant target. For the PID set-point controller (§5.2) z and the Euler angles are tracked;
/// for the MPC (§5.3.1) the position, with psi_r = euler_rad.z().
struct SetpointRef {
  Eigen::Vector3d position_m{9, 8, 10};
  Eigen::Vector3d euler_rad{0, 0, 0};  ///< (phi, theta, psi)
};

/// §5.3.2.1, w = 2 pi / period:
///   x = cx + r cos(w t),  y = cy + r sin(w t),  z = z_mean - z_amplitude cos(w t).
/// The thesis's circle: r = 0.5 m, w = pi/20 (period 40 s), z = 3 - 2 cos(pi t / 20).
struct CircleRef {
  Eigen::Vector2d center_m{0, 0};
  double radius_m = 0.5;
  double period_s = 40.0;
  double z_mean_m = 3.0;
  double z_amplitude_m = 2.0;
  double yaw_rad = 0.0;  ///< psi_r
};

/// §5.3.2.2, w = 2 pi / period:
///   x = cx + r cos(w t),  y = cy + r sin(w t),  z = z_start + climb_rate t.
/// The thesis's helix: r = 0.5 m, w = 1/2 rad/s (period 4 pi s), z = 1 + t/10.
struct HelixRef {
  Eigen::Vector2d center_m{0, 0};
  double radius_m = 0.5;
  double period_s = 12.566370614359172;  // 4 pi
  double z_start_m = 1.0;
  double climb_rate_mps = 0.1;
  double yaw_rad = 0.0;
};

struct ReferenceSettings {
  ReferenceType type = ReferenceType::kCircle;
  SetpointRef setpoint;
  CircleRef circle;
  HelixRef helix;
};

/// What the controllers track at one instant.
struct ReferenceSample {
  Eigen::Vector3d pos_m;
  Eigen::Vector3d vel_mps;
  Eigen::Vector3d acc_mps2;
  Eigen::Vector3d euler_rad;  ///< set-point Euler targets; for trajectories (0, 0, yaw)
};

/// Evaluates the reference analytically at time t.
ReferenceSample evaluateReference(const ReferenceSettings& r, double t);

const char* toString(ReferenceType t);

}  // namespace quadtrack
