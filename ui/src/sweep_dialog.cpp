#include "sweep_dialog.h"

#include <nlohmann/json.hpp>

#include <QFormLayout>
#include <QHBoxLayout>
#include <QHelpEvent>
#include <QLogValueAxis>
#include <QMessageBox>
#include <QMouseEvent>
#include <QPainter>
#include <QScatterSeries>
#include <QToolTip>
#include <QVBoxLayout>
#include <QValueAxis>
#include <algorithm>
#include <cmath>

#include "handoff.h"
#include "plot_panel.h"  // showHorizontalAxis
#include "screen_fit.h"

namespace quadtrack::ui {

namespace {
/// A perceptually ordered colour ramp (dark blue -> green -> yellow), t in [0, 1].
QColor ramp(double t) {
  t = std::clamp(t, 0.0, 1.0);
  const QColor stops[] = {QColor(0x44, 0x01, 0x54), QColor(0x3b, 0x52, 0x8b),
                          QColor(0x21, 0x91, 0x8c), QColor(0x5e, 0xc9, 0x62),
                          QColor(0xfd, 0xe7, 0x25)};
  const double x = t * 4;
  const int i = std::min(3, static_cast<int>(x));
  const double f = x - i;
  auto mix = [&](int a, int b) { return static_cast<int>(a + f * (b - a)); };
  return QColor(mix(stops[i].red(), stops[i + 1].red()),
                mix(stops[i].green(), stops[i + 1].green()),
                mix(stops[i].blue(), stops[i + 1].blue()));
}
/// The registry's tunable fields for the active controller, then the vehicle's (robustness).
QStringList candidatePaths(const Scenario& s) {
  QStringList out;
  for (const ParamRef& r : tunableParams(s, true))
    out << QString::fromStdString(r.path());
  return out;
}
}  // namespace

// ---------------------------------------------------------------------------------------------

HeatMap::HeatMap(QWidget* parent) : QWidget(parent) {
  setMinimumSize(420, 300);
  setMouseTracking(true);
}

void HeatMap::clear() {
  spec_.reset();
  points_.clear();
  update();
}

void HeatMap::setData(const SweepSpec& spec, const std::vector<SweepPoint>& points) {
  spec_ = spec;
  points_ = points;
  update();
}

QRect HeatMap::plotArea() const {
  return rect().adjusted(90, 30, -110, -50);
}

QRect HeatMap::cellRect(int i, int k) const {
  if (!spec_ || spec_->axes.size() < 2) return {};
  const QRect a = plotArea();
  const int n0 = static_cast<int>(spec_->axes[0].values.size());
  const int n1 = static_cast<int>(spec_->axes[1].values.size());
  const double w = static_cast<double>(a.width()) / n0, h = static_cast<double>(a.height()) / n1;
  // Parameter 1 along x, parameter 2 along y (upwards).
  return QRectF(a.left() + i * w, a.bottom() - (k + 1) * h, w, h).toAlignedRect();
}

std::pair<int, int> HeatMap::cellAt(const QPoint& pos) const {
  if (!spec_ || spec_->axes.size() < 2) return {-1, -1};
  for (int i = 0; i < static_cast<int>(spec_->axes[0].values.size()); ++i)
    for (int k = 0; k < static_cast<int>(spec_->axes[1].values.size()); ++k)
      if (cellRect(i, k).contains(pos)) return {i, k};
  return {-1, -1};
}

QString HeatMap::cellText(int i, int k) const {
  if (!spec_ || spec_->axes.size() < 2) return {};
  const int n1 = static_cast<int>(spec_->axes[1].values.size());
  const std::size_t idx = static_cast<std::size_t>(i * n1 + k);
  if (i < 0 || k < 0 || idx >= points_.size()) return {};
  const SweepPoint& p = points_[idx];
  QString t = QStringLiteral("%1 = %2\n%3 = %4\n")
                  .arg(QString::fromStdString(spec_->axes[0].path))
                  .arg(p.values[0], 0, 'g', 6)
                  .arg(QString::fromStdString(spec_->axes[1].path))
                  .arg(p.values[1], 0, 'g', 6);
  if (p.cost.cancelled) return t + tr("cancelled");
  if (p.cost.diverged) return t + tr("penalised: %1").arg(QString::fromStdString(p.cost.reason));
  return t + tr("cost %1 (click to load)").arg(p.cost.cost, 0, 'g', 6);
}

bool HeatMap::event(QEvent* e) {
  if (e->type() == QEvent::ToolTip) {
    auto* h = static_cast<QHelpEvent*>(e);
    const auto [i, k] = cellAt(h->pos());
    const QString text = cellText(i, k);
    if (text.isEmpty())
      QToolTip::hideText();
    else
      QToolTip::showText(h->globalPos(), text, this);
    return true;
  }
  return QWidget::event(e);
}

void HeatMap::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), Qt::white);
  if (!spec_ || spec_->axes.size() < 2 || points_.empty()) {
    p.drawText(rect(), Qt::AlignCenter, tr("Sweep two parameters to see the cost as a heat map."));
    return;
  }
  const int n1 = static_cast<int>(spec_->axes[1].values.size());
  double lo = 0, hi = 0;
  bool any = false;
  for (const SweepPoint& s : points_) {
    if (s.cost.diverged || s.cost.cancelled) continue;
    lo = any ? std::min(lo, s.cost.cost) : s.cost.cost;
    hi = any ? std::max(hi, s.cost.cost) : s.cost.cost;
    any = true;
  }
  // Log colouring when the costs span decades.
  const bool logc = any && lo > 0 && hi / lo > 100;
  auto t = [&](double c) {
    if (hi == lo) return 0.5;
    return logc ? std::log(c / lo) / std::log(hi / lo) : (c - lo) / (hi - lo);
  };
  for (std::size_t idx = 0; idx < points_.size(); ++idx) {
    const int i = static_cast<int>(idx) / n1, k = static_cast<int>(idx) % n1;
    const SweepPoint& s = points_[idx];
    const QRect r = cellRect(i, k);
    p.fillRect(
        r, (s.cost.diverged || s.cost.cancelled) ? QColor(200, 200, 200) : ramp(t(s.cost.cost)));
    p.setPen(QColor(255, 255, 255, 120));
    p.drawRect(r.adjusted(0, 0, -1, -1));
  }
  p.setPen(Qt::black);
  const QRect a = plotArea();
  auto label = [](double v) { return QString::number(v, 'g', 3); };
  for (int i = 0; i < static_cast<int>(spec_->axes[0].values.size()); ++i) {
    const QRect r = cellRect(i, 0);
    p.drawText(QRect(r.left(), a.bottom() + 4, r.width(), 16), Qt::AlignCenter,
               label(spec_->axes[0].values[i]));
  }
  for (int k = 0; k < n1; ++k) {
    const QRect r = cellRect(0, k);
    p.drawText(QRect(a.left() - 70, r.top(), 64, r.height()), Qt::AlignRight | Qt::AlignVCenter,
               label(spec_->axes[1].values[k]));
  }
  p.drawText(QRect(a.left(), a.bottom() + 22, a.width(), 20), Qt::AlignCenter,
             QString::fromStdString(spec_->axes[0].path));
  p.save();
  p.translate(16, a.center().y());
  p.rotate(-90);
  p.drawText(QRect(-a.height() / 2, -10, a.height(), 20), Qt::AlignCenter,
             QString::fromStdString(spec_->axes[1].path));
  p.restore();
  // Colour bar.
  const QRect bar(a.right() + 20, a.top(), 16, a.height());
  for (int y = 0; y < bar.height(); ++y)
    p.fillRect(QRect(bar.left(), bar.bottom() - y, bar.width(), 1),
               ramp(static_cast<double>(y) / bar.height()));
  p.drawText(QRect(bar.right() + 4, bar.top() - 8, 80, 16), Qt::AlignLeft, label(hi));
  p.drawText(QRect(bar.right() + 4, bar.bottom() - 8, 80, 16), Qt::AlignLeft, label(lo));
  p.drawText(QRect(bar.left() - 10, a.top() - 24, 100, 16), Qt::AlignLeft,
             logc ? tr("cost (log)") : tr("cost"));
}

