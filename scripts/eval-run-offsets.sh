#!/usr/bin/env bash
# `orthofuse run` end to end at several GPS-video offsets on one simulated flight: the same
# frames and the same GPS noise, only the GPS clock shifted (t_g + delta), so the table shows
# what the offset alone does. For each offset: a flight folder OUT/tvg<X>/flight whose frames,
# camera and truth rasters are links to FLIGHT's, with gps.csv shifted and truth/scenario.yaml
# saying the new offset; `orthofuse run` (--stride STRIDE) and `orthofuse eval`; one table.
#
#   scripts/eval-run-offsets.sh FLIGHT OUT [OFFSETS]   (OFFSETS default "-5 -1.3 0 2.7 5")
#   STRIDE=3 ORTHOFUSE_BIN=path/to/orthofuse scripts/eval-run-offsets.sh demo-out/flight /tmp/offsets
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${ORTHOFUSE_BIN:-$ROOT/build/app/orthofuse}"
FLIGHT="$(cd "${1:?usage: eval-run-offsets.sh FLIGHT OUT [OFFSETS]}" && pwd)"
OUT="${2:?usage: eval-run-offsets.sh FLIGHT OUT [OFFSETS]}"
OFFSETS="${3:--5 -1.3 0 2.7 5}"
STRIDE="${STRIDE:-3}"

base="$(awk '/t_vg_flight_clock_s:/ {print $2}' "$FLIGHT/truth/scenario.yaml")"
if [[ -z "$base" || ! -f "$FLIGHT/gps.csv" ]]; then
  echo "eval-run-offsets: $FLIGHT needs gps.csv and truth/scenario.yaml (t_vg_flight_clock_s) from orthofuse simulate" >&2
  exit 2
fi
mkdir -p "$OUT"
table="$OUT/offsets.md"
echo "| t_vg | estimated | error | sigma | keyframes abs RMSE | mosaic abs shift | mosaic local RMSE | wall |" > "$table"
echo "|---|---|---|---|---|---|---|---|" >> "$table"
for tvg in $OFFSETS; do
  dir="$OUT/tvg$tvg"
  rm -rf "$dir" && mkdir -p "$dir/flight/truth"
  for f in frames frames.csv camera.yaml; do ln -s "$FLIGHT/$f" "$dir/flight/$f"; done
  for f in ortho.tif poses.csv dem.tif; do
    [[ -e "$FLIGHT/truth/$f" ]] && ln -s "$FLIGHT/truth/$f" "$dir/flight/truth/$f"
  done
  delta="$(awk -v a="$tvg" -v b="$base" 'BEGIN {printf "%.9f", a - b}')"
  awk -F, -v OFS=, -v d="$delta" 'NR == 1 {print; next} {$1 = sprintf("%.9f", $1 + d); print}' \
    "$FLIGHT/gps.csv" > "$dir/flight/gps.csv"
  awk -v t="$tvg" '/t_vg_flight_clock_s:/ {sub(/t_vg_flight_clock_s:.*/, "t_vg_flight_clock_s: " t)}
                   /^  t_vg_s:/ {sub(/t_vg_s:.*/, "t_vg_s: " t)} {print}' \
    "$FLIGHT/truth/scenario.yaml" > "$dir/flight/truth/scenario.yaml"
  echo "== t_vg $tvg s (gps.csv shifted by $delta s)"
  start=$(date +%s)
  "$BIN" run "$dir/flight" --out "$dir/result" --stride "$STRIDE" --force > "$dir/run.log" 2>&1 || true
  wall=$(( $(date +%s) - start ))
  "$BIN" eval --truth "$dir/flight" --result "$dir/result" > "$dir/eval.log" 2>&1 || true
  tail -3 "$dir/run.log"
  est=$(awk '/time offset/ {print $4}' "$dir/eval.log")
  err=$(awk '/time offset/ {print $(NF - 1)}' "$dir/eval.log")
  sigma=$(grep -o '+- [0-9.]* s' "$dir/run.log" | tail -1 | awk '{print $2}')
  kf=$(awk '/abs error/ {print $4}' "$dir/eval.log")
  shift_m=$(awk '/abs shift/ {print $3}' "$dir/eval.log")
  local_m=$(awk '/^  local/ {print $3}' "$dir/eval.log")
  echo "| $tvg s | ${est:-–} s | ${err:-–} s | ${sigma:-–} s | ${kf:-–} m | ${shift_m:-–} m | ${local_m:-–} m | ${wall} s |" >> "$table"
done
echo
cat "$table"
