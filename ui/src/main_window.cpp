#include "main_window.h"

#include <QApplication>
#include <QCloseEvent>
#include <QDateTime>
#include <QDir>
#include <QDragEnterEvent>
#include <QDropEvent>
#include <QFileDialog>
#include <QFileInfo>
#include <QMenuBar>
#include <QMessageBox>
#include <QMimeData>
#include <QPalette>
#include <QScreen>
#include <QSettings>
#include <QSignalBlocker>
#include <QSplitter>
#include <QStatusBar>
#include <QStyle>
#include <QTabBar>
#include <QToolBar>
#include <QUrl>
#include <nlohmann/json.hpp>
#include <span>

#include "handoff.h"
#include "quadtrack/output.h"
#include "quadtrack/report.h"

namespace quadtrack::ui {

namespace {
constexpr int kRepaintMs = 33;  // ~30 fps
/// The saved View > 3D antialiasing choice, a SceneView::Antialiasing (0 automatic, 1 on, 2
/// off); anything else (a settings file edited by hand) is automatic.
int savedAntialiasing() {
  const int v = QSettings().value(QStringLiteral("view/antialiasing"), 0).toInt();
  return v >= 0 && v <= 2 ? v : 0;
}
constexpr int kMaxRecent = 8;
struct PacingChoice {
  const char* label;
  double factor;
};
const PacingChoice kPacing[] = {{"1×", 1},   {"2×", 2},     {"5×", 5},
                                {"10×", 10}, {"100×", 100}, {"as fast as possible", 0}};
QString q(const std::string& s) {
  return QString::fromStdString(s);
}
}  // namespace

template <class F>
void MainWindow::toWorker(F&& f) {
  postTo(worker_, std::forward<F>(f));
}

MainWindow::MainWindow(QWidget* parent) : QMainWindow(parent) {
  setObjectName(QStringLiteral("QuadTrackMainWindow"));
  errorSink = [this](const QString& title, const QString& text) {
    QMessageBox::critical(this, title, text);
  };
  confirmDiscard = [this] { return askDiscard(); };
  setAcceptDrops(true);

  worker_ = new SimulationWorker;
  worker_->moveToThread(&thread_);
  connect(&thread_, &QThread::finished, worker_, &QObject::deleteLater);
  connect(worker_, &SimulationWorker::samplesReady, this, &MainWindow::onSamplesReady,
          Qt::QueuedConnection);
  connect(worker_, &SimulationWorker::stagedReady, this, &MainWindow::onStagedReady,
          Qt::QueuedConnection);
  thread_.setObjectName(QStringLiteral("simulation"));
  thread_.start();

  repaint_.setSingleShot(true);
  repaint_.setInterval(kRepaintMs);
  connect(&repaint_, &QTimer::timeout, this, &MainWindow::repaintSlice);
  slice_.setSingleShot(true);
  slice_.setInterval(0);
  connect(&slice_, &QTimer::timeout, this, &MainWindow::repaintSlice);

  plots_ = new PlotPanel(this);
  plots_->setStore(&store_);
  setCentralWidget(plots_);
  // The 3D view's antialiasing is fixed when the view is made (View > 3D antialiasing).
  scene_ = new SceneView(this, static_cast<SceneView::Antialiasing>(savedAntialiasing()));

  scenario_panel_ = new ScenarioPanel(&model_, this);
  vehicle_panel_ = new VehiclePanel(&model_, this);
  controller_panel_ = new ControllerPanel(&model_, this);
  connect(controller_panel_, &ControllerPanel::learnRequested, this, [this] {
    LearnDialog* d = learnDialog();
    if (!d->isRunning()) d->reload();
    d->show();
    d->raise();
  });
  disturbance_panel_ = new DisturbancePanel(&model_, this);
  buildDocks();
  buildActions();
  buildReplay();

  time_label_ = new QLabel(this);
  rtf_label_ = new QLabel(this);
  mpc_label_ = new QLabel(this);
  state_label_ = new QLabel(this);
  for (QLabel* l : {state_label_, time_label_, rtf_label_, mpc_label_}) {
    l->setMinimumWidth(60);
    statusBar()->addPermanentWidget(l);
  }

  connect(&model_, &ScenarioModel::replaced, this, &MainWindow::onScenarioReplaced);
  connect(&model_, &ScenarioModel::changed, this, &MainWindow::onValueChanged);
  connect(&model_, &ScenarioModel::dirtyChanged, this, [this] { updateTitle(); });
  connect(scenario_panel_, &ScenarioPanel::presetChosen, this, [this](const QString& n) {
    if (confirmDiscard())
      openScenario(n);
    else
      scenario_panel_->refreshAll();
  });
  connect(scenario_panel_, &ScenarioPanel::csvRequested, this, [this] {
    const QString f =
        QFileDialog::getOpenFileName(this, tr("Import a reference trajectory"), QString(),
                                     tr("CSV files (*.csv);;All files (*)"));
    if (!f.isEmpty()) importReferenceCsv(f);
  });
  connect(scenario_panel_, &ScenarioPanel::openRequested, this, [this] {
    if (!confirmDiscard()) return;
    const QString f = askOpen(tr("Open scenario"), tr("Scenario (*.json)"));
    if (!f.isEmpty()) openScenario(f);
  });
  connect(scenario_panel_, &ScenarioPanel::saveRequested, this, [this] {
    const QString f = askSave(tr("Save scenario"), model_.displayName() + QStringLiteral(".json"),
                              tr("Scenario (*.json)"));
    if (!f.isEmpty()) saveScenario(f);
  });

  default_state_ = saveState();
  QSettings settings;
  // The arrangement of plots, saved whenever it changes (a bad saved value: the thesis plots).
  const auto saved =
      PlotPanel::plotsFromJson(settings.value(QStringLiteral("view/plots")).toString());
  if (!saved.empty()) plots_->setPlots(saved);
  connect(plots_, &PlotPanel::plotsChanged, this, [this] {
    if (persist_layout_) QSettings().setValue(QStringLiteral("view/plots"), plots_->plotsToJson());
  });
  setTheme(static_cast<Theme>(
      std::clamp(settings.value(QStringLiteral("view/theme"), 0).toInt(), 0, 2)));
  placeDocksFor(defaultSize());
  setPredictionShown(prediction_act_->isChecked());
  geometry_restored_ =
      restoreGeometry(settings.value(layoutKey(QStringLiteral("geometry"))).toByteArray());
  restoreState(settings.value(layoutKey(QStringLiteral("state"))).toByteArray());
  onScenarioReplaced();
}

MainWindow::~MainWindow() {
  thread_.quit();
  thread_.wait();
}

void MainWindow::buildDocks() {
  auto dock = [this](QWidget* w, const QString& title, const QString& name, Qt::DockWidgetArea a) {
    auto* d = new QDockWidget(title, this);
    d->setObjectName(name);
    d->setWidget(w);
    d->setFeatures(QDockWidget::DockWidgetClosable | QDockWidget::DockWidgetMovable |
                   QDockWidget::DockWidgetFloatable);
    addDockWidget(a, d);
    return d;
  };
  scenario_dock_ =
      dock(scenario_panel_, tr("Scenario"), QStringLiteral("scenarioDock"), Qt::LeftDockWidgetArea);
  vehicle_dock_ =
      dock(vehicle_panel_, tr("Vehicle"), QStringLiteral("vehicleDock"), Qt::LeftDockWidgetArea);
  controller_dock_ = dock(controller_panel_, tr("Controller"), QStringLiteral("controllerDock"),
                          Qt::LeftDockWidgetArea);
  scene_dock_ = dock(scene_, tr("3D view"), QStringLiteral("sceneDock"), Qt::RightDockWidgetArea);
  signals_ = new SignalBrowser(plots_, this);
  signals_dock_ =
      dock(signals_, tr("Signals"), QStringLiteral("signalsDock"), Qt::LeftDockWidgetArea);
  disturbance_dock_ = dock(disturbance_panel_, tr("Disturbances"),
                           QStringLiteral("disturbanceDock"), Qt::LeftDockWidgetArea);
  tabifyDockWidget(scenario_dock_, vehicle_dock_);
  tabifyDockWidget(vehicle_dock_, controller_dock_);
  tabifyDockWidget(controller_dock_, disturbance_dock_);
  tabifyDockWidget(disturbance_dock_, signals_dock_);
  scenario_dock_->raise();
  // The Analysis dock shares the 3D view's place (placeDocksFor), so that the Controller editor
  // and the margins it changes are on screen together.
  analysis_ = new AnalysisPanel(this);
  analysis_dock_ =
      dock(analysis_, tr("Analysis"), QStringLiteral("analysisDock"), Qt::RightDockWidgetArea);
  analysis_timer_.setSingleShot(true);
  analysis_timer_.setInterval(120);  // coalesces a slider drag into a few recomputations
  connect(&analysis_timer_, &QTimer::timeout, this, &MainWindow::refreshAnalysis);
  // A what-if run's MPC samples reach the Solver tab a moment after its plots are drawn, at most
  // every 50 ms during a drag (measured: 1.7-2 ms of the what-if's critical path otherwise).
  analysis_run_timer_.setSingleShot(true);
  analysis_run_timer_.setInterval(50);
  connect(&analysis_run_timer_, &QTimer::timeout, this, [this] { updateAnalysisRun(true); });
  connect(analysis_dock_, &QDockWidget::visibilityChanged, this, [this](bool visible) {
    if (!visible) return;
    if (analysis_stale_) refreshAnalysis();
    updateAnalysisRun(true);
  });
  compare_ = new ComparePanel(this);
  compare_dock_ =
      dock(compare_, tr("Compare runs"), QStringLiteral("compareDock"), Qt::BottomDockWidgetArea);
  compare_dock_->hide();  // shown when a run is pinned (or from the View menu)
  connect(compare_, &ComparePanel::pinRequested, this, [this] { pinCurrentRun(); });
  connect(compare_, &ComparePanel::removeLastRequested, this, &MainWindow::unpinLast);
  connect(compare_, &ComparePanel::clearRequested, this, &MainWindow::clearPins);
  connect(compare_, &ComparePanel::exportRequested, this, [this] {
    const QString f =
        askSave(tr("Export pinned runs"), QStringLiteral("pinned-runs.csv"), tr("CSV (*.csv)"));
    if (!f.isEmpty()) exportPinnedCsv(f);
  });
}

namespace {
/// The folder a file dialog of this kind last used (scenarios and exports remember their own).
QString dialogKind(const QString& filter) {
  return filter.contains(QLatin1String("json")) ? QStringLiteral("scenario")
                                                : QStringLiteral("export");
}
}  // namespace

QString MainWindow::askOpen(const QString& title, const QString& filter) {
  QSettings s;
  const QString key = QStringLiteral("dialogs/") + dialogKind(filter);
  const QString f = QFileDialog::getOpenFileName(this, title, s.value(key).toString(), filter);
  if (!f.isEmpty()) s.setValue(key, QFileInfo(f).absolutePath());
  return f;
}

QString MainWindow::askSave(const QString& title, const QString& name, const QString& filter) {
  QSettings s;
  const QString key = QStringLiteral("dialogs/") + dialogKind(filter);
  const QString folder = s.value(key).toString();
  const QString suggested =
      folder.isEmpty() || QFileInfo(name).isAbsolute() ? name : folder + QLatin1Char('/') + name;
  const QString f = QFileDialog::getSaveFileName(this, title, suggested, filter);
  if (!f.isEmpty()) s.setValue(key, QFileInfo(f).absolutePath());
  return f;
}

QSize MainWindow::defaultSize() const {
  const QScreen* sc = screen() ? screen() : QGuiApplication::primaryScreen();
  // 1500 x 950 at least where the screen allows it; on a larger screen 90 % of it (up to
  // 1800 x 1100), so that the plots keep their space beside a 3D view on the right.
  if (!sc) return {1500, 950};
  const QSize avail = sc->availableGeometry().size();
  const QSize big = (avail * 0.9).boundedTo(QSize(1800, 1100)).expandedTo(QSize(1500, 950));
  return big.boundedTo(avail);
}

bool MainWindow::opensMaximized() const {
  if (geometry_restored_) return false;
  const QScreen* sc = screen() ? screen() : QGuiApplication::primaryScreen();
  if (!sc) return false;
  const QSize avail = sc->availableGeometry().size(), size = defaultSize();
  return size.width() >= avail.width() || size.height() >= avail.height();
}

QString MainWindow::layoutKey(const QString& what) const {
  // Saved per screen size and scale: a layout made at 150 % does not reopen at 100 %.
  const QScreen* sc = screen() ? screen() : QGuiApplication::primaryScreen();
  if (!sc) return QStringLiteral("window/") + what;
  return QStringLiteral("window/%1x%2@%3/%4")
      .arg(sc->geometry().width())
      .arg(sc->geometry().height())
      .arg(sc->devicePixelRatio())
      .arg(what);
}

void MainWindow::buildActions() {
  QMenu* file = menuBar()->addMenu(tr("&File"));
  file->addAction(tr("&Open scenario…"), QKeySequence::Open, this, [this] {
    if (!confirmDiscard()) return;
    const QString f = askOpen(tr("Open scenario"), tr("Scenario (*.json)"));
    if (!f.isEmpty()) openScenario(f);
  });
  recent_menu_ = file->addMenu(tr("Open &recent"));
  rebuildRecentMenu();
  file->addAction(tr("&Save scenario"), QKeySequence::Save, this, [this] {
    QString f = model_.filePath();
    if (f.isEmpty())
      f = askSave(tr("Save scenario"), model_.displayName() + QStringLiteral(".json"),
                  tr("Scenario (*.json)"));
    if (!f.isEmpty()) saveScenario(f);
  });
  file->addAction(tr("Save scenario &as…"), QKeySequence::SaveAs, this, [this] {
    const QString f = askSave(tr("Save scenario"), model_.displayName() + QStringLiteral(".json"),
                              tr("Scenario (*.json)"));
    if (!f.isEmpty()) saveScenario(f);
  });
  file->addSeparator();
  file->addAction(tr("Export time series (&CSV)…"), this, [this] {
    settleRepaint();
    if (store_.samples().empty()) {  // said before a file is chosen (exportCsv says it too)
      showError(tr("Nothing to export"),
                tr("There is no run to export yet: Run or Single step first."));
      return;
    }
    const QString f =
        askSave(tr("Export CSV"), model_.displayName() + QStringLiteral(".csv"), tr("CSV (*.csv)"));
    if (!f.isEmpty()) exportCsv(f);
  });
  QMenu* plots = file->addMenu(tr("Export &plots"));
  // Listed when opened: the arrangement of plots is the user's.
  connect(plots, &QMenu::aboutToShow, this, [this, plots] {
    plots->clear();
    plots->addAction(tr("All plots on one sheet…"), this, [this] { exportPlotsInteractive(-1); });
    for (int i = 0; i < plots_->chartCount(); ++i)
      plots->addAction(plots_->chartTitle(i) + QStringLiteral("…"), this,
                       [this, i] { exportPlotsInteractive(i); });
  });
  file->addAction(tr("Export pi&nned runs (CSV)…"), this, [this] {
    const QString f =
        askSave(tr("Export pinned runs"), QStringLiteral("pinned-runs.csv"), tr("CSV (*.csv)"));
    if (!f.isEmpty()) exportPinnedCsv(f);
  });
  file->addAction(tr("Export &report (HTML and PDF)…"), this, [this] {
    QSettings settings;
    const QString start =
        settings.value(QStringLiteral("reportFolder"), QDir::homePath()).toString();
    const QString d =
        QFileDialog::getExistingDirectory(this, tr("Folder for report.html and report.pdf"), start);
    if (d.isEmpty()) return;
    settings.setValue(QStringLiteral("reportFolder"), d);
    exportReport(d);
  });
  file->addAction(tr("Export &3D view (PNG)…"), this, [this] {
    const QString f = askSave(tr("Export 3D view"),
                              model_.displayName() + QStringLiteral("-3d.png"), tr("PNG (*.png)"));
    if (!f.isEmpty()) export3d(f);
  });
  file->addSeparator();
  file->addAction(tr("&Quit"), QKeySequence::Quit, this, &QWidget::close);

  QMenu* edit = menuBar()->addMenu(tr("&Edit"));
  QAction* undo = model_.undoStack()->createUndoAction(this, tr("&Undo"));
  undo->setShortcut(QKeySequence::Undo);
  QAction* redo = model_.undoStack()->createRedoAction(this, tr("&Redo"));
  // Both conventions: Ctrl+Shift+Z (this platform's Redo) and Ctrl+Y.
  QList<QKeySequence> redo_keys = QKeySequence::keyBindings(QKeySequence::Redo);
  for (const QKeySequence& k :
       {QKeySequence(Qt::CTRL | Qt::SHIFT | Qt::Key_Z), QKeySequence(Qt::CTRL | Qt::Key_Y)})
    if (!redo_keys.contains(k)) redo_keys.append(k);
  redo->setShortcuts(redo_keys);
  edit->addAction(undo);
  edit->addAction(redo);

  QMenu* runm = menuBar()->addMenu(tr("&Run"));
  run_act_ = runm->addAction(tr("&Run"), QKeySequence(Qt::Key_F5), this, &MainWindow::run);
  pause_act_ = runm->addAction(tr("&Pause"), QKeySequence(Qt::Key_F6), this, &MainWindow::pause);
  step_act_ =
      runm->addAction(tr("&Single step"), QKeySequence(Qt::Key_F10), this, &MainWindow::stepOnce);
  reset_act_ = runm->addAction(tr("R&eset"), QKeySequence(Qt::CTRL | Qt::Key_R), this,
                               &MainWindow::resetRun);
  run_act_->setIcon(style()->standardIcon(QStyle::SP_MediaPlay));
  pause_act_->setIcon(style()->standardIcon(QStyle::SP_MediaPause));
  step_act_->setIcon(style()->standardIcon(QStyle::SP_MediaSkipForward));
  reset_act_->setIcon(style()->standardIcon(QStyle::SP_BrowserReload));
  run_act_->setToolTip(tr("Run (F5)"));
  step_act_->setToolTip(tr("Advance one log interval (F10)"));
  QMenu* pacing = runm->addMenu(tr("Pa&cing"));
  auto* group = new QActionGroup(this);
  pacing_ = new QComboBox(this);
  pacing_->setToolTip(tr("Pacing: simulated seconds per wall-clock second"));
  for (const PacingChoice& p : kPacing) {
    QAction* a = pacing->addAction(QString::fromUtf8(p.label));
    a->setCheckable(true);
    a->setChecked(p.factor == 1);
    group->addAction(a);
    const double f = p.factor;
    connect(a, &QAction::triggered, this, [this, f] { setPacing(f); });
    pacing_->addItem(QString::fromUtf8(p.label), f);
  }
  connect(pacing_, &QComboBox::activated, this,
          [this](int i) { setPacing(pacing_->itemData(i).toDouble()); });

  QMenu* tools = menuBar()->addMenu(tr("&Tools"));
  tools->addAction(tr("&Automatic tuning (PSO)…"), this, [this] {
    TuningDialog* d = tuningDialog();
    if (!d->isRunning()) d->reload();
    d->show();
    d->raise();
  });
  tools->addAction(tr("Parameter &sweep…"), this, [this] {
    SweepDialog* d = sweepDialog();
    if (!d->isRunning()) d->reload();
    d->show();
    d->raise();
  });
  tools->addAction(tr("&Monte Carlo…"), this, [this] {
    MonteCarloDialog* d = monteCarloDialog();
    if (!d->isRunning()) d->reload();
    d->show();
    d->raise();
  });
  tools->addAction(tr("&Learn model (NMPC)…"), this, [this] {
    LearnDialog* d = learnDialog();
    if (!d->isRunning()) d->reload();
    d->show();
    d->raise();
  });

  QMenu* view = menuBar()->addMenu(tr("&View"));
  for (QDockWidget* d : {scenario_dock_, vehicle_dock_, controller_dock_, disturbance_dock_,
                         signals_dock_, scene_dock_, analysis_dock_, compare_dock_})
    view->addAction(d->toggleViewAction());
  view->addSeparator();
  prediction_act_ = view->addAction(tr("&Predicted horizon"));
  prediction_act_->setCheckable(true);
  prediction_act_->setChecked(QSettings().value(QStringLiteral("view/prediction"), true).toBool());
  prediction_act_->setToolTip(
      tr("The E-SSPC's predicted positions over its horizon: a fading line ahead of the run in "
         "the position plots and from the vehicle in the 3D view"));
  connect(prediction_act_, &QAction::toggled, this, &MainWindow::setPredictionShown);
  freeze_act_ = view->addAction(tr("&Freeze plot axes"));
  freeze_act_->setCheckable(true);
  connect(freeze_act_, &QAction::toggled, plots_, &PlotPanel::setFrozen);
  view->addAction(tr("Reset plot &zoom"), plots_, &PlotPanel::resetZoom);
  view->addAction(tr("T&hesis plots"), this, [this] { plots_->setPlots(PlotPanel::thesisPlots()); })
      ->setToolTip(tr("Back to the four plots of the thesis (the Signals dock arranges them)"));
  QAction* pin = runm->addAction(tr("P&in run for comparison"), QKeySequence(Qt::CTRL | Qt::Key_P),
                                 this, [this] { pinCurrentRun(); });
  pin->setToolTip(tr("Keep this run as a baseline: overlaid in every plot and in the 3D view"));
  instant_act_ = runm->addAction(tr("&Instant what-if"));
  instant_act_->setCheckable(true);
  instant_act_->setToolTip(tr("Re-simulate the whole scenario on every edit and redraw"));
  connect(instant_act_, &QAction::toggled, this, [this](bool on) {
    if (on != instant_) setInstant(on);
  });
  QAction* ahead_act = runm->addAction(tr("Fly the next step &ahead"));
  ahead_act->setCheckable(true);
  ahead_act->setChecked(worker_->flyAheadOn());
  ahead_act->setToolTip(
      tr("While a value is stepped (a slider dragged at an even pace, arrow keys, mouse wheel), "
         "simulate the next step's run on an idle core before it is asked for"));
  connect(ahead_act, &QAction::toggled, this, [this](bool on) { worker_->setFlyAhead(on); });
  follow_act_ = view->addAction(tr("F&ollow vehicle"));
  follow_act_->setCheckable(true);
  connect(follow_act_, &QAction::toggled, scene_, &SceneView::setFollow);
  view->addAction(tr("Reset 3D &view"), scene_, &SceneView::resetView);
  QMenu* colouring = view->addMenu(tr("3D path &colour"));
  auto* colour_group = new QActionGroup(this);
  const std::pair<QString, SceneView::PathColour> colourings[] = {
      {tr("&One colour"), SceneView::PathColour::kSolid},
      {tr("By &time"), SceneView::PathColour::kTime},
      {tr("By tracking &error |e|"), SceneView::PathColour::kError}};
  const int saved_colouring =
      std::clamp(QSettings().value(QStringLiteral("view/pathColour"), 0).toInt(), 0, 2);
  for (const auto& [label, c] : colourings) {
    QAction* a = colouring->addAction(label);
    a->setCheckable(true);
    a->setChecked(static_cast<int>(c) == saved_colouring);
    colour_group->addAction(a);
    const SceneView::PathColour chosen = c;
    connect(a, &QAction::triggered, this, [this, chosen] {
      scene_->setPathColour(chosen);
      QSettings().setValue(QStringLiteral("view/pathColour"), static_cast<int>(chosen));
    });
  }
  scene_->setPathColour(static_cast<SceneView::PathColour>(saved_colouring));
  QMenu* aa_menu = view->addMenu(tr("3D &antialiasing"));
  aa_menu->setToolTipsVisible(true);
  auto* aa_group = new QActionGroup(this);
  const int saved_aa = savedAntialiasing();
  const QString renderer = scene_->renderer().isEmpty() ? tr("none") : scene_->renderer();
  const std::pair<QString, QString> aa_choices[] = {
      {tr("&Automatic"),
       tr("Smooth lines and edges with a GPU; off with a software renderer (Mesa's llvmpipe: no "
          "GPU, a virtual machine, Xvfb), where the samples made a frame several times slower "
          "and the window stalled while a run flew. Renderer here: %1; multisampling %2")
           .arg(renderer)
           .arg(scene_->multisamples() > 0 ? tr("%1 samples a pixel").arg(scene_->multisamples())
                                           : tr("off"))},
      {tr("&On"), tr("%1 samples a pixel, whatever draws the view").arg(SceneView::kMultisamples)},
      {tr("O&ff"), tr("One sample a pixel: jagged lines, the cheapest frames")}};
  for (int i = 0; i < 3; ++i) {
    QAction* a = aa_menu->addAction(aa_choices[i].first);
    a->setToolTip(aa_choices[i].second);
    a->setCheckable(true);
    a->setChecked(i == saved_aa);
    aa_group->addAction(a);
    connect(a, &QAction::triggered, this, [this, i] {
      QSettings().setValue(QStringLiteral("view/antialiasing"), i);
      statusBar()->showMessage(
          tr("3D antialiasing: applied when QuadTrack starts next (a GL surface keeps its "
             "samples)"),
          6000);
    });
  }
  QAction* degrees = view->addAction(tr("Angles in &degrees"));
  degrees->setCheckable(true);
  degrees->setChecked(QSettings().value(QStringLiteral("view/degrees"), false).toBool());
  plots_->setAnglesInDegrees(degrees->isChecked());
  connect(degrees, &QAction::toggled, this, [this](bool on) {
    plots_->setAnglesInDegrees(on);
    QSettings().setValue(QStringLiteral("view/degrees"), on);
  });
  view->addSeparator();
  QMenu* theme = view->addMenu(tr("&Theme"));
  theme_group_ = new QActionGroup(this);
  const std::pair<QString, Theme> themes[] = {{tr("Follow the &system"), Theme::kSystem},
                                              {tr("&Light"), Theme::kLight},
                                              {tr("&Dark"), Theme::kDark}};
  for (const auto& [label, t] : themes) {
    QAction* a = theme->addAction(label);
    a->setCheckable(true);
    a->setData(static_cast<int>(t));
    theme_group_->addAction(a);
    connect(a, &QAction::triggered, this, [this, t = t] { setTheme(t); });
  }
  view->addAction(tr("Reset &layout"), this, [this] { resetLayout(); });

  QMenu* help = menuBar()->addMenu(tr("&Help"));
  help->addAction(tr("&Keyboard and mouse shortcuts"), QKeySequence::HelpContents, this,
                  &MainWindow::showShortcuts);
  help->addAction(tr("&About QuadTrack"), this, &MainWindow::showAbout);

  QToolBar* tb = addToolBar(tr("Transport"));
  tb->setObjectName(QStringLiteral("transportToolbar"));
  setIconSize(QSize(16, 16));  // compact toolbars: the height goes to the plots
  tb->setToolButtonStyle(Qt::ToolButtonTextBesideIcon);
  tb->addAction(run_act_);
  tb->addAction(pause_act_);
  tb->addAction(step_act_);
  tb->addAction(reset_act_);
  tb->addWidget(pacing_);
  tb->addAction(instant_act_);
  // Undo/Redo texts name the change ("Undo Change mpc.dt"): icons here, the text as tooltip.
  QToolBar* eb = addToolBar(tr("Edit"));
  eb->setObjectName(QStringLiteral("editToolbar"));
  eb->setToolButtonStyle(Qt::ToolButtonIconOnly);
  undo->setIcon(style()->standardIcon(QStyle::SP_ArrowBack));
  redo->setIcon(style()->standardIcon(QStyle::SP_ArrowForward));
  eb->addAction(undo);
  eb->addAction(redo);
  tb = addToolBar(tr("View"));
  tb->setObjectName(QStringLiteral("viewToolbar"));
  tb->setToolButtonStyle(Qt::ToolButtonTextBesideIcon);
  tb->addAction(freeze_act_);
  tb->addAction(follow_act_);

  // Every tooltip names its shortcut ("Run (F5)"); undo and redo keep naming their change.
  auto withKey = [](QAction* a, QString tip) {
    tip.remove(QLatin1Char('&'));
    const QString key = a->shortcut().toString(QKeySequence::NativeText);
    if (!key.isEmpty() && !tip.contains(key)) tip += QStringLiteral(" (%1)").arg(key);
    a->setToolTip(tip);  // no signal when unchanged
  };
  for (QAction* a : findChildren<QAction*>()) {
    if (a->shortcut().isEmpty()) continue;
    if (a == undo || a == redo) {
      withKey(a, a->text());
      connect(a, &QAction::changed, this, [a, withKey] { withKey(a, a->text()); });
    } else {
      withKey(a, a->toolTip().isEmpty() ? a->text() : a->toolTip());
    }
  }
}

QList<QPair<QString, QString>> MainWindow::shortcutList() const {
  QList<QPair<QString, QString>> out;
  for (QAction* menu : menuBar()->actions()) {
    if (!menu->menu()) continue;
    for (QAction* a : menu->menu()->actions()) {
      if (a->shortcuts().isEmpty()) continue;
      QStringList keys;
      for (const QKeySequence& k : a->shortcuts())
        keys << k.toString(QKeySequence::NativeText);
      QString what = a->text();
      what.remove(QLatin1Char('&'));
      what.remove(QStringLiteral("…"));
      out.append({keys.join(QStringLiteral(", ")), what});
    }
  }
  // The gestures that no menu shows.
  out.append({tr("Mouse wheel over a plot"), tr("Zoom the plot in or out")});
  out.append({tr("Left drag on a plot"), tr("Zoom to the dragged rectangle")});
  out.append({tr("Middle drag on a plot"), tr("Pan")});
  out.append({tr("Double click on a plot"), tr("Reset the zoom")});
  out.append({tr("Up / Down in a number field"), tr("Step by 1/100 of the slider range")});
  out.append({tr("Shift + Up / Down, wheel"), tr("Step by 1/10 of the slider range")});
  out.append({tr("Left drag in the 3D view"), tr("Orbit (z stays up)")});
  out.append({tr("Right drag / wheel in the 3D view"), tr("Pan / zoom")});
  return out;
}

QMessageBox* MainWindow::showShortcuts() {
  QString html = QStringLiteral("<table cellspacing=\"0\" cellpadding=\"3\">");
  for (const auto& [keys, what] : shortcutList())
    html += QStringLiteral("<tr><td><b>%1</b></td><td>%2</td></tr>")
                .arg(keys.toHtmlEscaped(), what.toHtmlEscaped());
  html += QStringLiteral("</table>");
  auto* box = new QMessageBox(QMessageBox::NoIcon, tr("Keyboard and mouse shortcuts"), html,
                              QMessageBox::Close, this);
  box->setTextFormat(Qt::RichText);
  box->setAttribute(Qt::WA_DeleteOnClose);
  box->open();
  return box;
}

QString MainWindow::aboutText() const {
  return tr("<h3>QuadTrack %1</h3>"
            "<p>Fly, tune and study a simulated quadrotor that tracks reference trajectories "
            "with model predictive control.</p>"
            "<p>It implements the diploma thesis <i>Trajectory tracking for an unmanned quadrotor "
            "using model predictive control</i> (University of Thessaly): the Newton&ndash;Euler "
            "model of Table 5.1, PID set-point control (&sect;3, &sect;5.2) and the error-state "
            "space predictive controller E-SSPC (&sect;4.2). Where the printed equations are "
            "garbled, docs/model.md says what is used and why.</p>"
            "<p>Documentation in the source tree: README.md (use, guarantees, limits), "
            "docs/model.md, docs/parameters.md (every field), docs/architecture.md.</p>"
            "<p>Built with Qt %2 (LGPL v3), Eigen 3 (MPL 2.0), nlohmann/json (MIT) and, for the "
            "command line, CLI11 (BSD 3-clause).</p>")
      .arg(QApplication::applicationVersion(), QString::fromLatin1(qVersion()));
}

QMessageBox* MainWindow::showAbout() {
  auto* box = new QMessageBox(QMessageBox::Information, tr("About QuadTrack"), aboutText(),
                              QMessageBox::Close, this);
  box->setTextFormat(Qt::RichText);
  box->setAttribute(Qt::WA_DeleteOnClose);
  box->open();
  return box;
}

namespace {
/// The scenario of the previous session (a preset's name or a file's path), mpc-circle at first.
QString lastScenario() {
  return QSettings().value(QStringLiteral("lastScenario"), QStringLiteral("mpc-circle")).toString();
}
}  // namespace

bool MainWindow::openStartScenario(const QString& name_or_path) {
  const QString last = lastScenario();
  if (openScenario(name_or_path, tr("QuadTrack opens %1 instead.").arg(last))) return true;
  openInitialScenario();
  return false;
}

bool MainWindow::openScenario(const QString& name_or_path, const QString& otherwise) {
  try {
    const Scenario sc = loadScenario(name_or_path.toStdString());
    const bool is_preset = preset(name_or_path.toStdString()).has_value();
    model_.replace(sc, is_preset ? QString() : QFileInfo(name_or_path).absoluteFilePath());
    QSettings().setValue(QStringLiteral("lastScenario"),
                         is_preset ? name_or_path : QFileInfo(name_or_path).absoluteFilePath());
    if (!is_preset) addRecent(QFileInfo(name_or_path).absoluteFilePath());
    return true;
  } catch (const InputError& e) {
    // A preset's name or a file's path: "Scenario" fits both.
    QString text = tr("Scenario: %1\n\n").arg(name_or_path);
    for (const Issue& i : e.issues())
      text += q(i.message()) + QLatin1Char('\n');
    text += QLatin1Char('\n') +
            (otherwise.isEmpty() ? tr("The current scenario is unchanged.") : otherwise);
    showError(tr("Cannot open scenario"), text);
    return false;
  }
}

bool MainWindow::importReferenceCsv(const QString& path) {
  const std::string file = QFileInfo(path).absoluteFilePath().toStdString();
  const Issues issues = model_.editMany(
      {{"reference.type", "csv"}, {"reference.csv.file", nlohmann::json(file).dump()}},
      tr("Import reference %1").arg(QFileInfo(path).fileName()));
  if (issues.empty()) return true;
  QString text = tr("File: %1\n\n").arg(path);
  for (const Issue& i : issues)
    text += q(i.message()) + QLatin1Char('\n');
  text += tr("\nThe current scenario is unchanged.");
  showError(tr("Cannot import the reference"), text);
  return false;
}

namespace {
/// The first local file of a drag whose suffix is .csv or .json (case-insensitive).
QString droppedFile(const QMimeData* m) {
  if (!m || !m->hasUrls()) return {};
  for (const QUrl& u : m->urls()) {
    const QString f = u.toLocalFile();
    const QString suffix = QFileInfo(f).suffix().toLower();
    if (!f.isEmpty() && (suffix == QStringLiteral("csv") || suffix == QStringLiteral("json")))
      return f;
  }
  return {};
}
}  // namespace

void MainWindow::dragEnterEvent(QDragEnterEvent* e) {
  if (!droppedFile(e->mimeData()).isEmpty())
    e->acceptProposedAction();
  else
    QMainWindow::dragEnterEvent(e);
}

void MainWindow::dropEvent(QDropEvent* e) {
  const QString f = droppedFile(e->mimeData());
  if (f.isEmpty()) return QMainWindow::dropEvent(e);
  e->acceptProposedAction();
  if (QFileInfo(f).suffix().toLower() == QStringLiteral("csv"))
    importReferenceCsv(f);
  else if (confirmDiscard())
    openScenario(f);
}

void MainWindow::openInitialScenario() {
  const QString last = lastScenario();
  if (!openScenario(last)) openScenario(QStringLiteral("mpc-circle"));
}

namespace {
/// What a constrained E-SSPC keeps within bounds, for the plots (docs/model.md §13.6).
std::vector<PlotPanel::Bound> constraintBounds(const Scenario& sc) {
  std::vector<PlotPanel::Bound> out;
  const bool nmpc = sc.controller == ControllerType::kNmpc;
  const MpcConstraints& k = nmpc ? sc.nmpc.constraints : sc.mpc.constraints;
  if ((sc.controller != ControllerType::kMpc && !nmpc) || !k.enabled) return out;
  if (nmpc) {
    // The NMPC bounds the flown angles themselves (the plots of phi and theta) and keeps the
    // rotor limits always; its floor is hard.
    if (std::isfinite(k.tilt_rad)) {
      const QString label = QObject::tr("tilt bound ±%1 rad").arg(k.tilt_rad);
      out.push_back({QStringLiteral("phi"), -k.tilt_rad, k.tilt_rad, label});
      out.push_back({QStringLiteral("theta"), -k.tilt_rad, k.tilt_rad, label});
    }
    if (std::isfinite(k.z_min_m))
      out.push_back({QStringLiteral("z"), k.z_min_m, std::numeric_limits<double>::infinity(),
                     QObject::tr("z_min")});
    return out;
  }
  if (std::isfinite(k.tilt_rad)) {
    const QString label = QObject::tr("tilt bound ±%1 rad").arg(k.tilt_rad);
    out.push_back({QStringLiteral("phi_ref"), -k.tilt_rad, k.tilt_rad, label});
    out.push_back({QStringLiteral("theta_ref"), -k.tilt_rad, k.tilt_rad, label});
  }
  if (k.thrust == ThrustBound::kRotorLimits) {
    const VehicleParams& v = sc.vehicle;
    out.push_back({QStringLiteral("U1"), 4 * v.thrust_coeff * v.omega_min_radps * v.omega_min_radps,
                   4 * v.thrust_coeff * v.omega_max_radps * v.omega_max_radps,
                   QObject::tr("U1 bounds")});
  }
  if (std::isfinite(k.z_min_m))
    out.push_back({QStringLiteral("z"), k.z_min_m, std::numeric_limits<double>::infinity(),
                   QObject::tr("z_min (soft)")});
  return out;
}

bool sameBounds(const std::vector<PlotPanel::Bound>& a, const std::vector<PlotPanel::Bound>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a[i].key != b[i].key || a[i].lo != b[i].lo || a[i].hi != b[i].hi) return false;
  return true;
}
}  // namespace

