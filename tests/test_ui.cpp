// The desktop application under QT_QPA_PLATFORM=offscreen: whole runs in the real window,
// live tuning through a slider, export, undo/redo, invalid input and faults.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>
#include <QAreaSeries>
#include <QComboBox>
#include <QDir>
#include <QDockWidget>
#include <QFile>
#include <QLabel>
#include <QLegendMarker>
#include <QLineSeries>
#include <QLogValueAxis>
#include <QMenu>
#include <QMenuBar>
#include <QMimeData>
#include <QScreen>
#include <QSettings>
#include <QSignalSpy>
#include <QSlider>
#include <QStatusBar>
#include <QSurfaceFormat>
#include <QTabBar>
#include <QTemporaryDir>
#include <QTest>
#include <QToolBar>
#include <QTreeWidgetItem>
#include <QUrl>
#include <Qt3DExtras/Qt3DWindow>

#include <bit>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <numbers>
#include <sstream>

#include "allocator.h"
#include "close_on_signals.h"
#include "command_line.h"
#include "main_window.h"
#include "quadtrack/dynamics.h"
#include "quadtrack/learning.h"
#include "quadtrack/output.h"
#include "quadtrack/scenario.h"

using namespace quadtrack;
using namespace quadtrack::ui;

namespace {
/// Runs the loaded scenario at full speed to its end, pumping the event loop like a user's
/// session would (the repaint timer pulls the samples).
bool runToEnd(MainWindow& w, int timeout_ms = 120000) {
  w.setPacing(SimulationWorker::kAsFastAsPossible);
  w.run();
  QElapsedTimer clock;
  clock.start();
  while (!w.runEnded() && clock.elapsed() < timeout_ms)
    QTest::qWait(5);
  w.repaintNow();
  return w.runEnded();
}
bool waitPaused(MainWindow& w, double t, int timeout_ms = 60000) {
  QElapsedTimer clock;
  clock.start();
  while (clock.elapsed() < timeout_ms) {
    QTest::qWait(5);
    w.repaintNow();
    if (!w.status().running && w.status().t >= t - 1e-9) return true;
  }
  return false;
}
QByteArray readAll(const QString& path) {
  QFile f(path);
  return f.open(QIODevice::ReadOnly) ? f.readAll() : QByteArray();
}
struct Captured {
  QString title, text;
  int count = 0;
};
void captureErrors(MainWindow& w, Captured& c) {
  w.errorSink = [&c](const QString& title, const QString& text) {
    c.title = title;
    c.text = text;
    ++c.count;
  };
  w.confirmDiscard = [] { return true; };
}
}  // namespace

namespace {
PlotTrace* seriesNamed(PlotPanel* p, int chart, const QString& name) {
  for (PlotTrace* s : p->series(chart))
    if (s->name() == name) return s;
  return nullptr;
}
/// The legend labels chart c shows, in order.
QStringList utf8List(std::initializer_list<const char*> items) {
  QStringList out;
  for (const char* s : items)
    out << QString::fromUtf8(s);
  return out;
}
QStringList legendLabels(PlotPanel* p, int c) {
  // The legend is laid out (and its entries shown) at the next pass of the event loop.
  QCoreApplication::processEvents();
  QStringList out;
  for (QLegendMarker* m : p->chart(c)->legend()->markers())
    if (m->isVisible()) out << m->label();
  return out;
}
}  // namespace

TEST(DesktopRun, EveryPresetRunsToItsEndInTheWindow) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.resize(1400, 900);
  w.show();
  for (const std::string& name : presetNames()) {
    SCOPED_TRACE(name);
    ASSERT_TRUE(w.openScenario(QString::fromStdString(name)));
    ASSERT_TRUE(runToEnd(w));
    const Scenario sc = *preset(name);
    // The run in the window is the headless run (same core, same samples).
    Simulation headless(sc);
    headless.run();
    const std::vector<Sample>& got = w.store().samples();
    ASSERT_EQ(got.size(), headless.log().size());
    EXPECT_EQ(got.back().s, headless.log().back().s);
    EXPECT_EQ(w.status().status, RunStatus::kFinished);

    // The charts: never more points than the chart has pixel columns (the code budgets the
    // plot-area width); the last plotted point is the final state.
    for (int c = 0; c < w.plots()->chartCount(); ++c)
      for (PlotTrace* s : w.plots()->series(c))
        EXPECT_LE(s->count(), w.plots()->view(c)->width()) << s->name().toStdString();
    const State& fin = got.back().s;
    const auto pos = w.plots()->series(0);
    ASSERT_GE(pos.size(), 3u);
    for (int i = 0; i < 3; ++i) {
      ASSERT_GT(pos[i]->count(), 0);
      EXPECT_EQ(pos[i]->at(pos[i]->count() - 1).y(), fin[2 * i]);
      EXPECT_EQ(pos[i]->at(pos[i]->count() - 1).x(), got.back().t);
    }
    const auto att = w.plots()->series(1);
    EXPECT_EQ(att[0]->at(att[0]->count() - 1).y(), fin[ix::phi]);

    // The 3D scene: the flown path has the run's points, the vehicle sits at the final pose.
    EXPECT_EQ(static_cast<std::size_t>(w.scene()->flownPathPoints()), got.size());
    const QMatrix4x4 m = w.scene()->vehicleTransform();
    const Eigen::Matrix3d R = rotationWB(fin[ix::phi], fin[ix::theta], fin[ix::psi]);
    for (int r = 0; r < 3; ++r) {
      EXPECT_NEAR(m(r, 3), fin[2 * r], 1e-5 * std::max(1.0, std::abs(fin[2 * r])));
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(m(r, c), R(r, c), 1e-6);
    }
  }
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(DesktopRun, ARepaintInSlicesStoresEveryRowOnceInOrderAndAnExportSettlesIt) {
  // The repaint timer takes a batch in slices (kSliceMs each), the event loop running
  // between them. With 1-row slices every batch of a 1 200 s circle at maximum speed is sliced
  // and a repaint outlasts the 33 ms repaint timer, which fires while the worker's next rows
  // wait: they must be taken when the repaint is done (without that restart this test stalled
  // with the worker's rows never taken). Driven by the event loop alone (no repaintNow), an
  // export while a repaint is in slices must write every row taken so far (none left pending),
  // byte for byte the headless CSV's first rows; and the run must end with its 120 001 rows
  // stored once each, in order, equal to the headless run's, the 3D path holding them all.
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  w.controllerPanel();  // (the scenario panel edits the duration like a user would)
  ASSERT_TRUE(w.model()->edit("duration", "1200").empty());
  const Scenario sc = w.model()->scenario();
  w.setRowsPerSlice(1);
  w.setPacing(SimulationWorker::kAsFastAsPossible);
  w.run();
  QElapsedTimer clock;
  clock.start();
  // One pass of the event loop at a time: a pass feeds one slice, so a sliced repaint is seen.
  while (w.rowsPending() == 0 && clock.elapsed() < 60000)
    QCoreApplication::processEvents();
  ASSERT_GT(w.rowsPending(), 0u);
  QTemporaryDir dir;
  const QString csv = dir.filePath(QStringLiteral("midway.csv"));
  ASSERT_TRUE(w.exportCsv(csv).isEmpty());
  EXPECT_EQ(w.rowsPending(), 0u);
  const std::size_t exported = w.store().samples().size();
  Simulation headless(sc);
  headless.run();
  const std::vector<Sample>& want = headless.log();
  ASSERT_EQ(want.size(), 120001u);
  ASSERT_GT(exported, 1u);
  ASSERT_LE(exported, want.size());
  EXPECT_EQ(readAll(csv).toStdString(),
            samplesToCsv(std::vector<Sample>(want.begin(), want.begin() + exported),
                         CsvColumns::forRun(sc)));
  while ((!w.runEnded() || w.rowsPending() > 0 || w.store().samples().size() < want.size()) &&
         clock.elapsed() < 120000)
    QTest::qWait(2);
  EXPECT_TRUE(w.runEnded());
  EXPECT_EQ(w.rowsPending(), 0u);
  EXPECT_GT(w.slicedRepaints(), 0);
  const std::vector<Sample>& got = w.store().samples();
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got[i].t, want[i].t) << i;
    ASSERT_EQ(got[i].s, want[i].s) << "t = " << got[i].t;
  }
  EXPECT_EQ(w.scene()->flownPathPoints(), static_cast<int>(want.size()));
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(DesktopRun, AMidRunSliderChangeTakesEffectAtTheNextControllerSample) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  w.stopAt(10.0);
  w.setPacing(SimulationWorker::kAsFastAsPossible);
  w.run();
  ASSERT_TRUE(waitPaused(w, 10.0));
  ASSERT_NEAR(w.status().t, 10.0, 1e-9);
  const long tick_at_change = w.status().ticks;
  ASSERT_EQ(tick_at_change, 10000);

  // Drag the Q_xy x-position weight slider as a user would.
  NumberEditor* ed = w.controllerPanel()->editor("mpc.Q_xy[0]");
  ASSERT_NE(ed, nullptr);
  emit ed->slider()->sliderPressed();
  ed->slider()->setValue(ed->slider()->value() + 120);
  emit ed->slider()->sliderReleased();
  const double new_q = w.model()->scenario().mpc.Q_xy[0];
  ASSERT_NE(new_q, 40.0);
  QTest::qWait(50);  // the change travels to the worker thread
  ASSERT_TRUE(runToEnd(w));
  EXPECT_EQ(w.status().last_update_tick, tick_at_change) << "applied at the next sample";

  // Reference runs: unchanged, and changed exactly at tick 10000.
  const Scenario base = *preset("mpc-circle");
  Scenario changed = base;
  changed.mpc.Q_xy[0] = new_q;
  Simulation unchanged(base), expected(base);
  unchanged.run();
  expected.advance(tick_at_change);
  ASSERT_TRUE(expected.scheduleUpdate(changed).empty());
  expected.run();
  const std::vector<Sample>& got = w.store().samples();
  ASSERT_EQ(got.size(), unchanged.log().size());
  bool differs_after = false;
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got[i].s, expected.log()[i].s) << "t = " << got[i].t;
    if (got[i].t <= 10.0) {
      ASSERT_EQ(got[i].s, unchanged.log()[i].s) << "changed before the edit, t = " << got[i].t;
    } else if (got[i].s != unchanged.log()[i].s) {
      differs_after = true;
    }
  }
  EXPECT_TRUE(differs_after);
  // The first row after 10 s already differs (the next MPC sample used the new weight).
  EXPECT_NE(got[1001].s, unchanged.log()[1001].s);
}

TEST(DesktopExport, CsvEqualsTheHeadlessCsvByteForByte) {
  QTemporaryDir dir;
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-helix")));
  ASSERT_TRUE(runToEnd(w));
  const QString gui = dir.filePath(QStringLiteral("gui.csv"));
  const QString headless = dir.filePath(QStringLiteral("headless.csv"));
  ASSERT_TRUE(w.exportCsv(gui).isEmpty());
  std::ostringstream out, err;
  ASSERT_EQ(runHeadless({"--headless", "--scenario", "mpc-helix", "--csv", headless.toStdString()},
                        out, err),
            0);
  const QByteArray a = readAll(gui), b = readAll(headless);
  EXPECT_GT(a.size(), 100000);
  EXPECT_TRUE(a == b);
}

TEST(DesktopExport, ReportOfTheEditedScenarioEqualsTheHeadlessOne) {
  QTemporaryDir dir;
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-roll")));
  ASSERT_TRUE(w.exportReport(dir.filePath(QStringLiteral("gui"))).isEmpty());
  const QByteArray html = readAll(dir.filePath(QStringLiteral("gui/report.html")));
  EXPECT_TRUE(html.startsWith("<!DOCTYPE html>"));
  EXPECT_TRUE(html.contains("Metrics per axis"));
  EXPECT_TRUE(readAll(dir.filePath(QStringLiteral("gui/report.pdf"))).startsWith("%PDF-1.4"));
  // The same figures as the headless report of the preset (the provenance lines differ).
  std::ostringstream out, err;
  ASSERT_EQ(runHeadless(std::vector<std::string>{"--report", "pid-roll", "--out",
                                                 dir.filePath(QStringLiteral("cli")).toStdString()},
                        out, err),
            0)
      << err.str();
  const QByteArray cli = readAll(dir.filePath(QStringLiteral("cli/report.html")));
  // From the first section to the provenance (which names the source and the date).
  auto body = [](const QByteArray& h) {
    const qsizetype from = h.indexOf("<h3");
    return h.mid(from, h.indexOf("Provenance</h3>") - from);
  };
  EXPECT_GT(body(html).size(), 10000);
  EXPECT_TRUE(body(html) == body(cli));
  // A file where the folder should be: an error naming it, shown once.
  const QString file = dir.filePath(QStringLiteral("a-file"));
  QFile f(file);
  ASSERT_TRUE(f.open(QIODevice::WriteOnly));
  f.close();
  errors.count = 0;
  EXPECT_FALSE(w.exportReport(file).isEmpty());
  EXPECT_EQ(errors.count, 1);
}

TEST(DesktopExport, PlotsToPngSvgPdfWithTitlesAndUnwritablePathsFailCleanly) {
  QTemporaryDir dir;
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.resize(1400, 900);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(runToEnd(w));
  for (int chart : {-1, 0, 3}) {
    for (const char* ext : {"png", "svg", "pdf"}) {
      const QString f =
          dir.filePath(QStringLiteral("plot%1.%2").arg(chart).arg(QLatin1String(ext)));
      ASSERT_TRUE(w.exportPlot(chart, f).isEmpty()) << f.toStdString();
      const QByteArray bytes = readAll(f);
      EXPECT_GT(bytes.size(), 5000) << f.toStdString();
      const QLatin1String e(ext);
      if (e == QLatin1String("png")) {
        EXPECT_TRUE(bytes.startsWith("\x89PNG"));
      } else if (e == QLatin1String("pdf")) {
        EXPECT_TRUE(bytes.startsWith("%PDF"));
      } else {
        EXPECT_TRUE(bytes.contains("time [s]")) << "x axis title in the SVG text";
        if (chart <= 0) {
          EXPECT_TRUE(bytes.contains("position [m]"));
        }
        if (chart == 3 || chart < 0) {
          EXPECT_TRUE(bytes.contains("error [m]"));
        }
      }
    }
  }
  // An unwritable destination: an error naming the file, and no file at all.
  errors.count = 0;
  const QString bad = QStringLiteral("/nonexistent-quadtrack-dir/plot.png");
  EXPECT_FALSE(w.exportPlot(0, bad).isEmpty());
  EXPECT_FALSE(w.exportCsv(QStringLiteral("/nonexistent-quadtrack-dir/run.csv")).isEmpty());
  EXPECT_EQ(errors.count, 2);
  EXPECT_TRUE(errors.text.contains(QStringLiteral("/nonexistent-quadtrack-dir/run.csv")));
  EXPECT_FALSE(QFile::exists(bad));
  // Offscreen, Qt 3D draws nothing: the 3D export says so instead of writing a blank file.
  const QString shot = dir.filePath(QStringLiteral("view.png"));
  if (QGuiApplication::platformName() == QLatin1String("offscreen")) {
    EXPECT_FALSE(w.export3d(shot).isEmpty());
    EXPECT_FALSE(QFile::exists(shot));
  }
}

TEST(DesktopEdit, UndoRedoAndOneUndoStepPerSliderDrag) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  NumberEditor* mass = w.vehiclePanel()->editor("vehicle.mass");
  ASSERT_NE(mass, nullptr);
  mass->commitText(QStringLiteral("1.2"));
  EXPECT_EQ(w.model()->scenario().vehicle.mass_kg, 1.2);
  EXPECT_TRUE(w.model()->isDirty());
  EXPECT_TRUE(w.windowTitle().contains(QStringLiteral("mpc-circle")));
  // The hover speed is derived live: sqrt(1.2 * 9.81 / (4 * 54.2e-6)) = 233.02 rad/s.
  EXPECT_TRUE(w.vehiclePanel()->hoverLabel()->text().startsWith(QStringLiteral("233.0")))
      << w.vehiclePanel()->hoverLabel()->text().toStdString();
  w.model()->undoStack()->undo();
  EXPECT_EQ(w.model()->scenario().vehicle.mass_kg, 1.0);
  EXPECT_EQ(mass->field()->text(), QStringLiteral("1"));  // the editor follows the undo
  EXPECT_TRUE(w.vehiclePanel()->hoverLabel()->text().startsWith(QStringLiteral("212.718")));
  w.model()->undoStack()->redo();
  EXPECT_EQ(w.model()->scenario().vehicle.mass_kg, 1.2);

  const int before = w.model()->undoStack()->count();
  NumberEditor* r = w.controllerPanel()->editor("mpc.R_xy[0]");
  emit r->slider()->sliderPressed();
  for (int k = 1; k <= 5; ++k)
    r->slider()->setValue(r->slider()->value() + 20);
  emit r->slider()->sliderReleased();
  EXPECT_EQ(w.model()->undoStack()->count(), before + 1) << "a drag is one undo step";
  w.model()->undoStack()->undo();
  EXPECT_EQ(w.model()->scenario().mpc.R_xy[0], 5.0);
}

TEST(DesktopEdit, AnEditorWhoseValueDidNotChangeIsLeftAloneByTheRefreshOfAnEdit) {
  // Every edit refreshes every editor (an undo changes values behind their backs). One whose
  // value did not move keeps what it shows, even text being typed and its cursor; one whose
  // value moved shows the new value, its tooltip with it.
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  NumberEditor* q = w.controllerPanel()->editor("mpc.Q_xy[0]");
  NumberEditor* r = w.controllerPanel()->editor("mpc.R_xy[0]");
  ASSERT_NE(q, nullptr);
  ASSERT_NE(r, nullptr);
  const QString r_tip = r->field()->toolTip();
  r->field()->setText(QStringLiteral("0.0"));  // being typed, not committed
  r->field()->setCursorPosition(2);
  q->commitText(QStringLiteral("60"));
  EXPECT_EQ(w.model()->scenario().mpc.Q_xy[0], 60);
  EXPECT_EQ(r->field()->text(), QStringLiteral("0.0")) << "the text being typed was replaced";
  EXPECT_EQ(r->field()->cursorPosition(), 2);
  EXPECT_EQ(r->field()->toolTip(), r_tip);
  w.model()->undoStack()->undo();
  EXPECT_EQ(q->field()->text(), QStringLiteral("40"));  // the editor follows the undo
  EXPECT_EQ(r->field()->text(), QStringLiteral("0.0"));
  // An edit from outside the editor (the model, as a dialog makes it) moves r's value: r shows
  // it, and its tooltip the exact value.
  ASSERT_TRUE(w.model()->edit("mpc.R_xy[0]", "0.123456789").empty());
  EXPECT_EQ(r->field()->text(), QStringLiteral("0.123457"));
  EXPECT_TRUE(r->field()->toolTip().contains(QStringLiteral("Exact value: 0.123456789")))
      << r->field()->toolTip().toStdString();
  w.model()->undoStack()->undo();
  EXPECT_EQ(r->field()->text(), QString::fromStdString(w.model()->displayText("mpc.R_xy[0]")));
  EXPECT_EQ(r->field()->toolTip(), r_tip);
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(DesktopEdit, InvalidInputIsMarkedExplainedAndNotApplied) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  struct Case {
    std::string path;
    QString text;
    QString phrase;
  };
  for (const Case& c :
       {Case{"vehicle.mass", QStringLiteral("-1"), QStringLiteral("> 0")},
        Case{"vehicle.Ixx", QStringLiteral("0"), QStringLiteral("> 0")},
        Case{"vehicle.mass", QStringLiteral("nan"), QStringLiteral("expected a number")},
        Case{"vehicle.mass", QString(), QStringLiteral("empty")},
        Case{"mpc.hc", QStringLiteral("40"), QStringLiteral("hp = 18")},
        Case{"mpc.Q_z[0]", QStringLiteral("-3"), QStringLiteral(">= 0")}}) {
    SCOPED_TRACE(c.path + " = " + c.text.toStdString());
    NumberEditor* e = w.vehiclePanel()->editor(c.path);
    if (!e) e = w.controllerPanel()->editor(c.path);
    ASSERT_NE(e, nullptr);
    const std::string before = scenarioToJson(w.model()->scenario());
    e->commitText(c.text);
    EXPECT_TRUE(e->isInvalid());
    EXPECT_TRUE(e->property("invalid").toBool());
    EXPECT_TRUE(e->field()->toolTip().contains(QString::fromStdString(c.path)))
        << e->field()->toolTip().toStdString();
    EXPECT_TRUE(e->field()->toolTip().contains(c.phrase)) << e->field()->toolTip().toStdString();
    EXPECT_EQ(scenarioToJson(w.model()->scenario()), before) << "the last valid value is kept";
    e->refresh();  // e.g. after another field changed
    if (!c.text.isEmpty()) {
      EXPECT_TRUE(e->isInvalid()) << "a refused edit stays marked, never silently dropped";
      EXPECT_EQ(e->field()->text(), c.text);
    }
    // Typing the value in force again withdraws it.
    e->commitText(QString::fromStdString(w.model()->valueText(c.path)));
    EXPECT_FALSE(e->isInvalid());
    EXPECT_FALSE(w.model()->hasPending());
  }
}

TEST(DesktopEdit, ARefusedValueJoinsTheNextEditWhenTheyFitTogether) {
  // hc = 25 is refused while hp = 18; raising hp to 30 applies both, as one undo step.
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  NumberEditor* hc = w.controllerPanel()->editor("mpc.hc");
  NumberEditor* hp = w.controllerPanel()->editor("mpc.hp");
  ASSERT_TRUE(hc && hp);
  hc->commitText(QStringLiteral("25"));
  EXPECT_TRUE(hc->isInvalid());
  EXPECT_TRUE(hc->field()->toolTip().contains(QStringLiteral("<= mpc.hp = 18")));
  const int steps = w.model()->undoStack()->count();
  hp->commitText(QStringLiteral("30"));
  EXPECT_EQ(w.model()->scenario().mpc.hp, 30);
  EXPECT_EQ(w.model()->scenario().mpc.hc, 25) << "the waiting value was applied, not dropped";
  EXPECT_FALSE(hc->isInvalid());
  EXPECT_EQ(hc->field()->text(), QStringLiteral("25"));
  EXPECT_EQ(w.model()->undoStack()->count(), steps + 1);
  w.model()->undoStack()->undo();
  EXPECT_EQ(w.model()->scenario().mpc.hp, 18);
  EXPECT_EQ(w.model()->scenario().mpc.hc, 18);
  // Apply best / Load point: several fields as one transaction (18/18 -> 10/8 in one go).
  ASSERT_TRUE(
      w.model()->editMany({{"mpc.hp", "10"}, {"mpc.hc", "8"}}, QStringLiteral("test")).empty());
  EXPECT_EQ(w.model()->scenario().mpc.hp, 10);
  EXPECT_EQ(w.model()->scenario().mpc.hc, 8);
  EXPECT_FALSE(
      w.model()->editMany({{"mpc.hp", "5"}, {"mpc.R_z", "-1"}}, QStringLiteral("t")).empty());
  EXPECT_EQ(w.model()->scenario().mpc.hp, 10) << "all or nothing";
}

