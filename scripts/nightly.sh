#!/usr/bin/env bash
# The unattended nightly job: no display, no user. Every flight folder, video or photo folder
# directly under FLIGHTS_DIR is run end to end (`orthofuse run`), its COG exported, its
# overview PNG and time-lapse rendered off screen (OSMesa), and OUT_DIR/index.md (+ index.html)
# lists the results with each run's figures. A failing flight is reported (its log kept) and
# the others go on. Idempotent: a flight whose input has not changed since its last attempt
# (success or failure) is skipped, and when nothing was run the index is left as it is.
#
#   scripts/nightly.sh FLIGHTS_DIR OUT_DIR
#
# Environment: ORTHOFUSE_BIN (default build/app/orthofuse), NIGHTLY_RUN_ARGS (extra `run`
# arguments, e.g. "--stride 3"), NIGHTLY_RENDER_SIZE (overview WxH; default: the mosaic at
# its own GSD, longest side <= 4096), NIGHTLY_TIMELAPSE_ARGS (e.g. "--duration 60").
# Exit status: 0 when every flight is done, 1 when at least one failed, 2 on bad usage.
set -uo pipefail

if [[ $# -ne 2 || ! -d "$1" ]]; then
  echo "usage: $0 FLIGHTS_DIR OUT_DIR  (FLIGHTS_DIR must be a folder)" >&2
  exit 2
fi
FLIGHTS="$(cd "$1" && pwd)"
mkdir -p "$2" || exit 2
OUT="$(cd "$2" && pwd)"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${ORTHOFUSE_BIN:-$ROOT/build/app/orthofuse}"
[[ -x "$BIN" ]] || { echo "nightly: no orthofuse binary at $BIN (set ORTHOFUSE_BIN)" >&2; exit 2; }
unset DISPLAY WAYLAND_DISPLAY  # the job must not depend on a display, even when one is there

# A fingerprint of an input (names, sizes, mtimes of every file under it) and of the job's
# own settings: a change of either re-runs the flight.
fingerprint() {
  { find "$1" -type f -printf '%P %s %T@\n' | LC_ALL=C sort
    echo "run:${NIGHTLY_RUN_ARGS:-} size:${NIGHTLY_RENDER_SIZE:-} tl:${NIGHTLY_TIMELAPSE_ARGS:-}"
  } | sha256sum | cut -d' ' -f1
}

json_number() {  # json_number FILE KEY: the first "KEY": number in FILE ("" when absent)
  [[ -f "$1" ]] && grep -o "\"$2\": *[-0-9.eE+]*" "$1" | head -1 | sed 's/.*: *//'
}

# run_flight NAME INPUT DIR: every step, logged into DIR/log.txt; writes DIR/result.txt
run_flight() {
  local name="$1" input="$2" dir="$3" start end
  rm -rf "$dir.tmp" && mkdir -p "$dir.tmp"
  start=$(date +%s.%N)
  local step="run"
  {
    echo "== $(date -u +%FT%TZ) $name: $input"
    # shellcheck disable=SC2086
    "$BIN" run "$input" --out "$dir.tmp/session" --force ${NIGHTLY_RUN_ARGS:-} &&
      step="export" && "$BIN" export "$dir.tmp/session" &&
      step="render" && "$BIN" render "$dir.tmp/session" --out "$dir.tmp/overview.png" \
        ${NIGHTLY_RENDER_SIZE:+--size "$NIGHTLY_RENDER_SIZE"} &&
      step="timelapse" && "$BIN" render "$dir.tmp/session" --timelapse "$dir.tmp/timelapse.mp4" \
        ${NIGHTLY_TIMELAPSE_ARGS:-} &&
      step="done"
  } >"$dir.tmp/log.txt" 2>&1
  end=$(date +%s.%N)
  local seconds
  seconds=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.0f", b - a }')
  rm -rf "$dir" && mv "$dir.tmp" "$dir"
  if [[ "$step" == "done" ]]; then
    local s="$dir/session" tiles t_vg sigma kf
    tiles=$(find "$s/tiles" -name '*.tif' 2>/dev/null | wc -l)
    kf=$(($(wc -l <"$s/keyframes.csv" 2>/dev/null || echo 1) - 1))
    t_vg=$(json_number "$s/sync.json" t_vg_s)
    sigma=$(json_number "$s/sync.json" t_vg_sigma_s)
    printf 'ok|%s s|%s keyframes|%s tiles|t_vg %s +/- %s s|%s MB COG\n' "$seconds" "$kf" "$tiles" \
      "${t_vg:-?}" "${sigma:-?}" "$(du -m "$s/mosaic.tif" 2>/dev/null | cut -f1)" >"$dir/result.txt"
  else
    local why
    why=$(grep -v '^==' "$dir/log.txt" | grep -v '^\s*$' | tail -1 | tr '|' '/' | cut -c1-200)
    printf 'failed|%s s|in %s: %s\n' "$seconds" "$step" "${why:-no message}" >"$dir/result.txt"
  fi
}

ran=0
failed=0
shopt -s nullglob
for input in "$FLIGHTS"/*; do
  name="$(basename "$input")"
  [[ "$name" == .* ]] && continue
  [[ -d "$input" || "$input" =~ \.(mp4|MP4|mov|MOV|avi|mkv)$ ]] || continue
  dir="$OUT/$name"
  fp="$(fingerprint "$input")"
  if [[ -f "$dir/result.txt" && "$(cat "$dir/input.sha256" 2>/dev/null)" == "$fp" ]]; then
    echo "nightly: $name unchanged since $(date -r "$dir/result.txt" -u +%FT%TZ): skipped"
  else
    echo "nightly: $name ..."
    run_flight "$name" "$input" "$dir"
    echo "$fp" >"$dir/input.sha256"
    echo "nightly: $name: $(cat "$dir/result.txt")"
    ran=$((ran + 1))
  fi
  [[ "$(cut -d'|' -f1 "$dir/result.txt")" == "ok" ]] || failed=$((failed + 1))
done

if [[ $ran -gt 0 || ! -f "$OUT/index.md" ]]; then
  {
    echo "# Nightly results"
    echo
    echo "Updated $(date -u +%FT%TZ) from \`$FLIGHTS\`."
    echo
    echo "| flight | result | time | figures | overview | time-lapse | log |"
    echo "|---|---|---|---|---|---|---|"
    for r in "$OUT"/*/result.txt; do
      d="$(dirname "$r")"; n="$(basename "$d")"
      IFS='|' read -r status seconds rest <"$r"
      if [[ "$status" == "ok" ]]; then
        echo "| $n | ok | $seconds | ${rest//|/, } | [![]($n/overview.png)]($n/overview.png) | [mp4]($n/timelapse.mp4) | [log]($n/log.txt) |"
      else
        echo "| $n | **FAILED** | $seconds | $rest | | | [log]($n/log.txt) |"
      fi
    done
  } >"$OUT/index.md.tmp" && mv "$OUT/index.md.tmp" "$OUT/index.md"
  {
    echo "<!doctype html><meta charset=utf-8><title>Nightly results</title>"
    echo "<style>body{font-family:sans-serif}td{padding:4px 8px;vertical-align:top}img{max-width:320px}.f{color:#b00;font-weight:bold}</style>"
    echo "<h1>Nightly results</h1><p>Updated $(date -u +%FT%TZ) from <code>$FLIGHTS</code>.</p><table>"
    echo "<tr><th>flight<th>result<th>time<th>figures<th>overview<th>time-lapse<th>log"
    for r in "$OUT"/*/result.txt; do
      d="$(dirname "$r")"; n="$(basename "$d")"
      IFS='|' read -r status seconds rest <"$r"
      rest="$(sed 's/&/\&amp;/g; s/</\&lt;/g; s/>/\&gt;/g' <<<"$rest")"
      if [[ "$status" == "ok" ]]; then
        echo "<tr><td>$n<td>ok<td>$seconds<td>${rest//|/<br>}<td><a href=\"$n/overview.png\"><img src=\"$n/overview.png\"></a><td><video src=\"$n/timelapse.mp4\" controls width=320></video><td><a href=\"$n/log.txt\">log</a>"
      else
        echo "<tr><td>$n<td class=f>FAILED<td>$seconds<td>$rest<td><td><td><a href=\"$n/log.txt\">log</a>"
      fi
    done
    echo "</table>"
  } >"$OUT/index.html.tmp" && mv "$OUT/index.html.tmp" "$OUT/index.html"
fi
echo "nightly: $ran run, $failed failed; index: $OUT/index.md"
[[ $failed -eq 0 ]]
