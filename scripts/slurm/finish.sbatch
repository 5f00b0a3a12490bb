#!/usr/bin/env bash
# The finish step: mosaic.vrt and mosaic.tif (COG with overviews) of REGION, once every tile
# range is merged (submit with --dependency=afterok:MERGE_JOB). Idempotent.
#
#   sbatch --dependency=afterok:MERGE_JOB scripts/slurm/finish.sbatch REGION
#SBATCH --job-name=orthofuse-finish
#SBATCH --cpus-per-task=1
#SBATCH --output=orthofuse-finish-%j.out
set -euo pipefail
REGION="${1:?usage: finish.sbatch REGION}"
BIN="${ORTHOFUSE_BIN:-orthofuse}"
"$BIN" merge --out "$REGION" --finish
