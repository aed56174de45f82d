// The plant beyond the thesis (docs/model.md §13), tested from theory: the rotor lag against
// its closed form, the throttle climb with lagged rotors against the twice-integrated closed
// form, drag against the terminal velocity, a gust against an independent integration, the
// Dryden filters against their variance and autocorrelation, the sensors against their
// statistics and their delay, and every option off against the thesis's runs, bit for bit.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numeric>
#include <random>
#include <vector>

#include "quadtrack/controllers.h"
#include "quadtrack/environment.h"
#include "quadtrack/metrics.h"
#include "quadtrack/output.h"
#include "quadtrack/plant.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

using namespace quadtrack;

namespace {

/// openloop-throttle at exactly the hover speed: level, no drift (the base of the wind tests).
Scenario hoverOpenLoop(double duration) {
  Scenario s = *preset("openloop-throttle");
  s.duration_s = duration;
  s.open_loop.omega_radps.setConstant(s.vehicle.hoverSpeed());
  return s;
}

std::vector<Sample> runLog(const Scenario& s) {
  Simulation sim(s);
  EXPECT_EQ(sim.run(), RunStatus::kFinished) << sim.reason();
  return sim.log();
}

double column(const Sample& s, int i) {
  return s.s[i];
}

}  // namespace

TEST(MotorDynamics, AHeldCommandIsFollowedByTheFirstOrderLagInClosedForm) {
  // Open loop at 250 rad/s, the rotors starting from hover (212.7 rad/s) with tau = 50 ms:
  // W(t) = W_c + (W0 - W_c) exp(-t / tau). Tolerance: the integrator's rel_tol 1e-6 on ~250.
  Scenario s = *preset("openloop-throttle");
  s.duration_s = 1;
  const double tau = 0.05, Wc = 250, W0 = s.vehicle.hoverSpeed();
  s.vehicle.motor_time_constant_s = tau;
  s.initial_state.omega_radps.setConstant(W0);
  const std::vector<Sample> log = runLog(s);
  ASSERT_EQ(log.size(), 101u);
  double worst = 0;
  for (const Sample& smp : log) {
    const double expect = Wc + (W0 - Wc) * std::exp(-smp.t / tau);
    for (int i = 0; i < 4; ++i)
      worst = std::max(worst, std::abs(smp.omega[i] - expect));
    EXPECT_EQ(smp.omega_cmd, Vec4::Constant(Wc));
  }
  EXPECT_LT(worst, 1e-4) << "rad/s";
  EXPECT_GT(std::abs(log[5].omega[0] - Wc), 10) << "the lag is visible at 50 ms";
}

TEST(MotorDynamics, TheThrottleClimbWithLaggedRotorsMatchesTheClosedForm) {
  // z'' = 4 b W(t)^2 / m - g with W(t) = Wc + D exp(-t/tau), D = W0 - Wc, integrated twice:
  // z(t) = (4b/m) [Wc^2 t^2/2 + 2 Wc D tau (t - tau (1 - e^(-t/tau)))
  //                + D^2 tau/2 (t - tau/2 (1 - e^(-2t/tau)))] - g t^2 / 2.
  Scenario s = *preset("openloop-throttle");
  s.duration_s = 2;
  const double tau = 0.1, Wc = 250, W0 = 200;
  s.vehicle.motor_time_constant_s = tau;
  s.initial_state.omega_radps.setConstant(W0);
  const VehicleParams& v = s.vehicle;
  const double k = 4 * v.thrust_coeff / v.mass_kg, D = W0 - Wc;
  double worst = 0;
  for (const Sample& smp : runLog(s)) {
    const double t = smp.t;
    const double z =
        k * (Wc * Wc * t * t / 2 + 2 * Wc * D * tau * (t - tau * (1 - std::exp(-t / tau))) +
             D * D * tau / 2 * (t - tau / 2 * (1 - std::exp(-2 * t / tau)))) -
        v.gravity_mps2 * t * t / 2;
    worst = std::max(worst, std::abs(column(smp, ix::z) - z));
    EXPECT_NEAR(smp.s[ix::x], 0, 1e-12);
    EXPECT_NEAR(smp.s[ix::phi], 0, 1e-12);
  }
  EXPECT_LT(worst, 1e-6) << "m";
}

TEST(MotorDynamics, TheAccelerationLimitMakesALinearRamp) {
  // tau = 5 ms asks for (250 - 200) / 0.005 = 1e4 rad/s^2; the limit 500 rad/s^2 holds the
  // ramp W = 200 + 500 t until the lag asks for less ((Wc - W)/tau < 500, i.e. W > 247.5).
  Scenario s = *preset("openloop-throttle");
  s.duration_s = 0.2;
  s.vehicle.motor_time_constant_s = 0.005;
  s.vehicle.rotor_accel_limit_radps2 = 500;
  s.initial_state.omega_radps.setConstant(200);
  for (const Sample& smp : runLog(s))
    if (smp.t <= 0.09) {
      EXPECT_NEAR(smp.omega[2], 200 + 500 * smp.t, 1e-6) << smp.t;
    }
}

TEST(MotorDynamics, AnAccelerationLimitWithoutALagIsRefusedByName) {
  Scenario s = *preset("openloop-throttle");
  s.vehicle.rotor_accel_limit_radps2 = 500;
  const Issues issues = s.validate();
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_EQ(issues[0].field, "vehicle.rotor_accel_limit");
  EXPECT_NE(issues[0].message().find("motor time constant"), std::string::npos);
}

