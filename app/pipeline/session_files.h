#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/base/time.h"
#include "core/geometry/geodesy.h"
#include "core/geometry/rigid3.h"

namespace orthofuse {

// The session folder's keyframes.csv (DESIGN: `time,lat,lon,alt,qw,qx,qy,qz`): per keyframe
// its video time, camera centre in WGS84 (ellipsoidal height) and world_from_cam rotation in
// the session's ENU frame. Throws InputError naming the file when it cannot be written.
void WriteKeyframesCsv(const std::string& path, const std::vector<std::pair<TimestampNs, Rigid3d>>& keyframes,
                       const LocalEnu& enu);

// One keyframe of a SLAM map in that map's own frame (arbitrary scale and orientation).
struct MapFrameKeyframe {
  TimestampNs t_ns = 0;
  int map_id = 0;
  Rigid3d world_from_cam;
};

// The session folder's keyframes_map.csv (`time,map,x,y,z,qw,qx,qy,qz`): every keyframe in
// its SLAM map's frame, written whether or not the map could be georeferenced (the SLAM
// result survives a failed time sync). Throws IoError naming the file on a write error.
void WriteKeyframesMapCsv(const std::string& path, const std::vector<MapFrameKeyframe>& keyframes);

}  // namespace orthofuse
