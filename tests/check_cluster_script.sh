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
"$quadtrack" --montecarlo "$work/spec.json" --scenario mpc-setpoint --duration 2 \
  --csv "$work/whole.csv" --summary "$work/whole.json" 2>/dev/null
# The scenario with its duration, as a file the jobs read.
"$quadtrack" --dump-scenario mpc-setpoint > "$work/base.json"
sed -i 's/"duration": 20/"duration": 2/' "$work/base.json"
grep -q '"duration": 2' "$work/base.json"
mkdir "$work/out"
for k in 1 2 3; do
  SLURM_ARRAY_TASK_ID=$k SLURM_ARRAY_TASK_COUNT=3 QUADTRACK=$quadtrack \
    "$script" shard montecarlo "$work/spec.json" "$work/base.json" "$work/out" 2>/dev/null
done
QUADTRACK=$quadtrack "$script" merge montecarlo "$work/out" 2>/dev/null
cmp "$work/out/runs.csv" "$work/whole.csv"
test -s "$work/out/summary.json"
# A sweep the same way (its shards carry the grid index; the merge drops it).
cat > "$work/sweep.json" <<'SPEC'
{ "parameters": [ { "path": "mpc.R_xy[0]", "from": 1, "to": 20, "steps": 4, "log": true },
                  { "path": "mpc.hp", "values": [18, 20] } ] }
SPEC
"$quadtrack" --sweep "$work/sweep.json" --scenario "$work/base.json" --csv "$work/sweep.csv" \
  2>/dev/null
mkdir "$work/sweep"
for k in 1 2 3; do
  SLURM_ARRAY_TASK_ID=$k SLURM_ARRAY_TASK_COUNT=3 QUADTRACK=$quadtrack \
    "$script" shard sweep "$work/sweep.json" "$work/base.json" "$work/sweep" 2>/dev/null
done
QUADTRACK=$quadtrack "$script" merge sweep "$work/sweep" 2>/dev/null
cmp "$work/sweep/runs.csv" "$work/sweep.csv"
# Outside an array job the shard mode refuses to run.
if QUADTRACK=$quadtrack "$script" shard montecarlo "$work/spec.json" mpc-setpoint "$work/out" \
  2>/dev/null; then
  echo "shard mode ran without SLURM_ARRAY_TASK_ID" >&2
  exit 1
fi
echo "cluster script: Monte Carlo and sweep shards merged into the unsharded files"
