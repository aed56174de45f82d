#include "quadtrack/cli.h"

#include <chrono>
#include <cmath>
#include <ostream>

#include "quadtrack/metrics.h"
#include "quadtrack/output.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

namespace quadtrack {

std::string headlessUsage(const std::string& program) {
  return "Usage:\n"
         "  " +
         program +
         " --headless --scenario NAME|FILE.json [--duration S]\n"
         "        [--set KEY=VALUE]... [--csv OUT.csv] [--summary OUT.json|-]\n"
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
         "                    VALUE is JSON; a bare word is taken as a string.\n"
         "  --csv OUT.csv     write the time series (one row per log_interval), atomically\n"
         "  --summary OUT     write the summary JSON to OUT, or to stdout with '-'\n"
         "                    (default: stdout when no --csv is given)\n"
         "  --list-scenarios  list the bundled presets with their descriptions\n"
         "  --dump-scenario N print preset N as JSON (loadable again with --scenario)\n"
         "  --help            this text\n"
         "\n"
         "Exit codes: 0 finished, 2 bad input (the message names the field, the value and what\n"
         "is allowed), 3 diverged (the CSV up to that time is still written).\n";
}

bool wantsHeadless(const std::vector<std::string>& args) {
  for (const auto& a : args)
    if (a == "--headless" || a == "--list-scenarios" || a == "--dump-scenario" || a == "--help" ||
        a == "-h")
      return true;
  return false;
}

namespace {
struct Options {
  bool headless = false, list = false, help = false;
  std::string dump, scenario, csv, summary;
  std::vector<std::string> sets;
};

Options parse(const std::vector<std::string>& args) {
  Options o;
  const std::vector<std::string> flags = {
      "--headless", "--scenario", "--duration",       "--set",          "--csv",
      "--summary",  "--help",     "--list-scenarios", "--dump-scenario"};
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
    } else if (a == "--csv") {
      o.csv = need();
    } else if (a == "--summary") {
      o.summary = need();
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
    Scenario sc = loadScenario(o.scenario);
    for (const auto& s : o.sets)
      sc = applyOverride(sc, s);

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
