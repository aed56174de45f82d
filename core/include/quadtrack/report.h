#pragma once
/// \file report.h
/// Reports regenerated from the simulation, headless and without Qt (document.h renders them):
///   - the thesis report: Chapter 5 as a document. Every figure of §5.1-§5.3 redrawn from the
///     bundled presets and captioned with the thesis figure it corresponds to, the claims of the
///     chapter turned into checks with the measured value and PASS/FAIL, the Table 5.2 study
///     (the SSE of every row for every loop beside the printed one), the tuning result (the
///     particle swarm on the specs of resources/tuning/), the corrections and choices of
///     docs/model.md, and the provenance (version, commit, every run's scenario JSON);
///   - the report of one scenario: its plots, metrics, linear analysis, parameters and JSON.
/// Deterministic apart from one line (the date and the machine's speed figures); with
/// ReportOptions::timing off and a fixed date the output is byte-identical run to run.
#include <functional>
#include <string>
#include <vector>

#include "quadtrack/comparison.h"
#include "quadtrack/document.h"
#include "quadtrack/scenario.h"

namespace quadtrack {

struct ReportOptions {
  std::string version;    ///< the program's version ("0.9.0")
  std::string commit;     ///< the source revision it was built from ("unknown" when not known)
  std::string generated;  ///< the date line's date, e.g. "2026-12-14 17:30 UTC"
  /// Measure and print the machine's speed (wall time of the runs, real-time factor): the only
  /// figures that differ run to run. Off: the report is byte-identical for a fixed date.
  bool timing = true;
  /// Thesis report: run the particle swarm on the bundled tuning specs (about a minute on two
  /// cores). Off: the section says it was skipped.
  bool tuning = true;
  /// Overrides of the specs' swarm size and iterations (0 = as the spec says); a smaller swarm
  /// gives a quicker, different (still deterministic) result, and the section says so.
  int tuning_swarm = 0, tuning_iterations = 0;
  /// Thesis report: the comparison of Chapter 6's future work (comparison.h: two learned
  /// models and 36 flights, ~20 s on two cores). Off: the section says it was skipped.
  bool comparison = true;
  /// Its settings (a shorter flight or a smaller learning spec gives a quicker, different
  /// table; the section says so when the flights are not the presets' 40 s).
  ComparisonOptions comparison_options;
  /// Called with a short line as each part starts (e.g. "Table 5.2: row 3 of 7").
  std::function<void(const std::string&)> progress;
};

/// One statement of the thesis turned into a check.
struct Claim {
  std::string section;    ///< "5.1.1"
  std::string figures;    ///< the thesis figures it rests on, "5.2-5.4"
  std::string statement;  ///< what the thesis says
  std::string criterion;  ///< how it is checked, with the tolerance
  std::string measured;   ///< the measured value(s)
  bool pass = false;
};

/// A report ready to be written.
struct Report {
  doc::Document document;
  std::vector<Claim> claims;
  long runs = 0;  ///< simulations flown for it
};

/// Chapter 5 of the thesis, regenerated.
Report thesisReport(const ReportOptions& o);
/// One scenario (valid; throws InputError otherwise): its run, metrics, analysis and parameters.
/// `source` names where it came from (a preset name or a file) in the text.
Report scenarioReport(const Scenario& sc, const std::string& source, const ReportOptions& o);

/// Writes DIR/report.html and DIR/report.pdf (DIR is created when missing), both atomically and
/// together (an OutputTransaction). Returns the reason when they cannot be written, else "".
std::string writeReport(const Report& r, const std::string& dir);

/// The bundled tuning specs (resources/tuning/*.json, compiled in): name (the preset they tune)
/// and JSON text.
const std::vector<std::pair<std::string, std::string>>& bundledTuningSpecs();
/// docs/model.md as it was when the program was built (compiled in).
const std::string& modelDocument();

}  // namespace quadtrack
