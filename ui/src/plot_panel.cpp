#include "plot_panel.h"

#include <QBuffer>
#include <QDragEnterEvent>
#include <QFileInfo>
#include <QGraphicsLayout>
#include <QGridLayout>
#include <QGuiApplication>
#include <QJsonArray>
#include <QJsonDocument>
#include <QJsonObject>
#include <QLegendMarker>
#include <QMimeData>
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
  setAcceptDrops(true);
  viewport()->setAcceptDrops(true);
}

void PlotView::dragEnterEvent(QDragEnterEvent* e) {
  if (e->mimeData()->hasFormat(QLatin1String(kSignalMime)))
    e->acceptProposedAction();
  else
    QChartView::dragEnterEvent(e);
}

void PlotView::dragMoveEvent(QDragMoveEvent* e) {
  if (e->mimeData()->hasFormat(QLatin1String(kSignalMime)))
    e->acceptProposedAction();
  else
    QChartView::dragMoveEvent(e);
}

void PlotView::dropEvent(QDropEvent* e) {
  if (!e->mimeData()->hasFormat(QLatin1String(kSignalMime))) {
    QChartView::dropEvent(e);
    return;
  }
  const QString key = QString::fromUtf8(e->mimeData()->data(QLatin1String(kSignalMime)));
  e->acceptProposedAction();
  emit signalDropped(key);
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
/// Colour slots of the catalog (signals.h): the tab10 palette, x/φ blue, y/θ red, z/ψ green.
const QColor kPalette[] = {QColor(0x1f, 0x77, 0xb4), QColor(0xd6, 0x27, 0x28),
                           QColor(0x2c, 0xa0, 0x2c), QColor(0xff, 0x7f, 0x0e),
                           QColor(0x94, 0x67, 0xbd), QColor(0x8c, 0x56, 0x4b),
                           QColor(0xe3, 0x77, 0xc2), QColor(0xbc, 0xbd, 0x22),
                           QColor(0x17, 0xbe, 0xcf), QColor(0x7f, 0x7f, 0x7f)};
constexpr int kPaletteSize = static_cast<int>(std::size(kPalette));
const QColor kNeutralLight(0x44, 0x44, 0x44), kNeutralDark(0xd0, 0xd0, 0xd0);

bool isAngular(const SignalInfo& s) {
  return s.kind == SignalKind::kAngle || s.kind == SignalKind::kAngularRate;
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

/// Shows or hides the legend entry of a series. Qt Charts does not lay its legend out again when
/// a marker hidden before the chart's first layout becomes visible (the entries then pile up on
/// one spot), so the layout is invalidated whenever an entry really changes. The state wanted is
/// kept on the marker: QLegendMarker::isVisible() reads false for every marker between a series
/// being added and the next layout (Qt hides the whole legend meanwhile).
void showInLegend(QChart* chart, QAbstractSeries* series, bool on) {
  bool changed = false;
  for (QLegendMarker* lm : chart->legend()->markers(series)) {
    const QVariant shown = lm->property("quadtrackShown");
    if (shown.isValid() && shown.toBool() == on) continue;
    lm->setVisible(on);
    lm->setProperty("quadtrackShown", on);
    changed = true;
  }
  if (changed) chart->legend()->layout()->invalidate();
}

/// Where a legend of these entries goes in a view of this size. Qt Charts neither wraps nor
/// scrolls a legend (it elides the labels, so "x ref" would read "x..." or nothing): under the
/// plot while the entries fit one row there, else in a column right of the plot while that fits
/// its height and takes at most a third of its width, else nowhere that shows them all. An
/// entry is its label, the marker's box and the spacing: a little more than Qt Charts takes (the
/// position plot's six entries took 213 px at 1280 x 720, their labels 111 px). The view's size
/// is used, not the plot area's: that one depends on where the legend is.
enum class LegendPlace { kRow, kColumn, kNone };
LegendPlace legendPlace(const QFontMetrics& fm, const QStringList& labels, QSize view) {
  double width = 0, widest = 0;
  for (const QString& label : labels) {
    const double w = fm.horizontalAdvance(label) + 1.5 * fm.height() + 4.0;
    width += w;
    widest = std::max(widest, w);
  }
  if (width <= 0.92 * view.width()) return LegendPlace::kRow;
  if (static_cast<double>(labels.size()) * (fm.height() + 6.0) <= 0.85 * view.height() &&
      widest <= view.width() / 3.0)
    return LegendPlace::kColumn;
  return LegendPlace::kNone;
}

/// The sample of `samples` (in time order, non-empty) nearest to t.
const Sample& nearestSample(const std::vector<Sample>& samples, double t) {
  auto it = std::lower_bound(samples.begin(), samples.end(), t,
                             [](const Sample& a, double tt) { return a.t < tt; });
  if (it == samples.end()) it = samples.end() - 1;
  if (it != samples.begin() && std::abs((it - 1)->t - t) < std::abs(it->t - t)) --it;
  return *it;
}
}  // namespace

void showHorizontalAxis(QChart* chart, QAbstractAxis* axis,
                        std::initializer_list<QXYSeries*> series, QObject* keeper) {
  QAbstractAxis* shown = chart->axes(Qt::Horizontal).value(0);
  if (shown == axis) return;
  for (QXYSeries* s : series) {
    s->clear();
    if (shown) s->detachAxis(shown);
  }
  if (shown) {
    chart->removeAxis(shown);
    shown->setParent(keeper);  // removeAxis gives it back
  }
  chart->addAxis(axis, Qt::AlignBottom);
  for (QXYSeries* s : series)
    s->attachAxis(axis);
}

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

std::vector<PlotSpec> PlotPanel::thesisPlots() {
  auto keys = [](std::initializer_list<const char*> k) {
    QStringList out;
    for (const char* s : k)
      out << QString::fromLatin1(s);
    return out;
  };
  return {{QStringLiteral("Position"), keys({"x", "y", "z", "x_ref", "y_ref", "z_ref"})},
          {QStringLiteral("Attitude"),
           keys({"phi", "theta", "psi", "phi_ref", "theta_ref", "psi_ref"})},
          {QStringLiteral("Rotor speeds"), keys({"omega1", "omega2", "omega3", "omega4"})},
          {QStringLiteral("Position error"), keys({"e_x", "e_y", "e_z", "e_norm"})}};
}

QString PlotPanel::titleOf(const PlotSpec& spec) {
  if (!spec.title.trimmed().isEmpty()) return spec.title;
  // The groups of its signals, a reference counted with the signal it belongs to.
  QStringList groups;
  for (const QString& key : spec.signal_keys) {
    const SignalInfo* info = findSignal(key.toStdString());
    if (!info) continue;
    if (info->reference_of && spec.signal_keys.contains(QString::fromUtf8(info->reference_of)))
      continue;
    const QString g = QString::fromUtf8(info->group);
    if (!groups.contains(g)) groups << g;
  }
  return groups.isEmpty() ? tr("Empty plot: drop signals here") : groups.join(QStringLiteral(", "));
}

PlotPanel::PlotPanel(QWidget* parent) : QWidget(parent) {
  grid_ = new QGridLayout(this);
  grid_->setContentsMargins(0, 0, 0, 0);
  grid_->setSpacing(2);
  specs_ = thesisPlots();
  rebuild();
}

void PlotPanel::setPlots(std::vector<PlotSpec> plots) {
  for (PlotSpec& p : plots) {
    QStringList known;
    for (const QString& k : p.signal_keys)
      if (findSignal(k.toStdString()) && !known.contains(k)) known << k;
    p.signal_keys = known;
  }
  if (plots.empty()) plots.push_back({});
  if (plots == specs_) return;
  specs_ = std::move(plots);
  rebuild();
  emit plotsChanged();
}

void PlotPanel::addPlot(const PlotSpec& spec) {
  auto p = specs_;
  p.push_back(spec);
  setPlots(std::move(p));
}

void PlotPanel::removePlot(int i) {
  if (i < 0 || i >= static_cast<int>(specs_.size())) return;
  auto p = specs_;
  p.erase(p.begin() + i);
  setPlots(std::move(p));
}

void PlotPanel::movePlot(int from, int to) {
  const int n = static_cast<int>(specs_.size());
  if (from < 0 || from >= n || to < 0 || to >= n || from == to) return;
  auto p = specs_;
  const PlotSpec moved = p[from];
  p.erase(p.begin() + from);
  p.insert(p.begin() + to, moved);
  setPlots(std::move(p));
}

void PlotPanel::setSignalShown(int i, const QString& key, bool on) {
  if (i < 0 || i >= static_cast<int>(specs_.size()) || !findSignal(key.toStdString())) return;
  auto p = specs_;
  QStringList& keys = p[i].signal_keys;
  if (on == keys.contains(key)) return;
  if (on)
    keys << key;
  else
    keys.removeAll(key);
  setPlots(std::move(p));
}

QString PlotPanel::plotsToJson() const {
  QJsonArray plots;
  for (const PlotSpec& p : specs_) {
    QJsonObject o;
    o[QStringLiteral("title")] = p.title;
    o[QStringLiteral("signals")] = QJsonArray::fromStringList(p.signal_keys);
    plots.append(o);
  }
  QJsonObject root;
  root[QStringLiteral("plots")] = plots;
  return QString::fromUtf8(QJsonDocument(root).toJson(QJsonDocument::Compact));
}

std::vector<PlotSpec> PlotPanel::plotsFromJson(const QString& json, QString* error) {
  auto fail = [error](const QString& why) {
    if (error) *error = why;
    return std::vector<PlotSpec>{};
  };
  QJsonParseError pe;
  const QJsonDocument doc = QJsonDocument::fromJson(json.toUtf8(), &pe);
  if (pe.error != QJsonParseError::NoError)
    return fail(tr("plot arrangement: %1 at offset %2").arg(pe.errorString()).arg(pe.offset));
  const QJsonValue plots = doc.object().value(QStringLiteral("plots"));
  if (!plots.isArray() || plots.toArray().isEmpty())
    return fail(tr("plot arrangement: \"plots\" must be a non-empty array"));
  std::vector<PlotSpec> out;
  for (const QJsonValue& v : plots.toArray()) {
    const QJsonObject o = v.toObject();
    if (!v.isObject() || !o.value(QStringLiteral("signals")).isArray())
      return fail(tr("plot arrangement: plot %1 needs a \"signals\" array").arg(out.size() + 1));
    PlotSpec p;
    p.title = o.value(QStringLiteral("title")).toString();
    for (const QJsonValue& k : o.value(QStringLiteral("signals")).toArray())
      if (findSignal(k.toString().toStdString())) p.signal_keys << k.toString();
    out.push_back(p);
  }
  return out;
}

double PlotPanel::valueOf(const Signal& sig, const Sample& s) const {
  const double v = sig.info->value(s);
  return degrees_ && isAngular(*sig.info) ? v * (180.0 / std::numbers::pi) : v;
}

QColor PlotPanel::neutral() const {
  return dark_ ? kNeutralDark : kNeutralLight;
}

void PlotPanel::rebuild() {
  // Tear down: the views go (deleted later: a drop on one of them may be what rebuilds).
  for (PlotView* v : views_) {
    grid_->removeWidget(v);
    v->hide();
    v->deleteLater();
  }
  views_.clear();
  xaxes_.clear();
  yaxes_.clear();
  signals_.clear();
  staged_valid_ = false;  // its decimators were of the signals that go here
  markers_.clear();
  overlay_series_.clear();
  bound_series_.clear();
  prediction_series_.clear();
  envelope_series_.clear();
  // Two plots per row (one plot fills the panel); stretch keeps the rows equal.
  for (int r = 0; r < grid_->rowCount(); ++r)
    grid_->setRowStretch(r, 0);
  for (int c = 0; c < grid_->columnCount(); ++c)
    grid_->setColumnStretch(c, 0);
  const int n = static_cast<int>(specs_.size());
  const int cols = n > 1 ? 2 : 1;
  for (int i = 0; i < n; ++i) {
    buildChart(i);
    const bool last_alone = i == n - 1 && n % 2 == 1 && cols == 2;
    grid_->addWidget(views_[i], i / cols, i % cols, 1, last_alone ? 2 : 1);
  }
  for (int r = 0; r < (n + cols - 1) / cols; ++r)
    grid_->setRowStretch(r, 1);
  for (int c = 0; c < cols; ++c)
    grid_->setColumnStretch(c, 1);
  // Refill from the stored history and redraw the pinned runs (nothing is re-simulated).
  if (store_)
    for (Signal& sig : signals_)
      for (const Sample& smp : store_->samples())
        sig.dec.append(smp.t, valueOf(sig, smp));
  for (int c = 0; c < chartCount(); ++c) {
    const NiceRange x = niceRange(0, duration_);
    setAxisRange(xaxes_[c], x.lo, x.hi);
  }
  setDark(dark_);
  setOverlays(std::vector<Overlay>(overlays_));  // redraws
  updatePrediction();
  if (diverged_t_ >= 0)
    for (int c = 0; c < chartCount(); ++c) {
      markers_[c]->setName(diverged_name_);
      markers_[c]->setProperty("reason", diverged_reason_);
      showInLegend(chart(c), markers_[c], true);
    }
  redraw();
  if (!std::isnan(cursor_t_)) showCursorAt(cursor_t_, cursor_pinned_);
}

void PlotPanel::buildChart(int i) {
  const PlotSpec& spec = specs_[i];
  auto* chart = new QChart;
  chart->setTitle(titleOf(spec));
  chart->legend()->setAlignment(Qt::AlignBottom);
  // Every pixel to the plot area: no outer layout margins, square corners, a compact legend
  // (at 1280 x 720 each of the four plot areas is then at least 360 x 220 px).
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
  // Six digits: a long run's ticks read 50000 and 100000 s, not 5e+04 and 1e+05 (the ticks
  // are round, so the digits never run long).
  x->setLabelFormat(QStringLiteral("%.6g"));
  auto* y = new QValueAxis;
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
  view->installEventFilter(this);  // a resize may move the legend (fitLegend)
  views_.push_back(view);
  xaxes_.push_back(x);
  yaxes_.push_back(y);
  connect(view, &PlotView::userZoomed, this, [this] { zoomed_ = true; });
  connect(view, &PlotView::resetRequested, this, &PlotPanel::resetZoom);
  connect(view, &PlotView::crosshairMoved, this, &PlotPanel::crosshairMoved);
  connect(view, &PlotView::signalDropped, this, [this, i](const QString& key) {
    // After the drop event has returned: adding the signal rebuilds (and deletes) this view.
    QMetaObject::invokeMethod(
        this, [this, i, key] { setSignalShown(i, key, true); }, Qt::QueuedConnection);
  });
  view->readout = [this, i](double t) { return readoutAt(i, t); };

  // Signals in legend order; colours from their catalog slot, the next free slot where two
  // signals of this plot would share one; a reference takes its signal's colour.
  std::vector<int> used;
  std::vector<std::pair<QString, QColor>> given;  // key -> colour of the measured signals
  auto slotFree = [&used](int s) { return std::find(used.begin(), used.end(), s) == used.end(); };
  for (const QString& key : spec.signal_keys) {
    const SignalInfo* info = findSignal(key.toStdString());
    if (!info) continue;
    QColor colour;
    if (info->reference_of) {
      for (const auto& [k, c] : given)
        if (k == QString::fromUtf8(info->reference_of)) colour = c;
    }
    if (!colour.isValid()) {
      if (info->colour < 0 && slotFree(-1)) {
        colour = neutral();
        used.push_back(-1);
      } else {
        int slot = std::max(0, info->colour);
        for (int k = 0; k < kPaletteSize && !slotFree(slot); ++k)
          slot = (slot + 1) % kPaletteSize;
        used.push_back(slot);
        colour = kPalette[slot];
      }
    }
    given.emplace_back(key, colour);
    addSignal(i, *info, colour);
    // The Monte Carlo band of x, y, z, phi, theta, psi behind its signal.
    static const QString kBandKeys[6] = {QStringLiteral("x"),     QStringLiteral("y"),
                                         QStringLiteral("z"),     QStringLiteral("phi"),
                                         QStringLiteral("theta"), QStringLiteral("psi")};
    for (int k = 0; k < 6 && envelope_; ++k) {
      if (key != kBandKeys[k]) continue;
      const double scale = k >= 3 && degrees_ ? 180.0 / std::numbers::pi : 1.0;
      auto* upper = new QLineSeries;
      auto* lower = new QLineSeries;
      QList<QPointF> up, lo;
      for (std::size_t j = 0; j < envelope_->t.size(); ++j) {
        if (std::isnan(envelope_->lo[k][j])) continue;
        up.append({envelope_->t[j], scale * envelope_->hi[k][j]});
        lo.append({envelope_->t[j], scale * envelope_->lo[k][j]});
      }
      upper->replace(up);
      lower->replace(lo);
      auto* area = new QAreaSeries(upper, lower);
      upper->setParent(area);
      lower->setParent(area);
      QColor c = colour;
      c.setAlpha(55);
      area->setBrush(c);
      area->setPen(Qt::NoPen);
      const bool first = std::none_of(envelope_series_.begin(), envelope_series_.end(),
                                      [i](const auto& e) { return e.first == i; });
      area->setName(tr("p5–p95 of %1 runs").arg(envelope_->runs));
      chart->addSeries(area);
      area->attachAxis(x);
      area->attachAxis(y);
      showInLegend(chart, area, first);
      envelope_series_.emplace_back(i, area);
    }
    // The predicted horizon of x, y, z: thin, in the signal's colour, fading with the step.
    static const QString kCoords[3] = {QStringLiteral("x"), QStringLiteral("y"),
                                       QStringLiteral("z")};
    for (int coord = 0; coord < 3; ++coord) {
      if (key != kCoords[coord]) continue;
      for (int part = 0; part < kPredictionParts; ++part) {
        auto* line = new QLineSeries;
        line->setName(key + QStringLiteral(" predicted"));
        QColor c = colour;
        c.setAlphaF(0.95 - 0.3 * part);
        QPen pen(c, 2.2);  // dotted: what the controller expects, not what flew
        pen.setStyle(Qt::DotLine);
        line->setPen(pen);
        chart->addSeries(line);
        line->attachAxis(x);
        line->attachAxis(y);
        showInLegend(chart, line, false);
        prediction_series_.push_back({i, coord, part, new PlotTrace(chart, line, x, y)});
      }
    }
  }
  y->setTitleText(yTitle(i));

  auto* m = new QLineSeries;
  m->setName(QStringLiteral("diverged"));
  m->setPen(QPen(QColor(200, 0, 0), 2));
  chart->addSeries(m);
  m->attachAxis(x);
  m->attachAxis(y);
  markers_.push_back(m);
  showInLegend(chart, m, false);

  // Bounds of the signals shown here: dashed dark-red lines, one legend entry per label.
  QStringList labelled;
  for (const Bound& b : bounds_) {
    if (!spec.signal_keys.contains(b.key)) continue;
    const SignalInfo* info = findSignal(b.key.toStdString());
    const double k = degrees_ && info && isAngular(*info) ? 180.0 / std::numbers::pi : 1.0;
    bool first = !labelled.contains(b.label);
    labelled << b.label;
    for (double v : {b.lo, b.hi}) {
      if (!std::isfinite(v)) continue;
      auto* line = new QLineSeries;
      line->setName(b.label);
      QPen pen(QColor(0xa0, 0x1e, 0x1e), 1.0);
      pen.setStyle(Qt::DashDotLine);
      line->setPen(pen);
      line->append(0, v * k);
      line->append(std::max(duration_, 1e-3), v * k);
      chart->addSeries(line);
      line->attachAxis(x);
      line->attachAxis(y);
      showInLegend(chart, line, first);
      first = false;
      bound_series_.emplace_back(i, line);
    }
  }
}

void PlotPanel::setBounds(std::vector<Bound> bounds) {
  bounds_ = std::move(bounds);
  rebuild();
}

void PlotPanel::setEnvelope(const MonteCarloEnvelope* e) {
  if (e)
    envelope_ = *e;
  else
    envelope_.reset();
  rebuild();
}

std::vector<QAreaSeries*> PlotPanel::envelopeSeries(int i) const {
  std::vector<QAreaSeries*> out;
  for (const auto& [c, a] : envelope_series_)
    if (c == i) out.push_back(a);
  return out;
}

void PlotPanel::setPrediction(const MpcPrediction* p, double dt) {
  has_prediction_ = p && p->pos_m.cols() > 1;
  if (has_prediction_) {
    prediction_t_ = p->t;
    prediction_dt_ = dt;
    prediction_pos_ = p->pos_m;
  }
  updatePrediction();
}

void PlotPanel::setPredictionShown(bool on) {
  prediction_shown_ = on;
  updatePrediction();
}

void PlotPanel::updatePrediction() {
  const bool on = has_prediction_ && prediction_shown_;
  const int n = on ? static_cast<int>(prediction_pos_.cols()) : 0;
  for (const PredictionSeries& ps : prediction_series_) {
    if (!on) {
      ps.trace->clear();
      continue;
    }
    // Steps [part * (n - 1) / parts, (part + 1) * (n - 1) / parts]: neighbours share a point.
    const int a = ps.part * (n - 1) / kPredictionParts;
    const int b = (ps.part + 1) * (n - 1) / kPredictionParts;
    QList<QPointF> pts;
    for (int j = a; j <= b; ++j)
      pts.append(QPointF(prediction_t_ + j * prediction_dt_, prediction_pos_(ps.coord, j)));
    ps.trace->replace(std::move(pts));
  }
}

std::vector<PlotTrace*> PlotPanel::predictionSeries(int i) const {
  std::vector<PlotTrace*> out;
  for (const PredictionSeries& ps : prediction_series_)
    if (ps.chart == i && ps.trace->count() > 0) out.push_back(ps.trace);
  return out;
}

std::vector<QLineSeries*> PlotPanel::boundSeries(int i) const {
  std::vector<QLineSeries*> out;
  for (const auto& [c, s] : bound_series_)
    if (c == i) out.push_back(s);
  return out;
}

void PlotPanel::addSignal(int c, const SignalInfo& info, const QColor& color) {
  auto* s = new QLineSeries;
  s->setName(QString::fromUtf8(info.label));
  const bool ref = info.reference_of != nullptr;
  QPen pen(color, ref ? 1.0 : 2.0);  // references: thin and dashed, with a legend entry
  if (ref) pen.setStyle(Qt::DashLine);
  s->setPen(pen);
  s->setProperty("neutral", info.colour < 0 && color == neutral());
  chart(c)->addSeries(s);
  s->attachAxis(xaxes_[c]);
  s->attachAxis(yaxes_[c]);
  // The series (empty) is the legend entry; the trace draws the points.
  signals_.push_back({c, new PlotTrace(chart(c), s, xaxes_[c], yaxes_[c]), &info, {}});
}

QString PlotPanel::yTitle(int c) const {
  // "position [m]" when every signal is one quantity, "[m]" when they share only the unit,
  // "[m, rad]" otherwise; angles and their rates in the unit of the View setting.
  QStringList quantities, units;
  for (const Signal& sig : signals_) {
    if (sig.chart != c) continue;
    QString unit = QString::fromUtf8(sig.info->unit);
    if (degrees_ && sig.info->kind == SignalKind::kAngle) unit = QStringLiteral("deg");
    if (degrees_ && sig.info->kind == SignalKind::kAngularRate) unit = QStringLiteral("deg/s");
    if (!units.contains(unit)) units << unit;
    const QString qty = QString::fromUtf8(sig.info->quantity);
    if (!quantities.contains(qty)) quantities << qty;
  }
  if (units.isEmpty()) return QStringLiteral("value");
  const QString u = QStringLiteral("[") + units.join(QStringLiteral(", ")) + QStringLiteral("]");
  return quantities.size() == 1 ? quantities.front() + QLatin1Char(' ') + u : u;
}

QString PlotPanel::readoutAt(int i, double t) const {
  if (!store_ || store_->samples().empty()) return {};
  const Sample& s = store_->samples()[store_->nearest(t)];
  QString text = QStringLiteral("t = %1 s").arg(s.t, 0, 'f', 3);
  for (const Signal& sig : signals_) {
    if (sig.chart != i) continue;
    const double v = valueOf(sig, s);
    if (!std::isnan(v))
      text += QStringLiteral("\n%1 = %2").arg(sig.trace->name()).arg(v, 0, 'g', 5);
  }
  // Every pinned run at the same time, by its name.
  for (const Overlay& ov : overlays_) {
    if (ov.samples->empty()) continue;
    const Sample& o = nearestSample(*ov.samples, t);
    QStringList values;
    for (const Signal& sig : signals_) {
      if (sig.chart != i || sig.info->reference_of) continue;
      const double v = valueOf(sig, o);
      if (!std::isnan(v))
        values << QStringLiteral("%1 %2").arg(sig.trace->name()).arg(v, 0, 'g', 5);
    }
    if (!values.isEmpty())
      text += QStringLiteral("\n%1: %2").arg(ov.name, values.join(QStringLiteral(", ")));
  }
  return text;
}

void PlotPanel::showCursorAt(double t, bool pinned) {
  cursor_t_ = t;
  cursor_pinned_ = pinned && !std::isnan(t);
  for (PlotView* v : views_) {
    v->setCursorPinned(cursor_pinned_);
    if (!std::isnan(t)) v->showCrosshairAt(t);
  }
}

QString PlotPanel::chartTitle(int i) const {
  return chart(i)->title();
}

std::vector<PlotTrace*> PlotPanel::series(int i) const {
  std::vector<PlotTrace*> out;
  for (const Signal& s : signals_)
    if (s.chart == i) out.push_back(s.trace);
  return out;
}

int PlotPanel::pointBudget(int i) const {
  return std::max(64, static_cast<int>(chart(i)->plotArea().width()));
}

void PlotPanel::clear(const Scenario& sc) {
  duration_ = sc.duration_s;
  diverged_t_ = -1;
  has_prediction_ = false;
  updatePrediction();
  zoomed_ = false;
  for (Signal& s : signals_) {
    s.dec.clear();
    s.trace->clear();
  }
  for (int i = 0; i < chartCount(); ++i) {
    markers_[i]->clear();
    showInLegend(chart(i), markers_[i], false);
    chart(i)->zoomReset();
    const NiceRange x = niceRange(0, duration_);
    setAxisRange(xaxes_[i], x.lo, x.hi);
  }
}

void PlotPanel::setOverlays(const std::vector<Overlay>& overlays) {
  overlays_ = overlays;
  for (OverlaySeries& o : overlay_series_) {
    delete o.trace;
    chart(o.chart)->removeSeries(o.legend);
    delete o.legend;
  }
  overlay_series_.clear();
  const QFontMetrics fm(chart(0)->legend()->font());
  for (int c = 0; c < chartCount(); ++c) {
    // Of the errors only the norm where the plot has it (components of several runs are noise).
    bool has_norm = false;
    for (const Signal& sig : signals_)
      if (sig.chart == c && std::string_view(sig.info->key) == "e_norm") has_norm = true;
    std::vector<const Signal*> drawn;
    for (const Signal& sig : signals_) {
      if (sig.chart != c || sig.info->reference_of) continue;
      const std::string_view key = sig.info->key;
      if (has_norm && (key == "e_x" || key == "e_y" || key == "e_z")) continue;
      drawn.push_back(&sig);
    }
    // A legend entry per signal of every run where they fit (legendPlace), else one entry per
    // run. The crosshair always reads every value of every run.
    QStringList labels;
    for (const Signal& sig : signals_)
      if (sig.chart == c && !sig.info->reference_of) labels << sig.trace->name();
    for (const Overlay& ov : overlays)
      for (const Signal* sig : drawn)
        labels << ov.name + QLatin1Char(' ') + sig->trace->name();
    const LegendPlace place = legendPlace(fm, labels, views_[c]->size());
    const bool per_signal = place != LegendPlace::kNone;
    chart(c)->legend()->setAlignment(place == LegendPlace::kColumn ? Qt::AlignRight
                                                                   : Qt::AlignBottom);
    for (const Overlay& ov : overlays) {
      int k = 0;
      for (const Signal* sig : drawn) {
        MinMaxDecimator dec;
        for (const Sample& smp : *ov.samples)
          dec.append(smp.t, valueOf(*sig, smp));
        if (dec.empty()) continue;
        auto* s = new QLineSeries;
        // One colour family per pinned run (a shade per signal), solid, so that it is never
        // taken for a reference.
        s->setName(k == 0 && !per_signal ? ov.name
                                         : ov.name + QLatin1Char(' ') + sig->trace->name());
        const int shade[4] = {100, 145, 70, 120};
        QPen pen(k % 2 ? ov.color.lighter(shade[k % 4]) : ov.color.darker(shade[k % 4]), 1.3);
        s->setPen(pen);
        QList<QPointF> pts;
        for (const auto& p : dec.points(static_cast<std::size_t>(pointBudget(c))))
          pts.append(QPointF(p.t, p.v));
        chart(c)->addSeries(s);
        s->attachAxis(xaxes_[c]);
        s->attachAxis(yaxes_[c]);
        showInLegend(chart(c), s, per_signal || k == 0);
        auto* trace = new PlotTrace(chart(c), s, xaxes_[c], yaxes_[c]);
        trace->replace(std::move(pts));
        trace->setZValue(trace->zValue() - 0.5);  // behind the live run's traces
        overlay_series_.push_back({c, s, trace, dec.min(), dec.max()});
        ++k;
      }
    }
  }
  redraw();
}

void PlotPanel::append(std::span<const Sample> batch) {
  for (Signal& s : signals_)
    for (const Sample& smp : batch)
      s.dec.append(smp.t, valueOf(s, smp));
}

void PlotPanel::stageBegin() {
  // Emptied, not replaced: their buckets keep their memory from run to run (adoptStaged()
  // swaps them with the shown ones), as the shown decimators do in clear().
  staged_.resize(signals_.size());
  for (MinMaxDecimator& d : staged_)
    d.clear();
  staged_valid_ = true;
}

void PlotPanel::stageAppend(std::span<const Sample> rows) {
  if (!staged_valid_) return;
  for (std::size_t i = 0; i < signals_.size(); ++i)
    for (const Sample& smp : rows)
      staged_[i].append(smp.t, valueOf(signals_[i], smp));
}

bool PlotPanel::adoptStaged() {
  const bool ok = staged_valid_ && staged_.size() == signals_.size();
  if (ok)
    for (std::size_t i = 0; i < signals_.size(); ++i)
      std::swap(signals_[i].dec, staged_[i]);
  staged_valid_ = false;
  return ok;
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
      // A trace whose points did not change (a reference under a what-if of a weight) keeps
      // them and is not repainted.
      s.trace->replace(std::move(pts));
      // References share their signal's colour, thin and dashed, with a legend entry ("x ref")
      // while no run is pinned (then the legend names the pinned runs instead).
      const bool is_ref = s.info->reference_of != nullptr;
      const bool in_legend = !s.dec.empty() && (!is_ref || overlay_series_.empty());
      showInLegend(chart(c), s.trace->legendSeries(), in_legend);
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
    for (const auto& [ec, area] : envelope_series_) {
      if (ec != c) continue;
      for (const QPointF& p : area->upperSeries()->points()) {
        hi = any ? std::max(hi, p.y()) : p.y();
        lo = any ? std::min(lo, p.y()) : p.y();
        any = true;
      }
      for (const QPointF& p : area->lowerSeries()->points())
        lo = std::min(lo, p.y());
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
    fitLegend(c);  // its entries may have changed
  }
  // Bounds span the time axis as it is now.
  for (const auto& [c, line] : bound_series_) {
    const double v = line->at(0).y();
    if (line->at(1).x() != xaxes_[c]->max() || line->at(0).x() != xaxes_[c]->min())
      line->replace(QList<QPointF>{{xaxes_[c]->min(), v}, {xaxes_[c]->max(), v}});
  }
}

void PlotPanel::fitLegend(int c) {
  if (!overlay_series_.empty()) return;
  QLegend* legend = chart(c)->legend();
  QStringList labels;
  for (QLegendMarker* m : legend->markers()) {
    // The state wanted (showInLegend), not isVisible(), which reads false until a layout.
    const QVariant shown = m->property("quadtrackShown");
    if (shown.isValid() ? shown.toBool() : m->series()->isVisible()) labels << m->label();
  }
  const LegendPlace place = legendPlace(QFontMetrics(legend->font()), labels, views_[c]->size());
  const Qt::Alignment want = place == LegendPlace::kColumn ? Qt::AlignRight : Qt::AlignBottom;
  if (legend->alignment() != want) legend->setAlignment(want);
}

bool PlotPanel::eventFilter(QObject* watched, QEvent* event) {
  if (event->type() == QEvent::Resize)
    for (int c = 0; c < chartCount(); ++c)
      if (views_[c] == watched) fitLegend(c);
  return QWidget::eventFilter(watched, event);
}

void PlotPanel::markDivergence(double t, const QString& reason) {
  diverged_t_ = t;
  duration_ = std::max(t, 1e-3);  // the time axis fits the run that ended early
  diverged_name_ = QStringLiteral("diverged at t = %1 s").arg(t, 0, 'f', 2);
  diverged_reason_ = reason;
  for (int c = 0; c < chartCount(); ++c) {
    markers_[c]->setName(diverged_name_);
    markers_[c]->setProperty("reason", reason);
    showInLegend(chart(c), markers_[c], true);
  }
  redraw();
}

void PlotPanel::setAnglesInDegrees(bool on) {
  if (on == degrees_) return;
  degrees_ = on;
  rebuild();  // re-reads the stored history and the pinned runs in the new unit
  emit anglesInDegreesChanged(on);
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
  // The near-black norms turn light (and back).
  for (Signal& sig : signals_) {
    if (!sig.trace->legendSeries()->property("neutral").toBool()) continue;
    QPen pen = sig.trace->pen();
    pen.setColor(neutral());
    sig.trace->setPen(pen);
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
  const int cols = chartCount() > 1 ? 2 : 1, rows = (chartCount() + cols - 1) / cols;
  const QSize size = i < 0 ? QSize(cols * one.width(), rows * one.height()) : one;
  auto paint = [&](QPainter& p, const QRectF& area) {
    p.fillRect(area, Qt::white);
    if (i >= 0) {
      render(p, i, area);
      return;
    }
    const int n = chartCount();
    const double w = area.width() / cols, h = area.height() / rows;
    for (int c = 0; c < n; ++c) {
      const bool last_alone = c == n - 1 && n % 2 == 1 && cols == 2;
      render(p, c,
             QRectF(area.left() + (c % cols) * w, area.top() + (c / cols) * h,
                    last_alone ? 2 * w : w, h));
    }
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
