#pragma once
// Queued calls across threads with the hand-off made visible to ThreadSanitizer.
//
// Qt's event queue synchronises the thread that posts a call with the one that runs it, but
// Qt's libraries are not instrumented, so ThreadSanitizer cannot see that: the captures of a
// queued lambda, built on one thread and read and destroyed on another, would be reported as
// races. Under ThreadSanitizer, postTo() adds a lock that both sides take (below); without it,
// postTo() is exactly QMetaObject::invokeMethod(receiver, f, Qt::QueuedConnection).

#include <QMetaObject>
#include <QObject>
#include <utility>

#if defined(__SANITIZE_THREAD__)
#define QUADTRACK_UNDER_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define QUADTRACK_UNDER_TSAN 1
#endif
#endif

#ifdef QUADTRACK_UNDER_TSAN
#include <mutex>
#endif

namespace quadtrack::ui {

namespace detail {
#ifdef QUADTRACK_UNDER_TSAN
// The poster holds this lock while it builds and posts the call; the receiver takes it before it
// reads anything of the call. Every write of the posting side then happens before every read of
// the receiving side, in a way ThreadSanitizer sees. Recursive: the poster's own temporaries are
// destroyed while it holds the lock.
inline std::recursive_mutex handoff_mutex;
#endif
inline void handoffSync() {
#ifdef QUADTRACK_UNDER_TSAN
  const std::lock_guard<std::recursive_mutex> lock(handoff_mutex);
#endif
}

template <class F>
struct Handoff {
  F f;
  void operator()() {
    handoffSync();
    f();
  }
  ~Handoff() { handoffSync(); }  // runs before the captures are destroyed
};
}  // namespace detail

/// Runs f on the receiver's thread (queued).
template <class F>
void postTo(QObject* receiver, F&& f) {
#ifdef QUADTRACK_UNDER_TSAN
  const std::lock_guard<std::recursive_mutex> lock(detail::handoff_mutex);
#endif
  QMetaObject::invokeMethod(receiver, detail::Handoff<std::decay_t<F>>{std::forward<F>(f)},
                            Qt::QueuedConnection);
}

}  // namespace quadtrack::ui
