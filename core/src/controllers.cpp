#include "quadtrack/controllers.h"

#include <limits>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

namespace quadtrack {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct TableRow {
  PidGains z, rp, yaw;
};
// Table 5.2 (P, I, D, N per loop), top to bottom.
const TableRow kTable52[] = {
    {{1, 1, 1, 20}, {0.19, 0.009, 0.97, 6}, {0.8, 0.05, 4.1, 8}},
    {{1, 0.5, 0.9, 20}, {0.2, 0.009, 1, 6}, {0.6, 0.05, 3.5, 8}},
    {{1, 0.1, 0.9, 20}, {0.25, 0.009, 1, 5}, {0.3, 0.001, 3.5, 8}},
    {{0.5, 0.1, 0.9, 10}, {0.26, 0.01, 1.2, 5}, {0.3, 0, 3.5, 4}},
    {{0.4, 0.01, 0.8, 6}, {0.28, 0.01, 1.5, 4}, {0.27, 0, 3.1, 2}},
    {{0.4, 0.001, 0.78, 2}, {0.33, 0.01, 1.8, 4}, {0.26, 0, 3.15, 2}},
    {{0.39, 0.001, 0.78, 2}, {0.39, 0.012, 1.9, 5}, {0.25, 0, 3.15, 2}},
};
constexpr int kTableRows = sizeof(kTable52) / sizeof(kTable52[0]);
}  // namespace

PidGains tableHeightGains() {
  return kTable52[kTableRows - 1].z;
}
PidGains tableRollPitchGains() {
  return kTable52[kTableRows - 1].rp;
}
PidGains tableYawGains() {
  return kTable52[kTableRows - 1].yaw;
}

std::vector<std::string> tableRowNames() {
  std::vector<std::string> names;
  for (int i = 1; i <= kTableRows; ++i)
    names.push_back("row" + std::to_string(i));
  names.push_back("best");
  return names;
}

bool tableRow(const std::string& name, PidSetpointSettings& out) {
  int row = -1;
  if (name == "best") row = kTableRows;
  for (int i = 1; i <= kTableRows; ++i)
    if (name == "row" + std::to_string(i)) row = i;
  if (row < 0) return false;
  const TableRow& r = kTable52[row - 1];
  out.z = r.z;
  out.roll = r.rp;
  out.pitch = r.rp;
  out.yaw = r.yaw;
  return true;
}

MpcSettings setpointMpcSettings() {
  MpcSettings s;
  s.Q_z = {15, 15};
  s.R_z = 1;
  s.G_z = {30, 30};
  s.Q_xy = {15, 15, 15, 15};
  s.R_xy = {5, 5};
  s.G_xy = {20, 20, 20, 20};
  return s;
}

const char* toString(MpcReferenceMode m) {
  return m == MpcReferenceMode::kZero ? "zero" : "as_printed";
}

const char* toString(DisturbanceModel d) {
  return d == DisturbanceModel::kNone ? "none" : "input_step";
}

const char* toString(ThrustBound t) {
  return t == ThrustBound::kRotorLimits ? "rotor_limits" : "none";
}

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
/// Exact-penalty weight of the soft height floor [per m of violation] and the small quadratic
/// term that keeps the Hessian positive definite (docs/model.md §13.6).
constexpr double kFloorPenalty = 1e4, kFloorQuadratic = 1.0;
}  // namespace

// ---------------------------------------------------------------------------------------------

void PidSetpointController::configure(const PidSetpointSettings& s, const VehicleParams& v) {
  v_ = v;
  z_.configure(s.z, s.period_s);
  roll_.configure(s.roll, s.period_s);
  pitch_.configure(s.pitch, s.period_s);
  yaw_.configure(s.yaw, s.period_s);
}

ControlOutput PidSetpointController::update(const State& s, const ReferenceSample& r,
                                            PidSetpointMemory& mem,
                                            ControlCounters& counters) const {
  ControlOutput out;
  out.pos_ref = Eigen::Vector3d(kNaN, kNaN, r.pos_m.z());
  out.euler_ref = r.euler_rad;
  double tilt = std::cos(s[ix::phi]) * std::cos(s[ix::theta]);
  if (tilt < 0.05) {
    // (3.5) divides by cos(phi) cos(theta); near 90 degrees of tilt that is meaningless.
    tilt = 0.05;
    ++counters.u1r_guards;
  }
  const double a_z = z_.update(mem.z, r.pos_m.z(), s[ix::z]);
  out.U_cmd[0] = v_.mass_kg * (v_.gravity_mps2 + a_z) / tilt;                           // (3.5)
  out.U_cmd[1] = v_.Ixx_kgm2 * roll_.update(mem.roll, r.euler_rad[0], s[ix::phi]);      // Fig 3.3
  out.U_cmd[2] = v_.Iyy_kgm2 * pitch_.update(mem.pitch, r.euler_rad[1], s[ix::theta]);  // Fig 3.4
  out.U_cmd[3] = v_.Izz_kgm2 * yaw_.update(mem.yaw, r.euler_rad[2], s[ix::psi]);        // Fig 3.5
  return out;
}

