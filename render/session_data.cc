#include "render/session_data.h"

#include <glog/logging.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "blender/geotiff_io.h"
#include "core/base/input_error.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/gps_log.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  return out;
}

double ToDouble(const std::string& text, const std::string& file, int line) {
  try {
    size_t used = 0;
    const double v = std::stod(text, &used);
    if (used == text.size() || text.find_first_not_of(" \r", used) == std::string::npos) return v;
  } catch (const std::exception&) {
  }
  throw InputError(InputLocation{file, line}, "not a number: '" + text + "'");
}

std::optional<json> ReadJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
}

// j[a][b]... as a number, or NaN when a key is missing or not a number.
double Number(const json& j, std::initializer_list<const char*> keys) {
  const json* node = &j;
  for (const char* k : keys) {
    if (!node->is_object() || !node->contains(k)) return std::nan("");
    node = &(*node)[k];
  }
  return node->is_number() ? node->get<double>() : std::nan("");
}

std::vector<TrackPoint> ReadKeyframes(const std::string& path, const MapProjection& map) {
  std::vector<TrackPoint> out;
  std::ifstream in(path);
  if (!in) return out;
  std::string line;
  std::getline(in, line);  // header: time,lat,lon,alt,qw,qx,qy,qz
  for (int n = 2; std::getline(in, line); ++n) {
    if (line.empty() || line == "\r") continue;
    const std::vector<std::string> cells = SplitCsv(line);
    if (cells.size() < 4) throw InputError(InputLocation{path, n}, "expected time,lat,lon,alt,...");
    TrackPoint p;
    p.t_s = ToDouble(cells[0], path, n);
    p.xy_m = map.Forward(ToDouble(cells[1], path, n), ToDouble(cells[2], path, n));
    p.alt_m = ToDouble(cells[3], path, n);
    out.push_back(p);
  }
  return out;
}

// The outer rings of a GeoJSON Polygon or MultiPolygon geometry, projected.
std::vector<std::vector<Eigen::Vector2d>> Rings(const json& geometry, const MapProjection& map) {
  std::vector<std::vector<Eigen::Vector2d>> rings;
  const std::string type = geometry.value("type", "");
  std::vector<const json*> polygons;
  if (type == "Polygon") polygons.push_back(&geometry.at("coordinates"));
  if (type == "MultiPolygon") {
    for (const json& p : geometry.at("coordinates")) polygons.push_back(&p);
  }
  for (const json* polygon : polygons) {
    std::vector<Eigen::Vector2d> ring;
    for (const json& lonlat : polygon->at(0)) {
      ring.push_back(map.Forward(lonlat.at(1).get<double>(), lonlat.at(0).get<double>()));
    }
    if (ring.size() > 1 && (ring.front() - ring.back()).norm() < 1e-9) ring.pop_back();
    if (ring.size() >= 3) rings.push_back(std::move(ring));
  }
  return rings;
}

std::vector<SessionFootprint> ReadFootprints(const std::string& path, const MapProjection& map) {
  std::vector<SessionFootprint> out;
  const std::optional<json> doc = ReadJson(path);
  if (!doc) return out;
  try {
    int n = 0;
    for (const json& feature : doc->at("features")) {
      const json& props = feature.contains("properties") && feature["properties"].is_object()
                              ? feature["properties"] : json::object();
      for (auto& ring : Rings(feature.at("geometry"), map)) {
        SessionFootprint f;
        f.id = props.value("id", static_cast<int64_t>(n));
        f.t_v_s = props.value("t_v_s", 0.0);
        f.order = props.value("order", n);
        f.map_id = props.value("map_id", 0);
        f.ring_m = std::move(ring);
        out.push_back(std::move(f));
      }
      ++n;
    }
  } catch (const json::exception& e) {
    throw InputError(path, std::string("not a FeatureCollection of footprints: ") + e.what());
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const SessionFootprint& a, const SessionFootprint& b) { return a.order < b.order; });
  return out;
}

// frames.csv (index,t_v_s,state,map_id, the pipeline's SessionRecord): rows, and the state of
// the last frame. A missing file: frames -1.
void ReadFramesCsv(const std::string& path, int64_t* frames, int64_t* lost, std::string* last_state) {
  std::ifstream in(path);
  if (!in) return;
  std::string line;
  std::getline(in, line);  // header
  int64_t rows = 0, lost_rows = 0;
  for (int n = 2; std::getline(in, line); ++n) {
    if (line.empty() || line == "\r") continue;
    const std::vector<std::string> cells = SplitCsv(line);
    if (cells.size() < 3) throw InputError(InputLocation{path, n}, "expected index,t_v_s,state,map_id");
    ++rows;
    std::string state = cells[2];
    if (!state.empty() && state.back() == '\r') state.pop_back();
    if (state == "lost") ++lost_rows;
    *last_state = state;
  }
  *frames = rows;
  *lost = lost_rows;
}

