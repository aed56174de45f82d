// Nonlinear MPC (core/include/quadtrack/nmpc.h, docs/model.md §17): the model's Jacobians and
// the RK4 sensitivities against finite differences, the converged SQP against the KKT
// conditions of the nonlinear program, constraints at every sample, and flights.
#include <gtest/gtest.h>

#include <cmath>

#include "quadtrack/analysis.h"
#include "quadtrack/metrics.h"
#include "quadtrack/nmpc.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

using namespace quadtrack;

namespace {
/// A state away from hover in every coordinate, so that no Jacobian entry is trivially zero.
State awayFromHover() {
  State x;
  x << 0.3, -0.2, -0.5, 0.4, 2.0, 0.1, 0.15, -0.3, -0.12, 0.25, 0.7, 0.2;
  return x;
}
const Vec4 kU(1.05, 0.93, 1.12, 0.98);  // unequal rotors: torques and a gyroscopic term
}  // namespace

TEST(NmpcModel, JacobiansEqualCentralDifferences) {
  // Central differences with step 1e-6 have an error of O(h^2 f''') ~ 1e-10 here; 1e-7
  // (relative to the entry's scale) leaves room for rounding.
  const NmpcModel m;
  Mat12 A;
  Mat12x4 B;
  const State x = awayFromHover();
  m.derivative(x, kU, A, B);
  const double h = 1e-6;
  for (int j = 0; j < 12; ++j) {
    State xp = x, xm = x;
    xp[j] += h;
    xm[j] -= h;
    const State fd = (m.derivative(xp, kU) - m.derivative(xm, kU)) / (2 * h);
    for (int i = 0; i < 12; ++i)
      EXPECT_NEAR(A(i, j), fd[i], 1e-7 * (1 + std::abs(fd[i]))) << "A(" << i << "," << j << ")";
  }
  for (int j = 0; j < 4; ++j) {
    Vec4 up = kU, um = kU;
    up[j] += h;
    um[j] -= h;
    const State fd = (m.derivative(x, up) - m.derivative(x, um)) / (2 * h);
    for (int i = 0; i < 12; ++i)
      EXPECT_NEAR(B(i, j), fd[i], 1e-7 * (1 + std::abs(fd[i]))) << "B(" << i << "," << j << ")";
  }
}

TEST(NmpcModel, Rk4SensitivitiesEqualCentralDifferencesOfTheDiscreteMap) {
  const NmpcModel m;
  Mat12 Ad;
  Mat12x4 Bd;
  const State x = awayFromHover();
  const double dt = 0.05;
  const State x1 = m.step(x, kU, dt, 2, &Ad, &Bd);
  EXPECT_EQ(x1, m.step(x, kU, dt, 2)) << "the same map with and without sensitivities";
  const double h = 1e-6;
  for (int j = 0; j < 12; ++j) {
    State xp = x, xm = x;
    xp[j] += h;
    xm[j] -= h;
    const State fd = (m.step(xp, kU, dt, 2) - m.step(xm, kU, dt, 2)) / (2 * h);
    for (int i = 0; i < 12; ++i)
      EXPECT_NEAR(Ad(i, j), fd[i], 1e-8 * (1 + std::abs(fd[i]))) << i << "," << j;
  }
  for (int j = 0; j < 4; ++j) {
    Vec4 up = kU, um = kU;
    up[j] += h;
    um[j] -= h;
    const State fd = (m.step(x, up, dt, 2) - m.step(x, um, dt, 2)) / (2 * h);
    for (int i = 0; i < 12; ++i)
      EXPECT_NEAR(Bd(i, j), fd[i], 1e-8 * (1 + std::abs(fd[i]))) << i << "," << j;
  }
}

TEST(NmpcModel, HoverIsAnEquilibriumAndTheStepConvergesAtFourthOrder) {
  const NmpcModel m;
  State hover = State::Zero();
  hover[ix::z] = 1;
  EXPECT_LT(m.derivative(hover, Vec4::Ones()).norm(), 1e-12) << "u = 1 is hover";
  // Against a fine reference, halving the RK4 step divides the error by ~16.
  const State x = awayFromHover();
  const State ref = m.step(x, kU, 0.2, 256);
  const double e1 = (m.step(x, kU, 0.2, 4) - ref).norm(), e2 = (m.step(x, kU, 0.2, 8) - ref).norm();
  EXPECT_GT(e1 / e2, 12.0);
  EXPECT_LT(e1 / e2, 20.0);
}

