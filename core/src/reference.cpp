#include "quadtrack/reference.h"

#include <Eigen/SparseLU>
#include <algorithm>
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
    case ReferenceType::kFigure8:
      return "figure8";
    case ReferenceType::kWaypoints:
      return "waypoints";
  }
  return "?";
}

bool Waypoint::operator==(const Waypoint& o) const {
  return t_s == o.t_s && pos_m == o.pos_m &&
         (psi_rad == o.psi_rad || (std::isnan(psi_rad) && std::isnan(o.psi_rad)));
}

bool WaypointsRef::operator==(const WaypointsRef& o) const {
  if (interpolation != o.interpolation || yaw_rad != o.yaw_rad) return false;
  if (!path || !o.path) return !path && !o.path;
  return path == o.path || path->points() == o.path->points();
}

double travelHeading(const ReferenceSample& r) {
  const double vx = r.vel_mps.x(), vy = r.vel_mps.y();
  if (std::hypot(vx, vy) < 1e-6) return std::numeric_limits<double>::quiet_NaN();
  return std::atan2(vy, vx);
}

// ---------------------------------------------------------------------------------------------
// Waypoints (docs/model.md §14.2)

namespace {
/// k! / (k - r)!: the factor of s^(k-r) in the r-th derivative of s^k.
double fallingFactorial(int k, int r) {
  double f = 1;
  for (int i = 0; i < r; ++i)
    f *= k - i;
  return f;
}
}  // namespace

