#include "quadtrack/reference.h"

#include <cmath>
#include <numbers>

namespace quadtrack {

const char* toString(ReferenceType t) {
  switch (t) {
    case ReferenceType::kSetpoint:
      return "setpoint";
    case ReferenceType::kCircle:
      return "circle";
    case ReferenceType::kHelix:
      return "helix";
  }
  return "?";
}

namespace {
/// Horizontal circle of radius r and angular rate w about a centre, with derivatives.
void circleXY(const Eigen::Vector2d& c, double r, double w, double t, ReferenceSample& s) {
  const double cw = std::cos(w * t), sw = std::sin(w * t);
  s.pos_m.head<2>() = c + r * Eigen::Vector2d(cw, sw);
  s.vel_mps.head<2>() = r * w * Eigen::Vector2d(-sw, cw);
  s.acc_mps2.head<2>() = -r * w * w * Eigen::Vector2d(cw, sw);
}
}  // namespace

ReferenceSample evaluateReference(const ReferenceSettings& r, double t) {
  ReferenceSample s;
  switch (r.type) {
    case ReferenceType::kSetpoint:
      s.pos_m = r.setpoint.position_m;
      s.vel_mps.setZero();
      s.acc_mps2.setZero();
      s.euler_rad = r.setpoint.euler_rad;
      break;
    case ReferenceType::kCircle: {
      const CircleRef& c = r.circle;
      const double w = 2 * std::numbers::pi / c.period_s;
      circleXY(c.center_m, c.radius_m, w, t, s);
      const double cw = std::cos(w * t);
      s.pos_m.z() = c.z_mean_m - c.z_amplitude_m * cw;
      s.vel_mps.z() = c.z_amplitude_m * w * std::sin(w * t);
      s.acc_mps2.z() = c.z_amplitude_m * w * w * cw;
      s.euler_rad = Eigen::Vector3d(0, 0, c.yaw_rad);
      break;
    }
    case ReferenceType::kHelix: {
      const HelixRef& h = r.helix;
      const double w = 2 * std::numbers::pi / h.period_s;
      circleXY(h.center_m, h.radius_m, w, t, s);
      s.pos_m.z() = h.z_start_m + h.climb_rate_mps * t;
      s.vel_mps.z() = h.climb_rate_mps;
      s.acc_mps2.z() = 0;
      s.euler_rad = Eigen::Vector3d(0, 0, h.yaw_rad);
      break;
    }
  }
  return s;
}

}  // namespace quadtrack
