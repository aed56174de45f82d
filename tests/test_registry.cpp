// The parameter registry and what derives from it: JSON round trips, range validation of every
// field, transactions (--set applied as a whole), resolving paths, timed changes (events and
// --at), and the generated table in docs/parameters.md.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "command_line.h"
#include "quadtrack/cli.h"
#include "quadtrack/parameters.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

using namespace quadtrack;

namespace {
std::string issuesText(const InputError& e) {
  return e.what();
}
/// A value inside the valid range of `p`, different from `current` where the range allows.
double otherValidValue(const ParamSpec& p, double current) {
  const double lo = std::isfinite(p.min) ? p.min : -10, hi = std::isfinite(p.max) ? p.max : 10;
  double v = lo + 0.37 * (std::min(hi, lo + 100) - lo);
  if (p.kind == ParamKind::kInteger) v = std::round(v);
  if (v == current) v = p.kind == ParamKind::kInteger ? v + 1 : v * 1.1 + 0.01;
  return v;
}
}  // namespace

TEST(Registry, PathsAreUniqueAndEveryEntryIsComplete) {
  std::set<std::string> paths;
  for (const ParamSpec& p : parameterRegistry()) {
    EXPECT_TRUE(paths.insert(p.path).second) << "duplicate " << p.path;
    EXPECT_FALSE(p.label.empty()) << p.path;
    if (p.numeric()) {
      EXPECT_TRUE(p.get_number && p.set_number) << p.path;
      EXPECT_LT(p.slider_min, p.slider_max) << p.path;
      if (p.log_scale) {
        EXPECT_GT(p.slider_min, 0) << p.path;
      }
      if (p.size > 1 && !p.elements.empty()) {
        EXPECT_EQ(static_cast<int>(p.elements.size()), p.size) << p.path;
      }
    } else {
      EXPECT_TRUE(p.get_text && p.set_text) << p.path;
      EXPECT_FALSE(p.tunable) << p.path << ": only numbers can be tuned";
    }
  }
  // No path is both a field and a section.
  for (const std::string& a : paths)
    for (const std::string& b : paths)
      EXPECT_NE(b.rfind(a + ".", 0), 0u) << a << " is a field and a section (" << b << ")";
}

TEST(Registry, DefaultsAreValidAndEveryDefaultLiesInItsRange) {
  const Scenario s;
  EXPECT_TRUE(s.validate().empty());
  for (const ParamSpec& p : parameterRegistry()) {
    if (!p.numeric()) continue;
    for (int i = 0; i < p.size; ++i) {
      EXPECT_TRUE(p.inRange(p.get_number(s, i))) << p.elementPath(i);
    }
  }
}

TEST(Registry, EveryPresetRoundTripsThroughJsonExactly) {
  for (const std::string& name : presetNames()) {
    const Scenario a = *preset(name);
    const std::string text = scenarioToJson(a);
    const Scenario b = scenarioFromJson(text, name);
    EXPECT_TRUE(differences(a, b, true).empty()) << name;
    EXPECT_EQ(scenarioToJson(b), text) << name << ": writing is stable";
  }
}

TEST(Registry, EveryNumericFieldIsReadWrittenAndResolvedByItsPath) {
  // Set each element to another valid value through --set, read it back from the struct and
  // through a JSON round trip: the accessor, the reader and the writer agree for every field.
  const Scenario base;
  for (const ParamSpec& p : parameterRegistry()) {
    if (!p.numeric()) continue;
    for (int i = 0; i < p.size; ++i) {
      const ParamRef ref = resolveParam(p.elementPath(i));
      ASSERT_EQ(ref.spec, &p);
      const double v = otherValidValue(p, p.get_number(base, i));
      Scenario s = base;
      p.set_number(s, i, v);
      if (!s.validate().empty()) continue;  // a cross-field rule (hc <= hp, multiples) says no
      const Scenario t = applyOverride(base, p.elementPath(i) + "=" + formatNumber(v));
      EXPECT_EQ(paramNumber(t, ref), v) << p.elementPath(i);
      const Scenario u = scenarioFromJson(scenarioToJson(t));
      EXPECT_EQ(paramNumber(u, ref), v) << p.elementPath(i);
      const auto d = differences(base, t);
      ASSERT_EQ(d.size(), 1u) << p.elementPath(i);
      EXPECT_EQ(d[0].ref.path(), p.elementPath(i));
    }
  }
}

