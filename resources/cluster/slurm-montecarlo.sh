#!/bin/bash
# A Monte Carlo study of QuadTrack on a Slurm cluster: one array task per shard, then a merge job
# that runs when every shard has succeeded (docs/model.md §16). The runs do not depend on the
# split: the merged runs.csv is byte for byte the file of `quadtrack --montecarlo` on one machine.
#
#   resources/cluster/slurm-montecarlo.sh submit SPEC.json SCENARIO OUTDIR [SHARDS]
#
# submits both jobs and prints their ids; OUTDIR (on a file system every node sees) receives
# shard-K.csv / shard-K.json per task, then runs.csv and summary.json. QUADTRACK names the binary
# (default: quadtrack on PATH); SBATCH_OPTS adds sbatch options (partition, time, account).
# The two other modes are what the jobs run:
#   slurm-montecarlo.sh shard SPEC.json SCENARIO OUTDIR   (inside the array: its task id and count)
#   slurm-montecarlo.sh merge OUTDIR
set -euo pipefail
QUADTRACK=${QUADTRACK:-quadtrack}
self=$(readlink -f "$0")

usage() {
  sed -n '2,16p' "$self" >&2
  exit 2
}

case "${1:-}" in
  submit)
    [ $# -ge 4 ] || usage
    spec=$(readlink -f "$2") scenario=$3 out=$4 shards=${5:-8}
    [ -f "$spec" ] || { echo "slurm-montecarlo: no spec file $2" >&2; exit 2; }
    [[ "$shards" =~ ^[1-9][0-9]*$ ]] || { echo "slurm-montecarlo: SHARDS must be >= 1, got $shards" >&2; exit 2; }
    # A scenario file is passed by its absolute path (the jobs start in another folder).
    [ -f "$scenario" ] && scenario=$(readlink -f "$scenario")
    mkdir -p "$out"
    out=$(readlink -f "$out")
    # shellcheck disable=SC2086
    array=$(sbatch --parsable ${SBATCH_OPTS:-} --job-name=quadtrack-mc --array="1-$shards" \
      --output="$out/shard-%a.log" --export=ALL,QUADTRACK="$QUADTRACK" \
      "$self" shard "$spec" "$scenario" "$out")
    array=${array%%;*}
    # shellcheck disable=SC2086
    merge=$(sbatch --parsable ${SBATCH_OPTS:-} --job-name=quadtrack-mc-merge \
      --dependency="afterok:$array" --output="$out/merge.log" \
      --export=ALL,QUADTRACK="$QUADTRACK" "$self" merge "$out")
    echo "shards: job $array (array 1-$shards); merge: job ${merge%%;*}; results in $out"
    ;;
  shard)
    [ $# -eq 4 ] || usage
    : "${SLURM_ARRAY_TASK_ID:?run by sbatch --array}" "${SLURM_ARRAY_TASK_COUNT:?run by sbatch --array}"
    k=$SLURM_ARRAY_TASK_ID n=$SLURM_ARRAY_TASK_COUNT
    exec "$QUADTRACK" --montecarlo "$2" --scenario "$3" --csv "$4/shard-$k.csv" \
      --summary "$4/shard-$k.json" --shard "$k/$n"
    ;;
  merge)
    [ $# -eq 2 ] || usage
    shopt -s nullglob
    parts=("$2"/shard-*.csv)
    [ ${#parts[@]} -gt 0 ] || { echo "slurm-montecarlo: no shard-*.csv in $2" >&2; exit 2; }
    exec "$QUADTRACK" --merge "$2/runs.csv" "${parts[@]}" --summary "$2/summary.json"
    ;;
  *)
    usage
    ;;
esac
