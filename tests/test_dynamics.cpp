// Physics of the plant: equilibria, closed forms and the mixer (thesis §2, §3, §5.1).
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>

#include "quadtrack/dynamics.h"
#include "quadtrack/integrator.h"
#include "quadtrack/scenario.h"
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
