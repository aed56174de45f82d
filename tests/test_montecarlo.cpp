// Monte Carlo studies (montecarlo.h, docs/model.md §16): the statistics against their textbook
// values, the draws against their distributions, determinism across threads and shards, the
// merge byte for byte, and bad specs named field by field.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli_helpers.h"
#include "quadtrack/montecarlo.h"
#include "quadtrack/scenario.h"
#include "quadtrack/validation.h"
#include "scratch_dir.h"

using namespace quadtrack;

namespace {
MonteCarloSpec specOf(const std::string& text, const std::string& scenario = "mpc-setpoint") {
  return monteCarloSpecFromJson(text, *preset(scenario));
}
std::string studyCsv(const Scenario& sc, const MonteCarloSpec& spec, int k = 1, int n = 1) {
  std::string out = monteCarloCsvHeader(spec);
  monteCarloStream(sc, spec, k, n, [&](const MonteCarloRun& r) { appendMonteCarloRow(out, r); });
  return out;
}
std::string issuesOf(const std::string& text) {
  try {
    specOf(text);
  } catch (const InputError& e) {
    std::string all;
    for (const Issue& i : e.issues())
      all += i.message() + "\n";
    return all;
  }
  return {};
}
}  // namespace

// Wilson score interval at 95 %: 5/10 -> [0.2366, 0.7634], 0/10 -> [0, 0.2775], 1/100 ->
// [0.0018, 0.0545] (Newcombe 1998, Table I; Agresti & Coull 1998).
TEST(MonteCarloStats, WilsonIntervalMatchesTheTables) {
  auto [a, b] = wilson95(5, 10);
  EXPECT_NEAR(a, 0.2366, 5e-5);
  EXPECT_NEAR(b, 0.7634, 5e-5);
  std::tie(a, b) = wilson95(0, 10);
  EXPECT_EQ(a, 0.0);
  EXPECT_NEAR(b, 0.2775, 5e-5);
  std::tie(a, b) = wilson95(1, 100);
  EXPECT_NEAR(a, 0.0018, 5e-5);
  EXPECT_NEAR(b, 0.0545, 5e-5);
}

// Percentiles interpolate between order statistics (numpy's default): of 1..101 the 5th, 50th
// and 95th are 6, 51 and 96; of {1, 2} the median is 1.5. Diverged runs' metrics are left out.
TEST(MonteCarloStats, PercentilesOfFinishedRuns) {
  MonteCarloSpec spec;
  spec.parameters.push_back({"vehicle.mass"});
  std::vector<MonteCarloRun> runs;
  for (int i = 1; i <= 101; ++i) {
    MonteCarloRun r;
    r.index = i - 1;
    r.values = {static_cast<double>(i)};
    r.status = "finished";
    r.metrics.assign(monteCarloMetricNames().size(), std::nan(""));
    r.metrics[1] = i;  // rmse_pos
    runs.push_back(r);
  }
  runs[0].status = "diverged";  // its rmse (1) no longer counts, its mass does
  const MonteCarloSummary s = summarizeMonteCarlo(spec, runs);
  EXPECT_EQ(s.diverged, 1);
  EXPECT_EQ(s.finished, 100);
  ASSERT_EQ(s.parameters.size(), 1u);
  EXPECT_DOUBLE_EQ(s.parameters[0].second.p5, 6);
  EXPECT_DOUBLE_EQ(s.parameters[0].second.p50, 51);
  EXPECT_DOUBLE_EQ(s.parameters[0].second.p95, 96);
  ASSERT_EQ(s.metrics.size(), 1u);  // only rmse_pos has values
  EXPECT_EQ(s.metrics[0].first, "rmse_pos");
  EXPECT_EQ(s.metrics[0].second.n, 100);
  EXPECT_DOUBLE_EQ(s.metrics[0].second.p50, 51.5);  // of 2..101
  EXPECT_NEAR(s.divergence_rate, 1.0 / 101, 1e-15);
}

