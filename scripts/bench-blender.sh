#!/usr/bin/env bash
# The blender benchmark of issue 4: orthofuse's incremental tiled multiband blender against
# cv::detail::MultiBandBlender on the same rectified 1920x1080 keyframes, in one run.
# Builds build-bench, simulates a flight (once; REFLY=1 to remake it), rectifies every
# keyframe once, runs each blender in its own process (peak RSS per process), prints a table
# and rewrites the "Blender" section of docs/benchmarks.md.
#
#   scripts/bench-blender.sh                  # 100 keyframes, OpenCV re-blends at k = KS
#   KEYFRAMES=40 KS=1,10,20,40 scripts/bench-blender.sh
#   BASELINE_BENCH=/path/to/old/blender_benchmark BASELINE_LABEL=HEAD scripts/bench-blender.sh
#       # also runs an older build's orthofuse mode in the same run (a "before" row)
#   BENCH=/path/to/blender_benchmark SKIP_BUILD=1 scripts/bench-blender.sh   # a binary built elsewhere
set -euo pipefail
cd "$(dirname "$0")/.."

BUILD=${BUILD:-build-bench}
FLIGHT=${FLIGHT:-/tmp/bench-flight}
WORK=${WORK:-/tmp/bench-blender}
KEYFRAMES=${KEYFRAMES:-100}
KS=${KS:-1,10,25,50,75,100}
ALTITUDE=${ALTITUDE:-140}   # 140 m / fx 1400 = 0.10 m/px: exactly tile-grid level 1
NOSPILL_MB=${NOSPILL_MB:-8192}  # second orthofuse run: budget with no keyframe spilled
DOCS=docs/benchmarks.md
COMMAND="KEYFRAMES=$KEYFRAMES KS=$KS scripts/bench-blender.sh"

if [[ "${SKIP_BUILD:-0}" != 1 ]]; then
  cmake -S . -B "$BUILD" >/dev/null
  cmake --build "$BUILD" -j1 --target orthofuse blender_benchmark
fi
BENCH=${BENCH:-$BUILD/bench/blender_benchmark}
BASELINE_BENCH=${BASELINE_BENCH:-}
BASELINE_LABEL=${BASELINE_LABEL:-baseline}

SIM_ARGS=(--set camera.profile=sim_1920x1080 --set flight.altitude_m="$ALTITUDE"
          --set flight.fps=1 --set flight.duration_s="$KEYFRAMES")
if [[ ! -f "$FLIGHT/truth/ortho.tif" || "${REFLY:-0}" == 1 ]]; then
  rm -rf "$FLIGHT"
  "$BUILD/app/orthofuse" simulate --out "$FLIGHT" "${SIM_ARGS[@]}"
fi

rm -rf "$WORK"
mkdir -p "$WORK"
LOAD_BEFORE=$(cut -d' ' -f1-3 /proc/loadavg)
run() {  # run NAME ARGS...: stdout to $WORK/NAME.txt, /usr/bin/time -v to $WORK/NAME.time
  local name=$1
  shift
  echo "== $name: $*"
  /usr/bin/time -v -o "$WORK/$name.time" "$BENCH" "$@" | tee "$WORK/$name.txt"
}
run prepare prepare "$FLIGHT" "$WORK/patches" "$KEYFRAMES"
run orthofuse orthofuse "$WORK/patches" "$WORK/out"
# The same with a memory budget large enough that no keyframe is spilled to disk.
run orthofuse_nospill orthofuse "$WORK/patches" "$WORK/out" "$NOSPILL_MB"
# Without the re-blend cache (keep_keyframes off, as `orthofuse map`): nothing of a keyframe kept.
run orthofuse_nokeep orthofuse "$WORK/patches" "$WORK/out" 1024 nokeep
if [[ -n "$BASELINE_BENCH" ]]; then  # the older build, same patches, same run
  BENCH_SAVED=$BENCH
  BENCH=$BASELINE_BENCH
  run orthofuse_baseline orthofuse "$WORK/patches" "$WORK/out_baseline"
  BENCH=$BENCH_SAVED
fi
run opencv_batch opencv-batch "$WORK/patches" "$WORK/out"
run opencv_incremental opencv-incremental "$WORK/patches" "$WORK/out" "$KS"

