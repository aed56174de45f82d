#include "montecarlo_dialog.h"

#include <QFormLayout>
#include <QGridLayout>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QMouseEvent>
#include <QVBoxLayout>
#include <QValueAxis>
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "handoff.h"
#include "plot_panel.h"  // keepTicksRound, setAxisRange, showHorizontalAxis
#include "quadtrack/parameters.h"
#include "screen_fit.h"

namespace quadtrack::ui {

namespace {
/// The registry's tunable fields for the active controller, the vehicle's, and the initial state.
QStringList candidatePaths(const Scenario& s) {
  QStringList out;
  for (const ParamRef& r : tunableParams(s, true))
    out << QString::fromStdString(r.path());
  for (const char* group : {"position", "velocity", "euler", "euler_rates"})
    for (int i = 0; i < 3; ++i)
      out << QStringLiteral("initial_state.%1[%2]").arg(QLatin1String(group)).arg(i);
  return out;
}
const char* kDistNames[3] = {"uniform", "normal", "relative"};
}  // namespace

MonteCarloDialog::MonteCarloDialog(ScenarioModel* model, QWidget* parent)
    : QDialog(parent), model_(model) {
  setWindowTitle(tr("Monte Carlo"));
  setObjectName(QStringLiteral("monteCarloDialog"));
  auto* lay = new QVBoxLayout(this);
  auto* grid = new QGridLayout;
  grid->addWidget(new QLabel(tr("use"), this), 0, 0);
  grid->addWidget(new QLabel(tr("Parameter"), this), 0, 1);
  grid->addWidget(new QLabel(tr("Distribution"), this), 0, 2);
  grid->addWidget(new QLabel(tr("low / mean / ±%"), this), 0, 3);
  grid->addWidget(new QLabel(tr("high / std"), this), 0, 4);
  for (int i = 0; i < kRows; ++i) {
    Row& r = rows_[i];
    r.on = new QCheckBox(this);
    r.path = new QComboBox(this);
    r.path->setEditable(true);
    r.path->setMinimumContentsLength(22);
    r.dist = new QComboBox(this);
    r.dist->addItem(tr("uniform (low, high)"));
    r.dist->addItem(tr("normal (mean, std)"));
    r.dist->addItem(tr("relative (± percent)"));
    r.a = new NumberSpinBox(this);
    r.b = new NumberSpinBox(this);
    for (NumberSpinBox* s : {r.a, r.b})
      s->setRange(-1e9, 1e9);
    connect(r.dist, &QComboBox::currentIndexChanged, this,
            [b = r.b](int d) { b->setEnabled(d != 2); });
    grid->addWidget(r.on, i + 1, 0);
    grid->addWidget(r.path, i + 1, 1);
    grid->addWidget(r.dist, i + 1, 2);
    grid->addWidget(r.a, i + 1, 3);
    grid->addWidget(r.b, i + 1, 4);
  }
  lay->addLayout(grid);
  auto* form = new QHBoxLayout;
  runs_box_ = new QSpinBox(this);
  runs_box_->setRange(1, static_cast<int>(kMaxMonteCarloRuns));
  runs_box_->setValue(200);
  seed_ = new QSpinBox(this);
  seed_->setRange(0, 999999999);
  seed_->setValue(1);
  reseed_ = new QCheckBox(tr("own noise and turbulence seed per run"), this);
  reseed_->setChecked(true);
  form->addWidget(new QLabel(tr("Runs"), this));
  form->addWidget(runs_box_);
  form->addWidget(new QLabel(tr("Seed"), this));
  form->addWidget(seed_);
  form->addWidget(reseed_);
  band_ = new QCheckBox(tr("p5–p95 band in the plots"), this);
  band_->setChecked(true);
  band_->setToolTip(tr("The band of the finished runs' x, y, z and angles behind every time plot"));
  connect(band_, &QCheckBox::toggled, this, [this] { publishEnvelope(); });
  form->addWidget(band_);
  form->addStretch(1);
  lay->addLayout(form);

  progress_ = new QProgressBar(this);
  status_ = new QLabel(tr("Choose the parameters and their distributions, then Run."), this);
  status_->setWordWrap(true);
  lay->addWidget(progress_);
  lay->addWidget(status_);

  auto* mrow = new QHBoxLayout;
  metric_ = new QComboBox(this);
  for (const std::string& m : monteCarloMetricNames())
    metric_->addItem(QString::fromStdString(m));
  metric_->setCurrentText(QStringLiteral("rmse_pos_last_half"));
  mrow->addWidget(new QLabel(tr("Histogram of"), this));
  mrow->addWidget(metric_, 1);
  log_x_ = new QCheckBox(tr("log scale"), this);
  log_x_->setToolTip(
      tr("Bins of equal width in log10 of the metric, on a log axis: for a metric "
         "spread over decades (every value must be above zero)"));
  mrow->addWidget(log_x_);
  lay->addLayout(mrow);
  auto* chart = new QChart;
  chart->legend()->hide();
  chart->setMargins(QMargins(2, 0, 6, 0));
  hist_ = new QLineSeries;
  hist_->setPen(QPen(QColor(0x1f, 0x77, 0xb4), 1.6));
  chart->addSeries(hist_);
  hist_sel_ = new QLineSeries;
  hist_sel_->setPen(QPen(QColor(0xd6, 0x27, 0x28), 2.6));
  chart->addSeries(hist_sel_);
  auto* hx = new QValueAxis;
  hx_linear_ = hx;
  hx_log_ = new QLogValueAxis(this);
  hx_log_->setBase(10);
  hx_log_->setLabelFormat(QStringLiteral("%.3g"));
  hx_log_->setMinorTickCount(-1);  // the 2..9 lines of each decade
  auto* hy = new QValueAxis;
  hx->setLabelFormat(QStringLiteral("%.4g"));
  hy->setLabelFormat(QStringLiteral("%.4g"));
  hy->setTitleText(tr("runs"));
  keepTicksRound(hx);
  keepTicksRound(hy, true);
  chart->addAxis(hx, Qt::AlignBottom);
  chart->addAxis(hy, Qt::AlignLeft);
  hist_->attachAxis(hx);
  hist_->attachAxis(hy);
  hist_sel_->attachAxis(hx);
  hist_sel_->attachAxis(hy);
  hist_view_ = new QChartView(chart, this);
  hist_view_->setMinimumHeight(200);
  hist_view_->setToolTip(tr("Click a bar to list only its runs; click beside the bars for all"));
  hist_view_->viewport()->installEventFilter(this);
  lay->addWidget(hist_view_, 2);
  stats_ = new QLabel(this);
  stats_->setWordWrap(true);
  lay->addWidget(stats_);
  filter_ = new QLabel(this);
  filter_->setStyleSheet(QStringLiteral("color: #b3141d"));
  filter_->hide();
  lay->addWidget(filter_);
  table_ = new QTableWidget(this);
  table_->setEditTriggers(QAbstractItemView::NoEditTriggers);
  table_->setSelectionBehavior(QAbstractItemView::SelectRows);
  table_->setSelectionMode(QAbstractItemView::SingleSelection);
  table_->verticalHeader()->hide();
  table_->setToolTip(tr("Click a run to load its values (and seeds) into the scenario"));
  lay->addWidget(table_, 2);
  connect(metric_, &QComboBox::currentIndexChanged, this, [this] { showHistogram(); });
  connect(log_x_, &QCheckBox::toggled, this, [this] { showHistogram(); });
  connect(table_, &QTableWidget::cellClicked, this, [this](int row, int) {
    if (QTableWidgetItem* it = table_->item(row, 0)) loadRun(it->data(Qt::UserRole).toLongLong());
  });

  auto* buttons = new QHBoxLayout;
  start_ = new QPushButton(tr("Run"), this);
  cancel_ = new QPushButton(tr("Cancel"), this);
  cancel_->setEnabled(false);
  auto* close = new QPushButton(tr("Close"), this);
  buttons->addWidget(start_);
  buttons->addWidget(cancel_);
  buttons->addStretch(1);
  buttons->addWidget(close);
  lay->addLayout(buttons);
  connect(start_, &QPushButton::clicked, this, [this] { start(); });
  connect(cancel_, &QPushButton::clicked, this, &MonteCarloDialog::cancel);
  connect(close, &QPushButton::clicked, this, &QDialog::close);
  resizeToFitScreen(this, QSize(820, 860));  // screen_fit.h
  reload();
  // A first study that says something: mass ±20 % and the initial yaw (docs/model.md §16).
  setParameter(0, true, "vehicle.mass", Distribution::kRelative, 20, 0);
  setParameter(1, true, "initial_state.euler[2]", Distribution::kNormal, 0, 0.1);
  setParameter(2, false, "vehicle.Ixx", Distribution::kRelative, 20, 0);
  setParameter(3, false, "vehicle.Izz", Distribution::kRelative, 20, 0);
}

MonteCarloDialog::~MonteCarloDialog() {
  cancel_flag_ = true;
  join();
}

void MonteCarloDialog::join() {
  if (thread_.joinable()) thread_.join();
}

void MonteCarloDialog::reload() {
  const QStringList paths = candidatePaths(model_->scenario());
  for (Row& r : rows_) {
    const QString keep = r.path->currentText();
    r.path->clear();
    r.path->addItems(paths);
    if (!keep.isEmpty()) r.path->setCurrentText(keep);
  }
}

void MonteCarloDialog::setParameter(int i, bool on, const std::string& path, Distribution d,
                                    double a, double b) {
  Row& r = rows_[i];
  r.on->setChecked(on);
  r.path->setCurrentText(QString::fromStdString(path));
  r.dist->setCurrentIndex(static_cast<int>(d));
  r.a->setValue(a);
  r.b->setValue(b);
}

void MonteCarloDialog::setRuns(int runs, int seed) {
  runs_box_->setValue(runs);
  seed_->setValue(seed);
}

MonteCarloSpec MonteCarloDialog::spec() const {
  // Through the JSON reader: the same checks and messages as a spec file.
  nlohmann::json j;
  j["runs"] = runs_box_->value();
  j["seed"] = seed_->value();
  j["reseed"] = reseed_->isChecked();
  j["parameters"] = nlohmann::json::array();
  for (const Row& r : rows_) {
    if (!r.on->isChecked()) continue;
    const int d = r.dist->currentIndex();
    nlohmann::json p = {{"path", r.path->currentText().toStdString()},
                        {"distribution", kDistNames[d]}};
    if (d == 0) {
      p["low"] = r.a->value();
      p["high"] = r.b->value();
    } else if (d == 1) {
      p["mean"] = r.a->value();
      p["std"] = r.b->value();
    } else {
      p["percent"] = r.a->value();
    }
    j["parameters"].push_back(p);
  }
  return monteCarloSpecFromJson(j.dump(), model_->scenario(), "Monte Carlo");
}

bool MonteCarloDialog::start() {
  if (running_) return false;
  for (Row& r : rows_) {  // what is typed in a value's field counts, focus or not
    r.a->commit();
    r.b->commit();
  }
  base_ = model_->scenario();
  try {
    spec_ = spec();
    spec_.trace_points = 400;  // the band: ~400 instants per run
  } catch (const InputError& e) {
    status_->setText(tr("Not started:\n") + QString::fromStdString(e.what()));
    return false;
  }
  join();
  runs_.clear();
  hist_->clear();
  table_->clear();
  table_->setRowCount(0);
  cancel_flag_ = false;
  running_ = true;
  progress_->setRange(0, static_cast<int>(spec_.runs));
  progress_->setValue(0);
  start_->setEnabled(false);
  cancel_->setEnabled(true);
  status_->setText(tr("Running %1 simulations…").arg(spec_.runs));
  thread_ = std::thread([this, base = base_, spec = spec_] {
    std::vector<MonteCarloRun> runs;
    monteCarloStream(
        base, spec, 1, 1, [&](const MonteCarloRun& r) { runs.push_back(r); },
        [this](long done, long) {
          postTo(this, [this, done] { progress_->setValue(static_cast<int>(done)); });
        },
        &cancel_flag_);
    postTo(this, [this, runs = std::move(runs)]() mutable { onDone(std::move(runs)); });
  });
  return true;
}

void MonteCarloDialog::cancel() {
  cancel_flag_ = true;
}

void MonteCarloDialog::onDone(std::vector<MonteCarloRun> runs) {
  join();
  running_ = false;
  runs_ = std::move(runs);
  summary_ = summarizeMonteCarlo(spec_, runs_);
  envelope_ = monteCarloEnvelope(runs_);
  for (MonteCarloRun& r : runs_) {  // the band keeps what the plots need
    r.trace.clear();
    r.trace.shrink_to_fit();
  }
  publishEnvelope();
  start_->setEnabled(true);
  cancel_->setEnabled(false);
  showResult();
  emit finished();
}

void MonteCarloDialog::showResult() {
  const MonteCarloSummary& s = summary_;
  QString text = tr("%1 runs: %2 finished, %3 diverged (%4 %, Wilson 95 % [%5, %6] %)")
                     .arg(s.runs)
                     .arg(s.finished)
                     .arg(s.diverged)
                     .arg(100 * s.divergence_rate, 0, 'g', 3)
                     .arg(100 * s.wilson95.first, 0, 'g', 3)
                     .arg(100 * s.wilson95.second, 0, 'g', 3);
  if (s.invalid) text += tr(", %1 invalid draws").arg(s.invalid);
  if (s.cancelled) text += tr(", %1 cancelled").arg(s.cancelled);
  status_->setText(text + tr(". Click a run below to load it."));
  // The table: run, status, the values, the chosen metric (sortable by any column).
  const int np = static_cast<int>(spec_.parameters.size());
  table_->setSortingEnabled(false);
  table_->setColumnCount(3 + np);
  QStringList head{tr("run"), tr("status")};
  for (const MonteCarloParam& p : spec_.parameters)
    head << QString::fromStdString(p.path);
  head << tr("rmse_pos_last_half [m]");
  table_->setHorizontalHeaderLabels(head);
  table_->setRowCount(static_cast<int>(runs_.size()));
  for (int i = 0; i < static_cast<int>(runs_.size()); ++i) {
    const MonteCarloRun& r = runs_[i];
    auto* run = new QTableWidgetItem;
    run->setData(Qt::DisplayRole, static_cast<qlonglong>(r.index));
    run->setData(Qt::UserRole, static_cast<qlonglong>(r.index));
    table_->setItem(i, 0, run);
    auto* st = new QTableWidgetItem(QString::fromStdString(r.status));
    if (!r.reason.empty()) st->setToolTip(QString::fromStdString(r.reason));
    if (r.status != "finished") st->setForeground(QColor(0xb0, 0x00, 0x20));
    table_->setItem(i, 1, st);
    for (int p = 0; p < np; ++p) {
      auto* v = new QTableWidgetItem;
      v->setData(Qt::DisplayRole, r.values[p]);
      table_->setItem(i, 2 + p, v);
    }
    auto* m = new QTableWidgetItem;
    if (!std::isnan(r.metrics[2])) m->setData(Qt::DisplayRole, r.metrics[2]);
    table_->setItem(i, 2 + np, m);
  }
  table_->setSortingEnabled(true);
  table_->resizeColumnsToContents();
  showHistogram();
}

void MonteCarloDialog::showHistogram() {
  const int m = metric_->currentIndex();
  std::vector<double> v;
  for (const MonteCarloRun& r : runs_)
    if (r.status == "finished" && m >= 0 && !std::isnan(r.metrics[m])) v.push_back(r.metrics[m]);
  QChart* c = histogramChart();
  auto* y = qobject_cast<QValueAxis*>(c->axes(Qt::Vertical).front());
  std::sort(v.begin(), v.end());
  // Log bins where asked and every value is above zero (a log axis cannot show the others).
  const bool log = log_x_->isChecked() && !v.empty() && v.front() > 0;
  QAbstractAxis* x = log ? static_cast<QAbstractAxis*>(hx_log_) : hx_linear_;
  showHorizontalAxis(c, x, {hist_, hist_sel_}, this);
  x->setTitleText(metric_->currentText());
  bin_log_ = log;
  if (v.empty()) {
    hist_->clear();
    bin_count_.clear();
    selectBin(-1);
    stats_->setText(runs_.empty() ? QString() : tr("No finished run has this metric."));
    return;
  }
  for (double& d : v)
    d = binCoordinate(d);  // sorted still: log10 is increasing
  // Bins of Freedman-Diaconis width (at least 5, at most 60).
  const double lo = v.front(), hi = v.back();
  const auto q = [&](double p) { return v[static_cast<std::size_t>(p * (v.size() - 1))]; };
  const double iqr = q(0.75) - q(0.25);
  int bins = 10;
  if (iqr > 0 && hi > lo)
    bins = static_cast<int>(
        std::ceil((hi - lo) / (2 * iqr / std::cbrt(static_cast<double>(v.size())))));
  bins = std::clamp(bins, 5, 60);
  const double w = hi > lo ? (hi - lo) / bins : log ? 0.1 : 1;  // one value: a decade, or 10
  std::vector<int> count(static_cast<std::size_t>(bins), 0);
  for (double d : v)
    ++count[static_cast<std::size_t>(std::clamp(static_cast<int>((d - lo) / w), 0, bins - 1))];
  QList<QPointF> pts;
  int top = 1;
  for (int i = 0; i < bins; ++i) {
    const double a = binValue(lo + i * w), b = binValue(lo + (i + 1) * w);
    const double n = count[static_cast<std::size_t>(i)];
    pts << QPointF(a, 0) << QPointF(a, n) << QPointF(b, n) << QPointF(b, 0);
    top = std::max(top, count[static_cast<std::size_t>(i)]);
  }
  hist_->replace(pts);
  bin_lo_ = lo;
  bin_w_ = w;
  bin_count_ = count;
  selectBin(-1);
  const double pad = 0.02 * (hi - lo + w);
  if (log)
    hx_log_->setRange(binValue(lo - pad), binValue(hi + pad));
  else
    setAxisRange(hx_linear_, lo - pad, hi + pad);
  setAxisRange(y, 0, top * 1.1);
  for (const auto& [name, st] : summary_.metrics)
    if (QString::fromStdString(name) == metric_->currentText()) {
      QString text = tr("%1 over %2 finished runs: p5 %3, p50 %4, p95 %5 (min %6, max %7)")
                         .arg(metric_->currentText())
                         .arg(st.n)
                         .arg(st.p5, 0, 'g', 4)
                         .arg(st.p50, 0, 'g', 4)
                         .arg(st.p95, 0, 'g', 4)
                         .arg(st.min, 0, 'g', 4)
                         .arg(st.max, 0, 'g', 4);
      if (log_x_->isChecked() && !log)
        text += tr(". Bins linear: a log scale needs every value above zero (the least is %1)")
                    .arg(binValue(lo), 0, 'g', 4);
      stats_->setText(text);
    }
}

int MonteCarloDialog::binAt(QPointF value) const {
  const int bins = static_cast<int>(bin_count_.size());
  if (bins == 0 || !(bin_w_ > 0)) return -1;
  if (bin_log_ && !(value.x() > 0)) return -1;
  const double f = (binCoordinate(value.x()) - bin_lo_) / bin_w_;
  if (!(f >= 0 && f <= bins)) return -1;
  const int bin = std::min(static_cast<int>(f), bins - 1);
  // On the bar: between the axis and its top (a little slack under the axis for the click).
  const double top = bin_count_[static_cast<std::size_t>(bin)];
  return value.y() >= -0.05 * top && value.y() <= top ? bin : -1;
}

int MonteCarloDialog::selectBin(int bin) {
  const int bins = static_cast<int>(bin_count_.size());
  if (bin >= bins) bin = -1;
  selected_bin_ = bin;
  const int m = metric_->currentIndex();
  const double a = binValue(bin_lo_ + bin * bin_w_), b = binValue(bin_lo_ + (bin + 1) * bin_w_);
  if (bin < 0) {
    hist_sel_->clear();
  } else {
    const double n = bin_count_[static_cast<std::size_t>(bin)];
    hist_sel_->replace(QList<QPointF>{{a, 0}, {a, n}, {b, n}, {b, 0}, {a, 0}});
  }
  // The table's rows: the runs whose metric falls in the bin (the last bin is closed).
  int shown = 0;
  for (int row = 0; row < table_->rowCount(); ++row) {
    bool in = true;
    if (bin >= 0) {
      in = false;
      if (QTableWidgetItem* it = table_->item(row, 0)) {
        const long i = it->data(Qt::UserRole).toLongLong();
        const auto r = std::find_if(runs_.begin(), runs_.end(),
                                    [i](const MonteCarloRun& q) { return q.index == i; });
        if (r != runs_.end() && r->status == "finished" && m >= 0) {
          const double v = r->metrics[static_cast<std::size_t>(m)];
          in = !std::isnan(v) && (!bin_log_ || v > 0) &&
               std::clamp(static_cast<int>((binCoordinate(v) - bin_lo_) / bin_w_), 0, bins - 1) ==
                   bin;
        }
      }
    }
    table_->setRowHidden(row, !in);
    shown += in ? 1 : 0;
  }
  filter_->setVisible(bin >= 0);
  if (bin >= 0)
    filter_->setText(tr("Listing %1 of %2 runs: %3 in [%4, %5]. Click beside the bars for all.")
                         .arg(shown)
                         .arg(table_->rowCount())
                         .arg(metric_->currentText())
                         .arg(a, 0, 'g', 4)
                         .arg(b, 0, 'g', 4));
  return shown;
}

bool MonteCarloDialog::eventFilter(QObject* watched, QEvent* event) {
  if (watched == hist_view_->viewport() && event->type() == QEvent::MouseButtonPress) {
    const auto* me = static_cast<QMouseEvent*>(event);
    if (me->button() == Qt::LeftButton) {
      QChart* c = hist_view_->chart();
      const QPointF at = c->mapToValue(c->mapFromScene(hist_view_->mapToScene(me->pos())), hist_);
      selectBin(binAt(at));
      return true;
    }
  }
  return QDialog::eventFilter(watched, event);
}

void MonteCarloDialog::publishEnvelope() {
  emit envelopeChanged(band_->isChecked() && envelope_.runs > 0 ? &envelope_ : nullptr);
}

bool MonteCarloDialog::loadRun(long i) {
  auto it = std::find_if(runs_.begin(), runs_.end(),
                         [i](const MonteCarloRun& r) { return r.index == i; });
  if (it == runs_.end()) return false;
  // One transaction and one undo step: the drawn values and the run's seeds.
  std::vector<Assignment> changes;
  for (std::size_t p = 0; p < spec_.parameters.size(); ++p)
    changes.push_back({spec_.parameters[p].path, formatNumber(it->values[p])});
  if (it->noise_seed >= 0) {
    changes.push_back({"sensors.seed", std::to_string(it->noise_seed)});
    changes.push_back({"environment.turbulence.seed", std::to_string(it->turbulence_seed)});
  }
  const Issues issues = model_->editMany(changes, tr("Load Monte Carlo run %1").arg(i));
  const QString base = status_->text().section(QStringLiteral(" Loaded"), 0, 0);
  if (!issues.empty()) {
    status_->setText(base + tr(" Loaded nothing: run %1: %2")
                                .arg(i)
                                .arg(QString::fromStdString(issues.front().message())));
    return false;
  }
  status_->setText(base +
                   tr(" Loaded run %1 (%2).").arg(i).arg(QString::fromStdString(it->status)));
  emit runLoaded();
  return true;
}

}  // namespace quadtrack::ui
