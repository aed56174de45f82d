#pragma once
/// \file csv_stream.h
/// A run's CSV formatted and written while the run goes on (the headless `--csv`): batches of
/// samples in, the bytes of samplesToCsv out, in order, with bounded memory.

#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <span>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "quadtrack/output.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

namespace quadtrack {

/// Formats and writes the rows of a streamed run on other threads while the simulation goes
/// on. Batches of rows (csvCells: the row's values in file order) come in order through a short
/// queue; helper threads take the oldest, format it, and write it to the file when its turn
/// comes, together with the formatted batches right after it (one writev with a WriteMany).
/// The bytes are exactly those of samplesToCsv on the same samples.
///
/// Formatting a row (27+ shortest round-trip numbers, ~0.4 us) costs more than simulating it at
/// log_interval = 0.001, so a helper alone would set the pace. When kMaxQueued batches wait,
/// the producer (the simulation's thread) formats the oldest itself instead of waiting, so the
/// cores share the work.
///
/// Memory that crosses between cores is what this design keeps small. A buffer one core filled
/// and another read must be fetched back line by line before the first can fill it again, and
/// the stores wait for it in order: on the 2-core VM the figures come from, the simulation's
/// loop took 9.7 ms alone and 15.7 ms while a helper read the Samples it handed over. So:
///   - each batch's text stays on the thread that formatted it: that thread writes it, from
///     buffers it alone reuses (a batch formatted before its turn waits in `ready_` until its
///     owner finds the turn has come: a helper at once, the producer at its next push; a helper
///     with nothing to format writes the producer's batch rather than wait for it, and the
///     batches ready right after a turn's go with it, whoever formatted them: on ext4, 2-3
///     batches a writev took the 0.001 s circle from 31.7 to 30.9 ms to a new file and from
///     38.7 to 38.0 ms replacing one, medians of 80 interleaved rounds; the kernel's copy
///     reads those texts, it does not write them);
///   - the values a helper formats are flushed from the caches after it has read them
///     (evictFromCaches in csv_stream.cpp), and they are the row's values alone (216 bytes at
///     27 columns, against a Sample's 384).
/// With the texts written on the other core and whole Samples handed over (the design before
/// this one), the 0.001 s circle took 31.3 ms as a process; with this one 27.9 ms (same host,
/// interleaved).
///
/// Memory stays bounded: when the file is slower than the formatting (a slow disk), at most
/// kMaxReady formatted batches wait and the producer waits for the file. A write error stops
/// the writers; the producer sees it at its next batch and in finish(). Writes never overlap
/// (`write` is called by one thread at a time, in batch order). Not copyable; push() and
/// finish() are for one producer thread.
class CsvStreamWriter {
 public:
  /// Appends a chunk to the file; returns an empty string, or why it failed (the writers stop).
  using Write = std::function<std::string(const std::string&)>;
  /// Appends several chunks in order, in one write where it can; the same contract.
  using WriteMany = std::function<std::string(std::span<const std::string_view>)>;
  static constexpr std::size_t kMaxQueued = 4;  ///< batches waiting to be formatted
  static constexpr std::size_t kMaxReady = 8;   ///< formatted batches waiting for the file

  /// Where the time went, for the benchmark (quadtrack_bench prints it).
  struct Stats {
    long batches = 0;            ///< pushed
    long batches_by_caller = 0;  ///< formatted (and written) by the producer's thread
    double caller_format_ms = 0, helper_format_ms = 0;  ///< formatting, summed per side
    double caller_write_ms = 0, write_ms = 0;  ///< inside `write`: the producer's, everyone's
    double helper_wait_ms = 0;                 ///< helpers idle, waiting for a batch or a turn
    long writes = 0;                           ///< calls of the writer, one batch or more each
  };

  /// The helpers start at once, as many as the system gives of `helpers`; with none the
  /// producer formats and writes every batch itself (in push() once kMaxQueued wait, and in
  /// finish()).
  CsvStreamWriter(Write write, const CsvColumns& columns, int helpers);
  /// With a writer of several chunks: the batches whose turn has come and those ready right
  /// after them go in one call (up to kMaxReady), which the kernel takes in fewer, larger pieces.
  CsvStreamWriter(WriteMany write, const CsvColumns& columns, int helpers);
  ~CsvStreamWriter();
  CsvStreamWriter(const CsvStreamWriter&) = delete;
  CsvStreamWriter& operator=(const CsvStreamWriter&) = delete;

  /// Hands a batch over: rows of csvCells (columns.count() values each, in order; swapped out:
  /// `cells` comes back empty, with a drained batch's capacity when one is spare). Returns the
  /// write error so far (empty while all is well).
  std::string push(std::vector<double>& cells);
  /// The same for whole samples (`rows` comes back empty).
  std::string push(std::vector<Sample>& rows);
  /// The values a row takes in a batch: columns.count().
  int cellsPerRow() const { return cells_per_row_; }
  /// Formats (with the helpers) and writes what is queued, the header alone when no batch came;
  /// returns the first write error. Later calls return it again.
  std::string finish();
  /// Valid after finish().
  const Stats& stats() const { return stats_; }

  /// One helper per other core, at most 3 (beyond that the file's write sets the pace).
  static int helpersForThisMachine();
  /// How many controller ticks a batch spans: about 128 rows, at most one second of ticks
  /// (at least one tick). Small enough that a batch's text (~65 kB) and values stay in the
  /// cache, and few buffers are ever allocated (a fresh page costs ~9 us on the 2-core VM the
  /// figures come from: 256 rows took the 0.001 s circle from 27.9 to 29.1 ms, 96-192 gave the
  /// same), large enough that handing them over is rare.
  static long ticksPerBatch(const Scenario& sc);
  /// The most rows a batch of ticksPerBatch(sc) ticks logs: what to reserve.
  static std::size_t rowsPerBatch(const Scenario& sc);

 private:
  struct Batch {
    long seq;
    std::vector<double> cells;
  };
  struct Ready {
    std::string text;
    int owner;  ///< 0 the producer, 1.. a helper: the thread that formatted it writes it
  };
  void loop(int owner);
  void formatOldest(std::unique_lock<std::mutex>& lock, CsvRowWriter& rows, int owner);
  /// Writes the batches whose turn has come while they are the owner's (or anyone's, `any`);
  /// true when it wrote one.
  bool writeTurns(std::unique_lock<std::mutex>& lock, int owner, bool any = false);

  WriteMany write_;
  CsvColumns columns_;
  const int cells_per_row_;
  const std::string header_;
  CsvRowWriter own_rows_;  ///< the producer's, for the batches it formats itself
  std::mutex m_;
  std::condition_variable work_, room_;
  std::deque<Batch> queue_;
  std::map<long, Ready> ready_;  ///< formatted, by batch number, until their turn
  std::vector<std::vector<double>> spare_cells_;
  std::vector<std::vector<std::string>> spare_texts_;  ///< per owner: buffers never cross cores
  std::string error_;
  long next_in_ = 0, next_out_ = 0;
  bool done_ = false;
  Stats stats_;
  std::vector<std::thread> threads_;  // last: started once the members above exist
};

}  // namespace quadtrack
