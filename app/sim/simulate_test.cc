// The simulator against its own specification: flight geometry, GPS statistics, scenario
// files, and a whole small flight folder that standard tools and orthofuse's readers open.
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <opencv2/imgproc.hpp>

#include "app/sim/simulate.h"
#include "app/sim/sim_flight.h"
#include "app/sim/sim_gps.h"
#include "app/sim/sim_relief.h"
#include "app/sim/sim_scenario.h"
#include "blender/geotiff_io.h"
#include "core/geometry/camera_io.h"
#include "core/sources/frame_source.h"
#include "gps_sync/gps_log.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

TEST(SimFlight, SpeedAltitudeFrameCountAndNadirCamera) {
  SimScenario s;
  s.flight.duration_s = 40;
  s.flight.altitude_amplitude_m = 10;
  const SimulatedFlight flight(s);
  const std::vector<TruthPose> frames = flight.Frames();
  ASSERT_EQ(frames.size(), 1200u);  // 40 s at 30 fps
  double path = 0, alt_min = 1e9, alt_max = -1e9, max_tilt_deg = 0;
  for (size_t i = 1; i < frames.size(); ++i) {
    const Eigen::Vector3d a = frames[i - 1].world_from_cam.translation;
    const Eigen::Vector3d b = frames[i].world_from_cam.translation;
    path += (b - a).head<2>().norm();
    alt_min = std::min(alt_min, b.z()), alt_max = std::max(alt_max, b.z());
    const Eigen::Vector3d view = frames[i].world_from_cam.rotation * Eigen::Vector3d::UnitZ();
    max_tilt_deg = std::max(max_tilt_deg, std::acos(-view.z()) * 180 / M_PI);
    EXPECT_EQ(frames[i].t_v_ns - frames[0].t_v_ns, SecondsToNs(i / 30.0));
  }
  EXPECT_NEAR(path / (1199 / 30.0), 8.0, 0.01);  // ground speed, m/s
  EXPECT_NEAR(alt_min, 90.0, 0.2);
  EXPECT_NEAR(alt_max, 110.0, 0.2);
  EXPECT_LT(max_tilt_deg, 5.0);  // 1-degree jitter on three axes stays near nadir
  EXPECT_GT(max_tilt_deg, 0.3);  // and there is jitter
}

TEST(SimFlight, LawnmowerTurnsAreRoundAndTheTrackIsCentred) {
  SimScenario s;
  s.flight.jitter_deg = 0;
  const SimulatedFlight flight(s);
  Eigen::Vector2d lo, hi;
  flight.Bounds(&lo, &hi);
  EXPECT_NEAR((lo + hi).norm() / 2, 0.0, 1e-6);
  // Heading changes smoothly: never more than speed/radius·dt between frames.
  const std::vector<TruthPose> frames = flight.Frames();
  // Turn radius = lane spacing / 2 = 30 m at 8 m/s: 8/30 rad/s, i.e. 0.51 degrees a frame.
  const double max_step = 8.0 / 30.0 / 30.0 * 180 / M_PI * 1.01;
  for (size_t i = 1; i < frames.size(); ++i) {
    const double angle = frames[i].world_from_cam.rotation.angularDistance(frames[i - 1].world_from_cam.rotation);
    EXPECT_LT(angle * 180 / M_PI, max_step + 1e-9) << "frame " << i;
  }
}

