#include "app/pipeline/session_outputs.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <tuple>
#include <unordered_set>

#include "app/report/report_page.h"
#include "core/base/input_error.h"
#include "core/base/time.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Automatic DSM cell: the smallest of 1, 1.5, 2, 3, 4, 5, 8, 10, 15, 20 m at which at least half
// of the cells holding a point hold `min_points` (their median is then a median, not the mean
// of two: on a hilly simulated flight, 2 m cells gave 1.13 m RMSE against the truth with 2
// points a cell and 0.55 m with 3).
double AutoDsmCell(const std::vector<Eigen::Vector3d>& points, int min_points) {
  for (const double cell : {1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 8.0, 10.0, 15.0}) {
    std::map<std::pair<int64_t, int64_t>, int> counts;
    for (const Eigen::Vector3d& p : points) {
      ++counts[{static_cast<int64_t>(std::floor(p.x() / cell)), static_cast<int64_t>(std::floor(p.y() / cell))}];
    }
    size_t full = 0;
    for (const auto& [key, n] : counts) full += n >= min_points ? 1 : 0;
    if (!counts.empty() && 2 * full >= counts.size()) return cell;
  }
  return 20.0;
}

}  // namespace

int FillTrackResiduals(const std::vector<TrackKeyframe>& keyframes, double t_vg_s, double max_gap_s,
                       std::vector<TrackFix>* fixes) {
  if (!std::isfinite(t_vg_s)) return 0;
  std::map<int, std::vector<const TrackKeyframe*>> by_map;
  for (const TrackKeyframe& k : keyframes) by_map[k.map_id].push_back(&k);
  for (auto& [id, list] : by_map) {
    std::sort(list.begin(), list.end(), [](const auto* a, const auto* b) { return a->t_v_s < b->t_v_s; });
  }
  int filled = 0;
  for (TrackFix& r : *fixes) {
    if (r.residual_m >= 0) continue;
    const double t = r.t_g_s - t_vg_s;
    for (const auto& [id, list] : by_map) {
      auto it = std::upper_bound(list.begin(), list.end(), t, [](double v, const TrackKeyframe* k) { return v < k->t_v_s; });
      if (it == list.end() && t == list.back()->t_v_s) --it;  // at the last keyframe exactly
      if (it != list.begin() && std::abs((*(it - 1))->t_v_s - t) <= 1e-3) {  // a keyframe at the fix (photos)
        r.residual_m = (r.p_in_enu - (*(it - 1))->p_in_enu).head<2>().norm();
        ++filled;
        break;
      }
      if (it == list.begin() || it == list.end()) continue;
      const TrackKeyframe& a = **(it - 1);
      const TrackKeyframe& b = **it;
      if (b.t_v_s - a.t_v_s > max_gap_s) continue;
      const double u = b.t_v_s > a.t_v_s ? (t - a.t_v_s) / (b.t_v_s - a.t_v_s) : 0.0;
      const Eigen::Vector3d track = a.p_in_enu + u * (b.p_in_enu - a.p_in_enu);
      r.residual_m = (r.p_in_enu - track).head<2>().norm();
      ++filled;
      break;
    }
  }
  return filled;
}

std::vector<Eigen::Vector3d> MergePoints(const std::vector<Eigen::Vector3d>& points, double voxel_m) {
  struct Hash {
    size_t operator()(const std::tuple<int64_t, int64_t, int64_t>& k) const {
      return std::hash<int64_t>()(std::get<0>(k) * 73856093 ^ std::get<1>(k) * 19349663 ^ std::get<2>(k) * 83492791);
    }
  };
  std::unordered_set<std::tuple<int64_t, int64_t, int64_t>, Hash> seen;
  std::vector<Eigen::Vector3d> out;
  const double v = voxel_m > 0 ? voxel_m : 0.5;
  for (const Eigen::Vector3d& p : points) {
    if (!p.allFinite()) continue;
    const auto key = std::make_tuple(static_cast<int64_t>(std::floor(p.x() / v)), static_cast<int64_t>(std::floor(p.y() / v)),
                                     static_cast<int64_t>(std::floor(p.z() / v)));
    if (seen.insert(key).second) out.push_back(p);
  }
  return out;
}

