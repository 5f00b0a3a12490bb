#!/usr/bin/env bash
# Loopback latency of the live inputs (issue 20): ffmpeg -> H.264 MPEG-TS -> UDP ->
# LiveVideoSource, and UdpTelemetrySender -> TelemetrySource, at 960x540 and 1920x1080,
# 30 fps. Builds live_inputs_benchmark and prints a Markdown table for the "Live inputs"
# section of docs/benchmarks.md.
#
#   scripts/bench-live-inputs.sh                     # 20 s per size, MAVLink at 10 Hz
#   SECONDS_PER_RUN=10 FORMAT=nmea scripts/bench-live-inputs.sh
#   BENCH=build/bench/live_inputs_benchmark SKIP_BUILD=1 scripts/bench-live-inputs.sh
set -euo pipefail
cd "$(dirname "$0")/.."

BUILD=${BUILD:-build}
SECONDS_PER_RUN=${SECONDS_PER_RUN:-20}
FORMAT=${FORMAT:-mavlink}
SIZES=${SIZES:-"960x540 1920x1080"}
WORK=${WORK:-/tmp/bench-live-inputs}
if [[ "${SKIP_BUILD:-0}" != 1 ]]; then
  cmake --build "$BUILD" -j2 --target live_inputs_benchmark >/dev/null
fi
BENCH=${BENCH:-$BUILD/bench/live_inputs_benchmark}
mkdir -p "$WORK"

echo "| size | frames written / received / dropped | write p50 / p95 ms | video latency p50 / p95 / max ms | fixes sent / received | fix latency p50 / p95 / max ms | load before |"
echo "|---|---|---|---|---|---|---|"
for size in $SIZES; do
  w=${size%x*}
  h=${size#*x}
  load=$(cut -d' ' -f1-3 /proc/loadavg)
  "$BENCH" --width "$w" --height "$h" --fps 30 --seconds "$SECONDS_PER_RUN" --format "$FORMAT" \
    >"$WORK/$size.txt" 2>"$WORK/$size.err"
  get() { grep "^live: $1=" "$WORK/$size.txt" | cut -d= -f2; }
  echo "| $size | $(get frames_written) / $(get frames_received) / $(get frames_dropped) |" \
       "$(get write_ms_p50) / $(get write_ms_p95) |" \
       "$(get video_latency_ms_p50) / $(get video_latency_ms_p95) / $(get video_latency_ms_max) |" \
       "$(get fixes_sent) / $(get fixes_received) |" \
       "$(get fix_latency_ms_p50) / $(get fix_latency_ms_p95) / $(get fix_latency_ms_max) | $load |"
done