// stats.json as the pipeline writes it (format orthofuse-stats-1: frames, frames_by_state,
// keyframes_in_mosaic, frames_per_s, georeferenced, t_vg_s, t_vg_sigma_s, ...); then sync.json
// (status, t_vg_s, t_vg_sigma_s of the published georeference), which a run still going
// rewrites before stats.json exists; frames.csv when stats.json is absent.
void ReadStatus(const std::string& dir, SessionData* s) {
  SessionStatus& st = s->status;
  ReadFramesCsv(dir + "/frames.csv", &st.frames, &st.frames_lost, &st.tracking);
  if (const auto stats = ReadJson(dir + "/stats.json")) {
    const double frames = Number(*stats, {"frames"});
    if (std::isfinite(frames)) st.frames = static_cast<int64_t>(frames);
    const double lost = Number(*stats, {"frames_by_state", "lost"});
    if (std::isfinite(lost)) st.frames_lost = static_cast<int64_t>(lost);
    else if (stats->contains("frames_by_state")) st.frames_lost = 0;
    const double in_mosaic = Number(*stats, {"keyframes_in_mosaic"});
    if (std::isfinite(in_mosaic)) st.keyframes = static_cast<int64_t>(in_mosaic);
    st.fps = Number(*stats, {"frames_per_s"});
    st.t_vg_s = Number(*stats, {"t_vg_s"});
    st.t_vg_sigma_s = Number(*stats, {"t_vg_sigma_s"});
    if (stats->contains("georeferenced") && (*stats)["georeferenced"].is_boolean()) {
      st.georef = (*stats)["georeferenced"].get<bool>() ? "published" : "none";
    }
  }
  if (st.keyframes < 0 && !s->footprints.empty()) st.keyframes = static_cast<int64_t>(s->footprints.size());
  if (st.keyframes < 0 && !s->keyframes.empty()) st.keyframes = static_cast<int64_t>(s->keyframes.size());
  if (const auto sync = ReadJson(dir + "/sync.json")) {
    const double t_vg = Number(*sync, {"t_vg_s"});
    if (std::isfinite(t_vg)) {
      st.t_vg_s = t_vg;
      st.t_vg_sigma_s = Number(*sync, {"t_vg_sigma_s"});
    }
    if (sync->contains("status") && (*sync)["status"].is_string()) st.georef = (*sync)["status"];
  }
}

std::vector<TrackPoint> ReadGpsFixes(const std::string& dir, const MapProjection& map) {
  std::vector<TrackPoint> out;
  const auto stats = ReadJson(dir + "/stats.json");
  if (!stats || !stats->contains("gps") || !(*stats)["gps"].is_object()) return out;
  const std::string path = (*stats)["gps"].value("path", "");
  if (path.empty() || !fs::exists(path)) {
    if (!path.empty()) LOG(WARNING) << dir << "/stats.json: GPS log " << path << " is gone; no fixes drawn";
    return out;
  }
  try {
    for (const GpsFix& f : ReadGpsLog(path, GpsReaderOptions()).fixes) {
      TrackPoint p;
      p.t_s = f.t_g_ns * 1e-9;
      p.xy_m = map.Forward(f.lat_deg, f.lon_deg);
      p.alt_m = f.alt_m;
      out.push_back(p);
    }
  } catch (const InputError& e) {
    LOG(WARNING) << "GPS fixes not drawn: " << e.what();
  }
  return out;
}

}  // namespace

std::vector<TileId> ScanTiles(const std::string& dir, int level, int* found_level) {
  const fs::path tiles_dir = fs::path(dir) / "tiles";
  std::error_code ec;
  if (level < 0) {
    for (const auto& entry : fs::directory_iterator(tiles_dir, ec)) {
      const std::string name = entry.path().filename().string();
      if (entry.is_directory() && name.size() > 1 && name[0] == 'L') {
        const int l = std::atoi(name.c_str() + 1);
        if (!fs::is_empty(entry.path()) && (level < 0 || l < level)) level = l;
      }
    }
  }
  if (found_level != nullptr) *found_level = level;
  std::vector<TileId> tiles;
  if (level < 0) return tiles;
  for (const auto& entry : fs::directory_iterator(tiles_dir / ("L" + std::to_string(level)), ec)) {
    if (entry.path().extension() != ".tif") continue;
    int col = 0, row = 0;
    if (std::sscanf(entry.path().stem().c_str(), "%d_%d", &col, &row) == 2) tiles.push_back({level, col, row});
  }
  std::sort(tiles.begin(), tiles.end());
  return tiles;
}

void ReadSessionOverlays(const std::string& dir, int epsg, bool read_gps, SessionData* s) {
  s->keyframes.clear();
  s->gps_fixes.clear();
  s->footprints.clear();
  s->status = SessionStatus();
  std::unique_ptr<MapProjection> map;
  try {
    map = MapProjectionFromEpsg(epsg);
  } catch (const std::invalid_argument& e) {
    LOG(WARNING) << dir << ": tiles in EPSG:" << epsg << " (" << e.what() << "): no overlays";
    return;
  }
  s->keyframes = ReadKeyframes(dir + "/keyframes.csv", *map);
  s->footprints = ReadFootprints(dir + "/footprints.geojson", *map);
  if (read_gps) s->gps_fixes = ReadGpsFixes(dir, *map);
  ReadStatus(dir, s);
}

SessionData LoadSession(const std::string& dir, bool read_gps) {
  SessionData s;
  s.dir = dir;
  s.tiles = ScanTiles(dir, -1, &s.level);
  if (s.tiles.empty()) throw InputError(dir, "no mosaic tile under tiles/L<level>/ (not a session folder?)");
  RasterGrid first;
  ReadGeoRaster(dir + "/tiles/L" + std::to_string(s.level) + "/" + std::to_string(s.tiles[0].col) + "_" +
                    std::to_string(s.tiles[0].row) + ".tif", &first);
  s.epsg = first.epsg;
  s.bounds = s.grid.TileBounds(s.tiles[0]);
  for (const TileId& t : s.tiles) {
    const TileBoundsM b = s.grid.TileBounds(t);
    s.bounds.x_min_m = std::min(s.bounds.x_min_m, b.x_min_m);
    s.bounds.y_min_m = std::min(s.bounds.y_min_m, b.y_min_m);
    s.bounds.x_max_m = std::max(s.bounds.x_max_m, b.x_max_m);
    s.bounds.y_max_m = std::max(s.bounds.y_max_m, b.y_max_m);
  }
  ReadSessionOverlays(dir, s.epsg, read_gps, &s);
  return s;
}

}  // namespace orthofuse
