// The linear analysis at hover (analysis.h, docs/model.md §15) from theory: the zero-order-hold
// discretisations against their closed forms, the closed-loop poles against the roots of
// 1 + L(z), the gain margin as the gain that puts a pole on the unit circle, the phase margin
// against the continuous PD formula, the E-SSPC gain against the textbook solve.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>

#include "cli_helpers.h"
#include "quadtrack/analysis.h"
#include "quadtrack/controllers.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"
#include "scratch_dir.h"

using namespace quadtrack;
using cd = std::complex<double>;

namespace {
PidGains gains(double P, double I, double D, double N) {
  PidGains g;
  g.P = P;
  g.I = I;
  g.D = D;
  g.N = N;
  return g;
}

double radiusWithGain(const PidGains& g, double scale, double Ts, double k, double c, double tau,
                      int d) {
  PidGains s = g;
  s.P *= scale;
  s.I *= scale;
  s.D *= scale;
  const SampledLoop loop(s, Ts, k, c, tau, d);
  Eigen::EigenSolver<Eigen::MatrixXd> es(loop.closedLoopMatrix(), false);
  return es.eigenvalues().cwiseAbs().maxCoeff();
}
}  // namespace

// ZOH of 1/s^2: G(z) = Ts^2 (z + 1) / (2 (z - 1)^2) (any sampled-data text, e.g. Franklin,
// Powell & Workman, Table 4.1).
TEST(SampledLoop, ZohDoubleIntegratorMatchesTheClosedForm) {
  const double Ts = 0.01;
  const SampledLoop loop(gains(1, 0, 0, 100), Ts, 1, 0, 0, 0);
  for (double w : {0.01, 0.3, 7.0, 120.0, 300.0}) {
    const cd z = std::polar(1.0, w * Ts);
    const cd expected = Ts * Ts * (z + 1.0) / (2.0 * (z - 1.0) * (z - 1.0));
    EXPECT_NEAR(std::abs(loop.openLoop(w) - expected) / std::abs(expected), 0, 1e-9) << w;
  }
}

// ZOH of k / (s (s + a)): G(z) = k [(aT - 1 + e^-aT) z + (1 - e^-aT - aT e^-aT)] /
// (a^2 (z - 1) (z - e^-aT)) (the same table), times the delay z^-d.
TEST(SampledLoop, ZohOfTheDampedIntegratorWithDelayMatchesTheClosedForm) {
  const double Ts = 0.002, a = 0.7, k = 1.3;
  const int d = 3;
  const SampledLoop loop(gains(1, 0, 0, 100), Ts, k, a, 0, d);
  const double E = std::exp(-a * Ts);
  for (double w : {0.05, 2.0, 60.0, 900.0}) {
    const cd z = std::polar(1.0, w * Ts);
    const cd expected = k * ((a * Ts - 1 + E) * z + (1 - E - a * Ts * E)) /
                        (a * a * (z - 1.0) * (z - E)) * std::pow(z, -d);
    EXPECT_NEAR(std::abs(loop.openLoop(w) - expected) / std::abs(expected), 0, 1e-8) << w;
  }
}

// The PID of pid.h: u = P e + I x_i + D N (e - x_f) with x_i += Ts e and x_f += alpha (e - x_f):
// C(z) = P + I Ts / (z - 1) + D N (z - 1) / (z - 1 + alpha). The loop with a unit plant gain
// at very low frequency is dominated by the integrator: |C| -> I Ts / |z - 1|.
TEST(SampledLoop, ClosedLoopPolesAreTheRootsOfOnePlusL) {
  struct Case {
    PidGains g;
    double Ts, k, c, tau;
    int d;
  };
  const Case cases[] = {
      {gains(1, 0, 19, 16), 1e-3, 1, 0, 0, 0},       // the E-SSPC's roll PD (§5.3)
      {gains(2, 1.1, 1.2, 100), 1e-3, 1, 0, 0, 0},   // a PID on z
      {gains(1, 0, 19, 16), 1e-3, 0.8, 0, 0.02, 5},  // with rotor lag, mismatch and delay
      {gains(3, 0.5, 2, 50), 5e-3, 1.1, 0.4, 0.01, 2}};
  for (const Case& c : cases) {
    const SampledLoop loop(c.g, c.Ts, c.k, c.c, c.tau, c.d);
    Eigen::EigenSolver<Eigen::MatrixXd> es(loop.closedLoopMatrix(), false);
    const int expected_order = (c.tau > 0 ? 3 : 2) + c.d + (c.g.I != 0) + (c.g.D != 0);
    ASSERT_EQ(es.eigenvalues().size(), expected_order);
    for (Eigen::Index i = 0; i < es.eigenvalues().size(); ++i) {
      const cd p = es.eigenvalues()[i];
      EXPECT_LT(std::abs(1.0 + loop.atZ(p)), 1e-6) << "pole " << p;
    }
  }
}

