#include "quadtrack/analysis.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <unsupported/Eigen/MatrixFunctions>

#include "quadtrack/controllers.h"
#include "quadtrack/nmpc.h"
#include "quadtrack/scenario.h"

namespace quadtrack {

namespace {
constexpr double kPi = std::numbers::pi;

/// Eigenvalues of a real matrix, largest modulus first (ties: by real part, then imaginary).
std::vector<std::complex<double>> sortedEigenvalues(const Eigen::MatrixXd& A) {
  std::vector<std::complex<double>> out;
  if (A.size() == 0) return out;
  Eigen::EigenSolver<Eigen::MatrixXd> es(A, false);
  for (Eigen::Index i = 0; i < es.eigenvalues().size(); ++i)
    out.push_back(es.eigenvalues()[i]);
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    if (std::abs(a) != std::abs(b)) return std::abs(a) > std::abs(b);
    if (a.real() != b.real()) return a.real() > b.real();
    return a.imag() > b.imag();
  });
  return out;
}

double spectralRadius(const std::vector<std::complex<double>>& ev) {
  return ev.empty() ? 0.0 : std::abs(ev.front());
}

/// The E-SSPC's first-move gain: firstMove is linear in x (zero reference vectors), so its
/// columns are the moves of the unit error states.
template <int NX, int NU>
Eigen::MatrixXd firstMoveGain(const Esspc<NX, NU>& e, double beta) {
  Eigen::Matrix<double, NU, NX> K;
  for (int i = 0; i < NX; ++i) {
    const Eigen::Matrix<double, NU, 1> u = e.firstMove(beta, Eigen::Matrix<double, NX, 1>::Unit(i));
    for (int r = 0; r < NU; ++r)
      K(r, i) = u[r];
  }
  return Eigen::MatrixXd(K);
}

template <int NX, int NU>
EsspcLoopAnalysis esspcLoop(const Esspc<NX, NU>& e, const std::string& name,
                            std::vector<std::string> states, std::vector<std::string> inputs,
                            double dt, double beta, double beta_plant, bool mismatch) {
  EsspcLoopAnalysis a;
  a.subsystem = name;
  a.states = std::move(states);
  a.inputs = std::move(inputs);
  a.dt_s = dt;
  a.beta = beta;
  a.K = firstMoveGain(e, beta);
  // x(k+1) = A x + beta B0 u with u = K x (4.9)/(4.16).
  a.A_cl = e.A() + beta * e.B0() * a.K;
  a.eigenvalues = sortedEigenvalues(a.A_cl);
  a.spectral_radius = spectralRadius(a.eigenvalues);
  a.stable = a.spectral_radius < 1;
  if (mismatch) {
    // The same law around the simulated vehicle: its velocity changes by beta_plant per move.
    a.has_plant = true;
    a.beta_plant = beta_plant;
    a.eigenvalues_plant = sortedEigenvalues(e.A() + beta_plant * e.B0() * a.K);
    a.spectral_radius_plant = spectralRadius(a.eigenvalues_plant);
    a.stable_plant = a.spectral_radius_plant < 1;
  }
  return a;
}

