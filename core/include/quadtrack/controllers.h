#pragma once
/// \file controllers.h
/// The three ways of driving the rotors: open loop (§5.1), PID set-point control of z, phi,
/// theta, psi (§3, §5.2), and E-SSPC position control (§4.2.1) feeding PD attitude loops
/// (§4.2.2). Settings are plain structs with defaults (Table 5.2, §5.3); the controllers are
/// const descriptions, their memory lives in *Memory structs owned by the simulation.

#include <Eigen/Core>
#include <limits>
#include <memory>
#include <string>

#include "quadtrack/dynamics.h"
#include "quadtrack/esspc.h"
#include "quadtrack/learned_model.h"
#include "quadtrack/pid.h"
#include "quadtrack/qp.h"
#include "quadtrack/reference.h"
#include "quadtrack/vehicle.h"

namespace quadtrack {

// ---------------------------------------------------------------------------------------------
// Settings

/// §5.1: constant rotor speeds.
struct OpenLoopSettings {
  Vec4 omega_radps = Vec4::Constant(VehicleParams{}.hoverSpeed());  ///< W1..W4 [rad/s]: hover
  double period_s = 1e-3;  ///< event spacing of the loop (the speeds never change)
};

/// Table 5.2, last row (the lowest SSE), the defaults of the §5.2 experiments.
PidGains tableHeightGains();
PidGains tableRollPitchGains();
PidGains tableYawGains();

/// §3, §5.2: four PIDs on z, phi, theta (roll gains), psi.
struct PidSetpointSettings {
  double period_s = 1e-3;  ///< sample time Ts of all four loops [s]
  PidGains z = tableHeightGains();
  PidGains roll = tableRollPitchGains();
  PidGains pitch = tableRollPitchGains();
  PidGains yaw = tableYawGains();
};

/// The rows of Table 5.2 by name: "row1".."row7" ("row7" = "best", the last row).
bool tableRow(const std::string& name, PidSetpointSettings& out);
std::vector<std::string> tableRowNames();

/// §4.2.2, §5.3: PD attitude loops (4.28) as Simulink PID blocks with I = 0, N = 16.
struct AttitudeSettings {
  double period_s = 1e-3;  ///< sample time of the attitude loops [s]; must divide mpc.dt
  PidGains roll{1, 0, 19, 16};
  PidGains pitch{1, 0, 19, 16};
  PidGains yaw{1, 0, 18, 16};
};

/// How the reference vectors X^r, U~^r of (4.13)/(4.14) are read (docs/model.md §7).
enum class MpcReferenceMode {
  kZero,       ///< X^r = 0, U~^r = 0: the error state already measures against the reference
  kAsPrinted,  ///< X^r(j) = xi_r(k+j) - xi_r(k), U~^r(j) = U_r(k+j) - U_r(k-1)
};

/// Offset-free tracking (docs/model.md §13.5): what the E-SSPC assumes about model errors.
enum class DisturbanceModel {
  kNone,       ///< the thesis: the model is exact (a constant model error leaves an offset)
  kInputStep,  ///< a constant input disturbance per subsystem input, estimated by an observer
};
const char* toString(DisturbanceModel d);

/// Where U1 is bounded inside the constrained E-SSPC.
enum class ThrustBound {
  kRotorLimits,  ///< between the thrusts of omega_min and omega_max: 4 b W^2 (controllers' vehicle)
  kNone,
};
const char* toString(ThrustBound t);

/// The constrained E-SSPC (docs/model.md §13.6): the law becomes a QP over the hc moves.
struct MpcConstraints {
  bool enabled = false;  ///< false: the closed form (4.13)/(4.21) and the post-hoc tilt clip
  /// |phi_r|, |theta_r| <= tilt, enforced inside the QP through (u_x, u_y); inf = none.
  double tilt_rad = 0.3;
  ThrustBound thrust = ThrustBound::kRotorLimits;
  /// |change of the input per MPC sample|: [U1 in N, u_x and u_y]; inf = none.
  Eigen::Vector2d move_rate = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  /// Soft floor on the predicted height [m] (slack with an exact penalty); inf = none.
  double z_min_m = std::numeric_limits<double>::infinity();
};

/// §4.2.1, §5.3: E-SSPC settings. Defaults: the trajectory-tracking tuning of §5.3.2 as read in
/// docs/model.md §9 (Q per step, R per move, G terminal, each per state of the subsystem).
struct MpcSettings {
  double dt_s = 0.1;  ///< MPC sample time Delta t [s] (not printed; docs/model.md §12)
  int hp = 18;        ///< prediction horizon [steps]
  int hc = 18;        ///< control horizon [steps], hc <= hp
  MpcReferenceMode reference_mode = MpcReferenceMode::kZero;
  double tilt_limit_rad = 0.3;         ///< |phi_r|, |theta_r| limit; inf = none (the printed law)
  Eigen::Vector2d Q_z{35, 5};          ///< per-step weight on (z, z') error
  double R_z = 0.01;                   ///< per-move weight on U1 - U1r
  Eigen::Vector2d G_z{50, 5};          ///< terminal weight on (z, z') error
  Eigen::Vector4d Q_xy{40, 8, 40, 8};  ///< per-step weight on (x, x', y, y') error
  Eigen::Vector2d R_xy{5, 5};          ///< per-move weight on (u_x, u_y) - reference
  Eigen::Vector4d G_xy{100, 10, 100, 10};  ///< terminal weight on (x, x', y, y') error
  DisturbanceModel disturbance_model = DisturbanceModel::kNone;
  /// Pole of the disturbance observer per MPC sample, in [0, 1): the estimation error of a
  /// constant disturbance shrinks by this factor at every sample (0 = deadbeat).
  double observer_pole = 0.8;
  MpcConstraints constraints;
  /// Adds the residual acceleration of the learned model nmpc.learned_model to the E-SSPC's
  /// feed-forward, as a known input disturbance of each subsystem (docs/model.md §18.3).
  bool learned_feedforward = false;
};

/// The §5.3.1 set-point tuning (reading (ii) of docs/model.md §9).
MpcSettings setpointMpcSettings();

// ---------------------------------------------------------------------------------------------
// Controller output of one sample

/// What a controller commands at a sample, plus what it tracks (NaN = no such reference).
struct ControlOutput {
  Commands U_cmd = Commands::Zero();  ///< commanded U1..U4, before rotor clamping
  /// Tracked position (NaN where not tracked).
  Eigen::Vector3d pos_ref = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  /// Tracked Euler angles (NaN where not tracked).
  Eigen::Vector3d euler_ref = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
};

/// Event counters of a closed-loop run.
struct ControlCounters {
  long mpc_steps = 0;
  long asin_clips = 0;    ///< (4.24)/(4.25) arguments clipped to [-1, 1]
  long tilt_limited = 0;  ///< reference angles limited by tilt_limit
  long u1r_guards = 0;    ///< cos(theta) cos(phi) < 0.05 in (4.5)
  // Constrained E-SSPC: one QP per subsystem and MPC sample.
  long qp_solves = 0;
  long qp_solved = 0, qp_iteration_limit = 0, qp_infeasible = 0;  ///< by status
  long qp_softened = 0;  ///< infeasible with the move-rate bounds, solved without them
  long qp_iterations_max = 0;
  long constraint_active_samples = 0;  ///< MPC samples with any constraint active
};

// ---------------------------------------------------------------------------------------------
// PID set-point controller (§3)

struct PidSetpointMemory {
  PidState z, roll, pitch, yaw;
};

class PidSetpointController {
 public:
  void configure(const PidSetpointSettings& s, const VehicleParams& v);
  /// (3.5): U1 = m (g + PID_z)/(cos phi cos theta), U2 = Ixx PID_phi, U3 = Iyy PID_theta,
  /// U4 = Izz PID_psi.
  ControlOutput update(const State& s, const ReferenceSample& r, PidSetpointMemory& mem,
                       ControlCounters& counters) const;

