// Writes the libFuzzer dictionary: every registry path and its JSON keys, the choice values,
// the command-line options (from the parser) and JSON tokens, so the fuzzers reach deep fields
// quickly.
#include <cstdio>
#include <set>
#include <string>

#include "command_line.h"
#include "quadtrack/parameters.h"

int main() {
  std::set<std::string> words = {"{",
                                 "}",
                                 "[",
                                 "]",
                                 ":",
                                 ",",
                                 "\"",
                                 "true",
                                 "false",
                                 "null",
                                 "none",
                                 "1e400",
                                 "-1",
                                 "0",
                                 "1e-308",
                                 "NaN",
                                 "=",
                                 "@10:",
                                 "\"events\"",
                                 "\"set\"",
                                 "\"t\"",
                                 "\"parameters\"",
                                 "\"path\"",
                                 "\"lower\"",
                                 "\"upper\"",
                                 "\"values\"",
                                 "\"from\"",
                                 "\"to\"",
                                 "\"steps\"",
                                 "\"log\"",
                                 "\"cost\"",
                                 "\"kind\"",
                                 "\"axes\"",
                                 "\"pso\"",
                                 "\"swarm\"",
                                 "\"iterations\"",
                                 "\"seed\"",
                                 "\"threads\"",
                                 "\"confirm_large\""};
  // The command-line options, from the parser itself.
  for (const std::string& o : quadtrack::app::optionNames())
    words.insert(o);
  for (const quadtrack::ParamSpec& p : quadtrack::parameterRegistry()) {
    const std::string path = p.path;
    words.insert(path);
    std::size_t start = 0;
    while (start < path.size()) {
      const std::size_t dot = std::min(path.find('.', start), path.size());
      words.insert("\"" + path.substr(start, dot - start) + "\"");
      start = dot + 1;
    }
    for (const std::string& c : p.choices)
      words.insert("\"" + c + "\"");
  }
  for (const std::string& w : words) {
    std::string escaped;
    for (char c : w) {
      if (c == '"' || c == '\\') escaped += '\\';
      escaped += c;
    }
    std::printf("\"%s\"\n", escaped.c_str());
  }
}