TEST(Drag, AConstantWindCarriesTheVehicleToItsTerminalVelocity) {
  // Level hover with a 2 m/s wind along x and drag D_x = 0.5 N s/m: m v' = -D (v - v_w), so
  // v(t) = v_w (1 - exp(-D t / m)): terminal velocity v_w, time constant m / D = 2 s.
  Scenario s = hoverOpenLoop(10);
  s.vehicle.drag_Nspm = {0.5, 0.5, 0.25};
  s.environment.wind_constant_mps = {2, 0, 0};
  const std::vector<Sample> log = runLog(s);
  double worst = 0;
  for (const Sample& smp : log) {
    worst = std::max(worst, std::abs(smp.s[ix::vx] - 2 * (1 - std::exp(-0.5 * smp.t))));
    EXPECT_EQ(smp.wind, Eigen::Vector3d(2, 0, 0));
    EXPECT_NEAR(smp.s[ix::vy], 0, 1e-12);
  }
  EXPECT_LT(worst, 1e-6) << "m/s";
  EXPECT_NEAR(log.back().s[ix::vx], 2 * (1 - std::exp(-5.0)), 1e-6);
}

TEST(Drag, AOneMinusCosineGustMatchesAnIndependentIntegration) {
  // v' = -(D/m) (v - g(t)), g = A/2 (1 - cos(2 pi (t - t0)/d)) on [t0, t0 + d]: the reference
  // solution is a fine RK4 of this scalar equation (h = 1e-4 s, error ~1e-14).
  Scenario s = hoverOpenLoop(6);
  s.vehicle.drag_Nspm = {0.8, 0.8, 0.8};
  s.environment.gusts.push_back({1.0, 2.0, {0, 3, 0}});
  const std::vector<Sample> log = runLog(s);
  auto g = [](double t) {
    return (t < 1 || t > 3) ? 0.0 : 1.5 * (1 - std::cos(2 * M_PI * (t - 1) / 2));
  };
  auto f = [&](double t, double v) { return -0.8 * (v - g(t)); };
  double v = 0, t = 0, worst = 0;
  const double h = 1e-4;
  for (const Sample& smp : log) {
    while (t < smp.t - 1e-12) {
      const double k1 = f(t, v), k2 = f(t + h / 2, v + h / 2 * k1),
                   k3 = f(t + h / 2, v + h / 2 * k2), k4 = f(t + h, v + h * k3);
      v += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
      t += h;
    }
    worst = std::max(worst, std::abs(smp.s[ix::vy] - v));
    EXPECT_NEAR(smp.wind.y(), g(smp.t), 1e-12);
  }
  EXPECT_LT(worst, 1e-5) << "m/s (the gust peaks at 3 m/s)";
  EXPECT_GT(std::abs(log[300].s[ix::vy]), 0.5) << "the gust moved the vehicle";
}

TEST(Drag, GustsOutsideTheirWindowAreZeroWithTheSumsBits) {
  // gustsAt answers zero without its loop before the first gust and after the last: at every
  // edge (and next to it, and at 1e5 seeded times) the bits of the sum over every gust, each
  // "1 - cos" taken on tau = t - start in [0, duration] as docs/model.md §13.2 defines it.
  EnvironmentSettings env;
  env.gusts = {{10, 2, {0, 1.5, 0}}, {0.1, 0.3, {1, 0, -0.5}}, {1e5, 1e-3, {2, 2, 2}}};
  const WindField wind(env);
  auto definition = [&](double t) {
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    for (const WindGust& g : env.gusts) {
      const double tau = t - g.start_s;
      if (tau < 0 || tau > g.duration_s) continue;
      v += 0.5 * (1 - std::cos(2 * M_PI * tau / g.duration_s)) * g.amplitude_mps;
    }
    return v;
  };
  std::vector<double> times = {-1, 0, 0.1, 0.4, 5, 12, 1e5, 1e5 + 1e-3, 2e5};
  for (const WindGust& g : env.gusts)
    for (const double edge : {g.start_s, g.start_s + g.duration_s})
      for (const double t : {std::nextafter(edge, -1e300), edge, std::nextafter(edge, 1e300)})
        times.push_back(t);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 13);
  for (int i = 0; i < 100000; ++i)
    times.push_back(u(rng));
  int inside = 0;
  for (const double t : times) {
    const Eigen::Vector3d got = wind.gustsAt(t), want = definition(t);
    ASSERT_EQ(std::memcmp(got.data(), want.data(), sizeof(double) * 3), 0) << "t = " << t;
    inside += want != Eigen::Vector3d::Zero();
  }
  EXPECT_GT(inside, 15000);  // 2.3 s of the 14 s drawn, and the edges
  // A NaN time is no time before or after the gusts: it reaches the sum (and poisons it).
  EXPECT_TRUE(std::isnan(wind.gustsAt(std::nan("")).x()));
  EXPECT_EQ(WindField(EnvironmentSettings{}).gustsAt(3), Eigen::Vector3d::Zero());
}

