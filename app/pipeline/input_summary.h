#pragma once

#include <optional>
#include <string>
#include <vector>

#include "app/pipeline/app_config.h"
#include "core/geometry/camera.h"
#include "core/sources/frame_source.h"
#include "gps_sync/gps_fix.h"

namespace orthofuse {

// One GPS log found in an input, read in full, with its figures as text for `info`.
struct GpsSummary {
  std::string path;
  GpsLog log;
  std::string error;          // set (and log empty) when the log could not be read at all
  std::string altitude_text;  // "ellipsoid, 400.2 .. 512.7 m"
  std::string accuracy_text;  // "reported: horizontal 2.00 m, vertical 4.00 m (median)"
  std::string bounds_text;    // "lat .. lon .. (W x H m), UTM zone 49N (EPSG:32649)"
};

// What an input path holds: its kind, its frames (without decoding them all), the camera
// model that would be used, the reference trajectory (NPU datasets) and every GPS log.
struct InputSummary {
  std::string kind;
  std::optional<FrameSourceInfo> frames;
  InputReport frame_report;
  std::optional<Camera> camera;
  std::string camera_text;      // the model, its parameters and where it came from
  std::string trajectory_text;  // NPU datasets: poses, span, path length, bounds
  std::vector<GpsSummary> gps;
};

// Looks at `path` (a GPS log, a video, a photo, a flight/frame/photo folder or an NPU
// dataset). camera_profile ("" = from the input) overrides the input's camera. Throws
// InputError when the path is none of those, naming it.
InputSummary SummariseInput(const std::string& path, const std::string& camera_profile,
                            const AppConfig& config);

// The camera for photos of this EXIF model and size: a profile in config/cameras whose file
// name contains the model (case-insensitive) with the same size, or the same aspect ratio
// (scaled); else a pinhole from the EXIF 35 mm-equivalent focal length. nullopt when neither
// exists. `source` says which.
std::optional<Camera> CameraForPhoto(const std::string& photo_path, std::string* source);

}  // namespace orthofuse
