// Physics of the plant: equilibria, closed forms and the mixer (thesis §2, §3, §5.1).
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <utility>
#include <vector>

#include "quadtrack/dynamics.h"
#include "quadtrack/environment.h"
#include "quadtrack/integrator.h"
#include "quadtrack/plant.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"
#include "quadtrack/vehicle.h"

using namespace quadtrack;

namespace {
State integrate(const VehicleParams& p, State s, const Vec4& omega, double T) {
  IntegratorSettings is;
  is.rel_tol = 1e-10;
  is.abs_tol = 1e-12;
  DormandPrince45<12> dp(is);
  const RigidBodyCoefficients c(p);
  EulerTrig trig;
  const QuadrotorOde f{&c, makePlantInput(p, omega), &trig};
  EXPECT_EQ(dp.integrate(f, 0.0, T, s), StepStatus::kOk);
  return s;
}
}  // namespace

TEST(Vehicle, HoverSpeedMatchesSection512) {
  // §5.1.2 prints 212.718 rad/s; sqrt(m g / 4 b) with Table 5.1.
  EXPECT_NEAR(VehicleParams{}.hoverSpeed(), 212.718, 5e-4);
}

TEST(Vehicle, DefaultsAreValidAndBadFieldsAreNamed) {
  EXPECT_TRUE(Scenario{}.validate().empty());
  Scenario s;
  VehicleParams& p = s.vehicle;
  p.mass_kg = -1;
  p.Izz_kgm2 = 0;
  p.thrust_coeff = std::nan("");
  const Issues issues = s.validate();
  ASSERT_EQ(issues.size(), 3u);
  EXPECT_EQ(issues[0].field, "vehicle.mass");
  EXPECT_EQ(issues[0].value, "-1");
  EXPECT_EQ(issues[1].field, "vehicle.Izz");
  EXPECT_EQ(issues[2].field, "vehicle.thrust_coeff");
  EXPECT_NE(issues[0].message().find("> 0"), std::string::npos);
}

TEST(Mixer, InverseMixerInvertsForwardMixer) {
  const VehicleParams p;
  const Commands U(10.3, 0.012, -0.02, 0.004);
  const Commands back = mixSquared(p, inverseMixSquared(p, U));
  EXPECT_LT((back - U).norm(), 1e-12 * U.norm());
  const Vec4 w2(44000, 46000, 45000, 47000);
  EXPECT_LT((inverseMixSquared(p, mixSquared(p, w2)) - w2).norm(), 1e-9 * w2.norm());
}

TEST(Mixer, ClampingRecomputesTheAppliedForces) {
  VehicleParams p;
  // A large roll torque demands a negative W2^2: it is clamped to 0 and U is recomputed.
  const Commands U(2.0, 0.5, 0, 0);  // U2/(2 b l) = 19220 > U1/(4 b) = 9225
  const RotorCommand rc = commandRotors(p, U);
  EXPECT_TRUE(rc.clamped);
  EXPECT_EQ(rc.omega_radps[1], 0.0);
  EXPECT_LT((rc.applied - mixSquared(p, rc.omega_radps.cwiseProduct(rc.omega_radps))).norm(),
            1e-15);
  EXPECT_GT(rc.applied[0], U[0]);  // thrust is no longer what was asked for
  // With an upper speed limit the speeds are capped too.
  p.omega_max_radps = 200;
  const RotorCommand capped = commandRotors(p, Commands(20, 0, 0, 0));
  EXPECT_TRUE(capped.clamped);
  EXPECT_DOUBLE_EQ(capped.omega_radps.maxCoeff(), 200);
}

