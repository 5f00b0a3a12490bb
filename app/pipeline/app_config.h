#pragma once

#include <string>

#include "app/pipeline/pipeline_options.h"
#include "core/geometry/camera_io.h"
#include "blender/mosaic_session.h"
#include "core/sources/frame_source_options.h"
#include "core/slam/slam_system.h"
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

// Everything `orthofuse` reads from its YAML configuration: one Options struct per
// component, one section per struct, each read by the LoadXOptions beside its struct
// (config/default.yaml documents every key).
struct AppConfig {
  std::string source;  // the file it was read from, or "(built-in defaults)"
  FrameSourceOptions frames;
  GpsReaderOptions gps;
  MapCrsOptions map;
  CameraSelectOptions camera;
  // The mosaic (`blender` section: num_bands, memory_budget_mb, gain_compensation,
  // max_view_angle_deg; the rest is set per session).
  MosaicSession::Options blender;
  PipelineOptions pipeline;  // `orthofuse run`: when keyframes are blended, re-posed, left out
  SlamOptions slam;          // `orthofuse run`: the feature SLAM
  // `orthofuse run`: the GPS-video time sync and georeference (the `sync` keys are a subset;
  // the rest keep their defaults).
  TimeSyncOptions sync;
};

// Loads `path` (every key optional; an absent key keeps its default). Throws InputError
// naming file, line and key on unknown keys, wrong types and out-of-range values.
AppConfig LoadAppConfig(const std::string& path);
// The built-in defaults (the same values config/default.yaml documents).
AppConfig DefaultAppConfig();

}  // namespace orthofuse
