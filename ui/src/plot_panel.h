#pragma once
// Time plots (Qt Charts), arranged by the user: any signal of the catalog (quadtrack/signals.h)
// in any plot, plots added, removed and moved; the four thesis plots (position, attitude, rotor
// speeds, position error) are the default. Each plot has its references, legends and axis
// titles with units. A signal is a PlotTrace (plot_trace.h: drawn in the chart's scene, its
// legend entry an empty series) fed through a min/max decimator and updated at most once per
// repaint, never with more points than the plot area has pixel columns. Mouse:
// rubber-band zoom, wheel zoom, middle-drag pan, double-click to reset; a crosshair reads out
// time and values; signals dragged from the signal browser drop into a plot.

#include <QAreaSeries>
#include <QChartView>
#include <QGraphicsLineItem>
#include <QGraphicsSimpleTextItem>
#include <QGridLayout>
#include <QLineSeries>
#include <QValueAxis>
#include <QWidget>
#include <cmath>
#include <functional>
#include <optional>
#include <span>
#include <vector>

#include "plot_trace.h"
#include "quadtrack/montecarlo.h"
#include "quadtrack/run_history.h"
#include "quadtrack/signals.h"

namespace quadtrack::ui {

/// Ticks on the 1-2-5 values (anchored at 0) of whatever range the axis shows, after a zoom or
/// a pan too (a fixed tick count would put them at 0.181, 1.662, ...); `integer_steps` for
/// counts such as iterations (never a 2.5 labelled "2").
void keepTicksRound(QValueAxis* axis, bool integer_steps = false);
/// Sets a range and its tick step without ever passing through a layout of millions of ticks
/// (use it instead of QValueAxis::setRange on axes with round ticks).
void setAxisRange(QValueAxis* axis, double lo, double hi);
/// Puts `axis` at the bottom of `chart` in place of the horizontal axis shown (a linear and a
/// log one swapped), attached to `series` (cleared first where the axis changes: a log axis
/// takes no point <= 0); the axis taken out goes back to `keeper`, which owns both.
void showHorizontalAxis(QChart* chart, QAbstractAxis* axis,
                        std::initializer_list<QXYSeries*> series, QObject* keeper);

/// The MIME type of a signal dragged from the signal browser: its catalog key, UTF-8.
inline constexpr const char* kSignalMime = "application/x-quadtrack-signal";

/// One plot of the arrangement: a title (empty: derived from its signals) and the catalog keys
/// of its signals, in legend order.
struct PlotSpec {
  QString title;
  QStringList signal_keys;
  bool operator==(const PlotSpec&) const = default;
};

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
  /// A signal of the catalog was dropped on this plot.
  void signalDropped(const QString& key);

 protected:
  void dragEnterEvent(QDragEnterEvent* e) override;
  void dragMoveEvent(QDragMoveEvent* e) override;
  void dropEvent(QDropEvent* e) override;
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

  /// The thesis's four plots: position with references, attitude with references, rotor
  /// speeds, position error with its norm.
  static std::vector<PlotSpec> thesisPlots();
  /// Replaces the arrangement (unknown keys are dropped; at least one plot is kept). The
  /// plots are rebuilt from the stored history and the pinned runs: nothing is re-simulated.
  void setPlots(std::vector<PlotSpec> plots);
  const std::vector<PlotSpec>& plots() const { return specs_; }
  void addPlot(const PlotSpec& spec);
  void removePlot(int i);
  /// Moves plot `from` to position `to` (plots are laid out two per row, in order).
  void movePlot(int from, int to);
  /// Shows or hides one signal in plot i (appended at the end of its legend).
  void setSignalShown(int i, const QString& key, bool on);
  /// The arrangement as JSON ({"plots": [{"title": ..., "signals": [...]}, ...]}), for the
  /// window state, and back. plotsFromJson returns no plots and sets `error` (naming what is
  /// wrong) for a text that is not such an arrangement; unknown signal keys are dropped.
  QString plotsToJson() const;
  static std::vector<PlotSpec> plotsFromJson(const QString& json, QString* error = nullptr);
  /// The title plot i shows (its own, or one derived from its signals' groups).
  static QString titleOf(const PlotSpec& spec);

