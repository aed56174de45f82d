#include "plot_panel.h"

#include <QBuffer>
#include <QFileInfo>
#include <QGraphicsLayout>
#include <QGridLayout>
#include <QGuiApplication>
#include <QLegendMarker>
#include <QPainter>
#include <QPdfWriter>
#include <QSaveFile>
#include <QSvgGenerator>
#include <QWheelEvent>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace quadtrack::ui {

// ---------------------------------------------------------------------------------------------
// PlotView

PlotView::PlotView(QChart* chart, QWidget* parent) : QChartView(chart, parent) {
  // Live views are drawn without antialiasing (it doubles the repaint cost); exports use it.
  setRenderHint(QPainter::Antialiasing, false);
  setRubberBand(QChartView::RectangleRubberBand);
  setMouseTracking(true);
  cross_ = new QGraphicsLineItem(chart);
  cross_->setPen(QPen(QColor(80, 80, 80, 160), 1, Qt::DashLine));
  cross_->setZValue(20);
  cross_->hide();
  label_ = new QGraphicsSimpleTextItem(chart);
  label_->setZValue(21);
  label_->setBrush(QColor(30, 30, 30));
  label_->hide();
  setMinimumSize(200, 150);
  setFrameShape(QFrame::NoFrame);
}

void PlotView::wheelEvent(QWheelEvent* e) {
  chart()->zoom(e->angleDelta().y() > 0 ? 1.25 : 0.8);
  emit userZoomed();
  e->accept();
}

void PlotView::mousePressEvent(QMouseEvent* e) {
  if (e->button() == Qt::MiddleButton) {
    panning_ = true;
    last_ = e->position();
    e->accept();
    return;
  }
  QChartView::mousePressEvent(e);
}

void PlotView::mouseMoveEvent(QMouseEvent* e) {
  if (panning_) {
    const QPointF d = e->position() - last_;
    chart()->scroll(-d.x(), d.y());
    last_ = e->position();
    emit userZoomed();
    e->accept();
    return;
  }
  const QRectF area = chart()->plotArea();
  const QPointF pos = chart()->mapFromScene(mapToScene(e->position().toPoint()));
  if (area.contains(pos) && readout) {
    showCrosshairAt(chart()->mapToValue(pos).x());
    emit crosshairMoved(cross_t_);
  } else if (!pinned_cursor_) {
    cross_t_ = std::nan("");
    cross_->hide();
    label_->hide();
  }
  QChartView::mouseMoveEvent(e);
}

void PlotView::setCursorColors(const QColor& line, const QColor& text) {
  cross_->setPen(QPen(line, 1, Qt::DashLine));
  label_->setBrush(text);
}

void PlotView::showCrosshairAt(double t) {
  cross_t_ = t;
  placeCrosshair();
}

void PlotView::placeCrosshair() {
  if (std::isnan(cross_t_) || !readout) return;
  const QString text = readout(cross_t_);
  const QRectF area = chart()->plotArea();
  const double x = chart()->mapToPosition(QPointF(cross_t_, 0)).x();
  if (text.isEmpty() || x < area.left() - 0.5 || x > area.right() + 0.5) {
    cross_->hide();  // its time is outside the view (zoomed away): hidden, not moved
    label_->hide();
    return;
  }
  cross_->setLine(QLineF(x, area.top(), x, area.bottom()));
  label_->setText(text);
  const double w = label_->boundingRect().width();
  label_->setPos(x + 8 + w > area.right() ? x - 8 - w : x + 8, area.top() + 4);
  cross_->show();
  label_->show();
}

void PlotView::mouseReleaseEvent(QMouseEvent* e) {
  if (e->button() == Qt::MiddleButton) {
    panning_ = false;
    e->accept();
    return;
  }
  const bool band = e->button() == Qt::LeftButton;
  QChartView::mouseReleaseEvent(e);
  if (band) emit userZoomed();
}

void PlotView::mouseDoubleClickEvent(QMouseEvent* e) {
  emit resetRequested();
  e->accept();
}

void PlotView::leaveEvent(QEvent* e) {
  if (pinned_cursor_) {
    QChartView::leaveEvent(e);
    return;
  }
  cross_t_ = std::nan("");
  cross_->hide();
  label_->hide();
  QChartView::leaveEvent(e);
}

// ---------------------------------------------------------------------------------------------
// PlotPanel

