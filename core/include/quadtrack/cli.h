#pragma once
/// \file cli.h
/// The headless runs behind the command line: a scenario with its overrides and timed changes,
/// a tuning, a sweep, or a listing. The options arrive parsed (app/command_line.h parses the one
/// command line of both modes); kept in the core, without Qt, so that tests drive it in-process.

#include <iosfwd>
#include <string>
#include <vector>

#include "quadtrack/scenario.h"

namespace quadtrack {

/// Exit codes of the headless run.
enum ExitCode : int {
  kExitFinished = 0,
  kExitBadInput = 2,     ///< message on stderr names the field, the value and what is allowed
  kExitDiverged = 3,     ///< the CSV up to that time is still written
  kExitNoResources = 4,  ///< out of memory or threads: no output was changed
  /// Interrupted by SIGINT (Ctrl-C); 128 + the signal, so 143 for SIGTERM: the run stopped at
  /// its next step and no output was changed (a CSV to stdout keeps the rows sent so far).
  kExitInterrupted = 130,
};

/// Asks the headless command in progress to stop (`signal_number` > 0, e.g. SIGINT): a run at
/// its next batch of ticks, a study after the runs in flight, and the command returns
/// 128 + signal_number with no output changed. Async-signal-safe (one lock-free store):
/// app/main.cpp calls it from its SIGINT and SIGTERM handlers. The first request is kept.
void requestInterrupt(int signal_number) noexcept;
/// The signal of the pending request, 0 when there is none.
int interruptSignal() noexcept;
/// Forgets the request (for a process that runs several commands, as the tests do).
void clearInterrupt() noexcept;
/// "SIGINT", "SIGTERM", "SIGHUP" or "signal N": for the messages of an interrupted command and
/// of a window closed by a signal.
std::string signalName(int sig);

/// What a headless command asks for (the command line's options, parsed).
struct HeadlessOptions {
  bool list_scenarios = false;     ///< --list-scenarios
  bool list_parameters = false;    ///< --list-parameters
  std::string dump;                ///< --dump-scenario NAME
  std::string scenario;            ///< --scenario NAME|FILE.json
  std::vector<std::string> sets;   ///< --set KEY=VALUE (and --duration S as duration=S)
  std::vector<std::string> ats;    ///< --at T:KEY=VALUE
  std::string csv, summary;        ///< --csv, --summary (OUT or "-")
  std::string tune, sweep;         ///< --tune SPEC, --sweep SPEC
  std::string out, report;         ///< --out (tuned scenario), --report (tuning report)
  std::string analyze;             ///< --analyze NAME|FILE.json: the linear analysis at hover
  std::string predictions;         ///< --predictions OUT.csv: the E-SSPC's predicted horizons
  std::string montecarlo;          ///< --montecarlo SPEC.json
  bool learn = false;              ///< --learn: fly and learn a model correction (--out)
  std::string learn_spec;          ///< --spec SPEC.json of --learn
  int shard_k = 1, shard_n = 1;    ///< --shard K/N: the runs i with i mod N = K - 1
  std::vector<std::string> merge;  ///< --merge OUT.csv SHARD.csv...: OUT first
  /// --report thesis|NAME|FILE.json --out DIR (without --tune): the document report (report.h).
  bool report_document = false;
  bool report_tuning = true;  ///< --report-tuning on|off: the thesis report's swarm section
  std::string version = "unknown", commit = "unknown";  ///< the program's, for the provenance
};

/// Adds the --at T:KEY=VALUE changes to `sc` as events, grouped by T (all changes at one instant
/// are one event, one transaction), and validates the result. Throws InputError naming each bad
/// --at.
void addTimedChanges(const std::vector<std::string>& ats, Scenario& sc);

/// Runs a headless command; returns the exit code. Messages go to `err`.
int runHeadless(const HeadlessOptions& o, std::ostream& out, std::ostream& err,
                const std::string& program = "quadtrack");

}  // namespace quadtrack
