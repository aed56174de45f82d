#pragma once
// Folders for a test's files: fresh and empty when asked for, removed when the test program
// exits, so that a run of the suite leaves nothing in the temporary folder (it used to leave a
// folder per test and process, device nodes included). Set QUADTRACK_KEEP_TEST_FILES=1 to keep
// them for a look. ctest runs each test in its own process, so "at exit" is "when the test
// ends"; children made with fork() leave with _exit() and remove nothing.
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <string>
#include <system_error>
#include <vector>

namespace quadtrack::testing_support {

/// An empty folder NAME_PID under the temporary folder (the process id: two suites may run at
/// once on one machine), removed with everything in it when the program exits.
inline std::filesystem::path scratchDir(const std::string& name) {
  struct Registry {
    std::mutex m;
    std::vector<std::filesystem::path> dirs;
    ~Registry() {
      const char* keep = std::getenv("QUADTRACK_KEEP_TEST_FILES");
      if (keep && *keep && std::string(keep) != "0") return;
      for (const std::filesystem::path& d : dirs) {
        std::error_code ec;
        std::filesystem::remove_all(d, ec);
      }
    }
  };
  static Registry registry;
  const std::filesystem::path d =
      std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
  std::error_code ec;
  std::filesystem::remove_all(d, ec);
  std::filesystem::create_directories(d);
  const std::lock_guard lock(registry.m);
  registry.dirs.push_back(d);
  return d;
}

}  // namespace quadtrack::testing_support
