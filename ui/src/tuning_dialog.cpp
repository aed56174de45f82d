#include "tuning_dialog.h"

#include "plot_panel.h"

#include <QChart>
#include <QChartView>
#include <QFormLayout>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QMetaObject>
#include <QVBoxLayout>
#include <cmath>

#include "handoff.h"
#include "screen_fit.h"

namespace quadtrack::ui {

namespace {
enum Column { kTune, kPath, kCurrent, kLower, kUpper, kLog, kColumns };

struct Candidate {
  std::string path;
  bool log;
  bool integer;
};

/// Three significant digits: bounds read as the user would type them.
double round3(double v) {
  if (v == 0 || !std::isfinite(v)) return v;
  const double mag = std::pow(10.0, std::floor(std::log10(std::abs(v))) - 2);
  return std::round(v / mag) * mag;
}

/// The registry's tunable fields for the active controller, with their scale and kind.
std::vector<Candidate> candidates(const Scenario& s) {
  std::vector<Candidate> c;
  for (const ParamRef& r : tunableParams(s))
    c.push_back({r.path(), r.spec->log_scale, r.spec->kind == ParamKind::kInteger});
  return c;
}
}  // namespace

TuningDialog::TuningDialog(ScenarioModel* model, QWidget* parent) : QDialog(parent), model_(model) {
  setWindowTitle(tr("Automatic tuning (particle swarm optimisation)"));
  setObjectName(QStringLiteral("tuningDialog"));
  auto* lay = new QVBoxLayout(this);
  table_ = new QTableWidget(0, kColumns, this);
  table_->setHorizontalHeaderLabels(
      {tr("Tune"), tr("Parameter"), tr("Current"), tr("Lower"), tr("Upper"), tr("Log")});
  table_->horizontalHeader()->setSectionResizeMode(kPath, QHeaderView::Stretch);
  table_->verticalHeader()->hide();
  table_->setMinimumHeight(260);
  lay->addWidget(table_, 2);

  auto* form = new QFormLayout;
  cost_ = new QComboBox(this);
  cost_->addItem(tr("SSE (5.1), summed over the tracked axes"), QStringLiteral("sse"));
  cost_->addItem(tr("SSE (5.1) of one axis"), QStringLiteral("sse_axis"));
  cost_->addItem(tr("RMSE of the position error"), QStringLiteral("rmse"));
  cost_->addItem(tr("RMSE + weighted control effort"), QStringLiteral("rmse_effort"));
  axis_ = new QComboBox(this);
  for (const char* a : {"x", "y", "z", "phi", "theta", "psi"})
    axis_->addItem(QString::fromUtf8(a));
  effort_ = new NumberSpinBox(this);  // any weight, 2.5e-5 too (4 fixed decimals could not)
  effort_->setRange(0, 1000);
  effort_->setValue(0.01);
  auto* cost_row = new QHBoxLayout;
  cost_row->addWidget(cost_, 1);
  cost_row->addWidget(new QLabel(tr("axis"), this));
  cost_row->addWidget(axis_);
  cost_row->addWidget(new QLabel(tr("effort weight"), this));
  cost_row->addWidget(effort_);
  form->addRow(tr("Cost"), cost_row);
  swarm_ = new QSpinBox(this);
  swarm_->setRange(2, 500);
  swarm_->setValue(30);
  iterations_ = new QSpinBox(this);
  iterations_->setRange(0, 1000);
  iterations_->setValue(40);
  seed_ = new QSpinBox(this);
  seed_->setRange(0, 1000000);
  seed_->setValue(1);
  auto* pso_row = new QHBoxLayout;
  pso_row->addWidget(new QLabel(tr("particles"), this));
  pso_row->addWidget(swarm_);
  pso_row->addWidget(new QLabel(tr("iterations"), this));
  pso_row->addWidget(iterations_);
  pso_row->addWidget(new QLabel(tr("seed"), this));
  pso_row->addWidget(seed_);
  pso_row->addStretch(1);
  form->addRow(tr("Swarm"), pso_row);
  lay->addLayout(form);

  auto* chart = new QChart;
  chart->setTitle(tr("Best cost"));
  chart->legend()->hide();
  history_ = new QLineSeries;
  chart->addSeries(history_);
  hx_ = new QValueAxis;
  hx_->setTitleText(tr("iteration"));
  hx_->setLabelFormat(QStringLiteral("%d"));
  hy_ = new QValueAxis;
  hy_->setTitleText(tr("cost"));
  hy_->setLabelFormat(QStringLiteral("%.4g"));
  keepTicksRound(hx_, true);
  keepTicksRound(hy_);
  chart->addAxis(hx_, Qt::AlignBottom);
  chart->addAxis(hy_, Qt::AlignLeft);
  history_->attachAxis(hx_);
  history_->attachAxis(hy_);
  auto* view = new QChartView(chart, this);
  view->setMinimumHeight(200);
  lay->addWidget(view, 1);

  progress_ = new QProgressBar(this);
  status_ = new QLabel(tr("Tick the parameters to tune, then Start."), this);
  status_->setWordWrap(true);
  lay->addWidget(progress_);
  lay->addWidget(status_);
  auto* buttons = new QHBoxLayout;
  start_ = new QPushButton(tr("Start"), this);
  cancel_ = new QPushButton(tr("Cancel"), this);
  apply_ = new QPushButton(tr("Apply best"), this);
  auto* close = new QPushButton(tr("Close"), this);
  cancel_->setEnabled(false);
  apply_->setEnabled(false);
  buttons->addWidget(start_);
  buttons->addWidget(cancel_);
  buttons->addStretch(1);
  buttons->addWidget(apply_);
  buttons->addWidget(close);
  lay->addLayout(buttons);
  connect(start_, &QPushButton::clicked, this, [this] { start(); });
  connect(cancel_, &QPushButton::clicked, this, &TuningDialog::cancel);
  connect(apply_, &QPushButton::clicked, this, [this] { apply(); });
  connect(close, &QPushButton::clicked, this, &QDialog::close);
  resizeToFitScreen(this, QSize(760, 780));  // screen_fit.h
  reload();
  connect(model_, &ScenarioModel::changed, this, [this] { refreshCurrent(); });
}

TuningDialog::~TuningDialog() {
  cancel_flag_ = true;
  join();
}

void TuningDialog::join() {
  if (thread_.joinable()) thread_.join();
}

void TuningDialog::refreshCurrent() {
  // The "Current" column shows the values in force now: after Apply, an undo, a redo, an edit.
  for (int r = 0; r < table_->rowCount(); ++r) {
    QTableWidgetItem* path = table_->item(r, kPath);
    QTableWidgetItem* cur = table_->item(r, kCurrent);
    if (path && cur)
      cur->setText(QString::fromStdString(model_->displayText(path->text().toStdString())));
  }
}

void TuningDialog::reload() {
  const Scenario& s = model_->scenario();
  const auto cands = candidates(s);
  table_->setRowCount(static_cast<int>(cands.size()));
  for (int r = 0; r < static_cast<int>(cands.size()); ++r) {
    const Candidate& c = cands[r];
    const double v = model_->number(c.path);
    auto* tick = new QTableWidgetItem;
    tick->setCheckState(Qt::Unchecked);
    tick->setData(Qt::UserRole, c.integer);
    table_->setItem(r, kTune, tick);
    auto* path = new QTableWidgetItem(QString::fromStdString(c.path));
    path->setFlags(path->flags() & ~Qt::ItemIsEditable);
    table_->setItem(r, kPath, path);
    auto* cur = new QTableWidgetItem(QString::fromStdString(model_->displayText(c.path)));
    cur->setFlags(cur->flags() & ~Qt::ItemIsEditable);
    table_->setItem(r, kCurrent, cur);
    double lo, hi;
    if (c.integer) {
      lo = 1;
      hi = 40;
    } else if (c.log && v > 0) {
      lo = v / 100;
      hi = v * 100;
    } else {
      lo = 0;
      hi = std::max(1.0, 10 * v);
    }
    table_->setItem(r, kLower, new QTableWidgetItem(QString::number(round3(lo), 'g', 6)));
    table_->setItem(r, kUpper, new QTableWidgetItem(QString::number(round3(hi), 'g', 6)));
    auto* log = new QTableWidgetItem;
    log->setCheckState(c.log && v > 0 ? Qt::Checked : Qt::Unchecked);
    table_->setItem(r, kLog, log);
  }
  // Default selection: the gains of the loops that have a step (PID), or the weights (MPC).
  std::vector<std::string> pick;
  for (const Candidate& c : cands) {
    if (s.controller == ControllerType::kNmpc) {
      for (const char* w : {"nmpc.Q_", "nmpc.R_"})
        if (c.path.rfind(w, 0) == 0) pick.push_back(c.path);
      continue;
    }
    if (s.controller == ControllerType::kMpc) {
      // The weights Q, R, G of both subsystems.
      for (const char* w : {"mpc.Q_", "mpc.R_", "mpc.G_"})
        if (c.path.rfind(w, 0) == 0) pick.push_back(c.path);
      continue;
    }
    const auto& e = s.reference.setpoint.euler_rad;
    const bool z = s.reference.setpoint.position_m.z() != s.initial_state.position_m.z();
    const bool on = (c.path.find(".z.") != std::string::npos && z) ||
                    (c.path.find(".roll.") != std::string::npos && e[0] != 0) ||
                    (c.path.find(".pitch.") != std::string::npos && e[1] != 0) ||
                    (c.path.find(".yaw.") != std::string::npos && e[2] != 0);
    if (on) pick.push_back(c.path);
  }
  selectOnly(pick);
  cost_->setCurrentIndex(0);  // SSE (5.1), the thesis's criterion
  start_->setEnabled(!cands.empty());
  if (cands.empty()) status_->setText(tr("Open-loop scenarios have nothing to tune."));
}

void TuningDialog::selectOnly(const std::vector<std::string>& paths) {
  for (int r = 0; r < table_->rowCount(); ++r) {
    const std::string p = table_->item(r, kPath)->text().toStdString();
    const bool on = std::find(paths.begin(), paths.end(), p) != paths.end();
    table_->item(r, kTune)->setCheckState(on ? Qt::Checked : Qt::Unchecked);
  }
}

TuneSpec TuningDialog::spec() const {
  TuneSpec s;
  for (int r = 0; r < table_->rowCount(); ++r) {
    if (table_->item(r, kTune)->checkState() != Qt::Checked) continue;
    TunableParam p;
    p.path = table_->item(r, kPath)->text().toStdString();
    bool ok1 = false, ok2 = false;
    p.lower = table_->item(r, kLower)->text().toDouble(&ok1);
    p.upper = table_->item(r, kUpper)->text().toDouble(&ok2);
    if (!ok1) p.lower = std::nan("");
    if (!ok2) p.upper = std::nan("");
    p.log_scale = table_->item(r, kLog)->checkState() == Qt::Checked;
    p.integer = table_->item(r, kTune)->data(Qt::UserRole).toBool();
    s.params.push_back(p);
  }
  const QString kind = cost_->currentData().toString();
  s.cost.kind = kind == QLatin1String("rmse")          ? CostKind::kRmse
                : kind == QLatin1String("rmse_effort") ? CostKind::kRmseEffort
                                                       : CostKind::kSse;
  if (kind == QLatin1String("sse_axis")) s.cost.axes = {axis_->currentText().toStdString()};
  s.cost.effort_weight = effort_->value();
  s.pso.swarm = swarm_->value();
  s.pso.iterations = iterations_->value();
  s.pso.seed = static_cast<std::uint64_t>(seed_->value());
  return s;
}

bool TuningDialog::start() {
  if (running_) return false;
  effort_->commit();  // what is typed counts, focus or not
  base_ = model_->scenario();
  spec_ = spec();
  const Issues issues = spec_.validate(base_);
  if (!issues.empty()) {
    QString text = tr("Not started:");
    for (const Issue& i : issues)
      text += QLatin1Char('\n') + QString::fromStdString(i.message());
    status_->setText(text);
    return false;
  }
  join();
  result_.reset();
  history_->clear();
  progress_->setRange(0, spec_.pso.iterations);
  progress_->setValue(0);
  cancel_flag_ = false;
  running_ = true;
  start_->setEnabled(false);
  cancel_->setEnabled(true);
  apply_->setEnabled(false);
  status_->setText(tr("Tuning %1 parameters with %2 particles × %3 iterations…")
                       .arg(spec_.params.size())
                       .arg(spec_.pso.swarm)
                       .arg(spec_.pso.iterations));
  thread_ = std::thread([this, base = base_, spec = spec_] {
    const TuneResult r = tune(
        base, spec, [this](const PsoProgress& p) { postTo(this, [this, p] { onProgress(p); }); },
        &cancel_flag_);
    postTo(this, [this, r] { onDone(r); });
  });
  return true;
}

void TuningDialog::cancel() {
  cancel_flag_ = true;
  status_->setText(tr("Cancelling…"));
}

void TuningDialog::onProgress(const PsoProgress& p) {
  progress_->setValue(p.iteration);
  history_->append(p.iteration, p.best_cost);
  setAxisRange(hx_, 0, std::max(1, p.iterations));
  double lo = p.best_cost, hi = p.best_cost;
  for (const QPointF& q : history_->points()) {
    lo = std::min(lo, q.y());
    hi = std::max(hi, q.y());
  }
  setAxisRange(hy_, lo - 0.05 * (hi - lo + 1e-12), hi + 0.05 * (hi - lo + 1e-12));
  status_->setText(tr("Iteration %1/%2: best cost %3 after %4 runs")
                       .arg(p.iteration)
                       .arg(p.iterations)
                       .arg(p.best_cost, 0, 'g', 6)
                       .arg(p.evaluations));
}

void TuningDialog::onDone(const TuneResult& r) {
  join();
  running_ = false;
  result_ = r;
  start_->setEnabled(true);
  cancel_->setEnabled(false);
  apply_->setEnabled(!r.cancelled && r.best_cost < r.initial_cost);
  const double gain = r.initial_cost > 0 ? 100 * (1 - r.best_cost / r.initial_cost) : 0;
  if (r.cancelled) {
    status_->setText(
        tr("Cancelled after %1 runs; the current parameters are unchanged.").arg(r.evaluations));
  } else {
    QString text = tr("Finished: cost %1 → %2 (−%3 %) after %4 runs, %5 penalised.")
                       .arg(r.initial_cost, 0, 'g', 6)
                       .arg(r.best_cost, 0, 'g', 6)
                       .arg(gain, 0, 'f', 1)
                       .arg(r.evaluations)
                       .arg(r.penalised);
    for (std::size_t i = 0; i < spec_.params.size(); ++i)
      text += QStringLiteral("\n  %1: %2 → %3")
                  .arg(QString::fromStdString(spec_.params[i].path))
                  .arg(r.initial_values[i], 0, 'g', 6)
                  .arg(r.best_values[i], 0, 'g', 6);
    status_->setText(text);
  }
  emit finished();
}

bool TuningDialog::apply() {
  if (!result_ || result_->cancelled) return false;
  // One transaction: every tuned value or none (hp and hc may fall together).
  std::vector<Assignment> changes;
  for (std::size_t i = 0; i < spec_.params.size(); ++i)
    changes.push_back({spec_.params[i].path, formatNumber(result_->best_values[i])});
  const Issues issues = model_->editMany(changes, tr("Apply tuned parameters"));
  if (!issues.empty()) {
    status_->setText(status_->text() +
                     tr("\nNot applied: %1").arg(QString::fromStdString(issues.front().message())));
    return false;
  }
  refreshCurrent();
  status_->setText(status_->text() + tr("\nApplied (Edit → Undo reverts it)."));
  apply_->setEnabled(false);
  emit applied();
  return true;
}

}  // namespace quadtrack::ui
