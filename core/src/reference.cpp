#include "quadtrack/reference.h"

#include "presets.h"

#include <Eigen/SparseLU>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>
#include <sstream>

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
    case ReferenceType::kCsv:
      return "csv";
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

std::string bundledReferenceCsv(const std::string& name) {
  for (const auto& f : detail::kReferenceFiles)
    if (name == f.name) return f.json;
  return {};
}

std::vector<std::string> bundledReferenceNames() {
  std::vector<std::string> out;
  for (const auto& f : detail::kReferenceFiles)
    out.emplace_back(f.name);
  return out;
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
    else if (i > 0 && std::isfinite(points_[i - 1].t_s) && !(w.t_s >= points_[i - 1].t_s + 1e-3))
      issues.push_back({row(i, 0), formatNumber(w.t_s),
                        "must be later than the row before (t = " +
                            formatNumber(points_[i - 1].t_s) + " s) by at least 1 ms"});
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
/// Horizontal circle of radius r and angular rate w about a centre, with derivatives; cw, sw are
/// cos(w t) and sin(w t), computed once by the caller (the circle's z uses them too).
void circleXY(const Eigen::Vector2d& c, double r, double w, double cw, double sw,
              ReferenceSample& s) {
  s.pos_m.head<2>() = c + r * Eigen::Vector2d(cw, sw);
  s.vel_mps.head<2>() = r * w * Eigen::Vector2d(-sw, cw);
  s.acc_mps2.head<2>() = -r * w * w * Eigen::Vector2d(cw, sw);
}
}  // namespace

// ---------------------------------------------------------------------------------------------
// Imported trajectories: not-a-knot cubic splines (docs/model.md §14.4)

SplinePath::SplinePath(std::vector<Eigen::Matrix<double, 5, 1>> rows, bool with_psi,
                       std::string source, std::vector<int> lines)
    : with_psi_(with_psi) {
  const char* names[] = {"t", "x", "y", "z", "psi"};
  auto where = [&](std::size_t i, int col) {
    const int line = i < lines.size() ? lines[i] : static_cast<int>(i) + 1;
    return "line " + std::to_string(line) + ", column " + std::to_string(col + 1) + " (" +
           names[col] + ")";
  };
  Issues issues;
  const int cols = with_psi ? 5 : 4;
  if (rows.size() < 4)
    issues.push_back({"reference.csv.file", source,
                      "has " + std::to_string(rows.size()) +
                          " rows: needs at least 4 rows t, x, y, z[, psi] for a cubic spline"});
  for (std::size_t i = 0; i < rows.size() && issues.size() < 10; ++i) {
    for (int c = 0; c < cols; ++c)
      if (!std::isfinite(rows[i][c]) || std::abs(rows[i][c]) > 1e7)
        issues.push_back({"reference.csv.file", source,
                          where(i, c) + ": " + formatNumber(rows[i][c]) +
                              " must be a finite number within [-1e7, 1e7]"});
    if (i > 0 && !(rows[i][0] >= rows[i - 1][0] + 1e-6))
      issues.push_back({"reference.csv.file", source,
                        where(i, 0) + ": t = " + formatNumber(rows[i][0]) +
                            " must be later than the row before (" + formatNumber(rows[i - 1][0]) +
                            " s) by at least 1 us"});
  }
  if (!issues.empty()) throw InputError(issues);

  // Second derivatives M_i of each column: the interior rows of the classic moment equations
  // h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (d_i - d_{i-1}), closed by
  // "not a knot" (the third derivative continuous at t_1 and t_{n-2}, so the first two and the
  // last two intervals are one cubic each): banded, solved by a sparse LU once per file.
  const int n = static_cast<int>(rows.size());
  t_.resize(rows.size());
  for (int i = 0; i < n; ++i)
    t_[i] = rows[i][0];
  std::vector<double> h(n - 1);
  for (int i = 0; i + 1 < n; ++i)
    h[i] = t_[i + 1] - t_[i];
  Eigen::MatrixXd y(n, 4), rhs = Eigen::MatrixXd::Zero(n, 4);
  for (int i = 0; i < n; ++i)
    y.row(i) << rows[i][1], rows[i][2], rows[i][3], with_psi ? rows[i][4] : 0.0;
  std::vector<Eigen::Triplet<double>> a;
  a.emplace_back(0, 0, h[1]);
  a.emplace_back(0, 1, -(h[0] + h[1]));
  a.emplace_back(0, 2, h[0]);
  for (int i = 1; i + 1 < n; ++i) {
    a.emplace_back(i, i - 1, h[i - 1]);
    a.emplace_back(i, i, 2 * (h[i - 1] + h[i]));
    a.emplace_back(i, i + 1, h[i]);
    rhs.row(i) = 6 * ((y.row(i + 1) - y.row(i)) / h[i] - (y.row(i) - y.row(i - 1)) / h[i - 1]);
  }
  a.emplace_back(n - 1, n - 3, h[n - 2]);
  a.emplace_back(n - 1, n - 2, -(h[n - 3] + h[n - 2]));
  a.emplace_back(n - 1, n - 1, h[n - 3]);
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(a.begin(), a.end());
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
  lu.compute(A);
  if (lu.info() != Eigen::Success)
    throw InputError({{"reference.csv.file", source, "cannot be splined (singular system)"}});
  const Eigen::MatrixXd M = lu.solve(rhs);
  c_.resize(static_cast<std::size_t>(n - 1));
  for (int i = 0; i + 1 < n; ++i) {
    Eigen::Matrix<double, 4, 4>& c = c_[static_cast<std::size_t>(i)];
    const Eigen::RowVector4d slope =
        (y.row(i + 1) - y.row(i)) / h[i] - h[i] * (2 * M.row(i) + M.row(i + 1)) / 6;
    c.row(0) = y.row(i);
    c.row(1) = slope;
    c.row(2) = M.row(i) / 2;
    c.row(3) = (M.row(i + 1) - M.row(i)) / (6 * h[i]);
  }
}

