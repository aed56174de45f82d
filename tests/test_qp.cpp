// The dense QP solver of the constrained E-SSPC (quadtrack/qp.h), checked against the KKT
// conditions and against a brute-force solve on random instances, and against the closed form
// when no constraint is active.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "quadtrack/latency.h"
#include "quadtrack/qp.h"

using namespace quadtrack;
using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

struct Instance {
  Mat H, C;
  Vec f, lb, ub;
};

/// A random strictly convex QP with m two-sided rows, some one-sided; feasible by
/// construction (the bounds bracket C x0 for a random x0).
Instance randomInstance(std::mt19937& rng, int n, int m) {
  std::normal_distribution<double> N(0, 1);
  std::uniform_real_distribution<double> U(0.05, 1.5);
  Instance in;
  Mat A(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      A(i, j) = N(rng);
  in.H = A * A.transpose() + 0.1 * Mat::Identity(n, n);
  in.f.resize(n);
  for (int i = 0; i < n; ++i)
    in.f[i] = 3 * N(rng);
  in.C.resize(m, n);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j)
      in.C(i, j) = N(rng);
  Vec x0(n);
  for (int i = 0; i < n; ++i)
    x0[i] = 0.3 * N(rng);
  const Vec c0 = in.C * x0;
  in.lb.resize(m);
  in.ub.resize(m);
  for (int i = 0; i < m; ++i) {
    in.lb[i] = c0[i] - U(rng);
    in.ub[i] = c0[i] + U(rng);
    if (i % 4 == 1) in.lb[i] = -kInf;
    if (i % 4 == 2) in.ub[i] = kInf;
  }
  return in;
}

double objective(const Instance& in, const Vec& x) {
  return 0.5 * x.dot(in.H * x) + in.f.dot(x);
}

/// Every subset of the 2m inequalities taken as equalities (when its rows are independent):
/// the feasible candidate with the lowest objective.
Vec bruteForce(const Instance& in) {
  const int n = static_cast<int>(in.H.rows()), m = static_cast<int>(in.C.rows());
  double best = kInf;
  Vec best_x;
  for (int mask = 0; mask < (1 << (2 * m)); ++mask) {
    std::vector<int> rows;
    std::vector<double> rhs;
    bool ok = true;
    for (int k = 0; k < 2 * m && ok; ++k) {
      if (!(mask & (1 << k))) continue;
      const int row = k % m;
      const double b = k < m ? in.lb[row] : in.ub[row];
      if (std::isinf(b)) ok = false;
      for (int r : rows)
        ok = ok && r != row;
      rows.push_back(row);
      rhs.push_back(b);
    }
    if (!ok || static_cast<int>(rows.size()) > n) continue;
    const int a = static_cast<int>(rows.size());
    Mat K = Mat::Zero(n + a, n + a);
    Vec b = Vec::Zero(n + a);
    K.topLeftCorner(n, n) = in.H;
    b.head(n) = -in.f;
    for (int i = 0; i < a; ++i) {
      K.block(n + i, 0, 1, n) = in.C.row(rows[i]);
      K.block(0, n + i, n, 1) = in.C.row(rows[i]).transpose();
      b[n + i] = rhs[i];
    }
    Eigen::FullPivLU<Mat> lu(K);
    if (lu.rank() < n + a) continue;
    const Vec sol = lu.solve(b);
    const Vec x = sol.head(n);
    const Vec c = in.C * x;
    bool feasible = true;
    for (int i = 0; i < m; ++i)
      feasible = feasible && c[i] >= in.lb[i] - 1e-9 && c[i] <= in.ub[i] + 1e-9;
    if (feasible && objective(in, x) < best) {
      best = objective(in, x);
      best_x = x;
    }
  }
  return best_x;
}
}  // namespace

