#!/usr/bin/env bash
# Evaluation suite: for each scenario, simulate a flight, map it, and score the result
# against the simulator's ground truth; ends with one table (OUT/suite.md, suite.csv) and
# the cumulative error plots OUT/suite_better_than_<metric>.png ("how many runs were better
# than x", per group: flat/hilly ground x forward/reversed playback) by `orthofuse eval-suite`.
#
#   scripts/eval-suite.sh [OUT_DIR]          (default: build/eval-suite)
#   ORTHOFUSE_BIN=path/to/orthofuse scripts/eval-suite.sh
#
# Each scenario runs:
#   orthofuse simulate --out OUT/<name>/flight --force [--set key=value ...] $SIM_SETS
#   orthofuse run      OUT/<name>/flight --out OUT/<name>/result     (video + GPS: SLAM, sync)
#   orthofuse eval     --truth OUT/<name>/flight --result OUT/<name>/result
# MODE=run (the default when `orthofuse run --help` succeeds) maps from the video and GPS
# alone; otherwise MODE=map maps each flight from its true poses (`orthofuse map`): the
# table then scores the back end alone, and scenarios that change only the GPS log are
# skipped. SIM_SETS (e.g. "flight.duration_s=20 flight.fps=10") is added to every scenario
# to make a quick suite; ONLY (a regex on the names, e.g. ONLY='^(seed1|hills)') picks some.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${ORTHOFUSE_BIN:-$ROOT/build/app/orthofuse}"
OUT="${1:-$ROOT/build/eval-suite}"

# name | simulate overrides (space-separated key=value). The matrix of the TUM monoVO-style
# protocol: seeds, altitudes, GPS noise levels, time offsets from -5 s to +5 s, flat and
# hilly ground, forward and reversed playback.
SCENARIOS=()
for seed in 1 2 3; do
  SCENARIOS+=("seed${seed}|seed=${seed} world.seed=${seed}")
done
for alt in 60 100 150; do
  SCENARIOS+=("alt${alt}|flight.altitude_m=${alt}")
done
for hacc in 1 2 5; do
  SCENARIOS+=("gps${hacc}m|gps.hacc_m=${hacc} gps.vacc_m=$((2 * hacc))")
done
for tvg in -5 -2.5 0 2.5 5; do
  SCENARIOS+=("tvg${tvg}|gps.t_vg_s=${tvg}")
done
SCENARIOS+=("outliers|gps.outlier_rate=0.05")
SCENARIOS+=("outage|gps.dropouts=[20,50]")
SCENARIOS+=("noisy_camera|camera.noise_sigma=6 camera.exposure_time_s=0.01")
for seed in 1 2; do
  SCENARIOS+=("hills_seed${seed}|seed=${seed} world.seed=${seed} world.relief=hills")
done
SCENARIOS+=("hills_steep|world.relief=hills world.relief_amplitude_m=30 world.relief_wavelength_m=150")
SCENARIOS+=("hills_alt150|world.relief=hills flight.altitude_m=150")
SCENARIOS+=("reversed|flight.reverse=true")
SCENARIOS+=("hills_reversed|world.relief=hills flight.reverse=true")
SCENARIOS+=("hills_tvg-5|world.relief=hills gps.t_vg_s=-5")
SCENARIOS+=("reversed_tvg5|flight.reverse=true gps.t_vg_s=5")

if [[ ! -x "$BIN" ]]; then
  echo "eval-suite: no orthofuse binary at $BIN (build first, or set ORTHOFUSE_BIN)"
  exit 0
fi

# The subcommands the binary has, from its help ("cmd --help" on an unknown one still exits 0).
available="$("$BIN" --help 2>/dev/null | awk '/^Subcommands:/ {on = 1; next} on && NF {print $1}')"
if grep -qx run <<<"$available" && "$BIN" run --help >/dev/null 2>&1; then default_mode=run; else default_mode=map; fi
MODE="${MODE:-$default_mode}"
echo "eval-suite: mode $MODE"
missing=()
for cmd in simulate "$MODE" eval; do
  grep -qx "$cmd" <<<"$available" || missing+=("orthofuse $cmd")
done
if (( ${#missing[@]} > 0 )); then
  echo "eval-suite: not runnable yet; missing: ${missing[*]}"
  echo "eval-suite: (needs orthofuse simulate, run and eval; nothing was run)"
  exit 0
fi

summary() {  # one line from eval.json: the headline numbers
  local json="$1"
  if command -v jq >/dev/null 2>&1; then
    jq -r '[ (.mosaic.coverage_fraction // "-"), (.mosaic.abs_shift_m // "-"),
             (.mosaic.local_rmse_m // "-"), (.mosaic.psnr_db // "-"), (.mosaic.ssim_index // "-"),
             (.mosaic.seam_score_ratio // "-"), (.trajectory.abs_position_rmse_m // "-"),
             (.trajectory.ate_rmse_m // "-"), (.sync.t_vg_error_s // "-") ]
           | map(if type == "number" then (. * 1000 | round / 1000 | tostring) else . end)
           | join("\t")' "$json"
  else
    echo "see $json (install jq for a table)"
  fi
}

mkdir -p "$OUT"
rows=()
evals=()
for entry in "${SCENARIOS[@]}"; do
  name="${entry%%|*}"
  sets="${entry#*|}"
  dir="$OUT/$name"
  if [[ -n ${ONLY:-} ]] && ! grep -Eq "$ONLY" <<<"$name"; then continue; fi
  args=()
  if [[ $MODE == map && -n $sets && -z $(tr ' ' '\n' <<<"$sets" | grep -v '^gps\.') ]]; then
    echo "== $name: skipped in map mode (changes only the GPS log, which map does not read)"
    continue
  fi
  for kv in $sets ${SIM_SETS:-}; do args+=(--set "$kv"); done
  echo "== $name ${sets:+($sets)}"
  if ! "$BIN" simulate --out "$dir/flight" --force "${args[@]}" >"$dir.simulate.log" 2>&1; then
    echo "   simulate failed: see $dir.simulate.log"; rows+=("$name	simulate failed"); continue
  fi
  if ! "$BIN" "$MODE" "$dir/flight" --out "$dir/result" --force >"$dir.$MODE.log" 2>&1; then
    echo "   $MODE failed: see $dir.$MODE.log"; rows+=("$name	$MODE failed"); continue
  fi
  if ! "$BIN" eval --truth "$dir/flight" --result "$dir/result" >"$dir.eval.log" 2>&1; then
    echo "   eval failed: see $dir.eval.log"; rows+=("$name	eval failed"); continue
  fi
  rows+=("$name	$(summary "$dir/result/eval.json")")
  evals+=("$dir/result/eval.json")
done

echo
if grep -qx eval-suite <<<"$available" && (( ${#evals[@]} > 0 )); then
  # The table and the cumulative plots from the eval.json of every run of this invocation.
  "$BIN" eval-suite "${evals[@]}" --out "$OUT"
  failed=$(printf '%s\n' "${rows[@]}" | grep -c 'failed$' || true)
  (( failed > 0 )) && printf 'eval-suite: failed runs:\n' && printf '%s\n' "${rows[@]}" | grep 'failed$'
else
  printf 'scenario\tcoverage\tshift_m\tlocal_m\tpsnr_db\tssim\tseam\tabs_m\tate_m\tt_vg_err_s\n'
  printf '%s\n' "${rows[@]}"
fi
