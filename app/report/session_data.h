#pragma once

// What a session folder holds, read for the report (app/report/report.h) and the viewer:
// stats.json, sync.json, eval.json (nlohmann::json, null when absent), camera.yaml, keyframes.csv,
// frames.csv, footprints.geojson, track.geojson, and the tiles under tiles/L<l>/. Every file is
// optional: what is missing stays empty and is named in `missing`; a file that is there but
// broken throws InputError naming the file (and line or key). Single-threaded; no state.
//
//   SessionData s = ReadSessionData("/tmp/session");
//   if (s.sync.is_object()) double t_vg = s.sync.value("t_vg_s", 0.0);

#include <nlohmann/json.hpp>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace orthofuse {

// A row of keyframes.csv: video time (s), camera centre (WGS84 degrees, ellipsoidal metres).
struct KeyframeRow {
  double t_v_s = 0;
  double lat_deg = 0, lon_deg = 0, alt_m = 0;
};

// A row of frames.csv (`index,t_v_s,state,map_id[,reproj_px]`).
struct FrameRow {
  int64_t index = 0;
  double t_v_s = 0;
  std::string state;     // the SLAM's tracking state, e.g. "tracking", "lost", "initialising"
  int map_id = 0;
  double reproj_px = -1;  // mean reprojection error of the frame's tracked points, px (< 0: not given)
};

// A footprint of footprints.geojson: the outer ring (lon, lat degrees) and its properties.
struct FootprintRow {
  int64_t id = 0;
  double t_v_s = 0;
  int order = 0;
  int map_id = 0;
  std::vector<std::pair<double, double>> ring_lon_lat;
};

// A GPS fix of track.geojson (kind "gps_fix").
struct FixRow {
  double t_g_s = 0;
  double lat_deg = 0, lon_deg = 0;
  bool used = true;
  double residual_m = -1;  // < 0: unknown
};

// The tiles of one level: count and bytes on disk.
struct TileLevelStats {
  int64_t count = 0;
  int64_t bytes = 0;
  int64_t min_bytes = 0, max_bytes = 0;
};

struct SessionData {
  std::string dir;
  nlohmann::json stats, sync, eval;      // null when the file is absent
  std::vector<KeyframeRow> keyframes;
  std::vector<FrameRow> frames;
  std::vector<FootprintRow> footprints;
  std::vector<FixRow> fixes;             // from track.geojson
  std::string camera_text;               // camera.yaml in one line ("" when absent), e.g.
                                         // "brown 1920 x 1080 px, fx 1400.0 fy 1400.0 px, cx 960.0 cy 540.0"
  nlohmann::json track_geojson, footprints_geojson;  // as read (for the viewer); null when absent
  std::map<int, TileLevelStats> tiles;   // by level
  bool has_vrt = false, has_cog = false, has_dsm = false, has_ply = false;
  std::vector<int> xyz_zooms;            // zoom folders under xyz/, ascending
  std::string xyz_ext = "png";           // the web tiles' extension ("png" or "webp")
  std::vector<std::string> missing;      // session files not found, e.g. "frames.csv"
};

// Reads `dir`. Throws InputError naming `dir` when it is not a folder, or naming a file
// (line, key) when it is broken.
SessionData ReadSessionData(const std::string& dir);

// A JSON value at a '/'-separated path ("timing_s/slam"), or `fallback` when any step is
// missing or not of type T.
template <typename T>
T JsonAt(const nlohmann::json& j, const std::string& path, T fallback) {
  const nlohmann::json* node = &j;
  size_t start = 0;
  while (start <= path.size()) {
    const size_t slash = path.find('/', start);
    const std::string key = path.substr(start, slash == std::string::npos ? std::string::npos : slash - start);
    if (!node->is_object() || !node->contains(key)) return fallback;
    node = &(*node)[key];
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  try {
    return node->get<T>();
  } catch (const nlohmann::json::exception&) {
    return fallback;
  }
}

}  // namespace orthofuse