 private:
  VehicleParams v_;
  Pid z_, roll_, pitch_, yaw_;
};

// ---------------------------------------------------------------------------------------------
// E-SSPC position controller (§4.2.1) + PD attitude loops (§4.2.2)

/// Output of one MPC sample, held until the next (zero-order hold).
struct MpcHeld {
  double U1 = 0;                                   ///< thrust (4.14) [N]
  double phi_r = 0;                                ///< (4.24) [rad]
  double theta_r = 0;                              ///< (4.25) [rad]
  double psi_r = 0;                                ///< from the reference
  double U1r = 0;                                  ///< (4.5), for diagnostics
  Eigen::Vector2d u_xy = Eigen::Vector2d::Zero();  ///< (4.22)
  /// Estimated input disturbances (disturbance_model = input_step): d_z in N of U1, d_xy in
  /// the units of (u_x, u_y). Zero without the observer.
  double d_z = 0;
  Eigen::Vector2d d_xy = Eigen::Vector2d::Zero();
  double solve_time_ns = 0;  ///< wall time of the last MPC sample (filled by the simulation)
};

struct MpcMemory {
  bool has_previous = false;  ///< false before the first sample
  double U1r_previous = 0;    ///< U1r(k-1), for the as-printed U~^r
  Eigen::Vector2d uxy_r_previous = Eigen::Vector2d::Zero();
  MpcHeld held;
  PidState roll, pitch, yaw;  ///< attitude loop memory
  // Disturbance observer: the last sample's error states, inputs and betas (the prediction
  // the next sample's measurement is compared with).
  Eigen::Vector2d x_z_previous = Eigen::Vector2d::Zero();
  Eigen::Vector4d x_xy_previous = Eigen::Vector4d::Zero();
  double u_z_previous = 0, beta_z_previous = 0, beta_xy_previous = 0;
  Eigen::Vector2d u_xy_previous = Eigen::Vector2d::Zero();
  /// The learned feed-forward of the last sample, in the units of d_z and d_xy (the observer's
  /// prediction includes it).
  double dk_z_previous = 0;
  Eigen::Vector2d dk_xy_previous = Eigen::Vector2d::Zero();
  /// The (u_x, u_y) the held angles ask for (move-rate bounds of the constrained E-SSPC).
  Eigen::Vector2d u_xy_applied = Eigen::Vector2d::Zero();
  /// Wall time of this sample's QP solves [ns] (z, x-y; -1 where no QP was solved). Timing
  /// only: nothing in the flight depends on it.
  double qp_ns[2] = {-1, -1};
  /// Binding rows of this sample's QPs (z, x-y; 0 without constraints): the active-constraint
  /// timeline of the window's Analysis dock.
  int qp_active_rows[2] = {0, 0};
  /// The box QPs' active sets at the last sample (z, x-y; the next sample's warm start, shifted
  /// by one move). Sized at the first constrained sample (or after hc changes).
  BoxQpSolver::ActiveSet qp_active_z, qp_active_xy;
};

/// What the E-SSPC predicts at one MPC sample (docs/model.md §15.3): the positions of its own
/// model over the horizon for the moves it chose, x(k+j) = xi_r(t + j dt) + e(k+j) with the
/// error prediction e = P x + beta H0 U of (4.12)/(4.17) (disturbance estimate included).
/// The gap between this and the flight is the model error the user tunes against.
struct MpcPrediction {
  double t = 0;            ///< the MPC sample's time [s]
  Eigen::Matrix3Xd pos_m;  ///< column j = 0..hp: position at t + j dt (j = 0: the measured one)
  int active_rows[2] = {0, 0};  ///< binding QP rows (z, x-y)
  double solve_ns = 0;          ///< wall time of the sample (filled by the simulation)
};

class MpcController {
 public:
  void configure(const MpcSettings& mpc, const AttitudeSettings& att, const VehicleParams& v);
  /// One E-SSPC sample: z subsystem (4.9)-(4.14), then x-y (4.16)-(4.22) with the new U1, then the
  /// reference angles (4.24)/(4.25). Writes mem.held.
  /// With `prediction`, also fills the predicted horizon (sized once: no allocation after the
  /// first sample while hp stays).
  void mpcSample(const State& s, double t, const ReferenceSettings& ref, MpcMemory& mem,
                 ControlCounters& counters, MpcPrediction* prediction = nullptr) const;
  /// One attitude sample (4.28)/(4.29) with the held MPC output; returns the commands.
  ControlOutput attitudeSample(const State& s, const ReferenceSample& r, MpcMemory& mem) const;

