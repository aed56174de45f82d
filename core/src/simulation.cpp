#include "quadtrack/simulation.h"

#include <cassert>
#include <cmath>
#include <limits>

namespace quadtrack {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

long ratio(double a, double b) {
  return std::max(1L, std::lround(a / b));
}

/// Number of grid instants j*L in [0, T].
long gridRows(double T, double L) {
  return static_cast<long>(std::floor(T / L + 1e-9)) + 1;
}
}  // namespace

const char* toString(RunStatus s) {
  switch (s) {
    case RunStatus::kRunning:
      return "running";
    case RunStatus::kFinished:
      return "finished";
    case RunStatus::kDiverged:
      return "diverged";
  }
  return "?";
}

Simulation::Simulation(const Scenario& scenario) : sc_(scenario) {
  assert(scenario.validate().empty());
  reset();
}

void Simulation::configure() {
  Ts_ = sc_.controllerPeriod();
  n_log_ = ratio(sc_.log_interval_s, Ts_);
  n_metric_ = ratio(sc_.sse_interval_s, Ts_);
  same_grid_ = n_log_ == n_metric_;
  n_mpc_ = ratio(sc_.mpc.dt_s, Ts_);
  coeffs_ = RigidBodyCoefficients(sc_.vehicle);
  ref_now_t_ = -1;  // the reference description may have changed
  switch (sc_.controller) {
    case ControllerType::kPid:
      pid_.configure(sc_.pid, sc_.vehicle);
      break;
    case ControllerType::kMpc:
      mpc_.configure(sc_.mpc, sc_.attitude, sc_.vehicle);
      break;
    case ControllerType::kOpenLoop:
      break;
  }
}

void Simulation::reset() {
  configure();
  dopri_ = DormandPrince45<12>(sc_.integrator);
  rk4_ = Rk4<12>(sc_.integrator);
  const InitialState& is = sc_.initial_state;
  x_ = makeState(is.position_m, is.velocity_mps, is.euler_rad, is.euler_rates_radps);
  t_ = 0;
  k_ = 0;
  status_ = RunStatus::kRunning;
  reason_.clear();
  pid_mem_ = {};
  mpc_mem_ = {};
  counters_ = {};
  rotor_clamps_ = 0;
  has_pending_ = false;
  last_update_tick_ = -1;
  rows_logged_ = 0;
  metric_rows_logged_ = 0;
  rows_expected_ = gridRows(sc_.duration_s, sc_.log_interval_s);
  metric_rows_expected_ = gridRows(sc_.duration_s, sc_.sse_interval_s);
  // Reserve everything the loop will append, so that it never allocates.
  log_.clear();
  log_.reserve(rows_expected_ + 1);
  metric_log_.clear();
  if (!same_grid_) metric_log_.reserve(metric_rows_expected_ + 1);
  mpc_ns_.clear();
  mpc_ns_.reserve(static_cast<std::size_t>(sc_.duration_s / sc_.mpc.dt_s) + 2);
}

Issues Simulation::scheduleUpdate(const Scenario& s) {
  Issues issues = s.validate();
  if (!issues.empty()) return issues;
  Checker c("");
  if (s.controller != sc_.controller)
    c.fail("controller", toString(s.controller),
           std::string("cannot change during a run (running ") + toString(sc_.controller) + ")");
  if (s.controllerPeriod() != Ts_)
    c.fail("period", formatNumber(s.controllerPeriod()),
           "cannot change during a run (running " + formatNumber(Ts_) + " s)");
  if (s.log_interval_s != sc_.log_interval_s || s.sse_interval_s != sc_.sse_interval_s ||
      s.duration_s != sc_.duration_s)
    c.fail("log_interval/sse_interval/duration", "", "cannot change during a run; reset instead");
  issues = c.take();
  if (issues.empty()) {
    pending_ = s;
    has_pending_ = true;
  }
  return issues;
}

IntegratorStats Simulation::integratorStats() const {
  return sc_.integrator.method == IntegratorMethod::kRk4 ? rk4_.stats() : dopri_.stats();
}

void Simulation::takeLog(std::vector<Sample>& out) {
  out.insert(out.end(), log_.begin(), log_.end());
  log_.clear();
}

void Simulation::record(std::vector<Sample>& into, long& counter) const {
  ++counter;
  Sample smp;
  smp.t = t_;
  smp.s = x_;
  smp.pos_ref = held_out_.pos_ref;
  smp.euler_ref = held_out_.euler_ref;
  smp.omega = held_rotors_.omega_radps;
  smp.U = held_rotors_.applied;
  into.push_back(smp);
}

RunStatus Simulation::advance(long max_ticks) {
  for (long n = 0; status_ == RunStatus::kRunning && (max_ticks < 0 || n < max_ticks); ++n) {
    if (t_ >= sc_.duration_s) {
      // Final instant: log it if it lies on the grid; the inputs shown are the last ones held.
      if (rows_logged_ < rows_expected_) record(log_, rows_logged_);
      if (!same_grid_ && metric_rows_logged_ < metric_rows_expected_)
        record(metric_log_, metric_rows_logged_);
      status_ = RunStatus::kFinished;
      break;
    }
    tick();
  }
  return status_;
}

