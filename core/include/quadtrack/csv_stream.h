#pragma once
/// \file csv_stream.h
/// A run's CSV formatted and written while the run goes on (the headless `--csv`): batches of
/// samples in, the bytes of samplesToCsv out, in order, with bounded memory.

#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "quadtrack/output.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

namespace quadtrack {

/// Formats and writes the rows of a streamed run on other threads while the simulation goes
/// on. Batches of samples come in order through a short queue; helper threads take the oldest,
/// format it, and hand the text to the file in batch order: the helper that completes the batch
/// whose turn it is writes it and every later one already done (one write a batch, ~130 kB at
/// 256 rows: gathering them into larger writes cost a copy of the whole file for no fewer
/// pages). The bytes are exactly those of samplesToCsv on the same samples.
///
/// Formatting a row (27+ shortest round-trip numbers, ~0.6 us in a run) costs more than
/// simulating it at log_interval = 0.001, so a helper alone would set the pace. When
/// kMaxQueued batches wait, the producer (the simulation's thread) formats the oldest itself
/// instead of waiting (its core would otherwise idle), so the cores share the work; it leaves
/// the file to the helpers (a write is a copy in the kernel) except in finish(). On 2 cores,
/// with one helper, this took the 0.001 s circle's loop from ~31 ms (two formatters, one per
/// core: three threads contended for two cores) to ~25 ms. Memory stays bounded: when the file
/// is slower than the formatting (a slow disk), at most kMaxReady formatted batches wait and the
/// producer waits for the file. A write error stops the writers; the producer sees it at its
/// next batch and in finish(). Not copyable; push() and finish() are for one producer thread.
class CsvStreamWriter {
 public:
  /// Appends a chunk to the file; returns an empty string, or why it failed (the writers stop).
  using Write = std::function<std::string(const std::string&)>;
  static constexpr std::size_t kMaxQueued = 4;  ///< batches waiting to be formatted
  static constexpr std::size_t kMaxReady = 8;   ///< formatted batches waiting for the file

  /// Where the time went, for the benchmark (quadtrack_bench prints it).
  struct Stats {
    long batches = 0;            ///< pushed
    long batches_by_caller = 0;  ///< formatted by the producer's thread (push or finish)
    double caller_format_ms = 0, helper_format_ms = 0;  ///< formatting, summed per side
    double write_ms = 0;                                ///< inside `write`
    double helper_wait_ms = 0;                          ///< helpers idle, waiting for a batch
  };

  /// The helpers (at least one) start at once.
  CsvStreamWriter(Write write, const CsvColumns& columns, int helpers);
  ~CsvStreamWriter();
  CsvStreamWriter(const CsvStreamWriter&) = delete;
  CsvStreamWriter& operator=(const CsvStreamWriter&) = delete;

  /// Hands a batch over (swapped out: `rows` comes back empty, with a drained batch's capacity
  /// when one is spare). Returns the write error so far (empty while all is well).
  std::string push(std::vector<Sample>& rows);
  /// Formats (with the helpers) and writes what is queued, the header alone when no batch came;
  /// returns the first write error. Later calls return it again.
  std::string finish();
  /// Valid after finish().
  const Stats& stats() const { return stats_; }

  /// One helper per other core, at most 3 (beyond that the file's write sets the pace).
  static int helpersForThisMachine();
  /// How many controller ticks a batch spans: about 256 rows, at most one second of ticks
  /// (at least one tick). Small enough to stay in the cache on their way to the formatters
  /// (fresh pages cost more than the copy), large enough that handing them over is rare.
  static long ticksPerBatch(const Scenario& sc);

 private:
  struct Batch {
    long seq;
    std::vector<Sample> rows;
  };
  void loop();
  void formatOldest(std::unique_lock<std::mutex>& lock, CsvRowWriter& rows, bool caller);
  void writeReady(std::unique_lock<std::mutex>& lock);

  Write write_;
  CsvColumns columns_;
  const std::string header_;
  CsvRowWriter own_rows_;  ///< the producer's, for the batches it formats itself
  std::mutex m_;
  std::condition_variable work_, room_;
  std::deque<Batch> queue_;
  std::map<long, std::string> ready_;  ///< formatted, by batch number, until their turn
  std::vector<std::vector<Sample>> spare_rows_;
  std::vector<std::string> spare_texts_;
  std::string error_;
  long next_in_ = 0, next_out_ = 0;
  bool done_ = false, writing_ = false;
  Stats stats_;
  std::vector<std::thread> threads_;  // last: started once the members above exist
};

}  // namespace quadtrack