TEST(Qp, WithoutActiveConstraintsItIsTheClosedForm) {
  std::mt19937 rng(3);
  Instance in = randomInstance(rng, 6, 4);
  in.lb.setConstant(-1e6);
  in.ub.setConstant(1e6);
  QpSolver qp;
  Vec x;
  const QpResult r = qp.solveWithHessian(in.H, in.f, in.C, in.lb, in.ub, x);
  EXPECT_EQ(r.status, QpStatus::kSolved);
  EXPECT_EQ(r.active, 0);
  const Vec closed = -in.H.ldlt().solve(in.f);
  EXPECT_LT((x - closed).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Qp, RandomInstancesMeetTheKktConditions) {
  // Stationarity H x + f = C' lambda, primal feasibility, dual feasibility (lambda >= 0 on a
  // lower bound, <= 0 on an upper one) and complementarity, to 1e-8 relative.
  std::mt19937 rng(11);
  QpSolver qp;
  int active_total = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 2 + trial % 12, m = 1 + (trial * 7) % 20;
    const Instance in = randomInstance(rng, n, m);
    Vec x;
    const QpResult r = qp.solveWithHessian(in.H, in.f, in.C, in.lb, in.ub, x);
    ASSERT_EQ(r.status, QpStatus::kSolved) << "trial " << trial;
    active_total += r.active;
    const Vec& lam = qp.multipliers();
    const Vec grad = in.H * x + in.f - in.C.transpose() * lam;
    const double scale = 1 + in.f.cwiseAbs().maxCoeff();
    EXPECT_LT(grad.cwiseAbs().maxCoeff(), 1e-8 * scale) << "stationarity, trial " << trial;
    const Vec c = in.C * x;
    for (int i = 0; i < m; ++i) {
      EXPECT_GE(c[i], in.lb[i] - 1e-8) << trial;
      EXPECT_LE(c[i], in.ub[i] + 1e-8) << trial;
      if (lam[i] > 1e-9) {
        EXPECT_NEAR(c[i], in.lb[i], 1e-8) << "complementarity " << trial;
      }
      if (lam[i] < -1e-9) {
        EXPECT_NEAR(c[i], in.ub[i], 1e-8) << "complementarity " << trial;
      }
    }
  }
  EXPECT_GT(active_total, 300) << "the instances do activate constraints";
}

TEST(Qp, RandomSmallInstancesEqualABruteForceSolve) {
  std::mt19937 rng(5);
  QpSolver qp;
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 2 + trial % 3, m = 2 + trial % 4;
    const Instance in = randomInstance(rng, n, m);
    Vec x;
    ASSERT_EQ(qp.solveWithHessian(in.H, in.f, in.C, in.lb, in.ub, x).status, QpStatus::kSolved);
    const Vec ref = bruteForce(in);
    ASSERT_EQ(ref.size(), n) << "trial " << trial;
    EXPECT_LT((x - ref).cwiseAbs().maxCoeff(), 1e-7) << "trial " << trial;
  }
}

TEST(Qp, ContradictoryBoundsAreReportedInfeasible) {
  // x0 >= 1 and x0 + 0 x1 <= 0 (two rows of one variable).
  Mat H = Mat::Identity(2, 2), C(2, 2);
  C << 1, 0, 1, 0;
  Vec f = Vec::Zero(2), lb(2), ub(2), x;
  lb << 1, -kInf;
  ub << kInf, 0;
  QpSolver qp;
  EXPECT_EQ(qp.solveWithHessian(H, f, C, lb, ub, x).status, QpStatus::kInfeasible);
}

TEST(Qp, AnyFactorOfTheInverseHessianGivesTheSameSolution) {
  // J from an eigendecomposition (J J' = H^-1, not triangular): what the E-SSPC passes.
  std::mt19937 rng(9);
  const Instance in = randomInstance(rng, 8, 10);
  Eigen::SelfAdjointEigenSolver<Mat> es(in.H);
  const Mat J = es.eigenvectors() * es.eigenvalues().cwiseInverse().cwiseSqrt().asDiagonal();
  QpSolver qp;
  Vec a, b;
  ASSERT_EQ(qp.solveWithHessian(in.H, in.f, in.C, in.lb, in.ub, a).status, QpStatus::kSolved);
  ASSERT_EQ(qp.solve(J, in.f, in.C, in.lb, in.ub, b).status, QpStatus::kSolved);
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-10);
}

// ---------------------------------------------------------------------------------------------
// Bounds only: the primal active-set solver (BoxQpSolver), checked against the dual method on
// C = I, the KKT conditions, a brute force, and for what its warm start promises.

