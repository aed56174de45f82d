// What a viewer keeps of a run (quadtrack/run_history.h), without Qt: the min/max decimator
// keeps every peak within a bounded memory, the sample store thins itself past its cap and
// still spans the run, runs compare by the registry, and the pacing clock follows real time.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "quadtrack/dynamics.h"
#include "quadtrack/output.h"
#include "quadtrack/run_history.h"
#include "quadtrack/scenario.h"
#include "quadtrack/signals.h"

using namespace quadtrack;

namespace {
/// A sample at time t with every value set (Eigen leaves fixed-size vectors uninitialised).
Sample sampleAt(double t) {
  Sample s;
  s.t = t;
  s.s.setZero();
  s.pos_ref.setZero();
  s.euler_ref.setZero();
  s.omega.setZero();
  s.U.setZero();
  return s;
}
}  // namespace

TEST(MinMaxDecimator, KeepsEveryPeakAndEndsOnTheLastSample) {
  MinMaxDecimator d;
  const int n = 1000000;  // far more than kMaxBuckets: the buckets merge
  double lo = 1e9, hi = -1e9;
  for (int i = 0; i < n; ++i) {
    const double t = i * 1e-3;
    double v = std::sin(t);
    if (i == 123457) v = 5;  // a one-sample spike must survive
    if (i == 765431) v = -7;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    d.append(t, v);
  }
  EXPECT_EQ(d.samples(), static_cast<std::size_t>(n));
  EXPECT_EQ(d.min(), lo);
  EXPECT_EQ(d.max(), hi);
  for (std::size_t budget : {16u, 500u, 2000u}) {
    const auto pts = d.points(budget);
    ASSERT_LE(pts.size(), budget) << budget;
    double plo = 1e9, phi = -1e9;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      plo = std::min(plo, pts[i].v);
      phi = std::max(phi, pts[i].v);
      if (i) {
        EXPECT_LE(pts[i - 1].t, pts[i].t) << "points in time order";
      }
    }
    EXPECT_EQ(plo, -7);
    EXPECT_EQ(phi, 5);
    EXPECT_EQ(pts.back().t, (n - 1) * 1e-3);
  }
}

TEST(MinMaxDecimator, SkipsNaNs) {
  MinMaxDecimator d;
  d.append(0, std::nan(""));
  EXPECT_TRUE(d.empty());
  d.append(1, 2);
  EXPECT_EQ(d.samples(), 1u);
}

TEST(SampleStore, ThinsPastItsCapAndStillSpansTheRun) {
  SampleStore store(1000);
  for (int i = 0; i < 5000; ++i)
    store.append(sampleAt(i * 0.01));
  EXPECT_LE(store.samples().size(), 1000u);
  EXPECT_GE(store.samples().size(), 500u);
  EXPECT_EQ(store.stride(), 8u);  // 5000 rows in at most 1000: every 8th kept
  EXPECT_FALSE(store.fullResolution());
  EXPECT_EQ(store.samples().front().t, 0);
  for (std::size_t i = 1; i < store.samples().size(); ++i)
    EXPECT_NEAR(store.samples()[i].t - store.samples()[i - 1].t, 0.08, 1e-9);
  EXPECT_NEAR(store.samples()[store.nearest(20.03)].t, 20.0, 1e-9);
  EXPECT_EQ(store.nearest(1e9), store.samples().size() - 1);
}

TEST(SampleStore, PrepareSizesTheHistoryOnceForTheRunsRows) {
  SampleStore store(1000);
  store.prepare(401);
  EXPECT_EQ(store.capacity(), 401u);
  const Sample* const data = store.samples().data();
  for (int i = 0; i < 401; ++i)
    store.append(sampleAt(i * 0.1));
  EXPECT_EQ(store.samples().data(), data);  // no reallocation: nothing copied, no second block
  EXPECT_EQ(store.samples().size(), 401u);
  // The same run again keeps its memory; a run longer than the cap is sized to the cap and
  // thins in place (keepEveryOther never grows the vector).
  store.prepare(401);
  EXPECT_TRUE(store.samples().empty());
  EXPECT_EQ(store.samples().data(), data);
  store.prepare(5000);
  EXPECT_EQ(store.capacity(), 1000u);
  const Sample* const capped = store.samples().data();
  for (int i = 0; i < 5000; ++i)
    store.append(sampleAt(i * 0.01));
  EXPECT_EQ(store.samples().data(), capped);
  EXPECT_EQ(store.stride(), 8u);
  // A much shorter run after a long one gets the long one's memory back (kept only within
  // 2 x + 16 384 rows of what the run needs).
  SampleStore big(100000);
  big.prepare(100000);
  EXPECT_EQ(big.capacity(), 100000u);
  big.prepare(10);
  EXPECT_EQ(big.capacity(), 10u);
  EXPECT_TRUE(big.fullResolution());
}

