#!/bin/bash
# A QuadTrack study (a Monte Carlo study or a sweep) on a Slurm cluster: one array task per
# shard, then a merge job that runs when every shard has succeeded (docs/model.md §16). The runs
# do not depend on the split: the merged runs.csv is byte for byte the file of the study run on
# one machine.
#
#   resources/cluster/slurm-study.sh submit montecarlo|sweep SPEC.json SCENARIO OUTDIR [SHARDS]
#
# submits both jobs and prints their ids; OUTDIR (on a file system every node sees) receives
# shard-K.csv (and shard-K.json for Monte Carlo) per task, then runs.csv (and summary.json).
# QUADTRACK names the binary (default: quadtrack on PATH); SBATCH_OPTS adds sbatch options
# (partition, time, account). The two other modes are what the jobs run:
#   slurm-study.sh shard montecarlo|sweep SPEC.json SCENARIO OUTDIR   (inside the array)
#   slurm-study.sh merge montecarlo|sweep OUTDIR
set -euo pipefail
QUADTRACK=${QUADTRACK:-quadtrack}
self=$(readlink -f "$0")

usage() {
  sed -n '2,17p' "$self" >&2
  exit 2
}

mode=${1:-}
kind=${2:-}
case "$kind" in
  montecarlo | sweep) ;;
  *) usage ;;
esac
shift 2

case "$mode" in
  submit)
    [ $# -ge 3 ] || usage
    spec=$(readlink -f "$1") scenario=$2 out=$3 shards=${4:-8}
    [ -f "$spec" ] || { echo "slurm-study: no spec file $1" >&2; exit 2; }
    [[ "$shards" =~ ^[1-9][0-9]*$ ]] || { echo "slurm-study: SHARDS must be >= 1, got $shards" >&2; exit 2; }
    # A scenario file is passed by its absolute path (the jobs start in another folder).
    [ -f "$scenario" ] && scenario=$(readlink -f "$scenario")
    mkdir -p "$out"
    out=$(readlink -f "$out")
    # shellcheck disable=SC2086
    array=$(sbatch --parsable ${SBATCH_OPTS:-} --job-name="quadtrack-$kind" --array="1-$shards" \
      --output="$out/shard-%a.log" --export=ALL,QUADTRACK="$QUADTRACK" \
      "$self" shard "$kind" "$spec" "$scenario" "$out")
    array=${array%%;*}
    # shellcheck disable=SC2086
    merge=$(sbatch --parsable ${SBATCH_OPTS:-} --job-name="quadtrack-$kind-merge" \
      --dependency="afterok:$array" --output="$out/merge.log" \
      --export=ALL,QUADTRACK="$QUADTRACK" "$self" merge "$kind" "$out")
    echo "shards: job $array (array 1-$shards); merge: job ${merge%%;*}; results in $out"
    ;;
  shard)
    [ $# -eq 3 ] || usage
    : "${SLURM_ARRAY_TASK_ID:?run by sbatch --array}" "${SLURM_ARRAY_TASK_COUNT:?run by sbatch --array}"
    k=$SLURM_ARRAY_TASK_ID n=$SLURM_ARRAY_TASK_COUNT
    if [ "$kind" = montecarlo ]; then
      exec "$QUADTRACK" --montecarlo "$1" --scenario "$2" --csv "$3/shard-$k.csv" \
        --summary "$3/shard-$k.json" --shard "$k/$n"
    fi
    exec "$QUADTRACK" --sweep "$1" --scenario "$2" --csv "$3/shard-$k.csv" --shard "$k/$n"
    ;;
  merge)
    [ $# -eq 1 ] || usage
    shopt -s nullglob
    parts=("$1"/shard-*.csv)
    [ ${#parts[@]} -gt 0 ] || { echo "slurm-study: no shard-*.csv in $1" >&2; exit 2; }
    if [ "$kind" = montecarlo ]; then
      exec "$QUADTRACK" --merge "$1/runs.csv" "${parts[@]}" --summary "$1/summary.json"
    fi
    exec "$QUADTRACK" --merge "$1/runs.csv" "${parts[@]}"
    ;;
  *)
    usage
    ;;
esac