TEST(Dryden, TheFiltersHaveTheSpecifiedStationaryVariance) {
  // The continuous Lyapunov solution of each shaping filter: C P C^T = sigma^2 exactly (the
  // MIL-HDBK-1797 normalisation with a unit one-sided input spectrum), to rounding.
  TurbulenceSettings ts;
  ts.model = TurbulenceModel::kDryden;
  ts.wind_speed_20ft_mps = 15.4;
  ts.altitude_m = 50;
  ts.airspeed_mps = 8;
  const DrydenModel m(ts, Eigen::Vector3d::Zero());
  EXPECT_NEAR(m.sigma_w, 1.54, 1e-12);
  EXPECT_NEAR(m.u.stationaryVariance(), m.sigma_u * m.sigma_u, 1e-9 * m.sigma_u * m.sigma_u);
  EXPECT_NEAR(m.v.stationaryVariance(), m.sigma_v * m.sigma_v, 1e-9 * m.sigma_v * m.sigma_v);
  EXPECT_NEAR(m.w.stationaryVariance(), m.sigma_w * m.sigma_w, 1e-9 * m.sigma_w * m.sigma_w);
  // Low-altitude scale lengths (h = 164 ft): L_u = h / (0.177 + 0.000823 h)^1.2, 2 L_w = h.
  const double h_ft = 50 / 0.3048;
  EXPECT_NEAR(m.L_u, h_ft / std::pow(0.177 + 0.000823 * h_ft, 1.2) * 0.3048, 1e-9);
  EXPECT_NEAR(m.L_w, 25, 1e-12);
  EXPECT_NEAR(m.sigma_u / m.sigma_w, 1 / std::pow(0.177 + 0.000823 * h_ft, 0.4), 1e-12);
}

TEST(Dryden, ALongSeededRunHasTheVarianceAndTheCorrelationTimeOfTheSpectrum) {
  // 1e6 samples at 50 ms (5e4 s, ~1.5e4 correlation times of u): the sample variance is within
  // 10 % of sigma^2 (its statistical spread here is ~1.2 %), and the autocorrelation follows
  // R_u(tau) = sigma_u^2 exp(-V tau / L_u) and R_w(tau) = sigma_w^2 e^(-tau/T) (1 - tau/(2T)),
  // T = 2 L_w / V (which crosses zero at tau = 2T), within 0.05 of R(0).
  EnvironmentSettings env;
  env.turbulence.model = TurbulenceModel::kDryden;
  env.turbulence.altitude_m = 10;
  env.turbulence.airspeed_mps = 20;
  env.turbulence.sample_time_s = 0.05;
  env.turbulence.seed = 7;
  const WindField wind(env);
  const DrydenModel& m = *wind.dryden();
  TurbulenceState st;
  wind.start(st);
  const int n = 1000000;
  std::vector<double> u(n), w(n);
  for (int k = 0; k < n; ++k) {
    u[k] = st.wind_W.x();
    w[k] = st.wind_W.z();
    wind.advance(st);
  }
  auto autocorrelation = [&](const std::vector<double>& x, int lag) {
    const double mean = std::accumulate(x.begin(), x.end(), 0.0) / n;
    double c = 0;
    for (int k = 0; k + lag < n; ++k)
      c += (x[k] - mean) * (x[k + lag] - mean);
    return c / (n - lag);
  };
  const double var_u = autocorrelation(u, 0), var_w = autocorrelation(w, 0);
  EXPECT_NEAR(var_u / (m.sigma_u * m.sigma_u), 1, 0.1);
  EXPECT_NEAR(var_w / (m.sigma_w * m.sigma_w), 1, 0.1);
  const double Tu = m.L_u / m.V, Tw = 2 * m.L_w / m.V;
  const int lag_u = static_cast<int>(std::lround(Tu / 0.05)),
            lag_w = static_cast<int>(std::lround(Tw / 0.05));
  EXPECT_NEAR(autocorrelation(u, lag_u) / var_u, std::exp(-1.0), 0.05) << "lag " << lag_u;
  EXPECT_NEAR(autocorrelation(w, lag_w) / var_w, std::exp(-1.0) / 2, 0.05) << "lag " << lag_w;
  EXPECT_NEAR(autocorrelation(w, 2 * lag_w) / var_w, 0, 0.05) << "the zero crossing at 2T";
}

TEST(Dryden, TheSameSeedGivesTheSameWindAndTheWindIsLogged) {
  Scenario s = hoverOpenLoop(3);
  s.vehicle.drag_Nspm = {0.3, 0.3, 0.3};
  s.environment.turbulence.model = TurbulenceModel::kDryden;
  s.environment.turbulence.seed = 11;
  const std::string a = samplesToCsv(runLog(s), CsvColumns::forRun(s));
  EXPECT_EQ(a, samplesToCsv(runLog(s), CsvColumns::forRun(s))) << "deterministic";
  s.environment.turbulence.seed = 12;
  EXPECT_NE(a, samplesToCsv(runLog(s), CsvColumns::forRun(s)));
  EXPECT_NE(a.find(",U4,wind_x,wind_y,wind_z\n"), std::string::npos);
  // Held between samples: at 0.01 s sampling and logging every row carries a new value.
  const std::vector<Sample> log = runLog(s);
  EXPECT_NE(log[10].wind, log[11].wind);
  EXPECT_GT(std::abs(log.back().s[ix::x]), 1e-4) << "the turbulence moves the vehicle";
}