namespace {
/// The NMPC's flight of a preset's reference.
Scenario nmpcScenario(const std::string& preset_name) {
  Scenario s = *preset(preset_name);
  s.controller = ControllerType::kNmpc;
  return s;
}

/// Settings for the KKT checks: iterate the SQP to convergence.
NmpcSettings converging(NmpcSettings s) {
  s.max_iterations = 100;
  s.tolerance = 1e-13;
  return s;
}
}  // namespace

TEST(Nmpc, ConvergedSqpSatisfiesTheKktConditionsOfTheNonlinearProgram) {
  // A climb of 1 m with the rotors limited to 1.1 W_H: the upper bounds bind on the first moves.
  // At convergence the step is 0, so the QP's multipliers are the program's: the gradient of
  // J/2 (central differences of the nonlinear cost through the full model) equals the bound
  // multipliers, which are >= 0 only on a lower bound, <= 0 only on an upper one and 0 on a free
  // move.
  VehicleParams v;
  v.omega_max_radps = 1.1 * v.hoverSpeed();
  NmpcSettings s = converging(NmpcSettings{});
  s.constraints.enabled = false;
  s.horizon = 10;
  NmpcController c;
  c.configure(s, v);
  ReferenceSettings ref;
  ref.type = ReferenceType::kSetpoint;
  ref.setpoint.position_m = {0.2, -0.1, 1};
  State x = State::Zero();
  NmpcMemory mem;
  ControlCounters counters;
  c.sample(x, 0, ref, mem, counters);
  ASSERT_LT(mem.stats.step_norm, 1e-10) << "converged in " << mem.stats.iterations;
  const Eigen::MatrixXd u = mem.u;
  const Eigen::Map<const Eigen::VectorXd> uv(u.data(), u.size());
  const Eigen::VectorXd& lambda = c.lastBoundMultipliers();
  const double h = 1e-6;
  int at_upper = 0;
  double scale = 0;
  Eigen::VectorXd grad(u.size());
  for (Eigen::Index i = 0; i < u.size(); ++i) {
    Eigen::MatrixXd up = u, um = u;
    up.data()[i] += h;
    um.data()[i] -= h;
    grad[i] = (c.cost(x, 0, ref, up) - c.cost(x, 0, ref, um)) / (4 * h);
    scale = std::max(scale, std::abs(grad[i]));
  }
  for (Eigen::Index i = 0; i < u.size(); ++i) {
    EXPECT_NEAR(grad[i], lambda[i], 1e-6 * scale) << "stationarity, move " << i;
    const bool upper = uv[i] >= c.uMax() - 1e-12, lower = uv[i] <= c.uMin() + 1e-12;
    at_upper += upper;
    if (!upper && !lower) {
      EXPECT_NEAR(lambda[i], 0, 1e-6 * scale) << "free move " << i;
    }
    if (upper) {
      EXPECT_LE(lambda[i], 1e-9 * scale) << "upper bound " << i;
    }
    if (lower) {
      EXPECT_GE(lambda[i], -1e-9 * scale) << "lower bound " << i;
    }
  }
  EXPECT_GE(at_upper, 4) << "the climb should hold rotors at their limit";
  EXPECT_GT(scale, 1e-3);
}

