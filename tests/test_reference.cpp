// The references beyond the thesis (docs/model.md §14): figure-eight and waypoints (min_jerk,
// smooth), and the heading modes. Derivatives are checked against central differences of the
// reference's own position, the waypoint curves against their defining conditions, and the
// closed loop against the tracking the issue asks for.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <string>

#include "quadtrack/metrics.h"
#include "quadtrack/reference.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"
#include "scratch_dir.h"

using namespace quadtrack;

namespace {
std::shared_ptr<const WaypointPath> square(bool with_psi = false) {
  // The mpc-waypoints square with uneven legs (the smooth system's scaling is exercised).
  std::vector<Waypoint> p = {{0, {0, 0, 0}},  {5, {0, 0, 2}},    {9, {2, 0, 2}},
                             {15, {2, 2, 2}}, {20, {0, 2, 2.5}}, {26, {0, 0, 2}}};
  if (with_psi)
    for (std::size_t i = 0; i < p.size(); ++i)
      p[i].psi_rad = 0.5 * static_cast<double>(i);
  return std::make_shared<const WaypointPath>(p);
}

ReferenceSettings waypointRef(WaypointInterpolation mode, bool with_psi = false) {
  ReferenceSettings r;
  r.type = ReferenceType::kWaypoints;
  r.waypoints.interpolation = mode;
  r.waypoints.path = square(with_psi);
  return r;
}

/// Central differences of position (for velocity) and velocity (for acceleration) at many
/// instants. Tolerance: h = 1e-5 s gives a truncation error h^2/6 |p'''| ~ 1e-10 and a rounding
/// error ~ 1e-16 |p| / h ~ 1e-10 for these sizes; 1e-6 leaves room and still catches any
/// wrong factor or sign.
void expectDerivativesMatchDifferences(const ReferenceSettings& r, double t_end, const char* what) {
  const double h = 1e-5;
  for (double t = 0.013; t < t_end; t += 0.37) {
    const ReferenceSample a = evaluateReference(r, t - h), b = evaluateReference(r, t + h),
                          s = evaluateReference(r, t);
    const Eigen::Vector3d v_fd = (b.pos_m - a.pos_m) / (2 * h);
    const Eigen::Vector3d a_fd = (b.vel_mps - a.vel_mps) / (2 * h);
    EXPECT_LT((v_fd - s.vel_mps).cwiseAbs().maxCoeff(), 1e-6) << what << " t " << t;
    EXPECT_LT((a_fd - s.acc_mps2).cwiseAbs().maxCoeff(), 1e-6) << what << " t " << t;
  }
}
}  // namespace

TEST(References, EveryTypeHasTheDerivativesOfItsOwnPosition) {
  ReferenceSettings r;
  r.type = ReferenceType::kFigure8;
  r.figure8.center_m = {1, -2};
  r.figure8.amplitude_x_m = 2.5;
  r.figure8.amplitude_y_m = -1.2;
  r.figure8.period_s = 13;
  expectDerivativesMatchDifferences(r, 30, "figure8");
  r.type = ReferenceType::kCircle;
  expectDerivativesMatchDifferences(r, 30, "circle");
  r.type = ReferenceType::kHelix;
  expectDerivativesMatchDifferences(r, 30, "helix");
  expectDerivativesMatchDifferences(waypointRef(WaypointInterpolation::kMinJerk), 30, "min_jerk");
  expectDerivativesMatchDifferences(waypointRef(WaypointInterpolation::kSmooth), 30, "smooth");
}

