#!/usr/bin/env bash
# How long reading a video's own clock and telemetry takes (issue 19): wall time of
# `orthofuse info` (container probe, every frame's PTS from the packets, the telemetry
# track) on videos the script makes with the ffmpeg program, against the same telemetry as
# a .SRT file. Prints a table; the figures go into docs/benchmarks.md by hand.
#
#   ORTHOFUSE_DATA=../shared/data scripts/bench-telemetry.sh
#   BIN=build/app/orthofuse MINUTES=20 scripts/bench-telemetry.sh
set -euo pipefail
cd "$(dirname "$0")/.."

BIN=${BIN:-build/app/orthofuse}
WORK=${WORK:-/tmp/bench-telemetry}
MINUTES=${MINUTES:-10}   # length of the long video
DATA=${ORTHOFUSE_DATA:-../shared/data}
SRT=$DATA/dji-srt/m2zoom.SRT   # 7113 subtitles
mkdir -p "$WORK"

seconds() {  # best of 3 wall times of "$@", s
  local best=
  for _ in 1 2 3; do
    local t0 t1
    t0=$(date +%s.%N)
    "$@" >/dev/null 2>&1 || true
    t1=$(date +%s.%N)
    best=$(python3 -c "b='$best'; d=$t1-$t0; print(f'{min(d, float(b)) if b else d:.3f}')")
  done
  echo "$best"
}

frames=$((MINUTES * 60 * 30))
ffmpeg -nostdin -v error -y -f lavfi -i "testsrc=s=320x240:r=30:d=$((MINUTES * 60))" -c:v mpeg4 -q:v 10 \
  "$WORK/long.mp4"
ffmpeg -nostdin -v error -y -f lavfi -i testsrc=s=320x240:r=30:d=240 -i "$SRT" -map 0:v -map 1:s \
  -c:v mpeg4 -q:v 10 -c:s mov_text "$WORK/m2zoom.MP4"

printf 'time,lat,lon,alt\n1.0,47.0,8.0,500\n2.0,47.0001,8.0,500\n' > "$WORK/tiny.csv"
ffmpeg -nostdin -v error -y -f lavfi -i testsrc=s=320x240:r=30:d=1 -c:v mpeg4 "$WORK/short.mp4"
printf '| input | what | wall time, s (best of 3) |\n|---|---|---|\n'
printf '| %s | a 2-fix CSV: the start-up cost of `orthofuse info` | %s |\n' "tiny.csv" "$(seconds "$BIN" info "$WORK/tiny.csv")"
printf '| %s | 1 s 320x240 MP4, no telemetry | %s |\n' "short.mp4" "$(seconds "$BIN" info "$WORK/short.mp4")"
printf '| %s | .SRT file, 7113 blocks | %s |\n' "m2zoom.SRT" "$(seconds "$BIN" info "$SRT")"
printf '| %s | 240 s 320x240 MP4 + mov_text track of the same 7113 blocks | %s |\n' "m2zoom.MP4" \
  "$(seconds "$BIN" info "$WORK/m2zoom.MP4")"
printf '| %s | %d min 320x240 30 fps MP4 (%d frames), no telemetry | %s |\n' "long.mp4" "$MINUTES" \
  "$frames" "$(seconds "$BIN" info "$WORK/long.mp4")"
ls -l "$WORK"/*.mp4 "$WORK"/*.MP4 | awk '{print "# " $5 " bytes " $9}'