namespace {
const QColor kX(0x1f, 0x77, 0xb4), kY(0xd6, 0x27, 0x28), kZ(0x2c, 0xa0, 0x2c), kN(0x44, 0x44, 0x44);
const QColor kRotor[4] = {QColor(0x1f, 0x77, 0xb4), QColor(0xff, 0x7f, 0x0e),
                          QColor(0x2c, 0xa0, 0x2c), QColor(0x94, 0x67, 0xbd)};
double posErr(const Sample& s, int i) {
  return s.s[2 * i] - s.pos_ref[i];
}

/// The 1-2-5 step for about `ticks` ticks over a span: 1, 2 or 5 times a power of ten.
double niceStep(double span, int ticks = 5) {
  const double raw = span / std::max(1, ticks - 1);
  if (!(raw > 0) || !std::isfinite(raw)) return 1;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0})
    if (m * mag >= raw * (1 - 1e-9)) return m * mag;
  return 10 * mag;
}

/// Widens [lo, hi] to multiples of its 1-2-5 step. The axes are touched only when their range
/// really changes: every range change relayouts all series of the chart synchronously (17 ms
/// for the four plots).
struct NiceRange {
  double lo, hi;
};
NiceRange niceRange(double lo, double hi) {
  const double step = niceStep(hi - lo);
  return {std::floor(lo / step + 1e-9) * step, std::ceil(hi / step - 1e-9) * step};
}
void setRangeIfChanged(QValueAxis* axis, const NiceRange& r) {
  if (axis->min() != r.lo || axis->max() != r.hi) setAxisRange(axis, r.lo, r.hi);
}
}  // namespace

void setAxisRange(QValueAxis* axis, double lo, double hi) {
  // Qt Charts lays the ticks out inside setRange() and setTickInterval(), before any slot of
  // ours runs: pass through the cheaper of the two intermediate states (new step over the old
  // range, or old step over the new range), never millions of ticks.
  const bool integer_steps = axis->property("integerSteps").toBool();
  double step = niceStep(hi - lo);
  if (integer_steps) step = std::max(1.0, std::round(step));
  const double old_span = axis->max() - axis->min();
  const double old_step = axis->tickInterval() > 0 ? axis->tickInterval() : step;
  if (old_span / step <= (hi - lo) / old_step) {
    if (axis->tickInterval() != step) axis->setTickInterval(step);
    axis->setRange(lo, hi);
  } else {
    axis->setRange(lo, hi);
    if (axis->tickInterval() != step) axis->setTickInterval(step);
  }
}

void keepTicksRound(QValueAxis* axis, bool integer_steps) {
  axis->setProperty("integerSteps", integer_steps);
  axis->setTickType(QValueAxis::TicksDynamic);
  axis->setTickAnchor(0);
  auto update = [axis, integer_steps](qreal lo, qreal hi) {
    double step = niceStep(hi - lo);
    if (integer_steps) step = std::max(1.0, std::round(step));
    if (axis->tickInterval() != step) axis->setTickInterval(step);
  };
  QObject::connect(axis, &QValueAxis::rangeChanged, axis, update);
  update(axis->min(), axis->max());
}

