#pragma once
/// \file dynamics.h
/// The 12-state Newton-Euler model (2.24), corrected as in docs/model.md §4.

#include <Eigen/Core>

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

/// sin/cos of the three Euler angles, with a one-entry cache: the first stage of a new
/// integration interval is evaluated at the state where the last stage of the previous one was,
/// so its trigonometry can be reused (the values are bit-identical either way).
class EulerTrig {
 public:
  void update(const State& s);
  double cf = 1, sf = 0, ct = 1, st = 0, cp = 1, sp = 0;

 private:
  double phi_ = 0, theta_ = 0, psi_ = 0;
};

/// Right-hand side of (2.24), corrected: returns ds/dt.
/// Steps: translational acceleration from the thrust along the third column of R_WB (2.22);
/// rotational acceleration from Euler's equations with the gyroscopic rotor term (2.20),
/// using U2..U4 as torques (no extra arm length, docs/model.md §4).
State stateDerivative(const RigidBodyCoefficients& c, const State& s, const PlantInput& in,
                      EulerTrig& trig);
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