// The gain margin is the factor that puts a closed-loop pole on the unit circle: with the
// gains scaled by 10^(GM/20) the spectral radius is 1; 5 % less stays inside, 5 % more leaves.
TEST(PidLoopAnalysis, GainMarginIsWhereAPoleReachesTheUnitCircle) {
  Scenario sc = *preset("pid-combined");
  const Analysis a = analyze(sc);
  ASSERT_EQ(a.loops.size(), 4u);
  int checked = 0;
  for (const PidLoopAnalysis& l : a.loops) {
    EXPECT_TRUE(l.stable) << l.name;
    const PidGains g = l.name == "z"       ? sc.pid.z
                       : l.name == "roll"  ? sc.pid.roll
                       : l.name == "pitch" ? sc.pid.pitch
                                           : sc.pid.yaw;
    ASSERT_EQ(l.gain_margins_db.size(), l.phase_crossovers_rad_s.size());
    for (double gm : l.gain_margins_db) {
      const double f = std::pow(10.0, gm / 20);
      EXPECT_NEAR(radiusWithGain(g, f, l.period_s, 1, 0, 0, 0), 1.0, 1e-6) << l.name << " " << gm;
      if (gm > 0) {
        EXPECT_LT(radiusWithGain(g, 0.95 * f, l.period_s, 1, 0, 0, 0), 1.0) << l.name;
        EXPECT_GT(radiusWithGain(g, 1.05 * f, l.period_s, 1, 0, 0, 0), 1.0) << l.name;
      } else {
        // A conditionally stable PID: lowering the gain below the margin destabilises.
        EXPECT_GT(radiusWithGain(g, 0.95 * f, l.period_s, 1, 0, 0, 0), 1.0) << l.name;
        EXPECT_LT(radiusWithGain(g, 1.05 * f, l.period_s, 1, 0, 0, 0), 1.0) << l.name;
      }
      ++checked;
    }
    // The margin reported is the crossing of smallest magnitude.
    for (double gm : l.gain_margins_db)
      EXPECT_LE(std::abs(l.gain_margin_db), std::abs(gm) + 1e-12);
  }
  EXPECT_GE(checked, 4);
}

// A PD on 1/s^2 sampled fast and with a fast filter approaches the continuous loop
// L = (P + D s) / s^2: |L(j w_c)| = 1 at w_c^2 = (D^2 + sqrt(D^4 + 4 P^2)) / 2 and the phase
// margin is atan(D w_c / P). With Ts = 1e-7 and N = 1e4 the discrete derivative's gain is
// D N Ts / (1 - e^-N Ts) = 1.0005 D and the filter lags by atan(w_c / N) = 0.11 degrees.
TEST(PidLoopAnalysis, PhaseMarginApproachesTheContinuousPd) {
  const double P = 1, D = 19;
  const PidLoopAnalysis roll = analyzeLoop("roll", "test", gains(P, 0, D, 1e4), 1e-7, 1, 0, 0, 0);
  const double wc = std::sqrt((D * D + std::sqrt(D * D * D * D + 4 * P * P)) / 2);
  EXPECT_NEAR(roll.crossover_rad_s, wc, 2e-3 * wc);
  EXPECT_NEAR(roll.phase_margin_deg, std::atan(D * wc / P) * 180 / std::numbers::pi, 0.2);
  EXPECT_NEAR(std::abs(roll.loop.openLoop(roll.crossover_rad_s)), 1.0, 1e-9);
  EXPECT_TRUE(roll.stable);
}

// A P-only loop on a double integrator with a zero-order hold is unstable (the hold's lag
// makes the marginal continuous loop unstable): reported as such, with a negative phase margin.
TEST(PidLoopAnalysis, ProportionalOnlyAttitudeIsUnstable) {
  Scenario sc = *preset("mpc-circle");
  sc.attitude.roll = gains(1, 0, 0, 16);
  const PidLoopAnalysis roll = analyze(sc).loops.at(0);
  EXPECT_FALSE(roll.stable);
  EXPECT_GT(roll.spectral_radius, 1.0);
  EXPECT_LT(roll.phase_margin_deg, 0.0);
}

