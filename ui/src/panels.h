#pragma once
// The three editor panels: scenario (preset, reference, duration, initial state), vehicle
// (Table 5.1 and rotor limits, hover speed derived live) and controller (PID gains, MPC
// horizons/sample time/weights, attitude loops). Every numeric value has a field and a slider.

#include <QComboBox>
#include <QFormLayout>
#include <QGroupBox>
#include <QLabel>
#include <QPushButton>
#include <QScrollArea>
#include <vector>

#include "number_editor.h"
#include "scenario_model.h"

namespace quadtrack::ui {

class EditorPanel : public QScrollArea {
  Q_OBJECT
 public:
  explicit EditorPanel(ScenarioModel* model, QWidget* parent = nullptr);
  /// Re-reads every editor from the model and shows the groups that apply.
  virtual void refreshAll();
  /// The numeric editor of a JSON path, or nullptr.
  NumberEditor* editor(const std::string& path) const;
  /// As wide as the editors need (never a horizontal scroll bar, nothing clipped).
  QSize minimumSizeHint() const override;
  /// Also its preferred width: the dock area starts as narrow as its widest panel needs, and
  /// the plots get the rest.
  QSize sizeHint() const override;

 protected:
  QGroupBox* addGroup(const QString& title);
  /// A field element's editor, described by the registry.
  /// `label` replaces the registry's (e.g. without a prefix the group already says).
  NumberEditor* addNumber(QGroupBox* group, const std::string& path, const QString& label = {});
  /// One editor per element of an array field (or the scalar itself).
  void addNumbers(QGroupBox* group, const std::string& path);
  ChoiceEditor* addChoice(QGroupBox* group, const std::string& path, const QString& label,
                          std::vector<std::pair<QString, std::string>> options);
  /// Hook for the panels that show or hide groups by the scenario's type.
  virtual void updateVisibility() {}

  ScenarioModel* model_;
  QWidget* body_;
  std::vector<NumberEditor*> numbers_;
  std::vector<ChoiceEditor*> choices_;
};

class ScenarioPanel : public EditorPanel {
  Q_OBJECT
 public:
  explicit ScenarioPanel(ScenarioModel* model, QWidget* parent = nullptr);
  QComboBox* presetCombo() { return presets_; }
  void refreshAll() override;

 signals:
  void presetChosen(const QString& name);
  void openRequested();
  /// "Choose..." in the imported-trajectory group: the window asks for a CSV file.
  void csvRequested();
  void saveRequested();

 private:
  void updateVisibility() override;
  QComboBox* presets_;
  QLabel* description_;
  QGroupBox *setpoint_, *circle_, *helix_, *figure8_, *waypoints_, *csv_, *reference_, *open_loop_;
  QLabel* waypoint_list_ = nullptr;
  QLabel* csv_file_ = nullptr;
};

class VehiclePanel : public EditorPanel {
  Q_OBJECT
 public:
  explicit VehiclePanel(ScenarioModel* model, QWidget* parent = nullptr);
  void refreshAll() override;
  QLabel* hoverLabel() { return hover_; }

 private:
  QLabel* hover_;
};

/// The world beyond the thesis (docs/model.md §13): rotor lag, drag, wind, gusts, turbulence,
/// sensor noise and delay, and the simulated vehicle's differences from the controllers' one.
/// Every default is the thesis's ideal world.
class DisturbancePanel : public EditorPanel {
  Q_OBJECT
 public:
  explicit DisturbancePanel(ScenarioModel* model, QWidget* parent = nullptr);
  void refreshAll() override;
  QLabel* summaryLabel() { return summary_; }

 private:
  QLabel *summary_, *gusts_;
};

class ControllerPanel : public EditorPanel {
  Q_OBJECT
 public:
  explicit ControllerPanel(ScenarioModel* model, QWidget* parent = nullptr);
  /// The NMPC's learned model line: the file and what it learned, or "none".
  QString learnedModelText() const;

 signals:
  /// "Learn…" in the NMPC group: open Tools -> Learn model.
  void learnRequested();

 private:
  void updateVisibility() override;
  /// The learned model's line and its buttons (Choose, None, Learn) in `group`.
  void addLearnedModelRow(QGroupBox* group);
  QGroupBox *mpc_, *nmpc_, *attitude_, *pid_;
  std::vector<QLabel*> learned_;
};

}  // namespace quadtrack::ui