void MainWindow::updateBounds(const Scenario& sc) {
  std::vector<PlotPanel::Bound> b = constraintBounds(sc);
  if (!sameBounds(b, plots_->bounds())) plots_->setBounds(std::move(b));
}

void MainWindow::loadIntoWorker(const Scenario& sc) {
  const long generation = ++load_generation_;
  toWorker([w = worker_, sc, generation] { w->load(sc, generation); });
}

void MainWindow::onScenarioReplaced() {
  const Scenario sc = model_.scenario();
  updateBounds(sc);
  dropRepaint();  // rows of the run replaced
  store_.clear();
  run_metrics_.reset();
  plots_->clear(sc);
  scene_->clear(sc);
  divergence_marked_ = false;
  started_ = false;
  status_ = WorkerStatus{};
  predictions_.clear();
  showPredictionAt(std::nan(""));
  loadIntoWorker(sc);
  analysis_stale_ = true;
  if (analysis_dock_->isVisible()) analysis_timer_.start();
  scenario_panel_->refreshAll();
  vehicle_panel_->refreshAll();
  controller_panel_->refreshAll();
  disturbance_panel_->refreshAll();
  updateTitle();
  updateStatusBar();
}

void MainWindow::onValueChanged(const QString& path) {
  // A what-if run is requested first: the worker flies it on the other core while this thread
  // brings the editors in step below (measured: 1 ms off the what-if's critical path, the
  // editors' refresh; on a machine where both threads share one core it gains nothing).
  if (instant_) requestInstantRun();
  // Keep every editor in step (undo/redo change values behind their back).
  scenario_panel_->refreshAll();
  vehicle_panel_->refreshAll();
  controller_panel_->refreshAll();
  disturbance_panel_->refreshAll();
  const Scenario sc = model_.scenario();
  updateBounds(sc);
  analysis_stale_ = true;
  if (analysis_dock_->isVisible()) analysis_timer_.start();
  if (instant_) return;  // requested above
  if (!started_) {
    // Not started yet: the run simply starts from the new description.
    dropRepaint();
    store_.clear();
    run_metrics_.reset();
    plots_->clear(sc);
    scene_->clear(sc);
    loadIntoWorker(sc);
  } else if (runEnded()) {
    statusBar()->showMessage(
        tr("%1 changed; the run has ended: press Reset (Ctrl+R) to fly again with it").arg(path),
        6000);
  } else {
    toWorker([w = worker_, sc] { w->update(sc); });
    if (path.startsWith(QStringLiteral("reference."))) scene_->setReference(sc);
    statusBar()->showMessage(tr("%1 changed: applied at the next controller sample").arg(path),
                             3000);
  }
}

