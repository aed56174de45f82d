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
///
/// BoxQpSolver is the special case the E-SSPC meets most: bounds on the variables only
/// (lb <= x <= ub), solved by a primal active-set method that can be warm-started from the
/// previous sample's active set, which the dual method cannot use (docs/model.md §13.6).

#include <Eigen/Core>
#include <vector>

namespace quadtrack {

enum class QpStatus {
  kSolved,          ///< optimal within the tolerance
  kIterationLimit,  ///< stopped at the cap; x is the last (dual feasible) iterate
  kInfeasible,      ///< no x satisfies the constraints
  kSoftened,        ///< infeasible as posed; solved with the lower-priority rows relaxed
                    ///< (set by the caller that relaxed them, never by the solvers)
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

/// minimise 1/2 x' H x + f' x subject to lb <= x <= ub (entries may be -inf / +inf), H symmetric
/// positive definite, by a primal active-set method: every variable is free or held at one of
/// its bounds; each iteration solves the free variables' Newton system (a Cholesky factor of
/// H_FF), steps towards it until a free variable meets a bound (which it then holds), and when
/// the step is whole releases the held variable whose multiplier has the wrong sign. Every
/// iterate is feasible, so an iteration limit still returns a feasible point. The factor is
/// updated, not recomputed, as variables are held and freed (O(n^2) per change), so a warm
/// start that guesses the active set right costs one factorisation of H_FF and one solve.
class BoxQpSolver {
 public:
  using Mat = Eigen::MatrixXd;
  using Vec = Eigen::VectorXd;
  /// Which bound holds a variable in the active set: -1 lower, +1 upper, 0 free.
  using ActiveSet = Eigen::Matrix<signed char, Eigen::Dynamic, 1>;

  void reserve(int n);
  /// Cap on active-set changes per solve (default 10 n + 10).
  void setIterationLimit(int k) { max_iter_ = k; }

  /// Solves from the guess `active` (n entries; a bound that is infinite is treated as free).
  /// Free variables start from x clipped to the box. A guess with every variable free (or an
  /// empty one) starts from the unconstrained minimum instead: done if it is in the box, else
  /// its projection onto the box is the guess. J (J J' = H^-1), when given, computes that
  /// minimum in O(n^2) without a factorisation. On return x is the solution and `active` its
  /// active set (the next warm start).
  QpResult solve(const Mat& H, const Vec& f, const Vec& lb, const Vec& ub, Vec& x,
                 ActiveSet& active, const Mat* J = nullptr);

  /// Multipliers: H x + f = lambda, lambda_i >= 0 on a lower bound, <= 0 on an upper, 0 free.
  const Vec& multipliers() const { return lambda_; }

 private:
  /// Cholesky factor of H restricted to free_ (nf x nf) into L_; false if not positive definite.
  bool factorFree(const Mat& H, int nf);
  /// Solves L L' y = rhs_ in place (first nf entries).
  void solveFree(int nf);
  /// Frees variable i: the factor grows by a row, O(nf^2); false if not positive definite.
  bool appendFree(const Mat& H, int i);
  /// Holds the variable at position a of free_: the factor loses a row, O(nf^2).
  void removeFree(int a);

  int n_ = 0, max_iter_ = -1;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> L_;
  Vec rhs_, lambda_, tmp_, g_;
  std::vector<int> free_;
};

}  // namespace quadtrack