TEST(SimGps, NoiseOffsetRateDropoutsAndOutliersAsConfigured) {
  SimScenario s;
  s.gps.t_vg_s = -3.25;
  s.gps.rate_hz = 10;
  s.gps.hacc_m = 2.0;
  s.gps.vacc_m = 4.0;
  s.gps.bias_walk_m = 0.0;
  s.gps.dropouts = {20.0, 30.0};
  s.gps.outlier_rate = 0.05;
  const SimulatedFlight flight(s);
  const LocalEnu enu(Geodetic{s.world.origin_lat_deg, s.world.origin_lon_deg, s.world.origin_alt_m});
  const SimulatedGps gps = SimulateGps(flight, s, enu);
  // 60 s video + 5 s lead + 5 s trail at 10 Hz, minus 10 s of dropout.
  const int total = static_cast<int>(std::floor((59.9666 + 10) * 10)) + 1;
  EXPECT_EQ(gps.dropped, 100);
  EXPECT_EQ(static_cast<int>(gps.fixes.size()), total - 100);
  // Outliers: binomial(600, 0.05): mean 30, sigma 5.3.
  EXPECT_GT(gps.outliers, 14);
  EXPECT_LT(gps.outliers, 46);
  double se = 0, sn = 0, su = 0;
  int n = 0, jumps = 0;
  for (const GpsFix& f : gps.fixes) {
    const Eigen::Vector3d truth = flight.PoseAt(f.t_g_ns - SecondsToNs(s.gps.t_vg_s)).translation;
    const Eigen::Vector3d e = enu.Forward(Geodetic{f.lat_deg, f.lon_deg, f.alt_m}) - truth;
    if (e.head<2>().norm() > 50) {
      EXPECT_NEAR(e.head<2>().norm(), 100.0, 10.0);
      ++jumps;
      continue;
    }
    se += e.x() * e.x(), sn += e.y() * e.y(), su += e.z() * e.z();
    ++n;
  }
  EXPECT_EQ(jumps, gps.outliers);
  // Sample standard deviations of ~570 draws: within 4 sigma (~12 %) of the configured noise.
  EXPECT_NEAR(std::sqrt(se / n), 2.0, 0.24);
  EXPECT_NEAR(std::sqrt(sn / n), 2.0, 0.24);
  EXPECT_NEAR(std::sqrt(su / n), 4.0, 0.48);
  EXPECT_EQ(gps.fixes.front().t_g_ns, flight.start_ns() + SecondsToNs(-3.25 - 5.0));
}

TEST(SimScenario, WrittenScenarioLoadsBackTheSame) {
  SimScenario s;
  s.seed = 42;
  s.flight.altitude_m = 123.5;
  s.gps.dropouts = {1, 2, 5, 8};
  s.gps.formats = {"csv", "srt"};
  const std::string path = testing::MakeTempDir("scenario") + "/scenario.yaml";
  WriteSimScenario(s, {{"t_vg_flight_clock_s", "2.5"}}, path);
  SimScenario back;
  LoadSimScenario(ConfigNode::LoadFile(path), &back);
  EXPECT_EQ(back.seed, 42);
  EXPECT_EQ(back.flight.altitude_m, 123.5);
  EXPECT_EQ(back.flight.video_start_s, s.flight.video_start_s);
  EXPECT_EQ(back.gps.dropouts, s.gps.dropouts);
  EXPECT_EQ(back.gps.formats, s.gps.formats);
  EXPECT_EQ(back.camera.profile, s.camera.profile);
}

TEST(SimScenario, BadScenarioNamesLineAndKey) {
  const std::string dir = testing::MakeTempDir("scenario");
  for (const auto& [yaml, error] : std::vector<std::pair<std::string, std::string>>{
           {"flight:\n  altitude: 100\n", "s.yaml:2: unknown key 'flight.altitude'"},
           {"flight:\n  pattern: spiral\n", "s.yaml:2: key 'flight.pattern': must be 'lawnmower' or 'waypoints', is 'spiral'"},
           {"gps:\n  formats: [csv, kml]\n", "s.yaml:2: key 'gps.formats': each must be csv, nmea or srt; got 'kml'"},
           {"gps:\n  dropouts: [5]\n", "s.yaml:2: key 'gps.dropouts': needs start, end pairs"}}) {
    const std::string path = testing::WriteFile(dir + "/s.yaml", yaml);
    try {
      SimScenario s;
      LoadSimScenario(ConfigNode::LoadFile(path), &s);
      ADD_FAILURE() << yaml;
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.substr(what.find("s.yaml")), error);
    }
  }
}