/// The NMPC at hover: the unconstrained condensed program about the equilibrium (u = 1) gives
/// du = -H^-1 G' W Phi dx0, whose first block is K; then the eigenvalues of Ad + Bd K.
NmpcHoverAnalysis nmpcHover(const NmpcSettings& s, const VehicleParams& v, const VehicleParams& p,
                            bool mismatch) {
  NmpcHoverAnalysis a;
  a.dt_s = s.dt_s;
  const int N = s.horizon, n = 4 * N;
  State hover = State::Zero();
  const NmpcModel model(v);
  Mat12 Ad;
  Mat12x4 Bd;
  model.step(hover, Vec4::Ones(), s.dt_s, s.rk4_steps, &Ad, &Bd);
  Eigen::Matrix<double, 12, 1> w;
  w << s.Q_position[0], s.Q_velocity[0], s.Q_position[1], s.Q_velocity[1], s.Q_position[2],
      s.Q_velocity[2], s.Q_attitude[0], s.Q_rates[0], s.Q_attitude[1], s.Q_rates[1],
      s.Q_attitude[2], s.Q_rates[2];
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(12 * N, n), Phi(12 * N, 12);
  Eigen::VectorXd W(12 * N);
  Mat12 Ak = Mat12::Identity();
  for (int k = 1; k <= N; ++k) {
    Ak = Ad * Ak;
    Phi.block<12, 12>(12 * (k - 1), 0) = Ak;
    W.segment<12>(12 * (k - 1)) = (k == N ? s.terminal_factor : 1.0) * w;
    Mat12x4 M = Bd;
    for (int j = k - 1; j >= 0; --j) {  // block (k, j) = Ad^(k-1-j) Bd
      G.block<12, 4>(12 * (k - 1), 4 * j) = M;
      M = Ad * M;
    }
  }
  const Eigen::MatrixXd H =
      G.transpose() * W.asDiagonal() * G + s.R_input * Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd F = G.transpose() * W.asDiagonal() * Phi;
  a.K = -H.ldlt().solve(F).topRows(4);
  a.eigenvalues = sortedEigenvalues(Ad + Bd * a.K);
  a.spectral_radius = spectralRadius(a.eigenvalues);
  a.stable = a.spectral_radius < 1;
  if (mismatch) {
    // The same law about the simulated vehicle (K acts on u = W^2 / W_H^2 of the controllers'
    // vehicle: the plant's hover needs W_H^2 of its own, so its discrete model is taken at the
    // controllers' hover input, which it does not hold exactly; the linearisation is about it).
    const NmpcModel plant(p);
    Mat12 Ap;
    Mat12x4 Bp;
    plant.step(hover, Vec4::Constant(model.hoverSquared() / plant.hoverSquared()), s.dt_s,
               s.rk4_steps, &Ap, &Bp);
    Bp *= model.hoverSquared() / plant.hoverSquared();  // per controllers' normalised unit
    a.has_plant = true;
    a.eigenvalues_plant = sortedEigenvalues(Ap + Bp * a.K);
    a.spectral_radius_plant = spectralRadius(a.eigenvalues_plant);
    a.stable_plant = a.spectral_radius_plant < 1;
  }
  return a;
}

/// Phase difference wrapped to (-pi, pi].
double wrapPi(double a) {
  return std::remainder(a, 2 * kPi);
}
}  // namespace

// ---------------------------------------------------------------------------------------------
// The sampled loop

SampledLoop::SampledLoop(const PidGains& g, double Ts, double k, double c, double tau, int delay)
    : g_(g), Ts_(Ts), k_(k), c_(c), tau_(tau), d_(delay) {
  alpha_ = 1.0 - std::exp(-g.N * Ts);
  // Continuous plant: y' = v, v' = -c v + k f, and f = u (no lag) or f' = (u - f) / tau.
  const int n = tau > 0 ? 3 : 2;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd B = Eigen::VectorXd::Zero(n);
  A(0, 1) = 1;
  A(1, 1) = -c;
  if (tau > 0) {
    A(1, 2) = k;
    A(2, 2) = -1 / tau;
    B[2] = 1 / tau;
  } else {
    B[1] = k;
  }
  // Zero-order hold: exp([A B; 0 0] Ts) = [Phi Gamma; 0 1].
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + 1, n + 1);
  M.topLeftCorner(n, n) = A * Ts;
  M.topRightCorner(n, 1) = B * Ts;
  const Eigen::MatrixXd E = M.exp();
  Phi_ = E.topLeftCorner(n, n);
  Gamma_ = E.topRightCorner(n, 1);
  C_ = Eigen::RowVectorXd::Zero(n);
  C_[0] = 1;
}

int SampledLoop::integrators() const {
  return (c_ == 0 ? 2 : 1) + (g_.I != 0 ? 1 : 0);
}

std::complex<double> SampledLoop::atZ(std::complex<double> z) const {
  using cd = std::complex<double>;
  const int n = static_cast<int>(Phi_.rows());
  // G(z) = C (z I - Phi)^-1 Gamma, times z^-d for the delay line.
  const Eigen::MatrixXcd zI_Phi = z * Eigen::MatrixXcd::Identity(n, n) - Phi_.cast<cd>();
  const cd G =
      (C_.cast<cd>() * zI_Phi.partialPivLu().solve(Gamma_.cast<cd>()))(0, 0) * std::pow(z, -d_);
  // C(z) = P + I Ts / (z - 1) + D N (z - 1) / (z - (1 - alpha)) (pid.h).
  cd Cz = g_.P;
  if (g_.I != 0) Cz += g_.I * Ts_ / (z - 1.0);
  if (g_.D != 0) Cz += g_.D * g_.N * (z - 1.0) / (z - (1.0 - alpha_));
  return Cz * G;
}

