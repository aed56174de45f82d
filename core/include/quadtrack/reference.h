#pragma once
/// \file reference.h
/// Reference trajectories of §5.2/§5.3 with analytic position, velocity and acceleration.

#include <Eigen/Core>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "quadtrack/validation.h"

namespace quadtrack {

enum class ReferenceType { kSetpoint, kCircle, kHelix, kFigure8, kWaypoints, kCsv };

/// Where psi_r comes from for a trajectory (docs/model.md §14.3): the type's `yaw` field, the
/// reference's own heading (the waypoints' psi), or the direction of travel atan2(v_y, v_x)
/// (unwrapped by the E-SSPC against its previous sample, held while the reference is at rest).
enum class HeadingMode { kFixed, kFromReference, kVelocity };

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

/// A figure-eight (a Lissajous 1:2 curve), w = 2 pi / period:
///   x = cx + a sin(w t),  y = cy + b sin(2 w t),  z = z0.
struct Figure8Ref {
  Eigen::Vector2d center_m{0, 0};
  double amplitude_x_m = 2.0;  ///< a
  double amplitude_y_m = 1.0;  ///< b
  double period_s = 20.0;
  double z_m = 2.0;
  double yaw_rad = 0.0;
};

/// One waypoint: reached at t_s; psi_rad is NaN when the row gives no heading.
struct Waypoint {
  double t_s = 0;
  Eigen::Vector3d pos_m = Eigen::Vector3d::Zero();
  double psi_rad = std::numeric_limits<double>::quiet_NaN();
  bool operator==(const Waypoint& o) const;
};

enum class WaypointInterpolation {
  kMinJerk,  ///< rest-to-rest quintic per leg: stops at every waypoint
  kSmooth,   ///< minimum snap through the waypoints, continuous to the 6th derivative
};

/// The waypoints and what is built from them, immutable once made (settings copy a pointer):
/// for "smooth", per axis one degree-7 polynomial per leg from the banded linear system of the
/// minimum-snap conditions (docs/model.md §14.2). Throws InputError naming the row on bad input.
class WaypointPath {
 public:
  explicit WaypointPath(std::vector<Waypoint> points);
  const std::vector<Waypoint>& points() const { return points_; }
  bool hasHeading() const { return has_psi_; }
  /// Position, velocity, acceleration and jerk (rows) at t for the given interpolation; the
  /// first point before the first time, the last after the last.
  Eigen::Matrix<double, 3, 4> evaluate(WaypointInterpolation mode, double t) const;
  /// The heading at t: psi interpolated like the positions (NaN when the rows give none).
  double heading(WaypointInterpolation mode, double t) const;

 private:
  std::size_t leg(double t) const;  ///< the leg [t_i, t_i+1] that holds t
  std::vector<Waypoint> points_;
  bool has_psi_ = false;
  // Smooth: coefficients c_k of sum c_k s^k, s = (t - t_i) / T_i in [0, 1], 8 per leg and
  // axis (x, y, z, psi).
  std::vector<Eigen::Matrix<double, 8, 4>> coeffs_;
};

/// Waypoints joined by min_jerk or smooth; the last point is held after its time.
struct WaypointsRef {
  WaypointInterpolation interpolation = WaypointInterpolation::kMinJerk;
  double yaw_rad = 0.0;                      ///< psi_r for heading = fixed
  std::shared_ptr<const WaypointPath> path;  ///< null: no waypoints (refused for this type)
  bool operator==(const WaypointsRef& o) const;
};

/// A trajectory imported from rows t, x, y, z[, psi] (docs/model.md §14.4): a not-a-knot cubic
/// spline per column, whose derivatives give the velocity and the acceleration. Immutable once
/// made; before the first time the first point, after the last the last point (at rest).
class SplinePath {
 public:
  /// `rows` are (t, x, y, z[, psi]); `source` names the file and `lines` the file line of each
  /// row in messages. Throws InputError naming the row and column.
  SplinePath(std::vector<Eigen::Matrix<double, 5, 1>> rows, bool with_psi, std::string source,
             std::vector<int> lines = {});
  /// Parses CSV text: numbers separated by commas (or whitespace); an optional header line,
  /// '#' comments and blank lines are skipped; 4 or 5 columns, the same in every row.
  static std::shared_ptr<const SplinePath> fromCsv(const std::string& text,
                                                   const std::string& source);
  bool hasHeading() const { return with_psi_; }
  std::size_t rows() const { return t_.size(); }
  double tBegin() const { return t_.front(); }
  double tEnd() const { return t_.back(); }
  /// Position, velocity and acceleration (columns) at t.
  Eigen::Matrix<double, 3, 3> evaluate(double t) const;
  double heading(double t) const;

 private:
  std::vector<double> t_;
  bool with_psi_ = false;
  // Per interval i and column (x, y, z, psi): value, slope, curvature / 2, cubic / 6 coefficients
  // of dt = t - t_i.
  std::vector<Eigen::Matrix<double, 4, 4>> c_;
};

/// An imported trajectory: `file` (relative paths resolve against the scenario file's folder; a
/// bundled example by its bare name when no such file exists) and what was read from it.
struct CsvRef {
  std::string file;
  double yaw_rad = 0.0;                    ///< psi_r for heading = fixed
  std::shared_ptr<const SplinePath> path;  ///< loaded by resolveReferenceFiles()
  std::string loaded;                      ///< the `file` that `path` was read for
  bool operator==(const CsvRef& o) const { return file == o.file && yaw_rad == o.yaw_rad; }
};

/// The bundled example trajectories (resources/references/*.csv): the CSV text or empty.
std::string bundledReferenceCsv(const std::string& name);
std::vector<std::string> bundledReferenceNames();

struct ReferenceSettings {
  ReferenceType type = ReferenceType::kCircle;
  HeadingMode heading = HeadingMode::kFixed;
  SetpointRef setpoint;
  CircleRef circle;
  HelixRef helix;
  Figure8Ref figure8;
  WaypointsRef waypoints;
  CsvRef csv;
};

/// What the controllers track at one instant.
struct ReferenceSample {
  Eigen::Vector3d pos_m;
  Eigen::Vector3d vel_mps;
  Eigen::Vector3d acc_mps2;
  Eigen::Vector3d euler_rad;  ///< set-point Euler targets; for trajectories (0, 0, yaw)
  /// The heading euler_rad.z() changes with t (heading from_reference, or velocity while the
  /// reference moves): the yaw loop then follows it at its own rate, not the MPC's held psi_r.
  bool heading_varies = false;
};

/// Evaluates the reference analytically at time t.
ReferenceSample evaluateReference(const ReferenceSettings& r, double t);
/// The same, written into `out` (every field): for a sample kept in place, which then needs no
/// copy from a just-written temporary (loads of it would wait on its stores).
void evaluateReference(const ReferenceSettings& r, double t, ReferenceSample& out);

const char* toString(ReferenceType t);

/// The heading of travel, atan2(v_y, v_x), in (-pi, pi]; NaN below 1e-6 m/s (undefined).
double travelHeading(const ReferenceSample& r);

}  // namespace quadtrack
