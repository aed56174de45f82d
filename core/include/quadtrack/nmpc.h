#pragma once
/// \file nmpc.h
/// Nonlinear MPC on the full model (docs/model.md §17), the thesis's "future work" (Chapter 6):
/// the prediction model is the 12-state Newton-Euler model (2.24) itself, driven by the four
/// squared rotor speeds, discretised by RK4 over each sample interval, and the optimal control
/// problem
///   min  sum_{k=1..N} |x_k - r_k|^2_Q (Q_N = terminal_factor Q at k = N)
///        + sum_{k=0..N-1} R |u_k - u_ff(k)|^2
///   s.t. x_0 = measured state, x_{k+1} = F(x_k, u_k), u_min <= u_k <= u_max (rotor limits),
///        and optionally |phi_k|, |theta_k| <= tilt, z_k >= z_min, |U1_k - U1_{k-1}| <= rate
/// is solved by real-time iteration (Diehl et al. 2005): at each sample one Gauss-Newton SQP
/// step, linearised along the previous solution shifted by one interval, condensed into a dense
/// QP in the moves (single shooting) and solved by the QP solvers of qp.h (the warm-started box
/// solver when only the rotor limits bind, the dual active-set solver with state rows). With
/// max_iterations > 1 the step is repeated until the moves change by less than `tolerance`:
/// the converged solution satisfies the KKT conditions of the nonlinear program (tested).
///
/// u is normalised: u_i = W_i^2 / W_H^2 (hover = 1), so that the QP is well scaled whatever the
/// vehicle. u_ff(k) is the thrust feed-forward of the reference acceleration, |a_r + g e3| / g
/// on every rotor: the input weight does not pull a climbing or turning vehicle towards hover.

#include <Eigen/Core>
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "quadtrack/controllers.h"
#include "quadtrack/dynamics.h"
#include "quadtrack/learned_model.h"
#include "quadtrack/qp.h"
#include "quadtrack/reference.h"
#include "quadtrack/vehicle.h"

