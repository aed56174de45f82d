// Integrators: exactness, order of convergence and agreement (docs/model.md §5).
#include <gtest/gtest.h>

#include <cmath>

#include "quadtrack/integrator.h"

using namespace quadtrack;
using V1 = Eigen::Matrix<double, 1, 1>;
using V2 = Eigen::Matrix<double, 2, 1>;

TEST(DormandPrince, IntegratesAQuinticExactly) {
  // y' = 5 t^4 + 3 t^2 has the polynomial solution y = t^5 + t^3 + y0: a 5th-order method
  // reproduces it to round-off whatever the step (the error estimate is then ~0 too).
  IntegratorSettings s;
  s.max_step_s = 0.25;
  DormandPrince45<1> dp(s);
  const auto f = [](double t, const V1&) { return V1(5 * std::pow(t, 4) + 3 * t * t); };
  V1 y(1.0);
  ASSERT_EQ(dp.integrate(f, 0.0, 2.0, y), StepStatus::kOk);
  EXPECT_NEAR(y[0], 1 + 32 + 8, 1e-12);
}

TEST(DormandPrince, ErrorShrinksAtItsOrderAsTolerancesTighten) {
  // y' = -y: the global error of a tolerance-controlled 5(4) pair scales like tol^(5/5) = tol
  // roughly; on fixed steps the 5th-order local error gives global error ~ h^5, so halving
  // a forced step divides the error by ~32.
  const auto f = [](double, const V1& y) { return V1(-y[0]); };
  auto errorWithStep = [&](double h) {
    IntegratorSettings s;
    s.rel_tol = 1e-1;  // loose: the step is set by max_step alone
    s.abs_tol = 1e-1;
    s.max_step_s = h;
    DormandPrince45<1> dp(s);
    V1 y(1.0);
    dp.integrate(f, 0.0, 2.0, y);
    return std::abs(y[0] - std::exp(-2.0));
  };
  const double e1 = errorWithStep(0.2), e2 = errorWithStep(0.1), e3 = errorWithStep(0.05);
  EXPECT_NEAR(std::log2(e1 / e2), 5.0, 0.4);
  EXPECT_NEAR(std::log2(e2 / e3), 5.0, 0.4);

  // And with error control: tighter tolerances, smaller error, roughly proportionally.
  double previous = 1;
  for (double tol : {1e-4, 1e-6, 1e-8, 1e-10}) {
    IntegratorSettings s;
    s.rel_tol = tol;
    s.abs_tol = tol * 1e-2;
    DormandPrince45<1> dp(s);
    V1 y(1.0);
    dp.integrate(f, 0.0, 2.0, y);
    const double err = std::abs(y[0] - std::exp(-2.0));
    EXPECT_LT(err, 10 * tol) << "tol " << tol;
    EXPECT_LT(err, previous);
    previous = err;
  }
}

TEST(DormandPrince, AgreesWithTightToleranceSolutionOnANonlinearOscillator) {
  // Van der Pol (mu = 1): default tolerances vs 1e-12, stopping at 1 ms "samples" like the
  // simulator does.
  const auto f = [](double, const V2& y) { return V2(y[1], (1 - y[0] * y[0]) * y[1] - y[0]); };
  auto run = [&](double rtol, double atol) {
    IntegratorSettings s;
    s.rel_tol = rtol;
    s.abs_tol = atol;
    DormandPrince45<2> dp(s);
    V2 y(2.0, 0.0);
    for (int k = 0; k < 5000; ++k)
      dp.integrate(f, k * 1e-3, (k + 1) * 1e-3, y);
    return y;
  };
  const V2 ref = run(1e-12, 1e-14), def = run(1e-6, 1e-8);
  EXPECT_LT((def - ref).norm(), 1e-6);
}

TEST(DormandPrince, CountsStepsRejectionsAndEvaluations) {
  const auto f = [](double, const V1& y) { return V1(-50 * y[0]); };  // stiff-ish
  DormandPrince45<1> dp;
  V1 y(1.0);
  dp.integrate(f, 0.0, 1.0, y);
  const IntegratorStats& st = dp.stats();
  EXPECT_GT(st.steps, 10);
  // 1 initial evaluation + 1 for the initial-step guess + 6 per attempted step (FSAL).
  EXPECT_EQ(st.evaluations, 2 + 6 * (st.steps + st.rejected));
  EXPECT_NEAR(y[0], std::exp(-50.0), 1e-8);
}

TEST(DormandPrince, NeverStepsPastTheEndOfTheInterval) {
  double t_max = 0;
  const auto f = [&](double t, const V1&) {
    t_max = std::max(t_max, t);
    return V1(1.0);
  };
  DormandPrince45<1> dp;
  V1 y(0.0);
  dp.integrate(f, 0.0, 0.123, y);
  EXPECT_LE(t_max, 0.123);
  EXPECT_NEAR(y[0], 0.123, 1e-15);
}

TEST(Rk4, IsFourthOrder) {
  const auto f = [](double, const V1& y) { return V1(-y[0]); };
  auto err = [&](double h) {
    IntegratorSettings s;
    s.method = IntegratorMethod::kRk4;
    s.rk4_step_s = h;
    Rk4<1> rk(s);
    V1 y(1.0);
    rk.integrate(f, 0.0, 2.0, y);
    return std::abs(y[0] - std::exp(-2.0));
  };
  EXPECT_NEAR(std::log2(err(0.1) / err(0.05)), 4.0, 0.15);
}