Eigen::MatrixXd SampledLoop::closedLoopMatrix() const {
  // States: plant (n), delay line (d: w_1 = y one sample late, ..., w_d), integral (when
  // I != 0: else it never reaches u and would add an eigenvalue 1 of its own), filter (D != 0).
  const int n = static_cast<int>(Phi_.rows());
  const bool has_i = g_.I != 0, has_d = g_.D != 0;
  const int iw = n, ii = n + d_, iff = ii + (has_i ? 1 : 0);
  const int N = iff + (has_d ? 1 : 0);
  // The measured output and the error e = 0 - y_m (reference 0) as rows over the state.
  Eigen::RowVectorXd e = Eigen::RowVectorXd::Zero(N);
  if (d_ == 0)
    e.head(n) = -C_;
  else
    e[iw + d_ - 1] = -1;
  // u = P e + I x_i + D N (e - x_f).
  Eigen::RowVectorXd u = (g_.P + (has_d ? g_.D * g_.N : 0.0)) * e;
  if (has_i) u[ii] += g_.I;
  if (has_d) u[iff] -= g_.D * g_.N;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(N, N);
  A.topLeftCorner(n, n) = Phi_;
  A.topRows(n) += Gamma_ * u;
  for (int j = 0; j < d_; ++j) {
    if (j == 0)
      A.block(iw, 0, 1, n) = C_;
    else
      A(iw + j, iw + j - 1) = 1;
  }
  if (has_i) {
    A.row(ii) = Ts_ * e;
    A(ii, ii) += 1;
  }
  if (has_d) {
    A.row(iff) = alpha_ * e;
    A(iff, iff) += 1 - alpha_;
  }
  return A;
}

std::vector<BodePoint> PidLoopAnalysis::bode(int n, double w_min) const {
  std::vector<BodePoint> out;
  const double w_max = kPi / loop.Ts() * (1 - 1e-6);
  if (n < 2 || !(w_min > 0) || w_min >= w_max) return out;
  const double lo = std::log(w_min), hi = std::log(w_max);
  double phase = 0, previous = 0;
  for (int i = 0; i < n; ++i) {
    const double w = std::exp(lo + (hi - lo) * i / (n - 1));
    const std::complex<double> L = loop.openLoop(w);
    const double a = std::arg(L);
    if (i == 0) {
      // The branch of the low-frequency asymptote, -90 degrees per integrator.
      const double target = -kPi / 2 * loop.integrators();
      phase = a + 2 * kPi * std::round((target - a) / (2 * kPi));
    } else {
      phase += wrapPi(a - previous);
    }
    previous = a;
    out.push_back({w, 20 * std::log10(std::abs(L)), phase * 180 / kPi});
  }
  return out;
}

namespace {
/// Margins of one loop from a fine log grid, each crossing refined by bisection.
void computeMargins(PidLoopAnalysis& a) {
  const SampledLoop& L = a.loop;
  const std::vector<BodePoint> grid = a.bode(4000, 1e-4);
  auto logMag = [&](double w) { return std::log(std::abs(L.openLoop(w))); };
  // The phase at w, unwrapped from a grid point at w0 with phase p0 [rad] (the grid is fine
  // enough that the phase moves by less than pi between neighbours).
  auto phaseFrom = [&](double w0, double p0, double w) {
    return p0 + wrapPi(std::arg(L.openLoop(w)) - std::arg(L.openLoop(w0)));
  };
  double best_pm = std::numeric_limits<double>::infinity();
  double best_gm = std::numeric_limits<double>::infinity();
  for (std::size_t i = 1; i < grid.size(); ++i) {
    const BodePoint &p = grid[i - 1], &q = grid[i];
    // Gain crossover: |L| passes 1.
    if ((p.magnitude_db > 0) != (q.magnitude_db > 0) && std::isfinite(q.magnitude_db)) {
      double lo = std::log(p.w_radps), hi = std::log(q.w_radps);
      const bool rising = logMag(p.w_radps) < 0;
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        ((logMag(std::exp(mid)) < 0) == rising ? lo : hi) = mid;
      }
      const double w = std::exp(0.5 * (lo + hi));
      const double ph = phaseFrom(p.w_radps, p.phase_deg * kPi / 180, w);
      const double pm = wrapPi(ph + kPi) * 180 / kPi;
      if (pm < best_pm) {
        best_pm = pm;
        a.phase_margin_deg = pm;
        a.crossover_rad_s = w;
      }
    }
    // Phase crossover: the phase passes -180 + 360 j degrees.
    const double qa = std::floor((p.phase_deg + 180) / 360),
                 qb = std::floor((q.phase_deg + 180) / 360);
    if (qa != qb) {
      const double target = (std::max(qa, qb) * 360 - 180) * kPi / 180;
      const double p0 = p.phase_deg * kPi / 180;
      double lo = std::log(p.w_radps), hi = std::log(q.w_radps);
      const bool rising = p.phase_deg < q.phase_deg;
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        ((phaseFrom(p.w_radps, p0, std::exp(mid)) < target) == rising ? lo : hi) = mid;
      }
      const double w = std::exp(0.5 * (lo + hi));
      const double gm = -20 * std::log10(std::abs(L.openLoop(w)));
      a.gain_margins_db.push_back(gm);
      a.phase_crossovers_rad_s.push_back(w);
      if (std::abs(gm) < std::abs(best_gm)) {
        best_gm = gm;
        a.gain_margin_db = gm;
        a.phase_crossover_rad_s = w;
      }
    }
  }
}

}  // namespace

