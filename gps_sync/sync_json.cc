#include "gps_sync/sync_json.h"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

namespace orthofuse {
namespace {

using Json = nlohmann::ordered_json;

// A number, or null when not finite.
Json Number(double v) { return std::isfinite(v) ? Json(v) : Json(); }

// Yaw, pitch, roll (degrees) with R = Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Vector3d YawPitchRollDeg(const Eigen::Quaterniond& q) {
  const Eigen::Matrix3d r = q.normalized().toRotationMatrix();
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  return Eigen::Vector3d(yaw, pitch, roll) * (180.0 / M_PI);
}

Json SimJson(const Sim3d& s) {
  const Eigen::Quaterniond q = s.rotation.normalized();
  const Eigen::Vector3d ypr = YawPitchRollDeg(q);
  Json o;
  o["scale"] = Number(s.scale);
  o["rotation_wxyz"] = {Number(q.w()), Number(q.x()), Number(q.y()), Number(q.z())};
  o["yaw_pitch_roll_deg"] = {Number(ypr[0]), Number(ypr[1]), Number(ypr[2])};
  o["translation_m"] = {Number(s.translation[0]), Number(s.translation[1]), Number(s.translation[2])};
  return o;
}

// The fields every estimate has, added to `o`.
void GeorefFields(const Georeference& g, Json* o) {
  Json& j = *o;
  j["valid"] = g.valid;
  j["version"] = g.version;
  j["published"] = g.published;
  j["status"] = g.status;
  j["t_vg_s"] = Number(g.t_vg_s);
  j["t_vg_sigma_s"] = g.t_vg_observable ? Number(g.t_vg_sigma_s) : Json();
  j["t_vg_observable"] = g.t_vg_observable;
  j["t_vg_known"] = g.t_vg_known;
  j["t_vg_vif"] = Number(g.t_vg_vif);
  j["residual_rms_m"] = Number(g.residual_rms_m);
  j["vertical"] = g.vertical;
  j["keyframes_used"] = g.keyframes_used;
  j["keyframes_total"] = g.keyframes_total;
  j["fixes_used"] = g.fixes_used;
  j["fixes_rejected"] = g.fixes_rejected;
  j["map_change_m"] = Number(g.map_change_m);
  Json maps = Json::object();
  for (const auto& [map_id, sim] : g.enu_from_local) maps[std::to_string(map_id)] = SimJson(sim);
  j["enu_from_local"] = std::move(maps);
}

}  // namespace

std::string SyncJson(const TimeSync& sync) {
  const Georeference& g = sync.published();
  const Geodetic& origin = sync.enu_origin();
  Json o;
  o["format"] = "orthofuse-sync-1";
  o["convention"] = "t_g = t_v + t_vg; p_in_enu = scale * R * p_in_local + t";
  o["enu_origin"] = {{"lat_deg", Number(origin.lat_deg)},
                     {"lon_deg", Number(origin.lon_deg)},
                     {"alt_m", Number(origin.alt_m)}};
  o["search_center_s"] = Number(sync.search_center_s());
  o["search_window_s"] = Number(sync.options().search_window_s);
  o["fixes_total"] = sync.track().samples().size();
  Json outages = Json::array();
  for (const auto& [begin, end] : sync.track().Outages()) {
    outages.push_back({NsToSeconds(begin), NsToSeconds(end)});
  }
  o["outages"] = std::move(outages);
  GeorefFields(g, &o);
  Json history = Json::array();
  for (const Georeference& h : sync.history()) {
    Json e;
    GeorefFields(h, &e);
    history.push_back(std::move(e));
  }
  o["history"] = std::move(history);
  return o.dump(2, ' ', false, Json::error_handler_t::replace) + "\n";
}

}  // namespace orthofuse
