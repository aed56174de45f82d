#pragma once
// The main window: toolbar and menus, dockable panels (scenario, vehicle, controller, 3D view)
// around the plots, transport with pacing, status bar, export. The simulation runs in a
// SimulationWorker on its own thread; samples come back in batches and the repaint is
// coalesced on a ~30 fps timer.

#include <QActionGroup>
#include <QComboBox>
#include <QDockWidget>
#include <QElapsedTimer>
#include <QLabel>
#include <QMainWindow>
#include <QSlider>
#include <QThread>
#include <QTimer>
#include <functional>
#include <optional>

#include "analysis_panel.h"
#include "compare_panel.h"
#include "learn_dialog.h"
#include "montecarlo_dialog.h"
#include "panels.h"
#include "plot_panel.h"
#include "quadtrack/metrics.h"
#include "quadtrack/run_history.h"
#include "scenario_model.h"
#include "scene_view.h"
#include "signal_browser.h"
#include "simulation_worker.h"
#include "sweep_dialog.h"
#include "tuning_dialog.h"

class QMessageBox;

namespace quadtrack::ui {

class MainWindow : public QMainWindow {
  Q_OBJECT
 public:
  explicit MainWindow(QWidget* parent = nullptr);
  ~MainWindow() override;

  /// Loads a bundled preset or a scenario file (name or path). On failure reports through
  /// errorSink (its last line `otherwise`, what happens instead; by default that the current
  /// scenario is unchanged) and leaves the current scenario untouched; returns false.
  bool openScenario(const QString& name_or_path, const QString& otherwise = {});
  /// The last scenario of the previous session, or mpc-circle on first launch.
  void openInitialScenario();
  /// The scenario a window's command line names (`--scenario`). When it cannot be opened, the
  /// error says why and that the last scenario opens instead, and that one opens: a window
  /// started with a typo or a broken file still starts. False when it fell back.
  bool openStartScenario(const QString& name_or_path);

  // Transport.
  void run();
  void pause();
  void stepOnce();
  void resetRun();
  /// Real-time multiple; SimulationWorker::kAsFastAsPossible for no pacing.
  void setPacing(double factor);
  /// Pauses the run when the simulation time reaches t.
  void stopAt(double t);

  /// Pulls pending samples and repaints now, all of them before it returns (the repaint timer
  /// does the same ~30 times a second, in slices: repaintSlice()).
  void repaintNow();
  /// A repaint of the timer takes rows in for this long at a time before it lets the event loop
  /// run (a 0 ms timer continues), checking the clock every kRowsPerCheck rows. A run at maximum
  /// speed hands over ~15 000-20 000 rows a repaint on the 1-hour circle: 4-20 ms of storing,
  /// decimating and the 3D path on this thread in one piece otherwise (more at a run's start,
  /// where the history's pages are new, and when the host is slow).
  static constexpr double kSliceMs = 4.0;
  static constexpr std::size_t kRowsPerCheck = 512;
  /// Rows taken from the worker and not yet stored, decimated and drawn (0 between repaints).
  std::size_t rowsPending() const { return taking_ ? batch_.size() - fed_ : 0; }
  /// Slices of exactly `rows` rows whatever they take (for tests; 0: by the clock again), and
  /// the repaints that needed more than one slice so far.
  void setRowsPerSlice(std::size_t rows) { rows_per_slice_ = rows; }
  long slicedRepaints() const { return sliced_repaints_; }

  /// Instant what-if: every edit re-simulates the whole scenario from t = 0 in the background
  /// and the plots and the 3D path redraw with the new run; stale runs are abandoned.
  void setInstant(bool on);
  bool instant() const { return instant_; }
  /// The newest what-if request, and the one whose run is on screen.
  long instantRequested() const { return instant_gen_; }
  long instantShown() const { return shown_instant_gen_; }
  /// What-if runs drawn since the window opened, superseded ones included (for tests).
  long instantRunsDrawn() const { return instant_runs_drawn_; }
  /// Rows of what-if runs that were stored and decimated while their run was flown (staged)
  /// rather than at the hand-over, since the window opened (for tests and the bench).
  long stagedRowsAdopted() const { return staged_rows_adopted_; }
  /// Rows of the what-if run being flown that are stored and decimated so far (for tests).
  std::size_t stagedRows() const { return staged_store_.samples().size(); }
  SimulationWorker* worker() { return worker_; }
  // Compare runs.
  /// Pins the current run (its samples, scenario and metrics) with a name and a colour.
  bool pinCurrentRun(const QString& name = QString());
  void unpinLast();
  void clearPins();
  const std::vector<PinnedRun>& pinned() const { return pinned_; }
  ComparePanel* comparePanel() { return compare_; }
  /// Rebuilds the comparison table (the current run and the pinned ones).
  void refreshComparison();
  QString exportPinnedCsv(const QString& path);

