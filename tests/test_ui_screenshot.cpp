// Real pixels: the whole window under Xvfb (QT_QPA_PLATFORM=xcb, software OpenGL, Qt 3D on
// OpenGL). Runs the circle, grabs the window from the screen (QWidget::grab misses the 3D
// area), saves the screenshots as test artifacts, and counts coloured pixels: the flown path
// and the vehicle in the 3D view, the curves in the plots.
#include <gtest/gtest.h>

#include <QApplication>
#include <QDir>
#include <QDockWidget>
#include <QFile>
#include <QMessageBox>
#include <QProcess>
#include <QScreen>
#include <QSettings>
#include <QStatusBar>
#include <QTest>
#include <QWindow>
#include <Qt3DExtras/Qt3DWindow>
#include <Qt3DRender/QCamera>

#include "main_window.h"

using namespace quadtrack::ui;

namespace {
/// Pixels of `rect` for which `pick(colour)` holds.
template <class Pick>
int countPixels(const QImage& img, const QRect& rect, Pick pick) {
  int n = 0;
  const QRect r = rect.intersected(img.rect());
  for (int y = r.top(); y <= r.bottom(); ++y)
    for (int x = r.left(); x <= r.right(); ++x)
      n += pick(img.pixelColor(x, y)) ? 1 : 0;
  return n;
}
/// Clearly coloured (saturated) pixels, e.g. curves, paths, rotors.
int colouredPixels(const QImage& img, const QRect& rect, int min_saturation = 90) {
  return countPixels(img, rect, [&](const QColor& c) {
    return c.hsvSaturation() >= min_saturation && c.value() > 60;
  });
}
/// Blue-dominated pixels (the flown path, #106ed8, antialiased and blended).
int bluePixels(const QImage& img, const QRect& rect) {
  return countPixels(img, rect, [](const QColor& c) {
    return c.blue() > c.red() + 50 && c.blue() > c.green() + 20;
  });
}
/// Curve pixels: saturated or dark (the grid is light grey, the background white).
int curvePixels(const QImage& img, const QRect& rect) {
  return countPixels(img, rect,
                     [](const QColor& c) { return c.hsvSaturation() >= 90 || c.value() < 110; });
}
/// Pixels close to a given colour.
int pixelsNear(const QImage& img, const QRect& rect, const QColor& target, int tol = 60) {
  return countPixels(img, rect, [&](const QColor& c) {
    return std::abs(c.red() - target.red()) + std::abs(c.green() - target.green()) +
               std::abs(c.blue() - target.blue()) <
           tol;
  });
}
QString artifactDir() {
  QString d = qEnvironmentVariable("QUADTRACK_ARTIFACTS");
  if (d.isEmpty()) d = QDir::currentPath() + QStringLiteral("/artifacts");
  QDir().mkpath(d);
  return d;
}
/// Pumps the event loop until `done()` holds or the timeout passes.
template <class F>
void waitUntil(F done, int timeout_ms = 60000) {
  QElapsedTimer clock;
  clock.start();
  while (!done() && clock.elapsed() < timeout_ms)
    QTest::qWait(10);
}

/// A main window as the screenshot tests use it: errors fail the test, no dialogs.
void prepare(MainWindow& w) {
  w.errorSink = [](const QString& t, const QString& m) {
    ADD_FAILURE() << t.toStdString() << ": " << m.toStdString();
  };
  w.confirmDiscard = [] { return true; };
}
/// prepare(w), then shown at 1560 x 960 in the screen's corner; true once it is exposed.
[[nodiscard]] bool showLarge(MainWindow& w) {
  prepare(w);
  w.resize(1560, 960);
  w.move(0, 0);
  w.show();
  return QTest::qWaitForWindowExposed(&w);
}
/// Flies a scenario to its end at maximum speed and repaints; true when it ended.
[[nodiscard]] bool flyToEnd(MainWindow& w, const QString& scenario) {
  if (!w.openScenario(scenario)) return false;
  w.setPacing(SimulationWorker::kAsFastAsPossible);
  w.run();
  waitUntil([&] { return w.runEnded(); });
  w.repaintNow();
  return w.runEnded();
}
}  // namespace