TEST(SampleStore, ALargeStoreMappedAheadHoldsEveryRowAndSurvivesMovesWhileWarming) {
  // A store of at least kWarmBytes is advised into huge pages and mapped ahead of its rows on a
  // thread of its own (Linux; elsewhere nothing runs). That thread maps pages without writing
  // them: every row appended must read back exactly, the block must not move (no realloc), and
  // moving, swapping or dropping the store while the thread runs must be safe (the sanitizer
  // builds of CI run this test too).
  const std::size_t rows = SampleStore::kWarmBytes / sizeof(Sample) * 3;  // ~65 000 rows
  SampleStore store(rows);
  store.prepare(rows);
  ASSERT_EQ(store.capacity(), rows);
  const Sample* const block = store.samples().data();
  for (std::size_t i = 0; i < rows; ++i) {
    Sample s = sampleAt(0.01 * static_cast<double>(i));
    s.s[ix::y] = -static_cast<double>(i);
    store.append(s);
  }
  EXPECT_EQ(store.samples().data(), block);
  ASSERT_EQ(store.samples().size(), rows);
  for (std::size_t i = 0; i < rows; i += 997) {
    EXPECT_EQ(store.samples()[i].t, 0.01 * static_cast<double>(i)) << i;
    EXPECT_EQ(store.samples()[i].s[ix::y], -static_cast<double>(i)) << i;
  }
  // Every row written: the thread maps to the end and stops (or was never needed).
  for (int wait_ms = 0; store.warming() && wait_ms < 20000; ++wait_ms)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_FALSE(store.warming());

  // Moved and swapped while a fresh one warms, then dropped with its thread still running.
  SampleStore a(rows), b(10);
  a.prepare(rows);
  a.append(sampleAt(1.5));
  std::swap(a, b);
  EXPECT_EQ(b.samples().size(), 1u);
  EXPECT_EQ(b.samples()[0].t, 1.5);
  EXPECT_TRUE(a.samples().empty());
  SampleStore c(std::move(b));
  EXPECT_EQ(c.samples()[0].t, 1.5);
  c = SampleStore();  // the warming block is freed after its thread stopped
  EXPECT_FALSE(c.warming());
  // A small store never starts a thread.
  SampleStore small(1000);
  small.prepare(1000);
  EXPECT_FALSE(small.warming());
}

TEST(Comparison, DifferingParametersComeFromTheRegistry) {
  const Scenario a = *preset("mpc-circle");
  Scenario b = a;
  b.name = "other";  // metadata is not a difference
  b.mpc.hp = 10;
  b.mpc.hc = 8;
  b.mpc.tilt_limit_rad = std::numeric_limits<double>::infinity();
  const auto d = differingParameters(a, b);
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[0], "mpc.hp: 18 -> 10");
  EXPECT_EQ(d[1], "mpc.hc: 18 -> 8");
  EXPECT_EQ(d[2], "mpc.tilt_limit: 0.3 -> none");
  EXPECT_TRUE(differingParameters(a, a).empty());
}

TEST(Comparison, SideBySideCsvPrefixesEveryColumnAndPadsShorterRuns) {
  std::vector<Sample> one, two;
  for (int i = 0; i < 3; ++i) {
    two.push_back(sampleAt(0.1 * i));
    if (i < 2) one.push_back(two.back());
  }
  const std::string csv = runsSideBySideCsv({{"a", &one}, {"b", &two}});
  const std::string header = csv.substr(0, csv.find('\n'));
  EXPECT_EQ(header.rfind("a.t,a.x,", 0), 0u);
  EXPECT_NE(header.find(",b.t,b.x,"), std::string::npos);
  int lines = 0;
  for (char c : csv)
    lines += c == '\n';
  EXPECT_EQ(lines, 4);  // header + 3 rows
  const std::string last = csv.substr(csv.rfind('\n', csv.size() - 2) + 1);
  const std::string cols = csvHeader();
  const auto commas = std::count(cols.begin(), cols.end(), ',');
  EXPECT_EQ(last.substr(0, commas + 1), std::string(commas + 1, ','));  // a's cells empty
}

TEST(PacingClock, FollowsTheWallClockAtItsFactor) {
  PacingClock c;
  const auto t0 = PacingClock::Clock::now();
  c.restart(2.0, 5.0, t0);
  // 0.1 s of wall time at 5x is 0.5 s of simulation: 500 ticks of 1 ms due from t = 2 s.
  EXPECT_EQ(c.ticksDue(2.0, 1e-3, 100000, t0 + std::chrono::milliseconds(100)), 500);
  EXPECT_EQ(c.ticksDue(2.4, 1e-3, 100000, t0 + std::chrono::milliseconds(100)), 100);
  EXPECT_EQ(c.ticksDue(2.6, 1e-3, 100000, t0 + std::chrono::milliseconds(100)), 0);  // ahead
  EXPECT_EQ(c.ticksDue(2.0, 1e-3, 50, t0 + std::chrono::milliseconds(100)), 50);     // capped
}

