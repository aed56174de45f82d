// quadtrack: the one command users type (see --help). One parser reads the command line of both
// modes (command_line.h). This executable links the core only: --help, --version and headless
// runs never load Qt (no Qt library is even mapped). The window mode starts `quadtrack-window`,
// installed beside this binary, with the same arguments (execv: the window then is this
// process, its exit code is ours).
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include "command_line.h"

#ifdef QUADTRACK_HAVE_UI
namespace {
/// The folder of this executable (/proc/self/exe), or empty.
std::string selfFolder() {
  char buf[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return {};
  const std::string path(buf, static_cast<std::size_t>(n));
  const std::size_t slash = path.rfind('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash);
}
}  // namespace
#endif

int main(int argc, char** argv) {
  using quadtrack::app::CommandLine;
  const std::optional<CommandLine> parsed =
      quadtrack::app::parseOrReport({argv + 1, argv + argc}, std::cerr);
  if (!parsed) return quadtrack::kExitBadInput;
  const CommandLine& cl = *parsed;
  quadtrack::app::interruptOnSignals();
  if (const auto code = quadtrack::app::runWithoutWindow(cl)) return *code;
#ifdef QUADTRACK_HAVE_UI
  if (const std::string why = quadtrack::app::missingDisplay(); !why.empty()) {
    std::cerr << quadtrack::app::missingDisplayAdvice(cl, why);
    return quadtrack::kExitBadInput;
  }
  const std::string window = selfFolder() + "/quadtrack-window";
  std::vector<char*> wargv(argv, argv + argc);
  wargv.push_back(nullptr);
  ::execv(window.c_str(), wargv.data());
  const int e = errno;  // execv returns only when it failed
  std::cerr << "quadtrack: error: cannot start the window program " << window << ": "
            << std::strerror(e)
            << " (it is built beside quadtrack; headless runs need only quadtrack: --headless)\n";
  return quadtrack::kExitBadInput;
#else
  std::cerr << "quadtrack: built without the desktop front end (Qt 6 was not found); "
               "run with --headless (see --help).\n";
  return quadtrack::kExitBadInput;
#endif
}
