// quadtrack: the desktop window, or the headless command line (--headless, see --help).
#include <iostream>
#include <string>
#include <vector>

#include "quadtrack/cli.h"

#ifdef QUADTRACK_HAVE_UI
#include <QApplication>
#include <QCommandLineParser>
#include <QLoggingCategory>
#include <QTimer>

#include "main_window.h"
#endif

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  if (quadtrack::wantsHeadless(args)) return quadtrack::runHeadless(args, std::cout, std::cerr);
#ifdef QUADTRACK_HAVE_UI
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
  QCommandLineParser parser;
  parser.setApplicationDescription(QStringLiteral(
      "Fly and tune a simulated quadrotor (thesis E-SSPC). Headless runs: quadtrack --help."));
  parser.addHelpOption();
  QCommandLineOption scenario(QStringLiteral("scenario"),
                              QStringLiteral("Bundled preset or scenario JSON to open."),
                              QStringLiteral("NAME|FILE.json"));
  QCommandLineOption run(QStringLiteral("run"), QStringLiteral("Start the run at once."));
  parser.addOption(scenario);
  parser.addOption(run);
  parser.process(app);

  quadtrack::ui::MainWindow w;
  if (parser.isSet(scenario)) {
    if (!w.openScenario(parser.value(scenario))) return quadtrack::kExitBadInput;
  } else {
    w.openInitialScenario();
  }
  w.show();
  if (parser.isSet(run)) QTimer::singleShot(0, &w, [&w] { w.run(); });
  return app.exec();
#else
  std::cerr << "quadtrack: built without the desktop front end (Qt 6 was not found); "
               "run with --headless (see --help).\n";
  return quadtrack::kExitBadInput;
#endif
}