  /// Starts a new run: clears the series, sets the time axis to [0, duration].
  void clear(const Scenario& scenario);
  /// Feeds new samples to the decimators (cheap; no chart work).
  void append(std::span<const Sample> batch);
  /// Pushes decimated copies into the series and updates the ranges.
  void redraw();

  /// Staging: the rows of a run that is not shown yet (a what-if run being flown) are fed to
  /// a second set of decimators, so that showing the run later costs only its last rows.
  /// stageBegin() empties them; stageAppend() feeds them (nothing is drawn).
  void stageBegin();
  void stageAppend(std::span<const Sample> rows);
  /// After clear(): the staged decimators become the shown ones, as if every staged row had
  /// been append()ed. False (and nothing adopted) when the arrangement or the angle unit
  /// changed since stageBegin(): the caller then append()s the rows itself.
  bool adoptStaged();
  /// Vertical marker and legend entry at the divergence time.
  void markDivergence(double t, const QString& reason);
  /// Freeze the axes (no auto-range).
  void setFrozen(bool frozen);
  bool isFrozen() const { return frozen_; }
  void resetZoom();

  /// Pinned runs drawn behind the live run: every measured signal of each plot (of the errors
  /// only the norm, where the plot has it), solid, in the run's colour family (a shade per
  /// signal). The legend moves to the right and names every signal of every run ("Qx100 y")
  /// while they fit its height, else each run once; the crosshair reads every run.
  struct Overlay {
    QString name;
    QColor color;
    const std::vector<Sample>* samples;
  };
  void setOverlays(const std::vector<Overlay>& overlays);
  int overlaySeriesCount() const { return static_cast<int>(overlay_series_.size()); }

  /// Bounds a constrained controller keeps (docs/model.md §13.6), drawn as dashed horizontal
  /// lines on every plot that shows the signal `key` (lo or hi may be infinite: one line).
  struct Bound {
    QString key;
    double lo, hi;
    QString label;
  };
  void setBounds(std::vector<Bound> bounds);
  const std::vector<Bound>& bounds() const { return bounds_; }
  /// The bound lines of chart i (for tests).
  std::vector<QLineSeries*> boundSeries(int i) const;

  /// The E-SSPC's predicted horizon (docs/model.md §15.3), drawn from its sample time over the
  /// next hp steps of dt in every plot that shows x, y or z: a line in the signal's colour that
  /// fades in three steps (nullptr: none). Not in the legend; kept across rebuilds.
  void setPrediction(const MpcPrediction* p, double dt);
  void setPredictionShown(bool on);
  bool predictionShown() const { return prediction_shown_; }
  /// The prediction segments of chart i (for tests; empty when hidden or none).
  std::vector<PlotTrace*> predictionSeries(int i) const;

  /// A Monte Carlo study's p5-p95 band of x, y, z and the Euler angles, drawn behind every plot
  /// that shows one of them, in the signal's colour (nullptr: none). Kept across rebuilds.
  void setEnvelope(const MonteCarloEnvelope* e);
  bool hasEnvelope() const { return envelope_.has_value(); }
  /// The band areas of chart i (for tests).
  std::vector<QAreaSeries*> envelopeSeries(int i) const;

  /// Angles in degrees or radians (View -> Angles in degrees): the attitude plot, its axis title
  /// and its readouts; the stored history is re-read, nothing is re-simulated.
  void setAnglesInDegrees(bool on);
  bool anglesInDegrees() const { return degrees_; }

  /// Dark or light chart colours (backgrounds, text, grid, the crosshair; the series keep theirs
  /// except the near-black norm, which turns light).
  void setDark(bool dark);
  bool dark() const { return dark_; }