// A whole (short) flight: every file is there and opens in orthofuse's readers and GDAL, and
// the frames agree with the truth ortho where the truth poses say they look.
TEST(Simulate, WritesAFlightFolderThatEveryReaderOpens) {
  const std::string out = testing::MakeTempDir("simulate") + "/flight";
  SimulateArgs args;
  args.out_dir = out;
  args.sets = {"flight.duration_s=2", "camera.noise_sigma=0", "camera.vignetting=0",
               "camera.exposure_variation=0", "flight.lane_length_m=60", "world.margin_m=10"};
  ASSERT_EQ(RunSimulate(args), 0);
  for (const char* f : {"camera.yaml", "frames.csv", "gps.csv", "gps.nmea", "gps.SRT",
                        "truth/poses.csv", "truth/ortho.tif", "truth/scenario.yaml"}) {
    EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
  }
  const auto source = OpenFrameSource(out, FrameSourceOptions());
  EXPECT_EQ(source->Info().frame_count, 60);
  EXPECT_EQ(source->Info().width_px, 960);
  const GpsLog csv = ReadGpsLog(out + "/gps.csv", GpsReaderOptions());
  const GpsLog nmea = ReadGpsLog(out + "/gps.nmea", GpsReaderOptions());
  const GpsLog srt = ReadGpsLog(out + "/gps.SRT", GpsReaderOptions());
  EXPECT_EQ(csv.fixes.size(), 60u);   // 59/30 s of video + 10 s lead/trail at 5 Hz
  EXPECT_EQ(nmea.fixes.size(), 60u);
  EXPECT_EQ(srt.fixes.size(), 10u);   // subtitles only while the video runs (t_g − 2.5 s ≥ 0)
  EXPECT_EQ(csv.report.records_skipped + nmea.report.records_skipped + srt.report.records_skipped, 0);
  EXPECT_NEAR(nmea.fixes[3].lat_deg, csv.fixes[3].lat_deg, 1e-7);  // NMEA keeps ~2 mm
  RasterGrid grid;
  const cv::Mat ortho = ReadGeoRaster(out + "/truth/ortho.tif", &grid);
  EXPECT_EQ(grid.epsg, 32632);
  EXPECT_EQ(ortho.channels(), 4);
  // Frame 0 against the truth ortho, through the truth pose, the lens and the map projection:
  // the colours agree (up to JPEG and the frame's coarser sampling), and clearly less well
  // when the ortho is read 0.3 m off.
  SimScenario s;
  LoadSimScenario(ConfigNode::LoadFile(out + "/truth/scenario.yaml"), &s);
  const Rigid3d world_from_cam = SimulatedFlight(s).Frames().front().world_from_cam;
  const Camera camera = LoadCameraYaml(out + "/camera.yaml");
  const cv::Mat frame = cv::imread(out + "/frames/000000.jpg");
  const LocalEnu enu(Geodetic{s.world.origin_lat_deg, s.world.origin_lon_deg, s.world.origin_alt_m});
  const UtmProjection utm = UtmProjection::FromEpsg(grid.epsg);
  cv::Mat ortho_bgr;
  cv::cvtColor(ortho, ortho_bgr, cv::COLOR_BGRA2BGR);
  auto mean_difference = [&](double shift_m) {
    double sum = 0;
    int n = 0;
    for (int r = 20; r < frame.rows - 20; r += 8) {
      for (int c = 20; c < frame.cols - 20; c += 8) {
        const Eigen::Vector3d d = world_from_cam.rotation * camera.Unproject(Eigen::Vector2d(c, r));
        const Eigen::Vector3d ground = world_from_cam.translation - world_from_cam.translation.z() / d.z() * d;
        const Geodetic g = enu.Reverse(Eigen::Vector3d(ground.x(), ground.y(), 0));
        Eigen::Vector2d en;
        if (!utm.TryForward(LatLon{g.lat_deg, g.lon_deg}, &en)) continue;
        const double col = (en.x() + shift_m - grid.x_min_m) / grid.gsd_m - 0.5;
        const double row = (grid.y_max_m - en.y()) / grid.gsd_m - 0.5;
        cv::Mat patch;
        cv::getRectSubPix(ortho_bgr, cv::Size(1, 1), cv::Point2f(static_cast<float>(col), static_cast<float>(row)), patch);
        const cv::Vec3b o = patch.at<cv::Vec3b>(0, 0);
        const cv::Vec3b f = frame.at<cv::Vec3b>(r, c);
        for (int k = 0; k < 3; ++k) sum += std::abs(o[k] - f[k]);
        n += 3;
      }
    }
    return sum / n;
  };
  const double aligned = mean_difference(0.0), shifted = mean_difference(0.3);
  EXPECT_LT(aligned, 3.0) << "mean |frame - ortho|, 8-bit DN (measured 1.6)";
  EXPECT_GT(shifted, 1.5 * aligned) << "aligned " << aligned << ", 0.3 m off " << shifted;
  // The truth grid is snapped to whole multiples of its GSD.
  EXPECT_NEAR(grid.x_min_m / 0.1, std::round(grid.x_min_m / 0.1), 1e-6);
  EXPECT_NEAR(grid.y_max_m / 0.1, std::round(grid.y_max_m / 0.1), 1e-6);
}