// ---------------------------------------------------------------------------------------------
// The signal catalog (quadtrack/signals.h): what the window's signal browser offers.

namespace {
std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> cells(1);
  for (char c : line)
    if (c == ',')
      cells.emplace_back();
    else
      cells.back() += c;
  return cells;
}
}  // namespace

TEST(SignalCatalog, EveryCsvColumnIsASignalThatReadsTheValueTheCsvWrites) {
  // A PID run (untracked position references: empty cells, NaN signals), an MPC run, and an
  // MPC run in the real world (wind, lagged rotors, noise: every extra column of output.h).
  for (const char* name : {"pid-combined", "mpc-circle", "real world"}) {
    const bool world = std::string(name) == "real world";
    Scenario sc = *preset(world ? "mpc-circle" : name);
    sc.duration_s = 2;
    if (world) {
      sc.vehicle.motor_time_constant_s = 0.02;
      sc.vehicle.drag_Nspm = {0.1, 0.1, 0.1};
      sc.environment.turbulence.model = TurbulenceModel::kDryden;
      sc.sensors.noise_angles_rad = 0.001;
    }
    const CsvColumns cols = CsvColumns::forRun(sc);
    EXPECT_EQ(cols.count(), world ? 27 + 19 : 27);
    Simulation sim(sc);
    ASSERT_EQ(sim.run(), RunStatus::kFinished) << name;
    const std::vector<Sample>& log = sim.log();
    ASSERT_GT(log.size(), 100u);
    const std::vector<std::string> header = splitCsv(csvHeader(cols));
    for (std::size_t c = 1; c < header.size(); ++c) {  // every column but t
      const SignalInfo* sig = findSignal(header[c]);
      ASSERT_NE(sig, nullptr) << "CSV column " << header[c] << " has no signal";
      for (std::size_t r = 0; r < log.size(); r += 37) {
        std::string row;
        appendCsvRow(row, log[r], cols);
        row.pop_back();  // the newline
        const std::string cell = splitCsv(row)[c];
        const double v = sig->value(log[r]);
        if (cell.empty()) {
          EXPECT_TRUE(std::isnan(v)) << name << " " << header[c] << " row " << r;
        } else {
          // The CSV writes the shortest round-trip form: reading it back gives the same double.
          EXPECT_EQ(v, std::stod(cell)) << name << " " << header[c] << " row " << r;
        }
      }
    }
  }
}

TEST(SignalCatalog, KeysAreUniqueReferencesNameTheirSignalAndDerivedSignalsFollowTheirFormula) {
  const auto& cat = signalCatalog();
  for (std::size_t i = 0; i < cat.size(); ++i) {
    for (std::size_t j = i + 1; j < cat.size(); ++j)
      EXPECT_STRNE(cat[i].key, cat[j].key);
    if (cat[i].reference_of) {
      const SignalInfo* of = findSignal(cat[i].reference_of);
      ASSERT_NE(of, nullptr) << cat[i].key;
      EXPECT_STREQ(of->unit, cat[i].unit) << cat[i].key;
      EXPECT_EQ(of->colour, cat[i].colour) << cat[i].key;
    }
  }
  EXPECT_EQ(findSignal("no_such_signal"), nullptr);
  Sample s = sampleAt(1);
  s.s[ix::x] = 1;
  s.s[ix::y] = 2;
  s.s[ix::z] = 3;
  s.s[ix::vx] = 3;
  s.s[ix::vz] = 4;
  s.s[ix::theta] = 0.25;
  s.pos_ref << 4, 6, std::nan("");  // z untracked
  s.euler_ref << 0, 0.5, 0;
  EXPECT_EQ(findSignal("e_x")->value(s), -3);
  EXPECT_EQ(findSignal("e_y")->value(s), -4);
  EXPECT_TRUE(std::isnan(findSignal("e_z")->value(s)));
  EXPECT_EQ(findSignal("e_norm")->value(s), 5);  // over the tracked components: 3-4-5
  EXPECT_EQ(findSignal("speed")->value(s), 5);
  EXPECT_EQ(findSignal("e_theta")->value(s), -0.25);
  s.pos_ref.setConstant(std::nan(""));
  EXPECT_TRUE(std::isnan(findSignal("e_norm")->value(s)));  // nothing tracked: no error
}