TEST(Sensors, NoiseHasItsStandardDeviationPerGroupAndGroupsAreIndependent) {
  Scenario s = *preset("mpc-setpoint");
  s.duration_s = 10;
  s.sensors.noise_position_m = 0.01;
  s.sensors.noise_rates_radps = 0.02;
  const std::vector<Sample> a = runLog(s);
  double sum = 0, sum2 = 0;
  for (const Sample& smp : a) {
    const double e = smp.meas[ix::x] - smp.s[ix::x];
    sum += e;
    sum2 += e * e;
    EXPECT_EQ(smp.meas[ix::vx], smp.s[ix::vx]) << "no velocity noise";
  }
  const double n = static_cast<double>(a.size());
  EXPECT_NEAR(sum / n, 0, 4 * 0.01 / std::sqrt(n));                     // 4 standard errors
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.01, 0.01 * 4 / std::sqrt(2 * n));  // ~6 %
  // More rate noise: the position noise drawn at every tick is the same (its own stream).
  s.sensors.noise_rates_radps = 0.05;
  const std::vector<Sample> b = runLog(s);
  EXPECT_EQ(a[0].meas[ix::y] - a[0].s[ix::y], b[0].meas[ix::y] - b[0].s[ix::y]);
}

TEST(Sensors, NoiseDrawnABlockAheadIsTheStreamsOwnSequence) {
  // The sensors take their normal draws a block at a time (NormalBlock): the values must be
  // those of the stream's normal() called one by one, across many blocks, and a copy taken in
  // the middle of a block (a run's state copied) must go on with the same values.
  for (const std::uint64_t stream : {0ULL, 3ULL, 0x73656e73ULL}) {
    NormalBlock block(Rng(7, stream));
    Rng one_by_one(7, stream);
    for (int i = 0; i < 1000; ++i)
      ASSERT_EQ(block.next(), one_by_one.normal()) << "stream " << stream << ", draw " << i;
    NormalBlock copy = block;
    for (int i = 0; i < 20; ++i)
      ASSERT_EQ(block.next(), one_by_one.normal());
    Rng again(7, stream);
    for (int i = 0; i < 1000; ++i)
      again.normal();
    for (int i = 0; i < 20; ++i)
      ASSERT_EQ(copy.next(), again.normal()) << "the copy, draw " << 1000 + i;
  }
  // Rng::normalPairs itself: with a spare pending (it comes first), in the largest batch and
  // beyond it (one by one), then on from where it stopped.
  Rng a(9, 1), b(9, 1);
  for (const int pairs : {1, 5, Rng::kMaxPairs, Rng::kMaxPairs + 3}) {
    EXPECT_EQ(a.normal(), b.normal());  // an odd draw: a spare is pending in both
    std::vector<double> out(static_cast<std::size_t>(2 * pairs));
    a.normalPairs(out.data(), pairs);
    for (int i = 0; i < 2 * pairs; ++i)
      ASSERT_EQ(out[static_cast<std::size_t>(i)], b.normal()) << pairs << " pairs, value " << i;
    b.normal();  // the spare again: now none is pending in either
    a.normal();
    a.normalPairs(out.data(), pairs);
    for (int i = 0; i < 2 * pairs; ++i)
      ASSERT_EQ(out[static_cast<std::size_t>(i)], b.normal()) << pairs << " pairs, value " << i;
  }
}

TEST(Sensors, ADelayShowsTheControllersTheStateOfDelayAgo) {
  Scenario s = *preset("mpc-setpoint");
  s.duration_s = 3;
  s.sensors.delay_s = 0.02;  // 20 attitude periods, two log rows
  const std::vector<Sample> log = runLog(s);
  for (std::size_t i = 0; i < log.size(); ++i) {
    const State expect = i >= 2 ? log[i - 2].s : log[0].s;
    EXPECT_EQ(log[i].meas, expect) << "t = " << log[i].t;
  }
  s.sensors.delay_s = 0.0105;
  const Issues issues = s.validate();
  ASSERT_FALSE(issues.empty());
  EXPECT_EQ(issues[0].field, "sensors.delay");
}

TEST(PlantMismatch, TheControllersKeepTheVehicleWhileThePlantIsHeavier) {
  // A 20 % heavier plant under the nominal E-SSPC: it hovers below the set point (no
  // disturbance model), and an override equal to the vehicle is the ideal run, bit for bit.
  Scenario s = *preset("mpc-setpoint");
  s.duration_s = 30;
  const std::string ideal = samplesToCsv(runLog(s));
  s.plant.mass_kg = s.vehicle.mass_kg;
  EXPECT_FALSE(s.hasPlantMismatch());
  EXPECT_EQ(samplesToCsv(runLog(s)), ideal);
  s.plant.mass_kg = 1.2;
  EXPECT_EQ(s.plantVehicle().mass_kg, 1.2);
  EXPECT_EQ(s.vehicle.mass_kg, 1.0);
  const std::vector<Sample> log = runLog(s);
  const double z_ref = s.reference.setpoint.position_m.z();
  EXPECT_LT(log.back().s[ix::z], z_ref - 0.05) << "a steady offset from the unmodelled mass";
  EXPECT_NEAR(log.back().s[ix::vz], 0, 1e-3) << "but it settles";
}

