#pragma once
/// \file analysis.h
/// Linear analysis of a scenario's controllers at hover (docs/model.md §15): what MATLAB's MPC
/// Designer and PID Tuner show, computed from the description alone (no run).
///
///  - E-SSPC, per subsystem (z; x-y): the unconstrained first-move law is linear in the error
///    state, u = K x (zero reference vectors); the closed loop of the controller's own
///    prediction model (4.9)/(4.16) is x(k+1) = (A + beta B0 K) x(k) with beta of (4.10)/(4.20)
///    at hover (cos phi cos theta = 1, U1 = m g). Its eigenvalues inside the unit circle mean
///    the receding-horizon law stabilises that model. With plant mismatch the same K is also
///    closed around the simulated vehicle's beta (its mass).
///  - PID / PD loops: each loop of (3.5)/(4.29) sees, linearised at hover, k / (s (s + c))
///    (k = the controller's mass or inertia over the simulated one, c = drag / mass, 0 for the
///    angles), behind the rotor lag 1 / (tau s + 1) when the plant has one, sampled with a
///    zero-order hold at the loop's period and measured d = delay / Ts samples late. The
///    controller is the discrete PID of pid.h:
///      C(z) = P + I Ts / (z - 1) + D N (z - 1) / (z - e^{-N Ts}).
///    The derivative's placement (error or measurement) does not change the loop seen from the
///    feedback path, so the margins and poles are the same for both.
///    Margins are read from the frequency response L(e^{j w Ts}) on (0, pi / Ts), as MATLAB's
///    `margin` does: the phase margin at the gain crossover with the smallest one, the gain
///    margin of smallest magnitude over all phase crossovers (negative dB: the loop becomes
///    unstable when the gain is *lowered* by that much, a conditionally stable loop).

#include <Eigen/Core>
#include <complex>
#include <limits>
#include <string>
#include <vector>

#include "quadtrack/pid.h"

namespace quadtrack {

struct Scenario;

/// One E-SSPC subsystem's closed loop at hover.
struct EsspcLoopAnalysis {
  std::string subsystem;                          ///< "z" or "xy"
  std::vector<std::string> states;                ///< error-state order of the matrices
  std::vector<std::string> inputs;                ///< the moves
  double dt_s = 0;                                ///< MPC sample time
  double beta = 0;                                ///< (4.10) / (4.20) at hover
  Eigen::MatrixXd K;                              ///< first move u = K x [inputs x states]
  Eigen::MatrixXd A_cl;                           ///< A + beta B0 K
  std::vector<std::complex<double>> eigenvalues;  ///< of A_cl, largest modulus first
  double spectral_radius = 0;
  bool stable = false;  ///< spectral radius < 1
  /// With plant mismatch: the same K around the simulated vehicle's beta (else not set).
  bool has_plant = false;
  double beta_plant = 0;
  std::vector<std::complex<double>> eigenvalues_plant;
  double spectral_radius_plant = 0;
  bool stable_plant = false;
};

/// The linearised sampled loop of one PID: plant k e^{-d Ts s} / (s (s + c) (tau s + 1)) with a
/// zero-order hold, and the discrete PID.
class SampledLoop {
 public:
  SampledLoop() = default;
  SampledLoop(const PidGains& g, double Ts, double k, double c, double tau, int delay);
  /// L(e^{j w Ts}) (controller times plant, without the feedback sign).
  std::complex<double> openLoop(double w_radps) const {
    return atZ(std::polar(1.0, w_radps * Ts_));
  }
  /// L(z) anywhere in the complex plane (the closed-loop poles are the roots of 1 + L(z)).
  std::complex<double> atZ(std::complex<double> z) const;
  /// The closed loop's state matrix (plant, delay line, integrator and filter states).
  Eigen::MatrixXd closedLoopMatrix() const;
  double Ts() const { return Ts_; }
  /// Integrators at z = 1 of L (2 of the plant when c = 0, +1 for I != 0): the low-frequency
  /// phase is -90 degrees times this.
  int integrators() const;

