#pragma once

// A small synthetic session folder for the report tests (internal to app/report's tests):
// 6 tiles at level 3 in three colour columns (red west, green, blue east) with mosaic.vrt,
// keyframes.csv (40 keyframes, 1 s apart, flying east at 6 m/s), frames.csv (400 frames,
// tracking lost once, a second map after it), footprints.geojson (40 m × 30 m around each
// keyframe), track.geojson (GPS fixes at 5 Hz offset 1.5 m north of the track; every 10th
// rejected), sync.json (with a history of 5 estimates), stats.json (the pipeline's keys),
// dsm.tif and, with `with_eval`, eval.json.

#include <string>

#include "core/geometry/geodesy.h"

namespace orthofuse::testing {

// The fixture's ENU origin (the first keyframe, 100 m above the ground) and facts.
inline const Geodetic kFixtureOrigin{27.082665, 112.780393, 150.0};
constexpr int kFixtureEpsg = 32649;
constexpr int kFixtureKeyframes = 40;
constexpr int kFixtureFrames = 400;
constexpr int kFixtureTiles = 6;
constexpr double kFixtureFixOffsetM = 1.5;  // every fix is this far north of the track
constexpr double kFixtureTvgS = 2.25;

// Writes the session into `dir` (which must exist) and returns it.
std::string WriteFixtureSession(const std::string& dir, bool with_eval);

}  // namespace orthofuse::testing
