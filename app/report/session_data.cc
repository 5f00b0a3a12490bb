#include "app/report/session_data.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/base/input_error.h"
#include "core/base/text.h"
#include "core/geometry/camera_io.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The file's text, or false when it does not exist.
bool ReadText(const std::string& path, std::string* text) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return false;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot read");
  std::ostringstream s;
  s << in.rdbuf();
  *text = s.str();
  return true;
}

json ReadJson(const std::string& dir, const std::string& name, SessionData* data) {
  std::string text;
  if (!ReadText(dir + "/" + name, &text)) {
    data->missing.push_back(name);
    return nullptr;
  }
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    throw InputError(InputLocation{dir + "/" + name, 0, static_cast<int64_t>(e.byte)}, std::string("not JSON: ") + e.what());
  }
}

// A CSV file with a header: calls row(fields, line) with a column lookup.
class Csv {
 public:
  Csv(const std::string& path, const std::string& text) : path_(path), in_(text) {
    std::string header;
    std::getline(in_, header);
    const std::vector<std::string> names = SplitCsv(Trim(header));
    for (size_t i = 0; i < names.size(); ++i) columns_[Trim(names[i])] = static_cast<int>(i);
  }
  int Column(const std::string& name, bool required) const {
    const auto it = columns_.find(name);
    if (it != columns_.end()) return it->second;
    if (required) throw InputError(InputLocation{path_, 1}, "no column '" + name + "'");
    return -1;
  }
  // Next non-empty row; false at the end.
  bool Next(std::vector<std::string>* fields) {
    std::string line;
    while (std::getline(in_, line)) {
      ++line_;
      line = Trim(line);
      if (line.empty()) continue;
      *fields = SplitCsv(line);
      return true;
    }
    return false;
  }
  double Number(const std::vector<std::string>& f, int column) const {
    if (column < 0) return -1;
    if (column >= static_cast<int>(f.size())) throw InputError(InputLocation{path_, line_}, "too few fields");
    try {
      return std::stod(Trim(f[column]));
    } catch (const std::exception&) {
      throw InputError(InputLocation{path_, line_}, "not a number: '" + f[column] + "'");
    }
  }

 private:
  std::string path_;
  std::istringstream in_;
  std::map<std::string, int> columns_;
  int64_t line_ = 1;  // the line of the row Next() returned last (1: the header)
};

void ReadKeyframes(const std::string& path, const std::string& text, SessionData* data) {
  Csv csv(path, text);
  const int t = csv.Column("time", true), lat = csv.Column("lat", true), lon = csv.Column("lon", true),
            alt = csv.Column("alt", true);
  std::vector<std::string> f;
  while (csv.Next(&f)) {
    data->keyframes.push_back({csv.Number(f, t), csv.Number(f, lat), csv.Number(f, lon), csv.Number(f, alt)});
  }
}

void ReadFrames(const std::string& path, const std::string& text, SessionData* data) {
  Csv csv(path, text);
  const int index = csv.Column("index", true), t = csv.Column("t_v_s", true), state = csv.Column("state", true),
            map_id = csv.Column("map_id", false), reproj = csv.Column("reproj_px", false);
  std::vector<std::string> f;
  while (csv.Next(&f)) {
    FrameRow r;
    r.index = static_cast<int64_t>(csv.Number(f, index));
    r.t_v_s = csv.Number(f, t);
    r.state = state < static_cast<int>(f.size()) ? Trim(f[state]) : "";
    r.map_id = map_id >= 0 ? static_cast<int>(csv.Number(f, map_id)) : 0;
    r.reproj_px = reproj >= 0 && reproj < static_cast<int>(f.size()) && !Trim(f[reproj]).empty() ? csv.Number(f, reproj) : -1;
    data->frames.push_back(r);
  }
}

const json& Features(const json& collection, const std::string& path) {
  if (!collection.is_object() || !collection.contains("features") || !collection["features"].is_array()) {
    throw InputError(InputLocation{path, 0}, "not a GeoJSON FeatureCollection (no \"features\" array)");
  }
  return collection["features"];
}

void ReadFootprints(const std::string& path, SessionData* data) {
  for (const json& f : Features(data->footprints_geojson, path)) {
    const json& g = f.value("geometry", json());
    if (!g.is_object() || g.value("type", "") != "Polygon") continue;
    FootprintRow r;
    const json& p = f.value("properties", json::object());
    r.id = JsonAt<int64_t>(p, "id", 0);
    r.t_v_s = JsonAt<double>(p, "t_v_s", 0.0);
    r.order = JsonAt<int>(p, "order", 0);
    r.map_id = JsonAt<int>(p, "map_id", 0);
    try {
      for (const json& c : g.at("coordinates").at(0)) r.ring_lon_lat.emplace_back(c.at(0).get<double>(), c.at(1).get<double>());
    } catch (const json::exception& e) {
      throw InputError(InputLocation{path, 0}, "footprint " + std::to_string(r.id) + ": bad coordinates: " + e.what());
    }
    data->footprints.push_back(std::move(r));
  }
  std::sort(data->footprints.begin(), data->footprints.end(), [](const auto& a, const auto& b) { return a.order < b.order; });
}