// The E-SSPC's gain K against the textbook solve of (4.13) (a different code path: H, P, F
// built and solved by LU), and the closed-loop matrix against rolling the model forward.
TEST(EsspcAnalysis, GainIsTheTextbookFirstMoveAndTheClosedLoopRollsTheModel) {
  const Scenario sc = *preset("mpc-circle");
  const Analysis a = analyze(sc);
  ASSERT_TRUE(a.has_esspc);
  MpcController mpc;
  mpc.configure(sc.mpc, sc.attitude, sc.vehicle);
  const auto& xy = mpc.xySubsystem();
  const Eigen::Vector4d x0(0.3, -0.2, -0.5, 0.1);
  const Eigen::VectorXd Xr = Eigen::VectorXd::Zero(4 * sc.mpc.hp);
  const Eigen::VectorXd Ur = Eigen::VectorXd::Zero(2 * sc.mpc.hc);
  const Eigen::VectorXd U = xy.solvePlain(a.xy.beta, x0, Xr, Ur, Eigen::Vector4d::Zero());
  EXPECT_LT((a.xy.K * x0 - U.head<2>()).norm(), 1e-9);
  EXPECT_DOUBLE_EQ(a.xy.beta, sc.mpc.dt_s * sc.vehicle.gravity_mps2);  // (4.20), U1 = m g
  EXPECT_DOUBLE_EQ(a.z.beta, sc.mpc.dt_s / sc.vehicle.mass_kg);        // (4.10), level
  Eigen::Vector4d x = x0;
  Eigen::VectorXd xc = x0;
  for (int k = 0; k < 30; ++k) {
    x = xy.A() * x + a.xy.beta * xy.B0() * xy.firstMove(a.xy.beta, x);
    xc = a.xy.A_cl * xc;
  }
  EXPECT_LT((x - xc).norm(), 1e-12);
  // Stable: the error decays like the spectral radius.
  EXPECT_TRUE(a.xy.stable);
  EXPECT_LT(x.norm(), 2 * std::pow(a.xy.spectral_radius, 30) * x0.norm() * 10);
  for (const auto& e : a.xy.eigenvalues)
    EXPECT_LE(std::abs(e), a.xy.spectral_radius + 1e-15);
}

// Every MPC preset's loops are stable at hover (they fly their references, Chapter 5), and
// every PID preset's four loops. The attitude PD of §5.3 keeps a phase margin of 45-50 degrees.
TEST(Analysis, EveryClosedLoopPresetIsStableAtHover) {
  for (const std::string& name : presetNames()) {
    const Scenario sc = *preset(name);
    const Analysis a = analyze(sc);
    if (sc.controller == ControllerType::kOpenLoop) {
      EXPECT_FALSE(a.has_esspc);
      EXPECT_TRUE(a.loops.empty());
      continue;
    }
    if (sc.controller == ControllerType::kNmpc) {
      // No PID/PD loops: the NMPC's own linearisation at hover.
      EXPECT_TRUE(a.has_nmpc);
      EXPECT_TRUE(a.nmpc.stable) << name << ": spectral radius " << a.nmpc.spectral_radius;
      EXPECT_TRUE(a.loops.empty());
      continue;
    }
    if (sc.controller == ControllerType::kMpc) {
      EXPECT_TRUE(a.z.stable && a.xy.stable) << name;
      EXPECT_EQ(a.loops.size(), 3u);
      EXPECT_NEAR(a.loops[0].phase_margin_deg, 47.5, 1.0) << name;
    } else {
      EXPECT_EQ(a.loops.size(), 4u);
    }
    for (const auto& l : a.loops)
      EXPECT_TRUE(l.stable) << name << " " << l.name;
  }
}

// Plant mismatch: the margins see the mass and inertia ratio, the E-SSPC the plant's beta; a
// measurement delay and a rotor lag cost phase margin.
TEST(Analysis, MismatchDelayAndLagEnterTheLoops) {
  Scenario sc = *preset("mpc-circle");
  const Analysis nominal = analyze(sc);
  EXPECT_FALSE(nominal.z.has_plant);
  sc.plant.mass_kg = 1.3;
  sc.vehicle.motor_time_constant_s = 0.02;
  sc.sensors.delay_s = 0.005;
  const Analysis a = analyze(sc);
  ASSERT_TRUE(a.z.has_plant);
  EXPECT_DOUBLE_EQ(a.z.beta_plant, sc.mpc.dt_s / 1.3);
  EXPECT_DOUBLE_EQ(a.xy.beta_plant, sc.mpc.dt_s * sc.vehicle.gravity_mps2 / 1.3);
  EXPECT_EQ(a.loops[0].delay_samples, 5);
  EXPECT_LT(a.loops[0].phase_margin_deg, nominal.loops[0].phase_margin_deg - 10);
  EXPECT_LT(a.loops[0].gain_margin_db, nominal.loops[0].gain_margin_db - 10);
}