TEST(Registry, BadPathsAreRefusedWithTheReason) {
  struct Case {
    const char* key;
    const char* phrase;
  };
  for (const Case& c :
       {Case{"mpc.Q_z[1abc]", "bad index"}, Case{"vehicle.mass[-3]", "bad index"},
        Case{"vehicle.mass[0]", "is not an array"}, Case{"mpc.Q_z[2]", "index out of range"},
        Case{"mpc.Q_z[", "bad index"}, Case{"vehicle", "is a section"},
        Case{"mpc.hpp", "did you mean \"mpc.hp\""}, Case{"pid.z", "is a section"}}) {
    try {
      resolveParam(c.key);
      ADD_FAILURE() << c.key << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(issuesText(e).find(c.phrase), std::string::npos) << c.key << ": " << e.what();
    }
  }
}

TEST(Registry, IntegersStayIntegers) {
  // 18.5 is not a horizon; 1e12 is not in range (and must not overflow an int).
  EXPECT_THROW(applyOverride(Scenario{}, "mpc.hp=18.5"), InputError);
  EXPECT_THROW(applyOverride(Scenario{}, "mpc.hp=1e12"), InputError);
  // A tuner's candidate 22.4 is rounded to 22.
  const Scenario s = withNumbers(Scenario{}, {{resolveParam("mpc.hp"), 22.4}});
  EXPECT_EQ(s.mpc.hp, 22);
}

TEST(Transactions, AllSetsApplyThenValidateInEitherOrder) {
  const Scenario base = *preset("mpc-circle");  // hp = hc = 18
  const Scenario a = applyOverrides(base, {"mpc.hp=10", "mpc.hc=5"});
  const Scenario b = applyOverrides(base, {"mpc.hc=5", "mpc.hp=10"});
  EXPECT_EQ(a.mpc.hp, 10);
  EXPECT_EQ(a.mpc.hc, 5);
  EXPECT_TRUE(differences(a, b).empty());
  // hp/hc 18/18 -> 10/8 as one transaction (Apply best, Load point).
  const Scenario c = withNumbers(base, {{resolveParam("mpc.hp"), 10}, {resolveParam("mpc.hc"), 8}});
  EXPECT_EQ(c.mpc.hp, 10);
  EXPECT_EQ(c.mpc.hc, 8);
}

TEST(Transactions, AnInvalidTransactionChangesNothingAndNamesEveryProblem) {
  const Scenario base = *preset("mpc-circle");
  try {
    applyOverrides(base, {"mpc.hp=10", "vehicle.mass=-1", "mpc.dt=abc"});
    FAIL();
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("mpc.dt"), std::string::npos) << m;
    // The type error is found while applying; range and cross-field rules follow once all
    // values read, so the mass is reported in a second round, never silently dropped.
  }
  try {
    applyOverrides(base, {"mpc.hp=10", "vehicle.mass=-1"});
    FAIL();
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("vehicle.mass: got -1"), std::string::npos) << m;
    EXPECT_NE(m.find("mpc.hc: got 18, must be <= mpc.hp = 10"), std::string::npos) << m;
  }
  EXPECT_EQ(base.mpc.hp, 18);
}

TEST(Transactions, InactiveSectionsAreValidatedToo) {
  // A PID run with a broken MPC section would break when the controller is switched.
  EXPECT_THROW(applyOverride(*preset("pid-combined"), "mpc.dt=-1"), InputError);
}

