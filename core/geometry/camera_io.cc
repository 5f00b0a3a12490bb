#include "core/geometry/camera_io.h"

#include <cstdlib>
#include <filesystem>

#include <yaml-cpp/yaml.h>

#include <fstream>
#include <vector>

#include "core/base/input_error.h"

#ifndef ORTHOFUSE_SOURCE_CONFIG_DIR
#define ORTHOFUSE_SOURCE_CONFIG_DIR "config"
#endif

namespace orthofuse {
namespace fs = std::filesystem;
namespace {

template <typename T>
T GetRequired(const ConfigNode& node, const std::string& key) {
  if (!node.Has(key)) node.Fail(key, "is required");
  T value{};
  node.Get(key, &value);
  return value;
}

// The model from `model:` or, when absent, from the number of coefficients.
CameraModel ReadModel(const ConfigNode& node, const std::vector<double>& distortion) {
  std::string name;
  node.Get("model", &name);
  CameraModel model = CameraModel::kPinhole;
  if (!node.Has("model")) {
    if (distortion.empty()) return CameraModel::kPinhole;
    if (distortion.size() == 5) return CameraModel::kBrownConrady;
    node.Fail("model", "is required with " + std::to_string(distortion.size()) +
                           " distortion coefficients (pinhole, brown_conrady or fisheye)");
  }
  if (!CameraModelFromString(name, &model)) {
    node.Fail("model", "must be pinhole, brown_conrady or fisheye, got '" + name + "'");
  }
  return model;
}

}  // namespace

Camera ParseCamera(const ConfigNode& node) {
  std::vector<double> distortion;
  node.Get("distortion", &distortion);
  const CameraModel model = ReadModel(node, distortion);
  const int width = GetRequired<int>(node, "width");
  const int height = GetRequired<int>(node, "height");
  const double fx = GetRequired<double>(node, "fx");
  const double fy = GetRequired<double>(node, "fy");
  const double cx = GetRequired<double>(node, "cx");
  const double cy = GetRequired<double>(node, "cy");
  const size_t expected = static_cast<size_t>(NumDistortionParams(model));
  if (distortion.size() != expected) {
    const std::string what = model == CameraModel::kBrownConrady
                                 ? "5 coefficients [k1, k2, p1, p2, k3]"
                             : model == CameraModel::kFisheye ? "4 coefficients [k1, k2, k3, k4]"
                                                              : "no coefficients (omit the key)";
    node.Fail(node.Has("distortion") ? "distortion" : "model",
              std::string("model ") + ToString(model) + " takes " + what + ", got " +
                  std::to_string(distortion.size()));
  }
  Camera camera(model, width, height, fx, fy, cx, cy, distortion);
  std::string name, notes;
  node.Get("name", &name);
  node.Get("notes", &notes);
  camera.set_name(name);
  camera.set_notes(notes);
  node.Validate(camera);
  node.CheckNoUnknownKeys();
  return camera;
}

Camera LoadCameraYaml(const std::string& path) { return ParseCamera(ConfigNode::LoadFile(path)); }

void WriteCameraYaml(const Camera& camera, const std::string& path) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  if (!camera.name().empty()) out << YAML::Key << "name" << YAML::Value << camera.name();
  if (!camera.notes().empty()) out << YAML::Key << "notes" << YAML::Value << camera.notes();
  out << YAML::Key << "model" << YAML::Value << ToString(camera.model());
  out << YAML::Key << "width" << YAML::Value << camera.width();
  out << YAML::Key << "height" << YAML::Value << camera.height();
  out << YAML::Key << "fx" << YAML::Value << camera.fx();
  out << YAML::Key << "fy" << YAML::Value << camera.fy();
  out << YAML::Key << "cx" << YAML::Value << camera.cx();
  out << YAML::Key << "cy" << YAML::Value << camera.cy();
  if (!camera.distortion().empty()) {
    out << YAML::Key << "distortion" << YAML::Value << YAML::Flow << camera.distortion();
  }
  out << YAML::EndMap;
  std::ofstream file(path);
  if (!file) throw InputError(path, "cannot open camera file for writing");
  file << out.c_str() << "\n";
  if (!file.flush()) throw InputError(path, "cannot write camera file");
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
