#include "quadtrack/pid.h"

#include <algorithm>
#include <cmath>

namespace quadtrack {

Issues PidGains::validate(const std::string& prefix) const {
  Checker c(prefix);
  c.finite("P", P);
  c.finite("I", I);
  c.finite("D", D);
  c.positive("N", N, "1/s");
  if (std::isnan(integrator_limit) || integrator_limit < 0)
    c.fail("integrator_limit", formatNumber(integrator_limit), "must be >= 0, or \"none\"");
  return c.take();
}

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
