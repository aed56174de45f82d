#pragma once
/// \file dynamics.h
/// The 12-state Newton-Euler model (2.24), corrected as in docs/model.md §4.

#include <Eigen/Core>
#include <cmath>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "quadtrack/vehicle.h"

namespace quadtrack {

/// s = [x, x', y, y', z, z', phi, phi', theta, theta', psi, psi'] (x1..x12 of (2.24)),
/// world frame z-up, ZYX Euler angles. Velocities are inertial; angle rates are Euler rates,
/// which (2.24) uses in place of the body rates p, q, r (near-hover identity).
using State = Eigen::Matrix<double, 12, 1>;

/// Named indices into State.
namespace ix {
inline constexpr int x = 0, vx = 1, y = 2, vy = 3, z = 4, vz = 5;
inline constexpr int phi = 6, dphi = 7, theta = 8, dtheta = 9, psi = 10, dpsi = 11;
}  // namespace ix

/// State from position, inertial velocity, Euler angles and Euler rates.
State makeState(const Eigen::Vector3d& position_W, const Eigen::Vector3d& velocity_W,
                const Eigen::Vector3d& euler, const Eigen::Vector3d& euler_rates);

/// Body-to-world rotation R_WB (2.6, entry (1,2) corrected to -sin(psi) cos(phi)).
Eigen::Matrix3d rotationWB(double phi, double theta, double psi);

/// Plant input held constant over one integration interval (zero-order hold).
struct PlantInput {
  Commands U;          ///< U1..U4 applied (from the clamped rotor speeds)
  double omega_gamma;  ///< w_G = W1 - W2 + W3 - W4 [rad/s], signed per VehicleParams::gyro_sign
};

/// Builds the held input from applied rotor speeds (inline: the extended plant builds one at
/// every integrator stage).
inline PlantInput makePlantInput(const VehicleParams& p, const Vec4& w) {
  PlantInput in;
  in.U = mixSquared(p, w.cwiseProduct(w));
  const double omega_gamma = w[0] - w[1] + w[2] - w[3];  // (2.19) w_G
  in.omega_gamma = p.gyro_sign == GyroSign::kEquation2_20 ? omega_gamma : -omega_gamma;
  return in;
}

/// The constant ratios of (2.24), computed once per parameter set instead of per evaluation.
struct RigidBodyCoefficients {
  explicit RigidBodyCoefficients(const VehicleParams& p);
  double g, inv_m;
  double a_phi, a_theta, a_psi;  ///< (Iyy-Izz)/Ixx, (Izz-Ixx)/Iyy, (Ixx-Iyy)/Izz
  double gyro_phi, gyro_theta;   ///< Ir/Ixx, Ir/Iyy
  double inv_Ixx, inv_Iyy, inv_Izz;
};

/// sin and cos of an angle to within 1.4 ulp (99 % correctly rounded; tests/test_dynamics.cpp) for
/// about half the cost of libm's sincos, the plant's trigonometry (docs/model.md §5.1): a = b + d
/// with b = k/128 on a grid whose sin and cos are tabulated for |a| < 4 pi as double-doubles
/// (libm's value plus its rounding error, from long double; generated at build time), |d| <= 1/256
/// exact, sin d and cos d - 1 by their Taylor series (the first omitted terms are below 7e-19
/// relative and 5e-18 absolute), then the addition theorem. Angles off the table, inf and NaN go to
/// libm. A pure function of a: the same angle gives the same bits whatever was evaluated before, on
/// every thread.
namespace detail {
inline constexpr double kTrigCellsPerRad = 128;
inline constexpr int kTrigCells = 1608;  // ~ 4 pi * 128: the table covers |a| < 12.56 rad
/// Below this, sinCos returns (0 + a, 1) without the table's arithmetic (see sinCos); sinCos2
/// sends such an angle the same way.
inline constexpr double kTrigTinyAngle = 0x1p-30;
struct TrigEntry {
  double sin_b, cos_b;    ///< libm's sin(k/128), cos(k/128)
  double sin_lo, cos_lo;  ///< what they miss of the true values (|lo| <= 0.5 ulp)
};
struct TrigTable {
  TrigEntry entry[2 * kTrigCells + 1];
};
/// Computed at build time (tools/gen_trig_table.cpp, with the libm the binaries link) and
/// constant-initialised: no run spends its first millisecond on it, and no static initialiser
/// can see it unfilled.
extern const TrigTable kTrigTable;
inline const TrigTable& trigTable() {
  return kTrigTable;
}
}  // namespace detail

namespace detail {
/// The table path of sinCos alone (no short cut for tiny angles).
inline void sinCosTable(double a, const TrigTable& table, double& sin_a, double& cos_a) {
  const double scaled = a * detail::kTrigCellsPerRad;  // exact: a power of two
  if (!(std::abs(scaled) < detail::kTrigCells)) {
    sin_a = std::sin(a);
    cos_a = std::cos(a);
    return;
  }
  // The nearest grid point k/128, rounded by the 1.5 * 2^52 shift (exact for |scaled| < 2^51);
  // d = a - k/128 is exact (Sterbenz: k/128 and a within a factor of two, or k = 0).
  constexpr double kRound = 0x1.8p52;
  const double k = (scaled + kRound) - kRound;
  const double d = (scaled - k) * (1 / detail::kTrigCellsPerRad), d2 = d * d;
  const double sin_d = d + (d * d2) * (-1.0 / 6 + d2 * (1.0 / 120));
  const double cos_d_minus_1 = d2 * (-1.0 / 2 + d2 * (1.0 / 24));
  const detail::TrigEntry& b = table.entry[static_cast<int>(k) + detail::kTrigCells];
  // sin(b + d) = sin b + (sin b (cos d - 1) + cos b sin d), and the same for cos: the small
  // correction (with the table's own rounding error) is added last, one rounding at the end.
  sin_a = b.sin_b + (b.sin_lo + (b.sin_b * cos_d_minus_1 + b.cos_b * sin_d));
  cos_a = b.cos_b + (b.cos_lo + (b.cos_b * cos_d_minus_1 - b.sin_b * sin_d));
}
}  // namespace detail

/// Below 2^-30 the table path's own arithmetic gives exactly sin a = a (and +0 for -0) and
/// cos a = 1 (k = 0: d = a, and the corrections d^3/6 and d^2/2 are under half an ulp): that
/// result without the arithmetic, bit for bit (tests/test_dynamics.cpp). An angle held near
/// zero sits there: psi under a level yaw hold moves by rounding noise (~1e-16 rad).
inline void sinCos(double a, const detail::TrigTable& table, double& sin_a, double& cos_a) {
  if (std::abs(a) < detail::kTrigTinyAngle) {
    sin_a = 0.0 + a;
    cos_a = 1.0;
    return;
  }
  detail::sinCosTable(a, table, sin_a, cos_a);
}
inline void sinCos(double a, double& sin_a, double& cos_a) {
  sinCos(a, detail::trigTable(), sin_a, cos_a);
}

namespace detail {
/// sinCos2's way out (either angle tiny or off the table): out of line, so that the common
/// path stays short.
[[gnu::noinline, gnu::cold]] void sinCos2Apart(double a0, double a1, const TrigTable& table,
                                               double& sin0, double& cos0, double& sin1,
                                               double& cos1);
}  // namespace detail

/// sinCos of two angles at once, the same bits as two calls: on SSE2 (every x86-64) the
/// table path's arithmetic runs in both lanes of one register, and each angle's addition
/// theorem in its (sin, cos) lanes (cos b c - sin b s as cos b c + sin b (-s): exact). Either
/// angle tiny or off the table: two plain calls.
inline void sinCos2(double a0, double a1, const detail::TrigTable& table, double& sin0,
                    double& cos0, double& sin1, double& cos1) {
#if defined(__SSE2__)
  const __m128d a = _mm_set_pd(a1, a0);
  const __m128d scaled = _mm_mul_pd(a, _mm_set1_pd(detail::kTrigCellsPerRad));
  const __m128d abs_scaled = _mm_andnot_pd(_mm_set1_pd(-0.0), scaled);
  const __m128d on_table = _mm_and_pd(
      _mm_cmplt_pd(abs_scaled, _mm_set1_pd(detail::kTrigCells)),
      _mm_cmpge_pd(abs_scaled, _mm_set1_pd(detail::kTrigTinyAngle * detail::kTrigCellsPerRad)));
  if (_mm_movemask_pd(on_table) == 3) {
    const __m128d round = _mm_set1_pd(0x1.8p52);
    const __m128d k = _mm_sub_pd(_mm_add_pd(scaled, round), round);
    const __m128d d = _mm_mul_pd(_mm_sub_pd(scaled, k), _mm_set1_pd(1 / detail::kTrigCellsPerRad));
    const __m128d d2 = _mm_mul_pd(d, d);
    const __m128d sin_d = _mm_add_pd(
        d, _mm_mul_pd(_mm_mul_pd(d, d2),
                      _mm_add_pd(_mm_set1_pd(-1.0 / 6), _mm_mul_pd(d2, _mm_set1_pd(1.0 / 120)))));
    const __m128d cos_d_minus_1 =
        _mm_mul_pd(d2, _mm_add_pd(_mm_set1_pd(-1.0 / 2), _mm_mul_pd(d2, _mm_set1_pd(1.0 / 24))));
    const __m128i idx = _mm_cvttpd_epi32(k);
    const auto one = [&](int i, __m128d c, __m128d s) {
      const detail::TrigEntry& b = table.entry[i + detail::kTrigCells];
      const __m128d sc_b = _mm_loadu_pd(&b.sin_b);    // (sin b, cos b)
      const __m128d sc_lo = _mm_loadu_pd(&b.sin_lo);  // (sin lo, cos lo)
      const __m128d cs_b = _mm_shuffle_pd(sc_b, sc_b, 1);
      const __m128d s_neg_s = _mm_xor_pd(s, _mm_set_pd(-0.0, 0.0));
      return _mm_add_pd(
          sc_b, _mm_add_pd(sc_lo, _mm_add_pd(_mm_mul_pd(sc_b, c), _mm_mul_pd(cs_b, s_neg_s))));
    };
    const __m128d r0 = one(_mm_cvtsi128_si32(idx), _mm_unpacklo_pd(cos_d_minus_1, cos_d_minus_1),
                           _mm_unpacklo_pd(sin_d, sin_d));
    const __m128d r1 =
        one(_mm_cvtsi128_si32(_mm_shuffle_epi32(idx, 1)),
            _mm_unpackhi_pd(cos_d_minus_1, cos_d_minus_1), _mm_unpackhi_pd(sin_d, sin_d));
    _mm_storel_pd(&sin0, r0);
    _mm_storeh_pd(&cos0, r0);
    _mm_storel_pd(&sin1, r1);
    _mm_storeh_pd(&cos1, r1);
    return;
  }
#endif
  detail::sinCos2Apart(a0, a1, table, sin0, cos0, sin1, cos1);
}

/// sin/cos of the three Euler angles (sinCos above), with a one-entry cache per angle: the
/// first stage of a new integration interval is evaluated at the state where the last stage of
/// the previous one was, and psi often does not move at all (a level yaw hold), so their
/// trigonometry is reused (bit-identical: sinCos is a pure function).
class EulerTrig {
 public:
  void update(const State& s) {
    const detail::TrigTable& table = detail::trigTable();
    if (s[ix::phi] != phi_ || s[ix::theta] != theta_) {
      phi_ = s[ix::phi];
      theta_ = s[ix::theta];
      sinCos2(phi_, theta_, table, sf, cf, st, ct);
    }
    if (s[ix::psi] != psi_) {
      psi_ = s[ix::psi];
      sinCos(psi_, table, sp, cp);
    }
  }
  /// The same at a stage inside a step, where phi and theta have moved: their comparison is
  /// skipped (were they equal, recomputing gives the same bits), psi's cache still serves.
  [[gnu::always_inline]] void updateMoved(const State& s, const detail::TrigTable& table) {
    phi_ = s[ix::phi];
    theta_ = s[ix::theta];
    sinCos2(phi_, theta_, table, sf, cf, st, ct);
    if (s[ix::psi] != psi_) {
      psi_ = s[ix::psi];
      sinCos(psi_, table, sp, cp);
    }
  }
  double cf = 1, sf = 0, ct = 1, st = 0, cp = 1, sp = 0;

