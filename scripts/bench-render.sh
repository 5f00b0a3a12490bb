#!/usr/bin/env bash
# The renderer's figures of issue 21 (docs/benchmarks.md, "Renderer"), on llvmpipe:
#   1. an off-screen 4096 x 4096 PNG of a session (orthofuse render), wall time and peak RSS;
#   2. the window (orthofuse view under xvfb-run): mean fps and p95 frame time over FRAMES
#      frames once every tile is drawn, fitted to the session and with finer tiles forced
#      (--lod-bias) so that >= 1000 tile quads are drawn per frame;
#   3. a 60 s time-lapse (orthofuse render --timelapse --duration 60), wall time.
# Prints the lines to paste; needs a session (default: phantom3-village mapped from its
# reference poses, made once with `orthofuse map`).
#
#   SESSION=/tmp/village scripts/bench-render.sh
#   BIN=build/app/orthofuse SESSION=/tmp/sim-session FRAMES=600 scripts/bench-render.sh
set -euo pipefail
cd "$(dirname "$0")/.."

BIN=${BIN:-build/app/orthofuse}
DATA=${ORTHOFUSE_DATA:-../shared/data}
SESSION=${SESSION:-/tmp/bench-render-village}
WORK=${WORK:-/tmp/bench-render}
FRAMES=${FRAMES:-300}
LOD_BIAS=${LOD_BIAS:--2}
mkdir -p "$WORK"

if [[ ! -f "$SESSION/mosaic.vrt" ]]; then
  echo "== mapping $DATA/phantom3-village into $SESSION (once)"
  "$BIN" map "$DATA/phantom3-village" --out "$SESSION" >/dev/null
fi
echo "== session: $SESSION, $(find "$SESSION/tiles" -name '*.tif' | wc -l) tiles"

timed() {  # timed LABEL CMD...: runs CMD, prints LABEL, wall seconds, peak RSS MB
  local label="$1"; shift
  /usr/bin/time -f "%e %M" -o "$WORK/time.txt" "$@" >"$WORK/out.txt" 2>&1 || { cat "$WORK/out.txt"; return 1; }
  read -r s kb <"$WORK/time.txt"
  printf '%-44s %6.2f s  %5d MB  %s\n' "$label" "$s" $((kb / 1024)) "$(tail -1 "$WORK/out.txt")"
}

unset DISPLAY
timed "render 4096x4096, overlays none" "$BIN" render "$SESSION" --out "$WORK/map4096.png" --size 4096x4096 --overlays none
timed "render 4096x4096, all overlays" "$BIN" render "$SESSION" --out "$WORK/map4096-overlays.png" --size 4096x4096
timed "render at the mosaic's GSD (<= 4096)" "$BIN" render "$SESSION" --out "$WORK/native.png"

if command -v xvfb-run >/dev/null; then
  for bias in 0 "$LOD_BIAS"; do
    timed "view 1280x800, fit, lod-bias $bias, $FRAMES frames" xvfb-run -a -s "-screen 0 1920x1200x24" \
      "$BIN" view "$SESSION" --size 1280x800 --frames "$FRAMES" --lod-bias "$bias" --screenshot "$WORK/view$bias.png"
  done
else
  echo "view: skipped (xvfb-run absent: apt-get install xvfb xauth)"
fi

timed "time-lapse 1280x720, 60 s at 30 fps" "$BIN" render "$SESSION" --timelapse "$WORK/timelapse.mp4" --duration 60
echo "images: $WORK/*.png, $WORK/timelapse.mp4"
