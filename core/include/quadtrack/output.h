#pragma once
/// \file output.h
/// CSV of a run and atomic file writing (temporary file + rename: a failed write never leaves a
/// truncated file under the requested name).

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "quadtrack/shortest_double.h"
#include "quadtrack/simulation.h"

namespace quadtrack {

/// The CSV header of the thesis's columns, in order (SI units, radians).
const char* csvHeader();

/// The columns beyond the thesis's 27, appended after them only when a run uses them, so that
/// the files of the thesis's runs and their readers stay as they were (docs/model.md §13):
///   wind_x, wind_y, wind_z                when a wind model is active (world frame, m/s);
///   omega_cmd1..omega_cmd4                when the rotors lag (the omega columns are then the
///                                         actual speeds, these the commanded ones);
///   x_meas ... psi_dot_meas (12)          when sensor noise or delay is on (what the
///                                         controllers saw, in the order of the state columns).
struct CsvColumns {
  bool wind = false;
  bool rotor_commands = false;
  bool measured = false;
  /// The columns a run of `s` writes: what its description uses at the start or after any of
  /// its events (a column never appears in the middle of a file).
  static CsvColumns forRun(const Scenario& s);
  /// Union (a run whose description was edited live).
  CsvColumns operator|(const CsvColumns& o) const {
    return {wind || o.wind, rotor_commands || o.rotor_commands, measured || o.measured};
  }
  bool operator==(const CsvColumns&) const = default;
  int count() const { return 27 + (wind ? 3 : 0) + (rotor_commands ? 4 : 0) + (measured ? 12 : 0); }
};
/// The header with the extra columns.
std::string csvHeader(const CsvColumns& columns);

/// One row per sample; references that a controller does not track are empty. Numbers use the
/// shortest form that reads back to the same double, so two identical runs give identical bytes.
std::string samplesToCsv(const std::vector<Sample>& samples, const CsvColumns& columns = {});
/// Appends one CSV row (with its newline) to `out`: what samplesToCsv writes per sample, for a
/// streamed run.
void appendCsvRow(std::string& out, const Sample& s, const CsvColumns& columns = {});

/// The most cells a row has: the thesis's 27 and the 19 extra columns.
inline constexpr int kCsvMaxCells = 27 + 19;
static_assert(kCsvMaxCells <= ShortestBatch::kCapacity, "a row is prepared in one batch");
/// A row's values in file order, columns.count() of them, into `cells`: what a streamed run
/// hands to the thread that formats it (216 bytes a row at 27 columns, against a Sample's 384).
void csvCells(const Sample& s, const CsvColumns& columns, double* cells);
/// Appends s's csvCells to `cells` (a streamed run's batch of rows, as CsvStreamWriter takes it).
void appendCsvCells(std::vector<double>& cells, const Sample& s, const CsvColumns& columns);

/// Appends rows one after the other, the bytes of appendCsvRow: a cell whose value has the same
/// bits as in the row before copies that row's text instead of formatting it again. A cell's
/// text is a pure function of its value's bits, so the bytes do not depend on what came before
/// (one writer serves a thread's batches one after the other). What repeats: the attitude
/// references between E-SSPC samples, a constant yaw reference, a U4 of exactly zero, the thrust
/// while a clamp holds it: 19 % of the 40 s circle's cells at log_interval = 0.001, 16 % at 0.01.
class CsvRowWriter {
 public:
  explicit CsvRowWriter(const CsvColumns& columns = {});
  void append(std::string& out, const Sample& s);
  /// The same row from its cells (csvCells's, columns.count() of them).
  void appendCells(std::string& out, const double* cells);