void HeatMap::mousePressEvent(QMouseEvent* e) {
  const auto [i, k] = cellAt(e->position().toPoint());
  if (i >= 0) emit cellClicked(i, k);
}

// ---------------------------------------------------------------------------------------------

SweepDialog::SweepDialog(ScenarioModel* model, QWidget* parent) : QDialog(parent), model_(model) {
  setWindowTitle(tr("Parameter sweep"));
  setObjectName(QStringLiteral("sweepDialog"));
  confirmLarge = [this](long runs) {
    return QMessageBox::question(this, tr("Large sweep"),
                                 tr("This sweep has %1 runs (more than %2). Run it anyway?")
                                     .arg(runs)
                                     .arg(kMaxSweepRuns)) == QMessageBox::Yes;
  };
  auto* lay = new QVBoxLayout(this);
  auto* form = new QFormLayout;
  axes_[0] = addAxisRow(form, tr("Parameter 1"));
  second_ = new QCheckBox(tr("Second parameter (heat map)"), this);
  form->addRow(QString(), second_);
  axes_[1] = addAxisRow(form, tr("Parameter 2"));
  cost_ = new QComboBox(this);
  cost_->addItem(tr("SSE (5.1), summed over the tracked axes"), QStringLiteral("sse"));
  cost_->addItem(tr("RMSE of the position error"), QStringLiteral("rmse"));
  form->addRow(tr("Cost"), cost_);
  lay->addLayout(form);
  connect(second_, &QCheckBox::toggled, this, &SweepDialog::setSecondAxisEnabled);

  auto* chart = new QChart;
  chart->legend()->hide();
  line_ = new QLineSeries;
  chart->addSeries(line_);
  // Values of any size ("5e-07", "18", "0.5") and costs to the digits a flat curve needs; a
  // log-spaced sweep is drawn on a log axis (showResult swaps them).
  x_linear_ = new QValueAxis;
  x_linear_->setLabelFormat(QStringLiteral("%.4g"));
  x_log_ = new QLogValueAxis(this);
  x_log_->setBase(10);
  x_log_->setLabelFormat(QStringLiteral("%.4g"));
  x_log_->setMinorTickCount(-1);  // the 2..9 lines of each decade
  y_ = new QValueAxis;
  y_->setLabelFormat(QStringLiteral("%.7g"));
  chart->addAxis(x_linear_, Qt::AlignBottom);
  chart->addAxis(y_, Qt::AlignLeft);
  line_->attachAxis(x_linear_);
  line_->attachAxis(y_);
  line_view_ = new QChartView(chart, this);
  line_view_->setMinimumHeight(280);
  heat_ = new HeatMap(this);
  lay->addWidget(line_view_, 1);
  lay->addWidget(heat_, 1);
  connect(line_, &QLineSeries::clicked, this, [this](const QPointF& p) {
    // The nearest grid value of parameter 1.
    if (points_.empty()) return;
    int best = 0;
    for (int i = 0; i < static_cast<int>(points_.size()); ++i)
      if (std::abs(points_[i].values[0] - p.x()) < std::abs(points_[best].values[0] - p.x()))
        best = i;
    loadPoint(best, 0);
  });
  connect(heat_, &HeatMap::cellClicked, this, [this](int i, int k) { loadPoint(i, k); });

  progress_ = new QProgressBar(this);
  status_ = new QLabel(tr("Pick the parameters and their ranges, then Run."), this);
  status_->setWordWrap(true);
  lay->addWidget(progress_);
  lay->addWidget(status_);
  auto* buttons = new QHBoxLayout;
  start_ = new QPushButton(tr("Run sweep"), this);
  cancel_ = new QPushButton(tr("Cancel"), this);
  cancel_->setEnabled(false);
  auto* close = new QPushButton(tr("Close"), this);
  buttons->addWidget(start_);
  buttons->addWidget(cancel_);
  buttons->addStretch(1);
  buttons->addWidget(close);
  lay->addLayout(buttons);
  connect(start_, &QPushButton::clicked, this, [this] { start(); });
  connect(cancel_, &QPushButton::clicked, this, &SweepDialog::cancel);
  connect(close, &QPushButton::clicked, this, &QDialog::close);
  resizeToFitScreen(this, QSize(720, 820));  // screen_fit.h
  reload();
}