void ReadFixes(const std::string& path, SessionData* data) {
  for (const json& f : Features(data->track_geojson, path)) {
    const json& p = f.value("properties", json::object());
    if (JsonAt<std::string>(p, "kind", "") != "gps_fix") continue;
    const json& g = f.value("geometry", json());
    FixRow r;
    try {
      r.lon_deg = g.at("coordinates").at(0).get<double>();
      r.lat_deg = g.at("coordinates").at(1).get<double>();
    } catch (const json::exception& e) {
      throw InputError(InputLocation{path, 0}, std::string("a gps_fix without a point: ") + e.what());
    }
    r.t_g_s = JsonAt<double>(p, "t_g_s", 0.0);
    r.used = JsonAt<int>(p, "used", 1) != 0;
    r.residual_m = JsonAt<double>(p, "residual_m", -1.0);
    data->fixes.push_back(r);
  }
  std::sort(data->fixes.begin(), data->fixes.end(), [](const auto& a, const auto& b) { return a.t_g_s < b.t_g_s; });
}

void ReadTiles(const std::string& dir, SessionData* data) {
  std::error_code ec;
  for (const auto& level_dir : fs::directory_iterator(dir + "/tiles", ec)) {
    const std::string name = level_dir.path().filename().string();
    if (!level_dir.is_directory() || name.size() < 2 || name[0] != 'L') continue;
    int level = 0;
    try {
      level = std::stoi(name.substr(1));
    } catch (const std::exception&) {
      continue;
    }
    TileLevelStats& s = data->tiles[level];
    for (const auto& tile : fs::directory_iterator(level_dir.path(), ec)) {
      if (tile.path().extension() != ".tif") continue;
      const int64_t bytes = static_cast<int64_t>(tile.file_size(ec));
      s.min_bytes = s.count == 0 ? bytes : std::min(s.min_bytes, bytes);
      s.max_bytes = std::max(s.max_bytes, bytes);
      s.bytes += bytes;
      ++s.count;
    }
  }
  for (const auto& z : fs::directory_iterator(dir + "/xyz", ec)) {
    const std::string name = z.path().filename().string();
    if (z.is_directory() && !name.empty() && std::all_of(name.begin(), name.end(), ::isdigit)) {
      data->xyz_zooms.push_back(std::stoi(name));
      for (auto it = fs::recursive_directory_iterator(z.path(), ec); !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
        if (it->path().extension() == ".webp") data->xyz_ext = "webp";
        if (it->is_regular_file(ec)) break;
      }
    }
  }
  std::sort(data->xyz_zooms.begin(), data->xyz_zooms.end());
}

}  // namespace

SessionData ReadSessionData(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(dir, "not a session folder");
  SessionData data;
  data.dir = dir;
  data.stats = ReadJson(dir, "stats.json", &data);
  data.sync = ReadJson(dir, "sync.json", &data);
  data.eval = ReadJson(dir, "eval.json", &data);
  data.footprints_geojson = ReadJson(dir, "footprints.geojson", &data);
  data.track_geojson = ReadJson(dir, "track.geojson", &data);
  if (!data.footprints_geojson.is_null()) ReadFootprints(dir + "/footprints.geojson", &data);
  if (!data.track_geojson.is_null()) ReadFixes(dir + "/track.geojson", &data);
  std::string text;
  if (ReadText(dir + "/keyframes.csv", &text)) ReadKeyframes(dir + "/keyframes.csv", text, &data);
  else data.missing.push_back("keyframes.csv");
  if (ReadText(dir + "/frames.csv", &text)) ReadFrames(dir + "/frames.csv", text, &data);
  else data.missing.push_back("frames.csv");
  if (fs::is_regular_file(dir + "/camera.yaml", ec)) {
    const Camera c = LoadCameraYaml(dir + "/camera.yaml");  // throws InputError naming the file and key
    char line[256];
    std::snprintf(line, sizeof(line), "%s %d x %d px, fx %.1f fy %.1f px, cx %.1f cy %.1f", ToString(c.model()), c.width(),
                  c.height(), c.fx(), c.fy(), c.cx(), c.cy());
    data.camera_text = line;
    if (!c.name().empty()) data.camera_text += " (" + c.name() + ")";
  } else {
    data.missing.push_back("camera.yaml");
  }
  ReadTiles(dir, &data);
  data.has_vrt = fs::is_regular_file(dir + "/mosaic.vrt", ec);
  data.has_cog = fs::is_regular_file(dir + "/mosaic.tif", ec);
  data.has_dsm = fs::is_regular_file(dir + "/dsm.tif", ec);
  data.has_ply = fs::is_regular_file(dir + "/points.ply", ec);
  for (const auto& [flag, name] : {std::pair{data.has_vrt, "mosaic.vrt"}, {data.has_dsm, "dsm.tif"}, {data.has_ply, "points.ply"}}) {
    if (!flag) data.missing.push_back(name);
  }
  return data;
}

}  // namespace orthofuse
