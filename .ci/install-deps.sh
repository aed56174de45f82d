#!/usr/bin/env bash
# Installs, with apt-get, the Debian 12 packages QuadTrack needs that are missing.
# Safe to run again: it does nothing when everything is present.
#   .ci/install-deps.sh [--fuzz]
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build
  libeigen3-dev nlohmann-json3-dev libgtest-dev libcli11-dev libbenchmark-dev
  qt6-base-dev libqt6opengl6-dev qt6-charts-dev qt6-3d-dev qt6-svg-dev
  xvfb xauth libgl1-mesa-dri
)
# With --fuzz: clang and its libFuzzer runtime too (fuzz/run.sh; CI's ASan + UBSan build).
if [ "${1:-}" = "--fuzz" ]; then
  PACKAGES+=(clang libclang-rt-14-dev)
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "install-deps: missing packages (${missing[*]}) and not root; run as root" >&2
    exit 1
  fi
fi
echo "install-deps: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