TEST(Mixer, CommandRotorsIsTheScalarDefinitionBitForBit) {
  // commandRotors computes two lanes at a time (SSE2); it must give exactly the bits of its
  // definition written one rotor at a time: (3.6), std::clamp to [W_min^2, W_max^2] with a NaN
  // sent to W_min^2, the square root, (3.4) of the clamped squares.
  auto definition = [](const VehicleParams& p, const Commands& U) {
    const Vec4 w2 = inverseMixSquared(p, U);
    const double lo = p.omega_min_radps * p.omega_min_radps;
    const double hi = p.omega_max_radps * p.omega_max_radps;
    RotorCommand out;
    Vec4 w2c;
    for (int i = 0; i < 4; ++i) {
      w2c[i] = std::isnan(w2[i]) ? lo : std::clamp(w2[i], lo, hi);
      out.clamped = out.clamped || w2c[i] != w2[i];
      out.omega_radps[i] = std::sqrt(w2c[i]);
    }
    out.applied = mixSquared(p, w2c);
    return out;
  };
  auto same = [](const Vec4& a, const Vec4& b) { return std::memcmp(a.data(), b.data(), 32) == 0; };
  std::mt19937_64 gen(7);
  std::uniform_real_distribution<double> thrust(-5, 30), torque(-1, 1), yaw(-0.05, 0.05);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Commands> cases = {Commands::Zero(),
                                 Commands(-0.0, -0.0, -0.0, -0.0),
                                 Commands(-0.0, 0.0, -0.0, 0.0),
                                 Commands(nan, 0, 0, 0),
                                 Commands(9.81, nan, 0, 0),
                                 Commands(9.81, 0, 0, std::numeric_limits<double>::infinity()),
                                 Commands(2.0, 0.5, 0, 0)};
  for (int i = 0; i < 2000; ++i)
    cases.emplace_back(thrust(gen), torque(gen), torque(gen), yaw(gen));
  int clamped = 0;
  for (const double w_min : {0.0, 150.0})
    for (const double w_max : {std::numeric_limits<double>::infinity(), 230.0}) {
      VehicleParams p;
      p.omega_min_radps = w_min;
      p.omega_max_radps = w_max;
      for (const Commands& U : cases) {
        const RotorCommand got = commandRotors(p, U), want = definition(p, U);
        ASSERT_TRUE(same(got.omega_radps, want.omega_radps))
            << "U = " << U.transpose() << ", W = [" << w_min << ", " << w_max << "]";
        ASSERT_TRUE(same(got.applied, want.applied)) << "U = " << U.transpose();
        ASSERT_EQ(got.clamped, want.clamped) << "U = " << U.transpose();
        clamped += got.clamped;
      }
    }
  // Both sides of every limit were met (the random commands span them).
  EXPECT_GT(clamped, 500);
  EXPECT_LT(clamped, 4 * 2007 - 500);
}

TEST(Dynamics, RotationIsOrthonormalAndMatchesThrustColumn) {
  const Eigen::Matrix3d R = rotationWB(0.3, -0.2, 1.1);
  EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
  // (2.22): the translational acceleration is the third column of R times U1/m.
  const VehicleParams p;
  State s = State::Zero();
  s[ix::phi] = 0.3;
  s[ix::theta] = -0.2;
  s[ix::psi] = 1.1;
  const Vec4 w = Vec4::Constant(220);
  const PlantInput in = makePlantInput(p, w);
  const State ds = stateDerivative(p, s, in);
  const Eigen::Vector3d a = R.col(2) * in.U[0] / p.mass_kg - Eigen::Vector3d(0, 0, p.gravity_mps2);
  EXPECT_LT((Eigen::Vector3d(ds[ix::vx], ds[ix::vy], ds[ix::vz]) - a).norm(), 1e-13);
}

TEST(Dynamics, HoverIsAnEquilibrium) {
  const VehicleParams p;
  State s = State::Zero();
  s[ix::z] = 1;
  const Vec4 w = Vec4::Constant(p.hoverSpeed());
  EXPECT_LT(stateDerivative(p, s, makePlantInput(p, w)).norm(), 1e-13);
  const State after = integrate(p, s, w, 10.0);
  EXPECT_LT((after - s).norm(), 1e-10);  // 10 s of hover stays put
}

TEST(Dynamics, FreeFallMatchesClosedForm) {
  const VehicleParams p;
  State s = State::Zero();
  s[ix::z] = 100;
  s[ix::vx] = 2;
  s[ix::vz] = 3;
  const double T = 2.5;
  const State after = integrate(p, s, Vec4::Zero(), T);
  EXPECT_NEAR(after[ix::z], 100 + 3 * T - 0.5 * p.gravity_mps2 * T * T, 1e-9);
  EXPECT_NEAR(after[ix::vz], 3 - p.gravity_mps2 * T, 1e-9);
  EXPECT_NEAR(after[ix::x], 2 * T, 1e-9);
}

