// The bad-value matrix: every numeric field of the registry, given hostile values in a scenario
// file and through --set, must end in one of three honest ways: exit 2 naming the field, a legal
// run whose output is finite (exit 0), or exit 3 with a reason. Never a crash (the test would
// die), never exit 0 with a non-finite number or a run that did not move, and a refused command
// never touches an existing output file.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli_helpers.h"
#include "quadtrack/parameters.h"
#include "quadtrack/scenario.h"
#include "scratch_dir.h"

using namespace quadtrack;
namespace fs = std::filesystem;

namespace {
using Outcome = testing_support::CliResult;
const auto run = testing_support::cli;
std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// The hostile values, as JSON text.
const std::vector<std::string> kValues = {"0",   "-1",    "1e308", "-1e308", "1e-308", "1e400",
                                          "NaN", "\"x\"", "null",  "[1]",    "{}"};

/// Checks one outcome against the three honest endings; returns a description of a dishonest one.
std::string judge(const Outcome& r, const std::string& field, const fs::path& csv,
                  const std::string& old_csv) {
  if (r.code == 2) {
    if (r.err.find(field) == std::string::npos && r.err.find("malformed JSON") == std::string::npos)
      return "exit 2 without naming " + field + ": " + r.err;
    if (slurp(csv) != old_csv) return "exit 2 touched the output file";
    return {};
  }
  if (r.code == 3) {
    if (r.err.find("diverged: ") == std::string::npos) return "exit 3 without a reason: " + r.err;
    return {};
  }
  if (r.code != 0) return "exit " + std::to_string(r.code) + ": " + r.err;
  // A legal run: every number of the summary finite, the state columns of the CSV finite.
  const nlohmann::json s = nlohmann::json::parse(r.out, nullptr, false);
  if (s.is_discarded()) return "exit 0 with an unreadable summary";
  if (s["status"] != "finished") return "exit 0 with status " + s["status"].dump();
  std::function<std::string(const nlohmann::json&)> finite = [&](const nlohmann::json& j) {
    if (j.is_number_float() && !std::isfinite(j.get<double>())) return std::string("non-finite");
    if (j.is_structured())
      for (const auto& v : j)
        if (auto w = finite(v); !w.empty()) return w;
    return std::string();
  };
  if (!finite(s).empty()) return "exit 0 with a non-finite summary value";
  std::istringstream lines(slurp(csv));
  std::string line;
  std::getline(lines, line);  // header
  while (std::getline(lines, line)) {
    std::istringstream cells(line);
    std::string cell;
    for (int c = 0; c < 13 && std::getline(cells, cell, ','); ++c) {
      char* end = nullptr;
      const double x = std::strtod(cell.c_str(), &end);
      if (cell.empty() || end != cell.c_str() + cell.size() || !std::isfinite(x))
        return "exit 0 with a non-finite state in the CSV: " + line.substr(0, 80);
    }
  }
  return {};
}

struct Case {
  std::string preset;
  bool in_file;
};
void PrintTo(const Case& c, std::ostream* os) {
  *os << c.preset << (c.in_file ? " in a file" : " through --set");
}
class BadValueMatrix : public ::testing::TestWithParam<Case> {};

TEST_P(BadValueMatrix, EveryNumericFieldEndsHonestly) {
  const Case& c = GetParam();
  // One folder per case and process (two suites may run at once on one machine).
  const fs::path d = testing_support::scratchDir("quadtrack_badvalues_" + c.preset +
                                                 (c.in_file ? "_file" : "_set"));
  const fs::path csv = d / "out.csv", file = d / "sc.json";
  const std::string old_csv = "an existing file\n";
  // Short runs: the matrix is about the answers, not the flights.
  Scenario base = *preset(c.preset);
  base.duration_s = std::min(base.duration_s, 0.3);
  const nlohmann::json base_json = nlohmann::json::parse(scenarioToJson(base));
  int checked = 0, refused = 0, finished = 0, diverged = 0;
  for (const ParamSpec& p : parameterRegistry()) {
    if (!p.numeric()) continue;
    for (int i = 0; i < p.size; ++i) {
      const std::string field = p.elementPath(i);
      for (const std::string& v : kValues) {
        std::ofstream(csv, std::ios::trunc) << old_csv;
        std::vector<std::string> args = {"--headless", "--csv", csv.string(), "--summary", "-"};
        if (c.in_file) {
          // The value in the file itself (NaN is no JSON: the file is malformed, as it should be).
          nlohmann::json j = base_json;
          nlohmann::json* node = &j;
          std::string rest = p.path;
          for (std::size_t dot; (dot = rest.find('.')) != std::string::npos;) {
            node = &(*node)[rest.substr(0, dot)];
            rest = rest.substr(dot + 1);
          }
          node = &(*node)[rest];
          std::string text = j.dump();
          const std::string marker = "\"@@VALUE@@\"";
          // An array written as a whole "auto" (plant.drag) becomes one "auto" per element.
          if (p.size > 1 && !node->is_array())
            *node = nlohmann::json(std::vector<std::string>(static_cast<std::size_t>(p.size),
                                                            node->get<std::string>()));
          if (p.size > 1)
            (*node)[static_cast<std::size_t>(i)] = "@@VALUE@@";
          else
            *node = "@@VALUE@@";
          text = j.dump();
          text.replace(text.find(marker), marker.size(), v);
          std::ofstream(file, std::ios::trunc) << text;
          args.insert(args.end(), {"--scenario", file.string()});
        } else {
          args.insert(args.end(),
                      {"--scenario", c.preset, "--set", "duration=" + formatNumber(base.duration_s),
                       "--set", field + "=" + v});
        }
        const Outcome r = run(args);
        const std::string bad = judge(r, field, csv, old_csv);
        EXPECT_TRUE(bad.empty()) << field << " = " << v << ": " << bad;
        ++checked;
        refused += r.code == 2;
        finished += r.code == 0;
        diverged += r.code == 3;
      }
    }
  }
  EXPECT_GT(checked, 1000);
  std::cout << c.preset << (c.in_file ? " (file)" : " (--set)") << ": " << checked
            << " cases: " << refused << " refused (exit 2), " << finished << " legal runs, "
            << diverged << " diverged (exit 3)\n";
  fs::remove_all(d);
}

INSTANTIATE_TEST_SUITE_P(ThreePresetsTwoPaths, BadValueMatrix,
                         ::testing::Values(Case{"mpc-circle", true}, Case{"mpc-circle", false},
                                           Case{"pid-combined", true}, Case{"pid-combined", false},
                                           Case{"openloop-yaw", true}, Case{"openloop-yaw", false}),
                         [](const ::testing::TestParamInfo<Case>& p) {
                           std::string n = p.param.preset + (p.param.in_file ? "_file" : "_set");
                           for (char& ch : n)
                             if (ch == '-') ch = '_';
                           return n;
                         });
}  // namespace
