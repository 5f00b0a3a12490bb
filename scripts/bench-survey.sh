#!/usr/bin/env bash
# The survey-memory benchmark of issue 4: a lawnmower survey at 0.1 m GSD (1920x1080 nadir
# keyframes, OVERLAP forward and side) through MosaicSession (rectify, gain, blend, spill,
# GeoTIFF tiles) under the default 1024 MB budget; peak RSS from /usr/bin/time -v. Builds
# survey_benchmark, runs it with its session under WORK (deleted afterwards unless KEEP=1),
# prints the figures and rewrites the "Survey memory" section of docs/benchmarks.md.
#
#   scripts/bench-survey.sh                         # 3 km x 3 km (~3600 keyframes, long)
#   WIDTH_M=1200 HEIGHT_M=3000 scripts/bench-survey.sh   # 17 full 3-km lines
#   BENCH=/path/to/survey_benchmark SKIP_BUILD=1 scripts/bench-survey.sh
#   REPORT_ONLY=1 WORK=/tmp/survey-run scripts/bench-survey.sh   # doc from an earlier run
set -euo pipefail
cd "$(dirname "$0")/.."

BUILD=${BUILD:-build-bench}
WORK=${WORK:-/tmp/bench-survey}
WIDTH_M=${WIDTH_M:-3000}
HEIGHT_M=${HEIGHT_M:-3000}
OVERLAP=${OVERLAP:-0.65}
BUDGET_MB=${BUDGET_MB:-1024}
EXTRA=${EXTRA:-}   # e.g. --reblend
DOCS=docs/benchmarks.md
COMMAND="WIDTH_M=$WIDTH_M HEIGHT_M=$HEIGHT_M OVERLAP=$OVERLAP scripts/bench-survey.sh"

if [[ "${REPORT_ONLY:-0}" != 1 ]]; then
  if [[ "${SKIP_BUILD:-0}" != 1 ]]; then
    cmake -S . -B "$BUILD" >/dev/null
    cmake --build "$BUILD" -j1 --target survey_benchmark
  fi
  BENCH=${BENCH:-$BUILD/bench/survey_benchmark}
  rm -rf "$WORK"
  mkdir -p "$WORK"
  cut -d' ' -f1-3 /proc/loadavg >"$WORK/load_before.txt"
  # shellcheck disable=SC2086
  /usr/bin/time -v -o "$WORK/time.txt" "$BENCH" "$WORK/session" --width-m "$WIDTH_M" \
    --height-m "$HEIGHT_M" --overlap "$OVERLAP" --budget-mb "$BUDGET_MB" $EXTRA \
    >"$WORK/out.txt" 2>"$WORK/err.txt"
  cut -d' ' -f1-3 /proc/loadavg >"$WORK/load_after.txt"
fi

get() { grep "^survey: $1=" "$WORK/out.txt" | tail -1 | cut -d= -f2-; }
TIME_RSS=$(awk -F': ' '/Maximum resident set size/ {printf "%.0f", $2 / 1024}' "$WORK/time.txt")
WALL=$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$WORK/time.txt")
SESSION_GB=$(du -sb "$WORK/session" 2>/dev/null | awk '{printf "%.2f", $1 / 1e9}')
N=$(get keyframes)
LIMIT=$((BUDGET_MB + 300))
PROGRESS=$(grep '^survey: progress ' "$WORK/out.txt" | awk 'NR % 4 == 0' | sed 's/^survey: progress /    /')
CPU=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')
DATE=$(date -u '+%Y-%m-%d %H:%M UTC')

TABLE=$(cat <<EOF
| | value |
|---|---|
| area, overlap | $(get area_m) m, $(get overlap) forward and side ($(get lines) lines x $(get keyframes_per_line) keyframes) |
| keyframes blended | $N |
| tiles (level $(get level), 256 px) | $(get tiles), $(get tile_writes) GeoTIFF writes |
| tiles spilled / restored | $(get tiles_spilled) / $(get tiles_restored) |
| spill written / read | $(get spill_written_mb) MB / $(get spill_read_mb) MB |
| peak resident tile accumulators | $(get peak_tile_resident_mb) MB |
| **peak RSS** (time -v) | **$TIME_RSS MB** (target: budget $BUDGET_MB + 300 = $LIMIT MB) |
| RSS at the end / after malloc_trim | $(get rss_end_mb) MB / $(get rss_after_malloc_trim_mb) MB |
| wall time, median per keyframe | $WALL, $(get keyframe_ms_median) ms (rectify + gain + blend + collapse; writes every 25) |
| session folder at the end (tiles + spill) | $SESSION_GB GB |
EOF
)
echo "$TABLE"

SECTION=$(cat <<EOF
## Survey memory

Peak RSS of the whole back end (\`MosaicSession\`: rectify, gain, blend, spill, GeoTIFF
tiles + mosaic.vrt, \`enable_reblend\` off as in \`orthofuse map\`) on a simulated lawnmower
survey at 0.1 m GSD under the default \`memory_budget_mb\` = $BUDGET_MB (\`bench/survey_benchmark.cc\`).
Keyframes: a nadir pinhole 1920x1080 camera (f = 1400 px) 140 m above flat ground, so each
image is exactly a 0.1 m/px crop of the ground; one 2048x2048 procedural texture
(\`render/procedural_ground.h\`, 205 m) is repeated periodically over the area and each image is
cut from it with wrap-around (no world raster of the whole area, which would be 2.7 GB for
3 km). Lines run north-south with the image's long side across the track.

$TABLE

RSS over the run (every 200 keyframes; the tile accumulators are held at the budget minus
the blender's working buffers):

\`\`\`
$PROGRESS
\`\`\`

Machine: $(nproc) cores, $CPU, 24 GiB, shared with other work (load average before
$(cat "$WORK/load_before.txt"), after $(cat "$WORK/load_after.txt" 2>/dev/null || echo "?"): times are slow and noisy;
memory is not). Date: $DATE. Command (from the repository root): \`$COMMAND\`
EOF
)

python3 - "$DOCS" "$SECTION" <<'PY'
import re, sys
path, section = sys.argv[1], sys.argv[2].rstrip() + "\n"
text = open(path).read()
m = re.search(r"^## Survey memory\n.*?(?=^## |\Z)", text, flags=re.S | re.M)
if m:
    text = text[:m.start()] + section + ("\n" if m.end() < len(text) else "") + text[m.end():]
else:
    b = re.search(r"^## Blender\n.*?(?=^## |\Z)", text, flags=re.S | re.M)
    at = b.end() if b else len(text)
    text = text[:at].rstrip() + "\n\n" + section + ("\n" + text[at:] if at < len(text) else "")
open(path, "w").write(text)
PY
echo "bench-survey: wrote the Survey memory section of $DOCS"
if [[ "${KEEP:-0}" != 1 && "${REPORT_ONLY:-0}" != 1 ]]; then rm -rf "$WORK"; fi