TEST(Nmpc, ConvergedSqpWithActiveTiltRowsSatisfiesKkt) {
  // A 3 m step in x under a 0.2 rad tilt bound: the tilt rows bind. Stationarity is
  // grad J/2 = lambda_box + C' lambda_rows with C the rows' gradients (the sensitivities of the
  // predicted angles, exact at convergence); the multipliers' signs as for the bounds, and the
  // converged plan satisfies the bound to the tolerance of the linearisation (1e-9 rad).
  NmpcSettings s = converging(NmpcSettings{});
  s.constraints.enabled = true;
  s.constraints.tilt_rad = 0.2;
  s.horizon = 12;
  s.max_iterations = 100;
  NmpcController c;
  // Rotors that do not stop: at W = 0 the gyroscopic term's sqrt has no derivative (and central
  // differences across 0 would measure a kink), so the lower bound is 0.5 W_H.
  VehicleParams v;
  v.omega_min_radps = 0.5 * v.hoverSpeed();
  c.configure(s, v);
  ReferenceSettings ref;
  ref.type = ReferenceType::kSetpoint;
  ref.setpoint.position_m = {3, 0, 0};
  const State x = State::Zero();
  NmpcMemory mem;
  ControlCounters counters;
  c.sample(x, 0, ref, mem, counters);
  // Gauss-Newton converges linearly where the residual is not 0: 1e-8 after 100 iterations.
  ASSERT_LT(mem.stats.step_norm, 1e-8) << "converged in " << mem.stats.iterations;
  ASSERT_GT(mem.stats.active, 0) << "the tilt bound should bind";
  const Eigen::MatrixXd u = mem.u;
  const double h = 1e-6;
  Eigen::VectorXd grad(u.size());
  for (Eigen::Index i = 0; i < u.size(); ++i) {
    Eigen::MatrixXd up = u, um = u;
    up.data()[i] += h;
    um.data()[i] -= h;
    grad[i] = (c.cost(x, 0, ref, up) - c.cost(x, 0, ref, um)) / (4 * h);
  }
  const Eigen::VectorXd rhs =
      c.lastBoundMultipliers() + c.lastRows().transpose() * c.lastRowMultipliers();
  const double scale = grad.lpNorm<Eigen::Infinity>();
  EXPECT_LT((grad - rhs).lpNorm<Eigen::Infinity>(), 1e-6 * scale)
      << "after " << mem.stats.iterations << " iterations, last step " << mem.stats.step_norm;
  // The converged plan's own angles (the nonlinear model) respect the bound.
  State xk = x;
  for (int k = 0; k < s.horizon; ++k) {
    xk = c.model().step(xk, u.col(k), s.dt_s, s.rk4_steps);
    EXPECT_LE(std::abs(xk[ix::phi]), 0.2 + 1e-9) << k;
    EXPECT_LE(std::abs(xk[ix::theta]), 0.2 + 1e-9) << k;
  }
}

TEST(Nmpc, FliesEveryReferenceOfThePresets) {
  // Nominal plant (the model is exact up to RK4): after the first half the NMPC tracks every
  // reference type to about a millimetre or better (measured with the default weights: circle
  // 6.4e-6 m, helix 5.7e-5, figure-eight 1.4e-4, waypoints 1.4e-4, set point 7.4e-7, the
  // imported spiral 1.1e-3 m, whose heading turns with the reference); 2e-3 m leaves a margin.
  for (const char* name :
       {"mpc-circle", "mpc-helix", "mpc-figure8", "mpc-waypoints", "mpc-csv", "mpc-setpoint"}) {
    SCOPED_TRACE(name);
    // 20 s of each (the last half starts after every transient; the run is 7x slower under
    // the sanitizers).
    Simulation sim(applyOverrides(nmpcScenario(name), {"duration=20"}));
    sim.run();
    ASSERT_EQ(sim.status(), RunStatus::kFinished) << sim.reason();
    const Summary sum = summarize(sim, 0);
    EXPECT_LT(sum.rmse_pos_last_half, 2e-3);
    EXPECT_GT(sim.counters().mpc_steps, 0);
  }
}

TEST(Nmpc, ConstraintsHoldAtEverySample) {
  // mpc-setpoint's 12 m step under a 0.3 rad tilt bound, a 320 rad/s rotor limit and a 0.5 N
  // per sample thrust-rate bound: the RTI's moves stay in the rotor box at every sample (no
  // rotor is ever clamped), consecutive U1 moves differ by <= 0.5 N, and the flown angles stay
  // within the bound (the bound acts on the predicted states at the sample instants; between
  // them the attitude may pass it by what one interval adds: 0.01 rad measured).
  Scenario s = nmpcScenario("mpc-setpoint");
  s.vehicle.omega_max_radps = 320;
  s.nmpc.constraints.tilt_rad = 0.3;
  s.nmpc.constraints.move_rate[0] = 0.5;
  Simulation sim(s);
  sim.run();
  ASSERT_EQ(sim.status(), RunStatus::kFinished) << sim.reason();
  EXPECT_EQ(sim.rotorClampCount(), 0);
  double max_tilt = 0, max_dU1 = 0, U1_prev = NAN;
  const long n = std::lround(s.nmpc.dt_s / s.attitude.period_s);
  for (std::size_t i = 0; i < sim.log().size(); ++i) {
    const Sample& smp = sim.log()[i];
    max_tilt = std::max({max_tilt, std::abs(smp.s[ix::phi]), std::abs(smp.s[ix::theta])});
    if (std::lround(smp.t / s.attitude.period_s) % n == 0) {
      if (!std::isnan(U1_prev)) max_dU1 = std::max(max_dU1, std::abs(smp.U[0] - U1_prev));
      U1_prev = smp.U[0];
    }
  }
  EXPECT_LE(max_tilt, 0.3 + 0.02);
  EXPECT_LE(max_dU1, 0.5 + 1e-9);
  const Summary sum = summarize(sim, 0);
  EXPECT_LT(sum.rmse_pos_last_half, 1e-2);
}

