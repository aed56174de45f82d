#pragma once
// The headless command line run in-process, as the tests drive it.
#include <sstream>
#include <string>
#include <vector>

#include "command_line.h"

namespace quadtrack::testing_support {

struct CliResult {
  int code;
  std::string out, err;
};

/// Parses and runs `args` (without the program name) like `quadtrack ARGS...`.
inline CliResult cli(const std::vector<std::string>& args) {
  std::ostringstream out, err;
  const int code = runHeadless(args, out, err);
  return {code, out.str(), err.str()};
}

}  // namespace quadtrack::testing_support