TEST(Simulate, Mp4VideoKeepsFrameTimes) {
  const std::string out = testing::MakeTempDir("simulate") + "/video";
  SimulateArgs args;
  args.out_dir = out;
  args.sets = {"flight.duration_s=1", "camera.format=mp4", "flight.lane_length_m=40",
               "world.margin_m=5", "gps.formats=[csv]"};
  ASSERT_EQ(RunSimulate(args), 0);
  ASSERT_TRUE(fs::exists(out + "/video.mp4"));
  EXPECT_FALSE(fs::exists(out + "/frames.csv"));
  const auto source = OpenFrameSource(out, FrameSourceOptions());
  EXPECT_EQ(source->Info().kind, FrameSourceKind::kVideo);
  Frame frame;
  int n = 0;
  while (source->Next(&frame)) {
    EXPECT_EQ(frame.t_v_ns, SecondsToNs(n / 30.0)) << n;  // PTS: the video clock from 0
    ++n;
  }
  EXPECT_EQ(n, 30);
  std::ifstream poses(out + "/truth/poses.csv");
  std::string header, first;
  std::getline(poses, header);
  std::getline(poses, first);
  EXPECT_EQ(first.rfind("0.000000000,", 0), 0u) << first;  // truth on the same clock
}

// Reversed playback: the same poses in reverse order, on a clock that still runs forward.
TEST(SimFlight, ReversedPlaybackIsTheForwardFlightBackwards) {
  SimScenario s;
  s.flight.duration_s = 12;
  const std::vector<TruthPose> forward = SimulatedFlight(s).Frames();
  s.flight.reverse = true;
  const SimulatedFlight reversed_flight(s);
  const std::vector<TruthPose> reversed = reversed_flight.Frames();
  ASSERT_EQ(reversed.size(), forward.size());
  const size_t n = forward.size();
  for (size_t i = 0; i < n; ++i) {
    EXPECT_EQ(reversed[i].t_v_ns, forward[i].t_v_ns);  // same forward clock
    if (i > 0) {
      EXPECT_GT(reversed[i].t_v_ns, reversed[i - 1].t_v_ns);
    }
    const Rigid3d& a = reversed[i].world_from_cam;
    const Rigid3d& b = forward[n - 1 - i].world_from_cam;
    // Equal up to the nanosecond rounding of frame times (8 m/s x 1 ns = 8e-9 m).
    EXPECT_LT((a.translation - b.translation).norm(), 2e-8) << i;
    EXPECT_LT(a.rotation.angularDistance(b.rotation), 1e-8) << i;
  }
  // Between frames too (motion blur and the GPS sample PoseAt): t ↦ forward(end − t).
  const SimulatedFlight forward_flight([&] { SimScenario f = s; f.flight.reverse = false; return f; }());
  const TimestampNs t = forward_flight.start_ns() + SecondsToNs(3.2101);
  EXPECT_LT((reversed_flight.PoseAt(t).translation -
             forward_flight.PoseAt(forward_flight.end_ns() - (t - forward_flight.start_ns())).translation).norm(), 1e-6);
}

