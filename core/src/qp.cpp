#include "quadtrack/qp.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>

namespace quadtrack {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

const char* toString(QpStatus s) {
  switch (s) {
    case QpStatus::kSolved:
      return "solved";
    case QpStatus::kIterationLimit:
      return "iteration_limit";
    case QpStatus::kInfeasible:
      return "infeasible";
    case QpStatus::kSoftened:
      return "softened";
  }
  return "?";
}

void QpSolver::reserve(int n, int m) {
  n_ = n;
  m_ = m;
  J_.resize(n, n);
  R_.resize(n, n);
  d_.resize(n);
  z_.resize(n);
  r_.resize(n);
  u_.resize(n + 1);
  np_.resize(n);
  lambda_.resize(m);
  row_norm_.resize(m);
  cx_.resize(m);
  active_.reserve(static_cast<std::size_t>(n) + 1);
  is_active_.assign(static_cast<std::size_t>(2 * m), 0);
  L_.resize(n, n);
}

bool QpSolver::addConstraint(const Eigen::Ref<const Vec>& np, int q) {
  // d = J' n_p; Givens rotations zero d(q+1..n-1) from the bottom, applied to J's columns, so
  // that J' N stays [R; 0] with the new column (d(0..q)) appended.
  d_.noalias() = J_.transpose() * np;
  for (int j = n_ - 1; j > q; --j) {
    const double a = d_[j - 1], b = d_[j];
    if (b == 0) continue;
    const double h = std::hypot(a, b), c = a / h, s = b / h;
    d_[j - 1] = h;
    d_[j] = 0;
    for (int k = 0; k < n_; ++k) {
      const double t1 = J_(k, j - 1), t2 = J_(k, j);
      J_(k, j - 1) = c * t1 + s * t2;
      J_(k, j) = -s * t1 + c * t2;
    }
  }
  R_.col(q).head(q + 1) = d_.head(q + 1);
  // A new normal in the span of the active ones cannot be added (its R entry vanishes).
  return std::abs(d_[q]) > 1e-12 * std::max(1.0, d_.head(q + 1).cwiseAbs().maxCoeff());
}

void QpSolver::dropConstraint(int l, int q) {
  // Remove column l of R (q columns in use), then restore the triangle with rotations of rows
  // j, j+1 (the same rotations of J's columns j, j+1 keep J' N = [R; 0]).
  for (int k = l; k < q - 1; ++k)
    R_.col(k).head(q) = R_.col(k + 1).head(q);
  R_.col(q - 1).setZero();
  for (int j = l; j < q - 1; ++j) {
    const double a = R_(j, j), b = R_(j + 1, j);
    if (b == 0) continue;
    const double h = std::hypot(a, b), c = a / h, s = b / h;
    for (int k = j; k < q - 1; ++k) {
      const double t1 = R_(j, k), t2 = R_(j + 1, k);
      R_(j, k) = c * t1 + s * t2;
      R_(j + 1, k) = -s * t1 + c * t2;
    }
    for (int k = 0; k < n_; ++k) {
      const double t1 = J_(k, j), t2 = J_(k, j + 1);
      J_(k, j) = c * t1 + s * t2;
      J_(k, j + 1) = -s * t1 + c * t2;
    }
  }
  R_.row(q - 1).setZero();
}

QpResult QpSolver::solveWithHessian(const Mat& H, const Vec& f, const Mat& C, const Vec& lb,
                                    const Vec& ub, Vec& x) {
  if (H.rows() != n_ || C.rows() != m_)
    reserve(static_cast<int>(H.rows()), static_cast<int>(C.rows()));
  Eigen::LLT<Mat> llt(H);
  if (llt.info() != Eigen::Success) return {QpStatus::kInfeasible, 0, 0};
  // J = L^-T: J J' = (L L')^-1 = H^-1.
  L_ = llt.matrixL();
  Mat J = Mat::Identity(n_, n_);
  L_.transpose().triangularView<Eigen::Upper>().solveInPlace(J);
  return solve(J, f, C, lb, ub, x);
}

QpResult QpSolver::solve(const Mat& J, const Vec& f, const Mat& C, const Vec& lb, const Vec& ub,
                         Vec& x) {
  const int n = static_cast<int>(J.rows()), m = static_cast<int>(C.rows());
  if (n != n_ || m != m_) reserve(n, m);
  const int max_iter = max_iter_ > 0 ? max_iter_ : 10 * (n + 2 * m) + 10;
  J_ = J;
  R_.setZero();
  active_.clear();
  std::fill(is_active_.begin(), is_active_.end(), 0);
  lambda_.setZero();
  // The unconstrained minimum x = -H^-1 f = -J J' f.
  d_.noalias() = J_.transpose() * f;
  x.noalias() = -J_ * d_;
  QpResult res;
  int q = 0;

  // Inequality k in [0, 2m): k < m is C_k x >= lb_k, k >= m is -C_{k-m} x >= -ub_{k-m}.
  auto slack = [&](int k) {
    return k < m ? C.row(k).dot(x) - lb[k] : ub[k - m] - C.row(k - m).dot(x);
  };
  auto bound = [&](int k) { return k < m ? lb[k] : ub[k - m]; };
  row_norm_ = C.rowwise().norm();

  for (;;) {
    // Step 1: the most violated inequality (scaled by its row norm), from one product C x.
    cx_.noalias() = C * x;
    int p = -1;
    double worst = 0;
    for (int k = 0; k < 2 * m; ++k) {
      if (is_active_[static_cast<std::size_t>(k)] || std::isinf(bound(k))) continue;
      const int row = k < m ? k : k - m;
      const double nrm = row_norm_[row];
      if (nrm == 0) continue;
      const double s = (k < m ? cx_[row] - lb[row] : ub[row] - cx_[row]) / nrm;
      const double tol = 1e-10 * (1 + std::abs(bound(k)) / nrm);
      if (s < -tol && s < worst) {
        worst = s;
        p = k;
      }
    }
    if (p < 0) break;  // every inequality holds: optimal
    const int prow = p < m ? p : p - m;
    np_ = (p < m ? 1.0 : -1.0) * C.row(prow).transpose();
    u_[q] = 0;  // the multiplier of p, growing from 0

    // Step 2: move towards feasibility of p, dropping active constraints whose multiplier
    // would turn negative, until p is satisfied and added.
    for (;;) {
      if (++res.iterations > max_iter) {
        res.status = QpStatus::kIterationLimit;
        res.active = q;
        return res;
      }
      d_.noalias() = J_.transpose() * np_;
      z_.noalias() = J_.rightCols(n - q) * d_.tail(n - q);  // primal direction
      if (q > 0)
        r_.head(q) =
            R_.topLeftCorner(q, q).triangularView<Eigen::Upper>().solve(d_.head(q));  // dual
      // Partial step: the first active multiplier to reach zero.
      double t1 = kInf;
      int l = -1;
      for (int k = 0; k < q; ++k)
        if (r_[k] > 0) {
          const double ratio = u_[k] / r_[k];
          if (ratio < t1) {
            t1 = ratio;
            l = k;
          }
        }
      // Full step: p becomes active.
      const double zn = z_.dot(np_);
      const double t2 =
          std::abs(zn) > 1e-14 * std::max(1.0, np_.squaredNorm()) ? -slack(p) / zn : kInf;
      const double t = std::min(t1, t2);
      if (std::isinf(t)) {
        res.status = QpStatus::kInfeasible;
        res.active = q;
        return res;
      }
      for (int k = 0; k < q; ++k)
        u_[k] -= t * r_[k];
      u_[q] += t;
      if (std::isfinite(t2)) x.noalias() += t * z_;
      if (t == t2) {
        // Add p.
        if (!addConstraint(np_, q)) {
          res.status = QpStatus::kInfeasible;  // dependent and violated: no feasible point
          res.active = q;
          return res;
        }
        active_.push_back(p);
        is_active_[static_cast<std::size_t>(p)] = 1;
        ++q;
        break;
      }
      // Drop l (its multiplier reached zero), then try p again.
      is_active_[static_cast<std::size_t>(active_[static_cast<std::size_t>(l)])] = 0;
      active_.erase(active_.begin() + l);
      for (int k = l; k < q; ++k)
        u_[k] = u_[k + 1];
      dropConstraint(l, q);
      --q;
    }
  }
  for (int k = 0; k < q; ++k) {
    const int a = active_[static_cast<std::size_t>(k)];
    if (a < m)
      lambda_[a] += u_[k];
    else
      lambda_[a - m] -= u_[k];
  }
  res.active = q;
  return res;
}

// ---------------------------------------------------------------------------------------------
// Box constraints: primal active set

void BoxQpSolver::reserve(int n) {
  n_ = n;
  L_.resize(n, n);
  rhs_.resize(n);
  lambda_.resize(n);
  tmp_.resize(n);
  g_.resize(n);
  free_.reserve(static_cast<std::size_t>(n));
}

bool BoxQpSolver::factorFree(const Mat& H, int nf) {
  // Left-looking Cholesky on the rows of the row-major L_ (contiguous dot products).
  for (int j = 0; j < nf; ++j) {
    const int fj = free_[static_cast<std::size_t>(j)];
    const auto lj = L_.row(j).head(j);
    const double s = H(fj, fj) - lj.squaredNorm();
    if (!(s > 0)) return false;
    const double d = std::sqrt(s);
    L_(j, j) = d;
    for (int i = j + 1; i < nf; ++i)
      L_(i, j) = (H(free_[static_cast<std::size_t>(i)], fj) - L_.row(i).head(j).dot(lj)) / d;
  }
  return true;
}

void BoxQpSolver::solveFree(int nf) {
  auto y = rhs_.head(nf);
  const auto L = L_.topLeftCorner(nf, nf);
  L.triangularView<Eigen::Lower>().solveInPlace(y);
  L.transpose().triangularView<Eigen::Upper>().solveInPlace(y);
}

bool BoxQpSolver::appendFree(const Mat& H, int i) {
  // The new last row of the factor of H_FF with i appended: L l = H_F,i, d^2 = H_ii - l'l.
  const int nf = static_cast<int>(free_.size());
  for (int a = 0; a < nf; ++a)
    L_(nf, a) =
        (H(free_[static_cast<std::size_t>(a)], i) - L_.row(a).head(a).dot(L_.row(nf).head(a))) /
        L_(a, a);
  const double s = H(i, i) - L_.row(nf).head(nf).squaredNorm();
  if (!(s > 0)) return false;
  L_(nf, nf) = std::sqrt(s);
  free_.push_back(i);
  return true;
}

void BoxQpSolver::removeFree(int a) {
  // Drop row a of the factor; the rows below then have one column too many, which rotations of
  // the column pairs (j, j+1) fold back into a triangle (L G G' L' = L L').
  const int nf = static_cast<int>(free_.size());
  for (int r = a; r + 1 < nf; ++r)
    L_.row(r).head(r + 2) = L_.row(r + 1).head(r + 2);
  for (int j = a; j + 1 < nf; ++j) {
    const double p = L_(j, j), q = L_(j, j + 1);
    if (q == 0) continue;
    const double h = std::sqrt(p * p + q * q), c = p / h, s = q / h;
    for (int r = j; r + 1 < nf; ++r) {
      const double t1 = L_(r, j), t2 = L_(r, j + 1);
      L_(r, j) = c * t1 + s * t2;
      L_(r, j + 1) = -s * t1 + c * t2;
    }
  }
  free_.erase(free_.begin() + a);
}

QpResult BoxQpSolver::solve(const Mat& H, const Vec& f, const Vec& lb, const Vec& ub, Vec& x,
                            ActiveSet& active, const Mat* J) {
  const int n = static_cast<int>(H.rows());
  if (n != n_) reserve(n);
  const int max_iter = max_iter_ > 0 ? max_iter_ : 10 * n + 10;
  if (active.size() != n) active.setZero(n);
  QpResult res;
  // The start: the guess's bounds, free variables clipped into the box.
  for (int i = 0; i < n; ++i) {
    if (!(lb[i] <= ub[i])) {
      res.status = QpStatus::kInfeasible;  // an empty box (or a NaN bound)
      return res;
    }
    if (active[i] < 0 && std::isinf(lb[i])) active[i] = 0;
    if (active[i] > 0 && std::isinf(ub[i])) active[i] = 0;
    if (lb[i] == ub[i]) active[i] = -1;  // fixed: held at its only value
    x[i] = active[i] < 0 ? lb[i] : active[i] > 0 ? ub[i] : std::clamp(x[i], lb[i], ub[i]);
  }
  lambda_.setZero(n);
  free_.clear();
  for (int i = 0; i < n; ++i)
    if (active[i] == 0) free_.push_back(i);
  bool factored = false;     // L_ is the factor of H_FF for free_
  bool have_newton = false;  // rhs_ holds the Newton point of the current free set
  auto notPositiveDefinite = [&] {
    res.status = QpStatus::kInfeasible;  // H not positive definite: an invariant violation
    return res;
  };
  if (static_cast<int>(free_.size()) == n) {
    // No guess: the unconstrained minimum -H^-1 f is the answer when it is in the box; else
    // the first step goes from x towards it, as the loop would.
    if (J) {
      tmp_.noalias() = J->transpose() * f;
      rhs_.noalias() = -(*J) * tmp_;
    } else {
      if (!factorFree(H, n)) return notPositiveDefinite();
      factored = true;
      rhs_ = -f;
      solveFree(n);
    }
    bool inside = true;
    for (int i = 0; i < n && inside; ++i)
      inside = rhs_[i] >= lb[i] && rhs_[i] <= ub[i];
    if (inside) {
      x = rhs_;
      return res;
    }
    have_newton = true;
  }
  // Multipliers below -tol release a bound; the tolerance keeps rounding from cycling.
  const double tol = 1e-10 * (1 + f.cwiseAbs().maxCoeff());
  for (;;) {
    // Newton point of the free variables with the held ones fixed: H_FF x_F = -(f_F + H_FB x_B).
    const int nf = static_cast<int>(free_.size());
    if (nf > 0 && !have_newton) {
      if (!factored) {
        if (!factorFree(H, nf)) return notPositiveDefinite();
        factored = true;
      }
      // H x_B as one dense product (x with the free entries zeroed): cheaper than gathering.
      for (int k = 0; k < n; ++k)
        tmp_[k] = active[k] != 0 ? x[k] : 0.0;
      g_.noalias() = H * tmp_;
      for (int a = 0; a < nf; ++a) {
        const int i = free_[static_cast<std::size_t>(a)];
        rhs_[a] = -f[i] - g_[i];
      }
      solveFree(nf);
    }
    have_newton = false;
    // Step from x towards it; the first free variable to meet a bound stops the step.
    double alpha = 1;
    int block = -1;
    bool block_lower = false;
    for (int a = 0; a < nf; ++a) {
      const int i = free_[static_cast<std::size_t>(a)];
      const double p = rhs_[a] - x[i];
      if (p < 0 && std::isfinite(lb[i])) {
        const double t = std::max(0.0, (lb[i] - x[i]) / p);
        if (t < alpha) alpha = t, block = a, block_lower = true;
      } else if (p > 0 && std::isfinite(ub[i])) {
        const double t = std::max(0.0, (ub[i] - x[i]) / p);
        if (t < alpha) alpha = t, block = a, block_lower = false;
      }
    }
    if (block >= 0) {
      if (++res.iterations > max_iter) {
        res.status = QpStatus::kIterationLimit;
        break;
      }
      for (int a = 0; a < nf; ++a) {
        const int i = free_[static_cast<std::size_t>(a)];
        x[i] += alpha * (rhs_[a] - x[i]);
      }
      const int i = free_[static_cast<std::size_t>(block)];
      active[i] = block_lower ? -1 : 1;
      x[i] = block_lower ? lb[i] : ub[i];
      if (factored)
        removeFree(block);
      else
        free_.erase(free_.begin() + block);
      continue;
    }
    // The whole step: x_F is the Newton point.
    for (int a = 0; a < nf; ++a)
      x[free_[static_cast<std::size_t>(a)]] = rhs_[a];
    // Optimal unless a held variable's multiplier has the wrong sign: release the worst one.
    int worst = -1;
    double worst_mult = -tol;
    g_.noalias() = H * x;
    g_ += f;
    for (int i = 0; i < n; ++i) {
      if (active[i] == 0 || lb[i] == ub[i]) continue;
      const double mult = active[i] < 0 ? g_[i] : -g_[i];  // >= 0 when the bound holds rightly
      if (mult < worst_mult) worst_mult = mult, worst = i;
    }
    if (worst < 0) break;
    if (++res.iterations > max_iter) {
      res.status = QpStatus::kIterationLimit;
      break;
    }
    active[worst] = 0;
    if (!factored) {
      free_.push_back(worst);
    } else if (!appendFree(H, worst)) {
      return notPositiveDefinite();
    }
  }
  for (int i = 0; i < n; ++i) {
    if (active[i] == 0) continue;
    lambda_[i] = H.col(i).dot(x) + f[i];
    ++res.active;
  }
  return res;
}

}  // namespace quadtrack