// The draws follow their distributions: 5 000 runs' values (drawn, not flown) have the mean and
// spread of U(0.8, 1.2) (sd 0.1155), N(0, 0.1) and the relative +-20 % box of Ixx, the means
// within 4 standard errors, the spreads within 4 % (the sd of an sd estimate is ~1 %);
// integer fields are rounded.
TEST(MonteCarloDraws, ValuesFollowTheirDistributions) {
  const Scenario base = *preset("mpc-setpoint");
  const MonteCarloSpec spec = specOf(R"({"runs": 5000, "seed": 7, "parameters": [
      {"path": "vehicle.mass", "distribution": "uniform", "low": 0.8, "high": 1.2},
      {"path": "initial_state.euler[2]", "distribution": "normal", "mean": 0, "std": 0.1},
      {"path": "vehicle.Ixx", "distribution": "relative", "percent": 20},
      {"path": "mpc.hp", "distribution": "uniform", "low": 18, "high": 24}]})");
  const int n = 5000;
  double sum[3] = {0, 0, 0}, sq[3] = {0, 0, 0}, lo = 1, hi = 0;
  for (int i = 0; i < n; ++i) {
    Scenario sc;
    const MonteCarloRun r = drawRun(base, spec, i, sc);
    for (int k = 0; k < 3; ++k) {
      sum[k] += r.values[k];
      sq[k] += r.values[k] * r.values[k];
    }
    lo = std::min(lo, r.values[2] / base.vehicle.Ixx_kgm2);
    hi = std::max(hi, r.values[2] / base.vehicle.Ixx_kgm2);
    ASSERT_EQ(r.values[3], std::round(r.values[3]));
    ASSERT_EQ(sc.mpc.hp, static_cast<int>(r.values[3]));
    ASSERT_EQ(sc.vehicle.mass_kg, r.values[0]);
    ASSERT_GE(r.noise_seed, 0);
  }
  auto mean = [&](int k) { return sum[k] / n; };
  auto sd = [&](int k) { return std::sqrt(sq[k] / n - mean(k) * mean(k)); };
  EXPECT_NEAR(mean(0), 1.0, 4 * 0.1155 / std::sqrt(n));
  EXPECT_NEAR(sd(0), 0.4 / std::sqrt(12.0), 0.04 * 0.4 / std::sqrt(12.0));
  EXPECT_NEAR(mean(1), 0.0, 4 * 0.1 / std::sqrt(n));
  EXPECT_NEAR(sd(1), 0.1, 0.004);
  EXPECT_GE(lo, 0.8);
  EXPECT_LE(hi, 1.2);
  EXPECT_LT(lo, 0.802);  // P(no draw below) = 0.995^5000 ~ 1e-11
  EXPECT_GT(hi, 1.198);
}

// Same study, same file: on 1 or 2 threads, and as three shards merged (in any order) byte for
// byte; run i is the same run in every split.
TEST(MonteCarloStudy, DeterministicAcrossThreadsAndShards) {
  Scenario base = *preset("mpc-setpoint");
  base.duration_s = 2;
  MonteCarloSpec spec = specOf(R"({"runs": 10, "seed": 3, "parameters": [
      {"path": "vehicle.mass", "distribution": "uniform", "low": 0.9, "high": 1.1},
      {"path": "sensors.noise.position", "distribution": "uniform", "low": 0, "high": 0.01}]})");
  spec.threads = 1;
  const std::string one = studyCsv(base, spec);
  spec.threads = 2;
  EXPECT_EQ(studyCsv(base, spec), one);
  std::vector<std::pair<std::string, std::string>> shards;
  for (int k : {2, 3, 1})
    shards.emplace_back("shard" + std::to_string(k), studyCsv(base, spec, k, 3));
  MonteCarloSummary summary;
  EXPECT_EQ(mergeMonteCarloCsv(shards, summary), one);
  EXPECT_EQ(summary.runs, 10);
  EXPECT_EQ(summary.finished, 10);
  // A shard left out, a shard given twice, a shard of another study: refused by name.
  shards.pop_back();
  EXPECT_THROW(mergeMonteCarloCsv(shards, summary), InputError);
  shards.push_back(shards.front());
  EXPECT_THROW(mergeMonteCarloCsv(shards, summary), InputError);
  spec.seed = 4;
  std::vector<std::pair<std::string, std::string>> mixed = {{"a", studyCsv(base, spec, 1, 2)},
                                                            {"b", one}};
  EXPECT_THROW(mergeMonteCarloCsv(mixed, summary), InputError);  // run 0 twice
}

