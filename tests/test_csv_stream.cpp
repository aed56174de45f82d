// CsvStreamWriter (csv_stream.h), the headless --csv's formatter: the bytes of samplesToCsv in
// order whatever the batch sizes, the number of helpers and the speed of the file; a failing
// write stops it with its error and nothing waits forever. Also run under ThreadSanitizer (CI).
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <random>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "quadtrack/csv_stream.h"
#include "quadtrack/output.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

namespace {

using namespace quadtrack;

/// The 4 s circle logged every millisecond: 4 001 rows whose attitude references repeat between
/// the E-SSPC's samples (the row writer's copies are exercised too).
const std::vector<Sample>& circleRows() {
  static const std::vector<Sample> rows = [] {
    Scenario sc = *preset("mpc-circle");
    sc.duration_s = 4;
    sc.log_interval_s = 0.001;
    Simulation sim(sc);
    sim.run();
    return sim.log();
  }();
  return rows;
}

/// Pushes the rows in seeded batches of 1..max_batch rows; returns the file's bytes.
std::string stream(int helpers, int max_batch, std::chrono::microseconds per_write,
                   CsvStreamWriter::Stats* stats = nullptr) {
  std::string file;
  CsvStreamWriter w(
      [&](const std::string& chunk) {
        if (per_write.count() > 0) std::this_thread::sleep_for(per_write);
        file += chunk;  // one writer at a time: the writer's own guarantee
        return std::string();
      },
      CsvColumns{}, helpers);
  std::mt19937 rng(20261224);
  std::uniform_int_distribution<int> size(1, max_batch);
  const std::vector<Sample>& rows = circleRows();
  std::vector<Sample> batch;
  for (std::size_t i = 0; i < rows.size();) {
    const std::size_t n = std::min(rows.size() - i, static_cast<std::size_t>(size(rng)));
    batch.assign(rows.begin() + static_cast<long>(i), rows.begin() + static_cast<long>(i + n));
    i += n;
    EXPECT_EQ(w.push(batch), "");
    EXPECT_TRUE(batch.empty());
  }
  EXPECT_EQ(w.finish(), "");
  if (stats) *stats = w.stats();
  return file;
}

TEST(CsvStream, TheBytesAreSamplesToCsvsForAnyBatchesHelpersAndFileSpeed) {
  const std::string want = samplesToCsv(circleRows());
  // A fast file, one helper: the producer formats whenever four batches wait.
  CsvStreamWriter::Stats fast;
  EXPECT_TRUE(stream(1, 300, std::chrono::microseconds(0), &fast) == want);
  EXPECT_GT(fast.batches, 20);
  // Three helpers completing batches out of order, tiny batches.
  EXPECT_TRUE(stream(3, 7, std::chrono::microseconds(0)) == want);
  // No helper (what a system that gives no thread leaves): the producer does everything.
  CsvStreamWriter::Stats alone;
  EXPECT_TRUE(stream(0, 300, std::chrono::microseconds(0), &alone) == want);
  EXPECT_EQ(alone.batches_by_caller, alone.batches);
  EXPECT_EQ(alone.helper_format_ms, 0);
  // A slow file (0.3 ms a write): formatted batches pile up for their turn, up to kMaxReady,
  // then the producer waits for the file; the bytes do not change.
  CsvStreamWriter::Stats slow;
  EXPECT_TRUE(stream(2, 64, std::chrono::microseconds(300), &slow) == want);
  EXPECT_GT(slow.batches_by_caller, 0) << "the producer never formatted a batch";
  EXPECT_GT(slow.write_ms, 0.3 * 0.5 * static_cast<double>(slow.batches));
}

TEST(CsvStream, WritesNeverOverlapAndComeInOrderWhoeverFormatted) {
  // Each thread writes what it formatted (csv_stream.h), so the file passes from thread to
  // thread: a write must still start only after the one before it has returned. A slow write
  // (50 us) widens any overlap; the rows come as csvCells, as the headless run hands them.
  const std::vector<Sample>& rows = circleRows();
  const CsvColumns columns{true, true, false};  // 34 cells a row: the stride is not 27
  std::string want = csvHeader(columns) + "\n";
  for (const Sample& smp : rows)
    appendCsvRow(want, smp, columns);
  for (int helpers : {1, 2, 3}) {
    SCOPED_TRACE(helpers);
    std::string file;
    std::atomic<int> inside{0};
    std::atomic<int> overlaps{0};
    CsvStreamWriter w(
        [&](const std::string& chunk) {
          if (inside.fetch_add(1) != 0) overlaps.fetch_add(1);
          std::this_thread::sleep_for(std::chrono::microseconds(50));
          file += chunk;
          inside.fetch_sub(1);
          return std::string();
        },
        columns, helpers);
    ASSERT_EQ(w.cellsPerRow(), 34);
    std::vector<double> cells;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      cells.resize(cells.size() + 34);
      csvCells(rows[i], columns, cells.data() + cells.size() - 34);
      if (cells.size() == 34 * 40 || i + 1 == rows.size()) {
        ASSERT_EQ(w.push(cells), "");
        ASSERT_TRUE(cells.empty());
      }
    }
    ASSERT_EQ(w.finish(), "");
    EXPECT_EQ(overlaps.load(), 0);
    EXPECT_TRUE(file == want) << "the bytes differ from appendCsvRow's";
    EXPECT_EQ(w.stats().batches, static_cast<long>((rows.size() + 39) / 40));
    EXPECT_GT(w.stats().write_ms, 0.05 * 0.5 * static_cast<double>(w.stats().batches));
  }
}