TEST(Screenshot, WindowAnd3DViewShowThePathTheVehicleAndCurves) {
  ASSERT_EQ(QGuiApplication::platformName(), QStringLiteral("xcb"));
  MainWindow w;
  ASSERT_TRUE(showLarge(w));
  ASSERT_TRUE(flyToEnd(w, QStringLiteral("mpc-circle")));
  QTest::qWait(1500);  // let Qt 3D (software GL) draw a few frames

  const QImage shot =
      w.screen()->grabWindow(w.winId()).toImage().convertToFormat(QImage::Format_RGB32);
  ASSERT_FALSE(shot.isNull());
  const QString dir = artifactDir();
  ASSERT_TRUE(shot.save(dir + QStringLiteral("/quadtrack-window.png")));

  // The 3D area, mapped into window coordinates.
  QWidget* view = w.scene()->container();
  const QRect area3d(view->mapTo(&w, QPoint(0, 0)), view->size());
  ASSERT_GT(area3d.width(), 200);
  ASSERT_TRUE(shot.copy(area3d).save(dir + QStringLiteral("/quadtrack-3d.png")));
  // Flown path (blue #106ed8) and the red nose rotor / x axis are drawn.
  const int blue = bluePixels(shot, area3d);
  const int red = pixelsNear(shot, area3d, QColor(0xe0, 0x30, 0x30), 120);
  const int grey_vehicle = pixelsNear(shot, area3d, QColor(0x50, 0x55, 0x5c), 60);
  // The dashed grey reference is drawn over the path (it coincides with it after the first
  // seconds), so part of the path is covered: 360 path and 269 reference pixels here with one
  // sample a pixel, in their own colours (lines are unlit: Qt 3D's per-vertex colour material
  // drew #909090 as #515151, counted as the vehicle's grey, and found 16 reference pixels).
  const int reference = pixelsNear(shot, area3d, QColor(0x90, 0x90, 0x90), 20);
  EXPECT_GT(blue, 200) << "flown path pixels";
  EXPECT_GT(reference, 8) << "reference pixels";
  EXPECT_GT(red, 10) << "red pixels (nose rotor, x axis)";
  EXPECT_GT(grey_vehicle, 10) << "vehicle arms";
  std::printf("3D area %dx%d: %d path, %d reference, %d red, %d arm pixels\n", area3d.width(),
              area3d.height(), blue, reference, red, grey_vehicle);

  // Each plot shows curves inside its plot area (the frame, the labels and the legend excluded).
  for (int c = 0; c < w.plots()->chartCount(); ++c) {
    PlotView* pv = w.plots()->view(c);
    const QRectF pa = w.plots()->chart(c)->plotArea().adjusted(2, 2, -2, -2);
    const QPoint tl =
        pv->mapTo(&w, pv->mapFromScene(w.plots()->chart(c)->mapToScene(pa.topLeft())));
    const QRect r(tl, pa.size().toSize());
    const int n = curvePixels(shot, r);
    const int coloured = colouredPixels(shot, r);
    EXPECT_GT(n, 400) << "plot " << c << " curve pixels";
    EXPECT_GT(coloured, 60) << "plot " << c << " coloured curve pixels";
    std::printf("plot %d: %d curve pixels, %d coloured\n", c, n, coloured);
  }
  // The 3D export works with a display.
  EXPECT_TRUE(w.export3d(dir + QStringLiteral("/quadtrack-3d-export.png")).isEmpty());
  const QImage exported(dir + QStringLiteral("/quadtrack-3d-export.png"));
  EXPECT_GT(bluePixels(exported, exported.rect()), 150);
  std::printf("screenshots in %s\n", dir.toLocal8Bit().constData());
}

namespace {
/// A point of the scene in the 3D view's pixels (its container's coordinates).
QPointF viewPixel(SceneView* s, const QVector3D& p) {
  Qt3DRender::QCamera* cam = s->window3d()->camera();
  const QVector3D ndc =
      (cam->projectionMatrix() * cam->viewMatrix() * QVector4D(p, 1.0f)).toVector3DAffine();
  const QSize size = s->container()->size();
  return {(ndc.x() + 1) / 2 * size.width(), (1 - ndc.y()) / 2 * size.height()};
}
}  // namespace