TEST(EveryOptionOff, ScenarioFilesWithTheNewFieldsAtTheirDefaultsRunTheThesisBitForBit) {
  // Each preset written out (with every new field at its default) and read back runs byte for
  // byte as the preset itself, and its CSV has the thesis's 27 columns only.
  for (const char* name : {"openloop-roll", "pid-combined", "mpc-circle"}) {
    Scenario s = *preset(name);
    s.duration_s = std::min(s.duration_s, 5.0);
    const Scenario back = scenarioFromJson(scenarioToJson(s));
    EXPECT_TRUE(back.idealPlant());
    EXPECT_EQ(CsvColumns::forRun(back), CsvColumns{});
    EXPECT_EQ(samplesToCsv(runLog(back), CsvColumns::forRun(back)), samplesToCsv(runLog(s)))
        << name;
  }
}

TEST(ScenarioFiles, TheNewFieldsRoundTripAndBadOnesAreNamed) {
  Scenario s = *preset("mpc-circle");
  s.vehicle.motor_time_constant_s = 0.03;
  s.vehicle.drag_Nspm = {0.1, 0.1, 0.2};
  s.environment.wind_constant_mps = {1, -0.5, 0};
  s.environment.gusts.push_back({5, 2, {0, 2, 0}});
  s.environment.turbulence.model = TurbulenceModel::kDryden;
  s.sensors.noise_angles_rad = 0.001;
  s.sensors.delay_s = 0.005;
  s.plant.Ixx_kgm2 = 0.0104;
  s.initial_state.omega_radps.setConstant(210);
  const std::string json = scenarioToJson(s);
  const Scenario back = scenarioFromJson(json);
  EXPECT_EQ(scenarioToJson(back), json);
  EXPECT_EQ(back.environment.gusts, s.environment.gusts);
  EXPECT_EQ(back.plantVehicle().Ixx_kgm2, 0.0104);
  EXPECT_TRUE(std::isnan(back.plant.mass_kg));
  const CsvColumns c = CsvColumns::forRun(back);
  EXPECT_TRUE(c.wind && c.rotor_commands && c.measured);
  EXPECT_EQ(c.count(), 27 + 3 + 4 + 12);

  auto refusal = [](const std::string& text) {
    try {
      (void)scenarioFromJson(text);
    } catch (const InputError& e) {
      return e.issues().front().field + ": " + e.issues().front().message();
    }
    return std::string("accepted");
  };
  EXPECT_NE(refusal(R"({"controller": "mpc", "duration": 5, "environment": {"gusts": [{"start": 1,
      "duration": -2, "amplitude": [0, 1, 0]}]}})")
                .find("environment.gusts[0].duration"),
            std::string::npos);
  EXPECT_NE(refusal(R"({"controller": "mpc", "duration": 5, "environment": {"gusts": [{"start": 1,
      "duration": 2}]}})")
                .find("environment.gusts[0].amplitude: missing"),
            std::string::npos);
  EXPECT_NE(refusal(R"({"controller": "mpc", "duration": 5, "environment": {"gust": []}})")
                .find("did you mean \"gusts\""),
            std::string::npos);
  EXPECT_NE(refusal(R"({"controller": "mpc", "duration": 5, "plant": {"mass": "heavy"}})")
                .find("plant.mass"),
            std::string::npos);
  EXPECT_NE(refusal(R"({"controller": "mpc", "duration": 5, "environment": {"turbulence":
      {"model": "dryden", "sample_time": 0.0015}}})")
                .find("environment.turbulence.sample_time"),
            std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Offset-free E-SSPC (docs/model.md §13.5).

TEST(DisturbanceObserver, TheEstimateErrorShrinksByThePoleAtEverySample) {
  // The z subsystem's own discrete model with a constant input disturbance d = -1.5 N:
  // v(k+1) = v(k) + beta (U1 - U1r + d), z(k+1) = z(k) + dt v(k). The observer's estimation
  // error is then exactly p^(k-1) (0 - d) after sample k (the first sample has nothing to
  // compare with), to rounding.
  Scenario sc = *preset("mpc-setpoint");
  sc.mpc.disturbance_model = DisturbanceModel::kInputStep;
  sc.mpc.observer_pole = 0.7;
  MpcController ctl;
  ctl.configure(sc.mpc, sc.attitude, sc.vehicle);
  MpcMemory mem;
  ControlCounters counters;
  const double d = -1.5, dt = sc.mpc.dt_s, m = sc.vehicle.mass_kg, g = sc.vehicle.gravity_mps2;
  State s = State::Zero();
  s[ix::x] = sc.reference.setpoint.position_m.x();  // x-y at the target: no x-y moves
  s[ix::y] = sc.reference.setpoint.position_m.y();
  s[ix::z] = 2;
  for (int k = 1; k <= 30; ++k) {
    ctl.mpcSample(s, (k - 1) * dt, sc.reference, mem, counters);
    const double expect = std::pow(0.7, k - 1) * (0 - d);
    EXPECT_NEAR(mem.held.d_z - d, expect, 1e-12) << "sample " << k;
    const double U1r = m * g;  // level, constant set point
    const double v = s[ix::vz];
    s[ix::vz] = v + dt / m * (mem.held.U1 - U1r + d);
    s[ix::z] += dt * v;
  }
  EXPECT_EQ(mem.held.d_xy, Eigen::Vector2d::Zero());
}

