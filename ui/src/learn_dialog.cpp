#include "learn_dialog.h"

#include <QDir>
#include <QFileDialog>
#include <QFileInfo>
#include <QFormLayout>
#include <QHBoxLayout>
#include <QSaveFile>
#include <QVBoxLayout>
#include <cmath>
#include <nlohmann/json.hpp>

#include "handoff.h"
#include "plot_panel.h"  // keepTicksRound
#include "screen_fit.h"

namespace quadtrack::ui {

LearnDialog::LearnDialog(ScenarioModel* model, QWidget* parent) : QDialog(parent), model_(model) {
  setWindowTitle(tr("Learn model"));
  setObjectName(QStringLiteral("learnDialog"));
  auto* lay = new QVBoxLayout(this);
  what_ = new QLabel(this);
  what_->setWordWrap(true);
  lay->addWidget(what_);
  const LearnSpec d;
  auto* form = new QFormLayout;
  seed_ = new QSpinBox(this);
  seed_->setRange(0, 999999999);
  seed_->setValue(static_cast<int>(d.seed));
  flights_ = new QSpinBox(this);
  flights_->setRange(0, 200);
  flights_->setValue(d.excitation_flights);
  flights_->setToolTip(
      tr("Seeded circles, figure-eights and helices of random size, speed, "
         "height and heading, flown after the scenario itself"));
  duration_ = new QDoubleSpinBox(this);
  duration_->setRange(1, 3600);
  duration_->setDecimals(1);
  duration_->setSuffix(tr(" s"));
  duration_->setValue(d.flight_duration_s);
  hidden_ = new QLineEdit(this);
  QStringList widths;
  for (int h : d.hidden)
    widths << QString::number(h);
  hidden_->setText(widths.join(QStringLiteral(", ")));
  hidden_->setToolTip(tr("Hidden layer widths, 1 to 4 layers of 1 to 128 (tanh)"));
  epochs_ = new QSpinBox(this);
  epochs_->setRange(1, 100000);
  epochs_->setValue(d.max_epochs);
  patience_ = new QSpinBox(this);
  patience_->setRange(1, 100000);
  patience_->setValue(d.patience);
  patience_->setToolTip(tr("Epochs without a better validation loss before stopping early"));
  form->addRow(tr("Seed"), seed_);
  form->addRow(tr("Excitation flights"), flights_);
  form->addRow(tr("Flight duration"), duration_);
  form->addRow(tr("Hidden layers"), hidden_);
  form->addRow(tr("Max epochs"), epochs_);
  form->addRow(tr("Patience"), patience_);
  auto* outrow = new QHBoxLayout;
  out_ = new QLineEdit(this);
  out_->setText(QDir::current().filePath(QStringLiteral("learned-model.json")));
  browse_ = new QPushButton(tr("Browse…"), this);
  outrow->addWidget(out_, 1);
  outrow->addWidget(browse_);
  form->addRow(tr("Model file"), outrow);
  lay->addLayout(form);
  connect(browse_, &QPushButton::clicked, this, [this] {
    const QString f = QFileDialog::getSaveFileName(this, tr("Model file"), out_->text(),
                                                   tr("Learned model (*.json)"));
    if (!f.isEmpty()) setOutput(f);
  });
  connect(out_, &QLineEdit::textEdited, this, [this] { out_chosen_ = true; });

  progress_ = new QProgressBar(this);
  status_ = new QLabel(tr("Learn flies the scenario and the excitation flights, then fits the "
                          "network; the curves show the one-step residual as it falls."),
                       this);
  status_->setWordWrap(true);
  status_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  lay->addWidget(progress_);
  lay->addWidget(status_);

  auto* chart = new QChart;
  chart->setTitle(tr("One-step residual acceleration [m/s²]"));
  chart->setMargins(QMargins(2, 0, 6, 0));
  train_ = new QLineSeries;
  train_->setName(tr("training"));
  train_->setPen(QPen(QColor(0x1f, 0x77, 0xb4), 1.6));
  val_ = new QLineSeries;
  val_->setName(tr("validation"));
  val_->setPen(QPen(QColor(0xd6, 0x27, 0x28), 1.6));
  chart->addSeries(train_);
  chart->addSeries(val_);
  ex_ = new QValueAxis;
  ex_->setTitleText(tr("epoch"));
  ex_->setLabelFormat(QStringLiteral("%d"));
  ex_->setRange(0, 10);
  keepTicksRound(ex_, true);
  ey_ = new QLogValueAxis;
  ey_->setLabelFormat(QStringLiteral("%.3g"));
  ey_->setRange(1e-4, 1);
  ey_->setMinorTickCount(8);
  chart->addAxis(ex_, Qt::AlignBottom);
  chart->addAxis(ey_, Qt::AlignLeft);
  for (QLineSeries* s : {train_, val_}) {
    s->attachAxis(ex_);
    s->attachAxis(ey_);
  }
  chart_view_ = new QChartView(chart, this);
  chart_view_->setMinimumHeight(140);
  chart_view_->setRenderHint(QPainter::Antialiasing);
  lay->addWidget(chart_view_, 1);

  auto* buttons = new QHBoxLayout;
  start_ = new QPushButton(tr("Learn"), this);
  cancel_ = new QPushButton(tr("Cancel"), this);
  cancel_->setEnabled(false);
  use_ = new QPushButton(tr("Use in scenario"), this);
  use_->setEnabled(false);
  use_->setToolTip(
      tr("Sets nmpc.learned_model to the written file and the controller to the "
         "NMPC (one undo step)"));
  auto* close = new QPushButton(tr("Close"), this);
  buttons->addWidget(start_);
  buttons->addWidget(cancel_);
  buttons->addWidget(use_);
  buttons->addStretch(1);
  buttons->addWidget(close);
  lay->addLayout(buttons);
  connect(start_, &QPushButton::clicked, this, [this] { start(); });
  connect(cancel_, &QPushButton::clicked, this, &LearnDialog::cancel);
  connect(use_, &QPushButton::clicked, this, [this] { useInScenario(); });
  connect(close, &QPushButton::clicked, this, &QDialog::close);
  // 640 x 720 where the screen allows it (the chart takes what a smaller one leaves).
  resizeToFitScreen(this, QSize(640, 720));  // screen_fit.h
  reload();
}

LearnDialog::~LearnDialog() {
  cancel_flag_ = true;
  join();
}

void LearnDialog::join() {
  if (thread_.joinable()) thread_.join();
}

void LearnDialog::reload() {
  const Scenario& s = model_->scenario();
  // A model file beside the scenario's file (or in the working folder), named after it.
  if (!running_ && !out_chosen_) {
    const QDir dir = model_->filePath().isEmpty() ? QDir::current()
                                                  : QFileInfo(model_->filePath()).absoluteDir();
    out_->setText(dir.filePath(QString::fromStdString(s.name) + QStringLiteral("-model.json")));
  }
  QStringList world;
  if (s.hasPlantMismatch()) world << tr("the simulated vehicle differs from the controller's");
  if (s.plantVehicle().hasDrag()) world << tr("drag");
  if (s.environment.windActive()) world << tr("wind");
  if (s.plantVehicle().hasMotorDynamics()) world << tr("rotor lag");
  if (s.sensors.active()) world << tr("sensor noise or delay");
  what_->setText(
      tr("Flies <b>%1</b> with its %2 controller, then the excitation flights, on its simulated "
         "vehicle (%3), and learns the acceleration the NMPC's nominal model misses "
         "(docs/model.md §18).")
          .arg(QString::fromStdString(s.name).toHtmlEscaped(),
               QString::fromLatin1(toString(s.controller)),
               world.isEmpty() ? tr("no mismatch, drag or wind: expect a residual near zero")
                               : world.join(QStringLiteral(", "))));
}

LearnSpec LearnDialog::spec() const {
  // Through the spec reader: the same checks and messages as a --spec file.
  nlohmann::json j;
  j["seed"] = seed_->value();
  j["excitation_flights"] = flights_->value();
  j["flight_duration"] = duration_->value();
  j["max_epochs"] = epochs_->value();
  j["patience"] = patience_->value();
  nlohmann::json h = nlohmann::json::array();
  for (const QString& w : hidden_->text().split(QLatin1Char(','), Qt::SkipEmptyParts)) {
    bool ok = false;
    const int v = w.trimmed().toInt(&ok);
    if (!ok)
      throw InputError({{"hidden", w.trimmed().toStdString(),
                         "must be integers separated by commas, e.g. 32, 32"}});
    h.push_back(v);
  }
  j["hidden"] = h;
  LearnSpec s = learnSpecFromJson(j.dump(), "Learn model");
  if (Issues issues = s.validate(model_->scenario()); !issues.empty())
    throw InputError(std::move(issues));
  return s;
}

void LearnDialog::setSpec(const LearnSpec& s) {
  seed_->setValue(static_cast<int>(s.seed));
  flights_->setValue(s.excitation_flights);
  duration_->setValue(s.flight_duration_s);
  epochs_->setValue(s.max_epochs);
  patience_->setValue(s.patience);
  QStringList widths;
  for (int h : s.hidden)
    widths << QString::number(h);
  hidden_->setText(widths.join(QStringLiteral(", ")));
}

void LearnDialog::setOutput(const QString& path) {
  out_chosen_ = true;
  out_->setText(path);
}

bool LearnDialog::start() {
  if (running_) return false;
  reload();
  LearnSpec ls;
  try {
    ls = spec();
  } catch (const InputError& e) {
    status_->setText(tr("Not started:\n") + QString::fromStdString(e.what()));
    return false;
  }
  const QFileInfo out(out_->text());
  if (out_->text().isEmpty() || out.isDir() || !out.absoluteDir().exists()) {
    status_->setText(tr("Not started: the model file \"%1\" cannot be written (give a file in an "
                        "existing folder)")
                         .arg(out_->text()));
    return false;
  }
  join();
  train_->clear();
  val_->clear();
  y_lo_ = 1e300;
  y_hi_ = 0;
  cancel_flag_ = false;
  running_ = true;
  written_.clear();
  use_->setEnabled(false);
  start_->setEnabled(false);
  cancel_->setEnabled(true);
  progress_->setRange(0, 1 + ls.excitation_flights);
  progress_->setValue(0);
  status_->setText(
      tr("Flying %1 flights of %2 s…").arg(1 + ls.excitation_flights).arg(ls.flight_duration_s));
  thread_ = std::thread([this, sc = model_->scenario(), spec = ls] {
    LearnResult r;
    QString error;
    try {
      r = learnModel(
          sc, spec,
          [this, spec](const std::string& phase, int done, int total) {
            postTo(this, [this, phase, done, total, spec] {
              if (phase == "flying") {
                progress_->setValue(done);
              } else if (done == 0) {
                progress_->setRange(0, total);
                progress_->setValue(0);
                status_->setText(tr("Training (at most %1 epochs, stopping after %2 without a "
                                    "better validation loss)…")
                                     .arg(spec.max_epochs)
                                     .arg(spec.patience));
              }
            });
          },
          [this](const LearnEpoch& e) { postTo(this, [this, e] { onEpoch(e); }); }, &cancel_flag_);
    } catch (const InputError& e) {
      error = QString::fromStdString(e.what());
    }
    postTo(this, [this, r = std::move(r), error]() mutable { onDone(std::move(r), error); });
  });
  return true;
}

void LearnDialog::cancel() {
  cancel_flag_ = true;
}

void LearnDialog::onEpoch(const LearnEpoch& e) {
  progress_->setValue(e.epoch);
  train_->append(e.epoch, e.train_rms);
  val_->append(e.epoch, e.validation_rms);
  for (double v : {e.train_rms, e.validation_rms})
    if (v > 0 && std::isfinite(v)) {
      y_lo_ = std::min(y_lo_, v);
      y_hi_ = std::max(y_hi_, v);
    }
  ex_->setRange(0, std::max(10, e.epoch));
  if (y_hi_ > 0)
    ey_->setRange(std::pow(10, std::floor(std::log10(y_lo_))),
                  std::pow(10, std::ceil(std::log10(y_hi_ * 1.0001))));
}

void LearnDialog::onDone(LearnResult r, QString error) {
  join();
  running_ = false;
  start_->setEnabled(true);
  cancel_->setEnabled(false);
  result_ = std::move(r);
  progress_->setValue(progress_->maximum());
  if (!error.isEmpty()) {
    status_->setText(tr("Not learned:\n") + error);
    emit finished();
    return;
  }
  const LearnedModelInfo& i = result_.model.info;
  if (result_.status == LearnStatus::kCancelled && result_.epochs.empty()) {
    status_->setText(tr("Cancelled; nothing written."));
    emit finished();
    return;
  }
  QSaveFile f(out_->text());
  const QByteArray text = QByteArray::fromStdString(result_.model.toJson());
  if (!f.open(QIODevice::WriteOnly) || f.write(text) != text.size() || !f.commit()) {
    status_->setText(
        tr("The model could not be written to %1: %2").arg(out_->text(), f.errorString()));
    emit finished();
    return;
  }
  written_ = out_->text();
  use_->setEnabled(true);
  const QString how = result_.status == LearnStatus::kCancelled
                          ? tr("cancelled at epoch %1, best so far kept").arg(i.epochs)
                      : result_.status == LearnStatus::kStopped
                          ? tr("stopped early at epoch %1").arg(i.epochs)
                          : tr("%1 epochs").arg(i.epochs);
  status_->setText(
      tr("Wrote %1 (%2, best epoch %3; %4 training and %5 validation windows).\nOne-step "
         "residual on the validation data: nominal model %6 m/s², linear path %7, with the "
         "network %8 m/s². Flying %9 s, training %10 s.")
          .arg(written_, how)
          .arg(i.best_epoch)
          .arg(i.train_samples)
          .arg(i.validation_samples)
          .arg(QString::fromStdString(formatDisplay(i.nominal_validation_rms, 4)),
               QString::fromStdString(formatDisplay(i.linear_validation_rms, 4)),
               QString::fromStdString(formatDisplay(i.validation_rms, 4)),
               QString::fromStdString(formatDisplay(result_.seconds_flying, 3)),
               QString::fromStdString(formatDisplay(result_.seconds_training, 3))));
  emit finished();
}

bool LearnDialog::useInScenario() {
  if (written_.isEmpty()) return false;
  std::vector<Assignment> changes = {
      {"nmpc.learned_model", nlohmann::json(written_.toStdString()).dump()}};
  if (model_->scenario().controller != ControllerType::kNmpc)
    changes.insert(changes.begin(), {"controller", "nmpc"});
  const Issues issues = model_->editMany(changes, tr("Use learned model"));
  if (!issues.empty()) {
    status_->setText(status_->text() + tr("\nNot used: ") +
                     QString::fromStdString(issues.front().message()));
    return false;
  }
  status_->setText(status_->text() + tr("\nThe scenario's NMPC now predicts with it."));
  return true;
}

}  // namespace quadtrack::ui