TEST(DesktopFaults, AWindowStartedWithAScenarioItCannotOpenSaysWhyAndOpensTheLastOne) {
  // `quadtrack --scenario pid-setpoint` (a typo of a preset): the window still starts, with the
  // last session's scenario, and the error names the argument, the presets and what opens.
  QSettings().setValue(QStringLiteral("lastScenario"), QStringLiteral("pid-roll"));
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  EXPECT_FALSE(w.openStartScenario(QStringLiteral("pid-setpoint")));
  EXPECT_EQ(errors.count, 1);
  EXPECT_EQ(errors.title, QStringLiteral("Cannot open scenario"));
  EXPECT_TRUE(errors.text.contains(QStringLiteral("got pid-setpoint")))
      << errors.text.toStdString();
  EXPECT_TRUE(errors.text.contains(QStringLiteral("mpc-setpoint"))) << "the nearest preset";
  EXPECT_TRUE(errors.text.endsWith(QStringLiteral("QuadTrack opens pid-roll instead.")))
      << errors.text.toStdString();
  EXPECT_EQ(w.model()->scenario().name, "pid-roll");
  // A name it can open opens, with no error, and becomes the last scenario.
  EXPECT_TRUE(w.openStartScenario(QStringLiteral("mpc-helix")));
  EXPECT_EQ(errors.count, 1);
  EXPECT_EQ(w.model()->scenario().name, "mpc-helix");
  EXPECT_EQ(QSettings().value(QStringLiteral("lastScenario")).toString(),
            QStringLiteral("mpc-helix"));
  QSettings().remove(QStringLiteral("lastScenario"));
}

TEST(DesktopFaults, ExportingTheTimeSeriesBeforeAnyRunSaysSoAndKeepsTheFile) {
  // Before a run the store is empty: the export used to write the header alone over the chosen
  // file (a CSV of an earlier study, say). It says why instead and leaves the file as it was.
  QTemporaryDir dir;
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-roll")));
  const QString path = dir.filePath(QStringLiteral("earlier.csv"));
  QFile f(path);
  ASSERT_TRUE(f.open(QIODevice::WriteOnly));
  f.write("t,x\n0,1\n");
  f.close();
  const QString why = w.exportCsv(path);
  EXPECT_TRUE(why.contains(QStringLiteral("no run to export yet"))) << why.toStdString();
  EXPECT_EQ(errors.count, 1);
  EXPECT_TRUE(errors.text.contains(path));
  EXPECT_EQ(readAll(path), QByteArray("t,x\n0,1\n"));
  // After a run there are rows, and the export writes them.
  ASSERT_TRUE(w.model()->edit("duration", "1").empty());
  ASSERT_TRUE(runToEnd(w));
  ASSERT_TRUE(w.exportCsv(path).isEmpty());
  EXPECT_TRUE(readAll(path).startsWith("t,x,y,z"));
}

TEST(DesktopFaults, ABadScenarioFileShowsFileFieldAndReasonAndChangesNothing) {
  QTemporaryDir dir;
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-helix")));
  const QString bad = dir.filePath(QStringLiteral("bad.json"));
  QFile f(bad);
  ASSERT_TRUE(f.open(QIODevice::WriteOnly));
  f.write(R"({"controller": "mpc", "duration": 10, "mpc": {"hp": 5, "hc": 9}})");
  f.close();
  EXPECT_FALSE(w.openScenario(bad));
  EXPECT_EQ(errors.count, 1);
  EXPECT_TRUE(errors.text.contains(bad));
  EXPECT_TRUE(errors.text.contains(QStringLiteral("mpc.hc")));
  EXPECT_TRUE(errors.text.contains(QStringLiteral("<= mpc.hp = 5")));
  EXPECT_EQ(w.model()->scenario().name, "mpc-helix");
}

TEST(DesktopEdit, ThePresetComboNamesOnlyAPreset) {
  // Opening a file whose scenario is not a bundled preset blanks the preset combo (its
  // placeholder says so) instead of leaving the last preset's name on screen.
  QTemporaryDir dir;
  MainWindow w;
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-helix")));
  auto* combo = w.findChild<QComboBox*>(QStringLiteral("presetCombo"));
  ASSERT_NE(combo, nullptr);
  EXPECT_EQ(combo->currentText(), QStringLiteral("mpc-helix"));
  const QString file = dir.filePath(QStringLiteral("mine.json"));
  QFile f(file);
  ASSERT_TRUE(f.open(QIODevice::WriteOnly));
  f.write(R"({"name": "my climb", "controller": "mpc", "duration": 5})");
  f.close();
  ASSERT_TRUE(w.openScenario(file));
  EXPECT_EQ(combo->currentIndex(), -1);
  EXPECT_EQ(combo->placeholderText(), QStringLiteral("(not a preset)"));
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  EXPECT_EQ(combo->currentText(), QStringLiteral("mpc-circle"));
}

TEST(DesktopEdit, ACsvDroppedOnTheWindowBecomesTheReference) {
  // Dropping a .csv of t, x, y, z rows: reference.type = csv with that file, one undo step, the
  // panel lists it; a bad file is refused with its line and column and changes nothing.
  QTemporaryDir dir;
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  const QString good = dir.filePath(QStringLiteral("track.csv"));
  {
    QFile f(good);
    ASSERT_TRUE(f.open(QIODevice::WriteOnly));
    f.write("t,x,y,z\n0,0,0,1\n4,1,0,1\n8,1,1,1.5\n12,0,1,2\n16,0,0,2\n");
  }
  QMimeData mime;
  mime.setUrls({QUrl::fromLocalFile(good)});
  QDragEnterEvent enter(QPoint(50, 50), Qt::CopyAction, &mime, Qt::LeftButton, Qt::NoModifier);
  QApplication::sendEvent(&w, &enter);
  EXPECT_TRUE(enter.isAccepted());
  QDropEvent drop(QPointF(50, 50), Qt::CopyAction, &mime, Qt::LeftButton, Qt::NoModifier);
  QApplication::sendEvent(&w, &drop);
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
  const Scenario& s = w.model()->scenario();
  EXPECT_EQ(s.reference.type, ReferenceType::kCsv);
  ASSERT_TRUE(s.reference.csv.path);
  EXPECT_EQ(s.reference.csv.path->rows(), 5u);
  auto* label = w.findChild<QLabel*>(QStringLiteral("csvFile"));
  ASSERT_NE(label, nullptr);
  EXPECT_TRUE(label->text().contains(QStringLiteral("5 rows"))) << label->text().toStdString();
  // One undo step back to the circle.
  w.model()->undoStack()->undo();
  EXPECT_EQ(w.model()->scenario().reference.type, ReferenceType::kCircle);

  const QString bad = dir.filePath(QStringLiteral("bad.csv"));
  {
    QFile f(bad);
    ASSERT_TRUE(f.open(QIODevice::WriteOnly));
    f.write("t,x,y,z\n0,0,0,1\n4,1,zero,1\n8,1,1,1\n12,0,1,2\n");
  }
  EXPECT_FALSE(w.importReferenceCsv(bad));
  EXPECT_EQ(errors.count, 1);
  EXPECT_TRUE(errors.text.contains(QStringLiteral("line 3, column 3 (y)")))
      << errors.text.toStdString();
  EXPECT_EQ(w.model()->scenario().reference.type, ReferenceType::kCircle);
}

TEST(DesktopFaults, ADivergingRunStopsWithItsReasonAndAMarker) {
  QTemporaryDir dir;
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-setpoint")));
  w.controllerPanel()->editor("mpc.tilt_limit")->commitText(QStringLiteral("none"));
  ASSERT_TRUE(std::isinf(w.model()->scenario().mpc.tilt_limit_rad));
  ASSERT_TRUE(runToEnd(w));
  EXPECT_EQ(w.status().status, RunStatus::kDiverged);
  EXPECT_TRUE(w.statusText().startsWith(QStringLiteral("diverged at t = ")))
      << w.statusText().toStdString();
  EXPECT_LT(w.status().t, 20.0);
  // The marker: a vertical segment at the divergence time in every chart.
  for (int c = 0; c < w.plots()->chartCount(); ++c) {
    QChart* chart = w.plots()->chart(c);
    bool found = false;
    for (QAbstractSeries* s : chart->series()) {
      auto* line = qobject_cast<QLineSeries*>(s);
      if (line && line->name().startsWith(QStringLiteral("diverged at t ="))) {
        found = line->count() == 2 && std::abs(line->at(0).x() - w.status().t) < 1e-9;
      }
    }
    EXPECT_TRUE(found) << "chart " << c;
  }
  // The data up to that point can be exported.
  EXPECT_TRUE(w.exportCsv(dir.filePath(QStringLiteral("div.csv"))).isEmpty());
}

TEST(DesktopFaults, QuittingWithUnsavedChangesAsksFirst) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-yaw")));
  int asked = 0;
  w.confirmDiscard = [&] {
    ++asked;
    return w.model()->isDirty() ? false : true;  // the user picks "Cancel"
  };
  w.vehiclePanel()->editor("vehicle.mass")->commitText(QStringLiteral("1.1"));
  EXPECT_FALSE(w.close());
  EXPECT_EQ(asked, 1);
  EXPECT_TRUE(w.isVisible());
  QTemporaryDir dir;
  ASSERT_TRUE(w.saveScenario(dir.filePath(QStringLiteral("s.json"))).isEmpty());
  EXPECT_FALSE(w.model()->isDirty());
  EXPECT_TRUE(w.close());
}

TEST(DesktopRun, PacingHoldsRealTimeAndPauseStops) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  w.setPacing(10);
  w.run();
  QTest::qWait(600);
  w.pause();
  // The pause is queued to the worker thread: wait until the window has its acknowledgement
  // (a fixed 50 ms was too short under ASan with a second test running beside this one).
  QElapsedTimer ack;
  ack.start();
  do {
    QTest::qWait(10);
    w.repaintNow();
  } while (w.status().running && ack.elapsed() < 10000);
  ASSERT_FALSE(w.status().running) << "the worker did not acknowledge the pause within 10 s";
  // 10x real time for ~0.6 s: about 6 s of flight (generous band for a loaded CI machine).
  EXPECT_GT(w.status().t, 3.0);
  EXPECT_LT(w.status().t, 7.5);
  const double t = w.status().t;
  QTest::qWait(200);
  w.repaintNow();
  EXPECT_EQ(w.status().t, t) << "paused";
  EXPECT_FALSE(w.status().running);
}

namespace {
/// Pumps the event loop until `done()` holds or the timeout passes; returns done().
template <class F>
bool waitUntil(F done, int timeout_ms = 60000) {
  QElapsedTimer clock;
  clock.start();
  while (!done() && clock.elapsed() < timeout_ms)
    QTest::qWait(2);
  return done();
}
bool waitInstant(MainWindow& w) {
  return waitUntil([&] { return w.instantShown() == w.instantRequested(); }, 30000);
}
}  // namespace

TEST(InstantWhatIf, TheDrawnRunEqualsAFreshHeadlessRunWithTheSameParameters) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  w.setInstant(true);
  ASSERT_TRUE(waitInstant(w));
  EXPECT_EQ(w.store().samples().size(), 4001u);  // the whole 40 s at once
  w.controllerPanel()->editor("mpc.Q_xy[0]")->commitText(QStringLiteral("60"));
  ASSERT_TRUE(waitInstant(w));
  Scenario expected = *preset("mpc-circle");
  expected.mpc.Q_xy[0] = 60;
  Simulation fresh(expected);
  fresh.run();
  ASSERT_EQ(w.store().samples().size(), fresh.log().size());
  for (std::size_t i = 0; i < fresh.log().size(); ++i)
    ASSERT_EQ(w.store().samples()[i].s, fresh.log()[i].s) << i;
  EXPECT_EQ(w.scene()->flownPathPoints(), 4001);
  EXPECT_EQ(w.status().status, RunStatus::kFinished);
}

TEST(InstantWhatIf, StaleRunsAreAbandonedAndOnlyTheNewestValueIsDrawn) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-helix")));
  w.setInstant(true);
  ASSERT_TRUE(waitInstant(w));
  // A fast drag: 25 values without the event loop running in between.
  NumberEditor* ed = w.controllerPanel()->editor("mpc.R_xy[1]");
  emit ed->slider()->sliderPressed();
  for (int k = 0; k < 25; ++k)
    ed->slider()->setValue(400 + 12 * k);
  emit ed->slider()->sliderReleased();
  const double last = w.model()->scenario().mpc.R_xy[1];
  ASSERT_TRUE(waitInstant(w));
  EXPECT_GE(w.worker()->instantRunsAbandoned(), 20) << "stale requests were not simulated";
  Scenario expected = *preset("mpc-helix");
  expected.mpc.R_xy[1] = last;
  Simulation fresh(expected);
  fresh.run();
  ASSERT_EQ(w.store().samples().size(), fresh.log().size());
  EXPECT_EQ(w.store().samples().back().s, fresh.log().back().s);
  EXPECT_EQ(w.model()->undoStack()->count(), 1) << "the drag is one undo step";
}