TEST(DisturbanceObserver, AHeavierPlantLeavesNoOffsetWithTheObserverAndOneWithout) {
  // The set point with a 20 % heavier simulated vehicle: without the disturbance model the
  // nominal E-SSPC hovers below the target (the steady error is the weighted balance of the
  // missing thrust); with it the error vanishes and the estimate is the thrust deficit
  // d = U1 (m / m_plant - 1) = -g (m_plant - m) = -1.962 N at hover.
  Scenario s = *preset("mpc-setpoint");
  s.duration_s = 30;
  s.plant.mass_kg = 1.2;
  const double z_ref = s.reference.setpoint.position_m.z();
  Simulation without(s);
  ASSERT_EQ(without.run(), RunStatus::kFinished);
  const double offset = z_ref - without.log().back().s[ix::z];
  EXPECT_GT(offset, 0.05) << "m below the target";
  s.mpc.disturbance_model = DisturbanceModel::kInputStep;
  Simulation with(s);
  ASSERT_EQ(with.run(), RunStatus::kFinished) << with.reason();
  const Sample& end = with.log().back();
  EXPECT_NEAR(end.s[ix::z], z_ref, 1e-3);
  EXPECT_NEAR((end.pos_ref - Eigen::Vector3d(end.s[ix::x], end.s[ix::y], end.s[ix::z])).norm(), 0,
              2e-3);
  EXPECT_NEAR(with.context().mpc.held.d_z, -9.81 * 0.2, 0.02 * 9.81 * 0.2);
  // The summary's steady-state error (mean over the last 10 %) says the same.
  auto steadyZ = [](const Simulation& sim) {
    for (const AxisMetrics& a : summarize(sim, 0).axes)
      if (a.axis == "z") return a.steady_state_error.value_or(NAN);
    return double(NAN);
  };
  EXPECT_NEAR(steadyZ(without), -offset, 0.01);
  EXPECT_NEAR(steadyZ(with), 0, 1e-3);
  std::printf("steady z error: %.4f m without the observer, %.2e m with it\n", offset,
              z_ref - end.s[ix::z]);
}

TEST(DisturbanceObserver, AConstantWindIsRejectedToo) {
  // A 2 m/s wind along x with 0.4 N s/m of drag pushes with 0.8 N at rest: the nominal E-SSPC
  // hovers downwind of the set point; with the observer it holds it.
  Scenario s = *preset("mpc-setpoint");
  s.duration_s = 30;
  s.vehicle.drag_Nspm = {0.4, 0.4, 0.4};
  s.environment.wind_constant_mps = {2, 0, 0};
  Simulation without(s);
  ASSERT_EQ(without.run(), RunStatus::kFinished);
  const double target_x = s.reference.setpoint.position_m.x();
  EXPECT_GT(without.log().back().s[ix::x] - target_x, 0.05) << "downwind";
  s.mpc.disturbance_model = DisturbanceModel::kInputStep;
  Simulation with(s);
  ASSERT_EQ(with.run(), RunStatus::kFinished) << with.reason();
  EXPECT_NEAR(with.log().back().s[ix::x], target_x, 2e-3);
}

// ---------------------------------------------------------------------------------------------
// Constrained E-SSPC (docs/model.md §13.6).

namespace {
/// The held reference angles and U1 at every MPC sample (the log holds them at every row; a
/// row at an MPC instant shows that sample's output).
std::vector<Sample> mpcRows(const Scenario& s, Simulation& sim) {
  EXPECT_EQ(sim.run(), RunStatus::kFinished) << sim.reason();
  std::vector<Sample> out;
  const long every = std::lround(s.mpc.dt_s / s.log_interval_s);
  for (std::size_t i = 0; i < sim.log().size(); i += static_cast<std::size_t>(every))
    out.push_back(sim.log()[i]);
  return out;
}
}  // namespace

TEST(ConstrainedMpc, WithNoActiveConstraintTheQpIsTheClosedForm) {
  // No bound that binds (no tilt bound, no thrust bound) on the circle: the QP's moves equal
  // the closed form's to rounding, so the two runs agree to 1e-9 m over 40 s.
  Scenario s = *preset("mpc-circle");
  s.duration_s = 10;
  Simulation closed(s);
  ASSERT_EQ(closed.run(), RunStatus::kFinished);
  s.mpc.constraints.enabled = true;
  s.mpc.constraints.tilt_rad = std::numeric_limits<double>::infinity();
  s.mpc.constraints.thrust = ThrustBound::kNone;
  Simulation qp(s);
  ASSERT_EQ(qp.run(), RunStatus::kFinished);
  double worst = 0;
  for (std::size_t i = 0; i < closed.log().size(); ++i)
    for (int k : {ix::x, ix::y, ix::z})
      worst = std::max(worst, std::abs(closed.log()[i].s[k] - qp.log()[i].s[k]));
  EXPECT_LT(worst, 1e-9);
  EXPECT_EQ(qp.counters().qp_solves, 2 * qp.counters().mpc_steps);
  EXPECT_EQ(qp.counters().qp_solved, qp.counters().qp_solves);
  EXPECT_EQ(qp.counters().constraint_active_samples, 0);
}