TEST(Dynamics, OpenLoopThrottleAcceleration) {
  // §5.1.1: all rotors at 250 rad/s: z'' = 4 b W^2 / m - g, constant, nothing else moves.
  const VehicleParams p;
  const double W = 250, zdd = 4 * p.thrust_coeff * W * W / p.mass_kg - p.gravity_mps2;
  const State ds = stateDerivative(p, State::Zero(), makePlantInput(p, Vec4::Constant(W)));
  EXPECT_NEAR(ds[ix::vz], zdd, 1e-12);
  const State after = integrate(p, State::Zero(), Vec4::Constant(W), 5.0);
  EXPECT_NEAR(after[ix::z], 0.5 * zdd * 25, 1e-8);
  for (int i : {ix::x, ix::y, ix::phi, ix::theta, ix::psi})
    EXPECT_EQ(after[i], 0.0);
}

TEST(Dynamics, SectionFiveOneCommandsGiveMixerAngularAccelerations) {
  const VehicleParams p;
  const double H = p.hoverSpeed(), l = p.arm_length_m, b = p.thrust_coeff, d = p.drag_coeff;
  auto accel = [&](const Vec4& w) {
    return stateDerivative(p, State::Zero(), makePlantInput(p, w));
  };
  // Roll (§5.1.2): W2 = 211, W4 = 215: phi'' = l b (W4^2 - W2^2) / Ixx.
  State ds = accel(Vec4(H, 211, H, 215));
  EXPECT_NEAR(ds[ix::dphi], l * b * (215.0 * 215 - 211.0 * 211) / p.Ixx_kgm2, 1e-12);
  EXPECT_NEAR(ds[ix::dtheta], 0, 1e-15);
  // Pitch (§5.1.3): W1 = 210, W3 = 216: theta'' = l b (W3^2 - W1^2) / Iyy.
  ds = accel(Vec4(210, H, 216, H));
  EXPECT_NEAR(ds[ix::dtheta], l * b * (216.0 * 216 - 210.0 * 210) / p.Iyy_kgm2, 1e-12);
  EXPECT_NEAR(ds[ix::dphi], 0, 1e-15);
  // Yaw (§5.1.4): W1 = W3 = 211, W2 = W4 = 215: psi'' = d (2*215^2 - 2*211^2) / Izz, and the
  // total thrust exceeds the weight, so z'' > 0 (the thesis: "a change in altitude z").
  ds = accel(Vec4(211, 215, 211, 215));
  EXPECT_NEAR(ds[ix::dpsi], d * 2 * (215.0 * 215 - 211.0 * 211) / p.Izz_kgm2, 1e-12);
  EXPECT_GT(ds[ix::vz], 0);
  EXPECT_NEAR(ds[ix::dphi], 0, 1e-15);
}

TEST(Dynamics, GyroscopicTermFollowsEquation220AndItsPrintedSignFlips) {
  VehicleParams p;
  p.Ir_kgm2 = 1e-3;  // exaggerated so the term dominates
  State s = State::Zero();
  s[ix::dtheta] = 0.5;               // q
  const Vec4 w(230, 200, 230, 200);  // w_G = +60 rad/s, no torques about x from the mixer
  const double expected = -(p.Ir_kgm2 / p.Ixx_kgm2) * 0.5 * 60;  // (2.20): -Ir/Ixx q w_G
  const double mixer_roll = 0;                                   // rotors 2 and 4 equal
  EXPECT_NEAR(stateDerivative(p, s, makePlantInput(p, w))[ix::dphi], expected + mixer_roll, 1e-12);
  p.gyro_sign = GyroSign::kAsPrinted2_24;
  EXPECT_NEAR(stateDerivative(p, s, makePlantInput(p, w))[ix::dphi], -expected, 1e-12);
}

// The plant's trigonometry (dynamics.h sinCos, docs/model.md §5.1): a table of libm values
// on a 1/128 rad grid plus short Taylor series. Checked against long double (x87, 64-bit
// mantissa: ~11 bits beyond double) on seeded random angles over the whole table, tiny angles
// and the grid's edges.
namespace {
double ulpOf(double v) {
  return std::nextafter(std::abs(v), INFINITY) - std::abs(v);
}
}  // namespace

