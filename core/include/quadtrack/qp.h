#pragma once
/// \file qp.h
/// A small dense convex QP solver for the constrained E-SSPC (docs/model.md §13.6):
///   minimise 1/2 x' H x + f' x   subject to   lb <= C x <= ub   (row by row; +-inf = no bound)
/// with H symmetric positive definite. Debian 12 packages no QP solver, so this is the dual
/// active-set method of Goldfarb & Idnani (Math. Programming 27, 1983): it starts from the
/// unconstrained minimum, adds the most violated constraint, and keeps the dual feasible, so it
/// needs no feasible starting point and ends in a finite number of steps. It works on a factor
/// J with J J' = H^-1 (J = L^-T from a Cholesky factor, or any other, e.g. from an
/// eigendecomposition that the caller keeps), updated by Givens rotations as constraints enter
/// and leave. Sized once (reserve()); solve() does not allocate below the reserved sizes.

#include <Eigen/Core>
#include <vector>

namespace quadtrack {

enum class QpStatus {
  kSolved,          ///< optimal within the tolerance
  kIterationLimit,  ///< stopped at the cap; x is the last (dual feasible) iterate
  kInfeasible,      ///< no x satisfies the constraints
};
const char* toString(QpStatus s);

struct QpResult {
  QpStatus status = QpStatus::kSolved;
  int iterations = 0;  ///< constraints added or dropped
  int active = 0;      ///< constraints active at the end
};

class QpSolver {
 public:
  using Mat = Eigen::MatrixXd;
  using Vec = Eigen::VectorXd;

  /// Sizes the work space for n variables and m two-sided constraint rows.
  void reserve(int n, int m);
  /// Cap on additions and drops per solve (default 10 (n + 2m) + 10).
  void setIterationLimit(int k) { max_iter_ = k; }

  /// Solves with a factor J of the inverse Hessian (J J' = H^-1, n x n). C is m x n; lb, ub
  /// have m entries (lb = -inf or ub = +inf for one-sided rows). x receives the solution.
  QpResult solve(const Mat& J, const Vec& f, const Mat& C, const Vec& lb, const Vec& ub, Vec& x);
  /// The same from H itself (Cholesky H = L L', J = L^-T). Returns kInfeasible when H is not
  /// positive definite (an invariant violation for the callers in QuadTrack).
  QpResult solveWithHessian(const Mat& H, const Vec& f, const Mat& C, const Vec& lb, const Vec& ub,
                            Vec& x);

  /// Lagrange multipliers of the rows at the last solution (>= 0 on a lower bound, <= 0 on an
  /// upper bound, 0 when inactive): H x + f = C' lambda. For the KKT tests.
  const Vec& multipliers() const { return lambda_; }

 private:
  bool addConstraint(const Eigen::Ref<const Vec>& np, int q);
  void dropConstraint(int l, int q);

  int n_ = 0, m_ = 0, max_iter_ = -1;
  Mat J_, R_;
  Vec d_, z_, r_, u_, lambda_, np_, row_norm_, cx_;
  std::vector<int> active_;  // signed row ids: +(i+1) lower bound of row i, -(i+1) upper
  std::vector<char> is_active_;
  Mat L_;  // Cholesky work for solveWithHessian
};

}  // namespace quadtrack
