#include "quadtrack/pid.h"

#include <algorithm>
#include <cmath>

namespace quadtrack {

void Pid::configure(const PidGains& g, double Ts) {
  g_ = g;
  Ts_ = Ts;
  alpha_ = 1.0 - std::exp(-g.N * Ts);
}

double Pid::update(PidState& st, double reference, double measurement) const {
  const double e = reference - measurement;
  const double v = g_.derivative_on == DerivativeOn::kError ? e : -measurement;
  if (!st.started) {
    // Derivative on the measurement starts with the filter at the signal (no kick); on the
    // error it starts at 0, as Simulink does.
    if (g_.derivative_on == DerivativeOn::kMeasurement) st.filter = v;
    st.started = true;
  }
  double i_term = g_.I * st.integral;
  const double u = g_.P * e + i_term + g_.D * g_.N * (v - st.filter);
  st.integral += Ts_ * e;
  if (std::isfinite(g_.integrator_limit) && g_.I != 0) {
    const double lim = g_.integrator_limit / std::abs(g_.I);
    st.integral = std::clamp(st.integral, -lim, lim);
  }
  st.filter += alpha_ * (v - st.filter);
  return u;
}

}  // namespace quadtrack