TEST(References, TheSampleWrittenInPlaceIsTheReturnedOne) {
  // evaluateReference(r, t, out), which the simulation uses for the sample it keeps, writes
  // every field: into a sample left over from another reference (NaNs, a varying heading) it
  // gives the returned sample's bits, for each type and heading mode.
  std::vector<ReferenceSettings> refs;
  for (const ReferenceType type : {ReferenceType::kSetpoint, ReferenceType::kCircle,
                                   ReferenceType::kHelix, ReferenceType::kFigure8})
    for (const HeadingMode heading : {HeadingMode::kFixed, HeadingMode::kVelocity}) {
      ReferenceSettings r;
      r.type = type;
      r.heading = heading;
      refs.push_back(r);
    }
  for (const bool with_psi : {false, true}) {
    ReferenceSettings r = waypointRef(WaypointInterpolation::kMinJerk, with_psi);
    r.heading = HeadingMode::kFromReference;
    refs.push_back(r);
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  int varying = 0;
  for (const ReferenceSettings& r : refs)
    for (double t = 0; t < 30; t += 0.77) {
      ReferenceSample out;
      out.pos_m = out.vel_mps = out.acc_mps2 = out.euler_rad = Eigen::Vector3d::Constant(nan);
      out.heading_varies = true;
      evaluateReference(r, t, out);
      const ReferenceSample s = evaluateReference(r, t);
      for (int i = 0; i < 3; ++i) {
        EXPECT_EQ(std::memcmp(&out.pos_m[i], &s.pos_m[i], 8), 0) << static_cast<int>(r.type);
        EXPECT_EQ(std::memcmp(&out.vel_mps[i], &s.vel_mps[i], 8), 0) << static_cast<int>(r.type);
        EXPECT_EQ(std::memcmp(&out.acc_mps2[i], &s.acc_mps2[i], 8), 0) << static_cast<int>(r.type);
        EXPECT_EQ(std::memcmp(&out.euler_rad[i], &s.euler_rad[i], 8), 0)
            << static_cast<int>(r.type);
      }
      EXPECT_EQ(out.heading_varies, s.heading_varies) << static_cast<int>(r.type) << " t " << t;
      EXPECT_FALSE(std::isnan(out.pos_m.sum()));
      varying += s.heading_varies;
    }
  // Both values of heading_varies were written over the left-over `true`.
  EXPECT_GT(varying, 0);
  EXPECT_LT(varying, static_cast<int>(refs.size()) * 39);
}

TEST(References, TheFigureEightIsTheLissajousCurveOfItsFields) {
  // x = cx + a sin(w t), y = cy + b sin(2 w t), z = z0: at a quarter period x is at its extreme
  // and y back at the centre; it crosses itself at the centre every half period.
  ReferenceSettings r;
  r.type = ReferenceType::kFigure8;
  r.figure8 = Figure8Ref{};  // a = 2, b = 1, period 20 s, z = 2 (the issue's defaults)
  const ReferenceSample q = evaluateReference(r, 5);
  EXPECT_NEAR(q.pos_m.x(), 2, 1e-12);
  EXPECT_NEAR(q.pos_m.y(), 0, 1e-12);
  EXPECT_EQ(q.pos_m.z(), 2);
  const ReferenceSample h = evaluateReference(r, 10);
  EXPECT_NEAR(h.pos_m.norm() - 2, 0, 1e-12);                   // (0, 0, 2)
  EXPECT_NEAR(evaluateReference(r, 2.5).pos_m.y(), 1, 1e-12);  // b at an eighth
}

TEST(References, MinJerkStopsAtEveryWaypoint) {
  // The rest-to-rest quintic passes through each waypoint with zero velocity and acceleration
  // (exactly: sigma(1) = 1, sigma'(1) = sigma''(1) = 0), and holds the last point after it.
  const ReferenceSettings r = waypointRef(WaypointInterpolation::kMinJerk);
  for (const Waypoint& w : r.waypoints.path->points()) {
    for (double dt : {-1e-12, 0.0, 1e-12}) {
      const ReferenceSample s = evaluateReference(r, w.t_s + dt);
      EXPECT_LT((s.pos_m - w.pos_m).norm(), 1e-9) << w.t_s;
      EXPECT_LT(s.vel_mps.norm(), 1e-9) << w.t_s;
      EXPECT_LT(s.acc_mps2.norm(), 1e-9) << w.t_s;
    }
  }
  EXPECT_EQ(evaluateReference(r, 100).pos_m, r.waypoints.path->points().back().pos_m);
  // Half way along a leg: half the displacement at the peak speed 15/8 d/T.
  const ReferenceSample mid = evaluateReference(r, 7);  // leg 5 -> 9 s, (0,0,2) -> (2,0,2)
  EXPECT_NEAR(mid.pos_m.x(), 1, 1e-12);
  EXPECT_NEAR(mid.vel_mps.x(), 15.0 / 8 * 2 / 4, 1e-12);
}

TEST(References, SmoothPassesThroughTheWaypointsContinuousToJerk) {
  // Minimum snap: through every waypoint, position, velocity, acceleration and jerk continuous
  // at the interior knots (left and right limits 1e-9 s apart agree to 1e-6 in each), at rest
  // (velocity, acceleration, jerk 0) at the first and the last point.
  const std::shared_ptr<const WaypointPath> path = square();
  const auto& pts = path->points();
  const auto mode = WaypointInterpolation::kSmooth;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Matrix<double, 3, 4> at = path->evaluate(mode, pts[i].t_s);
    EXPECT_LT((at.col(0) - pts[i].pos_m).norm(), 1e-9) << i;
    if (i == 0 || i + 1 == pts.size()) {
      // At the ends the path holds: the limit from inside the leg is at rest too.
      const double inside = i == 0 ? pts[i].t_s + 1e-9 : pts[i].t_s - 1e-9;
      const Eigen::Matrix<double, 3, 4> e = path->evaluate(mode, inside);
      for (int r = 1; r <= 3; ++r)
        EXPECT_LT(e.col(r).norm(), 1e-6) << "end " << i << " derivative " << r;
      continue;
    }
    const Eigen::Matrix<double, 3, 4> l = path->evaluate(mode, pts[i].t_s - 1e-9),
                                      r = path->evaluate(mode, pts[i].t_s + 1e-9);
    for (int k = 0; k < 4; ++k)
      EXPECT_LT((l.col(k) - r.col(k)).norm(), 1e-6) << "knot " << i << " derivative " << k;
    EXPECT_GT(at.col(1).norm(), 0.05) << "it flies through, not stopping (knot " << i << ")";
  }
}