PidLoopAnalysis analyzeLoop(const std::string& name, const std::string& settings, const PidGains& g,
                            double Ts, double k, double c, double tau, int delay) {
  PidLoopAnalysis a;
  a.name = name;
  a.settings = settings;
  a.period_s = Ts;
  a.plant_gain = k;
  a.damping_1ps = c;
  a.motor_time_constant_s = tau;
  a.delay_samples = delay;
  a.loop = SampledLoop(g, Ts, k, c, tau, delay);
  a.poles = sortedEigenvalues(a.loop.closedLoopMatrix());
  a.spectral_radius = spectralRadius(a.poles);
  a.stable = a.spectral_radius < 1;
  computeMargins(a);
  return a;
}

Analysis analyze(const Scenario& sc) {
  if (Issues issues = sc.validate(); !issues.empty()) throw InputError(std::move(issues));
  Analysis out;
  out.scenario = sc.name;
  out.controller = toString(sc.controller);
  const VehicleParams& v = sc.vehicle;
  const VehicleParams p = sc.plantVehicle();
  const double Ts = sc.controllerPeriod();
  const int delay = static_cast<int>(std::lround(sc.sensors.delay_s / Ts));
  const double tau = p.motor_time_constant_s;
  // Each loop at hover: k = what the controller multiplies by over what the plant divides by.
  const double k_z = v.mass_kg / p.mass_kg, c_z = p.drag_Nspm.z() / p.mass_kg;
  const double k_phi = v.Ixx_kgm2 / p.Ixx_kgm2, k_theta = v.Iyy_kgm2 / p.Iyy_kgm2,
               k_psi = v.Izz_kgm2 / p.Izz_kgm2;
  if (sc.controller == ControllerType::kPid) {
    const PidSetpointSettings& s = sc.pid;
    out.loops.push_back(analyzeLoop("z", "pid.z", s.z, Ts, k_z, c_z, tau, delay));
    out.loops.push_back(analyzeLoop("roll", "pid.roll", s.roll, Ts, k_phi, 0, tau, delay));
    out.loops.push_back(analyzeLoop("pitch", "pid.pitch", s.pitch, Ts, k_theta, 0, tau, delay));
    out.loops.push_back(analyzeLoop("yaw", "pid.yaw", s.yaw, Ts, k_psi, 0, tau, delay));
  } else if (sc.controller == ControllerType::kMpc) {
    MpcController mpc;
    mpc.configure(sc.mpc, sc.attitude, v);
    const double dt = sc.mpc.dt_s, g = v.gravity_mps2;
    const bool mismatch = sc.hasPlantMismatch();
    out.has_esspc = true;
    // (4.10) beta_z = dt cos(theta) cos(phi) / m and (4.20) beta_xy = dt U1 / m at hover.
    out.z = esspcLoop(mpc.zSubsystem(), "z", {"z", "z_dot"}, {"U1"}, dt, dt / v.mass_kg,
                      dt / p.mass_kg, mismatch);
    out.xy = esspcLoop(mpc.xySubsystem(), "xy", {"x", "x_dot", "y", "y_dot"}, {"u_x", "u_y"}, dt,
                       dt * g, dt * v.mass_kg * g / p.mass_kg, mismatch);
    const AttitudeSettings& s = sc.attitude;
    out.loops.push_back(analyzeLoop("roll", "attitude.roll", s.roll, Ts, k_phi, 0, tau, delay));
    out.loops.push_back(
        analyzeLoop("pitch", "attitude.pitch", s.pitch, Ts, k_theta, 0, tau, delay));
    out.loops.push_back(analyzeLoop("yaw", "attitude.yaw", s.yaw, Ts, k_psi, 0, tau, delay));
  }
  if (sc.controller == ControllerType::kNmpc) {
    out.has_nmpc = true;
    out.nmpc = nmpcHover(sc.nmpc, v, p, sc.hasPlantMismatch());
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// JSON

namespace {
using J = nlohmann::ordered_json;
J number(double x) {
  return std::isfinite(x) ? J(x) : J(nullptr);
}
J complexList(const std::vector<std::complex<double>>& v) {
  J a = J::array();
  for (const auto& c : v)
    a.push_back({c.real(), c.imag()});
  return a;
}
J matrix(const Eigen::MatrixXd& M) {
  J rows = J::array();
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    J r = J::array();
    for (Eigen::Index j = 0; j < M.cols(); ++j)
      r.push_back(M(i, j));
    rows.push_back(r);
  }
  return rows;
}
J numbers(const std::vector<double>& v) {
  J a = J::array();
  for (double x : v)
    a.push_back(number(x));
  return a;
}
J esspcJson(const EsspcLoopAnalysis& a) {
  J j;
  j["dt_s"] = a.dt_s;
  j["beta"] = a.beta;
  j["states"] = a.states;
  j["inputs"] = a.inputs;
  j["K"] = matrix(a.K);
  j["A_cl"] = matrix(a.A_cl);
  j["eigenvalues"] = complexList(a.eigenvalues);
  j["spectral_radius"] = a.spectral_radius;
  j["stable"] = a.stable;
  if (a.has_plant)
    j["with_plant"] = {{"beta", a.beta_plant},
                       {"eigenvalues", complexList(a.eigenvalues_plant)},
                       {"spectral_radius", a.spectral_radius_plant},
                       {"stable", a.stable_plant}};
  return j;
}
}  // namespace

std::string analysisToJson(const Analysis& a) {
  J j;
  j["scenario"] = a.scenario;
  j["controller"] = a.controller;
  if (a.has_esspc)
    j["esspc"] = {{"z", esspcJson(a.z)}, {"xy", esspcJson(a.xy)}};
  else
    j["esspc"] = nullptr;
  if (a.has_nmpc) {
    J n;
    n["dt_s"] = a.nmpc.dt_s;
    n["K"] = matrix(a.nmpc.K);
    n["eigenvalues"] = complexList(a.nmpc.eigenvalues);
    n["spectral_radius"] = a.nmpc.spectral_radius;
    n["stable"] = a.nmpc.stable;
    if (a.nmpc.has_plant)
      n["with_plant"] = {{"eigenvalues", complexList(a.nmpc.eigenvalues_plant)},
                         {"spectral_radius", a.nmpc.spectral_radius_plant},
                         {"stable", a.nmpc.stable_plant}};
    j["nmpc"] = n;
  }
  J pid = J::object();
  for (const PidLoopAnalysis& l : a.loops) {
    J e;
    e["settings"] = l.settings;
    e["period_s"] = l.period_s;
    e["model"] = {{"plant_gain", l.plant_gain},
                  {"damping_1ps", l.damping_1ps},
                  {"motor_time_constant_s", l.motor_time_constant_s},
                  {"delay_samples", l.delay_samples}};
    e["gain_margin_db"] = number(l.gain_margin_db);
    e["phase_crossover_rad_s"] = number(l.phase_crossover_rad_s);
    e["phase_margin_deg"] = number(l.phase_margin_deg);
    e["crossover_rad_s"] = number(l.crossover_rad_s);
    e["gain_margins_db"] = numbers(l.gain_margins_db);
    e["phase_crossovers_rad_s"] = numbers(l.phase_crossovers_rad_s);
    e["poles"] = complexList(l.poles);
    e["spectral_radius"] = l.spectral_radius;
    e["stable"] = l.stable;
    pid[l.name] = e;
  }
  j["pid"] = pid;
  return j.dump(2) + "\n";
}

}  // namespace quadtrack
