// quadtrack_ui_bench: responsiveness and memory of the desktop app, printed (not asserted).
//   0. the CPU time of the idle window (telling under xcb, where Qt 3D renders);
//   1. UI event-loop latency while the circle runs "as fast as possible" (a 5 ms timer probe);
//   2. the cost of repainting all four plots holding the whole 40 s circle;
//   3. the instant what-if: slider change -> redrawn plots, and the re-simulation's share of it;
//      and a continuous drag (a value every 16 ms): how often the plots follow it;
//   4. memory over a 1-hour circle at maximum speed (bounded history).
// `quadtrack_ui_bench --what-if` runs section 3 alone. Every section waits with the event loop
// asleep while nothing is due, as a user's window (waitEvents, runToEnd).
// Runs on the offscreen platform unless QT_QPA_PLATFORM says otherwise.
#include <QApplication>
#include <QElapsedTimer>
#include <QEventLoop>
#include <QFile>
#include <QSettings>
#include <QTimer>
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <time.h>

#include "allocator.h"
#include "main_window.h"
#include "number_editor.h"

using namespace quadtrack;
using namespace quadtrack::ui;

namespace {
double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}
/// Counts the paint events of a widget (a plot's viewport).
/// Notes which what-if run was on show when a widget was last painted.
class PaintCounter : public QObject {
 public:
  explicit PaintCounter(const quadtrack::ui::MainWindow& w) : w_(w) {}
  long shown_at_last_paint = -1;  ///< MainWindow::instantShown() then
  bool eventFilter(QObject*, QEvent* e) override {
    if (e->type() == QEvent::Paint) shown_at_last_paint = w_.instantShown();
    return false;
  }

 private:
  const quadtrack::ui::MainWindow& w_;
};
double rssMiB() {
  QFile f(QStringLiteral("/proc/self/statm"));
  if (!f.open(QIODevice::ReadOnly)) return 0;
  const QList<QByteArray> parts = f.readAll().split(' ');
  return parts.size() > 1 ? parts[1].toDouble() * 4096.0 / (1024 * 1024) : 0;
}
void spin(int ms) {
  QElapsedTimer t;
  t.start();
  while (t.elapsed() < ms)
    QApplication::processEvents(QEventLoop::AllEvents, 5);
}
/// A 5 ms precise timer that records how late each of its timeouts comes: the event loop's
/// latency while it runs (started by the constructor, stopped by stop()).
class LatencyProbe {
 public:
  LatencyProbe() {
    timer_.setTimerType(Qt::PreciseTimer);
    QObject::connect(&timer_, &QTimer::timeout, [this] {
      const double now = clock_.nsecsElapsed() * 1e-6;
      late_ms_.push_back(std::max(0.0, now - expected_));
      expected_ = now + 5;
    });
    clock_.start();
    timer_.start(5);
  }
  const std::vector<double>& stop() {
    timer_.stop();
    return late_ms_;
  }

 private:
  std::vector<double> late_ms_;
  QElapsedTimer clock_;
  double expected_ = 5;
  QTimer timer_;
};

/// Runs the event loop until done() or timeout_ms, asleep while nothing is due, as a user's
/// window is (a loop that polled kept a core busy beside the simulation's thread and Qt 3D's);
/// a 10 ms timer bounds each sleep so that the timeout is seen. The window's timers, the
/// worker's signals and paints all wake it.
template <class F>
bool waitEvents(F done, int timeout_ms) {
  QTimer tick;
  tick.start(10);
  QElapsedTimer t;
  t.start();
  while (!done() && t.elapsed() < timeout_ms)
    QApplication::processEvents(QEventLoop::WaitForMoreEvents);
  return done();
}

