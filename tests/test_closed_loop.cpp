// Whole runs of the bundled presets against the claims of the thesis (§5), with the
// tolerances stated per check, plus determinism and live parameter updates.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "quadtrack/metrics.h"
#include "quadtrack/output.h"
#include "quadtrack/reference.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

using namespace quadtrack;

namespace {
struct PresetRun {
  Scenario sc;
  Simulation sim;
  Summary summary;
  explicit PresetRun(const Scenario& s) : sc(s), sim(s) {
    sim.run();
    summary = summarize(sim, 1.0);
  }
};
const AxisMetrics& axis(const Summary& s, const std::string& name) {
  for (const auto& a : s.axes)
    if (a.axis == name) return a;
  throw std::runtime_error("no axis " + name);
}
Scenario load(const std::string& name) {
  return *preset(name);
}
}  // namespace

TEST(Presets, AllFifteenLoadAndRunToTheirEnd) {
  // The thesis's twelve experiments, then the figure-eight, the waypoints and the imported
  // spiral (issue 12).
  ASSERT_EQ(presetNames().size(), 16u);
  for (const auto& name : presetNames()) {
    PresetRun r(load(name));
    EXPECT_EQ(r.sim.status(), RunStatus::kFinished) << name << ": " << r.sim.reason();
    EXPECT_NEAR(r.sim.time(), r.sc.duration_s, 1e-12) << name;
    // One row per log interval, both ends included.
    EXPECT_EQ(r.sim.log().size(),
              static_cast<std::size_t>(std::lround(r.sc.duration_s / r.sc.log_interval_s)) + 1)
        << name;
  }
}

TEST(OpenLoop, ThrottleRisesWithConstantAcceleration) {
  PresetRun r(load("openloop-throttle"));
  const VehicleParams& p = r.sc.vehicle;
  const double zdd = 4 * p.thrust_coeff * 250.0 * 250.0 / p.mass_kg - p.gravity_mps2;
  const Sample& end = r.sim.log().back();
  EXPECT_NEAR(end.s[ix::z], 0.5 * zdd * 25, 1e-6);  // closed form, 5 s
  for (int i : {ix::x, ix::y, ix::phi, ix::theta, ix::psi})
    EXPECT_EQ(end.s[i], 0.0);
}

TEST(OpenLoop, RollTumblesAndDriftsInY) {
  // §5.1.2: phi grows and the vehicle moves in y; theta stays ~0. From the mixer,
  // phi'' = l b (215^2 - 211^2)/Ixx = 2.771 rad/s^2, so phi(1 s) ~ 1.386 rad (gyro and yaw
  // coupling are tiny: 1 % tolerance).
  PresetRun r(load("openloop-roll"));
  const Sample& end = r.sim.log().back();
  EXPECT_NEAR(end.s[ix::phi], 0.5 * 2.7711 * 1.0, 0.014);
  EXPECT_GT(end.s[ix::phi], 1.0);  // "tumble past 1 rad within 1 s" (docs/model.md §10)
  EXPECT_LT(end.s[ix::y], -0.1);   // phi > 0 tilts the thrust towards -y
  // "theta, psi remain almost unchanged": only the small yaw torque of W2 != W4 and the
  // phi'-psi' inertial coupling move them, by a few mrad in 1 s.
  EXPECT_LT(std::abs(end.s[ix::theta]), 0.01);
  EXPECT_LT(std::abs(end.s[ix::x]), 0.01);
}

TEST(OpenLoop, PitchTumblesAndDriftsInX) {
  PresetRun r(load("openloop-pitch"));
  const Sample& end = r.sim.log().back();
  const VehicleParams& p = r.sc.vehicle;
  const double tdd = p.arm_length_m * p.thrust_coeff * (216.0 * 216 - 210.0 * 210) / p.Iyy_kgm2;
  EXPECT_NEAR(end.s[ix::theta], 0.5 * tdd, 0.01 * 0.5 * tdd);
  EXPECT_GT(end.s[ix::x], 0.1);               // theta > 0 tilts the thrust towards +x
  EXPECT_LT(std::abs(end.s[ix::phi]), 0.01);  // coupling only, as for roll
}

