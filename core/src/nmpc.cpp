#include "quadtrack/nmpc.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace quadtrack {

namespace {
/// Signs of the rotors in w_G = W1 - W2 + W3 - W4 (2.19).
constexpr double kGyroPattern[4] = {1, -1, 1, -1};
/// Below this normalised squared speed the gyroscopic term's derivative d W / d u =
/// W_H / (2 sqrt(u)) is taken at this value (a rotor at rest has no finite derivative).
constexpr double kSqrtFloor = 1e-6;
/// Largest change of a normalised move (W^2 / W_H^2) in one SQP iteration.
constexpr double kTrustRegion = 0.25;
}  // namespace

// ---------------------------------------------------------------------------------------------
// The prediction model

NmpcModel::NmpcModel(const VehicleParams& v) : v_(v), c_(v) {
  const double wh = v.hoverSpeed();
  w_h2_ = wh * wh;
  for (int i = 0; i < 4; ++i)
    dU_du_.col(i) = mixSquared(v, Vec4::Unit(i) * w_h2_);
  gyro_sign_ = v.gyro_sign == GyroSign::kEquation2_20 ? 1.0 : -1.0;
}

PlantInput NmpcModel::input(const Vec4& u) const {
  // The mixer (3.4) is linear in the squared speeds; the gyroscopic term needs the speeds.
  PlantInput in;
  in.U = dU_du_ * u;
  double wg = 0;
  for (int i = 0; i < 4; ++i)
    wg += kGyroPattern[i] * std::sqrt(std::max(u[i], 0.0) * w_h2_);
  in.omega_gamma = gyro_sign_ * wg;
  return in;
}

Commands NmpcModel::commands(const Vec4& u) const {
  return dU_du_ * u;
}

State NmpcModel::derivative(const State& x, const Vec4& u) const {
  EulerTrig trig;
  State f = stateDerivative(c_, x, input(u), trig);
  Eigen::Vector3d a = d_;
  if (learned_) a += learned_->residual(x, u);  // §18: what the nominal model misses
  f[ix::vx] += a.x();
  f[ix::vy] += a.y();
  f[ix::vz] += a.z();
  return f;
}