void UpdateStatsJson(const std::string& dir, const std::string& key, const json& value) {
  const std::string path = dir + "/stats.json";
  json stats = json::object();
  std::error_code ec;
  if (fs::is_regular_file(path, ec)) {
    std::ifstream in(path);
    std::ostringstream text;
    text << in.rdbuf();
    try {
      stats = json::parse(text.str());
    } catch (const json::parse_error& e) {
      throw InputError(InputLocation{path, 0, static_cast<int64_t>(e.byte)}, std::string("not JSON: ") + e.what());
    }
    if (!stats.is_object()) throw InputError(path, "not a JSON object");
  }
  if (stats[key].is_object() && value.is_object()) stats[key].update(value);
  else stats[key] = value;
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << stats.dump(2) << "\n";
    if (!out) throw InputError(path, "write failed");
  }
  fs::rename(tmp, path, ec);
  if (ec) throw InputError(path, "cannot move into place: " + ec.message());
}

SessionOutputsSummary WriteSessionOutputs(const SessionOutputsInput& in, const std::string& dir) {
  SessionOutputsSummary s;
  auto attempt = [&](const char* name, auto&& write) {
    try {
      write();
      s.written.push_back(name);
    } catch (const std::exception& e) {
      s.warnings.push_back(std::string(name) + ": " + e.what());
      LOG(WARNING) << name << " not written: " << e.what();
    }
  };
  std::vector<TrackFix> fixes = in.fixes;
  FillTrackResiduals(in.keyframes, in.t_vg_s, in.max_gap_s, &fixes);
  attempt("track.geojson", [&] {
    WriteTrackGeoJson(in.keyframes, fixes, in.enu, dir + "/track.geojson");
    int with_residual = 0, used = 0;
    for (const TrackFix& f : fixes) {
      with_residual += f.residual_m >= 0 ? 1 : 0;
      used += f.used ? 1 : 0;
    }
    s.stats["track"] = {{"keyframes", in.keyframes.size()}, {"fixes", fixes.size()}, {"fixes_with_residual", with_residual},
                        {"fixes_used", used}};
  });
  const std::vector<Eigen::Vector3d> points = MergePoints(in.points_in_enu, in.point_voxel_m);
  attempt("dsm.tif", [&] {
    DsmOptions options;
    options.cell_m = in.dsm_cell_m > 0 ? in.dsm_cell_m : AutoDsmCell(points, options.min_points);
    const DsmSummary d = WriteDsm(points, in.enu, in.epsg, options, dir + "/dsm.tif");
    s.stats["dsm"] = {{"cell_m", d.cell_m}, {"width_px", d.width_px}, {"height_px", d.height_px}, {"epsg", d.epsg},
                      {"points_used", d.points_used}, {"cells_known", d.cells_known},
                      {"height_min_m", d.height_min_m}, {"height_max_m", d.height_max_m},
                      {"min_points_per_cell", options.min_points}, {"nodata", options.nodata},
                      {"height", "ellipsoidal (WGS84), metres"},
                      {"resolution", FormatValue(d.cell_m, 1, "m") + " cells"}};
  });
  attempt("points.ply", [&] {
    std::vector<std::array<uint8_t, 3>> colours;
    std::string coloured = "none (grey)";
    if (fs::is_regular_file(dir + "/mosaic.vrt")) {
      try {
        colours = SampleRasterColours(dir + "/mosaic.vrt", points, in.enu, {200, 200, 200});
        coloured = "mosaic.vrt";
      } catch (const std::exception& e) {
        s.warnings.push_back(std::string("points.ply: not coloured: ") + e.what());
      }
    }
    const PlySummary p = WritePointsPly(points, colours, in.enu, in.epsg, dir + "/points.ply");
    s.stats["points"] = {{"count", p.points}, {"observations", in.points_in_enu.size()}, {"voxel_m", in.point_voxel_m},
                         {"epsg", p.epsg}, {"offset_e_m", p.offset_e_m}, {"offset_n_m", p.offset_n_m},
                         {"colour", coloured}};
  });
  s.stats["written"] = s.written;
  s.stats["warnings"] = s.warnings;
  try {
    UpdateStatsJson(dir, "products", s.stats);
  } catch (const std::exception& e) {
    s.warnings.push_back(e.what());
  }
  return s;
}

}  // namespace orthofuse