bool MainWindow::pinCurrentRun(const QString& name) {
  settleRepaint();  // every row taken so far, with the status they came with
  if (store_.samples().empty()) {
    statusBar()->showMessage(tr("Nothing to pin yet: run the scenario first"), 4000);
    return false;
  }
  static const QColor palette[] = {QColor(0x8c, 0x56, 0x4b), QColor(0xe3, 0x77, 0xc2),
                                   QColor(0x7f, 0x7f, 0x7f), QColor(0xbc, 0xbd, 0x22),
                                   QColor(0x17, 0xbe, 0xcf), QColor(0xff, 0x7f, 0x0e)};
  if (!status_.scenario) return false;
  PinnedRun p;
  p.name = name.isEmpty() ? tr("run %1").arg(++pin_counter_) : name;
  p.color = palette[pinned_.size() % (sizeof(palette) / sizeof(palette[0]))];
  // The run's own description: the one in force at its end (live edits included).
  p.scenario = *status_.current;
  p.samples = store_.samples();
  p.summary = summarizeSamples(*status_.scenario, p.samples);
  p.rotor_hits = status_.rotor_clamp_count;
  pinned_.push_back(std::move(p));
  compare_dock_->show();
  applyOverlays();
  refreshComparison();
  statusBar()->showMessage(tr("Pinned as \"%1\"").arg(pinned_.back().name), 3000);
  return true;
}