TEST(InstantWhatIf, TheSolverTabAndTheTableShowTheRunOnceAfterItsPlots) {
  // A what-if run arrives whole: its plots are drawn at once, the Solver tab (the MPC samples'
  // histogram) follows from a timer a moment later, once per run, and the comparison table is
  // filled once with the finished run (not first as a partial one).
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(w.model()->edit("duration", "10").empty());
  w.analysisDock()->show();
  w.analysisDock()->raise();
  w.setInstant(true);
  ASSERT_TRUE(waitInstant(w));
  AnalysisPanel* a = w.analysisPanel();
  ASSERT_TRUE(waitUntil([&] { return a->histogramSamples() == 100; }, 5000));  // 10 s / 0.1 s
  QTest::qWait(200);  // nothing else pending
  const long updates = a->runUpdates();
  ASSERT_TRUE(w.model()->edit("duration", "5").empty());
  ASSERT_TRUE(waitInstant(w));
  EXPECT_EQ(w.predictions().size(), 50u);
  EXPECT_EQ(w.store().samples().size(), 501u);
  QTableWidget* table = w.comparePanel()->table();
  ASSERT_GT(table->rowCount(), 0);
  EXPECT_EQ(table->item(0, ComparePanel::kRun)->text(), QStringLiteral("current"));
  EXPECT_TRUE(waitUntil([&] { return a->histogramSamples() == 50; }, 5000));
  QTest::qWait(200);
  EXPECT_EQ(a->runUpdates(), updates + 1) << "the Solver tab was given the run more than once";
  // A drag of 10 values with the event loop running: every run is shown, the tab is updated at
  // most once per shown run and ends with the last one.
  NumberEditor* ed = w.controllerPanel()->editor("mpc.Q_xy[0]");
  emit ed->slider()->sliderPressed();
  for (int k = 0; k < 10; ++k) {
    ed->slider()->setValue(300 + 8 * k);
    ASSERT_TRUE(waitInstant(w));
  }
  emit ed->slider()->sliderReleased();
  QTest::qWait(200);
  EXPECT_LE(a->runUpdates(), updates + 1 + 10);
  EXPECT_EQ(a->histogramSamples(), 50);
  Scenario expected = *preset("mpc-circle");
  expected.duration_s = 5;
  expected.mpc.Q_xy[0] = w.model()->scenario().mpc.Q_xy[0];
  Simulation fresh(expected);
  fresh.keepPredictions(true);
  fresh.run();
  std::vector<MpcPrediction> fresh_predictions;
  fresh.takePredictions(fresh_predictions);
  ASSERT_EQ(w.predictions().size(), fresh_predictions.size());
  EXPECT_EQ(w.predictions().back().pos_m, fresh_predictions.back().pos_m);
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(InstantWhatIf, ARunSupersededInFlightIsFinishedAndDrawnWhenLittleOfItIsLeft) {
  // The slider moves on while a what-if run is being flown. With the worker told to finish
  // every superseded run, that run is drawn and then the newest; told to finish none, it is
  // abandoned and only the newest is drawn (the behaviour for runs with more than
  // SimulationWorker::kFinishSupersededMs left). Either way the last run drawn is the one of
  // the last value, equal to a fresh headless run.
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(w.model()->edit("duration", "120").empty());  // >= 30 ms a run: still in flight
  w.setInstant(true);
  ASSERT_TRUE(waitInstant(w));
  NumberEditor* ed = w.controllerPanel()->editor("mpc.Q_xy[0]");
  SimulationWorker* worker = w.worker();
  const auto drag = [&](int from) {
    emit ed->slider()->sliderPressed();
    ed->slider()->setValue(from);
    const long first = w.instantRequested();
    EXPECT_TRUE(waitUntil([&] { return worker->instantRunning() == first; }, 30000));
    ed->slider()->setValue(from + 40);  // supersedes the run in flight
    emit ed->slider()->sliderReleased();
    EXPECT_TRUE(waitInstant(w));
  };
  worker->setFinishSupersededWithin(std::numeric_limits<double>::infinity());
  long drawn = w.instantRunsDrawn(), abandoned = worker->instantRunsAbandoned();
  drag(400);
  EXPECT_EQ(w.instantRunsDrawn() - drawn, 2) << "the superseded run was not drawn";
  EXPECT_EQ(worker->instantRunsAbandoned(), abandoned);

  worker->setFinishSupersededWithin(0);
  drawn = w.instantRunsDrawn();
  drag(600);
  EXPECT_EQ(w.instantRunsDrawn() - drawn, 1) << "the superseded run was drawn";
  EXPECT_EQ(worker->instantRunsAbandoned(), abandoned + 1);

  Scenario expected = *preset("mpc-circle");
  expected.duration_s = 120;
  expected.mpc.Q_xy[0] = w.model()->scenario().mpc.Q_xy[0];
  Simulation fresh(expected);
  fresh.run();
  ASSERT_EQ(w.store().samples().size(), fresh.log().size());
  EXPECT_EQ(w.store().samples().back().s, fresh.log().back().s);
  EXPECT_EQ(w.model()->undoStack()->count(), 3) << "the duration, then one step per drag";
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

namespace {
/// Every trace's points, by chart and legend name.
std::map<std::string, QList<QPointF>> tracePoints(MainWindow& w) {
  std::map<std::string, QList<QPointF>> out;
  for (int c = 0; c < w.plots()->chartCount(); ++c)
    for (PlotTrace* s : w.plots()->series(c))
      out[std::to_string(c) + ":" + s->name().toStdString()] = s->points();
  return out;
}
/// The comparison table's cells, row by row.
std::vector<QStringList> tableText(MainWindow& w) {
  QTableWidget* t = w.comparePanel()->table();
  std::vector<QStringList> out;
  for (int r = 0; r < t->rowCount(); ++r) {
    QStringList row;
    for (int c = 0; c < t->columnCount(); ++c)
      row << (t->item(r, c) ? t->item(r, c)->text() : QString());
    out.push_back(row);
  }
  return out;
}
}  // namespace

TEST(InstantWhatIf, EverySeriesShowsTheNewRunWhetherItChangedOrNot) {
  // The plots keep a series whose points did not change (the references under a weight
  // what-if) instead of replacing it. Every series must still show what a window that flew the
  // final values from the start shows, point for point: after a weight change (the references
  // stay, the flown signals move) and after a radius change (the references move too).
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  w.setInstant(true);
  ASSERT_TRUE(waitInstant(w));
  const auto first = tracePoints(w);
  w.controllerPanel()->editor("mpc.Q_xy[0]")->commitText(QStringLiteral("60"));
  ASSERT_TRUE(waitInstant(w));
  const auto weighted = tracePoints(w);
  ASSERT_EQ(weighted.size(), first.size());
  EXPECT_EQ(weighted.at("0:x ref"), first.at("0:x ref")) << "a weight does not move the reference";
  EXPECT_NE(weighted.at("0:x"), first.at("0:x")) << "the flown x did not change";
  w.scenarioPanel()->editor("reference.circle.radius")->commitText(QStringLiteral("5"));
  ASSERT_TRUE(waitInstant(w));
  const auto moved = tracePoints(w);
  EXPECT_NE(moved.at("0:x ref"), weighted.at("0:x ref")) << "the new radius was not drawn";

  MainWindow fresh;
  captureErrors(fresh, errors);
  ASSERT_TRUE(fresh.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(
      fresh.model()
          ->editMany({{"mpc.Q_xy[0]", "60"}, {"reference.circle.radius", "5"}}, QStringLiteral("t"))
          .empty());
  fresh.setInstant(true);
  ASSERT_TRUE(waitInstant(fresh));
  const auto expected = tracePoints(fresh);
  ASSERT_EQ(moved.size(), expected.size());
  for (const auto& [name, pts] : expected) {
    ASSERT_TRUE(moved.count(name)) << name;
    EXPECT_GT(pts.size(), 10) << name;
    EXPECT_EQ(moved.at(name), pts) << name;
  }
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(InstantWhatIf, RowsStoredWhileTheRunIsFlownDrawWhatTheWholeRunDraws) {
  // The window stores and decimates a what-if run's rows while the worker flies it (staging)
  // and adds only the rest at the hand-over. The history, every trace and the comparison table
  // must be what a window that received the whole run at the hand-over shows (staging off).
  auto fly = [](MainWindow& w, bool staging) {
    w.worker()->setStaging(staging);
    EXPECT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
    EXPECT_TRUE(w.model()->edit("duration", "60").empty());  // ~30 batches of rows in flight
    w.setInstant(true);
    EXPECT_TRUE(waitInstant(w));
    w.controllerPanel()->editor("mpc.Q_xy[0]")->commitText(QStringLiteral("60"));
    EXPECT_TRUE(waitInstant(w));
  };
  MainWindow staged, whole;
  Captured errors;
  captureErrors(staged, errors);
  captureErrors(whole, errors);
  fly(staged, true);
  fly(whole, false);
  EXPECT_GT(staged.stagedRowsAdopted(), 0) << "no row was staged while the run was flown";
  EXPECT_EQ(whole.stagedRowsAdopted(), 0);
  ASSERT_EQ(staged.store().samples().size(), 6001u);
  ASSERT_EQ(whole.store().samples().size(), 6001u);
  for (std::size_t i = 0; i < 6001; ++i)
    ASSERT_EQ(staged.store().samples()[i].s, whole.store().samples()[i].s) << i;
  const auto a = tracePoints(staged), b = tracePoints(whole);
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, pts] : b) {
    ASSERT_TRUE(a.count(name)) << name;
    EXPECT_GT(pts.size(), 10) << name;
    EXPECT_EQ(a.at(name), pts) << name;
  }
  const auto ta = tableText(staged), tb = tableText(whole);
  ASSERT_FALSE(tb.empty());
  EXPECT_EQ(ta, tb) << "the comparison table differs";
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(InstantWhatIf, AnArrangementChangedWhileARunIsStagedIsDrawnFromTheWholeRun) {
  // The angle unit changes while a what-if run is being flown and part of it is staged: the
  // staged decimators were of the old arrangement, so the plots are filled from the history
  // at the hand-over; they show what a window in degrees from the start shows.
  MainWindow w, fresh;
  Captured errors;
  captureErrors(w, errors);
  captureErrors(fresh, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(w.model()->edit("duration", "60").empty());
  w.setInstant(true);
  ASSERT_TRUE(waitInstant(w));
  w.controllerPanel()->editor("mpc.Q_xy[0]")->commitText(QStringLiteral("60"));
  // No hand-over is processed outside the event loop: the change below is before it.
  ASSERT_TRUE(waitUntil([&] { return w.stagedRows() > 0; }, 30000));
  const long adopted = w.stagedRowsAdopted();
  w.plots()->setAnglesInDegrees(true);
  ASSERT_TRUE(waitInstant(w));
  EXPECT_GT(w.stagedRowsAdopted(), adopted) << "the staged history was not used";
  ASSERT_EQ(w.store().samples().size(), 6001u);

  fresh.plots()->setAnglesInDegrees(true);
  ASSERT_TRUE(fresh.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(fresh.model()
                  ->editMany({{"duration", "60"}, {"mpc.Q_xy[0]", "60"}}, QStringLiteral("t"))
                  .empty());
  fresh.worker()->setStaging(false);
  fresh.setInstant(true);
  ASSERT_TRUE(waitInstant(fresh));
  const auto got = tracePoints(w), expected = tracePoints(fresh);
  ASSERT_EQ(got.size(), expected.size());
  for (const auto& [name, pts] : expected) {
    ASSERT_TRUE(got.count(name)) << name;
    EXPECT_GT(pts.size(), 10) << name;
    EXPECT_EQ(got.at(name), pts) << name;
  }
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

namespace {
/// The rows of a fresh run of `sc`, flown as the worker flies a what-if run.
std::vector<Sample> freshRows(const Scenario& sc, std::vector<MpcPrediction>* predictions) {
  Simulation sim(sc);
  sim.keepPredictions(true);
  std::vector<Sample> rows;
  while (sim.status() == RunStatus::kRunning) {
    sim.advance(2000);
    sim.takeLog(rows);
    if (predictions) sim.takePredictions(*predictions);
  }
  return rows;
}
/// Every logged value of two runs, bit for bit (the state, the references, the inputs).
void expectSameRows(const std::vector<Sample>& got, const std::vector<Sample>& expected) {
  ASSERT_EQ(got.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    ASSERT_EQ(got[i].t, expected[i].t) << i;
    ASSERT_EQ(got[i].s, expected[i].s) << i;
    ASSERT_EQ(got[i].omega, expected[i].omega) << i;
    ASSERT_EQ(got[i].U, expected[i].U) << i;
    // NaN where nothing is tracked: compared by their bits.
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(std::bit_cast<std::uint64_t>(got[i].pos_ref[k]),
                std::bit_cast<std::uint64_t>(expected[i].pos_ref[k]))
          << i;
      ASSERT_EQ(std::bit_cast<std::uint64_t>(got[i].euler_ref[k]),
                std::bit_cast<std::uint64_t>(expected[i].euler_ref[k]))
          << i;
    }
  }
}
Scenario circleWith(double q_x, double duration_s = 40) {
  Scenario sc = *preset("mpc-circle");
  sc.mpc.Q_xy[0] = q_x;
  sc.duration_s = duration_s;
  return sc;
}
}  // namespace

// The flights of these tests run at normal priority: under SCHED_IDLE (the window's default,
// tested last) a parallel ctest that keeps both cores busy could starve them for the whole test.
constexpr auto kNormal = FlightAhead::Priority::kNormal;

TEST(FlightAhead, AFinishedFlightIsTheRunTheWorkerWouldFlyBitForBit) {
  FlightAhead ahead(SampleStore::kDefaultCap, kNormal);
  const Scenario guess = circleWith(61);
  const std::string key = FlightAhead::key(guess);
  ahead.plan(std::string(), guess);
  ASSERT_TRUE(waitUntil([&] { return ahead.ended(key); }, 60000));
  std::optional<Flight> f = ahead.claim(key);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->sim->status(), RunStatus::kFinished);
  EXPECT_EQ(ahead.flightsStarted(), 1);
  EXPECT_EQ(ahead.flightsTakenFinished(), 1);
  EXPECT_EQ(ahead.lastTakenFraction(), 1.0);
  std::vector<MpcPrediction> predictions;
  const std::vector<Sample> expected = freshRows(guess, &predictions);
  expectSameRows(f->rows, expected);
  // The E-SSPC's horizons too (the Solver tab and the prediction lines read them): every MPC
  // sample of the 40 s (mpc.dt = 0.1 s in the preset: 400), with the same predicted positions.
  ASSERT_EQ(f->predictions.size(), predictions.size());
  ASSERT_EQ(predictions.size(), 400u);
  for (std::size_t i = 0; i < predictions.size(); ++i)
    ASSERT_EQ(f->predictions[i].pos_m, predictions[i].pos_m) << i;
  EXPECT_FALSE(ahead.claim(key).has_value()) << "a flight is handed over once";
}

TEST(FlightAhead, AFlightTakenOverHalfwayAndFinishedElsewhereIsTheSameRun) {
  // The worker takes a flight over in the middle of its run and flies the rest on its own
  // thread, in its own chunks: the run must not depend on where it changed hands.
  FlightAhead ahead(SampleStore::kDefaultCap, kNormal);
  // 100 000 ticks (25-60 ms of flight here): claimed just after it started, so at the end of
  // one of its first chunks (a claim waits for the chunk in progress).
  const Scenario guess = circleWith(61, 100);
  const std::string key = FlightAhead::key(guess);
  ahead.plan(std::string(), guess);
  ASSERT_TRUE(waitUntil([&] { return ahead.flightsStarted() == 1; }, 60000));
  std::optional<Flight> f = ahead.claim(key);
  ASSERT_TRUE(f.has_value());
  ASSERT_EQ(f->sim->status(), RunStatus::kRunning) << "finished before it was claimed";
  EXPECT_EQ(ahead.flightsTakenPartial(), 1);
  EXPECT_GT(ahead.lastTakenFraction(), 0.0);
  EXPECT_LT(ahead.lastTakenFraction(), 1.0);
  while (f->sim->status() == RunStatus::kRunning) {
    f->sim->advance(1777);  // another chunk size than the flight's, on purpose
    f->sim->takeLog(f->rows);
  }
  expectSameRows(f->rows, freshRows(guess, nullptr));
}

TEST(FlightAhead, OnlyTheRequestAndTheNewestGuessAreKept) {
  FlightAhead ahead(SampleStore::kDefaultCap, kNormal);
  const Scenario a = circleWith(61), b = circleWith(62), c = circleWith(63);
  const std::string ka = FlightAhead::key(a), kb = FlightAhead::key(b), kc = FlightAhead::key(c);
  ahead.plan(std::string(), a);
  ASSERT_TRUE(waitUntil([&] { return ahead.ended(ka); }, 60000));
  ahead.plan(ka, b);  // a is the request now: kept; b is the guess
  ASSERT_TRUE(waitUntil([&] { return ahead.flightsStarted() == 2; }, 60000));
  ahead.plan(kb, c);  // b requested: a is dropped, b kept, c flown
  EXPECT_FALSE(ahead.claim(ka).has_value()) << "a guess nobody asked for any more is dropped";
  std::optional<Flight> fb = ahead.claim(kb);
  ASSERT_TRUE(fb.has_value());
  while (fb->sim->status() == RunStatus::kRunning) {
    fb->sim->advance(2000);
    fb->sim->takeLog(fb->rows);
  }
  expectSameRows(fb->rows, freshRows(b, nullptr));
  ahead.clear();
  EXPECT_FALSE(ahead.claim(kc).has_value()) << "clear() drops every flight";
  // A description is not flown twice: planning the request itself as the guess keeps one.
  ahead.plan(ka, a);
  EXPECT_FALSE(ahead.ended(ka));
}

TEST(FlightAhead, ARunTooLongToHoldOrRefusedIsNotFlown) {
  FlightAhead ahead(1000, kNormal);  // rows: the 40 s circle logs 4001
  const Scenario long_run = circleWith(61);
  const std::string key = FlightAhead::key(long_run);
  ahead.plan(std::string(), long_run);
  ASSERT_TRUE(waitUntil([&] { return ahead.ended(key); }, 60000));
  EXPECT_FALSE(ahead.claim(key).has_value());
  EXPECT_EQ(ahead.flightsStarted(), 0);
  // A description the Simulation refuses (the guess is only validated by the window) ends
  // without a flight instead of taking the thread down.
  Scenario bad = circleWith(61, 10);
  bad.duration_s = -1;
  const std::string kbad = FlightAhead::key(bad);
  FlightAhead ahead2(SampleStore::kDefaultCap, kNormal);
  ahead2.plan(std::string(), bad);
  ASSERT_TRUE(waitUntil([&] { return ahead2.ended(kbad); }, 60000));
  EXPECT_FALSE(ahead2.claim(kbad).has_value());
}

TEST(FlightAhead, AClaimDoesNotWaitForAStarvedThread) {
  // Under SCHED_IDLE the thread gets next to nothing of cores that other processes keep busy:
  // its chunk of ~0.5 ms of work could take a second (seen: a steady drag's p95 at 1.5 s with
  // both cores loaded). A claim that finds its flight on such a thread gives it up after 2 ms,
  // and the worker flies the run itself. The test's hook holds the thread as the scheduler
  // would, after it has taken the flight up.
  std::mutex m;
  std::condition_variable cv;
  bool holding = false, release = false;
  // At normal priority (the hook does the starving), with the SCHED_IDLE thread's claim wait.
  FlightAhead ahead(SampleStore::kDefaultCap, kNormal);
  ahead.setClaimWaitForTest(std::chrono::milliseconds(2));
  ahead.setChunkHookForTest([&] {
    std::unique_lock lock(m);
    holding = true;
    cv.notify_all();
    cv.wait(lock, [&] { return release; });
  });
  struct Release {  // lets the thread go on however the test ends (before ahead is joined)
    std::mutex& m;
    std::condition_variable& cv;
    bool& release;
    ~Release() {
      {
        const std::lock_guard lock(m);
        release = true;
      }
      cv.notify_all();
    }
  } let_go{m, cv, release};
  const Scenario a = circleWith(61), b = circleWith(62);
  const std::string ka = FlightAhead::key(a), kb = FlightAhead::key(b);
  ahead.plan(std::string(), a);
  {
    std::unique_lock lock(m);
    ASSERT_TRUE(cv.wait_for(lock, std::chrono::seconds(60), [&] { return holding; }));
  }
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(ahead.claim(ka).has_value()) << "a flight held on the thread is not handed over";
  const double waited_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  // 2 ms by design; the bound leaves room for a loaded test machine, and is far below the
  // hold, which lasts until released.
  EXPECT_LT(waited_ms, 500) << "the claim waited for the held thread";
  EXPECT_EQ(ahead.claimsGivenUp(), 1);
  {
    const std::lock_guard lock(m);
    release = true;
  }
  cv.notify_all();
  // Let go, the thread drops the given-up flight and flies the next one as before.
  ahead.plan(std::string(), b);
  ASSERT_TRUE(waitUntil([&] { return ahead.ended(kb); }, 60000));
  std::optional<Flight> fb = ahead.claim(kb);
  ASSERT_TRUE(fb.has_value());
  EXPECT_EQ(fb->sim->status(), RunStatus::kFinished);
  expectSameRows(fb->rows, freshRows(b, nullptr));
  EXPECT_EQ(ahead.claimsGivenUp(), 1);
  EXPECT_FALSE(ahead.claim(ka).has_value()) << "the flight given up is gone";
}

TEST(FlightAhead, ByDefaultItFliesOnlyOnWhatNothingElseWantsOfTheCores) {
  FlightAhead ahead(SampleStore::kDefaultCap);
  EXPECT_FALSE(ahead.runsIdle()) << "no thread before the first flight";
  ahead.plan(std::string(), circleWith(61, 2));
#if defined(__linux__)
  ASSERT_TRUE(waitUntil([&] { return ahead.runsIdle(); }, 10000)) << "not SCHED_IDLE";
#endif
}

TEST(InstantWhatIf, SteadySliderStepsAreAnsweredFromTheFlightAheadWithTheSameRun) {
  MainWindow w;
  w.worker()->setFlyAheadPriority(kNormal);
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  w.setInstant(true);
  ASSERT_TRUE(waitInstant(w));
  NumberEditor* ed = w.controllerPanel()->editor("mpc.Q_xy[0]");
  const FlightAhead& ahead = w.worker()->ahead();
  emit ed->slider()->sliderPressed();
  // A hand that jumps names no next value: nothing is flown ahead.
  for (const int pos : {400, 460, 430, 520}) {
    ed->slider()->setValue(pos);
    ASSERT_TRUE(waitInstant(w));
  }
  EXPECT_EQ(ahead.flightsStarted(), 0) << "a guess was flown for steps that never repeated";
  // A steady step: from the third value on, each one's run is flown ahead of it.
  for (int k = 1; k <= 6; ++k) {
    ed->slider()->setValue(520 + 5 * k);
    ASSERT_TRUE(waitInstant(w));
    if (k >= 2) QTest::qWait(50);  // time for the flight (a user's pace between steps)
  }
  emit ed->slider()->sliderReleased();
  const long taken = ahead.flightsTakenFinished() + ahead.flightsTakenPartial();
  EXPECT_GE(taken, 3) << "steady steps were not answered from flights ahead";
  EXPECT_GE(ahead.flightsStarted(), taken);
  // What is drawn is the run of the value shown, as a fresh worker flies it.
  std::vector<MpcPrediction> predictions;
  const std::vector<Sample> expected = freshRows(w.model()->scenario(), &predictions);
  ASSERT_EQ(w.store().samples().size(), expected.size());
  expectSameRows(w.store().samples(), expected);
  EXPECT_EQ(w.status().status, RunStatus::kFinished);
  EXPECT_EQ(FlightAhead::key(*w.status().scenario), FlightAhead::key(w.model()->scenario()));
  EXPECT_EQ(w.model()->undoStack()->count(), 1) << "the drag is one undo step";
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(InstantWhatIf, ArrowKeysInTheFieldFlyTheNextStepAheadAndTheMenuTurnsItOff) {
  MainWindow w;
  w.worker()->setFlyAheadPriority(kNormal);
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  w.setInstant(true);
  ASSERT_TRUE(waitInstant(w));
  NumberEditor* ed = w.controllerPanel()->editor("mpc.R_xy[0]");
  const FlightAhead& ahead = w.worker()->ahead();
  const double r0 = w.model()->scenario().mpc.R_xy[0];
  for (int k = 0; k < 4; ++k) {
    QTest::keyClick(ed->field(), Qt::Key_Up);
    ASSERT_TRUE(waitInstant(w));
    QTest::qWait(50);
  }
  EXPECT_GT(w.model()->scenario().mpc.R_xy[0], r0);
  EXPECT_GE(ahead.flightsTakenFinished() + ahead.flightsTakenPartial(), 2);
  EXPECT_EQ(w.worker()->ahead().flightsKept(), 1u) << "the guess of a fifth press";
  const std::vector<Sample> expected = freshRows(w.model()->scenario(), nullptr);
  expectSameRows(w.store().samples(), expected);
  // Run > Fly the next step ahead, unchecked: no more flights.
  QAction* act = nullptr;
  for (QAction* a : w.menuBar()->findChildren<QAction*>())
    if (a->text().remove(QLatin1Char('&')) == QStringLiteral("Fly the next step ahead")) act = a;
  ASSERT_NE(act, nullptr);
  EXPECT_TRUE(act->isChecked());
  act->trigger();
  EXPECT_FALSE(w.worker()->flyAheadOn());
  const long started = ahead.flightsStarted();
  for (int k = 0; k < 3; ++k) {
    QTest::keyClick(ed->field(), Qt::Key_Up);
    ASSERT_TRUE(waitInstant(w));
  }
  EXPECT_EQ(ahead.flightsStarted(), started);
  // Back on, a guess flown, then another scenario opened: the guess about the old one goes.
  act->trigger();
  QTest::keyClick(ed->field(), Qt::Key_Up);
  ASSERT_TRUE(waitInstant(w));
  EXPECT_EQ(w.worker()->ahead().flightsKept(), 1u);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-helix")));
  EXPECT_TRUE(waitUntil([&] { return w.worker()->ahead().flightsKept() == 0; }, 10000));
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

namespace {
bool waitTuning(TuningDialog* d, int timeout_ms = 60000) {
  return waitUntil([d] { return !d->isRunning(); }, timeout_ms);
}
}  // namespace

TEST(TuningStudio, TuneApplyAndUndoInOneStep) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-altitude")));
  ASSERT_TRUE(w.model()->edit("duration", "6").empty());
  TuningDialog* d = w.tuningDialog();
  d->reload();
  d->selectOnly({"pid.z.P", "pid.z.D"});
  d->swarm()->setValue(6);
  d->iterations()->setValue(3);
  ASSERT_TRUE(d->start());
  ASSERT_TRUE(waitTuning(d));
  ASSERT_TRUE(d->result().has_value());
  const TuneResult& r = *d->result();
  EXPECT_FALSE(r.cancelled);
  EXPECT_LE(r.best_cost, r.initial_cost);
  EXPECT_TRUE(d->statusText().startsWith(QStringLiteral("Finished")))
      << d->statusText().toStdString();
  // The dialog's result is the core's: the same spec tuned headless gives the same values.
  EXPECT_EQ(tune(w.model()->scenario(), d->spec()).best_values, r.best_values);
  // This swarm improves on the published gains (seeded, so always): Apply has work to do.
  ASSERT_LT(r.best_cost, r.initial_cost);
  {
    const int steps = w.model()->undoStack()->count();
    ASSERT_TRUE(d->apply());
    EXPECT_EQ(w.model()->scenario().pid.z.P, r.best_values[0]);
    EXPECT_EQ(w.model()->scenario().pid.z.D, r.best_values[1]);
    EXPECT_EQ(w.model()->undoStack()->count(), steps + 1) << "Apply is one undo step";
    // The tuned run is shown at once.
    ASSERT_TRUE(waitInstant(w));
    w.repaintNow();
    Simulation tuned(w.model()->scenario());
    tuned.run();
    ASSERT_EQ(w.store().samples().size(), tuned.log().size());
    EXPECT_EQ(w.store().samples().back().s, tuned.log().back().s);
    auto current = [d](const char* path) {
      for (int row = 0; row < d->table()->rowCount(); ++row)
        if (d->table()->item(row, 1)->text() == QLatin1String(path))
          return d->table()->item(row, 2)->text();
      return QString();
    };
    EXPECT_EQ(current("pid.z.P"), QString::fromStdString(w.model()->displayText("pid.z.P")));
    EXPECT_NE(current("pid.z.P"), QStringLiteral("0.39"));
    w.model()->undoStack()->undo();
    EXPECT_EQ(w.model()->scenario().pid.z.P, 0.39);
    EXPECT_EQ(w.model()->scenario().pid.z.D, 0.78);
    // The "Current" column follows the undo (and the redo).
    EXPECT_EQ(current("pid.z.P"), QStringLiteral("0.39"));
    EXPECT_EQ(current("pid.z.D"), QStringLiteral("0.78"));
    w.model()->undoStack()->redo();
    EXPECT_EQ(current("pid.z.P"), QString::fromStdString(w.model()->displayText("pid.z.P")));
    w.model()->undoStack()->undo();
  }
}

TEST(TuningStudio, CancelStopsWithinASecondAndLeavesTheParametersUntouched) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  const std::string before = scenarioToJson(w.model()->scenario());
  TuningDialog* d = w.tuningDialog();
  d->reload();  // the MPC weights are ticked by default
  ASSERT_TRUE(d->start());
  QTest::qWait(300);
  ASSERT_TRUE(d->isRunning());
  QElapsedTimer clock;
  clock.start();
  d->cancel();
  ASSERT_TRUE(waitTuning(d, 5000));
  EXPECT_LT(clock.elapsed(), 1000);
  EXPECT_TRUE(d->result()->cancelled);
  EXPECT_FALSE(d->apply());
  EXPECT_EQ(scenarioToJson(w.model()->scenario()), before);
}

TEST(TuningStudio, InvalidBoundsAreRefusedWithTheField) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-roll")));
  TuningDialog* d = w.tuningDialog();
  d->reload();
  d->selectOnly({"pid.roll.P"});
  for (int r = 0; r < d->table()->rowCount(); ++r)
    if (d->table()->item(r, 1)->text() == QStringLiteral("pid.roll.P")) {
      d->table()->item(r, 3)->setText(QStringLiteral("5"));
      d->table()->item(r, 4)->setText(QStringLiteral("1"));
    }
  EXPECT_FALSE(d->start());
  EXPECT_TRUE(d->statusText().contains(QStringLiteral("parameters[0].lower")))
      << d->statusText().toStdString();
  d->selectOnly({});
  EXPECT_FALSE(d->start());
  EXPECT_TRUE(d->statusText().contains(QStringLiteral("at least one parameter")));
}

TEST(CompareRuns, PinnedRunsAreOverlaidAndTheTableEqualsTheCoreMetrics) {
  QTemporaryDir dir;
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.resize(1560, 960);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(runToEnd(w));
  ASSERT_TRUE(w.pinCurrentRun(QStringLiteral("published")));
  ASSERT_TRUE(w.model()->edit("mpc.Q_xy[0]", "100").empty());
  w.resetRun();
  ASSERT_TRUE(runToEnd(w));
  ASSERT_TRUE(w.pinCurrentRun(QStringLiteral("Qx100")));
  ASSERT_EQ(w.pinned().size(), 2u);

  // Each pinned run's metrics are the core's summary of the same run, computed headless.
  Scenario changed = *preset("mpc-circle");
  changed.mpc.Q_xy[0] = 100;
  const Scenario scenarios[2] = {*preset("mpc-circle"), changed};
  QTableWidget* t = w.comparePanel()->table();
  for (int r = 0; r < 2; ++r) {
    Simulation sim(scenarios[r]);
    sim.run();
    const Summary core = summarize(sim, 0);
    const Summary& pinned = w.pinned()[r].summary;
    ASSERT_EQ(pinned.axes.size(), core.axes.size());
    for (std::size_t a = 0; a < core.axes.size(); ++a) {
      EXPECT_EQ(pinned.axes[a].rmse, core.axes[a].rmse);
      EXPECT_EQ(pinned.axes[a].sse, core.axes[a].sse);
      EXPECT_EQ(pinned.axes[a].max_abs_error, core.axes[a].max_abs_error);
    }
    EXPECT_EQ(pinned.control_effort, core.control_effort);
    EXPECT_EQ(w.pinned()[r].rotor_hits, core.rotor_clamp_count);
    // The table shows them: rows 0-2 are the current run, then 3 rows per pinned run.
    for (std::size_t a = 0; a < 3; ++a) {
      const int row = 3 + 3 * r + static_cast<int>(a);
      EXPECT_EQ(t->item(row, ComparePanel::kRun)->text(), w.pinned()[r].name);
      EXPECT_EQ(t->item(row, ComparePanel::kAxis)->text().toStdString(), core.axes[a].axis);
      EXPECT_EQ(t->item(row, ComparePanel::kRmse)->text(),
                QString::number(core.axes[a].rmse, 'g', 4));
      EXPECT_EQ(t->item(row, ComparePanel::kSse)->text(),
                QString::number(core.axes[a].sse, 'g', 6));
    }
  }
  EXPECT_EQ(t->rowCount(), 9);
  EXPECT_TRUE(
      t->item(6, ComparePanel::kDiffers)->text().contains(QStringLiteral("mpc.Q_xy[0]: 40 → 100")))
      << t->item(6, ComparePanel::kDiffers)->text().toStdString();
  EXPECT_EQ(t->item(3, ComparePanel::kDiffers)->text(), QStringLiteral("(baseline)"));

  // Overlays: per pinned run x, y, z, φ, θ, ψ, Ω1..4 and |e|; one 3D path each.
  EXPECT_EQ(w.plots()->overlaySeriesCount(), 2 * 11);
  EXPECT_EQ(w.scene()->overlayCount(), 2);

  // The pinned set side by side in one CSV.
  const QString csv = dir.filePath(QStringLiteral("pinned.csv"));
  ASSERT_TRUE(w.exportPinnedCsv(csv).isEmpty());
  const QByteArray bytes = readAll(csv);
  EXPECT_TRUE(bytes.startsWith("published.t,published.x,published.y,published.z"));
  EXPECT_TRUE(bytes.contains(",Qx100.t,Qx100.x,"));
  EXPECT_EQ(bytes.count('\n'), 4002);
  // Each pinned run draws the signals of a chart in its own colour family, solid (never taken for
  // a dashed reference), with a legend entry per signal ("Qx100 y") while they fit beside the
  // plot (else one per run); the crosshair readout lists every run at its time.
  for (int c = 0; c < w.plots()->chartCount(); ++c) {
    int of_runs = 0;
    for (QAbstractSeries* s : w.plots()->chart(c)->series()) {
      if (!s->name().startsWith(QStringLiteral("published")) &&
          !s->name().startsWith(QStringLiteral("Qx100")))
        continue;
      ++of_runs;
      const auto* line = qobject_cast<QLineSeries*>(s);
      ASSERT_NE(line, nullptr);
      EXPECT_EQ(line->pen().style(), Qt::SolidLine) << s->name().toStdString();
    }
    EXPECT_GE(of_runs, 2) << "chart " << c;
    const QString text = w.plots()->view(c)->readout(10.0);
    EXPECT_TRUE(text.contains(QStringLiteral("\npublished: "))) << text.toStdString();
    EXPECT_TRUE(text.contains(QStringLiteral("\nQx100: "))) << text.toStdString();
  }
  // At 1560 x 960 every signal of every run has its own legend entry: the position plot's row
  // has no room for nine, so they stand in a column right of the plot.
  EXPECT_EQ(legendLabels(w.plots(), 0), utf8List({"x", "y", "z", "published x", "published y",
                                                  "published z", "Qx100 x", "Qx100 y", "Qx100 z"}));
  EXPECT_EQ(w.plots()->chart(0)->legend()->alignment(), Qt::AlignRight);
  EXPECT_EQ(legendLabels(w.plots(), 3),
            utf8List({"e_x", "e_y", "e_z", "|e|", "published |e|", "Qx100 |e|"}));
  // References are thin dashed lines ("x ref").
  bool x_ref = false;
  for (QAbstractSeries* s : w.plots()->chart(0)->series()) {
    if (s->name() != QStringLiteral("x ref")) continue;
    x_ref = true;
    EXPECT_EQ(qobject_cast<QLineSeries*>(s)->pen().style(), Qt::DashLine);
  }
  EXPECT_TRUE(x_ref);
  ASSERT_TRUE(w.exportPlot(-1, dir.filePath(QStringLiteral("pinned.png"))).isEmpty());
  w.clearPins();
  EXPECT_EQ(w.plots()->overlaySeriesCount(), 0);
  EXPECT_EQ(w.plots()->chart(0)->legend()->alignment(), Qt::AlignBottom);  // back under the plot
  EXPECT_FALSE(w.exportPinnedCsv(csv).isEmpty());
}

namespace {
bool waitSweep(SweepDialog* d) {
  return waitUntil([d] { return !d->isRunning(); });
}
}  // namespace

TEST(SweepStudio, AHeatMapOfTwoParametersWhoseCellsLoadTheirRun) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(w.model()->edit("duration", "4").empty());
  SweepDialog* d = w.sweepDialog();
  d->reload();
  d->setSecondAxisEnabled(true);
  d->setAxis(0, "mpc.hc", 6, 18, 3, false);  // hc <= hp = 18 stays valid
  d->setAxis(1, "mpc.R_xy[0]", 1, 25, 3, true);
  d->resize(700, 800);
  d->show();
  ASSERT_TRUE(d->start());
  ASSERT_TRUE(waitSweep(d));
  ASSERT_EQ(d->points().size(), 9u);
  // Cells are core evaluations of the same scenarios.
  const SweepSpec spec = d->spec();
  for (int idx : {0, 4, 8}) {
    Scenario s = w.model()->scenario();
    s.mpc.hc = static_cast<int>(d->points()[idx].values[0]);
    ASSERT_TRUE(s.validate().empty());
    s.mpc.R_xy[0] = d->points()[idx].values[1];
    EXPECT_EQ(d->points()[idx].cost.cost, evaluateCost(s, spec.cost).cost) << idx;
  }
  // The heat map's cells map back to grid indices; a click loads (hc = 18, R_xy[0] = 5).
  HeatMap* h = d->heatMap();
  const QRect cell = h->cellRect(2, 1);
  EXPECT_EQ(h->cellAt(cell.center()), std::make_pair(2, 1));
  const int steps = w.model()->undoStack()->count();
  const QRect low = h->cellRect(0, 2);  // hc = 6, R_xy[0] = 25
  QTest::mouseClick(h, Qt::LeftButton, Qt::NoModifier, low.center());
  EXPECT_EQ(w.model()->scenario().mpc.hc, 6);
  EXPECT_DOUBLE_EQ(w.model()->scenario().mpc.R_xy[0], 25.0);
  // ... and the window shows that run at once, the same as a headless run of those values.
  ASSERT_TRUE(waitInstant(w));
  w.repaintNow();
  Simulation loaded(w.model()->scenario());
  loaded.run();
  ASSERT_EQ(w.store().samples().size(), loaded.log().size());
  EXPECT_EQ(w.store().samples().back().s, loaded.log().back().s);
  EXPECT_EQ(w.model()->undoStack()->count(), steps + 1);
  w.model()->undoStack()->undo();  // one step back to the preset's values
  EXPECT_EQ(w.model()->scenario().mpc.hc, 18);
  EXPECT_DOUBLE_EQ(w.model()->scenario().mpc.R_xy[0], 5.0);
}

TEST(SweepStudio, RangeFieldsTakeAnyDoubleAndShowItsShortestForm) {
  // The sweep's and the Monte Carlo study's value fields and the tuning's effort weight
  // (NumberSpinBox): with
  // QDoubleSpinBox's 6 fixed decimals the drag factor d = 7.5e-7 could not be entered, and
  // "5e-7" typed became 57 (the 'e' and the '-' were dropped).
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  SweepDialog* d = w.sweepDialog();
  d->reload();
  d->show();
  NumberSpinBox* from = d->fromBox(0);
  NumberSpinBox* to = d->toBox(0);
  auto type = [](NumberSpinBox* box, const char* text) {
    box->selectAll();
    QTest::keyClicks(box, QString::fromLatin1(text));
    QFocusEvent out(QEvent::FocusOut, Qt::TabFocusReason);  // leaving the field
    QApplication::sendEvent(box, &out);
  };
  type(from, "5e-7");
  type(to, "1.25E-6");
  EXPECT_EQ(from->value(), 5e-7);
  EXPECT_EQ(to->value(), 1.25e-6);
  EXPECT_EQ(from->text(), QStringLiteral("5e-07"));
  d->setAxis(0, "vehicle.drag_coeff", from->value(), to->value(), 3, false);
  const SweepSpec spec = d->spec();
  ASSERT_EQ(spec.axes.at(0).values.size(), 3u);
  EXPECT_EQ(spec.axes[0].values.front(), 5e-7);
  EXPECT_EQ(spec.axes[0].values.back(), 1.25e-6);
  // The shortest round-trip form: integers without decimals, no digits lost.
  for (const auto& [v, shown] : {std::pair{18.0, "18"},
                                 {0.5, "0.5"},
                                 {-0.25, "-0.25"},
                                 {3.13e-5, "3.13e-05"},
                                 {0.1 + 0.2, "0.30000000000000004"}}) {
    from->setValue(v);
    EXPECT_EQ(from->value(), v);
    EXPECT_EQ(from->text(), QString::fromLatin1(shown));
  }
  // No letters; an unfinished number ("1e-") left behind goes back to the value it had.
  from->setValue(2);
  type(from, "abc");
  EXPECT_EQ(from->value(), 2.0);
  EXPECT_EQ(from->text(), QStringLiteral("2"));
  type(from, "1e-");
  EXPECT_EQ(from->value(), 2.0);  // not 1, the number on the way
  EXPECT_EQ(from->text(), QStringLiteral("2"));
  // Out of the field's range (+-1e9): not taken.
  type(from, "1e12");
  EXPECT_EQ(from->value(), 2.0);
  // Typed without leaving the field: not taken until it is committed (the dialogs' Run does).
  from->selectAll();
  QTest::keyClicks(from, QStringLiteral("3e-7"));
  EXPECT_EQ(from->value(), 2.0);
  from->commit();
  EXPECT_EQ(from->value(), 3e-7);
  // The arrows change the second significant digit.
  EXPECT_EQ(from->stepped(7.5e-7, 1), 7.6e-7);
  EXPECT_EQ(from->stepped(20, -1), 19.0);
  EXPECT_EQ(from->stepped(0, 1), 0.1);
  EXPECT_EQ(from->stepped(-0.5, 2), -0.48);
  EXPECT_EQ(from->stepped(1e9, 1), 1e9);  // the range's end
  from->setValue(7.5e-7);
  QTest::keyClick(from, Qt::Key_Up);
  EXPECT_EQ(from->value(), 7.6e-7);
  // The Monte Carlo study's fields are the same kind: a uniform draw of d between two small
  // values keeps both.
  MonteCarloDialog* mc = w.monteCarloDialog();
  mc->reload();
  mc->setParameter(0, true, "vehicle.drag_coeff", Distribution::kUniform, 6e-7, 9e-7);
  for (int i = 1; i < MonteCarloDialog::kRows; ++i)
    mc->setParameter(i, false, "vehicle.mass", Distribution::kRelative, 10, 0);
  type(mc->valueBox(0, 1), "8.5e-7");
  const MonteCarloSpec ms = mc->spec();
  ASSERT_EQ(ms.parameters.size(), 1u);
  EXPECT_EQ(ms.parameters[0].low, 6e-7);
  EXPECT_EQ(ms.parameters[0].high, 8.5e-7);
  EXPECT_EQ(mc->valueBox(0, 0)->text(), QStringLiteral("6e-07"));
  // And the tuning's effort weight.
  TuningDialog* tuning = w.tuningDialog();
  type(tuning->effortBox(), "2.5e-5");
  EXPECT_EQ(tuning->spec().cost.effort_weight, 2.5e-5);
  EXPECT_EQ(tuning->effortBox()->text(), QStringLiteral("2.5e-05"));
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(SweepStudio, ALogSweepHasALogAxisAndAFlatCostStillShowsItsValues) {
  // A log-spaced sweep is drawn on a log axis (its points evenly apart, not crowded at the low
  // end), a linear one on a linear axis. A cost that hardly changes over the range (the drag
  // factor d, which only the yaw feels) is drawn in an axis range around it with the values
  // readable, and the status says so; before, a spread below QtCharts' 1e-12 left the axis at
  // 0..1 with the line across it.
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(w.model()->edit("duration", "4").empty());
  SweepDialog* d = w.sweepDialog();
  d->reload();
  d->setSecondAxisEnabled(false);
  d->show();
  QChart* c = d->lineChart();
  d->setAxis(0, "mpc.R_xy[0]", 0.5, 50, 3, true);
  ASSERT_TRUE(d->start());
  ASSERT_TRUE(waitSweep(d));
  auto* log_x = qobject_cast<QLogValueAxis*>(c->axes(Qt::Horizontal).value(0));
  ASSERT_NE(log_x, nullptr);
  EXPECT_DOUBLE_EQ(log_x->min(), 0.5);
  EXPECT_DOUBLE_EQ(log_x->max(), 50);
  EXPECT_EQ(c->series().at(0)->attachedAxes().size(), 2);
  d->setAxis(0, "vehicle.drag_coeff", 5e-7, 1e-6, 3, false);
  ASSERT_TRUE(d->start());
  ASSERT_TRUE(waitSweep(d));
  auto* x = qobject_cast<QValueAxis*>(c->axes(Qt::Horizontal).value(0));
  auto* y = qobject_cast<QValueAxis*>(c->axes(Qt::Vertical).value(0));
  ASSERT_NE(x, nullptr);
  ASSERT_NE(y, nullptr);
  EXPECT_EQ(c->axes(Qt::Horizontal).size(), 1);
  EXPECT_DOUBLE_EQ(x->min(), 5e-7);
  EXPECT_DOUBLE_EQ(x->max(), 1e-6);
  double lo = INFINITY, hi = -INFINITY;
  for (const SweepPoint& p : d->points()) {
    lo = std::min(lo, p.cost.cost);
    hi = std::max(hi, p.cost.cost);
  }
  ASSERT_GT(lo, 1.0);             // the circle's SSE, far from the default 0..1
  EXPECT_LE(hi - lo, 1e-6 * hi);  // flat: d hardly changes it
  EXPECT_LE(y->min(), lo);        // the curve is inside the axis ...
  EXPECT_GE(y->max(), hi);
  EXPECT_LT(y->max() - y->min(), 1e-3 * hi);  // ... which is around it, not 0..1
  EXPECT_TRUE(d->statusText().contains(QStringLiteral("less than 1 ppm")))
      << d->statusText().toStdString();
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(SweepStudio, LargeSweepsNeedConfirmationAndBadPathsAreNamed) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  SweepDialog* d = w.sweepDialog();
  d->reload();
  d->setSecondAxisEnabled(true);
  d->setAxis(0, "mpc.hp", 1, 100, 100, false);
  d->setAxis(1, "mpc.hc", 1, 100, 100, false);
  long asked = 0;
  d->confirmLarge = [&](long runs) {
    asked = runs;
    return false;
  };
  EXPECT_FALSE(d->start());
  EXPECT_EQ(asked, 10000);
  EXPECT_FALSE(d->isRunning());
  d->setSecondAxisEnabled(false);
  d->setAxis(0, "mpc.hpp", 1, 10, 5, false);
  EXPECT_FALSE(d->start());
  EXPECT_TRUE(d->statusText().contains(QStringLiteral("mpc.hp"))) << d->statusText().toStdString();
}

TEST(DesktopRun, AnEditAfterTheRunEndedWaitsForResetAndSaysSo) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-yaw")));
  ASSERT_TRUE(w.model()->edit("duration", "2").empty());
  ASSERT_TRUE(runToEnd(w));
  const State end = w.store().samples().back().s;
  w.vehiclePanel()->editor("vehicle.mass")->commitText(QStringLiteral("1.3"));
  EXPECT_TRUE(w.statusBar()->currentMessage().contains(QStringLiteral("press Reset")))
      << w.statusBar()->currentMessage().toStdString();
  QTest::qWait(50);
  w.repaintNow();
  EXPECT_EQ(w.store().samples().back().s, end) << "the finished run is kept";
  w.resetRun();
  ASSERT_TRUE(runToEnd(w));
  Scenario heavier = *preset("pid-yaw");
  heavier.duration_s = 2;
  heavier.vehicle.mass_kg = 1.3;
  Simulation fresh(heavier);
  fresh.run();
  EXPECT_EQ(w.store().samples().back().s, fresh.log().back().s) << "Reset flies the new value";
}

TEST(RunsOwnTheirData, APinAfterAnEditThatWaitsForResetGetsTheRunsOwnScenario) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-altitude")));
  ASSERT_TRUE(w.model()->edit("duration", "3").empty());
  ASSERT_TRUE(runToEnd(w));
  // After the run: the editor changes, the run on screen does not.
  ASSERT_TRUE(w.model()->edit("pid.z.P", "2").empty());
  ASSERT_TRUE(w.pinCurrentRun(QStringLiteral("flown")));
  const PinnedRun& p = w.pinned().front();
  EXPECT_EQ(p.scenario.pid.z.P, preset("pid-altitude")->pid.z.P) << "the run's gain, not the edit";
  EXPECT_EQ(p.scenario.duration_s, 3);
  // Its metrics are the core's of that run.
  Scenario flown = *preset("pid-altitude");
  flown.duration_s = 3;
  Simulation sim(flown);
  sim.run();
  ASSERT_EQ(p.summary.axes.size(), summarize(sim, 0).axes.size());
  EXPECT_EQ(p.summary.axes[0].sse, summarize(sim, 0).axes[0].sse);
}

TEST(RunsOwnTheirData, TheMetricsTableShowsTheRunOnScreenAndMarksItPartialWhileRunning) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-roll")));
  ASSERT_TRUE(w.model()->edit("duration", "2").empty());
  ASSERT_TRUE(runToEnd(w));
  QTableWidget* t = w.comparePanel()->table();
  ASSERT_GT(t->rowCount(), 0);
  // Switch to an open-loop preset (no references: no axis metrics) and start it, paced.
  ASSERT_TRUE(w.openScenario(QStringLiteral("openloop-roll")));
  w.setPacing(1);
  w.run();
  ASSERT_TRUE(waitUntil([&] {
    w.repaintNow();
    return w.status().t > 0.05;
  }));
  // While it runs, the table shows this run, marked partial; never pid-roll's numbers.
  for (int r = 0; r < t->rowCount(); ++r) {
    ASSERT_NE(t->item(r, ComparePanel::kRun), nullptr);
    const QTableWidgetItem* axis = t->item(r, ComparePanel::kAxis);
    EXPECT_TRUE(!axis || axis->text() != QStringLiteral("phi"))
        << "row " << r << " shows the previous run";
  }
  ASSERT_GT(t->rowCount(), 0);  // one row for a run without tracked axes
  EXPECT_EQ(t->item(0, ComparePanel::kRun)->text(), QStringLiteral("current (partial)"));
  ASSERT_TRUE(runToEnd(w));
  const Summary core = summarizeSamples(*preset("openloop-roll"), w.store().samples());
  EXPECT_EQ(core.axes.size(), 0u);
  EXPECT_EQ(w.status().scenario->name, "openloop-roll");
}

