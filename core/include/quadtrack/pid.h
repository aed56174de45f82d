#pragma once
/// \file pid.h
/// Discrete PID in Simulink's parallel form C(s) = P + I/s + D N s / (s + N) (docs/model.md §6).

#include <limits>
#include <string>

#include "quadtrack/validation.h"

namespace quadtrack {

/// Where the derivative branch looks.
enum class DerivativeOn {
  kError,  ///< v = e = r - y (Simulink's default; a step gives the "derivative kick" D N e(0))
  kMeasurement,  ///< v = -y (no kick on set-point steps)
};

/// Gains of one PID loop. Units depend on the loop (e.g. 1/s^2 for the attitude loops, whose
/// output is an angular acceleration that (3.5) multiplies by the inertia).
struct PidGains {
  double P = 0;    ///< proportional gain
  double I = 0;    ///< integral gain [1/s]
  double D = 0;    ///< derivative gain [s]
  double N = 100;  ///< derivative filter coefficient [1/s]
  DerivativeOn derivative_on = DerivativeOn::kError;
  /// Clamp on the integral term |I * integral(e)| (anti-windup); inf = no clamp.
  double integrator_limit = std::numeric_limits<double>::infinity();
};

/// Mutable memory of one PID loop.
struct PidState {
  double integral = 0;  ///< x_i, the integral of the error
  double filter = 0;    ///< x_f, the derivative filter state (Simulink's default initial 0)
  bool started = false;
};

/// One sample of the PID with sample time Ts. Forward Euler for the integrator, the exact
/// zero-order-hold update x_f <- x_f + (1 - exp(-N Ts)) (v - x_f) for the filter.
/// Output u_k = P e_k + I x_i,k + D N (v_k - x_f,k).
class Pid {
 public:
  Pid() = default;
  Pid(const PidGains& g, double Ts) { configure(g, Ts); }

  /// Replaces gains (keeps the memory, so a live retune is bumpless in the integral term).
  void configure(const PidGains& g, double Ts);
  /// Computes u_k and advances the memory to k+1.
  double update(PidState& st, double reference, double measurement) const;
  const PidGains& gains() const { return g_; }

 private:
  PidGains g_;
  double Ts_ = 1e-3;
  double alpha_ = 0;  // 1 - exp(-N Ts)
};

}  // namespace quadtrack
