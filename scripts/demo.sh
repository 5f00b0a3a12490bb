#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job on the built-in default: a
# simulated 60 s flight over a procedural world, mapped end to end from its frames and its
# GPS log alone (`orthofuse run`: feature SLAM, GPS-video time sync, georeferenced multiband
# mosaic), and scored against its truth. Prints where the results are.
#   scripts/demo.sh [OUT_DIR]     (default: demo-out/ in the repository)
source "$(dirname "$0")/common.sh"
orthofuse_build

OUT="${1:-$ORTHOFUSE_ROOT/demo-out}"
BIN="$ORTHOFUSE_BUILD/app/orthofuse"
FLIGHT="$OUT/flight"

echo "== simulating the built-in default flight into $FLIGHT"
"$BIN" simulate --out "$FLIGHT" --force

echo "== what the flight folder holds"
"$BIN" info "$FLIGHT"

SESSION="$OUT/session"
echo "== mapping it from the frames and the GPS log alone (SLAM + time sync; every 3rd frame, 10 fps)"
"$BIN" run "$FLIGHT" --out "$SESSION" --stride 3 --force
"$BIN" export "$SESSION"
"$BIN" eval --truth "$FLIGHT" --result "$SESSION"

echo
echo "== done"
echo "flight folder:      $FLIGHT  (frames/, frames.csv, camera.yaml, gps.csv, gps.nmea, gps.SRT)"
echo "true orthophoto:    $FLIGHT/truth/ortho.tif  (GeoTIFF; open it in QGIS or run gdalinfo)"
echo "true camera poses:  $FLIGHT/truth/poses.csv, scenario: $FLIGHT/truth/scenario.yaml"
echo "mosaic:             $SESSION/mosaic.vrt (GeoTIFF tiles in $SESSION/tiles), COG $SESSION/mosaic.tif"
echo "georeference:       $SESSION/sync.json (t_vg, its sigma, the Sim3), $SESSION/keyframes.csv"
echo "its scores:         $SESSION/eval.json and $SESSION/eval_*.png"
echo
echo "The same mosaic from the true poses instead of the SLAM: $BIN map $FLIGHT --out DIR --stride 10"