TEST(ConstrainedMpc, TheTiltBoundHoldsInsideTheOptimisationOnTheSetPoint) {
  // mpc-setpoint without the post-hoc clip (tilt_limit none, with which the printed law
  // diverges, docs/model.md §12) and the 0.3 rad bound as a constraint: it arrives, with
  // |phi_r|, |theta_r| <= 0.3 rad at every sample and less than 1 % overshoot.
  Scenario s = *preset("mpc-setpoint");
  s.mpc.tilt_limit_rad = std::numeric_limits<double>::infinity();
  s.mpc.constraints.enabled = true;
  s.mpc.constraints.tilt_rad = 0.3;
  Simulation sim(s);
  const std::vector<Sample> rows = mpcRows(s, sim);
  double worst = 0;
  for (const Sample& r : rows)
    worst = std::max({worst, std::abs(r.euler_ref[0]), std::abs(r.euler_ref[1])});
  EXPECT_LE(worst, 0.3 + 1e-9);
  EXPECT_GT(worst, 0.29) << "the bound is reached";
  EXPECT_EQ(sim.counters().tilt_limited, 0) << "nothing left for the clip";
  EXPECT_GT(sim.counters().constraint_active_samples, 0);
  EXPECT_EQ(sim.counters().qp_solved, sim.counters().qp_solves);
  const Summary sum = summarize(sim, 0);
  for (const AxisMetrics& a : sum.axes) {
    ASSERT_TRUE(a.overshoot_pct.has_value()) << a.axis;
    EXPECT_LT(*a.overshoot_pct, 1.0) << a.axis;
  }
  std::printf("tilt bound active in %ld of %ld samples, at most %ld QP iterations\n",
              sim.counters().constraint_active_samples, sim.counters().mpc_steps,
              sim.counters().qp_iterations_max);
}

TEST(ConstrainedMpc, ThrustAndMoveRateBoundsHold) {
  // Rotors limited to 300 rad/s (U1 <= 4 b 300^2 = 19.5 N) and U1 changing by at most 1 N per
  // sample: the held U1 obeys both at every sample (the climb to 10 m asks for more).
  Scenario s = *preset("mpc-setpoint");
  s.vehicle.omega_max_radps = 300;
  s.mpc.constraints.enabled = true;
  s.mpc.constraints.move_rate = {1.0, 0.2};
  Simulation sim(s);
  // The MPC's own U1, sample by sample (the logged U is after the rotors' clamp).
  const long per_sample = std::lround(s.mpc.dt_s / s.attitude.period_s);
  std::vector<double> u1;
  while (sim.advance(per_sample) == RunStatus::kRunning)
    u1.push_back(sim.context().mpc.held.U1);
  ASSERT_EQ(sim.status(), RunStatus::kFinished) << sim.reason();
  const double t_max = 4 * s.vehicle.thrust_coeff * 300 * 300;
  double worst_rate = 0, peak = 0;
  for (std::size_t i = 0; i < u1.size(); ++i) {
    peak = std::max(peak, u1[i]);
    if (i > 0) worst_rate = std::max(worst_rate, std::abs(u1[i] - u1[i - 1]));
  }
  EXPECT_LE(peak, t_max + 1e-9);
  EXPECT_GT(peak, t_max - 0.5) << "the climb reaches the bound";
  EXPECT_LE(worst_rate, 1.0 + 1e-9);
  EXPECT_GT(worst_rate, 0.9) << "and the rate bound";
  EXPECT_GT(sim.counters().constraint_active_samples, 0);
}

TEST(ConstrainedMpc, TheBoxSolverEqualsTheDualMethod) {
  // Tilt and thrust bounds only take the warm-started box solver (qp.h); a move-rate bound so
  // wide that it never binds takes the dual method on the same problem. The two flights agree
  // to 1e-9 m over the set point's 20 s (both solve the same strictly convex QPs to rounding).
  Scenario s = *preset("mpc-setpoint");
  s.mpc.tilt_limit_rad = std::numeric_limits<double>::infinity();
  s.mpc.constraints.enabled = true;
  s.vehicle.omega_max_radps = 300;
  Simulation box(s);
  ASSERT_EQ(box.run(), RunStatus::kFinished) << box.reason();
  s.mpc.constraints.move_rate = {1e6, 1e6};
  Simulation dual(s);
  ASSERT_EQ(dual.run(), RunStatus::kFinished) << dual.reason();
  double worst = 0;
  for (std::size_t i = 0; i < box.log().size(); ++i)
    for (int k : {ix::x, ix::y, ix::z})
      worst = std::max(worst, std::abs(box.log()[i].s[k] - dual.log()[i].s[k]));
  EXPECT_LT(worst, 1e-9);
  EXPECT_GT(box.counters().constraint_active_samples, 0) << "the bounds bind";
  EXPECT_EQ(box.counters().qp_solved, box.counters().qp_solves);
  EXPECT_EQ(box.qpSolveTimes().count(), box.counters().qp_solves) << "every solve is timed";
  const Summary sum = summarize(box, 0);
  EXPECT_GT(sum.qp_solve_p99_us, 0);
  EXPECT_LE(sum.qp_solve_p50_us, sum.qp_solve_p99_us);
  EXPECT_LE(sum.qp_solve_p99_us, sum.qp_solve_max_us * (1 + 1e-9));
}