 private:
  CsvColumns columns_;
  // The last two rows, assembled in turn (members, so that every byte a copy reads is
  // initialised): a repeated cell is copied from the row before, written long enough ago that
  // its loads do not wait on the stores that wrote it (copying each new text aside right after
  // formatting it did, and gained nothing).
  char row_[2][kCsvMaxCells * 33 + 32] = {};
  int current_ = 0;
  // Per column: the bits of its value in the row before, and where its text is in each row
  // (24 characters at most). They start as a NaN's: an empty cell, what a NaN of any bits writes.
  std::uint64_t bits_[kCsvMaxCells];
  std::uint16_t offset_[2][kCsvMaxCells] = {};
  std::uint8_t length_[2][kCsvMaxCells] = {};
  ShortestBatch batch_;  // the row's decimals, found together (prepareShortest)
};

/// The header of `--predictions`: t,j,x,y,z.
const char* predictionCsvHeader();
/// One MPC sample's predicted horizon as rows t,j,x,y,z (j = 0..hp; numbers as in the CSV).
void appendPredictionRows(std::string& out, const MpcPrediction& p);

/// Writes `content` to `path` atomically. Returns an empty string on success, else the reason.
/// A regular file (or a new one) is replaced atomically: the content goes to an unnamed
/// temporary file in the same folder (O_TMPFILE where the file system has it, so a kill leaves
/// nothing behind), is flushed to disk, linked and renamed over the target. A target that is not
/// a regular file (a device such as /dev/null, a FIFO, /dev/stdout, a symlink to one) is written
/// in place, never renamed over. Errors carry the errno of the call that failed.
std::string writeFileAtomic(const std::string& path, const std::string& content);

namespace detail {
/// The call that flushes a streamed temporary to the device while it is written (fdatasync;
/// returns 0 or -1 with errno set). Tests put a failing one in its place to reach the error path
/// that only a failing device takes otherwise; nullptr restores fdatasync. Set it while no
/// transaction streams (the flushing threads read it).
using DataSyncCall = int (*)(int fd);
void setDataSyncForTesting(DataSyncCall call);
}  // namespace detail

/// The outputs of one command, committed together: every file is staged (written and flushed to
/// a temporary beside its target) and only when all are staged are they renamed into place; if
/// one fails, none of the targets is touched. Non-regular targets (devices, FIFOs) are written at
/// commit, in place. Destroying an uncommitted transaction removes what it staged.
class OutputTransaction {
 public:
  OutputTransaction() = default;
  OutputTransaction(const OutputTransaction&) = delete;
  OutputTransaction& operator=(const OutputTransaction&) = delete;
  ~OutputTransaction();
  /// Checks, before any work, that `path` can be written (not a directory, its folder exists and
  /// takes files). Returns the reason when not.
  static std::string checkWritable(const std::string& path);
  /// Stages one file. Returns the reason when it cannot be staged.
  std::string stage(const std::string& path, std::string content);
  /// Opens a file to be written in pieces (a streamed CSV): a regular target gets a temporary
  /// that becomes the target at commit; a non-regular one (a device, a FIFO) is opened in place
  /// and receives the data as it is appended. Sets `handle` for append().
  std::string open(const std::string& path, std::size_t& handle);
  /// Appends to an opened file. Returns the reason (with the errno) when the write fails.
  std::string append(std::size_t handle, std::string_view data);
  /// The same for several pieces in order, in one write (writev) where they fit.
  std::string append(std::size_t handle, std::span<const std::string_view> pieces);
  /// Renames every staged file into place (and writes the in-place ones). Returns the reason
  /// and the path when one fails; the ones renamed before it stay (a rename does not fail once
  /// its temporary exists, short of the folder vanishing).
  std::string commit();

 private:
  struct Staged {
    std::string path;
    std::string temp;       // the named temporary; empty for a non-regular target
    std::string content;    // a non-regular target staged whole: written in place at commit
    int fd = -1;            // open while being written
    bool unnamed = false;   // an O_TMPFILE not linked yet
    bool in_place = false;  // a non-regular target opened for streaming
    long long written = 0;  // bytes appended so far (streamed files)
    long long synced = 0;   // bytes whose writeback was started
    std::shared_ptr<class DataSyncer> syncer;  // a streamed temporary's flushes (output.cpp)
  };
  static constexpr long long kSyncBytes = 1 << 20;  // writeback started in pieces this large
  static std::string finish(Staged& s);
  std::vector<Staged> staged_;
};

}  // namespace quadtrack
