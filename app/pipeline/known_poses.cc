// `orthofuse map`: known poses → ortho-rectified keyframes → multiband tiles → GeoTIFFs.
#include "app/pipeline/known_poses.h"

#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>

#include <glog/logging.h>
#include <opencv2/imgproc.hpp>

#include "app/pipeline/session_files.h"
#include "blender/height_grid_io.h"
#include "blender/mosaic_export.h"
#include "blender/mosaic_session.h"
#include "app/eval/raster_eval_metrics.h"
#include "app/eval/trajectory_eval.h"
#include "blender/tile_grid.h"
#include "core/geometry/camera_io.h"
#include "core/base/config.h"
#include "core/sources/frame_source.h"
#include "core/base/median.h"
#include "core/sources/npu_dataset.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Where the poses, the camera, the ENU origin and the ground come from.
struct PosedInput {
  std::map<TimestampNs, Rigid3d> world_from_cam;  // ENU, by frame time (video clock)
  Camera camera;
  Geodetic origin;
  GroundPlane plane;
  std::string kind;
};

PosedInput LoadPosedInput(const std::string& path) {
  PosedInput in;
  std::error_code ec;
  if (fs::exists(fs::path(path) / "config.cfg", ec) && fs::exists(fs::path(path) / "trajectory.txt", ec)) {
    InputReport report;
    report.file = path + "/config.cfg";
    const NpuConfig cfg = ReadNpuConfig(report.file, &report);
    for (const TimedPose& p : ReadNpuTrajectory(cfg.trajectory_file, &report)) in.world_from_cam[p.t_ns] = p.world_from_cam;
    in.camera = Camera::Pinhole(cfg.width, cfg.height, cfg.fx, cfg.fy, cfg.cx, cfg.cy);
    in.origin = Geodetic{cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_alt_m};
    if (cfg.has_plane) in.plane = GroundPlane::FromPose(cfg.plane);
    in.kind = "NPU dataset (trajectory.txt, config.cfg Plane)";
    return in;
  }
  const fs::path truth = fs::path(path) / "truth";
  if (fs::exists(truth / "poses.csv", ec) && fs::exists(truth / "scenario.yaml", ec)) {
    for (const TruthPoseRow& row : ReadTruthPosesCsv((truth / "poses.csv").string()))
      in.world_from_cam[row.pose.t_ns] = row.pose.world_from_cam;
    const ConfigNode world = ConfigNode::LoadFile((truth / "scenario.yaml").string()).Section("world");
    world.Get("origin_lat_deg", &in.origin.lat_deg);
    world.Get("origin_lon_deg", &in.origin.lon_deg);
    world.Get("origin_alt_m", &in.origin.alt_m);
    in.camera = LoadCameraYaml((fs::path(path) / "camera.yaml").string());
    in.kind = "simulated flight (truth/poses.csv, flat ground)";
    return in;
  }
  throw InputError(path, "map needs poses: an NPU dataset (config.cfg + trajectory.txt) or a "
                         "simulated flight (truth/poses.csv + truth/scenario.yaml)");
}

double MedianNadirGsd(const PosedInput& in) {
  std::vector<double> gsd;
  const double f = 0.5 * (in.camera.fx() + in.camera.fy());
  for (const auto& [t, pose] : in.world_from_cam) {
    const double h = in.plane.normal_in_enu.dot(pose.translation - in.plane.point_in_enu);
    if (h > 0) gsd.push_back(h / f);
  }
  if (gsd.empty()) throw InputError("poses", "no pose is above the ground plane");
  std::nth_element(gsd.begin(), gsd.begin() + gsd.size() / 2, gsd.end());
  return gsd[gsd.size() / 2];
}

// How far keyframe b's rectified image is shifted against a's where they overlap, mosaic px
// (phase correlation refined by Lucas-Kanade). False when the overlap is too small.
bool PairShift(const OrthoPatch& a, const OrthoPatch& b, double* shift_px) {
  const cv::Rect ra(a.offset_px, a.bgr.size()), rb(b.offset_px, b.bgr.size());
  const cv::Rect both = ra & rb;
  if (both.width < 64 || both.height < 64) return false;
  cv::Mat ga, gb;
  cv::cvtColor(a.bgr(both - ra.tl()), ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b.bgr(both - rb.tl()), gb, cv::COLOR_BGR2GRAY);
  ga.convertTo(ga, CV_32F);
  gb.convertTo(gb, CV_32F);
  const cv::Mat mask = a.valid(both - ra.tl()) & b.valid(both - rb.tl());
  if (cv::countNonZero(mask) < 64 * 64) return false;
  double response = 0;
  const cv::Point2d d = MaskedPhaseShift(ga, gb, mask, 512, &response);
  *shift_px = std::hypot(d.x, d.y);
  return response > 0.02;
}

}  // namespace