TEST(AnalyzeCommand, PrintsTheJsonOfTheScenarioWithItsOverrides) {
  using testing_support::cli;
  const auto r = cli({"--analyze", "mpc-setpoint", "--set", "mpc.R_z=0.1"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["controller"], "mpc");
  EXPECT_EQ(j["esspc"]["z"]["K"].size(), 1u);
  EXPECT_EQ(j["esspc"]["z"]["K"][0].size(), 2u);
  EXPECT_EQ(j["esspc"]["xy"]["A_cl"].size(), 4u);
  EXPECT_EQ(j["esspc"]["xy"]["eigenvalues"][0].size(), 2u);  // [re, im]
  EXPECT_TRUE(j["esspc"]["z"]["stable"].get<bool>());
  for (const char* loop : {"roll", "pitch", "yaw"}) {
    EXPECT_TRUE(j["pid"][loop]["phase_margin_deg"].is_number()) << loop;
    EXPECT_TRUE(j["pid"][loop]["gain_margin_db"].is_number()) << loop;
    EXPECT_TRUE(j["pid"][loop]["poles"].is_array()) << loop;
  }
  // The override is in force: a heavier input weight gives another gain.
  const auto base = nlohmann::json::parse(cli({"--analyze", "mpc-setpoint"}).out);
  EXPECT_NE(base["esspc"]["z"]["K"], j["esspc"]["z"]["K"]);
  // The PID controller's four loops and no E-SSPC.
  const auto p = nlohmann::json::parse(cli({"--analyze", "pid-altitude"}).out);
  EXPECT_TRUE(p["esspc"].is_null());
  EXPECT_EQ(p["pid"].size(), 4u);
}

TEST(AnalyzeCommand, BadUseIsRefusedNamingTheOption) {
  using testing_support::cli;
  auto r = cli({"--analyze", "mpc-circel"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("mpc-circle"), std::string::npos) << r.err;  // did you mean
  r = cli({"--analyze", "mpc-circle", "--csv", "x.csv"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--csv"), std::string::npos) << r.err;
  r = cli({"--analyze", "mpc-circle", "--set", "mpc.hc=0"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("mpc.hc"), std::string::npos) << r.err;
}

// ---------------------------------------------------------------------------------------------
// The predicted horizon (docs/model.md §15.3)

namespace {
std::vector<MpcPrediction> predictionsOf(const Scenario& sc, std::vector<Sample>* log = nullptr) {
  Simulation sim(sc);
  sim.keepPredictions(true);
  sim.run();
  if (log) *log = sim.log();
  return sim.predictions();
}
}  // namespace

// Keeping predictions changes nothing of the flight (the same bits), and there is one per MPC
// sample with hp + 1 columns starting at the measured position.
TEST(Predictions, KeepingThemLeavesTheFlightBitIdentical) {
  Scenario sc = *preset("mpc-circle");
  sc.duration_s = 8;
  Simulation plain(sc);
  plain.run();
  std::vector<Sample> log;
  const auto preds = predictionsOf(sc, &log);
  ASSERT_EQ(log.size(), plain.log().size());
  for (std::size_t i = 0; i < log.size(); ++i)
    ASSERT_EQ(log[i].s, plain.log()[i].s) << i;
  ASSERT_EQ(static_cast<long>(preds.size()), plain.counters().mpc_steps);
  for (const MpcPrediction& p : preds) {
    ASSERT_EQ(p.pos_m.cols(), sc.mpc.hp + 1);
    // j = 0 is the state the sample saw: on the log grid (0.01 s) at every MPC sample (0.1 s).
    const auto& row = log.at(static_cast<std::size_t>(std::lround(p.t / sc.log_interval_s)));
    ASSERT_NEAR(row.t, p.t, 1e-12);
    EXPECT_NEAR((p.pos_m.col(0) - Eigen::Vector3d(row.s[ix::x], row.s[ix::y], row.s[ix::z])).norm(),
                0, 1e-12);
  }
}

// The first predicted step is the E-SSPC model (4.9)/(4.16) with the move applied: position
// error e(1) = e(0) + dt e'(0) (the forward-Euler model moves the position by the velocity
// only). The flight differs from it by the acceleration's a dt^2 / 2 and the attitude loops'
// lag: up to 15 cm in the first 0.3 s (4 cm at 0.3 s), when the vehicle tilts from rest, then 3 cm
// at most; once the set point is reached the whole horizon stays on it.
TEST(Predictions, FirstStepIsTheModelAndTheHorizonSettlesOnTheSetPoint) {
  const Scenario sc = *preset("mpc-setpoint");
  std::vector<Sample> log;
  const auto preds = predictionsOf(sc, &log);
  ASSERT_GT(preds.size(), 10u);
  const double dt = sc.mpc.dt_s;
  for (const MpcPrediction& p : preds) {
    const std::size_t i = static_cast<std::size_t>(std::lround(p.t / sc.log_interval_s));
    const State& s = log.at(i).s;
    const ReferenceSample r0 = evaluateReference(sc.reference, p.t);
    const ReferenceSample r1 = evaluateReference(sc.reference, p.t + dt);
    const Eigen::Vector3d e0(s[ix::x] - r0.pos_m.x(), s[ix::y] - r0.pos_m.y(),
                             s[ix::z] - r0.pos_m.z());
    const Eigen::Vector3d de0(s[ix::vx] - r0.vel_mps.x(), s[ix::vy] - r0.vel_mps.y(),
                              s[ix::vz] - r0.vel_mps.z());
    EXPECT_NEAR((p.pos_m.col(1) - (r1.pos_m + e0 + dt * de0)).norm(), 0, 1e-9) << p.t;
    const std::size_t i1 = i + static_cast<std::size_t>(std::lround(dt / sc.log_interval_s));
    if (i1 < log.size()) {
      const State& s1 = log[i1].s;
      EXPECT_LT((p.pos_m.col(1) - Eigen::Vector3d(s1[ix::x], s1[ix::y], s1[ix::z])).norm(),
                p.t < 0.35 ? 0.15 : 0.03)
          << p.t;
    }
  }
  const MpcPrediction& last = preds.back();
  const Eigen::Vector3d target = evaluateReference(sc.reference, last.t).pos_m;
  for (Eigen::Index j = 0; j < last.pos_m.cols(); ++j)
    EXPECT_LT((last.pos_m.col(j) - target).norm(), 1e-3) << j;
}

// With constraints the moves come from the QP: the prediction still obeys the model, and the
// binding rows are reported while the climb saturates the thrust and tilt box.
TEST(Predictions, ConstrainedMovesAndActiveRows) {
  Scenario sc = *preset("mpc-setpoint");
  sc.mpc.constraints.enabled = true;
  sc.duration_s = 6;
  const auto preds = predictionsOf(sc);
  int active = 0;
  for (const MpcPrediction& p : preds)
    active += p.active_rows[0] + p.active_rows[1] > 0;
  EXPECT_GT(active, 0);
  EXPECT_LT(active, static_cast<int>(preds.size()));
}

TEST(PredictionsCommand, WritesOneRowPerStepAndIsRefusedWithoutTheEsspc) {
  using testing_support::cli;
  const std::string path =
      (testing_support::scratchDir("qt-predictions") / "predictions.csv").string();
  auto r = cli({"--headless", "--scenario", "mpc-setpoint", "--duration", "2", "--predictions",
                path, "--summary", "-"});
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream f(path);
  std::string line;
  std::getline(f, line);
  EXPECT_EQ(line, "t,j,x,y,z");
  long rows = 0;
  while (std::getline(f, line))
    ++rows;
  EXPECT_EQ(rows, 20 * 19);  // MPC samples at 0, 0.1, ..., 1.9 s (none at the end), hp + 1 = 19
  r = cli({"--headless", "--scenario", "pid-altitude", "--predictions", path});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--predictions"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("controller"), std::string::npos) << r.err;
  r = cli({"--headless", "--scenario", "mpc-circle", "--tune", "x.json", "--predictions", path});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--predictions"), std::string::npos) << r.err;
}

TEST(ShowOption, UnknownDocksAreRefusedWithTheList) {
  using testing_support::cli;
  const auto r = cli({"--scenario", "mpc-circle", "--show", "analysis,controler"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("did you mean controller"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("analysis, compare"), std::string::npos) << r.err;
  // A window option: refused for a headless run.
  const auto h = cli({"--headless", "--scenario", "mpc-circle", "--show", "analysis"});
  EXPECT_EQ(h.code, 2);
  EXPECT_NE(h.err.find("--show"), std::string::npos) << h.err;
}
