#pragma once
/// \file output.h
/// CSV of a run and atomic file writing (temporary file + rename: a failed write never leaves a
/// truncated file under the requested name).

#include <string>
#include <vector>

#include "quadtrack/simulation.h"

namespace quadtrack {

/// The CSV header, in order (SI units, radians).
const char* csvHeader();

/// One row per sample; references that a controller does not track are empty. Numbers use the
/// shortest form that reads back to the same double, so two identical runs give identical bytes.
std::string samplesToCsv(const std::vector<Sample>& samples);

/// Writes `content` to `path` atomically. Returns an empty string on success, else the reason.
/// A regular file (or a new one) is replaced atomically: the content goes to an unnamed
/// temporary file in the same folder (O_TMPFILE where the file system has it, so a kill leaves
/// nothing behind), is flushed to disk, linked and renamed over the target. A target that is not
/// a regular file (a device such as /dev/null, a FIFO, /dev/stdout, a symlink to one) is written
/// in place, never renamed over. Errors carry the errno of the call that failed.
std::string writeFileAtomic(const std::string& path, const std::string& content);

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
  /// Renames every staged file into place (and writes the in-place ones). Returns the reason
  /// and the path when one fails; the ones renamed before it stay (a rename does not fail once
  /// its temporary exists, short of the folder vanishing).
  std::string commit();

 private:
  struct Staged {
    std::string path, temp, content;  // temp empty: written in place at commit
  };
  std::vector<Staged> staged_;
};

}  // namespace quadtrack