PlotPanel::PlotPanel(QWidget* parent) : QWidget(parent) {
  auto* grid = new QGridLayout(this);
  grid->setContentsMargins(0, 0, 0, 0);
  grid->setSpacing(2);
  // References are dashed in the same colour as their signal; their legend entries are left out
  // (the titles say so), which keeps the legends readable when runs are pinned.
  const char* titles[] = {"Position (dashed: reference)", "Attitude (dashed: reference)",
                          "Rotor speeds", "Position error"};
  const char* ytitles[] = {"position [m]", "angle [rad]", "rotor speed [rad/s]", "error [m]"};
  for (int i = 0; i < 4; ++i) {
    auto* chart = new QChart;
    chart->setTitle(QString::fromUtf8(titles[i]));
    chart->legend()->setAlignment(Qt::AlignBottom);
    // Every pixel to the plot area: no outer layout margins, square corners, a compact legend
    // (at 1280 x 720 each plot area is then at least 360 x 220 px).
    chart->setMargins(QMargins(2, 0, 6, 0));
    chart->layout()->setContentsMargins(0, 0, 0, 0);
    chart->setBackgroundRoundness(0);
    chart->legend()->setContentsMargins(0, 0, 0, 0);
    QFont small = QGuiApplication::font();
    small.setPointSizeF(small.pointSizeF() * 0.9);
    chart->setTitleFont(small);
    chart->legend()->setFont(small);
    auto* x = new QValueAxis;
    x->setTitleText(QStringLiteral("time [s]"));
    x->setLabelFormat(QStringLiteral("%.4g"));
    auto* y = new QValueAxis;
    y->setTitleText(QString::fromUtf8(ytitles[i]));
    y->setLabelFormat(QStringLiteral("%.4g"));
    QFont axis_title = small;
    axis_title.setBold(true);
    for (QValueAxis* a : {x, y}) {
      a->setTitleFont(axis_title);
      a->setLabelsFont(small);
    }
    keepTicksRound(x);
    keepTicksRound(y);
    chart->addAxis(x, Qt::AlignBottom);
    chart->addAxis(y, Qt::AlignLeft);
    auto* view = new PlotView(chart, this);
    connect(x, &QValueAxis::rangeChanged, view, [view] { view->placeCrosshair(); });
    connect(chart, &QChart::plotAreaChanged, view, [view] { view->placeCrosshair(); });
    view->setObjectName(QStringLiteral("plot%1").arg(i));
    views_.push_back(view);
    xaxes_.push_back(x);
    yaxes_.push_back(y);
    grid->addWidget(view, i / 2, i % 2);
    connect(view, &PlotView::userZoomed, this, [this] { zoomed_ = true; });
    connect(view, &PlotView::resetRequested, this, &PlotPanel::resetZoom);
    view->readout = [this, i](double t) -> QString {
      if (!store_ || store_->samples().empty()) return {};
      const Sample& s = store_->samples()[store_->nearest(t)];
      QString text = QStringLiteral("t = %1 s").arg(s.t, 0, 'f', 3);
      for (const Signal& sig : signals_) {
        if (sig.chart != i) continue;
        const double v = sig.value(s);
        if (!std::isnan(v))
          text += QStringLiteral("\n%1 = %2").arg(sig.series->name()).arg(v, 0, 'g', 5);
      }
      // Every pinned run at the same time, by its name.
      for (const Overlay& ov : overlays_) {
        const std::vector<Sample>& smp = *ov.samples;
        if (smp.empty()) continue;
        auto it = std::lower_bound(smp.begin(), smp.end(), t,
                                   [](const Sample& a, double tt) { return a.t < tt; });
        if (it == smp.end()) it = smp.end() - 1;
        if (it != smp.begin() && std::abs((it - 1)->t - t) < std::abs(it->t - t)) --it;
        QStringList values;
        for (const Signal& sig : signals_) {
          if (sig.chart != i || sig.series->name().endsWith(QStringLiteral(" ref"))) continue;
          const double v = sig.value(*it);
          if (!std::isnan(v))
            values << QStringLiteral("%1 %2").arg(sig.series->name()).arg(v, 0, 'g', 5);
        }
        if (!values.isEmpty())
          text += QStringLiteral("\n%1: %2").arg(ov.name, values.join(QStringLiteral(", ")));
      }
      return text;
    };
  }
  const char* xyz[] = {"x", "y", "z"};
  const QColor cols[] = {kX, kY, kZ};
  const char* eul[] = {"φ", "θ", "ψ"};
  for (int i = 0; i < 3; ++i)
    addSignal(0, QString::fromUtf8(xyz[i]), cols[i], false,
              [i](const Sample& s) { return s.s[2 * i]; });
  for (int i = 0; i < 3; ++i)
    addSignal(0, QString::fromUtf8(xyz[i]) + QStringLiteral(" ref"), cols[i], true,
              [i](const Sample& s) { return s.pos_ref[i]; });
  // Angles in the unit of the View setting (radians, as the model, by default).
  for (int i = 0; i < 3; ++i)
    addSignal(1, QString::fromUtf8(eul[i]), cols[i], false, [this, i](const Sample& s) {
      return s.s[ix::phi + 2 * i] * (degrees_ ? 180.0 / std::numbers::pi : 1.0);
    });
  for (int i = 0; i < 3; ++i)
    addSignal(1, QString::fromUtf8(eul[i]) + QStringLiteral(" ref"), cols[i], true,
              [this, i](const Sample& s) {
                return s.euler_ref[i] * (degrees_ ? 180.0 / std::numbers::pi : 1.0);
              });
  for (int i = 0; i < 4; ++i)
    addSignal(2, QStringLiteral("Ω%1").arg(i + 1), kRotor[i], false,
              [i](const Sample& s) { return s.omega[i]; });
  for (int i = 0; i < 3; ++i)
    addSignal(3, QStringLiteral("e_") + QString::fromUtf8(xyz[i]), cols[i], false,
              [i](const Sample& s) { return posErr(s, i); });
  addSignal(3, QStringLiteral("|e|"), kN, false, [](const Sample& s) {
    double e2 = 0;
    bool any = false;
    for (int i = 0; i < 3; ++i)
      if (!std::isnan(s.pos_ref[i])) {
        e2 += posErr(s, i) * posErr(s, i);
        any = true;
      }
    return any ? std::sqrt(e2) : std::nan("");
  });
  for (int i = 0; i < 4; ++i) {
    auto* m = new QLineSeries;
    m->setName(QStringLiteral("diverged"));
    m->setPen(QPen(QColor(200, 0, 0), 2));
    chart(i)->addSeries(m);
    m->attachAxis(xaxes_[i]);
    m->attachAxis(yaxes_[i]);
    markers_.push_back(m);
    for (QLegendMarker* lm : chart(i)->legend()->markers(m))
      lm->setVisible(false);
  }
}