std::shared_ptr<const SplinePath> SplinePath::fromCsv(const std::string& text,
                                                      const std::string& source) {
  std::vector<Eigen::Matrix<double, 5, 1>> rows;
  std::vector<int> lines;
  int columns = 0, line_no = 0;
  bool first = true;
  std::istringstream in(text);
  std::string line;
  auto fail = [&](const std::string& what) {
    throw InputError({{"reference.csv.file", source, "line " + std::to_string(line_no) + what}});
  };
  const char* names[] = {"t", "x", "y", "z", "psi"};
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t start = line.find_first_not_of(" \t");
    if (start == std::string::npos || line[start] == '#') continue;
    // Fields separated by commas, semicolons or blanks.
    std::vector<std::string> fields;
    std::string cur;
    bool in_field = false;
    for (char ch : line) {
      if (ch == ',' || ch == ';' || ch == ' ' || ch == '\t') {
        if (in_field || ch == ',' || ch == ';') fields.push_back(cur);
        cur.clear();
        in_field = false;
        if (ch == ' ' || ch == '\t') continue;
      } else {
        cur += ch;
        in_field = true;
      }
    }
    if (in_field) fields.push_back(cur);
    fields.erase(std::remove(fields.begin(), fields.end(), std::string()), fields.end());
    auto number = [](const std::string& f, double& v) {
      char* end = nullptr;
      v = std::strtod(f.c_str(), &end);
      return !f.empty() && end == f.c_str() + f.size();
    };
    double probe = 0;
    if (first && !fields.empty() && !number(fields[0], probe)) {
      first = false;  // a header line, e.g. "t,x,y,z,psi"
      continue;
    }
    first = false;
    const int nf = static_cast<int>(fields.size());
    if (nf != 4 && nf != 5)
      fail(": " + std::to_string(nf) + " columns, expected 4 (t, x, y, z) or 5 (t, x, y, z, psi)");
    if (columns == 0) columns = nf;
    if (nf != columns)
      fail(": " + std::to_string(nf) + " columns where the rows before have " +
           std::to_string(columns));
    Eigen::Matrix<double, 5, 1> r = Eigen::Matrix<double, 5, 1>::Zero();
    for (int c = 0; c < nf; ++c)
      if (!number(fields[c], r[c]))
        fail(", column " + std::to_string(c + 1) + " (" + names[c] + "): \"" + fields[c] +
             "\" is not a number");
    rows.push_back(r);
    lines.push_back(line_no);
  }
  return std::make_shared<const SplinePath>(std::move(rows), columns == 5, source,
                                            std::move(lines));
}

