#include "quadtrack/vehicle.h"

#include <algorithm>
#include <cmath>

namespace quadtrack {

double VehicleParams::hoverSpeed() const {
  return std::sqrt(mass_kg * gravity_mps2 / (4.0 * thrust_coeff));
}

Vec4 inverseMixSquared(const VehicleParams& p, const Commands& U) {
  const double b = p.thrust_coeff, l = p.arm_length_m, d = p.drag_coeff;
  const double t = U[0] / (4 * b), r = U[1] / (2 * b * l), q = U[2] / (2 * b * l),
               y = U[3] / (4 * d);
  return Vec4(t - q - y,   // (3.6) W1^2
              t - r + y,   // W2^2
              t + q - y,   // W3^2
              t + r + y);  // W4^2
}

RotorCommand commandRotors(const VehicleParams& p, const Commands& U) {
  const Vec4 w2 = inverseMixSquared(p, U);
  const double lo = p.omega_min_radps * p.omega_min_radps;
  const double hi = p.omega_max_radps * p.omega_max_radps;  // inf stays inf
  RotorCommand out;
  out.clamped = false;
  Vec4 w2c;
  for (int i = 0; i < 4; ++i) {
    // NaN commands are clamped to the lower limit, so a broken controller cannot poison the plant
    // silently; the run still diverges visibly because the state stops making sense.
    const double v = std::isnan(w2[i]) ? lo : std::clamp(w2[i], lo, hi);
    out.clamped = out.clamped || v != w2[i];
    w2c[i] = v;
    out.omega_radps[i] = std::sqrt(v);
  }
  // The plant sees the forces of the clamped speeds, not the commanded ones.
  out.applied = mixSquared(p, w2c);
  return out;
}

}  // namespace quadtrack