TEST(CsvStream, AFailingWriteStopsTheWritersAndEveryCallSaysWhy) {
  const std::vector<Sample>& rows = circleRows();
  const std::string want = samplesToCsv(rows);
  for (int fail_at : {1, 3, 12}) {
    SCOPED_TRACE(fail_at);
    std::string file;
    int calls = 0;
    CsvStreamWriter w(
        [&](const std::string& chunk) {
          if (++calls >= fail_at) return std::string("No space left on device");
          file += chunk;
          return std::string();
        },
        CsvColumns{}, 1);
    std::string error;
    std::vector<Sample> batch;
    std::size_t i = 0;
    for (; i < rows.size() && error.empty(); i += 50) {
      batch.assign(rows.begin() + static_cast<long>(i),
                   rows.begin() + static_cast<long>(std::min(rows.size(), i + 50)));
      error = w.push(batch);
    }
    // The error reaches the producer: at a later push or at the latest in finish().
    EXPECT_EQ(w.finish(), "No space left on device");
    EXPECT_TRUE(error.empty() || error == "No space left on device") << error;
    EXPECT_EQ(w.finish(), "No space left on device");  // again, without waiting
    // What was written before is the file's beginning, whole batches in order.
    EXPECT_EQ(want.compare(0, file.size(), file), 0);
    EXPECT_EQ(calls, fail_at) << "a writer went on after the failure";
  }
}

TEST(CsvStream, NoRowsWriteTheHeaderAlone) {
  std::string file;
  CsvStreamWriter w(
      [&](const std::string& chunk) {
        file += chunk;
        return std::string();
      },
      CsvColumns{true, false, false}, 1);
  EXPECT_EQ(w.finish(), "");
  EXPECT_EQ(file, csvHeader(CsvColumns{true, false, false}) + "\n");
  EXPECT_EQ(w.stats().batches, 0);
}

TEST(CsvStream, AWriterOfSeveralChunksGetsTheReadyBatchesTogetherInOrder) {
  // With a WriteMany (what the headless --csv gives: one writev), the batch whose turn has come
  // goes with the ready ones right after it, up to kMaxReady a call: fewer, larger writes, which
  // the kernel takes with fewer page-cache folios. A slow file (0.3 ms a call) lets them pile
  // up; the bytes are samplesToCsv's, and no call overlaps another.
  const std::string want = samplesToCsv(circleRows());
  std::string file;
  std::atomic<int> inside{0}, overlaps{0};
  std::size_t calls = 0, most = 0;
  CsvStreamWriter w(CsvStreamWriter::WriteMany([&](std::span<const std::string_view> chunks) {
                      if (inside.fetch_add(1) != 0) overlaps.fetch_add(1);
                      std::this_thread::sleep_for(std::chrono::microseconds(300));
                      for (const std::string_view c : chunks)
                        file += c;
                      ++calls;
                      most = std::max(most, chunks.size());
                      inside.fetch_sub(1);
                      return std::string();
                    }),
                    CsvColumns{}, 2);
  std::vector<Sample> batch;
  const std::vector<Sample>& rows = circleRows();
  for (std::size_t i = 0; i < rows.size(); i += 40) {
    batch.assign(rows.begin() + static_cast<long>(i),
                 rows.begin() + static_cast<long>(std::min(rows.size(), i + 40)));
    ASSERT_EQ(w.push(batch), "");
  }
  ASSERT_EQ(w.finish(), "");
  EXPECT_TRUE(file == want);
  EXPECT_EQ(overlaps.load(), 0);
  EXPECT_EQ(w.stats().writes, static_cast<long>(calls));
  EXPECT_LT(calls, static_cast<std::size_t>(w.stats().batches)) << "nothing was written together";
  EXPECT_GT(most, 1u);
  EXPECT_LE(most, CsvStreamWriter::kMaxReady);
}

TEST(CsvStream, OneHelperPerOtherCoreAtMostThree) {
  const int n = CsvStreamWriter::helpersForThisMachine();
  EXPECT_GE(n, 1);
  EXPECT_LE(n, 3);
  const unsigned cores = std::thread::hardware_concurrency();
  if (cores >= 2 && cores <= 4) {
    EXPECT_EQ(n, static_cast<int>(cores) - 1);
  }
}

}  // namespace