  const Esspc<2, 1>& zSubsystem() const { return z_; }
  const Esspc<4, 2>& xySubsystem() const { return xy_; }
  /// The learned model whose residual is fed forward (null: none; mpc.learned_feedforward).
  void setLearned(std::shared_ptr<const LearnedModel> m) { learned_ = std::move(m); }

 private:
  MpcSettings s_;
  std::shared_ptr<const LearnedModel> learned_;
  VehicleParams v_;
  Esspc<2, 1> z_;
  Esspc<4, 2> xy_;
  Pid roll_, pitch_, yaw_;
  /// The constrained first moves (docs/model.md §13.6); return ũ(k|k) of each subsystem.
  double constrainedZ(double beta, const Eigen::Vector2d& x, double U1r, double t,
                      const ReferenceSettings& refs, bool printed, MpcMemory& mem,
                      ControlCounters& counters, bool& active) const;
  Eigen::Vector2d constrainedXy(double beta, const Eigen::Vector4d& x, const Eigen::Vector2d& uxy_r,
                                double psi_r, bool printed, MpcMemory& mem,
                                ControlCounters& counters, bool& active) const;
  void countQp(const QpResult& r, const Eigen::VectorXd& multipliers, int rows,
               ControlCounters& counters, bool& active, int& active_rows) const;
  /// The predicted horizon from this sample's moves (moves_z_, moves_xy_).
  void predict(double t, const ReferenceSettings& refs, const Eigen::Vector2d& x_z, double beta_z,
               const Eigen::Vector4d& x_xy, double beta_xy, const MpcMemory& mem,
               MpcPrediction& p) const;
  /// Bounds only (no move rate, no floor): the warm-started box solver instead of the dual one.
  bool boxOnlyZ() const;
  bool boxOnlyXy() const;

  // Work vectors for the as-printed reference vectors, sized in configure().
  mutable Eigen::VectorXd Xr_z_, Ur_z_, Xr_xy_, Ur_xy_;
  // The QPs' work space (sized in configure(); no allocation per sample).
  mutable QpSolver qp_z_, qp_xy_;
  mutable BoxQpSolver box_z_, box_xy_;
  mutable Eigen::MatrixXd J_z_, C_z_, J_xy_, C_xy_, Jcore_z_, H_z_, H_xy_;
  mutable Eigen::VectorXd f_z_, lb_z_, ub_z_, sol_z_, f_xy_, lb_xy_, ub_xy_, sol_xy_, fcore_z_;
  mutable Eigen::VectorXd lbb_z_, ubb_z_, solb_z_, lbb_xy_, ubb_xy_;
  // Every move of the last sample (hc for z, 2 hc for x-y), for the predicted horizon.
  mutable Eigen::VectorXd moves_z_, moves_xy_, pred_z_, pred_xy_;
};

const char* toString(MpcReferenceMode m);

}  // namespace quadtrack
