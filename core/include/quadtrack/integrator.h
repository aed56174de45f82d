#pragma once
/// \file integrator.h
/// ODE integrators for the plant: adaptive Dormand-Prince 5(4) (the method of MATLAB's ode45)
/// and classical fixed-step RK4. Both advance a fixed-size Eigen vector from t0 to exactly t1,
/// never past it, so the simulator can stop at every controller sample (zero-order hold).
/// Hand-written rather than Boost.Odeint: fixed-size, allocation-free, stops exactly at sample
/// hits, and exposes ode45-style error control and counters; the README explains the choice.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "quadtrack/validation.h"

namespace quadtrack {

enum class IntegratorMethod { kDormandPrince45, kRk4 };

/// Integrator settings. MATLAB ode45's own defaults are RelTol = 1e-3, AbsTol = 1e-6 and
/// MaxStep = (tf - t0)/10; QuadTrack's defaults are tighter (docs/model.md §5), and the step is
/// in any case bounded by the controller sample time.
struct IntegratorSettings {
  IntegratorMethod method = IntegratorMethod::kDormandPrince45;
  double rel_tol = 1e-6;  ///< relative tolerance (Dormand-Prince)
  double abs_tol = 1e-8;  ///< absolute tolerance (Dormand-Prince)
  double max_step_s = std::numeric_limits<double>::infinity();  ///< upper bound on a step [s]
  double rk4_step_s = 1e-3;  ///< RK4: largest step [s]; each interval is split evenly
};

/// Counters, as ode45 reports them.
struct IntegratorStats {
  long steps = 0;        ///< accepted steps
  long rejected = 0;     ///< rejected (failed) steps
  long evaluations = 0;  ///< right-hand-side evaluations
};

enum class StepStatus { kOk, kStepSizeUnderflow, kNonFinite };

/// The tableau of Dormand & Prince (1980), as in ode45, and its stage formulas per component.
/// Every integrator path evaluates these same expressions, so any staging of the right-hand
/// side (QuadrotorOde::dopriStages) gives the same bits as the plain one.
namespace dopri {
inline constexpr double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
inline constexpr double a21 = 1.0 / 5;
inline constexpr double a31 = 3.0 / 40, a32 = 9.0 / 40;
inline constexpr double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
inline constexpr double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561,
                        a54 = -212.0 / 729;
inline constexpr double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247,
                        a64 = 49.0 / 176, a65 = -5103.0 / 18656;
inline constexpr double b1 = 35.0 / 384, b3 = 500.0 / 1113, b4 = 125.0 / 192, b5 = -2187.0 / 6784,
                        b6 = 11.0 / 84;
// e = b(5th order) - b(4th order), the embedded error estimate.
inline constexpr double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920,
                        e5 = -17253.0 / 339200, e6 = 22.0 / 525, e7 = -1.0 / 40;

/// The states at stages 2..6: y + h sum_j a_ij k_j. T is double, or a vector of doubles
/// whose operators act lane by lane with the same IEEE operations (the same bits per lane).
template <class T>
inline T stage2(double h, T y, T k1) {
  return y + h * a21 * k1;
}
template <class T>
inline T stage3(double h, T y, T k1, T k2) {
  return y + h * (a31 * k1 + a32 * k2);
}
template <class T>
inline T stage4(double h, T y, T k1, T k2, T k3) {
  return y + h * (a41 * k1 + a42 * k2 + a43 * k3);
}
template <class T>
inline T stage5(double h, T y, T k1, T k2, T k3, T k4) {
  return y + h * (a51 * k1 + a52 * k2 + a53 * k3 + a54 * k4);
}
template <class T>
inline T stage6(double h, T y, T k1, T k2, T k3, T k4, T k5) {
  return y + h * (a61 * k1 + a62 * k2 + a63 * k3 + a64 * k4 + a65 * k5);
}
/// The fifth-order solution (also the seventh stage, FSAL).
template <class T>
inline T solution5(double h, T y, T k1, T k3, T k4, T k5, T k6) {
  return y + h * (b1 * k1 + b3 * k3 + b4 * k4 + b5 * k5 + b6 * k6);
}
/// Fifth minus fourth order: the local error estimate.
template <class T>
inline T errorEstimate(double h, T k1, T k3, T k4, T k5, T k6, T k7) {
  return h * (e1 * k1 + e3 * k3 + e4 * k4 + e5 * k5 + e6 * k6 + e7 * k7);
}
}  // namespace dopri

/// Dormand-Prince 5(4) with FSAL, PI-free classic step control and Hairer's initial step guess.
/// The step size proposal survives across integrate() calls (the solution is smooth across a
/// zero-order-hold sample), the FSAL derivative does not (the held input changes there).
template <int N>
class DormandPrince45 {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;

