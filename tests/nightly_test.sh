#!/usr/bin/env bash
# scripts/nightly.sh end to end (issue 21): three flights, one broken, give two results and
# one clear failure, with no display; a second call runs nothing; a changed input runs again.
# Real runs of a tiny simulated flight (20 s at 5 frames/s: two 40 m lanes and the turn, the
# least that georeferences; 480x270 frames of 0.29 m over a 0.2 m texture; the second flight
# is a copy): about 20 s of CPU (it took 9 minutes with 36 s flights of 960x540 frames). The
# script is what is tested, not the map: at 480x270 most keyframes are rejected ("camera is
# not above the ground plane"), so the mosaic is small, but every step runs.
#   tests/nightly_test.sh ORTHOFUSE_BIN
set -euo pipefail
BIN="$1"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="$(mktemp -d /tmp/nightly_test.XXXXXX)"
trap 'rm -rf "$WORK"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

mkdir -p "$WORK/flights"
cat >"$WORK/camera_480x270.yaml" <<'EOF_CAMERA'
name: simulated 480x270 video camera (config/cameras/sim_960x540.yaml at half size)
model: brown_conrady
width: 480
height: 270
fx: 350.0
fy: 350.0
cx: 239.5
cy: 134.5
distortion: [-0.06, 0.015, 0.0002, -0.0001, 0.0]
EOF_CAMERA
"$BIN" simulate --out "$WORK/flights/alpha" --force --set flight.duration_s=20 --set flight.lane_length_m=40 \
  --set flight.fps=5 --set world.margin_m=30 --set world.gsd_m=0.2 --set "gps.formats=[csv]" --set gps.t_vg_s=-1.3 \
  --set "camera.profile=$WORK/camera_480x270.yaml" >/dev/null
cp -r "$WORK/flights/alpha" "$WORK/flights/bravo"
mkdir -p "$WORK/flights/broken"                       # a flight folder with a corrupt camera
cp "$WORK/flights/alpha/gps.csv" "$WORK/flights/broken/"
printf 'model: pinhole\nwidth: banana\n' >"$WORK/flights/broken/camera.yaml"
cp -r "$WORK/flights/alpha/frames" "$WORK/flights/alpha/frames.csv" "$WORK/flights/broken/"

# --deterministic: the same result on every call (the flight is small enough that a run
# without it now and then blends no keyframe, exit 5, which would make this test flaky).
export ORTHOFUSE_BIN="$BIN" NIGHTLY_RUN_ARGS="--deterministic" NIGHTLY_TIMELAPSE_ARGS="--duration 2 --timelapse-size 320x240"
set +e
DISPLAY=:99 "$ROOT/scripts/nightly.sh" "$WORK/flights" "$WORK/out" >"$WORK/first.txt" 2>&1
status=$?
set -e
cat "$WORK/first.txt"
[[ $status -eq 1 ]] || fail "first call: exit status $status, expected 1 (one flight failed)"
grep -q "3 run, 1 failed" "$WORK/first.txt" || fail "first call did not run three flights"
for f in alpha bravo; do
  for out in session/mosaic.tif overview.png timelapse.mp4; do
    [[ -s "$WORK/out/$f/$out" ]] || fail "$f: no $out"
  done
  grep -q "^| $f | ok |" "$WORK/out/index.md" || fail "$f not ok in the index"
done
grep -q "^| broken | \*\*FAILED\*\* |.*camera.yaml" "$WORK/out/index.md" || fail "the failure does not name camera.yaml"
grep -q "FAILED" "$WORK/out/index.html" || fail "no failure in index.html"
cp "$WORK/out/index.md" "$WORK/index-before.md"

set +e
"$ROOT/scripts/nightly.sh" "$WORK/flights" "$WORK/out" >"$WORK/second.txt" 2>&1
set -e
cat "$WORK/second.txt"
grep -q "0 run, 1 failed" "$WORK/second.txt" || fail "second call ran something"
cmp -s "$WORK/index-before.md" "$WORK/out/index.md" || fail "second call rewrote the index"

touch "$WORK/flights/bravo/gps.csv"                    # an input changed: that flight again
set +e
"$ROOT/scripts/nightly.sh" "$WORK/flights" "$WORK/out" >"$WORK/third.txt" 2>&1
set -e
grep -q "1 run, 1 failed" "$WORK/third.txt" || fail "a changed input was not run again"
grep -q "nightly: bravo: ok" "$WORK/third.txt" || fail "bravo not run again"
echo "PASS"