void PlotPanel::addSignal(int c, const QString& name, QColor color, bool dashed,
                          std::function<double(const Sample&)> value) {
  auto* s = new QLineSeries;
  s->setName(name);
  QPen pen(color, dashed ? 1.0 : 2.0);  // references: thin and dashed, with a legend entry
  if (dashed) pen.setStyle(Qt::DashLine);
  s->setPen(pen);
  chart(c)->addSeries(s);
  s->attachAxis(xaxes_[c]);
  s->attachAxis(yaxes_[c]);
  signals_.push_back({c, s, std::move(value), {}});
}

QString PlotPanel::chartTitle(int i) const {
  return chart(i)->title();
}

std::vector<QLineSeries*> PlotPanel::series(int i) const {
  std::vector<QLineSeries*> out;
  for (const Signal& s : signals_)
    if (s.chart == i) out.push_back(s.series);
  return out;
}

int PlotPanel::pointBudget(int i) const {
  return std::max(64, static_cast<int>(chart(i)->plotArea().width()));
}

void PlotPanel::clear(const Scenario& sc) {
  duration_ = sc.duration_s;
  diverged_t_ = -1;
  zoomed_ = false;
  for (Signal& s : signals_) {
    s.dec.clear();
    s.series->clear();
  }
  for (int i = 0; i < chartCount(); ++i) {
    markers_[i]->clear();
    for (QLegendMarker* lm : chart(i)->legend()->markers(markers_[i]))
      lm->setVisible(false);
    chart(i)->zoomReset();
    const NiceRange x = niceRange(0, duration_);
    setAxisRange(xaxes_[i], x.lo, x.hi);
  }
}

void PlotPanel::setOverlays(const std::vector<Overlay>& overlays) {
  overlays_ = overlays;
  for (OverlaySeries& o : overlay_series_) {
    chart(o.chart)->removeSeries(o.series);
    delete o.series;
  }
  overlay_series_.clear();
  for (const Overlay& ov : overlays) {
    // The same signals as the live run (the first signals of each chart), decimated once.
    int per_chart[4] = {0, 0, 0, 0};
    for (const Signal& sig : signals_) {
      const bool ref = sig.series->name().endsWith(QStringLiteral(" ref"));
      const bool component_error = sig.chart == 3 && sig.series->name() != QStringLiteral("|e|");
      if (ref || component_error) continue;
      MinMaxDecimator dec;
      for (const Sample& smp : *ov.samples)
        dec.append(smp.t, sig.value(smp));
      if (dec.empty()) continue;
      auto* s = new QLineSeries;
      const int k = per_chart[sig.chart]++;
      // One colour family per pinned run (a shade per signal), solid, so that it is never taken
      // for a reference; a legend entry per signal.
      // The legend names each run once (its first signal); the crosshair names every value.
      s->setName(k == 0 ? ov.name : ov.name + QLatin1Char(' ') + sig.series->name());
      const int shade[4] = {100, 145, 70, 120};
      QPen pen(k % 2 ? ov.color.lighter(shade[k % 4]) : ov.color.darker(shade[k % 4]), 1.3);
      s->setPen(pen);
      QList<QPointF> pts;
      for (const auto& p : dec.points(static_cast<std::size_t>(pointBudget(sig.chart))))
        pts.append(QPointF(p.t, p.v));
      s->replace(pts);
      chart(sig.chart)->addSeries(s);
      s->attachAxis(xaxes_[sig.chart]);
      s->attachAxis(yaxes_[sig.chart]);
      for (QLegendMarker* lm : chart(sig.chart)->legend()->markers(s))
        lm->setVisible(k == 0);
      overlay_series_.push_back({sig.chart, s, dec.min(), dec.max()});
    }
  }
  redraw();
}

