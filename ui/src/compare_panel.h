#pragma once
// Compare runs: pinned runs (each with a name and a colour) are overlaid in every plot and in
// the 3D view; this panel tabulates, per run and per axis, RMSE, maximum error, overshoot,
// settling time (2 %), SSE (5.1), control effort, rotor-limit hits and the parameters that
// differ from the baseline (the first pinned run).

#include <QColor>
#include <QPushButton>
#include <QString>
#include <QTableWidget>
#include <QWidget>
#include <vector>

#include "quadtrack/metrics.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

namespace quadtrack::ui {

struct PinnedRun {
  QString name;
  QColor color;
  Scenario scenario;
  std::vector<Sample> samples;
  Summary summary;      ///< from summarizeSamples()
  long rotor_hits = 0;  ///< controller samples with a clamped rotor
};

/// The pinned runs side by side (runsSideBySideCsv() of quadtrack/run_history.h).
std::string pinnedRunsToCsv(const std::vector<PinnedRun>& runs);

class ComparePanel : public QWidget {
  Q_OBJECT
 public:
  explicit ComparePanel(QWidget* parent = nullptr);
  /// Rebuilds the table: the current run first (if any), then the pinned runs.
  void show(const PinnedRun* current, const std::vector<PinnedRun>& pinned);
  QTableWidget* table() { return table_; }

  enum Column {
    kRun,
    kAxis,
    kRmse,
    kMaxError,
    kOvershoot,
    kSettling,
    kSse,
    kEffort,
    kRotorHits,
    kDiffers,
    kColumns
  };

 signals:
  void pinRequested();
  void removeLastRequested();
  void clearRequested();
  void exportRequested();

 private:
  QTableWidget* table_;
};

}  // namespace quadtrack::ui
