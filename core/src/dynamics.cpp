#include "quadtrack/dynamics.h"

#include <cmath>

namespace quadtrack {

State makeState(const Eigen::Vector3d& p, const Eigen::Vector3d& v, const Eigen::Vector3d& e,
                const Eigen::Vector3d& de) {
  State s;
  s << p.x(), v.x(), p.y(), v.y(), p.z(), v.z(), e.x(), de.x(), e.y(), de.y(), e.z(), de.z();
  return s;
}

Eigen::Matrix3d rotationWB(double phi, double theta, double psi) {
  const double cf = std::cos(phi), sf = std::sin(phi);
  const double ct = std::cos(theta), st = std::sin(theta);
  const double cp = std::cos(psi), sp = std::sin(psi);
  Eigen::Matrix3d R;
  R << cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,  //
      sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,   //
      -st, ct * sf, ct * cf;
  return R;
}

PlantInput makePlantInput(const VehicleParams& p, const Vec4& w) {
  PlantInput in;
  in.U = mixSquared(p, w.cwiseProduct(w));
  const double omega_gamma = w[0] - w[1] + w[2] - w[3];  // (2.19) w_G
  in.omega_gamma = p.gyro_sign == GyroSign::kEquation2_20 ? omega_gamma : -omega_gamma;
  return in;
}

RigidBodyCoefficients::RigidBodyCoefficients(const VehicleParams& p)
    : g(p.gravity_mps2),
      inv_m(1.0 / p.mass_kg),
      a_phi((p.Iyy_kgm2 - p.Izz_kgm2) / p.Ixx_kgm2),
      a_theta((p.Izz_kgm2 - p.Ixx_kgm2) / p.Iyy_kgm2),
      a_psi((p.Ixx_kgm2 - p.Iyy_kgm2) / p.Izz_kgm2),
      gyro_phi(p.Ir_kgm2 / p.Ixx_kgm2),
      gyro_theta(p.Ir_kgm2 / p.Iyy_kgm2),
      inv_Ixx(1.0 / p.Ixx_kgm2),
      inv_Iyy(1.0 / p.Iyy_kgm2),
      inv_Izz(1.0 / p.Izz_kgm2) {}

namespace detail {
TrigTable::TrigTable() {
  for (int k = -kTrigCells; k <= kTrigCells; ++k) {
    TrigEntry& e = entry[k + kTrigCells];
    const double b = k / kTrigCellsPerRad;  // exact
    e.sin_b = std::sin(b);
    e.cos_b = std::cos(b);
    // x87 long double carries 11 more bits: enough for the rounding error of a double.
    e.sin_lo = static_cast<double>(std::sin(static_cast<long double>(b)) - e.sin_b);
    e.cos_lo = static_cast<double>(std::cos(static_cast<long double>(b)) - e.cos_b);
  }
}
}  // namespace detail

State stateDerivative(const VehicleParams& p, const State& s, const PlantInput& in) {
  EulerTrig trig;
  trig.update(s);
  return stateDerivative(RigidBodyCoefficients(p), s, in, trig);
}

bool isFiniteState(const State& s) {
  // One vector comparison: NaN compares false, inf is not below 1e6.
  return (s.array().abs() < 1e6).all();
}

}  // namespace quadtrack
