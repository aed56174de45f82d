#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (-fsanitize=fuzzer,address,undefined) and runs each for
# SECONDS (default 60) on its seed corpus with the registry's dictionary. Fails on any finding:
# the input is kept in the build's findings/<target>/; once fixed, copy it to
# fuzz/regressions/<target>/ so that the suite replays it for ever (tests/test_fuzz_replay.cpp).
#   fuzz/run.sh [--build DIR] [SECONDS] [TARGET...]      e.g. fuzz/run.sh 600 overrides
# The build is the asan-fuzz preset's (CMakePresets.json: clang, Debug at -O1, QUADTRACK_FUZZ=ON),
# the one CI's ASan + UBSan stage builds; configured here when build-asan-fuzz does not exist yet.
# --build DIR (a path from the repository's root): another clang build configured with
# QUADTRACK_FUZZ=ON.
set -euo pipefail
cd "$(dirname "$0")/.."
build=build-asan-fuzz
if [ "${1:-}" = --build ]; then
  build=${2:?"fuzz/run.sh: --build needs a directory"}
  shift 2
  grep -q '^QUADTRACK_FUZZ:BOOL=ON' "$build/CMakeCache.txt" 2>/dev/null || {
    echo "fuzz/run.sh: --build $build: not a build configured with QUADTRACK_FUZZ=ON" >&2
    exit 2
  }
fi
seconds=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(scenario overrides specs command_line shortest_double)

if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake --preset asan-fuzz >/dev/null
fi
cmake --build "$build" -j2 --target quadtrack_fuzz_dict "${targets[@]/#/fuzz_}"

work=$build/work
mkdir -p "$work"
"$build/fuzz/quadtrack_fuzz_dict" >"$work/fields.dict"
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
status=0
for t in "${targets[@]}"; do
  # Seeds as the replay test builds them: the target's folders and the bundled files.
  seeds="$work/seeds-$t"
  rm -rf "$seeds"
  mkdir -p "$seeds" "$work/corpus-$t" "$build/findings/$t"
  cp fuzz/corpus/"$t"/* "$seeds"/ 2>/dev/null || true
  cp fuzz/regressions/"$t"/* "$seeds"/ 2>/dev/null || true
  if [ "$t" = scenario ]; then cp resources/scenarios/*.json "$seeds"/; fi
  if [ "$t" = specs ]; then
    for f in resources/tuning/*.json; do
      { printf '\0\0'; cat "$f"; } >"$seeds/tune-$(basename "$f")"
    done
  fi
  echo "== fuzz_$t for ${seconds} s"
  if ! "$build/fuzz/fuzz_$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
      -max_len=4096 -dict="$work/fields.dict" -print_final_stats=1 \
      -artifact_prefix="$build/findings/$t/" "$work/corpus-$t" "$seeds" \
      2>"$work/fuzz_$t.log"; then
    status=1
    echo "fuzz_$t: FINDING ($build/findings/$t/):"
    grep -E "fuzz finding|ERROR: |SUMMARY: |runtime error|Test unit written" "$work/fuzz_$t.log" |
      head -20
  else
    grep -E "^stat::number_of_executed_units|^stat::peak_rss_mb|^#[0-9]+.*DONE" \
      "$work/fuzz_$t.log" | tr '\n' ' '
    echo
  fi
done
exit $status
