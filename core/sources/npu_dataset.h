#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/sources/frame_source.h"
#include "core/sources/frame_source_options.h"
#include "core/base/input_error.h"
#include "core/geometry/rigid3.h"
#include "core/geometry/timed_pose.h"
#include "core/base/time.h"

namespace orthofuse {

// The config.cfg of an NPU Drone-Map (Map2DFusion) dataset: Svar-style `Key=Value` lines.
struct NpuConfig {
  int width = 0;             // Camera.Paraments=[w,h,fx,fy,cx,cy]: image size, px
  int height = 0;
  double fx = 0, fy = 0;     // focal lengths, px
  double cx = 0, cy = 0;     // principal point, px
  std::string camera_type;   // Camera.CameraType, e.g. "PinHole"
  double origin_lon_deg = 0;  // GPS.Origin=lon lat alt: origin of the local ENU frame
  double origin_lat_deg = 0;
  double origin_alt_m = 0;
  Rigid3d plane;             // Plane=x y z qx qy qz qw: the fitted ground plane's pose in ENU
  bool has_plane = false;    // false when config.cfg has no Plane line
  std::string trajectory_file;  // TrajectoryFile with $(Svar.ParsingPath) resolved to the
                                // config's folder; default <folder>/trajectory.txt
};

// Reads config.cfg. Blank lines and lines starting with '#' or "//" are ignored; unknown keys
// and malformed values are recorded in *report by line (a malformed Plane leaves has_plane
// false). Throws InputError naming the file when it cannot be read or has no valid
// Camera.Paraments or GPS.Origin.
NpuConfig ReadNpuConfig(const std::string& path, InputReport* report);

// Reads trajectory.txt: `time x y z qx qy qz qw` per line, time in decimal seconds. Lines
// with a wrong field count, a bad number, a time not after the previous good line's, or a
// quaternion whose norm is off 1 by more than 1e-2 are skipped into *report by line; other
// quaternions are normalised (norms off by more than 1e-5, more than rounding of the printed
// digits, are also reported). Throws InputError naming the file when it cannot be read or
// has no usable line.
std::vector<TimedPose> ReadNpuTrajectory(const std::string& path, InputReport* report);

// Opens an NPU dataset folder (config.cfg, trajectory.txt, rgb/<time>.jpg) as kind
// "npu-dataset": one frame per trajectory pose, in time order, t_v = the pose's time, the
// image rgb/<time>.jpg matched by its parsed time (so "1455008966.000000.jpg" matches
// "1455008966.0"). Poses without an image are skipped and counted; the frame size is the
// first image's header's (a disagreement with Camera.Paraments is reported). Report() holds
// the config, trajectory and image issues. Throws InputError as the readers above do.
std::unique_ptr<FrameSource> OpenNpuDataset(const std::string& folder,
                                            const FrameSourceOptions& options);

}  // namespace orthofuse
