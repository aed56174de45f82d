#include "quadtrack/simulation.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "param_json.h"

namespace quadtrack {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

long ratio(double a, double b) {
  return std::max(1L, std::lround(a / b));
}

/// Number of grid instants j*L in [0, T] (of a validated scenario: it fits a long).
long gridRows(double T, double L) {
  return static_cast<long>(loggedRows(T, L));
}

const Scenario& checked(const Scenario& s) {
  Issues issues = s.validate();
  if (!issues.empty()) throw InputError(std::move(issues));
  return s;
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

// ---------------------------------------------------------------------------------------------

System::System(const Scenario& sc) : sc_(sc) {
  build();
}

void System::update(const Scenario& sc, bool controllers) {
  const bool wind_changed =
      !(sc.environment.wind_constant_mps == sc_.environment.wind_constant_mps);
  sc_ = sc;
  if (controllers) {
    build();
  } else if (wind_changed) {
    // The constant wind is read at every tick (a live change needs no controller rebuild), but
    // it decides whether the plant is the ideal one and orients the turbulence.
    buildPlant();
  }
}

void System::buildPlant() {
  ideal_ = sc_.idealPlant();
  plant_ = ideal_ ? sc_.vehicle : sc_.plantVehicle();
  coeffs_ = RigidBodyCoefficients(plant_);
  wind_ = WindField(sc_.environment);
}

void System::build() {
  Ts_ = sc_.controllerPeriod();
  n_mpc_ = ratio(sc_.controller == ControllerType::kNmpc ? sc_.nmpc.dt_s : sc_.mpc.dt_s, Ts_);
  buildPlant();
  switch (sc_.controller) {
    case ControllerType::kPid:
      pid_.configure(sc_.pid, sc_.vehicle);
      break;
    case ControllerType::kMpc:
      mpc_.configure(sc_.mpc, sc_.attitude, sc_.vehicle);
      mpc_.setLearned(sc_.mpc.learned_feedforward ? sc_.nmpc.learned : nullptr);
      break;
    case ControllerType::kNmpc:
      nmpc_.configure(sc_.nmpc, sc_.vehicle);
      break;
    case ControllerType::kOpenLoop:
      break;
  }
}

// ---------------------------------------------------------------------------------------------

PlantIntegrator::PlantIntegrator(const IntegratorSettings& s)
    : method_(s.method), dopri_(s), rk4_(s), ext_dopri_(s), ext_rk4_(s) {}

void PlantIntegrator::configure(const IntegratorSettings& s) {
  if (s.method != method_) {  // a proposal from before the switch is stale
    dopri_.reset();
    ext_dopri_.reset();
  }
  method_ = s.method;
  dopri_.setSettings(s);
  rk4_.setSettings(s);
  ext_dopri_.setSettings(s);
  ext_rk4_.setSettings(s);
}

StepStatus PlantIntegrator::integrate(const QuadrotorOde& ode, double t0, double t1, State& x) {
  if (last_extended_) {
    dopri_.reset();
    last_extended_ = false;
  }
  return method_ == IntegratorMethod::kRk4 ? rk4_.integrate(ode, t0, t1, x)
                                           : dopri_.integrate(ode, t0, t1, x);
}

StepStatus PlantIntegrator::integrate(const ExtendedQuadrotorOde& ode, double t0, double t1,
                                      PlantState& z) {
  if (!last_extended_) {
    ext_dopri_.reset();
    last_extended_ = true;
  }
  return method_ == IntegratorMethod::kRk4 ? ext_rk4_.integrate(ode, t0, t1, z)
                                           : ext_dopri_.integrate(ode, t0, t1, z);
}

IntegratorStats PlantIntegrator::stats() const {
  IntegratorStats sum;
  for (const IntegratorStats* x :
       {&dopri_.stats(), &rk4_.stats(), &ext_dopri_.stats(), &ext_rk4_.stats()}) {
    sum.steps += x->steps;
    sum.rejected += x->rejected;
    sum.evaluations += x->evaluations;
  }
  return sum;
}

// ---------------------------------------------------------------------------------------------

Simulation::Simulation(const Scenario& scenario)
    : initial_(checked(scenario)), sys_(initial_), integrator_(initial_.integrator) {
  reset();
}

Simulation::Simulation(const Scenario& scenario, SampleSink* sink)
    : initial_(checked(scenario)), sys_(initial_), integrator_(initial_.integrator), sink_(sink) {
  reset();
}

Simulation::Simulation(const Scenario& scenario, const Context& ctx,
                       const PlantIntegrator& integrator)
    : Simulation(scenario) {
  ctx_ = ctx;
  integrator_ = integrator;
  while (next_event_ < events_.size() && event_ticks_[next_event_] < ctx_.k)
    ++next_event_;
  rows_logged_ = (ctx_.k + n_log_ - 1) / n_log_;
  metric_rows_logged_ = (ctx_.k + n_metric_ - 1) / n_metric_;
}

void Simulation::reset() {
  const Scenario& sc = initial_;
  sys_ = System(sc);
  integrator_ = PlantIntegrator(sc.integrator);
  ctx_ = Context{};
  const InitialState& is = sc.initial_state;
  ctx_.x = makeState(is.position_m, is.velocity_mps, is.euler_rad, is.euler_rates_radps);
  ref_now_t_ = -1;
  // Rotor speeds at t = 0 (they matter when they lag): as given, else hover (closed loop) or
  // the commanded speeds (open loop), within the simulated vehicle's limits.
  const VehicleParams& pv = sys_.plantVehicle();
  for (int i = 0; i < 4; ++i) {
    double w = is.omega_radps[i];
    if (std::isnan(w))
      w = sc.controller == ControllerType::kOpenLoop ? sc.open_loop.omega_radps[i]
                                                     : pv.hoverSpeed();
    ctx_.omega[i] = std::clamp(w, pv.omega_min_radps, pv.omega_max_radps);
  }
  sys_.wind().start(ctx_.turbulence);
  // Always sized (one state without a delay): noise may be turned on during the run.
  ctx_.sensors.reset(sc.sensors, sys_.Ts(), ctx_.x);
  n_turb_ = ratio(sc.environment.turbulence.sample_time_s, sys_.Ts());

  events_ = sc.eventsByTime();
  event_ticks_.clear();
  for (const ScenarioEvent& e : events_)
    event_ticks_.push_back(static_cast<long>(std::ceil(e.t_s / sys_.Ts() - 1e-9)));
  next_event_ = 0;
  last_sent_ = sc;
  pending_.clear();
  applied_.clear();
  applied_.reserve(events_.size() + 16);
  rejection_.clear();

  n_log_ = ratio(sc.log_interval_s, sys_.Ts());
  n_metric_ = ratio(sc.sse_interval_s, sys_.Ts());
  same_grid_ = n_log_ == n_metric_;
  rows_logged_ = 0;
  metric_rows_logged_ = 0;
  rows_expected_ = gridRows(sc.duration_s, sc.log_interval_s);
  metric_rows_expected_ = gridRows(sc.duration_s, sc.sse_interval_s);
  // Reserve everything the loop will append, so that it never allocates (a streamed run keeps
  // nothing).
  log_.clear();
  metric_log_.clear();
  mpc_ns_.clear();
  predictions_.clear();
  last_mpc_ns_ = 0;
  qp_times_.clear();
  sample_times_.clear();
  if (!sink_) {
    log_.reserve(rows_expected_ + 1);
    if (!same_grid_) metric_log_.reserve(metric_rows_expected_ + 1);
    mpc_ns_.reserve(
        static_cast<std::size_t>(
            sc.duration_s / (sc.controller == ControllerType::kNmpc ? sc.nmpc.dt_s : sc.mpc.dt_s)) +
        2);
  }
}

Issues Simulation::scheduleUpdate(const Scenario& edited) {
  Issues issues = edited.validate();
  if (!issues.empty()) return issues;
  // What the editor changed since it last sent a description: only those fields change, so a
  // live edit never undoes what an event changed in the meantime.
  std::vector<ParamRef> live;
  for (const ParamDiff& d : differences(last_sent_, edited, true)) {
    if (d.ref.spec->update == UpdateClass::kNeedsReset) {
      issues.push_back(
          {d.ref.path(), d.after,
           "cannot change during a run (running " + d.before + "); it applies at Reset"});
    } else {
      live.push_back(d.ref);
    }
  }
  for (const ParamRef& r : live) {
    bool known = false;
    for (const ParamRef& p : pending_)
      known = known || (p.spec == r.spec && p.index == r.index);
    if (!known) pending_.push_back(r);
  }
  // The editor's newest description holds the newest value of every pending field; the run's
  // description with them must be valid.
  Scenario next = scenario();
  for (const ParamRef& r : pending_)
    copyParam(next, edited, r);
  if (Issues invalid = next.validate(false); !invalid.empty()) {
    pending_.resize(pending_.size() - live.size());  // drop what this edit added
    for (Issue& i : invalid)
      i.allowed += " (with the run's current values)";
    return invalid;
  }
  pending_from_ = edited;
  last_sent_ = edited;
  return issues;
}

void Simulation::takePredictions(std::vector<MpcPrediction>& out) {
  out.insert(out.end(), predictions_.begin(), predictions_.end());
  predictions_.clear();
}

void Simulation::takeLog(std::vector<Sample>& out) {
  out.insert(out.end(), log_.begin(), log_.end());
  log_.clear();
}

void Simulation::record(std::vector<Sample>& into, long& counter, bool metric) const {
  ++counter;
  Sample smp;
  smp.t = ctx_.t;
  smp.s = ctx_.x;
  smp.pos_ref = ctx_.held_out.pos_ref;
  smp.euler_ref = ctx_.held_out.euler_ref;
  smp.omega_cmd = ctx_.held_rotors.omega_radps;
  smp.U = ctx_.held_rotors.applied;
  if (sys_.idealPlant()) {
    smp.omega = smp.omega_cmd;
  } else {
    smp.omega = ctx_.omega;
    // The forces of the simulated vehicle's rotors at their actual speeds.
    const VehicleParams& pv = sys_.plantVehicle();
    if (pv.hasMotorDynamics() || scenario().hasPlantMismatch())
      smp.U = mixSquared(pv, ctx_.omega.cwiseProduct(ctx_.omega));
  }
  if (sys_.wind().active()) smp.wind = sys_.wind().steadyAt(ctx_.t) + ctx_.turbulence.wind_W;
  smp.meas = scenario().sensors.active() ? ctx_.sensors.last() : ctx_.x;
  if (!sink_) {
    into.push_back(smp);
  } else if (metric) {
    sink_->metric(smp);
  } else {
    sink_->logged(smp);
    if (same_grid_) sink_->metric(smp);
  }
}

RunStatus Simulation::advance(long max_ticks) {
  for (long n = 0; ctx_.status == RunStatus::kRunning && (max_ticks < 0 || n < max_ticks); ++n) {
    if (ctx_.t >= scenario().duration_s) {
      // Final instant: log it if it lies on the grid; the inputs shown are the last ones held,
      // the measurement is taken at this instant like at every tick.
      if (scenario().sensors.active()) ctx_.sensors.measure(scenario().sensors, ctx_.x);
      if (rows_logged_ < rows_expected_) record(log_, rows_logged_, false);
      if (!same_grid_ && metric_rows_logged_ < metric_rows_expected_)
        record(metric_log_, metric_rows_logged_, true);
      ctx_.status = RunStatus::kFinished;
      break;
    }
    tick();
  }
  return ctx_.status;
}

void Simulation::applyDueChanges() {
  Scenario next = scenario();
  std::vector<AppliedChange> done;
  if (!pending_.empty()) {
    Scenario edited = next;
    for (const ParamRef& r : pending_)
      copyParam(edited, pending_from_, r);
    pending_.clear();
    if (const Issues issues = edited.validate(false); !issues.empty()) {
      rejection_ = "live edit not applied at t = " + formatDisplay(ctx_.t) +
                   " s: " + issues.front().message();
    } else if (auto diffs = differences(next, edited, true); !diffs.empty()) {
      done.push_back({ctx_.k, ctx_.t, "live edit", std::move(diffs)});
      next = std::move(edited);
    }
  }
  while (next_event_ < events_.size() && event_ticks_[next_event_] <= ctx_.k) {
    const ScenarioEvent& e = events_[next_event_];
    const std::string source = "event at t = " + formatNumber(e.t_s) + " s";
    ++next_event_;
    Scenario changed = next;
    Issues issues;
    detail::applyAssignments(changed, e.set, source, "", true, issues);
    if (issues.empty()) issues = changed.validate(false);
    if (!issues.empty()) {
      // Valid on its own (checked at load), but not on top of a live edit made since.
      rejection_ = source + " not applied: " + issues.front().message();
      continue;
    }
    done.push_back({ctx_.k, ctx_.t, source, differences(next, changed, true)});
    next = std::move(changed);
  }
  bool controllers = false, integrator = false;
  for (const AppliedChange& c : done)
    for (const ParamDiff& d : c.diffs) {
      controllers = controllers || d.ref.spec->update == UpdateClass::kRebuildController;
      integrator = integrator || d.ref.spec->update == UpdateClass::kRebuildIntegrator;
    }
  if (done.empty()) return;
  sys_.update(next, controllers);
  if (integrator) integrator_.configure(next.integrator);
  ref_now_t_ = -1;  // the reference description may have changed
  for (AppliedChange& c : done)
    applied_.push_back(std::move(c));
}

double Simulation::predictiveSampleDone(std::chrono::steady_clock::time_point t0) {
  const double ns =
      std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
  last_mpc_ns_ = ns;
  sample_times_.add(ns);
  if (mpc_ns_.size() < mpc_ns_.capacity()) mpc_ns_.push_back(ns);
  if (keep_predictions_) {
    prediction_.solve_ns = ns;
    if (sink_)
      sink_->predicted(prediction_);
    else
      predictions_.push_back(prediction_);
  }
  return ns;
}

void Simulation::tick() {
  // 1. Changes due at this boundary (a live edit, then the events).
  if (!pending_.empty() || (next_event_ < events_.size() && event_ticks_[next_event_] <= ctx_.k))
    applyDueChanges();
  const Scenario& sc = scenario();
  const ReferenceSample ref = referenceNow();
  // Turbulence: a new sample at its sample instants (t = 0 has the stationary draw of reset()).
  if (ctx_.k > 0 && sys_.wind().turbulent() && ctx_.k % n_turb_ == 0)
    sys_.wind().advance(ctx_.turbulence);
  // What the controllers see: the measurement, or the true state itself.
  const State& y = sc.sensors.active() ? ctx_.sensors.measure(sc.sensors, ctx_.x) : ctx_.x;

  // 2.-3. Controller samples.
  ControlOutput out;
  switch (sc.controller) {
    case ControllerType::kOpenLoop: {
      out.pos_ref.setConstant(kNaN);
      out.euler_ref.setConstant(kNaN);
      // Open loop commands speeds directly; the limits still apply.
      const Vec4 w = sc.open_loop.omega_radps.cwiseMax(sc.vehicle.omega_min_radps)
                         .cwiseMin(sc.vehicle.omega_max_radps);
      ctx_.held_rotors.omega_radps = w;
      ctx_.held_rotors.applied = mixSquared(sc.vehicle, w.cwiseProduct(w));
      ctx_.held_rotors.clamped = w != sc.open_loop.omega_radps;
      out.U_cmd = ctx_.held_rotors.applied;
      break;
    }
    case ControllerType::kPid:
      out = sys_.pid().update(y, ref, ctx_.pid, ctx_.counters);
      ctx_.held_rotors = commandRotors(sc.vehicle, out.U_cmd);  // 4.
      break;
    case ControllerType::kMpc:
      if (ctx_.k % sys_.mpcRatio() == 0) {
        const auto t0 = std::chrono::steady_clock::now();
        sys_.mpc().mpcSample(y, ctx_.t, sc.reference, ctx_.mpc, ctx_.counters,
                             keep_predictions_ ? &prediction_ : nullptr);
        ctx_.mpc.held.solve_time_ns = predictiveSampleDone(t0);
        for (const double qp_ns : ctx_.mpc.qp_ns)
          if (qp_ns >= 0) qp_times_.add(qp_ns);
      }
      out = sys_.mpc().attitudeSample(y, ref, ctx_.mpc);
      ctx_.held_rotors = commandRotors(sc.vehicle, out.U_cmd);  // 4.
      break;
    case ControllerType::kNmpc:
      // 2. The NMPC's first move, held (zero-order hold) until its next sample.
      if (ctx_.k % sys_.mpcRatio() == 0) {
        const auto t0 = std::chrono::steady_clock::now();
        sys_.nmpc().sample(y, ctx_.t, sc.reference, ctx_.nmpc, ctx_.counters,
                           keep_predictions_ ? &prediction_ : nullptr);
        predictiveSampleDone(t0);
        for (int i = 0; i < std::min(ctx_.nmpc.stats.iterations, 8); ++i)
          qp_times_.add(ctx_.nmpc.stats.qp_ns[i]);
      }
      out = sys_.nmpc().hold(ref, ctx_.nmpc);
      ctx_.held_rotors = commandRotors(sc.vehicle, out.U_cmd);  // 4.
      break;
  }
  ctx_.held_out = out;
  if (ctx_.held_rotors.clamped) ++ctx_.rotor_clamps;
  // Rotors that do not lag run at the commanded speeds (within the simulated vehicle's limits).
  if (!sys_.plantVehicle().hasMotorDynamics()) {
    const VehicleParams& pv = sys_.plantVehicle();
    ctx_.omega =
        ctx_.held_rotors.omega_radps.cwiseMax(pv.omega_min_radps).cwiseMin(pv.omega_max_radps);
  }

  // 5. Log.
  if (ctx_.k % n_log_ == 0) record(log_, rows_logged_, false);
  if (!same_grid_ && ctx_.k % n_metric_ == 0) record(metric_log_, metric_rows_logged_, true);

  // 6. Integrate to the next sample under the held input.
  const double t_next = std::min(static_cast<double>(ctx_.k + 1) * sys_.Ts(), sc.duration_s);
  // The reference at t_next (the divergence check's and the next tick's) is evaluated here, ahead
  // of the integration that does not need it: its libm sin/cos then run beside the start of the
  // integrator's dependent chain instead of after its end (the same values; 0.97 of the circle's
  // loop per round).
  evaluateReference(sc.reference, t_next, ref_now_);
  ref_now_t_ = t_next;
  StepStatus st;
  if (sys_.idealPlant()) {
    const QuadrotorOde ode{&sys_.coefficients(),
                           makePlantInput(sc.vehicle, ctx_.held_rotors.omega_radps), &trig_};
    st = integrator_.integrate(ode, ctx_.t, t_next, ctx_.x);
  } else {
    // The extended plant (plant.h): the commanded speeds and the held wind over the interval.
    const WindField& wind = sys_.wind();
    const ExtendedQuadrotorOde ode{&sys_.coefficients(),
                                   &sys_.plantVehicle(),
                                   ctx_.held_rotors.omega_radps,
                                   wind.active()
                                       ? Eigen::Vector3d(wind.constant() + ctx_.turbulence.wind_W)
                                       : Eigen::Vector3d::Zero(),
                                   wind.hasGusts() ? &wind : nullptr,
                                   &trig_};
    PlantState z;
    z << ctx_.x, ctx_.omega;
    st = integrator_.integrate(ode, ctx_.t, t_next, z);
    if (st == StepStatus::kOk) {
      ctx_.x = z.head<12>();
      ctx_.omega = z.tail<4>();
    }
  }
  if (st == StepStatus::kNonFinite) {
    // The state did not advance: the run ends here, at t_k.
    diverge("the state derivative is not finite (NaN or inf) at t = " + formatDisplay(ctx_.t) +
            " s: the description gives the plant no finite motion");
    return;
  }
  if (st == StepStatus::kStepSizeUnderflow) {
    diverge("integrator step size underflow in [" + formatNumber(ctx_.t) + ", " +
            formatNumber(t_next) + "] s");
    return;
  }
  ++ctx_.k;
  ctx_.t = t_next;
  // 7.
  checkDivergence();
}

void Simulation::diverge(std::string why) {
  ctx_.status = RunStatus::kDiverged;
  ctx_.reason = std::move(why);
}

const ReferenceSample& Simulation::referenceNow() {
  if (ref_now_t_ != ctx_.t) {
    evaluateReference(scenario().reference, ctx_.t, ref_now_);
    ref_now_t_ = ctx_.t;
  }
  return ref_now_;
}

void Simulation::checkDivergence() {
  const Scenario& sc = scenario();
  const State& x = ctx_.x;
  if (!isFiniteState(x)) {
    diverge("non-finite state (NaN, inf or |value| >= 1e6) at t = " + formatDisplay(ctx_.t) + " s");
    return;
  }
  if (sc.controller == ControllerType::kOpenLoop) return;
  const double lim = sc.divergence.max_tilt_rad;
  for (int i : {ix::phi, ix::theta}) {
    if (std::abs(x[i]) > lim) {
      diverge(std::string(i == ix::phi ? "|phi|" : "|theta|") + " = " +
              formatDisplay(std::abs(x[i])) + " rad exceeds divergence.max_tilt = " +
              formatDisplay(lim) + " rad at t = " + formatDisplay(ctx_.t) + " s");
      return;
    }
  }
  const ReferenceSample& r = referenceNow();
  const Eigen::Vector3d p(x[ix::x], x[ix::y], x[ix::z]);
  const double max_d = sc.divergence.max_distance_m;
  double dist;
  if (sc.controller == ControllerType::kPid) {
    dist = std::abs(p.z() - r.pos_m.z());
  } else {
    // Well inside the bound, the square root (on the tick's chain, ~1.5 % of the loop) is not
    // needed to know the answer: sqrt is monotonic and correctly rounded, so
    // |e|^2 <= (1 - 1e-14) max^2 gives |e| < max, exactly the decision of the root itself.
    const double sq = (p - r.pos_m).squaredNorm();
    if (sq <= max_d * max_d * (1 - 1e-14)) return;
    dist = std::sqrt(sq);
  }
  if (dist > max_d)
    diverge("distance from the reference " + formatDisplay(dist) +
            " m exceeds divergence.max_distance = " + formatDisplay(sc.divergence.max_distance_m) +
            " m at t = " + formatDisplay(ctx_.t) + " s");
}

}  // namespace quadtrack
