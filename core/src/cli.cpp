#include "quadtrack/cli.h"

#include <chrono>
#include <cmath>
#include <ostream>

#include "quadtrack/metrics.h"
#include "quadtrack/output.h"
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
using Options = HeadlessOptions;

/// --at T:KEY=VALUE, grouped by T: all changes at one instant are one event (one transaction).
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
  const TuneResult r = tune(sc, spec, [&](const PsoProgress& p) {
    progressBar(err, "tuning", p.iteration, p.iterations, p.best_cost);
  });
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
  checkOutputs({{"--csv", o.csv}});
  const SweepSpec spec = sweepSpecFromJson(readSpec("--sweep", o.sweep), o.sweep);
  Issues issues;
  for (std::size_t i = 0; i < spec.axes.size(); ++i)
    append(issues, checkNumericPath(sc, spec.axes[i].path,
                                    o.sweep + ": parameters[" + std::to_string(i) + "].path"));
  if (!issues.empty()) throw InputError(std::move(issues));
  const auto points = sweep(sc, spec, [&](long done, long total) {
    progressBar(err, "sweep", done, total, std::nan(""));
  });
  err << "\n";
  writeOutputs({{"--csv", o.csv, sweepToCsv(spec, points)}});
  err << program << ": " << points.size() << " runs written to " << o.csv << "\n";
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
    if (o.scenario.empty())
      throw InputError({{"--scenario", "", "is required: a preset name or a JSON file"}});
    // All --set are one transaction (validated together), then the --at events join it.
    Scenario sc = applyOverrides(loadScenario(o.scenario), o.sets);
    addTimedChanges(o.ats, sc);
    if (!o.tune.empty()) return runTune(o, sc, out, err, program);
    if (!o.sweep.empty()) return runSweep(o, sc, err, program);

    checkOutputs({{"--csv", o.csv}, {"--summary", o.summary}});
    // The simulation loop alone is timed (no file I/O).
    Simulation sim(sc);
    const auto t0 = std::chrono::steady_clock::now();
    sim.run();
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const Summary summary = summarize(sim, wall);
    const std::string json = summaryToJson(summary, sc.name);

    // Both files or neither: a summary that cannot be written leaves the old CSV in place.
    std::vector<std::tuple<std::string, std::string, std::string>> files;
    if (!o.csv.empty()) files.emplace_back("--csv", o.csv, samplesToCsv(sim.log()));
    const bool summary_to_stdout = o.summary == "-" || (o.summary.empty() && o.csv.empty());
    if (!summary_to_stdout && !o.summary.empty()) files.emplace_back("--summary", o.summary, json);
    writeOutputs(files);
    if (summary_to_stdout) out << json;
    if (sim.status() == RunStatus::kDiverged) {
      err << program << ": diverged: " << sim.reason() << "\n";
      return kExitDiverged;
    }
    return kExitFinished;
  } catch (const InputError& e) {
    for (const auto& i : e.issues())
      err << program << ": error: " << i.message() << "\n";
    return kExitBadInput;
  }
}

}  // namespace quadtrack
