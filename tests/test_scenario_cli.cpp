// Scenario JSON, --set overrides and the headless command line: every class of bad input
// exits 2 with a message naming the field; outputs are written atomically.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "cli_helpers.h"
#include "command_line.h"
#include "quadtrack/output.h"
#include "quadtrack/scenario.h"
#include "quadtrack/shortest_double.h"
#include "quadtrack/simulation.h"
#include "scratch_dir.h"

using namespace quadtrack;
namespace fs = std::filesystem;

namespace {
using testing_support::cli;
using testing_support::CliResult;
fs::path tempDir() {
  // One folder per test name, emptied first and removed at exit (scratch_dir.h).
  return testing_support::scratchDir(
      std::string("quadtrack_test_") +
      ::testing::UnitTest::GetInstance()->current_test_info()->name());
}
std::string readFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void writeFile(const fs::path& p, const std::string& s) {
  std::ofstream(p, std::ios::binary) << s;
}
}  // namespace

TEST(ScenarioJson, EveryPresetRoundTripsThroughJson) {
  for (const auto& name : presetNames()) {
    const Scenario s = *preset(name);
    const std::string j1 = scenarioToJson(s);
    const Scenario back = scenarioFromJson(j1);
    EXPECT_EQ(scenarioToJson(back), j1) << name;
  }
}

TEST(ScenarioJson, DumpedPresetLoadsAgainFromAFile) {
  const fs::path d = tempDir();
  const CliResult dump = cli({"--dump-scenario", "mpc-helix"});
  ASSERT_EQ(dump.code, 0);
  writeFile(d / "helix.json", dump.out);
  const CliResult run = cli({"--headless", "--scenario", (d / "helix.json").string(), "--duration",
                             "1", "--summary", "-"});
  EXPECT_EQ(run.code, 0) << run.err;
  EXPECT_EQ(nlohmann::json::parse(run.out)["status"], "finished");
}

TEST(ScenarioJson, MalformedJsonReportsLineAndColumn) {
  try {
    scenarioFromJson("{\n  \"controller\": \"mpc\",\n  \"duration\": 4,,\n}", "bad.json");
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("bad.json"), std::string::npos) << m;
    EXPECT_NE(m.find("line 3"), std::string::npos) << m;
    EXPECT_NE(m.find("column 17"), std::string::npos) << m;
  }
}

TEST(ScenarioJson, UnknownFieldSuggestsTheClosestName) {
  try {
    scenarioFromJson(R"({"controller": "mpc", "duration": 4, "vehicle": {"mas": 1.2}})");
    FAIL();
  } catch (const InputError& e) {
    ASSERT_EQ(e.issues().size(), 1u);
    EXPECT_EQ(e.issues()[0].field, "vehicle.mas");
    EXPECT_NE(e.issues()[0].allowed.find("\"mass\""), std::string::npos);
  }
}

TEST(ScenarioJson, MissingRequiredFieldAndWrongTypeAreNamed) {
  try {
    scenarioFromJson(R"({"duration": "long", "mpc": {"hp": 18.5}})");
    FAIL();
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("controller: missing required field"), std::string::npos) << m;
    EXPECT_NE(m.find("duration: got string \"long\""), std::string::npos) << m;
    EXPECT_NE(m.find("mpc.hp: got 18.5, must be an integer in [1, 500]"), std::string::npos) << m;
  }
}

TEST(ScenarioJson, TableRowsReplaceTheGains) {
  const Scenario s = applyOverride(*preset("pid-altitude"), "pid.table_row=row1");
  EXPECT_DOUBLE_EQ(s.pid.z.P, 1);
  EXPECT_DOUBLE_EQ(s.pid.z.N, 20);
  EXPECT_DOUBLE_EQ(s.pid.roll.P, 0.19);
}

TEST(Override, RequiredPathsExistAndApply) {
  Scenario s = *preset("mpc-circle");
  s = applyOverride(s, "duration=12");
  s = applyOverride(s, "vehicle.mass=1.2");
  s = applyOverride(s, "mpc.dt=0.05");
  s = applyOverride(s, "mpc.hp=20");
  s = applyOverride(s, "mpc.hc=10");
  s = applyOverride(s, "mpc.tilt_limit=none");
  s = applyOverride(s, "mpc.reference_mode=as_printed");
  s = applyOverride(s, "attitude.period=0.0005");
  s = applyOverride(s, "mpc.Q_xy[2]=55");
  EXPECT_EQ(s.duration_s, 12);
  EXPECT_EQ(s.vehicle.mass_kg, 1.2);
  EXPECT_EQ(s.mpc.dt_s, 0.05);
  EXPECT_EQ(s.mpc.hp, 20);
  EXPECT_EQ(s.mpc.hc, 10);
  EXPECT_TRUE(std::isinf(s.mpc.tilt_limit_rad));
  EXPECT_EQ(s.mpc.reference_mode, MpcReferenceMode::kAsPrinted);
  EXPECT_EQ(s.attitude.period_s, 0.0005);
  EXPECT_EQ(s.mpc.Q_xy[2], 55);
}

// One row per class of bad input: the --set, the field the message must name, and a phrase.
struct BadInput {
  std::string set;
  std::string field;
  std::string phrase;
};
void PrintTo(const BadInput& b, std::ostream* os) {
  *os << "--set " << b.set;
}
class CliBadInput : public ::testing::TestWithParam<BadInput> {};

