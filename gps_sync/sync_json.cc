#include "gps_sync/sync_json.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace orthofuse {
namespace {

std::string Bool(bool b) { return b ? "true" : "false"; }

// Yaw, pitch, roll (degrees) with R = Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Vector3d YawPitchRollDeg(const Eigen::Quaterniond& q) {
  const Eigen::Matrix3d r = q.normalized().toRotationMatrix();
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  return Eigen::Vector3d(yaw, pitch, roll) * (180.0 / M_PI);
}

std::string SimJson(const Sim3d& s, const std::string& indent) {
  const Eigen::Quaterniond q = s.rotation.normalized();
  const Eigen::Vector3d ypr = YawPitchRollDeg(q);
  std::ostringstream o;
  o << "{\n"
    << indent << "  \"scale\": " << JsonNumber(s.scale) << ",\n"
    << indent << "  \"rotation_wxyz\": [" << JsonNumber(q.w()) << ", " << JsonNumber(q.x())
    << ", " << JsonNumber(q.y()) << ", " << JsonNumber(q.z()) << "],\n"
    << indent << "  \"yaw_pitch_roll_deg\": [" << JsonNumber(ypr[0]) << ", "
    << JsonNumber(ypr[1]) << ", " << JsonNumber(ypr[2]) << "],\n"
    << indent << "  \"translation_m\": [" << JsonNumber(s.translation[0]) << ", "
    << JsonNumber(s.translation[1]) << ", " << JsonNumber(s.translation[2]) << "]\n"
    << indent << "}";
  return o.str();
}

// The fields every estimate has; `indent` before each line.
std::string GeorefFields(const Georeference& g, const std::string& indent) {
  std::ostringstream o;
  o << indent << "\"valid\": " << Bool(g.valid) << ",\n"
    << indent << "\"version\": " << g.version << ",\n"
    << indent << "\"published\": " << Bool(g.published) << ",\n"
    << indent << "\"status\": " << JsonString(g.status) << ",\n"
    << indent << "\"t_vg_s\": " << JsonNumber(g.t_vg_s) << ",\n"
    << indent << "\"t_vg_sigma_s\": "
    << (g.t_vg_observable ? JsonNumber(g.t_vg_sigma_s) : std::string("null")) << ",\n"
    << indent << "\"t_vg_observable\": " << Bool(g.t_vg_observable) << ",\n"
    << indent << "\"t_vg_known\": " << Bool(g.t_vg_known) << ",\n"
    << indent << "\"t_vg_vif\": " << JsonNumber(g.t_vg_vif) << ",\n"
    << indent << "\"residual_rms_m\": " << JsonNumber(g.residual_rms_m) << ",\n"
    << indent << "\"vertical\": " << JsonString(g.vertical) << ",\n"
    << indent << "\"keyframes_used\": " << g.keyframes_used << ",\n"
    << indent << "\"keyframes_total\": " << g.keyframes_total << ",\n"
    << indent << "\"fixes_used\": " << g.fixes_used << ",\n"
    << indent << "\"fixes_rejected\": " << g.fixes_rejected << ",\n"
    << indent << "\"map_change_m\": " << JsonNumber(g.map_change_m) << ",\n"
    << indent << "\"search_s\": " << JsonNumber(g.search_s) << ",\n"
    << indent << "\"ambiguous\": " << Bool(g.ambiguous) << ",\n"
    << indent << "\"enu_from_local\": {";
  bool first = true;
  for (const auto& [map_id, sim] : g.enu_from_local) {
    o << (first ? "\n" : ",\n") << indent << "  \"" << map_id << "\": " << SimJson(sim, indent + "  ");
    first = false;
  }
  o << (first ? "}" : "\n" + indent + "}");
  return o.str();
}

}  // namespace

std::string JsonString(const std::string& text) {
  std::string out = "\"";
  for (const char ch : text) {
    const unsigned char c = static_cast<unsigned char>(ch);
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      default:
        if (c < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof(buf), "\\u%04x", c);
          out += buf;
        } else {
          out += ch;  // UTF-8 bytes pass through
        }
    }
  }
  return out + "\"";
}

std::string JsonNumber(double value) {
  if (!std::isfinite(value)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.17g", value);
  return buf;
}

std::string SyncJson(const TimeSync& sync) {
  const Georeference& g = sync.published();
  const Geodetic& origin = sync.enu_origin();
  std::ostringstream o;
  o << "{\n"
    << "  \"format\": \"orthofuse-sync-1\",\n"
    << "  \"convention\": \"t_g = t_v + t_vg; p_in_enu = scale * R * p_in_local + t\",\n"
    << "  \"enu_origin\": {\"lat_deg\": " << JsonNumber(origin.lat_deg)
    << ", \"lon_deg\": " << JsonNumber(origin.lon_deg) << ", \"alt_m\": "
    << JsonNumber(origin.alt_m) << "},\n"
    << "  \"search_center_s\": " << JsonNumber(sync.search_center_s()) << ",\n"
    << "  \"search_window_s\": " << JsonNumber(sync.options().search_window_s) << ",\n"
    << "  \"coarse\": " << JsonString(sync.options().WindowSearch() ? "window" : sync.options().t_vg_hint_s ? "hint" : "auto") << ",\n"
    << "  \"search_seconds_total\": " << JsonNumber(sync.search_seconds()) << ",\n"
    << "  \"fixes_total\": " << sync.track().samples().size() << ",\n"
    << "  \"outages\": [";
  const auto outages = sync.track().Outages();
  for (size_t i = 0; i < outages.size(); ++i) {
    o << (i ? ", " : "") << "[" << FormatSeconds(outages[i].first) << ", "
      << FormatSeconds(outages[i].second) << "]";
  }
  o << "],\n" << GeorefFields(g, "  ") << ",\n  \"history\": [";
  const auto& history = sync.history();
  for (size_t i = 0; i < history.size(); ++i) {
    o << (i ? ",\n" : "\n") << "    {\n" << GeorefFields(history[i], "      ") << "\n    }";
  }
  o << (history.empty() ? "]\n" : "\n  ]\n") << "}\n";
  return o.str();
}

}  // namespace orthofuse
