// main() for the Qt tests: a QApplication on the offscreen platform (unless the test asks for a
// real display), Qt 3D on OpenGL, and settings in a throw-away folder.
#include <gtest/gtest.h>

#include <QApplication>
#include <QDir>
#include <QSettings>
#include <QTemporaryDir>
#include <cstdio>
#include <cstdlib>

int main(int argc, char** argv) {
#ifndef QUADTRACK_SCREENSHOT_TEST
  // gtest_discover_tests runs this binary at build time without ctest's environment.
  if (qEnvironmentVariableIsEmpty("QT_QPA_PLATFORM")) qputenv("QT_QPA_PLATFORM", "offscreen");
#endif
  if (qEnvironmentVariableIsEmpty("QT3D_RENDERER")) qputenv("QT3D_RENDERER", "opengl");
  if (qEnvironmentVariableIsEmpty("QT_LOGGING_RULES"))
    qputenv("QT_LOGGING_RULES", "Qt3D.*=false;qt.qpa.*=false");
  ::testing::InitGoogleTest(&argc, argv);
#ifdef QUADTRACK_SCREENSHOT_TEST
  if (qEnvironmentVariableIsEmpty("DISPLAY")) {
    std::fprintf(stderr, "no X server (DISPLAY is empty): screenshot test skipped\n");
    return 77;  // ctest SKIP_RETURN_CODE
  }
#endif
  QTemporaryDir settings_dir;
  QSettings::setDefaultFormat(QSettings::IniFormat);
  QSettings::setPath(QSettings::IniFormat, QSettings::UserScope, settings_dir.path());
  QApplication app(argc, argv);
  QApplication::setOrganizationName(QStringLiteral("QuadTrackTests"));
  QApplication::setApplicationName(QStringLiteral("QuadTrackTests"));
  return RUN_ALL_TESTS();
}