TEST(OpenLoop, YawTurnsAndClimbsSlowly) {
  // §5.1.4: psi'' = d (2 215^2 - 2 211^2)/Izz; U1 = b (2 211^2 + 2 215^2) > m g, so z rises.
  PresetRun r(load("openloop-yaw"));
  const VehicleParams& p = r.sc.vehicle;
  const Sample& end = r.sim.log().back();
  const double pdd = p.drag_coeff * 2 * (215.0 * 215 - 211.0 * 211) / p.Izz_kgm2;
  const double zdd =
      p.thrust_coeff * (2 * 211.0 * 211 + 2 * 215.0 * 215) / p.mass_kg - p.gravity_mps2;
  EXPECT_NEAR(end.s[ix::psi], 0.5 * pdd * 25, 1e-6);
  EXPECT_NEAR(end.s[ix::z], 0.5 * zdd * 25, 1e-6);
  for (int i : {ix::x, ix::y, ix::phi, ix::theta})
    EXPECT_NEAR(end.s[i], 0.0, 1e-12);
}

TEST(PidSetpoint, EachStepScenarioReachesItsTarget) {
  // §5.2: every loop reaches its set point; at 20 s the error is below 2 % of the step.
  struct Case {
    const char* name;
    const char* axis;
    double target;
    double step;
  };
  for (const Case c : {Case{"pid-altitude", "z", 5, 4}, Case{"pid-roll", "phi", 0.2, 0.2},
                       Case{"pid-pitch", "theta", 0.3, 0.3}, Case{"pid-yaw", "psi", 1, 1}}) {
    PresetRun r(load(c.name));
    const AxisMetrics& a = axis(r.summary, c.axis);
    ASSERT_TRUE(a.settling_time_s.has_value()) << c.name;
    EXPECT_LT(*a.settling_time_s, 15.0) << c.name;
    const int idx = std::string(c.axis) == "z"       ? ix::z
                    : std::string(c.axis) == "phi"   ? ix::phi
                    : std::string(c.axis) == "theta" ? ix::theta
                                                     : ix::psi;
    EXPECT_NEAR(r.sim.log().back().s[idx], c.target, 0.02 * c.step) << c.name;
  }
}

TEST(PidSetpoint, CombinedSetReachesAllFourValues) {
  PresetRun r(load("pid-combined"));
  const State& s = r.sim.log().back().s;
  // Coupled run: the roll/pitch loops with I = 0.012 keep a slow integral mode (they overshoot
  // by ~2 % and creep back over tens of seconds), so at 20 s each value is within 5 %.
  EXPECT_NEAR(s[ix::z], 4, 0.05 * 3);
  EXPECT_NEAR(s[ix::phi], 0.1, 0.05 * 0.1);
  EXPECT_NEAR(s[ix::theta], 0.13, 0.05 * 0.13);
  EXPECT_NEAR(s[ix::psi], 0.3, 0.05 * 0.3);
}

TEST(MpcSetpoint, ReachesTheTargetWithNoOvershootAndNoOscillation) {
  // §5.3.1: "no maximum swing above the given value", "no oscillations", small settling time.
  PresetRun r(load("mpc-setpoint"));
  ASSERT_EQ(r.sim.status(), RunStatus::kFinished);
  for (const char* name : {"x", "y", "z"}) {
    const AxisMetrics& a = axis(r.summary, name);
    ASSERT_TRUE(a.overshoot_pct && a.settling_time_s) << name;
    EXPECT_LT(*a.overshoot_pct, 0.1) << name;  // docs/model.md §9 measured <= 0.03 %
    EXPECT_LT(*a.settling_time_s, 10.0) << name;
  }
  // No oscillation: each coordinate approaches its target monotonically, so its velocity
  // never points away from the target by more than 1 mm/s.
  const Eigen::Vector3d target(9, 8, 10);
  for (const Sample& s : r.sim.log()) {
    for (int i = 0; i < 3; ++i) {
      const double remaining = target[i] - s.s[2 * i];
      const double v = s.s[2 * i + 1];
      if (std::abs(remaining) > 1e-3) {
        EXPECT_GT(v * (remaining > 0 ? 1 : -1), -1e-3) << s.t;
      }
    }
  }
  EXPECT_LT(
      (Eigen::Vector3d(r.sim.state()[ix::x], r.sim.state()[ix::y], r.sim.state()[ix::z]) - target)
          .norm(),
      1e-3);
}