TEST(References, SmoothOnTwoPointsIsTheRestToRestMinimumSnapPolynomial) {
  // One leg with six end conditions: the degree-7 polynomial 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7
  // (the unique one with x(0) = 0, x(1) = 1 and derivatives 1..3 zero at both ends).
  const WaypointPath p({{0, {0, 0, 0}}, {4, {4, 0, 0}}});
  for (double s : {0.1, 0.3, 0.5, 0.8}) {
    const double x =
        4 * (35 * std::pow(s, 4) - 84 * std::pow(s, 5) + 70 * std::pow(s, 6) - 20 * std::pow(s, 7));
    EXPECT_NEAR(p.evaluate(WaypointInterpolation::kSmooth, 4 * s)(0, 0), x, 1e-12) << s;
  }
}

TEST(References, BadWaypointsNameTheirRowAndColumn) {
  auto issueOf = [](const std::string& points) {
    const std::string text = R"({"controller": "mpc", "duration": 5,
        "reference": {"type": "waypoints",
        "waypoints": {"points": )" +
                             points + "}}}";
    try {
      scenarioFromJson(text);
    } catch (const InputError& e) {
      std::string all;
      for (const Issue& i : e.issues())
        all += i.message() + "\n";
      return all;
    }
    return std::string("accepted");
  };
  EXPECT_NE(issueOf("[[0,0,0,1],[2,1,0,1],[1,2,0,1]]").find("reference.waypoints.points[2][0]"),
            std::string::npos);
  EXPECT_NE(issueOf("[[0,0,0,1],[2,1,0,1],[1,2,0,1]]").find("later than the row before"),
            std::string::npos);
  EXPECT_NE(issueOf("[[0,0,0,1],[2,1,0]]").find("reference.waypoints.points[1]"),
            std::string::npos);
  EXPECT_NE(issueOf("[[0,0,0,1],[2,1,\"a\",1]]").find("reference.waypoints.points[1][2]"),
            std::string::npos);
  EXPECT_NE(issueOf("[[0,0,0,1,0.5],[2,1,0,1]]").find("psi in every row or in none"),
            std::string::npos);
  EXPECT_NE(issueOf("[[0,0,0,1]]").find("at least 2 rows"), std::string::npos);
  EXPECT_NE(issueOf("{\"t\": 0}").find("expected an array"), std::string::npos);
  // No points at all for the waypoints type.
  try {
    scenarioFromJson(R"({"controller": "mpc", "duration": 5, "reference": {"type": "waypoints"}})");
    ADD_FAILURE() << "accepted a waypoint reference without points";
  } catch (const InputError& e) {
    ASSERT_FALSE(e.issues().empty());
    EXPECT_EQ(e.issues().front().field, "reference.waypoints.points");
  }
}

TEST(References, WaypointsSurviveAWriteAndARead) {
  Scenario s = *preset("mpc-waypoints");
  s.reference.waypoints.path = square(true);
  s.reference.waypoints.interpolation = WaypointInterpolation::kSmooth;
  s.reference.heading = HeadingMode::kFromReference;
  const Scenario back = scenarioFromJson(scenarioToJson(s));
  ASSERT_TRUE(back.reference.waypoints.path);
  EXPECT_EQ(back.reference.waypoints, s.reference.waypoints);
  EXPECT_EQ(back.reference.heading, HeadingMode::kFromReference);
  EXPECT_EQ(scenarioToJson(back), scenarioToJson(s));
}

TEST(References, TheFigureEightIsTrackedWithinOneCentimetreAfterFiveSeconds) {
  // The mpc-figure8 preset (the issue's defaults, the thesis's circle weights): from rest at the
  // origin, below the curve's start, the position error stays under 1 cm from t = 5 s on.
  const Scenario s = *preset("mpc-figure8");
  Simulation sim(s);
  ASSERT_EQ(sim.run(), RunStatus::kFinished) << sim.reason();
  double worst = 0;
  for (const Sample& r : sim.log())
    if (r.t >= 5)
      worst =
          std::max(worst, (Eigen::Vector3d(r.s[ix::x], r.s[ix::y], r.s[ix::z]) - r.pos_ref).norm());
  EXPECT_LT(worst, 0.01);
  std::printf("figure-eight: max position error after 5 s %.4f m\n", worst);
}

TEST(References, TheVelocityHeadingIsUnwrappedAndFlown) {
  // On the circle (period 40 s) facing the direction of travel, psi_r turns once: it ends
  // 2 pi above where it started (unwrapped, no jump between MPC samples larger than the
  // circle's turn in one sample), and the yaw loop follows it (|psi - psi_r| < 0.05 rad after
  // the first 10 s). The vehicle starts facing the way the circle starts (psi = pi/2): a
  // heading step of pi/2 at t = 0 diverges with the thesis's loops, since (4.24)/(4.25) rotate
  // the tilt by psi_r, not psi (docs/model.md §14.3).
  Scenario s = *preset("mpc-circle");
  s.reference.heading = HeadingMode::kVelocity;
  s.initial_state.euler_rad.z() = std::numbers::pi / 2;
  Simulation sim(s);
  ASSERT_EQ(sim.run(), RunStatus::kFinished) << sim.reason();
  const auto& log = sim.log();
  double worst_jump = 0, worst_follow = 0;
  for (std::size_t i = 1; i < log.size(); ++i) {
    worst_jump = std::max(worst_jump, std::abs(log[i].euler_ref[2] - log[i - 1].euler_ref[2]));
    if (log[i].t >= 10)
      worst_follow = std::max(worst_follow, std::abs(log[i].s[ix::psi] - log[i].euler_ref[2]));
  }
  // One MPC sample (0.1 s) of a 40 s circle turns the heading by 2 pi / 400.
  EXPECT_LT(worst_jump, 2 * std::numbers::pi / 400 + 1e-9);
  EXPECT_NEAR(log.back().euler_ref[2] - log.front().euler_ref[2], 2 * std::numbers::pi, 0.02);
  EXPECT_LT(worst_follow, 0.05);
}

TEST(References, AHeadingFromTheReferenceNeedsOne) {
  // Waypoints with psi: psi_r is the interpolated psi (min_jerk: psi(t_i) exactly); a circle
  // has no heading of its own, so from_reference is refused by name.
  ReferenceSettings r = waypointRef(WaypointInterpolation::kMinJerk, true);
  r.heading = HeadingMode::kFromReference;
  for (const Waypoint& w : r.waypoints.path->points())
    EXPECT_NEAR(evaluateReference(r, w.t_s).euler_rad.z(), w.psi_rad, 1e-12);
  Scenario s = *preset("mpc-circle");
  s.reference.heading = HeadingMode::kFromReference;
  const Issues issues = s.validate();
  ASSERT_FALSE(issues.empty());
  EXPECT_EQ(issues.front().field, "reference.heading");
}

// ---------------------------------------------------------------------------------------------
// Imported trajectories (reference.type = "csv")

TEST(CsvReference, TheNotAKnotSplineReproducesACubicExactly) {
  // Not a knot: with 4 or more rows sampled from one cubic the spline IS that cubic, so its
  // position, velocity and acceleration equal the cubic's to rounding (1e-9) everywhere,
  // also between uneven rows.
  auto p = [](double t) {
    return Eigen::Vector3d(1 + 2 * t - 0.5 * t * t + 0.1 * t * t * t, -3 + 0.2 * t * t * t, 2 - t);
  };
  auto v = [](double t) { return Eigen::Vector3d(2 - t + 0.3 * t * t, 0.6 * t * t, -1); };
  auto a = [](double t) { return Eigen::Vector3d(-1 + 0.6 * t, 1.2 * t, 0); };
  std::string text = "t,x,y,z\n";
  for (double t : {0.0, 0.7, 1.5, 2.0, 3.6, 4.0, 5.5}) {
    const Eigen::Vector3d q = p(t);
    text += std::to_string(t) + "," + formatNumber(q.x()) + "," + formatNumber(q.y()) + "," +
            formatNumber(q.z()) + "\n";
  }
  const auto path = SplinePath::fromCsv(text, "cubic.csv");
  for (double t = 0.05; t < 5.5; t += 0.23) {
    const Eigen::Matrix<double, 3, 3> e = path->evaluate(t);
    EXPECT_LT((e.col(0) - p(t)).cwiseAbs().maxCoeff(), 1e-9) << t;
    EXPECT_LT((e.col(1) - v(t)).cwiseAbs().maxCoeff(), 1e-9) << t;
    EXPECT_LT((e.col(2) - a(t)).cwiseAbs().maxCoeff(), 1e-9) << t;
  }
  // After the last row: the last point, at rest.
  EXPECT_LT((path->evaluate(9).col(0) - p(5.5)).norm(), 1e-9);
  EXPECT_EQ(path->evaluate(9).col(1), Eigen::Vector3d::Zero());
}

TEST(CsvReference, TheBundledSpiralHasTheDerivativesOfItsPositionAndIsFlown) {
  // mpc-csv: the bundled spiral.csv (a preset's file by its bare name), splined, facing the
  // mast from its psi column: within 5 mm after 5 s and the yaw within 0.05 rad of psi_r.
  Scenario s = *preset("mpc-csv");
  ASSERT_TRUE(s.reference.csv.path);
  EXPECT_TRUE(s.reference.csv.path->hasHeading());
  expectDerivativesMatchDifferences(s.reference, 40, "spiral.csv");
  Simulation sim(s);
  ASSERT_EQ(sim.run(), RunStatus::kFinished) << sim.reason();
  double worst = 0, worst_psi = 0;
  for (const Sample& r : sim.log())
    if (r.t >= 5) {
      worst =
          std::max(worst, (Eigen::Vector3d(r.s[ix::x], r.s[ix::y], r.s[ix::z]) - r.pos_ref).norm());
      worst_psi = std::max(worst_psi, std::abs(r.s[ix::psi] - r.euler_ref[2]));
    }
  EXPECT_LT(worst, 0.005);
  EXPECT_LT(worst_psi, 0.05);
  // The turning heading is followed at the attitude rate, not as the MPC's 10 Hz staircase
  // whose every step kicked the yaw loop's D term (rotors then chattered between 170 and
  // 250 rad/s): after 5 s every rotor stays within 5 rad/s of hover (212.7 rad/s).
  double spread = 0;
  for (const Sample& r : sim.log())
    if (r.t >= 5)
      spread = std::max(spread, (r.omega.array() - s.vehicle.hoverSpeed()).abs().maxCoeff());
  EXPECT_LT(spread, 5.0);
}

TEST(CsvReference, BadFilesAreRefusedNamingTheLineAndColumn) {
  auto message = [](const std::string& text) {
    try {
      SplinePath::fromCsv(text, "bad.csv");
    } catch (const InputError& e) {
      return e.issues().front().message();
    }
    return std::string("accepted");
  };
  EXPECT_NE(message("t,x,y,z\n0,0,0,0\n1,1,0,0\n2,2,abc,0\n3,3,0,0\n")
                .find("line 4, column 3 (y): \"abc\" is not a number"),
            std::string::npos);
  EXPECT_NE(message("0,0,0,0\n1,1,0,0\n1,2,0,0\n3,3,0,0\n").find("line 3, column 1 (t)"),
            std::string::npos);
  EXPECT_NE(message("0,0,0,0\n1,1,0,0\n2,2,0\n").find("line 3: 3 columns"), std::string::npos);
  EXPECT_NE(message("0,0,0,0\n1,1,0,0,0\n").find("where the rows before have 4"),
            std::string::npos);
  EXPECT_NE(message("# only\n0,0,0,0\n1,1,0,0\n2,2,0,0\n").find("needs at least 4 rows"),
            std::string::npos);
  EXPECT_EQ(message("# comment\n\nt x y z\n0 0 0 0\n1 1 0 0\r\n2 2 0 0\n3 3 0 0\n"), "accepted")
      << "blanks, comments, a header and CRLF are fine";
}

TEST(CsvReference, RelativePathsResolveAgainstTheScenarioFile) {
  // A scenario in one folder names "path.csv" in the same folder: found from any working
  // directory; a missing file is refused naming the field and where it looked.
  const std::filesystem::path dir = testing_support::scratchDir("qt_csv");
  {
    std::ofstream(dir / "path.csv") << "t,x,y,z\n0,0,0,1\n5,1,0,1\n10,1,1,1\n15,0,1,1\n";
    std::ofstream(dir / "s.json") << R"({"controller": "mpc", "duration": 15,
              "reference": {"type": "csv", "csv": {"file": "path.csv"}}})";
  }
  const Scenario s = loadScenario((dir / "s.json").string());
  ASSERT_TRUE(s.reference.csv.path);
  EXPECT_EQ(s.reference.csv.path->rows(), 4u);
  EXPECT_NEAR(evaluateReference(s.reference, 5).pos_m.x(), 1, 1e-12);
  try {
    applyOverride(s, "reference.csv.file=missing.csv");
    ADD_FAILURE() << "accepted a missing file";
  } catch (const InputError& e) {
    EXPECT_EQ(e.issues().front().field, "reference.csv.file");
    EXPECT_NE(e.issues().front().message().find("missing.csv"), std::string::npos);
  }
  std::filesystem::remove_all(dir);
}