// The finding the issue names: an initial yaw of 0.2-0.3 rad makes the helix diverge (the
// Simulink-form PD starts its filter at 0; the yaw loop's derivative kick saturates every
// rotor), and the yaw loop with derivative_on = measurement survives it. The study sees it as
// a divergence rate.
TEST(MonteCarloStudy, InitialYawDivergesTheHelixUnlessTheDerivativeIsOnTheMeasurement) {
  Scenario base = *preset("mpc-helix");
  base.duration_s = 10;  // yaw 0.2 diverges at 7.1 s, 0.3 at 4.5 s (the full 40 s: the same)
  const MonteCarloSpec spec = monteCarloSpecFromJson(
      R"({"runs": 8, "seed": 1, "parameters": [
        {"path": "initial_state.euler[2]", "distribution": "uniform", "low": 0.2, "high": 0.3}]})",
      base);
  std::vector<MonteCarloRun> runs;
  monteCarloStream(base, spec, 1, 1, [&](const MonteCarloRun& r) { runs.push_back(r); });
  const MonteCarloSummary bad = summarizeMonteCarlo(spec, runs);
  EXPECT_GT(bad.diverged, 0);
  base.attitude.yaw.derivative_on = DerivativeOn::kMeasurement;
  runs.clear();
  monteCarloStream(base, spec, 1, 1, [&](const MonteCarloRun& r) { runs.push_back(r); });
  const MonteCarloSummary good = summarizeMonteCarlo(spec, runs);
  EXPECT_EQ(good.diverged, 0);
  EXPECT_EQ(good.finished, 8);
}

// A draw the scenario cannot take (a negative mass) is an "invalid" run naming the field, not a
// failure of the study.
TEST(MonteCarloStudy, InvalidDrawsAreRunsWithAReason) {
  Scenario base = *preset("mpc-setpoint");
  base.duration_s = 1;
  const MonteCarloSpec spec = monteCarloSpecFromJson(
      R"({"runs": 30, "parameters": [
        {"path": "vehicle.mass", "distribution": "normal", "mean": 0.2, "std": 0.5}]})",
      base);
  std::vector<MonteCarloRun> runs;
  monteCarloStream(base, spec, 1, 1, [&](const MonteCarloRun& r) { runs.push_back(r); });
  long invalid = 0;
  for (const MonteCarloRun& r : runs)
    if (r.status == "invalid") {
      ++invalid;
      EXPECT_NE(r.reason.find("vehicle.mass"), std::string::npos) << r.reason;
      EXPECT_LE(r.values[0], 0.0);
    }
  EXPECT_GT(invalid, 0);
  EXPECT_EQ(summarizeMonteCarlo(spec, runs).invalid, invalid);
}

TEST(MonteCarloSpecJson, BadSpecsAreNamedFieldByField) {
  EXPECT_NE(issuesOf(R"({"parameters": []})").find("runs: missing"), std::string::npos);
  EXPECT_NE(issuesOf(R"({"runs": 0, "parameters": [{"path": "vehicle.mass",
      "distribution": "uniform", "low": 1, "high": 2}]})")
                .find("runs: got 0"),
            std::string::npos);
  const std::string m = issuesOf(R"({"runs": 5, "parameters": [
      {"path": "vehicle.mas", "distribution": "uniform", "low": 1, "high": 2},
      {"path": "vehicle.Ixx", "distribution": "gaussian", "mean": 1},
      {"path": "vehicle.Iyy", "distribution": "normal", "mean": 1},
      {"path": "vehicle.Izz", "distribution": "uniform", "low": 2, "high": 1},
      {"path": "vehicle.arm_length", "distribution": "relative", "percent": 150}]})");
  EXPECT_NE(m.find("parameters[0].path"), std::string::npos) << m;
  EXPECT_NE(m.find("vehicle.mass"), std::string::npos) << m;  // did you mean
  EXPECT_NE(m.find("parameters[1].distribution"), std::string::npos) << m;
  EXPECT_NE(m.find("parameters[2].std: missing"), std::string::npos) << m;
  EXPECT_NE(issuesOf(R"({"runs": 5, "parameters": [
      {"path": "vehicle.Izz", "distribution": "uniform", "low": 2, "high": 1}]})")
                .find("parameters[0].low"),
            std::string::npos);
  EXPECT_NE(issuesOf(R"({"runs": 5, "parameters": [
      {"path": "vehicle.mass", "distribution": "relative", "percent": 150}]})")
                .find("(0, 100]"),
            std::string::npos);
  EXPECT_NE(issuesOf(R"({"runs": 5, "parameters": [
      {"path": "vehicle.mass", "distribution": "relative", "percent": 5},
      {"path": "vehicle.mass", "distribution": "relative", "percent": 5}]})")
                .find("already parameters[0]"),
            std::string::npos);
  EXPECT_NE(issuesOf(R"({"runs": 200000, "parameters": [
      {"path": "vehicle.mass", "distribution": "relative", "percent": 5}]})")
                .find("confirm_large"),
            std::string::npos);
}