// A hilly flight: truth/dem.tif holds the relief's ellipsoidal heights, and frame 0 agrees
// with the truth ortho when each ortho pixel is lifted onto the truth DEM and projected
// through the truth pose and lens; not when the relief is ignored, nor 0.3 m off.
TEST(Simulate, HillyFlightWritesTheDemAndFramesMatchOrthoOnDem) {
  const std::string out = testing::MakeTempDir("simulate") + "/hills";
  SimulateArgs args;
  args.out_dir = out;
  args.sets = {"flight.duration_s=1", "flight.fps=5", "camera.noise_sigma=0", "camera.vignetting=0",
               "camera.exposure_variation=0", "flight.lane_length_m=60", "world.margin_m=10",
               "world.relief=hills", "world.relief_amplitude_m=12", "world.relief_wavelength_m=120",
               "flight.altitude_m=70", "camera.format=png", "gps.formats=[csv]"};
  ASSERT_EQ(RunSimulate(args), 0);
  SimScenario s;
  LoadSimScenario(ConfigNode::LoadFile(out + "/truth/scenario.yaml"), &s);
  EXPECT_EQ(s.world.relief, "hills");
  EXPECT_EQ(s.world.relief_amplitude_m, 12);
  RasterGrid ortho_grid, dem_grid;
  const cv::Mat ortho = ReadGeoRaster(out + "/truth/ortho.tif", &ortho_grid);
  const cv::Mat dem = ReadDemRaster(out + "/truth/dem.tif", &dem_grid);
  EXPECT_EQ(dem_grid.epsg, ortho_grid.epsg);
  EXPECT_EQ(dem_grid.gsd_m, 1.0);
  const LocalEnu enu(Geodetic{s.world.origin_lat_deg, s.world.origin_lon_deg, s.world.origin_alt_m});
  const UtmProjection utm = UtmProjection::FromEpsg(dem_grid.epsg);
  // The DEM's heights are the hills' (same seed and options), as ellipsoidal heights.
  HillsOptions hills_options;
  hills_options.amplitude_m = 12;
  hills_options.wavelength_m = 120;
  hills_options.seed = static_cast<uint64_t>(s.world.seed);
  const HeightField hills = MakeProceduralHills(hills_options, {-300, -300}, {300, 300});
  int checked = 0;
  double relief_seen = 0;
  for (int r = 5; r < dem.rows; r += dem.rows / 5) {
    for (int c = 5; c < dem.cols; c += dem.cols / 5) {
      const float alt = dem.at<float>(r, c);
      ASSERT_TRUE(std::isfinite(alt)) << c << "," << r;
      LatLon ll;
      ASSERT_TRUE(utm.TryReverse(Eigen::Vector2d(dem_grid.ColToX(c), dem_grid.RowToY(r)), &ll));
      const Eigen::Vector3d p = enu.Forward(Geodetic{ll.lat_deg, ll.lon_deg, alt});
      EXPECT_NEAR(p.z(), hills.HeightAt(p.x(), p.y()), 0.01) << c << "," << r;
      relief_seen = std::max(relief_seen, std::abs(p.z()));
      ++checked;
    }
  }
  EXPECT_GE(checked, 25);
  EXPECT_GT(relief_seen, 2.0);
  // Frame 0 against ortho + DEM.
  const Rigid3d cam_from_world = SimulatedFlight(s).Frames().front().world_from_cam.Inverse();
  const Camera camera = LoadCameraYaml(out + "/camera.yaml");
  const cv::Mat frame = cv::imread(out + "/frames/000000.png");
  ASSERT_FALSE(frame.empty());
  auto mean_difference = [&](double shift_m, bool use_dem) {
    double sum = 0;
    int n = 0;
    for (int r = 0; r < ortho.rows; r += 6) {
      for (int c = 0; c < ortho.cols; c += 6) {
        LatLon ll;
        const double x = ortho_grid.ColToX(c), y = ortho_grid.RowToY(r);
        if (!utm.TryReverse(Eigen::Vector2d(x + shift_m, y), &ll)) continue;
        const double dc = (x - dem_grid.x_min_m) / dem_grid.gsd_m - 0.5, dr = (dem_grid.y_max_m - y) / dem_grid.gsd_m - 0.5;
        if (dc < 0 || dr < 0 || dc > dem.cols - 2 || dr > dem.rows - 2) continue;
        cv::Mat h;
        cv::getRectSubPix(dem, cv::Size(1, 1), cv::Point2f(static_cast<float>(dc), static_cast<float>(dr)), h);
        const double alt = use_dem ? h.at<float>(0, 0) : s.world.origin_alt_m;
        const Eigen::Vector3d p_cam = cam_from_world * enu.Forward(Geodetic{ll.lat_deg, ll.lon_deg, alt});
        if (p_cam.z() <= 0) continue;
        const Eigen::Vector2d px = camera.Project(p_cam);
        if (!(px.x() > 20 && px.y() > 20 && px.x() < frame.cols - 21 && px.y() < frame.rows - 21)) continue;
        if (ortho.at<cv::Vec4b>(r, c)[3] == 0) continue;
        cv::Mat f;
        cv::getRectSubPix(frame, cv::Size(1, 1), cv::Point2f(static_cast<float>(px.x()), static_cast<float>(px.y())), f);
        for (int k = 0; k < 3; ++k) sum += std::abs(f.at<cv::Vec3b>(0, 0)[k] - ortho.at<cv::Vec4b>(r, c)[k]);
        n += 3;
      }
    }
    EXPECT_GT(n, 3000);
    return sum / n;
  };
  const double aligned = mean_difference(0.0, true), shifted = mean_difference(0.3, true),
               flat = mean_difference(0.0, false);
  EXPECT_LT(aligned, 3.0) << "mean |frame - ortho on DEM|, 8-bit DN";
  EXPECT_GT(shifted, 1.5 * aligned) << "aligned " << aligned << ", 0.3 m off " << shifted;
  EXPECT_GT(flat, 2.0 * aligned) << "aligned " << aligned << ", relief ignored " << flat;
  std::cout << "frame 0 vs ortho on the DEM: " << aligned << " DN; 0.3 m off " << shifted << "; flat " << flat << "\n";
  // The DEM as the world's relief: the simulator reads it back into the same heights.
  SimWorldOptions from_dem = s.world;
  from_dem.relief = "dem";
  from_dem.dem = out + "/truth/dem.tif";
  from_dem.origin_alt_m = 0;  // replaced by the DEM's height at the origin
  const HeightField back = MakeSimRelief(&from_dem, {-20, -20}, {20, 20});
  EXPECT_NEAR(from_dem.origin_alt_m, s.world.origin_alt_m, 0.01);
  for (const Eigen::Vector2d& p : {Eigen::Vector2d(0, 0), Eigen::Vector2d(13.3, -7.1), Eigen::Vector2d(-18, 19)})
    EXPECT_NEAR(back.HeightAt(p.x(), p.y()), hills.HeightAt(p.x(), p.y()), 0.02) << p.transpose();
  from_dem.relief_spacing_m = 20;
  EXPECT_THROW(MakeSimRelief(&from_dem, {-2000, -2000}, {2000, 2000}), InputError);  // the DEM is too small
}

// The drone cannot fly into a hill.
TEST(Simulate, RefusesAFlightBelowTheHills) {
  SimulateArgs args;
  args.out_dir = testing::MakeTempDir("simulate") + "/low";
  // 10 m above the origin's ground, over 80 m of ±100 m hills two wavelengths long: some
  // point of the track is more than 5 m higher than the origin.
  args.sets = {"flight.duration_s=10", "flight.lane_length_m=100", "world.margin_m=5", "world.relief=hills",
               "world.relief_amplitude_m=100", "world.relief_wavelength_m=40", "flight.altitude_m=10"};
  try {
    RunSimulate(args);
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("flight.altitude_m"), std::string::npos) << e.what();
  }
}

TEST(Simulate, RefusesANonEmptyFolderWithoutForce) {
  const std::string dir = testing::MakeTempDir("simulate");
  testing::WriteFile(dir + "/precious.txt", "keep me");
  SimulateArgs args;
  args.out_dir = dir;
  EXPECT_THROW(RunSimulate(args), InputError);
  EXPECT_TRUE(fs::exists(dir + "/precious.txt"));
}

}  // namespace
}  // namespace orthofuse
