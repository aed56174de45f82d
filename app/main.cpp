// quadtrack: the desktop window, or a headless run (see --help). One parser reads the command
// line of both modes (command_line.h); --help, --version and headless runs never start Qt.
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include "command_line.h"

#ifdef QUADTRACK_HAVE_UI
#include <QApplication>
#include <QLoggingCategory>
#include <QTimer>

#include "capture.h"
#include "main_window.h"
#endif

namespace {
/// Why the window cannot open here, or empty: Qt aborts without a display, so say it first.
std::string missingDisplay() {
  const auto set = [](const char* v) { return std::getenv(v) && *std::getenv(v); };
  const std::string platform = set("QT_QPA_PLATFORM") ? std::getenv("QT_QPA_PLATFORM") : "";
  if (!platform.empty() && platform.rfind("xcb", 0) != 0 && platform.rfind("wayland", 0) != 0)
    return {};  // offscreen, vnc, ...: Qt needs no display server
  if (set("DISPLAY") || set("WAYLAND_DISPLAY")) return {};
  return "the window needs a display, but neither DISPLAY nor WAYLAND_DISPLAY is set";
}
}  // namespace

int main(int argc, char** argv) {
  using quadtrack::app::CommandLine;
  const std::vector<std::string> args(argv + 1, argv + argc);
  CommandLine cl;
  try {
    cl = quadtrack::app::parseCommandLine(args);
  } catch (const quadtrack::InputError& e) {
    for (const auto& i : e.issues())
      std::cerr << "quadtrack: error: " << i.message() << "\n";
    return quadtrack::kExitBadInput;
  }
  switch (cl.mode) {
    case CommandLine::Mode::kHelp:
      std::cout << quadtrack::app::usage("quadtrack");
      return quadtrack::kExitFinished;
    case CommandLine::Mode::kVersion:
      std::cout << quadtrack::app::versionText() << "\n";
      return quadtrack::kExitFinished;
    case CommandLine::Mode::kHeadless:
      return quadtrack::runHeadless(cl.headless, std::cout, std::cerr);
    case CommandLine::Mode::kWindow:
      break;
  }
#ifdef QUADTRACK_HAVE_UI
  if (const std::string why = missingDisplay(); !why.empty()) {
    std::cerr << "quadtrack: error: " << why
              << ".\n  Run headless instead: quadtrack --headless --scenario "
              << (cl.scenario.empty() ? "mpc-circle" : cl.scenario)
              << " --summary -   (see --help)\n"
                 "  or open the window on a virtual display: xvfb-run -a quadtrack ...\n";
    return quadtrack::kExitBadInput;
  }
  // The Qt 3D RHI renderer crashes without a GPU surface (offscreen); OpenGL works everywhere.
  if (qEnvironmentVariableIsEmpty("QT3D_RENDERER")) qputenv("QT3D_RENDERER", "opengl");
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
    if (!w.openScenario(QString::fromStdString(cl.scenario))) return quadtrack::kExitBadInput;
  } else {
    w.openInitialScenario();
  }
  w.show();
  if (capturing)
    QTimer::singleShot(0, &w, [&w, capture] { quadtrack::ui::startCapture(w, capture); });
  else if (cl.run)
    QTimer::singleShot(0, &w, [&w] { w.run(); });
  return app.exec();
#else
  std::cerr << "quadtrack: built without the desktop front end (Qt 6 was not found); "
               "run with --headless (see --help).\n";
  return quadtrack::kExitBadInput;
#endif
}
