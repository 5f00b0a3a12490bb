#pragma once

#include "core/geometry/rigid3.h"
#include "core/base/time.h"

namespace orthofuse {

// A camera pose at a time: what trajectories (NPU trajectory.txt, truth/poses.csv,
// keyframes.csv) are made of.
struct TimedPose {
  TimestampNs t_ns = 0;    // video clock
  Rigid3d world_from_cam;  // camera-to-world in a local ENU frame, metres
};

}  // namespace orthofuse