Eigen::Matrix<double, 3, 3> SplinePath::evaluate(double t) const {
  Eigen::Matrix<double, 3, 3> out = Eigen::Matrix<double, 3, 3>::Zero();
  if (t <= t_.front()) {
    out.col(0) = c_.front().row(0).head<3>().transpose();
    return out;
  }
  if (t >= t_.back()) {
    const Eigen::Matrix<double, 4, 4>& c = c_.back();
    const double d = t_.back() - t_[t_.size() - 2];
    out.col(0) = (c.row(0) + d * (c.row(1) + d * (c.row(2) + d * c.row(3)))).head<3>().transpose();
    return out;
  }
  const std::size_t i =
      static_cast<std::size_t>(std::upper_bound(t_.begin(), t_.end(), t) - t_.begin()) - 1;
  const Eigen::Matrix<double, 4, 4>& c = c_[i];
  const double d = t - t_[i];
  out.col(0) = (c.row(0) + d * (c.row(1) + d * (c.row(2) + d * c.row(3)))).head<3>().transpose();
  out.col(1) = (c.row(1) + d * (2 * c.row(2) + 3 * d * c.row(3))).head<3>().transpose();
  out.col(2) = (2 * c.row(2) + 6 * d * c.row(3)).head<3>().transpose();
  return out;
}

double SplinePath::heading(double t) const {
  if (!with_psi_) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t i =
      t <= t_.front() ? 0
      : t >= t_.back()
          ? c_.size() - 1
          : static_cast<std::size_t>(std::upper_bound(t_.begin(), t_.end(), t) - t_.begin()) - 1;
  const double d = std::clamp(t, t_.front(), t_.back()) - t_[i];
  const Eigen::Matrix<double, 4, 4>& c = c_[i];
  return c(0, 3) + d * (c(1, 3) + d * (c(2, 3) + d * c(3, 3)));
}

ReferenceSample evaluateReference(const ReferenceSettings& r, double t) {
  ReferenceSample s;
  evaluateReference(r, t, s);
  return s;
}

void evaluateReference(const ReferenceSettings& r, double t, ReferenceSample& s) {
  s.heading_varies = false;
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
      const double cw = std::cos(w * t), sw = std::sin(w * t);
      circleXY(c.center_m, c.radius_m, w, cw, sw, s);
      s.pos_m.z() = c.z_mean_m - c.z_amplitude_m * cw;
      s.vel_mps.z() = c.z_amplitude_m * w * sw;
      s.acc_mps2.z() = c.z_amplitude_m * w * w * cw;
      s.euler_rad = Eigen::Vector3d(0, 0, c.yaw_rad);
      break;
    }
    case ReferenceType::kHelix: {
      const HelixRef& h = r.helix;
      const double w = 2 * std::numbers::pi / h.period_s;
      circleXY(h.center_m, h.radius_m, w, std::cos(w * t), std::sin(w * t), s);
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
      if (r.heading == HeadingMode::kFromReference && wp.path->hasHeading()) {
        s.euler_rad.z() = wp.path->heading(wp.interpolation, t);
        s.heading_varies = true;
      }
      break;
    }
    case ReferenceType::kCsv: {
      const CsvRef& c = r.csv;
      s.euler_rad = Eigen::Vector3d(0, 0, c.yaw_rad);
      if (!c.path) {  // refused by validation; a hold at the origin rather than a crash
        s.pos_m.setZero();
        s.vel_mps.setZero();
        s.acc_mps2.setZero();
        break;
      }
      const Eigen::Matrix<double, 3, 3> e = c.path->evaluate(t);
      s.pos_m = e.col(0);
      s.vel_mps = e.col(1);
      s.acc_mps2 = e.col(2);
      if (r.heading == HeadingMode::kFromReference && c.path->hasHeading()) {
        s.euler_rad.z() = c.path->heading(t);
        s.heading_varies = true;
      }
      break;
    }
  }
  // The travel heading, wrapped: the E-SSPC unwraps it against its previous sample.
  if (r.heading == HeadingMode::kVelocity && r.type != ReferenceType::kSetpoint) {
    const double psi = travelHeading(s);
    if (!std::isnan(psi)) {
      s.euler_rad.z() = psi;
      s.heading_varies = true;
    }
  }
}

}  // namespace quadtrack
