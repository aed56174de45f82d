#include "capture.h"

#include <QApplication>
#include <QBuffer>
#include <QSaveFile>
#include <QTimer>
#include <cstdio>
#include <memory>

#include "main_window.h"
#include "quadtrack/output.h"

namespace quadtrack::ui {

namespace {
/// Saves a PNG atomically (QSaveFile); empty, or the reason.
QString savePng(const QImage& img, const QString& path) {
  if (img.isNull()) return QStringLiteral("nothing was rendered");
  QSaveFile f(path);
  if (!f.open(QIODevice::WriteOnly)) return f.errorString();
  if (!img.save(&f, "PNG")) return QStringLiteral("PNG encoding failed");
  if (!f.commit()) return f.errorString();
  return {};
}
}  // namespace

QString checkCapture(const CaptureRequest& r) {
  QString out;
  for (const auto& [option, path] :
       {std::pair{"--screenshot", r.screenshot}, std::pair{"--export-3d", r.export_3d}}) {
    if (path.isEmpty()) continue;
    const std::string why = OutputTransaction::checkWritable(path.toStdString());
    if (!why.empty())
      out += QStringLiteral("%1: got %2, cannot be written: %3\n")
                 .arg(QLatin1String(option), path, QString::fromStdString(why));
  }
  return out;
}

void startCapture(MainWindow& w, const CaptureRequest& r) {
  // Nobody is there to answer a dialog: messages go to stderr.
  w.errorSink = [](const QString& title, const QString& text) {
    std::fprintf(stderr, "quadtrack: %s: %s\n", title.toLocal8Bit().constData(),
                 text.toLocal8Bit().constData());
  };
  w.confirmDiscard = [] { return true; };
  w.setPersistLayout(false);
  w.resetLayout(r.size);
  for (const QString& d : r.show)
    w.showDock(d);
  w.setPacing(SimulationWorker::kAsFastAsPossible);
  if (r.at_time >= 0) w.stopAt(r.at_time);
  w.run();
  auto* poll = new QTimer(&w);
  poll->setInterval(50);
  QObject::connect(poll, &QTimer::timeout, &w, [&w, r, poll] {
    const WorkerStatus& st = w.status();
    const bool at_time = r.at_time >= 0 && !st.running && st.t >= r.at_time - 1e-9;
    if (!w.runEnded() && !at_time) return;
    poll->stop();
    w.repaintNow();
    // Qt 3D draws on its own frames: give it time to show the final state.
    QTimer::singleShot(1200, &w, [&w, r] {
      w.repaintNow();
      QString errors;
      if (!r.screenshot.isEmpty()) {
        const QString why = savePng(w.grabWindowImage(), r.screenshot);
        if (!why.isEmpty())
          errors += QStringLiteral("--screenshot: got %1, cannot be written: %2\n")
                        .arg(r.screenshot, why);
      }
      if (!r.export_3d.isEmpty()) {
        const QString why = w.export3d(r.export_3d);
        if (!why.isEmpty())
          errors +=
              QStringLiteral("--export-3d: got %1, cannot be written: %2\n").arg(r.export_3d, why);
      }
      if (!errors.isEmpty()) {
        std::fprintf(stderr, "quadtrack: error: %s", errors.toLocal8Bit().constData());
        QApplication::exit(2);
        return;
      }
      const bool diverged = w.status().status == RunStatus::kDiverged;
      if (diverged)
        std::fprintf(stderr, "quadtrack: diverged: %s (captured anyway)\n",
                     w.status().reason.c_str());
      QApplication::exit(diverged ? 3 : 0);
    });
  });
  poll->start();
}

}  // namespace quadtrack::ui
