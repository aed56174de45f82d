#pragma once
/// \file capture.h
/// Rendering the window without a person (quadtrack --scenario X --screenshot OUT.png): run the
/// scenario as fast as possible to its end or to a time, let the view settle, save the window
/// and/or the 3D view as PNG, and quit. The README's figures are made this way.

#include <QSize>
#include <QString>
#include <QStringList>

namespace quadtrack::ui {

class MainWindow;

struct CaptureRequest {
  QString screenshot;   ///< the whole window, PNG (empty: none)
  QString export_3d;    ///< the 3D view alone, PNG (empty: none)
  QSize size;           ///< the window's size (invalid: the default)
  double at_time = -1;  ///< capture at this simulated time [s]; < 0: at the end of the run
  QStringList show;     ///< docks raised after the default layout (MainWindow::showDock)
};

/// Checks that the outputs can be written (before any work); empty, or the message.
QString checkCapture(const CaptureRequest& r);

/// Starts the capture on a shown window: the window gets the default layout (and will not save
/// its layout), runs, and when done saves the files and quits the application with 0 (a finished
/// run), 3 (a diverged run, still captured) or 2 (a file could not be written, on stderr).
void startCapture(MainWindow& w, const CaptureRequest& r);

}  // namespace quadtrack::ui