TEST(RunsOwnTheirData, ARunReplacedBeforeItWasShownNeverComesBackAsTheCurrentOne) {
  // Two descriptions opened back to back: the worker loads the first while the window already
  // holds the second. A take made between the two loads returns the first one's run, which the
  // window never showed; it must not be shown as the current run. (The guard before the load
  // generation, 51ad066, knew only the runs the window had shown, and let this one through.)
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(waitUntil([&] {
    w.repaintNow();
    return w.status().scenario && w.status().scenario->name == "mpc-circle";
  }));
  // The worker's thread is held before each of the two loads (events run in order there).
  struct Gate {
    std::mutex m;
    std::condition_variable cv;
    int open = 0;     // how many of the holds may pass
    int reached = 0;  // how many holds the worker has reached
    void hold(int n) {
      std::unique_lock lock(m);
      reached = n;
      cv.notify_all();
      cv.wait(lock, [&] { return open >= n; });
    }
    void let(int n) {
      std::lock_guard lock(m);
      open = n;
      cv.notify_all();
    }
    bool atHold(int n) {
      std::unique_lock lock(m);
      return cv.wait_for(lock, std::chrono::seconds(30), [&] { return reached >= n; });
    }
  };
  auto gate = std::make_shared<Gate>();
  struct Release {  // never leaves the worker held, whatever fails (before w joins its thread)
    std::shared_ptr<Gate> gate;
    ~Release() { gate->let(2); }
  } release{gate};
  QMetaObject::invokeMethod(
      w.worker(), [gate] { gate->hold(1); }, Qt::QueuedConnection);
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-roll")));
  QMetaObject::invokeMethod(
      w.worker(), [gate] { gate->hold(2); }, Qt::QueuedConnection);
  ASSERT_TRUE(w.openScenario(QStringLiteral("openloop-roll")));
  gate->let(1);
  ASSERT_TRUE(gate->atHold(2));  // pid-roll is loaded and published; openloop-roll is not yet
  for (int i = 0; i < 5; ++i) {
    w.repaintNow();
    ASSERT_TRUE(!w.status().scenario || w.status().scenario->name != "pid-roll")
        << "the replaced run came back as the current one";
    EXPECT_TRUE(w.store().samples().empty());
  }
  gate->let(2);
  ASSERT_TRUE(waitUntil([&] {
    w.repaintNow();
    return w.status().scenario && w.status().scenario->name == "openloop-roll";
  }));
  EXPECT_EQ(w.model()->scenario().name, "openloop-roll");
}

TEST(RunsOwnTheirData, ARejectedLiveEditDoesNotOutliveItsRun) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  w.stopAt(1.0);
  w.setPacing(SimulationWorker::kAsFastAsPossible);
  w.run();
  ASSERT_TRUE(waitPaused(w, 1.0));
  ASSERT_TRUE(w.model()->edit("duration", "30").empty());  // needs Reset
  ASSERT_TRUE(waitUntil([&] {
    w.repaintNow();
    return !w.status().rejected.empty();
  }));
  EXPECT_NE(w.status().rejected.find("duration"), std::string::npos) << w.status().rejected;
  w.resetRun();
  ASSERT_TRUE(waitUntil([&] {
    w.repaintNow();
    return w.status().scenario && w.status().scenario->duration_s == 30;
  }));
  EXPECT_TRUE(w.status().rejected.empty()) << w.status().rejected;
}

TEST(SweepStudio, IntegerAxesStayIntegersAndGreyCellsSayWhy) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(w.model()->edit("duration", "1").empty());
  SweepDialog* d = w.sweepDialog();
  d->reload();
  d->setSecondAxisEnabled(true);
  d->setAxis(0, "mpc.hp", 12, 22, 4, false);  // 12, 15.3, 18.7, 22 -> 12, 15, 19, 22
  d->setAxis(1, "mpc.R_xy[0]", 1, 25, 2, true);
  ASSERT_TRUE(d->start());
  ASSERT_TRUE(waitSweep(d));
  const SweepSpec spec = d->spec();
  ASSERT_EQ(spec.axes[0].values, (std::vector<double>{12, 15, 19, 22}));
  // hp = 12 < hc = 18 is invalid: grey, and the tooltip gives the reason.
  ASSERT_TRUE(d->points()[0].cost.diverged);
  const QString tip = d->heatMap()->cellText(0, 0);
  EXPECT_TRUE(tip.contains(QStringLiteral("penalised"))) << tip.toStdString();
  EXPECT_TRUE(tip.contains(QStringLiteral("mpc.hc"))) << tip.toStdString();
  EXPECT_FALSE(d->points()[4].cost.diverged);  // hp = 19 is fine
  EXPECT_TRUE(d->heatMap()->cellText(2, 0).contains(QStringLiteral("cost")));
}

TEST(DesktopEdit, NumbersAreShownToSixSignificantDigitsWithoutNoise) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  // Up on the 0.5 m radius steps by 1/100 of the slider range and commits the value as shown:
  // the field, the stored value and the undo text agree, without 0.6000000000000001 noise.
  NumberEditor* radius = w.scenarioPanel()->editor("reference.circle.radius");
  ASSERT_NE(radius, nullptr);
  radius->field()->setFocus();
  QTest::keyClick(radius->field(), Qt::Key_Up);
  const QString shown = radius->field()->text();
  EXPECT_LE(shown.size(), 8) << shown.toStdString();
  EXPECT_EQ(QString::fromStdString(formatNumber(w.model()->scenario().reference.circle.radius_m)),
            shown);
  EXPECT_EQ(w.model()->undoStack()->text(w.model()->undoStack()->count() - 1),
            QStringLiteral("Change reference.circle.radius to ") + shown);
  // A value with more digits (a tuning result) is shown to 6, the exact value in the tooltip,
  // and leaving the field unchanged changes nothing.
  ASSERT_TRUE(
      w.model()->editMany({{"vehicle.mass", "1.2345678912345"}}, QStringLiteral("t")).empty());
  NumberEditor* mass = w.vehiclePanel()->editor("vehicle.mass");
  EXPECT_EQ(mass->field()->text(), QStringLiteral("1.23457"));
  EXPECT_TRUE(mass->field()->toolTip().contains(QStringLiteral("Exact value: 1.2345678912345")))
      << mass->field()->toolTip().toStdString();
  const int steps = w.model()->undoStack()->count();
  mass->commitText(mass->field()->text());
  EXPECT_EQ(w.model()->undoStack()->count(), steps);
  EXPECT_EQ(w.model()->scenario().vehicle.mass_kg, 1.2345678912345);
  // Integers stay whole.
  ASSERT_TRUE(w.model()->editMany({{"mpc.hp", "123"}}, QStringLiteral("t")).empty());
  EXPECT_EQ(w.controllerPanel()->editor("mpc.hp")->field()->text(), QStringLiteral("123"));
}

