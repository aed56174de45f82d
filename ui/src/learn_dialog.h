#pragma once
// Tools -> Learn model (core learning.h, docs/model.md §18): flies the scenario in the editor and
// seeded excitation manoeuvres on its simulated vehicle (plant.*, drag, wind may differ from the
// controller's vehicle), then fits the NMPC's model correction, in the background with progress,
// the train and validation loss curves as they fall, and cancel. The model file is written
// atomically (QSaveFile); "Use in scenario" sets nmpc.learned_model to it (one undo step).

#include <QChartView>
#include <QDialog>
#include <QDoubleSpinBox>
#include <QLabel>
#include <QLineEdit>
#include <QLineSeries>
#include <QLogValueAxis>
#include <QProgressBar>
#include <QPushButton>
#include <QSpinBox>
#include <QValueAxis>
#include <atomic>
#include <thread>

#include "quadtrack/learning.h"
#include "scenario_model.h"

namespace quadtrack::ui {

class LearnDialog : public QDialog {
  Q_OBJECT
 public:
  explicit LearnDialog(ScenarioModel* model, QWidget* parent = nullptr);
  ~LearnDialog() override;
  /// Refreshes the description of what will be flown (the scenario may have changed).
  void reload();
  /// The spec of the form (throws InputError naming the field).
  LearnSpec spec() const;
  void setSpec(const LearnSpec& s);
  void setOutput(const QString& path);
  QString output() const { return out_->text(); }
  bool start();
  void cancel();
  bool isRunning() const { return running_; }
  /// Sets nmpc.learned_model to the written file (and the controller to nmpc), one undo step.
  bool useInScenario();
  QString statusText() const { return status_->text(); }
  const LearnResult& result() const { return result_; }
  QChart* lossChart() { return chart_view_->chart(); }
  int trainPoints() const { return static_cast<int>(train_->count()); }

 signals:
  void finished();

 private:
  void onEpoch(const LearnEpoch& e);
  void onDone(LearnResult r, QString error);
  void join();

  ScenarioModel* model_;
  QLabel* what_;
  QSpinBox *seed_, *flights_, *epochs_, *patience_;
  QDoubleSpinBox* duration_;
  QLineEdit *hidden_, *out_;
  QPushButton *browse_, *start_, *cancel_, *use_;
  QProgressBar* progress_;
  QLabel* status_;
  QChartView* chart_view_;
  QLineSeries *train_, *val_;
  QValueAxis* ex_;
  QLogValueAxis* ey_;
  double y_lo_ = 1e300, y_hi_ = 0;
  std::thread thread_;
  std::atomic<bool> cancel_flag_{false};
  bool running_ = false;
  bool out_chosen_ = false;  ///< the user named the file: reload() keeps it
  LearnResult result_;
  QString written_;
};

}  // namespace quadtrack::ui
