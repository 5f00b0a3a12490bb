#!/usr/bin/env bash
# `orthofuse live` on loopback (issue 20): the default simulated flight (60 s, 30 fps) played
# at real time by `orthofuse stream` (H.264 MPEG-TS over UDP + MAVLink over UDP) into
# `orthofuse live`; prints the session's latency.json figures as a Markdown table row for the
# "Live mapping" section of docs/benchmarks.md.
#
#   scripts/bench-live.sh                              # 960x540
#   SIZE=1920x1080 scripts/bench-live.sh               # camera.profile=sim_1920x1080
#   BIN=build/app/orthofuse WORK=/tmp/bench-live scripts/bench-live.sh
set -euo pipefail
cd "$(dirname "$0")/.."

BIN=${BIN:-build/app/orthofuse}
SIZE=${SIZE:-960x540}
FORMAT=${FORMAT:-mavlink}
SPEED=${SPEED:-1}
WORK=${WORK:-/tmp/bench-live}
VIDEO_PORT=${VIDEO_PORT:-5610}
TELEMETRY_PORT=${TELEMETRY_PORT:-14561}
flight=${FLIGHT:-$WORK/flight-$SIZE}
session=$WORK/session-$SIZE${FLIGHT:+-$(basename "$FLIGHT")}
mkdir -p "$WORK"
if [[ ! -f "$flight/frames.csv" && ! -f "$flight/video.mp4" ]]; then
  "$BIN" simulate --out "$flight" --force --set camera.profile=sim_$SIZE >"$WORK/simulate-$SIZE.log"
fi
rm -rf "$session"
load=$(cut -d' ' -f1-3 /proc/loadavg)
"$BIN" live --video "udp://127.0.0.1:$VIDEO_PORT" --telemetry "udp://127.0.0.1:$TELEMETRY_PORT" \
  --format "$FORMAT" --camera "$flight/camera.yaml" --out "$session" --idle-stop 3 --seconds 600 \
  >"$WORK/live-$SIZE.log" 2>&1 &
live_pid=$!
sleep 2
"$BIN" stream "$flight" --video "udp://127.0.0.1:$VIDEO_PORT" --telemetry "udp://127.0.0.1:$TELEMETRY_PORT" \
  --format "$FORMAT" --speed "$SPEED" >"$WORK/stream-$SIZE.log" 2>&1
wait "$live_pid" || echo "live exited with $? (see $WORK/live-$SIZE.log)" >&2
true_tvg=$(awk '/t_vg_flight_clock_s/ {print $2}' "$flight/truth/scenario.yaml")
python3 - "$session/latency.json" "$SIZE" "$load" "$true_tvg" <<'PY'
import json, sys
lat = json.load(open(sys.argv[1]))
size, load, true_tvg = sys.argv[2], sys.argv[3], sys.argv[4]
L = lat["latency"]; f = lat["frames"]
ms = lambda d, k: "%.0f" % (1e3 * d[k])
g = lat.get("t_vg_s", float("nan"))
print("| %s | %d / %d / %d | %s / %s | %s / %s | %s / %s (%d) | %d / %d | %.3f (true %s) | %.1f | %s |" % (
    size, f["received"], f["processed"], f["dropped"],
    ms(L["frame_arrival_to_pose"], "p50_s"), ms(L["frame_arrival_to_pose"], "p95_s"),
    ms(L["keyframe_arrival_to_pose"], "p50_s"), ms(L["keyframe_arrival_to_pose"], "p95_s"),
    ms(L["keyframe_arrival_to_tiles"], "p50_s"), ms(L["keyframe_arrival_to_tiles"], "p95_s"),
    L["keyframe_arrival_to_tiles"]["count"], lat["keyframes"], lat["keyframes_in_mosaic"],
    g, true_tvg, lat["final_pass_s"], load))
PY
