#!/usr/bin/env bash
# The same steps as submit.sh without a cluster: the flights one after another, the N tile
# ranges as N parallel processes (as N array tasks would run), then the finish step. Each
# step is the very script a Slurm task runs, with SLURM_ARRAY_TASK_ID/COUNT set by hand.
#
#   scripts/slurm/run-local.sh FLIGHTS REGION N
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
FLIGHTS="$(realpath "${1:?usage: run-local.sh FLIGHTS REGION N}")"
REGION="$(realpath -m "${2:?usage: run-local.sh FLIGHTS REGION N}")"
N="${3:?usage: run-local.sh FLIGHTS REGION N}"
read -r -a run_args <<< "${RUN_ARGS:-}"
read -r -a merge_args <<< "${MERGE_ARGS:-}"
count=$(awk 'NF >= 2' "$FLIGHTS" | wc -l)
mkdir -p "$REGION/logs"
for ((i = 0; i < count; ++i)); do
  SLURM_ARRAY_TASK_ID=$i bash "$HERE/flight.sbatch" "$FLIGHTS" "${run_args[@]}" > "$REGION/logs/flight-$i.out" 2>&1 ||
    { echo "run-local.sh: flight $i failed, see $REGION/logs/flight-$i.out" >&2; exit 1; }
done
pids=()
for ((k = 0; k < N; ++k)); do
  SLURM_ARRAY_TASK_ID=$k SLURM_ARRAY_TASK_COUNT=$N bash "$HERE/merge.sbatch" "$FLIGHTS" "$REGION" "${merge_args[@]}" \
    > "$REGION/logs/merge-$k.out" 2>&1 &
  pids+=($!)
done
for k in "${!pids[@]}"; do
  wait "${pids[$k]}" || { echo "run-local.sh: tile range $k/$N failed, see $REGION/logs/merge-$k.out" >&2; exit 1; }
done
bash "$HERE/finish.sbatch" "$REGION" > "$REGION/logs/finish.out" 2>&1 ||
  { echo "run-local.sh: finish failed, see $REGION/logs/finish.out" >&2; exit 1; }
echo "run-local.sh: $REGION/mosaic.tif"
