#include "app/app_config.h"

#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include "core/config.h"
#include "gps_sync/geodesy.h"

#ifndef ORTHOFUSE_SOURCE_CONFIG_DIR
#define ORTHOFUSE_SOURCE_CONFIG_DIR "config"
#endif

namespace orthofuse {

namespace fs = std::filesystem;

bool MapCrsOptions::Check(std::string* reason) const {
  if (crs == "auto") return true;
  try {
    UtmProjection::FromEpsg(Epsg());  // the one place that knows which codes are UTM/UPS
    return true;
  } catch (const std::invalid_argument&) {
  }
  *reason = "crs: must be 'auto' or a UTM/UPS code EPSG:326zz, EPSG:327zz, EPSG:32661, "
            "EPSG:32761; got '" + crs + "'";
  return false;
}

int MapCrsOptions::Epsg() const {
  if (crs.rfind("EPSG:", 0) != 0) return 0;
  const std::string digits = crs.substr(5);
  if (digits.empty() || digits.size() > 6 ||
      digits.find_first_not_of("0123456789") != std::string::npos) {
    return 0;
  }
  return std::stoi(digits);
}

bool CameraSelectOptions::Check(std::string* /*reason*/) const { return true; }

bool BlenderConfigOptions::Check(std::string* reason) const {
  if (num_bands < 1 || num_bands > 8) {
    *reason = "num_bands: must be in [1, 8], is " + std::to_string(num_bands);
    return false;
  }
  if (memory_budget_mb < 1) {
    *reason = "memory_budget_mb: must be >= 1 MiB, is " + std::to_string(memory_budget_mb);
    return false;
  }
  if (!(max_view_angle_deg > 0 && max_view_angle_deg <= 85)) {
    *reason = "max_view_angle_deg: must be in (0, 85] degrees";
    return false;
  }
  if (!(max_keyframe_overlap > 0 && max_keyframe_overlap <= 1)) {
    *reason = "max_keyframe_overlap: must be in (0, 1]";
    return false;
  }
  return true;
}

AppConfig DefaultAppConfig() {
  AppConfig config;
  config.source = "(built-in defaults)";
  return config;
}

AppConfig LoadAppConfig(const std::string& path) {
  AppConfig config = DefaultAppConfig();
  config.source = path;
  const ConfigNode root = ConfigNode::LoadFile(path);
  LoadFrameSourceOptions(root.Section("frames"), &config.frames);
  LoadGpsReaderOptions(root.Section("gps"), &config.gps);
  const ConfigNode map = root.Section("map");
  map.Get("crs", &config.map.crs);
  map.Validate(config.map);
  const ConfigNode camera = root.Section("camera");
  camera.Get("profile", &config.camera.profile);
  camera.Validate(config.camera);
  const ConfigNode blender = root.Section("blender");
  blender.Get("num_bands", &config.blender.num_bands);
  blender.Get("memory_budget_mb", &config.blender.memory_budget_mb);
  blender.Get("gain_compensation", &config.blender.gain_compensation);
  blender.Get("max_view_angle_deg", &config.blender.max_view_angle_deg);
  blender.Get("max_keyframe_overlap", &config.blender.max_keyframe_overlap);
  blender.Validate(config.blender);
  LoadSlamOptions(root.Section("slam"), &config.slam);
  LoadTimeSyncOptions(root.Section("sync"), &config.sync);
  root.CheckNoUnknownKeys();
  return config;
}

std::string CameraProfileDir() {
  if (const char* env = std::getenv("ORTHOFUSE_CONFIG_DIR"); env != nullptr && *env != '\0') {
    return (fs::path(env) / "cameras").string();
  }
  std::error_code ec;
  const fs::path built_in = fs::path(ORTHOFUSE_SOURCE_CONFIG_DIR) / "cameras";
  if (fs::is_directory(built_in, ec)) return built_in.string();
  return "config/cameras";
}

std::string ResolveCameraProfile(const std::string& name_or_path) {
  std::error_code ec;
  if (fs::is_regular_file(name_or_path, ec)) return name_or_path;
  const fs::path dir = CameraProfileDir();
  for (const std::string& candidate : {name_or_path, name_or_path + ".yaml"}) {
    const fs::path p = dir / candidate;
    if (fs::is_regular_file(p, ec)) return p.string();
  }
  std::string names;
  if (fs::is_directory(dir, ec)) {
    for (const auto& entry : fs::directory_iterator(dir)) {
      if (entry.path().extension() == ".yaml") names += " " + entry.path().stem().string();
    }
  }
  throw InputError(name_or_path, "no such camera file, and no profile of that name in " +
                                     dir.string() + " (profiles:" +
                                     (names.empty() ? " none" : names) + ")");
}

}  // namespace orthofuse
