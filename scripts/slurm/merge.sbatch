#!/usr/bin/env bash
# One tile range per array task: `orthofuse merge SESSIONS... --out REGION --tiles K/N` with
# K = $SLURM_ARRAY_TASK_ID, N = $SLURM_ARRAY_TASK_COUNT (submit with --array=0-(N-1)). The
# first task to start co-registers and gain-matches the sessions (REGION/region.json, under
# a file lock: the others wait for it and read it). Idempotent: tiles already merged from
# the same inputs are skipped.
#
#   sbatch --array=0-3 --dependency=afterok:FLIGHT_JOB scripts/slurm/merge.sbatch FLIGHTS REGION [MERGE_ARGS...]
#SBATCH --job-name=orthofuse-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=orthofuse-merge-%A_%a.out
set -euo pipefail
FLIGHTS="${1:?usage: merge.sbatch FLIGHTS REGION [MERGE_ARGS...]}"
REGION="${2:?usage: merge.sbatch FLIGHTS REGION [MERGE_ARGS...]}"
shift 2
BIN="${ORTHOFUSE_BIN:-orthofuse}"
mapfile -t sessions < <(awk 'NF >= 2 { print $2 }' "$FLIGHTS")
"$BIN" merge "${sessions[@]}" --out "$REGION" --tiles "${SLURM_ARRAY_TASK_ID:?}/${SLURM_ARRAY_TASK_COUNT:?}" "$@"
