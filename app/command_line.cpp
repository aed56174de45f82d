#include "command_line.h"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <ostream>

#include "quadtrack/validation.h"

namespace quadtrack::app {

namespace {
// Every option, for "did you mean": the parser knows them too, this list only names them.
const std::vector<std::string> kOptions = {"--help",          "--version",
                                           "--headless",      "--scenario",
                                           "--run",           "--duration",
                                           "--set",           "--at",
                                           "--csv",           "--summary",
                                           "--tune",          "--sweep",
                                           "--out",           "--report",
                                           "--analyze",       "--predictions",
                                           "--montecarlo",    "--shard",
                                           "--merge",         "--list-scenarios",
                                           "--dump-scenario", "--list-parameters",
                                           "--screenshot",    "--export-3d",
                                           "--size",          "--at-time",
                                           "--show",          "--report-tuning",
                                           "--learn",         "--spec"};
// Options that only the window reads (rendering it without a person).
const std::vector<std::string> kWindowOnly = {"--screenshot", "--export-3d", "--size", "--at-time",
                                              "--show"};
// Options that only a headless run reads.
const std::vector<std::string> kHeadlessOnly = {
    "--duration", "--set",    "--at",          "--csv",           "--summary",
    "--out",      "--report", "--predictions", "--report-tuning", "--spec"};

std::string optionName(const std::string& arg) {
  return arg.substr(0, arg.find('='));
}

/// --screenshot, --export-3d, --size WxH and --at-time T of the window.
template <class Given>
void parseCapture(CommandLine& c, const std::string& size, const std::string& at_time,
                  const Given& given, Issues& issues) {
  const bool capture = !c.screenshot.empty() || !c.export_3d.empty();
  if (!capture) {
    for (const char* opt : {"--size", "--at-time"})
      if (given(opt))
        issues.push_back({opt, "", "applies to --screenshot or --export-3d; give one of them"});
    return;
  }
  if (given("--screenshot") && c.screenshot.empty())
    issues.push_back({"--screenshot", "", "needs a PNG file name"});
  if (given("--export-3d") && c.export_3d.empty())
    issues.push_back({"--export-3d", "", "needs a PNG file name"});
  if (!c.screenshot.empty() && c.screenshot == c.export_3d)
    issues.push_back(
        {"--export-3d", c.export_3d, "is also the --screenshot file: give each its own"});
  if (!size.empty()) {
    int w = 0, h = 0;
    const char* first = size.data();
    const char* last = first + size.size();
    auto r = std::from_chars(first, last, w);
    bool ok = r.ec == std::errc() && r.ptr != last && (*r.ptr == 'x' || *r.ptr == 'X');
    if (ok) {
      const char* second = r.ptr + 1;
      r = std::from_chars(second, last, h);
      ok = r.ec == std::errc() && r.ptr == last && r.ptr != second;
    }
    if (!ok || w < 640 || h < 480 || w > 7680 || h > 4320)
      issues.push_back(
          {"--size", size,
           "must be WIDTHxHEIGHT in pixels, from 640x480 to 7680x4320, e.g. 1280x720"});
    else
      c.size = {w, h};
  }
  if (!at_time.empty()) {
    double t = 0;
    const auto r = std::from_chars(at_time.data(), at_time.data() + at_time.size(), t);
    if (r.ec != std::errc() || r.ptr != at_time.data() + at_time.size() || !std::isfinite(t) ||
        t < 0)
      issues.push_back({"--at-time", at_time,
                        "must be a time in seconds >= 0 (the capture is taken there, or at the "
                        "end of a shorter run)"});
    else
      c.at_time = t;
  }
  c.run = true;  // a capture runs the scenario
}
}  // namespace

const std::vector<std::string>& optionNames() {
  return kOptions;
}

const std::vector<std::string>& dockNames() {
  static const std::vector<std::string> names = {
      "scenario", "vehicle", "controller", "disturbances", "signals", "3d", "analysis", "compare"};
  return names;
}

std::string versionText() {
  return std::string("quadtrack ") + QUADTRACK_VERSION;
}

std::string usage(const std::string& program) {
  const std::string p = "  " + program;
  return "Usage:\n" + p + " [--scenario NAME|FILE.json] [--run]\n" + p +
         " --headless --scenario NAME|FILE.json [--duration S] [--set KEY=VALUE]...\n"
         "        [--at T:KEY=VALUE]... [--csv OUT.csv|-] [--summary OUT.json|-]\n"
         "        [--predictions PRED.csv]\n" +
         p + " --analyze NAME|FILE.json [--set KEY=VALUE]...\n" + p +
         " --report thesis|NAME|FILE.json --out DIR [--set KEY=VALUE]... [--report-tuning off]\n" +
         p + " --tune SPEC.json --scenario X [--set KEY=VALUE]... --out BEST.json [--report R]\n" +
         p +
         " --sweep SPEC.json --scenario X [--set KEY=VALUE]... --csv SWEEP.csv [--shard K/N]\n" +
         p +
         " --scenario X --screenshot OUT.png [--export-3d OUT3D.png] [--size WxH] [--at-time T]\n"
         "        [--show DOCK[,DOCK]]\n" +
         p +
         " --list-scenarios | --list-parameters | --dump-scenario NAME | --help | --version\n"
         "\n"
         "Fly, tune and study a simulated quadrotor tracking references with E-SSPC model\n"
         "predictive control (docs/model.md).\n"
         "\n"
         "The window (needs a display; under a virtual one: xvfb-run -a " +
         program +
         " ...):\n"
         "  --scenario X      open a bundled preset (see --list-scenarios) or a scenario file;\n"
         "                    without it, the last scenario of the previous session\n"
         "  --run             start the run at once\n"
         "  --screenshot PNG  run the scenario as fast as possible to its end (or to --at-time),\n"
         "                    save the whole window as PNG and exit (0 on success, 2 if the file\n"
         "                    cannot be written); the window opens with the default layout\n"
         "  --export-3d PNG   the same for the 3D view alone (needs OpenGL: a display or Xvfb)\n"
         "  --size WxH        the window's size for the capture, e.g. 1280x720\n"
         "  --at-time T       capture at t = T s instead of the end\n"
         "  --show D[,D]      raise these docks at start (and in a capture): scenario, vehicle,\n"
         "                    controller, disturbances, signals, 3d, analysis, compare\n"
         "\n"
         "Headless runs (no window, no Qt):\n"
         "  --headless        run the scenario without a window\n"
         "  --scenario X      a bundled preset or a scenario JSON file\n"
         "  --duration S      simulated time in seconds (same as --set duration=S)\n"
         "  --set KEY=VALUE   override a scenario field by its JSON path, e.g.\n"
         "                    --set mpc.dt=0.05  --set vehicle.mass=1.2  --set mpc.hc=10\n"
         "                    --set mpc.tilt_limit=none  --set mpc.reference_mode=as_printed\n"
         "                    --set mpc.Q_z=[35,5]  --set mpc.Q_xy[0]=50  --set "
         "pid.table_row=row3\n"
         "                    VALUE is JSON; a bare word is taken as a string. All --set are\n"
         "                    applied first and then validated together (docs/parameters.md\n"
         "                    lists every field, or --list-parameters).\n"
         "  --at T:KEY=VALUE  a timed change: at the first controller tick at or after T\n"
         "                    seconds, e.g. --at 10:vehicle.mass=1.5 (a payload picked up);\n"
         "                    several --at with one T are one transaction\n"
         "  --csv OUT.csv     write the time series (one row per log_interval), streamed to a\n"
         "                    temporary and renamed into place at the end; '-' for stdout\n"
         "  --summary OUT     write the summary JSON to OUT, or to stdout with '-'\n"
         "                    (default: stdout when no --csv is given)\n"
         "  --predictions P   write the E-SSPC's predicted positions of every MPC sample to P:\n"
         "                    rows t,j,x,y,z (j = 0..hp steps of mpc.dt ahead of t; j = 0 is\n"
         "                    the state the prediction starts from), streamed and atomic\n"
         "  --analyze X       the linear analysis of scenario X at hover, as JSON on stdout\n"
         "                    (no run): the E-SSPC's first-move gains K, closed-loop matrices,\n"
         "                    eigenvalues and stability; each PID/PD loop's gain and phase\n"
         "                    margins, crossover and closed-loop poles (docs/model.md §15);\n"
         "                    an infinite gain margin (no phase crossover) is null\n"
         "  --report thesis   Chapter 5 of the thesis regenerated as DIR/report.html (one file,\n"
         "                    figures as inline SVG) and DIR/report.pdf: every figure of\n"
         "                    5.1-5.3 from the presets, the chapter's claims checked (PASS/FAIL\n"
         "                    with the measured value), the Table 5.2 study, the particle swarm\n"
         "                    tuning (about a minute; --report-tuning off skips it), the model's\n"
         "                    corrections, and every run's scenario JSON. Deterministic apart\n"
         "                    from the date and speed line; with SOURCE_DATE_EPOCH set, byte for\n"
         "                    byte\n"
         "  --report X        the same for one scenario (a preset or a file, with its --set):\n"
         "                    plots, metrics, linear analysis, parameters and JSON\n"
         "  --out DIR         the report's folder (created when missing; both files are\n"
         "                    written atomically, together)\n"
         "  --tune SPEC       particle swarm tuning of the parameters listed in SPEC (see the\n"
         "                    README); writes the tuned scenario to --out (atomically) and the\n"
         "                    report (costs, parameters, history) to --report or stdout\n"
         "  --sweep SPEC      runs a grid of one or two parameters; one CSV row per run\n"
         "  --montecarlo SPEC N seeded runs with parameters drawn from distributions (uniform,\n"
         "                    normal, relative +-%; see the README): one CSV row per run with\n"
         "                    its values, seeds, status and metrics; the summary (p5/p50/p95 of\n"
         "                    every metric, the divergence rate with its Wilson 95 % interval)\n"
         "                    to --summary or stdout\n"
         "  --learn           fly --scenario (with its --set: plant.*, drag, wind may differ\n"
         "                    from the controller's vehicle) and seeded excitation manoeuvres,\n"
         "                    and learn the acceleration the nominal model misses (an MLP;\n"
         "                    docs/model.md §18); writes the model file to --out (atomically)\n"
         "                    for nmpc.learned_model\n"
         "  --spec SPEC       --learn's settings (seed, hidden widths, flights, epochs, ...)\n"
         "  --shard K/N       only the runs i with i mod N = K - 1 (1 <= K <= N), for splitting\n"
         "                    a --montecarlo or --sweep study over machines (the runs do not\n"
         "                    change; a sweep shard's rows carry their grid index first)\n"
         "  --merge OUT SHARDS the shards' CSVs as the unsharded study's file (byte for byte) "
         "and,\n"
         "                    for Monte Carlo, its summary recomputed (to --summary or stdout)\n"
         "  --list-scenarios  list the bundled presets with their descriptions\n"
         "  --list-parameters every scenario field: path, unit, range, default, update class\n"
         "  --dump-scenario N print preset N as JSON (loadable again with --scenario)\n"
         "  --help            this text\n"
         "  --version         the version\n"
         "\n"
         "Exit codes: 0 finished, 2 bad input (the message names the field or option, the value\n"
         "and what is allowed), 3 diverged (the CSV up to that time is still written), 4 out of\n"
         "memory or threads (no output was changed), 130 interrupted by Ctrl-C (128 + the\n"
         "signal; the run stops at its next step and no output was changed).\n";
}

CommandLine parseCommandLine(const std::vector<std::string>& args) {
  CommandLine c;
  HeadlessOptions& h = c.headless;
  // Unknown options first, with the closest name (CLI11 only says "not expected").
  for (const std::string& a : args) {
    if (a.rfind("--", 0) != 0 && a != "-h") continue;  // values, "-" and negative numbers
    const std::string name = optionName(a);
    if (name == "-h" || std::find(kOptions.begin(), kOptions.end(), name) != kOptions.end())
      continue;
    const std::string near = closestName(name, kOptions);
    throw InputError(
        {{"command line", name,
          "unknown option" + (near.empty() ? std::string() : ", did you mean " + near + "?") +
              " (see --help)"}});
  }

  CLI::App app{"quadtrack"};
  app.set_help_flag();  // our own --help text
  app.allow_extras(false);
  bool help = false, version = false, headless = false;
  std::string duration;
  app.add_flag("--help,-h", help);
  app.add_flag("--version", version);
  app.add_flag("--headless", headless);
  app.add_option("--scenario", h.scenario);
  app.add_flag("--run", c.run);
  app.add_option("--duration", duration);
  app.add_option("--set", h.sets)->allow_extra_args(false);
  app.add_option("--at", h.ats)->allow_extra_args(false);
  app.add_option("--csv", h.csv);
  app.add_option("--summary", h.summary);
  app.add_option("--tune", h.tune);
  app.add_option("--sweep", h.sweep);
  app.add_option("--out", h.out);
  app.add_option("--report", h.report);
  std::string report_tuning;
  app.add_option("--report-tuning", report_tuning);
  app.add_option("--analyze", h.analyze);
  app.add_option("--predictions", h.predictions);
  app.add_option("--montecarlo", h.montecarlo);
  app.add_flag("--learn", h.learn);
  app.add_option("--spec", h.learn_spec);
  std::string shard;
  app.add_option("--shard", shard);
  app.add_option("--merge", h.merge)->expected(1, 1 << 20);
  app.add_flag("--list-scenarios", h.list_scenarios);
  app.add_flag("--list-parameters", h.list_parameters);
  app.add_option("--dump-scenario", h.dump);
  std::string size, at_time;
  app.add_option("--screenshot", c.screenshot);
  app.add_option("--export-3d", c.export_3d);
  app.add_option("--size", size);
  app.add_option("--at-time", at_time);
  std::vector<std::string> show;
  app.add_option("--show", show)->allow_extra_args(false);
  try {
    std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 pops from the back
    app.parse(reversed);
  } catch (const CLI::ParseError& e) {
    std::string what = e.what();
    // "--scenario: At Most 1 required but received 2" reads better as:
    if (what.find("At Most 1 required") != std::string::npos)
      what = what.substr(0, what.find(':')) + ": given more than once; give it once";
    throw InputError({{"command line", "", what + " (see --help)"}});
  }
  if (help) {
    c.mode = CommandLine::Mode::kHelp;
    return c;
  }
  if (version) {
    c.mode = CommandLine::Mode::kVersion;
    return c;
  }
  if (!duration.empty()) h.sets.insert(h.sets.begin(), "duration=" + duration);
  h.version = QUADTRACK_VERSION;
  h.commit = QUADTRACK_COMMIT;

  const bool action = h.list_scenarios || h.list_parameters || !h.dump.empty() || !h.tune.empty() ||
                      !h.sweep.empty() || !h.analyze.empty() || !h.montecarlo.empty() ||
                      !h.merge.empty() || (!h.report.empty() && h.tune.empty()) || h.learn;
  Issues issues;
  auto given = [&](const std::string& opt) {
    for (const std::string& a : args)
      if (optionName(a) == opt) return true;
    return false;
  };
  if (!headless && !action) {
    // The window: headless-only options would be ignored, so they are refused.
    for (const std::string& opt : kHeadlessOnly)
      if (given(opt))
        issues.push_back({opt, "",
                          "is an option of the headless runs: add --headless (the "
                          "window reads only --scenario and --run)"});
    parseCapture(c, size, at_time, given, issues);
    for (const std::string& list : show) {
      std::size_t start = 0;
      while (start <= list.size()) {
        const std::size_t comma = std::min(list.find(',', start), list.size());
        const std::string name = list.substr(start, comma - start);
        const auto& known = dockNames();
        if (std::find(known.begin(), known.end(), name) == known.end()) {
          std::string all;
          for (const std::string& k : known)
            all += (all.empty() ? "" : ", ") + k;
          const std::string near = closestName(name, known);
          issues.push_back({"--show", name,
                            "is not a dock" +
                                (near.empty() ? std::string() : " (did you mean " + near + "?)") +
                                "; the docks are " + all});
        } else {
          c.show.push_back(name);
        }
        start = comma + 1;
      }
    }
    if (!issues.empty()) throw InputError(std::move(issues));
    c.scenario = h.scenario;
    c.mode = CommandLine::Mode::kWindow;
    return c;
  }
  for (const std::string& opt : kWindowOnly)
    if (given(opt))
      issues.push_back({opt, "", "renders the window; it cannot go with --headless or a study"});
  if (c.run) issues.push_back({"--run", "", "starts the window's run; a headless run always runs"});
  if (!h.tune.empty() && !h.sweep.empty())
    issues.push_back({"--sweep", h.sweep, "cannot go with --tune: run one study at a time"});
  if (!h.montecarlo.empty() && (!h.tune.empty() || !h.sweep.empty()))
    issues.push_back({"--montecarlo", h.montecarlo,
                      "cannot go with --tune or --sweep: run one study at a time"});
  if (h.learn && (!h.tune.empty() || !h.sweep.empty() || !h.montecarlo.empty()))
    issues.push_back(
        {"--learn", "", "cannot go with --tune, --sweep or --montecarlo: one at a time"});
  if (given("--spec") && !h.learn)
    issues.push_back({"--spec", h.learn_spec, "is the learning spec of --learn; add --learn"});
  if (given("--shard")) {
    // K/N with 1 <= K <= N <= 100000.
    const std::size_t slash = shard.find('/');
    int k = 0, n = 0;
    bool ok = slash != std::string::npos;
    if (ok) {
      const auto rk = std::from_chars(shard.data(), shard.data() + slash, k);
      const auto rn = std::from_chars(shard.data() + slash + 1, shard.data() + shard.size(), n);
      ok = rk.ec == std::errc() && rk.ptr == shard.data() + slash && rn.ec == std::errc() &&
           rn.ptr == shard.data() + shard.size() && n >= 1 && n <= 100000 && k >= 1 && k <= n;
    }
    if (!ok)
      issues.push_back(
          {"--shard", shard, "must be K/N with integers 1 <= K <= N <= 100000, e.g. 2/8"});
    else if (h.montecarlo.empty() && h.sweep.empty())
      issues.push_back(
          {"--shard", shard, "splits a study: give --montecarlo SPEC or --sweep SPEC"});
    else {
      h.shard_k = k;
      h.shard_n = n;
    }
  }
  // Options the chosen command would ignore are refused, naming what reads them.
  const bool listing = h.list_scenarios || h.list_parameters || !h.dump.empty();
  const bool study = !h.tune.empty() || !h.sweep.empty() || !h.montecarlo.empty();
  auto unused = [&](const char* opt, const char* why) {
    if (given(opt)) issues.push_back({opt, "", why});
  };
  if (given("--analyze") && h.analyze.empty())
    issues.push_back({"--analyze", "", "needs a scenario: a preset name or a JSON file"});
  if (given("--predictions") && h.predictions.empty())
    issues.push_back({"--predictions", "", "needs a CSV file name"});
  if (listing) {
    for (const char* opt : {"--scenario", "--set", "--at", "--duration", "--csv", "--summary",
                            "--out", "--report", "--tune", "--sweep", "--analyze", "--predictions"})
      unused(opt, "is not read by --list-scenarios, --list-parameters or --dump-scenario");
  } else if (!h.merge.empty()) {
    if (h.merge.size() < 2)
      issues.push_back({"--merge", h.merge.front(),
                        "needs the output and at least one shard: --merge OUT.csv SHARD.csv..."});
    for (const char* opt :
         {"--scenario", "--set", "--at", "--duration", "--csv", "--out", "--report", "--tune",
          "--sweep", "--analyze", "--predictions", "--montecarlo", "--shard"})
      unused(opt,
             "is not read by --merge (it merges the shards' CSVs; the summary may go to "
             "--summary)");
  } else if (!h.report.empty() && h.tune.empty()) {
    // The document report: --report thesis|NAME|FILE.json --out DIR.
    h.report_document = true;
    if (h.out.empty())
      issues.push_back({"--out", "",
                        "is required with --report: the folder that receives report.html and "
                        "report.pdf, e.g. --report thesis --out report/"});
    if (h.report == "thesis") {
      unused("--set", "is not read by --report thesis (it flies the bundled presets as they are)");
    } else {
      unused("--report-tuning", "applies to --report thesis (the particle swarm section)");
    }
    unused("--scenario", "is not needed with --report, which names the scenario itself");
    for (const char* opt : {"--at", "--duration", "--csv", "--summary", "--sweep", "--analyze",
                            "--predictions", "--montecarlo", "--shard"})
      unused(opt, "is not read by --report (it writes report.html and report.pdf to --out)");
    if (!report_tuning.empty()) {
      if (report_tuning == "off")
        h.report_tuning = false;
      else if (report_tuning == "on")
        h.report_tuning = true;
      else
        issues.push_back({"--report-tuning", report_tuning, "must be on or off"});
    }
  } else if (h.learn) {
    if (h.scenario.empty())
      issues.push_back({"--scenario", "", "is required with --learn: the scenario to fly"});
    if (h.out.empty())
      issues.push_back({"--out", "", "is required with --learn: the model file to write"});
    for (const char* opt : {"--at", "--csv", "--summary", "--report", "--report-tuning",
                            "--analyze", "--predictions", "--shard"})
      unused(opt, "is not read by --learn (it writes the model file to --out)");
  } else if (!h.analyze.empty()) {
    unused("--scenario", "is not needed with --analyze, which names the scenario itself");
    for (const char* opt : {"--at", "--duration", "--csv", "--summary", "--out", "--report",
                            "--tune", "--sweep", "--predictions", "--montecarlo"})
      unused(opt, "is not read by --analyze (it prints the analysis of the description; no run)");
  } else {
    if (h.tune.empty()) {
      unused("--out", "is the tuned scenario of --tune; without --tune it would be ignored");
    }
    unused("--report-tuning", "applies to --report thesis");
    if (!h.tune.empty()) unused("--csv", "is not written by --tune (see --out and --report)");
    if (study) {
      unused("--predictions", "is written by one headless run, not by a study");
      // A Monte Carlo study writes a summary, and its runs fly the timed changes too.
      if (h.montecarlo.empty()) {
        unused("--summary", "is not written by --tune or --sweep");
        unused("--at", "applies to one run; --tune and --sweep vary parameters, not timed changes");
      }
    }
  }
  if (!issues.empty()) throw InputError(std::move(issues));
  c.mode = CommandLine::Mode::kHeadless;
  return c;
}

}  // namespace quadtrack::app