SweepDialog::~SweepDialog() {
  cancel_flag_ = true;
  join();
}

void SweepDialog::join() {
  if (thread_.joinable()) thread_.join();
}

SweepDialog::AxisWidgets SweepDialog::addAxisRow(QFormLayout* form, const QString& label) {
  AxisWidgets a;
  auto* row = new QHBoxLayout;
  a.path = new QComboBox(this);
  a.path->setEditable(true);
  a.from = new NumberSpinBox(this);
  a.to = new NumberSpinBox(this);
  for (NumberSpinBox* b : {a.from, a.to})
    b->setRange(-1e9, 1e9);
  a.steps = new QSpinBox(this);
  a.steps->setRange(2, 10000);
  a.steps->setValue(10);
  a.log = new QCheckBox(tr("log"), this);
  row->addWidget(a.path, 2);
  row->addWidget(new QLabel(tr("from"), this));
  row->addWidget(a.from, 1);
  row->addWidget(new QLabel(tr("to"), this));
  row->addWidget(a.to, 1);
  row->addWidget(new QLabel(tr("steps"), this));
  row->addWidget(a.steps);
  row->addWidget(a.log);
  form->addRow(label, row);
  return a;
}

void SweepDialog::reload() {
  const QStringList paths = candidatePaths(model_->scenario());
  for (AxisWidgets& a : axes_) {
    a.path->clear();
    a.path->addItems(paths);
  }
  const ControllerType ctl = model_->scenario().controller;
  if (ctl == ControllerType::kNmpc) {
    setAxis(0, "nmpc.horizon", 5, 40, 8, false);
    setAxis(1, "nmpc.R_input", 1, 100, 12, true);
    setSecondAxisEnabled(second_->isChecked());
    return;
  }
  const bool mpc = ctl == ControllerType::kMpc;
  // hp from hc = 18 up (hp < hc would be invalid and show grey).
  setAxis(0, mpc ? "mpc.hp" : "pid.z.P", mpc ? 18 : 0.1, mpc ? 40 : 5, mpc ? 12 : 12, !mpc);
  setAxis(1, mpc ? "mpc.R_xy[0]" : "pid.z.D", mpc ? 0.5 : 0.1, mpc ? 50 : 5, 12, true);
  setSecondAxisEnabled(second_->isChecked());
}

