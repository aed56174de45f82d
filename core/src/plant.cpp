#include "quadtrack/plant.h"

#include <algorithm>

namespace quadtrack {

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