void MainWindow::unpinLast() {
  if (pinned_.empty()) return;
  pinned_.pop_back();
  applyOverlays();
  refreshComparison();
}

void MainWindow::clearPins() {
  pinned_.clear();
  applyOverlays();
  refreshComparison();
}

void MainWindow::applyOverlays() {
  std::vector<PlotPanel::Overlay> plots;
  std::vector<std::pair<std::vector<QVector3D>, QColor>> paths;
  for (const PinnedRun& p : pinned_) {
    plots.push_back({p.name, p.color, &p.samples});
    std::vector<QVector3D> pts;
    const std::size_t stride =
        std::max<std::size_t>(1, p.samples.size() / scene_->pathBudget() + 1);
    for (std::size_t i = 0; i < p.samples.size(); i += stride)
      pts.emplace_back(static_cast<float>(p.samples[i].s[ix::x]),
                       static_cast<float>(p.samples[i].s[ix::y]),
                       static_cast<float>(p.samples[i].s[ix::z]));
    paths.emplace_back(std::move(pts), p.color);
  }
  plots_->setOverlays(plots);
  scene_->setOverlays(paths);
}

void MainWindow::refreshComparison() {
  comparison_clock_.start();
  PinnedRun current;
  const bool have = status_.scenario && !store_.samples().empty();
  current.name = runEnded() ? tr("current") : tr("current (partial)");
  current.color = palette().color(QPalette::WindowText);
  if (have) {
    current.scenario = *status_.current;
    // Accumulated as the store grew (a staged what-if run) or summarised now: the same sums.
    const bool accumulated =
        run_metrics_ && run_metrics_->count() == static_cast<long>(store_.samples().size());
    current.summary = accumulated ? run_metrics_->summary()
                                  : summarizeSamples(*status_.scenario, store_.samples());
  }
  current.rotor_hits = status_.rotor_clamp_count;
  compare_->show(have ? &current : nullptr, pinned_);
  comparison_has_current_ = have;
}

