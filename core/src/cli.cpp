#include "quadtrack/cli.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <optional>
#include <ostream>

#include "quadtrack/analysis.h"
#include "quadtrack/csv_stream.h"
#include "quadtrack/learning.h"
#include "quadtrack/metrics.h"
#include "quadtrack/montecarlo.h"
#include "quadtrack/output.h"
#include "quadtrack/report.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"
#include "quadtrack/tuning.h"

#include <algorithm>
#include <charconv>
#include <fstream>
#include <sstream>
#include <tuple>

#include "param_json.h"

namespace quadtrack {

namespace {
/// The pending interrupt's signal (0: none). Constant-initialized and lock-free, so that a
/// signal handler may store into it.
std::atomic<int> g_interrupt_signal{0};
static_assert(std::atomic<int>::is_always_lock_free);
}  // namespace

std::string signalName(int sig) {
  switch (sig) {
    case SIGINT:
      return "SIGINT";
    case SIGTERM:
      return "SIGTERM";
    case SIGHUP:
      return "SIGHUP";
    default:
      return "signal " + std::to_string(sig);
  }
}

void requestInterrupt(int signal_number) noexcept {
  int none = 0;
  g_interrupt_signal.compare_exchange_strong(none, signal_number > 0 ? signal_number : SIGINT,
                                             std::memory_order_relaxed);
}
int interruptSignal() noexcept {
  return g_interrupt_signal.load(std::memory_order_relaxed);
}
void clearInterrupt() noexcept {
  g_interrupt_signal.store(0, std::memory_order_relaxed);
}

void addTimedChanges(const std::vector<std::string>& ats, Scenario& sc) {
  Issues issues;
  std::vector<ScenarioEvent> events;
  for (const std::string& at : ats) {
    const auto colon = at.find(':');
    double t = 0;
    const char* first = at.data();
    const auto res = colon == std::string::npos
                         ? std::from_chars_result{first, std::errc::invalid_argument}
                         : std::from_chars(first, first + colon, t);
    if (colon == std::string::npos || res.ec != std::errc() || res.ptr != first + colon ||
        !std::isfinite(t)) {
      issues.push_back({"--at", detail::printable(at),
                        "must have the form T:KEY=VALUE with T in seconds, e.g. "
                        "--at 10:vehicle.mass=1.5"});
      continue;
    }
    try {
      const Assignment a = parseAssignment(at.substr(colon + 1), "--at");
      auto it = std::find_if(events.begin(), events.end(),
                             [t](const ScenarioEvent& e) { return e.t_s == t; });
      if (it == events.end()) {
        events.push_back({t, {}});
        it = events.end() - 1;
      }
      it->set.push_back(a);
    } catch (const InputError& e) {
      append(issues, e.issues());
    }
  }
  if (!issues.empty()) throw InputError(std::move(issues));
  for (ScenarioEvent& e : events)
    sc.events.push_back(std::move(e));
  if (Issues bad = sc.validate(); !bad.empty()) throw InputError(std::move(bad));
}

namespace {
using Options = HeadlessOptions;

/// Every output of the command, checked before any work: writable, and no file named twice.
void checkOutputs(const std::vector<std::pair<std::string, std::string>>& outputs) {
  Issues issues;
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    const auto& [option, path] = outputs[i];
    if (path.empty() || path == "-") continue;
    for (std::size_t j = 0; j < i; ++j)
      if (outputs[j].second == path)
        issues.push_back(
            {option, path,
             "is also the file of " + outputs[j].first + ": give each output its own file"});
    if (const std::string why = OutputTransaction::checkWritable(path); !why.empty())
      issues.push_back({option, path, "cannot be written: " + why});
  }
  if (!issues.empty()) throw InputError(std::move(issues));
}

/// Stages every (option, path, content) and commits them together: none is touched unless all
/// can be written.
void writeOutputs(const std::vector<std::tuple<std::string, std::string, std::string>>& files) {
  OutputTransaction t;
  for (const auto& [option, path, content] : files)
    if (const std::string why = t.stage(path, content); !why.empty())
      throw InputError({{option, path, "cannot be written: " + why + " (no output was changed)"}});
  if (const std::string why = t.commit(); !why.empty()) throw InputError({{"output", "", why}});
}

std::string readSpec(const std::string& flag, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError({{flag, path, "cannot be read (no such file?)"}});
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// A one-line progress bar; redrawn in place (\r) so a terminal shows one moving line.
void progressBar(std::ostream& err, const std::string& what, long done, long total, double best) {
  const int width = 30;
  const int filled = total > 0 ? static_cast<int>(width * done / total) : width;
  err << "\r" << what << " [" << std::string(filled, '#') << std::string(width - filled, '.')
      << "] " << done << "/" << total;
  if (!std::isnan(best)) err << "  best cost " << formatNumber(best);
  err << "   " << std::flush;
}

/// The message and exit code (128 + the signal) of a command interrupted (interruptSignal()).
/// `what` says where it stopped and what became of the outputs; a study's message starts on a
/// line of its own, after its progress bar.
int interrupted(std::ostream& err, const std::string& program, const std::string& what,
                bool after_progress = true) {
  const int sig = interruptSignal();
  err << (after_progress ? "\n" : "") << program << ": interrupted (" << signalName(sig) << ") "
      << what << "\n";
  return 128 + sig;
}

/// At most ~10 progress redraws a second (a sweep of 1e8 short runs would otherwise spend its time
/// printing); the last one always.
class ProgressThrottle {
 public:
  bool due(bool last) {
    const auto now = std::chrono::steady_clock::now();
    if (!last && now - shown_ < std::chrono::milliseconds(100)) return false;
    shown_ = now;
    return true;
  }

 private:
  std::chrono::steady_clock::time_point shown_{};
};

int runTune(const Options& o, const Scenario& sc, std::ostream& out, std::ostream& err,
            const std::string& program) {
  if (o.out.empty())
    throw InputError({{"--out", "", "is required with --tune: the file for the tuned scenario"}});
  checkOutputs({{"--out", o.out}, {"--report", o.report}});
  const TuneSpec spec = tuneSpecFromJson(readSpec("--tune", o.tune), o.tune);
  Issues issues = spec.validate(sc);
  if (!issues.empty()) {
    for (Issue& i : issues)
      i.field = o.tune + ": " + i.field;
    throw InputError(std::move(issues));
  }
  err << program << ": tuning: " << spec.params.size() << " parameters, swarm " << spec.pso.swarm
      << " x " << (spec.pso.iterations + 1)
      << " iterations = " << static_cast<long>(spec.pso.swarm) * (spec.pso.iterations + 1)
      << " runs of " << formatNumber(sc.duration_s) << " s of flight\n";
  std::atomic<bool> stop{interruptSignal() != 0};  // set again by an interrupt (below)
  int iterations_done = 0;
  const TuneResult r = tune(
      sc, spec,
      [&](const PsoProgress& p) {
        progressBar(err, "tuning", p.iteration, p.iterations, p.best_cost);
        iterations_done = p.iteration;
        if (interruptSignal()) stop = true;
      },
      &stop);
  if (interruptSignal())
    return interrupted(err, program,
                       "after " + std::to_string(iterations_done) + " of " +
                           std::to_string(spec.pso.iterations) +
                           " swarm iterations: no output was changed");
  err << "\n";
  Scenario best = r.best;
  best.description = sc.description + " [tuned by PSO: cost " + formatNumber(r.initial_cost) +
                     " -> " + formatNumber(r.best_cost) + "]";
  const std::string report = tuneResultToJson(r, spec);
  const bool report_to_stdout = o.report.empty() || o.report == "-";
  std::vector<std::tuple<std::string, std::string, std::string>> files = {
      {"--out", o.out, scenarioToJson(best)}};
  if (!report_to_stdout) files.emplace_back("--report", o.report, report);
  writeOutputs(files);
  if (report_to_stdout) out << report;
  err << program << ": cost " << formatNumber(r.initial_cost) << " -> " << formatNumber(r.best_cost)
      << " after " << r.evaluations << " runs (" << r.penalised << " penalised); tuned scenario in "
      << o.out << "\n";
  return kExitFinished;
}

int runSweep(const Options& o, const Scenario& sc, std::ostream& err, const std::string& program) {
  if (o.csv.empty()) throw InputError({{"--csv", "", "is required with --sweep"}});
  if (o.csv == "-") throw InputError({{"--csv", "-", "must be a file with --sweep"}});
  checkOutputs({{"--csv", o.csv}});
  const SweepSpec spec = sweepSpecFromJson(readSpec("--sweep", o.sweep), o.sweep);
  Issues issues;
  for (std::size_t i = 0; i < spec.axes.size(); ++i)
    append(issues, checkNumericPath(sc, spec.axes[i].path,
                                    o.sweep + ": parameters[" + std::to_string(i) + "].path"));
  if (!issues.empty()) throw InputError(std::move(issues));
  const long grid = sweepRuns(spec);
  const long runs = grid > o.shard_k - 1 ? (grid - (o.shard_k - 1) + o.shard_n - 1) / o.shard_n : 0;
  err << program << ": sweep: " << runs << " runs";
  if (o.shard_n > 1) err << " (shard " << o.shard_k << "/" << o.shard_n << " of " << grid << ")";
  err << " of " << formatNumber(sc.duration_s) << " s of flight, one row each to " << o.csv << "\n";

  // Rows are written as they complete, in grid order: memory does not grow with the grid.
  OutputTransaction files;
  std::size_t handle = 0;
  if (const std::string why = files.open(o.csv, handle); !why.empty())
    throw InputError({{"--csv", o.csv, "cannot be written: " + why}});
  // A shard's rows carry their grid index first, for --merge (the whole sweep's file has none).
  const bool sharded = o.shard_n > 1;
  std::string chunk = (sharded ? "run," : "") + sweepCsvHeader(spec);
  std::string write_error;
  auto flush = [&] {
    if (write_error.empty()) write_error = files.append(handle, chunk);
    chunk.clear();
  };
  std::atomic<bool> stop{interruptSignal() != 0};  // set again by an interrupt (below)
  ProgressThrottle throttle;
  long runs_done = 0;
  sweepStream(
      sc, spec,
      [&](long index, const SweepPoint& p) {
        if (sharded) chunk += std::to_string(index) + ",";
        appendSweepRow(chunk, p);
        if (chunk.size() >= (1u << 16)) flush();
        if (!write_error.empty()) stop = true;  // the disk is full: the remaining runs are moot
        if (!p.cost.cancelled) ++runs_done;     // those after a request come back cancelled
        if (interruptSignal()) stop = true;
      },
      [&](long done, long total) {
        if (throttle.due(done == total)) progressBar(err, "sweep", done, total, std::nan(""));
        if (interruptSignal()) stop = true;
      },
      &stop, o.shard_k, o.shard_n);
  if (interruptSignal())
    return interrupted(err, program,
                       "after " + std::to_string(runs_done) + " of " + std::to_string(runs) +
                           " runs: no output was changed");
  err << "\n";
  flush();
  if (!write_error.empty())
    throw InputError(
        {{"--csv", o.csv, "cannot be written: " + write_error + " (no output was changed)"}});
  if (const std::string why = files.commit(); !why.empty()) throw InputError({{"output", "", why}});
  err << program << ": " << runs << " runs written to " << o.csv << "\n";
  return kExitFinished;
}
/// A Monte Carlo study (montecarlo.h): rows streamed to --csv in run order as they complete,
/// the summary (percentiles, divergence rate and its Wilson interval) to --summary or stdout.
std::string percent(double fraction) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", 100 * fraction);
  return buf;
}

int runMonteCarlo(const Options& o, const Scenario& sc, std::ostream& out, std::ostream& err,
                  const std::string& program) {
  if (o.csv.empty()) throw InputError({{"--csv", "", "is required with --montecarlo"}});
  if (o.csv == "-") throw InputError({{"--csv", "-", "must be a file with --montecarlo"}});
  checkOutputs({{"--csv", o.csv}, {"--summary", o.summary}});
  const MonteCarloSpec spec =
      monteCarloSpecFromJson(readSpec("--montecarlo", o.montecarlo), sc, o.montecarlo);
  const long mine =
      spec.runs > o.shard_k - 1 ? (spec.runs - (o.shard_k - 1) + o.shard_n - 1) / o.shard_n : 0;
  err << program << ": Monte Carlo: " << spec.runs << " runs of " << formatNumber(sc.duration_s)
      << " s of flight, " << spec.parameters.size() << " parameters, seed " << spec.seed;
  if (o.shard_n > 1) err << "; shard " << o.shard_k << "/" << o.shard_n << ": " << mine << " runs";
  err << ", one row each to " << o.csv << "\n";
  OutputTransaction files;
  std::size_t handle = 0;
  if (const std::string why = files.open(o.csv, handle); !why.empty())
    throw InputError({{"--csv", o.csv, "cannot be written: " + why}});
  std::string chunk = monteCarloCsvHeader(spec);
  std::string write_error;
  auto flush = [&] {
    if (write_error.empty()) write_error = files.append(handle, chunk);
    chunk.clear();
  };
  std::atomic<bool> stop{interruptSignal() != 0};  // set again by an interrupt (below)
  ProgressThrottle throttle;
  std::vector<MonteCarloRun> runs;  // for the summary (reasons dropped: a few doubles per run)
  runs.reserve(static_cast<std::size_t>(mine));
  monteCarloStream(
      sc, spec, o.shard_k, o.shard_n,
      [&](const MonteCarloRun& r) {
        appendMonteCarloRow(chunk, r);
        if (chunk.size() >= (1u << 16)) flush();
        if (!write_error.empty()) stop = true;
        runs.push_back(r);
        runs.back().reason.clear();
        if (interruptSignal()) stop = true;
      },
      [&](long done, long total) {
        if (throttle.due(done == total)) progressBar(err, "Monte Carlo", done, total, std::nan(""));
        if (interruptSignal()) stop = true;
      },
      &stop);
  if (interruptSignal()) {
    const auto flown = std::count_if(runs.begin(), runs.end(), [](const MonteCarloRun& r) {
      return r.status != "cancelled";  // the runs after the request come back cancelled
    });
    return interrupted(err, program,
                       "after " + std::to_string(flown) + " of " + std::to_string(mine) +
                           " runs: no output was changed");
  }
  err << "\n";
  flush();
  if (!write_error.empty())
    throw InputError(
        {{"--csv", o.csv, "cannot be written: " + write_error + " (no output was changed)"}});
  const MonteCarloSummary summary = summarizeMonteCarlo(spec, runs);
  const std::string json = monteCarloSummaryToJson(summary, sc.name);
  const bool summary_to_stdout = o.summary.empty() || o.summary == "-";
  if (!summary_to_stdout)
    if (const std::string why = files.stage(o.summary, json); !why.empty())
      throw InputError(
          {{"--summary", o.summary, "cannot be written: " + why + " (no output was changed)"}});
  if (const std::string why = files.commit(); !why.empty()) throw InputError({{"output", "", why}});
  if (summary_to_stdout) out << json;
  err << program << ": " << runs.size() << " runs written to " << o.csv << ": " << summary.finished
      << " finished, " << summary.diverged << " diverged (" << percent(summary.divergence_rate)
      << " %, Wilson 95 % [" << percent(summary.wilson95.first) << ", "
      << percent(summary.wilson95.second) << "] %), " << summary.invalid << " invalid\n";
  return kExitFinished;
}

/// --learn --scenario X [--set ...] [--spec SPEC.json] --out model.json (learning.h).
int runLearn(const Options& o, const Scenario& sc, std::ostream& out, std::ostream& err,
             const std::string& program) {
  if (o.out.empty())
    throw InputError({{"--out", "", "is required with --learn: the model file to write"}});
  checkOutputs({{"--out", o.out}});
  const LearnSpec spec = o.learn_spec.empty()
                             ? LearnSpec{}
                             : learnSpecFromJson(readSpec("--spec", o.learn_spec), o.learn_spec);
  if (Issues issues = spec.validate(sc); !issues.empty()) {
    for (Issue& i : issues)
      i.field = (o.learn_spec.empty() ? "--learn" : o.learn_spec) + ": " + i.field;
    throw InputError(std::move(issues));
  }
  std::string net = std::to_string(kLearnedInputs);
  for (int h : spec.hidden)
    net += "-" + std::to_string(h);
  net += "-3";
  err << program << ": learning the model correction of " << sc.name << ": "
      << 1 + spec.excitation_flights << " flights of " << formatNumber(spec.flight_duration_s)
      << " s (the scenario and " << spec.excitation_flights << " excitation manoeuvres), network "
      << net << ", seed " << spec.seed << "\n";
  ProgressThrottle throttle;
  std::atomic<bool> stop{interruptSignal() != 0};  // set again by an interrupt (below)
  LearnResult r = learnModel(
      sc, spec,
      [&](const std::string& phase, int done, int total) {
        if (phase == "flying" && throttle.due(done == total))
          progressBar(err, "flying  ", done, total, std::nan(""));
        if (phase == "training" && done == 0) err << "\n";
        if (interruptSignal()) stop = true;
      },
      [&](const LearnEpoch& e) {
        if (throttle.due(false) || e.epoch == 1)
          err << "\rtraining epoch " << e.epoch << "  train " << formatDisplay(e.train_rms, 4)
              << "  validation " << formatDisplay(e.validation_rms, 4) << " m/s^2   " << std::flush;
        if (interruptSignal()) stop = true;
      },
      &stop);
  if (interruptSignal()) return interrupted(err, program, "while learning: no output was changed");
  err << "\n";
  const LearnedModelInfo& i = r.model.info;
  OutputTransaction files;
  if (std::string why = files.stage(o.out, r.model.toJson()); !why.empty())
    throw InputError({{"--out", o.out, "cannot be written: " + why}});
  if (std::string why = files.commit(); !why.empty()) throw InputError({{"--out", o.out, why}});
  out << "wrote " << o.out << ": " << i.train_samples << " training and " << i.validation_samples
      << " validation windows of " << formatNumber(i.window_s) << " s; "
      << (r.status == LearnStatus::kStopped ? "stopped early at epoch " : "epoch ") << i.epochs
      << " (best " << i.best_epoch << ")\n"
      << "one-step residual on the validation data: " << formatDisplay(i.nominal_validation_rms, 4)
      << " m/s^2 (nominal model) -> " << formatDisplay(i.validation_rms, 4)
      << " m/s^2 (with the learned model)\n"
      << "flying " << formatDisplay(r.seconds_flying, 3) << " s, training "
      << formatDisplay(r.seconds_training, 3)
      << " s; use it with --set nmpc.learned_model=" << o.out << "\n";
  return kExitFinished;
}

/// --merge OUT.csv SHARD.csv...: the shards of a Monte Carlo study as the unsharded file, and
/// its summary recomputed (to --summary or stdout).
int runMerge(const Options& o, std::ostream& out, std::ostream& err, const std::string& program) {
  if (o.merge.size() < 2)
    throw InputError({{"--merge", o.merge.empty() ? "" : o.merge.front(),
                       "needs the output and at least one shard: --merge OUT.csv SHARD.csv..."}});
  const std::string& target = o.merge.front();
  std::vector<std::pair<std::string, std::string>> shards;
  for (std::size_t i = 1; i < o.merge.size(); ++i) {
    if (o.merge[i] == target)
      throw InputError({{"--merge", target, "is also a shard: write the merge to a new file"}});
    shards.emplace_back(o.merge[i], readSpec("--merge", o.merge[i]));
  }
  checkOutputs({{"--merge", target}, {"--summary", o.summary}});
  MonteCarloSummary summary;
  bool sweep = false;
  const std::string csv = mergeMonteCarloCsv(shards, summary, &sweep);
  if (sweep && !o.summary.empty())
    throw InputError(
        {{"--summary", o.summary, "is written for Monte Carlo shards; a sweep has none"}});
  OutputTransaction files;
  if (const std::string why = files.stage(target, csv); !why.empty())
    throw InputError({{"--merge", target, "cannot be written: " + why}});
  const std::string json = monteCarloSummaryToJson(summary, "merged");
  const bool summary_to_stdout = !sweep && (o.summary.empty() || o.summary == "-");
  if (!sweep && !summary_to_stdout)
    if (const std::string why = files.stage(o.summary, json); !why.empty())
      throw InputError({{"--summary", o.summary, "cannot be written: " + why}});
  if (const std::string why = files.commit(); !why.empty()) throw InputError({{"output", "", why}});
  if (summary_to_stdout) out << json;
  err << program << ": " << summary.runs << " runs of " << shards.size() << " shards merged into "
      << target << "\n";
  return kExitFinished;
}

/// The samples of a streamed run: rows wait here for the next chunk to be written, metrics are
/// computed as they come. Memory is one chunk, whatever the duration.
class StreamedRun final : public SampleSink {
 public:
  StreamedRun(const Scenario& sc, const CsvColumns& columns, bool keep_rows)
      : metrics(sc), columns_(columns), keep_rows_(keep_rows) {}
  void logged(const Sample& s) override {
    // The row's values alone (csv_stream.h: what crosses to the formatting thread).
    if (keep_rows_) appendCsvCells(rows, s, columns_);
  }
  void metric(const Sample& s) override { metrics.add(s); }
  void predicted(const MpcPrediction& p) override { appendPredictionRows(predictions, p); }
  std::vector<double> rows;  ///< csvCells of the rows not yet handed over
  std::string predictions;   ///< --predictions rows not yet written
  MetricsAccumulator metrics;

