#include "analysis_panel.h"

#include <QGraphicsLayout>
#include <QGuiApplication>
#include <QHBoxLayout>
#include <QLegendMarker>
#include <QPen>
#include <QScrollArea>
#include <QSettings>
#include <QSignalBlocker>
#include <QTimer>
#include <QVBoxLayout>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "plot_panel.h"  // keepTicksRound, setAxisRange

namespace quadtrack::ui {

namespace {
QString num(double v, int digits = 3) {
  if (std::isnan(v)) return QStringLiteral("–");
  if (std::isinf(v)) return v > 0 ? QStringLiteral("∞") : QStringLiteral("−∞");
  return QString::number(v, 'g', digits);
}

QValueAxis* valueAxis(const QString& title, bool integer_steps = false) {
  auto* a = new QValueAxis;
  a->setTitleText(title);
  a->setLabelFormat(QStringLiteral("%.4g"));
  keepTicksRound(a, integer_steps);  // 1-2-5 ticks whatever the range
  return a;
}

QLogValueAxis* logAxis(const QString& title) {
  auto* a = new QLogValueAxis;
  a->setTitleText(title);
  a->setBase(10);
  a->setLabelFormat(QStringLiteral("%g"));
  a->setMinorTickCount(-1);
  return a;
}

QChart* compactChart(const QString& title) {
  auto* c = new QChart;
  c->setTitle(title);
  c->setMargins(QMargins(2, 0, 6, 0));
  c->layout()->setContentsMargins(0, 0, 0, 0);
  c->setBackgroundRoundness(0);
  c->legend()->setAlignment(Qt::AlignBottom);
  QFont small = QGuiApplication::font();
  small.setPointSizeF(small.pointSizeF() * 0.9);
  c->setTitleFont(small);
  c->legend()->setFont(small);
  return c;
}

template <class Axis>
void attach(QChart* c, QAbstractSeries* s, Axis* x, QAbstractAxis* y) {
  c->addSeries(s);
  s->attachAxis(x);
  s->attachAxis(y);
}

void hideFromLegend(QChart* c, QAbstractSeries* s) {
  for (QLegendMarker* m : c->legend()->markers(s))
    m->setVisible(false);
}
}  // namespace

AnalysisPanel::AnalysisPanel(QWidget* parent) : QWidget(parent) {
  // The content scrolls when the dock is small (1280 x 720 with the 3D view under the editors),
  // so that the dock never raises the window's minimum size.
  auto* outer = new QVBoxLayout(this);
  outer->setContentsMargins(0, 0, 0, 0);
  auto* scroll = new QScrollArea(this);
  scroll_ = scroll;
  scroll->setWidgetResizable(true);
  scroll->setFrameShape(QFrame::NoFrame);
  outer->addWidget(scroll);
  auto* content = new QWidget(scroll);
  content_ = content;
  content->setMinimumSize(300, kRoomyHeight);
  scroll->setWidget(content);
  auto* layout = new QVBoxLayout(content);
  layout_ = layout;
  layout->setContentsMargins(4, 4, 4, 4);
  message_ = new QLabel(this);
  message_->setWordWrap(true);
  message_->setObjectName(QStringLiteral("analysisMessage"));
  layout->addWidget(message_);
  table_ = new QLabel(this);
  table_->setTextFormat(Qt::RichText);
  table_->setObjectName(QStringLiteral("analysisTable"));
  table_->setToolTip(
      tr("Linearised at hover (docs/model.md §15). E-SSPC: the closed loop of its own prediction "
         "model, eigenvalues inside the unit circle = stable. PID/PD: each loop with its plant "
         "k/s² sampled with a zero-order hold (mismatch, rotor lag and delay included); gain "
         "margin of smallest magnitude (negative: lowering the gain destabilises), phase "
         "margin at the gain crossover ωc, ρ = largest pole modulus."));
  layout->addWidget(table_);
  auto* row = new QHBoxLayout;
  row->addWidget(new QLabel(tr("Loop:"), this));
  loop_ = new QComboBox(this);
  loop_->setObjectName(QStringLiteral("analysisLoop"));
  loop_->setToolTip(tr("The loop whose poles and Bode plots are shown"));
  row->addWidget(loop_, 1);
  layout->addLayout(row);
  tabs_ = new QTabWidget(this);
  tabs_->setDocumentMode(true);
  layout->addWidget(tabs_, 1);

  // Poles on the unit circle.
  {
    QChart* c = compactChart(tr("Closed-loop poles (z-plane)"));
    c->legend()->hide();  // the poles' ρ is in the title (showLoop)
    auto* x = valueAxis(tr("Re"));
    auto* y = valueAxis(tr("Im"));
    c->addAxis(x, Qt::AlignBottom);
    c->addAxis(y, Qt::AlignLeft);
    circle_ = new QLineSeries;
    circle_->setName(tr("unit circle"));
    circle_->setPen(QPen(QColor(0x80, 0x80, 0x80), 1.0, Qt::DashLine));
    for (int i = 0; i <= 180; ++i) {
      const double a = 2 * std::numbers::pi * i / 180;
      circle_->append(std::cos(a), std::sin(a));
    }
    attach(c, circle_, x, y);
    hideFromLegend(c, circle_);
    poles_ = new QScatterSeries;
    poles_->setMarkerSize(8);
    poles_->setColor(QColor(0xd6, 0x27, 0x28));
    poles_->setBorderColor(QColor(0xd6, 0x27, 0x28));
    attach(c, poles_, x, y);
    setAxisRange(x, -1.25, 1.25);
    setAxisRange(y, -1.25, 1.25);
    // A z-plane plot keeps equal scales (the unit circle round) whatever the dock's shape.
    // After the layout has settled (a queued call, coalesced): new ranges change the labels'
    // widths and so the plot area once more, and the next pass brings the scales together.
    connect(c, &QChart::plotAreaChanged, this, [this] {
      if (fitting_poles_) return;
      fitting_poles_ = true;
      QTimer::singleShot(0, this, [this] {
        fitting_poles_ = false;
        fitPoleAxes();
      });
    });
    poles_view_ = makeView(c);
    poles_view_->setRubberBand(QChartView::RectangleRubberBand);
    poles_view_->setToolTip(
        tr("Drag a rectangle to zoom (poles of fast loops sit near 1); "
           "right-click to zoom out"));
    tabs_->addTab(poles_view_, tr("Poles"));
  }
  // Bode: magnitude and phase (one above the other; side by side in a short dock, fitLayout).
  {
    auto* page = new QWidget(this);
    auto* v = new QVBoxLayout(page);
    bode_layout_ = v;
    v->setContentsMargins(0, 0, 0, 0);
    v->setSpacing(0);
    QChart* m = compactChart(tr("Open loop |L(e^jωT)|"));
    auto* mx = logAxis(tr("ω [rad/s]"));
    auto* my = valueAxis(tr("magnitude [dB]"));
    m->addAxis(mx, Qt::AlignBottom);
    m->addAxis(my, Qt::AlignLeft);
    mag_ = new QLineSeries;
    mag_->setPen(QPen(QColor(0x1f, 0x77, 0xb4), 1.6));
    attach(m, mag_, mx, my);
    hideFromLegend(m, mag_);
    mag_zero_ = new QLineSeries;
    mag_zero_->setPen(QPen(QColor(0x80, 0x80, 0x80), 1.0, Qt::DashLine));
    attach(m, mag_zero_, mx, my);
    hideFromLegend(m, mag_zero_);
    gm_mark_ = new QScatterSeries;
    gm_mark_->setMarkerSize(9);
    gm_mark_->setColor(QColor(0xa0, 0x1e, 0x1e));
    attach(m, gm_mark_, mx, my);
    mag_view_ = makeView(m);
    v->addWidget(mag_view_, 1);
    QChart* p = compactChart(tr("Open loop phase"));
    auto* px = logAxis(tr("ω [rad/s]"));
    auto* py = valueAxis(tr("phase [deg]"));
    p->addAxis(px, Qt::AlignBottom);
    p->addAxis(py, Qt::AlignLeft);
    phase_ = new QLineSeries;
    phase_->setPen(QPen(QColor(0x1f, 0x77, 0xb4), 1.6));
    attach(p, phase_, px, py);
    hideFromLegend(p, phase_);
    phase_line_ = new QLineSeries;
    phase_line_->setPen(QPen(QColor(0x80, 0x80, 0x80), 1.0, Qt::DashLine));
    attach(p, phase_line_, px, py);
    hideFromLegend(p, phase_line_);
    pm_mark_ = new QScatterSeries;
    pm_mark_->setMarkerSize(9);
    pm_mark_->setColor(QColor(0x2c, 0xa0, 0x2c));
    attach(p, pm_mark_, px, py);
    phase_view_ = makeView(p);
    v->addWidget(phase_view_, 1);
    tabs_->addTab(page, tr("Bode"));
  }
  // Solver: sample-time histogram and the active-constraint timeline.
  {
    auto* page = new QWidget(this);
    auto* v = new QVBoxLayout(page);
    v->setContentsMargins(0, 0, 0, 0);
    v->setSpacing(0);
    QChart* h = compactChart(tr("MPC sample wall time"));
    auto* hx = logAxis(tr("time per MPC sample [µs]"));
    auto* hy = valueAxis(tr("samples"), true);
    h->addAxis(hx, Qt::AlignBottom);
    h->addAxis(hy, Qt::AlignLeft);
    hist_ = new QLineSeries;
    hist_->setPen(QPen(QColor(0x94, 0x67, 0xbd), 1.6));
    attach(h, hist_, hx, hy);
    hideFromLegend(h, hist_);
    hist_view_ = makeView(h);
    v->addWidget(hist_view_, 1);
    QChart* t = compactChart(tr("Binding constraints (constrained E-SSPC)"));
    auto* tx = valueAxis(tr("time [s]"));
    auto* ty = valueAxis(tr("binding rows"), true);
    t->addAxis(tx, Qt::AlignBottom);
    t->addAxis(ty, Qt::AlignLeft);
    active_z_ = new QLineSeries;
    active_z_->setName(tr("z (thrust, rate, floor)"));
    active_z_->setPen(QPen(QColor(0x2c, 0xa0, 0x2c), 1.4));
    attach(t, active_z_, tx, ty);
    active_xy_ = new QLineSeries;
    active_xy_->setName(tr("x-y (tilt, rate)"));
    active_xy_->setPen(QPen(QColor(0xff, 0x7f, 0x0e), 1.4));
    attach(t, active_xy_, tx, ty);
    timeline_view_ = makeView(t);
    v->addWidget(timeline_view_, 1);
    solver_note_ = new QLabel(page);
    solver_note_->setWordWrap(true);
    v->addWidget(solver_note_);
    tabs_->addTab(page, tr("Solver"));
  }
  // The tab and the loop are remembered across sessions (View settings, like the plots).
  tabs_->setCurrentIndex(QSettings().value(QStringLiteral("analysis/tab"), 0).toInt());
  preferred_loop_ = QSettings().value(QStringLiteral("analysis/loop")).toString();
  connect(tabs_, &QTabWidget::currentChanged, this, [this](int i) {
    // Saved as the page among Poles, Bode, Solver (the compact layout's Loops tab is not one).
    if (tabs_->widget(i) != table_)
      QSettings().setValue(QStringLiteral("analysis/tab"), compact_ ? i - 1 : i);
  });
  scroll->viewport()->installEventFilter(this);
  connect(loop_, &QComboBox::currentIndexChanged, this, [this] {
    if (loop_->count() > 0) {
      preferred_loop_ = loop_->currentData().toString();
      QSettings().setValue(QStringLiteral("analysis/loop"), preferred_loop_);
    }
    showLoop();
  });
  setRun({}, false);
}

QChartView* AnalysisPanel::makeView(QChart* chart) {
  auto* v = new QChartView(chart, this);
  v->setRenderHint(QPainter::Antialiasing);
  v->setMinimumSize(120, 80);
  return v;
}

void AnalysisPanel::setScenario(const Scenario& sc) {
  try {
    analysis_ = analyze(sc);
    message_->clear();
    message_->hide();
  } catch (const InputError& e) {
    analysis_.reset();
    message_->setText(
        tr("Not analysed: %1")
            .arg(QString::fromStdString(e.issues().empty() ? std::string("invalid description")
                                                           : e.issues().front().message())));
    message_->show();
  }
  // The loop list, keeping the choice where it still exists.
  const QString keep = preferred_loop_;
  QSignalBlocker block(loop_);
  loop_->clear();
  if (analysis_) {
    if (analysis_->has_esspc) {
      loop_->addItem(tr("E-SSPC z"), QStringLiteral("esspc.z"));
      loop_->addItem(tr("E-SSPC x-y"), QStringLiteral("esspc.xy"));
    }
    for (const PidLoopAnalysis& l : analysis_->loops)
      loop_->addItem(QString::fromStdString(l.settings), QString::fromStdString(l.settings));
    if (analysis_->has_nmpc) {
      const NmpcHoverAnalysis& n = analysis_->nmpc;
      QString text = tr("Nonlinear MPC linearised at hover: closed-loop spectral radius per "
                        "sample %1 (%2).")
                         .arg(n.spectral_radius, 0, 'f', 4)
                         .arg(n.stable ? tr("stable") : tr("unstable"));
      if (n.has_plant)
        text += tr(" With the simulated vehicle: %1 (%2).")
                    .arg(n.spectral_radius_plant, 0, 'f', 4)
                    .arg(n.stable_plant ? tr("stable") : tr("unstable"));
      message_->setText(text + tr(" It has no PID/PD loops to plot."));
      message_->show();
    } else if (analysis_->loops.empty() && !analysis_->has_esspc) {
      message_->setText(tr("Open loop: no controller to analyse."));
      message_->show();
    }
  }
  const int at = loop_->findData(keep);
  loop_->setCurrentIndex(at >= 0 ? at : 0);
  fillTable();
  showLoop();
}

void AnalysisPanel::fillTable() {
  if (!analysis_) {
    table_->clear();
    return;
  }
  const QString bad = dark_ ? QStringLiteral("#ff6b6b") : QStringLiteral("#b00020");
  auto stableText = [&](bool ok) {
    return ok ? tr("yes") : QStringLiteral("<b style='color:%1'>%2</b>").arg(bad, tr("NO"));
  };
  QString h =
      QStringLiteral(
          "<table cellspacing='0' cellpadding='3'><tr><th align='left'>%1</th>"
          "<th>%2</th><th>%3</th><th>%4</th><th>%5</th><th>%6</th></tr>")
          .arg(tr("loop"), tr("stable"), tr("GM [dB]"), tr("PM [°]"), tr("ωc [rad/s]"), tr("ρ"));
  auto esspcRow = [&](const QString& name, const EsspcLoopAnalysis& e) {
    QString extra;
    if (e.has_plant)
      extra = QStringLiteral(" (%1 %2)").arg(tr("plant:"), num(e.spectral_radius_plant, 4));
    return QStringLiteral(
               "<tr><td>%1</td><td align='center'>%2</td><td align='center'>–</td>"
               "<td align='center'>–</td><td align='center'>–</td><td>%3%4</td></tr>")
        .arg(name, stableText(e.stable && (!e.has_plant || e.stable_plant)),
             num(e.spectral_radius, 4), extra);
  };
  if (analysis_->has_esspc) {
    h += esspcRow(tr("E-SSPC z"), analysis_->z);
    h += esspcRow(tr("E-SSPC x-y"), analysis_->xy);
  }
  for (const PidLoopAnalysis& l : analysis_->loops)
    h += QStringLiteral(
             "<tr><td>%1</td><td align='center'>%2</td><td align='right'>%3</td>"
             "<td align='right'>%4</td><td align='right'>%5</td><td>%6</td></tr>")
             .arg(QString::fromStdString(l.settings), stableText(l.stable), num(l.gain_margin_db),
                  num(l.phase_margin_deg), num(l.crossover_rad_s), num(l.spectral_radius, 6));
  h += QStringLiteral("</table>");
  table_->setText(h);
}

void AnalysisPanel::titleBode() {
  // A short dock puts the charts side by side, ~190 px wide and ~110 px tall each: the long
  // titles and the axis titles were elided ("magni...", "attitude.roll: open loop |L(e^jωT..."),
  // so they are shorter there (the loop is named in the selector above the tabs).
  const bool loop = !bode_loop_.isEmpty();
  if (compact_) {
    magnitudeChart()->setTitle(loop ? tr("Open loop |L(e^jωT)|") : tr("Bode: PID / PD loops"));
    phaseChart()->setTitle(loop ? tr("Open loop phase") : tr("(choose one above)"));
  } else {
    magnitudeChart()->setTitle(
        loop ? tr("%1: open loop |L(e^jωT)|, T = %2 s").arg(bode_loop_, num(bode_period_s_))
             : tr("Bode plots are for the PID / PD loops: choose one above"));
    phaseChart()->setTitle(tr("Open loop phase"));
  }
  magnitudeChart()
      ->axes(Qt::Vertical)
      .front()
      ->setTitleText(compact_ ? tr("|L| [dB]") : tr("magnitude [dB]"));
  phaseChart()
      ->axes(Qt::Vertical)
      .front()
      ->setTitleText(compact_ ? tr("∠L [°]") : tr("phase [deg]"));
  // Labels every other decade there: five in ~150 px ran into each other ("10...").
  for (QChart* c : {magnitudeChart(), phaseChart()})
    if (auto* w = qobject_cast<QLogValueAxis*>(c->axes(Qt::Horizontal).front())) {
      w->setBase(compact_ ? 100 : 10);
      w->setMinorTickCount(compact_ ? 0 : -1);  // -1: each decade's 2..9 (99 lines a base 100)
    }
  // A margin's marker only where the loop has one (an empty name left a bare square).
  for (const auto& [chart, mark] :
       {std::pair{magnitudeChart(), gm_mark_}, {phaseChart(), pm_mark_}})
    for (QLegendMarker* m : chart->legend()->markers(mark))
      m->setVisible(mark->count() > 0);
}

void AnalysisPanel::showLoop() {
  poles_->clear();
  for (QLineSeries* s : {mag_, phase_, mag_zero_, phase_line_})
    s->clear();
  pm_mark_->clear();
  gm_mark_->clear();
  pm_mark_->setName(QString());
  gm_mark_->setName(QString());
  bode_loop_.clear();
  // The Bode charts' titles and margin markers once, whichever way this returns.
  const struct Retitle {
    AnalysisPanel* panel;
    ~Retitle() { panel->titleBode(); }
  } retitle{this};
  if (!analysis_ || loop_->count() == 0) return;
  const QString key = loop_->currentData().toString();
  std::vector<std::complex<double>> poles;
  const PidLoopAnalysis* loop = nullptr;
  double rho = 0;
  if (key == QStringLiteral("esspc.z") || key == QStringLiteral("esspc.xy")) {
    const EsspcLoopAnalysis& e = key == QStringLiteral("esspc.z") ? analysis_->z : analysis_->xy;
    poles = e.eigenvalues;
    rho = e.spectral_radius;
  } else {
    for (const PidLoopAnalysis& l : analysis_->loops)
      if (QString::fromStdString(l.settings) == key) loop = &l;
    if (!loop) return;
    poles = loop->poles;
    rho = loop->spectral_radius;
  }
  for (const auto& p : poles)
    poles_->append(p.real(), p.imag());
  poles_->setName(tr("poles (ρ = %1)").arg(num(rho, 6)));
  // ρ in the title, no legend: a short dock (1280 x 720) left the axes' labels no room.
  polesChart()->setTitle(tr("Closed-loop poles (z-plane), ρ = %1").arg(num(rho, 6)));
  // The view: the unit circle, widened to every pole (on quarters, for round ticks).
  double lo_x = -1.25, hi_x = 1.25, lo_y = -1.25, hi_y = 1.25;
  auto down = [](double v) { return std::floor(v * 4) / 4; };
  auto up = [](double v) { return std::ceil(v * 4) / 4; };
  for (const auto& p : poles) {
    lo_x = std::min(lo_x, down(p.real() - 0.1));
    hi_x = std::max(hi_x, up(p.real() + 0.1));
    lo_y = std::min(lo_y, down(p.imag() - 0.1));
    hi_y = std::max(hi_y, up(p.imag() + 0.1));
  }
  polesChart()->zoomReset();
  pole_lo_x_ = lo_x;
  pole_hi_x_ = hi_x;
  pole_lo_y_ = lo_y;
  pole_hi_y_ = hi_y;
  fitPoleAxes();

  auto* mx = qobject_cast<QLogValueAxis*>(magnitudeChart()->axes(Qt::Horizontal).front());
  auto* my = qobject_cast<QValueAxis*>(magnitudeChart()->axes(Qt::Vertical).front());
  auto* px = qobject_cast<QLogValueAxis*>(phaseChart()->axes(Qt::Horizontal).front());
  auto* py = qobject_cast<QValueAxis*>(phaseChart()->axes(Qt::Vertical).front());
  if (!loop) {
    // Empty charts whose titles say what to choose (titleBode, on return), on neutral axes
    // rather than the last loop's ranges.
    mx->setRange(0.1, 1000);
    px->setRange(0.1, 1000);
    setAxisRange(my, 0, 60);
    setAxisRange(py, -270, -90);
    return;
  }
  bode_loop_ = QString::fromStdString(loop->settings);
  bode_period_s_ = loop->period_s;
  const std::vector<BodePoint> b = loop->bode(400, 0.01);
  if (b.empty()) return;
  QList<QPointF> m, p;
  double mlo = 0, mhi = 0, plo = -180, phi = -180;
  for (const BodePoint& q : b) {
    if (!std::isfinite(q.magnitude_db)) continue;
    m.append({q.w_radps, q.magnitude_db});
    p.append({q.w_radps, q.phase_deg});
    mlo = std::min(mlo, q.magnitude_db);
    mhi = std::max(mhi, q.magnitude_db);
    plo = std::min(plo, q.phase_deg);
    phi = std::max(phi, q.phase_deg);
  }
  mag_->replace(m);
  phase_->replace(p);
  const double w0 = b.front().w_radps, w1 = b.back().w_radps;
  mx->setRange(w0, w1);
  px->setRange(w0, w1);
  // The hold's zero at Nyquist sends |L| to -inf dB: the view stops 120 dB below the top.
  mlo = std::max(mlo, mhi - 120);
  setAxisRange(my, mlo - 5, mhi + 5);
  setAxisRange(py, plo - 10, phi + 10);
  mag_zero_->replace(QList<QPointF>{{w0, 0}, {w1, 0}});
  phase_line_->replace(QList<QPointF>{{w0, -180}, {w1, -180}});
  if (std::isfinite(loop->crossover_rad_s)) {
    // The phase at the crossover on the plotted branch: -180 + PM (mod 360).
    double ph = -180 + loop->phase_margin_deg;
    for (const BodePoint& q : b)
      if (q.w_radps >= loop->crossover_rad_s) {
        ph += 360 * std::round((q.phase_deg - ph) / 360);
        break;
      }
    pm_mark_->append(loop->crossover_rad_s, ph);
    pm_mark_->setName(
        tr("PM %1° at %2 rad/s").arg(num(loop->phase_margin_deg), num(loop->crossover_rad_s)));
  }
  if (std::isfinite(loop->gain_margin_db)) {
    gm_mark_->append(loop->phase_crossover_rad_s, -loop->gain_margin_db);
    gm_mark_->setName(tr("GM %1 dB at %2 rad/s")
                          .arg(num(loop->gain_margin_db), num(loop->phase_crossover_rad_s)));
  }
}

void AnalysisPanel::setRun(const std::vector<MpcPrediction>& samples, bool constrained) {
  hist_samples_ = static_cast<long>(samples.size());
  ++run_updates_;
  auto* hx = qobject_cast<QLogValueAxis*>(histogramChart()->axes(Qt::Horizontal).front());
  auto* hy = qobject_cast<QValueAxis*>(histogramChart()->axes(Qt::Vertical).front());
  if (samples.empty()) {
    hist_->clear();
    active_z_->clear();
    active_xy_->clear();
    histogramChart()->setTitle(tr("MPC sample wall time (no MPC samples yet)"));
    solver_note_->setText(tr("Run an MPC scenario to see its solver here."));
    timeline_view_->setVisible(false);
    return;
  }
  // The window's thread calls this twice a second while a run goes on, with every sample so
  // far (36 000 in a 1-hour circle): the work is kept linear and the series short, so that it
  // never holds the event loop long (it sorted every sample and gave the timeline four points
  // per sample, ~25 ms at the end of that hour; quadtrack_ui_bench --hour).
  // Log bins, 10 per decade, over the range of the samples.
  std::vector<double> us;
  us.reserve(samples.size());
  for (const MpcPrediction& s : samples)
    us.push_back(std::max(s.solve_ns * 1e-3, 1e-3));
  const auto [min_it, max_it] = std::minmax_element(us.begin(), us.end());
  const double lo = std::pow(10, std::floor(std::log10(*min_it) * 10) / 10);
  const double hi = std::pow(10, std::ceil(std::log10(*max_it) * 10 + 1e-9) / 10);
  const int bins = std::max(1, static_cast<int>(std::lround(std::log10(hi / lo) * 10)));
  std::vector<long> count(static_cast<std::size_t>(bins), 0);
  for (double u : us) {
    const int i = std::clamp(static_cast<int>(std::log10(u / lo) * 10), 0, bins - 1);
    ++count[static_cast<std::size_t>(i)];
  }
  QList<QPointF> pts;
  long top = 1;
  for (int i = 0; i < bins; ++i) {
    const double a = lo * std::pow(10, i / 10.0), b = lo * std::pow(10, (i + 1) / 10.0);
    const double c = static_cast<double>(count[static_cast<std::size_t>(i)]);
    pts.append({a, 0});
    pts.append({a, c});
    pts.append({b, c});
    pts.append({b, 0});
    top = std::max(top, count[static_cast<std::size_t>(i)]);
  }
  hist_->replace(pts);
  hx->setRange(lo, hi);
  setAxisRange(hy, 0, top * 1.1);
  // The q-quantile as the sorted samples' element at floor(q (n - 1)): selected, not sorted.
  auto pct = [&](double q) {
    const auto at = us.begin() + static_cast<long>(std::min(
                                     us.size() - 1, static_cast<std::size_t>(q * (us.size() - 1))));
    std::nth_element(us.begin(), at, us.end());
    return *at;
  };
  histogramChart()->setTitle(tr("MPC sample wall time: %1 samples, p50 %2 µs, p99 %3 µs")
                                 .arg(samples.size())
                                 .arg(num(pct(0.5)), num(pct(0.99))));
  // The binding rows as steps over time: a corner where the count changes, and the last
  // sample's time (the same steps as a point pair per sample). Without constraints nothing
  // binds and the timeline is hidden (below): nothing to draw.
  QList<QPointF> z, xy;
  int most = 1;
  if (constrained) {
    const auto steps = [&](QList<QPointF>& line, int row) {
      for (std::size_t i = 0; i < samples.size(); ++i) {
        const double rows = samples[i].active_rows[row];
        if (i > 0 && rows == line.back().y()) continue;
        if (i > 0) line.append({samples[i].t, line.back().y()});
        line.append({samples[i].t, rows});
      }
      if (line.back().x() != samples.back().t) line.append({samples.back().t, line.back().y()});
    };
    steps(z, 0);
    steps(xy, 1);
    for (const MpcPrediction& s : samples)
      most = std::max({most, s.active_rows[0], s.active_rows[1]});
  }
  active_z_->replace(z);
  active_xy_->replace(xy);
  auto* tx = qobject_cast<QValueAxis*>(timelineChart()->axes(Qt::Horizontal).front());
  auto* ty = qobject_cast<QValueAxis*>(timelineChart()->axes(Qt::Vertical).front());
  setAxisRange(tx, 0, std::max(samples.back().t, 1e-3));
  setAxisRange(ty, 0, most + 1);
  long binding = 0;
  for (const MpcPrediction& s : samples)
    binding += s.active_rows[0] + s.active_rows[1] > 0;
  // Without constraints nothing can bind: the histogram gets the whole page (a small dock at
  // 1280 x 720 had both charts squeezed to unreadable strips, one of them always empty).
  timeline_view_->setVisible(constrained);
  solver_note_->setText(
      constrained
          ? tr("%1 of %2 MPC samples had a binding constraint.").arg(binding).arg(samples.size())
          : tr("Constraints are off (Controller → mpc.constraints.enabled): the "
               "closed-form law, nothing binds."));
}

bool AnalysisPanel::eventFilter(QObject* watched, QEvent* e) {
  if (e->type() == QEvent::Resize && watched == scroll_->viewport()) fitLayout();
  return QWidget::eventFilter(watched, e);
}

void AnalysisPanel::fitLayout() {
  // A short dock (1280 x 720, the dock under the editors: ~220 px) had room for the loop table
  // only, the charts below it out of sight. There the table becomes the first tab, "Loops",
  // and the charts get the dock's height; a tall dock shows the table above the charts.
  const bool compact = scroll_->viewport()->height() < kRoomyHeight;
  if (compact == compact_) return;
  compact_ = compact;
  QWidget* page = tabs_->currentWidget();
  const QSignalBlocker block(tabs_);  // the page shown stays the one the user chose
  // Stacked in ~200 px, the two Bode charts had ~70 px each and every label elided: side by
  // side there.
  bode_layout_->setDirection(compact ? QBoxLayout::LeftToRight : QBoxLayout::TopToBottom);
  // That short, the frequency axis's title ("ω [rad/s]") left its labels no room (all were
  // elided): the title goes, the labels stay (the charts' titles name ω).
  for (QChartView* view : {mag_view_, phase_view_})
    view->chart()->axes(Qt::Horizontal).front()->setTitleVisible(!compact);
  titleBode();
  if (compact) {
    layout_->removeWidget(table_);
    tabs_->insertTab(0, table_, tr("Loops"));
    content_->setMinimumSize(300, kCompactHeight);
  } else {
    tabs_->removeTab(tabs_->indexOf(table_));
    layout_->insertWidget(layout_->indexOf(message_) + 1, table_);
    table_->show();
    content_->setMinimumSize(300, kRoomyHeight);
    if (page == table_) page = nullptr;
  }
  if (page) tabs_->setCurrentWidget(page);
}

void AnalysisPanel::fitPoleAxes() {
  QChart* c = polesChart();
  if (c->isZoomed()) return;
  auto* x = qobject_cast<QValueAxis*>(c->axes(Qt::Horizontal).front());
  auto* y = qobject_cast<QValueAxis*>(c->axes(Qt::Vertical).front());
  double lo_x = pole_lo_x_, hi_x = pole_hi_x_, lo_y = pole_lo_y_, hi_y = pole_hi_y_;
  const QRectF area = c->plotArea();
  if (area.width() >= 10 && area.height() >= 10) {  // laid out: widen one side
    const double per_px = std::max((hi_x - lo_x) / area.width(), (hi_y - lo_y) / area.height());
    const double cx = 0.5 * (lo_x + hi_x), cy = 0.5 * (lo_y + hi_y);
    lo_x = cx - 0.5 * per_px * area.width();
    hi_x = cx + 0.5 * per_px * area.width();
    lo_y = cy - 0.5 * per_px * area.height();
    hi_y = cy + 0.5 * per_px * area.height();
  }
  // Unchanged to a part in 1000: left alone, so that the passes end.
  const auto same = [](const QValueAxis* a, double lo, double hi) {
    const double tol = 1e-3 * (hi - lo);
    return std::abs(a->min() - lo) <= tol && std::abs(a->max() - hi) <= tol;
  };
  if (!same(x, lo_x, hi_x)) setAxisRange(x, lo_x, hi_x);
  if (!same(y, lo_y, hi_y)) setAxisRange(y, lo_y, hi_y);
}

std::pair<double, double> AnalysisPanel::poleScale() const {
  QChart* c = poles_view_->chart();
  const auto* x = qobject_cast<const QValueAxis*>(c->axes(Qt::Horizontal).front());
  const auto* y = qobject_cast<const QValueAxis*>(c->axes(Qt::Vertical).front());
  const QRectF area = c->plotArea();
  return {(x->max() - x->min()) / area.width(), (y->max() - y->min()) / area.height()};
}

void AnalysisPanel::setDark(bool dark) {
  // The same colours as the time plots (PlotPanel::setDark).
  dark_ = dark;
  const QColor bg = dark ? QColor(0x26, 0x29, 0x2d) : QColor(Qt::white);
  const QColor text = dark ? QColor(0xe6, 0xe6, 0xe6) : QColor(0x20, 0x20, 0x20);
  const QColor grid = dark ? QColor(0x45, 0x4a, 0x50) : QColor(0xdc, 0xdc, 0xdc);
  const QColor line = dark ? QColor(0x9a, 0xa0, 0xa6) : QColor(0x70, 0x70, 0x70);
  for (QChartView* v : {poles_view_, mag_view_, phase_view_, hist_view_, timeline_view_}) {
    QChart* ch = v->chart();
    ch->setBackgroundBrush(bg);
    ch->setPlotAreaBackgroundVisible(false);
    ch->setTitleBrush(text);
    ch->legend()->setLabelColor(text);
    for (QAbstractAxis* a : ch->axes()) {
      a->setLabelsColor(text);
      a->setTitleBrush(text);
      a->setGridLineColor(grid);
      a->setLinePenColor(line);
    }
    v->setBackgroundBrush(bg);
  }
  fillTable();
}

}  // namespace quadtrack::ui
