#pragma once

#include <string>

#include "app/app_config.h"

namespace orthofuse {

// `orthofuse run FLIGHT --out SESSION`: the whole pipeline from video and GPS alone —
// frames → feature SLAM (tracking here, local mapping on its own thread) → GPS–video time
// sync and georeference (t_vg, one Sim3 per SLAM map, GPS in local BA) → ground model from
// the map points → ortho-rectification and multiband blending with re-blend when poses move
// → GeoTIFF tiles + mosaic.vrt, keyframes.csv (georeferenced) and sync.json.
//
// FLIGHT: a flight folder (camera.yaml, frames/ + frames.csv or video.*, a GPS log), a photo
// folder (EXIF GPS: each photo carries its fix, t_vg = 0 is known), or any frame source with
// --gps naming the log (e.g. an NPU dataset with a GPS log written for it).
struct RunArgs {
  std::string input;
  std::string out_dir;
  std::string gps;            // GPS log to use ("" = the input's own, best one)
  double gsd_m = 0;           // mosaic GSD; 0 = the tile level at the keyframes' median GSD
  bool force = false;         // write into a non-empty folder
  bool deterministic = false; // SLAM local mapping inline (same input, same result)
  int64_t max_frames = -1;    // stop after this many frames (< 0: all)
  bool check_alignment = false;  // photo folders: measure each photo's shift against the one blended before
};
int RunRun(const RunArgs& args, const AppConfig& config);

}  // namespace orthofuse