 private:
  CsvColumns columns_;
  bool keep_rows_;
};

/// Rough size of a CSV row as written (27 shortest-form doubles): for the size stated up front.
constexpr double kCsvBytesPerRow = 27 * 19.0;

std::string sizeText(double bytes) {
  char buf[64];
  if (bytes < 1e3)
    std::snprintf(buf, sizeof buf, "%.0f B", bytes);
  else if (bytes < 1e6)
    std::snprintf(buf, sizeof buf, "%.0f kB", bytes / 1e3);
  else if (bytes < 1e9)
    std::snprintf(buf, sizeof buf, "%.1f MB", bytes / 1e6);
  else
    std::snprintf(buf, sizeof buf, "%.2f GB", bytes / 1e9);
  return buf;
}

/// The free space of the folder that will hold `path` [bytes] (infinity when unknown or not a
/// regular file's folder).
double freeSpace(const std::string& path) {
  std::error_code ec;
  const std::filesystem::path p(path);
  const auto dir = p.has_parent_path() ? p.parent_path() : std::filesystem::path(".");
  const auto info = std::filesystem::space(dir, ec);
  return ec ? INFINITY : static_cast<double>(info.available);
}

/// One scenario, streamed: the CSV goes to its staged file in chunks (to stdout for "-") and the
/// metrics are computed on the fly, so memory does not grow with the duration. The summary is
/// staged at the end and both are committed together.
int runScenario(const Options& o, const Scenario& sc, std::ostream& out, std::ostream& err,
                const std::string& program) {
  if (o.csv == "-" && o.summary == "-")
    throw InputError({{"--summary", "-", "and --csv - cannot both go to stdout: give one a file"}});
  checkOutputs({{"--csv", o.csv}, {"--summary", o.summary}, {"--predictions", o.predictions}});
  if (o.predictions == "-")
    throw InputError(
        {{"--predictions", "-", "must be a file (stdout holds the summary or the CSV)"}});
  if (!o.predictions.empty() && sc.controller != ControllerType::kMpc &&
      sc.controller != ControllerType::kNmpc)
    throw InputError({{"--predictions", o.predictions,
                       std::string("needs controller = mpc or nmpc (they predict; this scenario's "
                                   "controller is ") +
                           toString(sc.controller) + ")"}});
  const bool csv_file = !o.csv.empty() && o.csv != "-";
  const bool csv_stdout = o.csv == "-";
  const bool summary_to_stdout = o.summary == "-" || (o.summary.empty() && o.csv.empty());

  // The size of the request, stated before the work; refused when the CSV cannot fit the disk.
  const long rows = static_cast<long>(loggedRows(sc.duration_s, sc.log_interval_s));
  if (csv_file) {
    const double bytes = rows * kCsvBytesPerRow;
    const double free_bytes = freeSpace(o.csv);
    // Refused only when even half the estimate does not fit; a disk that fills up during the
    // run is caught by the write itself (and the old file stays).
    if (bytes / 2 > free_bytes)
      throw InputError({{"--csv", o.csv,
                         "needs about " + sizeText(bytes) + " (" + std::to_string(rows) +
                             " rows) but its folder has " + sizeText(free_bytes) +
                             " free: raise log_interval or shorten duration"}});
  }
  if (csv_file || csv_stdout)
    err << program << ": " << sc.name << ": " << formatNumber(sc.duration_s) << " s of flight, "
        << rows << " rows every " << formatNumber(sc.log_interval_s) << " s, about "
        << sizeText(rows * kCsvBytesPerRow) << " of CSV to " << (csv_stdout ? "stdout" : o.csv)
        << "\n";

  OutputTransaction files;
  std::size_t csv_handle = 0;
  if (csv_file)
    if (const std::string why = files.open(o.csv, csv_handle); !why.empty())
      throw InputError({{"--csv", o.csv, "cannot be written: " + why}});
  std::size_t pred_handle = 0;
  if (!o.predictions.empty())
    if (const std::string why = files.open(o.predictions, pred_handle); !why.empty())
      throw InputError({{"--predictions", o.predictions, "cannot be written: " + why}});
  const CsvColumns columns = CsvColumns::forRun(sc);
  StreamedRun stream(sc, columns, csv_file || csv_stdout);
  Simulation sim(sc, &stream);
  if (!o.predictions.empty()) {
    sim.keepPredictions(true);
    stream.predictions = std::string(predictionCsvHeader()) + "\n";
  }
  auto writePredictions = [&](std::size_t at_least) {
    if (o.predictions.empty() || stream.predictions.size() < at_least) return;
    if (const std::string why = files.append(pred_handle, stream.predictions); !why.empty())
      throw InputError({{"--predictions", o.predictions,
                         "cannot be written: " + why + " (no output was changed)"}});
    stream.predictions.clear();
  };
  // The rows are formatted and written on a second thread while the run goes on.
  std::optional<CsvStreamWriter> writer;
  if (csv_file || csv_stdout)
    writer.emplace(
        CsvStreamWriter::WriteMany([&](std::span<const std::string_view> chunks) -> std::string {
          if (csv_stdout) {
            for (const std::string_view c : chunks)
              out << c;
            return out ? std::string() : std::string("writing to stdout failed");
          }
          return files.append(csv_handle, chunks);
        }),
        columns, CsvStreamWriter::helpersForThisMachine());
  auto failed = [&](const std::string& why) {
    throw InputError({{"--csv", o.csv, "cannot be written: " + why + " (no output was changed)"}});
  };
  // The timed part is the simulation loop alone.
  const long chunk_ticks = CsvStreamWriter::ticksPerBatch(sc);
  stream.rows.reserve(CsvStreamWriter::rowsPerBatch(sc) *
                      static_cast<std::size_t>(columns.count()));
  double wall = 0;
  while (sim.status() == RunStatus::kRunning) {
    if (interruptSignal()) {
      // The staged outputs are dropped (the old files stay); rows already sent to stdout stay.
      const std::string at =
          "at t = " + formatNumber(sim.time()) + " s of " + formatNumber(sc.duration_s) + " s: ";
      return interrupted(err, program,
                         at + (csv_stdout ? "the rows up to then went to stdout, no file was "
                                            "changed"
                                          : "no output was changed"),
                         false);
    }
    const auto t0 = std::chrono::steady_clock::now();
    sim.advance(chunk_ticks);
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (writer && !stream.rows.empty())
      if (const std::string why = writer->push(stream.rows); !why.empty()) failed(why);
    writePredictions(1u << 20);
  }
  writePredictions(0);
  if (writer)
    if (const std::string why = writer->finish(); !why.empty()) failed(why);
  const Summary summary = summarize(sim, stream.metrics, wall);
  const std::string json = summaryToJson(summary, sc.name);
  // Both files or neither: a summary that cannot be written leaves the old CSV in place.
  if (!summary_to_stdout && !o.summary.empty())
    if (const std::string why = files.stage(o.summary, json); !why.empty())
      throw InputError(
          {{"--summary", o.summary, "cannot be written: " + why + " (no output was changed)"}});
  if (const std::string why = files.commit(); !why.empty()) throw InputError({{"output", "", why}});
  if (summary_to_stdout) out << json;
  if (sim.status() == RunStatus::kDiverged) {
    err << program << ": diverged: " << sim.reason() << "\n";
    return kExitDiverged;
  }
  return kExitFinished;
}
}  // namespace

