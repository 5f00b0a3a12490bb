#pragma once

#include <string>

#include "core/frame_source_options.h"
#include "core/slam_system.h"
#include "gps_sync/gps_reader_options.h"
#include "gps_sync/time_sync.h"

namespace orthofuse {

// Which map CRS a session writes in. "auto": the UTM/UPS zone of the first accepted fix,
// kept for the whole session; or an explicit EPSG code (326zz, 327zz, 32661, 32761).
struct MapCrsOptions {
  std::string crs = "auto";  // "auto" or "EPSG:<code>"

  // Reason starts with the field name ("crs: ...").
  bool Check(std::string* reason) const;
  // The EPSG code when crs names one, 0 for "auto". Call after Check().
  int Epsg() const;
};

// Which camera model the session uses when the input does not carry one, or to override it.
struct CameraSelectOptions {
  std::string profile;  // "" (from the input), a file path, or a name in config/cameras/

  bool Check(std::string* reason) const;
};

// The mapping back end's settings (`orthofuse map`); command-line flags override them.
struct BlenderConfigOptions {
  int num_bands = 5;                 // multiband pyramid bands, [1, 8]
  int memory_budget_mb = 1024;       // tile pyramids + keyframe cache in memory, MiB, >= 1; the rest spills
  bool gain_compensation = true;     // match each keyframe's exposure to the mosaic under it
  double max_view_angle_deg = 50.0;  // rays farther than this from the ground normal are clipped, (0, 85]
  // `run`: a keyframe is left out of the mosaic (a redundant view) when more than this
  // fraction of the ground under the central half of its image is under the central half of
  // blended keyframes already, (0, 1]; 1 blends every keyframe.
  double max_keyframe_overlap = 0.8;
  // Also write each tile's blend weight raster (SESSION/weights/, Float32) for `orthofuse
  // merge`, which then weighs flights against each other as the blender weighs keyframes.
  bool write_weights = false;

  bool Check(std::string* reason) const;  // reason starts with the field name
};

// Everything `orthofuse` reads from its YAML configuration: one Options struct per
// component, one section per struct (config/default.yaml documents every key).
struct AppConfig {
  std::string source;  // the file it was read from, or "(built-in defaults)"
  FrameSourceOptions frames;
  GpsReaderOptions gps;
  MapCrsOptions map;
  CameraSelectOptions camera;
  BlenderConfigOptions blender;
  SlamOptions slam;  // `orthofuse run`: the feature SLAM
  // `orthofuse run`: the GPS-video time sync and georeference (the `sync` keys are a subset;
  // the rest keep their defaults).
  TimeSyncOptions sync;
};

// Loads `path` (every key optional; an absent key keeps its default). Throws InputError
// naming file, line and key on unknown keys, wrong types and out-of-range values.
AppConfig LoadAppConfig(const std::string& path);
// The built-in defaults (the same values config/default.yaml documents).
AppConfig DefaultAppConfig();

// The folder of camera profiles: $ORTHOFUSE_CONFIG_DIR/cameras when that variable is set,
// else the source tree's config/cameras (compiled in), else ./config/cameras.
std::string CameraProfileDir();
// Resolves a --camera / camera.profile value: an existing file path, or a profile name
// ("dji_fc300s") in CameraProfileDir(). Throws InputError listing the profiles if neither.
std::string ResolveCameraProfile(const std::string& name_or_path);

}  // namespace orthofuse
