#include "plot_trace.h"

#include <QChart>
#include <QPaintEngine>
#include <QPainter>
#include <QVarLengthArray>
#include <cmath>
#include <cstring>

namespace quadtrack::ui {

namespace {
/// Clips the segment a-b to `r` (Liang-Barsky). False when no part of it is inside.
bool clipSegment(QPointF& a, QPointF& b, const QRectF& r) {
  const double dx = b.x() - a.x(), dy = b.y() - a.y();
  double t0 = 0, t1 = 1;
  const auto edge = [&](double p, double q) {
    // p t <= q along the segment's parameter t.
    if (p == 0) return q >= 0;
    const double t = q / p;
    if (p < 0) {
      if (t > t1) return false;
      if (t > t0) t0 = t;
    } else {
      if (t < t0) return false;
      if (t < t1) t1 = t;
    }
    return true;
  };
  if (!edge(-dx, a.x() - r.left()) || !edge(dx, r.right() - a.x()) || !edge(-dy, a.y() - r.top()) ||
      !edge(dy, r.bottom() - a.y()))
    return false;
  const QPointF a0 = a;
  if (t1 < 1) b = QPointF(a0.x() + t1 * dx, a0.y() + t1 * dy);
  if (t0 > 0) a = QPointF(a0.x() + t0 * dx, a0.y() + t0 * dy);
  return true;
}

/// Merges runs of connected segments into one while every point they pass stays within `tol`
/// pixels of the line through the run's first segment and moves forward along it (a min/max
/// zig-zag or a turn ends the run), so that each point is within 2 tol of the merged segment.
/// Matplotlib simplifies its paths the same way (at 1/9 px by default).
void mergeStraightRuns(QVarLengthArray<QLineF, 1024>& segments, double tol) {
  qsizetype out = 0;
  const qsizetype n = segments.size();
  for (qsizetype i = 0; i < n;) {
    const QPointF a = segments[i].p1();
    QPointF b = segments[i].p2();
    const double dx = b.x() - a.x(), dy = b.y() - a.y();
    const double len2 = dx * dx + dy * dy;
    double along_b = len2;  // |d| times b's projection on d
    qsizetype j = i + 1;
    while (len2 > 0 && j < n && segments[j].p1() == b) {
      const QPointF c = segments[j].p2();
      const double cx = c.x() - a.x(), cy = c.y() - a.y();
      const double cross = dx * cy - dy * cx;  // |d| times c's distance from the line
      const double along = dx * cx + dy * cy;
      if (cross * cross > tol * tol * len2 || along < along_b) break;
      b = c;
      along_b = along;
      ++j;
    }
    segments[out++] = QLineF(a, b);
    i = j;
  }
  segments.resize(out);
}
}  // namespace

PlotTrace::PlotTrace(QChart* chart, QLineSeries* legend, QValueAxis* x, QValueAxis* y)
    : QGraphicsItem(chart), chart_(chart), legend_(legend), x_(x), y_(y) {
  // Where Qt Charts puts its series: above the grid and the axes, below the legend
  // (ChartPresenter's SeriesZValue); among series, in the order they were added.
  setZValue(4);
  setFlag(QGraphicsItem::ItemHasNoContents, false);
  area_ = chart->plotArea();
  QObject::connect(x, &QValueAxis::rangeChanged, guard_.get(), [this] { update(); });
  QObject::connect(y, &QValueAxis::rangeChanged, guard_.get(), [this] { update(); });
  QObject::connect(chart, &QChart::plotAreaChanged, guard_.get(), [this] { plotAreaChanged(); });
  QObject::connect(legend, &QLineSeries::visibleChanged, guard_.get(),
                   [this] { setVisible(legend_->isVisible()); });
}

bool PlotTrace::replace(QList<QPointF> points) {
  // Compared bit for bit: QPointF's == is fuzzy (it would keep a point moved by 1e-13) and
  // never equal for NaN.
  if (points.size() == points_.size() &&
      (points.isEmpty() ||
       std::memcmp(points.constData(), points_.constData(), points.size() * sizeof(QPointF)) == 0))
    return false;
  points_ = std::move(points);
  any_finite_ = false;
  for (const QPointF& p : points_) {
    if (!std::isfinite(p.x()) || !std::isfinite(p.y())) continue;
    if (!any_finite_) {
      lo_x_ = hi_x_ = p.x();
      lo_y_ = hi_y_ = p.y();
      any_finite_ = true;
      continue;
    }
    lo_x_ = std::min(lo_x_, p.x());
    hi_x_ = std::max(hi_x_, p.x());
    lo_y_ = std::min(lo_y_, p.y());
    hi_y_ = std::max(hi_y_, p.y());
  }
  update();
  return true;
}

void PlotTrace::setPen(const QPen& pen) {
  legend_->setPen(pen);
  update();
}

void PlotTrace::plotAreaChanged() {
  prepareGeometryChange();
  area_ = chart_->plotArea();
  update();
}

void PlotTrace::paint(QPainter* painter, const QStyleOptionGraphicsItem* /*option*/,
                      QWidget* /*widget*/) {
  if (points_.size() < 2 || !any_finite_ || area_.isEmpty()) return;
  const double x0 = x_->min(), x1 = x_->max(), y0 = y_->min(), y1 = y_->max();
  if (!(x1 > x0) || !(y1 > y0)) return;
  // Value -> chart coordinates, as Qt Charts maps its series (XYDomain): linear in both axes,
  // y upwards.
  const double sx = area_.width() / (x1 - x0), sy = area_.height() / (y1 - y0);
  const double left = area_.left(), bottom = area_.bottom();
  const auto map = [&](const QPointF& v) {
    return QPointF(left + (v.x() - x0) * sx, bottom - (v.y() - y0) * sy);
  };
  const QPen pen = legend_->pen();
  // The clip rectangle trims the line at the area's edge, as Qt Charts does, when some point
  // lies outside the axes' ranges. Zoomed in so far that points map beyond 1e5 px, segments are
  // first cut to the area grown by the pen, so that the coordinates stay bounded (a dash pattern
  // may then restart at the cuts; otherwise it runs on as in Qt Charts).
  const double margin = 2 * std::max(1.0, pen.widthF());
  const QRectF bounds = area_.adjusted(-margin, -margin, margin, margin);
  // No clip rectangle (it costs) while every point, pen included, lies inside the area.
  const double half = 0.5 * pen.widthF() + 1;
  const QPointF lo = map(QPointF(lo_x_, lo_y_)), hi = map(QPointF(hi_x_, hi_y_));
  const bool inside = lo.x() >= area_.left() + half && hi.x() <= area_.right() - half &&
                      hi.y() >= area_.top() + half && lo.y() <= area_.bottom() - half;
  constexpr double kFar = 1e5;
  const bool far = lo.x() < area_.left() - kFar || hi.x() > area_.right() + kFar ||
                   hi.y() < area_.top() - kFar || lo.y() > area_.bottom() + kFar;
  QVarLengthArray<QLineF, 1024> segments;
  bool have_prev = false;
  QPointF prev;
  for (const QPointF& v : points_) {
    if (!std::isfinite(v.x()) || !std::isfinite(v.y())) {
      have_prev = false;
      continue;
    }
    const QPointF p = map(v);
    if (have_prev) {
      QPointF a = prev, b = p;
      if (!far || clipSegment(a, b, bounds)) segments.append(QLineF(a, b));
    }
    prev = p;
    have_prev = true;
  }
  if (segments.isEmpty()) return;
  painter->save();
  if (!inside) {
    // As Qt Charts clips its series: the area grown by the fractions of a pixel that make it
    // include lines along its edges (the axis lines), never a whole pixel beyond.
    const double fx = area_.left() - std::floor(area_.left());
    const double fy = area_.top() - std::floor(area_.top());
    const double fw = (area_.width() + 0.5) - std::floor(area_.width() + 0.5);
    const double fh = (area_.height() + 0.5) - std::floor(area_.height() + 0.5);
    painter->setClipRect(area_.adjusted(-fx, -fy, std::max(fx, fw), std::max(fy, fh)),
                         Qt::IntersectClip);
  }
  painter->setPen(pen);
  painter->setBrush(Qt::NoBrush);
  const QPaintEngine* engine = painter->paintEngine();
  if (pen.style() == Qt::SolidLine && engine && engine->type() == QPaintEngine::Raster) {
    // On screen: every segment stroked on its own, in one call (what Qt Charts draws, one call
    // per segment; a joined polyline of a 2 px pen costs twice as much to rasterise). Without
    // antialiasing (the live window; exports antialias and keep every segment) straight runs
    // are merged first: no point moves by more than 0.2 px, and the 40 s circle's four plots
    // need 7.7x fewer segments (1 298 for 10 000; stroking was most of a repaint).
    if (!painter->testRenderHint(QPainter::Antialiasing)) mergeStraightRuns(segments, 0.1);
    painter->drawLines(segments.constData(), static_cast<int>(segments.size()));
  } else {
    // Dashed lines (the pattern runs on along the line) and vector exports (one polyline per
    // unbroken run instead of a line element per segment): polylines.
    QVarLengthArray<QPointF, 1024> run;
    const auto flush = [&] {
      if (run.size() > 1) painter->drawPolyline(run.constData(), static_cast<int>(run.size()));
      run.clear();
    };
    for (const QLineF& s : segments) {
      if (run.isEmpty() || run.back() != s.p1()) {
        flush();
        run.append(s.p1());
      }
      run.append(s.p2());
    }
    flush();
  }
  painter->restore();
}

}  // namespace quadtrack::ui
