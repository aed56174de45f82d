#pragma once
// The Analysis dock: inside the controller. From the editor's description (recomputed live as
// gains and weights change; core analysis.h): a table of every loop's stability, margins and
// crossover, the closed-loop poles of the chosen loop on the unit circle, and its Bode plots
// with the margins marked. From the run: the MPC sample times as a histogram and, with the
// constrained E-SSPC, the binding constraints over time.

#include <QChart>
#include <QChartView>
#include <QComboBox>
#include <QLabel>
#include <QLineSeries>
#include <QLogValueAxis>
#include <QScatterSeries>
#include <QScrollArea>
#include <QTabWidget>
#include <QVBoxLayout>
#include <QValueAxis>
#include <QWidget>
#include <optional>
#include <vector>

#include "quadtrack/analysis.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

namespace quadtrack::ui {

class AnalysisPanel : public QWidget {
  Q_OBJECT
 public:
  explicit AnalysisPanel(QWidget* parent = nullptr);

  /// Recomputes the analysis of `sc` (an invalid description shows its first problem instead).
  void setScenario(const Scenario& sc);
  /// The run's MPC samples: their wall times (histogram) and binding rows (timeline).
  void setRun(const std::vector<MpcPrediction>& samples, bool constrained);
  void setDark(bool dark);

  /// The analysis shown (none for an invalid description).
  const std::optional<Analysis>& analysis() const { return analysis_; }
  QString message() const { return message_->text(); }
  QString tableText() const { return table_->text(); }
  QComboBox* loopSelector() { return loop_; }
  QTabWidget* tabs() { return tabs_; }
  QChart* polesChart() { return poles_view_->chart(); }
  QChart* magnitudeChart() { return mag_view_->chart(); }
  QChart* phaseChart() { return phase_view_->chart(); }
  QChart* histogramChart() { return hist_view_->chart(); }
  QChart* timelineChart() { return timeline_view_->chart(); }
  /// The binding-constraint timeline is shown (only for runs with constraints).
  bool timelineShown() const { return !timeline_view_->isHidden(); }
  /// Units of Re and Im per pixel of the pole plot's area, horizontally and vertically
  /// (equal once laid out: the unit circle is round).
  std::pair<double, double> poleScale() const;
  /// Points of the poles shown (for tests).
  int polesShown() const { return poles_ ? static_cast<int>(poles_->count()) : 0; }
  /// Samples in the histogram (for tests).
  long histogramSamples() const { return hist_samples_; }
  /// How many times the Solver tab was given a run (for tests).
  long runUpdates() const { return run_updates_; }
  /// The loop table is a tab of its own ("Loops") because the dock is short.
  bool compactLayout() const { return compact_; }
  /// The Bode charts lie side by side (compact) or one above the other.
  bool bodeSideBySide() const { return bode_layout_->direction() == QBoxLayout::LeftToRight; }
  /// Below this height of the dock's content the layout is compact [px].
  static constexpr int kRoomyHeight = 460;
  static constexpr int kCompactHeight = 200;

 protected:
  bool eventFilter(QObject* watched, QEvent* e) override;

 private:
  void showLoop();
  void fillTable();
  void fitLayout();
  /// The Bode charts' titles and axis titles for the loop shown and the layout (shorter in a
  /// short dock), and the margins' legend markers (hidden without a margin).
  void titleBode();
  /// The pole plot's axes: the wanted ranges widened, about their centre, along the longer side
  /// of the plot area so that a unit of Re and of Im take as many pixels (not while zoomed).
  void fitPoleAxes();
  QChartView* makeView(QChart* chart);

  std::optional<Analysis> analysis_;
  QLabel* message_;
  QLabel* table_;
  QComboBox* loop_;
  QTabWidget* tabs_;
  QChartView *poles_view_, *mag_view_, *phase_view_, *hist_view_, *timeline_view_;
  QScatterSeries* poles_ = nullptr;
  QLineSeries* circle_ = nullptr;
  QLineSeries *mag_ = nullptr, *phase_ = nullptr, *mag_zero_ = nullptr, *phase_line_ = nullptr;
  QScatterSeries *pm_mark_ = nullptr, *gm_mark_ = nullptr;
  QLineSeries* hist_ = nullptr;
  QLineSeries *active_z_ = nullptr, *active_xy_ = nullptr;
  QLabel* solver_note_;
  QScrollArea* scroll_;
  QWidget* content_;
  QVBoxLayout* layout_;
  QBoxLayout* bode_layout_ = nullptr;  ///< the Bode page's two charts
  bool compact_ = false;
  QString bode_loop_;         ///< the PID / PD loop in the Bode charts (empty: none)
  double bode_period_s_ = 0;  ///< its sample period
  long hist_samples_ = 0;
  long run_updates_ = 0;
  QString preferred_loop_;  // the loop the user chose last (kept when the list is rebuilt)
  bool dark_ = false;
  double pole_lo_x_ = -1.25, pole_hi_x_ = 1.25, pole_lo_y_ = -1.25, pole_hi_y_ = 1.25;
  bool fitting_poles_ = false;  // a fit of the pole axes is queued
};

}  // namespace quadtrack::ui