namespace {
/// A random box QP: the unconstrained minimum lies outside the box in many coordinates (f is
/// large against the box), some bounds one-sided or absent.
Instance randomBox(std::mt19937& rng, int n) {
  Instance in = randomInstance(rng, n, n);
  in.C = Mat::Identity(n, n);
  std::uniform_real_distribution<double> U(0.05, 1.0);
  for (int i = 0; i < n; ++i) {
    in.lb[i] = -U(rng);
    in.ub[i] = U(rng);
    if (i % 5 == 1) in.lb[i] = -kInf;
    if (i % 5 == 2) in.ub[i] = kInf;
    if (i % 7 == 3) in.lb[i] = in.ub[i] = 0.25;  // fixed
  }
  return in;
}
}  // namespace

TEST(BoxQp, RandomInstancesEqualTheDualMethodAndMeetKkt) {
  // 300 instances of n = 4..36 (36 = the x-y subsystem's moves at hc = 18). Tolerances: the
  // two methods solve the same strictly convex problem, so they agree to rounding (1e-9);
  // stationarity H x + f = lambda holds to 1e-9 and complementarity exactly (a free variable
  // has no multiplier, a held one sits at its bound).
  std::mt19937 rng(11);
  QpSolver dual;
  BoxQpSolver box;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 4 + trial % 33;
    const Instance in = randomBox(rng, n);
    Vec xd(n), xb = Vec::Zero(n);
    ASSERT_EQ(dual.solveWithHessian(in.H, in.f, in.C, in.lb, in.ub, xd).status, QpStatus::kSolved);
    BoxQpSolver::ActiveSet active;
    const QpResult r = box.solve(in.H, in.f, in.lb, in.ub, xb, active);
    ASSERT_EQ(r.status, QpStatus::kSolved) << "trial " << trial;
    EXPECT_LT((xb - xd).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    const Vec g = in.H * xb + in.f;
    EXPECT_LT((g - box.multipliers()).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    for (int i = 0; i < n; ++i) {
      EXPECT_GE(xb[i], in.lb[i]);
      EXPECT_LE(xb[i], in.ub[i]);
      if (active[i] == 0) {
        EXPECT_EQ(box.multipliers()[i], 0);
      } else {
        EXPECT_EQ(xb[i], active[i] < 0 ? in.lb[i] : in.ub[i]);
        if (in.lb[i] != in.ub[i]) {
          if (active[i] < 0) {
            EXPECT_GE(box.multipliers()[i], -1e-9) << "trial " << trial << " i " << i;
          } else {
            EXPECT_LE(box.multipliers()[i], 1e-9) << "trial " << trial << " i " << i;
          }
        }
      }
    }
  }
}

TEST(BoxQp, RandomSmallInstancesEqualABruteForceSolve) {
  std::mt19937 rng(12);
  BoxQpSolver box;
  for (int trial = 0; trial < 200; ++trial) {
    const Instance in = randomBox(rng, 2 + trial % 4);
    const Vec ref = bruteForce(in);
    ASSERT_GT(ref.size(), 0);
    Vec x = Vec::Zero(ref.size());
    BoxQpSolver::ActiveSet active;
    ASSERT_EQ(box.solve(in.H, in.f, in.lb, in.ub, x, active).status, QpStatus::kSolved);
    EXPECT_LT((x - ref).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
  }
}

TEST(BoxQp, AWarmStartChangesTheWorkNotTheAnswer) {
  // From the solution's own active set: no iteration, the same active set and the same
  // solution; from a wrong guess (every variable at its upper bound): the same after more
  // iterations. "The same" is to rounding (1e-12 relative): the factor is updated along
  // different paths.
  std::mt19937 rng(13);
  BoxQpSolver box;
  for (int trial = 0; trial < 100; ++trial) {
    const int n = 6 + trial % 31;
    const Instance in = randomBox(rng, n);
    Vec cold = Vec::Zero(n);
    BoxQpSolver::ActiveSet a_cold;
    const QpResult rc = box.solve(in.H, in.f, in.lb, in.ub, cold, a_cold);
    ASSERT_EQ(rc.status, QpStatus::kSolved);
    const double tol = 1e-12 * (1 + cold.cwiseAbs().maxCoeff()) * in.H.norm();

    Vec warm = Vec::Zero(n);
    BoxQpSolver::ActiveSet a_warm = a_cold;
    const QpResult rw = box.solve(in.H, in.f, in.lb, in.ub, warm, a_warm);
    EXPECT_EQ(rw.iterations, 0) << "trial " << trial;
    EXPECT_EQ(a_warm, a_cold) << "trial " << trial;
    EXPECT_LT((warm - cold).cwiseAbs().maxCoeff(), tol) << "trial " << trial;

    Vec wrong = Vec::Zero(n);
    BoxQpSolver::ActiveSet a_wrong = BoxQpSolver::ActiveSet::Ones(n);
    const QpResult rr = box.solve(in.H, in.f, in.lb, in.ub, wrong, a_wrong);
    ASSERT_EQ(rr.status, QpStatus::kSolved);
    EXPECT_EQ(a_wrong, a_cold) << "trial " << trial;
    EXPECT_LT((wrong - cold).cwiseAbs().maxCoeff(), tol) << "trial " << trial;
  }
}

TEST(BoxQp, WithoutActiveBoundsItIsTheClosedForm) {
  std::mt19937 rng(14);
  const Instance in = randomInstance(rng, 12, 1);
  const Vec x_star = -in.H.llt().solve(in.f);
  const Vec lb = Vec::Constant(12, -1e3), ub = Vec::Constant(12, 1e3);
  Vec x = Vec::Zero(12);
  BoxQpSolver box;
  BoxQpSolver::ActiveSet active;
  const QpResult r = box.solve(in.H, in.f, lb, ub, x, active);
  EXPECT_EQ(r.status, QpStatus::kSolved);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(r.active, 0);
  EXPECT_LT((x - x_star).cwiseAbs().maxCoeff(), 1e-12 * (1 + x_star.cwiseAbs().maxCoeff()));
}

TEST(BoxQp, AnEmptyBoxIsInfeasibleAndTheLimitReturnsAFeasiblePoint) {
  std::mt19937 rng(15);
  Instance in = randomBox(rng, 20);
  BoxQpSolver box;
  Vec x = Vec::Zero(20);
  BoxQpSolver::ActiveSet active;
  Vec lb = in.lb;
  lb[4] = in.ub[4] + 0.1;
  EXPECT_EQ(box.solve(in.H, in.f, lb, in.ub, x, active).status, QpStatus::kInfeasible);

  // A cap of one change: not optimal, but every iterate of the primal method is in the box.
  box.setIterationLimit(1);
  active.resize(0);
  x.setZero();
  const QpResult r = box.solve(in.H, in.f, in.lb, in.ub, x, active);
  ASSERT_EQ(r.status, QpStatus::kIterationLimit);
  for (int i = 0; i < 20; ++i) {
    EXPECT_GE(x[i], in.lb[i]);
    EXPECT_LE(x[i], in.ub[i]);
  }
}

TEST(LatencyHistogram, PercentilesAreWithinOnePercentOfTheOrderStatistics) {
  // 1e5 log-normal durations around 5 us: the nearest-rank p50/p99 of the sorted sample and
  // the histogram's agree within its 1 % bins; max is exact; merging two halves is the whole.
  std::mt19937 rng(3);
  std::lognormal_distribution<double> d(std::log(5000.0), 1.0);
  std::vector<double> v(100000);
  LatencyHistogram all, a, b;
  for (std::size_t i = 0; i < v.size(); ++i) {
    v[i] = d(rng);
    all.add(v[i]);
    (i % 2 ? a : b).add(v[i]);
  }
  a.merge(b);
  std::vector<double> sorted = v;
  std::sort(sorted.begin(), sorted.end());
  for (double q : {0.5, 0.9, 0.99}) {
    const double exact = sorted[static_cast<std::size_t>(std::ceil(q * v.size())) - 1];
    EXPECT_NEAR(all.quantileNs(q), exact, 0.01 * exact) << q;
    EXPECT_EQ(a.quantileNs(q), all.quantileNs(q)) << q;
  }
  EXPECT_EQ(all.maxNs(), sorted.back());
  EXPECT_EQ(all.count(), 100000);
  EXPECT_EQ(LatencyHistogram().quantileNs(0.5), 0);
}
