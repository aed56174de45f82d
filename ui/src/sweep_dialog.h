#pragma once
// Parameter sweeps in the window: one or two parameters over a grid (e.g. hp × R_xy), run in
// the background on all cores; the cost is shown as a line plot (one parameter) or a heat map
// (two); clicking a point or a cell loads those values into the scenario (one undo step).

#include <QChartView>
#include <QCheckBox>
#include <QComboBox>
#include <QDialog>
#include <QFormLayout>
#include <QLabel>
#include <QLineSeries>
#include <QLogValueAxis>
#include <QProgressBar>
#include <QPushButton>
#include <QSpinBox>
#include <QValueAxis>
#include <atomic>
#include <functional>
#include <optional>
#include <thread>

#include "number_spin_box.h"
#include "quadtrack/tuning.h"
#include "scenario_model.h"

namespace quadtrack::ui {

/// The cost over a two-parameter grid, one coloured cell per run (penalised runs grey).
class HeatMap : public QWidget {
  Q_OBJECT
 public:
  explicit HeatMap(QWidget* parent = nullptr);
  void setData(const SweepSpec& spec, const std::vector<SweepPoint>& points);
  void clear();
  /// Cell (i along parameter 1, k along parameter 2) at a widget position, or {-1, -1}.
  std::pair<int, int> cellAt(const QPoint& pos) const;
  /// The text of the tooltip over cell (i, k).
  QString cellText(int i, int k) const;
  QRect cellRect(int i, int k) const;

 signals:
  void cellClicked(int i, int k);

 protected:
  void paintEvent(QPaintEvent*) override;
  void mousePressEvent(QMouseEvent* e) override;
  /// Tooltips name a cell's values, its cost and, for a grey cell, why it was penalised.
  bool event(QEvent* e) override;

 private:
  QRect plotArea() const;
  std::optional<SweepSpec> spec_;
  std::vector<SweepPoint> points_;
};

class SweepDialog : public QDialog {
  Q_OBJECT
 public:
  explicit SweepDialog(ScenarioModel* model, QWidget* parent = nullptr);
  ~SweepDialog() override;
  void reload();

  /// Sets one sweep axis (index 0 or 1) as a user would in the form.
  void setAxis(int index, const std::string& path, double from, double to, int steps, bool log);
  void setSecondAxisEnabled(bool on);
  SweepSpec spec() const;
  bool start();
  void cancel();
  bool isRunning() const { return running_; }
  const std::vector<SweepPoint>& points() const { return points_; }
  /// Loads the values of grid point (i, k) into the scenario (one undo step).
  bool loadPoint(int i, int k);
  HeatMap* heatMap() { return heat_; }
  /// The cost curve of a one-parameter sweep.
  QChart* lineChart() { return line_view_->chart(); }
  /// The range's fields of axis `index` (0 or 1), for tests that type into them.
  NumberSpinBox* fromBox(int index) { return axes_[index].from; }
  NumberSpinBox* toBox(int index) { return axes_[index].to; }
  QString statusText() const { return status_->text(); }

  /// Asked before running more than kMaxSweepRuns (default: a dialog). Tests answer it.
  std::function<bool(long runs)> confirmLarge;

 signals:
  void finished();
  /// A grid point's values were loaded into the scenario (the window then shows its run).
  void pointLoaded();

 private:
  struct AxisWidgets {
    QComboBox* path;
    NumberSpinBox *from, *to;
    QSpinBox* steps;
    QCheckBox* log;
  };
  AxisWidgets addAxisRow(QFormLayout* form, const QString& label);
  void onDone(std::vector<SweepPoint> points);
  void showResult();
  void join();

  ScenarioModel* model_;
  AxisWidgets axes_[2];
  QCheckBox* second_;
  QComboBox* cost_;
  QPushButton *start_, *cancel_;
  QProgressBar* progress_;
  QLabel* status_;
  QChartView* line_view_;
  QLineSeries* line_;
  QValueAxis* x_linear_;
  QLogValueAxis* x_log_;
  QValueAxis* y_;
  bool log_x_ = false;  // the sweep shown was spaced logarithmically (drawn on x_log_)
  HeatMap* heat_;
  std::thread thread_;
  std::atomic<bool> cancel_flag_{false};
  bool running_ = false;
  Scenario base_;
  SweepSpec spec_;
  std::vector<SweepPoint> points_;
};

}  // namespace quadtrack::ui