TEST(DesktopEdit, OnePressOnASliderGrooveIsOneUndoStep) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.resize(1400, 900);
  w.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  NumberEditor* r = w.controllerPanel()->editor("mpc.R_xy[0]");
  w.controllerPanel()->ensureWidgetVisible(r);
  const int before = w.model()->undoStack()->count();
  const double start = w.model()->scenario().mpc.R_xy[0];
  // Press on the groove far right of the handle and hold: the slider page-steps until release.
  QSlider* s = r->slider();
  const QPoint groove(s->width() - 3, s->height() / 2);
  QTest::mousePress(s, Qt::LeftButton, {}, groove);
  QTest::qWait(900);  // auto-repeat: several page steps
  QTest::mouseRelease(s, Qt::LeftButton, {}, groove);
  EXPECT_GT(w.model()->scenario().mpc.R_xy[0], start);
  EXPECT_EQ(w.model()->undoStack()->count(), before + 1) << "one press, one undo step";
  w.model()->undoStack()->undo();
  EXPECT_EQ(w.model()->scenario().mpc.R_xy[0], start);
}

TEST(DesktopConventions, HelpMenuShortcutsTooltipsAndEveryDockInTheViewMenu) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
  w.activateWindow();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  QStringList menus;
  QMenu* view = nullptr;
  QMenu* help = nullptr;
  for (QAction* m : w.menuBar()->actions()) {
    menus << QString(m->text()).remove(QLatin1Char('&'));
    if (menus.back() == QStringLiteral("View")) view = m->menu();
    if (menus.back() == QStringLiteral("Help")) help = m->menu();
  }
  ASSERT_NE(help, nullptr) << menus.join(QLatin1Char(',')).toStdString();
  EXPECT_EQ(help->actions().size(), 2);
  const QString about = w.aboutText();
  for (const char* word :
       {"Qt", "LGPL", "Eigen", "MPL", "nlohmann", "MIT", "thesis", "docs/model.md"})
    EXPECT_TRUE(about.contains(QLatin1String(word))) << word;
  // Redo answers both conventions; the shortcut list shows them and the plot gestures.
  QString redo_keys;
  for (const auto& [keys, what] : w.shortcutList())
    if (what == QStringLiteral("Redo")) redo_keys = keys;
  EXPECT_TRUE(redo_keys.contains(QStringLiteral("Ctrl+Y"))) << redo_keys.toStdString();
  EXPECT_TRUE(redo_keys.contains(QStringLiteral("Ctrl+Shift+Z"))) << redo_keys.toStdString();
  bool wheel = false;
  for (const auto& [keys, what] : w.shortcutList())
    wheel = wheel || keys.contains(QStringLiteral("wheel"));
  EXPECT_TRUE(wheel);
  // Ctrl+Y redoes.
  ASSERT_TRUE(w.model()->edit("vehicle.mass", "1.3").empty());
  w.model()->undoStack()->undo();
  EXPECT_EQ(w.model()->scenario().vehicle.mass_kg, 1.0);
  QTest::keyClick(&w, Qt::Key_Y, Qt::ControlModifier);
  EXPECT_EQ(w.model()->scenario().vehicle.mass_kg, 1.3);
  // Toolbar tooltips name their shortcut.
  for (QToolBar* tb : w.findChildren<QToolBar*>()) {
    for (QAction* a : tb->actions()) {
      if (a->shortcut().isEmpty()) continue;
      EXPECT_TRUE(a->toolTip().contains(a->shortcut().toString(QKeySequence::NativeText)))
          << a->toolTip().toStdString();
    }
  }
  // Every dock can be brought back from the View menu; Compare runs waits for a pinned run.
  ASSERT_NE(view, nullptr);
  for (QDockWidget* d : w.findChildren<QDockWidget*>())
    EXPECT_TRUE(view->actions().contains(d->toggleViewAction())) << d->windowTitle().toStdString();
  EXPECT_FALSE(w.comparePanel()->isVisible());
  w.setPacing(SimulationWorker::kAsFastAsPossible);
  w.run();
  QElapsedTimer clock;
  clock.start();
  while (!w.runEnded() && clock.elapsed() < 30000)
    QTest::qWait(20);
  w.repaintNow();
  ASSERT_TRUE(w.pinCurrentRun(QStringLiteral("base")));
  EXPECT_TRUE(w.comparePanel()->isVisible());
}

namespace {
/// True when v is 1, 2 or 5 times a power of ten.
bool oneTwoFive(double v) {
  const double mag = std::pow(10.0, std::floor(std::log10(v) + 1e-9));
  const double m = v / mag;
  return std::abs(m - 1) < 1e-9 || std::abs(m - 2) < 1e-9 || std::abs(m - 5) < 1e-9;
}
}  // namespace

TEST(DesktopPlots, TicksStayOnOneTwoFiveAndTheCrosshairOnItsTime) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.resize(1400, 900);
  w.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(runToEnd(w));
  w.repaintNow();
  PlotView* view = w.plots()->view(0);
  QChart* chart = w.plots()->chart(0);
  view->showCrosshairAt(12.75);
  auto crossTime = [&] {
    QGraphicsLineItem* line = nullptr;
    for (QGraphicsItem* it : chart->childItems())
      if (auto* l = dynamic_cast<QGraphicsLineItem*>(it)) line = l;
    if (!line || !line->isVisible()) return std::nan("");
    return chart->mapToValue(QPointF(line->line().x1(), 0)).x();
  };
  const double px = 40.0 / chart->plotArea().width();  // one pixel in seconds, unzoomed
  EXPECT_NEAR(crossTime(), 12.75, px);
  // Scripted zooms and pans to odd ranges: ticks on 1-2-5 multiples, crosshair on 12.75 s.
  const QRectF area = chart->plotArea();
  for (const QRectF& r :
       {QRectF(area.left() + 0.13 * area.width(), area.top(), 0.37 * area.width(), area.height()),
        QRectF(area.left() + 0.21 * area.width(), area.top() + 7, 0.53 * area.width(),
               0.61 * area.height())}) {
    chart->zoomIn(r);
    chart->scroll(-9, 5);
    for (QAbstractAxis* ax : chart->axes()) {
      auto* a = qobject_cast<QValueAxis*>(ax);
      ASSERT_NE(a, nullptr);
      EXPECT_EQ(a->tickType(), QValueAxis::TicksDynamic);
      EXPECT_EQ(a->tickAnchor(), 0.0);
      EXPECT_TRUE(oneTwoFive(a->tickInterval())) << a->tickInterval();
      const double n = (a->max() - a->min()) / a->tickInterval();
      EXPECT_GE(n, 2.0);
      EXPECT_LE(n, 11.0);
    }
    const auto* x = qobject_cast<QValueAxis*>(chart->axes(Qt::Horizontal).front());
    if (x->min() <= 12.75 && 12.75 <= x->max()) {
      EXPECT_NEAR(crossTime(), 12.75, (x->max() - x->min()) / chart->plotArea().width());
    } else {
      EXPECT_TRUE(std::isnan(crossTime())) << "hidden while its time is out of view";
    }
  }
  w.plots()->resetZoom();
  EXPECT_NEAR(crossTime(), 12.75, px);
  EXPECT_EQ(view->crosshairTime(), 12.75);
}

TEST(DesktopPlots, TheTimeAxisFitsARunThatEndsEarly) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-setpoint")));
  ASSERT_TRUE(w.model()->edit("mpc.tilt_limit", "\"none\"").empty());  // diverges (README)
  ASSERT_TRUE(runToEnd(w));
  w.repaintNow();
  ASSERT_EQ(w.status().status, quadtrack::RunStatus::kDiverged);
  const double t_end = w.status().t;
  ASSERT_LT(t_end, 10.0);
  const auto* x = qobject_cast<QValueAxis*>(w.plots()->chart(0)->axes(Qt::Horizontal).front());
  EXPECT_GE(x->max(), t_end);
  EXPECT_LE(x->max(), 2 * t_end + 1e-9) << "the 20 s axis would hide a run of " << t_end << " s";
}

TEST(Desktop3D, TheViewFramesTheVehicleTheStartAndTheTarget) {
  // After Reset 3D view and at the end of the run, the vehicle, the start and (set points) the
  // target project inside the viewport, on the thesis's set point (9, 8, 10) m, a PID step and
  // a 5 m circle. The camera matrices need no rendering, so this runs offscreen.
  struct Case {
    const char* preset;
    std::vector<std::string> sets;
  };
  for (const Case& c : {Case{"mpc-setpoint", {}}, Case{"pid-roll", {}},
                        Case{"mpc-circle", {"reference.circle.radius=5"}}}) {
    SCOPED_TRACE(c.preset);
    MainWindow w;
    Captured errors;
    captureErrors(w, errors);
    w.resize(1400, 900);
    w.show();
    ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
    ASSERT_TRUE(w.openScenario(QString::fromLatin1(c.preset)));
    for (const std::string& set : c.sets) {
      const auto eq = set.find('=');
      ASSERT_TRUE(w.model()->edit(set.substr(0, eq), set.substr(eq + 1)).empty());
    }
    SceneView* v = w.scene();
    auto inside = [&](const QVector3D& p, const char* what) {
      const QVector3D ndc = v->project(p);
      EXPECT_TRUE(std::abs(ndc.x()) <= 1 && std::abs(ndc.y()) <= 1 && ndc.z() <= 1)
          << what << " at (" << p.x() << ", " << p.y() << ", " << p.z() << ") projects to ("
          << ndc.x() << ", " << ndc.y() << ", " << ndc.z() << ")";
    };
    v->resetView();
    inside(v->startMarker(), "start");
    inside(v->vehiclePosition(), "vehicle");
    if (v->hasTarget()) inside(v->targetMarker(), "target");
    ASSERT_TRUE(runToEnd(w));
    w.repaintNow();
    inside(v->vehiclePosition(), "vehicle at the end");
    inside(v->startMarker(), "start at the end");
    if (v->hasTarget()) inside(v->targetMarker(), "target at the end");
    for (std::size_t i = 0; i < v->flownPath().size(); i += 97)
      inside(v->flownPath()[i], "flown path");
    EXPECT_TRUE(v->legendText().contains(QStringLiteral("grid"))) << v->legendText().toStdString();
  }
}

TEST(DesktopReplay, ScrubbingPosesTheVehicleAtTheLoggedStateAndMovesEveryCursor) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(runToEnd(w));
  w.repaintNow();
  ASSERT_TRUE(w.replaySlider()->isEnabled());
  const auto& smp = w.store().samples();
  ASSERT_GT(smp.size(), 1000u);
  for (double t : {0.0, 2.75, 17.31, 40.0}) {
    ASSERT_TRUE(w.setReplayTime(t));
    const Sample& s = smp[w.store().nearest(t)];
    EXPECT_EQ(w.replayTime(), s.t);
    // The vehicle's pose is the logged state at that instant, exactly (floats of the doubles).
    const QMatrix4x4 m = w.scene()->vehicleTransform();
    EXPECT_EQ(m(0, 3), static_cast<float>(s.s[quadtrack::ix::x]));
    EXPECT_EQ(m(1, 3), static_cast<float>(s.s[quadtrack::ix::y]));
    EXPECT_EQ(m(2, 3), static_cast<float>(s.s[quadtrack::ix::z]));
    const Eigen::Matrix3d R = quadtrack::rotationWB(
        s.s[quadtrack::ix::phi], s.s[quadtrack::ix::theta], s.s[quadtrack::ix::psi]);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        EXPECT_EQ(m(r, c), static_cast<float>(R(r, c)));
    // One cursor: every plot's crosshair and the slider.
    for (int c = 0; c < w.plots()->chartCount(); ++c)
      EXPECT_EQ(w.plots()->view(c)->crosshairTime(), s.t) << "plot " << c;
    EXPECT_EQ(smp[static_cast<std::size_t>(w.replaySlider()->value())].t, s.t);
  }
  // The slider drives it too; playing advances through the stored run without re-simulating.
  w.replaySlider()->setValue(100);
  EXPECT_EQ(w.replayTime(), smp[100].t);
  const int rows = static_cast<int>(smp.size());
  w.setPacing(10);
  w.playReplay(true);
  QTest::qWait(400);
  EXPECT_GT(w.replayTime(), smp[100].t + 1.0) << "10x for 0.4 s: about 4 s of flight";
  w.playReplay(false);
  EXPECT_EQ(static_cast<int>(w.store().samples().size()), rows) << "no new samples: no re-run";
  EXPECT_TRUE(w.runEnded());
}

TEST(DesktopPlots, AnglesInDegreesReReadTheHistory) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-roll")));
  ASSERT_TRUE(runToEnd(w));
  w.repaintNow();
  double phi_max = 0;
  for (const Sample& s : w.store().samples())
    phi_max = std::max(phi_max, s.s[quadtrack::ix::phi]);
  auto seriesMax = [&] {
    double m = -1e300;
    for (const QPointF& p : seriesNamed(w.plots(), 1, QStringLiteral("φ"))->points())
      m = std::max(m, p.y());
    return m;
  };
  EXPECT_NEAR(seriesMax(), phi_max, 1e-12);
  w.plots()->setAnglesInDegrees(true);
  EXPECT_NEAR(seriesMax(), phi_max * 180 / std::numbers::pi, 1e-9);
  const auto* y = qobject_cast<QValueAxis*>(w.plots()->chart(1)->axes(Qt::Vertical).front());
  EXPECT_EQ(y->titleText(), QStringLiteral("angle [deg]"));
  EXPECT_GE(y->max(), phi_max * 180 / std::numbers::pi) << "the range follows";
  EXPECT_TRUE(w.plots()->view(1)->readout(10).contains(QStringLiteral("φ = 11.")))
      << w.plots()->view(1)->readout(10).toStdString();  // 0.2 rad = 11.46 deg
  w.plots()->setAnglesInDegrees(false);
  EXPECT_NEAR(seriesMax(), phi_max, 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Any signal in any plot: the signal browser and the arrangement of plots.

TEST(DesktopSignals, TheThesisPlotsAreTheDefaultWithALegendEntryPerSignal) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.setPersistLayout(false);
  w.resize(1400, 900);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-setpoint")));
  ASSERT_TRUE(runToEnd(w));
  ASSERT_EQ(w.plots()->plots(), PlotPanel::thesisPlots());
  ASSERT_EQ(w.plots()->chartCount(), 4);
  EXPECT_EQ(w.plots()->chartTitle(0), QStringLiteral("Position"));
  EXPECT_EQ(legendLabels(w.plots(), 0), utf8List({"x", "y", "z", "x ref", "y ref", "z ref"}));
  EXPECT_EQ(legendLabels(w.plots(), 2), utf8List({"Ω1", "Ω2", "Ω3", "Ω4"}));
  EXPECT_EQ(legendLabels(w.plots(), 3), utf8List({"e_x", "e_y", "e_z", "|e|"}));
  // x and its reference share a colour; the reference is thin and dashed.
  PlotTrace* x = seriesNamed(w.plots(), 0, QStringLiteral("x"));
  PlotTrace* xr = seriesNamed(w.plots(), 0, QStringLiteral("x ref"));
  ASSERT_TRUE(x && xr);
  EXPECT_EQ(x->pen().color(), xr->pen().color());
  EXPECT_EQ(xr->pen().style(), Qt::DashLine);
  EXPECT_LT(xr->pen().widthF(), x->pen().widthF());
}

TEST(DesktopSignals, ALegendWithoutRoomUnderItsPlotStandsBesideItAndComesBack) {
  // Qt Charts elides a legend row that does not fit ("x ref" became "x..." or nothing at
  // 1280 x 720 with QT_SCALE_FACTOR=1.5, seen under Xvfb): the entries then stand in a column
  // right of the plot, and go back under it when the plot is wide again.
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.setPersistLayout(false);
  w.resize(1400, 900);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-helix")));
  ASSERT_TRUE(runToEnd(w));
  const QStringList six = utf8List({"x", "y", "z", "x ref", "y ref", "z ref"});
  EXPECT_EQ(legendLabels(w.plots(), 0), six);
  EXPECT_EQ(w.plots()->chart(0)->legend()->alignment(), Qt::AlignBottom);
  // Narrow plots: the position plot's six entries need more than its width, the rotor speeds'
  // four ("Ω1".."Ω4") do not.
  w.resize(760, 900);
  QCoreApplication::processEvents();
  const QFontMetrics fm(w.plots()->chart(0)->legend()->font());
  double row = 0;
  for (const QString& label : six)
    row += fm.horizontalAdvance(label) + 1.5 * fm.height() + 4.0;
  ASSERT_GT(row, 0.92 * w.plots()->view(0)->width())
      << "the plot is " << w.plots()->view(0)->width() << " px wide: not narrow enough here";
  EXPECT_EQ(w.plots()->chart(0)->legend()->alignment(), Qt::AlignRight);
  EXPECT_EQ(legendLabels(w.plots(), 0), six);
  EXPECT_EQ(w.plots()->chart(2)->legend()->alignment(), Qt::AlignBottom);
  // The legend beside the plot is right of its plot area.
  const QRectF plot = w.plots()->chart(0)->plotArea();
  EXPECT_GE(w.plots()->chart(0)->legend()->geometry().left(), plot.right());
  w.resize(1400, 900);
  QCoreApplication::processEvents();
  EXPECT_EQ(w.plots()->chart(0)->legend()->alignment(), Qt::AlignBottom);
  EXPECT_EQ(legendLabels(w.plots(), 0), six);
}

TEST(DesktopSignals, TickedDraggedAndArrangedSignalsShowTheStoredHistory) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.setPersistLayout(false);
  w.resize(1400, 900);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(runToEnd(w));
  PlotPanel* p = w.plots();
  SignalBrowser* b = w.signalBrowser();
  // Every catalog signal is in the browser, under its group.
  for (const SignalInfo& s : signalCatalog()) {
    QTreeWidgetItem* it = b->item(QString::fromLatin1(s.key));
    ASSERT_NE(it, nullptr) << s.key;
    EXPECT_EQ(it->parent()->text(0), QString::fromUtf8(s.group)) << s.key;
  }
  // A new plot, then vz ticked into it: the series holds the run's vz, not a re-simulation.
  const long runs_before = w.status().run_id;
  QTest::mouseClick(b->addButton(), Qt::LeftButton);
  ASSERT_EQ(p->chartCount(), 5);
  EXPECT_EQ(b->selectedPlot(), 4);
  b->item(QStringLiteral("vz"))->setCheckState(0, Qt::Checked);
  ASSERT_EQ(p->plots()[4].signal_keys, QStringList{QStringLiteral("vz")});
  PlotTrace* vz = seriesNamed(p, 4, QStringLiteral("vz"));
  ASSERT_NE(vz, nullptr);
  double lo = 1e300, hi = -1e300;
  for (const Sample& s : w.store().samples()) {
    lo = std::min(lo, s.s[ix::vz]);
    hi = std::max(hi, s.s[ix::vz]);
  }
  double slo = 1e300, shi = -1e300;
  for (const QPointF& q : vz->points()) {
    slo = std::min(slo, q.y());
    shi = std::max(shi, q.y());
  }
  EXPECT_EQ(slo, lo);  // min/max decimation keeps the extremes exactly
  EXPECT_EQ(shi, hi);
  EXPECT_EQ(vz->points().back().x(), w.store().samples().back().t);
  EXPECT_EQ(w.status().run_id, runs_before) << "no re-simulation";
  const auto* y = qobject_cast<QValueAxis*>(p->chart(4)->axes(Qt::Vertical).front());
  EXPECT_EQ(y->titleText(), QStringLiteral("velocity [m/s]"));
  EXPECT_EQ(p->chartTitle(4), QStringLiteral("Velocity"));

  // A dragged U1 drops into the Position plot (the drop is applied after the event returns).
  auto* mime = new QMimeData;
  mime->setData(QString::fromLatin1(kSignalMime), QByteArrayLiteral("U1"));
  PlotView* target = p->view(0);
  QDragEnterEvent enter(QPoint(target->width() / 2, target->height() / 2), Qt::CopyAction, mime,
                        Qt::LeftButton, Qt::NoModifier);
  QCoreApplication::sendEvent(target->viewport(), &enter);
  EXPECT_TRUE(enter.isAccepted());
  QDropEvent drop(QPointF(target->width() / 2.0, target->height() / 2.0), Qt::CopyAction, mime,
                  Qt::LeftButton, Qt::NoModifier);
  QCoreApplication::sendEvent(target->viewport(), &drop);
  EXPECT_TRUE(drop.isAccepted());
  QTest::qWait(20);
  EXPECT_TRUE(p->plots()[0].signal_keys.contains(QStringLiteral("U1")));
  EXPECT_NE(seriesNamed(p, 0, QStringLiteral("U1")), nullptr);
  const auto* y0 = qobject_cast<QValueAxis*>(p->chart(0)->axes(Qt::Vertical).front());
  EXPECT_EQ(y0->titleText(), QStringLiteral("[m, N]"));  // mixed units say so
  delete mime;

  // Moved to the front and renamed; unticked; removed.
  b->selectPlot(4);
  QTest::mouseClick(b->upButton(), Qt::LeftButton);
  EXPECT_EQ(b->selectedPlot(), 3);
  EXPECT_EQ(p->plots()[3].signal_keys, QStringList{QStringLiteral("vz")});
  p->movePlot(3, 0);
  EXPECT_EQ(p->chartTitle(0), QStringLiteral("Velocity"));
  b->plotList()->item(0)->setText(QStringLiteral("Climb rate"));
  QTest::qWait(20);
  EXPECT_EQ(p->chartTitle(0), QStringLiteral("Climb rate"));
  b->selectPlot(0);
  EXPECT_EQ(b->item(QStringLiteral("vz"))->checkState(0), Qt::Checked);
  EXPECT_EQ(b->item(QStringLiteral("x"))->checkState(0), Qt::Unchecked);
  b->item(QStringLiteral("vz"))->setCheckState(0, Qt::Unchecked);
  EXPECT_TRUE(p->plots()[0].signal_keys.isEmpty());
  EXPECT_EQ(p->series(0).size(), 0u);
  QTest::mouseClick(b->removeButton(), Qt::LeftButton);
  EXPECT_EQ(p->chartCount(), 4);
  // The sheet export lays any number of plots out two per row.
  QTemporaryDir dir;
  p->addPlot({QString(), {QStringLiteral("psi_dot")}});
  ASSERT_EQ(p->chartCount(), 5);
  ASSERT_TRUE(w.exportPlot(-1, dir.filePath(QStringLiteral("five.png"))).isEmpty());
  QImage sheet(dir.filePath(QStringLiteral("five.png")));
  EXPECT_NEAR(static_cast<double>(sheet.height()) / sheet.width(),
              3.0 * p->view(0)->height() / (2.0 * p->view(0)->width()), 0.35)
      << "three rows of two";
  // Rates follow the degrees setting too.
  p->setAnglesInDegrees(true);
  const auto* yr = qobject_cast<QValueAxis*>(p->chart(4)->axes(Qt::Vertical).front());
  EXPECT_EQ(yr->titleText(), QStringLiteral("angular rate [deg/s]"));
  EXPECT_EQ(b->item(QStringLiteral("psi_dot"))->text(1), QStringLiteral("deg/s"));
  EXPECT_EQ(b->item(QStringLiteral("theta_ref"))->text(1), QStringLiteral("deg"));
  EXPECT_EQ(b->item(QStringLiteral("x"))->text(1), QStringLiteral("m"));
  p->setAnglesInDegrees(false);
  EXPECT_EQ(qobject_cast<QValueAxis*>(p->chart(4)->axes(Qt::Vertical).front())->titleText(),
            QStringLiteral("angular rate [rad/s]"));
  QTest::mouseClick(b->defaultsButton(), Qt::LeftButton);
  EXPECT_EQ(p->plots(), PlotPanel::thesisPlots());
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(DesktopSignals, TheArrangementIsSavedWithTheWindowStateAndBadSavedValuesAreRefused) {
  const std::vector<PlotSpec> mine = {
      {QStringLiteral("Speeds"), {QStringLiteral("vx"), QStringLiteral("speed")}},
      {QString(), {QStringLiteral("U2"), QStringLiteral("U3"), QStringLiteral("U4")}},
      {QString(), {QStringLiteral("e_phi")}}};
  {
    MainWindow w;
    w.plots()->setPlots(mine);  // saved when it changes
  }
  {
    MainWindow w;
    EXPECT_EQ(w.plots()->plots(), mine);
    EXPECT_EQ(w.plots()->chartTitle(1), QStringLiteral("Inputs U1..U4"));
    const auto* y = qobject_cast<QValueAxis*>(w.plots()->chart(1)->axes(Qt::Vertical).front());
    EXPECT_EQ(y->titleText(), QString::fromUtf8("torque [N·m]"));
    w.plots()->setPlots(PlotPanel::thesisPlots());
  }
  {
    MainWindow w;
    EXPECT_EQ(w.plots()->plots(), PlotPanel::thesisPlots());
  }
  // Round trip, and refusals that name what is wrong; unknown keys are dropped.
  PlotPanel panel;
  panel.setPlots(mine);
  EXPECT_EQ(PlotPanel::plotsFromJson(panel.plotsToJson()), mine);
  QString why;
  EXPECT_TRUE(PlotPanel::plotsFromJson(QStringLiteral("{\"plots\": [}"), &why).empty());
  EXPECT_TRUE(why.contains(QStringLiteral("offset"))) << why.toStdString();
  EXPECT_TRUE(PlotPanel::plotsFromJson(QStringLiteral("{\"plots\": []}"), &why).empty());
  EXPECT_TRUE(why.contains(QStringLiteral("non-empty array"))) << why.toStdString();
  EXPECT_TRUE(
      PlotPanel::plotsFromJson(QStringLiteral("{\"plots\": [{\"title\": 1}]}"), &why).empty());
  EXPECT_TRUE(why.contains(QStringLiteral("plot 1 needs a \"signals\" array")))
      << why.toStdString();
  const auto dropped =
      PlotPanel::plotsFromJson(QStringLiteral("{\"plots\": [{\"signals\": [\"x\", \"warp\"]}]}"));
  ASSERT_EQ(dropped.size(), 1u);
  EXPECT_EQ(dropped[0].signal_keys, QStringList{QStringLiteral("x")});
  // Removing the last plot keeps one (empty) plot to drop signals into.
  panel.setPlots({{QString(), {QStringLiteral("x")}}});
  panel.removePlot(0);
  EXPECT_EQ(panel.chartCount(), 1);
  EXPECT_EQ(panel.chartTitle(0), QStringLiteral("Empty plot: drop signals here"));
}