TEST(Trig, TableSinCosIsWithinOneAndAHalfUlpAndMostlyCorrectlyRounded) {
  std::mt19937_64 rng(20261215);
  std::vector<double> angles;
  std::uniform_real_distribution<double> whole(-12.56, 12.56), tiny_exp(-14, -2);
  for (int i = 0; i < 200000; ++i)
    angles.push_back(whole(rng));
  for (int i = 0; i < 20000; ++i) {
    const double a = std::pow(10.0, tiny_exp(rng));
    angles.push_back(i % 2 ? a : -a);
  }
  for (int k = -1608; k <= 1608; ++k) {  // grid points and the cell edges either side
    const double b = k / 128.0, e = (k + 0.5) / 128.0;
    for (double a : {b, std::nextafter(b, 0.0), e, std::nextafter(e, 0.0), std::nextafter(e, 99.0)})
      angles.push_back(a);
  }
  double worst_ulps = 0, worst_abs = 0;
  long relative = 0, correctly_rounded = 0;
  for (const double a : angles) {
    double s, c;
    sinCos(a, s, c);
    const long double a_l = a;
    const double s_true = static_cast<double>(std::sin(a_l)),
                 c_true = static_cast<double>(std::cos(a_l));
    const long double es = std::abs(static_cast<long double>(s) - std::sin(a_l));
    const long double ec = std::abs(static_cast<long double>(c) - std::cos(a_l));
    // Relative to the result where it is not a near-cancellation (|result| >= 1/256), and
    // absolutely below: near a multiple of pi the result is a difference of table entries.
    for (const auto& [e, v] : {std::pair{es, s_true}, std::pair{ec, c_true}}) {
      if (std::abs(v) >= 1.0 / 256 || std::abs(a) < 1.0 / 256) {
        const double ulps = static_cast<double>(e) / ulpOf(v);
        worst_ulps = std::max(worst_ulps, ulps);
        ++relative;
        if (ulps <= 0.5) ++correctly_rounded;
      } else
        worst_abs = std::max(worst_abs, static_cast<double>(e));
    }
  }
  // The last add rounds once (0.5 ulp); the correction before it is ~1/256 of the result
  // except where sin b and the correction nearly cancel, which adds up to one more ulp there
  // (measured: 1.51 ulp worst). Without the table's low parts it was 1.93 ulp and a quarter of
  // the values were not correctly rounded.
  EXPECT_LE(worst_ulps, 1.6);
  const double fraction = static_cast<double>(correctly_rounded) / static_cast<double>(relative);
  EXPECT_GE(fraction, 0.95);
  // Near the zeros (|result| < 1/256 away from a = 0) the result is a difference of table
  // terms: absolute, 2^-59 ~ 1.7e-18 (measured 9e-19).
  EXPECT_LE(worst_abs, std::ldexp(1.0, -59));
  std::printf(
      "sinCos over %zu angles: worst %.3f ulp, %.2f %% correctly rounded, %.2e absolute near "
      "zeros\n",
      angles.size(), worst_ulps, 100 * fraction, worst_abs);
}

TEST(Trig, TheBuildTimeTableHoldsWhatLibmGivesNow) {
  // The table is generated on the build machine (tools/gen_trig_table.cpp); it must be, bit for
  // bit, what the formulas give with this process's libm: the sin and cos of b = k / 128 and
  // their rounding errors from long double. Every entry.
  const detail::TrigTable& table = detail::trigTable();
  int differ = 0;
  for (int k = -detail::kTrigCells; k <= detail::kTrigCells; ++k) {
    const double b = k / detail::kTrigCellsPerRad;
    const double sin_b = std::sin(b), cos_b = std::cos(b);
    const double sin_lo = static_cast<double>(std::sin(static_cast<long double>(b)) - sin_b);
    const double cos_lo = static_cast<double>(std::cos(static_cast<long double>(b)) - cos_b);
    const detail::TrigEntry& e = table.entry[k + detail::kTrigCells];
    const double want[4] = {sin_b, cos_b, sin_lo, cos_lo};
    const double got[4] = {e.sin_b, e.cos_b, e.sin_lo, e.cos_lo};
    if (std::memcmp(want, got, sizeof want) != 0 && ++differ <= 5)
      ADD_FAILURE() << "entry k = " << k << " differs from libm";
  }
  EXPECT_EQ(differ, 0);
}