TEST(Screenshot, ASoftwareRendererDrawsOneSampleAPixelAndTheAxesOverTheGrid) {
  MainWindow w;
  ASSERT_TRUE(showLarge(w));
  SceneView* s = w.scene();
  // Xvfb has no GPU: Mesa's llvmpipe draws, and "automatic" antialiasing is off there.
  ASSERT_TRUE(SceneView::isSoftwareRenderer(s->renderer())) << s->renderer().toStdString();
  EXPECT_EQ(s->multisamples(), 0);
  EXPECT_LE(s->window3d()->format().samples(), 1) << "the surface the driver gave";
  // Flown, the vehicle leaves the origin, where it would cover the axes.
  ASSERT_TRUE(flyToEnd(w, QStringLiteral("mpc-circle")));
  QTest::qWait(1000);
  const QImage shot =
      w.screen()->grabWindow(w.winId()).toImage().convertToFormat(QImage::Format_RGB32);
  const QPoint at = s->container()->mapTo(&w, QPoint(0, 0));
  // The x (red) and y (green) axes lie on the grid's lines through the origin; before the grid
  // was drawn without depth the grid hid most of their pixels with one sample a pixel. Along
  // 20 points of each axis, one of its colour within 2 px.
  const auto red = [](const QColor& c) {
    return c.red() > c.green() + 60 && c.red() > c.blue() + 60;
  };
  const auto green = [](const QColor& c) {
    return c.green() > c.red() + 40 && c.green() > c.blue() + 40;
  };
  for (int a = 0; a < 2; ++a) {
    QVector3D end;
    end[a] = s->gridStep();
    int seen = 0;
    for (int k = 0; k < 20; ++k) {
      const float f = 0.15f + 0.7f * static_cast<float>(k) / 19.0f;
      const QPoint p = viewPixel(s, end * f).toPoint() + at;
      seen += countPixels(shot, QRect(p - QPoint(2, 2), QSize(5, 5)),
                          [&](const QColor& c) { return a == 0 ? red(c) : green(c); }) > 0;
    }
    EXPECT_GE(seen, 18) << "axis " << a << ": of 20 points";
    std::printf("axis %d: %d of 20 points drawn\n", a, seen);
  }
  ASSERT_TRUE(shot.copy(QRect(at, s->container()->size()))
                  .save(artifactDir() + QStringLiteral("/quadtrack-3d-one-sample.png")));
}

TEST(Screenshot, AntialiasingOnGivesTheSoftwareRendererItsSamples) {
  QSettings().setValue(QStringLiteral("view/antialiasing"), 1);  // View > 3D antialiasing > On
  MainWindow w;
  QSettings().remove(QStringLiteral("view/antialiasing"));
  prepare(w);
  w.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
  EXPECT_EQ(w.scene()->multisamples(), SceneView::kMultisamples);
  waitUntil([&] { return w.scene()->window3d()->isExposed(); }, 5000);
  EXPECT_EQ(w.scene()->window3d()->format().samples(), SceneView::kMultisamples);
}

TEST(Screenshot, TuningDialogShowsProgressAndTheBestCostCurve) {
  MainWindow w;
  prepare(w);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("pid-altitude")));
  TuningDialog* d = w.tuningDialog();
  d->reload();
  d->swarm()->setValue(12);
  d->iterations()->setValue(15);
  d->show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(d));
  ASSERT_TRUE(d->start());
  waitUntil([d] { return !d->isRunning(); }, 60000);
  QTest::qWait(300);
  const QImage shot = d->grab().toImage();
  ASSERT_TRUE(shot.save(artifactDir() + QStringLiteral("/quadtrack-tuning.png")));
  EXPECT_TRUE(d->statusText().startsWith(QStringLiteral("Finished")));
  EXPECT_GT(colouredPixels(shot, shot.rect()), 200) << "the progress bar and the cost curve";
}

TEST(Screenshot, PinnedRunsAreOverlaidAndTabulated) {
  MainWindow w;
  ASSERT_TRUE(showLarge(w));
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-setpoint")));
  w.setInstant(true);
  auto settle = [&] { waitUntil([&] { return w.instantShown() == w.instantRequested(); }, 30000); };
  settle();
  ASSERT_TRUE(w.pinCurrentRun(QStringLiteral("dt 0.1 s")));
  ASSERT_TRUE(w.model()->edit("mpc.dt", "0.05").empty());
  settle();
  ASSERT_TRUE(w.pinCurrentRun(QStringLiteral("dt 0.05 s")));
  ASSERT_TRUE(w.model()->edit("mpc.dt", "0.2").empty());
  settle();
  w.refreshComparison();
  QTest::qWait(1500);
  const QImage shot = w.screen()->grabWindow(w.winId()).toImage();
  ASSERT_TRUE(shot.save(artifactDir() + QStringLiteral("/quadtrack-compare.png")));
  EXPECT_EQ(w.comparePanel()->table()->rowCount(), 9);
}

TEST(Screenshot, SweepHeatMap) {
  MainWindow w;
  prepare(w);
  w.show();
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  SweepDialog* d = w.sweepDialog();
  d->reload();
  d->setSecondAxisEnabled(true);  // default grid: hp 18..40 x R_xy[0] 0.5..50 (log), 12 x 12
  d->show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(d));
  ASSERT_TRUE(d->start());
  waitUntil([d] { return !d->isRunning(); }, 120000);
  QTest::qWait(300);
  const QImage shot = d->grab().toImage();
  ASSERT_TRUE(shot.save(artifactDir() + QStringLiteral("/quadtrack-sweep.png")));
  EXPECT_EQ(d->points().size(), 144u);
  EXPECT_GT(colouredPixels(shot, shot.rect()), 20000) << "the heat map cells";
}

