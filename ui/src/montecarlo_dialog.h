#pragma once
// Monte Carlo in the window (core montecarlo.h): up to four parameters with their distributions,
// N seeded runs in the background on all cores with progress and cancel, then a histogram of
// any metric with its p5/p50/p95, the divergence rate with its Wilson 95 % interval, and the
// table of runs: a click loads a run's drawn values (and seeds) into the scenario, one undo step.

#include <QChartView>
#include <QCheckBox>
#include <QComboBox>
#include <QDialog>
#include <QLabel>
#include <QLineSeries>
#include <QLogValueAxis>
#include <QProgressBar>
#include <QPushButton>
#include <QSpinBox>
#include <QTableWidget>
#include <QValueAxis>
#include <atomic>
#include <cmath>
#include <thread>
#include <vector>

#include "number_spin_box.h"
#include "quadtrack/montecarlo.h"
#include "scenario_model.h"

namespace quadtrack::ui {

class MonteCarloDialog : public QDialog {
  Q_OBJECT
 public:
  explicit MonteCarloDialog(ScenarioModel* model, QWidget* parent = nullptr);
  ~MonteCarloDialog() override;
  /// Refills the parameter lists from the scenario (keeps what the user chose where it exists).
  void reload();

  static constexpr int kRows = 4;
  /// Sets parameter row i as a user would: a, b are low/high (uniform), mean/std (normal) or
  /// percent (relative; b unused).
  void setParameter(int i, bool on, const std::string& path, Distribution d, double a, double b);
  void setRuns(int runs, int seed);
  /// The spec of the form (throws InputError naming the row and field).
  MonteCarloSpec spec() const;
  bool start();
  void cancel();
  bool isRunning() const { return running_; }
  const std::vector<MonteCarloRun>& runs() const { return runs_; }
  const MonteCarloSummary& summary() const { return summary_; }
  QString statusText() const { return status_->text(); }
  QComboBox* metricSelector() { return metric_; }
  /// The histogram's "log scale": bins of equal width in log10 of the metric, on a log axis,
  /// where every value shown is above zero (else the bins stay linear and the line under the
  /// histogram says why).
  QCheckBox* logScaleBox() { return log_x_; }
  /// Whether the histogram shown has log bins.
  bool histogramIsLog() const { return bin_log_; }
  QTableWidget* runTable() { return table_; }
  /// Row i's value fields (which 0: low / mean / percent, 1: high / std), for tests.
  NumberSpinBox* valueBox(int i, int which) { return which == 0 ? rows_[i].a : rows_[i].b; }
  QChart* histogramChart() { return hist_view_->chart(); }
  /// Loads run i's drawn values and seeds into the scenario (one undo step).
  bool loadRun(long i);
  /// Selects histogram bin `bin` (0 = the lowest values; -1 = none): the bar is outlined and the
  /// runs' table shows only the runs in it. A click on a bar does the same; a click beside the
  /// bars shows every run again. Returns the number of runs shown.
  int selectBin(int bin);
  int selectedBin() const { return selected_bin_; }
  /// The bin under a point of the histogram's value space (-1: not on a bar).
  int binAt(QPointF value) const;

 signals:
  void finished();
  /// A run was loaded into the scenario (the window then shows it).
  void runLoaded();
  /// The band to draw in the time plots changed (nullptr: none; valid during the call).
  void envelopeChanged(const quadtrack::MonteCarloEnvelope* envelope);

 private:
  struct Row {
    QCheckBox* on;
    QComboBox* path;
    QComboBox* dist;
    NumberSpinBox *a, *b;
  };
  void onDone(std::vector<MonteCarloRun> runs);
  void showResult();
  void showHistogram();
  void join();

  ScenarioModel* model_;
  Row rows_[kRows];
  QSpinBox *runs_box_, *seed_;
  QCheckBox *reseed_, *band_;
  QPushButton *start_, *cancel_;
  QProgressBar* progress_;
  QLabel *status_, *stats_, *filter_;
  QComboBox* metric_;
  QCheckBox* log_x_;
  QChartView* hist_view_;
  QValueAxis* hx_linear_;
  QLogValueAxis* hx_log_;  // in the chart instead of hx_linear_ while the bins are log
  QLineSeries* hist_;
  QLineSeries* hist_sel_;  // the selected bar's outline
  // The bins of the histogram shown: [lo + i w, lo + (i + 1) w), the last one closed, of the
  // metric or, with bin_log_, of its log10.
  double bin_lo_ = 0, bin_w_ = 1;
  bool bin_log_ = false;
  double binCoordinate(double v) const { return bin_log_ ? std::log10(v) : v; }
  double binValue(double c) const { return bin_log_ ? std::pow(10.0, c) : c; }
  std::vector<int> bin_count_;
  int selected_bin_ = -1;
  bool eventFilter(QObject* watched, QEvent* event) override;
  QTableWidget* table_;
  std::thread thread_;
  std::atomic<bool> cancel_flag_{false};
  bool running_ = false;
  Scenario base_;
  MonteCarloSpec spec_;
  std::vector<MonteCarloRun> runs_;
  MonteCarloSummary summary_;
  MonteCarloEnvelope envelope_;
  void publishEnvelope();

 public:
  /// Whether the p5-p95 band of the finished runs is drawn in the window's plots.
  void setBandShown(bool on) { band_->setChecked(on); }
  const MonteCarloEnvelope& envelope() const { return envelope_; }
};

}  // namespace quadtrack::ui
