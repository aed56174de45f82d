// The simulation loop allocates nothing on the heap once a run is set up (style guide:
// "no allocation inside a step", cf. Drake's limit-malloc tests).
#include <gtest/gtest.h>

#include <limits>

#include <atomic>
#include <cstdlib>
#include <new>

#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

namespace {
std::atomic<long> g_allocations{0};
}

void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  return operator new(n);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}

using namespace quadtrack;

TEST(NoAlloc, SimulationLoopDoesNotAllocate) {
  for (const char* name : {"mpc-circle", "mpc-setpoint", "pid-combined", "openloop-roll"}) {
    Scenario sc = *preset(name);
    if (sc.controller == ControllerType::kMpc) sc.duration_s = 10;
    Simulation sim(sc);
    sim.advance(1);  // first tick outside the window (lazy one-time set-up is allowed)
    const long before = g_allocations.load();
    const RunStatus st = sim.advance(-1);
    const long during = g_allocations.load() - before;
    EXPECT_EQ(st, RunStatus::kFinished) << name;
    EXPECT_EQ(during, 0) << name << " allocated " << during << " times";
  }
}

TEST(NoAlloc, AsPrintedReferenceModeDoesNotAllocateEither) {
  Scenario sc = *preset("mpc-helix");
  sc.duration_s = 5;
  sc.mpc.reference_mode = MpcReferenceMode::kAsPrinted;
  Simulation sim(sc);
  sim.advance(1);
  const long before = g_allocations.load();
  sim.run();
  EXPECT_EQ(g_allocations.load() - before, 0);
}

TEST(NoAlloc, EveryRealWorldOptionOnDoesNotAllocateEither) {
  // Rotor lag with a rate bound, drag, constant wind, a gust, Dryden turbulence, noise on every
  // group, a delay and a heavier plant (docs/model.md §13).
  Scenario sc = *preset("mpc-circle");
  sc.duration_s = 10;
  sc.vehicle.motor_time_constant_s = 0.03;
  sc.vehicle.rotor_accel_limit_radps2 = 5000;
  sc.vehicle.drag_Nspm = {0.2, 0.2, 0.3};
  sc.environment.wind_constant_mps = {1, 0.5, 0};
  sc.environment.gusts.push_back({3, 2, {0, 1.5, 0}});
  sc.environment.turbulence.model = TurbulenceModel::kDryden;
  sc.sensors.noise_position_m = 0.002;
  sc.sensors.noise_velocity_mps = 0.01;
  sc.sensors.noise_angles_rad = 0.001;
  sc.sensors.noise_rates_radps = 0.005;
  sc.sensors.delay_s = 0.005;
  sc.plant.mass_kg = 1.1;
  // ... and the offset-free, constrained E-SSPC with every bound.
  sc.mpc.disturbance_model = DisturbanceModel::kInputStep;
  sc.mpc.constraints.enabled = true;
  sc.mpc.constraints.move_rate = {2, 0.5};
  sc.mpc.constraints.z_min_m = 0.5;
  sc.vehicle.omega_max_radps = 400;
  Simulation sim(sc);
  sim.advance(1);
  const long before = g_allocations.load();
  EXPECT_EQ(sim.run(), RunStatus::kFinished) << sim.reason();
  EXPECT_EQ(g_allocations.load() - before, 0);
}

TEST(NoAlloc, TheWarmStartedBoxQpDoesNotAllocate) {
  // Tilt and thrust bounds only (the box solver, whose warm start lives in the context): its
  // active sets are sized at the first sample, then reused.
  Scenario sc = *preset("mpc-setpoint");
  sc.mpc.tilt_limit_rad = std::numeric_limits<double>::infinity();
  sc.mpc.constraints.enabled = true;
  sc.vehicle.omega_max_radps = 300;
  Simulation sim(sc);
  sim.advance(1);
  const long before = g_allocations.load();
  EXPECT_EQ(sim.run(), RunStatus::kFinished) << sim.reason();
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(sim.counters().constraint_active_samples, 0);
}
