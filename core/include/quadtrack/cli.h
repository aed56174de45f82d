#pragma once
/// \file cli.h
/// The headless command line: parse arguments, run a scenario, write CSV and summary.
/// Kept in the core (no Qt) so that tests drive it in-process.

#include <iosfwd>
#include <string>
#include <vector>

namespace quadtrack {

/// Exit codes of the headless run.
enum ExitCode : int {
  kExitFinished = 0,
  kExitBadInput = 2,  ///< message on stderr names the field, the value and what is allowed
  kExitDiverged = 3,  ///< the CSV up to that time is still written
};

/// Usage text for --help.
std::string headlessUsage(const std::string& program);

/// True when the arguments ask for the headless path (any of --headless, --list-scenarios,
/// --dump-scenario, --help), i.e. no window is needed.
bool wantsHeadless(const std::vector<std::string>& args);

/// Runs the headless command line (args without the program name).
int runHeadless(const std::vector<std::string>& args, std::ostream& out, std::ostream& err,
                const std::string& program = "quadtrack");

}  // namespace quadtrack
