#pragma once
// Automatic tuning in the window: tick parameters (PID gains, MPC weights, horizons) with
// bounds, pick a cost, run particle swarm optimisation in the background on all cores with a
// progress bar and the best cost plotted per iteration, cancel within a second, and apply the
// best parameters as one undoable step. The current parameters are never touched until Apply.

#include <QCheckBox>
#include <QComboBox>
#include <QDialog>
#include <QLabel>
#include <QLineSeries>
#include <QProgressBar>
#include <QPushButton>
#include <QSpinBox>
#include <QTableWidget>
#include <QValueAxis>
#include <atomic>
#include <optional>
#include <thread>

#include "number_spin_box.h"
#include "quadtrack/tuning.h"
#include "scenario_model.h"

namespace quadtrack::ui {

class TuningDialog : public QDialog {
  Q_OBJECT
 public:
  explicit TuningDialog(ScenarioModel* model, QWidget* parent = nullptr);
  ~TuningDialog() override;

  /// Rebuilds the parameter table for the model's current scenario.
  /// Re-reads the "Current" column from the model (connected to every change of it).
  void refreshCurrent();
  void reload();
  /// Ticks exactly the given parameter paths (the others are unticked).
  void selectOnly(const std::vector<std::string>& paths);
  QSpinBox* swarm() { return swarm_; }
  QSpinBox* iterations() { return iterations_; }
  QSpinBox* seed() { return seed_; }
  QComboBox* costKind() { return cost_; }
  QTableWidget* table() { return table_; }

  /// The spec the table and the settings describe (not validated).
  TuneSpec spec() const;
  /// The cost's effort weight field, for tests that type into it.
  NumberSpinBox* effortBox() { return effort_; }
  /// Validates and starts the tuning; returns false (with the reasons shown) when refused.
  bool start();
  void cancel();
  /// Applies the best parameters through the undo stack (one step). False when none.
  bool apply();
  bool isRunning() const { return running_; }
  const std::optional<TuneResult>& result() const { return result_; }
  QString statusText() const { return status_->text(); }

 signals:
  void finished();
  /// The best parameters were applied to the scenario (the window then shows their run).
  void applied();

 private:
  void onProgress(const PsoProgress& p);
  void onDone(const TuneResult& r);
  void join();

  ScenarioModel* model_;
  QTableWidget* table_;
  QComboBox *cost_, *axis_;
  NumberSpinBox* effort_;
  QSpinBox *swarm_, *iterations_, *seed_;
  QPushButton *start_, *cancel_, *apply_;
  QProgressBar* progress_;
  QLabel* status_;
  QLineSeries* history_;
  QValueAxis *hx_, *hy_;
  std::thread thread_;
  std::atomic<bool> cancel_flag_{false};
  bool running_ = false;
  Scenario base_;
  TuneSpec spec_;
  std::optional<TuneResult> result_;
};

}  // namespace quadtrack::ui