TEST(Desktop3D, ALongFlownPathIsDrawnInSegmentsJoinedAtTheirEnds) {
  // The flown path is a SegmentedLine: segments of at most kSegmentPoints vertices, each
  // starting at the last vertex of the one before. Fed in batches that end just before, on and
  // just after the segments' boundaries, the segments in use must hold the path end to end
  // (each joint once), each with the room of one segment (never a larger whole upload), and a
  // new run must draw one segment again.
  constexpr std::size_t k = SegmentedLine::kSegmentPoints;
  EXPECT_EQ(SegmentedLine::segmentsFor(2), 1u);
  EXPECT_EQ(SegmentedLine::segmentsFor(k), 1u);
  EXPECT_EQ(SegmentedLine::segmentsFor(k + 1), 2u);
  EXPECT_EQ(SegmentedLine::segmentsFor(2 * k - 1), 2u);
  EXPECT_EQ(SegmentedLine::segmentsFor(2 * k), 3u);
  EXPECT_EQ(SegmentedLine::segmentsFor(SceneView::kMaxPathPoints), 49u);
  Scenario sc = *preset("mpc-circle");
  sc.duration_s = 1000;
  const auto sample = [](long i) {
    Sample s{};
    s.t = 0.01 * static_cast<double>(i);
    s.s.setZero();
    s.s[ix::x] = std::cos(s.t);
    s.s[ix::y] = std::sin(s.t);
    s.pos_ref.setZero();
    s.euler_ref.setConstant(std::nan(""));
    return s;
  };
  SceneView v;
  v.clear(sc);
  long fed = 0;
  for (const long until :
       {100L, static_cast<long>(k) - 1, static_cast<long>(k), static_cast<long>(k) + 1,
        static_cast<long>(2 * k) - 2, static_cast<long>(2 * k) + 500, 70000L}) {
    std::vector<Sample> batch;
    while (fed < until)
      batch.push_back(sample(fed++));
    v.append(batch);
    v.redraw();
    const SegmentedLine& line = v.flownLine();
    const std::size_t n = v.flownPath().size();
    ASSERT_EQ(line.segmentsInUse(), SegmentedLine::segmentsFor(n)) << n;
    ASSERT_EQ(line.vertexCount(), static_cast<int>(n)) << n;
    ASSERT_EQ(line.bufferPoints(), v.flownPath()) << n;
    for (std::size_t i = 0; i < line.segmentsInUse(); ++i) {
      ASSERT_EQ(line.segment(i).room(), k) << "segment " << i << " at " << n;
      if (i == 0) continue;
      ASSERT_EQ(line.segment(i).bufferPoints().front(), line.segment(i - 1).bufferPoints().back())
          << "joint " << i << " at " << n;
    }
  }
  EXPECT_EQ(v.flownLine().segmentsInUse(), 18u);  // 70 000 points
  v.clear(sc);
  v.append({sample(0), sample(1), sample(2)});
  v.redraw();
  EXPECT_EQ(v.flownLine().segmentsInUse(), 1u);
  EXPECT_EQ(v.flownLine().bufferPoints(), v.flownPath());
}

TEST(Desktop3D, ALongRunsReferenceIsDrawnAlongTheReferenceNotAcrossIt) {
  // The 3D reference is drawn as dashes between consecutive samples. 2000 samples over a
  // 100 000 s circle (a sample every 50 s, the period 40 s) made every dash a chord across the
  // circle. Now a sample every 0.02 s up to 100 000 samples (every 1 s here): each dash follows
  // the path (at most the distance flown in 1 s along the circle and z, ~0.32 m, against the
  // scene's ~4 m).
  Scenario sc = *preset("mpc-circle");
  SceneView v;
  v.setReference(sc);
  EXPECT_EQ(v.referencePathPoints(), SceneView::kMinReferencePoints) << "40 s: as before";
  sc.duration_s = 100000;
  v.setReference(sc);
  const std::vector<QVector3D>& ref = v.referencePath();
  ASSERT_EQ(static_cast<int>(ref.size()), SceneView::kMaxReferencePoints);
  float longest = 0, zlo = ref[0].z(), zhi = ref[0].z();
  for (std::size_t i = 0; i + 1 < ref.size(); i += 2)
    longest = std::max(longest, (ref[i + 1] - ref[i]).length());
  for (const QVector3D& p : ref) {
    zlo = std::min(zlo, p.z());
    zhi = std::max(zhi, p.z());
    // On the circle of radius 0.5 m about the z axis (the reference's own points).
    EXPECT_NEAR(std::hypot(p.x(), p.y()), 0.5, 1e-5);
  }
  // z = 3 - 2 cos(pi t / 20) moves at most 2 pi / 20 = 0.314 m/s; x-y at 0.5 pi / 20 m/s.
  EXPECT_LE(longest, 0.33f);
  EXPECT_NEAR(zhi - zlo, 4.0, 1e-3);
}

TEST(WindowProcess, AWindowOnASmallScreenOpensMaximizedUntilItsGeometryIsSaved) {
  // The offscreen screen (800 x 600) is smaller than the default 1500 x 950: sized to all of it,
  // a window manager's frame would push the status bar off the screen, so it opens maximized.
  QSettings().remove(QStringLiteral("window"));
  const QSize avail = QGuiApplication::primaryScreen()->availableGeometry().size();
  ASSERT_LT(avail.height(), 950) << "the offscreen screen";
  {
    MainWindow w;
    w.confirmDiscard = [] { return true; };
    EXPECT_TRUE(w.opensMaximized());
    // Closing saves the window's geometry (per screen size): it is restored as it was.
    w.show();
    ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
    w.close();
  }
  {
    MainWindow w;
    EXPECT_FALSE(w.opensMaximized()) << "a saved geometry is restored instead";
  }
  QSettings().remove(QStringLiteral("window"));
  MainWindow fresh;
  EXPECT_TRUE(fresh.opensMaximized());
}

TEST(WindowProcess, TheEditorsTabTitlesAreWholeAt1280x720) {
  // At 1280 x 720 (and 1920 x 1080 at 150 %) the editors' column took the panels' width and four
  // of its five tab titles were elided ("Disturbanc..."). The default layout gives the column
  // the tab bar's width with every title whole.
  QSettings().remove(QStringLiteral("window"));
  MainWindow w;
  w.confirmDiscard = [] { return true; };
  w.resetLayout(QSize(1280, 720));
  w.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
  QTabBar* editors = nullptr;
  for (QTabBar* bar : w.findChildren<QTabBar*>())
    for (int i = 0; i < bar->count(); ++i)
      if (bar->tabText(i) == QStringLiteral("Disturbances")) editors = bar;
  ASSERT_NE(editors, nullptr);
  ASSERT_EQ(editors->count(), 5);
  const int needed = w.editorTabsWidth();
  EXPECT_GT(needed, 300) << "five titles";
  EXPECT_GE(editors->width(), needed) << "the titles are elided";
  EXPECT_LE(editors->width(), 1280 * 2 / 5 + 20) << "the plots keep the rest";
  w.close();
}

TEST(WindowProcess, EveryToolWindowFitsASmallScreen) {
  // At 1280 x 720 (or 1920 x 1080 at 150 %) the Monte Carlo study opened 820 x 860 and its
  // buttons lay below the screen. Each tool window of the Tools menu must open within the
  // screen's available area, with room for a window manager's frame (screen_fit.h), on the
  // offscreen screen (lower than the study's wish) and, by its layout's minimum, at 1280 x 720.
  MainWindow w;
  w.confirmDiscard = [] { return true; };
  const QRect avail = QGuiApplication::primaryScreen()->availableGeometry();
  ASSERT_LT(avail.height() - 60, 860) << "the offscreen screen bounds the study's height";
  const std::vector<std::pair<const char*, QWidget*>> tools = {
      {"tuning", w.tuningDialog()},
      {"sweep", w.sweepDialog()},
      {"Monte Carlo", w.monteCarloDialog()},
      {"learning", w.learnDialog()}};
  for (const auto& [name, d] : tools) {
    ASSERT_NE(d, nullptr) << name;
    d->show();
    ASSERT_TRUE(QTest::qWaitForWindowExposed(d)) << name;
    // Its size: the screen's area less the allowance, unless its layout needs more (on this
    // screen only the sweep's width: its minimum is wider than 800 - 40 pixels) ...
    const QSize size = d->size(), least = d->minimumSizeHint();
    EXPECT_LE(size.width(), std::max(avail.width() - 40, least.width())) << name;
    EXPECT_LE(size.height(), std::max(avail.height() - 60, least.height())) << name;
    EXPECT_LT(size.height(), 860) << name << ": the study's wish is bounded";
    // ... and its layout fits 1280 x 720 with the allowance.
    EXPECT_LE(least.width(), 1280 - 40) << name << " needs " << least.width();
    EXPECT_LE(least.height(), 720 - 60) << name << " needs " << least.height();
    d->close();
  }
}

namespace {
/// The handler of `sig` in this process.
void (*handlerOf(int sig))(int) {
  struct sigaction now {};
  ::sigaction(sig, nullptr, &now);
  return now.sa_handler;
}
/// Spins the event loop until `done()` or 20 s.
template <class F>
bool waitFor(F done) {
  for (int i = 0; i < 2000 && !done(); ++i)
    QTest::qWait(10);
  return done();
}
}  // namespace

TEST(WindowProcess, ASignalClosesTheWindowAsItsCloseDoesAndACancelledCloseKeepsItOpen) {
  // Ctrl-C (SIGINT), SIGTERM or SIGHUP used to end the window at once, unsaved edits lost. Now
  // each asks the window to close as its Close does: the unsaved-changes question is asked, a
  // Cancel keeps the window (and the handler is set again), a Discard or Save closes it.
  struct sigaction ignore {
  }, hup{};
  ignore.sa_handler = SIG_IGN;
  ::sigaction(SIGHUP, &ignore, &hup);  // as nohup leaves it: must stay ignored
  ASSERT_TRUE(CloseOnSignals::catchSignals());
  EXPECT_EQ(handlerOf(SIGHUP), SIG_IGN);
  ::sigaction(SIGHUP, &hup, nullptr);
  ASSERT_NE(handlerOf(SIGINT), SIG_DFL);
  ASSERT_NE(handlerOf(SIGTERM), SIG_DFL);

  MainWindow w;
  int asked = 0;
  bool discard = false;
  w.confirmDiscard = [&] {
    ++asked;
    return discard;
  };
  w.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
  CloseOnSignals closer([&w](int) { return w.close(); });
  ::raise(SIGTERM);
  ASSERT_TRUE(waitFor([&] { return asked == 1; })) << "the window was not asked to close";
  QTest::qWait(20);
  EXPECT_EQ(asked, 1);
  EXPECT_TRUE(w.isVisible()) << "Cancel keeps the window";
  EXPECT_EQ(closer.closedBy(), 0);
  EXPECT_NE(handlerOf(SIGTERM), SIG_DFL) << "set again after the cancelled close";

  discard = true;
  ::raise(SIGINT);
  ASSERT_TRUE(waitFor([&] { return !w.isVisible(); })) << "SIGINT did not close the window";
  EXPECT_EQ(asked, 2);
  EXPECT_EQ(closer.closedBy(), SIGINT);
  // One-shot: a second Ctrl-C while the window is asking would end the program.
  EXPECT_EQ(handlerOf(SIGINT), SIG_DFL);
  CloseOnSignals::restoreDefaults();
  EXPECT_EQ(handlerOf(SIGTERM), SIG_DFL);
}

