#!/usr/bin/env bash
# Quick start 2: install what is missing, build everything (Release) and run the whole test
# suite with ctest. QUADTRACK_WERROR=ON turns warnings into errors (CI sets it).
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DQUADTRACK_WERROR="${QUADTRACK_WERROR:-OFF}" >/dev/null
cmake --build build -j2
ctest --test-dir build -j2 --output-on-failure
