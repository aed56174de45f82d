#pragma once
/// \file tuning.h
/// Automatic tuning (the thesis's future work, §6): particle swarm optimisation over scenario
/// parameters named by their JSON paths, and one- or two-parameter sweeps. Deterministic: the
/// random numbers are drawn from one seeded generator in a fixed order, and each candidate's
/// cost is a pure function of its parameters, so the thread count does not change the result.

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "quadtrack/scenario.h"
#include "quadtrack/validation.h"

namespace quadtrack {

/// One parameter to tune: any numeric scenario field (a PID gain, an MPC weight, a horizon).
struct TunableParam {
  std::string path;  ///< e.g. "pid.z.P", "mpc.Q_xy[0]", "mpc.hp"
  double lower = 0;  ///< bounds of the search
  double upper = 1;
  bool log_scale = false;  ///< search log10(value) (weights); needs lower > 0
  bool integer = false;    ///< rounded before use (horizons)
};

enum class CostKind {
  kSse,         ///< SSE (5.1) of the listed axes (or of every axis with a reference), summed
  kRmse,        ///< RMSE of the Euclidean position error (rmse_pos), or of the listed axes
  kRmseEffort,  ///< kRmse + effort_weight * control effort
};

struct CostSpec {
  CostKind kind = CostKind::kSse;
  std::vector<std::string> axes;    ///< "x", "y", "z", "phi", "theta", "psi"; empty = all
  double effort_weight = 0.01;      ///< for kRmseEffort
  double divergence_penalty = 1e9;  ///< cost of a candidate that diverges or is invalid
};

struct PsoSettings {
  int swarm = 30;
  int iterations = 40;
  std::uint64_t seed = 1;
  double inertia = 0.7298;  ///< constriction coefficients of Clerc & Kennedy (2002)
  double cognitive = 1.49618;
  double social = 1.49618;
  int threads = 0;  ///< 0 = all hardware threads
};

struct TuneSpec {
  std::vector<TunableParam> params;
  CostSpec cost;
  PsoSettings pso;
  /// Every problem with its field (e.g. "params[1].lower") against the scenario it tunes.
  Issues validate(const Scenario& base) const;
};

/// Parses a tuning spec (format in the README); throws InputError naming each bad field.
TuneSpec tuneSpecFromJson(const std::string& text, const std::string& source = "tune spec");

/// Cost of one scenario. Expected outcomes are values: a run that diverges costs the penalty.
struct CostResult {
  double cost = 0;
  bool diverged = false;
  bool cancelled = false;
  std::string reason;  ///< why a candidate was penalised
};
CostResult evaluateCost(const Scenario& s, const CostSpec& c,
                        const std::atomic<bool>* cancel = nullptr);

/// Applies parameter values (in their natural units) to a copy of `base`; throws InputError
/// when the result is not a valid scenario (e.g. hc > hp).
Scenario withParams(const Scenario& base, const std::vector<TunableParam>& params,
                    const std::vector<double>& values);
/// Empty when `path` names a numeric field of `s` (a number, or "none" where that is allowed);
/// otherwise one issue on `field` saying why, with the closest valid name for a typo.
Issues checkNumericPath(const Scenario& s, const std::string& path, const std::string& field);

/// Current values of the parameters in `s`.
std::vector<double> paramValues(const Scenario& s, const std::vector<TunableParam>& params);
/// True when `path` names an integer field (its values are rounded: horizons stay integers).
bool isIntegerParam(const std::string& path);

struct PsoProgress {
  int iteration = 0;  ///< 0 = the initial swarm
  int iterations = 0;
  double best_cost = 0;
  long evaluations = 0;
};

struct PsoResult {
  bool cancelled = false;
  std::vector<double> best_x;  ///< in the search space
  double best_cost = 0;
  std::vector<double> history;  ///< best cost after the initial swarm and each iteration
  long evaluations = 0;
};

/// Generic PSO minimising f over the box [lo, hi] (search space). Particle 0 starts at `start`
/// when given, so the result is never worse than the start. `f` must be thread-safe.
PsoResult particleSwarm(const std::function<double(const std::vector<double>&)>& f,
                        const std::vector<double>& lo, const std::vector<double>& hi,
                        const PsoSettings& s, const std::vector<double>* start = nullptr,
                        const std::function<void(const PsoProgress&)>& progress = {},
                        const std::atomic<bool>* cancel = nullptr);

struct TuneResult {
  bool cancelled = false;
  std::vector<double> initial_values, best_values;  ///< natural units
  double initial_cost = 0, best_cost = 0;
  std::vector<double> history;
  long evaluations = 0;
  long penalised = 0;  ///< candidates that diverged or were invalid
  Scenario best;       ///< base with the best values applied
};

/// Tunes `base` by PSO. Starts one particle at the scenario's current values.
TuneResult tune(const Scenario& base, const TuneSpec& spec,
                const std::function<void(const PsoProgress&)>& progress = {},
                const std::atomic<bool>* cancel = nullptr);

/// The tuning report (costs, parameters, history) as JSON.
std::string tuneResultToJson(const TuneResult& r, const TuneSpec& spec);

// ---------------------------------------------------------------------------------------------
// Sweeps

struct SweepAxis {
  std::string path;
  std::vector<double> values;
};
struct SweepSpec {
  std::vector<SweepAxis> axes;  ///< one or two
  CostSpec cost;
  bool confirm_large = false;  ///< needed above kMaxSweepRuns runs
  int threads = 0;
};
inline constexpr long kMaxSweepRuns = 2500;
/// No sweep is larger, confirmed or not (about three years of CPU for 40 s runs).
inline constexpr long kHardMaxSweepRuns = 100'000'000;
SweepSpec sweepSpecFromJson(const std::string& text, const std::string& source = "sweep spec");

struct SweepPoint {
  std::vector<double> values;  ///< one per axis
  CostResult cost;
};
/// Number of runs of the grid.
long sweepRuns(const SweepSpec& spec);
/// Runs the grid (row-major: the last axis varies fastest) on spec.threads threads and hands each
/// point to `row` in grid order, as soon as it and every point before it are done; only points
/// finished ahead of a slower one are held, so memory does not grow with the grid. `row` and
/// `progress` are called on one thread at a time. Cancellable between runs (the remaining points
/// come as cancelled).
/// With shard_n > 1 only the points i (grid order) with i mod shard_n = shard_k - 1 are run
/// (`index` stays the grid index): the split of `--shard K/N`.
void sweepStream(const Scenario& base, const SweepSpec& spec,
                 const std::function<void(long index, const SweepPoint& point)>& row,
                 const std::function<void(long done, long total)>& progress = {},
                 const std::atomic<bool>* cancel = nullptr, int shard_k = 1, int shard_n = 1);
/// The same, every point kept (what the desktop's heat map shows).
std::vector<SweepPoint> sweep(const Scenario& base, const SweepSpec& spec,
                              const std::function<void(long done, long total)>& progress = {},
                              const std::atomic<bool>* cancel = nullptr);
/// The sweep CSV: its header line, one row, or the whole file.
std::string sweepCsvHeader(const SweepSpec& spec);
void appendSweepRow(std::string& out, const SweepPoint& point);
std::string sweepToCsv(const SweepSpec& spec, const std::vector<SweepPoint>& points);

}  // namespace quadtrack
