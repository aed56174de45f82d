#include "close_on_signals.h"

#include <fcntl.h>
#include <unistd.h>

#include <QSocketNotifier>
#include <cerrno>
#include <csignal>
#include <iostream>

#include "quadtrack/cli.h"

namespace quadtrack::ui {
namespace {

constexpr int kSignals[] = {SIGINT, SIGTERM, SIGHUP};
int g_pipe[2] = {-1, -1};  // [0] read by the notifier, [1] written by the handler

void onSignal(int sig) {
  const int saved = errno;  // the interrupted code may be about to read errno
  const unsigned char byte = static_cast<unsigned char>(sig);
  [[maybe_unused]] const ssize_t n = ::write(g_pipe[1], &byte, 1);  // full pipe: dropped
  errno = saved;
}

/// Sets the one-shot handler for `sig` unless the signal is ignored (inherited SIG_IGN).
void arm(int sig) {
  struct sigaction now {};
  if (::sigaction(sig, nullptr, &now) == 0 && now.sa_handler == SIG_IGN) return;
  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESETHAND | SA_RESTART;
  ::sigaction(sig, &sa, nullptr);
}

}  // namespace

bool CloseOnSignals::catchSignals() {
  if (g_pipe[0] < 0 && ::pipe2(g_pipe, O_CLOEXEC | O_NONBLOCK) != 0) {
    g_pipe[0] = g_pipe[1] = -1;
    return false;
  }
  for (int sig : kSignals)
    arm(sig);
  return true;
}

void CloseOnSignals::restoreDefaults() {
  for (int sig : kSignals) {
    struct sigaction now {};
    if (::sigaction(sig, nullptr, &now) == 0 && now.sa_handler == onSignal) ::signal(sig, SIG_DFL);
  }
}

CloseOnSignals::CloseOnSignals(std::function<bool(int)> close, QObject* parent)
    : QObject(parent), close_(std::move(close)) {
  if (g_pipe[0] < 0) return;
  notifier_ = new QSocketNotifier(g_pipe[0], QSocketNotifier::Read, this);
  connect(notifier_, &QSocketNotifier::activated, this, &CloseOnSignals::readPipe);
}

CloseOnSignals::~CloseOnSignals() = default;

void CloseOnSignals::readPipe() {
  unsigned char got[16];
  const ssize_t n = ::read(g_pipe[0], got, sizeof got);
  for (ssize_t i = 0; i < n; ++i) {
    const int sig = got[i];
    // One close at a time: a signal while the window asks about unsaved changes is dropped (its
    // kind's second one ends the program: the handler was one-shot).
    if (closing_ || closed_by_ != 0) continue;
    closing_ = true;
    std::cerr << "quadtrack: " << signalName(sig)
              << ": closing the window (the same signal again ends it at once)" << std::endl;
    const bool closed = close_(sig);
    closing_ = false;
    if (closed) {
      closed_by_ = sig;
    } else {
      std::cerr << "quadtrack: the window stays open (its close was cancelled)" << std::endl;
      arm(sig);
    }
  }
}

}  // namespace quadtrack::ui