// ---------------------------------------------------------------------------------------------

void MpcController::configure(const MpcSettings& mpc, const AttitudeSettings& att,
                              const VehicleParams& v) {
  s_ = mpc;
  v_ = v;
  const double dt = mpc.dt_s;
  // (4.10): A_z = [1 dt; 0 1], B_z = beta_z [0; 1].
  Eigen::Matrix2d Az;
  Az << 1, dt, 0, 1;
  const Eigen::Vector2d Bz0(0, 1);
  z_.configure(Az, Bz0, mpc.hp, mpc.hc, mpc.Q_z, Eigen::Matrix<double, 1, 1>(mpc.R_z), mpc.G_z);
  // (4.20), rows corrected to the state order (x, u, y, v): B_xy = beta_xy [0 0; 1 0; 0 0; 0 1].
  Eigen::Matrix4d Axy = Eigen::Matrix4d::Zero();
  Axy.topLeftCorner<2, 2>() = Az;
  Axy.bottomRightCorner<2, 2>() = Az;
  Eigen::Matrix<double, 4, 2> Bxy0 = Eigen::Matrix<double, 4, 2>::Zero();
  Bxy0(1, 0) = 1;
  Bxy0(3, 1) = 1;
  xy_.configure(Axy, Bxy0, mpc.hp, mpc.hc, mpc.Q_xy, mpc.R_xy, mpc.G_xy);
  roll_.configure(att.roll, att.period_s);
  pitch_.configure(att.pitch, att.period_s);
  yaw_.configure(att.yaw, att.period_s);
  Xr_z_.setZero(2 * mpc.hp);
  Ur_z_.setZero(mpc.hc);
  Xr_xy_.setZero(4 * mpc.hp);
  Ur_xy_.setZero(2 * mpc.hc);
  // The constrained E-SSPC's work space: z has hc moves (+ a slack for a soft floor) and rows
  // for the thrust box, the move rate, the floor at each prediction step and the slack's sign;
  // x-y has 2 hc moves and rows for the two tilt bounds and the two move rates of each move.
  const int hc = mpc.hc, hp = mpc.hp;
  const bool floor = std::isfinite(mpc.constraints.z_min_m);
  const int nz = hc + (floor ? 1 : 0), mz = 2 * hc + (floor ? hp + 1 : 0);
  J_z_.setZero(nz, nz);
  Jcore_z_.setZero(hc, hc);
  fcore_z_.setZero(hc);
  f_z_.setZero(nz);
  C_z_.setZero(mz, nz);
  lb_z_.setConstant(mz, -kInf);
  ub_z_.setConstant(mz, kInf);
  sol_z_.setZero(nz);
  qp_z_.reserve(nz, mz);
  J_xy_.setZero(2 * hc, 2 * hc);
  f_xy_.setZero(2 * hc);
  C_xy_.setZero(4 * hc, 2 * hc);
  lb_xy_.setConstant(4 * hc, -kInf);
  ub_xy_.setConstant(4 * hc, kInf);
  sol_xy_.setZero(2 * hc);
  qp_xy_.reserve(2 * hc, 4 * hc);
  // ... and the box solver's (bounds only).
  H_z_.setZero(hc, hc);
  lbb_z_.setZero(hc);
  ubb_z_.setZero(hc);
  solb_z_.setZero(hc);
  box_z_.reserve(hc);
  H_xy_.setZero(2 * hc, 2 * hc);
  lbb_xy_.setZero(2 * hc);
  ubb_xy_.setZero(2 * hc);
  box_xy_.reserve(2 * hc);
  moves_z_.setZero(hc);
  moves_xy_.setZero(2 * hc);
  pred_z_.setZero(2 * hp);
  pred_xy_.setZero(4 * hp);
}

void MpcController::countQp(const QpResult& r, const Eigen::VectorXd& multipliers, int rows,
                            ControlCounters& counters, bool& active, int& active_rows) const {
  ++counters.qp_solves;
  counters.qp_solved += r.status == QpStatus::kSolved;
  counters.qp_iteration_limit += r.status == QpStatus::kIterationLimit;
  counters.qp_infeasible += r.status == QpStatus::kInfeasible;
  counters.qp_softened += r.status == QpStatus::kSoftened;
  counters.qp_iterations_max = std::max<long>(counters.qp_iterations_max, r.iterations);
  // Binding: a row with a multiplier (the slack's own sign row does not count).
  active_rows = 0;
  for (int i = 0; i < rows; ++i)
    active_rows += multipliers[i] != 0;
  active = active || active_rows > 0;
}

