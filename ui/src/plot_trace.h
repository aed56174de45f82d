#pragma once
// PlotTrace: one time signal of a plot, drawn straight into its chart's scene.
//
// Why not a QLineSeries: Qt Charts lays a replaced series out again each time (a QPainterPath
// of every point and, for its hover shape, a stroked outline of that path), and paints it one
// segment at a time. The four plots' 20 series of the 40 s circle took 6.9 ms of a 15 ms
// repaint on the 2-core host (the event loop's p99 goal is 16 ms; bench/ui_bench.cpp prints
// both); as traces, 0.6 ms of 8.6 ms, and ~5 ms with straight runs merged on screen. A trace
// keeps its points in value coordinates, maps them at paint time (a multiply-add per point) and
// draws them in one call. Antialiased (exports) it draws what the series drew, pixel for pixel;
// on screen no point moves by more than 0.2 px (tests/test_ui.cpp, PlotTraces).
//
// What stays with Qt Charts: the chart, its axes, grid, zoom and legend. Each trace keeps an
// empty QLineSeries of the same pen and name attached to the chart's axes: its legend entry.
// The trace reads its name and pen from there, so the legend and the line never disagree.
#include <QGraphicsItem>
#include <QLineSeries>
#include <QList>
#include <QPen>
#include <QPointF>
#include <QValueAxis>
#include <memory>

namespace quadtrack::ui {

class PlotTrace : public QGraphicsItem {
 public:
  /// A trace in `chart` over its axes x and y, with `legend` (an empty series already added to
  /// the chart and attached to both axes) for its name, pen and legend entry. The chart owns
  /// the trace (a child item) and its legend series.
  PlotTrace(QChart* chart, QLineSeries* legend, QValueAxis* x, QValueAxis* y);

  /// New points (value coordinates, time order). Returns false, and repaints nothing, when
  /// they are the points already shown (bit for bit). Non-finite values break the line.
  bool replace(QList<QPointF> points);
  void clear() { replace({}); }
  const QList<QPointF>& points() const { return points_; }
  qsizetype count() const { return points_.size(); }
  QPointF at(qsizetype i) const { return points_.at(i); }

  QString name() const { return legend_->name(); }
  QPen pen() const { return legend_->pen(); }
  /// The line's pen and its legend entry's.
  void setPen(const QPen& pen);
  QLineSeries* legendSeries() const { return legend_; }

  /// The plot area moved or was resized (QChart::plotAreaChanged).
  void plotAreaChanged();

  QRectF boundingRect() const override { return area_; }
  void paint(QPainter* painter, const QStyleOptionGraphicsItem* option,
             QWidget* widget = nullptr) override;

 private:
  QChart* chart_;
  /// Context of the connections to the chart and its axes: they end with the trace.
  std::unique_ptr<QObject> guard_ = std::make_unique<QObject>();
  QLineSeries* legend_;
  QValueAxis *x_, *y_;
  QList<QPointF> points_;
  QRectF area_;  ///< the chart's plot area, in the chart's coordinates
  double lo_x_ = 0, hi_x_ = 0, lo_y_ = 0, hi_y_ = 0;  ///< the finite points' bounds
  bool any_finite_ = false;
};

}  // namespace quadtrack::ui
