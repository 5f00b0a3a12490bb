#pragma once

#include <string>

#include "core/base/config.h"

namespace orthofuse {

// The mapping pipeline's policy: when a keyframe is blended, which keyframes are left out,
// when the mosaic is re-posed and re-blended, the ground model, the queue between stages.
// YAML section `pipeline` (config/default.yaml documents every key).
struct PipelineOptions {
  // Local BA moves a keyframe on every new keyframe while it is in the BA window: it is
  // blended (and its map points go into the ground model) once it has not moved for this
  // many new keyframes, >= 0. The live view is this many keyframes behind the SLAM.
  int settle_keyframes = 5;
  // The settled keyframes are re-posed, and the ground model refreshed, every this many new
  // keyframes, >= 1.
  int update_batch_keyframes = 10;
  // A published georeference re-poses every keyframe when it moves one by more than this,
  // mosaic px, > 0.
  double repose_px = 3.0;
  // During the flight a blended keyframe is re-blended when BA or a new georeference moves
  // its footprint by this much, mosaic px, > 0 (GPS-held poses jitter by tenths of a metre).
  double live_reblend_px = 3.0;
  // The final pass brings every keyframe to within this of where it belongs, mosaic px, > 0.
  double final_reblend_px = 1.0;
  // A keyframe is left out of the mosaic (a redundant view, counted) when more than this
  // fraction of the ground under the central window of its image is under the central
  // windows of blended keyframes already, (0, 1]; 1 blends every keyframe.
  double max_keyframe_overlap = 0.8;
  // The central window compared for redundancy, fraction of the image width and height,
  // (0, 1]: the blending weight favours image centres.
  double central_window = 0.5;
  double coverage_cell_px = 4.0;  // cell of the mosaic-coverage grid, mosaic px, > 0
  double ground_cell_m = 10.0;    // cell of the height grid from the map points, m, > 0
  double ground_inlier_threshold_m = 2.0;  // RANSAC inlier distance of the ground plane, m, > 0
  // Keyframe messages waiting for the back end, >= 1: a replay blocks the SLAM when it is
  // full (back-pressure); 64 keyframes hold ~400 MB of 1080p images at most.
  int keyframe_queue = 64;

  // True when every field is in range; otherwise false and *reason starts with the field.
  bool Check(std::string* reason) const;
};

// Reads the `pipeline` section (absent keys keep their values) and validates it.
void LoadPipelineOptions(const ConfigNode& section, PipelineOptions* options);

}  // namespace orthofuse