 private:
  double phi_ = 0, theta_ = 0, psi_ = 0;
};

/// The rotational half of (2.24) (2.20): Euler's equations with the gyroscopic rotor term,
/// torques U2..U4 (no extra arm length, docs/model.md §4). It reads only the angles and their
/// rates, and writes only their derivatives: it needs no trigonometry and nothing of the
/// translation, which QuadrotorOde::dopriStages exploits.
inline void rotationalDerivative(const RigidBodyCoefficients& c, const State& s,
                                 const PlantInput& in, State& ds) {
  const double p_rate = s[ix::dphi], q_rate = s[ix::dtheta], r_rate = s[ix::dpsi];
  ds[ix::phi] = p_rate;
  ds[ix::theta] = q_rate;
  ds[ix::psi] = r_rate;
  ds[ix::dphi] =
      q_rate * r_rate * c.a_phi - c.gyro_phi * q_rate * in.omega_gamma + in.U[1] * c.inv_Ixx;
  ds[ix::dtheta] =
      p_rate * r_rate * c.a_theta + c.gyro_theta * p_rate * in.omega_gamma + in.U[2] * c.inv_Iyy;
  ds[ix::dpsi] = p_rate * q_rate * c.a_psi + in.U[3] * c.inv_Izz;
}

/// The translational half of (2.24) (2.22): a_W = -g e3 + R_WB e3 U1 / m, the third column of
/// R_WB, from the trigonometry `tr` of the angles of s. Writes only the positions' and the
/// velocities' derivatives.
inline void translationalDerivative(const RigidBodyCoefficients& c, const State& s,
                                    const PlantInput& in, const EulerTrig& tr, State& ds) {
  const double thrust_per_mass = in.U[0] * c.inv_m;
  ds[ix::x] = s[ix::vx];
  ds[ix::y] = s[ix::vy];
  ds[ix::z] = s[ix::vz];
  ds[ix::vx] = (tr.cf * tr.st * tr.cp + tr.sp * tr.sf) * thrust_per_mass;
  ds[ix::vy] = (tr.cf * tr.st * tr.sp - tr.cp * tr.sf) * thrust_per_mass;
  ds[ix::vz] = -c.g + tr.cf * tr.ct * thrust_per_mass;
}

/// Right-hand side of (2.24), corrected: returns ds/dt, its two halves above. Inline: it is
/// the innermost kernel of every integrator stage (7 per controller sample), and a call would
/// cost a third of it.
inline State stateDerivative(const RigidBodyCoefficients& c, const State& s, const PlantInput& in,
                             EulerTrig& tr) {
  tr.update(s);
  State ds;
  translationalDerivative(c, s, in, tr, ds);
  rotationalDerivative(c, s, in, ds);
  return ds;
}
/// Convenience overload (computes the coefficients each call; for tests and tools).
State stateDerivative(const VehicleParams& p, const State& s, const PlantInput& in);

/// The instruction sets QuadrotorOde::dopriStages is compiled for; the fastest one this CPU
/// has is used. Each gives the same bits: the same IEEE additions, subtractions,
/// multiplications and divisions in the same order, and no fused multiply-add (which rounds
/// once where the others round twice), so a run's result does not depend on the machine
/// (tests/test_dynamics.cpp compares them). AVX2's gain: four lanes in one register and the
/// three-operand form, which needs fewer register copies (docs/performance.md).
enum class KernelIsa {
  kBaseline,  ///< the build's own target (x86-64: SSE2)
  kAvx2,      ///< x86 with AVX2 (GCC or clang builds), chosen at run time
};
const char* toString(KernelIsa isa);
/// True when this build has the kernel and this CPU can run it.
bool kernelIsaAvailable(KernelIsa isa);
/// The kernel in use (process-wide).
KernelIsa kernelIsa();
/// Selects the kernel for tests and benchmarks; false, and nothing changes, when it is not
/// available.
bool setKernelIsa(KernelIsa isa);

/// Functor for the integrators: f(t, s) with the input held over the interval.
struct QuadrotorOde {
  const RigidBodyCoefficients* coeffs;
  PlantInput input;
  EulerTrig* trig;
  State operator()(double /*t*/, const State& s) const {
    return stateDerivative(*coeffs, s, input, *trig);
  }
  /// One Dormand-Prince 5(4) attempt from (t, y) with k1 = f(t, y) over h: the solution, the
  /// seventh stage (FSAL) and the error estimate, bit for bit what the integrator's plain
  /// stage loop gives (tests/test_integrator.cpp), in a cheaper order. The rotational half of
  /// (2.24) does not depend on the translational one, so its six stages go first (a short
  /// chain of multiplications); the sin/cos of the six stage attitudes, now all known and
  /// independent of each other, overlap in the pipeline instead of each waiting for the last;
  /// the translational half, linear in them, comes last. Leaves `trig` at the attitude of the
  /// solution, as the plain loop does (the next interval's first stage is evaluated there).
  void dopriStages(double t, double h, const State& y, const State& k1, State& ynew, State& k7,
                   State& err) const;
};

/// True when every entry is finite and below 1e6 in magnitude (docs/model.md §11).
bool isFiniteState(const State& s);

}  // namespace quadtrack
