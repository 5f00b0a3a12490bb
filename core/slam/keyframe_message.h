#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

#include "core/geometry/rigid3.h"
#include "core/base/time.h"

namespace orthofuse {

// What the SLAM hands to the mapping back end and the time sync, one per new keyframe and
// one per update (local BA moved it, or it was culled). Immutable once sent; the image is
// shared (cv::Mat reference counting), never modified.
struct KeyframeMessage {
  enum class Kind { kNew, kUpdate, kCulled };
  Kind kind = Kind::kNew;
  int64_t id = 0;
  int map_id = 0;               // SLAM map (a new map starts after an unrecoverable loss)
  int64_t frame_index = -1;     // the frame it was made from
  TimestampNs t_ns = 0;         // video clock
  Rigid3d world_from_cam;       // in its map's local frame (arbitrary scale)
  // The map points it observes, in the same frame (for the ground model); filled for kNew
  // and kUpdate.
  std::vector<Eigen::Vector3d> points_in_world;
  cv::Mat image;                // original BGR frame; set for kNew only
};

}  // namespace orthofuse
