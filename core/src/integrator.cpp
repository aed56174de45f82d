#include "quadtrack/integrator.h"

namespace quadtrack {

Issues IntegratorSettings::validate(const std::string& prefix) const {
  Checker c(prefix);
  if (method == IntegratorMethod::kDormandPrince45) {
    c.inRange("rel_tol", rel_tol, 1e-13, 0.1);
    c.inRange("abs_tol", abs_tol, 1e-16, 1.0);
  } else {
    c.inRange("rk4_step", rk4_step_s, 1e-7, 1.0, "s");
  }
  if (std::isnan(max_step_s) || max_step_s <= 0)
    c.fail("max_step", formatNumber(max_step_s), "must be > 0 s, or \"none\"");
  return c.take();
}

}  // namespace quadtrack