TEST(MpcTracking, CircleAndHelixAreTrackedAfterAShortTransient) {
  // §5.3.2: "after a short time window ... it follows smoothly the reference". Notes §12:
  // under 5 cm after about 1.5 s, then about a millimetre or less.
  for (const char* name : {"mpc-circle", "mpc-helix"}) {
    PresetRun r(load(name));
    ASSERT_EQ(r.sim.status(), RunStatus::kFinished) << name;
    ASSERT_TRUE(r.summary.time_to_track_s) << name;
    EXPECT_LT(*r.summary.time_to_track_s, 3.0) << name;
    EXPECT_LT(*r.summary.rmse_pos_last_half, 2e-3) << name;
    double worst_after_5s = 0;
    for (const Sample& s : r.sim.log())
      if (s.t >= 5)
        worst_after_5s =
            std::max(worst_after_5s,
                     (Eigen::Vector3d(s.s[ix::x], s.s[ix::y], s.s[ix::z]) - s.pos_ref).norm());
    EXPECT_LT(worst_after_5s, 0.01) << name;
    // psi "remains close to reference value".
    for (const Sample& s : r.sim.log())
      EXPECT_LT(std::abs(s.s[ix::psi]), 1e-3);
  }
}

TEST(MpcTracking, AsPrintedReferenceVectorsLeaveALeadError) {
  // Notes §7: on the circle the literal (4.13)/(4.14) leaves a steady error of centimetres
  // (0.13 m at dt = 0.1 s); the default "zero" reading tracks to about a millimetre.
  Scenario sc = load("mpc-circle");
  sc.mpc.reference_mode = MpcReferenceMode::kAsPrinted;
  PresetRun printed(sc);
  ASSERT_EQ(printed.sim.status(), RunStatus::kFinished);
  EXPECT_GT(*printed.summary.rmse_pos_last_half, 0.02);
  EXPECT_LT(*printed.summary.rmse_pos_last_half, 0.3);
}

TEST(MpcSetpoint, WithoutTheTiltLimitThePublishedTuningDiverges) {
  // Notes §12: with no tilt limit the set point (9, 8, 10) diverges at every dt tried.
  Scenario sc = load("mpc-setpoint");
  sc.mpc.tilt_limit_rad = std::numeric_limits<double>::infinity();
  Simulation sim(sc);
  EXPECT_EQ(sim.run(), RunStatus::kDiverged);
  EXPECT_LT(sim.time(), sc.duration_s);
  EXPECT_FALSE(sim.reason().empty());
}

TEST(Determinism, SameScenarioTwiceGivesByteIdenticalCsv) {
  const Scenario sc = load("mpc-helix");
  Simulation a(sc), b(sc);
  a.run();
  b.run();
  EXPECT_EQ(samplesToCsv(a.log()), samplesToCsv(b.log()));
  // And reset() replays the same run.
  const std::string first = samplesToCsv(a.log());
  a.reset();
  a.run();
  EXPECT_EQ(samplesToCsv(a.log()), first);
}

