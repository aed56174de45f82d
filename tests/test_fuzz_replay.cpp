// The fuzz targets (fuzz/harnesses.h) replayed on their seed corpus and on every input a fuzzer
// has found (fuzz/regressions/<target>/): each input must end as the harness promises (refused
// with a message, or accepted and consistent). Each input runs in a child process, so a finding
// fails this test with the file's name instead of ending the suite.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "harnesses.h"

namespace fs = std::filesystem;
using quadtrack::fuzz::Target;

namespace {
const fs::path kSource = QUADTRACK_SOURCE_DIR;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// The inputs of one target, as fuzz/run.sh builds its seed corpus: the target's own folders,
/// plus the bundled scenarios (scenario target) and tuning specs (specs target, with the two
/// selector bytes of a tuning spec against the first preset).
std::vector<std::pair<std::string, std::string>> inputsOf(const std::string& target) {
  std::vector<std::pair<std::string, std::string>> out;
  auto addFolder = [&](const fs::path& dir, const std::string& prefix) {
    if (!fs::is_directory(dir)) return;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_regular_file() && e.path().filename().string()[0] != '.') files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const fs::path& f : files)
      out.emplace_back(fs::relative(f, kSource).string(), prefix + slurp(f));
  };
  addFolder(kSource / "fuzz" / "corpus" / target, "");
  addFolder(kSource / "fuzz" / "regressions" / target, "");
  if (target == "scenario") addFolder(kSource / "resources" / "scenarios", "");
  if (target == "specs") addFolder(kSource / "resources" / "tuning", std::string(2, '\0'));
  return out;
}

class Replay : public ::testing::TestWithParam<Target> {};

TEST_P(Replay, EveryCorpusAndRegressionInputEndsAsPromised) {
  const Target t = GetParam();
  const auto inputs = inputsOf(t.name);
  ASSERT_GE(inputs.size(), 4u) << "the seed corpus of " << t.name << " is missing";
  for (const auto& [name, bytes] : inputs) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      t.run(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
      ::_exit(0);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
        << t.name << ": " << name << " is a finding (the child's stderr above says which)";
  }
}

INSTANTIATE_TEST_SUITE_P(Fuzz, Replay, ::testing::ValuesIn(quadtrack::fuzz::targets()),
                         [](const auto& param_info) { return std::string(param_info.param.name); });
}  // namespace
