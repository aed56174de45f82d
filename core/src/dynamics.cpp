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

void EulerTrig::update(const State& s) {
  if (s[ix::phi] == phi_ && s[ix::theta] == theta_ && s[ix::psi] == psi_) return;
  phi_ = s[ix::phi];
  theta_ = s[ix::theta];
  psi_ = s[ix::psi];
  cf = std::cos(phi_);
  sf = std::sin(phi_);
  ct = std::cos(theta_);
  st = std::sin(theta_);
  cp = std::cos(psi_);
  sp = std::sin(psi_);
}

State stateDerivative(const RigidBodyCoefficients& c, const State& s, const PlantInput& in,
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

State stateDerivative(const VehicleParams& p, const State& s, const PlantInput& in) {
  EulerTrig trig;
  trig.update(s);
  return stateDerivative(RigidBodyCoefficients(p), s, in, trig);
}

bool isFiniteState(const State& s) {
  for (int i = 0; i < 12; ++i)
    if (!std::isfinite(s[i]) || std::abs(s[i]) >= 1e6) return false;
  return true;
}

}  // namespace quadtrack
