#!/bin/bash
# The Slurm script's job modes without Slurm: each array task is run as Slurm would run it (its
# SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT), then the merge; the merged runs.csv must be
# the unsharded study's file byte for byte. Usage: check_cluster_script.sh QUADTRACK SCRIPT
set -euo pipefail
quadtrack=$1 script=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cat > "$work/spec.json" <<'SPEC'
{ "runs": 7, "seed": 5, "parameters": [
  { "path": "vehicle.mass", "distribution": "uniform", "low": 0.9, "high": 1.1 },
  { "path": "initial_state.euler[2]", "distribution": "normal", "mean": 0, "std": 0.05 } ] }
SPEC
"$quadtrack" --montecarlo "$work/spec.json" --scenario mpc-setpoint --duration 3 \
  --csv "$work/whole.csv" --summary "$work/whole.json" 2>/dev/null
# The scenario with its duration, as a file the jobs read.
"$quadtrack" --dump-scenario mpc-setpoint > "$work/base.json"
sed -i 's/"duration": 20/"duration": 3/' "$work/base.json"
grep -q '"duration": 3' "$work/base.json"
mkdir "$work/out"
for k in 1 2 3; do
  SLURM_ARRAY_TASK_ID=$k SLURM_ARRAY_TASK_COUNT=3 QUADTRACK=$quadtrack \
    "$script" shard "$work/spec.json" "$work/base.json" "$work/out" 2>/dev/null
done
QUADTRACK=$quadtrack "$script" merge "$work/out" 2>/dev/null
cmp "$work/out/runs.csv" "$work/whole.csv"
test -s "$work/out/summary.json"
# Outside an array job the shard mode refuses to run.
if QUADTRACK=$quadtrack "$script" shard "$work/spec.json" mpc-setpoint "$work/out" 2>/dev/null; then
  echo "shard mode ran without SLURM_ARRAY_TASK_ID" >&2
  exit 1
fi
echo "cluster script: 3 shards merged into the unsharded file"
