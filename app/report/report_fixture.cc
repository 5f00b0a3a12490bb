#include "app/report/report_fixture.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "blender/session_products.h"
#include "blender/tile_grid.h"
#include "blender/tile_writer.h"

namespace orthofuse::testing {
namespace {

using nlohmann::json;

void Write(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

// 3 × 2 tiles at level 3 from the origin's tile eastwards and one row south: red, green, blue columns.
void WriteTiles(const std::string& dir, const LocalEnu& enu) {
  const UtmProjection utm = UtmProjection::FromEpsg(kFixtureEpsg);
  const Geodetic o = enu.origin();
  const Eigen::Vector2d en = utm.Forward(o.lat_deg, o.lon_deg);
  const TileGrid grid;
  const TileId t0 = grid.TileOf(3, en.x(), en.y());
  TileWriter writer(dir, kFixtureEpsg, grid);
  const cv::Scalar colours[3] = {{0, 0, 255, 255}, {0, 200, 0, 255}, {255, 0, 0, 255}};  // BGRA
  for (int c = 0; c < 3; ++c) {
    for (int r = -1; r <= 0; ++r) {
      cv::Mat bgra(256, 256, CV_8UC4, colours[c]);
      cv::circle(bgra, cv::Point(128, 128), 20, cv::Scalar(255, 255, 255, 255), -1);
      writer.WriteTile(TileId{3, t0.col + c, t0.row + r}, bgra);
    }
  }
  writer.UpdateVrt();
}

Eigen::Vector3d TrackAt(double t_v_s) { return Eigen::Vector3d(6.0 * t_v_s, 0.0, 0.0); }

void WriteCsvs(const std::string& dir, const LocalEnu& enu) {
  std::string k = "time,lat,lon,alt,qw,qx,qy,qz\n";
  char line[256];
  for (int i = 0; i < kFixtureKeyframes; ++i) {
    const Geodetic g = enu.Reverse(TrackAt(i));
    std::snprintf(line, sizeof(line), "%.3f,%.9f,%.9f,%.3f,0,1,0,0\n", static_cast<double>(i), g.lat_deg, g.lon_deg, g.alt_m);
    k += line;
  }
  Write(dir + "/keyframes.csv", k);
  std::string f = "index,t_v_s,state,map_id\n";
  for (int i = 0; i < kFixtureFrames; ++i) {
    const char* state = i < 8 ? "initialising" : i < 200 ? "tracking" : i < 215 ? "lost" : i < 225 ? "initialising" : "tracking";
    std::snprintf(line, sizeof(line), "%d,%.2f,%s,%d\n", i, 0.1 * i, state, i < 215 ? 0 : 1);
    f += line;
  }
  Write(dir + "/frames.csv", f);
}

void WriteGeoJson(const std::string& dir, const LocalEnu& enu) {
  std::vector<TrackKeyframe> kfs;
  std::vector<FootprintRecord> fps;
  for (int i = 0; i < kFixtureKeyframes; ++i) {
    const Eigen::Vector3d p = TrackAt(i);
    kfs.push_back({i, static_cast<double>(i), 0, p});
    fps.push_back({i, static_cast<double>(i), i, 0,
                   {{p.x() - 20, p.y() - 15, -100}, {p.x() + 20, p.y() - 15, -100}, {p.x() + 20, p.y() + 15, -100},
                    {p.x() - 20, p.y() + 15, -100}}});
  }
  std::vector<TrackFix> fixes;
  for (int i = 0; i <= 5 * (kFixtureKeyframes - 1); ++i) {
    const double t_v = 0.2 * i;
    const bool used = i % 10 != 5;
    const Eigen::Vector3d p = TrackAt(t_v) + Eigen::Vector3d(0, used ? kFixtureFixOffsetM : 8.0, 0);
    fixes.push_back({t_v + kFixtureTvgS, p, used, used ? kFixtureFixOffsetM : -1.0});
  }
  WriteTrackGeoJson(kfs, fixes, enu, dir + "/track.geojson");
  WriteFootprintsGeoJson(fps, enu, dir + "/footprints.geojson");
  std::vector<Eigen::Vector3d> points;
  for (int x = -20; x <= 254; x += 1) {
    for (int y = -15; y <= 15; y += 1) points.emplace_back(x, y, -100.0 + 0.05 * x);
  }
  DsmOptions dsm;
  dsm.cell_m = 2.0;
  WriteDsm(points, enu, kFixtureEpsg, dsm, dir + "/dsm.tif");
}

void WriteJsons(const std::string& dir, bool with_eval) {
  json history = json::array();
  const double t[5] = {2.4, 2.3, 2.26, 2.251, kFixtureTvgS}, sigma[5] = {0.1, 0.05, 0.02, 0.01, 0.005};
  const int used[5] = {10, 15, 20, 30, 40};
  for (int i = 0; i < 5; ++i) {
    history.push_back({{"valid", true}, {"version", i + 1}, {"t_vg_s", t[i]}, {"t_vg_sigma_s", sigma[i]},
                       {"keyframes_used", used[i]}, {"t_vg_observable", true}});
  }
  const json sim = {{"scale", 1.02}, {"rotation_wxyz", {1, 0, 0, 0}}, {"yaw_pitch_roll_deg", {12.5, 0.1, -0.2}},
                    {"translation_m", {1.0, 2.0, 3.0}}};
  const json sync = {{"format", "orthofuse-sync-1"}, {"enu_origin", {{"lat_deg", kFixtureOrigin.lat_deg}, {"lon_deg", kFixtureOrigin.lon_deg}, {"alt_m", kFixtureOrigin.alt_m}}},
                     {"fixes_total", 196}, {"outages", json::array({json::array({1003.4, 1005.4})})},
                     {"valid", true}, {"status", "converged"}, {"t_vg_s", kFixtureTvgS}, {"t_vg_sigma_s", 0.005},
                     {"t_vg_observable", true}, {"residual_rms_m", 1.5}, {"vertical", "gps"}, {"keyframes_used", 40},
                     {"keyframes_total", 40}, {"fixes_used", 176}, {"fixes_rejected", 20},
                     {"enu_from_local", {{"0", sim}, {"1", sim}}}, {"history", history}};
  Write(dir + "/sync.json", sync.dump(2));
  // stats.json as the pipeline writes it (app/pipeline/session_record.cc, orthofuse-stats-1).
  const json stats = {{"format", "orthofuse-stats-1"}, {"frames", 400},
                      {"frames_by_state", {{"initialising", 18}, {"lost", 15}, {"tracking", 367}}}, {"maps", 2},
                      {"keyframes", 43}, {"keyframes_in_mosaic", 40}, {"keyframes_redundant", 3}, {"footprints", 40},
                      {"tiles", kFixtureTiles}, {"tile_writes", 9}, {"georeferenced", true},
                      {"no_georeference_reason", nullptr}, {"t_vg_s", kFixtureTvgS}, {"t_vg_sigma_s", 0.005},
                      {"residual_rms_m", 1.5}, {"mosaic", {{"epsg", kFixtureEpsg}, {"level", 3}, {"gsd_m", 0.4}}},
                      {"frames_per_s", 50.0},
                      {"timings_s", {{"slam", 8.0}, {"back end (flight)", 3.0}, {"final pass", 1.5}, {"total", 12.5}}},
                      {"slam", "400 frames, 43 keyframes, 2 maps"},
                      {"warnings", {"GPS outage of 2.0 s at 1003.4 s"}}};
  Write(dir + "/stats.json", stats.dump(2));
  if (with_eval) {
    const json eval = {{"mosaic", {{"abs_shift_m", 0.31}, {"psnr_db", 24.2}, {"seam_ratio", 1.1}}},
                       {"sync", {{"t_vg_error_s", 0.0012}}}, {"trajectory", {{"ate_rmse_m", 0.4}}}};
    Write(dir + "/eval.json", eval.dump(2));
  }
}

}  // namespace

std::string WriteFixtureSession(const std::string& dir, bool with_eval) {
  const LocalEnu enu(kFixtureOrigin);
  WriteTiles(dir, enu);
  WriteCsvs(dir, enu);
  WriteGeoJson(dir, enu);
  WriteJsons(dir, with_eval);
  return dir;
}

}  // namespace orthofuse::testing