void SweepDialog::setAxis(int index, const std::string& path, double from, double to, int steps,
                          bool log) {
  AxisWidgets& a = axes_[index];
  a.path->setCurrentText(QString::fromStdString(path));
  a.from->setValue(from);
  a.to->setValue(to);
  a.steps->setValue(steps);
  a.log->setChecked(log);
}

void SweepDialog::setSecondAxisEnabled(bool on) {
  if (second_->isChecked() != on) second_->setChecked(on);
  for (QWidget* w : std::initializer_list<QWidget*>{axes_[1].path, axes_[1].from, axes_[1].to,
                                                    axes_[1].steps, axes_[1].log})
    w->setEnabled(on);
  line_view_->setVisible(!on);
  heat_->setVisible(on);
}

SweepSpec SweepDialog::spec() const {
  nlohmann::json j;
  j["parameters"] = nlohmann::json::array();
  for (int i = 0; i < (second_->isChecked() ? 2 : 1); ++i) {
    const AxisWidgets& a = axes_[i];
    j["parameters"].push_back({{"path", a.path->currentText().toStdString()},
                               {"from", a.from->value()},
                               {"to", a.to->value()},
                               {"steps", a.steps->value()},
                               {"log", a.log->isChecked()}});
  }
  j["cost"] = {{"kind", cost_->currentData().toString().toStdString()}};
  j["confirm_large"] = true;  // the dialog asks the user itself
  return sweepSpecFromJson(j.dump(), "sweep");
}

