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

#include "param_json.h"

namespace quadtrack {

std::string headlessUsage(const std::string& program) {
  return "Usage:\n"
         "  " +
         program +
         " --headless --scenario NAME|FILE.json [--duration S]\n"
         "        [--set KEY=VALUE]... [--at T:KEY=VALUE]... [--csv OUT.csv]\n"
         "        [--summary OUT.json|-]\n"
         "  " +
         program +
         " --list-scenarios\n"
         "  " +
         program +
         " --dump-scenario NAME\n"
         "\n"
         "Runs a QuadTrack scenario without a window.\n"
         "  --scenario X      a bundled preset (see --list-scenarios) or a scenario JSON file\n"
         "  --duration S      simulated time in seconds (same as --set duration=S)\n"
         "  --set KEY=VALUE   override a scenario field by its JSON path, e.g.\n"
         "                    --set mpc.dt=0.05  --set vehicle.mass=1.2  --set mpc.hc=10\n"
         "                    --set mpc.tilt_limit=none  --set mpc.reference_mode=as_printed\n"
         "                    --set mpc.Q_z=[35,5]  --set mpc.Q_xy[0]=50  --set "
         "pid.table_row=row3\n"
         "                    VALUE is JSON; a bare word is taken as a string. All --set are\n"
         "                    applied first and then validated together.\n"
         "  --at T:KEY=VALUE  a timed change: at the first controller tick at or after T\n"
         "                    seconds, e.g. --at 10:vehicle.mass=1.5 (a payload picked up);\n"
         "                    several --at with one T are one transaction\n"
         "  --csv OUT.csv     write the time series (one row per log_interval), atomically\n"
         "  --summary OUT     write the summary JSON to OUT, or to stdout with '-'\n"
         "                    (default: stdout when no --csv is given)\n"
         "  --tune SPEC       particle swarm tuning of the parameters listed in SPEC (see the\n"
         "                    README); writes the tuned scenario to --out (atomically) and the\n"
         "                    report (costs, parameters, history) to --report or stdout\n"
         "  --sweep SPEC      runs a grid of one or two parameters; one CSV row per run\n"
         "  --list-scenarios  list the bundled presets with their descriptions\n"
         "  --dump-scenario N print preset N as JSON (loadable again with --scenario)\n"
         "  --list-parameters every scenario field: path, unit, range, default, update class\n"
         "  --help            this text\n"
         "\n"
         "Exit codes: 0 finished, 2 bad input (the message names the field, the value and what\n"
         "is allowed), 3 diverged (the CSV up to that time is still written).\n";
}

bool wantsHeadless(const std::vector<std::string>& args) {
  for (const auto& a : args)
    if (a == "--headless" || a == "--list-scenarios" || a == "--dump-scenario" || a == "--help" ||
        a == "-h" || a == "--tune" || a == "--sweep" || a == "--list-parameters")
      return true;
  return false;
}

namespace {
struct Options {
  bool headless = false, list = false, help = false, list_params = false;
  std::string dump, scenario, csv, summary, tune, sweep, out, report;
  std::vector<std::string> sets;
  std::vector<std::string> ats;  ///< T:KEY=VALUE
};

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

Options parse(const std::vector<std::string>& args) {
  Options o;
  const std::vector<std::string> flags = {
      "--headless", "--scenario", "--duration",       "--set",           "--at",
      "--csv",      "--summary",  "--help",           "--tune",          "--sweep",
      "--out",      "--report",   "--list-scenarios", "--dump-scenario", "--list-parameters"};
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string a = args[i];
    std::string value;
    bool inline_value = false;
    if (a.rfind("--", 0) == 0 && a.find('=') != std::string::npos) {
      value = a.substr(a.find('=') + 1);
      a = a.substr(0, a.find('='));
      inline_value = true;
    }
    auto need = [&]() -> std::string {
      if (inline_value) return value;
      if (i + 1 >= args.size() || (args[i + 1].rfind("--", 0) == 0 && args[i + 1] != "-"))
        throw InputError({{a, "", "needs a value"}});
      return args[++i];
    };
    if (a == "--headless") {
      o.headless = true;
    } else if (a == "--help" || a == "-h") {
      o.help = true;
    } else if (a == "--list-scenarios") {
      o.list = true;
    } else if (a == "--dump-scenario") {
      o.dump = need();
    } else if (a == "--scenario") {
      o.scenario = need();
    } else if (a == "--duration") {
      o.sets.push_back("duration=" + need());
    } else if (a == "--set") {
      o.sets.push_back(need());
    } else if (a == "--at") {
      o.ats.push_back(need());
    } else if (a == "--list-parameters") {
      o.list_params = true;
    } else if (a == "--csv") {
      o.csv = need();
    } else if (a == "--summary") {
      o.summary = need();
    } else if (a == "--tune") {
      o.tune = need();
    } else if (a == "--sweep") {
      o.sweep = need();
    } else if (a == "--out") {
      o.out = need();
    } else if (a == "--report") {
      o.report = need();
    } else {
      const std::string near = closestName(a, flags);
      throw InputError(
          {{"command line", a,
            "unknown option" + (near.empty() ? std::string() : ", did you mean " + near + "?") +
                " (see --help)"}});
    }
  }
  return o;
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
  const std::string why = writeFileAtomic(o.out, scenarioToJson(best));
  if (!why.empty()) throw InputError({{"--out", o.out, "cannot be written: " + why}});
  const std::string report = tuneResultToJson(r, spec);
  if (o.report.empty() || o.report == "-") {
    out << report;
  } else {
    const std::string w = writeFileAtomic(o.report, report);
    if (!w.empty()) throw InputError({{"--report", o.report, "cannot be written: " + w}});
  }
  err << program << ": cost " << formatNumber(r.initial_cost) << " -> " << formatNumber(r.best_cost)
      << " after " << r.evaluations << " runs (" << r.penalised << " penalised); tuned scenario in "
      << o.out << "\n";
  return kExitFinished;
}

int runSweep(const Options& o, const Scenario& sc, std::ostream& err, const std::string& program) {
  if (o.csv.empty()) throw InputError({{"--csv", "", "is required with --sweep"}});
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
  const std::string why = writeFileAtomic(o.csv, sweepToCsv(spec, points));
  if (!why.empty()) throw InputError({{"--csv", o.csv, "cannot be written: " + why}});
  err << program << ": " << points.size() << " runs written to " << o.csv << "\n";
  return kExitFinished;
}
}  // namespace

