#pragma once
/// \file montecarlo.h
/// Monte Carlo robustness studies (docs/model.md §16): N runs of a scenario with parameters drawn
/// from distributions, each run's values, status and metrics as one CSV row, and a summary
/// (percentiles of every metric, the divergence rate with its Wilson 95 % interval).
///
/// Determinism: run i draws its values from its own random stream, Rng(seed, i), in the order
/// the parameters are listed, and (unless `reseed` is off) gets its own sensor-noise and
/// turbulence seeds from the same stream. A run therefore never depends on the other runs, the
/// thread count or the shard it is computed in: `--shard K/N` computes the runs i with
/// i mod N = K - 1, and merging the shards gives the file of the unsharded study byte for byte.

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "quadtrack/scenario.h"
#include "quadtrack/validation.h"

namespace quadtrack {

enum class Distribution {
  kUniform,   ///< U(low, high)
  kNormal,    ///< N(mean, std^2)
  kRelative,  ///< the scenario's value times (1 + U(-percent, percent) / 100)
};

struct MonteCarloParam {
  std::string path;  ///< any numeric scenario field element, e.g. "initial_state.euler[2]"
  Distribution distribution = Distribution::kUniform;
  double low = 0, high = 1;  ///< uniform
  double mean = 0, std = 0;  ///< normal
  double percent = 10;       ///< relative
};

/// Above this many runs a study needs "confirm_large": true.
inline constexpr long kMaxMonteCarloRuns = 100'000;
/// No study is larger, confirmed or not.
inline constexpr long kHardMaxMonteCarloRuns = 100'000'000;

struct MonteCarloSpec {
  long runs = 100;
  std::uint64_t seed = 1;
  std::vector<MonteCarloParam> parameters;
  /// Give each run its own sensors.seed and environment.turbulence.seed (drawn from its stream).
  bool reseed = true;
  bool confirm_large = false;
  int threads = 0;  ///< 0 = all cores
  /// Keep each run's trace of x, y, z, phi, theta, psi at about this many instants (0: none; not
  /// in the JSON: the window's envelope bands use it).
  int trace_points = 0;
  /// Every problem with its field ("parameters[1].std") against the scenario it varies.
  Issues validate(const Scenario& base) const;
};

/// Parses and validates a spec (format in the README); throws InputError naming each bad field.
MonteCarloSpec monteCarloSpecFromJson(const std::string& text, const Scenario& base,
                                      const std::string& source = "Monte Carlo spec");

/// The metrics of one run (NaN where a metric does not exist for the run, e.g. a diverged one).
struct MonteCarloRun {
  long index = 0;
  std::vector<double> values;                  ///< one per parameter, as applied (integers rounded)
  long noise_seed = -1, turbulence_seed = -1;  ///< -1: not reseeded
  std::string status;                          ///< "finished", "diverged", "invalid" or "cancelled"
  std::string reason;                          ///< why it diverged or was invalid
  std::vector<double> metrics;                 ///< in the order of monteCarloMetricNames()
  /// With spec.trace_points: x, y, z, phi, theta, psi at t = j trace_dt (6 per instant; a run
  /// that ended early has fewer instants).
  std::vector<float> trace;
  double trace_dt = 0;
};

/// The p5-p95 band of the finished runs' traces at every trace instant (docs/model.md §16).
struct MonteCarloEnvelope {
  std::vector<double> t;
  std::vector<double> lo[6], hi[6];  ///< x, y, z, phi, theta, psi
  long runs = 0;                     ///< finished runs in the band
};
MonteCarloEnvelope monteCarloEnvelope(const std::vector<MonteCarloRun>& runs, double lo_q = 0.05,
                                      double hi_q = 0.95);

/// The metric columns, in CSV order: t_end, rmse_pos, rmse_pos_last_half, time_to_track_s,
/// control_effort, then rmse_ and max_abs_error_ of x, y, z, phi, theta, psi.
const std::vector<std::string>& monteCarloMetricNames();

/// The values of run i (its parameters, seeds; no simulation) and the scenario it flies; throws
/// InputError when the drawn values make an invalid scenario (the run is then "invalid").
MonteCarloRun drawRun(const Scenario& base, const MonteCarloSpec& spec, long index, Scenario& out);

/// Runs the study's runs of shard k of n (1 <= k <= n: the runs i with i mod n = k - 1) on
/// spec.threads threads and hands each run to `row` in index order as soon as it and every run
/// before it are done. `row` and `progress` are called on one thread at a time.
void monteCarloStream(const Scenario& base, const MonteCarloSpec& spec, int shard_k, int shard_n,
                      const std::function<void(const MonteCarloRun&)>& row,
                      const std::function<void(long done, long total)>& progress = {},
                      const std::atomic<bool>* cancel = nullptr);

/// The CSV: header and rows (run, the parameter paths, noise_seed, turbulence_seed, status,
/// reason, the metrics).
std::string monteCarloCsvHeader(const MonteCarloSpec& spec);
void appendMonteCarloRow(std::string& out, const MonteCarloRun& r);

/// Percentiles (linear interpolation between order statistics, as numpy's default) of one
/// column over the finished runs.
struct ColumnStats {
  long n = 0;
  double mean = 0, p5 = 0, p50 = 0, p95 = 0, min = 0, max = 0;
};
/// The Wilson score interval of a proportion k/n at 95 % (z = 1.959964).
std::pair<double, double> wilson95(long k, long n);

struct MonteCarloSummary {
  long runs = 0, finished = 0, diverged = 0, invalid = 0, cancelled = 0;
  double divergence_rate = 0;            ///< diverged / (runs - cancelled)
  std::pair<double, double> wilson95{};  ///< of the divergence rate
  std::vector<std::pair<std::string, ColumnStats>> parameters, metrics;
};
/// The summary of a study's runs (any order: the statistics sort).
MonteCarloSummary summarizeMonteCarlo(const MonteCarloSpec& spec,
                                      const std::vector<MonteCarloRun>& runs);
/// Merges shard CSVs (name, content) of one study into the file of the unsharded study: the
/// same header in every shard, each run once, rows in run order, byte for byte as written.
/// Fills `summary` from the merged rows. Throws InputError naming the file and line of a header
/// that differs, a malformed row or a run given twice.
/// Sweep shards (`--sweep --shard K/N`: a "run" column first) merge the same way into the
/// unsharded sweep's file (without that column); `sweep` then reports true and the summary holds
/// only the run count.
std::string mergeMonteCarloCsv(const std::vector<std::pair<std::string, std::string>>& shards,
                               MonteCarloSummary& summary, bool* sweep = nullptr);

std::string monteCarloSummaryToJson(const MonteCarloSummary& s, const std::string& scenario);

}  // namespace quadtrack