QString MainWindow::exportPinnedCsv(const QString& path) {
  QString error;
  if (pinned_.empty()) {
    error = tr("no run is pinned (Run → Pin run for comparison)");
  } else {
    error = q(writeFileAtomic(path.toStdString(), pinnedRunsToCsv(pinned_)));
  }
  if (!error.isEmpty())
    showError(tr("Export of the pinned runs failed"), tr("File: %1\n\n%2").arg(path, error));
  return error;
}

SweepDialog* MainWindow::sweepDialog() {
  if (!sweep_) {
    sweep_ = new SweepDialog(&model_, this);
    connect(sweep_, &SweepDialog::pointLoaded, this, &MainWindow::showRunOfCurrentValues);
  }
  return sweep_;
}

LearnDialog* MainWindow::learnDialog() {
  if (!learn_) learn_ = new LearnDialog(&model_, this);
  return learn_;
}

MonteCarloDialog* MainWindow::monteCarloDialog() {
  if (!montecarlo_) {
    montecarlo_ = new MonteCarloDialog(&model_, this);
    connect(montecarlo_, &MonteCarloDialog::runLoaded, this, &MainWindow::showRunOfCurrentValues);
    connect(montecarlo_, &MonteCarloDialog::envelopeChanged, plots_, &PlotPanel::setEnvelope);
  }
  return montecarlo_;
}

TuningDialog* MainWindow::tuningDialog() {
  if (!tuning_) {
    tuning_ = new TuningDialog(&model_, this);
    connect(tuning_, &TuningDialog::applied, this, &MainWindow::showRunOfCurrentValues);
  }
  return tuning_;
}

void MainWindow::showRunOfCurrentValues() {
  started_ = true;  // later edits go to this run as live changes, or wait for Reset
  requestInstantRun();
}

void MainWindow::setInstant(bool on) {
  instant_ = on;
  if (instant_act_->isChecked() != on) instant_act_->setChecked(on);
  if (on) {
    requestInstantRun();
  } else {
    resetRun();
  }
}

void MainWindow::requestInstantRun() {
  const long gen = ++instant_gen_;
  worker_->requestGeneration(gen);  // marks queued and running older requests stale at once
  const Scenario sc = model_.scenario();
  // The key of a flight ahead (~0.1 ms of JSON), so that the worker does not build it again.
  std::string key = worker_->flyAheadOn() ? FlightAhead::key(sc) : std::string();
  toWorker([w = worker_, sc, gen, key] { w->runInstant(sc, gen, key); });
  // The value the gesture in progress gives next, if its editor named one: flown ahead while
  // the worker flies this one (flight_ahead.h). Built after the request is on its way.
  std::optional<Scenario> next;
  if (const auto& hint = model_.nextEditHint(); hint && worker_->flyAheadOn()) {
    try {
      next = applyChanges(sc, {*hint}, "what-if ahead");
    } catch (const InputError&) {
      // The next step would be refused (out of range): nothing to fly.
    }
  }
  worker_->flyAhead(key, next);
}

void MainWindow::run() {
  started_ = true;
  toWorker([w = worker_] { w->start(); });
}
void MainWindow::pause() {
  toWorker([w = worker_] { w->pause(); });
}
void MainWindow::stepOnce() {
  started_ = true;
  toWorker([w = worker_] { w->step(); });
}
void MainWindow::resetRun() {
  // Start over from t = 0 with the current description (structural edits take effect here).
  onScenarioReplaced();
}
void MainWindow::setPacing(double factor) {
  pacing_factor_ = factor;
  for (int i = 0; i < pacing_->count(); ++i)
    if (pacing_->itemData(i).toDouble() == factor) pacing_->setCurrentIndex(i);
  toWorker([w = worker_, factor] { w->setPacing(factor); });
}
void MainWindow::stopAt(double t) {
  toWorker([w = worker_, t] { w->setStopAt(t); });
}