namespace {

/// The date line of a report: SOURCE_DATE_EPOCH (reproducible builds' convention; the speed
/// figures are then left out, so two reports are byte-identical) or now, in UTC.
std::string reportDate(bool& reproducible) {
  std::time_t t = std::time(nullptr);
  reproducible = false;
  if (const char* e = std::getenv("SOURCE_DATE_EPOCH"); e && *e) {
    long long v = 0;
    const auto r = std::from_chars(e, e + std::strlen(e), v);
    if (r.ec != std::errc() || *r.ptr != '\0' || v < 0 || v > 253402300799LL)
      throw InputError({{"SOURCE_DATE_EPOCH", e,
                         "must be seconds since 1970-01-01 UTC (an integer up to 253402300799)"}});
    t = static_cast<std::time_t>(v);
    reproducible = true;
  }
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M UTC", &tm);
  return buf;
}

/// --report thesis|NAME|FILE.json --out DIR: report.html and report.pdf (report.h).
int runReport(const HeadlessOptions& o, std::ostream& out, std::ostream& err,
              const std::string& program) {
  ReportOptions ro;
  ro.version = o.version;
  ro.commit = o.commit;
  bool reproducible = false;
  ro.generated = reportDate(reproducible);
  ro.timing = !reproducible;
  ro.tuning = o.report_tuning;
  ro.progress = [&](const std::string& what) { err << program << ": " << what << "\n"; };
  // Refuse an unwritable folder before a minute of work.
  {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::path dir(o.out);
    if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
      throw InputError({{"--out", o.out,
                         "is not a folder: --report writes report.html and report.pdf into a "
                         "folder (created when missing)"}});
    fs::create_directories(dir, ec);
    if (ec) throw InputError({{"--out", o.out, "cannot create the folder: " + ec.message()}});
    for (const char* name : {"report.html", "report.pdf"})
      if (std::string why = OutputTransaction::checkWritable((dir / name).string()); !why.empty())
        throw InputError({{"--out", o.out, why}});
  }
  Report rep;
  if (o.report == "thesis") {
    rep = thesisReport(ro);
  } else {
    const Scenario sc = applyOverrides(loadScenario(o.report), o.sets);
    rep = scenarioReport(sc, o.report, ro);
  }
  if (std::string why = writeReport(rep, o.out); !why.empty())
    throw InputError({{"--out", o.out, why}});
  long passed = 0;
  for (const Claim& c : rep.claims)
    passed += c.pass ? 1 : 0;
  out << "wrote " << (std::filesystem::path(o.out) / "report.html").string() << " and "
      << (std::filesystem::path(o.out) / "report.pdf").string() << " (" << rep.runs << " runs";
  if (!rep.claims.empty())
    out << "; " << passed << " of " << rep.claims.size() << " claims of Chapter 5 pass";
  out << ")\n";
  for (const Claim& c : rep.claims)
    if (!c.pass)
      out << "  FAIL " << c.section << ": " << c.statement << " (" << c.measured << ")\n";
  return kExitFinished;
}

}  // namespace