TEST(Events, AreReadWrittenAndAppliedAtTheirTick) {
  Scenario s = *preset("mpc-circle");
  s.duration_s = 2;
  const std::string text = R"({"name": "payload", "controller": "mpc", "duration": 2,
    "events": [{"t": 1.0, "set": {"vehicle.mass": 1.5, "mpc.Q_xy[0]": 80}},
               {"t": 0.5, "set": {"reference.circle.radius": 0.8}}]})";
  const Scenario e = scenarioFromJson(text);
  ASSERT_EQ(e.events.size(), 2u);
  EXPECT_EQ(e.events[0].set.size(), 2u);
  const Scenario back = scenarioFromJson(scenarioToJson(e));
  EXPECT_TRUE(back.events == e.events);
  Simulation sim(e);
  sim.run();
  ASSERT_EQ(sim.appliedChanges().size(), 2u);
  EXPECT_EQ(sim.appliedChanges()[0].tick, 500);  // in time order, at t / Ts
  EXPECT_EQ(sim.appliedChanges()[1].tick, 1000);
  EXPECT_EQ(sim.appliedChanges()[1].diffs.size(), 2u);
  EXPECT_EQ(sim.scenario().vehicle.mass_kg, 1.5);
  EXPECT_EQ(sim.initialScenario().vehicle.mass_kg, 1.0);
}

TEST(Events, ChangesOfOneInstantKeepTheirWrittenOrder) {
  // One event is a transaction applied in order: a whole array and then one of its elements is
  // not the same as the other way round. A parsed JSON object sorts its keys; the file's order
  // must survive, and a written scenario must read back to the same text (a fuzz finding: two
  // --at at one instant in non-alphabetical order changed on the round trip).
  const auto load = [](const std::string& set) {
    return scenarioFromJson(R"({"controller": "mpc", "duration": 2, "events": [{"t": 1, "set": )" +
                            set + "}]}");
  };
  const Scenario whole_then_one = load(R"({"mpc.Q_z": [1, 2], "mpc.Q_z[0]": 3})");
  const Scenario one_then_whole = load(R"({"mpc.Q_z[0]": 3, "mpc.Q_z": [1, 2]})");
  ASSERT_EQ(whole_then_one.events[0].set.size(), 2u);
  EXPECT_EQ(whole_then_one.events[0].set[0].key, "mpc.Q_z");
  EXPECT_EQ(one_then_whole.events[0].set[0].key, "mpc.Q_z[0]");
  Simulation a(whole_then_one), b(one_then_whole);
  a.run();
  b.run();
  EXPECT_EQ(a.scenario().mpc.Q_z[0], 3);  // the element last
  EXPECT_EQ(b.scenario().mpc.Q_z[0], 1);  // the array last
  for (const Scenario& s : {whole_then_one, one_then_whole}) {
    const std::string once = scenarioToJson(s);
    EXPECT_EQ(scenarioToJson(scenarioFromJson(once)), once);
  }
  Scenario cli = *preset("openloop-throttle");
  addTimedChanges({"1:vehicle.mass=2", "1:mpc.hc=5"}, cli);
  const std::string once = scenarioToJson(cli);
  EXPECT_EQ(scenarioToJson(scenarioFromJson(once)), once);
}

TEST(Events, StructuralOrInvalidEventsAreRefusedAtLoad) {
  auto refused = [](const std::string& events, const std::string& phrase) {
    try {
      scenarioFromJson(R"({"controller": "mpc", "duration": 5, "events": )" + events + "}");
      ADD_FAILURE() << events << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(phrase), std::string::npos) << e.what();
    }
  };
  refused(R"([{"t": 1, "set": {"duration": 9}}])", "needs a Reset");
  refused(R"([{"t": 1, "set": {"controller": "pid"}}])", "needs a Reset");
  refused(R"([{"t": 6, "set": {"vehicle.mass": 2}}])", "events[0].t");
  refused(R"([{"t": 1, "set": {"vehicle.mas": 2}}])", "did you mean \"vehicle.mass\"");
  refused(R"([{"t": 1, "set": {}}])", "events[0].set");
  refused(R"([{"t": 1, "set": {"mpc.hc": 30}}])", "after it, mpc.hc");
  refused(R"([{"set": {"mpc.hc": 3}}])", "events[0].t: missing required field");
  // A chain: hp drops at 2 s, so hc must already have dropped at 1 s.
  EXPECT_NO_THROW(scenarioFromJson(
      R"({"controller": "mpc", "duration": 5, "events": [{"t": 2, "set": {"mpc.hp": 10}},
          {"t": 1, "set": {"mpc.hc": 10}}]})"));
  refused(R"([{"t": 1, "set": {"mpc.hp": 10}}, {"t": 2, "set": {"mpc.hc": 10}}])",
          "mpc.hc: got 18, must be <= mpc.hp = 10");
}