State NmpcModel::derivative(const State& x, const Vec4& u, Mat12& A, Mat12x4& B) const {
  const PlantInput in = input(u);
  EulerTrig tr;
  State f = stateDerivative(c_, x, in, tr);
  f[ix::vx] += d_.x();  // a constant disturbance: no Jacobian entry
  f[ix::vy] += d_.y();
  f[ix::vz] += d_.z();
  const double cf = tr.cf, sf = tr.sf, ct = tr.ct, st = tr.st, cp = tr.cp, sp = tr.sp;
  const double T = in.U[0] * c_.inv_m;  // thrust per mass
  const double p = x[ix::dphi], q = x[ix::dtheta], r = x[ix::dpsi], wg = in.omega_gamma;
  A.setZero();
  // Kinematics: positions and angles integrate their rates.
  A(ix::x, ix::vx) = A(ix::y, ix::vy) = A(ix::z, ix::vz) = 1;
  A(ix::phi, ix::dphi) = A(ix::theta, ix::dtheta) = A(ix::psi, ix::dpsi) = 1;
  // (2.22): a = R_WB e3 U1/m - g e3, differentiated in phi, theta, psi.
  A(ix::vx, ix::phi) = (-sf * st * cp + sp * cf) * T;
  A(ix::vx, ix::theta) = cf * ct * cp * T;
  A(ix::vx, ix::psi) = (-cf * st * sp + cp * sf) * T;
  A(ix::vy, ix::phi) = (-sf * st * sp - cp * cf) * T;
  A(ix::vy, ix::theta) = cf * ct * sp * T;
  A(ix::vy, ix::psi) = (cf * st * cp + sp * sf) * T;
  A(ix::vz, ix::phi) = -sf * ct * T;
  A(ix::vz, ix::theta) = -cf * st * T;
  // (2.20): Euler's equations with the gyroscopic term, differentiated in the rates.
  A(ix::dphi, ix::dtheta) = r * c_.a_phi - c_.gyro_phi * wg;
  A(ix::dphi, ix::dpsi) = q * c_.a_phi;
  A(ix::dtheta, ix::dphi) = r * c_.a_theta + c_.gyro_theta * wg;
  A(ix::dtheta, ix::dpsi) = p * c_.a_theta;
  A(ix::dpsi, ix::dphi) = q * c_.a_psi;
  A(ix::dpsi, ix::dtheta) = p * c_.a_psi;
  // d f / d U (thrust along R_WB e3, torques through the inertias) ...
  Eigen::Matrix<double, 12, 4> dfdU = Eigen::Matrix<double, 12, 4>::Zero();
  dfdU(ix::vx, 0) = (cf * st * cp + sp * sf) * c_.inv_m;
  dfdU(ix::vy, 0) = (cf * st * sp - cp * sf) * c_.inv_m;
  dfdU(ix::vz, 0) = cf * ct * c_.inv_m;
  dfdU(ix::dphi, 1) = c_.inv_Ixx;
  dfdU(ix::dtheta, 2) = c_.inv_Iyy;
  dfdU(ix::dpsi, 3) = c_.inv_Izz;
  B.noalias() = dfdU * dU_du_;
  // ... and through w_G: d W_i / d u_i = W_H^2 / (2 W_i).
  const double dfdwg_phi = -c_.gyro_phi * q, dfdwg_theta = c_.gyro_theta * p;
  for (int i = 0; i < 4; ++i) {
    const double dw = gyro_sign_ * kGyroPattern[i] * 0.5 * std::sqrt(w_h2_) /
                      std::sqrt(std::max(u[i], kSqrtFloor));
    B(ix::dphi, i) += dfdwg_phi * dw;
    B(ix::dtheta, i) += dfdwg_theta * dw;
  }
  if (learned_) {
    // §18: the learned residual acceleration and its Jacobians through the network.
    Eigen::Matrix<double, 3, 12> Jx;
    Eigen::Matrix<double, 3, 4> Ju;
    const Eigen::Vector3d a = learned_->residual(x, u, &Jx, &Ju);
    const int v[3] = {ix::vx, ix::vy, ix::vz};
    for (int i = 0; i < 3; ++i) {
      f[v[i]] += a[i];
      A.row(v[i]) += Jx.row(i);
      B.row(v[i]) += Ju.row(i);
    }
  }
  return f;
}