  /// The automatic-tuning dialog (created on first use).
  TuningDialog* tuningDialog();
  /// The sweep dialog (created on first use).
  SweepDialog* sweepDialog();
  /// The Monte Carlo dialog (created on first use).
  MonteCarloDialog* monteCarloDialog();
  LearnDialog* learnDialog();

  // Export. Each returns an empty string on success, else the reason (also shown to the user).
  QString exportCsv(const QString& path);
  QString exportPlot(int chart, const QString& path);  ///< chart < 0: all four on one sheet
  QString export3d(const QString& path);
  /// The report of the scenario being edited (report.h): DIR/report.html and DIR/report.pdf,
  /// flown afresh from the description (as `quadtrack --report FILE.json --out DIR` would).
  QString exportReport(const QString& dir);
  QString saveScenario(const QString& path);

  // For tests and the status bar.
  ScenarioModel* model() { return &model_; }
  PlotPanel* plots() { return plots_; }
  SignalBrowser* signalBrowser() { return signals_; }
  SceneView* scene() { return scene_; }
  ControllerPanel* controllerPanel() { return controller_panel_; }
  VehiclePanel* vehiclePanel() { return vehicle_panel_; }
  DisturbancePanel* disturbancePanel() { return disturbance_panel_; }
  AnalysisPanel* analysisPanel() { return analysis_; }
  /// Shows and raises a dock by its --show name (scenario, vehicle, controller, disturbances,
  /// signals, 3d, analysis, compare); false for another name.
  bool showDock(const QString& name);
  QDockWidget* analysisDock() { return analysis_dock_; }
  /// The E-SSPC's predicted horizons of the run on screen, one per MPC sample so far.
  const std::vector<MpcPrediction>& predictions() const { return predictions_; }
  /// The prediction drawn now: the newest while running, the one at the replay cursor after.
  const MpcPrediction* shownPrediction() const { return shown_prediction_; }
  /// View -> Predicted horizon: the E-SSPC's prediction in the position plots and the 3D view.
  void setPredictionShown(bool on);
  /// Recomputes the Analysis dock from the editor's description now (it does so by itself, a
  /// moment after each edit, while the dock is visible).
  void refreshAnalysis();
  ScenarioPanel* scenarioPanel() { return scenario_panel_; }
  const SampleStore& store() const { return store_; }
  const WorkerStatus& status() const { return status_; }
  QString statusText() const;
  /// True once the run has finished or diverged.
  bool runEnded() const { return status_.status != RunStatus::kRunning; }

  // Replay: a finished or paused run scrubbed from its stored history, no re-simulation.
  /// Moves the replay cursor to time t: the crosshair of every plot and the vehicle's pose.
  /// Only when the run is not running; returns false otherwise (or with no history).
  bool setReplayTime(double t);
  double replayTime() const { return replay_t_; }
  /// Plays the stored run from the cursor at the chosen pacing (as fast as possible: 10x).
  void playReplay(bool on);
  bool replayPlaying() const { return replay_timer_.isActive(); }
  QSlider* replaySlider() { return replay_slider_; }

  // Theme.
  enum class Theme { kSystem, kLight, kDark };
  /// Follow the system palette, or force light or dark (View -> Theme; remembered). Charts and
  /// the 3D view follow.
  void setTheme(Theme t);
  Theme theme() const { return theme_; }
  bool darkInUse() const;

  // Help.
  /// Every shortcut of the menus and the mouse gestures: (keys, what it does).
  QList<QPair<QString, QString>> shortcutList() const;
  QString aboutText() const;
  /// The two Help boxes, opened (window-modal, not blocking); they delete themselves on close.
  QMessageBox* showShortcuts();
  QMessageBox* showAbout();

