#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/geometry/rigid3.h"
#include "core/base/time.h"
#include "core/geometry/geodesy.h"

namespace orthofuse {

// The session folder's keyframes.csv (DESIGN: `time,lat,lon,alt,qw,qx,qy,qz`): per keyframe
// its video time, camera centre in WGS84 (ellipsoidal height) and world_from_cam rotation in
// the session's ENU frame. Throws InputError naming the file when it cannot be written.
void WriteKeyframesCsv(const std::string& path, const std::vector<std::pair<TimestampNs, Rigid3d>>& keyframes,
                       const LocalEnu& enu);

}  // namespace orthofuse
