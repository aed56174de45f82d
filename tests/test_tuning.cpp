// Automatic tuning (PSO) and sweeps: known minima, determinism, cancellation, penalties,
// spec validation and the headless --tune/--sweep commands.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "command_line.h"
#include "quadtrack/tuning.h"
#include "quadtrack/work_pool.h"
#include "scratch_dir.h"

using namespace quadtrack;
namespace fs = std::filesystem;

namespace {
double rosenbrock(const std::vector<double>& x) {
  return 100 * std::pow(x[1] - x[0] * x[0], 2) + std::pow(1 - x[0], 2);
}
std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
fs::path tempDir(const std::string& name) {
  return testing_support::scratchDir("quadtrack_tuning_" + name);
}
}  // namespace

TEST(Pso, FindsTheMinimumOfTheRosenbrockFunction) {
  // Global minimum 0 at (1, 1), in a long curved valley: a standard PSO benchmark.
  PsoSettings s;
  s.swarm = 30;
  s.iterations = 300;
  s.seed = 7;
  s.threads = 1;
  const PsoResult r = particleSwarm(rosenbrock, {-2, -2}, {2, 2}, s);
  EXPECT_LT(r.best_cost, 1e-6);
  EXPECT_NEAR(r.best_x[0], 1.0, 2e-3);
  EXPECT_NEAR(r.best_x[1], 1.0, 4e-3);
  EXPECT_EQ(r.history.size(), 301u);
  for (std::size_t i = 1; i < r.history.size(); ++i)
    EXPECT_LE(r.history[i], r.history[i - 1]);
}

TEST(Pso, SameSeedSameResultWhateverTheThreadCount) {
  auto sphere = [](const std::vector<double>& x) {
    double s = 0;
    for (std::size_t i = 0; i < x.size(); ++i)
      s += (x[i] - 0.3 * i) * (x[i] - 0.3 * i);
    return s;
  };
  PsoSettings s;
  s.swarm = 12;
  s.iterations = 25;
  s.seed = 42;
  s.threads = 1;
  const std::vector<double> lo(4, -5), hi(4, 5);
  const PsoResult a = particleSwarm(sphere, lo, hi, s);
  s.threads = 2;
  const PsoResult b = particleSwarm(sphere, lo, hi, s);
  EXPECT_EQ(a.best_x, b.best_x);
  EXPECT_EQ(a.history, b.history);
  s.seed = 43;
  const PsoResult c = particleSwarm(sphere, lo, hi, s);
  EXPECT_NE(a.best_x, c.best_x);
}

TEST(Tune, APidStepScenarioEndsNoWorseThanItStartsAndIsReproducible) {
  Scenario sc = *preset("pid-altitude");
  sc.duration_s = 5;  // kept short: this test also runs under the sanitizers
  TuneSpec spec;
  spec.params = {{"pid.z.P", 0.05, 20, true, false}, {"pid.z.D", 0.05, 20, true, false}};
  spec.cost.kind = CostKind::kSse;
  spec.cost.axes = {"z"};
  spec.pso.swarm = 6;
  spec.pso.iterations = 3;
  ASSERT_TRUE(spec.validate(sc).empty());
  const TuneResult r = tune(sc, spec);
  EXPECT_FALSE(r.cancelled);
  EXPECT_LE(r.best_cost, r.initial_cost);
  EXPECT_EQ(r.initial_values, (std::vector<double>{0.39, 0.78}));
  // The tuned scenario has the best values and reproduces the best cost.
  EXPECT_EQ(r.best.pid.z.P, r.best_values[0]);
  EXPECT_EQ(evaluateCost(r.best, spec.cost).cost, r.best_cost);
  const TuneResult again = tune(sc, spec);
  EXPECT_EQ(again.best_values, r.best_values);
  EXPECT_EQ(again.history, r.history);
}

TEST(Tune, CancelStopsWithinASecond) {
  const Scenario sc = *preset("mpc-circle");
  TuneSpec spec;
  spec.params = {{"mpc.Q_xy[0]", 1, 1000, true, false}, {"mpc.R_xy[0]", 0.1, 100, true, false}};
  spec.cost.kind = CostKind::kRmse;
  spec.pso.swarm = 30;
  spec.pso.iterations = 40;
  std::atomic<bool> cancel{false};
  TuneResult r;
  std::thread worker([&] { r = tune(sc, spec, {}, &cancel); });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto t0 = std::chrono::steady_clock::now();
  cancel = true;
  worker.join();
  const double waited =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(waited, 1.0);
  EXPECT_TRUE(r.cancelled);
  EXPECT_LT(r.evaluations, 1201);
}