TEST(Screenshot, AControllerPanelWithARefusedValueWaitingAndItsReason) {
  // hc = 25 is typed while hp = 18: the field keeps it, red, with the reason (the panels' labels,
  // units and sliders come from the parameter registry).
  ASSERT_EQ(QGuiApplication::platformName(), QStringLiteral("xcb"));
  MainWindow w;
  ASSERT_TRUE(showLarge(w));
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  QWidget* panel = w.controllerPanel();
  for (QDockWidget* d : w.findChildren<QDockWidget*>())
    if (d->widget() == panel) d->raise();
  NumberEditor* hc = w.controllerPanel()->editor("mpc.hc");
  ASSERT_NE(hc, nullptr);
  hc->commitText(QStringLiteral("25"));
  ASSERT_TRUE(hc->isInvalid());
  QTest::qWait(300);
  const QImage shot = panel->grab().toImage();
  ASSERT_TRUE(shot.save(artifactDir() + QStringLiteral("/quadtrack-controller-pending.png")));
  // The field is drawn in the invalid colour (#ffd6d6).
  const QRect field(hc->field()->mapTo(panel, QPoint(0, 0)), hc->field()->size());
  EXPECT_GT(pixelsNear(shot, field, QColor(0xff, 0xd6, 0xd6), 20), 50);
  EXPECT_TRUE(hc->field()->toolTip().contains(QStringLiteral("<= mpc.hp = 18")));
}

TEST(Layout, TheWindowFitsTheScreenAndThePlotsGetTheSpace) {
  // Run by ctest on a 1280x720 screen and on 1920x1080 at QT_SCALE_FACTOR=1.5 (also 1280x720
  // logical pixels), and on the 1920x1200 screen of the other tests. The default layout must
  // fit: the whole window, every visible dock and the status bar inside the screen, a minimum
  // size of at most 1024x640, and every plot area at least 360x220 px (the goal, with
  // whole axis titles).
  MainWindow w;
  prepare(w);
  w.setPersistLayout(false);
  w.resetLayout();
  w.move(0, 0);
  w.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  w.setPacing(SimulationWorker::kAsFastAsPossible);
  w.run();
  waitUntil([&] { return w.runEnded(); });
  w.repaintNow();
  QTest::qWait(500);
  const QRect screen = w.screen()->availableGeometry();
  const QSize min = w.minimumSizeHint().expandedTo(w.minimumSize());
  EXPECT_LE(min.width(), 1024);
  EXPECT_LE(min.height(), 640);
  EXPECT_TRUE(screen.contains(w.frameGeometry()))
      << "window " << w.frameGeometry().width() << "x" << w.frameGeometry().height()
      << " on a screen of " << screen.width() << "x" << screen.height();
  for (QDockWidget* d : w.findChildren<QDockWidget*>()) {
    if (!d->isVisible() || d->visibleRegion().isEmpty()) continue;  // closed, or a hidden tab
    const QRect g(d->mapToGlobal(QPoint(0, 0)), d->size());
    EXPECT_TRUE(screen.contains(g)) << d->windowTitle().toStdString() << " is off-screen";
  }
  const QRect status(w.statusBar()->mapToGlobal(QPoint(0, 0)), w.statusBar()->size());
  EXPECT_TRUE(screen.contains(status));
  for (int c = 0; c < w.plots()->chartCount(); ++c) {
    const QRectF pa = w.plots()->chart(c)->plotArea();
    EXPECT_GE(pa.width(), 360) << "plot " << c;
    EXPECT_GE(pa.height(), 220) << "plot " << c;
    std::printf("plot %d area %.0fx%.0f\n", c, pa.width(), pa.height());
  }
  // The pinned-runs table stays out of the way until a run is pinned.
  EXPECT_FALSE(w.comparePanel()->isVisible());
  const QString name = QStringLiteral("/quadtrack-layout-%1x%2@%3.png")
                           .arg(screen.width())
                           .arg(screen.height())
                           .arg(w.screen()->devicePixelRatio());
  EXPECT_TRUE(w.grabWindowImage().save(artifactDir() + name));
  std::printf("window %dx%d, minimum %dx%d, screen %dx%d at %.2g\n", w.width(), w.height(),
              min.width(), min.height(), screen.width(), screen.height(),
              w.screen()->devicePixelRatio());
}

