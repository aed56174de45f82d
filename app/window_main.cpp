// quadtrack-window: the desktop window. Users type `quadtrack`, which starts this program for
// the window mode only (execv, the same arguments), so that --help, --version and headless runs
// never load Qt. Run directly, it accepts the same command line (other modes run here too).
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include <QApplication>
#include <QLoggingCategory>
#include <QTimer>

#include "allocator.h"
#include "capture.h"
#include "close_on_signals.h"
#include "command_line.h"
#include "main_window.h"

int main(int argc, char** argv) {
  using quadtrack::app::CommandLine;
  const std::optional<CommandLine> parsed =
      quadtrack::app::parseOrReport({argv + 1, argv + argc}, std::cerr);
  if (!parsed) return quadtrack::kExitBadInput;
  const CommandLine& cl = *parsed;
  // Run directly with --headless: Ctrl-C stops the command as in quadtrack. (Not for the window:
  // its handlers below are the only ones, so a caught SIGINT means the window's.)
  if (cl.mode != CommandLine::Mode::kWindow) quadtrack::app::interruptOnSignals();
  if (const auto code = quadtrack::app::runWithoutWindow(cl)) return *code;
  if (const std::string why = quadtrack::app::missingDisplay(); !why.empty()) {
    std::cerr << quadtrack::app::missingDisplayAdvice(cl, why);
    return quadtrack::kExitBadInput;
  }
  // The Qt 3D RHI renderer crashes without a GPU surface (offscreen); OpenGL works everywhere.
  if (qEnvironmentVariableIsEmpty("QT3D_RENDERER")) qputenv("QT3D_RENDERER", "opengl");
  // From here on a Ctrl-C, SIGTERM or SIGHUP closes the window as its Close does (asking about
  // unsaved changes), one that comes while Qt starts too: exit 128 + the signal.
  quadtrack::ui::CloseOnSignals::catchSignals();
  quadtrack::ui::keepFreedHeapMapped();  // before Qt allocates (allocator.h says why)
  QApplication app(argc, argv);
  if (QGuiApplication::platformName() == QLatin1String("offscreen") &&
      qEnvironmentVariableIsEmpty("QT_LOGGING_RULES")) {
    // Offscreen, Qt 3D has no GL context and warns on every frame; nothing is drawn anyway.
    QLoggingCategory::setFilterRules(QStringLiteral("Qt3D.*=false"));
  }
  QApplication::setOrganizationName(QStringLiteral("QuadTrack"));
  QApplication::setApplicationName(QStringLiteral("QuadTrack"));
  QApplication::setApplicationVersion(QStringLiteral(QUADTRACK_VERSION_STRING));

  quadtrack::ui::CaptureRequest capture;
  capture.screenshot = QString::fromStdString(cl.screenshot);
  capture.export_3d = QString::fromStdString(cl.export_3d);
  if (cl.size.first > 0) capture.size = QSize(cl.size.first, cl.size.second);
  capture.at_time = cl.at_time;
  for (const std::string& d : cl.show)
    capture.show << QString::fromStdString(d);
  const bool capturing = !capture.screenshot.isEmpty() || !capture.export_3d.isEmpty();
  if (capturing) {
    if (const QString why = quadtrack::ui::checkCapture(capture); !why.isEmpty()) {
      std::cerr << "quadtrack: error: " << why.toStdString();
      return quadtrack::kExitBadInput;
    }
  }

  quadtrack::ui::MainWindow w;
  if (capturing) {
    w.errorSink = [](const QString& title, const QString& text) {
      std::cerr << "quadtrack: " << title.toStdString() << ": " << text.toStdString() << "\n";
    };
  }
  if (!cl.scenario.empty()) {
    // A capture is a script's job: a scenario it cannot open fails it. A window opens the last
    // scenario instead, after the error has said why (on stderr too, for a terminal).
    const QString name = QString::fromStdString(cl.scenario);
    if (capturing) {
      if (!w.openScenario(name, QStringLiteral("Nothing was captured.")))
        return quadtrack::kExitBadInput;
    } else {
      const auto dialog = w.errorSink;
      w.errorSink = [&dialog](const QString& title, const QString& text) {
        std::cerr << "quadtrack: " << title.toStdString() << ": " << text.toStdString() << "\n";
        if (dialog) dialog(title, text);
      };
      w.openStartScenario(name);
      w.errorSink = dialog;
    }
  } else {
    w.openInitialScenario();
  }
  // A capture keeps its exact size; a window on a small screen opens maximized, so that a
  // window manager's frame fits on the screen too.
  if (!capturing && w.opensMaximized())
    w.showMaximized();
  else
    w.show();
  if (!capturing)
    for (const QString& d : capture.show)
      w.showDock(d);
  if (capturing)
    QTimer::singleShot(0, &w, [&w, capture] { quadtrack::ui::startCapture(w, capture); });
  else if (cl.run)
    QTimer::singleShot(0, &w, [&w] { w.run(); });
  // Read once the window is shown (a signal before waits in the handlers' pipe).
  const quadtrack::ui::CloseOnSignals closer([&w](int) { return w.close(); });
  const int code = app.exec();
  return closer.closedBy() != 0 ? 128 + closer.closedBy() : code;
}
