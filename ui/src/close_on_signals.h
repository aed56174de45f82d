#pragma once
// SIGINT (Ctrl-C in the terminal that started the window), SIGTERM (kill, a session's logout)
// and SIGHUP (the terminal closed) close the window as its own Close does: unsaved changes are
// asked about (Save / Discard / Cancel), the layout is kept, and the program exits with
// 128 + the signal (130 for Ctrl-C), as a headless command does. Without this the signal's
// default action ended the process at once and the edits were lost.
//
// A signal only writes its number to a pipe (async-signal-safe); a QSocketNotifier on the GUI
// thread reads it and asks the window to close. Each handler is one-shot (SA_RESETHAND): while
// the window asks, a second Ctrl-C ends the program at once, as for a headless command. When
// the close is declined (Cancel), the handler is set again. A signal the parent ignores
// (nohup's SIGHUP, a background job's SIGINT) stays ignored.
#include <QObject>
#include <functional>

class QSocketNotifier;

namespace quadtrack::ui {

class CloseOnSignals : public QObject {
  Q_OBJECT
 public:
  /// Catches SIGINT, SIGTERM and SIGHUP from now on (before the window exists: a signal then is
  /// kept in the pipe until a CloseOnSignals reads it). Idempotent; false (and the default
  /// actions stay) when no pipe could be made.
  static bool catchSignals();
  /// The handlers' signals as they were before catchSignals (for tests).
  static void restoreDefaults();

  /// `close(sig)` is called on this object's thread for each caught signal (not again while it
  /// runs) and returns whether the window closed.
  explicit CloseOnSignals(std::function<bool(int)> close, QObject* parent = nullptr);
  ~CloseOnSignals() override;
  CloseOnSignals(const CloseOnSignals&) = delete;
  CloseOnSignals& operator=(const CloseOnSignals&) = delete;

  /// The signal that closed the window, 0 while none has.
  int closedBy() const { return closed_by_; }

 private:
  void readPipe();
  std::function<bool(int)> close_;
  QSocketNotifier* notifier_ = nullptr;
  bool closing_ = false;
  int closed_by_ = 0;
};

}  // namespace quadtrack::ui