 private:
  PidGains g_;
  double Ts_ = 1e-3, k_ = 1, c_ = 0, tau_ = 0, alpha_ = 0;
  int d_ = 0;
  Eigen::MatrixXd Phi_;  // ZOH-discretised plant
  Eigen::VectorXd Gamma_;
  Eigen::RowVectorXd C_;  // output: the position or the angle
};

/// One point of a Bode plot.
struct BodePoint {
  double w_radps;
  double magnitude_db;
  double phase_deg;  ///< unwrapped from the low-frequency asymptote
};

/// Margins and poles of one PID / PD loop at hover.
struct PidLoopAnalysis {
  std::string name;      ///< "z", "roll", "pitch", "yaw"
  std::string settings;  ///< the gains' path prefix: "pid.z", "attitude.roll", ...
  double period_s = 0;
  double plant_gain = 1;                                            ///< k
  double damping_1ps = 0;                                           ///< c
  double motor_time_constant_s = 0;                                 ///< tau
  int delay_samples = 0;                                            ///< d
  double gain_margin_db = std::numeric_limits<double>::infinity();  ///< inf: no phase crossover
  double phase_crossover_rad_s = std::numeric_limits<double>::quiet_NaN();
  double phase_margin_deg = std::numeric_limits<double>::quiet_NaN();  ///< NaN: no crossover
  double crossover_rad_s = std::numeric_limits<double>::quiet_NaN();   ///< gain crossover
  std::vector<double> gain_margins_db;         ///< at every phase crossover, low to high w
  std::vector<double> phase_crossovers_rad_s;  ///< ... their frequencies
  std::vector<std::complex<double>> poles;     ///< closed loop, largest modulus first
  double spectral_radius = 0;
  bool stable = false;
  SampledLoop loop;  ///< for Bode plots
  /// Frequency response on n log-spaced points from w_min to just below pi / Ts.
  std::vector<BodePoint> bode(int n = 400, double w_min_radps = 0.01) const;
};

/// One loop's analysis: gains g sampled at Ts, plant k / (s (s + c)) behind the lag tau, d
/// samples of measurement delay. `name` and `settings` only label it.
PidLoopAnalysis analyzeLoop(const std::string& name, const std::string& settings, const PidGains& g,
                            double Ts, double k, double c, double tau, int d);

/// Everything `quadtrack --analyze` prints. Which loops exist follows the controller: the
/// E-SSPC and its attitude PDs (mpc), the four PIDs (pid), nothing (open loop).
/// The NMPC linearised at hover (docs/model.md §17.4): with no bound active the converged
/// program is a linear MPC in the 12 states, whose first move is u = K x; the closed loop over one
/// sample is x+ = (Ad + Bd K) x with the discrete model of the controllers' vehicle (and, with a
/// plant mismatch, of the simulated one).
struct NmpcHoverAnalysis {
  double dt_s = 0;
  Eigen::MatrixXd K;  ///< 4 x 12, on the normalised squared rotor speeds
  std::vector<std::complex<double>> eigenvalues;  ///< largest modulus first
  double spectral_radius = 0;
  bool stable = false;
  bool has_plant = false;
  std::vector<std::complex<double>> eigenvalues_plant;
  double spectral_radius_plant = 0;
  bool stable_plant = false;
};

struct Analysis {
  std::string scenario;
  std::string controller;
  bool has_nmpc = false;
  NmpcHoverAnalysis nmpc;
  bool has_esspc = false;
  EsspcLoopAnalysis z, xy;
  std::vector<PidLoopAnalysis> loops;
};

/// The analysis of a valid scenario (throws InputError when it is not).
Analysis analyze(const Scenario& sc);
/// The JSON of `quadtrack --analyze` (docs/model.md §15): complex numbers as [re, im], matrices
/// as rows, an infinite gain margin as null.
std::string analysisToJson(const Analysis& a);

}  // namespace quadtrack