WaypointPath::WaypointPath(std::vector<Waypoint> points) : points_(std::move(points)) {
  Issues issues;
  const std::string base = "reference.waypoints.points";
  auto row = [&](std::size_t i, int col) {
    return base + "[" + std::to_string(i) + "][" + std::to_string(col) + "]";
  };
  if (points_.size() < 2)
    issues.push_back({base, std::to_string(points_.size()) + " rows",
                      "needs at least 2 rows [t, x, y, z] (optionally psi)"});
  std::size_t with_psi = 0;
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const Waypoint& w = points_[i];
    if (!std::isfinite(w.t_s) || w.t_s < 0 || w.t_s > 1e7)
      issues.push_back({row(i, 0), formatNumber(w.t_s), "must be a time within [0, 1e7] s"});
    else if (i > 0 && std::isfinite(points_[i - 1].t_s) && !(w.t_s > points_[i - 1].t_s))
      issues.push_back(
          {row(i, 0), formatNumber(w.t_s),
           "must be later than the row before (t = " + formatNumber(points_[i - 1].t_s) + " s)"});
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(w.pos_m[k]) || std::abs(w.pos_m[k]) > 1e6)
        issues.push_back({row(i, k + 1), formatNumber(w.pos_m[k]),
                          "must be a finite position within [-1e6, 1e6] m"});
    if (!std::isnan(w.psi_rad)) {
      ++with_psi;
      if (!std::isfinite(w.psi_rad) || std::abs(w.psi_rad) > 1e3)
        issues.push_back({row(i, 4), formatNumber(w.psi_rad),
                          "must be a finite heading within [-1000, 1000] rad"});
    }
  }
  if (with_psi != 0 && with_psi != points_.size()) {
    for (std::size_t i = 0; i < points_.size(); ++i)
      if (std::isnan(points_[i].psi_rad)) {
        issues.push_back({base + "[" + std::to_string(i) + "]", "4 values",
                          "gives no psi while other rows do: give psi in every row or in none"});
        break;
      }
  }
  if (!issues.empty()) throw InputError(issues);
  has_psi_ = with_psi == points_.size();

  // Minimum snap per axis: one degree-7 polynomial per leg in s = (t - t_i) / T_i; the
  // position at both ends of each leg, derivatives 1..6 continuous at the interior knots (the
  // natural conditions of min integral of x''''^2 through given points), and the vehicle at
  // rest (derivatives 1..3 zero) at the first and the last point: 8 m equations in 8 m
  // unknowns, banded when ordered leg by leg.
  const int m = static_cast<int>(points_.size()) - 1, N = 8 * m;
  std::vector<Eigen::Triplet<double>> a;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(N, 4);
  int eq = 0;
  auto T = [&](int i) { return points_[i + 1].t_s - points_[i].t_s; };
  for (int i = 0; i < m; ++i) {
    // x_i(0) = p_i, x_i(1) = p_{i+1}.
    a.emplace_back(eq, 8 * i, 1.0);
    rhs.row(eq).head<3>() = points_[i].pos_m.transpose();
    rhs(eq, 3) = has_psi_ ? points_[i].psi_rad : 0;
    ++eq;
    for (int k = 0; k < 8; ++k)
      a.emplace_back(eq, 8 * i + k, 1.0);
    rhs.row(eq).head<3>() = points_[i + 1].pos_m.transpose();
    rhs(eq, 3) = has_psi_ ? points_[i + 1].psi_rad : 0;
    ++eq;
  }
  for (int j = 1; j < m; ++j) {
    // d^r/dt^r continuous at knot j, scaled by T_j^r: x_{j-1}^(r)(1) (T_j/T_{j-1})^r = x_j^(r)(0).
    const double ratio = T(j) / T(j - 1);
    for (int r = 1; r <= 6; ++r) {
      const double scale = std::pow(ratio, r);
      for (int k = r; k < 8; ++k)
        a.emplace_back(eq, 8 * (j - 1) + k, fallingFactorial(k, r) * scale);
      a.emplace_back(eq, 8 * j + r, -fallingFactorial(r, r));
      ++eq;
    }
  }
  for (int r = 1; r <= 3; ++r) {
    a.emplace_back(eq++, r, fallingFactorial(r, r));  // first leg at s = 0
    for (int k = r; k < 8; ++k)                       // last leg at s = 1
      a.emplace_back(eq, 8 * (m - 1) + k, fallingFactorial(k, r));
    ++eq;
  }
  Eigen::SparseMatrix<double> A(N, N);
  A.setFromTriplets(a.begin(), a.end());
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
  lu.compute(A);
  if (lu.info() != Eigen::Success)
    throw InputError({{base, std::to_string(points_.size()) + " rows",
                       "cannot be joined smoothly (the minimum-snap system is singular)"}});
  const Eigen::MatrixXd c = lu.solve(rhs);
  coeffs_.resize(static_cast<std::size_t>(m));
  for (int i = 0; i < m; ++i)
    coeffs_[static_cast<std::size_t>(i)] = c.middleRows(8 * i, 8);
}

std::size_t WaypointPath::leg(double t) const {
  const auto it = std::upper_bound(points_.begin(), points_.end(), t,
                                   [](double v, const Waypoint& w) { return v < w.t_s; });
  const std::size_t i = static_cast<std::size_t>(it - points_.begin());
  return std::min(std::max<std::size_t>(i, 1), points_.size() - 1) - 1;
}