TEST(Trig, OffTheTableAndNonFiniteAnglesGoToLibm) {
  for (const double a : {12.57, -12.57, 100.0, 1e6, -1e300}) {
    double s, c;
    sinCos(a, s, c);
    EXPECT_EQ(s, std::sin(a)) << a;
    EXPECT_EQ(c, std::cos(a)) << a;
  }
  for (const double a : {INFINITY, -INFINITY, NAN}) {
    double s, c;
    sinCos(a, s, c);
    EXPECT_TRUE(std::isnan(s) && std::isnan(c)) << a;
  }
  // Exact at zero: hover gives exactly the identity rotation.
  double s, c;
  sinCos(0.0, s, c);
  EXPECT_EQ(s, 0.0);
  EXPECT_EQ(c, 1.0);
}

TEST(Trig, EulerTrigIsAPureFunctionOfTheState) {
  // The per-angle cache never changes a value: any history gives the bits of sinCos itself.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-3, 3);
  EulerTrig tr;
  for (int i = 0; i < 1000; ++i) {
    State s = State::Zero();
    s[ix::phi] = u(rng);
    s[ix::theta] = i % 3 ? s[ix::theta] : u(rng);
    s[ix::psi] = i % 5 ? 0.25 : u(rng);  // psi mostly unchanged: its cache hits
    tr.update(s);
    double sf, cf, st, ct, sp, cp;
    sinCos(s[ix::phi], sf, cf);
    sinCos(s[ix::theta], st, ct);
    sinCos(s[ix::psi], sp, cp);
    ASSERT_EQ(tr.sf, sf);
    ASSERT_EQ(tr.cf, cf);
    ASSERT_EQ(tr.st, st);
    ASSERT_EQ(tr.ct, ct);
    ASSERT_EQ(tr.sp, sp);
    ASSERT_EQ(tr.cp, cp);
  }
}

namespace {
/// The flights of StagedDormandPrinceGivesThePlainStageLoopsBits, with the kernel in use.
void stagedFlightsMatchThePlainLoop() {
  const VehicleParams p;
  const RigidBodyCoefficients c(p);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  long rejected = 0, steps = 0;
  for (int flight = 0; flight < 300; ++flight) {
    IntegratorSettings is;
    if (flight % 3 == 1) is.rel_tol = is.abs_tol = 1e-3;  // loose: long steps, rejections
    DormandPrince45<12> staged(is), plain(is);
    State s_staged;
    for (int i = 0; i < 12; ++i)
      s_staged[i] = 5 * u(rng);
    for (int a : {ix::phi, ix::theta, ix::psi})
      s_staged[a] = (flight % 7 == 0 ? 20 : 1.5) * u(rng);
    if (flight % 4 == 0) s_staged[ix::dpsi] = 0;  // with U4 = 0 below: psi stays put
    State s_plain = s_staged;
    EulerTrig trig_staged, trig_plain;
    double t = 0;
    for (int interval = 0; interval < 8; ++interval) {
      Vec4 w = Vec4::Constant(p.hoverSpeed());
      for (int r = 0; r < 4; ++r)
        w[r] *= 1 + 0.2 * u(rng);
      if (flight % 4 == 0) w = Vec4::Constant(w[0]);  // U4 = 0 exactly, and Ixx = Iyy
      const PlantInput in = makePlantInput(p, w);
      const QuadrotorOde f_staged{&c, in, &trig_staged};
      const QuadrotorOde f_ode{&c, in, &trig_plain};
      const auto f_plain = [&](double tt, const State& s) { return f_ode(tt, s); };
      const double t1 = t + (flight % 3 == 1 ? 0.2 : 1e-3 * (1 + interval % 3));
      ASSERT_EQ(staged.integrate(f_staged, t, t1, s_staged),
                plain.integrate(f_plain, t, t1, s_plain));
      for (int i = 0; i < 12; ++i)
        ASSERT_EQ(s_staged[i], s_plain[i])
            << "flight " << flight << ", interval " << interval << ", component " << i;
      ASSERT_EQ(staged.proposedStep(), plain.proposedStep());
      ASSERT_EQ(staged.stats().steps, plain.stats().steps);
      ASSERT_EQ(staged.stats().rejected, plain.stats().rejected);
      ASSERT_EQ(staged.stats().evaluations, plain.stats().evaluations);
      t = t1;
    }
    rejected += staged.stats().rejected;
    steps += staged.stats().steps;
  }
  // The cases exercised what they claim: many steps, and rejections among them.
  EXPECT_GT(steps, 2400);
  EXPECT_GT(rejected, 20) << rejected;
}

/// Puts back the kernel in use when a test that selects kernels ends, also on a failed ASSERT.
struct KernelIsaRestorer {
  KernelIsa isa = kernelIsa();
  ~KernelIsaRestorer() { setKernelIsa(isa); }
};
}  // namespace