void MainWindow::onSamplesReady() {
  if (instant_) {
    repaintNow();  // a what-if run arrives whole: draw it at once
    return;
  }
  // The worker signals once until its rows are taken: a repaint still in slices takes them
  // when it is done (finishRepaint), should the timer fire before that.
  rows_waiting_ = true;
  if (!repaint_.isActive()) repaint_.start();
}

namespace {
/// The rows a run of `sc` logs on its grid, and one for a last row off it: what a history is
/// sized for when the run begins (SampleStore::prepare).
std::size_t expectedRows(const Scenario& sc) {
  return static_cast<std::size_t>(std::min(loggedRows(sc.duration_s, sc.log_interval_s),
                                           static_cast<double>(SampleStore::kDefaultCap))) +
         1;
}
}  // namespace

void MainWindow::onStagedReady() {
  worker_->takeStaged(staged_take_);
  if (staged_take_.generation < 0 || staged_take_.rows.empty()) return;  // none being flown
  if (staged_take_.load_generation < load_generation_) return;  // of a replaced description
  if (staged_take_.generation != staged_gen_) {
    // The first rows of another what-if run: what was staged of an earlier one goes.
    staged_gen_ = staged_take_.generation;
    staged_store_.prepare(expectedRows(*staged_take_.scenario));
    staged_metrics_.emplace(*staged_take_.scenario);
    plots_->stageBegin();
  }
  for (const Sample& s : staged_take_.rows) {
    staged_store_.append(s);
    staged_metrics_->add(s);
  }
  plots_->stageAppend(staged_take_.rows);
}

void MainWindow::repaintNow() {
  settleRepaint();
  takeBatch();
  feed(batch_.size());
  finishRepaint();
}

void MainWindow::repaintSlice() {
  // The timer's repaint: the rows in slices of ~kSliceMs, the event loop running between them
  // (input, timers, paints), then one draw. A repaint still in slices when the timer fires
  // again goes on with its next slice; the next take waits for its draw.
  const bool continued = taking_;
  QElapsedTimer slice;
  slice.start();
  if (!taking_) takeBatch();
  if (rows_per_slice_ > 0) {
    feed(rows_per_slice_);
  } else {
    do
      feed(kRowsPerCheck);
    while (fed_ < batch_.size() && slice.nsecsElapsed() < kSliceMs * 1e6);
  }
  if (fed_ < batch_.size()) {
    if (!continued) ++sliced_repaints_;
    slice_.start();
    return;
  }
  finishRepaint();
}

void MainWindow::settleRepaint() {
  if (!taking_) return;
  feed(batch_.size());
  finishRepaint();
}

void MainWindow::dropRepaint() {
  taking_ = false;
  slice_.stop();
  batch_.clear();
  taken_preds_.clear();
}

void MainWindow::takeBatch() {
  // The batch's vector goes back to the worker at the next take (the two swap): the worker
  // writes its next rows into memory already mapped, not into a fresh block (every new 4 KiB
  // page is a page fault, ~8 us on a virtual machine: ~0.8 us a row). Not kept when a run
  // that arrived whole made it large (a 1-hour what-if is ~140 MB): see finishRepaint.
  std::vector<Sample>& batch = batch_;
  batch.clear();
  // Room for twice the last take (at least 8 192 rows, 3 MiB): the worker fills this vector
  // under its lock after the swap, and a regrowth there copied its rows into fresh memory under
  // the lock (the window's take waited ~11 ms for it early in a 1-hour run at maximum speed).
  // Reserving touches no page; the worker's writes fault them in a publish at a time.
  const std::size_t want =
      std::min(kKeptBatchRows, std::max<std::size_t>(8192, 2 * last_take_rows_));
  if (batch.capacity() < want) batch.reserve(want);
  taken_preds_.clear();
  worker_->take(batch, status_, taken_preds_);
  if (status_.load_generation < load_generation_) {
    // Taken before the worker loaded the new description: a replaced run's last status and
    // rows (a status reverting to the previous run's "finished at 2 s" showed its metrics as
    // the new run's). Dropped; the new run's first take starts it.
    batch.clear();
    taken_preds_.clear();
    status_ = WorkerStatus{};
  }
  last_take_rows_ = batch.size();
  rows_waiting_ = false;
  taking_ = true;
  fed_ = 0;
  bool new_run = false;
  std::size_t first_row = 0;  // rows of the batch already stored and decimated (staged)
  if (status_.run_id != shown_run_id_ && status_.scenario) {
    new_run = true;
    predictions_.clear();
    // A new run (load, reset or what-if): start the history, plots and path afresh, from the
    // run's own description (the editor may already hold a newer one).
    shown_run_id_ = status_.run_id;
    const Scenario& sc = *status_.scenario;
    // A what-if run arrives whole; what was staged of it while it was flown is a prefix of
    // its batch (checked by the last staged row's time), and only the rest is fed below.
    const std::vector<Sample>& staged = staged_store_.samples();
    const bool use_staged = status_.instant_generation >= 0 &&
                            status_.instant_generation == staged_gen_ && !staged.empty() &&
                            staged_store_.fullResolution() && staged.size() <= batch.size() &&
                            staged.back().t == batch[staged.size() - 1].t;
    plots_->clear(sc);
    run_metrics_.reset();
    if (use_staged) {
      std::swap(store_, staged_store_);
      run_metrics_ = std::move(staged_metrics_);
      first_row = store_.samples().size();
      staged_rows_adopted_ += static_cast<long>(first_row);
      if (!plots_->adoptStaged()) plots_->append(store_.samples());  // the arrangement changed
    }
    if (use_staged || staged_gen_ <= status_.instant_generation) {
      // Done with (or older than this run: never to be shown). A newer what-if run's staging,
      // begun before this repaint, stays. The store of the run shown before keeps its memory
      // for the next staging, unless a much longer run sized it (a 1-hour history is ~140 MB).
      if (staged_store_.capacity() > 2 * batch.size() + 16384) staged_store_ = SampleStore();
      staged_store_.clear();
      staged_metrics_.reset();
      staged_gen_ = -1;
    }
    if (!use_staged) {
      store_.prepare(expectedRows(sc));
      // The metrics accumulate as the rows are stored, so that the comparison's refresh once
      // a second does not sum the whole history again (20 ms near the end of a 1-hour run).
      run_metrics_.emplace(sc);
    }
    scene_->clear(sc);
    divergence_marked_ = false;
    comparison_fresh_ = false;
    shown_rejection_.clear();
    // The table shows this run (partial) from its start; a what-if run arrives whole, and
    // its table is filled once, below.
    if (status_.instant_generation < 0 || !runEnded()) refreshComparison();
  }
  if (status_.instant_generation >= 0) {
    shown_instant_gen_ = status_.instant_generation;
    if (new_run) ++instant_runs_drawn_;
  }
  first_row_ = first_row;
  taken_new_run_ = new_run;
}

void MainWindow::feed(std::size_t max_rows) {
  // The next rows of the batch: into the history and the run's metrics (those after the staged
  // prefix), the plots' decimators, and the 3D path (every row: the scene was cleared).
  const std::size_t end = std::min(batch_.size(), fed_ + max_rows);
  const std::span<const Sample> all(batch_);
  const std::size_t from = std::max(fed_, first_row_);
  if (end > from) {
    const std::span<const Sample> rows = all.subspan(from, end - from);
    for (const Sample& s : rows) {
      store_.append(s);
      if (run_metrics_) run_metrics_->add(s);
    }
    plots_->append(rows);
  }
  if (end > fed_) scene_->append(all.subspan(fed_, end - fed_));
  fed_ = end;
}

void MainWindow::finishRepaint() {
  taking_ = false;
  slice_.stop();
  const bool new_run = taken_new_run_;
  // A what-if run (it arrives whole) leaves the Solver tab to analysis_run_timer_, after its
  // plots: the tab shows the newest run at most 50 ms later, and a drag is not slowed by it.
  const bool whole_what_if = status_.instant_generation >= 0 && runEnded();
  std::vector<MpcPrediction>& preds = taken_preds_;
  const std::vector<Sample>& batch = batch_;
  const bool new_predictions = !preds.empty();
  predictions_.insert(predictions_.end(), std::make_move_iterator(preds.begin()),
                      std::make_move_iterator(preds.end()));
  if (new_predictions || new_run) {
    // The newest while the run goes on (or a what-if arrived whole): the replay cursor moves it.
    shown_prediction_ = nullptr;
    showPredictionAt(std::nan(""));
    if (!whole_what_if) updateAnalysisRun(new_run || runEnded());
  }
  if (status_.status == RunStatus::kDiverged && !divergence_marked_) {
    divergence_marked_ = true;
    plots_->markDivergence(status_.t, q(status_.reason));
  }
  plots_->redraw();
  scene_->redraw();
  if (runEnded() && !comparison_fresh_) {
    comparison_fresh_ = true;
    refreshComparison();
    if (whole_what_if) {
      if (analysis_dock_->isVisible() && !analysis_run_timer_.isActive())
        analysis_run_timer_.start();
    } else {
      updateAnalysisRun(true);  // the whole run, whatever the throttle held back
    }
  } else if (!runEnded() && !batch.empty() &&
             (!comparison_has_current_ || comparison_clock_.elapsed() > 1000)) {
    refreshComparison();  // the running run's metrics so far, marked partial, once a second
  }
  if (!status_.rejected.empty() && status_.rejected != shown_rejection_) {
    shown_rejection_ = status_.rejected;
    statusBar()->showMessage(
        tr("Not applied during the run (press Reset): %1").arg(q(status_.rejected)), 8000);
  }
  updateStatusBar();
  updateReplayControls();
  if (batch_.capacity() > kKeptBatchRows) std::vector<Sample>().swap(batch_);
  if (rows_waiting_ && !repaint_.isActive()) repaint_.start();
}

