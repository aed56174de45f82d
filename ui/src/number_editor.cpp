#include "number_editor.h"

#include <QHBoxLayout>
#include <QKeyEvent>
#include <QSignalBlocker>
#include <QWheelEvent>
#include <cmath>
#include <cstdlib>

namespace quadtrack::ui {

int NumberEditor::next_drag_id_ = 1;

namespace {
constexpr int kSliderSteps = 1000;
QString rangeText(const NumberSpec& s) {
  QString t = QStringLiteral("Slider range %1 to %2 %3")
                  .arg(s.slider_min)
                  .arg(s.slider_max)
                  .arg(s.unit)
                  .trimmed();
  if (s.log_scale) t += QStringLiteral(" (log scale)");
  if (s.allow_none) t += QStringLiteral("; type \"none\" for no limit");
  if (s.allow_auto) t += QStringLiteral("; type \"auto\" to derive it");
  return t;
}
}  // namespace

QString displayUnit(const std::string& unit) {
  QString u = QString::fromStdString(unit);
  u.replace(QStringLiteral("^2"), QStringLiteral("²"));
  return u;
}

NumberSpec numberSpec(const std::string& path) {
  const ParamRef r = resolveParam(path);
  const ParamSpec& p = *r.spec;
  NumberSpec s;
  s.path = path;
  s.label = QString::fromStdString(p.elementLabel(r.index));
  s.unit = displayUnit(p.unit);
  s.slider_min = p.slider_min;
  s.slider_max = p.slider_max;
  s.log_scale = p.log_scale;
  s.integer = p.kind == ParamKind::kInteger;
  s.allow_none = p.none_allowed;
  s.allow_auto = p.auto_allowed;
  s.help = QString::fromStdString(p.help);
  return s;
}

NumberEditor::NumberEditor(ScenarioModel* model, NumberSpec spec, QWidget* parent)
    : QWidget(parent), model_(model), spec_(std::move(spec)) {
  auto* lay = new QHBoxLayout(this);
  lay->setContentsMargins(0, 0, 0, 0);
  edit_ = new QLineEdit(this);
  edit_->setMinimumWidth(80);
  edit_->setMaximumWidth(110);
  slider_ = new QSlider(Qt::Horizontal, this);
  slider_->setRange(0, kSliderSteps);
  slider_->setMinimumWidth(60);
  unit_ = new QLabel(spec_.unit, this);
  unit_->setMinimumWidth(34);
  lay->addWidget(edit_);
  lay->addWidget(slider_, 1);
  lay->addWidget(unit_);
  setObjectName(QString::fromStdString(spec_.path));
  const QString tip = QStringLiteral("%1\n%2\nField: %3")
                          .arg(spec_.help, rangeText(spec_), QString::fromStdString(spec_.path));
  edit_->setToolTip(tip.trimmed());
  slider_->setToolTip(tip.trimmed());

  connect(edit_, &QLineEdit::editingFinished, this, [this] { commitText(edit_->text()); });
  edit_->installEventFilter(this);
  slider_->installEventFilter(this);
  connect(slider_, &QSlider::sliderPressed, this, [this] { drag_id_ = next_drag_id_++; });
  connect(slider_, &QSlider::sliderReleased, this, [this] { drag_id_ = 0; });
  connect(slider_, &QSlider::valueChanged, this, &NumberEditor::onSlider);
  refresh();
}

int NumberEditor::sliderPosition(double v) const {
  double f;
  if (spec_.log_scale) {
    if (!(v > 0)) return 0;
    f = std::log(v / spec_.slider_min) / std::log(spec_.slider_max / spec_.slider_min);
  } else {
    f = (v - spec_.slider_min) / (spec_.slider_max - spec_.slider_min);
  }
  return static_cast<int>(std::lround(std::clamp(f, 0.0, 1.0) * kSliderSteps));
}

double NumberEditor::sliderValue(int pos) const {
  const double f = static_cast<double>(pos) / kSliderSteps;
  double v = spec_.log_scale ? spec_.slider_min * std::pow(spec_.slider_max / spec_.slider_min, f)
                             : spec_.slider_min + f * (spec_.slider_max - spec_.slider_min);
  if (spec_.integer) return std::round(v);
  // Three significant digits are what a slider can really set.
  const double mag = std::pow(10.0, std::floor(std::log10(std::abs(v) > 0 ? std::abs(v) : 1)) - 2);
  return std::round(v / mag) * mag;
}

void NumberEditor::refresh() {
  const QSignalBlocker b1(edit_), b2(slider_);
  if (const ScenarioModel::Pending* p = model_->pending(spec_.path)) {
    // A refused edit is kept as typed, with its reason, until it fits or is replaced.
    edit_->setText(QString::fromStdString(p->text == "\"none\""   ? "none"
                                          : p->text == "\"auto\"" ? "auto"
                                                                  : p->text));
    setInvalid(p->issues);
    return;
  }
  // Every editor is refreshed after every edit (undo and redo change values behind their
  // backs): one whose value did not change (the same exact text) is left alone, its text,
  // cursor, slider, tooltip and style (measured: 70 % of a slider step's UI time went to
  // rebuilding those of the editors whose values had not moved).
  std::string exact = model_->valueText(spec_.path);
  if (!invalid_ && shown_ && exact == shown_exact_) return;
  shown_exact_ = std::move(exact);
  shown_ = true;
  const double v = model_->number(spec_.path);
  const QString text = QString::fromStdString(model_->displayText(spec_.path));
  if (edit_->text() != text) {
    edit_->setText(text);
    edit_->setCursorPosition(0);
  }
  // "none" (inf) puts the handle at the top, "auto" (NaN) at the bottom.
  slider_->setValue(std::isinf(v) ? kSliderSteps : std::isnan(v) ? 0 : sliderPosition(v));
  // A value the slider did not set (typed, undone, stepped): the next slider move's step counts
  // from where the handle now is.
  if (!(v == last_slider_value_)) {
    last_pos_ = slider_->value();
    last_step_ = 0;
  }
  setInvalid({});
}

void NumberEditor::commitText(const QString& raw) {
  const QString text = raw.trimmed();
  edit_->setText(text);
  if (text.isEmpty()) {
    setInvalid({{spec_.path, "", "is empty: enter a number"}});
    return;
  }
  std::string value = text.toStdString();
  if (text == QStringLiteral("none")) value = "\"none\"";
  if (text == QStringLiteral("auto")) value = "\"auto\"";
  // The value in force, as stored or as shown (6 digits): nothing to change.
  if (model_->valueText(spec_.path) == text.toStdString() ||
      model_->displayText(spec_.path) == text.toStdString()) {
    model_->dropPending(spec_.path);  // back to the value in force: nothing waits
    setInvalid({});
    return;  // nothing changed
  }
  const Issues issues = model_->edit(spec_.path, value);
  setInvalid(issues);
}

bool NumberEditor::eventFilter(QObject* watched, QEvent* event) {
  if (watched == slider_ && event->type() == QEvent::MouseButtonPress) {
    // A press anywhere on the slider is one undo step, the handle dragged or the groove held
    // (which page-steps until release).
    drag_id_ = next_drag_id_++;
  } else if (watched == slider_ && event->type() == QEvent::MouseButtonRelease) {
    drag_id_ = 0;
  } else if (watched == edit_ && event->type() == QEvent::KeyPress) {
    auto* k = static_cast<QKeyEvent*>(event);
    if (k->key() == Qt::Key_Up || k->key() == Qt::Key_Down) {
      stepBy(k->key() == Qt::Key_Up ? 1 : -1, k->modifiers() & Qt::ShiftModifier);
      return true;
    }
  } else if (watched == edit_ && event->type() == QEvent::Wheel && edit_->hasFocus()) {
    auto* w = static_cast<QWheelEvent*>(event);
    stepBy(w->angleDelta().y() > 0 ? 1 : -1, w->modifiers() & Qt::ShiftModifier);
    return true;
  }
  return QWidget::eventFilter(watched, event);
}

double NumberEditor::stepped(double v, int steps, bool coarse) const {
  const int n = coarse ? 10 * steps : steps;
  if (spec_.integer) return v + n;
  if (spec_.log_scale && v > 0) return v * std::pow(1.05, n);
  return v + n * (spec_.slider_max - spec_.slider_min) / 100.0;
}

Issues NumberEditor::editWithHint(const std::string& value, const std::string& next, int merge_id) {
  if (!next.empty() && next != value) model_->setNextEditHint(Assignment{spec_.path, next});
  const Issues issues = model_->edit(spec_.path, value, merge_id);
  model_->setNextEditHint(std::nullopt);  // valid only for this edit's what-if request
  return issues;
}

void NumberEditor::stepBy(int steps, bool coarse) {
  const double v = model_->number(spec_.path);
  if (!std::isfinite(v)) return;
  // The stepped value as shown (0.5 + 0.1 is 0.6, not 0.6000000000000001).
  const std::string text = formatDisplay(stepped(v, steps, coarse));
  // The same key once more steps from the value this step leaves (the text read back).
  const std::string next =
      formatDisplay(stepped(std::strtod(text.c_str(), nullptr), steps, coarse));
  model_->setNextEditHint(Assignment{spec_.path, next});
  commitText(QString::fromStdString(text));
  model_->setNextEditHint(std::nullopt);
}

void NumberEditor::onSlider(int pos) {
  const double v = sliderValue(pos);
  const std::string value = formatDisplay(v);
  {
    const QSignalBlocker b(edit_);
    edit_->setText(QString::fromStdString(value));
  }
  // A steady gesture moves the handle by the same step again (a drag at an even pace, the
  // arrow keys, page steps): once a step has repeated, the position one more step on is the
  // hint for the next what-if run. A hand that jumps names none, so no core is spent on
  // guesses that would not be asked for.
  std::string next;
  const int step = last_pos_ >= 0 ? pos - last_pos_ : 0;
  const bool steady = step != 0 && step == last_step_;
  last_step_ = step;
  last_pos_ = pos;
  last_slider_value_ = std::strtod(value.c_str(), nullptr);
  if (steady && pos + step >= 0 && pos + step <= kSliderSteps)
    next = formatDisplay(sliderValue(pos + step));
  setInvalid(editWithHint(value, next, drag_id_ > 0 ? drag_id_ : 0));
}

void NumberEditor::setInvalid(const Issues& issues) {
  const bool was_styled = invalid_;
  invalid_ = !issues.empty();
  setProperty("invalid", invalid_);
  if (invalid_) {
    QString tip;
    for (const Issue& i : issues)
      tip += QString::fromStdString(i.message()) + QLatin1Char('\n');
    tip += rangeText(spec_);
    edit_->setToolTip(tip);
    edit_->setStyleSheet(
        QStringLiteral("QLineEdit { background: #ffd6d6; border: 1px solid #c00; }"));
  } else {
    QString tip = QStringLiteral("%1\n%2\nField: %3")
                      .arg(spec_.help, rangeText(spec_), QString::fromStdString(spec_.path));
    const std::string exact = model_->valueText(spec_.path);
    if (exact != model_->displayText(spec_.path))
      tip += QStringLiteral("\nExact value: %1").arg(QString::fromStdString(exact));
    if (edit_->toolTip() != tip.trimmed()) edit_->setToolTip(tip.trimmed());
    // Setting even an empty style sheet re-polishes the widget: only when leaving the red.
    if (was_styled) edit_->setStyleSheet(QString());
  }
}

ChoiceEditor::ChoiceEditor(ScenarioModel* model, std::string path, QString label,
                           std::vector<std::pair<QString, std::string>> options, QWidget* parent)
    : QWidget(parent), model_(model), path_(std::move(path)), options_(std::move(options)) {
  auto* lay = new QHBoxLayout(this);
  lay->setContentsMargins(0, 0, 0, 0);
  combo_ = new QComboBox(this);
  for (const auto& o : options_)
    combo_->addItem(o.first);
  combo_->setToolTip(label + QStringLiteral("\nField: ") + QString::fromStdString(path_));
  lay->addWidget(combo_, 1);
  setObjectName(QString::fromStdString(path_));
  connect(combo_, &QComboBox::currentIndexChanged, this, [this](int i) {
    if (i < 0) return;
    const Issues issues = model_->edit(path_, options_[i].second);  // a bare word is a name
    if (!issues.empty()) {
      refresh();
      combo_->setToolTip(QString::fromStdString(issues.front().message()));
    }
  });
  refresh();
}

void ChoiceEditor::refresh() {
  const std::string v = model_->valueText(path_);
  const QSignalBlocker b(combo_);
  for (std::size_t i = 0; i < options_.size(); ++i)
    if (v == options_[i].second) combo_->setCurrentIndex(static_cast<int>(i));
}

}  // namespace quadtrack::ui