TEST(Nmpc, SameScenarioSameFlight) {
  const Scenario s = applyOverrides(nmpcScenario("mpc-figure8"), {"duration=5"});
  Simulation a(s), b(s);
  a.run();
  b.run();
  ASSERT_EQ(a.log().size(), b.log().size());
  for (std::size_t i = 0; i < a.log().size(); ++i)
    ASSERT_EQ(a.log()[i].s, b.log()[i].s) << "row " << i;
}

TEST(Nmpc, TheDisturbanceObserverRemovesTheOffsetOfAModelMismatch) {
  // The circle with a plant the NMPC does not know: mass +30 %, drag 0.3 N s/m per axis, a
  // 1.5 m/s wind. Without a disturbance model the prediction misses ~3 m/s^2 of acceleration and
  // the last half (10-20 s) is 0.27 m off (measured); with the acceleration-step observer 1.8 mm.
  // On the nominal plant the observer changes nothing measurable (same RMSE to 1e-9 m).
  Scenario s = applyOverrides(nmpcScenario("mpc-circle"), {"duration=20"});
  s.plant.mass_kg = 1.3;
  s.plant.drag_Nspm = Eigen::Vector3d::Constant(0.3);
  s.environment.wind_constant_mps = {1.5, 0, 0};
  auto lastHalf = [](const Scenario& sc) {
    Simulation sim(sc);
    sim.run();
    EXPECT_EQ(sim.status(), RunStatus::kFinished) << sim.reason();
    return summarize(sim, 0).rmse_pos_last_half.value_or(NAN);
  };
  const double plain = lastHalf(s);
  s.nmpc.disturbance_model = DisturbanceModel::kInputStep;
  const double offset_free = lastHalf(s);
  EXPECT_GT(plain, 0.1);
  EXPECT_LT(offset_free, 5e-3);
  Scenario nominal = applyOverrides(nmpcScenario("mpc-circle"), {"duration=20"});
  const double n0 = lastHalf(nominal);
  nominal.nmpc.disturbance_model = DisturbanceModel::kInputStep;
  EXPECT_NEAR(lastHalf(nominal), n0, 1e-9);
}

TEST(Nmpc, FirstMoveOfASmallStepApproachesTheLinearisedLaw) {
  // For a small offset from hover the converged NMPC's first move is the linear MPC's
  // (--analyze's K, the unconstrained law of the program linearised at hover) up to terms of
  // second order: the relative difference falls about tenfold when the offset does.
  Scenario sc = nmpcScenario("mpc-setpoint");
  sc.nmpc.constraints.enabled = false;
  sc.reference.setpoint.position_m = {0, 0, 2};
  const Analysis a = analyze(sc);
  ASSERT_TRUE(a.has_nmpc);
  NmpcSettings s = converging(sc.nmpc);
  s.max_iterations = 50;
  NmpcController c;
  c.configure(s, sc.vehicle);
  double previous = 0;
  for (const double step : {1e-2, 1e-3}) {
    State x = State::Zero();
    x[ix::x] = step;
    x[ix::y] = -0.5 * step;
    x[ix::z] = 2 + 0.3 * step;
    State dx = x;
    dx[ix::z] -= 2;  // the offset from the hover point
    NmpcMemory mem;
    ControlCounters counters;
    c.sample(x, 0, sc.reference, mem, counters);
    const Vec4 nonlinear = mem.u.col(0) - Vec4::Ones();
    const Vec4 linear = a.nmpc.K * dx;
    const double rel = (nonlinear - linear).norm() / linear.norm();
    SCOPED_TRACE(step);
    EXPECT_LT(rel, step < 5e-3 ? 2e-3 : 2e-2);
    if (previous > 0) {
      EXPECT_LT(rel, previous / 5);
    }
    previous = rel;
  }
}