TEST(Tune, InvalidAndDivergingCandidatesArePenalisedAndTheRunGoesOn) {
  // hc above hp = 18 is invalid: those candidates cost the penalty, the others are real runs.
  Scenario sc = *preset("mpc-circle");
  sc.duration_s = 4;
  TuneSpec spec;
  spec.params = {{"mpc.hc", 1, 40, false, true}};
  spec.cost.kind = CostKind::kRmse;
  spec.pso.swarm = 6;
  spec.pso.iterations = 3;
  ASSERT_TRUE(spec.validate(sc).empty());
  const TuneResult r = tune(sc, spec);
  EXPECT_GT(r.penalised, 0);
  EXPECT_LT(r.best_cost, spec.cost.divergence_penalty);
  EXPECT_LE(r.best_values[0], 18);
  // Every candidate diverges (the reference is 1.1 m away and the limit is 1 cm): all penalised.
  TuneSpec all = spec;
  all.params = {{"divergence.max_distance", 0.001, 0.01, true, false}};
  Scenario tight = sc;
  tight.divergence.max_distance_m = 0.005;  // the start diverges too
  const TuneResult d = tune(tight, all);
  EXPECT_EQ(d.penalised, d.evaluations);
  EXPECT_EQ(d.best_cost, spec.cost.divergence_penalty);
  EXPECT_FALSE(d.cancelled);
}

TEST(TuneSpecJson, BadSpecsNameTheirFields) {
  const Scenario sc = *preset("mpc-circle");
  auto issuesOf = [&](const std::string& text) {
    try {
      return tuneSpecFromJson(text).validate(sc);
    } catch (const InputError& e) {
      return e.issues();
    }
  };
  auto has = [](const Issues& is, const std::string& field, const std::string& phrase) {
    for (const Issue& i : is)
      if (i.field == field && i.message().find(phrase) != std::string::npos) return true;
    return false;
  };
  Issues is = issuesOf(R"({"parameters": []})");
  EXPECT_TRUE(has(is, "parameters", "at least one")) << is.front().message();
  is = issuesOf(R"({"parameters": [{"path": "mpc.R_z", "lower": 5, "upper": 1}]})");
  EXPECT_TRUE(has(is, "parameters[0].lower", "below upper"));
  is = issuesOf(R"({"parameters": [{"path": "mpc.R_z", "lower": 0, "upper": 1, "log": true}]})");
  EXPECT_TRUE(has(is, "parameters[0].lower", "log scale"));
  is = issuesOf(R"({"parameters": [{"path": "mpc.Rz", "lower": 0.1, "upper": 1}]})");
  EXPECT_TRUE(has(is, "parameters[0].path", "did you mean \"mpc.R_z\""));
  is = issuesOf(R"({"parameters": [{"path": "mpc.reference_mode", "lower": 0, "upper": 1}]})");
  EXPECT_TRUE(has(is, "parameters[0].path", "not a numeric scenario field"));
  is = issuesOf(R"({"parameters": [{"path": "mpc.tilt_limit", "lower": 0.1, "upper": 1}]})");
  EXPECT_TRUE(is.empty()) << "a field that may be \"none\" is numeric";
  is = issuesOf(R"({"parameters": [{"path": "mpc.R_z", "lower": 0.1, "upper": 1}], "psoo": {}})");
  EXPECT_TRUE(has(is, "psoo", "did you mean \"pso\""));
  is = issuesOf(
      R"({"parameters": [{"path": "mpc.R_z", "lower": 0.1, "upper": 1}], "pso": {"swarm": 1}})");
  EXPECT_TRUE(has(is, "pso.swarm", "[2, 10000]"));
  is = issuesOf(
      R"({"parameters": [{"path": "mpc.R_z", "lower": 0.1, "upper": 1}], "cost": {"kind": "sser"}})");
  EXPECT_TRUE(has(is, "cost.kind", "did you mean \"sse\""));
}

TEST(Sweep, OneAndTwoParameterGridsAndTheRunCap) {
  Scenario sc = *preset("mpc-circle");
  sc.duration_s = 4;
  const SweepSpec one = sweepSpecFromJson(
      R"({"parameters": [{"path": "mpc.dt", "values": [0.05, 0.1]}], "cost": {"kind": "rmse"}})");
  const auto p1 = sweep(sc, one);
  ASSERT_EQ(p1.size(), 2u);
  for (const auto& p : p1)
    EXPECT_FALSE(p.cost.diverged);
  // Each cell equals a direct evaluation of the same scenario.
  Scenario direct = sc;
  direct.mpc.dt_s = 0.05;
  EXPECT_EQ(p1[0].cost.cost, evaluateCost(direct, one.cost).cost);
  const SweepSpec two = sweepSpecFromJson(R"({"parameters": [
      {"path": "mpc.hp", "values": [6, 18]},
      {"path": "mpc.R_xy[0]", "from": 1, "to": 25, "steps": 3, "log": true}]})");
  const auto p2 = sweep(sc, two);
  ASSERT_EQ(p2.size(), 6u);
  EXPECT_DOUBLE_EQ(p2[1].values[1], 5.0);  // log grid 1, 5, 25
  const std::string csv = sweepToCsv(two, p2);
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "mpc.hp,mpc.R_xy[0],cost,status,reason");
  try {
    sweepSpecFromJson(R"({"parameters": [{"path": "mpc.hp", "from": 1, "to": 100, "steps": 100},
                                          {"path": "mpc.hc", "from": 1, "to": 100, "steps": 100}]})");
    FAIL() << "10000 runs accepted without confirmation";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("confirm_large"), std::string::npos);
  }
}