LOAD_AFTER=$(cut -d' ' -f1-3 /proc/loadavg)
get() { grep "^bench: $2=" "$WORK/$1.txt" | tail -1 | cut -d= -f2-; }
rss() { awk -F': ' '/Maximum resident set size/ {printf "%.0f", $2 / 1024}' "$WORK/$1.time"; }
f1() { printf "%.1f" "$1"; }
f3() { printf "%.3f" "$1"; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.1f", a / b}'; }
pct() { awk -v a="$1" 'BEGIN {printf "%.1f %%", 100 * a}'; }

N=$(get prepare keyframes)
OF_MED=$(get orthofuse step_ms_median)
CV_MED=$(get opencv_incremental step_ms_median)
OF_TOT=$(get orthofuse total_s)
CV_TOT=$(get opencv_incremental total_s)
INTERP=$(get opencv_incremental interpolated)
CPU=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')
DATE=$(date -u '+%Y-%m-%d %H:%M UTC')
STEPS=$(grep '^bench: step ' "$WORK/opencv_incremental.txt" | sed 's/^bench: step /    /')

TABLE=$(cat <<EOF
| | orthofuse TiledBlender | OpenCV MultiBandBlender |
|---|---|---|
| time to an up-to-date mosaic after each keyframe, median | $(f1 "$OF_MED") ms | $(f1 "$CV_MED") ms |
| same, p90 | $(f1 "$(get orthofuse step_ms_p90)") ms | $(f1 "$(get opencv_incremental step_ms_p90)") ms |
| same, total over $N keyframes | $(f1 "$OF_TOT") s | $(f1 "$CV_TOT") s$([[ $INTERP == yes ]] && echo " (k = $KS measured, rest interpolated)") |
| speed-up, total / median | $(ratio "$CV_TOT" "$OF_TOT")x / $(ratio "$CV_MED" "$OF_MED")x | 1x |
| orthofuse, keep_keyframes off (no re-blend cache): median / p90 / total | $(f1 "$(get orthofuse_nokeep step_ms_median)") / $(f1 "$(get orthofuse_nokeep step_ms_p90)") ms / $(f1 "$(get orthofuse_nokeep total_s)") s | |
$([[ -n "$BASELINE_BENCH" ]] && echo "| before: the $BASELINE_LABEL blender, same run, default budget: median / p90 / total | $(f1 "$(get orthofuse_baseline step_ms_median)") / $(f1 "$(get orthofuse_baseline step_ms_p90)") ms / $(f1 "$(get orthofuse_baseline total_s)") s | |")
| orthofuse with memory_budget_mb = $NOSPILL_MB (default 1024): median / p90 / total | $(f1 "$(get orthofuse_nospill step_ms_median)") / $(f1 "$(get orthofuse_nospill step_ms_p90)") ms / $(f1 "$(get orthofuse_nospill total_s)") s, $(get orthofuse_nospill keyframes_spilled) keyframes spilled (default budget: $(get orthofuse keyframes_spilled)) | |
| batch: feed all once, blend once | $(f1 "$OF_TOT") s (the incremental run) | $(f1 "$(get opencv_batch batch_s)") s |
| final PSNR | $(f1 "$(get orthofuse psnr_db)") dB | $(f1 "$(get opencv_batch psnr_db)") dB (batch) |
| final SSIM | $(f3 "$(get orthofuse ssim)") | $(f3 "$(get opencv_batch ssim)") |
| seam score (1 = seamless) | $(f3 "$(get orthofuse seam_score)") | $(f3 "$(get opencv_batch seam_score)") |
| coverage of the truth footprint | $(pct "$(get orthofuse coverage)") | $(pct "$(get opencv_batch coverage)") |
| peak RSS after blending (ru_maxrss) | $(f1 "$(get orthofuse peak_rss_mb)") MB ($NOSPILL_MB MB budget: $(f1 "$(get orthofuse_nospill peak_rss_mb)") MB) | batch $(f1 "$(get opencv_batch peak_rss_mb)") MB, incremental $(f1 "$(get opencv_incremental peak_rss_mb)") MB |
| peak RSS of the process incl. write + eval (time -v) | $(rss orthofuse) MB | batch $(rss opencv_batch) MB, incremental $(rss opencv_incremental) MB |
EOF
)
echo
echo "$TABLE"

SECTION=$(cat <<EOF
## Blender

orthofuse's incremental tiled multiband blender (\`TiledBlender\`: \`AddKeyframe\` +
\`CollapseTile\` of every dirty tile, 5 bands, 256-px tiles) against OpenCV's
\`cv::detail::MultiBandBlender\` (\`num_bands\` = 4, i.e. 4 Laplacian levels + the residual =
the same 5-level pyramid; \`CV_32F\` weights), fed the same patches and weights:
$N simulated keyframes of $(get prepare frame_size) (\`sim_1920x1080\`, ${ALTITUDE} m above ground, 1 keyframe/s
at 8 m/s, lawnmower), rectified once with the true poses onto tile-grid level $(get prepare level) ($(get prepare mosaic_gsd_m) m/px = the
native GSD $(get prepare native_gsd_m) m/px; median patch $(printf "%.2f" "$(get prepare patch_mpx_median)") Mpx). OpenCV gets the orthofuse weight as
its 8-bit mask (weight · 255 / max weight: \`MultiBandBlender\` uses mask / 255 as the weight).

Both blenders run on **one thread** (\`cv::setNumThreads(1)\`, OpenCL off); reading patches
from disk is not timed. "Up-to-date mosaic after keyframe k": orthofuse adds keyframe k and
collapses its dirty tiles; OpenCV must \`prepare\` the union canvas of keyframes 1..k (aligned
to the 256-px grid), \`feed\` all k patches and \`blend\` again.
$([[ $INTERP == yes ]] && echo "OpenCV's re-blend was measured at k = $KS; the other steps are linearly interpolated in k, and the total and median are over all $N interpolated steps.")
Quality: each final mosaic written as a GeoTIFF on the map pixel grid and scored by
\`EvaluateMosaic\` against truth/ortho.tif (OpenCV: its batch result).

$TABLE

By eye (\`$WORK/out/*.tif\`), the two mosaics agree inside; OpenCV's lower PSNR comes from a
darkened outer border: its pyramids take in the black outside each footprint, which orthofuse
fills push-pull (BuildContributionPyramid). The orthofuse figures include the keyframe cache
spilling to disk under the default 1024 MB budget; the second orthofuse row shows it without.

OpenCV re-blend steps measured (canvas px, total ms, of which feeding):

\`\`\`
$STEPS
\`\`\`

Earlier figure of the same script: 140.5 ms median, 22.4 s total (2026-12-13 05:54 UTC,
load average 2.7, before the speed pass: SSE2 per-pixel loops, in-place bands, streaming
stores, collapse of the core's dependency cone only, reused collapse buffers).
$([[ -n "$BASELINE_BENCH" ]] && echo "The \"before\" row is the $BASELINE_LABEL blender sources built with the same bench, run here on the same patches.")

Targets of issue 4 (reported, not asserted): median ≤ 40 ms per keyframe on one core;
≥ 10x faster than OpenCV to an up-to-date mosaic over 100 keyframes; final PSNR ≥ OpenCV batch.

Machine: $(nproc) cores, $CPU, shared with other work (load average 1/5/15 min before
the runs $LOAD_BEFORE, after $LOAD_AFTER: timings are noisy). Date: $DATE. Command (from the repository root):
\`$COMMAND\`
EOF
)

python3 - "$DOCS" "$SECTION" <<'PY'
import re, sys
path, section = sys.argv[1], sys.argv[2].rstrip() + "\n"
try:
    text = open(path).read()
except FileNotFoundError:
    text = "# Benchmarks\n\nMeasured figures; each section says the machine, the date and the command.\n"
m = re.search(r"^## Blender\n.*?(?=^## |\Z)", text, flags=re.S | re.M)
if m:
    text = text[:m.start()] + section + ("\n" if m.end() < len(text) else "") + text[m.end():]
else:
    text = text.rstrip() + "\n\n" + section
open(path, "w").write(text)
PY
echo "bench-blender: wrote the Blender section of $DOCS"
