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

#include "app/sim/simulate.h"
#include "app/sim/sim_gps.h"
#include "app/sim/sim_relief.h"
#include "app/sim/sim_world.h"
#include "app/sim/sim_truth.h"
#include "blender/geotiff_io.h"
#include "core/geometry/camera_io.h"
#include "gps_sync/gps_writers.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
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
void WriteFrames(const SimulatedWorld& world, const SimScenario& s, const std::string& out_dir) {
  const std::vector<TruthPose>& frames = world.frames();
  const auto t0 = Clock::now();
  const bool video = s.camera.format == "mp4";
  cv::VideoWriter writer;
  std::ofstream csv;
  if (video) {
    const cv::Mat first = world.Image(0);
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
        batch[i] = world.Image(start + i);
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
  const SimScenario scenario = LoadScenario(args.scenario_file, args.sets);
  CheckOutputFolder(args);
  const std::string out = args.out_dir;
  const SimulatedWorld world(scenario);
  const SimScenario& s = world.scenario();
  const Camera& camera = world.camera();
  const SimulatedFlight& flight = world.flight();
  const std::vector<TruthPose>& frames = world.frames();
  const HeightField& relief = world.relief();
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
  WriteFrames(world, s, out);
  WriteCameraYaml(camera, out + "/camera.yaml");

  const LocalEnu& enu = world.enu();
  const Geodetic& origin = enu.origin();
  // An MP4's clock is its PTS, from 0: the truth follows the flight folder's clock.
  const bool video = s.camera.format == "mp4";
  WriteTruthPoses(out + "/truth/poses.csv", frames, enu, video ? flight.start_ns() : 0);
  const SimulatedGps& gps = world.gps();
  WriteGpsLogs(gps, s, flight, out);

  const UtmProjection utm = UtmProjection::ForFirstFix(origin.lat_deg, origin.lon_deg);
  RasterGrid grid;
  const Eigen::Vector2d seen(world.footprint_radius_m(), world.footprint_radius_m());
  const cv::Mat ortho = MakeTruthOrtho(world.texture(), enu, utm, world.lo() - seen, world.hi() + seen, s.world.gsd_m, &grid);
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