TEST(ConstrainedMpc, AnInfeasibleMoveRateIsSoftenedNotIgnored) {
  // Climbing with U1 changing by at most 0.5 N per sample, U1 is 16.4 N at t = 0.2 s; then the
  // rotors' limit drops from 300 to 250 rad/s (U1 <= 4 b 250^2 = 13.6 N) at t = 0.3 s: no move
  // meets both bounds, so the QP is solved again without the move rate (the physical bound
  // wins), counted as "softened", and U1 is inside the new box from that sample on.
  Scenario s = *preset("mpc-setpoint");
  s.duration_s = 5;
  s.vehicle.omega_max_radps = 300;
  s.mpc.constraints.enabled = true;
  s.mpc.constraints.move_rate = {0.5, 0.2};
  s.events.push_back({0.3, {{"vehicle.omega_max", "250"}}});
  Simulation sim(s);
  const long per_sample = std::lround(s.mpc.dt_s / s.attitude.period_s);
  const double t_max = 4 * s.vehicle.thrust_coeff * 250 * 250;
  std::vector<std::pair<double, double>> u1;  // (t of the sample, U1)
  sim.advance(1);
  u1.emplace_back(0.0, sim.context().mpc.held.U1);
  while (sim.advance(per_sample) == RunStatus::kRunning)
    u1.emplace_back(sim.time() - s.attitude.period_s, sim.context().mpc.held.U1);
  ASSERT_EQ(sim.status(), RunStatus::kFinished) << sim.reason();
  EXPECT_GE(sim.counters().qp_softened, 1);
  EXPECT_EQ(sim.counters().qp_infeasible, 0);
  int jumps = 0;
  for (std::size_t i = 0; i < u1.size(); ++i) {
    if (u1[i].first > 0.3 - 1e-9) {
      EXPECT_LE(u1[i].second, t_max + 1e-9) << "t " << u1[i].first;
    }
    if (i > 0 && std::abs(u1[i].second - u1[i - 1].second) > 0.5 + 1e-9) ++jumps;
  }
  EXPECT_EQ(jumps, 1) << "the move rate gives way once, at the event";
}

TEST(ConstrainedMpc, ASoftFloorKeepsThePredictedHeightUp) {
  // Down from 3 m to a set point at 0.5 m with a floor at 1.5 m: the vehicle stops near the
  // floor (a soft constraint: within a few centimetres) instead of reaching 0.5 m.
  Scenario s = *preset("mpc-setpoint");
  s.duration_s = 15;
  s.initial_state.position_m = {0, 0, 3};
  s.reference.setpoint.position_m = {0, 0, 0.5};
  Simulation free_run(s);
  ASSERT_EQ(free_run.run(), RunStatus::kFinished);
  EXPECT_NEAR(free_run.log().back().s[ix::z], 0.5, 0.01);
  s.mpc.constraints.enabled = true;
  s.mpc.constraints.z_min_m = 1.5;
  Simulation floored(s);
  ASSERT_EQ(floored.run(), RunStatus::kFinished) << floored.reason();
  double lowest = 1e9;
  for (const Sample& smp : floored.log())
    lowest = std::min(lowest, smp.s[ix::z]);
  EXPECT_GT(lowest, 1.45);
  EXPECT_NEAR(floored.log().back().s[ix::z], 1.5, 0.05);
}

TEST(LiveWorld, NoiseAndWindTurnedOnDuringARunTakeEffectAtTheNextTick) {
  // From the ideal world mid-run: sensor noise and a constant wind with drag (live fields), as
  // the window's sliders send them. The run goes on, and the change shows from its tick on.
  Scenario s = *preset("mpc-setpoint");
  s.duration_s = 4;
  s.vehicle.drag_Nspm = {0.3, 0.3, 0.3};  // drag on from the start, wind not yet
  Simulation sim(s);
  ASSERT_EQ(sim.advance(1000), RunStatus::kRunning);
  Scenario edited = s;
  edited.sensors.noise_position_m = 0.01;
  edited.environment.wind_constant_mps = {3, 0, 0};
  ASSERT_TRUE(sim.scheduleUpdate(edited).empty());
  ASSERT_EQ(sim.run(), RunStatus::kFinished) << sim.reason();
  const std::vector<Sample>& log = sim.log();
  const Sample& before = log[50];  // t = 0.5 s
  const Sample& after = log.back();
  EXPECT_EQ(before.meas, before.s);
  EXPECT_EQ(before.wind, Eigen::Vector3d::Zero());
  EXPECT_NE(after.meas[ix::x], after.s[ix::x]);
  EXPECT_EQ(after.wind, Eigen::Vector3d(3, 0, 0));
  // The same run without the edit differs (the wind pushes along x).
  Simulation calm(s);
  ASSERT_EQ(calm.run(), RunStatus::kFinished);
  EXPECT_GT(std::abs(after.s[ix::vx] - calm.log().back().s[ix::vx]), 1e-3);
}

TEST(LiveWorld, SwitchingTheDisturbanceModelOffDropsTheEstimate) {
  // On with a heavier plant (the estimate grows to about -2 N), then off again: the law is the
  // nominal one from that sample on, with no stale estimate subtracted.
  Scenario s = *preset("mpc-setpoint");
  s.duration_s = 8;
  s.plant.mass_kg = 1.2;
  Simulation sim(s);
  Scenario on = s;
  on.mpc.disturbance_model = DisturbanceModel::kInputStep;
  ASSERT_TRUE(sim.scheduleUpdate(on).empty());
  ASSERT_EQ(sim.advance(5000), RunStatus::kRunning);
  EXPECT_LT(sim.context().mpc.held.d_z, -1.0);
  ASSERT_TRUE(sim.scheduleUpdate(s).empty());
  ASSERT_EQ(sim.run(), RunStatus::kFinished);
  EXPECT_EQ(sim.context().mpc.held.d_z, 0.0);
  EXPECT_EQ(sim.context().mpc.held.d_xy, Eigen::Vector2d::Zero());
}
