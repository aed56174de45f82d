// quadtrack: the headless command line today; the desktop window when ui/ is built.
#include <iostream>
#include <string>
#include <vector>

#include "quadtrack/cli.h"

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  if (quadtrack::wantsHeadless(args)) return quadtrack::runHeadless(args, std::cout, std::cerr);
  std::cerr << "quadtrack: the desktop window is not part of this build yet; "
               "run with --headless (see --help).\n";
  return quadtrack::kExitBadInput;
}