TEST(TuneCli, WritesTheTunedScenarioAtomicallyAndReportsProgress) {
  const fs::path d = tempDir("cli");
  std::ofstream(d / "spec.json")
      << R"({"parameters": [{"path": "pid.z.P", "lower": 0.1, "upper": 5, "log": true}],
      "cost": {"kind": "sse", "axes": ["z"]}, "pso": {"swarm": 4, "iterations": 2, "seed": 3}})";
  std::ostringstream out, err;
  const int code = runHeadless({"--tune", (d / "spec.json").string(), "--scenario", "pid-altitude",
                                "--set", "duration=5", "--out", (d / "best.json").string()},
                               out, err);
  ASSERT_EQ(code, 0) << err.str();
  EXPECT_NE(err.str().find("tuning ["), std::string::npos);
  // The size of the request comes first: 4 particles x 3 evaluations (start + 2 iterations).
  EXPECT_EQ(
      err.str().rfind("quadtrack: tuning: 1 parameters, swarm 4 x 3 iterations = 12 runs of 5 s "
                      "of flight\n",
                      0),
      0u)
      << err.str();
  EXPECT_NE(out.str().find("\"best_cost\""), std::string::npos);
  const Scenario best = loadScenario((d / "best.json").string());
  EXPECT_EQ(best.duration_s, 5);
  EXPECT_NE(best.description.find("tuned by PSO"), std::string::npos);

  std::ofstream(d / "bad.json")
      << R"({"parameters": [{"path": "pid.z.P", "lower": 3, "upper": 1}]})";
  std::ostringstream out2, err2;
  EXPECT_EQ(runHeadless({"--tune", (d / "bad.json").string(), "--scenario", "pid-altitude", "--out",
                         (d / "x.json").string()},
                        out2, err2),
            kExitBadInput);
  EXPECT_NE(err2.str().find("parameters[0].lower"), std::string::npos) << err2.str();
  EXPECT_FALSE(fs::exists(d / "x.json"));
}

TEST(SweepCli, WritesOneRowPerRun) {
  const fs::path d = tempDir("sweep");
  std::ofstream(d / "sweep.json")
      << R"({"parameters": [{"path": "mpc.R_xy[0]", "values": [2, 5, 10]}]})";
  std::ostringstream out, err;
  ASSERT_EQ(runHeadless({"--sweep", (d / "sweep.json").string(), "--scenario", "mpc-circle",
                         "--set", "duration=3", "--csv", (d / "out.csv").string()},
                        out, err),
            0)
      << err.str();
  const std::string csv = slurp(d / "out.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 4);
  // The size of the request is stated before the work.
  EXPECT_NE(err.str().find("sweep: 3 runs of 3 s of flight, one row each to"), std::string::npos)
      << err.str();
}

TEST(Sweep, SpecProblemsAreReportedOnceEach) {
  auto issues = [](const std::string& text) {
    try {
      sweepSpecFromJson(text);
      return Issues{};
    } catch (const InputError& e) {
      return e.issues();
    }
  };
  // A step count that is not an integer is one problem, not two.
  Issues i = issues(R"({"parameters": [{"path": "mpc.hp", "from": 1, "to": 5, "steps": 1e12}]})");
  ASSERT_EQ(i.size(), 1u);
  EXPECT_EQ(i[0].field, "parameters[0].steps");
  i = issues(R"({"parameters": [{"path": "mpc.hp", "values": [10, 12]}], "threads": -3})");
  ASSERT_EQ(i.size(), 1u);
  EXPECT_EQ(i[0].field, "threads");
}

TEST(Sweep, StreamedRowsArriveInGridOrderAndEqualTheStoredSweep) {
  // Eight runs of different lengths on three threads finish out of order; the rows must still
  // come in grid order, each exactly once, equal to what sweep() stores.
  Scenario sc = *preset("mpc-circle");
  sc.duration_s = 2;
  SweepSpec spec = sweepSpecFromJson(R"({"parameters": [
      {"path": "duration", "values": [2, 0.2, 1.5, 0.1]},
      {"path": "mpc.R_xy[0]", "values": [2, 10]}], "threads": 3})");
  std::vector<long> order;
  std::string csv = sweepCsvHeader(spec);
  long last_done = 0;
  sweepStream(
      sc, spec,
      [&](long i, const SweepPoint& p) {
        order.push_back(i);
        appendSweepRow(csv, p);
      },
      [&](long done, long total) {
        EXPECT_EQ(total, 8);
        EXPECT_EQ(done, last_done + 1);  // one call per finished run, in order of completion
        last_done = done;
      });
  ASSERT_EQ(order.size(), 8u);
  for (long i = 0; i < 8; ++i)
    EXPECT_EQ(order[static_cast<std::size_t>(i)], i);
  spec.threads = 1;
  EXPECT_EQ(csv, sweepToCsv(spec, sweep(sc, spec)));
}

