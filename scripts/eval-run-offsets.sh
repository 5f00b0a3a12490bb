#!/usr/bin/env bash
# `orthofuse run` end to end at several GPS-video offsets on one simulated flight: the same
# frames and the same GPS noise, only the GPS clock shifted (t_g + delta), so the table shows
# what the offset alone does. For each offset: a flight folder OUT/tvg<X>/flight whose frames
# (or video.mp4), camera and truth rasters are links to FLIGHT's, with gps.csv shifted and
# truth/scenario.yaml saying the new offset; `orthofuse run` (--stride STRIDE) and `orthofuse
# eval`; one table with the error against eval's floor (a perfect map with this log) and the
# time the sync's coarse search took against the run's.
#
#   scripts/eval-run-offsets.sh FLIGHT OUT [OFFSETS]   (OFFSETS default "-5 -1.3 0 2.7 5")
#   STRIDE=3 ORTHOFUSE_BIN=path/to/orthofuse scripts/eval-run-offsets.sh demo-out/flight /tmp/offsets
#
# RELATIVE=1: each offset is added to FLIGHT's own t_vg (t_vg_flight_clock_s), so a video on a
# clock from 0 (MP4) against a GPS log on Unix time can be shifted by hours:
#   orthofuse simulate --out F --set camera.format=mp4 --set gps.lead_s=1800 --set gps.trail_s=1800 ...
#   RELATIVE=1 STRIDE=1 scripts/eval-run-offsets.sh F /tmp/clocks "-10800 -7200 -2400 -600 0 ... 10800"
# CONFIG=file.yaml passes --config to run (e.g. sync.prior_t_vg_s, the creation time).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${ORTHOFUSE_BIN:-$ROOT/build/app/orthofuse}"
FLIGHT="$(cd "${1:?usage: eval-run-offsets.sh FLIGHT OUT [OFFSETS]}" && pwd)"
OUT="${2:?usage: eval-run-offsets.sh FLIGHT OUT [OFFSETS]}"
OFFSETS="${3:--5 -1.3 0 2.7 5}"
STRIDE="${STRIDE:-3}"
RELATIVE="${RELATIVE:-0}"
CONFIG_ARGS=()
[[ -n "${CONFIG:-}" ]] && CONFIG_ARGS=(--config "$CONFIG")

base="$(awk '/t_vg_flight_clock_s:/ {print $2}' "$FLIGHT/truth/scenario.yaml")"
if [[ -z "$base" || ! -f "$FLIGHT/gps.csv" ]]; then
  echo "eval-run-offsets: $FLIGHT needs gps.csv and truth/scenario.yaml (t_vg_flight_clock_s) from orthofuse simulate" >&2
  exit 2
fi
mkdir -p "$OUT"
table="$OUT/offsets.md"
echo "| t_vg | estimated | error | floor | error - floor | sigma | keyframes abs RMSE | mosaic abs RMSE | coarse search | wall | exit |" > "$table"
echo "|---|---|---|---|---|---|---|---|---|---|---|" >> "$table"
for off in $OFFSETS; do
  if [[ "$RELATIVE" == 1 ]]; then
    tvg="$(awk -v a="$off" -v b="$base" 'BEGIN {printf "%.6f", a + b}')"
  else
    tvg="$off"
  fi
  dir="$OUT/tvg$off"
  rm -rf "$dir" && mkdir -p "$dir/flight/truth"
  for f in frames frames.csv video.mp4 camera.yaml; do
    [[ -e "$FLIGHT/$f" ]] && ln -s "$FLIGHT/$f" "$dir/flight/$f"
  done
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
  status=0
  nice -n 10 "$BIN" "${CONFIG_ARGS[@]}" run "$dir/flight" --out "$dir/result" --stride "$STRIDE" --force \
    > "$dir/run.log" 2>&1 || status=$?
  wall=$(( $(date +%s) - start ))
  "$BIN" eval --truth "$dir/flight" --result "$dir/result" > "$dir/eval.log" 2>&1 || true
  tail -3 "$dir/run.log"
  est=$(awk '/time offset/ {print $4}' "$dir/eval.log")
  err=$(awk '/time offset/ {print $(NF - 1)}' "$dir/eval.log")
  floor=$(awk '/floor .*perfect map/ {for (i = 1; i <= NF; ++i) if ($i == "error") print $(i + 1)}' "$dir/eval.log")
  gap=$(awk -v e="${err:-nan}" -v f="${floor:-nan}" 'BEGIN {if (e == "nan" || f == "nan") print "–"; else printf "%+.4f", e - f}')
  sigma=$(grep -o '+- [0-9.]* s' "$dir/run.log" | tail -1 | awk '{print $2}')
  kf=$(awk '/abs error/ {print $4}' "$dir/eval.log")
  abs_m=$(awk '/abs rmse/ {print $3; exit}' "$dir/eval.log")
  search=$(grep -o '"search_seconds_total": [0-9.e+-]*' "$dir/result/sync.json" 2>/dev/null | awk '{printf "%.3f", $2}')
  echo "| $tvg s | ${est:-–} s | ${err:-–} s | ${floor:-–} s | ${gap} s | ${sigma:-–} s | ${kf:-–} m | ${abs_m:-–} m | ${search:-–} s | ${wall} s | $status |" >> "$table"
done
echo
cat "$table"
