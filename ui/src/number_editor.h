#pragma once
// Editors bound to one scenario field by its JSON path. A numeric editor is a text field (so
// that any input, even an invalid one, can be typed and explained) plus a slider (log-scaled
// where the range spans decades). Invalid input is marked with the reason and the allowed
// range as a tooltip and is not applied: the model keeps the last valid value.

#include <QComboBox>
#include <QLabel>
#include <QLineEdit>
#include <QSlider>
#include <QWidget>
#include <cmath>
#include <string>
#include <vector>

#include "scenario_model.h"

namespace quadtrack::ui {

/// How an editor shows one number; numberSpec() derives it from the parameter registry.
struct NumberSpec {
  std::string path;  ///< e.g. "mpc.Q_xy[0]"
  QString label;     ///< e.g. "Q x"
  QString unit;      ///< e.g. "m", shown after the field
  double slider_min = 0;
  double slider_max = 1;
  bool log_scale = false;  ///< slider maps logarithmically (weights, tolerances)
  bool integer = false;
  bool allow_none = false;  ///< "none" is a valid entry (no limit)
  bool allow_auto = false;  ///< "auto" is a valid entry (a value derived elsewhere)
  QString help;             ///< one sentence for the tooltip
};

/// The editor spec of a field element ("mpc.Q_xy[2]") from the registry: label, unit, slider
/// range and scale, integer, "none" allowed, help.
NumberSpec numberSpec(const std::string& path);
/// A unit as it reads on screen ("kg m^2" -> "kg m²").
QString displayUnit(const std::string& unit);

class NumberEditor : public QWidget {
  Q_OBJECT
 public:
  NumberEditor(ScenarioModel* model, NumberSpec spec, QWidget* parent = nullptr);
  const NumberSpec& spec() const { return spec_; }
  /// Re-reads the value from the model (no signals are emitted back).
  void refresh();
  bool isInvalid() const { return invalid_; }
  QLineEdit* field() { return edit_; }
  QSlider* slider() { return slider_; }
  /// Types `text` into the field and commits it, as a user would (also used by tests).
  void commitText(const QString& text);

 protected:
  /// Up/Down arrows and the mouse wheel over the field step the value, as in a spin box:
  /// by 1/100 of the slider range (x1.05 on log scales), x10 with Shift.
  bool eventFilter(QObject* watched, QEvent* event) override;

 private:
  void stepBy(int steps, bool coarse);
  /// The value `steps` arrow steps from v (what stepBy commits, before its display rounding).
  double stepped(double v, int steps, bool coarse) const;
  /// Edits the model with `value`, naming `next` (if not empty) as the gesture's next edit.
  Issues editWithHint(const std::string& value, const std::string& next, int merge_id);
  void setInvalid(const Issues& issues);
  int sliderPosition(double v) const;
  double sliderValue(int pos) const;
  void onSlider(int pos);

  ScenarioModel* model_;
  NumberSpec spec_;
  QLineEdit* edit_;
  QSlider* slider_;
  QLabel* unit_;
  bool invalid_ = false;
  bool shown_ = false;       // refresh() has shown a value in force ...
  std::string shown_exact_;  // ... whose exact text is this
  int drag_id_ = 0;
  int last_pos_ = -1;               // the slider's position after its last move ...
  double last_slider_value_ = NAN;  // ... the value it set there ...
  int last_step_ = 0;               // ... and the step of that move
  static int next_drag_id_;
};

class ChoiceEditor : public QWidget {
  Q_OBJECT
 public:
  ChoiceEditor(ScenarioModel* model, std::string path, QString label,
               std::vector<std::pair<QString, std::string>> options, QWidget* parent = nullptr);
  void refresh();
  QComboBox* combo() { return combo_; }

 private:
  ScenarioModel* model_;
  std::string path_;
  std::vector<std::pair<QString, std::string>> options_;
  QComboBox* combo_;
};

}  // namespace quadtrack::ui
