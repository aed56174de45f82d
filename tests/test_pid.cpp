// The discrete Simulink-form PID against its continuous-time analytic response (docs/model.md §6).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <unsupported/Eigen/MatrixFunctions>

#include "quadtrack/controllers.h"
#include "quadtrack/pid.h"

using namespace quadtrack;

TEST(Pid, StepResponseEqualsTheAnalyticFilteredPidAtTheSamples) {
  // Constant error e = 1: u(t) = P + I t + D N exp(-N t). Forward-Euler integration of a
  // constant and the exact ZOH filter update reproduce it at every sample, to round-off.
  const PidGains g{0.39, 0.012, 1.9, 5};
  const double Ts = 1e-3;
  Pid pid(g, Ts);
  PidState st;
  for (int k = 0; k <= 5000; ++k) {
    const double t = k * Ts;
    const double u = pid.update(st, 1.0, 0.0);
    ASSERT_NEAR(u, g.P + g.I * t + g.D * g.N * std::exp(-g.N * t), 1e-11) << "k = " << k;
  }
}

TEST(Pid, ClosedLoopOnADoubleIntegratorMatchesTheContinuousSolution) {
  // Plant y'' = u, C(s) = P + I/s + D N s/(s + N), unit step reference. The continuous closed
  // loop is linear in z = (y, y', x_i, x_f): z' = A z + b r, solved exactly with expm.
  const PidGains g{4, 1, 2, 20};
  const double r = 1.0, T = 8.0;
  Eigen::Matrix<double, 5, 5> Aaug = Eigen::Matrix<double, 5, 5>::Zero();
  // u = P (r - y) + I x_i + D N ((r - y) - x_f)
  // y'' = u, x_i' = r - y, x_f' = N ((r - y) - x_f)
  Aaug.row(0) << 0, 1, 0, 0, 0;
  Aaug.row(1) << -(g.P + g.D * g.N), 0, g.I, -g.D * g.N, (g.P + g.D * g.N) * r;
  Aaug.row(2) << -1, 0, 0, 0, r;
  Aaug.row(3) << -g.N, 0, 0, -g.N, g.N * r;
  const Eigen::Matrix4d A = Aaug.topLeftCorner<4, 4>();
  ASSERT_LT(A.eigenvalues().real().maxCoeff(), 0) << "test loop must be stable";

  auto maxError = [&](double Ts) {
    Pid pid(g, Ts);
    PidState st;
    double y = 0, v = 0, err = 0;
    const int n = static_cast<int>(std::lround(T / Ts));
    for (int k = 0; k < n; ++k) {
      const double u = pid.update(st, r, y);
      // Exact ZOH integration of the double integrator.
      y += v * Ts + 0.5 * u * Ts * Ts;
      v += u * Ts;
      const Eigen::Matrix<double, 5, 1> z0(0, 0, 0, 0, 1);
      const Eigen::Matrix<double, 5, 1> z = (Aaug * ((k + 1) * Ts)).exp() * z0;
      err = std::max(err, std::abs(y - z[0]));
    }
    return err;
  };
  const double e1 = maxError(1e-3), e2 = maxError(1e-4);
  EXPECT_LT(e1, 2e-2);  // the discretisation is first order (Euler integral, one-sample hold)
  EXPECT_LT(e2, 2e-3);
  EXPECT_NEAR(e1 / e2, 10.0, 2.0);  // ... and it converges at first order
}

TEST(Pid, DerivativeOnMeasurementHasNoKick) {
  PidGains g{1, 0, 2, 10};
  g.derivative_on = DerivativeOn::kMeasurement;
  Pid pid(g, 1e-3);
  PidState st;
  EXPECT_DOUBLE_EQ(pid.update(st, 1.0, 0.0), 1.0);  // P e only; D N (v - x_f) = 0 at start
  g.derivative_on = DerivativeOn::kError;
  Pid kick(g, 1e-3);
  PidState st2;
  EXPECT_DOUBLE_EQ(kick.update(st2, 1.0, 0.0), 1.0 + 2 * 10);  // Simulink's kick D N e(0)
}

TEST(Pid, IntegratorClampLimitsTheIntegralTerm) {
  PidGains g{0, 2, 0, 10};
  g.integrator_limit = 0.5;
  Pid pid(g, 0.01);
  PidState st;
  double u = 0;
  for (int k = 0; k < 1000; ++k)
    u = pid.update(st, 1.0, 0.0);
  EXPECT_NEAR(u, 0.5, 1e-12);
}

TEST(Pid, TableRowsAreSelectableByName) {
  PidSetpointSettings s;
  ASSERT_TRUE(tableRow("row1", s));
  EXPECT_DOUBLE_EQ(s.z.P, 1);
  EXPECT_DOUBLE_EQ(s.z.N, 20);
  EXPECT_DOUBLE_EQ(s.yaw.D, 4.1);
  ASSERT_TRUE(tableRow("best", s));
  EXPECT_DOUBLE_EQ(s.z.P, 0.39);
  EXPECT_DOUBLE_EQ(s.roll.I, 0.012);
  EXPECT_DOUBLE_EQ(s.pitch.D, 1.9);
  EXPECT_FALSE(tableRow("row8", s));
}