Eigen::Matrix<double, 3, 4> WaypointPath::evaluate(WaypointInterpolation mode, double t) const {
  Eigen::Matrix<double, 3, 4> out = Eigen::Matrix<double, 3, 4>::Zero();
  if (t <= points_.front().t_s) {
    out.col(0) = points_.front().pos_m;
    return out;
  }
  if (t >= points_.back().t_s) {
    out.col(0) = points_.back().pos_m;
    return out;
  }
  const std::size_t i = leg(t);
  const Waypoint &w0 = points_[i], &w1 = points_[i + 1];
  const double T = w1.t_s - w0.t_s, s = (t - w0.t_s) / T;
  if (mode == WaypointInterpolation::kMinJerk) {
    // sigma(s) = 10 s^3 - 15 s^4 + 6 s^5 and its derivatives, rest to rest.
    const double s2 = s * s, s3 = s2 * s;
    const double g0 = s3 * (10 - 15 * s + 6 * s2);
    const double g1 = 30 * s2 * (1 - 2 * s + s2) / T;
    const double g2 = 60 * s * (1 - 3 * s + 2 * s2) / (T * T);
    const double g3 = 60 * (1 - 6 * s + 6 * s2) / (T * T * T);
    const Eigen::Vector3d d = w1.pos_m - w0.pos_m;
    out.col(0) = w0.pos_m + g0 * d;
    out.col(1) = g1 * d;
    out.col(2) = g2 * d;
    out.col(3) = g3 * d;
    return out;
  }
  const Eigen::Matrix<double, 8, 4>& c = coeffs_[i];
  for (int r = 0; r < 4; ++r) {
    // Horner on the r-th derivative: sum_k k!/(k-r)! c_k s^(k-r), then / T^r.
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    for (int k = 7; k >= r; --k)
      v = v * s + fallingFactorial(k, r) * c.row(k).head<3>().transpose();
    out.col(r) = v / std::pow(T, r);
  }
  return out;
}

double WaypointPath::heading(WaypointInterpolation mode, double t) const {
  if (!has_psi_) return std::numeric_limits<double>::quiet_NaN();
  if (t <= points_.front().t_s) return points_.front().psi_rad;
  if (t >= points_.back().t_s) return points_.back().psi_rad;
  const std::size_t i = leg(t);
  const Waypoint &w0 = points_[i], &w1 = points_[i + 1];
  const double s = (t - w0.t_s) / (w1.t_s - w0.t_s);
  if (mode == WaypointInterpolation::kMinJerk)
    return w0.psi_rad + (w1.psi_rad - w0.psi_rad) * s * s * s * (10 - 15 * s + 6 * s * s);
  double v = 0;
  for (int k = 7; k >= 0; --k)
    v = v * s + coeffs_[i](k, 3);
  return v;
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
    case ReferenceType::kFigure8: {
      const Figure8Ref& f = r.figure8;
      const double w = 2 * std::numbers::pi / f.period_s;
      const double s1 = std::sin(w * t), c1 = std::cos(w * t);
      const double s2 = std::sin(2 * w * t), c2 = std::cos(2 * w * t);
      s.pos_m = Eigen::Vector3d(f.center_m.x() + f.amplitude_x_m * s1,
                                f.center_m.y() + f.amplitude_y_m * s2, f.z_m);
      s.vel_mps = Eigen::Vector3d(f.amplitude_x_m * w * c1, 2 * f.amplitude_y_m * w * c2, 0);
      s.acc_mps2 =
          Eigen::Vector3d(-f.amplitude_x_m * w * w * s1, -4 * f.amplitude_y_m * w * w * s2, 0);
      s.euler_rad = Eigen::Vector3d(0, 0, f.yaw_rad);
      break;
    }
    case ReferenceType::kWaypoints: {
      const WaypointsRef& wp = r.waypoints;
      s.euler_rad = Eigen::Vector3d(0, 0, wp.yaw_rad);
      if (!wp.path) {  // refused by validation; a hold at the origin rather than a crash
        s.pos_m.setZero();
        s.vel_mps.setZero();
        s.acc_mps2.setZero();
        break;
      }
      const Eigen::Matrix<double, 3, 4> e = wp.path->evaluate(wp.interpolation, t);
      s.pos_m = e.col(0);
      s.vel_mps = e.col(1);
      s.acc_mps2 = e.col(2);
      if (r.heading == HeadingMode::kFromReference && wp.path->hasHeading())
        s.euler_rad.z() = wp.path->heading(wp.interpolation, t);
      break;
    }
  }
  // The travel heading, wrapped: the E-SSPC unwraps it against its previous sample.
  if (r.heading == HeadingMode::kVelocity && r.type != ReferenceType::kSetpoint) {
    const double psi = travelHeading(s);
    if (!std::isnan(psi)) s.euler_rad.z() = psi;
  }
  return s;
}

}  // namespace quadtrack
