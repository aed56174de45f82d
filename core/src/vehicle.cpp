#include "quadtrack/vehicle.h"

#include <algorithm>
#include <cmath>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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
  const double lo = p.omega_min_radps * p.omega_min_radps;
  const double hi = p.omega_max_radps * p.omega_max_radps;  // inf stays inf
  RotorCommand out;
  Vec4 w2c;
#if defined(__SSE2__)
  // The same arithmetic as the scalar code below, two lanes at a time: this is on every
  // controller tick's path from the command to the plant, and four dependent-looking scalar
  // divisions and square roots were 9 % of the circle's loop. Each lane's division and square
  // root is IEEE-exact like the scalar one, x - y is x + (-y) exactly, and the selects keep
  // std::clamp's order (so -0 stays -0): the same bits.
  const double b = p.thrust_coeff, l = p.arm_length_m, d = p.drag_coeff;
  const double bl2 = 2 * b * l;
  const __m128d tr = _mm_div_pd(_mm_set_pd(U[1], U[0]), _mm_set_pd(bl2, 4 * b));  // (t, r)
  const __m128d qy = _mm_div_pd(_mm_set_pd(U[3], U[2]), _mm_set_pd(4 * d, bl2));  // (q, y)
  const __m128d tt = _mm_unpacklo_pd(tr, tr);
  const __m128d qr = _mm_shuffle_pd(qy, tr, 0b10);  // (q, r)
  const __m128d yy = _mm_unpackhi_pd(qy, qy);
  const __m128d ny_y = _mm_xor_pd(yy, _mm_set_pd(0.0, -0.0));  // (-y, y)
  // (3.6): (W1^2, W2^2) = (t - q - y, t - r + y), (W3^2, W4^2) = (t + q - y, t + r + y).
  const __m128d w2_12 = _mm_add_pd(_mm_sub_pd(tt, qr), ny_y);
  const __m128d w2_34 = _mm_add_pd(_mm_add_pd(tt, qr), ny_y);
  const __m128d lo_v = _mm_set1_pd(lo), hi_v = _mm_set1_pd(hi);
  auto clamp = [&](__m128d v) {
    // std::clamp(v, lo, hi) = v < lo ? lo : (hi < v ? hi : v); a NaN goes to lo (below).
    auto select = [](__m128d mask, __m128d if_set, __m128d if_clear) {
      return _mm_or_pd(_mm_and_pd(mask, if_set), _mm_andnot_pd(mask, if_clear));
    };
    const __m128d upper = select(_mm_cmplt_pd(hi_v, v), hi_v, v);
    return select(_mm_cmpnge_pd(v, lo_v), lo_v, upper);  // !(v >= lo): v < lo or NaN
  };
  const __m128d c12 = clamp(w2_12), c34 = clamp(w2_34);
  out.clamped = (_mm_movemask_pd(_mm_cmpneq_pd(c12, w2_12)) |
                 _mm_movemask_pd(_mm_cmpneq_pd(c34, w2_34))) != 0;
  _mm_storeu_pd(w2c.data(), c12);
  _mm_storeu_pd(w2c.data() + 2, c34);
  _mm_storeu_pd(out.omega_radps.data(), _mm_sqrt_pd(c12));
  _mm_storeu_pd(out.omega_radps.data() + 2, _mm_sqrt_pd(c34));
#else
  const Vec4 w2 = inverseMixSquared(p, U);
  out.clamped = false;
  for (int i = 0; i < 4; ++i) {
    // NaN commands are clamped to the lower limit, so a broken controller cannot poison the plant
    // silently; the run still diverges visibly because the state stops making sense.
    const double v = std::isnan(w2[i]) ? lo : std::clamp(w2[i], lo, hi);
    out.clamped = out.clamped || v != w2[i];
    w2c[i] = v;
    out.omega_radps[i] = std::sqrt(v);
  }
#endif
  // The plant sees the forces of the clamped speeds, not the commanded ones.
  out.applied = mixSquared(p, w2c);
  return out;
}

}  // namespace quadtrack