void Simulation::tick() {
  // 1. Live parameter change at the boundary.
  if (has_pending_) {
    sc_ = pending_;
    has_pending_ = false;
    configure();
    last_update_tick_ = k_;
  }
  const ReferenceSample ref = referenceNow();

  // 2.-3. Controller samples.
  ControlOutput out;
  switch (sc_.controller) {
    case ControllerType::kOpenLoop: {
      out.pos_ref.setConstant(kNaN);
      out.euler_ref.setConstant(kNaN);
      // Open loop commands speeds directly; the limits still apply.
      const Vec4 w = sc_.open_loop.omega_radps.cwiseMax(sc_.vehicle.omega_min_radps)
                         .cwiseMin(sc_.vehicle.omega_max_radps);
      held_rotors_.omega_radps = w;
      held_rotors_.applied = mixSquared(sc_.vehicle, w.cwiseProduct(w));
      held_rotors_.clamped = w != sc_.open_loop.omega_radps;
      out.U_cmd = held_rotors_.applied;
      break;
    }
    case ControllerType::kPid:
      out = pid_.update(x_, ref, pid_mem_, counters_);
      held_rotors_ = commandRotors(sc_.vehicle, out.U_cmd);  // 4.
      break;
    case ControllerType::kMpc:
      if (k_ % n_mpc_ == 0) {
        const auto t0 = std::chrono::steady_clock::now();
        mpc_.mpcSample(x_, t_, sc_.reference, mpc_mem_, counters_);
        const auto t1 = std::chrono::steady_clock::now();
        const double ns = std::chrono::duration<double, std::nano>(t1 - t0).count();
        mpc_mem_.held.solve_time_ns = ns;
        if (mpc_ns_.size() < mpc_ns_.capacity()) mpc_ns_.push_back(ns);
      }
      out = mpc_.attitudeSample(x_, ref, mpc_mem_);
      held_rotors_ = commandRotors(sc_.vehicle, out.U_cmd);  // 4.
      break;
  }
  held_out_ = out;
  if (held_rotors_.clamped) ++rotor_clamps_;

  // 5. Log.
  if (k_ % n_log_ == 0) record(log_, rows_logged_);
  if (!same_grid_ && k_ % n_metric_ == 0) record(metric_log_, metric_rows_logged_);

  // 6. Integrate to the next sample under the held input.
  const double t_next = std::min(static_cast<double>(k_ + 1) * Ts_, sc_.duration_s);
  const QuadrotorOde ode{&coeffs_, makePlantInput(sc_.vehicle, held_rotors_.omega_radps), &trig_};
  const StepStatus st = sc_.integrator.method == IntegratorMethod::kRk4
                            ? rk4_.integrate(ode, t_, t_next, x_)
                            : dopri_.integrate(ode, t_, t_next, x_);
  ++k_;
  t_ = t_next;
  if (st == StepStatus::kStepSizeUnderflow) {
    status_ = RunStatus::kDiverged;
    reason_ = "integrator step size underflow at t = " + formatNumber(t_) + " s";
    return;
  }
  // 7.
  checkDivergence();
}

const ReferenceSample& Simulation::referenceNow() {
  if (ref_now_t_ != t_) {
    ref_now_ = evaluateReference(sc_.reference, t_);
    ref_now_t_ = t_;
  }
  return ref_now_;
}

void Simulation::checkDivergence() {
  if (!isFiniteState(x_)) {
    status_ = RunStatus::kDiverged;
    reason_ = "non-finite state (NaN, inf or |value| >= 1e6) at t = " + formatNumber(t_) + " s";
    return;
  }
  if (sc_.controller == ControllerType::kOpenLoop) return;
  const double lim = sc_.divergence.max_tilt_rad;
  for (int i : {ix::phi, ix::theta}) {
    if (std::abs(x_[i]) > lim) {
      status_ = RunStatus::kDiverged;
      reason_ = std::string(i == ix::phi ? "|phi|" : "|theta|") + " = " +
                formatNumber(std::abs(x_[i])) +
                " rad exceeds divergence.max_tilt = " + formatNumber(lim) +
                " rad at t = " + formatNumber(t_) + " s";
      return;
    }
  }
  const ReferenceSample& r = referenceNow();
  const Eigen::Vector3d p(x_[ix::x], x_[ix::y], x_[ix::z]);
  const double dist =
      sc_.controller == ControllerType::kMpc ? (p - r.pos_m).norm() : std::abs(p.z() - r.pos_m.z());
  if (dist > sc_.divergence.max_distance_m) {
    status_ = RunStatus::kDiverged;
    reason_ =
        "distance from the reference " + formatNumber(dist) +
        " m exceeds divergence.max_distance = " + formatNumber(sc_.divergence.max_distance_m) +
        " m at t = " + formatNumber(t_) + " s";
  }
}

}  // namespace quadtrack