TEST(WindowProcess, CtrlCClosesTheRealWindowWithExit130) {
  // The window program (offscreen here), a clean scenario: SIGINT closes it, and it exits with
  // 128 + SIGINT as a headless command does, saying why. The test waits until the process
  // catches SIGINT (/proc's SigCgt: the window's handler is its only one), so the signal cannot
  // come before it.
  QTemporaryDir home;
  ASSERT_TRUE(home.isValid());
  const std::string log = (home.path() + QStringLiteral("/stderr.txt")).toStdString();
  // The child's environment is made before the fork (only async-signal-safe calls after it in
  // this multi-threaded process).
  std::vector<std::string> env_text = {"XDG_CONFIG_HOME=" + home.path().toStdString(),
                                       "QT_QPA_PLATFORM=offscreen"};
  for (char** e = environ; *e != nullptr; ++e)
    if (std::strncmp(*e, "XDG_CONFIG_HOME=", 16) != 0 &&
        std::strncmp(*e, "QT_QPA_PLATFORM=", 16) != 0)
      env_text.emplace_back(*e);
  std::vector<char*> envp;
  for (std::string& e : env_text)
    envp.push_back(e.data());
  envp.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 2);
    ::execle(QUADTRACK_WINDOW_BINARY, QUADTRACK_WINDOW_BINARY, "--scenario", "mpc-circle",
             static_cast<char*>(nullptr), envp.data());
    ::_exit(127);
  }
  ASSERT_GT(pid, 0);
  const auto caughtSigint = [pid] {
    std::ifstream status("/proc/" + std::to_string(pid) + "/status");
    for (std::string line; std::getline(status, line);)
      if (line.rfind("SigCgt:", 0) == 0)
        return (std::stoull(line.substr(7), nullptr, 16) >> (SIGINT - 1)) & 1;
    return 0ull;
  };
  for (int i = 0; i < 6000 && !caughtSigint(); ++i)
    ::usleep(10 * 1000);
  ASSERT_TRUE(caughtSigint()) << "the window program never caught SIGINT";
  ::kill(pid, SIGINT);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  std::ifstream in(log);
  const std::string said((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_TRUE(WIFEXITED(status)) << "died by signal "
                                 << (WIFSIGNALED(status) ? WTERMSIG(status) : 0) << "\n"
                                 << said;
  EXPECT_EQ(WEXITSTATUS(status), 130) << said;
  EXPECT_NE(said.find("quadtrack: SIGINT: closing the window"), std::string::npos) << said;
}

TEST(WindowProcess, KeepsTheHeapsFreedMemoryUnlessTheUserTunedTheAllocator) {
  // allocator.h: the window's main sets glibc's trim and mapping thresholds, unless
  // GLIBC_TUNABLES already sets the allocator (the user's tuning wins). Other tunables do not
  // count. (Setting the thresholds in this test process is harmless: it only keeps memory.)
  const QByteArray saved = qgetenv("GLIBC_TUNABLES");
  const bool had = qEnvironmentVariableIsSet("GLIBC_TUNABLES");
  qputenv("GLIBC_TUNABLES", "glibc.malloc.trim_threshold=1048576");
  EXPECT_FALSE(keepFreedHeapMapped());
  qputenv("GLIBC_TUNABLES", "glibc.cpu.hwcaps=-AVX512F");
  EXPECT_TRUE(keepFreedHeapMapped());
  qunsetenv("GLIBC_TUNABLES");
  EXPECT_TRUE(keepFreedHeapMapped());
  if (had) qputenv("GLIBC_TUNABLES", saved);
}

TEST(Desktop3D, ASoftwareRasterizerIsRecognisedByItsRendererString) {
  // GL_RENDERER strings as Mesa, NVIDIA, AMD and Windows report them. AMD's names LLVM too
  // (its shader compiler), so "LLVM" alone must not count as software.
  for (const char* sw :
       {"llvmpipe (LLVM 15.0.6, 256 bits)", "softpipe", "Mesa X11 swrast", "Gallium 0.4 on SWR",
        "Software Rasterizer", "Microsoft Basic Render Driver"})
    EXPECT_TRUE(SceneView::isSoftwareRenderer(QString::fromLatin1(sw))) << sw;
  for (const char* hw :
       {"Mesa Intel(R) UHD Graphics 620 (KBL GT2)", "NVIDIA GeForce RTX 3080/PCIe/SSE2",
        "AMD Radeon RX 6800 (navi21, LLVM 15.0.6, DRM 3.49, 6.1.0-13-amd64)", "Apple M2", ""})
    EXPECT_FALSE(SceneView::isSoftwareRenderer(QString::fromLatin1(hw))) << hw;
  // Offscreen, Qt 3D has no GL context: the view keeps the GPU's budget.
  SceneView v;
  EXPECT_EQ(v.pathBudget(), SceneView::kMaxPathPoints);
  EXPECT_LT(SceneView::kSoftwarePathPoints, SceneView::kMaxPathPoints);
}

TEST(Desktop3D, AntialiasingIsChosenWhenTheViewIsMadeAndTheViewMenuKeepsTheChoice) {
  // Offscreen Qt 3D has no GL context, so no renderer: "automatic" keeps the 4 samples a GPU
  // draws. The choice is the surface's requested format (Qt 3D's context follows the default).
  {
    SceneView automatic;
    EXPECT_TRUE(automatic.renderer().isEmpty()) << automatic.renderer().toStdString();
    EXPECT_EQ(automatic.multisamples(), SceneView::kMultisamples);
    EXPECT_EQ(automatic.window3d()->requestedFormat().samples(), SceneView::kMultisamples);
    SceneView off(nullptr, SceneView::Antialiasing::kOff);
    EXPECT_EQ(off.multisamples(), 0);
    EXPECT_EQ(off.window3d()->requestedFormat().samples(), 0);
    EXPECT_EQ(QSurfaceFormat::defaultFormat().samples(), 0);
    SceneView on(nullptr, SceneView::Antialiasing::kOn);
    EXPECT_EQ(on.multisamples(), SceneView::kMultisamples);
    EXPECT_EQ(on.window3d()->requestedFormat().samples(), SceneView::kMultisamples);
  }
  // View > 3D antialiasing > Off is kept for the next window, and the status bar says when it
  // applies; an out-of-range setting falls back to automatic.
  const auto menuChoice = [](MainWindow& w, const QString& text) -> QAction* {
    for (QMenu* m : w.menuBar()->findChildren<QMenu*>())
      if (m->title().remove(QLatin1Char('&')) == QStringLiteral("3D antialiasing"))
        for (QAction* a : m->actions())
          if (a->text().remove(QLatin1Char('&')) == text) return a;
    return nullptr;
  };
  {
    MainWindow w;
    QAction* automatic = menuChoice(w, QStringLiteral("Automatic"));
    QAction* off = menuChoice(w, QStringLiteral("Off"));
    ASSERT_NE(automatic, nullptr);
    ASSERT_NE(off, nullptr);
    EXPECT_TRUE(automatic->isChecked());
    EXPECT_NE(automatic->toolTip().indexOf(QStringLiteral("Renderer here: none; multisampling 4")),
              -1)
        << automatic->toolTip().toStdString();
    off->trigger();
    EXPECT_TRUE(off->isChecked());
    EXPECT_FALSE(automatic->isChecked());
    EXPECT_EQ(QSettings().value(QStringLiteral("view/antialiasing")).toInt(), 2);
    EXPECT_NE(w.statusBar()->currentMessage().indexOf(QStringLiteral("starts next")), -1);
    EXPECT_EQ(w.scene()->multisamples(), SceneView::kMultisamples) << "until the next start";
  }
  {
    MainWindow w;
    EXPECT_EQ(w.scene()->multisamples(), 0);
    EXPECT_TRUE(menuChoice(w, QStringLiteral("Off"))->isChecked());
  }
  QSettings().setValue(QStringLiteral("view/antialiasing"), 7);
  {
    MainWindow w;
    EXPECT_EQ(w.scene()->multisamples(), SceneView::kMultisamples);
    EXPECT_TRUE(menuChoice(w, QStringLiteral("Automatic"))->isChecked());
  }
  QSettings().remove(QStringLiteral("view/antialiasing"));
}

TEST(Desktop3D, ALongPathIsThinnedToTheViewsBudgetFromTheNextRunOnAndTheLegendSaysSo) {
  // A budget of 1 000 points (as kSoftwarePathPoints is for a software rasterizer): 5 000 rows
  // keep every 8th (1 000 -> 500 at stride 2, 1 000 -> 500 at 4, 1 000 -> 500 at 8: 5 000 / 8
  // = 625 points), always the rows k * stride, and the legend names the stride. The budget set
  // while a run is on show applies from the next clear(); setPathBudget caps at kMaxPathPoints.
  Scenario sc = *preset("mpc-circle");
  sc.duration_s = 50;
  const auto sample = [](long i) {
    Sample s{};
    s.t = 0.01 * static_cast<double>(i);
    s.s.setZero();
    s.s[ix::x] = static_cast<double>(i);
    s.pos_ref.setZero();
    s.euler_ref.setConstant(std::nan(""));
    return s;
  };
  const auto feed = [&](SceneView& v, long rows) {
    std::vector<Sample> batch;
    for (long i = 0; i < rows; ++i)
      batch.push_back(sample(i));
    v.append(batch);
    v.redraw();
  };
  SceneView v;
  v.clear(sc);
  feed(v, 5000);
  EXPECT_EQ(v.flownPathStride(), 1u);
  EXPECT_EQ(v.flownPath().size(), 5000u);
  EXPECT_EQ(v.legendText().contains(QStringLiteral("logged rows")), false);
  v.setPathBudget(1000);
  EXPECT_EQ(v.pathBudget(), 1000u);
  feed(v, 10);  // the run on show keeps its budget
  EXPECT_EQ(v.flownPath().size(), 5010u);
  v.clear(sc);
  feed(v, 5000);
  EXPECT_EQ(v.flownPathStride(), 8u);
  ASSERT_EQ(v.flownPath().size(), 625u);
  for (std::size_t i = 0; i < v.flownPath().size(); ++i)
    ASSERT_EQ(v.flownPath()[i].x(), static_cast<float>(8 * i)) << i;
  EXPECT_EQ(v.flownLine().bufferPoints(), v.flownPath());
  EXPECT_TRUE(v.legendText().contains(QStringLiteral("a point every 8 logged rows")))
      << v.legendText().toStdString();
  v.clear(sc);  // a new run starts whole again
  EXPECT_EQ(v.flownPathStride(), 1u);
  EXPECT_FALSE(v.legendText().contains(QStringLiteral("logged rows")));
  v.setPathBudget(10 * SceneView::kMaxPathPoints);
  EXPECT_EQ(v.pathBudget(), SceneView::kMaxPathPoints);
}

TEST(Desktop3D, TheFlownPathSentInPiecesHoldsWhatOneWholeUploadHolds) {
  // At a redraw only the path's new points are sent (LineGeometry::extend: QBuffer::updateData
  // into room kept beyond the line's end). Fed in batches of growing size, redrawn after each,
  // the buffers must hold what one whole upload of the same path holds: every point and its
  // colour, across the room's doublings, a colour map whose top moves (|e| grows in steps),
  // points without an error (grey), the thinning at kMaxPathPoints, and a change of colouring.
  Scenario sc = *preset("mpc-helix");
  sc.duration_s = 3000;
  const auto sample = [](long k) {
    Sample s{};
    s.t = 0.01 * static_cast<double>(k);
    s.s.setZero();
    s.s[ix::x] = 0.5 * std::cos(s.t / 2);
    s.s[ix::y] = 0.5 * std::sin(s.t / 2);
    s.s[ix::z] = 1 + s.t / 10;
    s.pos_ref = Eigen::Vector3d(s.s[ix::x], s.s[ix::y], s.s[ix::z]) +
                Eigen::Vector3d(1e-3 * static_cast<double>(1 + k / 5000), 0, 0);
    if (k >= 1000 && k < 1100) s.pos_ref.setConstant(std::nan(""));
    s.euler_ref.setConstant(std::nan(""));
    return s;
  };
  using PC = SceneView::PathColour;
  for (const PC colouring : {PC::kSolid, PC::kTime, PC::kError}) {
    SCOPED_TRACE(static_cast<int>(colouring));
    SceneView pieces, whole;
    for (SceneView* v : {&pieces, &whole}) {
      v->setPathColour(colouring);
      v->clear(sc);
    }
    // Solid: past kMaxPathPoints, so that the path is thinned once on the way.
    const long total = colouring == PC::kSolid ? 200500 : 30000;
    long k = 0;
    std::size_t size = 1;
    int redraws = 0;
    while (k < total) {
      std::vector<Sample> batch;
      for (std::size_t i = 0; i < size && k < total; ++i)
        batch.push_back(sample(k++));
      pieces.append(batch);
      whole.append(batch);  // drawn once, at the end: one whole upload
      pieces.redraw();
      ++redraws;
      size = std::min<std::size_t>(3 * size + 1, 25000);
      const SegmentedLine& line = pieces.flownLine();
      if (pieces.flownPath().size() < 2) continue;  // drawn as a point (two equal vertices)
      ASSERT_EQ(line.vertexCount(), static_cast<int>(pieces.flownPath().size())) << "at " << k;
      ASSERT_EQ(line.bufferPoints(), pieces.flownPath()) << "at " << k;
      ASSERT_EQ(line.bufferColours(), line.colors()) << "at " << k;
      // Drawn in segments: never a whole upload larger than one (SegmentedLine).
      for (std::size_t i = 0; i < line.segmentsInUse(); ++i)
        ASSERT_EQ(line.segment(i).room(), SegmentedLine::kSegmentPoints) << "at " << k;
    }
    EXPECT_GE(redraws, 9);
    whole.redraw();
    ASSERT_EQ(pieces.flownPath(), whole.flownPath());
    EXPECT_EQ(pieces.flownLine().bufferPoints(), whole.flownLine().bufferPoints());
    EXPECT_EQ(pieces.flownLine().bufferColours(), whole.flownLine().bufferColours());
    EXPECT_EQ(pieces.legendText(), whole.legendText());
    if (colouring == PC::kSolid) {
      EXPECT_LT(pieces.flownPath().size(), 200000u);  // thinned
    }
    // Recoloured after the pieces: every point, as the whole upload recolours them.
    const PC next = colouring == PC::kError ? PC::kTime : PC::kError;
    pieces.setPathColour(next);
    whole.setPathColour(next);
    EXPECT_EQ(pieces.flownLine().bufferColours(), whole.flownLine().bufferColours());
    const std::vector<Sample> more = {sample(k), sample(k + 1), sample(k + 2)};
    pieces.append(more);
    whole.append(more);
    pieces.redraw();
    whole.redraw();
    EXPECT_EQ(pieces.flownLine().bufferPoints(), whole.flownLine().bufferPoints());
    EXPECT_EQ(pieces.flownLine().bufferColours(), whole.flownLine().bufferColours());
  }
}

TEST(Desktop3D, TheReferenceIsDrawnOnTopAndThePathCanBeColouredByTimeOrError) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(runToEnd(w));
  SceneView* v = w.scene();
  EXPECT_TRUE(v->referenceOnTop());
  // One colour: every point the theme's path colour.
  v->setPathColour(SceneView::PathColour::kSolid);
  const std::vector<QVector3D> solid = v->flownColours();
  ASSERT_EQ(solid.size(), static_cast<std::size_t>(v->flownPathPoints()));
  for (const QVector3D& c : solid)
    ASSERT_EQ(c, solid.front());
  auto rgb = [](const QColor& c) {
    return QVector3D(static_cast<float>(c.redF()), static_cast<float>(c.greenF()),
                     static_cast<float>(c.blueF()));
  };
  // By time: the first point at the bottom of the map (t = 0), the last at its top (t = 40 s).
  v->setPathColour(SceneView::PathColour::kTime);
  const std::vector<QVector3D> by_time = v->flownColours();
  ASSERT_EQ(by_time.size(), solid.size());
  EXPECT_EQ(by_time.front(), rgb(SceneView::colourMap(0)));
  EXPECT_EQ(by_time.back(), rgb(SceneView::colourMap(1)));
  EXPECT_TRUE(v->legendText().contains(QStringLiteral("time 0 → 40 s")))
      << v->legendText().toStdString();
  // By |e|: the top of the map where the error is largest (the start: 1.1 m off the circle),
  // the bottom where it is smallest.
  v->setPathColour(SceneView::PathColour::kError);
  const std::vector<QVector3D> by_error = v->flownColours();
  const auto& smp = w.store().samples();
  ASSERT_EQ(by_error.size(), smp.size());  // 4001 points: no thinning at this length
  const SignalInfo* e = findSignal("e_norm");
  std::size_t worst = 0, best = 0;
  for (std::size_t i = 0; i < smp.size(); ++i) {
    if (e->value(smp[i]) > e->value(smp[worst])) worst = i;
    if (e->value(smp[i]) < e->value(smp[best])) best = i;
  }
  EXPECT_EQ(by_error[worst], rgb(SceneView::colourMap(1)));
  const double e_max = e->value(smp[worst]);
  EXPECT_EQ(by_error[best], rgb(SceneView::colourMap(e->value(smp[best]) / e_max)));
  EXPECT_TRUE(v->legendText().contains(QStringLiteral("|e| 0 → ") + QString::number(e_max, 'g', 3) +
                                       QStringLiteral(" m")))
      << v->legendText().toStdString();
  // The map runs from dark blue to yellow through the viridis stops.
  EXPECT_EQ(SceneView::colourMap(0), QColor(0x44, 0x01, 0x54));
  EXPECT_EQ(SceneView::colourMap(0.5), QColor(0x21, 0x91, 0x8c));
  EXPECT_EQ(SceneView::colourMap(1), QColor(0xfd, 0xe7, 0x25));
  v->setPathColour(SceneView::PathColour::kSolid);
  EXPECT_EQ(v->flownColours().front(), solid.front());
}

TEST(DesktopWorld, TheDisturbancesDockEditsTheRealWorldAndTheWindIsDrawnAndExported) {
  // Rotor lag, drag and a constant wind set in the Disturbances dock: the dock says what is in
  // force, the run draws the wind as an arrow at the vehicle (the logged wind), and the CSV
  // export carries the wind and rotor-command columns the headless run writes.
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-setpoint")));
  DisturbancePanel* d = w.disturbancePanel();
  EXPECT_TRUE(d->summaryLabel()->text().contains(QStringLiteral("ideal world")));
  EXPECT_FALSE(w.scene()->windArrowVisible());
  ASSERT_NE(d->editor("vehicle.motor_time_constant"), nullptr);
  d->editor("vehicle.motor_time_constant")->commitText(QStringLiteral("0.02"));
  d->editor("vehicle.drag[0]")->commitText(QStringLiteral("0.3"));
  d->editor("environment.wind.constant[1]")->commitText(QStringLiteral("2"));
  d->editor("plant.mass")->commitText(QStringLiteral("1.1"));
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
  const Scenario& sc = w.model()->scenario();
  EXPECT_EQ(sc.vehicle.motor_time_constant_s, 0.02);
  EXPECT_EQ(sc.environment.wind_constant_mps, Eigen::Vector3d(0, 2, 0));
  EXPECT_EQ(sc.plantVehicle().mass_kg, 1.1);
  EXPECT_EQ(sc.vehicle.mass_kg, 1.0) << "the controllers keep the vehicle";
  const QString summary = d->summaryLabel()->text();
  EXPECT_TRUE(summary.contains(QStringLiteral("rotor lag")) &&
              summary.contains(QStringLiteral("wind")) &&
              summary.contains(QStringLiteral("1.1 kg")))
      << summary.toStdString();
  // "auto" goes back to the vehicle's value.
  d->editor("plant.mass")->commitText(QStringLiteral("auto"));
  EXPECT_TRUE(std::isnan(w.model()->scenario().plant.mass_kg));
  EXPECT_EQ(d->editor("plant.mass")->field()->text(), QStringLiteral("auto"));
  w.resetRun();
  w.scene()->resize(400, 300);
  ASSERT_TRUE(runToEnd(w));
  EXPECT_TRUE(w.scene()->windArrowVisible());
  EXPECT_EQ(w.scene()->windShown(), QVector3D(0, 2, 0));
  EXPECT_TRUE(w.scene()->legendText().contains(QStringLiteral("wind 2.0 m/s")));
  QTemporaryDir dir;
  const QString path = dir.filePath(QStringLiteral("world.csv"));
  ASSERT_TRUE(w.exportCsv(path).isEmpty());
  QFile f(path);
  ASSERT_TRUE(f.open(QIODevice::ReadOnly));
  const QByteArray header = f.readLine().trimmed();
  EXPECT_TRUE(
      header.endsWith("U4,wind_x,wind_y,wind_z,omega_cmd1,omega_cmd2,omega_cmd3,omega_cmd4"))
      << header.toStdString();
}

TEST(DesktopWorld, ConstraintBoundsAreDrawnOnThePlotsTheyBound) {
  // The constrained E-SSPC (docs/model.md §13.6): the tilt bound on the attitude plot (it
  // bounds phi_ref and theta_ref), U1's bounds on a plot of U1, in degrees when angles are.
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-setpoint")));
  PlotPanel* p = w.plots();
  for (int c = 0; c < p->chartCount(); ++c)
    EXPECT_TRUE(p->boundSeries(c).empty()) << "no bounds without constraints";
  ASSERT_TRUE(w.model()->edit("mpc.constraints.enabled", "true").empty());
  ASSERT_TRUE(w.model()->edit("vehicle.omega_max", "300").empty());
  p->addPlot({QStringLiteral("Thrust"), {QStringLiteral("U1")}});
  auto values = [&](int c) {
    std::vector<double> v;
    for (QLineSeries* s : p->boundSeries(c))
      v.push_back(s->at(0).y());
    return v;
  };
  int attitude = -1, thrust = -1;
  for (int c = 0; c < p->chartCount(); ++c) {
    if (p->plots()[c].signal_keys.contains(QStringLiteral("phi_ref"))) attitude = c;
    if (p->plots()[c].signal_keys.contains(QStringLiteral("U1"))) thrust = c;
  }
  ASSERT_GE(attitude, 0);
  ASSERT_GE(thrust, 0);
  // One bound per key of the plot (phi_ref and theta_ref share the value): four lines.
  const std::vector<double> tilt = values(attitude);
  ASSERT_EQ(tilt.size(), 4u);
  EXPECT_DOUBLE_EQ(tilt[0], -0.3);
  EXPECT_DOUBLE_EQ(tilt[1], 0.3);
  const std::vector<double> u1 = values(thrust);
  ASSERT_EQ(u1.size(), 2u);
  EXPECT_DOUBLE_EQ(u1[0], 0.0);
  EXPECT_NEAR(u1[1], 4 * 54.2e-6 * 300 * 300, 1e-9);
  p->setAnglesInDegrees(true);
  EXPECT_NEAR(values(attitude)[1], 0.3 * 180 / M_PI, 1e-9);
  // Off again: the lines go.
  ASSERT_TRUE(w.model()->edit("mpc.constraints.enabled", "false").empty());
  for (int c = 0; c < p->chartCount(); ++c)
    EXPECT_TRUE(p->boundSeries(c).empty());
}

// The Analysis dock (docs/model.md §15): the description's loops, recomputed as a gain changes;
// the run's MPC samples in the Solver tab; the E-SSPC's predicted horizon in the plots and the
// 3D view, following the replay cursor.
TEST(DesktopAnalysis, TheSolverTabsStepsHaveACornerWhereTheCountChangesAndSelectedQuantiles) {
  // Six MPC samples 0.1 s apart: z binds 2 rows from 0.2 s to 0.4 s, x-y 1 row throughout.
  // The steps drawn before (two points per sample) and now (corners only) trace one shape:
  // the corners are those of that shape, and the line ends at the last sample.
  std::vector<MpcPrediction> samples(6);
  const int z_rows[6] = {0, 0, 2, 2, 0, 0};
  const double solve_us[6] = {5, 1, 3, 2, 4, 6};
  for (int i = 0; i < 6; ++i) {
    samples[static_cast<std::size_t>(i)].t = 0.1 * i;
    samples[static_cast<std::size_t>(i)].active_rows[0] = z_rows[i];
    samples[static_cast<std::size_t>(i)].active_rows[1] = 1;
    samples[static_cast<std::size_t>(i)].solve_ns = 1e3 * solve_us[i];
  }
  AnalysisPanel a;
  a.setRun(samples, true);
  ASSERT_TRUE(a.timelineShown());
  const auto series = a.timelineChart()->series();
  ASSERT_EQ(series.size(), 2);
  const auto points = [&](int k) {
    std::vector<std::pair<double, double>> p;
    for (const QPointF& q : qobject_cast<QLineSeries*>(series[k])->points())
      p.emplace_back(std::round(q.x() * 10) / 10, q.y());
    return p;
  };
  using P = std::vector<std::pair<double, double>>;
  EXPECT_EQ(points(0), (P{{0, 0}, {0.2, 0}, {0.2, 2}, {0.4, 2}, {0.4, 0}, {0.5, 0}}));
  EXPECT_EQ(points(1), (P{{0, 1}, {0.5, 1}}));
  // p50 and p99 are the sorted samples' elements 2 and 4 (floor(q (n - 1))): 3 and 5 us.
  const QString title = a.histogramChart()->title();
  EXPECT_TRUE(title.contains(QStringLiteral("6 samples, p50 3 µs, p99 5 µs")))
      << title.toStdString();
  // Unconstrained: nothing binds, the timeline is hidden and holds nothing.
  a.setRun(samples, false);
  EXPECT_FALSE(a.timelineShown());
  EXPECT_EQ(qobject_cast<QLineSeries*>(series[0])->count(), 0);
}

TEST(DesktopAnalysis, ThePolePlotKeepsEqualScalesSoTheUnitCircleIsRound) {
  // A z-plane plot with unequal scales draws the unit circle as an ellipse and misplaces the
  // poles against it (seen at 1280 x 720: a wide, short dock). Whatever the dock's shape, a
  // unit of Re and of Im take as many pixels (to 2 %: the labels' widths settle a layout
  // later), and every pole and the whole unit circle stay in view.
  AnalysisPanel a;
  a.setScenario(*preset("mpc-circle"));
  a.tabs()->setCurrentWidget(a.tabs()->widget(a.tabs()->count() > 3 ? 1 : 0));
  for (const QSize size : {QSize(400, 260), QSize(900, 300), QSize(300, 800)}) {
    a.resize(size);
    a.show();
    QTest::qWait(80);
    for (int i = 0; i < a.tabs()->count(); ++i)
      if (a.tabs()->tabText(i) == QStringLiteral("Poles")) a.tabs()->setCurrentIndex(i);
    QTest::qWait(80);
    const auto [sx, sy] = a.poleScale();
    ASSERT_GT(sx, 0) << size.width() << " x " << size.height();
    EXPECT_NEAR(sx / sy, 1.0, 0.02) << size.width() << " x " << size.height();
    const auto* x = qobject_cast<QValueAxis*>(a.polesChart()->axes(Qt::Horizontal).front());
    const auto* y = qobject_cast<QValueAxis*>(a.polesChart()->axes(Qt::Vertical).front());
    EXPECT_LE(x->min(), -1.25);
    EXPECT_GE(x->max(), 1.25);
    EXPECT_LE(y->min(), -1.25);
    EXPECT_GE(y->max(), 1.25);
  }
}

TEST(DesktopAnalysis, AShortDockShowsTheLoopTableAsATabAndKeepsThePageChosen) {
  // At 1280 x 720 the dock has ~220 px: the table above the charts left no room for them, so
  // a short dock shows the table as a first tab, "Loops"; a tall one shows it above the tabs.
  AnalysisPanel a;
  a.setScenario(*preset("mpc-circle"));
  auto titles = [&] {
    QStringList t;
    for (int i = 0; i < a.tabs()->count(); ++i)
      t << a.tabs()->tabText(i);
    return t;
  };
  a.resize(400, 900);
  a.show();
  QTest::qWait(50);
  EXPECT_FALSE(a.compactLayout());
  EXPECT_EQ(titles(), (utf8List({"Poles", "Bode", "Solver"})));
  a.tabs()->setCurrentIndex(1);  // Bode
  a.resize(400, 220);
  QTest::qWait(50);
  EXPECT_TRUE(a.compactLayout());
  EXPECT_EQ(titles(), (utf8List({"Loops", "Poles", "Bode", "Solver"})));
  EXPECT_TRUE(a.bodeSideBySide()) << "two stacked charts in ~200 px left ~70 px each";
  EXPECT_FALSE(a.magnitudeChart()->axes(Qt::Horizontal).front()->isTitleVisible());
  EXPECT_EQ(a.tabs()->tabText(a.tabs()->currentIndex()), QStringLiteral("Bode"));
  EXPECT_TRUE(a.tableText().contains(QStringLiteral("attitude.roll")));
  a.tabs()->setCurrentIndex(0);  // the table
  EXPECT_TRUE(a.findChild<QLabel*>(QStringLiteral("analysisTable"))->isVisible());
  a.resize(400, 900);
  QTest::qWait(50);
  EXPECT_FALSE(a.compactLayout());
  EXPECT_EQ(titles(), (utf8List({"Poles", "Bode", "Solver"})));
  EXPECT_FALSE(a.bodeSideBySide());
  EXPECT_TRUE(a.phaseChart()->axes(Qt::Horizontal).front()->isTitleVisible());
  EXPECT_TRUE(a.findChild<QLabel*>(QStringLiteral("analysisTable"))->isVisible());
}

TEST(DesktopAnalysis, AShortDocksBodeChartsKeepTheirTitlesAndLabelsWhole) {
  // Side by side in a short dock (~190 x 110 px each) the Bode charts elided their axis titles
  // ("magni..."), the loop's long title and the last frequency label ("10..."), and an E-SSPC
  // loop (no Bode plot) left two bare legend squares. There: short titles, a label every other
  // decade, and a margin's marker only where there is a margin.
  AnalysisPanel a;
  a.setScenario(*preset("mpc-circle"));
  const auto yTitle = [](QChart* c) { return c->axes(Qt::Vertical).front()->titleText(); };
  const auto base = [](QChart* c) {
    return qobject_cast<QLogValueAxis*>(c->axes(Qt::Horizontal).front())->base();
  };
  const auto markerShown = [](QChart* c) {
    int shown = 0;
    for (QLegendMarker* m : c->legend()->markers())
      shown += m->isVisible() ? 1 : 0;
    return shown;
  };
  QComboBox* loops = a.loopSelector();
  loops->setCurrentIndex(loops->findText(QStringLiteral("attitude.roll")));
  a.resize(400, 900);
  a.show();
  QTest::qWait(50);
  ASSERT_FALSE(a.compactLayout());
  EXPECT_EQ(yTitle(a.magnitudeChart()), QStringLiteral("magnitude [dB]"));
  EXPECT_EQ(yTitle(a.phaseChart()), QStringLiteral("phase [deg]"));
  EXPECT_EQ(base(a.magnitudeChart()), 10);
  EXPECT_TRUE(a.magnitudeChart()->title().startsWith(QStringLiteral("attitude.roll: ")));
  EXPECT_EQ(markerShown(a.magnitudeChart()), 1) << "GM";
  EXPECT_EQ(markerShown(a.phaseChart()), 1) << "PM";
  a.resize(400, 220);
  QTest::qWait(50);
  ASSERT_TRUE(a.compactLayout());
  EXPECT_EQ(yTitle(a.magnitudeChart()), QStringLiteral("|L| [dB]"));
  EXPECT_EQ(yTitle(a.phaseChart()), QString::fromUtf8("∠L [°]"));
  EXPECT_EQ(base(a.phaseChart()), 100);
  EXPECT_EQ(a.magnitudeChart()->title(), QString::fromUtf8("Open loop |L(e^jωT)|"));
  EXPECT_EQ(markerShown(a.phaseChart()), 1);
  loops->setCurrentIndex(loops->findText(QStringLiteral("E-SSPC z")));
  EXPECT_EQ(markerShown(a.magnitudeChart()), 0) << "no margin: no bare square";
  EXPECT_EQ(markerShown(a.phaseChart()), 0);
  EXPECT_EQ(a.magnitudeChart()->title(), QStringLiteral("Bode: PID / PD loops"));
  const auto* phase = qobject_cast<QValueAxis*>(a.phaseChart()->axes(Qt::Vertical).front());
  EXPECT_EQ(phase->min(), -270) << "neutral axes, not the last loop's";
  EXPECT_EQ(phase->max(), -90);
  a.resize(400, 900);
  QTest::qWait(50);
  EXPECT_EQ(a.magnitudeChart()->title(),
            QStringLiteral("Bode plots are for the PID / PD loops: choose one above"));
  EXPECT_EQ(base(a.magnitudeChart()), 10);
}

