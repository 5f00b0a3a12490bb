// `orthofuse simulate`: a flight folder over a known world, with its ground truth.
#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "app/commands.h"
#include "app/sim_flight.h"
#include "app/sim_gps.h"
#include "app/sim_imaging.h"
#include "app/sim_relief.h"
#include "app/sim_truth.h"
#include "blender/geotiff_io.h"
#include "core/camera_io.h"
#include "core/input_error.h"
#include "gps_sync/gps_writers.h"
#include "render/procedural_ground.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// The scenario file (if any) with every --set key=value applied on top, as YAML text.
ConfigNode ScenarioConfig(const SimulateArgs& args) {
  YAML::Node root(YAML::NodeType::Map);
  std::string name = args.scenario_file.empty() ? "(defaults)" : args.scenario_file;
  if (!args.scenario_file.empty()) {
    root = ConfigNode::LoadFile(args.scenario_file).yaml();  // syntax errors name the file
  }
  for (const std::string& set : args.sets) {
    const size_t eq = set.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw InputError("--set " + set, "expected key=value, e.g. flight.altitude_m=120");
    }
    std::vector<std::string> path;
    std::stringstream keys(set.substr(0, eq));
    for (std::string k; std::getline(keys, k, '.');) path.push_back(k);
    YAML::Node value;
    try {
      value = YAML::Load(set.substr(eq + 1));
    } catch (const YAML::Exception& e) {
      throw InputError("--set " + set, "the value is not valid YAML: " + e.msg);
    }
    std::vector<YAML::Node> chain{root};
    for (size_t i = 0; i + 1 < path.size(); ++i) {
      YAML::Node child = chain.back()[path[i]];
      if (!child.IsMap()) child = YAML::Node(YAML::NodeType::Map);
      chain.back()[path[i]] = child;
      chain.push_back(child);
    }
    chain.back()[path.back()] = value;
    name += " + --set";
  }
  YAML::Emitter out;
  out << root;
  return ConfigNode::LoadString(out.c_str(), name);
}

// Distance from the nadir point to the farthest image corner on the ground, metres, with
// some room for the attitude jitter; `depth_m`: how far the ground may lie below the origin's.
double FootprintRadius(const Camera& camera, const SimScenario& s, double depth_m) {
  double max_slope = 0;
  for (const Eigen::Vector2d& px : {Eigen::Vector2d(0, 0), Eigen::Vector2d(camera.width(), 0),
                                    Eigen::Vector2d(0, camera.height()),
                                    Eigen::Vector2d(camera.width(), camera.height())}) {
    const Eigen::Vector3d ray = camera.Unproject(px);
    max_slope = std::max(max_slope, std::hypot(ray.x(), ray.y()) / std::max(ray.z(), 1e-3));
  }
  const double angle = std::atan(max_slope) + (s.flight.camera_pitch_deg + 3 * s.flight.jitter_deg) * M_PI / 180;
  return (s.flight.altitude_m + s.flight.altitude_amplitude_m + depth_m) * std::tan(std::min(angle, 1.4));
}

GroundTexture MakeWorld(const SimScenario& s, const Eigen::Vector2d& half_extent_m) {
  GroundTexture texture;
  texture.gsd_m = s.world.gsd_m;
  texture.heading_deg = s.world.heading_deg;
  if (!s.world.texture.empty()) {
    texture.image = cv::imread(s.world.texture, cv::IMREAD_COLOR);
    if (texture.image.empty()) throw InputError(s.world.texture, "cannot read the world texture image");
    return texture;
  }
  ProceduralGroundOptions o;
  o.gsd_m = s.world.gsd_m;
  o.seed = static_cast<uint64_t>(s.world.seed);
  o.width_px = static_cast<int>(std::ceil(2 * half_extent_m.x() / o.gsd_m));
  o.height_px = static_cast<int>(std::ceil(2 * half_extent_m.y() / o.gsd_m));
  std::string why;
  if (!o.Check(&why)) throw InputError("world", "the procedural texture would be too large: " + why);
  std::cout << "simulate: making a " << o.width_px << "x" << o.height_px << " px procedural world ("
            << 2 * half_extent_m.x() << " x " << 2 * half_extent_m.y() << " m at " << o.gsd_m << " m/px)\n";
  texture.image = MakeProceduralGround(o);
  return texture;
}

// The drone must stay above the ground everywhere it flies (5 m at least; over relief its
// altitude is above the origin's ground, so a hill can be in the way).
void CheckClearance(const SimulatedFlight& flight, const HeightField& relief) {
  if (relief.empty()) return;
  double lowest = 1e18;
  TimestampNs at = flight.start_ns();
  const int steps = 2000;
  for (int i = 0; i <= steps; ++i) {
    const TimestampNs t = flight.start_ns() + (flight.end_ns() - flight.start_ns()) * i / steps;
    const Eigen::Vector3d p = flight.PoseAt(t).translation;
    const double clearance = p.z() - relief.HeightAt(p.x(), p.y());
    if (clearance < lowest) lowest = clearance, at = t;
  }
  if (lowest < 5.0) {
    throw InputError("flight.altitude_m", "the drone would fly " + std::to_string(lowest) +
                                              " m above the relief at t = " + FormatSeconds(at) +
                                              " s; raise the altitude or lower world.relief_amplitude_m");
  }
}