TEST(LiveUpdate, ANewWeightTakesEffectAtTheNextTickAndNotBefore) {
  const Scenario sc = load("mpc-circle");
  Scenario changed = sc;
  changed.mpc.Q_xy[0] = 400;
  Simulation base(sc), live(sc);
  base.run();
  // 10 s = 10000 ticks of 1 ms; the MPC samples every 100 ticks, so tick 10000 is an MPC one.
  live.advance(10000);
  ASSERT_TRUE(live.scheduleUpdate(changed).empty());
  live.run();
  EXPECT_EQ(live.lastUpdateTick(), 10000);
  ASSERT_EQ(base.log().size(), live.log().size());
  for (std::size_t i = 0; i < base.log().size(); ++i) {
    const Sample &b = base.log()[i], &l = live.log()[i];
    if (b.t <= 10.0) {
      ASSERT_EQ(b.s, l.s) << "t = " << b.t;  // identical up to and including the switch
    }
  }
  // From the next sample on the runs differ.
  const std::size_t after = 10.0 / sc.log_interval_s + 1;
  EXPECT_NE(base.log()[after].s, live.log()[after].s);
  EXPECT_EQ(live.scenario().mpc.Q_xy[0], 400);
}

TEST(LiveUpdate, StructuralChangesAreRefusedWithAReason) {
  const Scenario sc = load("mpc-circle");
  Simulation sim(sc);
  Scenario bad = sc;
  bad.controller = ControllerType::kPid;
  const Issues issues = sim.scheduleUpdate(bad);
  ASSERT_FALSE(issues.empty());
  EXPECT_EQ(issues[0].field, "controller");
  Scenario invalid = sc;
  invalid.mpc.hc = 40;  // > hp
  ASSERT_FALSE(sim.scheduleUpdate(invalid).empty());
}

TEST(Divergence, ClosedLoopFlipIsReportedWithItsReason) {
  Scenario sc = load("pid-roll");
  sc.reference.setpoint.euler_rad[0] = 3.0;  // ask for nearly upside down
  Simulation sim(sc);
  EXPECT_EQ(sim.run(), RunStatus::kDiverged);
  EXPECT_NE(sim.reason().find("|phi|"), std::string::npos) << sim.reason();
  EXPECT_FALSE(sim.log().empty());
}

TEST(Divergence, TheDistanceBoundIsStrictAndCheckedAtEveryTick) {
  // The E-SSPC circle started on its reference: the distance from it grows from zero, and the
  // loop then closes it again. The rows are logged at every tick, so the distance of a row is the
  // one the check sees after the integration to it. A bound equal to the distance of a row does
  // not end the run there ("exceeds" is strict); the next row, farther away, does; a bound one
  // ulp below it ends the run at that row. (The check skips the square root well inside the
  // bound; this pins down that it still decides exactly as the root does.)
  Scenario sc = load("mpc-circle");
  sc.duration_s = 3;
  sc.log_interval_s = sc.sse_interval_s = sc.controllerPeriod();
  sc.initial_state.position_m = evaluateReference(sc.reference, 0.0).pos_m;
  Simulation free_run(sc);
  ASSERT_EQ(free_run.run(), RunStatus::kFinished);
  const std::vector<Sample>& rows = free_run.log();
  ASSERT_EQ(rows.size(), 3001u);
  std::vector<double> d;
  for (const Sample& r : rows)
    d.push_back((Eigen::Vector3d(r.s[ix::x], r.s[ix::y], r.s[ix::z]) - r.pos_ref).norm());
  const double peak = *std::max_element(d.begin(), d.end());
  ASSERT_GT(peak, 1e-3) << "the loop lags its reference";
  std::size_t j = 1;
  while (!(d[j] > 0.5 * peak && d[j + 1] > d[j]))
    ++j;  // the first row past half the peak on the way up
  ASSERT_LT(j + 1, rows.size());
  const auto endsAt = [&](double bound) {
    Scenario b = sc;
    b.divergence.max_distance_m = bound;
    Simulation sim(b);
    EXPECT_EQ(sim.run(), RunStatus::kDiverged) << bound;
    EXPECT_NE(sim.reason().find("distance from the reference"), std::string::npos) << sim.reason();
    return sim.time();
  };
  EXPECT_EQ(endsAt(d[j]), rows[j + 1].t);
  EXPECT_EQ(endsAt(std::nextafter(d[j], 0.0)), rows[j].t);
}

