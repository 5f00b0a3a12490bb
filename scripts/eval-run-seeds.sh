#!/usr/bin/env bash
# `orthofuse run` end to end on the default simulated flight with several random seeds: the
# scenario's `seed` drives the GPS noise, its bias walk, the dropouts and outliers and the
# attitude jitter (not the ground texture), so each seed is another flight of the same plan
# with other GPS errors. One flight says little about an RMS target: this gives the spread.
# For each seed: OUT/seed<S>/flight (`orthofuse simulate --set seed=S` plus SETS), `orthofuse
# run` (--stride STRIDE) and `orthofuse eval`; the GPS log's own error averaged over the
# flight (what no averaging of GPS fixes can remove; fixes over 10 m off, the outliers, are
# left out); one table and the RMS over the seeds of the mosaic's central-crop shift and of
# its absolute RMSE over every patch (and outside the GPS outages, when the flight has them).
#
#   scripts/eval-run-seeds.sh OUT [SEEDS]          (SEEDS default "1 2 3 4 5")
#   STRIDE=3 SETS="gps.bias_walk_m=0" ORTHOFUSE_BIN=path/to/orthofuse scripts/eval-run-seeds.sh /tmp/seeds
#   REUSE=1 scripts/eval-run-seeds.sh /tmp/seeds   # evaluate the flights and results already there
#   RERUN=1 ORTHOFUSE_BIN=other/orthofuse scripts/eval-run-seeds.sh /tmp/seeds   # run again on them
#   OFFSETS="-5 -1.3 0 2.7 5" scripts/eval-run-seeds.sh /tmp/o 1 2 3 4 5 6 7 8 9 10
#     # the k-th seed's GPS clock offset (gps.t_vg_s) is the k-th of OFFSETS, cycled
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${ORTHOFUSE_BIN:-$ROOT/build/app/orthofuse}"
OUT="${1:?usage: eval-run-seeds.sh OUT [SEEDS]}"
SEEDS="${2:-1 2 3 4 5}"
STRIDE="${STRIDE:-3}"
SETS="${SETS:-}"
read -r -a offsets <<< "${OFFSETS:-}"

