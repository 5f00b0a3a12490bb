#!/usr/bin/env bash
# One flight per array task: `orthofuse run FLIGHT --out SESSION` for line
# $SLURM_ARRAY_TASK_ID (0-based) of the FLIGHTS list ("FLIGHT_DIR SESSION_DIR" per line, on a
# shared filesystem). Idempotent: a session with SESSION/.orthofuse-done is skipped; an
# unfinished one (a killed or failed try) is run again from scratch (--force).
#
#   sbatch --array=0-2 scripts/slurm/flight.sbatch FLIGHTS [RUN_ARGS...]
#SBATCH --job-name=orthofuse-flight
#SBATCH --cpus-per-task=2
#SBATCH --output=orthofuse-flight-%A_%a.out
set -euo pipefail
FLIGHTS="${1:?usage: flight.sbatch FLIGHTS [RUN_ARGS...]}"
shift
BIN="${ORTHOFUSE_BIN:-orthofuse}"
index="${SLURM_ARRAY_TASK_ID:?not an array task}"
line=$(sed -n "$((index + 1))p" "$FLIGHTS")
read -r flight session <<< "$line"
[[ -n "${flight:-}" && -n "${session:-}" ]] || { echo "flight.sbatch: $FLIGHTS:$((index + 1)): expected 'FLIGHT_DIR SESSION_DIR'" >&2; exit 2; }
if [[ -f "$session/.orthofuse-done" ]]; then
  echo "flight.sbatch: $session is finished, skipped"
  exit 0
fi
"$BIN" run "$flight" --out "$session" --force "$@"
touch "$session/.orthofuse-done"