int runHeadless(const std::vector<std::string>& args, std::ostream& out, std::ostream& err,
                const std::string& program) {
  try {
    const Options o = parse(args);
    if (o.help) {
      out << headlessUsage(program);
      return kExitFinished;
    }
    if (o.list) {
      for (const auto& n : presetNames()) {
        const auto p = preset(n);
        out << n << (n.size() < 18 ? std::string(18 - n.size(), ' ') : " ") << p->description
            << "\n";
      }
      return kExitFinished;
    }
    if (o.list_params) {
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

    // The simulation loop alone is timed (no file I/O).
    Simulation sim(sc);
    const auto t0 = std::chrono::steady_clock::now();
    sim.run();
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const Summary summary = summarize(sim, wall);
    const std::string json = summaryToJson(summary, sc.name);

    if (!o.csv.empty()) {
      const std::string why = writeFileAtomic(o.csv, samplesToCsv(sim.log()));
      if (!why.empty()) throw InputError({{"--csv", o.csv, "cannot be written: " + why}});
    }
    if (o.summary == "-" || (o.summary.empty() && o.csv.empty())) {
      out << json;
    } else if (!o.summary.empty()) {
      const std::string why = writeFileAtomic(o.summary, json);
      if (!why.empty()) throw InputError({{"--summary", o.summary, "cannot be written: " + why}});
    }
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