void CheckOutputFolder(const SimulateArgs& args) {
  std::error_code ec;
  if (fs::exists(args.out_dir, ec) && !fs::is_empty(args.out_dir, ec) && !args.force) {
    throw InputError(args.out_dir, "the output folder is not empty (use --force to overwrite it)");
  }
  fs::create_directories(fs::path(args.out_dir) / "truth", ec);
  if (ec) throw InputError(args.out_dir, "cannot create the output folder: " + ec.message());
}

// Renders every frame (two at a time, one per core) and writes frames/ + frames.csv or
// video.mp4. Prints progress every ~10 %.
void WriteFrames(const FrameImager& imager, const std::vector<TruthPose>& frames,
                 const SimScenario& s, const std::string& out_dir) {
  const auto t0 = Clock::now();
  const bool video = s.camera.format == "mp4";
  cv::VideoWriter writer;
  std::ofstream csv;
  if (video) {
    const cv::Mat first = imager.Image(frames.front());
    writer.open(out_dir + "/video.mp4", cv::CAP_FFMPEG, cv::VideoWriter::fourcc('m', 'p', '4', 'v'),
                s.flight.fps, first.size());
    if (!writer.isOpened()) throw InputError(out_dir + "/video.mp4", "OpenCV/FFmpeg cannot write MP4 here");
  } else {
    fs::create_directories(out_dir + "/frames");
    csv.open(out_dir + "/frames.csv");
    csv << "file,time\n";
  }
  const std::vector<int> jpeg = {cv::IMWRITE_JPEG_QUALITY, s.camera.jpeg_quality};
  constexpr int kBatch = 16;
  std::vector<cv::Mat> batch(kBatch);
  size_t next_report = frames.size() / 10;
  for (size_t start = 0; start < frames.size(); start += kBatch) {
    const int n = static_cast<int>(std::min<size_t>(kBatch, frames.size() - start));
    cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
      for (int i = range.start; i < range.end; ++i) {
        batch[i] = imager.Image(frames[start + i]);
        if (!video) {
          char name[32];
          std::snprintf(name, sizeof(name), "frames/%06lld.%s", static_cast<long long>(frames[start + i].index),
                        s.camera.format.c_str());
          if (!cv::imwrite(out_dir + "/" + name, batch[i], jpeg)) LOG(ERROR) << "cannot write " << name;
        }
      }
    });
    for (int i = 0; i < n; ++i) {
      const TruthPose& f = frames[start + i];
      if (video) {
        writer.write(batch[i]);
      } else {
        char name[32];
        std::snprintf(name, sizeof(name), "frames/%06lld.%s", static_cast<long long>(f.index), s.camera.format.c_str());
        csv << name << "," << FormatSeconds(f.t_v_ns) << "\n";
      }
    }
    if (start + n >= next_report || start + n == frames.size()) {
      std::cout << "simulate: frame " << start + n << "/" << frames.size() << " ("
                << (100 * (start + n) / frames.size()) << " %), " << Since(t0) << " s\n" << std::flush;
      next_report += frames.size() / 10;
    }
  }
  if (!video && !csv) throw InputError(out_dir + "/frames.csv", "write failed (disk full?)");
}

void WriteGpsLogs(const SimulatedGps& gps, const SimScenario& s, const SimulatedFlight& flight,
                  const std::string& out_dir) {
  const DurationNs t_vg = SecondsToNs(s.gps.t_vg_s);
  for (const std::string& format : s.gps.formats) {
    if (format == "csv") WriteGpsCsv(out_dir + "/gps.csv", gps.fixes);
    if (format == "nmea") WriteNmea(out_dir + "/gps.nmea", gps.fixes);
    if (format == "srt") WriteDjiSrt(out_dir + "/gps.SRT", gps.fixes, t_vg, flight.start_ns(), flight.end_ns());
  }
}

}  // namespace

