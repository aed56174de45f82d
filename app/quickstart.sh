#!/usr/bin/env bash
# Quick start 1: install what is missing, build QuadTrack (Release) and run the main job:
# the thesis's circle (§5.3.2.1) headless, printing its summary and writing its CSV.
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j2 --target quadtrack
mkdir -p out
./build/app/quadtrack --headless --scenario mpc-circle --csv out/mpc-circle.csv --summary -
echo "CSV written to out/mpc-circle.csv"