TEST(Capture, TheCommandLineRendersTheWindowAndThe3DViewToPngs) {
  // The real binary on this display: runs pid-roll to t = 5 s, saves both PNGs and exits 0.
  const QString dir = artifactDir();
  const QString window = dir + QStringLiteral("/capture-window.png");
  const QString view3d = dir + QStringLiteral("/capture-3d.png");
  QFile::remove(window);
  QFile::remove(view3d);
  QProcess p;
  p.start(QStringLiteral(QUADTRACK_BINARY),
          {QStringLiteral("--scenario"), QStringLiteral("pid-roll"), QStringLiteral("--screenshot"),
           window, QStringLiteral("--export-3d"), view3d, QStringLiteral("--size"),
           QStringLiteral("1280x720"), QStringLiteral("--at-time"), QStringLiteral("5")});
  ASSERT_TRUE(p.waitForFinished(120000));
  EXPECT_EQ(p.exitStatus(), QProcess::NormalExit);
  EXPECT_EQ(p.exitCode(), 0) << p.readAllStandardError().toStdString();
  const QImage shot(window);
  EXPECT_EQ(shot.size(), QSize(1280, 720));
  EXPECT_GT(colouredPixels(shot, shot.rect()), 2000) << "curves, the 3D view, the widgets";
  EXPECT_FALSE(QImage(view3d).isNull());
  // An output that cannot be written is refused before the window opens: exit 2, named.
  QProcess bad;
  bad.start(QStringLiteral(QUADTRACK_BINARY),
            {QStringLiteral("--scenario"), QStringLiteral("pid-roll"),
             QStringLiteral("--screenshot"), QStringLiteral("/no/such/folder/w.png")});
  ASSERT_TRUE(bad.waitForFinished(60000));
  EXPECT_EQ(bad.exitCode(), 2);
  EXPECT_NE(bad.readAllStandardError().indexOf("--screenshot: got /no/such/folder/w.png"), -1);
}

TEST(Screenshot, HelpBoxes) {
  MainWindow w;
  prepare(w);
  w.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
  for (QMessageBox* box : {w.showShortcuts(), w.showAbout()}) {
    ASSERT_TRUE(QTest::qWaitForWindowExposed(box));
    QTest::qWait(200);
    const QImage shot = box->grab().toImage();
    EXPECT_GT(shot.width(), 200);
    EXPECT_TRUE(shot.save(
        artifactDir() +
        QStringLiteral("/quadtrack-help-%1.png").arg(box == nullptr ? 0 : shot.height())));
    box->close();
  }
}

TEST(Screenshot, DarkTheme) {
  MainWindow w;
  prepare(w);
  w.setPersistLayout(false);
  w.resetLayout(QSize(1500, 900));
  w.move(0, 0);
  w.show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
  w.setTheme(MainWindow::Theme::kDark);
  ASSERT_TRUE(w.darkInUse());
  ASSERT_TRUE(w.openScenario(QStringLiteral("mpc-circle")));
  w.setPacing(SimulationWorker::kAsFastAsPossible);
  w.run();
  waitUntil([&] { return w.runEnded(); });
  w.repaintNow();
  QTest::qWait(1200);
  const QImage shot = w.grabWindowImage();
  EXPECT_TRUE(shot.save(artifactDir() + QStringLiteral("/quadtrack-dark.png")));
  // The plot backgrounds and the 3D view are dark; the curves still show.
  const QRectF pa = w.plots()->chart(0)->plotArea();
  PlotView* pv = w.plots()->view(0);
  const QPoint tl = pv->mapTo(&w, pv->mapFromScene(w.plots()->chart(0)->mapToScene(pa.topLeft())));
  const QRect r(tl, pa.size().toSize());
  const int dark = countPixels(shot, r, [](const QColor& c) { return c.lightness() < 70; });
  EXPECT_GT(dark, r.width() * r.height() / 2) << "plot background";
  EXPECT_GT(colouredPixels(shot, r), 60) << "curves";
  QWidget* view = w.scene()->container();
  const QRect area3d(view->mapTo(&w, QPoint(0, 0)), view->size());
  const int dark3d = countPixels(shot, area3d, [](const QColor& c) { return c.lightness() < 70; });
  EXPECT_GT(dark3d, area3d.width() * area3d.height() / 2) << "3D background";
  w.setTheme(MainWindow::Theme::kLight);
  EXPECT_FALSE(w.darkInUse());
  EXPECT_GT(QApplication::palette().color(QPalette::Window).lightness(), 128);
}