namespace quadtrack {

/// The NMPC's default constraint block: the tilt bound on (0.5 rad), no floor, no rate bound.
/// A tilt bound keeps the real-time iteration's first steps of a large set-point change inside
/// the region where the linearisation is good (without it mpc-setpoint's 12 m step flips the
/// vehicle within 0.25 s).
inline MpcConstraints nmpcDefaultConstraints() {
  MpcConstraints c;
  c.enabled = true;
  c.tilt_rad = 0.5;
  return c;
}

/// NMPC settings (registry paths nmpc.*). The default weights were chosen on mpc-setpoint (no
/// overshoot, x settles in 2.9 s) and checked on the circle, helix and figure-eight.
struct NmpcSettings {
  double dt_s = 0.05;  ///< sample time = shooting interval [s]; a multiple of attitude.period
  int horizon = 20;    ///< N intervals
  int rk4_steps = 2;   ///< RK4 steps per interval in the prediction model
  Eigen::Vector3d Q_position{100, 100, 100};  ///< per step, on (x, y, z) error [1/m^2]
  Eigen::Vector3d Q_velocity{40, 40, 40};     ///< on (x', y', z') error
  Eigen::Vector3d Q_attitude{2, 2, 20};       ///< on (phi, theta, psi) (reference 0, 0, psi_r)
  Eigen::Vector3d Q_rates{0.5, 0.5, 0.5};     ///< on the Euler rates (reference 0)
  double R_input = 10;                        ///< on each normalised squared rotor speed minus u_ff
  double terminal_factor = 10;                ///< Q_N = terminal_factor Q
  /// Offset-free tracking (docs/model.md §17.3): input_step estimates a constant world-frame
  /// acceleration the model misses (mass, drag, wind) from the one-step prediction error of the
  /// velocity, and predicts with it.
  DisturbanceModel disturbance_model = DisturbanceModel::kNone;
  double observer_pole = 0.8;  ///< per sample: the estimate's error shrinks by this factor
  int max_iterations = 1;      ///< 1: real-time iteration; > 1: SQP until converged
  double tolerance = 1e-9;     ///< max |change of u| that ends the iterations
  /// tilt, z_min and move_rate[0] (U1 per sample [N]) act on the predicted trajectory when
  /// enabled; thrust = rotor_limits is always in force (the rotors' real limits are the box).
  MpcConstraints constraints = nmpcDefaultConstraints();
  /// A model file of quadtrack --learn (docs/model.md §18): its residual acceleration is added
  /// to the prediction model. "" = none. A relative path resolves against the scenario file.
  std::string learned_model;
  /// What was read for `learned_model` (resolveReferenceFiles()); not written, not compared.
  std::shared_ptr<const LearnedModel> learned;
  std::string learned_loaded;  ///< the `learned_model` that `learned` was read for
};

using Mat12 = Eigen::Matrix<double, 12, 12>;
using Mat12x4 = Eigen::Matrix<double, 12, 4>;

/// The prediction model: (2.24) with normalised squared rotor speeds as inputs.
class NmpcModel {
 public:
  NmpcModel() : NmpcModel(VehicleParams{}) {}
  explicit NmpcModel(const VehicleParams& v);
  /// ds/dt at (x, u), through the plant's own stateDerivative().
  State derivative(const State& x, const Vec4& u) const;
  /// ds/dt and its Jacobians A = d f/d x (12 x 12), B = d f/d u (12 x 4), analytic.
  State derivative(const State& x, const Vec4& u, Mat12& A, Mat12x4& B) const;
  /// x after dt under the held u (rk4_steps RK4 steps); with Ad, Bd also the sensitivities
  /// d x+/d x and d x+/d u of that discrete map.
  State step(const State& x, const Vec4& u, double dt, int steps, Mat12* Ad = nullptr,
             Mat12x4* Bd = nullptr) const;
  /// U1..U4 of u (the mixer (3.4) on W^2 = u W_H^2).
  Commands commands(const Vec4& u) const;
  double hoverSquared() const { return w_h2_; }
  /// A constant world-frame acceleration added to (2.22) [m/s^2] (the disturbance estimate).
  void setDisturbance(const Eigen::Vector3d& d) { d_ = d; }
  const Eigen::Vector3d& disturbance() const { return d_; }
  /// The learned residual acceleration added to (2.22) (null: the nominal model alone).
  void setLearned(std::shared_ptr<const LearnedModel> m) { learned_ = std::move(m); }
  const LearnedModel* learned() const { return learned_.get(); }
  const VehicleParams& vehicle() const { return v_; }

 private:
  PlantInput input(const Vec4& u) const;
  VehicleParams v_;
  RigidBodyCoefficients c_;
  double w_h2_ = 1;        ///< W_H^2
  Eigen::Matrix4d dU_du_;  ///< the mixer times W_H^2
  double gyro_sign_ = 1;
  Eigen::Vector3d d_ = Eigen::Vector3d::Zero();
  std::shared_ptr<const LearnedModel> learned_;
};

/// One sample's diagnostics.
struct NmpcStats {
  int iterations = 0;    ///< SQP iterations (1 for real-time iteration)
  double step_norm = 0;  ///< max |change of u| of the last iteration
  QpStatus status = QpStatus::kSolved;
  int qp_iterations = 0;
  int active = 0;   ///< active QP rows/bounds
  double cost = 0;  ///< objective along the predicted trajectory after the update
  /// Wall time of each iteration's QP solve [ns] (timing only: nothing depends on it).
  double qp_ns[8] = {};
};

/// Memory of the NMPC between samples.
struct NmpcMemory {
  bool has_previous = false;
  Eigen::MatrixXd u;  ///< 4 x N: the planned inputs (shifted at each sample: the warm start)
  BoxQpSolver::ActiveSet active;       ///< the box solver's active set (shifted)
  Commands U_held = Commands::Zero();  ///< the first move's U1..U4, held until the next sample
  double U1_previous = 0;              ///< for the move-rate bound
  /// Disturbance observer: the estimate [m/s^2] and the state the model predicted for now.
  Eigen::Vector3d d_accel = Eigen::Vector3d::Zero();
  State x_predicted = State::Zero();
  NmpcStats stats;
};

class NmpcController {
 public:
  void configure(const NmpcSettings& s, const VehicleParams& v);
  /// One NMPC sample at the measured state x and time t: writes mem.U_held (and mem.u,
  /// mem.stats). With `prediction`, the positions of the predicted trajectory.
  void sample(const State& x, double t, const ReferenceSettings& ref, NmpcMemory& mem,
              ControlCounters& counters, MpcPrediction* prediction = nullptr) const;
  /// What the NMPC commands between samples (the held first move) and tracks now.
  ControlOutput hold(const ReferenceSample& r, const NmpcMemory& mem) const;

