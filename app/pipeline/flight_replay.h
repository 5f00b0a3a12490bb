#pragma once

#include <cstdint>
#include <string>

#include "app/pipeline/app_config.h"
#include "app/pipeline/events.h"
#include "app/pipeline/mapping_pipeline.h"

namespace orthofuse {

// `orthofuse run FLIGHT --out SESSION`: a recorded flight replayed through the
// MappingPipeline — frames → feature SLAM → GPS–video time sync and georeference (t_vg, one
// Sim3 per SLAM map, GPS in local BA) → ground model from the map points →
// ortho-rectification and multiband blending with re-blend → GeoTIFF tiles + mosaic.vrt,
// keyframes.csv and sync.json.
//
// FLIGHT: a flight folder (camera.yaml, frames/ + frames.csv or video.*, a GPS log), a photo
// folder (EXIF GPS: each photo carries its fix, t_vg = 0 is known), or any frame source with
// `gps` naming the log (e.g. an NPU dataset with a GPS log written for it).
struct ReplayRequest {
  std::string input;
  std::string out_dir;
  std::string gps;             // GPS log to use ("" = the input's own, best one)
  std::string camera;          // camera profile name or YAML file ("" = the input's own)
  double gsd_m = 0;            // mosaic GSD; 0 = the tile level at the keyframes' median GSD
  bool force = false;          // write into a non-empty folder
  bool deterministic = false;  // SLAM local mapping inline (same input, same result)
  int64_t max_frames = -1;     // stop after this many frames (< 0: all)
};

struct ReplayResult {
  PipelineResult pipeline;
  bool photos = false;  // the input was a photo folder
};

// Replays the flight, calling `listener` with every event (from the pipeline's threads).
// Throws InputError for bad input (naming the file), before any frame is read where it can.
ReplayResult ReplayFlight(const ReplayRequest& request, const AppConfig& config, PipelineListener listener);

}  // namespace orthofuse