TEST(Sweep, AGridBeyondTheHardLimitIsRefusedEvenWhenConfirmed) {
  // Two explicit value lists of 10 001 entries: 1.0002e8 runs > kHardMaxSweepRuns (1e8).
  std::string values = "[";
  for (int i = 0; i < 10001; ++i)
    values += (i ? "," : "") + std::to_string(i + 1);
  values += "]";
  try {
    sweepSpecFromJson(
        R"({"confirm_large": true, "parameters": [{"path": "mpc.R_xy[0]", "values": )" + values +
        R"(}, {"path": "mpc.R_xy[1]", "values": )" + values + "}]}");
    FAIL() << "a sweep of 1.0002e8 runs was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("100020001 runs"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("limit of 100000000"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------------------------------------
// The persistent work pool (quadtrack/work_pool.h) the studies share.

TEST(WorkPool, RunsEveryJobOnceOnThePoolsThreadsAndReturnsWhenAllAreDone) {
  WorkPool pool(3);
  ASSERT_EQ(pool.threads(), 3);
  for (int round = 0; round < 50; ++round) {  // the same threads, batch after batch
    const int n = 1 + round * 7;
    std::vector<std::atomic<int>> ran(n);
    std::vector<int> by(n, -1);
    pool.run(n, [&](int i, int worker) {
      ran[i]++;
      by[i] = worker;
    });
    for (int i = 0; i < n; ++i) {
      ASSERT_EQ(ran[i].load(), 1) << "job " << i << " of " << n;
      ASSERT_GE(by[i], 0);
      ASSERT_LT(by[i], 3);
    }
  }
  // At most max_threads participants; 1 runs everything on the caller, in order.
  std::vector<int> order;
  pool.run(
      5,
      [&](int i, int worker) {
        EXPECT_EQ(worker, 0);
        order.push_back(i);
      },
      1);
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3, 4}));
  std::set<int> workers;
  std::mutex m;
  pool.run(
      200,
      [&](int, int worker) {
        const std::lock_guard lock(m);
        workers.insert(worker);
      },
      2);
  EXPECT_LE(workers.size(), 2u);
  EXPECT_TRUE(workers.count(2) == 0) << "worker 2 was not asked to take part";
  pool.run(0, [](int, int) { FAIL() << "no job in an empty batch"; });
}

TEST(WorkPool, ConcurrentCallersTakeTurnsAndNestedBatchesRunInPlace) {
  WorkPool pool(2);
  std::atomic<long> sum{0};
  std::vector<std::thread> callers;
  for (int c = 0; c < 4; ++c)
    callers.emplace_back([&] {
      for (int k = 0; k < 20; ++k)
        pool.run(10, [&](int i, int) { sum += i; });
    });
  for (auto& t : callers)
    t.join();
  EXPECT_EQ(sum.load(), 4L * 20 * 45);
  // A job that starts a batch (e.g. a study inside a study) does not wait for itself.
  std::atomic<int> inner{0};
  pool.run(4, [&](int, int) { pool.run(3, [&](int, int) { inner++; }); });
  EXPECT_EQ(inner.load(), 12);
}

TEST(WorkPool, TuningGivesTheSameResultOnOneAndOnTwoThreads) {
  Scenario sc = *preset("pid-altitude");
  sc.duration_s = 4;
  TuneSpec spec;
  spec.params = {{"pid.z.P", 0.05, 5, true, false}, {"pid.z.D", 0.1, 10, true, false}};
  spec.pso.swarm = 8;
  spec.pso.iterations = 4;
  spec.pso.threads = 1;
  const TuneResult one = tune(sc, spec);
  spec.pso.threads = 2;
  const TuneResult two = tune(sc, spec);
  EXPECT_EQ(one.best_values, two.best_values);
  EXPECT_EQ(one.best_cost, two.best_cost);
  EXPECT_EQ(one.history, two.history);
  EXPECT_EQ(one.evaluations, two.evaluations);
}