  const NmpcSettings& settings() const { return s_; }
  const NmpcModel& model() const { return model_; }
  /// The objective of the nonlinear program for the inputs u (4 x N) from x at t: for tests
  /// (finite differences of it are the NLP's gradient).
  double cost(const State& x, double t, const ReferenceSettings& ref,
              const Eigen::MatrixXd& u) const;
  /// Bounds of u (rotor limits, normalised).
  double uMin() const { return u_min_; }
  double uMax() const { return u_max_; }
  /// The last QP's multipliers on the moves' bounds and rows (tests: KKT).
  const Eigen::VectorXd& lastGradient() const { return g_; }
  const Eigen::VectorXd& lastBoundMultipliers() const { return lambda_u_; }
  const Eigen::VectorXd& lastRowMultipliers() const { return lambda_rows_; }
  const Eigen::MatrixXd& lastRows() const { return C_rows_; }
  const Eigen::MatrixXd& lastHessian() const { return H_; }

 private:
  /// References over the horizon: r_k for k = 1..N and u_ff(k) for k = 0..N-1.
  void references(double t, const State& x, const ReferenceSettings& ref) const;
  /// Rolls the model out from x under mem.u, with sensitivities: xbar_, A_, B_.
  void rollout(const State& x, const Eigen::MatrixXd& u, bool sensitivities) const;
  /// The objective along xbar_ (rolled out under u) against r_ and uff_.
  double objective(const Eigen::MatrixXd& u) const;
  /// One Gauss-Newton step: condenses, solves the QP, returns the step du (4N).
  QpResult solveStep(const Eigen::MatrixXd& u, double U1_previous, bool has_previous,
                     NmpcMemory& mem, bool& softened) const;
  double stageWeight(int k, int i) const { return k == s_.horizon ? wN_[i] : w_[i]; }
  bool stateRows() const;

  NmpcSettings s_;
  mutable NmpcModel model_;  ///< its disturbance is the sample's estimate
  double u_min_ = 0, u_max_ = 1e300;
  Eigen::Matrix<double, 12, 1> w_, wN_;  ///< diagonal stage and terminal weights
  // Work space, sized in configure() (no allocation per sample).
  mutable std::vector<State> xbar_, r_;
  mutable std::vector<Mat12> A_;
  mutable std::vector<Mat12x4> B_;
  mutable Eigen::MatrixXd uff_, G_, SG_, H_, C_rows_, C_all_;
  mutable Eigen::VectorXd g_, lb_, ub_, du_, e_, lb_rows_, ub_rows_, lb_all_, ub_all_;
  mutable Eigen::VectorXd lambda_u_, lambda_rows_;
  mutable BoxQpSolver box_;
  mutable QpSolver qp_;
  int rows_ = 0;  ///< state/rate rows of the general QP
};

}  // namespace quadtrack