State NmpcModel::step(const State& x0, const Vec4& u, double dt, int steps, Mat12* Ad,
                      Mat12x4* Bd) const {
  const double h = dt / steps;
  State x = x0;
  if (!Ad) {
    for (int s = 0; s < steps; ++s) {
      const State k1 = derivative(x, u), k2 = derivative(x + h / 2 * k1, u),
                  k3 = derivative(x + h / 2 * k2, u), k4 = derivative(x + h * k3, u);
      x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    return x;
  }
  // RK4 with its sensitivities: each stage's derivative by the chain rule through the stage
  // state x + c h k_prev, then the same weights as the state update.
  Ad->setIdentity();
  Bd->setZero();
  Mat12 A, K1x, K2x, K3x, K4x;
  Mat12x4 B, K1u, K2u, K3u, K4u;
  const Mat12 I = Mat12::Identity();
  for (int s = 0; s < steps; ++s) {
    const State k1 = derivative(x, u, A, B);
    K1x = A;
    K1u = B;
    const State k2 = derivative(x + h / 2 * k1, u, A, B);
    K2x.noalias() = A * (I + h / 2 * K1x);
    K2u.noalias() = A * (h / 2 * K1u);
    K2u += B;
    const State k3 = derivative(x + h / 2 * k2, u, A, B);
    K3x.noalias() = A * (I + h / 2 * K2x);
    K3u.noalias() = A * (h / 2 * K2u);
    K3u += B;
    const State k4 = derivative(x + h * k3, u, A, B);
    K4x.noalias() = A * (I + h * K3x);
    K4u.noalias() = A * (h * K3u);
    K4u += B;
    x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    const Mat12 Sx = I + h / 6 * (K1x + 2 * K2x + 2 * K3x + K4x);
    const Mat12x4 Su = h / 6 * (K1u + 2 * K2u + 2 * K3u + K4u);
    // Chain over the sub-steps: d x_s+1 / d x0 = Sx d x_s / d x0, d / d u = Sx (.) + Su.
    *Bd = Sx * *Bd + Su;
    *Ad = Sx * *Ad;
  }
  return x;
}

// ---------------------------------------------------------------------------------------------
// The controller

bool NmpcController::stateRows() const {
  const MpcConstraints& k = s_.constraints;
  return k.enabled &&
         (std::isfinite(k.tilt_rad) || std::isfinite(k.z_min_m) || std::isfinite(k.move_rate[0]));
}

void NmpcController::configure(const NmpcSettings& s, const VehicleParams& v) {
  if (s.horizon < 1 || s.rk4_steps < 1 || !(s.dt_s > 0))
    throw std::invalid_argument("NmpcController: invalid settings (validate() first)");
  s_ = s;
  model_ = NmpcModel(v);
  model_.setLearned(s.learned);
  u_min_ = v.omega_min_radps * v.omega_min_radps / model_.hoverSquared();
  u_max_ = std::isfinite(v.omega_max_radps)
               ? v.omega_max_radps * v.omega_max_radps / model_.hoverSquared()
               : std::numeric_limits<double>::infinity();
  const Eigen::Vector3d &Qp = s.Q_position, &Qv = s.Q_velocity, &Qa = s.Q_attitude, &Qr = s.Q_rates;
  w_ << Qp[0], Qv[0], Qp[1], Qv[1], Qp[2], Qv[2], Qa[0], Qr[0], Qa[1], Qr[1], Qa[2], Qr[2];
  wN_ = s.terminal_factor * w_;
  const int N = s.horizon, n = 4 * N;
  xbar_.assign(static_cast<std::size_t>(N + 1), State::Zero());
  r_.assign(static_cast<std::size_t>(N + 1), State::Zero());
  A_.assign(static_cast<std::size_t>(N), Mat12::Zero());
  B_.assign(static_cast<std::size_t>(N), Mat12x4::Zero());
  uff_.setZero(4, N);
  G_.setZero(12 * N, n);
  SG_.setZero(12 * N, n);
  H_.setZero(n, n);
  g_.setZero(n);
  lb_.setZero(n);
  ub_.setZero(n);
  du_.setZero(n);
  e_.setZero(12 * N);
  lambda_u_.setZero(n);
  const MpcConstraints& k = s.constraints;
  rows_ = 0;
  if (stateRows()) {
    if (std::isfinite(k.tilt_rad)) rows_ += 2 * N;
    if (std::isfinite(k.z_min_m)) rows_ += N;
    if (std::isfinite(k.move_rate[0])) rows_ += N;
  }
  C_rows_.setZero(rows_, n);
  lb_rows_.setZero(rows_);
  ub_rows_.setZero(rows_);
  lambda_rows_.setZero(rows_);
  C_all_.setZero(n + rows_, n);
  C_all_.topRows(n).setIdentity();
  lb_all_.setZero(n + rows_);
  ub_all_.setZero(n + rows_);
  box_.reserve(n);
  if (rows_ > 0) qp_.reserve(n, n + rows_);
}

void NmpcController::references(double t, const State& x, const ReferenceSettings& ref) const {
  const int N = s_.horizon;
  double psi_prev = x[ix::psi];
  for (int k = 0; k <= N; ++k) {
    const ReferenceSample rs = evaluateReference(ref, t + k * s_.dt_s);
    double psi = rs.euler_rad.z();
    if (ref.heading == HeadingMode::kVelocity && ref.type != ReferenceType::kSetpoint) {
      const double travel = travelHeading(rs);
      psi = std::isnan(travel) ? psi_prev : travel;
    }
    // On the branch nearest the previous one (the state's psi at k = 0): no 2 pi jumps.
    psi = psi_prev + std::remainder(psi - psi_prev, 2 * std::numbers::pi);
    psi_prev = psi;
    State& r = r_[static_cast<std::size_t>(k)];
    r.setZero();
    r[ix::x] = rs.pos_m.x();
    r[ix::y] = rs.pos_m.y();
    r[ix::z] = rs.pos_m.z();
    r[ix::vx] = rs.vel_mps.x();
    r[ix::vy] = rs.vel_mps.y();
    r[ix::vz] = rs.vel_mps.z();
    r[ix::psi] = psi;
    if (k < N) {
      // Thrust feed-forward: |a_r + g e3| / g on every rotor (hover = 1) ...
      const double g = model_.vehicle().gravity_mps2;
      const Eigen::Vector3d need = rs.acc_mps2 + Eigen::Vector3d(0, 0, g);
      double a = need.norm() / g;
      if (model_.learned() || model_.disturbance() != Eigen::Vector3d::Zero()) {
        // ... of the prediction model itself when it has more than (2.24) (§17.3, §18.3): the
        // thrust that makes the model follow the reference, |a_r + g e3 - d - a_res| / g, with
        // the learned residual at the reference's position and velocity, level, under that
        // thrust (a fixed point: the residual of a mass error is linear in the thrust, with a
        // slope well below 1; three passes). Else the input weight would pull the moves to the
        // nominal hover and leave an offset no model correction removes.
        State xr = r;
        for (int pass = 0; pass < 3; ++pass) {
          Eigen::Vector3d f = need - model_.disturbance();
          if (model_.learned()) f -= model_.learned()->residual(xr, Vec4::Constant(a));
          a = f.norm() / g;
        }
      }
      uff_.col(k).setConstant(std::clamp(a, u_min_, u_max_));
    }
  }
  // A moving heading (from_reference, velocity) is tracked with its rate: the forward
  // difference of the heading over the horizon (0 for a fixed one).
  for (int k = 0; k <= N; ++k) {
    const int a = std::min(k, N - 1);
    r_[static_cast<std::size_t>(k)][ix::dpsi] =
        N > 0 ? (r_[static_cast<std::size_t>(a + 1)][ix::psi] -
                 r_[static_cast<std::size_t>(a)][ix::psi]) /
                    s_.dt_s
              : 0;
  }
}

void NmpcController::rollout(const State& x, const Eigen::MatrixXd& u, bool sens) const {
  xbar_[0] = x;
  for (int k = 0; k < s_.horizon; ++k) {
    const auto i = static_cast<std::size_t>(k);
    xbar_[i + 1] = sens ? model_.step(xbar_[i], u.col(k), s_.dt_s, s_.rk4_steps, &A_[i], &B_[i])
                        : model_.step(xbar_[i], u.col(k), s_.dt_s, s_.rk4_steps);
  }
}

double NmpcController::cost(const State& x, double t, const ReferenceSettings& ref,
                            const Eigen::MatrixXd& u) const {
  references(t, x, ref);
  rollout(x, u, false);
  return objective(u);
}

double NmpcController::objective(const Eigen::MatrixXd& u) const {
  double J = 0;
  for (int k = 1; k <= s_.horizon; ++k) {
    const State e = xbar_[static_cast<std::size_t>(k)] - r_[static_cast<std::size_t>(k)];
    for (int i = 0; i < 12; ++i)
      J += stageWeight(k, i) * e[i] * e[i];
  }
  J += s_.R_input * (u - uff_).squaredNorm();
  return J;
}

QpResult NmpcController::solveStep(const Eigen::MatrixXd& u, double U1_previous, bool has_previous,
                                   NmpcMemory& mem, bool& softened) const {
  const int N = s_.horizon, n = 4 * N;
  softened = false;
  // Residuals e_k = xbar_k - r_k, k = 1..N.
  for (int k = 1; k <= N; ++k)
    e_.segment<12>(12 * (k - 1)) =
        xbar_[static_cast<std::size_t>(k)] - r_[static_cast<std::size_t>(k)];
  // Condensing (single shooting): dx_k = sum_{j<k} A_{k-1} ... A_{j+1} B_j du_j.
  for (int j = 0; j < N; ++j) {
    Mat12x4 M = B_[static_cast<std::size_t>(j)];
    G_.block<12, 4>(12 * j, 4 * j) = M;
    for (int k = j + 2; k <= N; ++k) {
      M = A_[static_cast<std::size_t>(k - 1)] * M;
      G_.block<12, 4>(12 * (k - 1), 4 * j) = M;
    }
  }
  // Gauss-Newton: H = G' W G + R I, g = G' W e + R (u - u_ff).
  for (int k = 1; k <= N; ++k)
    for (int i = 0; i < 12; ++i) {
      const int row = 12 * (k - 1) + i;
      const double sw = std::sqrt(stageWeight(k, i));
      SG_.row(row) = sw * G_.row(row);
      e_[row] *= sw;
    }
  H_.noalias() = SG_.transpose() * SG_;
  H_.diagonal().array() += s_.R_input;
  const Eigen::Map<const Eigen::VectorXd> uv(u.data(), n), uffv(uff_.data(), n);
  g_.noalias() = SG_.transpose() * e_;
  g_ += s_.R_input * (uv - uffv);
  // The rotor limits, and a trust region on the step: a Gauss-Newton step from a plan far from
  // the optimum (the first sample of a large set-point step) is only as good as the
  // linearisation, so no move changes by more than kTrustRegion per iteration. It never binds
  // at a converged solution (the step is then 0), so the KKT conditions are the program's.
  lb_ = (u_min_ - uv.array()).max(-kTrustRegion).matrix();
  ub_ = (u_max_ - uv.array()).min(kTrustRegion).matrix();

  if (rows_ == 0) {
    if (mem.active.size() != n) mem.active.setZero(n);
    du_.setZero();
    const QpResult r = box_.solve(H_, g_, lb_, ub_, du_, mem.active);
    lambda_u_ = box_.multipliers();
    return r;
  }
  // State rows (linearised along xbar): tilt, floor, then the thrust's move rate.
  const MpcConstraints& c = s_.constraints;
  constexpr double inf = std::numeric_limits<double>::infinity();
  int row = 0;
  for (int k = 1; k <= N; ++k) {
    const State& xb = xbar_[static_cast<std::size_t>(k)];
    if (std::isfinite(c.tilt_rad))
      for (const int a : {ix::phi, ix::theta}) {
        C_rows_.row(row) = G_.row(12 * (k - 1) + a);
        lb_rows_[row] = -c.tilt_rad - xb[a];
        ub_rows_[row] = c.tilt_rad - xb[a];
        ++row;
      }
    if (std::isfinite(c.z_min_m)) {
      C_rows_.row(row) = G_.row(12 * (k - 1) + ix::z);
      lb_rows_[row] = c.z_min_m - xb[ix::z];
      ub_rows_[row] = inf;
      ++row;
    }
  }
  if (std::isfinite(c.move_rate[0])) {
    // U1_k = b W_H^2 sum_i u_k,i; |U1_k - U1_k-1| <= rate, U1_-1 the last applied one.
    const double b = model_.commands(Vec4::Ones())[0] / 4;
    for (int k = 0; k < N; ++k) {
      C_rows_.row(row).setZero();
      C_rows_.row(row).segment<4>(4 * k).setConstant(b);
      double prev = U1_previous;
      if (k > 0) {
        C_rows_.row(row).segment<4>(4 * (k - 1)).setConstant(-b);
        prev = b * u.col(k - 1).sum();
      }
      const double d = b * u.col(k).sum() - prev;
      const bool bounded = k > 0 || has_previous;
      lb_rows_[row] = bounded ? -c.move_rate[0] - d : -inf;
      ub_rows_[row] = bounded ? c.move_rate[0] - d : inf;
      ++row;
    }
  }
  C_all_.bottomRows(rows_) = C_rows_;
  lb_all_ << lb_, lb_rows_;
  ub_all_ << ub_, ub_rows_;
  QpResult r = qp_.solveWithHessian(H_, g_, C_all_, lb_all_, ub_all_, du_);
  if (r.status == QpStatus::kInfeasible) {
    // The state rows cannot all hold from here: the rotor limits alone (counted as softened).
    softened = true;
    if (mem.active.size() != n) mem.active.setZero(n);
    du_.setZero();
    r = box_.solve(H_, g_, lb_, ub_, du_, mem.active);
    lambda_u_ = box_.multipliers();
    lambda_rows_.setZero();
    r.status = QpStatus::kSoftened;
    return r;
  }
  lambda_u_ = qp_.multipliers().head(n);
  lambda_rows_ = qp_.multipliers().tail(rows_);
  return r;
}

void NmpcController::sample(const State& x, double t, const ReferenceSettings& ref, NmpcMemory& mem,
                            ControlCounters& counters, MpcPrediction* prediction) const {
  const int N = s_.horizon, n = 4 * N;
  // Offset-free: the velocity the model predicted for now under the held move, against the
  // measured one; a constant acceleration d changes the velocity by d dt per sample, so the
  // estimate moves by (1 - pole) of the error over dt.
  if (s_.disturbance_model == DisturbanceModel::kInputStep && mem.has_previous) {
    const Eigen::Vector3d e(x[ix::vx] - mem.x_predicted[ix::vx],
                            x[ix::vy] - mem.x_predicted[ix::vy],
                            x[ix::vz] - mem.x_predicted[ix::vz]);
    mem.d_accel += (1 - s_.observer_pole) * e / s_.dt_s;
  }
  model_.setDisturbance(
      s_.disturbance_model == DisturbanceModel::kInputStep ? mem.d_accel : Eigen::Vector3d::Zero());
  references(t, x, ref);
  // Warm start: the previous plan shifted by one interval (its last move repeated), or the
  // feed-forward at the first sample.
  if (!mem.has_previous || mem.u.rows() != 4 || mem.u.cols() != N) {
    mem.u = uff_;
    mem.active.setZero(n);
  } else {
    for (int k = 0; k + 1 < N; ++k) {
      mem.u.col(k) = mem.u.col(k + 1);
      mem.active.segment<4>(4 * k) = mem.active.segment<4>(4 * (k + 1));
    }
  }
  NmpcStats st;
  for (int it = 0; it < s_.max_iterations; ++it) {
    rollout(x, mem.u, true);
    bool softened = false;
    const auto t0 = std::chrono::steady_clock::now();
    const QpResult r = solveStep(mem.u, mem.U1_previous, mem.has_previous, mem, softened);
    if (it < 8)
      st.qp_ns[it] =
          std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
    Eigen::Map<Eigen::VectorXd> uv(mem.u.data(), n);
    uv += du_;
    // The box holds exactly (the solvers' iterates are feasible up to rounding).
    uv = uv.cwiseMax(u_min_).cwiseMin(u_max_);
    st.iterations = it + 1;
    st.step_norm = du_.lpNorm<Eigen::Infinity>();
    st.status = r.status;
    st.qp_iterations += r.iterations;
    st.active = r.active;
    ++counters.qp_solves;
    counters.qp_iterations_max = std::max<long>(counters.qp_iterations_max, r.iterations);
    switch (r.status) {
      case QpStatus::kSolved:
        ++counters.qp_solved;
        break;
      case QpStatus::kIterationLimit:
        ++counters.qp_iteration_limit;
        break;
      case QpStatus::kInfeasible:
        ++counters.qp_infeasible;
        break;
      case QpStatus::kSoftened:
        ++counters.qp_softened;
        break;
    }
    if (st.step_norm < s_.tolerance) break;
  }
  if (st.active > 0) ++counters.constraint_active_samples;
  ++counters.mpc_steps;
  // The plan's own trajectory (the nonlinear model under the new moves): the cost and the
  // drawn horizon.
  rollout(x, mem.u, false);  // the references of this sample are in r_ already
  st.cost = objective(mem.u);
  mem.stats = st;
  mem.U_held = model_.commands(mem.u.col(0));
  mem.U1_previous = mem.U_held[0];
  mem.has_previous = true;
  if (s_.disturbance_model == DisturbanceModel::kInputStep)
    mem.x_predicted = xbar_[1];  // the plan's first interval under the move it applies
  if (prediction) {
    prediction->t = t;
    prediction->pos_m.resize(3, N + 1);
    for (int k = 0; k <= N; ++k) {
      const State& xb = xbar_[static_cast<std::size_t>(k)];
      prediction->pos_m.col(k) << xb[ix::x], xb[ix::y], xb[ix::z];
    }
    prediction->active_rows[0] = st.active;
    prediction->active_rows[1] = 0;
  }
}

ControlOutput NmpcController::hold(const ReferenceSample& r, const NmpcMemory& mem) const {
  ControlOutput out;
  out.U_cmd = mem.U_held;
  out.pos_ref = r.pos_m;
  out.euler_ref = Eigen::Vector3d(std::numeric_limits<double>::quiet_NaN(),
                                  std::numeric_limits<double>::quiet_NaN(), r.euler_rad.z());
  return out;
}

}  // namespace quadtrack