bool SweepDialog::start() {
  if (running_) return false;
  for (AxisWidgets& a : axes_) {  // what is typed in a range's field counts, focus or not
    a.from->commit();
    a.to->commit();
  }
  base_ = model_->scenario();
  try {
    spec_ = spec();
    log_x_ = axes_[0].log->isChecked() &&
             std::all_of(spec_.axes[0].values.begin(), spec_.axes[0].values.end(),
                         [](double v) { return v > 0; });
    Issues issues;
    for (std::size_t i = 0; i < spec_.axes.size(); ++i)
      append(issues,
             checkNumericPath(base_, spec_.axes[i].path, "parameter " + std::to_string(i + 1)));
    if (!issues.empty()) throw InputError(std::move(issues));
  } catch (const InputError& e) {
    status_->setText(tr("Not started:\n") + QString::fromStdString(e.what()));
    return false;
  }
  long runs = 1;
  for (const auto& a : spec_.axes)
    runs *= static_cast<long>(a.values.size());
  if (runs > kMaxSweepRuns && !(confirmLarge && confirmLarge(runs))) {
    status_->setText(tr("Not started: %1 runs is more than %2 and was not confirmed.")
                         .arg(runs)
                         .arg(kMaxSweepRuns));
    return false;
  }
  join();
  points_.clear();
  heat_->clear();
  line_->clear();
  cancel_flag_ = false;
  running_ = true;
  progress_->setRange(0, static_cast<int>(runs));
  progress_->setValue(0);
  start_->setEnabled(false);
  cancel_->setEnabled(true);
  status_->setText(tr("Running %1 simulations…").arg(runs));
  thread_ = std::thread([this, base = base_, spec = spec_] {
    auto pts = sweep(
        base, spec,
        [this](long done, long) {
          postTo(this, [this, done] { progress_->setValue(static_cast<int>(done)); });
        },
        &cancel_flag_);
    postTo(this, [this, pts = std::move(pts)]() mutable { onDone(std::move(pts)); });
  });
  return true;
}

void SweepDialog::cancel() {
  cancel_flag_ = true;
}

void SweepDialog::onDone(std::vector<SweepPoint> points) {
  join();
  running_ = false;
  points_ = std::move(points);
  start_->setEnabled(true);
  cancel_->setEnabled(false);
  showResult();
  emit finished();
}