TEST(MonteCarloCommand, WritesRowsAndSummaryAndRefusesBadUse) {
  using testing_support::cli;
  const std::string dir = testing_support::scratchDir("qt-mc").string() + "/";
  const std::string spec = dir + "qt-mc-spec.json", csv = dir + "qt-mc-runs.csv",
                    sum = dir + "qt-mc-summary.json";
  std::ofstream(spec) << R"({"runs": 6, "seed": 2, "parameters": [
      {"path": "vehicle.mass", "distribution": "relative", "percent": 10}]})";
  auto r = cli({"--montecarlo", spec, "--scenario", "mpc-setpoint", "--duration", "3", "--csv", csv,
                "--summary", sum});
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream f(csv);
  std::string line;
  long rows = -1;
  while (std::getline(f, line))
    ++rows;
  EXPECT_EQ(rows, 6);
  std::ifstream js(sum);
  std::stringstream ss;
  ss << js.rdbuf();
  const auto j = nlohmann::json::parse(ss.str());
  EXPECT_EQ(j["runs"], 6);
  EXPECT_EQ(j["status_counts"]["finished"], 6);
  EXPECT_TRUE(j["metrics"]["rmse_pos"]["p50"].is_number());
  EXPECT_EQ(j["divergence_rate_wilson95"].size(), 2u);
  // Shards merged by the command line equal the whole study's file.
  for (int k = 1; k <= 2; ++k)
    ASSERT_EQ(cli({"--montecarlo", spec, "--scenario", "mpc-setpoint", "--duration", "3", "--csv",
                   dir + "qt-mc-part" + std::to_string(k) + ".csv", "--shard",
                   std::to_string(k) + "/2", "--summary", dir + "qt-mc-part.json"})
                  .code,
              0);
  r = cli({"--merge", dir + "qt-mc-merged.csv", dir + "qt-mc-part2.csv", dir + "qt-mc-part1.csv",
           "--summary", dir + "qt-mc-merged.json"});
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream a(csv), b(dir + "qt-mc-merged.csv");
  std::stringstream sa, sb;
  sa << a.rdbuf();
  sb << b.rdbuf();
  EXPECT_EQ(sa.str(), sb.str());
  // Bad use.
  r = cli({"--montecarlo", spec, "--scenario", "mpc-setpoint"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--csv"), std::string::npos) << r.err;
  r = cli({"--montecarlo", spec, "--scenario", "mpc-setpoint", "--csv", csv, "--shard", "0/2"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--shard"), std::string::npos) << r.err;
  r = cli({"--headless", "--scenario", "mpc-setpoint", "--shard", "1/2"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--montecarlo"), std::string::npos) << r.err;
  r = cli({"--merge", dir + "qt-mc-merged.csv", dir + "qt-mc-merged.csv"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("also a shard"), std::string::npos) << r.err;
}

// A sweep splits the same way: each shard's rows carry their grid index, and the merge is the
// whole sweep's file (without that column) byte for byte.
TEST(SweepShards, MergeToTheWholeSweep) {
  using testing_support::cli;
  const std::string dir = testing_support::scratchDir("qt-sweep").string() + "/";
  const std::string spec = dir + "qt-sweep-spec.json";
  std::ofstream(spec) << R"({"parameters": [{"path": "mpc.R_xy[0]", "values": [1, 5, 20]},
                                             {"path": "mpc.hp", "values": [18, 20]}]})";
  const std::vector<std::string> base = {"--sweep",      spec,         "--scenario",
                                         "mpc-setpoint", "--duration", "2"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = base;
    a.insert(a.end(), extra.begin(), extra.end());
    return cli(a);
  };
  ASSERT_EQ(with({"--csv", dir + "qt-sweep-whole.csv"}).code, 0);
  ASSERT_EQ(with({"--csv", dir + "qt-sweep-1.csv", "--shard", "1/2"}).code, 0);
  ASSERT_EQ(with({"--csv", dir + "qt-sweep-2.csv", "--shard", "2/2"}).code, 0);
  auto read = [](const std::string& p) {
    std::ifstream f(p);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  };
  const std::string shard2 = read(dir + "qt-sweep-2.csv");
  EXPECT_EQ(shard2.rfind("run,mpc.R_xy[0],mpc.hp,cost,status,reason\n1,1,20,", 0), 0u) << shard2;
  const auto r =
      cli({"--merge", dir + "qt-sweep-merged.csv", dir + "qt-sweep-2.csv", dir + "qt-sweep-1.csv"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(read(dir + "qt-sweep-merged.csv"), read(dir + "qt-sweep-whole.csv"));
  EXPECT_EQ(
      cli({"--merge", dir + "qt-sweep-m2.csv", dir + "qt-sweep-1.csv", "--summary", "-"}).code,
      2);  // a sweep has no summary (and run 1 is missing)
}