TEST(Presets, OpenLoopHoverSpeedsAreTheExactHoverSpeed) {
  // §5.1.2/§5.1.3 hold two rotors at Omega_H = sqrt(m g / 4 b); the presets once carried
  // 212.71829351558503, 1.2e-5 rad/s below it.
  const double WH = VehicleParams{}.hoverSpeed();
  EXPECT_EQ(load("openloop-roll").open_loop.omega_radps[0], WH);
  EXPECT_EQ(load("openloop-roll").open_loop.omega_radps[2], WH);
  EXPECT_EQ(load("openloop-pitch").open_loop.omega_radps[1], WH);
  EXPECT_EQ(load("openloop-pitch").open_loop.omega_radps[3], WH);
  EXPECT_EQ(OpenLoopSettings{}.omega_radps[0], WH);
}

namespace {
/// Keeps what a streamed run hands out, to compare it with the stored log.
struct Collect final : quadtrack::SampleSink {
  explicit Collect(const quadtrack::Scenario& sc) : metrics(sc) {}
  void logged(const quadtrack::Sample& s) override { rows.push_back(s); }
  void metric(const quadtrack::Sample& s) override { metrics.add(s); }
  std::vector<quadtrack::Sample> rows;
  quadtrack::MetricsAccumulator metrics;
};
}  // namespace

TEST(StreamedRun, GivesTheStoredRunsRowsAndMetricsBitForBit) {
  // A streamed run keeps nothing; its rows and its on-the-fly metrics must equal the stored
  // run's, byte for byte in the CSV and the summary, for every kind of run: PID, MPC, open loop,
  // a metric grid finer and coarser than the log grid, a diverging run, timed changes.
  using namespace quadtrack;
  std::vector<Scenario> cases;
  for (const char* name : {"pid-altitude", "mpc-circle", "mpc-setpoint", "openloop-yaw"})
    cases.push_back(*preset(name));
  cases.push_back(*preset("mpc-helix"));
  cases.back().sse_interval_s = 0.005;
  cases.back().log_interval_s = 0.02;
  cases.push_back(*preset("pid-roll"));
  cases.back().sse_interval_s = 0.05;
  cases.back().log_interval_s = 0.001;
  cases.push_back(*preset("mpc-setpoint"));
  cases.back().mpc.tilt_limit_rad = INFINITY;  // diverges (README)
  cases.push_back(applyOverrides(*preset("mpc-circle"), {"duration=12"}));
  cases.back().events.push_back({5, {{"vehicle.mass", "1.3"}}});
  for (const Scenario& sc : cases) {
    SCOPED_TRACE(sc.name);
    Simulation stored(sc);
    stored.run();
    Collect sink(sc);
    Simulation streamed(sc, &sink);
    while (streamed.status() == RunStatus::kRunning)
      streamed.advance(777);  // chunks that do not line up with any grid
    EXPECT_TRUE(streamed.log().empty());
    EXPECT_TRUE(streamed.metricSamples().empty());
    EXPECT_EQ(streamed.status(), stored.status());
    EXPECT_EQ(samplesToCsv(sink.rows), samplesToCsv(stored.log()));
    // Every number but the wall times of the controller's samples (timing, not results).
    auto untimed = [](Summary s) {
      s.sample_p50_us = s.sample_p99_us = s.sample_max_us = 0;
      s.qp_solve_p50_us = s.qp_solve_p99_us = s.qp_solve_max_us = 0;
      return s;
    };
    EXPECT_EQ(summaryToJson(untimed(summarize(streamed, sink.metrics, 0)), sc.name),
              summaryToJson(untimed(summarize(stored, 0)), sc.name));
  }
}