TEST_P(CliBadInput, ExitsTwoAndNamesTheField) {
  const BadInput& b = GetParam();
  const CliResult r =
      cli({"--headless", "--scenario", "mpc-circle", "--set", b.set, "--summary", "-"});
  EXPECT_EQ(r.code, kExitBadInput) << r.err;
  EXPECT_NE(r.err.find(b.field), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(b.phrase), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
}

INSTANTIATE_TEST_SUITE_P(
    EveryClass, CliBadInput,
    ::testing::Values(
        BadInput{"vehicle.mass=\"heavy\"", "vehicle.mass", "expected a number"},  // wrong type
        BadInput{"vehicle.mass=-1", "vehicle.mass", "> 0"},                       // non-positive
        BadInput{"vehicle.mass=0", "vehicle.mass", "> 0"},
        BadInput{"vehicle.Ixx=0", "vehicle.Ixx", "> 0"},
        BadInput{"vehicle.thrust_coeff=-5e-5", "vehicle.thrust_coeff", "> 0"},
        BadInput{"mpc.hp=0", "mpc.hp", "[1, 500]"}, BadInput{"mpc.hc=0", "mpc.hc", "[1, 500]"},
        BadInput{"mpc.hc=19", "mpc.hc", "<= mpc.hp = 18"}, BadInput{"mpc.dt=0", "mpc.dt", "within"},
        BadInput{"mpc.dt=-0.1", "mpc.dt", "within"},
        BadInput{"mpc.dt=0.1005", "mpc.dt", "multiple of attitude.period"},
        BadInput{"mpc.Q_z[0]=-1", "mpc.Q_z[0]", ">= 0"},
        BadInput{"mpc.R_xy[1]=0", "mpc.R_xy[1]", "> 0"},
        BadInput{"mpc.dt=nan", "mpc.dt", "expected a number"},  // NaN
        BadInput{"vehicle.mass=1e999", "vehicle.mass", "out of the range of a double"},
        BadInput{"duration=0", "duration", "within"},
        BadInput{"duration=1e9", "duration", "within"},  // absurdly large
        BadInput{"mpc.reference_mode=zeroo", "mpc.reference_mode", "did you mean \"zero\""},
        BadInput{"mpc.tilt_limit=2", "mpc.tilt_limit", "pi/2"},
        BadInput{"vehicel.mass=2", "vehicel.mass",
                 "did you mean \"vehicle.mass\""},  // unknown field
        BadInput{"mpc.dtt=0.1", "mpc.dtt", "did you mean \"mpc.dt\""},
        BadInput{"attitude.period=0", "attitude.period", "within"},
        BadInput{"log_interval=0.0015", "log_interval", "multiple of the controller period"},
        BadInput{"mpc.Q_z=[1]", "mpc.Q_z", "array of 2 numbers"},
        BadInput{"mpc", "--set", "KEY=VALUE"},
        // Not valid UTF-8 (once an uncaught exception, exit 134): a clear error, every kind.
        BadInput{"name=\xff", "name", "valid UTF-8"},
        BadInput{"mpc.hp=\xff", "mpc.hp", "expected an integer"},
        BadInput{"vehicle.ma\xffss=1", "vehicle.ma", "did you mean \"vehicle.mass\""},
        BadInput{"mpc.Q_z[1abc]=3", "mpc.Q_z[1abc]", "bad index"},
        BadInput{"vehicle.mass[-3]=1.5", "vehicle.mass[-3]", "bad index"}),
    [](const ::testing::TestParamInfo<BadInput>& param_info) {
      std::string n = std::to_string(param_info.index) + "_";
      for (char c : param_info.param.set)
        n += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
      return n;
    });

TEST(Cli, MissingScenarioUnknownOptionAndUnknownPresetAreBadInput) {
  CliResult r = cli({"--headless"});
  EXPECT_EQ(r.code, kExitBadInput);
  EXPECT_NE(r.err.find("--scenario"), std::string::npos);
  r = cli({"--headless", "--scenario", "mpc-circle", "--csvv", "x.csv"});
  EXPECT_EQ(r.code, kExitBadInput);
  EXPECT_NE(r.err.find("did you mean --csv"), std::string::npos) << r.err;
  r = cli({"--headless", "--scenario", "mpc-circel"});
  EXPECT_EQ(r.code, kExitBadInput);
  EXPECT_NE(r.err.find("did you mean \"mpc-circle\""), std::string::npos) << r.err;
}

TEST(Cli, CsvHasTheDocumentedHeaderAndOneRowPerLogInterval) {
  const fs::path d = tempDir();
  const CliResult r = cli({"--headless", "--scenario", "mpc-circle", "--duration", "2", "--csv",
                           (d / "run.csv").string(), "--summary", (d / "sum.json").string()});
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream csv(readFile(d / "run.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line,
            "t,x,y,z,vx,vy,vz,phi,theta,psi,phi_dot,theta_dot,psi_dot,x_ref,y_ref,z_ref,phi_ref,"
            "theta_ref,psi_ref,omega1,omega2,omega3,omega4,U1,U2,U3,U4");
  int rows = 0;
  while (std::getline(csv, line))
    ++rows;
  EXPECT_EQ(rows, 201);  // 0, 0.01, ..., 2.00
  const auto sum = nlohmann::json::parse(readFile(d / "sum.json"));
  for (const char* k : {"status", "reason", "t_end", "rmse_pos", "rmse_pos_last_half", "mpc_steps",
                        "rotor_clamp_count", "wall_time_s", "realtime_factor"})
    EXPECT_TRUE(sum.contains(k)) << k;
  for (const char* k :
       {"rmse", "max_abs_error", "overshoot_pct", "settling_time_s", "sse", "sse_interval_s"})
    EXPECT_TRUE(sum["z"].contains(k)) << k;
  EXPECT_EQ(sum["mpc_steps"], 20);
}

TEST(Cli, OpenLoopRowsLeaveTheReferencesEmpty) {
  const fs::path d = tempDir();
  ASSERT_EQ(
      cli({"--headless", "--scenario", "openloop-roll", "--csv", (d / "o.csv").string()}).code, 0);
  std::istringstream csv(readFile(d / "o.csv"));
  std::string header, row;
  std::getline(csv, header);
  std::getline(csv, row);
  EXPECT_NE(row.find(",,,,,,"), std::string::npos) << row;  // six empty *_ref cells
}

TEST(Cli, DivergedRunExitsThreeAndStillWritesTheCsv) {
  const fs::path d = tempDir();
  const CliResult r =
      cli({"--headless", "--scenario", "mpc-setpoint", "--set", "mpc.tilt_limit=none", "--csv",
           (d / "div.csv").string(), "--summary", (d / "div.json").string()});
  EXPECT_EQ(r.code, kExitDiverged);
  EXPECT_NE(r.err.find("diverged"), std::string::npos);
  const auto sum = nlohmann::json::parse(readFile(d / "div.json"));
  EXPECT_EQ(sum["status"], "diverged");
  EXPECT_LT(sum["t_end"].get<double>(), 20.0);
  EXPECT_GT(readFile(d / "div.csv").size(), 1000u);
}

TEST(Cli, BadInputNeverTouchesAnExistingOutputFile) {
  const fs::path d = tempDir();
  writeFile(d / "keep.csv", "precious\n");
  const CliResult r = cli({"--headless", "--scenario", "mpc-circle", "--set", "mpc.hc=99", "--csv",
                           (d / "keep.csv").string()});
  EXPECT_EQ(r.code, kExitBadInput);
  EXPECT_EQ(readFile(d / "keep.csv"), "precious\n");
}

TEST(Cli, UnwritableOutputIsBadInputAndLeavesNoFile) {
  const CliResult r = cli({"--headless", "--scenario", "mpc-circle", "--duration", "0.5", "--csv",
                           "/nonexistent-dir/run.csv"});
  EXPECT_EQ(r.code, kExitBadInput);
  EXPECT_NE(r.err.find("--csv"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists("/nonexistent-dir/run.csv"));
}

TEST(AtomicWrite, ReplacesWholeFilesAndLeavesNoTemporaries) {
  const fs::path d = tempDir();
  EXPECT_EQ(writeFileAtomic((d / "a.txt").string(), "one"), "");
  EXPECT_EQ(writeFileAtomic((d / "a.txt").string(), "two"), "");
  EXPECT_EQ(readFile(d / "a.txt"), "two");
  EXPECT_NE(writeFileAtomic(d.string(), "x"), "");  // a directory is refused
  int files = 0;
  for (const auto& e : fs::directory_iterator(d))
    files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST(AtomicWrite, PiecesAppendedTogetherAreWrittenWholeAndInOrder) {
  // append(handle, pieces) writes them with writev, 64 a call: 150 pieces of many sizes (empty
  // ones too) come out whole and in order, into a temporary and into a FIFO.
  std::vector<std::string> pieces;
  std::string want;
  for (int i = 0; i < 150; ++i) {
    pieces.emplace_back(i % 7 == 3 ? 0 : 1 + (i * 7919) % 70000, static_cast<char>('a' + i % 26));
    want += pieces.back();
  }
  pieces.insert(pieces.begin(), 64, std::string());  // a whole first call of empty pieces
  const std::vector<std::string_view> views(pieces.begin(), pieces.end());
  const fs::path d = tempDir();
  writeFile(d / "out.csv", "old\n");
  {
    OutputTransaction t;
    std::size_t h = 0;
    ASSERT_EQ(t.open((d / "out.csv").string(), h), "");
    ASSERT_EQ(t.append(h, std::span<const std::string_view>(views)), "");
    ASSERT_EQ(t.append(h, std::span<const std::string_view>()), "");  // nothing: fine
    EXPECT_EQ(readFile(d / "out.csv"), "old\n");
    ASSERT_EQ(t.commit(), "");
  }
  EXPECT_TRUE(readFile(d / "out.csv") == want);
  // A FIFO (written in place, as a device is), read by another thread as it fills.
  const fs::path fifo = d / "pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::string got;
  std::thread reader([&] {
    std::ifstream in(fifo, std::ios::binary);
    got.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  });
  {
    OutputTransaction t;
    std::size_t h = 0;
    ASSERT_EQ(t.open(fifo.string(), h), "");
    EXPECT_EQ(t.append(h, std::span<const std::string_view>(views)), "");
    EXPECT_EQ(t.commit(), "");
  }
  reader.join();
  EXPECT_TRUE(got == want) << got.size() << " of " << want.size() << " bytes";
}

TEST(AtomicWrite, AStreamFlushedWhileItIsWrittenHasEveryByteAndReplacesTheTargetAtCommit) {
  // A streamed file is flushed to the device every 2 MB by a thread of its own (DataSyncer,
  // output.cpp) while the appends go on from two threads in turn, as the CSV's writers do; the
  // bytes, the old file until the commit and the absence of temporaries are what count.
  const fs::path d = tempDir();
  writeFile(d / "big.csv", "old\n");
  std::string want;
  {
    OutputTransaction t;
    std::size_t h = 0;
    ASSERT_EQ(t.open((d / "big.csv").string(), h), "");
    std::mutex turn;  // the appends are never concurrent, but come from either thread
    auto appendPieces = [&](int first) {
      for (int i = first; i < 160; i += 2) {
        std::lock_guard lock(turn);
        std::string piece(40000 + 37 * i, static_cast<char>('a' + i % 26));
        want += piece;
        ASSERT_EQ(t.append(h, piece), "");
      }
    };
    std::thread other(appendPieces, 1);
    appendPieces(0);
    other.join();
    EXPECT_EQ(readFile(d / "big.csv"), "old\n");  // untouched until the commit
    ASSERT_GT(want.size(), 6u << 20);             // several flushes' worth
    ASSERT_EQ(t.commit(), "");
  }
  EXPECT_TRUE(readFile(d / "big.csv") == want);
  int files = 0;
  for (const auto& e : fs::directory_iterator(d))
    files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST(Cli, HelpAndListScenarios) {
  CliResult r = cli({"--help"});
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("--set KEY=VALUE"), std::string::npos);
  r = cli({"--list-scenarios"});
  EXPECT_EQ(r.code, 0);
  for (const auto& n : presetNames())
    EXPECT_NE(r.out.find(n), std::string::npos) << n;
}

TEST(CommandLine, OneParserForBothModes) {
  // --help documents the window mode too; --version answers without a scenario.
  CliResult r = cli({"--help"});
  EXPECT_EQ(r.code, kExitFinished);
  EXPECT_NE(r.out.find("quadtrack [--scenario NAME|FILE.json] [--run]"), std::string::npos);
  EXPECT_NE(r.out.find("--at T:KEY=VALUE"), std::string::npos);
  r = cli({"--version"});
  EXPECT_EQ(r.code, kExitFinished);
  EXPECT_EQ(r.out.rfind("quadtrack ", 0), 0u) << r.out;
  // A repeated value, options of the other mode and conflicting studies are refused.
  struct Case {
    std::vector<std::string> args;
    const char* phrase;
  };
  for (const Case& c :
       {Case{{"--headless", "--scenario", "mpc-circle", "--scenario", "pid-roll"},
             "more than once"},
        Case{{"--headless", "--scenario", "mpc-circle", "--csv", "a", "--csv", "b"},
             "more than once"},
        Case{{"--scenario", "mpc-circle", "--csv", "x.csv"}, "add --headless"},
        Case{{"--headless", "--scenario", "mpc-circle", "--run"}, "--run"},
        Case{{"--tune", "a.json", "--sweep", "b.json", "--scenario", "mpc-circle"},
             "cannot go with --tune"},
        Case{{"--headless", "--scenario"}, "--scenario"},
        Case{{"--headless", "--scenario", "mpc-circle", "--out", "x.json"}, "without --tune"},
        Case{{"--list-scenarios", "--csv", "x.csv"}, "is not read by --list-scenarios"},
        Case{{"--sweep", "s.json", "--scenario", "mpc-circle", "--summary", "-"},
             "not written by --tune or --sweep"},
        Case{{"--headless", "--scenrio", "x"}, "did you mean --scenario"}}) {
    r = cli(c.args);
    EXPECT_EQ(r.code, kExitBadInput) << c.args.back();
    EXPECT_NE(r.err.find(c.phrase), std::string::npos) << r.err;
  }
  // Inline values and "-" for stdout still work.
  r = cli({"--headless", "--scenario=mpc-circle", "--duration=0.5", "--summary", "-"});
  EXPECT_EQ(r.code, kExitFinished) << r.err;
  EXPECT_NE(r.out.find("\"t_end\": 0.5"), std::string::npos) << r.out;
}

TEST(CommandLine, CaptureOptionsOfTheWindow) {
  // --screenshot and --export-3d render the window without a person: they imply --run and take
  // --size WxH and --at-time T; the parser checks every value before Qt starts.
  using app::CommandLine;
  CommandLine c = app::parseCommandLine(
      {"--scenario", "pid-roll", "--screenshot", "w.png", "--size", "1280x720", "--at-time", "5"});
  EXPECT_EQ(c.mode, CommandLine::Mode::kWindow);
  EXPECT_TRUE(c.run);
  EXPECT_EQ(c.screenshot, "w.png");
  EXPECT_EQ(c.size, std::make_pair(1280, 720));
  EXPECT_EQ(c.at_time, 5.0);
  c = app::parseCommandLine({"--export-3d", "v.png"});
  EXPECT_EQ(c.export_3d, "v.png");
  EXPECT_EQ(c.size, std::make_pair(0, 0));
  EXPECT_LT(c.at_time, 0);
  struct Case {
    std::vector<std::string> args;
    const char* phrase;
  };
  for (const Case& k :
       {Case{{"--screenshot", "a.png", "--size", "10x10"},
             "--size: got 10x10, must be WIDTHxHEIGHT"},
        Case{{"--screenshot", "a.png", "--size", "1280"}, "--size: got 1280"},
        Case{{"--screenshot", "a.png", "--size", "1280x720x3"}, "--size: got 1280x720x3"},
        Case{{"--screenshot", "a.png", "--at-time", "-1"}, "--at-time: got -1, must be a time"},
        Case{{"--screenshot", "a.png", "--at-time", "nan"}, "--at-time: got nan"},
        Case{{"--size", "1280x720"}, "applies to --screenshot or --export-3d"},
        Case{{"--screenshot", "a.png", "--export-3d", "a.png"}, "is also the --screenshot file"},
        Case{{"--headless", "--scenario", "pid-roll", "--screenshot", "a.png"},
             "cannot go with --headless"}}) {
    const CliResult r = cli(k.args);
    EXPECT_EQ(r.code, kExitBadInput) << k.args.back();
    EXPECT_NE(r.err.find(k.phrase), std::string::npos) << r.err;
  }
}

namespace {
/// Files in `d` whose name marks a temporary of ours (".NAME.tmp-...").
int litter(const fs::path& d) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(d))
    n += e.path().filename().string().find(".tmp-") != std::string::npos;
  return n;
}
}  // namespace

TEST(Outputs, AFailingOutputLeavesEveryOtherOutputUntouched) {
  const fs::path d = tempDir();
  std::ofstream(d / "keep.csv") << "old csv\n";
  fs::create_directories(d / "adir");
  // The summary cannot be written (a directory): refused before the run, the CSV untouched.
  const CliResult r = cli({"--headless", "--scenario", "mpc-circle", "--duration", "0.5", "--csv",
                           (d / "keep.csv").string(), "--summary", (d / "adir").string()});
  EXPECT_EQ(r.code, kExitBadInput);
  EXPECT_NE(r.err.find("--summary"), std::string::npos) << r.err;
  EXPECT_EQ(readFile(d / "keep.csv"), "old csv\n");
  EXPECT_EQ(litter(d), 0);
  // One file for two outputs is refused (the summary would overwrite the CSV).
  const CliResult same = cli({"--headless", "--scenario", "mpc-circle", "--duration", "0.5",
                              "--csv", (d / "x").string(), "--summary", (d / "x").string()});
  EXPECT_EQ(same.code, kExitBadInput);
  EXPECT_NE(same.err.find("its own file"), std::string::npos) << same.err;
  EXPECT_FALSE(fs::exists(d / "x"));
  // A folder that does not exist is named before any work.
  const CliResult missing = cli({"--headless", "--scenario", "mpc-circle", "--csv",
                                 (d / "no" / "such" / "out.csv").string()});
  EXPECT_EQ(missing.code, kExitBadInput);
  EXPECT_NE(missing.err.find("does not exist"), std::string::npos) << missing.err;
  // Success writes both and leaves no temporary behind.
  const CliResult ok = cli({"--headless", "--scenario", "mpc-circle", "--duration", "0.5", "--csv",
                            (d / "keep.csv").string(), "--summary", (d / "s.json").string()});
  ASSERT_EQ(ok.code, kExitFinished) << ok.err;
  EXPECT_EQ(readFile(d / "keep.csv").rfind("t,x,y,z", 0), 0u);
  EXPECT_NE(readFile(d / "s.json").find("\"finished\""), std::string::npos);
  EXPECT_EQ(litter(d), 0);
}

TEST(Outputs, TuningChecksItsOutputsBeforeItTunes) {
  const fs::path d = tempDir();
  std::ofstream(d / "spec.json")
      << R"({"parameters": [{"path": "pid.z.P", "lower": 0.1, "upper": 2}],
            "pso": {"swarm": 4, "iterations": 1}})";
  fs::create_directories(d / "adir");
  const CliResult r = cli({"--tune", (d / "spec.json").string(), "--scenario", "pid-altitude",
                           "--out", (d / "adir").string()});
  EXPECT_EQ(r.code, kExitBadInput);
  EXPECT_NE(r.err.find("--out"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("tuning ["), std::string::npos) << "no progress: it did not tune first";
}

TEST(Outputs, ADeviceIsWrittenInPlaceNeverReplaced) {
  // As root a rename onto /dev/null would replace the machine's null device; use a node of our
  // own with the same numbers (char 1:3) and check it is still a device afterwards.
  const fs::path d = tempDir();
  const fs::path node = d / "null";
  if (::mknod(node.c_str(), S_IFCHR | 0666, makedev(1, 3)) != 0)
    GTEST_SKIP() << "mknod needs root: " << std::strerror(errno);
  const CliResult r = cli({"--headless", "--scenario", "mpc-circle", "--duration", "0.2", "--csv",
                           node.string(), "--summary", "-"});
  EXPECT_EQ(r.code, kExitFinished) << r.err;
  struct stat st {};
  ASSERT_EQ(::stat(node.c_str(), &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode)) << "the device node was replaced by a file";
  EXPECT_EQ(litter(d), 0);
}

TEST(Outputs, AFullDiskSaysSoAndKeepsTheOldFile) {
  // Small tmpfs mounts (need root; skipped otherwise). The 40 s circle's CSV is ~2.0 MB
  // (4 001 rows of ~500 bytes).
  for (const char* size : {"64k", "1536k"}) {
    SCOPED_TRACE(size);
    const fs::path d = tempDir() / "tiny";
    fs::create_directories(d);
    if (::mount("tmpfs", d.c_str(), "tmpfs", 0, ("size=" + std::string(size)).c_str()) != 0)
      GTEST_SKIP() << "cannot mount a tmpfs here: " << std::strerror(errno);
    std::ofstream(d / "out.csv") << "old\n";
    const CliResult r =
        cli({"--headless", "--scenario", "mpc-circle", "--csv", (d / "out.csv").string()});
    EXPECT_EQ(r.code, kExitBadInput);
    if (std::string(size) == "64k") {
      // Far too small: refused before the run, with the size it would need.
      EXPECT_NE(r.err.find("needs about 2.1 MB (4001 rows) but its folder has"), std::string::npos)
          << r.err;
    } else {
      // Looks as if it could fit: the disk fills during the run, and the write says so.
      EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
    }
    EXPECT_EQ(readFile(d / "out.csv"), "old\n");
    EXPECT_EQ(litter(d), 0);
    ::umount(d.c_str());
  }
}

TEST(Outputs, ADiskThatFillsWhileTheRowsStreamStopsTheRunAndKeepsTheOldFiles) {
  // At log_interval = 0.001 the circle's ~20 MB of CSV stream through the formatters in ~160
  // batches, some formatted by the simulation's thread and waiting for their turn at the file
  // (csv_stream.h, CsvStreamWriter) when a 12 MB tmpfs fills: the run stops with the write's error,
  // neither the CSV nor the summary changes, nothing is left behind, and no thread waits forever.
  const fs::path d = tempDir() / "twelve";
  fs::create_directories(d);
  if (::mount("tmpfs", d.c_str(), "tmpfs", 0, "size=12m") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here: " << std::strerror(errno);
  std::ofstream(d / "out.csv") << "old\n";
  std::ofstream(d / "out.json") << "{}\n";
  const CliResult r =
      cli({"--headless", "--scenario", "mpc-circle", "--set", "log_interval=0.001", "--csv",
           (d / "out.csv").string(), "--summary", (d / "out.json").string()});
  EXPECT_EQ(r.code, kExitBadInput);
  EXPECT_NE(r.err.find("--csv: got " + (d / "out.csv").string() + ", cannot be written: "),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("(no output was changed)"), std::string::npos) << r.err;
  EXPECT_EQ(readFile(d / "out.csv"), "old\n");
  EXPECT_EQ(readFile(d / "out.json"), "{}\n");
  EXPECT_EQ(litter(d), 0);
  ::umount(d.c_str());
}

namespace {
/// A device that fails its flushes from the second on (the first 2 MB reach it), with the
/// errno a failing disk gives; restored when the test ends, passed or not.
std::atomic<int> g_flushes{0};
int failingFlush(int) {
  if (g_flushes.fetch_add(1) == 0) return 0;
  errno = EIO;
  return -1;
}
struct FailingFlushes {
  FailingFlushes() {
    g_flushes = 0;
    detail::setDataSyncForTesting(failingFlush);
  }
  ~FailingFlushes() { detail::setDataSyncForTesting(nullptr); }
  FailingFlushes(const FailingFlushes&) = delete;
  FailingFlushes& operator=(const FailingFlushes&) = delete;
};
}  // namespace

TEST(AtomicWrite, AFlushThatFailsWhileTheStreamIsWrittenStopsTheAppendsAndFailsTheCommit) {
  // The flushing thread (DataSyncer, output.cpp) is the only one that sees a writeback error
  // reported once per open file: the next append must return it (the writers stop, as on a full
  // disk), and so must the commit, with the file and the errno; the target keeps its old bytes.
  // Without the syncer's error the commit's own fsync succeeds here, so a commit that ignored
  // it would pass the write.
  const fs::path d = tempDir();
  writeFile(d / "big.csv", "old\n");
  const std::string expected =
      "writing '" + (d / "big.csv").string() + "' failed: " + std::strerror(EIO);
  FailingFlushes failing;
  {
    OutputTransaction t;
    std::size_t h = 0;
    ASSERT_EQ(t.open((d / "big.csv").string(), h), "");
    std::string why;
    for (int i = 0; i < 110 && why.empty(); ++i)  // ~4.4 MB: the second flush is requested
      why = t.append(h, std::string(40000, static_cast<char>('a' + i % 26)));
    // The flush runs on its own thread: appends go on until one reports it (5 s at most).
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (why.empty() && std::chrono::steady_clock::now() < give_up)
      why = t.append(h, "x");
    EXPECT_EQ(why, expected);
    EXPECT_EQ(t.commit(), expected);
  }
  EXPECT_EQ(g_flushes.load(), 2);  // the failing flush was the last
  EXPECT_EQ(readFile(d / "big.csv"), "old\n");
  int files = 0;
  for (const auto& e : fs::directory_iterator(d))
    files += e.is_regular_file();
  EXPECT_EQ(files, 1);  // no temporary left
}

TEST(Outputs, ADeviceThatFailsItsFlushesDuringAStreamedRunChangesNoOutput) {
  // The same through the command line: the 0.001 s circle's ~20 MB flushed every 2 MB, the
  // second flush failing: the run stops with the file and the device's error (the --csv's,
  // from a later write, or the commit's when the run ended first), and neither the CSV nor the
  // summary changes.
  const fs::path d = tempDir();
  std::ofstream(d / "out.csv") << "old\n";
  std::ofstream(d / "out.json") << "{}\n";
  FailingFlushes failing;
  const CliResult r =
      cli({"--headless", "--scenario", "mpc-circle", "--set", "log_interval=0.001", "--csv",
           (d / "out.csv").string(), "--summary", (d / "out.json").string()});
  EXPECT_EQ(r.code, kExitBadInput);
  EXPECT_NE(r.err.find("writing '" + (d / "out.csv").string() + "' failed: " + std::strerror(EIO)),
            std::string::npos)
      << r.err;
  EXPECT_EQ(readFile(d / "out.csv"), "old\n");
  EXPECT_EQ(readFile(d / "out.json"), "{}\n");
  EXPECT_EQ(litter(d), 0);
}

TEST(Outputs, AKillDuringTheWriteLeavesTheOldFileAndNoLitter) {
  // The real binary writes a 60 MB CSV; it is killed (SIGKILL) at several instants of its life,
  // some of them inside the final write. The old file must survive whole, with no temporary.
  const fs::path d = tempDir();
  const fs::path out = d / "big.csv";
  std::ofstream(out) << "old\n";
  for (int delay_ms : {20, 150, 400, 700, 1000, 1300}) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::execl(QUADTRACK_BINARY, QUADTRACK_BINARY, "--headless", "--scenario", "mpc-circle",
              "--duration", "1200", "--csv", out.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    ::usleep(static_cast<useconds_t>(delay_ms) * 1000);
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    const std::string now = readFile(out);
    EXPECT_TRUE(now == "old\n" || now.rfind("t,x,y,z", 0) == 0) << "after " << delay_ms << " ms";
    if (WIFEXITED(status)) {
      // It finished before the kill: the new file is whole.
      EXPECT_EQ(WEXITSTATUS(status), 0);
      EXPECT_EQ(now.back(), '\n');
    }
    EXPECT_EQ(litter(d), 0) << "after " << delay_ms << " ms";
  }
}

TEST(Interrupt, ARequestedInterruptStopsEachKindOfCommandAndChangesNoOutput) {
  // requestInterrupt is what the binary's SIGINT/SIGTERM handlers call (app/main.cpp). Asked
  // before the command starts, each stops at its first check: exit 128 + the signal, a message
  // that says where and that no output was changed, the old files as they were, no temporary.
  const fs::path d = tempDir();
  std::ofstream(d / "out.csv") << "old\n";
  std::ofstream(d / "mc.json")
      << R"({"runs": 40, "seed": 1, "parameters": [{"path": "vehicle.mass", )"
      << R"("distribution": "relative", "percent": 10}]})";
  std::ofstream(d / "sweep.json")
      << R"({"parameters": [{"path": "mpc.hp", "from": 10, "to": 20, "steps": 6}]})";
  struct Case {
    std::vector<std::string> args;
    int signal;
    std::string says;
  };
  const std::string csv = (d / "out.csv").string();
  const std::vector<Case> cases = {
      {{"--headless", "--scenario", "mpc-circle", "--csv", csv},
       SIGINT,
       "interrupted (SIGINT) at t = 0 s of 40 s: no output was changed"},
      {{"--headless", "--scenario", "mpc-circle", "--csv", csv, "--summary", "-"},
       SIGTERM,
       "interrupted (SIGTERM) at t = 0 s of 40 s: no output was changed"},
      {{"--headless", "--montecarlo", (d / "mc.json").string(), "--scenario", "mpc-circle", "--csv",
        csv},
       SIGINT,
       "interrupted (SIGINT) after 0 of 40 runs: no output was changed"},
      {{"--headless", "--sweep", (d / "sweep.json").string(), "--scenario", "mpc-circle", "--csv",
        csv},
       SIGINT,
       "interrupted (SIGINT) after 0 of 6 runs: no output was changed"}};
  for (const Case& c : cases) {
    requestInterrupt(c.signal);
    const CliResult r = cli(c.args);
    clearInterrupt();
    EXPECT_EQ(r.code, 128 + c.signal) << r.err;
    EXPECT_NE(r.err.find(c.says), std::string::npos) << r.err;
    EXPECT_EQ(readFile(d / "out.csv"), "old\n");
    EXPECT_EQ(litter(d), 0);
  }
  EXPECT_EQ(kExitInterrupted, 128 + SIGINT);
  // The first request is kept; cleared, a command runs to its end.
  requestInterrupt(SIGTERM);
  requestInterrupt(SIGINT);
  EXPECT_EQ(interruptSignal(), SIGTERM);
  clearInterrupt();
  EXPECT_EQ(cli({"--headless", "--scenario", "mpc-circle", "--csv", csv}).code, 0);
  EXPECT_EQ(readFile(d / "out.csv").rfind("t,x,y,z", 0), 0u);
}

TEST(Interrupt, CtrlCStopsARunningBinaryCleanlyAndASignalItsParentIgnoresIsIgnored) {
  // The real binary, a 1e5 s run streaming to a CSV, gets SIGINT (as Ctrl-C sends it) while it
  // runs: it stops at its next batch with exit 130 (not death by the signal), says so, and the
  // old file stays, with no temporary beside it.
  const fs::path d = tempDir();
  const fs::path out = d / "long.csv", log = d / "stderr.txt";
  std::ofstream(out) << "old\n";
  auto start = [&](bool ignore_sigint) {
    // Ignored from before the fork (as a background job's or nohup's parent does), so that no
    // signal can come between the fork and the child's exec; this process's own is restored.
    struct sigaction ignore {
    }, kept{};
    ignore.sa_handler = SIG_IGN;
    if (ignore_sigint) ::sigaction(SIGINT, &ignore, &kept);
    const pid_t pid = ::fork();
    if (ignore_sigint && pid != 0) ::sigaction(SIGINT, &kept, nullptr);
    if (pid == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 2);
      ::execl(QUADTRACK_BINARY, QUADTRACK_BINARY, "--headless", "--scenario", "mpc-circle",
              "--duration", ignore_sigint ? "2000" : "100000", "--csv", out.c_str(),
              static_cast<char*>(nullptr));
      ::_exit(127);
    }
    return pid;
  };
  pid_t pid = start(false);
  ASSERT_GT(pid, 0);
  // Into the run: its first line ("... s of flight ...") comes after the handlers are set
  // (a sanitizer build on a loaded machine may take far longer to start than ~5 ms).
  const auto intoTheRun = [&] {
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (readFile(log).find("of flight") == std::string::npos &&
           std::chrono::steady_clock::now() < give_up)
      ::usleep(5 * 1000);
  };
  intoTheRun();
  ::usleep(50 * 1000);
  ::kill(pid, SIGINT);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << "died by signal "
                                 << (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  EXPECT_EQ(WEXITSTATUS(status), 130);
  const std::string said = readFile(log);
  EXPECT_NE(said.find("interrupted (SIGINT) at t = "), std::string::npos) << said;
  EXPECT_NE(said.find("s of 1e+05 s: no output was changed"), std::string::npos) << said;
  EXPECT_EQ(readFile(out), "old\n");
  EXPECT_EQ(litter(d), 0);

  // Started with SIGINT ignored, the run ignores it too and finishes (a 2000 s run, ~0.5 s).
  fs::remove(log);
  pid = start(true);
  ASSERT_GT(pid, 0);
  intoTheRun();
  ::kill(pid, SIGINT);
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << readFile(log);
  EXPECT_EQ(readFile(out).rfind("t,x,y,z", 0), 0u);
}

TEST(ScenarioJson, DuplicateKeysHugeNumbersAndFoldersAreNamed) {
  auto message = [](const std::string& text) {
    try {
      scenarioFromJson(text);
      return std::string("accepted");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
  };
  // nlohmann keeps the last of two equal keys silently: refused, naming the field.
  std::string m =
      message(R"({"controller": "mpc", "duration": 5, "vehicle": {"mass": 1, "mass": 2}})");
  EXPECT_NE(m.find("vehicle.mass: is given twice"), std::string::npos) << m;
  // A literal a double cannot hold names its field (was a raw json.exception.out_of_range.406).
  m = message(R"({"controller": "mpc", "duration": 5, "vehicle": {"mass": 1e400}})");
  EXPECT_NE(m.find("vehicle.mass: got 1e400, is out of the range of a double"), std::string::npos)
      << m;
  m = message(R"({"controller": "mpc", "duration": 5, "mpc": {"Q_z": [1, -1e999]}})");
  EXPECT_NE(m.find("mpc.Q_z[1]"), std::string::npos) << m;
  // Syntax errors keep their line and column.
  m = message("{\n  \"controller\": \"mpc\",\n  \"duration\": }");
  EXPECT_NE(m.find("line 3, column 15"), std::string::npos) << m;
  const CliResult r = cli({"--headless", "--scenario", fs::temp_directory_path().string()});
  EXPECT_EQ(r.code, kExitBadInput);
  EXPECT_NE(r.err.find("is a directory"), std::string::npos) << r.err;
}

namespace {
/// Peak resident memory [kB] of the real binary running `args` (wait4's rusage of the child).
long peakRssKb(const std::vector<std::string>& args, int& exit_code) {
  std::vector<char*> argv{const_cast<char*>(QUADTRACK_BINARY)};
  for (const std::string& a : args)
    argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int devnull = ::open("/dev/null", O_WRONLY);
    ::dup2(devnull, 2);
    ::execv(QUADTRACK_BINARY, argv.data());
    ::_exit(127);
  }
  int status = 0;
  struct rusage ru {};
  ::wait4(pid, &status, 0, &ru);
  exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return ru.ru_maxrss;
}
}  // namespace

TEST(Outputs, AHeadlessRunsMemoryDoesNotGrowWithItsDuration) {
  // 20 s and 200 s of the circle logged every millisecond (20 001 and 200 001 rows, ~10 and
  // ~100 MB of CSV): the CSV is streamed and the metrics are computed on the fly, so the peak
  // memory is the same up to the chunk buffers. Holding the series, the longer run would need
  // ~45 MB more for the samples alone (180 000 x 216 bytes) and ~90 MB for the CSV text.
  const fs::path d = tempDir();
  long peak[2] = {0, 0};
  int i = 0;
  for (const char* duration : {"20", "200"}) {
    int code = -1;
    peak[i++] = peakRssKb({"--headless", "--scenario", "mpc-circle", "--duration", duration,
                           "--set", "log_interval=0.001", "--set", "sse_interval=0.001", "--csv",
                           (d / "long.csv").string(), "--summary", (d / "long.json").string()},
                          code);
    EXPECT_EQ(code, 0) << duration;
  }
  EXPECT_LT(peak[1] - peak[0], 8 * 1024)
      << "20 s: " << peak[0] << " kB, 200 s: " << peak[1] << " kB";
  // The file is whole: a header and one row per millisecond.
  std::ifstream in(d / "long.csv");
  long lines = 0;
  for (std::string line; std::getline(in, line);)
    ++lines;
  EXPECT_EQ(lines, 200002);
  fs::remove(d / "long.csv");
}

TEST(Outputs, TheCsvStreamsToStdoutWithADashAndEqualsTheFile) {
  const fs::path d = tempDir();
  const CliResult to_file = cli({"--headless", "--scenario", "pid-roll", "--csv",
                                 (d / "roll.csv").string(), "--summary", (d / "s.json").string()});
  ASSERT_EQ(to_file.code, 0) << to_file.err;
  const CliResult to_stdout = cli({"--headless", "--scenario", "pid-roll", "--csv", "-",
                                   "--summary", (d / "s2.json").string()});
  ASSERT_EQ(to_stdout.code, 0) << to_stdout.err;
  EXPECT_EQ(to_stdout.out, readFile(d / "roll.csv"));
  // The size is stated up front, on stderr (pid-roll: 20 s every 0.01 s).
  EXPECT_NE(to_stdout.err.find("pid-roll: 20 s of flight, 2001 rows every 0.01 s, about"),
            std::string::npos)
      << to_stdout.err;
  EXPECT_NE(to_stdout.err.find("of CSV to stdout"), std::string::npos) << to_stdout.err;
  // Both on stdout would interleave: refused before the run, naming both options.
  const CliResult both =
      cli({"--headless", "--scenario", "pid-roll", "--csv", "-", "--summary", "-"});
  EXPECT_EQ(both.code, kExitBadInput);
  EXPECT_NE(both.err.find("--summary: got -, and --csv - cannot both go to stdout"),
            std::string::npos)
      << both.err;
  EXPECT_TRUE(both.out.empty());
}

TEST(Outputs, TheStreamedCsvFormattedInParallelEqualsTheSequentialOne) {
  // The headless CSV is formatted by several threads, a batch each, and written in batch
  // order (csv_stream.h, CsvStreamWriter). At log_interval = 0.001 the 20 s roll step makes
  // 20001 rows: ~80 batches over the helpers and the simulation's thread, one write each, so any
  // batch out of order, lost or doubled shows as a byte difference against the one-thread
  // format of the stored run.
  const fs::path d = tempDir();
  const CliResult r =
      cli({"--headless", "--scenario", "pid-roll", "--set", "log_interval=0.001", "--csv",
           (d / "roll.csv").string(), "--summary", (d / "s.json").string()});
  ASSERT_EQ(r.code, 0) << r.err;
  Scenario sc = *preset("pid-roll");
  sc.log_interval_s = 0.001;
  Simulation sim(sc);
  sim.run();
  ASSERT_EQ(sim.log().size(), 20001u);
  const std::string sequential = samplesToCsv(sim.log(), CsvColumns::forRun(sc));
  const std::string streamed = readFile(d / "roll.csv");
  EXPECT_EQ(streamed.size(), sequential.size());
  EXPECT_TRUE(streamed == sequential) << "the streamed CSV differs from the sequential format";
}

TEST(Outputs, TheRowWriterWritesTheBytesOfFormattingEveryCell) {
  // CsvRowWriter copies a cell's text from the row before when its value has the same bits;
  // appendCsvRow formats every cell. The same bytes for rows in order (a run
  // at log_interval = 0.001, where 19 % of the circle's cells repeat), with every extra column
  // on (zeros: all repeats), for rows out of order through one writer (its texts carried over
  // from other rows), and for the values a bit comparison must tell apart: +0 and -0, a NaN
  // (an empty cell) before and after numbers, NaNs of other bits, neighbouring doubles.
  const CsvColumns all{true, true, true};
  Scenario sc = *preset("mpc-circle");
  sc.duration_s = 4;
  sc.log_interval_s = 0.001;
  Simulation sim(sc);
  sim.run();
  std::vector<Sample> rows = sim.log();
  ASSERT_EQ(rows.size(), 4001u);
  // The copies are exercised: the attitude references change at the E-SSPC's samples only.
  std::size_t held = 0;
  for (std::size_t i = 1; i < rows.size(); ++i)
    held += rows[i].euler_ref == rows[i - 1].euler_ref;
  EXPECT_GT(held, 3900u);
  Sample odd = rows[7];
  const double nan_a = std::nan("1"), nan_b = std::nan("2");
  const double values[] = {0.0, -0.0, nan_a, 1.0, nan_b, nan_b, std::nextafter(1.0, 2.0), 1.0, -0.0,
                           -0.0, 0.0, std::numeric_limits<double>::infinity(), nan_a, 5e-324,
                           // Where the fast path declines (a batch's lane too): an interval's
                           // end on a short decimal, a short binary fraction, a power of two.
                           1e23, std::ldexp(0.75, -30), std::ldexp(1.0, -20),
                           -std::ldexp(3.0, -1074)};
  for (double v : values) {
    odd.U[3] = v;
    odd.euler_ref[2] = -v;
    odd.wind[1] = v;
    odd.meas[4] = v;
    rows.push_back(odd);
  }
  // Then the run again, backwards and shuffled by a fixed stride.
  for (std::size_t i = 4001; i-- > 0;)
    rows.push_back(rows[i]);
  for (std::size_t i = 0; i < 4001; ++i)
    rows.push_back(rows[(i * 2654435761u) % 4001]);
  // The writer finds a row's decimals in AVX-512 lanes where the CPU has them, else cell by
  // cell: both ways where they can be chosen.
  const bool lanes = detail::shortestBatchVectorised();
  for (const bool with_lanes : {lanes, !lanes}) {
    if (!detail::setShortestBatchVectorised(with_lanes)) continue;
    for (const CsvColumns& columns : {CsvColumns{}, all}) {
      std::string every_cell, writer;
      CsvRowWriter w(columns);
      std::size_t differing = 0;
      for (const Sample& smp : rows) {
        std::string a, b;
        appendCsvRow(a, smp, columns);
        w.append(b, smp);
        differing += a != b;
        every_cell += a;
        writer += b;
      }
      EXPECT_EQ(differing, 0u) << "rows that differ, extra columns " << columns.count() - 27
                               << (with_lanes ? ", with the lanes" : ", cell by cell");
      EXPECT_TRUE(writer == every_cell);
      // samplesToCsv goes through the writer too.
      std::string file = csvHeader(columns) + "\n";
      for (const Sample& smp : sim.log())
        appendCsvRow(file, smp, columns);
      EXPECT_TRUE(samplesToCsv(sim.log(), columns) == file);
    }
  }
  detail::setShortestBatchVectorised(lanes);
}

TEST(Formatting, NumbersForPeopleHaveAtMostSixSignificantDigits) {
  EXPECT_EQ(formatDisplay(0.5 + 0.1), "0.6");  // 0.6000000000000001 in a double
  EXPECT_EQ(formatDisplay(226.78125006912), "226.781");
  EXPECT_EQ(formatDisplay(1.5707963267948966), "1.5708");
  EXPECT_EQ(formatDisplay(6.3100000000000005), "6.31");
  EXPECT_EQ(formatDisplay(1e-6), "1e-06");
  EXPECT_EQ(formatDisplay(-0.0), "0");
  EXPECT_EQ(formatDisplay(40), "40");
  // A divergence message reads like that too (it was "1.5725080834234382 rad exceeds ...
  // 1.5707963267948966").
  const CliResult r = cli({"--headless", "--scenario", "mpc-setpoint", "--set",
                           "mpc.tilt_limit=none", "--summary", "-"});
  EXPECT_EQ(r.code, kExitDiverged);
  EXPECT_NE(r.err.find("rad exceeds divergence.max_tilt = 1.5708 rad at t = "), std::string::npos)
      << r.err;
}