void MainWindow::buildReplay() {
  // A time slider for a finished or paused run, beside the transport: it moves one cursor
  // through every plot and poses the vehicle from the stored history (no re-simulation). The
  // crosshair of a plot and this slider are the same cursor.
  QToolBar* tb = addToolBar(tr("Replay"));
  tb->setObjectName(QStringLiteral("replayToolbar"));
  replay_play_ = tb->addAction(style()->standardIcon(QStyle::SP_MediaPlay), tr("Replay"));
  replay_play_->setCheckable(true);
  replay_play_->setToolTip(tr("Play the stored run from the cursor (at the chosen pacing)"));
  connect(replay_play_, &QAction::toggled, this, [this](bool on) { playReplay(on); });
  replay_slider_ = new QSlider(Qt::Horizontal, tb);
  replay_slider_->setObjectName(QStringLiteral("replaySlider"));
  replay_slider_->setMinimumWidth(120);
  replay_slider_->setMaximumWidth(320);
  replay_slider_->setToolTip(tr("Replay: drag through the finished or paused run"));
  tb->addWidget(replay_slider_);
  replay_label_ = new QLabel(tb);
  replay_label_->setMinimumWidth(70);
  tb->addWidget(replay_label_);
  connect(replay_slider_, &QSlider::valueChanged, this, [this](int i) {
    const auto& smp = store_.samples();
    if (i >= 0 && static_cast<std::size_t>(i) < smp.size()) setReplayTime(smp[i].t);
  });
  connect(plots_, &PlotPanel::crosshairMoved, this, [this](double t) {
    if (!status_.running) setReplayTime(t);
  });
  replay_timer_.setInterval(33);
  connect(&replay_timer_, &QTimer::timeout, this, [this] {
    const auto& smp = store_.samples();
    if (smp.empty() || status_.running) {
      replay_play_->setChecked(false);
      return;
    }
    const double speed = pacing_factor_ > 0 ? pacing_factor_ : 10.0;
    const double dt = replay_clock_.restart() * 1e-3 * speed;
    const double next =
        std::min((std::isnan(replay_t_) ? smp.front().t : replay_t_) + dt, smp.back().t);
    setReplayTime(next);
    if (next >= smp.back().t) replay_play_->setChecked(false);
  });
  updateReplayControls();
}

void MainWindow::updateReplayControls() {
  const bool can = !status_.running && !store_.samples().empty();
  replay_slider_->setEnabled(can);
  replay_play_->setEnabled(can);
  {
    const QSignalBlocker b(replay_slider_);
    replay_slider_->setRange(0, std::max(0, static_cast<int>(store_.samples().size()) - 1));
    if (!can || std::isnan(replay_t_)) replay_slider_->setValue(replay_slider_->maximum());
  }
  if (status_.running) {
    replay_t_ = std::nan("");
    replay_label_->clear();
    plots_->showCursorAt(std::nan(""), false);
  }
}

bool MainWindow::setReplayTime(double t) {
  const auto& smp = store_.samples();
  if (status_.running || smp.empty()) return false;
  const std::size_t i = store_.nearest(t);
  replay_t_ = smp[i].t;
  {
    const QSignalBlocker b(replay_slider_);
    replay_slider_->setValue(static_cast<int>(i));
  }
  replay_label_->setText(QStringLiteral("t = %1 s").arg(replay_t_, 0, 'f', 2));
  plots_->showCursorAt(replay_t_, true);
  scene_->showPose(smp[i].s);
  showPredictionAt(replay_t_);
  return true;
}

bool MainWindow::showDock(const QString& name) {
  const std::pair<const char*, QDockWidget*> docks[] = {
      {"scenario", scenario_dock_},     {"vehicle", vehicle_dock_},
      {"controller", controller_dock_}, {"disturbances", disturbance_dock_},
      {"signals", signals_dock_},       {"3d", scene_dock_},
      {"analysis", analysis_dock_},     {"compare", compare_dock_}};
  for (const auto& [n, d] : docks)
    if (name == QLatin1String(n)) {
      d->show();
      d->raise();
      return true;
    }
  return false;
}

void MainWindow::showPredictionAt(double t) {
  // The last MPC sample at or before t (they are in time order); the newest for NaN.
  const MpcPrediction* p = nullptr;
  if (!predictions_.empty()) {
    if (std::isnan(t)) {
      p = &predictions_.back();
    } else {
      auto it = std::upper_bound(predictions_.begin(), predictions_.end(), t + 1e-9,
                                 [](double v, const MpcPrediction& q) { return v < q.t; });
      if (it != predictions_.begin()) p = &*(it - 1);
    }
  }
  shown_prediction_ = p;
  const double dt = status_.current ? status_.current->mpc.dt_s : model_.scenario().mpc.dt_s;
  plots_->setPrediction(p, dt);
  scene_->setPrediction(p ? &p->pos_m : nullptr);
}

void MainWindow::setPredictionShown(bool on) {
  if (prediction_act_ && prediction_act_->isChecked() != on) prediction_act_->setChecked(on);
  plots_->setPredictionShown(on);
  scene_->setPredictionShown(on);
  if (persist_layout_) QSettings().setValue(QStringLiteral("view/prediction"), on);
}

void MainWindow::refreshAnalysis() {
  analysis_timer_.stop();
  analysis_->setScenario(model_.scenario());
  analysis_stale_ = false;
}

void MainWindow::updateAnalysisRun(bool force) {
  if (!analysis_dock_->isVisible()) return;
  if (!force && analysis_run_clock_.isValid() && analysis_run_clock_.elapsed() < 500) return;
  analysis_run_clock_.start();
  const bool constrained = status_.current && status_.current->mpc.constraints.enabled;
  analysis_->setRun(predictions_, constrained);
}

void MainWindow::playReplay(bool on) {
  if (on && (status_.running || store_.samples().empty())) on = false;
  if (replay_play_->isChecked() != on) {
    const QSignalBlocker b(replay_play_);
    replay_play_->setChecked(on);
  }
  if (!on) {
    replay_timer_.stop();
    return;
  }
  const auto& smp = store_.samples();
  if (std::isnan(replay_t_) || replay_t_ >= smp.back().t) setReplayTime(smp.front().t);
  replay_clock_.start();
  replay_timer_.start();
}

QString MainWindow::statusText() const {
  if (status_.status == RunStatus::kDiverged)
    return tr("diverged at t = %1 s: %2").arg(status_.t, 0, 'f', 2).arg(q(status_.reason));
  if (status_.status == RunStatus::kFinished) return tr("finished");
  if (status_.running) return tr("running");
  return status_.t > 0 ? tr("paused") : tr("ready");
}

void MainWindow::updateStatusBar() {
  // The run's own description; before the first batch of a run, the editor's.
  const Scenario& run = status_.scenario ? *status_.scenario : model_.scenario();
  state_label_->setText(statusText());
  state_label_->setToolTip(statusText());
  state_label_->setStyleSheet(status_.status == RunStatus::kDiverged
                                  ? QStringLiteral("color: #c00; font-weight: bold;")
                                  : QString());
  time_label_->setText(
      tr("t = %1 / %2 s").arg(status_.t, 0, 'f', 2).arg(run.duration_s, 0, 'g', 6));
  rtf_label_->setText(status_.realtime_factor > 0
                          ? tr("%1× real time").arg(status_.realtime_factor, 0, 'f', 1)
                          : tr("—× real time"));
  mpc_label_->setText(run.controller == ControllerType::kMpc
                          ? tr("MPC solve %1 µs").arg(status_.last_mpc_us, 0, 'f', 2)
                      : run.controller == ControllerType::kNmpc
                          ? tr("NMPC sample %1 µs").arg(status_.last_mpc_us, 0, 'f', 1)
                          : QString());
  run_act_->setEnabled(!runEnded() && !status_.running);
  pause_act_->setEnabled(status_.running);
  step_act_->setEnabled(!runEnded());
}

void MainWindow::updateTitle() {
  setWindowTitle(QStringLiteral("QuadTrack — %1[*]").arg(model_.displayName()));
  setWindowModified(model_.isDirty());
}

QString MainWindow::exportCsv(const QString& path) {
  settleRepaint();  // every row taken so far
  QString error;
  if (store_.samples().empty()) {
    // A header alone would replace what the file held with nothing the user asked for.
    error =
        tr("there is no run to export yet: Run or Single step first (the file was not written)");
  } else if (!store_.fullResolution()) {
    error = tr("this run is longer than the %1 rows kept at full resolution, so the GUI holds only "
               "every %2th row; run it headless for the full CSV (quadtrack --headless --csv)")
                .arg(store_.cap())
                .arg(store_.stride());
  } else {
    // The columns of the run's description, its events and any live edit since (output.h):
    // the thesis's 27 for its runs, as the headless CSV.
    CsvColumns cols;
    if (status_.scenario) cols = CsvColumns::forRun(*status_.scenario);
    if (status_.current) cols = cols | CsvColumns::forRun(*status_.current);
    error = q(writeFileAtomic(path.toStdString(), samplesToCsv(store_.samples(), cols)));
  }
  if (!error.isEmpty()) showError(tr("CSV export failed"), tr("File: %1\n\n%2").arg(path, error));
  return error;
}

QString MainWindow::exportPlot(int chart, const QString& path) {
  const QString error = plots_->exportTo(chart, path);
  if (!error.isEmpty()) showError(tr("Plot export failed"), tr("File: %1\n\n%2").arg(path, error));
  return error;
}