int RunSimulate(const SimulateArgs& args) {
  const auto t0 = Clock::now();
  SimScenario s;
  LoadSimScenario(ScenarioConfig(args), &s);
  CheckOutputFolder(args);
  const std::string out = args.out_dir;
  const Camera camera = LoadCameraYaml(ResolveCameraProfile(s.camera.profile));

  const SimulatedFlight flight(s);
  const std::vector<TruthPose> frames = flight.Frames();
  Eigen::Vector2d lo, hi;
  flight.Bounds(&lo, &hi);
  const Eigen::Vector2d flat_seen = Eigen::Vector2d::Constant(FootprintRadius(camera, s, 0));
  const double footprint = FootprintRadius(camera, s, ReliefDepthBelowOrigin(s.world, lo - flat_seen, hi + flat_seen));
  Eigen::Vector2d half = lo.cwiseAbs().cwiseMax(hi.cwiseAbs()).array() + footprint + s.world.margin_m;
  if (s.world.heading_deg != 0) half.setConstant(half.norm());  // a rotated texture must still cover it
  if (s.world.half_extent_m > 0) {
    if (half.maxCoeff() - s.world.margin_m > s.world.half_extent_m) {
      throw InputError("world.half_extent_m", "the flight sees ground up to " +
                                                  std::to_string(half.maxCoeff() - s.world.margin_m) +
                                                  " m from the origin, beyond half_extent_m = " +
                                                  std::to_string(s.world.half_extent_m));
    }
    half.setConstant(s.world.half_extent_m);
  }
  // The relief covers everything the flight can see (the procedural texture's extent),
  // and is checked against the flight before the texture is made.
  const Eigen::Vector2d relief_half = half.array() + 2 * s.world.relief_spacing_m;
  const HeightField relief = MakeSimRelief(&s.world, -relief_half, relief_half);
  CheckClearance(flight, relief);
  const GroundTexture texture = MakeWorld(s, half);
  const GroundRenderer renderer(texture, camera, relief);
  const FrameImager imager(flight, renderer, s);
  std::cout << "simulate: " << frames.size() << " frames at " << s.flight.fps << " fps, "
            << camera.width() << "x" << camera.height() << " (" << camera.name() << "), "
            << s.flight.altitude_m << " m above the ground at the origin"
            << (s.flight.reverse ? ", reversed playback" : "") << "\n";
  if (!relief.empty()) {
    std::cout << "simulate: relief " << s.world.relief << ": heights " << relief.min_height_m() << " .. "
              << relief.max_height_m() << " m about the origin's ground (" << relief.heights().cols << "x"
              << relief.heights().rows << " nodes every " << relief.spacing_m() << " m, max slope "
              << relief.max_slope() << ")\n";
  }
  WriteFrames(imager, frames, s, out);
  WriteCameraYaml(camera, out + "/camera.yaml");

  const Geodetic origin{s.world.origin_lat_deg, s.world.origin_lon_deg, s.world.origin_alt_m};
  const LocalEnu enu(origin);
  // An MP4's clock is its PTS, from 0: the truth follows the flight folder's clock.
  const bool video = s.camera.format == "mp4";
  WriteTruthPoses(out + "/truth/poses.csv", frames, enu, video ? flight.start_ns() : 0);
  const SimulatedGps gps = SimulateGps(flight, s, enu);
  WriteGpsLogs(gps, s, flight, out);

  const UtmProjection utm = UtmProjection::ForFirstFix(origin.lat_deg, origin.lon_deg);
  RasterGrid grid;
  const Eigen::Vector2d seen(footprint, footprint);
  const cv::Mat ortho = MakeTruthOrtho(texture, enu, utm, lo - seen, hi + seen, s.world.gsd_m, &grid);
  WriteGeoTiff(out + "/truth/ortho.tif", ortho, grid);
  const RasterGrid dem_grid = WriteTruthDem(out + "/truth/dem.tif", relief, enu, utm, grid,
                                            relief.empty() ? 1.0 : relief.spacing_m());

  const double t_vg_folder = video ? s.gps.t_vg_s + s.flight.video_start_s : s.gps.t_vg_s;
  char t_vg_text[64];
  std::snprintf(t_vg_text, sizeof(t_vg_text), "%.9f", t_vg_folder);
  WriteSimScenario(s, {{"t_vg_flight_clock_s", t_vg_text},
                       {"frame_count", std::to_string(frames.size())},
                       {"gps_fixes", std::to_string(gps.fixes.size())},
                       {"gps_dropped", std::to_string(gps.dropped)},
                       {"gps_outliers", std::to_string(gps.outliers)},
                       {"map_epsg", std::to_string(utm.epsg())},
                       {"camera", camera.name()}},
                   out + "/truth/scenario.yaml");
  std::cout << "simulate: " << gps.fixes.size() << " GPS fixes (" << gps.dropped << " in dropouts, "
            << gps.outliers << " outliers), truth ortho " << grid.width_px << "x" << grid.height_px
            << " px in EPSG:" << utm.epsg() << ", truth DEM " << dem_grid.width_px << "x" << dem_grid.height_px
            << " px of " << dem_grid.gsd_m << " m\n"
            << "simulate: wrote " << out << " in " << Since(t0) << " s\n";
  return 0;
}

}  // namespace orthofuse
