// E-SSPC (§4.2): the closed-form law against a direct minimisation of J built independently,
// and the precomputed fast path against the textbook one.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "quadtrack/esspc.h"

using namespace quadtrack;

namespace {
/// J of (4.11)/(4.15) by rolling the model forward move by move (no H, P or F matrices).
template <int NX, int NU>
double costByRollout(const Esspc<NX, NU>& mpc, double beta, const Eigen::Matrix<double, NX, 1>& x0,
                     const Eigen::VectorXd& U, const Eigen::VectorXd& Xr, const Eigen::VectorXd& Ur,
                     const Eigen::Matrix<double, NX, 1>& xr_hp,
                     const Eigen::Matrix<double, NX, 1>& q, const Eigen::Matrix<double, NU, 1>& r,
                     const Eigen::Matrix<double, NX, 1>& g) {
  Eigen::Matrix<double, NX, 1> x = x0;
  double J = 0;
  for (int j = 0; j < mpc.hp(); ++j) {
    const int move = std::min(j, mpc.hc() - 1);  // moves after hc-1 are held
    x = mpc.A() * x + beta * mpc.B0() * U.segment<NU>(NU * move);
    const Eigen::Matrix<double, NX, 1> e = x - Xr.segment<NX>(NX * j);
    J += e.dot(q.cwiseProduct(e));
  }
  for (int j = 0; j < mpc.hc(); ++j) {
    const Eigen::Matrix<double, NU, 1> du = U.segment<NU>(NU * j) - Ur.segment<NU>(NU * j);
    J += du.dot(r.cwiseProduct(du));
  }
  const Eigen::Matrix<double, NX, 1> et = x - xr_hp;
  return J + et.dot(g.cwiseProduct(et));
}

template <int NX, int NU>
void checkRandomInstances(int hp, int hc, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0.1, 2.0), sym(-1.0, 1.0);
  for (int trial = 0; trial < 10; ++trial) {
    const double dt = 0.01 + 0.1 * uni(rng);
    Eigen::Matrix<double, NX, NX> A = Eigen::Matrix<double, NX, NX>::Identity();
    Eigen::Matrix<double, NX, NU> B0 = Eigen::Matrix<double, NX, NU>::Zero();
    for (int i = 0; i < NX / 2; ++i) {
      A(2 * i, 2 * i + 1) = dt;
      B0(2 * i + 1, i % NU) = 1;
    }
    Eigen::Matrix<double, NX, 1> q, g, x0, xr_hp;
    Eigen::Matrix<double, NU, 1> r;
    for (int i = 0; i < NX; ++i) {
      q[i] = uni(rng) * 20;
      g[i] = uni(rng) * 50;
      x0[i] = sym(rng);
      xr_hp[i] = sym(rng);
    }
    for (int i = 0; i < NU; ++i)
      r[i] = uni(rng);
    Esspc<NX, NU> mpc;
    mpc.configure(A, B0, hp, hc, q, r, g);
    const double beta = dt * uni(rng) * 10;
    Eigen::VectorXd Xr(NX * hp), Ur(NU * hc);
    for (int i = 0; i < Xr.size(); ++i)
      Xr[i] = sym(rng);
    for (int i = 0; i < Ur.size(); ++i)
      Ur[i] = sym(rng);

    // Direct minimisation: J is quadratic in U, so its gradient and Hessian follow exactly
    // from finite differences with unit steps; the minimiser solves Hess dU = -grad.
    const int n = NU * hc;
    auto J = [&](const Eigen::VectorXd& U) {
      return costByRollout(mpc, beta, x0, U, Xr, Ur, xr_hp, q, r, g);
    };
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
    const double J0 = J(zero);
    Eigen::VectorXd grad(n), Jp(n);
    Eigen::MatrixXd Hess(n, n);
    for (int i = 0; i < n; ++i) {
      const Eigen::VectorXd ei = Eigen::VectorXd::Unit(n, i);
      Jp[i] = J(ei);
      grad[i] = 0.5 * (Jp[i] - J(-ei));
    }
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        Hess(i, j) =
            J(Eigen::VectorXd::Unit(n, i) + Eigen::VectorXd::Unit(n, j)) - Jp[i] - Jp[j] + J0;
    const Eigen::VectorXd U_direct = Hess.ldlt().solve(-grad);

    const Eigen::VectorXd U_plain = mpc.solvePlain(beta, x0, Xr, Ur, xr_hp);
    const double scale = std::max(1.0, U_direct.norm());
    EXPECT_LT((U_plain - U_direct).norm() / scale, 1e-6) << "trial " << trial;
    // The closed form is a minimum: nudging it in any direction increases J.
    for (int i = 0; i < n; ++i)
      EXPECT_GE(J(U_plain + 1e-3 * Eigen::VectorXd::Unit(n, i)), J(U_plain)) << "dir " << i;

    // Fast path (eigen-decomposition, first move only) equals the plain solve.
    const auto u_fast = mpc.firstMove(beta, x0, Xr, Ur, xr_hp);
    EXPECT_LT((u_fast - U_plain.head<NU>()).norm() / scale, 1e-10) << "trial " << trial;
    const auto u_fast0 = mpc.firstMove(beta, x0);
    const Eigen::VectorXd U0 =
        mpc.solvePlain(beta, x0, Eigen::VectorXd::Zero(NX * hp), Eigen::VectorXd::Zero(n),
                       Eigen::Matrix<double, NX, 1>::Zero());
    EXPECT_LT((u_fast0 - U0.head<NU>()).norm() / std::max(1.0, U0.norm()), 1e-10);

    // The constrained problem's terms (qpTerms, docs/model.md §13.6): J J' is the inverse of
    // the Hessian H = beta^2 S0 + R (qpHessian), and the unconstrained minimiser of
    // 1/2 U' H U + f' U, -J J' f, is the closed form. Tolerances: rounding of a well-scaled
    // n x n product and inverse (n <= 36), far above the ~1e-14 reached here.
    Eigen::MatrixXd Jq, H;
    Eigen::VectorXd f;
    mpc.qpTerms(beta, x0, Xr, Ur, xr_hp, Jq, f);
    mpc.qpHessian(beta, H);
    EXPECT_LT((Jq * Jq.transpose() * H - Eigen::MatrixXd::Identity(n, n)).norm(), 1e-9)
        << "trial " << trial;
    EXPECT_LT((-(Jq * (Jq.transpose() * f)) - U_plain).norm() / scale, 1e-9) << "trial " << trial;
    mpc.qpTerms(beta, x0, Jq, f);  // the zero reference vectors
    EXPECT_LT((-(Jq * (Jq.transpose() * f)) - U0).norm() / std::max(1.0, U0.norm()), 1e-9);
  }
}
}  // namespace

