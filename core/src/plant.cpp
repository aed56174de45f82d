#include "quadtrack/plant.h"

#include <algorithm>

namespace quadtrack {

Vec4 rotorSpeedDerivative(const VehicleParams& p, const Vec4& omega_cmd, const Vec4& omega) {
  if (!(p.motor_time_constant_s > 0)) return Vec4::Zero();
  Vec4 d = (omega_cmd - omega) / p.motor_time_constant_s;
  const double a = p.rotor_accel_limit_radps2;  // inf = no bound
  return d.cwiseMax(-a).cwiseMin(a);
}

Eigen::Vector3d dragAcceleration(const VehicleParams& p, const Eigen::Matrix3d& R_WB,
                                 const Eigen::Vector3d& v_W, const Eigen::Vector3d& wind_W) {
  const Eigen::Vector3d v_rel_B = R_WB.transpose() * (v_W - wind_W);  // air-relative, body frame
  const Eigen::Vector3d f_B = -p.drag_Nspm.cwiseProduct(v_rel_B);
  return R_WB * f_B / p.mass_kg;
}

PlantState ExtendedQuadrotorOde::operator()(double t, const PlantState& z) const {
  const State s = z.head<12>();
  const Vec4 omega = z.tail<4>();
  // 1. The rotors produce U1..U4 and w_G from their actual speeds (mixer (2.12)/(2.14)).
  const PlantInput in = makePlantInput(*plant, omega);
  // 2. The rigid body of (2.24), exactly as the ideal plant.
  State ds = stateDerivative(*coeffs, s, in, *trig);
  // 3. Drag against the air (docs/model.md §13.2): the wind is the held part plus the gusts.
  if (plant->hasDrag()) {
    const EulerTrig& r = *trig;
    Eigen::Matrix3d R_WB;
    R_WB << r.cp * r.ct, r.cp * r.st * r.sf - r.sp * r.cf, r.cp * r.st * r.cf + r.sp * r.sf,  //
        r.sp * r.ct, r.sp * r.st * r.sf + r.cp * r.cf, r.sp * r.st * r.cf - r.cp * r.sf,      //
        -r.st, r.ct * r.sf, r.ct * r.cf;
    Eigen::Vector3d wind_W = wind_held_W;
    if (wind && wind->hasGusts()) wind_W += wind->gustsAt(t);
    const Eigen::Vector3d a =
        dragAcceleration(*plant, R_WB, Eigen::Vector3d(s[ix::vx], s[ix::vy], s[ix::vz]), wind_W);
    ds[ix::vx] += a.x();
    ds[ix::vy] += a.y();
    ds[ix::vz] += a.z();
  }
  // 4. Rotor lag (docs/model.md §13.1).
  PlantState dz;
  dz.head<12>() = ds;
  dz.tail<4>() = rotorSpeedDerivative(*plant, omega_cmd, omega);
  return dz;
}

}  // namespace quadtrack
