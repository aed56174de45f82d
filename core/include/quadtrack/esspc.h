#pragma once
/// \file esspc.h
/// One E-SSPC subsystem (§4.2): the closed-form unconstrained predictive law (4.13)/(4.21) for
///   x(k+1) = A x(k) + beta(k) B0 u(k),
/// where beta(k) is the time-varying scalar of (4.10)/(4.20) (dt cos(theta) cos(phi)/m for z,
/// dt U1/m for x-y), frozen over the horizon. Inputs after hc-1 are held at the last move.
///
/// Set up once, update per tick: configure() builds every beta-free matrix and an eigen-
/// decomposition, so a step costs a few small matrix-vector products and no factorisation:
///   M(beta) = beta^2 S0 + R,  S0 = H0' Q H0 + F0' G F0,  R = D^2 diagonal,
///   D^-1 S0 D^-1 = V diag(lambda) V'   =>   M^-1 = D^-1 V diag(1/(beta^2 lambda + 1)) V' D^-1.
/// solvePlain() is the textbook path (build H, P, F, solve) kept for cross-checks.

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <stdexcept>
#include <vector>

namespace quadtrack {

template <int NX, int NU>
class Esspc {
 public:
  using StateVec = Eigen::Matrix<double, NX, 1>;
  using InputVec = Eigen::Matrix<double, NU, 1>;
  using StateMat = Eigen::Matrix<double, NX, NX>;
  using InputMat = Eigen::Matrix<double, NX, NU>;
  using Mat = Eigen::MatrixXd;
  using Vec = Eigen::VectorXd;

  /// Builds the prediction matrices for horizons hp >= hc >= 1 and diagonal weights
  /// Q = diag(q,...,q) (hp blocks), R = diag(r,...,r) (hc blocks, r > 0), G = diag(g).
  void configure(const StateMat& A, const InputMat& B0, int hp, int hc, const StateVec& q,
                 const InputVec& r, const StateVec& g) {
    // Invariants of every build type: a scenario that passed validation never violates them.
    if (!(hp >= 1 && hc >= 1 && hc <= hp))
      throw std::invalid_argument("Esspc::configure: horizons must satisfy hp >= hc >= 1");
    if (!(r.array() > 0).all())
      throw std::invalid_argument("Esspc::configure: input weights R must be > 0");
    A_ = A;
    B0_ = B0;
    hp_ = hp;
    hc_ = hc;
    const int n = NU * hc, m = NX * hp;
    // P = [A; A^2; ...; A^hp], and the beta-free H0 with the hold after hc-1.
    P_.resize(m, NX);
    H0_.setZero(m, n);
    StateMat Ai = StateMat::Identity();
    std::vector<StateMat> powers(hp + 1);
    for (int i = 0; i <= hp; ++i) {
      powers[i] = Ai;
      Ai = A * Ai;
    }
    for (int i = 1; i <= hp; ++i) {
      P_.block<NX, NX>(NX * (i - 1), 0) = powers[i];
      // x(k+i) depends on u(k+j), j = 0..i-1; u(k+j) = move min(j, hc-1).
      for (int j = 0; j < i; ++j) {
        const int c = std::min(j, hc - 1);
        H0_.block<NX, NU>(NX * (i - 1), NU * c) += powers[i - 1 - j] * B0;
      }
    }
    Ahp_ = powers[hp];
    F0_ = H0_.bottomRows(NX);
    q_ = q.replicate(hp, 1);
    r_ = r.replicate(hc, 1);
    g_ = g;

    const Mat QH0 = q_.asDiagonal() * H0_;
    const Mat GF0 = g_.asDiagonal() * F0_;
    S0_ = H0_.transpose() * QH0 + F0_.transpose() * GF0;
    K0_ = QH0.transpose() * P_ + GF0.transpose() * Ahp_;  // H0'QP + F0'G A^hp

    const Vec d = r_.cwiseSqrt(), dinv = d.cwiseInverse();
    const Mat St = dinv.asDiagonal() * S0_ * dinv.asDiagonal();
    Eigen::SelfAdjointEigenSolver<Mat> es(0.5 * (St + St.transpose()));
    lambda_ = es.eigenvalues().cwiseMax(0.0);
    const Mat& V = es.eigenvectors();
    const Mat VtDinv = V.transpose() * dinv.asDiagonal();
    W_ = (dinv.asDiagonal() * V).topRows(NU);
    L_ = VtDinv * K0_;
    TX_ = VtDinv * QH0.transpose();
    TG_ = VtDinv * GF0.transpose();
    TR_ = V.transpose() * d.asDiagonal();
    QH0_ = QH0;
    GF0_ = GF0;
    DinvV_ = dinv.asDiagonal() * V;
    c_.resize(n);
    tmp_.resize(n);
    qp_scale_.resize(n);
  }

  int hp() const { return hp_; }
  int hc() const { return hc_; }
  int moves() const { return NU * hc_; }