  explicit DormandPrince45(const IntegratorSettings& s = {}) : s_(s) {}

  /// Forgets the step-size proposal (e.g. after a reset of the simulation).
  void reset() { h_ = 0; }
  /// New tolerances or step bound; the counters and the step proposal carry on.
  void setSettings(const IntegratorSettings& s) { s_ = s; }
  const IntegratorStats& stats() const { return stats_; }
  double proposedStep() const { return h_; }

  /// Advances y from t0 to t1 (> t0) with f(t, y) -> dy/dt.
  template <class F>
  StepStatus integrate(const F& f, double t0, double t1, Vec& y) {
    using namespace dopri;
    double t = t0;
    Vec k1 = f(t, y);
    ++stats_.evaluations;
    if (!k1.allFinite()) return StepStatus::kNonFinite;
    if (h_ <= 0) h_ = initialStep(f, t, y, k1, t1 - t0);

    Vec k2, k3, k4, k5, k6, k7, ynew, yt, err_i;
    while (t < t1) {
      double h = std::min(h_, s_.max_step_s);
      const bool last = t + h >= t1 - 1e-12 * std::max(1.0, std::abs(t1));
      if (last) h = t1 - t;
      const double hmin = 16 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::abs(t));
      if (h < hmin) return StepStatus::kStepSizeUnderflow;

      if constexpr (requires { f.dopriStages(t, h, y, k1, ynew, k7, err_i); }) {
        // The right-hand side stages itself (e.g. by the structure of its model), with the
        // same arithmetic per component as below.
        f.dopriStages(t, h, y, k1, ynew, k7, err_i);
      } else {
        for (int i = 0; i < N; ++i)
          yt[i] = stage2(h, y[i], k1[i]);
        k2 = f(t + c2 * h, yt);
        for (int i = 0; i < N; ++i)
          yt[i] = stage3(h, y[i], k1[i], k2[i]);
        k3 = f(t + c3 * h, yt);
        for (int i = 0; i < N; ++i)
          yt[i] = stage4(h, y[i], k1[i], k2[i], k3[i]);
        k4 = f(t + c4 * h, yt);
        for (int i = 0; i < N; ++i)
          yt[i] = stage5(h, y[i], k1[i], k2[i], k3[i], k4[i]);
        k5 = f(t + c5 * h, yt);
        for (int i = 0; i < N; ++i)
          yt[i] = stage6(h, y[i], k1[i], k2[i], k3[i], k4[i], k5[i]);
        k6 = f(t + h, yt);
        for (int i = 0; i < N; ++i)
          ynew[i] = solution5(h, y[i], k1[i], k3[i], k4[i], k5[i], k6[i]);
        k7 = f(t + h, ynew);  // FSAL: the first stage of the next step
        for (int i = 0; i < N; ++i)
          err_i[i] = errorEstimate(h, k1[i], k3[i], k4[i], k5[i], k6[i], k7[i]);
      }
      stats_.evaluations += 6;

      // Mixed absolute/relative error, infinity norm (as ode45). Most steps of a run sampled
      // every millisecond are far inside the tolerance: when every component is below kCapped
      // (the bound under which the step-size growth is capped, below), the norm's exact value
      // changes nothing and its 12 divisions are skipped.
      constexpr double kCapped = 1.88e-4;
      const Vec scale =
          (s_.abs_tol + s_.rel_tol * y.cwiseAbs().cwiseMax(ynew.cwiseAbs()).array()).matrix();
      double err = 0;
      if (!(err_i.cwiseAbs().array() < kCapped * scale.array()).all())
        for (int i = 0; i < y.size(); ++i)
          err = std::max(err, std::abs(err_i[i]) / scale[i]);
      if (!std::isfinite(err)) {
        // A stage blew up: shrink hard and retry (a genuinely singular state ends in underflow).
        ++stats_.rejected;
        h_ = 0.1 * h;
        continue;
      }
      if (err <= 1.0) {
        ++stats_.steps;
        t = last ? t1 : t + h;
        y = ynew;
        k1 = k7;
        // Grow at most 5x, using the usual safety factor 0.9 and exponent 1/5. Below
        // (0.9 / 5)^5 = 1.8896e-4 the cap applies whatever pow rounds to, so pow is skipped
        // there (most steps of a run sampled every millisecond): the same value, bit for bit.
        // (err = 0 above stands for "every component below kCapped": the same branch.)
        const double grow = err < kCapped ? 5.0 : std::min(5.0, 0.9 * std::pow(err, -0.2));
        // A step shortened only to land on t1 says nothing about the proposal: keep the larger.
        h_ = last ? std::max(h_, h * std::max(1.0, grow)) : h * std::max(0.2, grow);
      } else {
        ++stats_.rejected;
        h_ = h * std::max(0.2, 0.9 * std::pow(err, -0.2));
      }
    }
    return StepStatus::kOk;
  }