TEST(Events, AtOptionGroupsChangesOfOneInstantIntoOneTransaction) {
  std::ostringstream out, err;
  // hp and hc drop together at 1 s: one after the other would be invalid (hc 18 > hp 10).
  const int code = runHeadless({"--headless", "--scenario", "mpc-circle", "--duration", "2", "--at",
                                "1:mpc.hp=10", "--at", "1:mpc.hc=10", "--summary", "-"},
                               out, err);
  ASSERT_EQ(code, kExitFinished) << err.str();
  EXPECT_NE(out.str().find("\"mpc.hp: 18 -> 10\""), std::string::npos) << out.str();
  EXPECT_NE(out.str().find("\"tick\": 1000"), std::string::npos) << out.str();
  std::ostringstream out2, err2;
  EXPECT_EQ(
      runHeadless({"--headless", "--scenario", "mpc-circle", "--at", "x:mpc.hp=10"}, out2, err2),
      kExitBadInput);
  EXPECT_NE(err2.str().find("T:KEY=VALUE"), std::string::npos) << err2.str();
}

TEST(Docs, TheParameterTableIsGeneratedFromTheRegistry) {
  // docs/parameters.md holds the generated table between two markers; regenerate it with
  // `quadtrack --list-parameters` when a field changes.
  std::ifstream in(QUADTRACK_SOURCE_DIR "/docs/parameters.md");
  ASSERT_TRUE(in) << "docs/parameters.md is missing";
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string doc = ss.str();
  const std::string begin = "<!-- BEGIN GENERATED TABLE -->\n",
                    end = "<!-- END GENERATED TABLE -->";
  const auto a = doc.find(begin), b = doc.find(end);
  ASSERT_NE(a, std::string::npos);
  ASSERT_NE(b, std::string::npos);
  EXPECT_EQ(doc.substr(a + begin.size(), b - a - begin.size()), parameterTableMarkdown())
      << "docs/parameters.md is stale: regenerate it with quadtrack --list-parameters";
  // Every row has the header's eight cells: a '|' inside a cell ("|Ω'|") is escaped, else
  // GitHub splits the cell there and the row no longer lines up with its columns.
  std::istringstream rows(parameterTableMarkdown());
  int n = 0;
  for (std::string row; std::getline(rows, row); ++n) {
    int bars = 0;
    for (std::size_t i = 0; i < row.size(); ++i)
      bars += row[i] == '|' && (i == 0 || row[i - 1] != '\\') ? 1 : 0;
    EXPECT_EQ(bars, 9) << row;
  }
  EXPECT_GT(n, 100);
}

TEST(Registry, RobustnessSweepsMayVaryThePlantAloneAndTheWind) {
  // A sweep's candidates (tunableParams with the plant): the vehicle, its plant.* twins (model
  // mismatch) and the constant wind, never gravity; without the plant only controller fields.
  const Scenario s = *preset("mpc-circle");
  std::vector<std::string> with, without;
  for (const ParamRef& r : tunableParams(s, true))
    with.push_back(r.path());
  for (const ParamRef& r : tunableParams(s, false))
    without.push_back(r.path());
  auto has = [](const std::vector<std::string>& v, const std::string& p) {
    return std::find(v.begin(), v.end(), p) != v.end();
  };
  for (const char* p : {"vehicle.mass", "plant.mass", "plant.Ixx", "plant.drag[1]",
                        "environment.wind.constant[0]", "environment.wind.constant[2]"})
    EXPECT_TRUE(has(with, p)) << p;
  for (const char* p : {"vehicle.gravity", "plant.gravity"})
    EXPECT_FALSE(has(with, p)) << p;
  for (const std::string& p : without)
    EXPECT_TRUE(p.rfind("mpc.", 0) == 0 || p.rfind("attitude.", 0) == 0) << p;
}