void MainWindow::exportPlotsInteractive(int chart) {
  const QString base = model_.displayName() + (chart < 0 ? QStringLiteral("-plots")
                                                         : QStringLiteral("-plot%1").arg(chart));
  const QString f = askSave(tr("Export plots"), base + QStringLiteral(".png"),
                            tr("PNG (*.png);;SVG (*.svg);;PDF (*.pdf)"));
  if (!f.isEmpty()) exportPlot(chart, f);
}

QString MainWindow::export3d(const QString& path) {
  const QString error = scene_->exportPng(path);
  if (!error.isEmpty()) showError(tr("3D export failed"), tr("File: %1\n\n%2").arg(path, error));
  return error;
}

QString MainWindow::exportReport(const QString& dir) {
  // Flown afresh (one run at full speed, like the headless report), so the report carries the
  // description it ran and not a run that live edits changed on the way.
  ReportOptions o;
  o.version = QApplication::applicationVersion().toStdString();
  o.commit = "see quadtrack --version";
  o.generated = QDateTime::currentDateTimeUtc()
                    .toString(QStringLiteral("yyyy-MM-dd HH:mm 'UTC'"))
                    .toStdString();
  QString error;
  QApplication::setOverrideCursor(Qt::WaitCursor);
  try {
    const Report r = scenarioReport(model_.scenario(), model_.displayName().toStdString(), o);
    error = q(writeReport(r, dir.toStdString()));
  } catch (const InputError& e) {
    error = q(e.issues().front().message());
  }
  QApplication::restoreOverrideCursor();
  if (!error.isEmpty()) {
    showError(tr("Report export failed"), tr("Folder: %1\n\n%2").arg(dir, error));
    return error;
  }
  statusBar()->showMessage(
      tr("Report written: %1").arg(QDir(dir).filePath(QStringLiteral("report.html"))), 8000);
  return {};
}

QString MainWindow::saveScenario(const QString& path) {
  const QString error = q(writeFileAtomic(path.toStdString(), scenarioToJson(model_.scenario())));
  if (!error.isEmpty()) {
    showError(tr("Save failed"), tr("File: %1\n\n%2").arg(path, error));
    return error;
  }
  model_.markSaved(QFileInfo(path).absoluteFilePath());
  QSettings().setValue(QStringLiteral("lastScenario"), QFileInfo(path).absoluteFilePath());
  addRecent(QFileInfo(path).absoluteFilePath());
  updateTitle();
  return {};
}

void MainWindow::addRecent(const QString& path) {
  QSettings s;
  QStringList list = s.value(QStringLiteral("recentFiles")).toStringList();
  list.removeAll(path);
  list.prepend(path);
  while (list.size() > kMaxRecent)
    list.removeLast();
  s.setValue(QStringLiteral("recentFiles"), list);
  rebuildRecentMenu();
}

void MainWindow::rebuildRecentMenu() {
  recent_menu_->clear();
  const QStringList list = QSettings().value(QStringLiteral("recentFiles")).toStringList();
  for (const QString& f : list)
    recent_menu_->addAction(f, this, [this, f] {
      if (confirmDiscard()) openScenario(f);
    });
  recent_menu_->setEnabled(!list.isEmpty());
}

bool MainWindow::askDiscard() {
  if (!model_.isDirty()) return true;
  const auto answer = QMessageBox::question(
      this, tr("Unsaved changes"),
      tr("The scenario \"%1\" has unsaved changes. Save them first?").arg(model_.displayName()),
      QMessageBox::Save | QMessageBox::Discard | QMessageBox::Cancel, QMessageBox::Save);
  if (answer == QMessageBox::Cancel) return false;
  if (answer == QMessageBox::Discard) return true;
  QString f = model_.filePath();
  if (f.isEmpty())
    f = askSave(tr("Save scenario"), model_.displayName() + QStringLiteral(".json"),
                tr("Scenario (*.json)"));
  return !f.isEmpty() && saveScenario(f).isEmpty();
}

void MainWindow::showError(const QString& title, const QString& text) {
  if (errorSink) errorSink(title, text);
}

void MainWindow::closeEvent(QCloseEvent* e) {
  if (!confirmDiscard()) {
    e->ignore();
    return;
  }
  if (persist_layout_) {
    QSettings s;
    s.setValue(layoutKey(QStringLiteral("geometry")), saveGeometry());
    s.setValue(layoutKey(QStringLiteral("state")), saveState());
  }
  e->accept();
}

namespace {
/// The palette and style the application started with: "follow the system" and "light" (when
/// the system is light) go back to them.
struct StartupLook {
  QPalette palette;
  QString style;
  bool dark;
};
const StartupLook& startupLook() {
  static const StartupLook look = [] {
    StartupLook l{QApplication::palette(), QApplication::style()->name(), false};
    l.dark = l.palette.color(QPalette::Window).lightness() < 128;
    return l;
  }();
  return look;
}
QPalette darkPalette() {
  QPalette p;
  const QColor window(0x2b, 0x2e, 0x33), base(0x1f, 0x22, 0x26), text(0xe6, 0xe6, 0xe6);
  p.setColor(QPalette::Window, window);
  p.setColor(QPalette::WindowText, text);
  p.setColor(QPalette::Base, base);
  p.setColor(QPalette::AlternateBase, window);
  p.setColor(QPalette::ToolTipBase, base);
  p.setColor(QPalette::ToolTipText, text);
  p.setColor(QPalette::Text, text);
  p.setColor(QPalette::Button, window);
  p.setColor(QPalette::ButtonText, text);
  p.setColor(QPalette::BrightText, Qt::red);
  p.setColor(QPalette::Link, QColor(0x5a, 0xa9, 0xff));
  p.setColor(QPalette::Highlight, QColor(0x2f, 0x7f, 0xd8));
  p.setColor(QPalette::HighlightedText, Qt::white);
  p.setColor(QPalette::PlaceholderText, QColor(0x90, 0x90, 0x90));
  for (auto role : {QPalette::WindowText, QPalette::Text, QPalette::ButtonText})
    p.setColor(QPalette::Disabled, role, QColor(0x7a, 0x7a, 0x7a));
  return p;
}
}  // namespace

bool MainWindow::darkInUse() const {
  return theme_ == Theme::kDark || (theme_ == Theme::kSystem && startupLook().dark);
}

void MainWindow::setTheme(Theme t) {
  const StartupLook& look = startupLook();
  theme_ = t;
  const bool dark = darkInUse();
  auto style = [](const QString& name) {
    if (QApplication::style()->name().compare(name, Qt::CaseInsensitive) != 0)
      QApplication::setStyle(name);
  };
  if (dark && !look.dark) {
    style(QStringLiteral("Fusion"));  // a style that honours the palette
    QApplication::setPalette(darkPalette());
  } else if (!dark && look.dark) {
    style(QStringLiteral("Fusion"));
    QApplication::setPalette(QApplication::style()->standardPalette());
  } else {
    style(look.style);
    QApplication::setPalette(look.palette);
  }
  plots_->setDark(dark);
  scene_->setDark(dark);
  analysis_->setDark(dark);
  for (QAction* a : theme_group_ ? theme_group_->actions() : QList<QAction*>())
    a->setChecked(a->data().toInt() == static_cast<int>(t));
  QSettings().setValue(QStringLiteral("view/theme"), static_cast<int>(t));
}

void MainWindow::resetLayout(QSize size) {
  restoreState(default_state_);
  for (QDockWidget* d : findChildren<QDockWidget*>())
    if (d->isFloating()) d->setFloating(false);
  scenario_dock_->raise();
  if (pinned_.empty()) compare_dock_->hide();
  placeDocksFor(size.isValid() ? size : defaultSize());
}

int MainWindow::editorTabsWidth() const {
  // A tab bar like the one QMainWindow makes for the tabified editors (tabs below, this
  // window's style and font), with the titles whole.
  QTabBar probe;
  probe.setFont(font());
  probe.setShape(QTabBar::RoundedSouth);
  probe.setElideMode(Qt::ElideNone);
  probe.setDocumentMode(documentMode());
  for (const QDockWidget* d :
       {scenario_dock_, vehicle_dock_, controller_dock_, disturbance_dock_, signals_dock_})
    probe.addTab(d->windowTitle());
  return probe.sizeHint().width();
}

void MainWindow::placeDocksFor(QSize size) {
  // The 3D view: beside the plots in a wide window, under the editors otherwise, so that the
  // plots keep most of the width (at 1280 px each plot area is still > 360 px wide).
  resize(size);
  if (size.width() >= 1700) {
    addDockWidget(Qt::RightDockWidgetArea, scene_dock_);
    resizeDocks({scenario_dock_, scene_dock_}, {420, 420}, Qt::Horizontal);
  } else {
    addDockWidget(Qt::LeftDockWidgetArea, scene_dock_, Qt::Vertical);  // under the tab group
    resizeDocks({scenario_dock_, scene_dock_}, {600, 400}, Qt::Vertical);
    // The editors' column wide enough for their tab titles whole: at 1280 px the panels' own
    // width (~390 px) elided four of the five ("Disturbanc..."). At most 40 % of the window.
    const int tabs = std::min(editorTabsWidth() + 8, size.width() * 2 / 5);
    if (tabs > scenario_dock_->sizeHint().width())
      resizeDocks({scenario_dock_}, {tabs}, Qt::Horizontal);
  }
  tabifyDockWidget(scene_dock_, analysis_dock_);
  scene_dock_->raise();
}

QImage MainWindow::grabWindowImage() {
  if (QGuiApplication::platformName() == QLatin1String("offscreen")) return grab().toImage();
  return screen()->grabWindow(winId()).toImage().convertToFormat(QImage::Format_RGB32);
}

}  // namespace quadtrack::ui
