#include "quadtrack/environment.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <unsupported/Eigen/MatrixFunctions>

namespace quadtrack {

namespace {
constexpr double kPi = std::numbers::pi;
constexpr double kFt = 0.3048;  // m per ft

std::uint64_t splitmix64(std::uint64_t& x) {
  std::uint64_t z = (x += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

std::uint64_t rotl(std::uint64_t x, int k) {
  return (x << k) | (x >> (64 - k));
}

/// Cholesky factor of a symmetric positive semi-definite n x n block (n = 1 or 2); a zero
/// block stays zero.
Eigen::Matrix2d choleskyOf(const Eigen::Matrix2d& M, int n) {
  Eigen::Matrix2d L = Eigen::Matrix2d::Zero();
  if (n == 1) {
    L(0, 0) = std::sqrt(std::max(0.0, M(0, 0)));
    return L;
  }
  Eigen::LLT<Eigen::Matrix2d> llt(M);
  if (llt.info() == Eigen::Success) return llt.matrixL();
  // Semi-definite (cannot happen for the Dryden filters, whose noise reaches both states):
  // fall back to the diagonal.
  L(0, 0) = std::sqrt(std::max(0.0, M(0, 0)));
  L(1, 1) = std::sqrt(std::max(0.0, M(1, 1)));
  return L;
}

/// K / (1 + T s): one state, x' = -x/T + n, y = (K/T) x.
ShapingFilter firstOrder(double K, double T) {
  ShapingFilter f;
  f.n = 1;
  f.A(0, 0) = -1 / T;
  f.B(0) = 1;
  f.C(0) = K / T;
  return f;
}

/// K (1 + a s) / (1 + T s)^2 in controllable form: x1' = x2, x2' = -x1/T^2 - 2 x2/T + n,
/// y = (K/T^2) (x1 + a x2).
ShapingFilter secondOrder(double K, double a, double T) {
  ShapingFilter f;
  f.n = 2;
  f.A << 0, 1, -1 / (T * T), -2 / T;
  f.B << 0, 1;
  f.C << K / (T * T), K * a / (T * T);
  return f;
}

/// Exact discretisation of x' = A x + B n (white noise of intensity q) at step h (Van Loan,
/// 1978): exp([[-A, q B B^T], [0, A^T]] h) = [[., Phi^-1 Q], [0, Phi^T]]. Also the stationary
/// covariance P = Phi P Phi^T + Q of the discrete process (equal to the continuous one).
void discretise(ShapingFilter& f, double h) {
  const int n = f.n;
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  const Eigen::MatrixXd A = f.A.topLeftCorner(n, n);
  const Eigen::MatrixXd B = f.B.head(n);
  M.topLeftCorner(n, n) = -A * h;
  M.topRightCorner(n, n) = f.q * B * B.transpose() * h;
  M.bottomRightCorner(n, n) = A.transpose() * h;
  const Eigen::MatrixXd E = M.exp();
  const Eigen::MatrixXd Phi = E.bottomRightCorner(n, n).transpose();
  Eigen::MatrixXd Q = Phi * E.topRightCorner(n, n);
  Q = 0.5 * (Q + Q.transpose());
  // vec(P) = (I - Phi (x) Phi)^-1 vec(Q).
  Eigen::MatrixXd K = Eigen::MatrixXd::Identity(n * n, n * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      K.block(i * n, j * n, n, n) -= Phi(i, j) * Phi;
  const Eigen::VectorXd vecQ = Eigen::Map<const Eigen::VectorXd>(Q.data(), n * n);
  const Eigen::VectorXd vecP = K.fullPivLu().solve(vecQ);
  Eigen::MatrixXd P = Eigen::Map<const Eigen::MatrixXd>(vecP.data(), n, n);
  P = 0.5 * (P + P.transpose());
  Eigen::Matrix2d Phi2 = Eigen::Matrix2d::Zero(), Q2 = Eigen::Matrix2d::Zero(),
                  P2 = Eigen::Matrix2d::Zero();
  Phi2.topLeftCorner(n, n) = Phi;
  Q2.topLeftCorner(n, n) = Q;
  P2.topLeftCorner(n, n) = P;
  f.Phi = Phi2;
  f.L_Q = choleskyOf(Q2, n);
  f.L_P = choleskyOf(P2, n);
}

double output(const ShapingFilter& f, const Eigen::Vector2d& x) {
  return f.n == 1 ? f.C(0) * x(0) : f.C.dot(x);
}

/// Two draws as (second, first): in sequence, where `Vector2d(rng.normal(), rng.normal())`
/// left the order to the compiler (C++ does not specify the order of a call's arguments; GCC
/// took the second first, clang the first, so their turbulence differed). The order GCC took
/// is kept: the recorded runs (tests/golden/world.sha256) stay what they were.
Eigen::Vector2d twoNormals(Rng& rng) {
  const double second = rng.normal();
  const double first = rng.normal();
  return {first, second};
}

void step(const ShapingFilter& f, Eigen::Vector2d& x, Rng& rng) {
  if (f.n == 1) {
    x(0) = f.Phi(0, 0) * x(0) + f.L_Q(0, 0) * rng.normal();
    return;
  }
  const Eigen::Vector2d n = twoNormals(rng);
  x = f.Phi * x + f.L_Q * n;
}

/// The three filter outputs along their world-frame directions.
Eigen::Vector3d windOf(const DrydenModel& m, const TurbulenceState& st) {
  return output(m.u, st.xu) * m.e_u + output(m.v, st.xv) * m.e_v + output(m.w, st.xw) * m.e_w;
}

void draw(const ShapingFilter& f, Eigen::Vector2d& x, Rng& rng) {
  if (f.n == 1) {
    x(0) = f.L_P(0, 0) * rng.normal();
    return;
  }
  const Eigen::Vector2d n = twoNormals(rng);
  x = f.L_P * n;
}
}  // namespace

// ---------------------------------------------------------------------------------------------

Rng::Rng(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t x = seed * 0x9E3779B97F4A7C15ULL + stream * 0xD1B54A32D192ED03ULL + 1;
  for (auto& w : s_)
    w = splitmix64(x);
}

std::uint64_t Rng::next() {
  const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
  const std::uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = rotl(s_[3], 45);
  return result;
}

double Rng::uniform() {
  return static_cast<double>(next() >> 11) * 0x1.0p-53;
}

double Rng::normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  double u, v, s;
  do {
    u = 2 * uniform() - 1;
    v = 2 * uniform() - 1;
    s = u * u + v * v;
  } while (s >= 1 || s == 0);
  const double m = std::sqrt(-2 * std::log(s) / s);
  spare_ = v * m;
  has_spare_ = true;
  return u * m;
}

void Rng::normalPairs(double* out, int pairs) {
  if (has_spare_ || pairs > kMaxPairs) {  // the spare comes first: one by one, as normal()
    for (int i = 0; i < 2 * pairs; ++i)
      out[i] = normal();
    return;
  }
  // 1. The candidates (u, v) in the unit square, as normal() draws them; a rejected one
  // (s >= 1 or s = 0) is overwritten by the next.
  double U[kMaxPairs], V[kMaxPairs], S[kMaxPairs];
  for (int n = 0; n < pairs;) {
    const double u = 2 * uniform() - 1;
    const double v = 2 * uniform() - 1;
    const double s = u * u + v * v;
    U[n] = u;
    V[n] = v;
    S[n] = s;
    n += static_cast<int>(s < 1) & static_cast<int>(s != 0);
  }
  // 2. The logarithms, one libm call each, back to back.
  double L[kMaxPairs];
  for (int i = 0; i < pairs; ++i)
    L[i] = std::log(S[i]);
  // 3. The accepted points to normal pairs, normal()'s expressions m = sqrt(-2 log s / s),
  // (u m, v m): two pairs at a time on SSE2, each lane's division and square root IEEE-exact
  // like the scalar ones (the same bits), instead of each waiting behind a call to log.
  int i = 0;
#if defined(__SSE2__)
  for (; i + 2 <= pairs; i += 2) {
    const __m128d m = _mm_sqrt_pd(
        _mm_div_pd(_mm_mul_pd(_mm_set1_pd(-2.0), _mm_loadu_pd(L + i)), _mm_loadu_pd(S + i)));
    const __m128d u = _mm_loadu_pd(U + i), v = _mm_loadu_pd(V + i);
    _mm_storeu_pd(out + 2 * i, _mm_mul_pd(_mm_unpacklo_pd(u, v), _mm_unpacklo_pd(m, m)));
    _mm_storeu_pd(out + 2 * i + 2, _mm_mul_pd(_mm_unpackhi_pd(u, v), _mm_unpackhi_pd(m, m)));
  }
#endif
  for (; i < pairs; ++i) {
    const double m = std::sqrt(-2 * L[i] / S[i]);
    out[2 * i] = U[i] * m;
    out[2 * i + 1] = V[i] * m;
  }
}

void NormalBlock::refill() {
  rng_.normalPairs(block_.data(), kBlock / 2);
  pos_ = 0;
}

// ---------------------------------------------------------------------------------------------

double ShapingFilter::stationaryVariance() const {
  // Continuous Lyapunov A P + P A^T + q B B^T = 0, solved by vectorisation.
  const int k = n;
  const Eigen::MatrixXd A_ = A.topLeftCorner(k, k);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(k, k);
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(k * k, k * k);
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j)
      K.block(i * k, j * k, k, k) = A_(i, j) * I + (i == j ? A_ : Eigen::MatrixXd::Zero(k, k));
  const Eigen::MatrixXd W = -q * B.head(k) * B.head(k).transpose();
  const Eigen::VectorXd vecW = Eigen::Map<const Eigen::VectorXd>(W.data(), k * k);
  const Eigen::VectorXd vecP = K.fullPivLu().solve(vecW);
  const Eigen::MatrixXd P = Eigen::Map<const Eigen::MatrixXd>(vecP.data(), k, k);
  const Eigen::RowVectorXd c = C.head(k);
  return (c * P * c.transpose())(0, 0);
}

DrydenModel::DrydenModel(const TurbulenceSettings& s, const Eigen::Vector3d& mean_wind_W) {
  const double h_ft = s.altitude_m / kFt;
  const double k = 0.177 + 0.000823 * h_ft;
  sigma_w = 0.1 * s.wind_speed_20ft_mps;
  sigma_u = sigma_v = sigma_w / std::pow(k, 0.4);
  L_u = h_ft / std::pow(k, 1.2) * kFt;
  L_v = L_u / 2;
  L_w = h_ft / 2 * kFt;
  V = s.airspeed_mps;
  // MIL-HDBK-1797 forms (unit one-sided PSD input: white noise of intensity pi):
  //   H_u = sigma_u sqrt(2 L_u / (pi V)) / (1 + L_u/V s)
  //   H_v = sigma_v sqrt(2 L_v / (pi V)) (1 + 2 sqrt(3) L_v/V s) / (1 + 2 L_v/V s)^2
  //   H_w = sigma_w sqrt(2 L_w / (pi V)) (1 + 2 sqrt(3) L_w/V s) / (1 + 2 L_w/V s)^2
  const double r3 = std::sqrt(3.0);
  u = firstOrder(sigma_u * std::sqrt(2 * L_u / (kPi * V)), L_u / V);
  v = secondOrder(sigma_v * std::sqrt(2 * L_v / (kPi * V)), 2 * r3 * L_v / V, 2 * L_v / V);
  w = secondOrder(sigma_w * std::sqrt(2 * L_w / (kPi * V)), 2 * r3 * L_w / V, 2 * L_w / V);
  for (ShapingFilter* f : {&u, &v, &w}) {
    f->q = kPi;
    discretise(*f, s.sample_time_s);
  }
  const Eigen::Vector3d horizontal(mean_wind_W.x(), mean_wind_W.y(), 0);
  if (horizontal.norm() > 0) {
    e_u = horizontal.normalized();
    e_v = Eigen::Vector3d::UnitZ().cross(e_u);
  }
}

// ---------------------------------------------------------------------------------------------

WindField::WindField(const EnvironmentSettings& env)
    : active_(env.windActive()),
      turbulent_(env.turbulence.model == TurbulenceModel::kDryden),
      constant_(env.wind_constant_mps),
      gusts_(env.gusts),
      seed_(static_cast<std::uint64_t>(env.turbulence.seed)) {
  if (turbulent_) dryden_ = DrydenModel(env.turbulence, env.wind_constant_mps);
  for (const WindGust& g : gusts_) {
    gusts_from_s_ = std::min(gusts_from_s_, g.start_s);
    const double end = g.start_s + g.duration_s;
    gusts_to_s_ = std::max(gusts_to_s_, end + 1e-9 * (1 + std::abs(end)));
  }
}

void WindField::start(TurbulenceState& st) const {
  st = TurbulenceState{};
  st.rng = Rng(seed_, 0x7475726275ULL);  // "turbu": a stream of its own
  if (!turbulent_) return;
  draw(dryden_.u, st.xu, st.rng);
  draw(dryden_.v, st.xv, st.rng);
  draw(dryden_.w, st.xw, st.rng);
  st.wind_W = windOf(dryden_, st);
}

void WindField::advance(TurbulenceState& st) const {
  if (!turbulent_) return;
  step(dryden_.u, st.xu, st.rng);
  step(dryden_.v, st.xv, st.rng);
  step(dryden_.w, st.xw, st.rng);
  st.wind_W = windOf(dryden_, st);
}

Eigen::Vector3d WindField::gustsWithin(double t) const {
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  for (const WindGust& g : gusts_) {
    const double tau = t - g.start_s;
    if (tau < 0 || tau > g.duration_s) continue;
    // "1 - cos": rises from 0 to the amplitude at mid-duration and back to 0.
    v += 0.5 * (1 - std::cos(2 * kPi * tau / g.duration_s)) * g.amplitude_mps;
  }
  return v;
}

// ---------------------------------------------------------------------------------------------

void SensorModel::reset(const SensorSettings& s, double Ts, const State& x0) {
  const long d = s.delay_s > 0 ? std::lround(s.delay_s / Ts) : 0;
  line_.assign(static_cast<std::size_t>(d + 1), x0);
  head_ = 0;
  filled_ = 0;
  for (std::uint64_t g = 0; g < noise_.size(); ++g)  // "sens" + group
    noise_[g] = NormalBlock(Rng(static_cast<std::uint64_t>(s.seed), 0x73656e73ULL + g));
  measured_ = x0;
}

const State& SensorModel::measure(const SensorSettings& s, const State& x_true) {
  // 1. The delay line: the state written delay/Ts ticks ago (the first one until then).
  line_[head_] = x_true;
  if (++head_ == line_.size()) head_ = 0;  // (no integer division on every tick)
  ++filled_;
  measured_ = filled_ >= static_cast<long>(line_.size()) ? line_[head_] : line_[0];
  // 2. Noise, per group, from the group's own stream (nothing is drawn for a group at 0).
  const double sigma[4] = {s.noise_position_m, s.noise_velocity_mps, s.noise_angles_rad,
                           s.noise_rates_radps};
  constexpr int members[4][3] = {{ix::x, ix::y, ix::z},
                                 {ix::vx, ix::vy, ix::vz},
                                 {ix::phi, ix::theta, ix::psi},
                                 {ix::dphi, ix::dtheta, ix::dpsi}};
  for (int g = 0; g < 4; ++g) {
    if (!(sigma[g] > 0)) continue;
    for (int i : members[g])
      measured_[i] += sigma[g] * noise_[static_cast<std::size_t>(g)].next();
  }
  return measured_;
}

}  // namespace quadtrack