  // Layout.
  /// Back to the docks and toolbars of a first launch, at `size` (invalid: the default size for
  /// this screen); the 3D view goes beside the plots from 1700 px wide, under the editors below
  /// (View -> Reset layout).
  void resetLayout(QSize size = QSize());
  /// Whether closing the window saves its geometry and dock layout (off for captures, so that a
  /// scripted screenshot neither depends on nor changes the user's layout).
  void setPersistLayout(bool on) { persist_layout_ = on; }
  /// True when the window should open maximized: no saved geometry was restored and the default
  /// size is the whole available screen in a dimension (a small screen). Sized to it, a window
  /// manager's title bar and borders pushed the status bar off the screen (1280 x 720 under
  /// openbox); maximized, the manager fits the frame in.
  bool opensMaximized() const;
  /// The width the editors' tab bar (Scenario ... Signals) needs for every title whole; the
  /// default layout below 1700 px gives their column that much (at most 40 % of the window).
  int editorTabsWidth() const;
  /// Grabs the whole window as it is on screen (with the 3D view where a display renders it;
  /// offscreen the widgets alone).
  QImage grabWindowImage();

  /// Where error messages go (default: a message box). Tests capture them.
  std::function<void(const QString& title, const QString& text)> errorSink;
  /// Asked before unsaved changes are dropped: returns true to go on (default: a dialog that
  /// offers to save).
  std::function<bool()> confirmDiscard;

 public:
  /// Flies an imported trajectory: reference.type = csv with this file, one undo step; a bad
  /// file is refused with its line and column (the scenario unchanged). What a dropped .csv does.
  bool importReferenceCsv(const QString& path);

 protected:
  void closeEvent(QCloseEvent* e) override;
  /// A .csv dropped on the window becomes the reference; a .json opens as the scenario.
  void dragEnterEvent(QDragEnterEvent* e) override;
  void dropEvent(QDropEvent* e) override;

 private:
  void buildActions();
  void buildDocks();
  QByteArray default_state_;
  void buildReplay();
  void updateReplayControls();
  QSlider* replay_slider_ = nullptr;
  QLabel* replay_label_ = nullptr;
  QAction* replay_play_ = nullptr;
  QTimer replay_timer_;
  QElapsedTimer replay_clock_;
  double replay_t_ = std::nan("");
  double pacing_factor_ = 1;
  Theme theme_ = Theme::kSystem;
  QActionGroup* theme_group_ = nullptr;
  void placeDocksFor(QSize size);
  /// File dialogs that open in the folder their kind last used (scenarios, exports).
  QString askOpen(const QString& title, const QString& filter);
  QString askSave(const QString& title, const QString& name, const QString& filter);
  QSize defaultSize() const;
  QString layoutKey(const QString& what) const;
  bool persist_layout_ = true;
  bool geometry_restored_ = false;
  void onScenarioReplaced();
  /// The constraint bounds of the description on the plots.
  void updateBounds(const Scenario& sc);
  void onValueChanged(const QString& path);
  void onSamplesReady();
  /// Stores and decimates the rows of the what-if run being flown (SimulationWorker::
  /// takeStaged()) in staged_store_ and the plots' staging, on this otherwise idle thread.
  void onStagedReady();
  void updateTitle();
  void updateStatusBar();
  void addRecent(const QString& path);
  void rebuildRecentMenu();
  bool askDiscard();
  void showError(const QString& title, const QString& text);
  void exportPlotsInteractive(int chart);
  template <class F>
  void toWorker(F&& f);

