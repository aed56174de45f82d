#pragma once
/// \file number_spin_box.h
/// A spin box for a parameter's value in the Tools dialogs (a sweep's range, a Monte Carlo
/// distribution's bounds).

#include <QDoubleSpinBox>
#include <QString>
#include <QValidator>

namespace quadtrack::ui {

/// Takes any double as it is typed, in plain or scientific notation ("7.5e-7", "-0.25", "18"),
/// and shows a value in its shortest round-trip form ("7.5e-07", "0.5", "18"), as the scenario
/// file and the parameter editors do. QDoubleSpinBox's own text has a fixed number of decimals
/// and no exponent: with 6 decimals the drag factor 7.5e-7 could not be entered (it showed
/// 0.000001), and "5e-7" typed became 57 (the 'e' and '-' were dropped). Text that is no number
/// yet but may become one ("1e-", "-") is let through while typed; the value is taken when the
/// field is left or Enter is pressed (not the numbers on the way: "1" of "1e-7"), and an
/// unfinished or out-of-range entry then goes back to the value before. commit() takes what is
/// typed as leaving the field does (the dialogs' Run, whatever has the focus). The arrow keys and
/// the wheel change the second significant digit (7.5e-7 -> 7.6e-7, 20 -> 21; 0 -> 0.1).
class NumberSpinBox : public QDoubleSpinBox {
  Q_OBJECT
 public:
  explicit NumberSpinBox(QWidget* parent = nullptr);
  QString textFromValue(double value) const override;
  double valueFromText(const QString& text) const override;
  QValidator::State validate(QString& text, int& pos) const override;
  void fixup(QString& text) const override;
  void stepBy(int steps) override;
  /// Takes the typed text as leaving the field does.
  void commit() { interpretText(); }
  /// The value `steps` arrow steps from `value`, within the range (what stepBy sets).
  double stepped(double value, int steps) const;
};

}  // namespace quadtrack::ui
