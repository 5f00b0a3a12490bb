#!/usr/bin/env bash
# Submits a whole regional map to Slurm: one array task per flight, the merge as a dependent
# array over N tile ranges (--dependency=afterok), then the finish step. Prints the three job
# ids. Every path must be on a filesystem all nodes share; ORTHOFUSE_BIN (default: orthofuse on
# the PATH) is passed on to the jobs.
#
#   scripts/slurm/submit.sh FLIGHTS REGION N [SBATCH_ARGS...]
#   FLIGHTS: one "FLIGHT_DIR SESSION_DIR" per line
#   RUN_ARGS="--stride 2" MERGE_ARGS="--reference flight1" scripts/slurm/submit.sh flights.txt /shared/region 8 -p batch
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
FLIGHTS="$(realpath "${1:?usage: submit.sh FLIGHTS REGION N [SBATCH_ARGS...]}")"
REGION="$(realpath -m "${2:?usage: submit.sh FLIGHTS REGION N}")"
N="${3:?usage: submit.sh FLIGHTS REGION N}"
shift 3
read -r -a run_args <<< "${RUN_ARGS:-}"
read -r -a merge_args <<< "${MERGE_ARGS:-}"
count=$(awk 'NF >= 2' "$FLIGHTS" | wc -l)
(( count > 0 )) || { echo "submit.sh: $FLIGHTS lists no flight" >&2; exit 2; }
mkdir -p "$REGION/logs"
export ORTHOFUSE_BIN="${ORTHOFUSE_BIN:-orthofuse}"
common=(--parsable --export=ALL --chdir="$REGION/logs" "$@")
flights=$(sbatch "${common[@]}" --array=0-$((count - 1)) "$HERE/flight.sbatch" "$FLIGHTS" "${run_args[@]}")
merge=$(sbatch "${common[@]}" --array=0-$((N - 1)) --dependency=afterok:"${flights%%;*}" \
  "$HERE/merge.sbatch" "$FLIGHTS" "$REGION" "${merge_args[@]}")
finish=$(sbatch "${common[@]}" --dependency=afterok:"${merge%%;*}" "$HERE/finish.sbatch" "$REGION")
echo "flights ${flights%%;*} merge ${merge%%;*} finish ${finish%%;*}"
