#include "app/pipeline/app_config.h"

#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include "core/base/config.h"
#include "core/geometry/geodesy.h"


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
  LoadMosaicSessionOptions(root.Section("blender"), &config.blender);
  LoadPipelineOptions(root.Section("pipeline"), &config.pipeline);
  LoadSlamOptions(root.Section("slam"), &config.slam);
  LoadTimeSyncOptions(root.Section("sync"), &config.sync);
  root.CheckNoUnknownKeys();
  return config;
}

}  // namespace orthofuse