TEST(Dynamics, StagedDormandPrinceGivesThePlainStageLoopsBits) {
  // QuadrotorOde::dopriStages reorders the stages by the model's structure (rotation first,
  // then the trigonometry, then translation) and promises the same bits as the integrator's
  // plain loop, which a wrapper that hides dopriStages selects. Seeded random flights of
  // several zero-order-hold intervals each, carrying the step proposal across them, at the
  // default and at a loose tolerance (rejections), with angles on and off the sin/cos table
  // (|a| >= 4 pi goes to libm) and a level yaw hold (psi's cache hits). Each kernel this CPU
  // can run (KernelIsa) is compared on the same flights.
  const KernelIsaRestorer restore;
  for (const KernelIsa isa : {KernelIsa::kBaseline, KernelIsa::kAvx2}) {
    if (!setKernelIsa(isa)) {
      std::printf("  kernel %s: not available on this machine or build\n", toString(isa));
      continue;
    }
    SCOPED_TRACE(std::string("kernel ") + toString(isa));
    stagedFlightsMatchThePlainLoop();
  }
}

TEST(Dynamics, EachDormandPrinceKernelFliesTheSameBits) {
  // The kernels give a whole closed-loop run's bits, not only an integrator's: the E-SSPC
  // circle, the PID roll step and the circle in a real world (the extended plant), each flown
  // with every available kernel.
  const KernelIsaRestorer restore;
  if (!kernelIsaAvailable(KernelIsa::kAvx2)) GTEST_SKIP() << "only the baseline kernel here";
  for (const char* name : {"mpc-circle", "pid-roll", "mpc-circle in wind"}) {
    const bool world = std::string(name) == "mpc-circle in wind";
    Scenario sc = *preset(world ? "mpc-circle" : name);
    sc.duration_s = 10;
    if (world) {  // the extended plant's kernel: rotor lag, drag, wind and a gust
      sc.vehicle.motor_time_constant_s = 0.03;
      sc.vehicle.rotor_accel_limit_radps2 = 5000;
      sc.vehicle.drag_Nspm = {0.2, 0.2, 0.3};
      sc.environment.wind_constant_mps = {1, 0.5, 0};
      sc.environment.gusts.push_back({3, 2, {0, 1.5, 0}});
    }
    std::vector<std::vector<Sample>> logs;
    for (const KernelIsa isa : {KernelIsa::kBaseline, KernelIsa::kAvx2}) {
      ASSERT_TRUE(setKernelIsa(isa));
      Simulation sim(sc);
      sim.run();
      ASSERT_EQ(sim.status(), RunStatus::kFinished) << name;
      logs.push_back(sim.log());
    }
    ASSERT_EQ(logs[0].size(), logs[1].size());
    ASSERT_GT(logs[0].size(), 900u);
    for (std::size_t k = 0; k < logs[0].size(); ++k)
      for (int i = 0; i < 12; ++i)
        ASSERT_EQ(logs[0][k].s[i], logs[1][k].s[i])
            << name << ", sample " << k << ", component " << i;
  }
}

