#pragma once
// Time plots (Qt Charts): position, attitude, rotor speeds and position error, each with its
// references, legends and axis titles with units. Series are fed through min/max decimators
// and updated with replace() at most once per repaint, never with more points than the plot
// area has pixel columns. Mouse: rubber-band zoom, wheel zoom, middle-drag pan, double-click to
// reset; a crosshair reads out time and values.

#include <QChartView>
#include <QGraphicsLineItem>
#include <QGraphicsSimpleTextItem>
#include <QLineSeries>
#include <QValueAxis>
#include <QWidget>
#include <cmath>
#include <functional>
#include <vector>

#include "quadtrack/run_history.h"

namespace quadtrack::ui {

/// Ticks on the 1-2-5 values (anchored at 0) of whatever range the axis shows, after a zoom or
/// a pan too (a fixed tick count would put them at 0.181, 1.662, ...); `integer_steps` for
/// counts such as iterations (never a 2.5 labelled "2").
void keepTicksRound(QValueAxis* axis, bool integer_steps = false);
/// Sets a range and its tick step without ever passing through a layout of millions of ticks
/// (use it instead of QValueAxis::setRange on axes with round ticks).
void setAxisRange(QValueAxis* axis, double lo, double hi);

class PlotView : public QChartView {
  Q_OBJECT
 public:
  explicit PlotView(QChart* chart, QWidget* parent = nullptr);
  /// Text for the crosshair at time t (empty: hide).
  std::function<QString(double)> readout;
  /// Puts the crosshair back on its time after a zoom, a pan, a reset or a resize (the line
  /// follows the time it reads, never a stale pixel).
  void placeCrosshair();
  /// The time the crosshair reads (NaN when hidden).
  double crosshairTime() const { return cross_t_; }
  /// Shows the crosshair at time t, as a mouse hover does (also used by tests).
  void showCrosshairAt(double t);

 signals:
  /// The user zoomed or panned (auto-range is then suspended).
  void userZoomed();
  /// The user moved the crosshair to time t (hovering the plot).
  void crosshairMoved(double t);
  void resetRequested();

 protected:
  void wheelEvent(QWheelEvent* e) override;
  void mousePressEvent(QMouseEvent* e) override;
  void mouseMoveEvent(QMouseEvent* e) override;
  void mouseReleaseEvent(QMouseEvent* e) override;
  void mouseDoubleClickEvent(QMouseEvent* e) override;
  void leaveEvent(QEvent* e) override;

 private:
  QGraphicsLineItem* cross_;
  QGraphicsSimpleTextItem* label_;
  bool panning_ = false;
  QPointF last_;
  double cross_t_ = std::nan("");
  bool pinned_cursor_ = false;  // a replay cursor: stays when the mouse leaves
 public:
  /// Colours of the crosshair and its readout (dark or light theme).
  void setCursorColors(const QColor& line, const QColor& text);
  /// Keeps the crosshair after the mouse leaves (the replay cursor), or not.
  void setCursorPinned(bool on) { pinned_cursor_ = on; }
};

class PlotPanel : public QWidget {
  Q_OBJECT
 public:
  explicit PlotPanel(QWidget* parent = nullptr);

  /// Starts a new run: clears the series, sets the time axis to [0, duration].
  void clear(const Scenario& scenario);
  /// Feeds new samples to the decimators (cheap; no chart work).
  void append(const std::vector<Sample>& batch);
  /// Pushes decimated copies into the series and updates the ranges.
  void redraw();
  /// Vertical marker and legend entry at the divergence time.
  void markDivergence(double t, const QString& reason);
  /// Freeze the axes (no auto-range).
  void setFrozen(bool frozen);
  bool isFrozen() const { return frozen_; }
  void resetZoom();

  /// Pinned runs drawn behind the live run: position, attitude, rotor speeds and |e| of each,
  /// in the run's colour (x solid, y dashed, z dotted), one legend entry per run and chart.
  struct Overlay {
    QString name;
    QColor color;
    const std::vector<Sample>* samples;
  };
  void setOverlays(const std::vector<Overlay>& overlays);
  int overlaySeriesCount() const { return static_cast<int>(overlay_series_.size()); }

  /// Angles in degrees or radians (View -> Angles in degrees): the attitude plot, its axis title
  /// and its readouts; the stored history is re-read, nothing is re-simulated.
  void setAnglesInDegrees(bool on);
  bool anglesInDegrees() const { return degrees_; }

  /// Dark or light chart colours (backgrounds, text, grid, the crosshair; the series keep theirs
  /// except the near-black norm, which turns light).
  void setDark(bool dark);
  bool dark() const { return dark_; }

  /// The crosshair reads values from here.
  void setStore(const SampleStore* store) { store_ = store; }

  int chartCount() const { return static_cast<int>(views_.size()); }
  PlotView* view(int i) const { return views_[i]; }
  QChart* chart(int i) const { return views_[i]->chart(); }
  QString chartTitle(int i) const;
  /// Series of chart i in legend order (signals first, then references, then the marker).
  std::vector<QLineSeries*> series(int i) const;
  /// Largest number of points a series of chart i may receive (its plot-area width).
  int pointBudget(int i) const;

  /// Renders chart i (or all, i < 0, as a 2 x 2 sheet) to PNG, SVG or PDF by the file suffix,
  /// written atomically. Returns an empty string on success, else the reason.
  QString exportTo(int i, const QString& path) const;

 private:
  struct Signal {
    int chart;
    QLineSeries* series;
    std::function<double(const Sample&)> value;
    MinMaxDecimator dec;
  };
  void addSignal(int chart, const QString& name, QColor color, bool dashed,
                 std::function<double(const Sample&)> value);
  void render(QPainter& p, int i, const QRectF& target) const;

  std::vector<PlotView*> views_;
  std::vector<QValueAxis*> xaxes_, yaxes_;
  std::vector<Signal> signals_;
  std::vector<QLineSeries*> markers_;
  struct OverlaySeries {
    int chart;
    QLineSeries* series;
    double lo, hi;
  };
  std::vector<OverlaySeries> overlay_series_;
  std::vector<Overlay> overlays_;  // what the crosshair reads of the pinned runs
  const SampleStore* store_ = nullptr;
  double duration_ = 1;
  double diverged_t_ = -1;
  bool frozen_ = false;
  bool zoomed_ = false;
  bool dark_ = false;
  bool degrees_ = false;
};

}  // namespace quadtrack::ui
