// The replay driver of `orthofuse run` end to end on a short simulated flight: frames -> SLAM -> time sync ->
// mosaic, scored against the simulator's truth.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "app/pipeline/app_config.h"
#include "app/sim/simulate.h"
#include "app/pipeline/flight_replay.h"
#include "app/eval/trajectory_eval.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/gps_log.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

double JsonNumber(const std::string& json, const std::string& key) {
  const size_t at = json.find("\"" + key + "\": ");
  if (at == std::string::npos) return NAN;
  return std::stod(json.substr(at + key.size() + 4));
}

TEST(Run, RecoversTheClockOffsetAndGeoreferencesTheMosaic) {
  const std::string flight = testing::MakeTempDir("run_flight");
  SimulateArgs sim;
  sim.out_dir = flight;
  sim.force = true;
  // Two lanes and a turn at 5 frames/s; GPS 5 Hz, 2 m / 4 m noise, t_vg = -1.3 s.
  sim.sets = {"flight.duration_s=36", "flight.lane_length_m=100", "flight.fps=5", "world.margin_m=60",
              "gps.formats=[csv]", "gps.t_vg_s=-1.3"};
  ASSERT_EQ(RunSimulate(sim), 0);

  const std::string session = testing::MakeTempDir("run_session");
  ReplayRequest args;
  args.input = flight;
  args.out_dir = session;
  args.force = true;
  args.deterministic = true;
  const AppConfig config = DefaultAppConfig();
  const ReplayResult result = ReplayFlight(args, config, [](const PipelineEvent&) {});
  ASSERT_TRUE(result.pipeline.georeferenced) << result.pipeline.no_georeference_reason;
  ASSERT_GT(result.pipeline.keyframes_in_mosaic, 0);
  ASSERT_TRUE(fs::exists(session + "/mosaic.vrt"));
  ASSERT_TRUE(fs::exists(session + "/sync.json"));

  const std::string sync = ReadAll(session + "/sync.json");
  const double t_vg = JsonNumber(sync, "t_vg_s");
  EXPECT_NEAR(t_vg, -1.3, 0.1) << sync.substr(0, 800);

  // Keyframe centres against the truth, on the truth's ENU frame.
  std::vector<TimedPose> truth;
  const std::vector<TruthPoseRow> rows = ReadTruthPosesCsv(flight + "/truth/poses.csv");
  for (const TruthPoseRow& r : rows) truth.push_back(r.pose);
  // The truth ENU origin is the first pose's geodetic position minus its ENU offset: recover
  // it from any row (lat/lon/alt and x/y/z of the same point).
  const LocalEnu enu(Geodetic{rows.front().lat_deg, rows.front().lon_deg, rows.front().alt_m});
  std::vector<TimedPose> estimate;
  for (const KeyframeRow& k : ReadKeyframesCsv(session + "/keyframes.csv")) {
    TimedPose p;
    p.t_ns = k.t_v_ns;
    p.world_from_cam.rotation = k.world_from_cam_rotation;
    p.world_from_cam.translation =
        enu.Forward(Geodetic{k.lat_deg, k.lon_deg, k.alt_m}) + rows.front().pose.world_from_cam.translation;
    estimate.push_back(p);
  }
  ASSERT_GE(estimate.size(), 20u);
  // Every keyframe, culled by the SLAM or not, stays a sample of the sync's trajectory.
  EXPECT_EQ(JsonNumber(sync, "keyframes_total"), static_cast<double>(estimate.size()));
  const TrajectoryEval e = EvaluateTrajectory(truth, estimate, TrajectoryEvalOptions());
  SCOPED_TRACE(e.BriefReport());
  EXPECT_GE(e.keyframes_matched, static_cast<int>(estimate.size()) - 1);
  // Absolute georeferencing from 2 m / 4 m GPS noise: metres, not tens of metres.
  EXPECT_LT(e.horizontal_error_m.rmse, 2.0);
  EXPECT_LT(e.vertical_error_m.rmse, 3.0);
  EXPECT_LT(e.rotation_error_deg.rmse, 3.0);
}

// Brighton Beach: 18 DJI photos with EXIF GPS and gimbal attitude (real data). The photo
// aligner ties them, t_vg is known (0), and every photo lands in a georeferenced mosaic.
TEST(Run, MapsTheBrightonBeachPhotoGridGeoreferenced) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const std::string images = data + "/brighton-beach/images";
  const std::string out = testing::MakeTempDir("run_brighton");
  ReplayRequest args;
  args.input = images;
  args.out_dir = out;
  args.force = true;
  const AppConfig config = DefaultAppConfig();
  const ReplayResult result = ReplayFlight(args, config, [](const PipelineEvent&) {});
  ASSERT_TRUE(result.pipeline.georeferenced) << result.pipeline.no_georeference_reason;
  ASSERT_GT(result.pipeline.keyframes_in_mosaic, 0);
  EXPECT_TRUE(fs::exists(out + "/mosaic.vrt"));
  const std::string sync = ReadAll(out + "/sync.json");
  EXPECT_NE(sync.find("\"t_vg_known\": true"), std::string::npos);
  // The aligned camera centres against the photos' own fixes: within the GPS noise.
  EXPECT_LT(JsonNumber(sync, "residual_rms_m"), 2.0);
  const GpsLog log = ReadGpsLog(images, GpsReaderOptions());
  ASSERT_EQ(log.fixes.size(), 18u);
  std::ifstream csv(out + "/keyframes.csv");
  std::string line;
  std::getline(csv, line);  // header
  int rows = 0;
  double worst_m = 0;
  const LocalEnu enu(Geodetic{log.fixes[0].lat_deg, log.fixes[0].lon_deg, log.fixes[0].alt_m});
  while (std::getline(csv, line)) {
    double t, lat, lon, alt;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf", &t, &lat, &lon, &alt), 4) << line;
    const GpsFix& fix = log.fixes[rows];
    const Eigen::Vector3d d = enu.Forward(Geodetic{lat, lon, alt}) - enu.Forward(Geodetic{fix.lat_deg, fix.lon_deg, fix.alt_m});
    worst_m = std::max(worst_m, d.head<2>().norm());
    ++rows;
  }
  EXPECT_EQ(rows, 18);
  EXPECT_LT(worst_m, 5.0);
}

}  // namespace
}  // namespace orthofuse