namespace {
/// The flights of TheExtendedPlantsKernelGivesThePlainStageLoopsBits, with the kernel in use.
void extendedFlightsMatchThePlainLoop() {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> u(-1, 1);
  EnvironmentSettings env;
  env.gusts.push_back({0.004, 0.01, {0.5, 2, -0.3}});  // over the first 10 intervals
  const WindField gusty(env);
  long rejected = 0, steps = 0, bounded = 0;
  for (int flight = 0; flight < 120; ++flight) {
    VehicleParams pv;
    pv.mass_kg = 1.1;
    pv.motor_time_constant_s = flight % 5 == 0 ? 0.005 : 0.03;
    if (flight % 2 == 0) pv.rotor_accel_limit_radps2 = 5000;
    if (flight % 3 != 2) pv.drag_Nspm = {0.2, 0.2, 0.3};
    const RigidBodyCoefficients c(pv);
    IntegratorSettings is;
    if (flight % 3 == 1) is.rel_tol = is.abs_tol = 1e-3;  // loose: long steps, rejections
    DormandPrince45<16> staged(is), plain(is);
    PlantState z_staged;
    for (int i = 0; i < 12; ++i)
      z_staged[i] = 3 * u(rng);
    for (int a : {ix::phi, ix::theta, ix::psi})
      z_staged[a] = (flight % 7 == 0 ? 20 : 1) * u(rng);  // |a| >= 4 pi: libm's sin/cos
    for (int r = 12; r < 16; ++r)
      z_staged[r] = pv.hoverSpeed() * (1 + 0.1 * u(rng));
    PlantState z_plain = z_staged;
    EulerTrig trig_staged, trig_plain;
    double t = 0;
    for (int interval = 0; interval < 12; ++interval) {
      Vec4 w_cmd = Vec4::Constant(pv.hoverSpeed());
      for (int r = 0; r < 4; ++r)
        w_cmd[r] *= 1 + 0.3 * u(rng);  // far enough from the speeds for the bound to act
      const Eigen::Vector3d wind_held(u(rng), u(rng), 0.2 * u(rng));
      const WindField* wind = flight % 4 == 3 ? nullptr : &gusty;
      const ExtendedQuadrotorOde f_staged{&c, &pv, w_cmd, wind_held, wind, &trig_staged};
      const ExtendedQuadrotorOde f_ode{&c, &pv, w_cmd, wind_held, wind, &trig_plain};
      const auto f_plain = [&](double tt, const PlantState& z) { return f_ode(tt, z); };
      const double t1 = t + (flight % 3 == 1 ? 0.05 : 1e-3 * (1 + interval % 3));
      ASSERT_EQ(staged.integrate(f_staged, t, t1, z_staged),
                plain.integrate(f_plain, t, t1, z_plain));
      for (int i = 0; i < 16; ++i)
        ASSERT_EQ(z_staged[i], z_plain[i])
            << "flight " << flight << ", interval " << interval << ", component " << i;
      ASSERT_EQ(staged.proposedStep(), plain.proposedStep());
      ASSERT_EQ(staged.stats().evaluations, plain.stats().evaluations);
      ASSERT_EQ(staged.stats().rejected, plain.stats().rejected);
      const Vec4 lag = rotorSpeedDerivative(pv, w_cmd, z_staged.tail<4>());
      bounded += (lag.cwiseAbs().array() == pv.rotor_accel_limit_radps2).count();
      t = t1;
    }
    rejected += staged.stats().rejected;
    steps += staged.stats().steps;
  }
  // The cases exercised what they claim: many steps, rejections, the rate bound in force.
  EXPECT_GT(steps, 1500);
  EXPECT_GT(rejected, 10) << rejected;
  EXPECT_GT(bounded, 50) << bounded;
}
}  // namespace

TEST(Dynamics, TheExtendedPlantsKernelGivesThePlainStageLoopsBits) {
  // ExtendedQuadrotorOde::dopriStages (rotor lag with and without a rate bound, drag, a held
  // wind and gusts at the stage times) against the integrator's plain loop, which a wrapper
  // that hides dopriStages selects: seeded random flights, bit for bit, with each kernel this
  // CPU can run.
  const KernelIsaRestorer restore;
  for (const KernelIsa isa : {KernelIsa::kBaseline, KernelIsa::kAvx2}) {
    if (!setKernelIsa(isa)) continue;
    SCOPED_TRACE(std::string("kernel ") + toString(isa));
    extendedFlightsMatchThePlainLoop();
  }
}

TEST(Dynamics, AKernelThisMachineLacksIsNotSelected) {
  const KernelIsaRestorer restore;
  EXPECT_TRUE(kernelIsaAvailable(KernelIsa::kBaseline));
  ASSERT_TRUE(setKernelIsa(KernelIsa::kBaseline));
  EXPECT_EQ(kernelIsa(), KernelIsa::kBaseline);
  EXPECT_STREQ(toString(KernelIsa::kBaseline), "baseline");
  EXPECT_STREQ(toString(KernelIsa::kAvx2), "avx2");
  EXPECT_EQ(setKernelIsa(KernelIsa::kAvx2), kernelIsaAvailable(KernelIsa::kAvx2));
  EXPECT_EQ(kernelIsa(),
            kernelIsaAvailable(KernelIsa::kAvx2) ? KernelIsa::kAvx2 : KernelIsa::kBaseline);
}