  ScenarioModel model_;
  QThread thread_;
  SimulationWorker* worker_;
  SampleStore store_;
  // The rows taken from the worker at the last repaint; its memory is handed back to it.
  std::vector<Sample> batch_;
  // A repaint in slices: the rows taken are fed from fed_ on (those before first_row_ were
  // stored and decimated while a what-if run was flown; the 3D path takes them all), then the
  // plots, the path and the status bar are drawn once (finishRepaint).
  bool taking_ = false;
  std::size_t fed_ = 0, first_row_ = 0;
  bool taken_new_run_ = false;
  bool rows_waiting_ = false;  // the worker signalled rows since the last take
  std::size_t last_take_rows_ = 0;
  std::size_t rows_per_slice_ = 0;  // 0: by the clock (kSliceMs)
  long sliced_repaints_ = 0;
  std::vector<MpcPrediction> taken_preds_;
  QTimer slice_;
  void repaintSlice();
  void takeBatch();
  void feed(std::size_t max_rows);
  void finishRepaint();
  /// Feeds and draws a repaint still in slices (before an action reads the history).
  void settleRepaint();
  /// Drops a repaint still in slices (its run is replaced).
  void dropRepaint();
  static constexpr std::size_t kKeptBatchRows = std::size_t{1} << 16;  // ~25 MB
  WorkerStatus status_;
  bool divergence_marked_ = false;
  std::string shown_rejection_;
  bool instant_ = false;
  long instant_gen_ = 0;
  long shown_instant_gen_ = -1;
  long instant_runs_drawn_ = 0;
  // The what-if run being flown, as far as its rows have come (onStagedReady()).
  StagedRows staged_take_;
  SampleStore staged_store_;
  std::optional<MetricsAccumulator> staged_metrics_;
  long staged_gen_ = -1;
  // The metrics of every row of store_ when they were accumulated as it grew (a what-if run
  // that was staged): the comparison table reads them instead of summarising the store anew.
  std::optional<MetricsAccumulator> run_metrics_;
  long staged_rows_adopted_ = 0;
  long shown_run_id_ = -1;
  /// How many times the window has replaced the worker's description (load()); the worker
  /// echoes the count in its status. A take whose status carries an older count holds the rows
  /// of a replaced run (taken before the worker got to the load), which must not come back as
  /// the current run's.
  long load_generation_ = 0;
  void loadIntoWorker(const Scenario& sc);
  void requestInstantRun();
  /// Shows the run of the current values at once (after a sweep point or a tuning result is
  /// loaded): a one-off what-if run, whatever the instant mode.
  void showRunOfCurrentValues();
  bool started_ = false;
  QTimer repaint_;

  PlotPanel* plots_;
  SceneView* scene_;
  ScenarioPanel* scenario_panel_;
  VehiclePanel* vehicle_panel_;
  DisturbancePanel* disturbance_panel_;
  ControllerPanel* controller_panel_;
  QDockWidget *scenario_dock_, *vehicle_dock_, *controller_dock_, *scene_dock_;
  QMenu* recent_menu_ = nullptr;
  TuningDialog* tuning_ = nullptr;
  SweepDialog* sweep_ = nullptr;
  MonteCarloDialog* montecarlo_ = nullptr;
  LearnDialog* learn_ = nullptr;
  std::vector<PinnedRun> pinned_;
  ComparePanel* compare_ = nullptr;
  QDockWidget* compare_dock_ = nullptr;
  SignalBrowser* signals_ = nullptr;
  QDockWidget* signals_dock_ = nullptr;
  QDockWidget* disturbance_dock_ = nullptr;
  AnalysisPanel* analysis_ = nullptr;
  QDockWidget* analysis_dock_ = nullptr;
  QTimer analysis_timer_;
  bool analysis_stale_ = true;
  QElapsedTimer analysis_run_clock_;  // the Solver tab refreshes at most twice a second
  QTimer analysis_run_timer_;         // ... and after a what-if run, once its plots are drawn
  std::vector<MpcPrediction> predictions_;
  const MpcPrediction* shown_prediction_ = nullptr;
  QAction* prediction_act_ = nullptr;
  /// Draws the prediction at time t (NaN: the newest) in the plots and the 3D view.
  void showPredictionAt(double t);
  void updateAnalysisRun(bool force);
  int pin_counter_ = 0;
  bool comparison_fresh_ = false;
  QElapsedTimer comparison_clock_;  // when the table was last rebuilt
  bool comparison_has_current_ = false;
  void applyOverlays();
  QComboBox* pacing_ = nullptr;
  QLabel *time_label_, *rtf_label_, *mpc_label_, *state_label_;
  QAction *run_act_, *pause_act_, *step_act_, *reset_act_, *freeze_act_, *follow_act_,
      *instant_act_;
};

}  // namespace quadtrack::ui
