// The live-update contract of every update class (parameters.h): a change at t = 10 s takes
// effect at exactly that tick, the run before it is identical to the unchanged run, and after
// it the run equals one rebuilt by hand at that instant (the state, the controller memories
// and the integrator carried over, the description replaced). Timed events and live edits
// share the path, so both are checked against the same hand-built run. Equality is exact
// (bit for bit): the three runs perform the same floating-point operations.
#include <gtest/gtest.h>

#include <cmath>

#include "quadtrack/output.h"
#include "quadtrack/parameters.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

using namespace quadtrack;

namespace {
constexpr double kSwitch = 10.0;  // s, or half the duration of a shorter preset

bool sameRow(const Sample& a, const Sample& b) {
  return samplesToCsv({a}) == samplesToCsv({b});
}

struct ClassCase {
  const char* name;
  const char* preset;
  std::vector<Assignment> change;
  UpdateClass expected;
};
void PrintTo(const ClassCase& c, std::ostream* os) {
  *os << c.name;
}

class LiveContract : public ::testing::TestWithParam<ClassCase> {};

TEST_P(LiveContract, TakesEffectAtTheTickAndEqualsARunRebuiltByHand) {
  const ClassCase& c = GetParam();
  const Scenario sc = *preset(c.preset);
  const double t_switch = std::min(kSwitch, sc.duration_s / 2);
  const Scenario changed = applyChanges(sc, c.change);
  const auto diffs = differences(sc, changed);
  ASSERT_FALSE(diffs.empty());
  EXPECT_EQ(strongestUpdate(diffs), c.expected);

  // 1. The unchanged run.
  Simulation base(sc);
  base.run();

  // 2. The same change as a timed event at 10 s.
  Scenario with_event = sc;
  with_event.events.push_back({t_switch, c.change});
  Simulation event(with_event);
  event.run();
  ASSERT_EQ(event.appliedChanges().size(), 1u);
  const long tick = std::lround(t_switch / sc.controllerPeriod());
  EXPECT_EQ(event.appliedChanges()[0].tick, tick);

  // 3. The same change as a live edit scheduled at 10 s.
  Simulation live(sc);
  live.advance(tick);
  ASSERT_TRUE(live.scheduleUpdate(changed).empty());
  live.run();
  EXPECT_EQ(live.lastUpdateTick(), tick);

  // 4. Rebuilt by hand: the context and integrator at 10 s, the changed description.
  Simulation upto(sc);
  upto.advance(tick);
  ASSERT_EQ(upto.ticks(), tick);
  PlantIntegrator integrator = upto.integrator();
  integrator.configure(changed.integrator);
  Simulation hand(changed, upto.context(), integrator);
  hand.run();

  ASSERT_EQ(event.log().size(), base.log().size());
  ASSERT_EQ(live.log().size(), base.log().size());
  std::size_t h = 0, differing = 0;
  for (std::size_t i = 0; i < base.log().size(); ++i) {
    const Sample &b = base.log()[i], &e = event.log()[i], &l = live.log()[i];
    ASSERT_TRUE(sameRow(e, l)) << "event and live edit differ at t = " << e.t;
    if (e.t < t_switch - 1e-9) {
      ASSERT_TRUE(sameRow(b, e)) << "changed before the switch at t = " << b.t;
    } else {
      ASSERT_LT(h, hand.log().size());
      ASSERT_TRUE(sameRow(hand.log()[h], e)) << "differs from the hand-built run at t = " << e.t;
      ++h;
      differing += !sameRow(b, e);
    }
  }
  EXPECT_EQ(h, hand.log().size());
  EXPECT_GT(differing, 0u) << "the change had no effect";
  EXPECT_EQ(event.status(), hand.status());
}

INSTANTIATE_TEST_SUITE_P(
    EveryUpdateClass, LiveContract,
    ::testing::Values(
        ClassCase{"reference_radius",
                  "mpc-circle",
                  {{"reference.circle.radius", "0.8"}},
                  UpdateClass::kNextSample},
        ClassCase{"setpoint_target",
                  "pid-altitude",
                  {{"reference.setpoint.position[2]", "3"}},
                  UpdateClass::kNextSample},
        ClassCase{"open_loop_speeds",
                  "openloop-throttle",
                  {{"open_loop.omega[0]", "240"}},
                  UpdateClass::kNextSample},
        ClassCase{
            "payload", "mpc-circle", {{"vehicle.mass", "1.5"}}, UpdateClass::kRebuildController},
        ClassCase{
            "mpc_weight", "mpc-circle", {{"mpc.Q_xy[0]", "400"}}, UpdateClass::kRebuildController},
        ClassCase{"horizons",
                  "mpc-helix",
                  {{"mpc.hp", "10"}, {"mpc.hc", "6"}},
                  UpdateClass::kRebuildController},
        ClassCase{"gain_schedule",
                  "pid-altitude",
                  {{"pid.z.P", "1.2"}, {"pid.z.D", "1.5"}},
                  UpdateClass::kRebuildController},
        ClassCase{"attitude_gain",
                  "mpc-setpoint",
                  {{"attitude.roll.D", "12"}},
                  UpdateClass::kRebuildController},
        ClassCase{"switch_to_rk4",
                  "mpc-circle",
                  {{"integrator.method", "rk4"}, {"integrator.rk4_step", "0.00025"}},
                  UpdateClass::kRebuildIntegrator},
        // A step bound below the 1 ms interval: three steps per interval from then on.
        ClassCase{"max_step",
                  "mpc-circle",
                  {{"integrator.max_step", "0.0004"}},
                  UpdateClass::kRebuildIntegrator}),
    [](const ::testing::TestParamInfo<ClassCase>& p) { return std::string(p.param.name); });

TEST(LiveUpdate, AnIntegratorSwitchMidRunTakesEffect) {
  // A switch to RK4 at 0.25 ms must take four steps per 1 ms interval from then on.
  const Scenario sc = *preset("mpc-circle");
  Scenario with_event = sc;
  with_event.events.push_back(
      {kSwitch, {{"integrator.method", "rk4"}, {"integrator.rk4_step", "0.00025"}}});
  Simulation before(sc), event(with_event);
  before.advance(10000);
  event.run();
  const long rk4_steps = 4 * 30000;
  EXPECT_EQ(event.integratorStats().steps, before.integratorStats().steps + rk4_steps);
}

TEST(LiveUpdate, StructuralChangesWaitForResetAndTheRestGoesAhead) {
  const Scenario sc = *preset("mpc-circle");
  Simulation sim(sc);
  sim.advance(100);
  Scenario edited = sc;
  edited.duration_s = 60;    // needs Reset
  edited.mpc.Q_xy[0] = 400;  // live
  const Issues issues = sim.scheduleUpdate(edited);
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_EQ(issues[0].field, "duration");
  EXPECT_NE(issues[0].message().find("applies at Reset"), std::string::npos);
  sim.advance(1);
  EXPECT_EQ(sim.scenario().mpc.Q_xy[0], 400);
  EXPECT_EQ(sim.scenario().duration_s, sc.duration_s);
}

TEST(LiveUpdate, ALiveEditChangesOnlyTheEditedFields) {
  // An event changes the mass at 1 s; a later live edit of a weight must not undo it.
  Scenario sc = *preset("mpc-circle");
  sc.events.push_back({1.0, {{"vehicle.mass", "1.5"}}});
  Simulation sim(sc);
  sim.advance(2000);
  ASSERT_EQ(sim.scenario().vehicle.mass_kg, 1.5);
  Scenario edited = sc;  // the editor still shows 1.0 kg
  edited.mpc.Q_xy[0] = 400;
  ASSERT_TRUE(sim.scheduleUpdate(edited).empty());
  sim.advance(1);
  EXPECT_EQ(sim.scenario().mpc.Q_xy[0], 400);
  EXPECT_EQ(sim.scenario().vehicle.mass_kg, 1.5);
  EXPECT_EQ(sim.appliedChanges().size(), 2u);
}

TEST(LiveUpdate, AnEditInvalidWithTheRunsValuesIsRefused) {
  // An event lowered hp to 10; the editor (hp 18) now raises hc to 15: valid there, not here.
  Scenario sc = *preset("mpc-circle");
  sc.events.push_back({0.5, {{"mpc.hp", "12"}, {"mpc.hc", "12"}}});
  Simulation sim(sc);
  sim.advance(1000);
  Scenario edited = sc;
  edited.mpc.hc = 15;
  const Issues issues = sim.scheduleUpdate(edited);
  ASSERT_FALSE(issues.empty());
  EXPECT_NE(issues[0].message().find("with the run's current values"), std::string::npos);
  sim.advance(1);
  EXPECT_EQ(sim.scenario().mpc.hc, 12);
}

TEST(Integration, ANonFiniteDerivativeEndsTheRunAsDivergedWithoutAdvancingTime) {
  // A thrust coefficient of 1e-308 asks for rotor speeds whose squares overflow: the plant has
  // no finite motion. The run must say so (diverged at 0 s), not freeze and report finished.
  Scenario sc = *preset("mpc-circle");
  sc.vehicle.thrust_coeff = 1e-308;
  Simulation sim(sc);
  EXPECT_EQ(sim.run(), RunStatus::kDiverged);
  EXPECT_EQ(sim.time(), 0.0);
  EXPECT_NE(sim.reason().find("not finite"), std::string::npos) << sim.reason();
}

TEST(Integration, AnInvalidDescriptionIsRefusedInEveryBuildType) {
  Scenario sc;
  sc.mpc.hc = 40;  // > hp
  EXPECT_THROW(Simulation{sc}, InputError);
}
}  // namespace