TEST(Trig, TinyAnglesShortCutGivesTheTablePathsBits) {
  // sinCos returns (0 + a, 1) below 2^-30 without the table's arithmetic; that arithmetic
  // itself gives the same bits there. Log-uniform magnitudes from subnormal to the bound and
  // just above it, both signs, and the edge values.
  const detail::TrigTable& table = detail::trigTable();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> e(-1075, -29.5);
  std::vector<double> angles = {0.0,
                                -0.0,
                                0x1p-30,
                                -0x1p-30,
                                std::nextafter(0x1p-30, 0.0),
                                -std::nextafter(0x1p-30, 0.0),
                                4.9e-324,
                                -4.9e-324,
                                0x1p-1022,
                                1e-16,
                                -1e-16};
  for (int i = 0; i < 200000; ++i)
    angles.push_back((i % 2 ? -1 : 1) * std::exp2(e(rng)));
  for (double a : angles) {
    double s_fast, c_fast, s_table, c_table;
    sinCos(a, s_fast, c_fast);
    detail::sinCosTable(a, table, s_table, c_table);
    ASSERT_EQ(std::signbit(s_fast), std::signbit(s_table)) << a;
    ASSERT_EQ(s_fast, s_table) << a;
    ASSERT_EQ(c_fast, c_table) << a;
  }
}

TEST(Trig, TwoAngleSinCosGivesTwoCallsBits) {
  // sinCos2 runs the table path in two SIMD lanes; it must give the bits of two sinCos calls
  // for any pair: both on the table, or either tiny, off the table, infinite or NaN.
  const detail::TrigTable& table = detail::trigTable();
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-13, 13);
  const double specials[] = {0.0,
                             -0.0,
                             1e-12,
                             -0x1p-30,
                             0x1p-30,
                             12.56,
                             -12.57,
                             40.0,
                             std::numeric_limits<double>::infinity(),
                             std::numeric_limits<double>::quiet_NaN()};
  for (int i = 0; i < 200000; ++i) {
    double a0 = u(rng), a1 = u(rng);
    if (i % 17 == 0) a0 = specials[(i / 17) % 10];
    if (i % 23 == 0) a1 = specials[(i / 23) % 10];
    double s0, c0, s1, c1, e_s0, e_c0, e_s1, e_c1;
    sinCos2(a0, a1, table, s0, c0, s1, c1);
    sinCos(a0, e_s0, e_c0);
    sinCos(a1, e_s1, e_c1);
    for (auto [got, want] : {std::pair{s0, e_s0}, {c0, e_c0}, {s1, e_s1}, {c1, e_c1}}) {
      if (std::isnan(want)) {
        ASSERT_TRUE(std::isnan(got)) << a0 << ", " << a1;
      } else {
        ASSERT_EQ(got, want) << a0 << ", " << a1;
        ASSERT_EQ(std::signbit(got), std::signbit(want)) << a0 << ", " << a1;
      }
    }
  }
}

TEST(Dynamics, TheFiniteStateCheckLooksAtEveryComponent) {
  // The divergence check's |x| < 1e6 for all twelve components, two lanes at a time: each
  // component alone must be able to fail it, whichever lane and pair it sits in.
  State s;
  for (int i = 0; i < 12; ++i)
    s[i] = 0.5 * (i - 6);
  EXPECT_TRUE(isFiniteState(s));
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(),
                        std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity(),
                        1e6,
                        -1e6,
                        1e300};
  for (int i = 0; i < 12; ++i) {
    for (const double v : bad) {
      State t = s;
      t[i] = v;
      EXPECT_FALSE(isFiniteState(t)) << "component " << i << " = " << v;
    }
    State t = s;
    t[i] = std::nextafter(1e6, 0.0);  // just below the bound, either sign
    EXPECT_TRUE(isFiniteState(t)) << i;
    t[i] = -t[i];
    EXPECT_TRUE(isFiniteState(t)) << i;
  }
}