int RunMap(const MapArgs& args, const AppConfig& config) {
  const auto t0 = Clock::now();
  std::error_code ec;
  if (fs::exists(args.out_dir, ec) && !fs::is_empty(args.out_dir, ec) && !args.force) {
    throw InputError(args.out_dir, "the session folder is not empty (use --force to write into it)");
  }
  fs::create_directories(args.out_dir, ec);
  PosedInput in = LoadPosedInput(args.input);
  if (!config.camera.profile.empty()) in.camera = LoadCameraYaml(ResolveCameraProfile(config.camera.profile));
  const LocalEnu enu(in.origin);
  const int epsg = config.map.Epsg() != 0 ? config.map.Epsg()
                                          : UtmProjection::ForFirstFix(in.origin.lat_deg, in.origin.lon_deg).epsg();
  const UtmProjection utm = UtmProjection::FromEpsg(epsg);
  const TileGrid grid;
  const int level = grid.LevelForGsd(args.gsd_m > 0 ? args.gsd_m : MedianNadirGsd(in));
  MosaicSession::Options session_options = config.blender;
  session_options.level = level;
  session_options.enable_reblend = false;     // poses are final: keep nothing for re-blend
  session_options.flush_every_keyframes = 0;  // flushed below, with the progress line
  const HeightGrid ground = args.dem_path.empty() ? HeightGrid(in.plane) : HeightGridFromDem(args.dem_path, enu, in.plane);
  if (!args.dem_path.empty()) std::cout << "map: ground from " << args.dem_path << ": " << ground.BriefReport() << "\n";
  MosaicSession session(args.out_dir, in.camera, enu, epsg, grid, ground, session_options);
  const MapPixelGrid& pixels = session.pixels();
  std::cout << "map: " << in.kind << ", " << in.world_from_cam.size() << " poses, " << utm.Name()
            << ", level " << level << " (" << pixels.gsd_m << " m/px), " << config.blender.num_bands << " bands\n";

  std::unique_ptr<FrameSource> source = OpenFrameSource(args.input, config.frames);
  const int64_t total = source->Info().frame_count;
  std::map<std::string, int> rejected;
  std::vector<std::pair<TimestampNs, Rigid3d>> used;
  std::vector<double> blend_ms, frame_ms;
  OrthoPatch previous;                // --check-alignment: the last keyframe as blended
  std::vector<double> pair_shifts_px;  // its shift against the next one
  std::vector<double> gains;
  int64_t seen = 0, tiles_written = 0;
  Frame frame;
  while (source->Next(&frame)) {
    ++seen;
    const auto it = in.world_from_cam.find(frame.t_v_ns);
    if (it == in.world_from_cam.end()) {
      ++rejected["no pose at the frame's time"];
      continue;
    }
    const Rigid3d& pose = it->second;
    const KeyframeReport report = session.AddKeyframe(frame.index, frame.image, pose);
    if (report.status != KeyframeReport::Status::kBlended) {
      ++rejected[report.reason.substr(0, report.reason.find(':'))];
      continue;
    }
    double shift_px = 0;
    if (args.check_alignment && !previous.bgr.empty() && PairShift(previous, report.patch, &shift_px)) {
      pair_shifts_px.push_back(shift_px);
    }
    if (args.check_alignment) previous = report.patch;
    gains.push_back((report.gain[0] + report.gain[1] + report.gain[2]) / 3);
    blend_ms.push_back(report.blend_ms);
    frame_ms.push_back(report.rectify_ms + report.blend_ms);
    used.emplace_back(frame.t_v_ns, pose);
    if (used.size() % 25 == 0) {
      tiles_written += session.Flush();
      std::printf("map: keyframe %zu (frame %lld/%lld), %zu tiles, median %.0f ms/keyframe\n", used.size(),
                  static_cast<long long>(seen), static_cast<long long>(total), session.num_tiles(), Median(frame_ms));
      std::fflush(stdout);
    }
  }
  tiles_written += session.Flush();
  WriteKeyframesCsv(args.out_dir + "/keyframes.csv", used, enu);
  std::printf("map: %zu keyframes blended into %zu tiles (%lld tile writes); median per keyframe: "
              "%.1f ms rectify+blend+collapse, %.1f ms blend+collapse\n",
              used.size(), session.num_tiles(), static_cast<long long>(tiles_written), Median(frame_ms), Median(blend_ms));
  if (!pair_shifts_px.empty()) {
    std::vector<double> sorted = pair_shifts_px;
    std::sort(sorted.begin(), sorted.end());
    const double p90 = sorted[sorted.size() * 9 / 10], median = sorted[sorted.size() / 2];
    std::printf("map: neighbouring keyframes line up to median %.2f px, p90 %.2f px, max %.2f px "
                "(%.3f / %.3f / %.3f m) over %zu pairs\n", median, p90, sorted.back(), median * pixels.gsd_m,
                p90 * pixels.gsd_m, sorted.back() * pixels.gsd_m, sorted.size());
  }
  if (!gains.empty()) {
    const auto [lo, hi] = std::minmax_element(gains.begin(), gains.end());
    std::printf("map: exposure gains %.3f .. %.3f (median %.3f)\n", *lo, *hi, Median(gains));
  }
  for (const auto& [reason, count] : rejected) std::printf("map: %d frame(s) skipped: %s\n", count, reason.c_str());
  VLOG(1) << "map: " << session.MemoryReport();
  std::printf("map: mosaic %s (open in QGIS / gdalinfo), tiles in %s/tiles, %.1f s\n", session.writer().VrtPath().c_str(),
              args.out_dir.c_str(), std::chrono::duration<double>(Clock::now() - t0).count());
  return used.empty() ? 1 : 0;
}

int RunExport(const ExportArgs& args) {
  const auto t0 = Clock::now();
  const std::string cog = args.cog_path.empty() ? args.session_dir + "/mosaic.tif" : args.cog_path;
  std::cout << "export: writing " << cog << " (COG with overviews)\n" << std::flush;
  ExportCog(args.session_dir, cog);
  if (args.xyz_min_zoom >= 0) {
    std::cout << "export: web tiles z" << args.xyz_min_zoom << "-" << args.xyz_max_zoom << " into "
              << args.session_dir << "/xyz\n" << std::flush;
    XyzExportOptions options;
    options.format = args.xyz_format;
    const XyzExportSummary summary = ExportXyz(args.session_dir, args.session_dir + "/xyz", args.xyz_min_zoom,
                                               args.xyz_max_zoom, options);
    std::cout << "export: " << summary.BriefReport() << "\n";
  }
  std::printf("export: done in %.1f s\n", std::chrono::duration<double>(Clock::now() - t0).count());
  return 0;
}

}  // namespace orthofuse
