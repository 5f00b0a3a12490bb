#!/usr/bin/env bash
# The regional merge (issue 24) on three simulated flights over the same ground: one world
# (world.half_extent_m fixes the texture), three lawnmower headings, three seeds (each its
# own GPS noise and bias walk). Each flight through `orthofuse run`; then `orthofuse merge`
# without and with co-registration (--agreement: the flights' median disagreement in their
# overlap, region px), `orthofuse eval` of each session and of the region against the truth,
# and the merge's wall time and peak memory with 1, 2 and 4 tile ranges in parallel.
#
#   scripts/bench-merge.sh OUT
#   DURATION=30 BIAS=0.15 ORTHOFUSE_BIN=build/app/orthofuse scripts/bench-merge.sh /tmp/bench-merge
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="$(realpath "${ORTHOFUSE_BIN:-$ROOT/build/app/orthofuse}")"
OUT="$(realpath -m "${1:?usage: bench-merge.sh OUT}")"
DURATION="${DURATION:-30}"
BIAS="${BIAS:-0.15}"
mkdir -p "$OUT"
SIM=(--set flight.duration_s="$DURATION" --set flight.lane_length_m=100 --set flight.lane_spacing_m=50
     --set flight.fps=5 --set world.half_extent_m=260 --set gps.formats=[csv] --set gps.bias_walk_m="$BIAS")
heading=(0 60 120)
sessions=()
for i in 0 1 2; do
  f="$OUT/flight$i"
  if [[ ! -f "$f/truth/scenario.yaml" ]]; then
    "$BIN" simulate --out "$f" --force "${SIM[@]}" --set seed=$((i + 1)) --set flight.track_heading_deg="${heading[$i]}" \
      > "$OUT/simulate$i.log" 2>&1
  fi
  s="$OUT/session$i"
  if [[ ! -f "$s/mosaic.vrt" ]]; then
    "$BIN" run "$f" --out "$s" --force --deterministic > "$OUT/run$i.log" 2>&1
  fi
  sessions+=("$s")
  "$BIN" eval --truth "$f" --result "$s" --out "$s/eval" > "$OUT/eval-session$i.log" 2>&1 || true
  echo "session$i vs its truth: $(grep -E 'abs rmse|photometry' "$OUT/eval-session$i.log" | tr -s ' ' | tr '\n' ';' || true)"
done
echo "== merge without co-registration"
rm -rf "$OUT/region-gps"
"$BIN" merge "${sessions[@]}" --out "$OUT/region-gps" --no-coregister --agreement | tee "$OUT/merge-gps.log"
echo "== merge with co-registration"
rm -rf "$OUT/region"
for s in "${sessions[@]}"; do rm -f "$s/registration.json"; done
/usr/bin/time -v "$BIN" merge "${sessions[@]}" --out "$OUT/region" --agreement > "$OUT/merge.log" 2> "$OUT/merge.time"
cat "$OUT/merge.log"
grep -E "Maximum resident|Elapsed" "$OUT/merge.time"
for i in 0 1 2; do
  "$BIN" eval --truth "$OUT/flight$i" --result "$OUT/region" --out "$OUT/region/eval$i" > "$OUT/eval-region$i.log" 2>&1 || true
  echo "region vs truth of flight$i: $(grep -E 'abs rmse|photometry' "$OUT/eval-region$i.log" | tr -s ' ' | tr '\n' ';' || true)"
  "$BIN" eval --truth "$OUT/flight$i" --result "$OUT/region-gps" --out "$OUT/region-gps/eval$i" > "$OUT/eval-region-gps$i.log" 2>&1 || true
  echo "uncorrected region vs truth of flight$i: $(grep -E 'abs rmse|photometry' "$OUT/eval-region-gps$i.log" | tr -s ' ' | tr '\n' ';' || true)"
done
echo "== merge time with N tile ranges in parallel (the plan is read from region.json)"
for n in 1 2 4; do
  r="$OUT/region-n$n"
  rm -rf "$r"
  mkdir -p "$r"
  cp "$OUT/region/region.json" "$r/"
  start=$(date +%s.%N)
  pids=()
  for ((k = 0; k < n; ++k)); do
    /usr/bin/time -v "$BIN" merge "${sessions[@]}" --out "$r" --tiles "$k/$n" > "$r/merge-$k.log" 2> "$r/merge-$k.time" &
    pids+=($!)
  done
  for p in "${pids[@]}"; do wait "$p"; done
  end=$(date +%s.%N)
  rss=$(grep -h "Maximum resident" "$r"/merge-*.time | awk '{ if ($6 > m) m = $6 } END { print m / 1024 }')
  tiles=$(grep -h "merge: range" "$r"/merge-*.log | awk '{ s += $4 } END { print s }')
  printf "ranges %d: %s tiles, wall %.2f s, peak RSS per process %.0f MiB\n" "$n" "$tiles" "$(echo "$end - $start" | bc)" "$rss"
done
