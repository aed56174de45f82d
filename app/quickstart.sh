#!/usr/bin/env bash
# Quick start 1: install what is missing, build QuadTrack (Release) and launch the desktop app
# with the thesis's circle (§5.3.2.1) loaded and running. Without a display (no DISPLAY or
# WAYLAND_DISPLAY) it runs the same scenario headless instead: summary on stdout, CSV in out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j2 --target quadtrack
if [ -n "${DISPLAY:-}${WAYLAND_DISPLAY:-}" ]; then
  exec ./build/app/quadtrack --scenario mpc-circle --run
fi
echo "quickstart: no display found, so the circle runs headless (the window needs X11 or Wayland;"
echo "quickstart: e.g. xvfb-run -a ./build/app/quadtrack --scenario mpc-circle --run)."
mkdir -p out
./build/app/quadtrack --headless --scenario mpc-circle --csv out/mpc-circle.csv --summary -
echo "CSV written to out/mpc-circle.csv"