void SweepDialog::showResult() {
  long penalised = 0, cancelled = 0;
  int best = -1;
  std::string first_reason;
  for (int i = 0; i < static_cast<int>(points_.size()); ++i) {
    const CostResult& c = points_[i].cost;
    if (c.cancelled) {
      ++cancelled;
    } else if (c.diverged) {
      ++penalised;
      if (first_reason.empty()) first_reason = c.reason;
    } else if (best < 0 || c.cost < points_[best].cost.cost) {
      best = i;
    }
  }
  if (!first_reason.empty()) first_reason = " — e.g. " + first_reason;
  bool flat = false;  // the cost changes by less than 1 ppm over the range
  if (spec_.axes.size() == 2) {
    heat_->setData(spec_, points_);
  } else {
    QList<QPointF> pts;
    for (const SweepPoint& p : points_)
      if (!p.cost.diverged && !p.cost.cancelled) pts.append(QPointF(p.values[0], p.cost.cost));
    QChart* c = line_view_->chart();
    c->setTitle(tr("cost against %1").arg(QString::fromStdString(spec_.axes[0].path)));
    // The axis of the sweep's spacing: log where the values were spaced so (all positive).
    QAbstractAxis* x = log_x_ ? static_cast<QAbstractAxis*>(x_log_) : x_linear_;
    showHorizontalAxis(c, x, {line_}, this);
    line_->replace(pts);
    QValueAxis* y = y_;
    if (!pts.isEmpty()) {
      double xl = pts.front().x(), xh = xl, yl = pts.front().y(), yh = yl;
      for (const QPointF& p : pts) {
        xl = std::min(xl, p.x());
        xh = std::max(xh, p.x());
        yl = std::min(yl, p.y());
        yh = std::max(yh, p.y());
      }
      x->setRange(xl, xh);
      // 5 % of the spread either side, and at least 0.5 ppm of the cost: a spread below what
      // QtCharts tells apart (1e-12 relative; a parameter the cost hardly depends on, e.g. the
      // drag factor) left the axis at 0..1 with the line drawn across it at random.
      const double pad =
          std::max({0.05 * (yh - yl), 5e-7 * std::max(std::abs(yl), std::abs(yh)), 1e-12});
      y->setRange(yl - pad, yh + pad);
      y->applyNiceNumbers();
      flat = pts.size() > 1 && yh - yl <= 1e-6 * std::max(std::abs(yl), std::abs(yh));
      x->setTitleText(QString::fromStdString(spec_.axes[0].path));
      y->setTitleText(tr("cost"));
    }
  }
  QString text = tr("%1 runs").arg(points_.size());
  if (penalised)
    text += tr(", %1 penalised (diverged or invalid, grey; hover for the reason%2)")
                .arg(penalised)
                .arg(QString::fromStdString(first_reason));
  if (cancelled) text += tr(", %1 cancelled").arg(cancelled);
  if (best >= 0) {
    text += tr(". Best cost %1 at").arg(points_[best].cost.cost, 0, 'g', 6);
    for (std::size_t a = 0; a < spec_.axes.size(); ++a)
      text += QStringLiteral(" %1 = %2")
                  .arg(QString::fromStdString(spec_.axes[a].path))
                  .arg(points_[best].values[a], 0, 'g', 6);
  }
  if (flat) text += tr(". The cost changes by less than 1 ppm over this range");
  text += tr(". Click a point or a cell to load it.");
  status_->setText(text);
}

bool SweepDialog::loadPoint(int i, int k) {
  if (points_.empty()) return false;
  const int n1 = spec_.axes.size() > 1 ? static_cast<int>(spec_.axes[1].values.size()) : 1;
  const int idx = i * n1 + k;
  if (idx < 0 || idx >= static_cast<int>(points_.size())) return false;
  // One transaction and one undo step: both values or neither.
  std::vector<Assignment> changes;
  for (std::size_t a = 0; a < spec_.axes.size(); ++a)
    changes.push_back({spec_.axes[a].path, formatNumber(points_[idx].values[a])});
  const Issues issues = model_->editMany(changes, tr("Load sweep point"));
  const bool ok = issues.empty();
  status_->setText(
      status_->text().section(QStringLiteral(". Loaded"), 0, 0) +
      (ok ? tr(". Loaded point %1 (cost %2).").arg(idx + 1).arg(points_[idx].cost.cost, 0, 'g', 6)
          : tr(". Point %1 not loaded: %2")
                .arg(idx + 1)
                .arg(QString::fromStdString(issues.front().message()))));
  if (ok) emit pointLoaded();
  return ok;
}

}  // namespace quadtrack::ui