bool MpcController::boxOnlyZ() const {
  return std::isinf(s_.constraints.move_rate[0]) && !std::isfinite(s_.constraints.z_min_m);
}
bool MpcController::boxOnlyXy() const {
  return std::isinf(s_.constraints.move_rate[1]);
}

namespace {
/// The warm start of a box QP: last sample's active set shifted by one move (`per_move`
/// variables), the last move repeated; a fresh (all free) guess when the size changed.
void shiftActiveSet(BoxQpSolver::ActiveSet& a, int n, int per_move) {
  if (a.size() != n) {
    a.setZero(n);  // the first constrained sample, or hc changed
    return;
  }
  for (int i = 0; i + per_move < n; ++i)
    a[i] = a[i + per_move];
}

double nsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

double MpcController::constrainedZ(double beta, const Eigen::Vector2d& x, double U1r, double t,
                                   const ReferenceSettings& refs, bool printed, MpcMemory& mem,
                                   ControlCounters& counters, bool& active) const {
  const MpcConstraints& k = s_.constraints;
  const int hc = s_.hc, hp = s_.hp;
  const bool floor = std::isfinite(k.z_min_m);
  // U1(j) = u(j) + U1r - d: the thrust box and the move rate in the moves u.
  const double offset = U1r - mem.held.d_z;
  const double b = v_.thrust_coeff;
  const double t_min =
      k.thrust == ThrustBound::kNone ? -kInf : 4 * b * v_.omega_min_radps * v_.omega_min_radps;
  const double t_max =
      k.thrust == ThrustBound::kNone ? kInf : 4 * b * v_.omega_max_radps * v_.omega_max_radps;

  if (boxOnlyZ()) {
    // The thrust box alone: the primal solver on H itself, warm-started (docs/model.md §13.6).
    z_.qpHessian(beta, H_z_);
    if (printed)
      z_.qpTerms(beta, x, Xr_z_, Ur_z_, Xr_z_.tail<2>(), Jcore_z_, fcore_z_);
    else
      z_.qpTerms(beta, x, Jcore_z_, fcore_z_);
    lbb_z_.setConstant(t_min - offset);
    ubb_z_.setConstant(t_max - offset);
    shiftActiveSet(mem.qp_active_z, hc, 1);
    solb_z_.setZero();
    const auto t0 = std::chrono::steady_clock::now();
    const QpResult res =
        box_z_.solve(H_z_, fcore_z_, lbb_z_, ubb_z_, solb_z_, mem.qp_active_z, &Jcore_z_);
    mem.qp_ns[0] = nsSince(t0);
    countQp(res, box_z_.multipliers(), hc, counters, active, mem.qp_active_rows[0]);
    // Every iterate is in the box, so an iteration limit still gives a usable (feasible) move;
    // infeasible means H is not positive definite (an invariant violation): the plain law.
    if (res.status == QpStatus::kInfeasible) {
      moves_z_.noalias() = -(Jcore_z_ * (Jcore_z_.transpose() * fcore_z_));
      moves_z_ = moves_z_.cwiseMax(t_min - offset).cwiseMin(t_max - offset);
      return moves_z_[0];
    }
    moves_z_ = solb_z_;
    return solb_z_[0];
  }

  if (printed)
    z_.qpTerms(beta, x, Xr_z_, Ur_z_, Xr_z_.tail<2>(), Jcore_z_, fcore_z_);
  else
    z_.qpTerms(beta, x, Jcore_z_, fcore_z_);
  J_z_.topLeftCorner(hc, hc) = Jcore_z_;
  f_z_.head(hc) = fcore_z_;
  const double rate = k.move_rate[0];
  C_z_.setZero();
  for (int j = 0; j < hc; ++j) {
    C_z_(j, j) = 1;
    lb_z_[j] = t_min - offset;
    ub_z_[j] = t_max - offset;
    const int r = hc + j;
    C_z_(r, j) = 1;
    if (j == 0) {
      const double prev = mem.has_previous ? mem.held.U1 - offset : 0;
      lb_z_[r] = mem.has_previous ? prev - rate : -kInf;
      ub_z_[r] = mem.has_previous ? prev + rate : kInf;
    } else {
      C_z_(r, j - 1) = -1;
      lb_z_[r] = -rate;
      ub_z_[r] = rate;
    }
  }
  int rows = 2 * hc;
  if (floor) {
    // z_r(k+i) + e_z(k+i) + s >= z_min, e = P x + beta H0 u (row 2 (i-1)); s >= 0 with the
    // cost rho s + s^2 / 2 (J(hc, hc) = 1: the slack's Hessian entry is 1).
    J_z_(hc, hc) = 1 / std::sqrt(kFloorQuadratic);
    f_z_[hc] = kFloorPenalty;
    for (int i = 1; i <= hp; ++i) {
      const int r = 2 * hc + i - 1, row = 2 * (i - 1);
      C_z_.block(r, 0, 1, hc) = beta * z_.H0().row(row);
      C_z_(r, hc) = 1;
      const double z_ref = evaluateReference(refs, t + i * s_.dt_s).pos_m.z();
      lb_z_[r] = k.z_min_m - z_ref - z_.P().row(row).dot(x);
    }
    C_z_(2 * hc + hp, hc) = 1;
    lb_z_[2 * hc + hp] = 0;
    rows = 2 * hc + hp;  // the slack's sign row is not a constraint of the flight
  }
  const auto t0 = std::chrono::steady_clock::now();
  QpResult res = qp_z_.solve(J_z_, f_z_, C_z_, lb_z_, ub_z_, sol_z_);
  if (res.status == QpStatus::kInfeasible && std::isfinite(rate)) {
    // The move rate cannot be met inside the thrust box (e.g. the previous thrust lies outside
    // a box that a live edit just narrowed): the physical bound wins, the move rate is relaxed.
    for (int j = 0; j < hc; ++j) {
      lb_z_[hc + j] = -kInf;
      ub_z_[hc + j] = kInf;
    }
    const int first = res.iterations;
    res = qp_z_.solve(J_z_, f_z_, C_z_, lb_z_, ub_z_, sol_z_);
    res.iterations += first;
    if (res.status == QpStatus::kSolved) res.status = QpStatus::kSoftened;
  }
  mem.qp_ns[0] = nsSince(t0);
  countQp(res, qp_z_.multipliers(), rows, counters, active, mem.qp_active_rows[0]);
  if (res.status != QpStatus::kSolved && res.status != QpStatus::kSoftened) {
    // Fallback: the unconstrained move, clipped to the thrust box.
    moves_z_.noalias() = -(Jcore_z_ * (Jcore_z_.transpose() * fcore_z_));
    moves_z_ = moves_z_.cwiseMax(lb_z_[0]).cwiseMin(std::max(lb_z_[0], ub_z_[0]));
    return moves_z_[0];
  }
  moves_z_ = sol_z_.head(hc);
  return sol_z_[0];
}

Eigen::Vector2d MpcController::constrainedXy(double beta, const Eigen::Vector4d& x,
                                             const Eigen::Vector2d& uxy_r, double psi_r,
                                             bool printed, MpcMemory& mem,
                                             ControlCounters& counters, bool& active) const {
  const MpcConstraints& k = s_.constraints;
  const int hc = s_.hc;
  // u(j) = ũ(j) + o, o = u_r - d. The tilt bound on the rotated components (docs/model.md
  // §13.6): b = u_x sin psi - u_y cos psi = sin phi_r, |b| <= sin L; a = u_x cos psi +
  // u_y sin psi = cos phi_r sin theta_r, |a| <= sin L cos L, which keeps |theta_r| <= L.
  const Eigen::Vector2d o = uxy_r - mem.held.d_xy;
  const double cp = std::cos(psi_r), sp = std::sin(psi_r);
  const double L = k.tilt_rad;
  const double b_max = std::isfinite(L) ? std::sin(L) : kInf;
  const double a_max = std::isfinite(L) ? std::sin(L) * std::cos(L) : kInf;
  const double oa = cp * o[0] + sp * o[1], ob = sp * o[0] - cp * o[1];

  if (boxOnlyXy()) {
    // The tilt bounds alone are a box in v = T u, T = [cos psi  sin psi; sin psi  -cos psi]
    // per move (orthogonal and its own inverse): H_v = T H T, f_v = T f.
    // J_v = T J (J J' = H^-1) gives the unconstrained start without a factorisation.
    xy_.qpHessian(beta, H_xy_);
    if (printed)
      xy_.qpTerms(beta, x, Xr_xy_, Ur_xy_, Xr_xy_.tail<4>(), J_xy_, f_xy_);
    else
      xy_.qpTerms(beta, x, J_xy_, f_xy_);
    const int n = 2 * hc;
    for (int j = 0; j < hc; ++j) {
      const int ia = 2 * j, ib = 2 * j + 1;
      // Rows, then columns, of the pair (ia, ib).
      for (int c = 0; c < n; ++c) {
        const double h0 = H_xy_(ia, c), h1 = H_xy_(ib, c);
        H_xy_(ia, c) = cp * h0 + sp * h1;
        H_xy_(ib, c) = sp * h0 - cp * h1;
      }
      for (int r = 0; r < n; ++r) {
        const double h0 = H_xy_(r, ia), h1 = H_xy_(r, ib);
        H_xy_(r, ia) = cp * h0 + sp * h1;
        H_xy_(r, ib) = sp * h0 - cp * h1;
      }
      for (int c = 0; c < n; ++c) {
        const double j0 = J_xy_(ia, c), j1 = J_xy_(ib, c);
        J_xy_(ia, c) = cp * j0 + sp * j1;
        J_xy_(ib, c) = sp * j0 - cp * j1;
      }
      const double f0 = f_xy_[ia], f1 = f_xy_[ib];
      f_xy_[ia] = cp * f0 + sp * f1;
      f_xy_[ib] = sp * f0 - cp * f1;
      lbb_xy_[ia] = -a_max - oa;
      ubb_xy_[ia] = a_max - oa;
      lbb_xy_[ib] = -b_max - ob;
      ubb_xy_[ib] = b_max - ob;
    }
    shiftActiveSet(mem.qp_active_xy, n, 2);
    sol_xy_.setZero();
    const auto t0 = std::chrono::steady_clock::now();
    const QpResult res =
        box_xy_.solve(H_xy_, f_xy_, lbb_xy_, ubb_xy_, sol_xy_, mem.qp_active_xy, &J_xy_);
    mem.qp_ns[1] = nsSince(t0);
    countQp(res, box_xy_.multipliers(), n, counters, active, mem.qp_active_rows[1]);
    if (res.status == QpStatus::kInfeasible) {
      // Not reachable with finite data (the box is symmetric about -o): the unconstrained move.
      sol_xy_.noalias() = -J_xy_ * (J_xy_.transpose() * f_xy_);
    }
    // Back to the moves: u = T v.
    for (int j = 0; j < hc; ++j) {
      const double va = sol_xy_[2 * j], vb = sol_xy_[2 * j + 1];
      moves_xy_[2 * j] = cp * va + sp * vb;
      moves_xy_[2 * j + 1] = sp * va - cp * vb;
    }
    return moves_xy_.head<2>();
  }

  if (printed)
    xy_.qpTerms(beta, x, Xr_xy_, Ur_xy_, Xr_xy_.tail<4>(), J_xy_, f_xy_);
  else
    xy_.qpTerms(beta, x, J_xy_, f_xy_);
  const double rate = k.move_rate[1];
  C_xy_.setZero();
  for (int j = 0; j < hc; ++j) {
    const int ra = 4 * j, rb = 4 * j + 1;
    C_xy_(ra, 2 * j) = cp;
    C_xy_(ra, 2 * j + 1) = sp;
    lb_xy_[ra] = -a_max - oa;
    ub_xy_[ra] = a_max - oa;
    C_xy_(rb, 2 * j) = sp;
    C_xy_(rb, 2 * j + 1) = -cp;
    lb_xy_[rb] = -b_max - ob;
    ub_xy_[rb] = b_max - ob;
    for (int c = 0; c < 2; ++c) {
      const int r = 4 * j + 2 + c;
      C_xy_(r, 2 * j + c) = 1;
      if (j == 0) {
        const double prev = mem.u_xy_applied[c] - o[c];
        lb_xy_[r] = mem.has_previous ? prev - rate : -kInf;
        ub_xy_[r] = mem.has_previous ? prev + rate : kInf;
      } else {
        C_xy_(r, 2 * (j - 1) + c) = -1;
        lb_xy_[r] = -rate;
        ub_xy_[r] = rate;
      }
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  QpResult res = qp_xy_.solve(J_xy_, f_xy_, C_xy_, lb_xy_, ub_xy_, sol_xy_);
  if (res.status == QpStatus::kInfeasible) {
    // The move rate cannot be met inside the tilt bounds: the tilt wins, the rate is relaxed.
    for (int j = 0; j < hc; ++j)
      for (int c = 0; c < 2; ++c) {
        lb_xy_[4 * j + 2 + c] = -kInf;
        ub_xy_[4 * j + 2 + c] = kInf;
      }
    const int first = res.iterations;
    res = qp_xy_.solve(J_xy_, f_xy_, C_xy_, lb_xy_, ub_xy_, sol_xy_);
    res.iterations += first;
    if (res.status == QpStatus::kSolved) res.status = QpStatus::kSoftened;
  }
  mem.qp_ns[1] = nsSince(t0);
  countQp(res, qp_xy_.multipliers(), 4 * hc, counters, active, mem.qp_active_rows[1]);
  if (res.status != QpStatus::kSolved && res.status != QpStatus::kSoftened) {
    // Fallback: the unconstrained move (the post-hoc tilt limit still applies after it).
    sol_xy_.noalias() = -J_xy_ * (J_xy_.transpose() * f_xy_);
  }
  moves_xy_ = sol_xy_;
  return sol_xy_.head<2>();
}

void MpcController::mpcSample(const State& s, double t, const ReferenceSettings& refs,
                              MpcMemory& mem, ControlCounters& counters,
                              MpcPrediction* prediction) const {
  const double m = v_.mass_kg, g = v_.gravity_mps2, dt = s_.dt_s;
  const ReferenceSample r = evaluateReference(refs, t);
  const bool printed = s_.reference_mode == MpcReferenceMode::kAsPrinted;
  ++counters.mpc_steps;
  mem.qp_ns[0] = mem.qp_ns[1] = -1;
  mem.qp_active_rows[0] = mem.qp_active_rows[1] = 0;

  // z subsystem. Error state (4.8) against the moving reference; the angles are frozen
  // parameters over the horizon (§4.2).
  double cc = std::cos(s[ix::theta]) * std::cos(s[ix::phi]);
  if (cc < 0.05) {
    cc = 0.05;
    ++counters.u1r_guards;
  }
  const Eigen::Vector2d x_z(s[ix::z] - r.pos_m.z(), s[ix::vz] - r.vel_mps.z());
  const double beta_z = dt * cc / m;                 // (4.10)
  const double U1r = m * (r.acc_mps2.z() + g) / cc;  // (4.5)
  // Learned feed-forward (docs/model.md §18.3): the residual acceleration of the learned model
  // at the measured state, under the last thrust (each rotor at its share: u = U1 / (m g)),
  // taken as a known input disturbance of each subsystem: d = m a / cc for z, m a / U1 for x-y.
  Eigen::Vector3d a_ff = Eigen::Vector3d::Zero();
  if (learned_) {
    const double U1_est = mem.has_previous ? mem.held.U1 : U1r;
    a_ff = learned_->residual(s, Vec4::Constant(U1_est / (m * g)));
  }
  const double dk_z = m * a_ff.z() / cc;
  const Eigen::Vector4d x_xy(s[ix::x] - r.pos_m.x(), s[ix::vx] - r.vel_mps.x(),
                             s[ix::y] - r.pos_m.y(), s[ix::vy] - r.vel_mps.y());

  // Disturbance observer (docs/model.md §13.5): the model x(k+1) = A x + beta B0 (u + d) with a
  // constant d. B0 acts on the velocities only, so the velocity innovation (measured minus
  // predicted) over beta is the disturbance that explains it; the estimate moves towards it by
  // 1 - p per sample, and its error shrinks by the pole p at every sample.
  if (s_.disturbance_model == DisturbanceModel::kNone) {
    // Without the model there is no estimate (also after a live switch away from it).
    mem.held.d_z = 0;
    mem.held.d_xy.setZero();
  } else if (mem.has_previous) {
    const double gain = 1 - s_.observer_pole;
    if (mem.beta_z_previous != 0) {
      const double v_pred =
          mem.x_z_previous[1] +
          mem.beta_z_previous * (mem.u_z_previous + mem.held.d_z + mem.dk_z_previous);
      mem.held.d_z += gain * (x_z[1] - v_pred) / mem.beta_z_previous;
    }
    if (mem.beta_xy_previous != 0) {
      for (int i = 0; i < 2; ++i) {
        const double v_pred = mem.x_xy_previous[2 * i + 1] +
                              mem.beta_xy_previous *
                                  (mem.u_xy_previous[i] + mem.held.d_xy[i] + mem.dk_xy_previous[i]);
        mem.held.d_xy[i] += gain * (x_xy[2 * i + 1] - v_pred) / mem.beta_xy_previous;
      }
    }
  }
  const bool constrained = s_.constraints.enabled;
  bool active = false;
  double u_z;
  if (!printed) {
    u_z = constrained ? constrainedZ(beta_z, x_z, U1r, t, refs, false, mem, counters, active)
                      : z_.firstMove(beta_z, x_z)[0];
  } else {
    // (4.13)/(4.14) as printed: differences of the reference state from time k, and of the
    // reference input from time k-1 (the first sample uses U1r(k) for U1r(k-1)).
    const double U1r_prev = mem.has_previous ? mem.U1r_previous : U1r;
    for (int j = 1; j <= s_.hp; ++j) {
      const ReferenceSample rj = evaluateReference(refs, t + j * dt);
      Xr_z_[2 * (j - 1)] = rj.pos_m.z() - r.pos_m.z();
      Xr_z_[2 * (j - 1) + 1] = rj.vel_mps.z() - r.vel_mps.z();
    }
    for (int j = 0; j < s_.hc; ++j) {
      const ReferenceSample rj = evaluateReference(refs, t + j * dt);
      Ur_z_[j] = m * (rj.acc_mps2.z() + g) / cc - U1r_prev;
    }
    u_z = constrained ? constrainedZ(beta_z, x_z, U1r, t, refs, true, mem, counters, active)
                      : z_.firstMove(beta_z, x_z, Xr_z_, Ur_z_, Xr_z_.tail<2>())[0];
  }
  // (4.14); with the observer the input that the model with d needs, u + d = the nominal move
  // (the cost then weighs the input against its steady-state target U1r - d: offset-free).
  const double U1 = u_z + U1r - mem.held.d_z - dk_z;

  // x-y subsystem with this sample's U1 (4.20).
  const double beta_xy = dt * U1 / m;
  const double inv_U1 = std::abs(U1) > 1e-9 ? 1.0 / U1 : 0.0;
  const Eigen::Vector2d uxy_r = m * inv_U1 * r.acc_mps2.head<2>();  // (4.16)
  const Eigen::Vector2d dk_xy = m * inv_U1 * a_ff.head<2>();
  Eigen::Vector2d u_xy_tilde;
  double psi_r = r.euler_rad[2];
  if (refs.heading == HeadingMode::kVelocity && refs.type != ReferenceType::kSetpoint) {
    // Face the direction of travel (docs/model.md §14.3): unwrapped against the previous
    // sample's psi_r (the nearest branch), held while the reference is at rest.
    const double travel = travelHeading(r);
    if (mem.has_previous) {
      psi_r = std::isnan(travel)
                  ? mem.held.psi_r
                  : mem.held.psi_r + std::remainder(travel - mem.held.psi_r, 2 * std::numbers::pi);
    }
  }
  if (!printed) {
    u_xy_tilde = constrained
                     ? constrainedXy(beta_xy, x_xy, uxy_r, psi_r, false, mem, counters, active)
                     : xy_.firstMove(beta_xy, x_xy);
  } else {
    const Eigen::Vector2d uxy_r_prev = mem.has_previous ? mem.uxy_r_previous : uxy_r;
    for (int j = 1; j <= s_.hp; ++j) {
      const ReferenceSample rj = evaluateReference(refs, t + j * dt);
      Xr_xy_.segment<4>(4 * (j - 1)) << rj.pos_m.x() - r.pos_m.x(), rj.vel_mps.x() - r.vel_mps.x(),
          rj.pos_m.y() - r.pos_m.y(), rj.vel_mps.y() - r.vel_mps.y();
    }
    for (int j = 0; j < s_.hc; ++j) {
      const ReferenceSample rj = evaluateReference(refs, t + j * dt);
      Ur_xy_.segment<2>(2 * j) = m * inv_U1 * rj.acc_mps2.head<2>() - uxy_r_prev;
    }
    u_xy_tilde = constrained
                     ? constrainedXy(beta_xy, x_xy, uxy_r, psi_r, true, mem, counters, active)
                     : xy_.firstMove(beta_xy, x_xy, Xr_xy_, Ur_xy_, Xr_xy_.tail<4>());
  }
  if (active) ++counters.constraint_active_samples;
  const Eigen::Vector2d u_xy = u_xy_tilde + uxy_r - mem.held.d_xy - dk_xy;  // (4.22)
  if (prediction) {
    // The closed forms computed the first moves only: the rest from the same solve.
    if (!constrained) {
      z_.lastMoves(moves_z_);
      xy_.lastMoves(moves_xy_);
    }
    predict(t, refs, x_z, beta_z, x_xy, beta_xy, mem, *prediction);
  }

  // Reference angles (4.24)/(4.25), asin arguments clipped to [-1, 1], then the tilt limit.
  auto clippedAsin = [&](double a) {
    if (a > 1 || a < -1) {
      ++counters.asin_clips;
      a = std::clamp(a, -1.0, 1.0);
    }
    return std::asin(a);
  };
  double phi_r = clippedAsin(u_xy[0] * std::sin(psi_r) - u_xy[1] * std::cos(psi_r));
  double theta_r =
      clippedAsin((u_xy[0] * std::cos(psi_r) + u_xy[1] * std::sin(psi_r)) / std::cos(phi_r));
  if (std::isfinite(s_.tilt_limit_rad)) {
    const double lim = s_.tilt_limit_rad;
    if (std::abs(phi_r) > lim || std::abs(theta_r) > lim) ++counters.tilt_limited;
    phi_r = std::clamp(phi_r, -lim, lim);
    theta_r = std::clamp(theta_r, -lim, lim);
  }

  mem.held.U1 = U1;
  mem.held.U1r = U1r;
  mem.held.u_xy = u_xy;
  mem.held.phi_r = phi_r;
  mem.held.theta_r = theta_r;
  mem.held.psi_r = psi_r;
  mem.U1r_previous = U1r;
  mem.uxy_r_previous = uxy_r;
  mem.has_previous = true;
  // What the observer predicts the next sample from: the inputs in the model's terms (u - u_r,
  // i.e. the moves the subsystems applied, disturbance compensation included).
  mem.x_z_previous = x_z;
  mem.x_xy_previous = x_xy;
  mem.beta_z_previous = beta_z;
  mem.beta_xy_previous = beta_xy;
  mem.dk_z_previous = dk_z;
  mem.dk_xy_previous = dk_xy;
  mem.u_z_previous = U1 - U1r;
  // The (u_x, u_y) the angles really ask for after the clip and the tilt limit, u = R_WB e3
  // with (phi_r, theta_r, psi_r): a limited command is not mistaken for a disturbance (no
  // windup of the estimate).
  const double cf = std::cos(phi_r), sf = std::sin(phi_r), st = std::sin(theta_r),
               cp = std::cos(psi_r), sp = std::sin(psi_r);
  const Eigen::Vector2d u_applied(cf * st * cp + sf * sp, cf * st * sp - sf * cp);
  mem.u_xy_previous = u_applied - uxy_r;
  mem.u_xy_applied = u_applied;
}

void MpcController::predict(double t, const ReferenceSettings& refs, const Eigen::Vector2d& x_z,
                            double beta_z, const Eigen::Vector4d& x_xy, double beta_xy,
                            const MpcMemory& mem, MpcPrediction& p) const {
  const int hp = s_.hp;
  // (4.12)/(4.17): the error states over the horizon for the chosen moves.
  pred_z_.noalias() = z_.P() * x_z;
  pred_z_.noalias() += beta_z * (z_.H0() * moves_z_);
  pred_xy_.noalias() = xy_.P() * x_xy;
  pred_xy_.noalias() += beta_xy * (xy_.H0() * moves_xy_);
  if (p.pos_m.cols() != hp + 1) p.pos_m.resize(3, hp + 1);
  p.t = t;
  const ReferenceSample r0 = evaluateReference(refs, t);
  p.pos_m.col(0) = r0.pos_m + Eigen::Vector3d(x_xy[0], x_xy[2], x_z[0]);
  for (int j = 1; j <= hp; ++j) {
    const ReferenceSample rj = evaluateReference(refs, t + j * s_.dt_s);
    p.pos_m.col(j) = rj.pos_m + Eigen::Vector3d(pred_xy_[4 * (j - 1)], pred_xy_[4 * (j - 1) + 2],
                                                pred_z_[2 * (j - 1)]);
  }
  p.active_rows[0] = mem.qp_active_rows[0];
  p.active_rows[1] = mem.qp_active_rows[1];
}

ControlOutput MpcController::attitudeSample(const State& s, const ReferenceSample& r,
                                            MpcMemory& mem) const {
  const MpcHeld& h = mem.held;
  ControlOutput out;
  out.pos_ref = r.pos_m;
  out.euler_ref = Eigen::Vector3d(h.phi_r, h.theta_r, h.psi_r);
  out.U_cmd[0] = h.U1;                                                       // (4.14)
  out.U_cmd[1] = v_.Ixx_kgm2 * roll_.update(mem.roll, h.phi_r, s[ix::phi]);  // (4.29)
  out.U_cmd[2] = v_.Iyy_kgm2 * pitch_.update(mem.pitch, h.theta_r, s[ix::theta]);
  // A heading that moves (docs/model.md §14.3) is followed at the attitude rate: the reference's
  // psi_r(t) on the branch nearest the MPC's held psi_r (so the wrapped travel heading is
  // unwrapped too), instead of a 10 Hz staircase whose every step would kick the D term.
  const double psi_r =
      r.heading_varies ? h.psi_r + std::remainder(r.euler_rad.z() - h.psi_r, 2 * std::numbers::pi)
                       : h.psi_r;
  out.euler_ref[2] = psi_r;
  out.U_cmd[3] = v_.Izz_kgm2 * yaw_.update(mem.yaw, psi_r, s[ix::psi]);
  return out;
}

}  // namespace quadtrack