namespace quadtrack {

int runHeadless(const std::vector<std::string>& args, std::ostream& out, std::ostream& err,
                const std::string& program) {
  try {
    const app::CommandLine c = app::parseCommandLine(args);
    switch (c.mode) {
      case app::CommandLine::Mode::kHelp:
        out << app::usage(program);
        return kExitFinished;
      case app::CommandLine::Mode::kVersion:
        out << app::versionText() << "\n";
        return kExitFinished;
      case app::CommandLine::Mode::kWindow:
        throw InputError({{"command line", "", "asks for the window; add --headless"}});
      case app::CommandLine::Mode::kHeadless:
        break;
    }
    return runHeadless(c.headless, out, err, program);
  } catch (const InputError& e) {
    for (const auto& i : e.issues())
      err << program << ": error: " << i.message() << "\n";
    return kExitBadInput;
  }
}

}  // namespace quadtrack

namespace quadtrack::app {

std::optional<CommandLine> parseOrReport(const std::vector<std::string>& args, std::ostream& err) {
  try {
    return parseCommandLine(args);
  } catch (const InputError& e) {
    for (const auto& i : e.issues())
      err << "quadtrack: error: " << i.message() << "\n";
    return std::nullopt;
  }
}

std::optional<int> runWithoutWindow(const CommandLine& cl) {
  switch (cl.mode) {
    case CommandLine::Mode::kHelp:
      std::cout << usage("quadtrack");
      return kExitFinished;
    case CommandLine::Mode::kVersion:
      std::cout << versionText() << "\n";
      return kExitFinished;
    case CommandLine::Mode::kHeadless:
      return runHeadless(cl.headless, std::cout, std::cerr);
    case CommandLine::Mode::kWindow:
      break;
  }
  return std::nullopt;
}

std::string missingDisplay() {
  const auto set = [](const char* v) { return std::getenv(v) && *std::getenv(v); };
  const std::string platform = set("QT_QPA_PLATFORM") ? std::getenv("QT_QPA_PLATFORM") : "";
  if (!platform.empty() && platform.rfind("xcb", 0) != 0 && platform.rfind("wayland", 0) != 0)
    return {};  // offscreen, vnc, ...: Qt needs no display server
  if (set("DISPLAY") || set("WAYLAND_DISPLAY")) return {};
  return "the window needs a display, but neither DISPLAY nor WAYLAND_DISPLAY is set";
}

std::string missingDisplayAdvice(const CommandLine& cl, const std::string& why) {
  return "quadtrack: error: " + why +
         ".\n  Run headless instead: quadtrack --headless --scenario " +
         (cl.scenario.empty() ? std::string("mpc-circle") : cl.scenario) +
         " --summary -   (see --help)\n"
         "  or open the window on a virtual display: xvfb-run -a quadtrack ...\n";
}

void interruptOnSignals() {
  struct sigaction sa {};
  sa.sa_handler = [](int sig) { quadtrack::requestInterrupt(sig); };
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESETHAND | SA_RESTART;
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction inherited {};
    if (::sigaction(sig, nullptr, &inherited) == 0 && inherited.sa_handler == SIG_IGN) continue;
    ::sigaction(sig, &sa, nullptr);
  }
}

}  // namespace quadtrack::app