mkdir -p "$OUT"
table="$OUT/seeds.md"
echo "| seed | t_vg | t_vg error (a perfect map: floor) | GPS mean error (east, north) | keyframes abs RMSE | mosaic abs shift (east, north) | mosaic local RMSE | mosaic abs RMSE | outside GPS outages: keyframes / mosaic abs RMSE | wall |" > "$table"
echo "|---|---|---|---|---|---|---|---|---|---|" >> "$table"
shifts=()
abs_rmses=()
outside_rmses=()
index=0
for seed in $SEEDS; do
  offset_set=()
  if (( ${#offsets[@]} > 0 )); then
    offset_set=(--set "gps.t_vg_s=${offsets[index % ${#offsets[@]}]}")
  fi
  index=$((index + 1))
  dir="$OUT/seed$seed"
  echo "== seed $seed"
  wall="–"
  if [[ "${REUSE:-0}" == 1 && -d "$dir/result" ]]; then
    echo "(reusing $dir)"
  else
    if [[ "${RERUN:-0}" == 1 && -d "$dir/flight/truth" ]]; then
      echo "(running again on the flight in $dir)"
      rm -rf "$dir/result"
    else
      rm -rf "$dir" && mkdir -p "$dir"
      set_args=(--set "seed=$seed")
      for s in $SETS; do set_args+=(--set "$s"); done
      set_args+=("${offset_set[@]}")
      "$BIN" simulate --out "$dir/flight" "${set_args[@]}" > "$dir/simulate.log" 2>&1
    fi
    start=$(date +%s)
    "$BIN" run "$dir/flight" --out "$dir/result" --stride "$STRIDE" --force > "$dir/run.log" 2>&1 || true
    wall=$(( $(date +%s) - start ))
  fi
  "$BIN" eval --truth "$dir/flight" --result "$dir/result" > "$dir/eval.log" 2>&1 || true
  tail -2 "$dir/run.log"
  # The GPS log against the truth at t_v = t_g - t_vg (nearest frame), over the video's span.
  gps_err=$(python3 - "$dir/flight" <<'EOF'
import bisect, csv, math, re, sys
d = sys.argv[1]
t_vg = float(re.search(r"t_vg_flight_clock_s:\s*([-0-9.eE+]+)", open(d + "/truth/scenario.yaml").read()).group(1))
truth = list(csv.DictReader(open(d + "/truth/poses.csv")))
tt = [float(r["time"]) for r in truth]
lat0 = math.radians(float(truth[0]["lat"]))
de, dn = [], []
for r in csv.DictReader(open(d + "/gps.csv")):
    t = float(r["time"]) - t_vg
    if t < tt[0] or t > tt[-1]:
        continue
    i = min(bisect.bisect_left(tt, t), len(tt) - 1)
    if i > 0 and abs(tt[i - 1] - t) < abs(tt[i] - t):
        i -= 1
    T = truth[i]
    n = math.radians(float(r["lat"]) - float(T["lat"])) * 6378137.0
    e = math.radians(float(r["lon"]) - float(T["lon"])) * 6378137.0 * math.cos(lat0)
    if math.hypot(e, n) > 10.0:  # an outlier (gps.outlier_m jumps): not the log's bias
        continue
    dn.append(n)
    de.append(e)
if de:
    e, n = sum(de) / len(de), sum(dn) / len(dn)
    print("%.3f m (%+.3f, %+.3f)" % (math.hypot(e, n), e, n))
else:
    print("-")
EOF
)
  err=$(awk '/time offset/ {print $(NF - 1)}' "$dir/eval.log")
  floor=$(awk '/^  floor/ {print $11}' "$dir/eval.log")
  kf=$(awk '/abs error/ {print $4}' "$dir/eval.log")
  shift_m=$(awk '/abs shift/ {print $3}' "$dir/eval.log")
  shift_en=$(awk '/abs shift/ {gsub(/[(;]/, ""); print $6 ", " $9}' "$dir/eval.log")
  local_m=$(awk '/^  local/ {print $3}' "$dir/eval.log")
  abs_m=$(awk '/^  abs rmse/ {print $3}' "$dir/eval.log")
  out_kf=$(awk '/^  outside +keyframes/ {print $5}' "$dir/eval.log")
  out_mosaic=$(awk '/^  outside +mosaic/ {print $5}' "$dir/eval.log")
  outside="–"
  [[ -n "$out_kf$out_mosaic" ]] && outside="${out_kf:-–} m / ${out_mosaic:-–} m"
  [[ -n "$out_mosaic" ]] && outside_rmses+=("$out_mosaic")
  [[ -n "$shift_m" ]] && shifts+=("$shift_m")
  [[ -n "$abs_m" ]] && abs_rmses+=("$abs_m")
  t_vg=$(awk '/^  t_vg_s:/ {print $2; exit}' "$dir/flight/truth/scenario.yaml")
  echo "| $seed | ${t_vg:-–} s | ${err:-–} s (${floor:-–} s) | $gps_err | ${kf:-–} m | ${shift_m:-–} m (${shift_en}) | ${local_m:-–} m | ${abs_m:-–} m | $outside | ${wall} s |" >> "$table"
done
if (( ${#shifts[@]} > 0 )); then
  rms=$(printf '%s\n' "${shifts[@]}" | awk '{s += $1 * $1; n++} END {printf "%.3f", sqrt(s / n)}')
  echo "" >> "$table"
  echo "Mosaic abs shift (central crop), RMS over the ${#shifts[@]} seeds: $rms m." >> "$table"
fi
if (( ${#abs_rmses[@]} > 0 )); then
  rms=$(printf '%s\n' "${abs_rmses[@]}" | awk '{s += $1 * $1; n++} END {printf "%.3f", sqrt(s / n)}')
  echo "Mosaic abs RMSE (every patch), RMS over the ${#abs_rmses[@]} seeds: $rms m." >> "$table"
fi
if (( ${#outside_rmses[@]} > 0 )); then
  rms=$(printf '%s\n' "${outside_rmses[@]}" | awk '{s += $1 * $1; n++} END {printf "%.3f", sqrt(s / n)}')
  echo "Mosaic abs RMSE outside the GPS outages, RMS over the ${#outside_rmses[@]} seeds: $rms m." >> "$table"
fi
echo
cat "$table"
