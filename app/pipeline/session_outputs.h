#pragma once

// The by-products MappingPipeline::Finish writes beside the mosaic at the end of a flight
// (issue 23), from what the back end has in memory (MosaicBackend::ProductsInput):
// track.geojson (the georeferenced keyframe track per map, keyframes, GPS fixes with the
// sync's used flag and their residual against the track), dsm.tif (surface model from the georeferenced map points),
// points.ply (the same points, merged per voxel, coloured from mosaic.vrt). Each product is
// written on its own: one that fails is named in `warnings` and the others are still written
// (no loss of what was produced). The figures go into stats.json's "products" key (with
// "written" and "warnings"), so call it after SessionRecord wrote stats.json.
// footprints.geojson is SessionRecord's (from the pipeline's FootprintEvents).
// Single-threaded; GDAL through orthofuse_blender.
//
//   SessionOutputsInput in;  in.enu = enu;  in.epsg = epsg;  in.keyframes = ...; in.points_in_enu = ...;
//   SessionOutputsSummary s = WriteSessionOutputs(in, "/tmp/session");

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "blender/session_products.h"
#include "core/geometry/geodesy.h"

namespace orthofuse {

struct SessionOutputsInput {
  LocalEnu enu{Geodetic{}};
  int epsg = 0;
  std::vector<TrackKeyframe> keyframes;          // georeferenced camera centres, any order
  std::vector<Eigen::Vector3d> points_in_enu;    // map points; repeats (one per observing keyframe) allowed
  // The GPS fixes (GPS clock, ENU) with the time sync's verdict in `used`; residual_m < 0 is
  // filled here against the keyframe track.
  std::vector<TrackFix> fixes;
  double t_vg_s = 0;                             // t_g = t_v + t_vg (NaN: residuals unknown)
  double max_gap_s = 5;                          // no residual for a fix in a track gap longer than this
  double point_voxel_m = 0.5;                    // points closer than this are merged (PLY), > 0
  double dsm_cell_m = 0;                         // 0: automatic (see WriteSessionOutputs)
};

struct SessionOutputsSummary {
  nlohmann::json stats = nlohmann::json::object();  // what went into stats.json "products"
  std::vector<std::string> written;                 // file names, e.g. "dsm.tif"
  std::vector<std::string> warnings;                // "dsm.tif: no georeferenced point ..."
};

// Writes the products into `dir` and merges their figures into dir/stats.json under
// "products" (the file's other keys kept; created when absent). DSM cell when dsm_cell_m is 0:
// the smallest of 1, 1.5, 2, 3, 4, 5, 8, 10, 15, 20 m at which half of the cells with a point
// have DsmOptions::min_points (3), so that a cell's height is a real median. Never throws for
// a product: failures are in `warnings`.
SessionOutputsSummary WriteSessionOutputs(const SessionOutputsInput& in, const std::string& dir);

// Fills the residual of each fix whose residual_m < 0: the horizontal distance (m) from the fix
// to the keyframe track (per map, linear in video time) at t_v = t_g − t_vg, or to a keyframe
// within 1 ms of that time (a photo and its own fix); left −1 where no track segment spans that
// time within max_gap_s. Returns how many it filled. Pure.
int FillTrackResiduals(const std::vector<TrackKeyframe>& keyframes, double t_vg_s, double max_gap_s,
                       std::vector<TrackFix>* fixes);

// One point per voxel of `voxel_m` (the first seen), non-finite points dropped. Pure.
std::vector<Eigen::Vector3d> MergePoints(const std::vector<Eigen::Vector3d>& points, double voxel_m);

// Merges `value` into `dir`/stats.json under `key` (atomic rewrite, other keys kept). Throws
// InputError naming the file when it is not a JSON object or cannot be written.
void UpdateStatsJson(const std::string& dir, const std::string& key, const nlohmann::json& value);

}  // namespace orthofuse