/// Runs the loaded scenario to its end at maximum speed. The event loop blocks while nothing is
/// due, as the window's own does (QApplication::exec): a loop that polled instead kept a core
/// busy beside the simulation's thread and Qt 3D's on a 2-core machine (section 4's p99 was 0-10
/// ms higher that way in five interleaved pairs; it polled until 24 December 2026). The window's
/// repaint timer, the worker's signals and the run's end all wake it.
bool runToEnd(MainWindow& w, int timeout_ms) {
  w.setPacing(SimulationWorker::kAsFastAsPossible);
  w.run();
  QElapsedTimer t;
  t.start();
  while (!w.runEnded() && t.elapsed() < timeout_ms)
    QApplication::processEvents(QEventLoop::WaitForMoreEvents);
  w.repaintNow();
  return w.runEnded();
}
/// Section 4: one hour of flight at maximum speed: the history stays bounded, and so does the
/// event loop's latency (the history is sized once, SampleStore::prepare, and mapped ahead; the
/// flown path grows in segments). The latency probe keeps the blocking loop awake every 5 ms.
int hourAtMaximumSpeed(MainWindow& w) {
  const double rss0 = rssMiB();
  w.controllerPanel();  // (the scenario panel edits the duration like a user would)
  w.model()->edit("duration", "3600");
  w.resetRun();
  QElapsedTimer hour;
  hour.start();
  LatencyProbe probe;
  runToEnd(w, 600000);
  const std::vector<double>& late_ms = probe.stop();
  std::printf("\n1-hour circle at maximum speed: %.1f s wall, status %s\n", hour.elapsed() * 1e-3,
              qPrintable(w.statusText()));
  std::printf("  event-loop latency p99 %.2f ms, max %.2f ms (%zu probes)\n",
              percentile(late_ms, 0.99), *std::max_element(late_ms.begin(), late_ms.end()),
              late_ms.size());
  std::printf("  rows kept %zu (cap %zu, stride %zu), flown-path points %d (budget %zu)\n",
              w.store().samples().size(), w.store().cap(), w.store().stride(),
              w.scene()->flownPathPoints(), w.scene()->pathBudget());
  std::printf("  resident memory %.0f MiB before, %.0f MiB after\n", rss0, rssMiB());
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && (std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h")) {
    std::puts(
        "usage: quadtrack_ui_bench [--what-if | --hour]   the desktop app's responsiveness and\n"
        "       memory (all four sections, or section 3 or 4 alone), printed, not asserted.\n"
        "Offscreen unless QT_QPA_PLATFORM says otherwise (xcb under Xvfb: Qt 3D then draws);\n"
        "QUADTRACK_BENCH_DEFAULT_HEAP=1 leaves glibc's allocator as it is (ui/src/allocator.h);\n"
        "QUADTRACK_BENCH_ANTIALIASING=on|off chooses the 3D view's multisampling as View > 3D\n"
        "antialiasing does (automatic without it: off with a software renderer).");
    return 0;
  }
  if (argc > 1 && std::string(argv[1]) != "--what-if" && std::string(argv[1]) != "--hour") {
    std::fprintf(stderr, "quadtrack_ui_bench: unknown option '%s' (--help)\n", argv[1]);
    return 2;
  }
  if (qEnvironmentVariableIsEmpty("QT_QPA_PLATFORM")) qputenv("QT_QPA_PLATFORM", "offscreen");
  if (qEnvironmentVariableIsEmpty("QT3D_RENDERER")) qputenv("QT3D_RENDERER", "opengl");
  qputenv("QT_LOGGING_RULES", "Qt3D.*=false;qt.qpa.*=false");
  // As the window's own main does; QUADTRACK_BENCH_DEFAULT_HEAP=1 leaves glibc's defaults (A/B).
  const bool kept_heap =
      qEnvironmentVariableIsEmpty("QUADTRACK_BENCH_DEFAULT_HEAP") && keepFreedHeapMapped();
  QApplication app(argc, argv);
  QApplication::setOrganizationName(QStringLiteral("QuadTrackBench"));
  // View > 3D antialiasing, read when the window is made (A/B: QUADTRACK_BENCH_ANTIALIASING).
  const QString aa = qEnvironmentVariable("QUADTRACK_BENCH_ANTIALIASING");
  if (!aa.isEmpty() && aa != QLatin1String("on") && aa != QLatin1String("off")) {
    std::fprintf(stderr, "quadtrack_ui_bench: QUADTRACK_BENCH_ANTIALIASING is '%s': on or off\n",
                 qPrintable(aa));
    return 2;
  }
  if (aa.isEmpty())
    QSettings().remove(QStringLiteral("view/antialiasing"));
  else
    QSettings().setValue(QStringLiteral("view/antialiasing"), aa == QLatin1String("on") ? 1 : 2);
  MainWindow w;
  w.errorSink = [](const QString&, const QString& m) {
    std::fprintf(stderr, "%s\n", qPrintable(m));
  };
  w.confirmDiscard = [] { return true; };
  w.resize(1560, 960);
  w.show();
  spin(200);
  std::printf("QuadTrack UI benchmark (platform %s, freed heap %s)\n",
              qPrintable(QGuiApplication::platformName()),
              kept_heap ? "kept mapped, as the window does" : "returned (glibc's defaults)");
  std::printf("  3D view: renderer %s, multisampling %s\n",
              w.scene()->renderer().isEmpty() ? "none (nothing is drawn)"
                                              : qPrintable(w.scene()->renderer()),
              w.scene()->multisamples() > 0 ? "4 samples a pixel" : "off");

  // --what-if: only section 3 (e.g. under perf); --hour: only section 4.
  const bool only_whatif = argc > 1 && std::string(argv[1]) == "--what-if";
  if (argc > 1 && std::string(argv[1]) == "--hour") {
    w.openScenario(QStringLiteral("mpc-circle"));
    spin(300);
    return hourAtMaximumSpeed(w);
  }
  if (!only_whatif) {
    // 0. The idle window: the process's CPU time over 3 s of a blocking event loop with the
    // circle loaded and not running (Qt 3D renders on demand; at every vertical blank it burnt
    // ~0.8 of a core with software GL). Only a platform that renders (xcb) tells.
    {
      w.openScenario(QStringLiteral("mpc-circle"));
      spin(300);
      timespec a{}, b{};
      clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &a);
      QEventLoop idle;
      QTimer::singleShot(3000, &idle, &QEventLoop::quit);
      idle.exec();
      clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &b);
      const double cpu_ms = (b.tv_sec - a.tv_sec) * 1e3 + (b.tv_nsec - a.tv_nsec) * 1e-6;
      std::printf("\nidle window, circle loaded: %.0f ms of CPU in 3 s (%.1f %% of one core)\n",
                  cpu_ms, cpu_ms / 30.0);
    }

    // 1. Event-loop latency: a 5 ms probe timer while the circle runs flat out, restarted at its
    // end, for 4 s of wall time.
    w.openScenario(QStringLiteral("mpc-circle"));
    LatencyProbe probe;
    QElapsedTimer wall;
    wall.start();
    int runs = 0;
    w.setPacing(SimulationWorker::kAsFastAsPossible);
    w.run();
    // Asleep between events, as a user's window (it polled until 25 December 2026); the probe
    // wakes the loop every 5 ms, the run's end by its signal.
    while (wall.elapsed() < 4000) {
      QApplication::processEvents(QEventLoop::WaitForMoreEvents);
      if (w.runEnded()) {
        ++runs;
        w.resetRun();
        w.run();
      }
    }
    const std::vector<double>& late_ms = probe.stop();
    std::printf("\nevent-loop latency, circle at maximum speed (%d runs in 4 s, %zu probes)\n",
                runs, late_ms.size());
    std::printf("  p50 %6.2f ms   p99 %6.2f ms   max %6.2f ms   (goal: p99 < 16 ms)\n",
                percentile(late_ms, 0.5), percentile(late_ms, 0.99),
                *std::max_element(late_ms.begin(), late_ms.end()));

    // 2. Repaint of all plots with the whole 40 s circle (4001 rows, 20 series).
    w.resetRun();
    runToEnd(w, 60000);
    std::vector<double> repaint_ms, update_ms, paint_ms;
    for (int k = 0; k < 30; ++k) {
      // Emptied first, so that every series is replaced as after a new run (redraw keeps a
      // series whose points did not change).
      for (int c = 0; c < w.plots()->chartCount(); ++c)
        for (auto* s : w.plots()->series(c))
          s->clear();
      QApplication::processEvents();
      QElapsedTimer t;
      t.start();
      w.plots()->redraw();
      const double u = t.nsecsElapsed() * 1e-6;
      for (int c = 0; c < w.plots()->chartCount(); ++c)
        w.plots()->view(c)->viewport()->repaint();
      repaint_ms.push_back(t.nsecsElapsed() * 1e-6);
      update_ms.push_back(u);
      paint_ms.push_back(repaint_ms.back() - u);
    }
    int points = 0;
    for (int c = 0; c < w.plots()->chartCount(); ++c)
      for (auto* s : w.plots()->series(c))
        points += s->count();
    std::printf("\nrepaint of all 4 plots, 40 s circle (%zu rows, %d points drawn)\n",
                w.store().samples().size(), points);
    std::printf("  median %6.2f ms   max %6.2f ms   (goal < 16 ms)\n", percentile(repaint_ms, 0.5),
                *std::max_element(repaint_ms.begin(), repaint_ms.end()));
    std::printf(
        "  of which series update (decimate + replace + ranges) %.2f ms, painting %.2f ms\n",
        percentile(update_ms, 0.5), percentile(paint_ms, 0.5));
  }

  // 3. Instant what-if: a scripted drag of 100 values of an MPC weight slider on the 40 s circle;
  // from the value change to the repainted plots (the run, the hand-off, the series update and
  // the painting of all four charts).
  w.openScenario(QStringLiteral("mpc-circle"));
  w.setInstant(true);
  waitEvents([&] { return w.instantShown() == w.instantRequested(); }, 60000);
  NumberEditor* ed = w.controllerPanel()->editor("mpc.Q_xy[0]");
  {
    // The window's own work for one slider step, what-if off: the edit, its undo step (a drag
    // merges into one) and every editor brought in step.
    w.setInstant(false);
    emit ed->slider()->sliderPressed();
    QElapsedTimer step;
    step.start();
    for (int k = 0; k < 300; ++k)
      ed->slider()->setValue(300 + (k % 100) * 4);
    const double step_ms = step.nsecsElapsed() * 1e-6 / 300;
    emit ed->slider()->sliderReleased();
    w.model()->undoStack()->undo();
    std::printf("\nslider step, what-if off (the edit and every editor in step): %.3f ms\n",
                step_ms);
    w.setInstant(true);
    waitEvents([&] { return w.instantShown() == w.instantRequested(); }, 60000);
  }
  std::vector<double> whatif_ms, run_ms;
  // "Redrawn" is the window's own repaint of what the run changed (the plot areas, and the axes
  // when their ranges move), as on screen: every plot's viewport painted once after the
  // hand-over. (A forced repaint of every whole viewport, what this bench did before 21 December
  // 2026, costs ~1.3 ms more.)
  std::vector<std::unique_ptr<PaintCounter>> painted;
  for (int c = 0; c < w.plots()->chartCount(); ++c) {
    painted.push_back(std::make_unique<PaintCounter>(w));
    w.plots()->view(c)->viewport()->installEventFilter(painted.back().get());
  }
  // Until the window shows the last requested run, asleep as a user's window, then until every
  // plot has been painted with it on show (at most 500 ms; false if not). A paint is known by
  // the run on show when it came, not counted from when the wait begins: the repaint can come
  // in the same event batch as the run, or during a drag before it stops (both once seen as a
  // 500 ms "redraw" of a run already on screen).
  const auto shownAndPainted = [&] {
    while (w.instantShown() != w.instantRequested())
      QApplication::processEvents(QEventLoop::WaitForMoreEvents);
    const auto paintedWithIt = [&] {
      for (const auto& p : painted)
        if (p->shown_at_last_paint != w.instantShown()) return false;
      return true;
    };
    return waitEvents(paintedWithIt, 500);
  };
  int unpainted = 0;
  // When the worker hands the finished run over (on its thread): the run's share of the what-if.
  QElapsedTimer t;
  std::atomic<qint64> handed_ns{-1};
  const auto handed = QObject::connect(
      w.worker(), &SimulationWorker::samplesReady, w.worker(),
      [&] { handed_ns.store(t.nsecsElapsed()); }, Qt::DirectConnection);
  // One value: from the change to the window's repaint; the re-simulation's share when the
  // worker handed a run over.
  const auto oneValue = [&](int pos, std::vector<double>& total, std::vector<double>* resim) {
    if (ed->slider()->value() == pos) return;  // no edit, nothing to redraw (e.g. after undo)
    handed_ns.store(-1);
    t.start();
    ed->slider()->setValue(pos);
    if (!shownAndPainted()) ++unpainted;
    total.push_back(t.nsecsElapsed() * 1e-6);
    if (resim && handed_ns.load() >= 0) resim->push_back(handed_ns.load() * 1e-6);
  };
  // The drag of the goal, a steady step (as a hand at an even pace, the arrow keys or the wheel
  // give): in blocks of 50 values with the run of the next step flown ahead (flight_ahead.h) and
  // without, alternating, 100 values each; up, then down. A gesture's first steps have no
  // flight waiting (a step must repeat before one is flown), so ~5 of the 100 are misses.
  std::vector<double> stepped_ms[2], stepped_run_ms[2];
  long taken_finished = 0, taken_partial = 0;
  const long given_up0 = w.worker()->ahead().claimsGivenUp();
  std::vector<double> taken_at;
  emit ed->slider()->sliderPressed();
  for (int k = 0; k < 200; ++k) {
    const int on = 1 - (k / 50) % 2;
    w.worker()->setFlyAhead(on == 1);
    const int pos = k < 100 ? 300 + 4 * k : 692 - 4 * (k - 100);
    const long f0 = w.worker()->ahead().flightsTakenFinished();
    const long p0 = w.worker()->ahead().flightsTakenPartial();
    oneValue(pos, stepped_ms[on], &stepped_run_ms[on]);
    taken_finished += w.worker()->ahead().flightsTakenFinished() - f0;
    taken_partial += w.worker()->ahead().flightsTakenPartial() - p0;
    if (w.worker()->ahead().flightsTakenPartial() > p0)
      taken_at.push_back(w.worker()->ahead().lastTakenFraction());
  }
  emit ed->slider()->sliderReleased();
  whatif_ms = stepped_ms[1];
  run_ms = stepped_run_ms[1];
  // Jumps no guess follows (seeded; every step differs from the one before): what a wrong guess
  // costs, with flying ahead on and off value by value.
  std::vector<double> jump_ms[2];
  {
    std::mt19937 rng(20261221);
    std::uniform_int_distribution<int> pos(200, 900);
    emit ed->slider()->sliderPressed();
    for (int k = 0; k < 100; ++k) {
      const int on = k % 2;  // no flight carries over from one value to the next
      w.worker()->setFlyAhead(on == 1);
      oneValue(pos(rng), jump_ms[on], nullptr);
    }
    emit ed->slider()->sliderReleased();
  }
  // The staging comparison below is of the re-simulation's overlap with the window: without
  // flights ahead, which would answer most of its steady steps at once.
  w.worker()->setFlyAhead(false);
  // The same drag, alternating the early hand-over of the rows (staging) off and on, value by
  // value: the window's part with and without it, measured in the same minutes.
  std::vector<double> part_ms[2], resim_ms[2], total_ms[2];
  for (int k = 0; k < 120; ++k) {
    const int on = k % 2;
    w.worker()->setStaging(on == 1);
    handed_ns.store(-1);
    t.start();
    ed->slider()->setValue(780 - 4 * k);
    if (!shownAndPainted()) ++unpainted;
    if (handed_ns.load() < 0) continue;
    part_ms[on].push_back(t.nsecsElapsed() * 1e-6 - handed_ns.load() * 1e-6);
    resim_ms[on].push_back(handed_ns.load() * 1e-6);
    total_ms[on].push_back(t.nsecsElapsed() * 1e-6);
  }
  w.worker()->setStaging(true);
  w.worker()->setFlyAhead(true);
  QObject::disconnect(handed);
  emit ed->slider()->sliderReleased();
  std::printf(
      "\ninstant what-if, 40 s circle, scripted drag of %zu values by a steady step (the next "
      "step flown ahead)\n",
      whatif_ms.size());
  std::printf(
      "  slider change -> redrawn plots: median %6.2f ms   p95 %6.2f ms   max %6.2f ms   (goal: "
      "p95 <= 20 ms)\n",
      percentile(whatif_ms, 0.5), percentile(whatif_ms, 0.95),
      *std::max_element(whatif_ms.begin(), whatif_ms.end()));
  std::printf(
      "  of which the re-simulation (until the worker hands the run over) median %6.2f ms, the "
      "window's part %6.2f ms\n",
      percentile(run_ms, 0.5), percentile(whatif_ms, 0.5) - percentile(run_ms, 0.5));
  std::printf(
      "  the next step flown ahead on / off (100 values each, blocks of 50): median %6.2f / %6.2f "
      "ms, p95 %6.2f / %6.2f ms;\n    taken over from the flight ahead: %ld finished, %ld "
      "partial (at %.0f %% of the run, median) of 100, %ld given up (the thread starved); the "
      "re-simulation (until the hand-over) %6.2f / %6.2f ms\n",
      percentile(stepped_ms[1], 0.5), percentile(stepped_ms[0], 0.5),
      percentile(stepped_ms[1], 0.95), percentile(stepped_ms[0], 0.95), taken_finished,
      taken_partial, taken_at.empty() ? 0.0 : 100 * percentile(taken_at, 0.5),
      w.worker()->ahead().claimsGivenUp() - given_up0, percentile(stepped_run_ms[1], 0.5),
      percentile(stepped_run_ms[0], 0.5));
  std::printf(
      "  seeded jumps no guess follows, flying ahead on / off (50 values each): median %6.2f / "
      "%6.2f ms, p95 %6.2f / %6.2f ms\n",
      percentile(jump_ms[1], 0.5), percentile(jump_ms[0], 0.5), percentile(jump_ms[1], 0.95),
      percentile(jump_ms[0], 0.95));
  std::printf(
      "  60 alternating values each, the rows stored and decimated while the run is flown / all at "
      "the hand-over:\n    the window's part %.2f / %.2f ms median, the re-simulation %.2f / "
      "%.2f ms, the what-if %.2f / %.2f ms (p95 %.2f / %.2f ms)\n",
      percentile(part_ms[1], 0.5), percentile(part_ms[0], 0.5), percentile(resim_ms[1], 0.5),
      percentile(resim_ms[0], 0.5), percentile(total_ms[1], 0.5), percentile(total_ms[0], 0.5),
      percentile(total_ms[1], 0.95), percentile(total_ms[0], 0.95));

  // 3b. A continuous drag, as a hand gives it: a new value every 16 ms (a 60 Hz mouse) for 2 s,
  // whether or not the last one was drawn yet. How often the plots show a new run during the
  // drag, and how long after the last value its own run is drawn; with the next step flown
  // ahead (the drag's step is steady), then without.
  for (const bool ahead : {true, false}) {
    w.worker()->setFlyAhead(ahead);
    emit ed->slider()->sliderPressed();
    long drawn = 0, seen = w.instantShown();
    int k = 0;
    QElapsedTimer clock;
    clock.start();
    QTimer feed, watch;
    feed.setTimerType(Qt::PreciseTimer);
    watch.setTimerType(Qt::PreciseTimer);
    QObject::connect(&feed, &QTimer::timeout, [&] { ed->slider()->setValue(700 - 2 * k++); });
    QObject::connect(&watch, &QTimer::timeout, [&] {
      if (w.instantShown() != seen) {
        seen = w.instantShown();
        ++drawn;
      }
    });
    QEventLoop loop;
    QTimer::singleShot(2000, &loop, &QEventLoop::quit);
    feed.start(16);
    watch.start(1);
    loop.exec();
    feed.stop();
    const long drawn_during = drawn;
    QElapsedTimer after;
    after.start();
    if (!shownAndPainted()) ++unpainted;
    const double settle_ms = after.nsecsElapsed() * 1e-6;
    watch.stop();
    emit ed->slider()->sliderReleased();
    std::printf(
        "continuous drag, a value every 16 ms for 2 s (%d values), the next step flown ahead "
        "%s\n  runs drawn during the drag %ld (%.0f per second), the last value's run drawn %.2f "
        "ms after the drag stopped\n",
        k, ahead ? "on" : "off", drawn_during, drawn_during / 2.0, settle_ms);
  }
  w.worker()->setFlyAhead(true);
  for (int c = 0; c < w.plots()->chartCount(); ++c)
    w.plots()->view(c)->viewport()->removeEventFilter(painted[c].get());
  if (unpainted > 0)
    std::printf("  (%d times a plot was not repainted within 500 ms)\n", unpainted);
  w.setInstant(false);
  if (only_whatif) return 0;

  return hourAtMaximumSpeed(w);
}