void PlotPanel::append(const std::vector<Sample>& batch) {
  for (Signal& s : signals_)
    for (const Sample& smp : batch)
      s.dec.append(smp.t, s.value(smp));
}

void PlotPanel::redraw() {
  for (int c = 0; c < chartCount(); ++c) {
    const std::size_t budget = static_cast<std::size_t>(pointBudget(c));
    double lo = 0, hi = 0;
    bool any = false;
    for (Signal& s : signals_) {
      if (s.chart != c) continue;
      QList<QPointF> pts;
      const auto dec = s.dec.points(budget);
      pts.reserve(static_cast<qsizetype>(dec.size()));
      for (const auto& p : dec)
        pts.append(QPointF(p.t, p.v));
      s.series->replace(pts);
      // References share their signal's colour, thin and dashed, with a legend entry ("x ref")
      // while no run is pinned (then the legend names the pinned runs instead: it has room for
      // about ten entries).
      const bool is_ref = s.series->name().endsWith(QStringLiteral(" ref"));
      const bool in_legend = !s.dec.empty() && (!is_ref || overlay_series_.empty());
      for (QLegendMarker* lm : chart(c)->legend()->markers(s.series))
        lm->setVisible(in_legend);
      if (s.dec.empty()) continue;
      lo = any ? std::min(lo, s.dec.min()) : s.dec.min();
      hi = any ? std::max(hi, s.dec.max()) : s.dec.max();
      any = true;
    }
    for (const OverlaySeries& o : overlay_series_) {
      if (o.chart != c) continue;
      lo = any ? std::min(lo, o.lo) : o.lo;
      hi = any ? std::max(hi, o.hi) : o.hi;
      any = true;
    }
    if (any && !frozen_ && !zoomed_) {
      const double span = std::max(hi - lo, 1e-3 * std::max(1.0, std::abs(hi)));
      setRangeIfChanged(yaxes_[c], niceRange(lo - 0.05 * span, hi + 0.05 * span));
      setRangeIfChanged(xaxes_[c], niceRange(0, duration_));
    }
    if (diverged_t_ >= 0) {
      markers_[c]->replace(
          QList<QPointF>{{diverged_t_, yaxes_[c]->min()}, {diverged_t_, yaxes_[c]->max()}});
    }
  }
}

void PlotPanel::markDivergence(double t, const QString& reason) {
  diverged_t_ = t;
  duration_ = std::max(t, 1e-3);  // the time axis fits the run that ended early
  for (int c = 0; c < chartCount(); ++c) {
    markers_[c]->setName(QStringLiteral("diverged at t = %1 s").arg(t, 0, 'f', 2));
    markers_[c]->setProperty("reason", reason);
    for (QLegendMarker* lm : chart(c)->legend()->markers(markers_[c]))
      lm->setVisible(true);
  }
  redraw();
}

void PlotPanel::setAnglesInDegrees(bool on) {
  if (on == degrees_) return;
  degrees_ = on;
  yaxes_[1]->setTitleText(on ? QStringLiteral("angle [deg]") : QStringLiteral("angle [rad]"));
  // Re-read the stored history into the attitude plot's decimators, and the pinned runs.
  for (Signal& sig : signals_) {
    if (sig.chart != 1) continue;
    sig.dec.clear();
    if (store_)
      for (const Sample& smp : store_->samples())
        sig.dec.append(smp.t, sig.value(smp));
  }
  setOverlays(std::vector<Overlay>(overlays_));  // redraws
}