  /// The crosshair reads values from here; a rebuilt arrangement is refilled from it.
  void setStore(const SampleStore* store) { store_ = store; }
  /// Shows the cursor at time t in every plot; `pinned` keeps it when the mouse leaves (the
  /// replay cursor). NaN hides it and unpins.
  void showCursorAt(double t, bool pinned);

  int chartCount() const { return static_cast<int>(views_.size()); }
  PlotView* view(int i) const { return views_[i]; }
  QChart* chart(int i) const { return views_[i]->chart(); }
  QString chartTitle(int i) const;
  /// The signals' traces of chart i in legend order (as arranged: references where listed).
  std::vector<PlotTrace*> series(int i) const;
  /// Largest number of points a series of chart i may receive (its plot-area width).
  int pointBudget(int i) const;

  /// Renders chart i (or all, i < 0, as a sheet two plots wide) to PNG, SVG or PDF by the file
  /// suffix, written atomically. Returns an empty string on success, else the reason.
  QString exportTo(int i, const QString& path) const;

 signals:
  /// The user moved the crosshair of any plot to time t.
  void crosshairMoved(double t);
  /// The arrangement changed (a plot or a signal added, removed or moved).
  void plotsChanged();
  /// Angles (and their rates) are now shown in degrees (true) or radians.
  void anglesInDegreesChanged(bool degrees);

 private:
  struct Signal {
    int chart;
    PlotTrace* trace;  // owned by its chart, as is its legend series
    const SignalInfo* info;
    MinMaxDecimator dec;
  };
  double valueOf(const Signal& sig, const Sample& s) const;
  /// Tears the charts down and builds the current arrangement (refilled from the store).
  void rebuild();
  void buildChart(int i);
  void addSignal(int chart, const SignalInfo& info, const QColor& color);
  QString yTitle(int chart) const;
  QColor neutral() const;
  QString readoutAt(int chart, double t) const;
  void render(QPainter& p, int i, const QRectF& target) const;
  /// Puts chart c's legend where its entries fit (under the plot, else in a column right of
  /// it; legendPlace in plot_panel.cpp), on every redraw and resize. With pinned runs
  /// setOverlays() decides, as it also names the entries by what fits.
  void fitLegend(int c);
  bool eventFilter(QObject* watched, QEvent* event) override;

  QGridLayout* grid_;
  std::vector<PlotSpec> specs_;
  std::vector<PlotView*> views_;
  std::vector<QValueAxis*> xaxes_, yaxes_;
  std::vector<Signal> signals_;
  std::vector<MinMaxDecimator> staged_;  // per signal, in signals_' order (stageBegin())
  bool staged_valid_ = false;
  std::vector<QLineSeries*> markers_;
  QString diverged_name_, diverged_reason_;
  double cursor_t_ = std::nan("");
  bool cursor_pinned_ = false;
  struct OverlaySeries {
    int chart;
    QLineSeries* legend;  // its legend entry (empty)
    PlotTrace* trace;
    double lo, hi;
  };
  std::vector<OverlaySeries> overlay_series_;
  std::vector<Bound> bounds_;
  std::vector<std::pair<int, QLineSeries*>> bound_series_;
  struct PredictionSeries {
    int chart;
    int coord;  // 0 x, 1 y, 2 z
    int part;   // 0..kPredictionParts-1, fading
    PlotTrace* trace;
  };
  static constexpr int kPredictionParts = 3;
  std::vector<PredictionSeries> prediction_series_;
  std::optional<MonteCarloEnvelope> envelope_;
  std::vector<std::pair<int, QAreaSeries*>> envelope_series_;
  bool has_prediction_ = false, prediction_shown_ = true;
  double prediction_t_ = 0, prediction_dt_ = 0.1;
  Eigen::Matrix3Xd prediction_pos_;
  void updatePrediction();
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
