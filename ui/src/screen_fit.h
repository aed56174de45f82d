#pragma once
/// \file screen_fit.h
/// Tool windows that fit the screen they open on.

#include <QGuiApplication>
#include <QScreen>
#include <QSize>
#include <QWidget>

namespace quadtrack::ui {

/// What a window manager's frame (title bar, borders) and a panel may take beyond the
/// available area's own bounds, with room to spare.
inline constexpr QSize kFrameAllowance{40, 60};

/// Sizes a tool window (a dialog of the Tools menu) to `wanted` where its screen allows it,
/// else to the screen's available area less kFrameAllowance: at 1280 x 720 (or 1920 x 1080 at
/// 150 %) the 820 x 860 of the Monte Carlo study would put its buttons below the screen. The
/// screen is the parent's (the window's), else the primary one. Its layout must shrink that far:
/// tests/test_ui.cpp checks every tool window on the offscreen screen and against 1280 x 720.
inline void resizeToFitScreen(QWidget* window, QSize wanted) {
  const QWidget* parent = window->parentWidget();
  if (const QScreen* sc = parent ? parent->screen() : QGuiApplication::primaryScreen())
    wanted = wanted.boundedTo(sc->availableGeometry().size() - kFrameAllowance);
  window->resize(wanted);
}

}  // namespace quadtrack::ui
