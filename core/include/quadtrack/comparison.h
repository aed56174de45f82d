#pragma once
/// \file comparison.h
/// The comparison the thesis could not make (docs/model.md §18.5): the E-SSPC, the NMPC and the
/// NMPC with a learned model correction, each with and without its offset-free observer, and
/// the E-SSPC with the learned correction as its feed-forward, on the
/// circle, the helix and the figure-eight, on the nominal plant and with the mismatch of the
/// README (the simulated vehicle 30 % heavier than the controllers think, drag 0.3 N s/m per
/// axis, a 1.5 m/s wind). One model is learned per plant, from the circle only: the helix and
/// the figure-eight test how far it carries. The README's table and the thesis report's come
/// from here (quadtrack_bench --comparison prints the Markdown).

#include <functional>
#include <string>
#include <vector>

#include "quadtrack/learning.h"

namespace quadtrack {

struct ComparisonRow {
  std::string reference;   ///< circle, helix, figure8
  std::string plant;       ///< nominal, mismatch
  std::string controller;  ///< e.g. "NMPC + learned model"
  std::string status;      ///< finished / diverged
  double rmse_last_half_m = 0;
  double max_error_last_half_m = 0;             ///< largest |position error| in the last half
  double control_effort = 0;                    ///< RMS rotor deviation from hover / hover
  double sample_p50_us = 0, sample_p99_us = 0;  ///< wall time of one controller sample
};

struct ComparisonOptions {
  double duration_s = 40;  ///< of every flight (the presets' 40 s)
  LearnSpec learn;         ///< how each model is learned
  std::function<void(const std::string&)> progress;
};

struct Comparison {
  std::vector<ComparisonRow> rows;
  LearnedModelInfo nominal_model, mismatch_model;  ///< what each learned model recorded
  double learn_seconds = 0;                        ///< both models, flying and training
};

/// The assignments of the mismatch (--set form).
const std::vector<std::string>& comparisonMismatch();

/// Learns the two models and flies every row (on the work pool; the rows do not depend on it
/// but for the sample times).
Comparison nmpcComparison(const ComparisonOptions& o = {});

/// The README's Markdown table.
std::string comparisonMarkdown(const Comparison& c);

}  // namespace quadtrack