int runHeadless(const HeadlessOptions& o, std::ostream& out, std::ostream& err,
                const std::string& program) {
  try {
    if (o.list_scenarios) {
      for (const auto& n : presetNames()) {
        const auto p = preset(n);
        out << n << (n.size() < 18 ? std::string(18 - n.size(), ' ') : " ") << p->description
            << "\n";
      }
      return kExitFinished;
    }
    if (o.list_parameters) {
      out << parameterTableMarkdown();
      return kExitFinished;
    }
    if (!o.dump.empty()) {
      const auto p = preset(o.dump);
      if (!p) {
        const std::string near = closestName(o.dump, presetNames());
        throw InputError({{"--dump-scenario", o.dump,
                           "is not a bundled preset" +
                               (near.empty() ? "" : " (did you mean \"" + near + "\"?)") +
                               "; see --list-scenarios"}});
      }
      out << scenarioToJson(*p);
      return kExitFinished;
    }
    if (!o.analyze.empty()) {
      // The linear analysis of the description (with its --set), no run.
      const Scenario sc = applyOverrides(loadScenario(o.analyze), o.sets);
      out << analysisToJson(analyze(sc));
      return kExitFinished;
    }
    if (!o.merge.empty()) return runMerge(o, out, err, program);
    if (o.report_document) return runReport(o, out, err, program);
    if (o.scenario.empty())
      throw InputError({{"--scenario", "", "is required: a preset name or a JSON file"}});
    // All --set are one transaction (validated together), then the --at events join it.
    Scenario sc = applyOverrides(loadScenario(o.scenario), o.sets);
    addTimedChanges(o.ats, sc);
    if (!o.tune.empty()) return runTune(o, sc, out, err, program);
    if (!o.sweep.empty()) return runSweep(o, sc, err, program);
    if (!o.montecarlo.empty()) return runMonteCarlo(o, sc, out, err, program);
    if (o.learn) return runLearn(o, sc, out, err, program);

    return runScenario(o, sc, out, err, program);
  } catch (const InputError& e) {
    for (const auto& i : e.issues())
      err << program << ": error: " << i.message() << "\n";
    return kExitBadInput;
  } catch (const std::bad_alloc&) {
    // The outputs are staged until the commit: an exception on the way leaves every target as
    // it was (the transaction removes what it staged).
    err << program << ": error: out of memory (no output was changed)\n";
    return kExitNoResources;
  } catch (const std::system_error& e) {
    err << program << ": error: the system refused a resource: " << e.what()
        << " (no output was changed)\n";
    return kExitNoResources;
  }
}

}  // namespace quadtrack
