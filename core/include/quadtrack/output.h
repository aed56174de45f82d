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
std::string writeFileAtomic(const std::string& path, const std::string& content);

}  // namespace quadtrack
