#pragma once
/// \file dynamics.h
/// The 12-state Newton-Euler model (2.24), corrected as in docs/model.md §4.

#include <Eigen/Core>
#include <cmath>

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

/// Builds the held input from applied rotor speeds.
PlantInput makePlantInput(const VehicleParams& p, const Vec4& omega_radps);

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
/// (libm's value plus its rounding error, from long double), |d| <= 1/256 exact, sin d and cos d -
/// 1 by their Taylor series (the first omitted terms are below 7e-19 relative and 5e-18 absolute),
/// then the addition theorem. Angles off the table, inf and NaN go to libm. A pure function of a:
/// the same angle gives the same bits whatever was evaluated before, on every thread.
namespace detail {
inline constexpr double kTrigCellsPerRad = 128;
inline constexpr int kTrigCells = 1608;  // ~ 4 pi * 128: the table covers |a| < 12.56 rad
struct TrigEntry {
  double sin_b, cos_b;    ///< libm's sin(k/128), cos(k/128)
  double sin_lo, cos_lo;  ///< what they miss of the true values (|lo| <= 0.5 ulp)
};
struct TrigTable {
  TrigTable();
  TrigEntry entry[2 * kTrigCells + 1];
};
/// Built on first use (thread-safe), so no static initialiser can see it unfilled.
inline const TrigTable& trigTable() {
  static const TrigTable table;
  return table;
}
}  // namespace detail

inline void sinCos(double a, double& sin_a, double& cos_a) {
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
  const detail::TrigEntry& b = detail::trigTable().entry[static_cast<int>(k) + detail::kTrigCells];
  // sin(b + d) = sin b + (sin b (cos d - 1) + cos b sin d), and the same for cos: the small
  // correction (with the table's own rounding error) is added last, one rounding at the end.
  sin_a = b.sin_b + (b.sin_lo + (b.sin_b * cos_d_minus_1 + b.cos_b * sin_d));
  cos_a = b.cos_b + (b.cos_lo + (b.cos_b * cos_d_minus_1 - b.sin_b * sin_d));
}

/// sin/cos of the three Euler angles (sinCos above), with a one-entry cache per angle: the
/// first stage of a new integration interval is evaluated at the state where the last stage of
/// the previous one was, and psi often does not move at all (a level yaw hold), so their
/// trigonometry is reused (bit-identical: sinCos is a pure function).
class EulerTrig {
 public:
  void update(const State& s) {
    if (s[ix::phi] != phi_ || s[ix::theta] != theta_) {
      phi_ = s[ix::phi];
      theta_ = s[ix::theta];
      sinCos(phi_, sf, cf);
      sinCos(theta_, st, ct);
    }
    if (s[ix::psi] != psi_) {
      psi_ = s[ix::psi];
      sinCos(psi_, sp, cp);
    }
  }
  double cf = 1, sf = 0, ct = 1, st = 0, cp = 1, sp = 0;

 private:
  double phi_ = 0, theta_ = 0, psi_ = 0;
};

/// Right-hand side of (2.24), corrected: returns ds/dt. Inline: it is the innermost kernel of
/// every integrator stage (7 per controller sample), and a call would cost a third of it.
/// Steps: translational acceleration from the thrust along the third column of R_WB (2.22);
/// rotational acceleration from Euler's equations with the gyroscopic rotor term (2.20),
/// using U2..U4 as torques (no extra arm length, docs/model.md §4).
inline State stateDerivative(const RigidBodyCoefficients& c, const State& s, const PlantInput& in,
                             EulerTrig& tr) {
  tr.update(s);
  const double thrust_per_mass = in.U[0] * c.inv_m;
  const double p_rate = s[ix::dphi], q_rate = s[ix::dtheta], r_rate = s[ix::dpsi];

  State ds;
  ds[ix::x] = s[ix::vx];
  ds[ix::y] = s[ix::vy];
  ds[ix::z] = s[ix::vz];
  // (2.22): a_W = -g e3 + R_WB e3 U1 / m, the third column of R_WB.
  ds[ix::vx] = (tr.cf * tr.st * tr.cp + tr.sp * tr.sf) * thrust_per_mass;
  ds[ix::vy] = (tr.cf * tr.st * tr.sp - tr.cp * tr.sf) * thrust_per_mass;
  ds[ix::vz] = -c.g + tr.cf * tr.ct * thrust_per_mass;
  ds[ix::phi] = p_rate;
  ds[ix::theta] = q_rate;
  ds[ix::psi] = r_rate;
  // (2.20): Euler's equations with the rotor gyroscopic term, torques U2..U4.
  ds[ix::dphi] =
      q_rate * r_rate * c.a_phi - c.gyro_phi * q_rate * in.omega_gamma + in.U[1] * c.inv_Ixx;
  ds[ix::dtheta] =
      p_rate * r_rate * c.a_theta + c.gyro_theta * p_rate * in.omega_gamma + in.U[2] * c.inv_Iyy;
  ds[ix::dpsi] = p_rate * q_rate * c.a_psi + in.U[3] * c.inv_Izz;
  return ds;
}
/// Convenience overload (computes the coefficients each call; for tests and tools).
State stateDerivative(const VehicleParams& p, const State& s, const PlantInput& in);

/// Functor for the integrators: f(t, s) with the input held over the interval.
struct QuadrotorOde {
  const RigidBodyCoefficients* coeffs;
  PlantInput input;
  EulerTrig* trig;
  State operator()(double /*t*/, const State& s) const {
    return stateDerivative(*coeffs, s, input, *trig);
  }
};

/// True when every entry is finite and below 1e6 in magnitude (docs/model.md §11).
bool isFiniteState(const State& s);

}  // namespace quadtrack
