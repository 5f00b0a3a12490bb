#include "app/pipeline/session_record.h"

#include <nlohmann/json.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <type_traits>

#include "app/pipeline/mapping_pipeline.h"
#include "core/base/io_error.h"
#include "core/geometry/camera_io.h"
#include "core/geometry/geodesy.h"

namespace orthofuse {
namespace {

using Json = nlohmann::ordered_json;

Json Number(double v) { return std::isfinite(v) ? Json(v) : Json(); }

// Writes `text` to path.tmp and renames it onto `path`.
void WriteAtomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw IoError(tmp, "cannot create the file", errno);
    out << text;
    out.flush();
    if (!out) throw IoError(tmp, "write failed", errno);
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw IoError(path, "cannot rename the finished file into place: " + ec.message());
}

}  // namespace

void SessionRecord::OnEvent(const PipelineEvent& event) {
  std::visit(
      [this](const auto& e) {
        using T = std::decay_t<decltype(e)>;
        if constexpr (std::is_same_v<T, FrameEvent>) {
          frames_.push_back(e);
        } else if constexpr (std::is_same_v<T, FootprintEvent>) {
          footprints_[e.keyframe_id] = e;
        } else if constexpr (std::is_same_v<T, MosaicStartedEvent>) {
          origin_known_ = true;
          origin_lat_deg_ = e.origin_lat_deg;
          origin_lon_deg_ = e.origin_lon_deg;
          origin_alt_m_ = e.origin_alt_m;
          epsg_ = e.epsg;
          level_ = e.level;
          gsd_m_ = e.gsd_m;
        } else if constexpr (std::is_same_v<T, TileEvent>) {
          ++tiles_written_;
        } else if constexpr (std::is_same_v<T, WarningEvent>) {
          warnings_.push_back(e.text);
        } else if constexpr (std::is_same_v<T, TimingEvent>) {
          timings_.push_back(e);
        }
      },
      event);
}

void SessionRecord::WriteFramesCsv(const std::string& path) const {
  std::string text = "index,t_v_s,state,map_id\n";
  char buf[96];
  for (const FrameEvent& f : frames_) {
    std::snprintf(buf, sizeof(buf), "%lld,%s,", static_cast<long long>(f.frame_index), FormatSeconds(f.t_v_ns).c_str());
    text += buf;
    text += f.state;  // a fixed word ("tracking", "lost", ...): no quoting needed
    text += "," + std::to_string(f.map_id) + "\n";
  }
  WriteAtomically(path, text);
}

void SessionRecord::WriteFootprints(const std::string& path) const {
  Json features = Json::array();
  if (origin_known_) {
    const LocalEnu enu(Geodetic{origin_lat_deg_, origin_lon_deg_, origin_alt_m_});
    for (const auto& [id, f] : footprints_) {
      if (f.corners_in_enu.size() < 3) continue;  // a corner ray missed the ground
      Json ring = Json::array();
      for (size_t i = 0; i <= f.corners_in_enu.size(); ++i) {  // closed ring
        const Eigen::Vector2d& c = f.corners_in_enu[i % f.corners_in_enu.size()];
        const Geodetic g = enu.Reverse(Eigen::Vector3d(c.x(), c.y(), 0.0));
        ring.push_back({std::round(g.lon_deg * 1e9) / 1e9, std::round(g.lat_deg * 1e9) / 1e9});
      }
      Json feature;
      feature["type"] = "Feature";
      feature["geometry"] = {{"type", "Polygon"}, {"coordinates", Json::array({ring})}};
      feature["properties"] = {{"id", id}, {"t_v_s", NsToSeconds(f.t_v_ns)}, {"order", f.order}, {"map_id", f.map_id}};
      features.push_back(std::move(feature));
    }
  }
  Json root;
  root["type"] = "FeatureCollection";
  root["features"] = std::move(features);
  WriteAtomically(path, root.dump(1, ' ', false, Json::error_handler_t::replace) + "\n");
}

void SessionRecord::WriteCamera(const Camera& camera, const std::string& path) {
  WriteCameraYaml(camera, path);
}

void SessionRecord::WriteStats(const PipelineResult& r, const std::string& path) const {
  Json o;
  o["format"] = "orthofuse-stats-1";
  o["frames"] = r.frames;
  std::map<std::string, int64_t> states;
  for (const FrameEvent& f : frames_) ++states[f.state];
  o["frames_by_state"] = states;
  int maps = 0;
  for (const FrameEvent& f : frames_) maps = std::max(maps, f.map_id + 1);
  o["maps"] = maps;
  o["keyframes"] = r.keyframes;
  o["keyframes_in_mosaic"] = r.keyframes_in_mosaic;
  o["keyframes_redundant"] = r.redundant;
  o["footprints"] = footprints_.size();
  o["tiles"] = r.tiles;
  o["tile_writes"] = tiles_written_;
  o["georeferenced"] = r.georeferenced;
  o["no_georeference_reason"] = r.georeferenced ? Json() : Json(r.no_georeference_reason);
  if (r.georeferenced) {
    o["t_vg_s"] = Number(r.georeference.t_vg_s);
    o["t_vg_sigma_s"] = r.georeference.t_vg_observable ? Number(r.georeference.t_vg_sigma_s) : Json();
    o["residual_rms_m"] = Number(r.georeference.residual_rms_m);
  }
  if (origin_known_) {
    o["mosaic"] = {{"epsg", epsg_}, {"level", level_}, {"gsd_m", Number(gsd_m_)}};
  }
  o["frames_per_s"] = Number(r.slam_s > 0 ? r.frames / r.slam_s : NAN);
  Json timings = Json::object();
  for (const TimingEvent& t : timings_) timings[t.stage] = Number(t.seconds);
  timings["slam"] = Number(r.slam_s);
  timings["back end (flight)"] = Number(r.backend_busy_s);
  timings["final pass"] = Number(r.final_pass_s);
  timings["total"] = Number(r.wall_s);
  o["timings_s"] = std::move(timings);
  o["slam"] = r.slam_report;
  o["warnings"] = warnings_;
  WriteAtomically(path, o.dump(2, ' ', false, Json::error_handler_t::replace) + "\n");
}

}  // namespace orthofuse