TEST(Esspc, ClosedFormEqualsDirectMinimisationZSubsystem) {
  checkRandomInstances<2, 1>(18, 18, 1);
}
TEST(Esspc, ClosedFormEqualsDirectMinimisationXySubsystem) {
  checkRandomInstances<4, 2>(18, 18, 2);
}
TEST(Esspc, ControlHorizonShorterThanPredictionHoldsTheLastMove) {
  checkRandomInstances<2, 1>(12, 4, 3);
  checkRandomInstances<4, 2>(10, 1, 4);
}

TEST(Esspc, PredictionMatricesMatchTheThesis) {
  // P = [A; A^2; ...], H(i, j) = A^(i-1-j) B for j < i (4.10)/(4.11), hp = hc = 3.
  Eigen::Matrix2d A;
  A << 1, 0.1, 0, 1;
  const Eigen::Vector2d B(0, 1);
  Esspc<2, 1> mpc;
  mpc.configure(A, B, 3, 3, Eigen::Vector2d(1, 1), Eigen::Matrix<double, 1, 1>(1),
                Eigen::Vector2d(1, 1));
  EXPECT_LT((mpc.P().block<2, 2>(4, 0) - A * A * A).norm(), 1e-15);
  EXPECT_LT((mpc.H0().block<2, 1>(4, 0) - A * A * B).norm(), 1e-15);
  EXPECT_LT((mpc.H0().block<2, 1>(2, 1) - B).norm(), 1e-15);
  EXPECT_EQ((mpc.H0().block<2, 1>(0, 1).norm()), 0.0);  // causal: no effect before the move
}