 private:
  /// Hairer, Norsett & Wanner, "Solving ODEs I", II.4: starting step size.
  template <class F>
  double initialStep(const F& f, double t, const Vec& y, const Vec& f0, double span) {
    auto norm = [&](const Vec& v) {
      double s = 0;
      for (int i = 0; i < y.size(); ++i) {
        const double sc = s_.abs_tol + s_.rel_tol * std::abs(y[i]);
        s += (v[i] / sc) * (v[i] / sc);
      }
      return std::sqrt(s / y.size());
    };
    const double d0 = norm(y), d1 = norm(f0);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = std::min(h0, span);
    const Vec y1 = y + h0 * f0;
    const Vec f1 = f(t + h0, y1);
    ++stats_.evaluations;
    const double d2 = norm(f1 - f0) / h0;
    const double dm = std::max(d1, d2);
    const double h1 = dm <= 1e-15 ? std::max(1e-6, h0 * 1e-3) : std::pow(0.01 / dm, 0.2);
    return std::min({100 * h0, h1, s_.max_step_s});
  }

  IntegratorSettings s_;
  IntegratorStats stats_;
  double h_ = 0;  // proposal for the next step; 0 = unknown
};

/// Classical fourth-order Runge-Kutta; each interval is split into equal steps <= rk4_step_s.
template <int N>
class Rk4 {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;
  explicit Rk4(const IntegratorSettings& s = {}) : s_(s) {}
  void reset() {}
  /// A new step bound; the counters carry on.
  void setSettings(const IntegratorSettings& s) { s_ = s; }
  const IntegratorStats& stats() const { return stats_; }

  template <class F>
  StepStatus integrate(const F& f, double t0, double t1, Vec& y) {
    const double span = t1 - t0;
    const long n = std::max(1L, static_cast<long>(std::ceil(span / s_.rk4_step_s - 1e-9)));
    const double h = span / static_cast<double>(n);
    double t = t0;
    for (long i = 0; i < n; ++i) {
      const Vec k1 = f(t, y);
      const Vec k2 = f(t + h / 2, y + (h / 2) * k1);
      const Vec k3 = f(t + h / 2, y + (h / 2) * k2);
      const Vec k4 = f(t + h, y + h * k3);
      y += (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
      t = (i + 1 == n) ? t1 : t0 + static_cast<double>(i + 1) * h;
      stats_.evaluations += 4;
      ++stats_.steps;
    }
    return y.allFinite() ? StepStatus::kOk : StepStatus::kNonFinite;
  }

 private:
  IntegratorSettings s_;
  IntegratorStats stats_;
};

}  // namespace quadtrack