  /// First move u~(k|k) with zero reference vectors (X^r = 0, U~^r = 0): the consistent reading.
  InputVec firstMove(double beta, const StateVec& x) const {
    c_.noalias() = -beta * (L_ * x);
    return scaleAndMap(beta);
  }

  /// First move with the reference vectors of (4.13)/(4.14): Xr (NX*hp), Ur (NU*hc) and the
  /// terminal reference xr_hp (the last block of Xr in the thesis's reading).
  InputVec firstMove(double beta, const StateVec& x, const Vec& Xr, const Vec& Ur,
                     const StateVec& xr_hp) const {
    c_.noalias() = -beta * (L_ * x);
    c_.noalias() += beta * (TX_ * Xr);
    c_.noalias() += beta * (TG_ * xr_hp);
    c_.noalias() += TR_ * Ur;
    return scaleAndMap(beta);
  }

  /// Every move (NU * hc) of the last firstMove() call, into U (sized by the caller).
  void lastMoves(Vec& U) const { U.noalias() = DinvV_ * tmp_; }

  /// Textbook path: builds H = beta H0, F = beta F0 and solves (4.13) for all moves.
  Vec solvePlain(double beta, const StateVec& x, const Vec& Xr, const Vec& Ur,
                 const StateVec& xr_hp) const {
    const Mat H = beta * H0_;
    const Mat F = beta * F0_;
    const Mat M = H.transpose() * q_.asDiagonal() * H + Mat(r_.asDiagonal()) +
                  F.transpose() * g_.asDiagonal() * F;
    const Vec rhs = H.transpose() * q_.asDiagonal() * (Xr - P_ * x) + r_.asDiagonal() * Ur +
                    F.transpose() * g_.asDiagonal() * (xr_hp - Ahp_ * x);
    return M.partialPivLu().solve(rhs);
  }

  /// The constrained problem of one sample (docs/model.md §13.6): the cost in the moves is
  /// 1/2 u' H u + f' u with H = beta^2 S0 + R; returns a factor J with J J' = H^-1 (from the
  /// eigendecomposition kept by configure(): O(n^2), no factorisation) and f for the zero
  /// reference vectors.
  void qpTerms(double beta, const StateVec& x, Mat& J, Vec& f) const {
    qpFactor(beta, J);
    qpGradient(beta, x, f);
  }
  /// ... with the reference vectors of (4.13)/(4.14).
  void qpTerms(double beta, const StateVec& x, const Vec& Xr, const Vec& Ur, const StateVec& xr_hp,
               Mat& J, Vec& f) const {
    qpFactor(beta, J);
    qpGradient(beta, x, Xr, Ur, xr_hp, f);
  }
  /// The Hessian H = beta^2 S0 + R itself (for the box solver, which factors parts of it).
  void qpHessian(double beta, Mat& H) const {
    H.noalias() = (beta * beta) * S0_;
    H.diagonal() += r_;
  }
  /// The linear term f for the zero reference vectors.
  void qpGradient(double beta, const StateVec& x, Vec& f) const { f.noalias() = beta * (K0_ * x); }
  /// ... with the reference vectors of (4.13)/(4.14).
  void qpGradient(double beta, const StateVec& x, const Vec& Xr, const Vec& Ur,
                  const StateVec& xr_hp, Vec& f) const {
    qpGradient(beta, x, f);
    f.noalias() -= beta * (QH0_.transpose() * Xr);
    f.noalias() -= beta * (GF0_.transpose() * xr_hp);
    f -= r_.cwiseProduct(Ur);
  }

  const Mat& P() const { return P_; }
  const Mat& H0() const { return H0_; }
  const StateMat& A() const { return A_; }
  const InputMat& B0() const { return B0_; }

 private:
  /// J = D^-1 V diag(1 / sqrt(beta^2 lambda + 1)): the diagonal evaluated once (n square roots,
  /// where the product's expression would take one per coefficient of J), then the product.
  void qpFactor(double beta, Mat& J) const {
    qp_scale_ = (beta * beta * lambda_.array() + 1.0).rsqrt();
    J.noalias() = DinvV_ * qp_scale_.asDiagonal();
  }
  InputVec scaleAndMap(double beta) const {
    const double b2 = beta * beta;
    tmp_ = c_.array() / (b2 * lambda_.array() + 1.0);
    return W_ * tmp_;
  }

  StateMat A_, Ahp_;
  InputMat B0_;
  int hp_ = 0, hc_ = 0;
  Mat P_, H0_, F0_, S0_, K0_;
  Vec q_, r_;
  StateVec g_;
  Vec lambda_;
  Eigen::Matrix<double, NU, Eigen::Dynamic> W_;
  Mat L_, TX_, TG_, TR_;
  Mat QH0_, GF0_, DinvV_;           // for the QP terms
  mutable Vec c_, tmp_, qp_scale_;  // work vectors, sized once in configure()
};

}  // namespace quadtrack