void PlotPanel::setDark(bool dark) {
  dark_ = dark;
  const QColor bg = dark ? QColor(0x26, 0x29, 0x2d) : QColor(Qt::white);
  const QColor text = dark ? QColor(0xe6, 0xe6, 0xe6) : QColor(0x20, 0x20, 0x20);
  const QColor grid = dark ? QColor(0x45, 0x4a, 0x50) : QColor(0xdc, 0xdc, 0xdc);
  const QColor line = dark ? QColor(0x9a, 0xa0, 0xa6) : QColor(0x70, 0x70, 0x70);
  for (int c = 0; c < chartCount(); ++c) {
    QChart* ch = chart(c);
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
    views_[c]->setBackgroundBrush(bg);
    views_[c]->setCursorColors(dark ? QColor(220, 220, 220, 170) : QColor(80, 80, 80, 160), text);
  }
  for (Signal& sig : signals_) {
    if (sig.series->name() != QStringLiteral("|e|")) continue;
    QPen pen = sig.series->pen();
    pen.setColor(dark ? QColor(0xd0, 0xd0, 0xd0) : kN);
    sig.series->setPen(pen);
  }
}

void PlotPanel::setFrozen(bool frozen) {
  frozen_ = frozen;
  if (!frozen_) redraw();
}

void PlotPanel::resetZoom() {
  zoomed_ = false;
  for (int c = 0; c < chartCount(); ++c)
    chart(c)->zoomReset();
  redraw();
}

void PlotPanel::render(QPainter& p, int i, const QRectF& target) const {
  p.setRenderHint(QPainter::Antialiasing, true);
  p.setRenderHint(QPainter::TextAntialiasing, true);
  views_[i]->setRenderHint(QPainter::Antialiasing, true);
  views_[i]->render(&p, target, views_[i]->viewport()->rect());
  views_[i]->setRenderHint(QPainter::Antialiasing, false);
}

QString PlotPanel::exportTo(int i, const QString& path) const {
  const QString suffix = QFileInfo(path).suffix().toLower();
  const QSize one = views_[std::max(i, 0)]->size().expandedTo(QSize(640, 420));
  const QSize size = i < 0 ? QSize(2 * one.width(), 2 * one.height()) : one;
  auto paint = [&](QPainter& p, const QRectF& area) {
    p.fillRect(area, Qt::white);
    if (i >= 0) {
      render(p, i, area);
      return;
    }
    const double w = area.width() / 2, h = area.height() / 2;
    for (int c = 0; c < chartCount(); ++c)
      render(p, c, QRectF(area.left() + (c % 2) * w, area.top() + (c / 2) * h, w, h));
  };
  QByteArray bytes;
  QBuffer buffer(&bytes);
  buffer.open(QIODevice::WriteOnly);
  if (suffix == QLatin1String("png")) {
    QImage img(size * 2, QImage::Format_ARGB32);  // 2x for print
    img.setDevicePixelRatio(2);
    QPainter p(&img);
    p.setRenderHint(QPainter::Antialiasing);
    paint(p, QRectF(QPointF(0, 0), QSizeF(size)));
    p.end();
    if (!img.save(&buffer, "PNG")) return tr("could not encode the PNG image");
  } else if (suffix == QLatin1String("svg")) {
    QSvgGenerator gen;
    gen.setOutputDevice(&buffer);
    gen.setSize(size);
    gen.setViewBox(QRect(QPoint(0, 0), size));
    gen.setTitle(i < 0 ? tr("QuadTrack plots") : chartTitle(i));
    QPainter p(&gen);
    paint(p, QRectF(QPointF(0, 0), QSizeF(size)));
    p.end();
  } else if (suffix == QLatin1String("pdf")) {
    QPdfWriter pdf(&buffer);
    pdf.setTitle(i < 0 ? tr("QuadTrack plots") : chartTitle(i));
    pdf.setPageSize(QPageSize(QSizeF(size) * 0.75, QPageSize::Point));  // 96 dpi px -> pt
    pdf.setPageMargins(QMarginsF(0, 0, 0, 0));
    pdf.setResolution(96);
    QPainter p(&pdf);
    paint(p, QRectF(QPointF(0, 0), QSizeF(size)));
    p.end();
  } else {
    return tr("unknown image format '%1': use .png, .svg or .pdf").arg(suffix);
  }
  buffer.close();
  QSaveFile out(path);
  if (!out.open(QIODevice::WriteOnly)) return out.errorString();
  if (out.write(bytes) != bytes.size()) {
    out.cancelWriting();
    return out.errorString();
  }
  if (!out.commit()) return out.errorString();
  return {};
}

}  // namespace quadtrack::ui
