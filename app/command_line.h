#pragma once
// The one command line of both modes, parsed by one parser (CLI11): the window
// (quadtrack [--scenario X] [--run]) and the headless runs (--headless and the listings,
// --tune, --sweep). Kept out of the core (the core takes HeadlessOptions) and out of the
// window (so --help and headless runs never touch Qt).

#include <iosfwd>
#include <optional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "quadtrack/cli.h"

namespace quadtrack::app {

struct CommandLine {
  enum class Mode { kWindow, kHeadless, kHelp, kVersion };
  Mode mode = Mode::kWindow;
  HeadlessOptions headless;
  // Window mode.
  std::string scenario;  ///< --scenario (empty: the last one of the previous session)
  bool run = false;      ///< --run: start at once (implied by a capture)
  // Rendering the window without a person: run, capture, exit.
  std::string screenshot;          ///< --screenshot OUT.png: the whole window
  std::string export_3d;           ///< --export-3d OUT.png: the 3D view
  std::pair<int, int> size{0, 0};  ///< --size WxH (0: the default size)
  double at_time = -1;             ///< --at-time T (< 0: the end of the run)
  std::vector<std::string> show;   ///< --show DOCK[,DOCK]: docks raised at start (kDockNames)
};

/// The dock names of --show, in the View menu's order.
const std::vector<std::string>& dockNames();

/// Every long option of both modes ("--help", "--scenario", ...), as the parser knows them.
const std::vector<std::string>& optionNames();
/// The usage text of both modes.
std::string usage(const std::string& program);
/// "quadtrack 0.1.0".
std::string versionText();

/// Parses the arguments (without the program name). Throws InputError naming the option: an
/// unknown one (with the closest name), a missing or repeated value, an option of the other
/// mode (--csv without --headless, --run with --headless), a conflict (--tune with --sweep).
CommandLine parseCommandLine(const std::vector<std::string>& args);

/// parseCommandLine for a main(): on bad input prints every issue ("quadtrack: error: ...") to
/// `err` and returns nothing (the caller exits with kExitBadInput).
std::optional<CommandLine> parseOrReport(const std::vector<std::string>& args, std::ostream& err);
/// Runs what needs no window (--help, --version, a headless run) and returns its exit code;
/// nothing (and does nothing) for the window mode.
std::optional<int> runWithoutWindow(const CommandLine& cl);
/// SIGINT (Ctrl-C), SIGTERM and SIGHUP stop a headless command at its next step, with no output
/// changed and exit 128 + the signal (quadtrack::requestInterrupt); a second one of the same
/// kind ends the process at once (SA_RESETHAND). A signal the parent ignores stays ignored
/// (nohup's SIGHUP, a background job's SIGINT). Both mains call it before runWithoutWindow;
/// execv resets the handlers for the window program, whose own (ui/src/close_on_signals.h)
/// close the window instead.
void interruptOnSignals();
/// Why the window cannot open here, or empty: Qt aborts without a display, so say it first.
std::string missingDisplay();
/// The error for a missing display, with the headless command and xvfb-run to use instead.
std::string missingDisplayAdvice(const CommandLine& cl, const std::string& why);

}  // namespace quadtrack::app

namespace quadtrack {
/// Parses and runs a headless command line (what the tests drive in-process); the window
/// mode is refused here. Returns the exit code.
int runHeadless(const std::vector<std::string>& args, std::ostream& out, std::ostream& err,
                const std::string& program = "quadtrack");
}  // namespace quadtrack
