#pragma once
/// \file plant.h
/// The plant beyond the thesis (docs/model.md §13): the rigid body of (2.24) with rotor lag,
/// translational drag and wind. The state grows by the four rotor speeds W1..W4; with every
/// option off the simulator integrates the 12-state model of dynamics.h alone, so that the
/// thesis's runs stay bit for bit what they were.

#include <Eigen/Core>

#include "quadtrack/dynamics.h"
#include "quadtrack/environment.h"

namespace quadtrack {

/// [x1..x12 of (2.24), W1..W4 in rad/s].
using PlantState = Eigen::Matrix<double, 16, 1>;

/// Rotor-speed derivative of the first-order lag with an optional rate bound:
/// W' = clamp((W_c - W) / tau, -a_max, a_max); zero when tau = 0 (the rotors are then held at
/// the commanded speeds by the simulator).
/// (Inline, as dragAcceleration below: each is evaluated at every integrator stage.)
inline Vec4 rotorSpeedDerivative(const VehicleParams& p, const Vec4& omega_cmd, const Vec4& omega) {
  if (!(p.motor_time_constant_s > 0)) return Vec4::Zero();
  Vec4 d = (omega_cmd - omega) / p.motor_time_constant_s;
  const double a = p.rotor_accel_limit_radps2;  // inf = no bound
  return d.cwiseMax(-a).cwiseMin(a);
}

/// Acceleration [m/s^2] of the body-frame diagonal drag: a = -R_WB D R_WB^T (v_W - v_wind_W) / m.
inline Eigen::Vector3d dragAcceleration(const VehicleParams& p, const Eigen::Matrix3d& R_WB,
                                        const Eigen::Vector3d& v_W, const Eigen::Vector3d& wind_W) {
  const Eigen::Vector3d v_rel_B = R_WB.transpose() * (v_W - wind_W);  // air-relative, body frame
  const Eigen::Vector3d f_B = -p.drag_Nspm.cwiseProduct(v_rel_B);
  return R_WB * f_B / p.mass_kg;
}

/// f(t, z) of the extended plant with the command and the held wind over one interval.
struct ExtendedQuadrotorOde {
  const RigidBodyCoefficients* coeffs;  ///< of the simulated vehicle
  const VehicleParams* plant;           ///< the simulated vehicle (mixer, lag, drag)
  Vec4 omega_cmd;                       ///< commanded rotor speeds, held [rad/s]
  Eigen::Vector3d wind_held_W;          ///< constant + turbulence sample, held [m/s]
  const WindField* wind;                ///< adds the gusts at t (nullptr: none)
  EulerTrig* trig;
  PlantState operator()(double t, const PlantState& z) const;
  /// One Dormand-Prince 5(4) attempt from (t, z) with k1 = f(t, z) over h, bit for bit what
  /// the integrator's plain stage loop gives (tests/test_dynamics.cpp): the same loop compiled
  /// as one function per instruction set (KernelIsa, as QuadrotorOde::dopriStages), with the
  /// right-hand side inlined and the stage formulas four lanes at a time. Leaves `trig` at the
  /// attitude of the solution, as the plain loop does.
  void dopriStages(double t, double h, const PlantState& z, const PlantState& k1, PlantState& znew,
                   PlantState& k7, PlantState& err) const;
  /// Adds the drag (docs/model.md §13.2) at (t, s) to the velocities' derivatives in ds, with
  /// `r` the trigonometry of s's angles: the wind is the held part plus the gusts at t.
  void addDrag(double t, const State& s, const EulerTrig& r, State& ds) const {
    Eigen::Matrix3d R_WB;
    R_WB << r.cp * r.ct, r.cp * r.st * r.sf - r.sp * r.cf, r.cp * r.st * r.cf + r.sp * r.sf,  //
        r.sp * r.ct, r.sp * r.st * r.sf + r.cp * r.cf, r.sp * r.st * r.cf - r.cp * r.sf,      //
        -r.st, r.ct * r.sf, r.ct * r.cf;
    Eigen::Vector3d wind_W = wind_held_W;
    if (wind && wind->hasGusts()) wind_W += wind->gustsAt(t);
    const Eigen::Vector3d a =
        dragAcceleration(*plant, R_WB, Eigen::Vector3d(s[ix::vx], s[ix::vy], s[ix::vz]), wind_W);
    ds[ix::vx] += a.x();
    ds[ix::vy] += a.y();
    ds[ix::vz] += a.z();
  }
};

}  // namespace quadtrack