TEST(DesktopAnalysis, TheDockFollowsTheGainsAndTheRun) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  w.analysisDock()->show();
  w.analysisDock()->raise();
  QTest::qWait(200);
  w.refreshAnalysis();
  AnalysisPanel* a = w.analysisPanel();
  ASSERT_TRUE(a->analysis().has_value());
  EXPECT_EQ(a->loopSelector()->count(), 5);  // E-SSPC z, x-y, three attitude PDs
  EXPECT_TRUE(a->tableText().contains(QStringLiteral("attitude.roll")));
  EXPECT_FALSE(a->tableText().contains(QStringLiteral("NO")));
  EXPECT_GT(a->polesShown(), 0);
  a->loopSelector()->setCurrentIndex(a->loopSelector()->findText(QStringLiteral("attitude.roll")));
  const auto* mag = qobject_cast<QLineSeries*>(a->magnitudeChart()->series().at(0));
  ASSERT_NE(mag, nullptr);
  EXPECT_GT(mag->count(), 100);
  const double pm = a->analysis()->loops.at(0).phase_margin_deg;
  EXPECT_NEAR(pm, 47.5, 1.0);  // as the core test finds (test_analysis)

  // A derivative gain of 0 makes the roll PD a P loop on a double integrator: unstable, and
  // the table says so after the edit (recomputed by itself, a moment later).
  ASSERT_TRUE(w.model()->edit("attitude.roll.D", "0").empty());
  QTest::qWait(400);
  ASSERT_TRUE(a->analysis().has_value());
  EXPECT_FALSE(a->analysis()->loops.at(0).stable);
  EXPECT_TRUE(a->tableText().contains(QStringLiteral("NO")));
  w.model()->undoStack()->undo();
  QTest::qWait(400);
  EXPECT_TRUE(a->analysis()->loops.at(0).stable);

  // The run (10 s: short under sanitizers): one prediction per MPC sample, the newest drawn, the
  // cursor's after a replay move.
  ASSERT_TRUE(w.model()->edit("duration", "10").empty());
  ASSERT_TRUE(runToEnd(w));
  const auto& preds = w.predictions();
  ASSERT_EQ(preds.size(), 100u);  // 10 s at mpc.dt = 0.1 s
  ASSERT_EQ(w.shownPrediction(), &preds.back());
  EXPECT_EQ(a->histogramSamples(), 100);
  EXPECT_FALSE(a->timelineShown()) << "an unconstrained run has no binding rows to show";
  EXPECT_GT(w.plots()->predictionSeries(0).size(), 0u);  // the position plot
  EXPECT_EQ(w.scene()->predictionPoints(), 19);          // hp + 1
  ASSERT_TRUE(w.setReplayTime(5.0));
  ASSERT_NE(w.shownPrediction(), nullptr);
  EXPECT_NEAR(w.shownPrediction()->t, 5.0, 1e-9);
  const auto* line = w.plots()->predictionSeries(0).front();
  EXPECT_NEAR(line->at(0).x(), 5.0, 1e-9);
  // View -> Predicted horizon off: gone from the plots and the 3D view.
  w.setPredictionShown(false);
  EXPECT_EQ(w.plots()->predictionSeries(0).size(), 0u);
  EXPECT_EQ(w.scene()->predictionPoints(), 0);
  w.setPredictionShown(true);
  EXPECT_EQ(w.scene()->predictionPoints(), 19);
  // With constraints the Solver tab adds the timeline of the binding rows.
  ASSERT_TRUE(w.model()->edit("mpc.constraints.enabled", "true").empty());
  w.resetRun();
  ASSERT_TRUE(runToEnd(w));
  EXPECT_EQ(a->histogramSamples(), 100);
  EXPECT_TRUE(a->timelineShown());
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

// Tools -> Monte Carlo: the study of the form equals the headless one (same spec, same runs),
// the histogram and the table fill, and a click on a run loads its values and seeds (one undo).
TEST(DesktopLearn, TheDialogLearnsWritesTheModelAndTheNmpcUsesIt) {
  // Tools -> Learn model on the circle with the README's mismatch, a small spec (seconds in a
  // release build): the curves fill epoch by epoch, the file is written and is the one the same
  // spec learns headless (deterministic), and "Use in scenario" sets nmpc.learned_model.
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  ASSERT_TRUE(w.model()
                  ->editMany({{"plant.mass", "1.3"},
                              {"plant.drag", "[0.3, 0.3, 0.3]"},
                              {"environment.wind.constant", "[1.5, 0, 0]"}},
                             QStringLiteral("mismatch"))
                  .empty());
  LearnDialog* d = w.learnDialog();
  d->show();
  d->reload();
  LearnSpec spec;
  spec.excitation_flights = 1;
  spec.flight_duration_s = 6;
  spec.max_epochs = 6;
  spec.hidden = {8};
  d->setSpec(spec);
  QTemporaryDir dir;
  const QString file = dir.filePath(QStringLiteral("model.json"));
  d->setOutput(file);
  ASSERT_TRUE(d->start());
  EXPECT_FALSE(d->start()) << "one learning at a time";
  QElapsedTimer clock;
  clock.start();
  while (d->isRunning() && clock.elapsed() < 120000)
    QTest::qWait(20);
  ASSERT_FALSE(d->isRunning());
  EXPECT_TRUE(d->statusText().startsWith(QStringLiteral("Wrote ")))
      << d->statusText().toStdString();
  EXPECT_EQ(d->trainPoints(), static_cast<int>(d->result().epochs.size()));
  QFile f(file);
  ASSERT_TRUE(f.open(QIODevice::ReadOnly));
  const std::string text = f.readAll().toStdString();
  EXPECT_EQ(text, learnModel(w.model()->scenario(), d->spec()).model.toJson());
  // Use it: the controller becomes the NMPC and predicts with the file (one undo step).
  ASSERT_TRUE(d->useInScenario());
  EXPECT_EQ(w.model()->scenario().controller, ControllerType::kNmpc);
  ASSERT_TRUE(w.model()->scenario().nmpc.learned);
  EXPECT_EQ(w.model()->scenario().nmpc.learned->digest, fnv1aHex(text));
  // Cancel while flying: nothing is written, the dialog can start again.
  const QString other = dir.filePath(QStringLiteral("cancelled.json"));
  d->setOutput(other);
  spec.excitation_flights = 6;
  spec.flight_duration_s = 30;
  d->setSpec(spec);
  ASSERT_TRUE(d->start());
  d->cancel();
  clock.restart();
  while (d->isRunning() && clock.elapsed() < 120000)
    QTest::qWait(20);
  ASSERT_FALSE(d->isRunning());
  EXPECT_TRUE(d->statusText().startsWith(QStringLiteral("Cancelled")))
      << d->statusText().toStdString();
  EXPECT_FALSE(QFile::exists(other));
  // A folder that does not exist is refused before any flight.
  d->setOutput(dir.filePath(QStringLiteral("no/such/folder/m.json")));
  EXPECT_FALSE(d->start());
  EXPECT_TRUE(d->statusText().contains(QStringLiteral("cannot be written")));
  // A bad hidden-layer list names the field.
  d->setOutput(file);
  spec.hidden = {0};
  d->setSpec(spec);
  EXPECT_FALSE(d->start());
  EXPECT_TRUE(d->statusText().contains(QStringLiteral("hidden[0]")))
      << d->statusText().toStdString();
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(DesktopMonteCarlo, ALogScaleNeedsEveryValueAboveZero) {
  // The roll step is tracked from t = 0 (time_to_track_s = 0 in every run): its bins stay
  // linear, and the line under the histogram says why; a metric above zero takes log bins.
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-roll")));
  ASSERT_TRUE(w.model()->edit("duration", "2").empty());
  MonteCarloDialog* d = w.monteCarloDialog();
  d->show();
  d->setRuns(3, 1);
  d->setParameter(0, true, "vehicle.mass", Distribution::kRelative, 10, 0);
  for (int i = 1; i < MonteCarloDialog::kRows; ++i)
    d->setParameter(i, false, "vehicle.Ixx", Distribution::kRelative, 10, 0);
  ASSERT_TRUE(d->start());
  QElapsedTimer clock;
  clock.start();
  while (d->isRunning() && clock.elapsed() < 60000)
    QTest::qWait(20);
  ASSERT_FALSE(d->isRunning());
  ASSERT_EQ(d->summary().finished, 3);
  d->logScaleBox()->setChecked(true);
  d->metricSelector()->setCurrentText(QStringLiteral("time_to_track_s"));
  for (const MonteCarloRun& r : d->runs())
    ASSERT_EQ(r.metrics[3], 0.0);  // time_to_track_s, as the premise says
  EXPECT_FALSE(d->histogramIsLog());
  EXPECT_NE(qobject_cast<QValueAxis*>(d->histogramChart()->axes(Qt::Horizontal).value(0)), nullptr);
  QLabel* stats = nullptr;
  for (QLabel* l : d->findChildren<QLabel*>())
    if (l->text().startsWith(QStringLiteral("time_to_track_s over 3 finished runs"))) stats = l;
  ASSERT_NE(stats, nullptr);
  EXPECT_TRUE(stats->text().contains(QStringLiteral("a log scale needs every value above zero")))
      << stats->text().toStdString();
  d->metricSelector()->setCurrentText(QStringLiteral("control_effort"));
  EXPECT_TRUE(d->histogramIsLog());
  EXPECT_NE(qobject_cast<QLogValueAxis*>(d->histogramChart()->axes(Qt::Horizontal).value(0)),
            nullptr);
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

TEST(DesktopMonteCarlo, TheDialogRunsTheStudyAndLoadsARun) {
  MainWindow w;
  Captured errors;
  captureErrors(w, errors);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-helix")));
  // 10 s of the helix (the larger initial yaws diverge within 7.2 s): short under sanitizers.
  ASSERT_TRUE(w.model()->edit("duration", "10").empty());
  MonteCarloDialog* d = w.monteCarloDialog();
  d->show();
  d->setRuns(6, 4);
  d->setParameter(0, true, "vehicle.mass", Distribution::kRelative, 20, 0);
  d->setParameter(1, true, "initial_state.euler[2]", Distribution::kUniform, 0.0, 0.3);
  d->setParameter(2, false, "vehicle.Ixx", Distribution::kRelative, 20, 0);
  d->setParameter(3, false, "vehicle.Izz", Distribution::kRelative, 20, 0);
  ASSERT_TRUE(d->start());
  QElapsedTimer clock;
  clock.start();
  while (d->isRunning() && clock.elapsed() < 120000)
    QTest::qWait(20);
  ASSERT_FALSE(d->isRunning());
  ASSERT_EQ(d->runs().size(), 6u);
  // The same study headless.
  std::vector<MonteCarloRun> headless;
  monteCarloStream(w.model()->scenario(), d->spec(), 1, 1,
                   [&](const MonteCarloRun& r) { headless.push_back(r); });
  ASSERT_EQ(headless.size(), 6u);
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(d->runs()[i].values, headless[i].values);
    EXPECT_EQ(d->runs()[i].status, headless[i].status);
  }
  EXPECT_EQ(d->summary().runs, 6);
  EXPECT_GT(d->summary().diverged, 0);  // the larger initial yaws (docs/model.md §16)
  EXPECT_GT(d->summary().finished, 0);
  EXPECT_EQ(d->runTable()->rowCount(), 6);
  EXPECT_TRUE(d->statusText().contains(QStringLiteral("Wilson")));
  auto* hist = qobject_cast<QLineSeries*>(d->histogramChart()->series().at(0));
  EXPECT_GT(hist->count(), 0);
  // A click on a bar lists only its runs: each bar's runs, together, are every finished run.
  // The bar's top edge is the points 4i+1 .. 4i+2 of the outline; click just under its middle
  // (the middle of its log extent on a log axis).
  const auto clickEveryBar = [&](bool log) {
    int listed = 0;
    const int bins = hist->count() / 4;
    for (int bin = 0; bin < bins; ++bin) {
      const QPointF a = hist->at(4 * bin + 1), b = hist->at(4 * bin + 2);
      if (a.y() < 1) continue;  // an empty bin has no bar to click
      QChart* c = d->histogramChart();
      const double mid = log ? std::sqrt(a.x() * b.x()) : 0.5 * (a.x() + b.x());
      const QPointF scene = c->mapToScene(c->mapToPosition(QPointF(mid, 0.5 * a.y()), hist));
      QChartView* view = qobject_cast<QChartView*>(c->scene()->views().front());
      QTest::mouseClick(view->viewport(), Qt::LeftButton, {}, view->mapFromScene(scene));
      EXPECT_EQ(d->selectedBin(), bin);
      int shown = 0;
      for (int row = 0; row < d->runTable()->rowCount(); ++row)
        shown += d->runTable()->isRowHidden(row) ? 0 : 1;
      EXPECT_EQ(shown, static_cast<int>(a.y())) << "bin " << bin;
      listed += shown;
    }
    return listed;
  };
  EXPECT_FALSE(d->histogramIsLog());
  EXPECT_EQ(clickEveryBar(false), d->summary().finished);
  // Log scale: bins of equal width in log10 of the metric (equal ratios of their edges), on a
  // log axis, every finished run in one of them.
  d->logScaleBox()->setChecked(true);
  ASSERT_TRUE(d->histogramIsLog());
  EXPECT_NE(qobject_cast<QLogValueAxis*>(d->histogramChart()->axes(Qt::Horizontal).value(0)),
            nullptr);
  ASSERT_GE(hist->count(), 8);
  const double ratio = hist->at(2).x() / hist->at(1).x();
  EXPECT_GT(ratio, 1.0);
  for (int bin = 0; bin < hist->count() / 4; ++bin)
    EXPECT_NEAR(hist->at(4 * bin + 2).x() / hist->at(4 * bin + 1).x(), ratio, 1e-9 * ratio)
        << "bin " << bin;
  std::vector<double> metric;
  for (const MonteCarloRun& r : d->runs())
    if (r.status == "finished") metric.push_back(r.metrics[2]);  // rmse_pos_last_half
  EXPECT_DOUBLE_EQ(hist->at(1).x(), *std::min_element(metric.begin(), metric.end()));
  EXPECT_NEAR(hist->at(hist->count() - 2).x(), *std::max_element(metric.begin(), metric.end()),
              1e-9 * hist->at(hist->count() - 2).x());
  EXPECT_EQ(clickEveryBar(true), d->summary().finished);
  d->logScaleBox()->setChecked(false);
  EXPECT_FALSE(d->histogramIsLog());
  if (const QString dir = qEnvironmentVariable("QUADTRACK_ARTIFACTS"); !dir.isEmpty())
    d->grab().save(dir + QStringLiteral("/montecarlo-dialog.png"));  // the last bar selected
  EXPECT_EQ(d->selectBin(-1), 6);  // beside the bars: every run again
  // The band of the finished runs behind the position and attitude plots, and off again.
  EXPECT_EQ(d->envelope().runs, d->summary().finished);
  ASSERT_TRUE(w.plots()->hasEnvelope());
  EXPECT_EQ(w.plots()->envelopeSeries(0).size(), 3u);  // x, y, z
  EXPECT_EQ(w.plots()->envelopeSeries(1).size(), 3u);  // phi, theta, psi
  const auto* band = w.plots()->envelopeSeries(0).front();
  for (int j = 0; j < band->upperSeries()->count(); ++j)
    ASSERT_GE(band->upperSeries()->at(j).y(), band->lowerSeries()->at(j).y());
  if (const QString dir = qEnvironmentVariable("QUADTRACK_ARTIFACTS"); !dir.isEmpty()) {
    w.resize(1600, 1000);
    QTest::qWait(300);  // the loaded run's what-if arrives
    w.repaintNow();
    w.plots()->grab().save(dir + QStringLiteral("/montecarlo-band.png"));
  }
  d->setBandShown(false);
  EXPECT_FALSE(w.plots()->hasEnvelope());
  d->setBandShown(true);
  EXPECT_TRUE(w.plots()->hasEnvelope());
  // Load run 5: its yaw, mass and seeds in the scenario, one undo step.
  const int undo_before = w.model()->undoStack()->count();
  ASSERT_TRUE(d->loadRun(5));
  EXPECT_EQ(w.model()->scenario().initial_state.euler_rad[2], d->runs()[5].values[1]);
  EXPECT_EQ(w.model()->scenario().vehicle.mass_kg, d->runs()[5].values[0]);
  EXPECT_EQ(w.model()->scenario().sensors.seed, d->runs()[5].noise_seed);
  EXPECT_EQ(w.model()->undoStack()->count(), undo_before + 1);
  EXPECT_EQ(errors.count, 0) << errors.text.toStdString();
}

namespace {
/// One chart (axes [0, 30] x [-3, 3], 640 x 400) drawing `pts` with `pen` through a Qt Charts
/// series or a PlotTrace, optionally zoomed and scrolled, rendered as an export renders it.
QImage renderOneLine(const QList<QPointF>& pts, const QPen& pen, bool trace, bool zoomed,
                     bool antialiased) {
  auto* chart = new QChart;
  auto* x = new QValueAxis;
  auto* y = new QValueAxis;
  x->setRange(0, 30);
  y->setRange(-3, 3);
  chart->addAxis(x, Qt::AlignBottom);
  chart->addAxis(y, Qt::AlignLeft);
  auto* s = new QLineSeries;
  s->setName(QStringLiteral("v"));
  s->setPen(pen);
  chart->addSeries(s);
  s->attachAxis(x);
  s->attachAxis(y);
  if (trace)
    (new PlotTrace(chart, s, x, y))->replace(pts);
  else
    s->replace(pts);
  QChartView view(chart);
  view.resize(640, 400);
  view.show();
  EXPECT_TRUE(QTest::qWaitForWindowExposed(&view));
  QApplication::processEvents();
  if (zoomed) {
    chart->zoom(3.0);
    chart->scroll(-150, 40);
    QApplication::processEvents();
  }
  QImage img(view.size(), QImage::Format_ARGB32);
  img.fill(Qt::white);
  QPainter p(&img);
  p.setRenderHint(QPainter::Antialiasing, antialiased);
  view.setRenderHint(QPainter::Antialiasing, antialiased);
  view.render(&p);
  return img;
}
}  // namespace

TEST(PlotTraces, DrawWhatAQtChartsSeriesDraws) {
  // The plots' traces replace Qt Charts line series for speed (ui/src/plot_trace.h); exports must
  // not change: the same points, pen and axes render the same pixels antialiased (as exports
  // render), solid or dashed, zoomed and scrolled (then clipped at the plot area). On screen
  // (no antialiasing) a solid trace merges straight runs (no point moves by more than 0.2 px):
  // a pixel may then differ only beside the series' own line, and few do. The points leave the
  // y range (clipping) and start on the left edge (the area's sub-pixel growth).
  QList<QPointF> pts;
  for (int i = 0; i <= 600; ++i) {
    const double t = 0.05 * i;
    pts.append({t, 2.5 * std::sin(0.4 * t) + 0.8 * std::sin(7 * t)});
  }
  QPen dashed(QColor(0x1f, 0x77, 0xb4), 1.0);
  dashed.setStyle(Qt::DashLine);
  for (const QPen& pen : {QPen(QColor(0xd6, 0x27, 0x28), 2.0), dashed})
    for (bool zoomed : {false, true})
      for (bool aa : {false, true}) {
        const QImage a = renderOneLine(pts, pen, false, zoomed, aa);
        const QImage b = renderOneLine(pts, pen, true, zoomed, aa);
        const auto ink = [](const QImage& img, int c, int r) {
          return QColor(img.pixel(c, r)).hsvSaturation() > 80;  // the grid and axes are grey
        };
        int differ = 0, inked = 0, astray = 0;
        for (int r = 1; r + 1 < a.height(); ++r)
          for (int c = 1; c + 1 < a.width(); ++c) {
            inked += ink(a, c, r);
            if (a.pixel(c, r) == b.pixel(c, r)) continue;
            ++differ;
            bool beside = false;  // the series inked a neighbour of this pixel
            for (int dr = -1; dr <= 1; ++dr)
              for (int dc = -1; dc <= 1; ++dc)
                beside = beside || ink(a, c + dc, r + dr);
            astray += !beside;
          }
        const std::string what = "style " + std::to_string(pen.style()) + " zoomed " +
                                 std::to_string(zoomed) + " aa " + std::to_string(aa);
        EXPECT_GT(inked, 100) << "the line is drawn at all; " << what;
        if (aa || pen.style() != Qt::SolidLine) {
          EXPECT_EQ(differ, 0) << what;
        } else {
          EXPECT_EQ(astray, 0) << what;
          EXPECT_LE(differ, inked / 10) << what;
        }
      }
}

TEST(PlotTraces, KeepUnchangedPointsBreakAtNonFiniteValuesAndStayInThePlotArea) {
  auto* chart = new QChart;
  auto* x = new QValueAxis;
  auto* y = new QValueAxis;
  x->setRange(0, 10);
  y->setRange(0, 10);
  chart->addAxis(x, Qt::AlignBottom);
  chart->addAxis(y, Qt::AlignLeft);
  auto* s = new QLineSeries;
  chart->addSeries(s);
  s->attachAxis(x);
  s->attachAxis(y);
  chart->legend()->hide();  // (its marker would show the ink above the plot area)
  const QColor ink(0, 0, 255);
  auto* trace = new PlotTrace(chart, s, x, y);
  trace->setPen(QPen(ink, 2.0));
  EXPECT_EQ(s->pen().color(), ink) << "the legend entry shows the trace's pen";
  // A horizontal line at y = 5 with a NaN gap over t in (3, 7), and a segment far outside.
  const double nan = std::nan("");
  const QList<QPointF> pts = {{0, 5}, {3, 5}, {5, nan}, {7, 5}, {10, 5}, {10, 5e9}};
  EXPECT_TRUE(trace->replace(pts));
  EXPECT_FALSE(trace->replace(pts)) << "the same points: nothing to repaint";
  EXPECT_EQ(trace->count(), 6);
  QChartView view(chart);
  view.resize(500, 400);
  view.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&view));
  QApplication::processEvents();
  QImage img(view.size(), QImage::Format_ARGB32);
  img.fill(Qt::white);
  QPainter p(&img);
  view.render(&p);
  p.end();
  const QRectF area = chart->plotArea();
  const auto at = [&](double t, double v) {
    return QPointF(area.left() + t / 10 * area.width(), area.bottom() - v / 10 * area.height())
        .toPoint();
  };
  const auto inked = [&](QPoint q) {
    for (int d = -1; d <= 1; ++d)
      if (QColor(img.pixel(q.x(), q.y() + d)) == ink) return true;
    return false;
  };
  EXPECT_TRUE(inked(at(1.5, 5)));
  EXPECT_TRUE(inked(at(8.5, 5)));
  EXPECT_FALSE(inked(at(5, 5))) << "no line through the NaN";
  // The vertical segment up to 5e9 is drawn inside the area and nowhere above it.
  EXPECT_TRUE(inked(QPoint(at(10, 7.5).x() - 1, at(10, 7.5).y())) || inked(at(10, 7.5)));
  for (int r = 0; r < static_cast<int>(area.top()) - 1; ++r)
    for (int c = 0; c < img.width(); ++c)
      ASSERT_NE(QColor(img.pixel(c, r)), ink) << "above the plot area at " << c << ", " << r;
}
