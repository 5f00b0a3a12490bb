#pragma once

#include <optional>
#include <string>
#include <vector>

#include "app/pipeline/app_config.h"
#include "core/geometry/camera.h"
#include "core/sources/frame_source.h"
#include "core/sources/video_container.h"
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
  std::string camera_rule;      // where it came from alone (profile, EXIF rule with its numbers)
  std::string trajectory_text;  // NPU datasets: poses, span, path length, bounds
  std::vector<GpsSummary> gps;
  // Videos: what the container says (creation_time, start, rotation, field order).
  std::optional<VideoContainerInfo> container;
  std::string container_error;  // set when libavformat could not read the container
};

// Looks at `path` (a GPS log, a video, a photo, a flight/frame/photo folder or an NPU
// dataset). camera_profile ("" = from the input) overrides the input's camera. Throws
// InputError when the path is none of those, naming it.
InputSummary SummariseInput(const std::string& path, const std::string& camera_profile,
                            const AppConfig& config);

// The camera for photos of this EXIF model and size: a profile in config/cameras whose file
// name contains the model (case-insensitive) with the same size, or the same aspect ratio
// (scaled); else a pinhole from the EXIF focal length (core/exif_camera.h: focal-plane
// resolution, 35 mm equivalent, sensor table). nullopt when none applies; `source` then holds
// the reason naming the photo, else which rule gave the camera.
std::optional<Camera> CameraForPhoto(const std::string& photo_path, std::string* source);

// The start camera of a photo folder's self-calibration: summary.camera (--camera, a profile)
// unless it came from one photo's EXIF; then from the EXIF of a photo of the folder's most
// common size (the first photo may be a smaller one). `rule` says where it came from.
Camera PhotoStartCamera(const std::string& folder, const InputSummary& summary, std::string* rule);

}  // namespace orthofuse
