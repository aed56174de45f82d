#include "number_spin_box.h"

#include <QLineEdit>
#include <QLocale>
#include <QRegularExpression>
#include <algorithm>
#include <cfloat>
#include <cmath>

namespace quadtrack::ui {

NumberSpinBox::NumberSpinBox(QWidget* parent) : QDoubleSpinBox(parent) {
  // The most decimals QDoubleSpinBox keeps (DBL_MAX_10_EXP + DBL_DIG): it rounds every value it
  // is given to its decimals, and with these that changes no double.
  setDecimals(DBL_MAX_10_EXP + DBL_DIG);
  // The value is what the field holds when it is left or Enter is pressed, not the numbers on
  // the way ("1" while "1e-7" is typed): an unfinished entry then goes back to the value before.
  setKeyboardTracking(false);
  // Room for a long shortest form ("-7.4999999999999997e-07" is 23 characters; most are short).
  setMinimumWidth(fontMetrics().horizontalAdvance(QStringLiteral("-0.000123456789")) + 24);
}

QString NumberSpinBox::textFromValue(double value) const {
  // C-locale digits, as the scenario file and the editors write them.
  return QString::number(value, 'g', QLocale::FloatingPointShortest);
}

double NumberSpinBox::valueFromText(const QString& text) const {
  bool ok = false;
  const double v = text.trimmed().toDouble(&ok);
  return ok && std::isfinite(v) ? v : value();
}

QValidator::State NumberSpinBox::validate(QString& text, int&) const {
  const QString t = text.trimmed();
  bool ok = false;
  const double v = t.toDouble(&ok);
  if (ok && std::isfinite(v))
    return v >= minimum() && v <= maximum() ? QValidator::Acceptable : QValidator::Intermediate;
  // The beginnings of a number: a sign, digits, a point, an exponent without its digits yet.
  static const QRegularExpression partial(
      QStringLiteral("^[+-]?(\\d+\\.?\\d*|\\.\\d*)?([eE][+-]?\\d*)?$"));
  return partial.match(t).hasMatch() ? QValidator::Intermediate : QValidator::Invalid;
}

void NumberSpinBox::fixup(QString& text) const {
  // An entry that is no number in the range when the field is left: the value it had.
  text = textFromValue(value());
}

double NumberSpinBox::stepped(double value, int steps) const {
  // A step of one in the second significant digit; 0.1 from zero.
  const double step =
      value == 0 ? 0.1 : std::pow(10.0, std::floor(std::log10(std::abs(value)))) / 10;
  // Through 12 significant digits, so that 7.5e-7 + 1e-8 shows as 7.6e-07.
  const double next = QString::number(value + steps * step, 'g', 12).toDouble();
  return std::clamp(next, minimum(), maximum());
}

void NumberSpinBox::stepBy(int steps) {
  setValue(stepped(value(), steps));
  selectAll();
}

}  // namespace quadtrack::ui
